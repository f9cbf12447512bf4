/*
 * control.c - the offline closed loop and its metrics (see fes/control.h).
 *
 * Ben Hmed et al., section 3.4 (Eqs. 8-12, Fig. 2) for the loop; Eq. 10
 * for the MSE. The muscle is fes_sim and the controller step fes_ctl (the
 * PID, its delay line, fault latch and actuation): this file only
 * sequences them, so the closed loop has the simulator's accuracy and the
 * controller's guarantees, and `fes run` (fes/session.h) takes the very
 * same step.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>
#include <time.h>

#include "fes/control.h"
#include "fes/nmpc.h"
#include "fes/noise.h"
#include "fes/sim.h"
#include "fes/train.h"
#include "fes_internal.h"

/* A pulse whose time is within this relative distance of D counts as at D
 * and is not delivered (the train builders' rule for k T < D). */
#define PULSE_RTOL 1e-12
/* A grid sample within this relative distance of D counts as at D (fes_run). */
#define GRID_RTOL 1e-9

/* BUF grown to hold at least N elements of SZ bytes; *CAP is its capacity in
 * elements, updated. A large enough buffer is kept. *RC is FES_OK, or an
 * FES_ENOMEM failure with BUF returned unchanged (still the caller's). The
 * buffer is returned, not written through a void **: a double * stored
 * through a void * lvalue breaks C's aliasing rules. */
static void *reserve(void *buf, size_t *cap, size_t n, size_t sz, int *rc)
{
    *rc = FES_OK;
    if (n <= *cap)
        return buf;
    void *b = fes_realloc_array(buf, n, sz);
    if (!b) {
        *rc = FES_FAIL(FES_ENOMEM);
        return buf;
    }
    *cap = n;
    return b;
}

/* ====================================================================== */
/* The closed loop                                                        */
/* ====================================================================== */

/* One constant piece and its running figures. */
typedef struct piece {
    double a, b, v, step; /* [a, b), value, step size */
    int last;             /* the final piece: also owns the sample at D */
    double band;          /* settling band half-width [N] */
    double dir;           /* sign of the step (0 for none) */
    /* running */
    size_t n;
    double sum_e2;
    double exc;    /* largest dir (F - v) */
    double settle; /* candidate settling time, NaN while out of the band */
    double tail;   /* largest |e| over the piece's last FES_CONTROL_TAIL_MS */
} piece;

struct fes_control {
    int ready; /* a set succeeded */
    fes_params p;
    fes_control_options o;
    fes_ref ref;           /* owned copy (arrays allocated here) */
    size_t n_pulses, n_samples;
    double *noise;         /* n_pulses pre-drawn samples, or NULL */
    double *queue;         /* delay line of d commands (the step's), or NULL */
    piece *pieces;
    size_t n_pieces;
    size_t cap_ref_t, cap_ref_v, cap_noise, cap_queue, cap_pieces;
    int recruit;

    /* state of the run */
    fes_sim sim;
    fes_ctl ctl;           /* the controller step (its PID in ctl.pid) */
    fes_nmpc *nmpc;        /* the NMPC law's state, kept across sets; or NULL */
    fes_params plant;      /* the simulated muscle: o.plant, or p */
    size_t k, j;           /* next pulse, next sample */
    size_t cursor;         /* knot cursor: times only increase */
    size_t pcur;           /* piece cursor */
    double alpha_now, current_now, alpha_last;
    double e_prev_abs;
    int status;            /* FES_CONTINUE while running, else the final code */
    /* accumulators */
    double sum_e2, iae;
    double a_sum, a2_sum, da2_sum, a_min, a_max;
    double i_sum, i_min, i_max, v_max, q_sum, q_max;
};

void fes_control_options_init(fes_control_options *o)
{
    memset(o, 0, sizeof *o);
    o->period_ms = 20.0;
    fes_pid_gains_table1(&o->gains);
    fes_pid_options_init(&o->pid);
    o->i_ident_ma = FES_CONTROL_I_IDENT_DEFAULT_MA;
    o->i_max_ma = FES_CONTROL_I_MAX_DEFAULT_MA;
    o->noise_sd_n = 0.0;
    o->noise_seed = 1;
    o->delay_pulses = 0;
    o->volts_per_ma = FES_NAN;
    o->pulse_width_us = FES_NAN;
    fes_ctl_actuation_init(&o->actuation);
    o->dt_max_ms = 0.0;
    o->sensor = NULL;
    o->sensor_ctx = NULL;
    o->controller = FES_CONTROL_LAW_PID;
    o->horizon = FES_NMPC_HORIZON_DEFAULT;
    o->w_rate = FES_NMPC_W_RATE_DEFAULT;
    o->w_effort = FES_NMPC_W_EFFORT_DEFAULT;
    o->has_plant = 0;
    o->settle_band_pct = FES_CONTROL_SETTLE_BAND_DEFAULT_PCT;
    o->angle = 0;
    o->angle_min_deg = 0.0;
}

void fes_control_nmpc_options(const fes_control_options *o, fes_nmpc_options *no)
{
    fes_nmpc_options_init(no);
    no->period_ms = o->period_ms;
    no->horizon = o->horizon;
    no->w_rate = o->w_rate;
    no->w_effort = o->w_effort;
    no->u_min = o->pid.alpha_min;
    no->u_max = o->pid.alpha_max;
    no->dt_max_ms = o->dt_max_ms;
    no->delay_pulses = o->delay_pulses; /* it plans around fes_ctl's delay line */
    /* it predicts the pulses fes_ctl_step makes: by width the fraction's
     * whole-us width at the fixed current, by current the pulse width */
    no->act = o->actuation;
    no->act.pulse_width_us = o->pulse_width_us;
    no->i_ident_ma = o->i_ident_ma;
    /* the sensor noise the session adds is what its filter should expect */
    no->est.meas_sd_n = fmax(no->est.meas_sd_n, o->noise_sd_n);
    /* the angle loop: the knee's model, the angle in degrees */
    no->angle = o->angle;
    if (o->angle)
        no->preview_ms = 0.0;
}

void fes_control_nmpc_defaults(const fes_control_options *o, size_t *horizon, double *w_rate)
{
    if (o->angle) {
        *horizon = fes_nmpc_angle_horizon(o->period_ms);
        *w_rate = FES_NMPC_ANGLE_W_RATE_DEFAULT;
    } else {
        *horizon = FES_NMPC_HORIZON_DEFAULT;
        *w_rate = FES_NMPC_W_RATE_DEFAULT;
    }
}

fes_control *fes_control_alloc(void) { return fes_calloc(1, sizeof(fes_control)); }

void fes_control_free(fes_control *c)
{
    if (!c)
        return;
    fes_free(c->ref.t_ms);
    fes_free(c->ref.v_n);
    fes_free(c->noise);
    fes_free(c->queue);
    fes_free(c->pieces);
    fes_nmpc_free(c->nmpc);
    fes_free(c);
}

static int bad_value(fes_error *err, const char *what, double v, const char *unit,
                     const char *rule)
{
    return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "%s %.9g%s%s: %s", what, v,
                         unit[0] ? " " : "", unit, rule);
}

static int check_options(const fes_params *p, const fes_control_options *o, fes_error *err)
{
    if (!(isfinite(o->period_ms) && o->period_ms > 0))
        return bad_value(err, "period", o->period_ms, "ms", "must be finite and > 0");
    if (o->period_ms > FES_LIMIT_PERIOD_MAX_MS)
        return bad_value(err, "period", o->period_ms, "ms", "is above the limit of 1e+06 ms");
    if (!(isfinite(o->i_ident_ma) && o->i_ident_ma > 0))
        return bad_value(err, "i_ident", o->i_ident_ma, "mA", "must be finite and > 0");
    if (!(isfinite(o->i_max_ma) && o->i_max_ma > 0))
        return bad_value(err, "i_max", o->i_max_ma, "mA", "must be finite and > 0");
    if (!(o->noise_sd_n >= 0 && o->noise_sd_n <= FES_NOISE_SIGMA_MAX))
        return bad_value(err, "noise sd", o->noise_sd_n, "N",
                         "must be finite, >= 0 and <= 1e+300 (a larger one overflows)");
    if (!isnan(o->volts_per_ma) && !(isfinite(o->volts_per_ma) && o->volts_per_ma > 0))
        return bad_value(err, "volts per mA", o->volts_per_ma, "V/mA",
                         "must be finite and > 0 (NaN for none)");
    if (!isnan(o->pulse_width_us) && !(isfinite(o->pulse_width_us) && o->pulse_width_us > 0))
        return bad_value(err, "pulse width", o->pulse_width_us, "us",
                         "must be finite and > 0 (NaN for none)");
    if (!(isfinite(o->settle_band_pct) && o->settle_band_pct > 0 && o->settle_band_pct <= 100))
        return bad_value(err, "settling band", o->settle_band_pct, "%",
                         "must be finite, > 0 and <= 100");
    if (o->angle) {
        if (!p->has_joint || (o->has_plant && !o->plant.has_joint))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "angle control needs a joint (a joint block) on the %s",
                                 !p->has_joint ? "model" : "plant");
        if (!isfinite(o->angle_min_deg))
            return bad_value(err, "minimum angle", o->angle_min_deg, "deg", "must be finite");
    }
    const char *why = NULL;
    fes_pid probe;
    if (fes_pid_init(&probe, &o->gains, &o->pid, &why) < 0)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "controller: %s", why);
    /* The largest current (actuate: alpha_max I_ident, or I_max through a
     * recruitment curve), and the voltage and charge it takes, must be
     * finite: an overflow would print "inf" into the pulse program. */
    double i_top = p->has_recruitment ? o->i_max_ma : o->pid.alpha_max * o->i_ident_ma;
    if (!isfinite(i_top))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "the largest current alpha_max x i_ident = %.9g x %.9g mA is not "
                             "finite",
                             o->pid.alpha_max, o->i_ident_ma);
    if (!isnan(o->volts_per_ma) && !isfinite(i_top * o->volts_per_ma))
        return bad_value(err, "volts per mA", o->volts_per_ma, "V/mA",
                         "the voltage of the largest current is not finite");
    if (!isnan(o->pulse_width_us) && !isfinite(i_top * o->pulse_width_us * 1e-3 *
                                               (double)FES_TRAIN_MAX_PULSES))
        return bad_value(err, "pulse width", o->pulse_width_us, "us",
                         "the charge of the largest current is not finite");
    return FES_OK;
}

/* The constant pieces of r (see fes_control_step): their count, and their
 * bounds, values and step sizes into out unless it is NULL. */
static size_t scan_pieces(const fes_ref *r, double band_pct, piece *out)
{
    size_t np = 0;
    double prev_b = FES_NAN, prev_v = FES_NAN;
    for (size_t i = 0; i + 1 < r->n; i++) {
        double a = r->t_ms[i], b = r->t_ms[i + 1], v = r->v_n[i];
        if (!(b > a) || r->v_n[i + 1] != v)
            continue; /* a step instant or a ramp */
        if (np > 0 && prev_b == a && prev_v == v) {
            /* Contiguous with an equal value: the same piece (this also
             * joins `80@500,80@500` into one 80 N piece). */
            prev_b = b;
            if (out)
                out[np - 1].b = b;
            continue;
        }
        if (out) {
            piece *pc = &out[np];
            memset(pc, 0, sizeof *pc);
            pc->a = a;
            pc->b = b;
            pc->v = v;
            /* F_ref(a-): the value before a step at a, the same value after
             * a ramp, and 0 at the start (the muscle is at rest). */
            double left = i == 0 ? 0.0 : r->t_ms[i - 1] == a ? r->v_n[i - 1] : v;
            pc->step = v - left;
            pc->last = b >= r->end_ms;
            pc->dir = pc->step > 0 ? 1.0 : pc->step < 0 ? -1.0 : 0.0;
            pc->band = band_pct / 100.0 * (pc->step != 0 ? fabs(pc->step) : v);
        }
        np++;
        prev_b = b;
        prev_v = v;
    }
    return np;
}

static int build_pieces(fes_control *c, double band_pct)
{
    size_t np = scan_pieces(&c->ref, band_pct, NULL);
    int rc;
    c->pieces = reserve(c->pieces, &c->cap_pieces, np ? np : 1, sizeof *c->pieces, &rc);
    if (rc < 0)
        return rc;
    c->n_pieces = scan_pieces(&c->ref, band_pct, c->pieces);
    /* The last piece owns the sample at D even when merged. */
    if (c->n_pieces > 0)
        c->pieces[c->n_pieces - 1].last = c->pieces[c->n_pieces - 1].b >= c->ref.end_ms;
    return FES_OK;
}

int fes_control_set(fes_control *c, const fes_params *p, const fes_ref *ref,
                    const fes_control_options *o, fes_error *err)
{
    fes_control_options defaults;
    if (!o) {
        fes_control_options_init(&defaults);
        o = &defaults;
    }
    c->ready = 0;
    int rc = fes_sim_init(&c->sim, p, o->dt_max_ms, err);
    if (rc < 0)
        return rc;
    if (o->has_plant) {
        /* the muscle simulated; p stays the controller's model */
        fes_error pe;
        if ((rc = fes_sim_init(&c->sim, &o->plant, o->dt_max_ms, &pe)) < 0)
            return fes_error_set(err, rc, NULL, 0, "plant: %s", pe.msg);
    }
    /* a current-driven muscle (Veltink) takes alpha x i_ident, as the
     * current the loop reports */
    if (isfinite(o->i_ident_ma) && o->i_ident_ma > 0)
        fes_sim_set_i_ident(&c->sim, o->i_ident_ma);
    if (o->controller != FES_CONTROL_LAW_PID && o->controller != FES_CONTROL_LAW_NMPC)
        return bad_value(err, "controller", (double)o->controller, "", "must be pid or nmpc");
    if ((rc = check_options(p, o, err)) < 0)
        return rc;
    fes_ctl_actuation act = o->actuation;
    act.pulse_width_us = o->pulse_width_us;
    if ((rc = fes_ctl_check_actuation(&act, p, err)) < 0 ||
        (rc = fes_ctl_check_current(&act, o->i_max_ma, err)) < 0)
        return rc;
    const fes_params *sim_p = o->has_plant ? &o->plant : p;
    if ((sim_p->has_width || p->has_width) && act.actuate == FES_ACTUATE_CURRENT &&
        isnan(act.pulse_width_us))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "the muscle's force depends on the pulse width: give one");
    if (!(ref->n >= 2 && ref->end_ms > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "the reference must last more than 0 ms");
    double D = ref->end_ms;
    double q = floor(D / FES_CONTROL_GRID_MS * (1.0 + GRID_RTOL) + GRID_RTOL);
    if (q + 1.0 > (double)FES_RUN_MAX_SAMPLES)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "a %.9g ms session has more than %u grid samples", D,
                             FES_RUN_MAX_SAMPLES);
    size_t n_samples = (size_t)q + 1;
    double t_last = q * FES_CONTROL_GRID_MS;
    /* Pulses k T < D (and not after the last sample, where they could not
     * change any output). */
    double lim = D * (1.0 - PULSE_RTOL);
    double count = ceil(lim / o->period_ms);
    if (count > (double)FES_TRAIN_MAX_PULSES)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%.9g pulses of %.9g ms: the limit is %u", count, o->period_ms,
                             FES_TRAIN_MAX_PULSES);
    size_t n_pulses = (size_t)count;
    while ((double)n_pulses * o->period_ms < lim)
        n_pulses++;
    while (n_pulses > 0 && !((double)(n_pulses - 1) * o->period_ms < lim &&
                             (double)(n_pulses - 1) * o->period_ms <= t_last))
        n_pulses--;
    if (o->delay_pulses > n_pulses)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "delay of %zu pulses: the session has only %zu", o->delay_pulses,
                             n_pulses);

    /* Allocate (or keep) the workspace. */
    c->ref.t_ms = reserve(c->ref.t_ms, &c->cap_ref_t, ref->n, sizeof *c->ref.t_ms, &rc);
    if (rc == FES_OK)
        c->ref.v_n = reserve(c->ref.v_n, &c->cap_ref_v, ref->n, sizeof *c->ref.v_n, &rc);
    if (rc == FES_OK && o->noise_sd_n > 0)
        c->noise = reserve(c->noise, &c->cap_noise, n_pulses, sizeof *c->noise, &rc);
    if (rc == FES_OK && o->delay_pulses > 0)
        c->queue = reserve(c->queue, &c->cap_queue, o->delay_pulses, sizeof *c->queue, &rc);
    if (rc < 0)
        return fes_error_set(err, rc, NULL, 0, "out of memory");
    if (o->noise_sd_n > 0) {
        /* Pre-drawn once: every start replays the same noise (common random
         * numbers, so tuning compares gains on the same measurements). */
        fes_noise *nz = fes_noise_alloc(o->noise_seed, o->noise_sd_n);
        if (!nz)
            return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        for (size_t k = 0; k < n_pulses; k++)
            c->noise[k] = fes_noise_draw(nz);
        fes_noise_free(nz);
    }
    memcpy(c->ref.t_ms, ref->t_ms, ref->n * sizeof(double));
    memcpy(c->ref.v_n, ref->v_n, ref->n * sizeof(double));
    c->ref.n = ref->n;
    c->ref.end_ms = ref->end_ms;
    if ((rc = build_pieces(c, o->settle_band_pct)) < 0)
        return fes_error_set(err, rc, NULL, 0, "out of memory");

    c->p = *p;
    c->o = *o;
    c->recruit = p->has_recruitment;
    c->n_pulses = n_pulses;
    c->n_samples = n_samples;
    c->plant = o->has_plant ? o->plant : *p;
    if (o->controller == FES_CONTROL_LAW_NMPC) {
        fes_nmpc_options no;
        fes_control_nmpc_options(o, &no);
        if (!c->nmpc && !(c->nmpc = fes_nmpc_alloc()))
            return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        if ((rc = fes_nmpc_set(c->nmpc, p, &c->ref, &no, err)) < 0)
            return rc;
        rc = fes_ctl_init(&c->ctl, &fes_ctl_nmpc_law, c->nmpc, p, o->i_ident_ma, o->i_max_ma,
                          o->delay_pulses, c->queue, err);
    } else {
        rc = fes_ctl_init_pid(&c->ctl, &o->gains, &o->pid, p, o->i_ident_ma, o->i_max_ma,
                              o->delay_pulses, c->queue, err);
    }
    if (rc < 0 || (rc = fes_ctl_set_actuation(&c->ctl, &act, err)) < 0)
        return rc;
    c->ready = 1;
    return fes_control_start(c);
}

int fes_control_set_gains(fes_control *c, const fes_pid_gains *g, fes_error *err)
{
    if (!c->ready)
        return FES_FAIL(FES_ESTATE);
    const char *why = NULL;
    fes_pid trial;
    if (fes_pid_init(&trial, g, &c->o.pid, &why) < 0)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "controller: %s", why);
    c->o.gains = *g;
    c->ctl.pid = trial;
    return fes_control_start(c);
}

int fes_control_start(fes_control *c)
{
    if (!c->ready)
        return FES_FAIL(FES_ESTATE);
    fes_sim_reset(&c->sim);
    fes_ctl_reset(&c->ctl);
    c->k = c->j = 0;
    c->cursor = 0;
    c->pcur = 0;
    c->alpha_now = c->current_now = c->alpha_last = 0.0;
    c->e_prev_abs = 0.0;
    c->status = FES_CONTINUE;
    c->sum_e2 = c->iae = 0.0;
    c->a_sum = c->a2_sum = c->da2_sum = 0.0;
    c->a_min = FES_INF;
    c->a_max = -FES_INF;
    c->i_sum = 0.0;
    c->i_min = FES_INF;
    c->i_max = -FES_INF;
    c->v_max = c->q_sum = c->q_max = 0.0;
    for (size_t s = 0; s < c->n_pieces; s++) {
        piece *pc = &c->pieces[s];
        pc->n = 0;
        pc->sum_e2 = 0.0;
        pc->exc = -FES_INF;
        pc->settle = 0.0;
        pc->tail = FES_NAN;
    }
    return FES_OK;
}

/* F_ref at t; times only increase during a run, so a cursor replaces the
 * binary search. */
static double ref_now(fes_control *c, double t) { return fes_ref_eval_at(&c->ref, &c->cursor, t); }

static int do_pulse(fes_control *c, fes_control_pulse *out)
{
    const fes_control_options *o = &c->o;
    size_t k = c->k;
    double t = (double)k * o->period_ms;
    int rc = fes_sim_advance(&c->sim, t);
    if (rc < 0)
        return rc;
    double force = fes_sim_force(&c->sim), theta = fes_sim_theta_deg(&c->sim);
    /* angle control: the PID sees y = -theta (more current, more extension) */
    double y = o->angle ? -theta : force;
    if (o->sensor && o->sensor(k, t, y, o->sensor_ctx, &y) < 0)
        return FES_FAIL(FES_EBADFUNC);
    /* The buffer outlives a session (set keeps the larger one), so whether
     * this session has noise is the option's, not the pointer's, to say. */
    if (o->noise_sd_n > 0)
        y += c->noise[k];
    double r = ref_now(c, t);
    fes_ctl_out u;
    const double r_ctl = o->angle ? -r : r;
    /* The step is timed only for a caller that reads the pulse (the tuning
     * path, fes_control_run, passes none and pays nothing). */
    struct timespec t0 = {0, 0}, t1 = {0, 0};
    if (out)
        timespec_get(&t0, TIME_UTC);
    fes_ctl_step(&c->ctl, t, y, r_ctl, &u); /* a fault is in u: zero current */
    if (o->angle && theta < o->angle_min_deg) {
        /* the hard stop: below the minimum angle no current, whatever the law */
        u.alpha = u.current_ma = u.scale = 0.0;
    }
    if (out)
        timespec_get(&t1, TIME_UTC);
    double dec_us =
        (double)(t1.tv_sec - t0.tv_sec) * 1e6 + (double)(t1.tv_nsec - t0.tv_nsec) * 1e-3;
    if (!(dec_us >= 0))
        dec_us = 0.0; /* C11's clock is the wall clock: a step back reads as 0 */
    double alpha = u.alpha, current = u.current_ma;
    /* The NMPC's model plays what was delivered (the fault latch or the
     * recruitment inverse may differ from what it planned). */
    if (c->o.controller == FES_CONTROL_LAW_NMPC)
        fes_nmpc_delivered_w(c->nmpc, u.scale, u.width_us);
    /* Another plant receives the calcium of the current through its own
     * recruitment curve (without one on either side, alpha itself). */
    double scale = o->has_plant && (c->plant.has_recruitment || c->recruit)
                       ? fes_ctl_scale_for(&c->plant, o->i_ident_ma, current)
                       : u.scale;
    if ((rc = fes_sim_pulse_w(&c->sim, scale, u.width_us)) < 0)
        return rc;

    double da = alpha - c->alpha_last;
    c->a_sum += alpha;
    c->a2_sum += alpha * alpha;
    c->da2_sum += da * da;
    c->a_min = fmin(c->a_min, alpha);
    c->a_max = fmax(c->a_max, alpha);
    c->i_sum += current;
    c->i_min = fmin(c->i_min, current);
    c->i_max = fmax(c->i_max, current);
    double volts = current * o->volts_per_ma; /* NaN without the factor */
    double charge = current * u.width_us * 1e-3; /* mA us = nC */
    c->v_max = fmax(c->v_max, volts);
    c->q_sum += charge;
    c->q_max = fmax(c->q_max, charge);
    c->alpha_last = c->alpha_now = alpha;
    c->current_now = current;
    c->k++;
    if (out) {
        out->k = k;
        out->t_ms = t;
        out->ref_n = r;
        out->force_n = force;
        out->measured_n = o->angle ? theta : y;
        out->error_n = o->angle ? r - theta : r - y;
        out->theta_deg = theta;
        out->alpha_cmd = u.alpha_cmd;
        out->alpha = alpha;
        out->current_ma = current;
        out->scale = u.scale;
        out->width_us = u.width_us;
        out->voltage_v = volts;
        out->charge_uc = charge;
        out->decision_us = dec_us;
        out->faulted = u.faulted;
    }
    return FES_OK;
}

/* Account sample (t, e) to the constant piece it belongs to, if any. */
static void piece_sample(fes_control *c, double t, double force, double e)
{
    while (c->pcur < c->n_pieces && !c->pieces[c->pcur].last && t >= c->pieces[c->pcur].b)
        c->pcur++;
    if (c->pcur >= c->n_pieces)
        return;
    piece *pc = &c->pieces[c->pcur];
    if (t < pc->a)
        return; /* on a ramp before the piece */
    pc->n++;
    pc->sum_e2 += e * e;
    if (t >= pc->b - FES_CONTROL_TAIL_MS - 1e-9 * pc->b)
        pc->tail = fmax(pc->tail, fabs(e));
    double x = pc->dir * (force - pc->v);
    if (x > pc->exc)
        pc->exc = x;
    if (fabs(force - pc->v) > pc->band)
        pc->settle = FES_NAN;
    else if (isnan(pc->settle))
        pc->settle = t - pc->a;
}

static void do_sample(fes_control *c, double t, fes_control_sample *out)
{
    double force = fes_sim_force(&c->sim), theta = fes_sim_theta_deg(&c->sim);
    double r = ref_now(c, t);
    /* angle control: the error and the steps in degrees */
    double y = c->o.angle ? theta : force;
    double e = r - y;
    c->sum_e2 += e * e;
    if (c->j > 0)
        c->iae += 0.5 * (fabs(e) + c->e_prev_abs) * FES_CONTROL_GRID_MS;
    c->e_prev_abs = fabs(e);
    piece_sample(c, t, y, e);
    c->j++;
    if (out) {
        out->t_ms = t;
        out->ref_n = r;
        out->force_n = force;
        out->alpha = c->alpha_now;
        out->current_ma = c->current_now;
        out->stim = fes_sim_stim(&c->sim);
        out->theta_deg = theta;
        out->omega_deg_s = fes_sim_omega_deg_s(&c->sim);
    }
}

int fes_control_next(fes_control *c, fes_control_event *ev)
{
    if (!c->ready)
        return FES_FAIL(FES_ESTATE);
    if (c->status != FES_CONTINUE)
        return c->status;
    int rc;
    if (c->j >= c->n_samples) {
        c->status = FES_OK;
        return FES_OK;
    }
    double ts = (double)c->j * FES_CONTROL_GRID_MS;
    if (c->k < c->n_pulses && (double)c->k * c->o.period_ms <= ts) {
        rc = do_pulse(c, ev ? &ev->pulse : NULL);
        if (ev)
            ev->kind = FES_CONTROL_EVENT_PULSE;
    } else {
        rc = fes_sim_advance(&c->sim, ts);
        if (rc >= 0)
            do_sample(c, ts, ev ? &ev->sample : NULL);
        if (ev)
            ev->kind = FES_CONTROL_EVENT_SAMPLE;
    }
    if (rc < 0) {
        c->status = rc;
        return rc;
    }
    return FES_CONTINUE;
}

int fes_control_run(fes_control *c)
{
    int rc = fes_control_start(c);
    if (rc < 0)
        return rc;
    while ((rc = fes_control_next(c, NULL)) == FES_CONTINUE) {
    }
    return rc;
}

int fes_control_get_metrics(const fes_control *c, fes_control_metrics *m)
{
    if (!c->ready)
        return FES_FAIL(FES_ESTATE);
    memset(m, 0, sizeof *m);
    size_t ns = c->j, np = c->k;
    m->n_samples = ns;
    m->n_pulses = np;
    m->duration_ms = c->ref.end_ms;
    m->mse = ns ? c->sum_e2 / (double)ns : FES_NAN;
    m->rmse = sqrt(m->mse);
    m->iae = c->iae;
    double inv = np ? 1.0 / (double)np : FES_NAN;
    m->alpha_min = np ? c->a_min : FES_NAN;
    m->alpha_max = np ? c->a_max : FES_NAN;
    m->alpha_mean = c->a_sum * inv;
    m->alpha2_mean = c->a2_sum * inv;
    m->dalpha2_mean = c->da2_sum * inv;
    m->current_min_ma = np ? c->i_min : FES_NAN;
    m->current_max_ma = np ? c->i_max : FES_NAN;
    m->current_mean_ma = c->i_sum * inv;
    int volts = !isnan(c->o.volts_per_ma), width = !isnan(c->o.pulse_width_us) ||
                                             c->o.actuation.actuate == FES_ACTUATE_WIDTH;
    m->voltage_max_v = volts && np ? c->v_max : FES_NAN;
    m->charge_mean_uc = width ? c->q_sum * inv : FES_NAN;
    m->charge_max_uc = width && np ? c->q_max : FES_NAN;
    m->charge_total_uc = width ? c->q_sum : FES_NAN;
    m->fault = fes_ctl_get_fault(&c->ctl);
    m->fault_pulse = fes_ctl_get_fault_pulse(&c->ctl);
    m->fault_t_ms = fes_ctl_get_fault_t_ms(&c->ctl);
    return FES_OK;
}

size_t fes_control_n_steps(const fes_control *c) { return c->ready ? c->n_pieces : 0; }

int fes_control_get_step(const fes_control *c, size_t i, fes_control_step *s)
{
    if (!c->ready)
        return FES_FAIL(FES_ESTATE);
    if (i >= c->n_pieces)
        return FES_FAIL(FES_EINVAL);
    const piece *pc = &c->pieces[i];
    s->t_ms = pc->a;
    s->end_ms = pc->b;
    s->ref_n = pc->v;
    s->step_n = pc->step;
    s->n_samples = pc->n;
    s->mse = pc->n ? pc->sum_e2 / (double)pc->n : FES_NAN;
    if (pc->step == 0 || pc->n == 0)
        s->overshoot_pct = FES_NAN;
    else
        s->overshoot_pct = 100.0 * fmax(pc->exc, 0.0) / fabs(pc->step);
    s->settle_ms = pc->n ? pc->settle : FES_NAN;
    s->max_abs_err_tail = pc->tail;
    return FES_OK;
}

size_t fes_control_n_pulses(const fes_control *c) { return c->ready ? c->n_pulses : 0; }

size_t fes_control_n_samples(const fes_control *c) { return c->ready ? c->n_samples : 0; }

const fes_pid *fes_control_get_pid(const fes_control *c) { return c->ready ? &c->ctl.pid : NULL; }

const fes_ctl *fes_control_get_ctl(const fes_control *c) { return c->ready ? &c->ctl : NULL; }
