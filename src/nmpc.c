/*
 * nmpc.c - pulse-by-pulse nonlinear model predictive control (see
 * fes/nmpc.h, docs/nmpc.md): the options, the controller's decision with
 * its estimator and its delay line, and the controller as a law of
 * fes/ctl.h. The model over a window is in nmpc_window.c, the bounded
 * Levenberg-Marquardt in nmpc_solve.c, the prediction and the open-loop
 * optimum in nmpc_open_loop.c.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/joint.h"

#include "fes/sim.h"
#include "fes_internal.h"
#include "nmpc_internal.h"

struct fes_nmpc {
    int ready;
    fes_params p;
    fes_nmpc_options o;
    const fes_ref *ref;
    fes_estimator est;
    double dt;       /* [ms] prediction step */
    fes_nmpc_work w;
    double *plan;    /* [cap_n] last decision's plan */
    double *pending; /* [delay] commands decided, not yet delivered (a ring) */
    size_t phead;    /* the one delivered at the next pulse */
    size_t plan_n;
    double plan_t;   /* [ms] time of its first pulse */
    double u_last;   /* scale delivered at the last pulse */
    double t_last;   /* [ms] time of the last decision (-inf before) */
    double lambda;   /* LM damping carried between decisions */
    fes_nmpc_stats stats;
    /* angle mode: the controller's copy of the muscle and knee, its output
     * disturbance, the knee's window, and the last pulse as delivered
     * (played at the next decision, so a late fes_nmpc_delivered_w can
     * still change it) */
    fes_sim ksim;
    double kd;       /* [deg] */
    fes_nmpc_knee knee;
    int kpend;
    double kp_scale, kp_width;
    double vzero;    /* Veltink: the scale of the threshold current, the box's
                        lower bound, delivered as no current (0: none) */
};

/* ---- options ---- */

void fes_nmpc_options_init(fes_nmpc_options *o)
{
    o->period_ms = 20.0;
    o->horizon = FES_NMPC_HORIZON_DEFAULT;
    o->u_min = 0.0;
    o->u_max = FES_PID_ALPHA_MAX_DEFAULT;
    o->w_effort = FES_NMPC_W_EFFORT_DEFAULT;
    o->w_rate = FES_NMPC_W_RATE_DEFAULT;
    o->max_iter = FES_NMPC_MAX_ITER_DEFAULT;
    o->tol_u = 1e-4;
    o->dt_max_ms = 0.0;
    o->delay_pulses = 0;
    fes_estimator_options_init(&o->est);
    fes_ctl_actuation_init(&o->act);
    o->i_ident_ma = FES_CONTROL_I_IDENT_DEFAULT_MA;
    o->angle = 0;
    o->preview_ms = FES_INF;
}

size_t fes_nmpc_angle_horizon(double period_ms)
{
    if (!(period_ms > 0) || !isfinite(period_ms))
        return FES_NMPC_HORIZON_DEFAULT;
    double n = ceil(FES_NMPC_ANGLE_HORIZON_MS / period_ms - 1e-9);
    return n < 1 ? 1 : n > FES_NMPC_HORIZON_MAX ? FES_NMPC_HORIZON_MAX : (size_t)n;
}

int fes_nmpc_bad(fes_error *err, const char *name, double v, const char *why)
{
    return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "nmpc %s = %.9g: %s", name, v, why);
}

int fes_nmpc_check_options(const fes_nmpc_options *o, int need_horizon, fes_error *err)
{
    if (!(isfinite(o->period_ms) && o->period_ms > 0))
        return fes_nmpc_bad(err, "period", o->period_ms, "must be finite and > 0 ms");
    if (need_horizon && (o->horizon < 1 || o->horizon > FES_NMPC_HORIZON_MAX))
        return fes_nmpc_bad(err, "horizon", (double)o->horizon, "must be 1 to 200 pulses");
    if (!(isfinite(o->u_min) && o->u_min >= 0))
        return fes_nmpc_bad(err, "lower bound", o->u_min, "must be finite and >= 0");
    if (!(isfinite(o->u_max) && o->u_max > o->u_min))
        return fes_nmpc_bad(err, "upper bound", o->u_max,
                            "must be finite and above the lower bound");
    if (!(isfinite(o->w_effort) && o->w_effort >= 0))
        return fes_nmpc_bad(err, "effort weight", o->w_effort, "must be finite and >= 0");
    if (!(isfinite(o->w_rate) && o->w_rate >= 0))
        return fes_nmpc_bad(err, "rate weight", o->w_rate, "must be finite and >= 0");
    if (o->max_iter < 1)
        return fes_nmpc_bad(err, "iterations", (double)o->max_iter, "must be >= 1");
    if (need_horizon && o->delay_pulses > FES_NMPC_HORIZON_MAX)
        return fes_nmpc_bad(err, "delay", (double)o->delay_pulses, "must be at most 200 pulses");
    if (!(isfinite(o->tol_u) && o->tol_u >= 0))
        return fes_nmpc_bad(err, "tolerance", o->tol_u, "must be finite and >= 0");
    if (!(o->preview_ms >= 0))
        return fes_nmpc_bad(err, "preview", o->preview_ms, "must be >= 0 ms");
    if (!(isfinite(o->i_ident_ma) && o->i_ident_ma > 0))
        return fes_nmpc_bad(err, "i_ident", o->i_ident_ma, "must be finite and > 0 mA");
    if (isnan(o->dt_max_ms) ||
        (o->dt_max_ms > 0 && !(isfinite(o->dt_max_ms) && o->dt_max_ms >= FES_SIM_DT_MIN_MS)))
        return fes_nmpc_bad(err, "step", o->dt_max_ms,
                            "must be <= 0 (default) or finite and >= 1e-4 ms");
    return FES_OK;
}

/* The actuation of o on p: by width the fixed current's scale and the
 * fractions of the width limits; by current the pulse width's fraction. */
int fes_nmpc_setup_actuation(const fes_params *p, const fes_nmpc_options *o, fes_nmpc_act *a,
                             fes_error *err)
{
    int rc = fes_ctl_check_actuation(&o->act, p, err);
    if (rc < 0)
        return rc;
    a->lo = o->u_min;
    a->hi = o->u_max;
    a->sfix = 1.0;
    a->qfix = 1.0;
    a->by_width = o->act.actuate == FES_ACTUATE_WIDTH;
    if (a->by_width) {
        const fes_ctl_actuation *c = &o->act;
        a->sfix = fes_ctl_scale_for(p, o->i_ident_ma, c->current_ma);
        a->lo = fmax(a->lo, fes_width_fraction(&p->width, c->width_min_us));
        a->hi = fmin(a->hi, fes_width_fraction(&p->width, c->width_max_us));
        if (!(a->hi > a->lo))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "nmpc widths %.9g to %.9g us: their fractions of the width "
                                 "curve leave nothing between the bounds %.9g and %.9g",
                                 c->width_min_us, c->width_max_us, o->u_min, o->u_max);
    } else if (p->has_width) {
        if (isnan(o->act.pulse_width_us))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "nmpc: the model's force depends on the pulse width: give one");
        a->qfix = fes_width_fraction(&p->width, o->act.pulse_width_us);
    }
    return FES_OK;
}

void fes_nmpc_work_actuation(fes_nmpc_work *w, const fes_nmpc_act *a)
{
    w->by_width = a->by_width;
    w->qfix = a->qfix;
    w->sfix = a->sfix;
}

/* ---- the controller ---- */

fes_nmpc *fes_nmpc_alloc(void)
{
    return fes_calloc(1, sizeof(fes_nmpc));
}

void fes_nmpc_free(fes_nmpc *m)
{
    if (!m)
        return;
    fes_nmpc_work_free(&m->w);
    fes_nmpc_knee_free(&m->knee);
    fes_free(m->plan);
    fes_free(m->pending);
    fes_free(m);
}

double fes_nmpc_dt_for(const fes_params *p, double dt_max_ms)
{
    return dt_max_ms > 0 ? dt_max_ms : fes_sim_default_dt(p);
}

int fes_nmpc_set(fes_nmpc *m, const fes_params *p, const fes_ref *ref, const fes_nmpc_options *o,
                 fes_error *err)
{
    fes_nmpc_options def;
    if (!o) {
        fes_nmpc_options_init(&def);
        o = &def;
    }
    m->ready = 0;
    int rc;
    if ((rc = fes_nmpc_check_options(o, 1, err)) < 0)
        return rc;
    if (!ref || ref->n == 0 || !(ref->end_ms > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "nmpc reference: must have a positive duration");
    if (o->angle) {
        /* the knee's own copy of the model is the estimate */
        if (!p->has_joint)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "nmpc on the angle: the model has no joint (give it one, "
                                 "e.g. the knee)");
        if ((rc = fes_sim_init(&m->ksim, p, o->dt_max_ms, err)) < 0)
            return rc;
        fes_sim_set_i_ident(&m->ksim, o->i_ident_ma);
    } else if ((rc = fes_estimator_init(&m->est, p, &o->est, err)) < 0) {
        return rc;
    }
    fes_nmpc_act act;
    if ((rc = fes_nmpc_setup_actuation(p, o, &act, err)) < 0)
        return rc;
    double vzero = 0.0;
    if (o->angle && p->family == FES_FAMILY_VELTINK && !act.by_width) {
        /* Veltink's input is flat below I_th and above I_sat: a plan there
         * has no gradient. The box is the currents between them (where the
         * input is linear), and its threshold end goes out as no current,
         * which the model plays the same */
        const double lo = p->veltink.I_th_ma / o->i_ident_ma,
                     hi = p->veltink.I_sat_ma / o->i_ident_ma;
        if (lo > act.lo) {
            act.lo = vzero = lo;
        }
        act.hi = fmin(act.hi, hi);
        if (!(act.hi > act.lo))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "nmpc on the angle: the scales %.9g to %.9g leave nothing of "
                                 "Veltink's recruitment (%.9g to %.9g mA at i_ident %.9g mA)",
                                 o->u_min, o->u_max, p->veltink.I_th_ma, p->veltink.I_sat_ma,
                                 o->i_ident_ma);
    }
    double dt = fes_nmpc_dt_for(p, o->dt_max_ms);
    if (!o->angle && dt > 2.5 * p->tau1_ms)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "nmpc step %.9g ms: unstable for tau1 = %.9g ms", dt, p->tau1_ms);
    fes_gsl_quiet();
    size_t cap_n = o->horizon + o->delay_pulses;
    size_t cap_m = (size_t)ceil((double)cap_n * o->period_ms / FES_CONTROL_GRID_MS) + 2;
    fes_nmpc_work_free(&m->w);
    fes_nmpc_knee_free(&m->knee);
    fes_free(m->plan);
    fes_free(m->pending);
    m->plan = m->pending = NULL;
    if ((rc = fes_nmpc_work_alloc(&m->w, cap_n, cap_m, 0)) < 0)
        return fes_error_set(err, rc, NULL, 0, "out of memory");
    if (o->angle && (rc = fes_nmpc_knee_alloc(&m->knee, cap_n, cap_m)) < 0) {
        fes_nmpc_work_free(&m->w);
        return fes_error_set(err, rc, NULL, 0, "out of memory");
    }
    if (!(m->plan = fes_calloc(cap_n, sizeof(double))) ||
        (o->delay_pulses && !(m->pending = fes_calloc(o->delay_pulses, sizeof(double))))) {
        fes_nmpc_work_free(&m->w);
        fes_nmpc_knee_free(&m->knee);
        fes_free(m->plan);
        m->plan = NULL;
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    }
    fes_nmpc_work_actuation(&m->w, &act);
    m->p = *p;
    m->o = *o;
    if (o->angle) {
        m->w.knee = &m->knee;
        m->knee.width_us = m->o.act.pulse_width_us;
        m->knee.act = &m->o.act;
        m->knee.wc = &m->p.width;
        m->knee.u_hi = act.hi;
    }
    m->o.u_min = act.lo; /* by width, the fractions of the width limits */
    m->o.u_max = act.hi;
    m->ref = ref;
    m->dt = dt;
    m->vzero = vzero;
    m->ready = 1;
    return fes_nmpc_reset(m);
}

int fes_nmpc_reset(fes_nmpc *m)
{
    if (!m->ready)
        return FES_FAIL(FES_ESTATE);
    if (m->o.angle)
        fes_sim_reset(&m->ksim);
    else
        fes_estimator_reset(&m->est);
    m->kd = 0.0;
    m->kpend = 0;
    m->kp_scale = 0.0;
    m->kp_width = FES_NAN;
    m->plan_n = 0;
    m->plan_t = 0.0;
    m->u_last = 0.0;
    m->t_last = -FES_INF;
    m->lambda = 1e-3;
    if (m->pending)
        memset(m->pending, 0, m->o.delay_pulses * sizeof(double));
    m->phead = 0;
    memset(&m->stats, 0, sizeof m->stats);
    return FES_OK;
}

/* The pulse that scale u stands for: its calcium scale and width [us]
 * (NaN without a width block and by current on one without: ignored). */
static void pulse_of(const fes_nmpc *m, double u, double *scale, double *width_us)
{
    if (m->w.by_width) {
        *scale = m->w.sfix;
        *width_us = fes_ctl_width_for(&m->p.width, &m->o.act, u);
    } else {
        *scale = u;
        *width_us = m->o.act.pulse_width_us;
    }
}

/* Angle mode: the controller's knee plays the last pulse as delivered,
 * advances to t_ms on the 1 ms grid (the stops of fes_control's plant, so
 * the same model gives the same bits), and the measured angle, -measured
 * [deg], moves the output disturbance. */
static int knee_estimate(fes_nmpc *m, double t_ms, double measured)
{
    fes_sim *s = &m->ksim;
    if (m->kpend) {
        m->kpend = 0;
        if (fes_sim_pulse_w(s, m->kp_scale, m->kp_width) < 0)
            return FES_FAIL(FES_EINVAL);
    }
    for (double j = floor(s->t_ms / FES_CONTROL_GRID_MS + T_EPS) + 1.0;
         j * FES_CONTROL_GRID_MS < t_ms - T_EPS; j++)
        if (fes_sim_advance(s, j * FES_CONTROL_GRID_MS) < 0)
            return FES_FAIL(FES_ERANGE);
    if (fes_sim_advance(s, t_ms) < 0)
        return FES_FAIL(FES_ERANGE);
    if (isfinite(measured)) {
        /* the innovation moves the knee's angle and rate towards the
         * plant's (so the plan sees, and damps, a swing the model does not
         * make) and integrates into the disturbance (so a steady mismatch
         * leaves no offset); 0 when the plant is the model */
        const double r = -measured - fes_sim_theta_deg(s) - m->kd;
        s->theta_rad += FES_NMPC_ANGLE_GAIN_THETA * r * FES_RAD_PER_DEG;
        s->omega_rad_s += FES_NMPC_ANGLE_GAIN_OMEGA / (m->o.period_ms * 1e-3) * r *
                          FES_RAD_PER_DEG;
        m->kd += FES_NMPC_ANGLE_D_GAIN * r;
    }
    return FES_OK;
}

int fes_nmpc_decide(fes_nmpc *m, double t_ms, double measured_n, double *u)
{
    if (!m->ready)
        return FES_FAIL(FES_ESTATE);
    const fes_nmpc_options *o = &m->o;
    if (!isfinite(t_ms) || !(t_ms > m->t_last) ||
        t_ms < (o->angle ? m->ksim.t_ms : m->est.t_ms))
        return FES_FAIL(FES_EINVAL);
    *u = o->u_min;
    int rc = o->angle ? knee_estimate(m, t_ms, measured_n) : fes_estimator_advance(&m->est, t_ms);
    if (rc < 0)
        return rc;
    if (!o->angle && isfinite(measured_n))
        fes_estimator_update(&m->est, measured_n);

    fes_nmpc_work *w = &m->w;
    const double T = o->period_ms, D = m->ref->end_ms;
    const size_t dl = o->delay_pulses, span = o->horizon + dl;
    size_t n = 0;
    while (n < span && (n == 0 || t_ms + (double)n * T < D - T_EPS)) {
        w->tp[n] = t_ms + (double)n * T;
        n++;
    }
    double t_end = fmin(t_ms + (double)span * T, D);
    size_t mm = 0;
    double j0 = floor(t_ms / FES_CONTROL_GRID_MS + T_EPS) + 1.0;
    for (double j = j0; mm < w->cap_m; j++) {
        double tj = j * FES_CONTROL_GRID_MS;
        if (tj > t_end + T_EPS)
            break;
        w->tg[mm] = tj;
        w->rg[mm] = fes_ref_eval(m->ref, fmin(tj, t_ms + o->preview_ms));
        mm++;
    }
    w->n = n;
    w->m = mm;
    w->u_prev = m->u_last;

    /* Warm start: the last plan shifted by the pulses elapsed since it was
     * made, its last scale repeated. */
    size_t shift = m->plan_n ? (size_t)floor((t_ms - m->plan_t) / T + 0.5) : 0;
    double first = fes_nmpc_clampu(o, 1.0);
    for (size_t a = 0; a < n; a++) {
        double v = first;
        if (m->plan_n) {
            size_t s = a + shift;
            v = m->plan[s < m->plan_n ? s : m->plan_n - 1];
        }
        w->u[a] = fes_nmpc_clampu(o, v);
    }
    /* With a delay of d pulses, the next d pulses are what was commanded
     * d pulses ago: fixed in the plan, the first one delivered now. */
    w->n_pin = dl < n ? dl : n;
    for (size_t a = 0; a < w->n_pin; a++)
        w->u[a] = m->pending[(m->phead + a) % dl];

    if (o->angle) {
        m->knee.start = m->ksim;
        m->knee.d = m->kd;
    }
    fes_nmpc_start st = {.t = t_ms, .E = m->est.E, .c = m->est.cn, .F = m->est.z[FES_EST_F],
                .A = m->est.z[FES_EST_A], .tau1 = m->est.z[FES_EST_TAU1],
                .Km = m->est.z[FES_EST_KM], .t_prev = m->est.t_prev_ms,
                .d = m->est.z[FES_EST_D], .wf = m->est.wf, .npulses = m->est.n_pulses};
    size_t ev = 0;
    double cost = 0.0;
    if (mm > 0) {
        rc = fes_nmpc_solve(w, &m->p, &st, o, m->dt, o->max_iter, &m->lambda, &ev, &cost);
    } else {
        rc = FES_OK;
    }
    m->stats.decisions++;
    m->stats.evaluations += ev;
    if (rc == FES_MAXITER)
        m->stats.capped++;
    m->stats.last_cost = cost;
    double now = dl ? m->pending[m->phead] : o->u_min; /* delivered at t_ms */
    double cmd = o->u_min;                                /* for pulse k + d */
    if (rc >= 0) {
        memcpy(m->plan, w->u, n * sizeof(double));
        m->plan_n = n;
        m->plan_t = t_ms;
        if (dl < n)
            cmd = fes_nmpc_clampu(o, w->u[dl]);
        if (!dl)
            now = cmd;
    }
    if (m->vzero > 0 && cmd <= m->vzero) {
        cmd = 0.0; /* Veltink's threshold: no current */
        if (!dl)
            now = cmd;
    }
    if (dl) {
        m->pending[m->phead] = cmd;
        m->phead = (m->phead + 1) % dl;
    }
    /* the estimator plays the pulse as fes_ctl_step makes it (by width, the
     * whole-us width), and the rate penalty starts from what it delivers */
    double sc, wd;
    pulse_of(m, now, &sc, &wd);
    int prc = FES_OK;
    if (o->angle) {
        m->kpend = 1;
        m->kp_scale = sc;
        m->kp_width = wd;
    } else {
        prc = fes_estimator_pulse_w(&m->est, sc, wd);
    }
    m->u_last = w->by_width ? fes_width_fraction(&m->p.width, wd) : fmax(now, m->vzero);
    m->t_last = t_ms;
    *u = cmd;
    return prc < 0 ? prc : rc;
}

int fes_nmpc_delivered(fes_nmpc *m, double u)
{
    if (!m->ready)
        return FES_FAIL(FES_ESTATE);
    if (m->o.angle) {
        if (!(u >= 0) || !isfinite(u) || !m->kpend)
            return FES_FAIL(FES_EINVAL);
        return fes_nmpc_delivered_w(m, u, m->w.by_width && !(u > 0) ? m->o.act.width_min_us
                                                                    : m->kp_width);
    }
    if (m->w.by_width) {
        /* u is the calcium scale; no current is fes_ctl_step's fault, whose
         * width is the smallest */
        if (!(u > 0))
            return fes_nmpc_delivered_w(m, u, m->o.act.width_min_us);
        int rc = fes_estimator_rescale_last(&m->est, u);
        return rc < 0 ? rc : FES_OK;
    }
    int rc = fes_estimator_rescale_last(&m->est, u);
    if (rc < 0)
        return rc;
    m->u_last = u;
    return FES_OK;
}

int fes_nmpc_delivered_w(fes_nmpc *m, double scale, double width_us)
{
    if (!m->ready)
        return FES_FAIL(FES_ESTATE);
    if (m->o.angle) {
        if (!(scale >= 0) || !isfinite(scale) || !m->kpend ||
            (m->p.has_width && !(width_us >= 0 && isfinite(width_us))))
            return FES_FAIL(FES_EINVAL);
        m->kp_scale = scale;
        m->kp_width = width_us;
    } else {
        int rc = fes_estimator_rescale_last_w(&m->est, scale, width_us);
        if (rc < 0)
            return rc;
    }
    m->u_last = m->w.by_width ? fes_width_fraction(&m->p.width, width_us) : fmax(scale, m->vzero);
    return FES_OK;
}

const fes_estimator *fes_nmpc_get_estimator(const fes_nmpc *m)
{
    return m->ready && !m->o.angle ? &m->est : NULL;
}

const fes_sim *fes_nmpc_get_knee(const fes_nmpc *m, double *d_deg)
{
    if (!m->ready || !m->o.angle)
        return NULL;
    if (d_deg)
        *d_deg = m->kd;
    return &m->ksim;
}

size_t fes_nmpc_get_plan(const fes_nmpc *m, double *u, size_t cap)
{
    size_t n = m->plan_n < cap ? m->plan_n : cap;
    if (n)
        memcpy(u, m->plan, n * sizeof(double));
    return m->plan_n;
}

void fes_nmpc_get_stats(const fes_nmpc *m, fes_nmpc_stats *s)
{
    *s = m->stats;
}

/* ---- the controller as a law of fes/ctl.h ---- */

static void law_reset(void *self)
{
    fes_nmpc_reset(self);
}

static int law_step(void *self, double t_ms, double measured_n, double ref_n, double *alpha)
{
    (void)ref_n;
    int rc = fes_nmpc_decide(self, t_ms, measured_n, alpha);
    return rc < 0 ? rc : FES_OK;
}

const fes_ctl_law fes_ctl_nmpc_law = {"nmpc", law_reset, law_step, NULL};
