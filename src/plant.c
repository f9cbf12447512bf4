/*
 * plant.c - the device side of a real-time session (fes/plant.h): the
 * opening's checks of both sides, the pending-pulse queue with its late
 * and drop rules, the pulse checks, the sensor's delay, noise and loss. No
 * I/O; docs/realtime.md has the timing rules.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fes/control.h"
#include "fes/ctl.h"
#include "fes/noise.h"
#include "fes/plant.h"
#include "fes/session.h"
#include "fes_internal.h"

/* A message of a stop, and the reply of a protocol error [bytes]. */
#define MSG_MAX (FES_PROTO_LINE_MAX + 256)

struct fes_plant {
    int ready; /* fes_plant_set succeeded */
    fes_params p;
    fes_plant_options o;
    fes_sim sim;
    double ts_ms; /* sample period */
    fes_noise *noise, *drops;
    /* the session's configuration (from the controller) */
    int configured;
    double period_ms, ctl_i_max_ma, volts_per_ma;
    int widths;                        /* the config named widths: every pulse has one */
    double ctl_w_min_us, ctl_w_max_us; /* [us] the controller's width limits */
    int angle;                         /* the config asked for the angle lines */
    double late_max_ms;                /* resolved */
    /* model time */
    size_t grid; /* next 1 ms grid point to stop at */
    /* commands */
    fes_proto_msg pending[FES_PLANT_PENDING_MAX];
    size_t np;
    fes_proto_order order;
    double last_fire_t; /* [ms] stated time of the last trigger-1 command */
    int any_fire;
    uint64_t fired_k;   /* the simulated stimulator's pulses, numbered */
    /* the tick */
    uint64_t j;
    double t;
    /* samples waiting for the sensor delay: a ring (with the angle, a lost
     * force sample keeps its place: its angle line still goes) */
    double *q_t, *q_v, *q_a;
    uint64_t *q_seq;
    unsigned char *q_lost;
    size_t q_cap, q_head, q_n;
    int q_force_done;     /* the head's force line was given (its angle is next) */
    fes_proto_kind given; /* the kind of the line fes_plant_next_force gave last */
    /* the log */
    fes_plant_log_fn log;
    void *log_ctx;
    fes_plant_stats st;
    /* how it ended */
    fes_plant_end end;
    int signo;
    char msg[MSG_MAX];
    char reply[MSG_MAX];
};

/* ---- names and options ---- */

static const char *const status_names[] = {"on_time",   "late",      "dropped", "zero",
                                           "cancelled", "duplicate", "old"};

const char *fes_plant_status_name(int status)
{
    return status >= 0 && status < (int)(sizeof status_names / sizeof status_names[0])
               ? status_names[status]
               : "?";
}

static const char *const end_names[] = {"running",         "stop",  "protocol",
                                        "controller_error", "controller_lost", "model",
                                        "clock",           "signal"};

const char *fes_plant_end_name(int end)
{
    return end >= 0 && end < (int)(sizeof end_names / sizeof end_names[0]) ? end_names[end] : "?";
}

void fes_plant_options_init(fes_plant_options *o)
{
    memset(o, 0, sizeof *o);
    o->dt_ms = 0.0;
    o->rate_hz = 1000.0;
    o->speed = 1.0;
    o->i_ident_ma = FES_CONTROL_I_IDENT_DEFAULT_MA;
    o->i_max_ma = FES_CONTROL_I_MAX_DEFAULT_MA;
    o->pulse_width_us = 500.0;
    o->width_min_us = FES_CTL_WIDTH_MIN_DEFAULT_US;
    o->width_max_us = FES_CTL_WIDTH_MAX_DEFAULT_US;
    o->charge_max_uc = FES_SESSION_CHARGE_MAX_DEFAULT_UC;
    o->seed = 1;
    o->late_max_ms = FES_NAN;
}

static const char *const field_names[FES_PLANT_OPT_COUNT] = {
    "rate_hz", "i_max_ma", "width_min_us", "width_max_us", "loss", "delay_ms"};

static int bad(fes_error *err, const char *fmt, ...) FES_PRINTF(2, 3);

static int bad(fes_error *err, const char *fmt, ...)
{
    char buf[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    fes_error_clear(err); /* no file: no source left from an earlier use */
    return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "%s", buf);
}

/* A whole number of us in 1 to the protocol's largest width. */
static int whole_width(double w)
{
    return w >= 1 && w <= FES_PROTO_WIDTH_MAX_US && w == floor(w);
}

int fes_plant_options_check(const fes_plant_options *o,
                            const char *const names[FES_PLANT_OPT_COUNT], fes_error *err)
{
    const char *const *n = names ? names : field_names;
    if (!(isfinite(o->rate_hz) && o->rate_hz > 0))
        return bad(err, "%s: %.9g must be finite and > 0 Hz", n[FES_PLANT_OPT_RATE], o->rate_hz);
    if (o->rate_hz > FES_PROTO_RATE_MAX_HZ)
        return bad(err, "%s is above the protocol's %g", n[FES_PLANT_OPT_RATE],
                   FES_PROTO_RATE_MAX_HZ);
    if (!(isfinite(o->i_max_ma) && o->i_max_ma > 0))
        return bad(err, "%s: %.9g must be finite and > 0 mA", n[FES_PLANT_OPT_I_MAX], o->i_max_ma);
    if (o->i_max_ma > FES_PROTO_CURRENT_MAX_MA)
        return bad(err, "%s is above the protocol's %g", n[FES_PLANT_OPT_I_MAX],
                   FES_PROTO_CURRENT_MAX_MA);
    if (!whole_width(o->width_min_us) || !whole_width(o->width_max_us)) {
        int lo = !whole_width(o->width_min_us);
        return bad(err, "%s: %.9g is not a whole number of us in 1-%u",
                   n[lo ? FES_PLANT_OPT_WIDTH_MIN : FES_PLANT_OPT_WIDTH_MAX],
                   lo ? o->width_min_us : o->width_max_us, FES_PROTO_WIDTH_MAX_US);
    }
    if (o->width_min_us > o->width_max_us)
        return bad(err, "%s %.0f us is above %s %.0f us", n[FES_PLANT_OPT_WIDTH_MIN],
                   o->width_min_us, n[FES_PLANT_OPT_WIDTH_MAX], o->width_max_us);
    if (!(o->loss >= 0 && o->loss < 1))
        return bad(err, "%s: %g must be below 1", n[FES_PLANT_OPT_LOSS], o->loss);
    if (!(isfinite(o->delay_ms) && o->delay_ms >= 0))
        return bad(err, "%s: %.9g must be finite and >= 0 ms", n[FES_PLANT_OPT_DELAY],
                   o->delay_ms);
    if (o->delay_ms / (1000.0 / o->rate_hz) > 1e6)
        return bad(err, "%s: %g ms is more than a million samples", n[FES_PLANT_OPT_DELAY],
                   o->delay_ms);
    if (!(isfinite(o->speed) && o->speed > 0 && o->speed <= FES_PROTO_SPEED_MAX))
        return bad(err, "speed %.9g: must be finite, > 0 and at most %g", o->speed,
                   FES_PROTO_SPEED_MAX);
    if (!(isfinite(o->i_ident_ma) && o->i_ident_ma > 0))
        return bad(err, "i_ident %.9g mA: must be finite and > 0", o->i_ident_ma);
    if (!(isfinite(o->pulse_width_us) && o->pulse_width_us >= 0))
        return bad(err, "pulse width %.9g us: must be finite and >= 0", o->pulse_width_us);
    if (!(isfinite(o->charge_max_uc) && o->charge_max_uc > 0))
        return bad(err, "charge limit %.9g uC: must be finite and > 0", o->charge_max_uc);
    if (!(isfinite(o->noise_sd_n) && o->noise_sd_n >= 0))
        return bad(err, "noise %.9g N: must be finite and >= 0", o->noise_sd_n);
    if (!isnan(o->late_max_ms) && !(isfinite(o->late_max_ms) && o->late_max_ms >= 0))
        return bad(err, "late limit %.9g ms: must be finite and >= 0 (NaN: the period)",
                   o->late_max_ms);
    if (isnan(o->dt_ms) || (o->dt_ms > 0 && !isfinite(o->dt_ms)))
        return bad(err, "step %.9g ms: must be <= 0 (default) or finite", o->dt_ms);
    return FES_OK;
}

/* ---- life cycle ---- */

fes_plant *fes_plant_alloc(void) { return fes_calloc(1, sizeof(fes_plant)); }

static void release(fes_plant *pl)
{
    fes_noise_free(pl->noise);
    fes_noise_free(pl->drops);
    fes_free(pl->q_t);
    fes_free(pl->q_v);
    fes_free(pl->q_a);
    fes_free(pl->q_seq);
    fes_free(pl->q_lost);
    pl->noise = pl->drops = NULL;
    pl->q_t = pl->q_v = pl->q_a = NULL;
    pl->q_seq = NULL;
    pl->q_lost = NULL;
}

void fes_plant_free(fes_plant *pl)
{
    if (!pl)
        return;
    release(pl);
    fes_free(pl);
}

int fes_plant_set(fes_plant *pl, const fes_params *p, const fes_plant_options *o, fes_error *err)
{
    release(pl);
    fes_plant_log_fn log = pl->log;
    void *log_ctx = pl->log_ctx;
    memset(pl, 0, sizeof *pl);
    pl->log = log;
    pl->log_ctx = log_ctx;
    int rc = fes_plant_options_check(o, NULL, err);
    if (rc < 0)
        return rc;
    if ((rc = fes_sim_init(&pl->sim, p, o->dt_ms, err)) < 0)
        return rc;
    pl->p = *p;
    pl->o = *o;
    pl->ts_ms = 1000.0 / o->rate_hz;
    pl->late_max_ms = o->late_max_ms;
    /* Everything the session needs is allocated before it starts. */
    pl->q_cap = (size_t)ceil(o->delay_ms / pl->ts_ms) + 2;
    pl->q_t = fes_calloc(pl->q_cap, sizeof(double));
    pl->q_v = fes_calloc(pl->q_cap, sizeof(double));
    pl->q_a = fes_calloc(pl->q_cap, sizeof(double));
    pl->q_seq = fes_calloc(pl->q_cap, sizeof(uint64_t));
    pl->q_lost = fes_calloc(pl->q_cap, 1);
    if (o->noise_sd_n > 0)
        pl->noise = fes_noise_alloc(o->seed, o->noise_sd_n);
    if (o->loss > 0)
        pl->drops = fes_noise_alloc(o->seed ^ 0x9e3779b97f4a7c15ull, 0.0);
    if (!pl->q_t || !pl->q_v || !pl->q_a || !pl->q_seq || !pl->q_lost ||
        (o->noise_sd_n > 0 && !pl->noise) ||
        (o->loss > 0 && !pl->drops)) {
        release(pl);
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    }
    fes_proto_order_init(&pl->order);
    pl->ready = 1;
    return FES_OK;
}

void fes_plant_set_log(fes_plant *pl, fes_plant_log_fn fn, void *ctx)
{
    pl->log = fn;
    pl->log_ctx = ctx;
}

/* ---- the opening ---- */

int fes_plant_configure(fes_plant *pl, const fes_proto_msg *config, fes_proto_msg *ready,
                        fes_error *err)
{
    if (!pl->ready || config->kind != FES_PROTO_CONFIG)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "expected config");
    const fes_plant_options *o = &pl->o;
    const double wlo = config->u.config.width_min_us, whi = config->u.config.width_max_us;
    if (config->u.config.speed != o->speed)
        return bad(err, "speed %.9g differs from this plant's %.9g", config->u.config.speed,
                   o->speed);
    if (config->u.config.i_max_ma > o->i_max_ma)
        return bad(err, "current limit %.9g mA is above this device's %.9g mA",
                   config->u.config.i_max_ma, o->i_max_ma);
    if (whi > 0 && o->external_pulses)
        return bad(err, "widths over this link: its pulses go to the simulated stimulator");
    if (whi > 0 && !pl->p.has_width)
        return bad(err, "widths for a model whose force does not depend on the width "
                        "(no width block)");
    if (config->u.config.angle && !pl->p.has_joint)
        return bad(err, "the angle of a model without a joint (no joint block): nothing moves");
    if (whi > 0 && (wlo < o->width_min_us || whi > o->width_max_us))
        return bad(err, "widths %.0f to %.0f us are outside this device's %.0f to %.0f us", wlo,
                   whi, o->width_min_us, o->width_max_us);
    /* the largest pulse the controller may send: its limit for the largest
     * width this side plays */
    const double i = config->u.config.i_max_ma, w = whi > 0 ? whi : o->pulse_width_us;
    if (i * w / 1000.0 > o->charge_max_uc * (1 + 1e-12))
        return bad(err, "current limit %.9g mA for %.9g us is %.9g uC per phase, above this "
                        "device's %.9g uC",
                   i, w, i * w / 1000.0, o->charge_max_uc);
    pl->configured = 1;
    pl->period_ms = config->u.config.period_ms;
    pl->ctl_i_max_ma = config->u.config.i_max_ma;
    pl->volts_per_ma = config->u.config.volts_per_ma;
    pl->widths = whi > 0;
    pl->ctl_w_min_us = wlo;
    pl->ctl_w_max_us = whi;
    pl->angle = config->u.config.angle != 0;
    if (isnan(pl->late_max_ms))
        pl->late_max_ms = pl->period_ms;
    memset(ready, 0, sizeof *ready);
    ready->kind = FES_PROTO_READY;
    ready->u.ready.rate_hz = o->rate_hz;
    ready->u.ready.i_max_ma = o->i_max_ma;
    if (pl->widths) {
        /* the answer that says this side plays the widths */
        ready->u.ready.width_min_us = o->width_min_us;
        ready->u.ready.width_max_us = o->width_max_us;
    }
    /* the answer that says this side streams the angle: only when asked */
    ready->u.ready.angle = pl->angle;
    return FES_OK;
}

int fes_plant_check_ready(const fes_proto_msg *config, const fes_proto_msg *ready,
                          const char *what_min, const char *what_max, fes_error *err)
{
    if (config->kind != FES_PROTO_CONFIG || ready->kind != FES_PROTO_READY)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "expected a config and a ready");
    const int widths = config->u.config.width_max_us > 0;
    const double lo = ready->u.ready.width_min_us, hi = ready->u.ready.width_max_us;
    const double clo = config->u.config.width_min_us, chi = config->u.config.width_max_us;
    /* A plant that plays the widths says so, with its limits: one that
     * answers without them (a bridge that skipped the config's last fields)
     * would play widths of its own. */
    if (widths && hi == 0)
        return bad(err, "its ready names no widths: it would not play the widths sent");
    if (!widths && hi > 0)
        return bad(err, "its ready names widths, the configuration none");
    if (widths && (clo < lo || chi > hi))
        return bad(err, "its widths %.0f to %.0f us do not cover %s %.9g to %s %.9g us", lo, hi,
                   what_min ? what_min : "width_min", clo, what_max ? what_max : "width_max",
                   chi);
    /* The same for the angle: a plant that does not say it streams the
     * angle would leave the angle loop without its measurement, and one
     * that offers it unasked does not speak this protocol. */
    if (config->u.config.angle && !ready->u.ready.angle)
        return bad(err, "its ready does not offer the angle: it would not stream the angle");
    if (!config->u.config.angle && ready->u.ready.angle)
        return bad(err, "its ready offers the angle, the configuration asked for none");
    return FES_OK;
}

/* ---- the log and the end ---- */

/* [us] the width pulse m plays: its own, else the default (NaN for the
 * zero command). */
static double pulse_width(const fes_plant *pl, const fes_proto_msg *m)
{
    if (!m->u.pulse.trigger)
        return FES_NAN;
    return m->u.pulse.width_us > 0 ? m->u.pulse.width_us : pl->o.pulse_width_us;
}

static void log_pulse(fes_plant *pl, const fes_proto_msg *m, double applied, double scale,
                      double late, fes_plant_status status)
{
    if (!pl->log)
        return;
    fes_plant_pulse_log e = {.k = m->u.pulse.k,
                             .t_ms = m->u.pulse.t_ms,
                             .applied_ms = applied,
                             .current_ma = m->u.pulse.current_ma,
                             .voltage_v = m->u.pulse.voltage_v,
                             .trigger = m->u.pulse.trigger,
                             .scale = scale,
                             .late_ms = late,
                             .status = status,
                             .width_us = pulse_width(pl, m)};
    pl->log(pl->log_ctx, &e);
}

static void cancel_pending(fes_plant *pl)
{
    for (size_t i = 0; i < pl->np; i++)
        log_pulse(pl, &pl->pending[i], FES_NAN, FES_NAN, FES_NAN, FES_PLANT_CANCELLED);
    pl->st.cancelled += pl->np;
    pl->np = 0;
}

/* End the session (the first cause wins): the queue is cancelled. FES_OK,
 * or FES_ESTATE when it had ended already. */
static int end_with(fes_plant *pl, fes_plant_end end, const char *fmt, va_list ap)
{
    if (pl->end != FES_PLANT_RUNNING)
        return FES_FAIL(FES_ESTATE);
    char cause[MSG_MAX];
    vsnprintf(cause, sizeof cause, fmt, ap);
    cancel_pending(pl);
    pl->end = end;
    switch (end) {
    case FES_PLANT_END_PROTOCOL:
        snprintf(pl->reply, sizeof pl->reply, "%s", cause);
        snprintf(pl->msg, sizeof pl->msg, "protocol error from the controller: %.*s",
                 (int)(sizeof pl->msg - 40), cause);
        break;
    case FES_PLANT_END_PEER_LOST:
        snprintf(pl->msg, sizeof pl->msg, "controller lost: %.*s", (int)(sizeof pl->msg - 20),
                 cause);
        break;
    default: snprintf(pl->msg, sizeof pl->msg, "%s", cause); break;
    }
    return FES_OK;
}

/* end_with for the library's own causes: the session is over, FES_ESTATE. */
static int end_fmt(fes_plant *pl, fes_plant_end end, const char *fmt, ...) FES_PRINTF(3, 4);

static int end_fmt(fes_plant *pl, fes_plant_end end, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    (void)end_with(pl, end, fmt, ap);
    va_end(ap);
    return FES_FAIL(FES_ESTATE);
}

int fes_plant_abort(fes_plant *pl, fes_plant_end end, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    int rc = end_with(pl, end, fmt, ap);
    va_end(ap);
    return rc;
}

int fes_plant_on_signal(fes_plant *pl, int signo)
{
    int rc = fes_plant_abort(pl, FES_PLANT_END_SIGNAL, "stopped by signal %d", signo);
    if (rc == FES_OK)
        pl->signo = signo;
    return rc;
}

/* ---- the model ---- */

/* Stop at every grid point up to t, then at t: the steps of fes control. */
static int advance_to(fes_plant *pl, double t)
{
    for (;;) {
        double g = (double)pl->grid * FES_CONTROL_GRID_MS;
        if (g > t)
            break;
        if (fes_sim_advance(&pl->sim, g) < 0)
            return -1;
        pl->grid++;
    }
    return fes_sim_advance(&pl->sim, t);
}

/* A pulse at the model's present would share an instant with the last. */
static int same_instant(const fes_plant *pl)
{
    return fes_sim_pulses(&pl->sim) > 0 &&
           fes_sim_last_pulse_ms(&pl->sim) == fes_sim_time(&pl->sim);
}

/* Fire the pending pulses whose time has come (<= t_ms). */
static int fire_due(fes_plant *pl, double t_ms)
{
    size_t i = 0;
    for (; i < pl->np && pl->pending[i].u.pulse.t_ms <= t_ms; i++) {
        const fes_proto_msg *m = &pl->pending[i];
        double t = m->u.pulse.t_ms, now = fes_sim_time(&pl->sim);
        double late = t >= now ? 0.0 : now - t;
        if (late == 0 && advance_to(pl, t) < 0)
            return -1;
        /* A late one (the plant already sent a sample after t) fires now or
         * not at all; and two pulses cannot share an instant. */
        if (late > pl->late_max_ms || same_instant(pl)) {
            log_pulse(pl, m, FES_NAN, FES_NAN, late, FES_PLANT_DROPPED);
            pl->st.dropped++;
            continue;
        }
        double scale = fes_ctl_scale_for(&pl->p, pl->o.i_ident_ma, m->u.pulse.current_ma);
        if (fes_sim_pulse_w(&pl->sim, scale, pulse_width(pl, m)) < 0)
            return -1;
        log_pulse(pl, m, fes_sim_time(&pl->sim), scale, late,
                  late > 0 ? FES_PLANT_LATE : FES_PLANT_ON_TIME);
        pl->st.applied++;
        pl->st.late += late > 0;
    }
    memmove(pl->pending, pl->pending + i, (pl->np - i) * sizeof pl->pending[0]);
    pl->np -= i;
    return 0;
}

/* ---- the session ---- */

int fes_plant_begin_tick(fes_plant *pl, uint64_t j, double *t_ms)
{
    if (pl->end != FES_PLANT_RUNNING)
        return FES_FAIL(FES_ESTATE);
    double t = (double)j * pl->ts_ms;
    *t_ms = t;
    if (t > FES_PROTO_T_MAX_MS)
        return end_fmt(pl, FES_PLANT_END_CLOCK, "the plant's clock reached %.0f ms",
                       FES_PROTO_T_MAX_MS);
    pl->j = j;
    pl->t = t;
    return FES_OK;
}

/* The rules of a pulse command; "" when it may be queued, else why not. */
static void check_pulse(const fes_plant *pl, const fes_proto_msg *m, char *why, size_t cap)
{
    const unsigned long long k = (unsigned long long)m->u.pulse.k;
    double i = m->u.pulse.current_ma, v = m->u.pulse.voltage_v;
    why[0] = '\0';
    if (i > pl->o.i_max_ma || i > pl->ctl_i_max_ma) {
        snprintf(why, cap, "pulse %llu: %.9g mA is above the limit (%.9g mA)", k, i,
                 fmin(pl->o.i_max_ma, pl->ctl_i_max_ma));
        return;
    }
    /* (The charge needs no check here: the current is within the config's
     * limit and the width within its, and fes_plant_configure bounded their
     * product.) */
    /* The voltage must say what the current says: a mismatch is a broken
     * controller or a damaged line. */
    int vbad = isnan(pl->volts_per_ma)
                   ? !isnan(v)
                   : !(fabs(v - i * pl->volts_per_ma) <= 1e-9 * fmax(1.0, fabs(v)));
    if (vbad && m->u.pulse.trigger) {
        snprintf(why, cap, "pulse %llu: voltage %s does not match %.9g mA x %s V/mA", k,
                 isnan(v) ? "-" : "given", i,
                 isnan(pl->volts_per_ma) ? "none" : "the configured factor");
        return;
    }
    /* With widths named in the config, every pulse that fires has its own,
     * within both sides' limits; without, none has one. */
    double w = m->u.pulse.width_us, wlo = fmax(pl->o.width_min_us, pl->ctl_w_min_us),
           whi = fmin(pl->o.width_max_us, pl->ctl_w_max_us);
    if (m->u.pulse.trigger && (pl->widths ? !(w >= wlo && w <= whi) : w != 0)) {
        if (!pl->widths)
            snprintf(why, cap, "pulse %llu has a width (%.0f us) but the configuration named none",
                     k, w);
        else if (w == 0)
            snprintf(why, cap, "pulse %llu has no width but the configuration named widths", k);
        else
            snprintf(why, cap, "pulse %llu: width %.0f us is outside %.0f to %.0f us", k, w, wlo,
                     whi);
    }
}

static int on_pulse(fes_plant *pl, const fes_proto_msg *m, double now_ms)
{
    char why[FES_PROTO_LINE_MAX + 64];
    if (pl->o.external_pulses)
        return end_fmt(pl, FES_PLANT_END_PROTOCOL,
                       "pulse commands go to the simulated stimulator, not over this link");
    fes_proto_error e;
    int o = fes_proto_order_check(&pl->order, m->u.pulse.k, m->u.pulse.t_ms, 0, &e);
    if (o < 0)
        return end_fmt(pl, FES_PLANT_END_PROTOCOL, "pulse %s", e.msg);
    if (o != FES_PROTO_FRESH) {
        /* Never fire twice, never go back: ignored, counted. */
        log_pulse(pl, m, FES_NAN, FES_NAN, FES_NAN,
                  o == FES_PROTO_DUPLICATE ? FES_PLANT_DUPLICATE : FES_PLANT_OLD);
        pl->st.duplicates += o == FES_PROTO_DUPLICATE;
        pl->st.olds += o == FES_PROTO_OLD;
        return FES_OK;
    }
    check_pulse(pl, m, why, sizeof why);
    if (why[0])
        return end_fmt(pl, FES_PLANT_END_PROTOCOL, "%s", why);
    if (!m->u.pulse.trigger) {
        /* Zero current: whatever was queued would now fire at 0 mA. */
        cancel_pending(pl);
        log_pulse(pl, m, FES_NAN, 0.0, FES_NAN, FES_PLANT_ZERO);
        pl->st.zeros++;
        return FES_OK;
    }
    if (pl->any_fire && m->u.pulse.t_ms == pl->last_fire_t)
        return end_fmt(pl, FES_PLANT_END_PROTOCOL, "pulse %llu: a second pulse at %.17g ms",
                       (unsigned long long)m->u.pulse.k, m->u.pulse.t_ms);
    if (pl->np == FES_PLANT_PENDING_MAX)
        return end_fmt(pl, FES_PLANT_END_PROTOCOL, "more than %d pulses waiting for their time",
                       FES_PLANT_PENDING_MAX);
    pl->any_fire = 1;
    pl->last_fire_t = m->u.pulse.t_ms;
    pl->pending[pl->np++] = *m;
    if (fire_due(pl, now_ms) < 0)
        return end_fmt(pl, FES_PLANT_END_MODEL, "the model became non-finite at %.9g ms", now_ms);
    return FES_OK;
}

int fes_plant_on_msg(fes_plant *pl, const fes_proto_msg *m, double now_ms)
{
    if (pl->end != FES_PLANT_RUNNING)
        return FES_FAIL(FES_ESTATE);
    if (!pl->configured)
        return end_fmt(pl, FES_PLANT_END_PROTOCOL, "a message before the configuration");
    switch (m->kind) {
    case FES_PROTO_PULSE: return on_pulse(pl, m, now_ms);
    case FES_PROTO_STOP:
        return end_fmt(pl, FES_PLANT_END_STOP, "stopped by the controller (%s)", m->u.stop.reason);
    case FES_PROTO_ERROR:
        return end_fmt(pl, FES_PLANT_END_PEER_ERROR, "the controller reported an error: %s %s",
                       m->u.error.code, m->u.error.text);
    default:
        return end_fmt(pl, FES_PLANT_END_PROTOCOL, "unexpected '%s' during the session",
                       fes_proto_kind_name((int)m->kind));
    }
}

int fes_plant_on_fired(fes_plant *pl, double t_ms, double current_ma, double width_us,
                       double now_ms)
{
    fes_proto_msg m;
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_PULSE;
    m.u.pulse.k = pl->fired_k++;
    m.u.pulse.t_ms = t_ms;
    m.u.pulse.current_ma = current_ma;
    m.u.pulse.voltage_v = FES_NAN;
    m.u.pulse.trigger = 1;
    m.u.pulse.width_us = width_us; /* as the device fired it */
    double now = fes_sim_time(&pl->sim);
    double at = t_ms > now ? fmin(t_ms, now_ms) : now;
    if (advance_to(pl, at) < 0)
        return end_fmt(pl, FES_PLANT_END_MODEL, "the model became non-finite at %.9g ms", now_ms);
    if (same_instant(pl)) {
        log_pulse(pl, &m, FES_NAN, FES_NAN, at - t_ms, FES_PLANT_DROPPED);
        pl->st.dropped++;
        return FES_OK;
    }
    double scale = fes_ctl_scale_for(&pl->p, pl->o.i_ident_ma, current_ma);
    /* the width the device fired it with (a width model plays it) */
    if (fes_sim_pulse_w(&pl->sim, scale, pulse_width(pl, &m)) < 0)
        return end_fmt(pl, FES_PLANT_END_MODEL, "the model became non-finite at %.9g ms", now_ms);
    double late = at - t_ms;
    log_pulse(pl, &m, at, scale, late, late > 0 ? FES_PLANT_LATE : FES_PLANT_ON_TIME);
    pl->st.applied++;
    pl->st.late += late > 0;
    return FES_OK;
}

int fes_plant_end_tick(fes_plant *pl, fes_plant_sample *acq)
{
    if (pl->end != FES_PLANT_RUNNING)
        return FES_FAIL(FES_ESTATE);
    const double t = pl->t;
    const uint64_t j = pl->j;
    if (fire_due(pl, t) < 0 || advance_to(pl, t) < 0)
        return end_fmt(pl, FES_PLANT_END_MODEL, "the model became non-finite at %.9g ms", t);
    double f = fes_sim_force(&pl->sim);
    double y = f + (pl->noise ? fes_noise_draw(pl->noise) : 0.0);
    int lost = pl->drops && fes_noise_uniform(pl->drops) < pl->o.loss;
    /* The sample stamped 0 goes at once, never lost: the controller sets
     * its clock by it (docs/protocol.md). It is the muscle at rest, before
     * any pulse, so sending it early tells the controller nothing a sensor
     * delay would have hidden. */
    lost = lost && j > 0;
    acq->t_ms = t;
    acq->force_n = f;
    acq->measured_n = y;
    acq->seq = j;
    acq->sent = !lost;
    acq->theta_deg = fes_sim_theta_deg(&pl->sim);
    pl->st.lost += (size_t)lost;
    /* A lost sample waits only for its angle line. */
    if (!lost || pl->angle) {
        size_t at = (pl->q_head + pl->q_n) % pl->q_cap;
        pl->q_t[at] = t;
        pl->q_v[at] = y;
        pl->q_a[at] = acq->theta_deg;
        pl->q_seq[at] = j;
        pl->q_lost[at] = (unsigned char)lost;
        pl->q_n++;
    }
    return FES_OK;
}

int fes_plant_next_force(fes_plant *pl, fes_proto_msg *m)
{
    const double delay = pl->j == 0 ? 0.0 : pl->o.delay_ms;
    for (;;) {
        const size_t h = pl->q_head;
        if (pl->end != FES_PLANT_RUNNING || pl->q_n == 0 ||
            !(pl->q_t[h] + delay <= pl->t * (1 + 1e-12)))
            return 0;
        memset(m, 0, sizeof *m);
        if (!pl->q_force_done) {
            pl->q_force_done = 1;
            if (!pl->q_lost[h]) {
                m->kind = FES_PROTO_FORCE;
                m->u.force.t_ms = pl->q_t[h];
                /* A model driven wild is out of the protocol's range: clamp
                 * to it, and let the controller's limits deal with the huge
                 * error. */
                m->u.force.force_n =
                    fmax(-FES_PROTO_FORCE_MAX_N, fmin(FES_PROTO_FORCE_MAX_N, pl->q_v[h]));
                m->u.force.seq = pl->q_seq[h];
                if (!pl->angle) { /* the head is done */
                    pl->q_force_done = 0;
                    pl->q_head = (h + 1) % pl->q_cap;
                    pl->q_n--;
                }
                pl->given = FES_PROTO_FORCE;
                return 1;
            }
        }
        /* the head's angle (with the angle on), and the head is done */
        pl->q_force_done = 0;
        pl->q_head = (h + 1) % pl->q_cap;
        pl->q_n--;
        if (pl->angle) {
            m->kind = FES_PROTO_ANGLE;
            m->u.angle.t_ms = pl->q_t[h];
            m->u.angle.theta_deg =
                fmax(-FES_PROTO_ANGLE_MAX_DEG, fmin(FES_PROTO_ANGLE_MAX_DEG, pl->q_a[h]));
            m->u.angle.seq = pl->q_seq[h];
            pl->given = FES_PROTO_ANGLE;
            return 1;
        }
    }
}

void fes_plant_force_sent(fes_plant *pl)
{
    if (pl->given == FES_PROTO_ANGLE)
        pl->st.angles_sent++;
    else
        pl->st.sent++;
}

/* ---- accessors ---- */

fes_plant_end fes_plant_get_end(const fes_plant *pl) { return pl->end; }

const char *fes_plant_message(const fes_plant *pl) { return pl->msg; }

const char *fes_plant_reply(const fes_plant *pl)
{
    return pl->end == FES_PLANT_END_PROTOCOL ? pl->reply : NULL;
}

int fes_plant_signal(const fes_plant *pl) { return pl->signo; }

void fes_plant_get_stats(const fes_plant *pl, fes_plant_stats *st) { *st = pl->st; }

double fes_plant_time_ms(const fes_plant *pl) { return fes_sim_time(&pl->sim); }

double fes_plant_sample_ms(const fes_plant *pl) { return pl->ts_ms; }

double fes_plant_late_max_ms(const fes_plant *pl) { return pl->late_max_ms; }

int fes_plant_widths(const fes_plant *pl) { return pl->widths; }

int fes_plant_angle(const fes_plant *pl) { return pl->angle; }

double fes_plant_period_ms(const fes_plant *pl) { return pl->period_ms; }
