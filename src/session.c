/*
 * session.c - the real-time session of fes/session.h: schedule, watchdog,
 * controller step and safe stop, with the clock injected and no I/O.
 * docs/realtime.md has the state machine and the timing design.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fes/session.h"
#include "fes_internal.h"

/* Life of a session. */
enum { ST_NEW, ST_RUN, ST_PULSE, ST_STOPPING, ST_OVER };

/* What the running session waits for (the arguments of one wait: until an
 * instant, or until a sample acquired at or after a time is in). */
enum { PH_FIRST, PH_GUARD, PH_HOLD, PH_SPACING, PH_END };

/* A sample may say plant time 0 was before the start by this much [ns] of
 * rounding; more means the peer's clock runs ahead of real time. */
#define CLOCK_SLACK_NS 1000000LL

static const char *const end_names[] = {"running",    "complete",   "watchdog",
                                        "stale",      "controller", "protocol",
                                        "plant_lost", "plant_stop", "plant_error",
                                        "signal",     "device",     "angle_min"};

const char *fes_session_end_name(int end)
{
    return end >= 0 && end < (int)(sizeof end_names / sizeof end_names[0]) ? end_names[end] : "?";
}

static const char *const fallback_names[] = {"none", "pid", "zero"};

const char *fes_session_fallback_name(int fallback)
{
    return fallback >= 0 && fallback < (int)(sizeof fallback_names / sizeof fallback_names[0])
               ? fallback_names[fallback]
               : "?";
}

void fes_session_options_init(fes_session_options *o)
{
    memset(o, 0, sizeof *o);
    o->speed = 1.0;
    o->watchdog_ms = FES_SESSION_WATCHDOG_DEFAULT_MS;
    o->guard_ms = 0.0;
    o->hold_ms = FES_NAN;
    o->volts_per_ma = FES_NAN;
    o->i_max_ma = 130.0;
    fes_session_device_line(&o->device);
}

void fes_session_device_line(fes_session_device *d)
{
    d->name = "the line protocol";
    d->width_min_us = 1.0;
    d->width_max_us = FES_PROTO_WIDTH_MAX_US;
    d->charge_max_uc = FES_SESSION_CHARGE_MAX_DEFAULT_UC;
}

void fes_session_device_stim(fes_session_device *d)
{
    d->name = "the stimulator";
    d->width_min_us = FES_CTL_WIDTH_MIN_DEFAULT_US;
    d->width_max_us = FES_CTL_WIDTH_MAX_DEFAULT_US;
    d->charge_max_uc = FES_SESSION_CHARGE_MAX_DEFAULT_UC;
}

/* w a whole number of us in d's range. */
static int playable(const fes_session_device *d, double w)
{
    return w >= d->width_min_us && w <= d->width_max_us && w == floor(w);
}

int fes_session_check_device(const fes_session_device *d, double i_max_ma,
                             const fes_ctl_actuation *act, fes_session_device_fault *why,
                             fes_error *err)
{
    fes_session_device_fault f = FES_SESSION_DEVICE_OK;
    double w = FES_NAN, i = i_max_ma;
    if (!(d->width_min_us >= 1 && d->width_max_us >= d->width_min_us &&
          isfinite(d->width_max_us) && d->charge_max_uc > 0 && isfinite(d->charge_max_uc)))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "the device's range %.9g-%.9g us, %.9g uC is not a range",
                             d->width_min_us, d->width_max_us, d->charge_max_uc);
    if (act->actuate == FES_ACTUATE_WIDTH) {
        if (!playable(d, act->width_min_us))
            f = FES_SESSION_DEVICE_WIDTH_MIN, w = act->width_min_us;
        else if (!playable(d, act->width_max_us))
            f = FES_SESSION_DEVICE_WIDTH_MAX, w = act->width_max_us;
        i = act->current_ma;
    } else if (!isnan(act->pulse_width_us) && !playable(d, act->pulse_width_us)) {
        f = FES_SESSION_DEVICE_PULSE_WIDTH, w = act->pulse_width_us;
    }
    if (why)
        *why = f;
    if (f != FES_SESSION_DEVICE_OK)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%.9g is not a whole number of us in %.0f-%.0f (%s's range)", w,
                             d->width_min_us, d->width_max_us, d->name);
    w = act->actuate == FES_ACTUATE_WIDTH ? act->width_max_us : act->pulse_width_us;
    if (!isnan(w) && i * w / 1000.0 > d->charge_max_uc * (1 + 1e-12)) {
        if (why)
            *why = FES_SESSION_DEVICE_CHARGE;
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "a pulse of %.9g mA for %.9g us is %.9g uC per phase, above the "
                             "%.9g uC of %s",
                             i, w, i * w / 1000.0, d->charge_max_uc, d->name);
    }
    return FES_OK;
}

static int bad(fes_error *err, const char *what, double v, const char *rule)
{
    return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "%s %.9g: %s", what, v, rule);
}

static int check(const fes_session_options *o, fes_error *err)
{
    if (!(isfinite(o->period_ms) && o->period_ms > 0))
        return bad(err, "period", o->period_ms, "must be finite and > 0 ms");
    if (!(isfinite(o->end_ms) && o->end_ms > 0))
        return bad(err, "end", o->end_ms, "must be finite and > 0 ms");
    if (!(isfinite(o->speed) && o->speed > 0))
        return bad(err, "speed", o->speed, "must be finite and > 0");
    if (!(isfinite(o->watchdog_ms) && o->watchdog_ms > 0))
        return bad(err, "watchdog", o->watchdog_ms, "must be finite and > 0 ms");
    if (!(isfinite(o->guard_ms) && o->guard_ms >= 0 && o->guard_ms < o->period_ms))
        return bad(err, "guard", o->guard_ms, "must be finite, >= 0 and below the period");
    if (!isnan(o->hold_ms) &&
        !(isfinite(o->hold_ms) && o->hold_ms >= o->guard_ms && o->hold_ms < o->period_ms))
        return bad(err, "hold", o->hold_ms,
                   "must be finite, at least the guard and below the period (NaN: default)");
    if (!isnan(o->volts_per_ma) && !(isfinite(o->volts_per_ma) && o->volts_per_ma > 0))
        return bad(err, "volts per mA", o->volts_per_ma, "must be finite and > 0 (NaN: none)");
    if (!(isfinite(o->i_max_ma) && o->i_max_ma > 0))
        return bad(err, "i_max", o->i_max_ma, "must be finite and > 0 mA");
    return FES_OK;
}

int fes_session_init(fes_session *s, const fes_session_options *o, const fes_ref *ref,
                     fes_ctl *ctl, const fes_clock *clock, fes_error *err)
{
    memset(s, 0, sizeof *s);
    if (!ref || !ctl || !clock || !clock->now_ns)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "a session needs a reference, a controller and a clock");
    int rc = check(o, err);
    if (rc < 0)
        return rc;
    if ((rc = fes_session_check_device(&o->device, fmin(o->i_max_ma, ctl->i_max_ma), &ctl->act,
                                       NULL, err)) < 0)
        return rc;
    s->o = *o;
    s->ref = ref;
    s->ctl = ctl;
    s->clock = *clock;
    s->state = ST_NEW;
    s->t0 = INT64_MAX;
    s->wd_ns = (int64_t)llround(o->watchdog_ms * 1e6 / o->speed);
    s->zero.t_ms = FES_NAN;
    s->budget_ns = INT64_MAX;
    fes_proto_order_init(&s->order);
    fes_proto_order_init(&s->aorder);
    return FES_OK;
}

int fes_session_set_angle(fes_session *s, double angle_min_deg, fes_error *err)
{
    if (s->state != ST_NEW)
        return fes_error_set(err, FES_FAIL(FES_ESTATE), NULL, 0,
                             "the angle is set before the session starts");
    if (!isfinite(angle_min_deg))
        return bad(err, "minimum angle", angle_min_deg, "must be finite (deg)");
    s->angle = 1;
    s->angle_min_deg = angle_min_deg;
    return FES_OK;
}

/* The samples the controller steps on: the angle's, or the force's. */
static const fes_session_sample *meas(const fes_session *s) { return s->angle ? &s->a : &s->s; }

/* [clock ns] the older of the newest fresh receipts: with the angle, both
 * streams are under the watchdog. */
static int64_t fresh(const fes_session *s)
{
    return s->angle && s->afresh_ns < s->fresh_ns ? s->afresh_ns : s->fresh_ns;
}

int fes_session_set_fallback(fes_session *s, double budget_us, fes_ctl *fallback,
                             void (*delivered)(void *ctx, double scale, double width_us),
                             void *ctx,
                             fes_error *err)
{
    if (s->state != ST_NEW)
        return fes_error_set(err, FES_FAIL(FES_ESTATE), NULL, 0,
                             "the decision budget is set before the session starts");
    if (isnan(budget_us))
        budget_us = (s->o.period_ms - s->o.guard_ms) * 1e3 / s->o.speed;
    if (!(isfinite(budget_us) && budget_us > 0 && budget_us < 1e12))
        return bad(err, "decision budget", budget_us, "must be finite and > 0 (us)");
    int rc;
    if (fallback && (rc = fes_session_check_device(&s->o.device,
                                                   fmin(s->o.i_max_ma, fallback->i_max_ma),
                                                   &fallback->act, NULL, err)) < 0)
        return rc;
    s->budget_ns = (int64_t)floor(budget_us * 1e3);
    s->fallback = fallback;
    s->delivered = delivered;
    s->delivered_ctx = ctx;
    return FES_OK;
}

static int64_t now(const fes_session *s) { return s->clock.now_ns(s->clock.ctx); }

/* [clock ns] plant time t_ms on the clock, from t0. */
static int64_t at(const fes_session *s, double t_ms)
{
    return s->t0 + (int64_t)llround(t_ms * 1e6 / s->o.speed);
}

static double plant_now_ms(const fes_session *s)
{
    return s->t0 == INT64_MAX ? 0.0 : (double)(now(s) - s->t0) * 1e-6 * s->o.speed;
}

/* The schedule of pulse k (or the end after the last). */
static void begin_pulse(fes_session *s, size_t k)
{
    s->k = k;
    if (k >= s->o.n_pulses) {
        s->phase = PH_END;
        s->end_at = at(s, s->o.end_ms);
        return;
    }
    /* The first pulse waits for the first sample, which sets the clock
     * (the watchdog bounds the wait); with the angle, the first angle. */
    const int have = meas(s)->have;
    s->phase = have ? PH_GUARD : PH_FIRST;
    if (!have)
        return;
    double t = (double)k * s->o.period_ms;
    s->t = t;
    s->deadline = at(s, t + s->o.guard_ms);
    s->hold = at(s, t + s->o.hold_ms);
    /* The sample taken at t_k: the last one at or before t_k on the peer's
     * grid (a hair of slack for the rounding of t_k / Ts). */
    s->due = floor(t / s->ts_ms + 1e-9) * s->ts_ms - 1e-9 * (1.0 + t);
}

int fes_session_start(fes_session *s, double sample_period_ms)
{
    if (s->state != ST_NEW)
        return FES_FAIL(FES_ESTATE);
    if (!(isfinite(sample_period_ms) && sample_period_ms > 0))
        return FES_FAIL(FES_EINVAL);
    s->ts_ms = sample_period_ms;
    if (isnan(s->o.hold_ms))
        s->o.hold_ms = fmax(s->o.guard_ms, fmin(0.75 * s->ts_ms, 0.5 * s->o.period_ms));
    fes_ctl_reset(s->ctl);
    s->start_ns = now(s);
    s->t0 = INT64_MAX;
    s->fresh_ns = s->afresh_ns = s->start_ns;
    s->state = ST_RUN;
    begin_pulse(s, 0);
    return FES_OK;
}

int fes_session_ended(const fes_session *s) { return s->end != FES_SESSION_RUNNING; }

static int vstop(fes_session *s, fes_session_end end, const char *fmt, va_list ap)
{
    if (s->end != FES_SESSION_RUNNING || s->state == ST_NEW)
        return FES_FAIL(FES_ESTATE);
    s->end = end;
    vsnprintf(s->msg, sizeof s->msg, fmt, ap);
    /* Zero current at once: the command after the last one sent, at the
     * plant's present (never before the last pulse's time). */
    fes_session_cmd *z = &s->zero;
    memset(z, 0, sizeof *z);
    z->action = FES_SESSION_SEND_ZERO;
    z->k = s->st.pulses_sent;
    z->t_ms = fmin(FES_PROTO_T_MAX_MS, fmax(s->last_t_ms, plant_now_ms(s)));
    z->ref_n = z->force_n = z->error_n = FES_NAN;
    z->ref_deg = z->theta_deg = z->error_deg = FES_NAN;
    z->alpha = z->current_ma = 0.0;
    z->voltage_v = isnan(s->o.volts_per_ma) ? FES_NAN : 0.0;
    z->trigger = 0;
    z->sample = *meas(s);
    z->end = end;
    s->state = ST_STOPPING;
    return FES_OK;
}

static int stop(fes_session *s, fes_session_end end, const char *fmt, ...) FES_PRINTF(3, 4);

static int stop(fes_session *s, fes_session_end end, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    int rc = vstop(s, end, fmt, ap);
    va_end(ap);
    return rc;
}

int fes_session_abort(fes_session *s, fes_session_end end, const char *fmt, ...)
{
    if (end == FES_SESSION_RUNNING || end == FES_SESSION_END_COMPLETE)
        return FES_FAIL(FES_EINVAL);
    va_list ap;
    va_start(ap, fmt);
    int rc = vstop(s, end, fmt, ap);
    va_end(ap);
    return rc;
}

int fes_session_on_signal(fes_session *s, int signo)
{
    int rc = fes_session_abort(s, FES_SESSION_END_SIGNAL, "signal %d", signo);
    if (rc == FES_OK)
        s->signo = signo;
    return rc;
}

/* Plant time 0 on the clock, from a fresh sample stamped t_ms received at
 * recv_ns. The first sample is stamped 0 and sets it; a sample can come
 * late, never early, so one that comes sooner than the estimate says moves
 * it earlier (the first may have been delayed). But never before the start:
 * the peer's clock cannot have started sooner, so a sample that says
 * otherwise comes from a clock running ahead of real time, which would drag
 * the schedule, and the pulses, faster. */
static int clock_from(fes_session *s, int64_t recv_ns, double t_ms)
{
    int64_t t0 = recv_ns - (int64_t)llround(t_ms * 1e6 / s->o.speed);
    if (s->t0 == INT64_MAX && t_ms != 0) {
        stop(s, FES_SESSION_END_PROTOCOL,
             "the first force sample is stamped %.9g ms: a plant's clock starts at 0 with start",
             t_ms);
        return -1;
    }
    if (t0 < s->start_ns - CLOCK_SLACK_NS) {
        stop(s, FES_SESSION_END_PROTOCOL,
             "the plant's clock runs ahead of real time (sample %.9g ms came %.1f ms before it "
             "could)",
             t_ms, (double)(s->start_ns - t0) * 1e-6);
        return -1;
    }
    if (t0 < s->t0)
        s->t0 = t0 < s->start_ns ? s->start_ns : t0;
    return FES_OK;
}

/* The tracking on a fresh sample of the controlled quantity y at t_ms. */
static void track(fes_session *s, double t_ms, double y)
{
    if (!(t_ms <= s->o.end_ms))
        return;
    double e = fes_ref_eval_at(s->ref, &s->tr_cursor, t_ms) - y;
    s->tr_e2 += e * e;
    if (s->tr_n > 0)
        s->tr_iae += 0.5 * (fabs(e) + fabs(s->tr_e)) * (t_ms - s->tr_t);
    s->tr_n++;
    s->tr_t = t_ms;
    s->tr_e = e;
}

int fes_session_on_sample(fes_session *s, int64_t recv_ns, uint64_t seq, double t_ms,
                          double force_n)
{
    if (s->state != ST_RUN && s->state != ST_PULSE)
        return FES_FAIL(FES_ESTATE);
    fes_proto_error e;
    int o = fes_proto_order_check(&s->order, seq, t_ms, 1, &e);
    if (o < 0) {
        stop(s, FES_SESSION_END_PROTOCOL, "force sample %s", e.msg);
        return FES_FAIL(FES_ESTATE);
    }
    if (o == FES_PROTO_DUPLICATE) {
        s->st.duplicates++;
    } else if (o == FES_PROTO_OLD) {
        s->st.out_of_order++;
    } else {
        s->s.have = 1;
        s->s.t_ms = t_ms;
        s->s.force_n = force_n;
        s->s.seq = seq;
        s->s.recv_ns = recv_ns;
        s->fresh_ns = recv_ns;
        s->st.received++;
        if (clock_from(s, recv_ns, t_ms) < 0)
            return FES_FAIL(FES_ESTATE);
        if (!s->angle)
            track(s, t_ms, force_n);
    }
    return FES_OK;
}

int fes_session_on_angle(fes_session *s, int64_t recv_ns, uint64_t seq, double t_ms,
                         double theta_deg)
{
    if (s->state != ST_RUN && s->state != ST_PULSE)
        return FES_FAIL(FES_ESTATE);
    if (!s->angle) {
        stop(s, FES_SESSION_END_PROTOCOL,
             "an angle sample (%.9g ms), but the configuration asked for no angle", t_ms);
        return FES_FAIL(FES_ESTATE);
    }
    /* (the parser refuses these already; a caller of the library may not
     * have parsed) */
    if (!(isfinite(theta_deg) && fabs(theta_deg) <= FES_PROTO_ANGLE_MAX_DEG) || !isfinite(t_ms)) {
        stop(s, FES_SESSION_END_PROTOCOL, "angle sample %llu: %.9g deg at %.9g ms is not an angle",
             (unsigned long long)seq, theta_deg, t_ms);
        return FES_FAIL(FES_ESTATE);
    }
    fes_proto_error e;
    int o = fes_proto_order_check(&s->aorder, seq, t_ms, 1, &e);
    if (o < 0) {
        stop(s, FES_SESSION_END_PROTOCOL, "angle sample %s", e.msg);
        return FES_FAIL(FES_ESTATE);
    }
    if (o == FES_PROTO_DUPLICATE) {
        s->st.angle_duplicates++;
        return FES_OK;
    }
    if (o == FES_PROTO_OLD) {
        s->st.angle_out_of_order++;
        return FES_OK;
    }
    s->a.have = 1;
    s->a.t_ms = t_ms;
    s->a.force_n = theta_deg;
    s->a.seq = seq;
    s->a.recv_ns = recv_ns;
    s->afresh_ns = recv_ns;
    s->st.angles++;
    if (clock_from(s, recv_ns, t_ms) < 0)
        return FES_FAIL(FES_ESTATE);
    track(s, t_ms, theta_deg);
    if (theta_deg < s->angle_min_deg) {
        /* the hard stop: no pulse on an angle the knee must not reach */
        stop(s, FES_SESSION_END_ANGLE_MIN,
             "the knee's angle %.9g deg at %.9g ms is below the minimum %.9g deg", theta_deg,
             t_ms, s->angle_min_deg);
        return FES_FAIL(FES_ESTATE);
    }
    return FES_OK;
}

/* Pulse k's command, now: the stale check, the controller step, the
 * current limit. 0 with s->pending filled, or -1 after a stop. */
static int compute(fes_session *s)
{
    double t = s->t;
    size_t k = s->k;
    const fes_session_sample *ms = meas(s);
    double age = t - ms->t_ms;
    if (age > s->o.watchdog_ms) {
        stop(s, FES_SESSION_END_STALE,
             "the newest %s sample (%.9g ms) is %.9g ms older than pulse %zu (limit %.9g ms)",
             s->angle ? "angle" : "force", ms->t_ms, age, k, s->o.watchdog_ms);
        return -1;
    }
    double ref = fes_ref_eval_at(s->ref, &s->cursor, t);
    /* the angle as fes control's angle loop: y = -theta against -theta_ref
     * (more current extends), so the law is the force loop's */
    const double y = s->angle ? -ms->force_n : ms->force_n, r = s->angle ? -ref : ref;
    fes_ctl_out u;
    int64_t t_a = now(s);
    fes_ctl_step(s->ctl, t, y, r, &u);
    int64_t took = now(s) - t_a;
    int fallback = FES_SESSION_FALLBACK_NONE;
    if (s->budget_ns != INT64_MAX) {
        fes_ctl_out f;
        if (s->fallback)
            fes_ctl_step(s->fallback, t, y, r, &f);
        if (took > s->budget_ns && !u.faulted) {
            fallback = s->fallback && !f.faulted ? FES_SESSION_FALLBACK_PID
                                                 : FES_SESSION_FALLBACK_ZERO;
            if (fallback == FES_SESSION_FALLBACK_PID) {
                u.alpha = f.alpha;
                u.current_ma = f.current_ma;
                u.scale = f.scale;
                u.width_us = f.width_us; /* by width, the width is the decision */
            } else {
                u.alpha = u.current_ma = u.scale = 0.0;
                /* as fes_ctl's own zero: no current, the smallest width */
                if (s->ctl->act.actuate == FES_ACTUATE_WIDTH)
                    u.width_us = s->ctl->act.width_min_us;
            }
            s->st.fallbacks++;
        }
        /* every pulse, as fes_control does: also a limit or a fault may
         * differ from what the law planned */
        if (s->delivered)
            s->delivered(s->delivered_ctx, u.scale, u.width_us);
    }
    if (u.faulted) {
        const char *law = s->ctl->law->name;
        stop(s, FES_SESSION_END_CONTROLLER, "the %s faulted (%s) at pulse %zu",
             strcmp(law, "pid") == 0 ? "PID" : law,
             fes_pid_fault_name((int)fes_ctl_get_fault(s->ctl)), k);
        return -1;
    }
    double i = u.current_ma;
    /* Belt and braces: the controller's limit already keeps it there. */
    if (!(i <= s->o.i_max_ma))
        i = s->o.i_max_ma;
    if (!(i >= 0))
        i = 0.0;
    double w = u.width_us;
    if (s->ctl->act.actuate == FES_ACTUATE_WIDTH) {
        /* the same for the width: the controller keeps it there already */
        if (!(w >= s->ctl->act.width_min_us))
            w = s->ctl->act.width_min_us;
        if (w > s->ctl->act.width_max_us)
            w = s->ctl->act.width_max_us;
    }
    fes_session_cmd *m = &s->pending;
    memset(m, 0, sizeof *m);
    m->action = FES_SESSION_SEND_PULSE;
    m->k = k;
    m->t_ms = t;
    if (s->angle) {
        m->ref_n = m->error_n = FES_NAN;
        m->force_n = s->s.have ? s->s.force_n : FES_NAN;
        m->ref_deg = ref;
        m->theta_deg = ms->force_n;
        m->error_deg = ref - ms->force_n;
    } else {
        m->ref_n = ref;
        m->force_n = s->s.force_n;
        m->error_n = ref - s->s.force_n;
        m->ref_deg = m->theta_deg = m->error_deg = FES_NAN;
    }
    m->alpha = u.alpha;
    m->current_ma = i;
    m->voltage_v = i * s->o.volts_per_ma; /* NaN without the factor */
    m->width_us = w;
    m->trigger = 1;
    m->deadline_ns = s->deadline;
    m->sample = *ms;
    m->decision_us = took > 0 ? (double)took * 1e-3 : 0.0;
    m->fallback = fallback;
    s->age = age;
    s->state = ST_PULSE;
    return 0;
}

/* The wait of the present phase is over: on to the next. Returns an action
 * to hand out, or -1 to go on waiting in the new phase. */
static int next_phase(fes_session *s)
{
    switch (s->phase) {
    case PH_FIRST: begin_pulse(s, s->k); return -1;
    case PH_GUARD: s->phase = PH_HOLD; return -1;
    case PH_HOLD:
        /* Never two pulses closer than half a period on this clock,
         * whatever the peer's clock says. */
        s->spacing = s->last_sent_ns + (int64_t)llround(0.5 * s->o.period_ms * 1e6 / s->o.speed);
        if (s->k > 0 && now(s) < s->spacing) {
            s->phase = PH_SPACING;
            return -1;
        }
        /* fall through */
    case PH_SPACING:
        return compute(s) < 0 ? FES_SESSION_SEND_ZERO : FES_SESSION_SEND_PULSE;
    default: /* PH_END */
        s->end = FES_SESSION_END_COMPLETE;
        s->state = ST_OVER;
        return FES_SESSION_SEND_END;
    }
}

fes_session_action fes_session_poll(fes_session *s, fes_session_cmd *cmd)
{
    memset(cmd, 0, sizeof *cmd);
    for (;;) {
        switch (s->state) {
        case ST_STOPPING:
            *cmd = s->zero;
            s->state = ST_OVER;
            return cmd->action;
        case ST_PULSE: *cmd = s->pending; return cmd->action;
        case ST_RUN: break;
        default: return cmd->action = FES_SESSION_DONE;
        }
        int64_t until = INT64_MAX;
        double due = FES_INF;
        switch (s->phase) {
        case PH_FIRST: due = -FES_INF; break;
        case PH_GUARD: until = s->deadline; break;
        case PH_HOLD: until = s->hold, due = s->due; break;
        case PH_SPACING: until = s->spacing; break;
        default: until = s->end_at; break;
        }
        const fes_session_sample *ms = meas(s);
        int over = ms->have && ms->t_ms >= due;
        if (!over) {
            int64_t t = now(s);
            if (t - fresh(s) > s->wd_ns) {
                /* Samples may wait unread (the caller was not running):
                 * they are read before the peer is blamed. */
                s->wd_now = t;
                return cmd->action = FES_SESSION_CHECK_INPUT;
            }
            if (t < until) {
                int64_t next = fresh(s) + s->wd_ns + 1;
                cmd->until_ns = next < until ? next : until;
                return cmd->action = FES_SESSION_WAIT;
            }
        }
        int a = next_phase(s);
        if (a == FES_SESSION_SEND_END) {
            cmd->action = FES_SESSION_SEND_END;
            cmd->end = FES_SESSION_END_COMPLETE;
            return cmd->action;
        }
        /* SEND_PULSE and SEND_ZERO: the state says which; loop to hand it out. */
    }
}

void fes_session_no_input(fes_session *s)
{
    const int64_t f = fresh(s);
    if (s->state != ST_RUN || !(s->wd_now - f > s->wd_ns))
        return;
    const int of_angle = s->angle && s->afresh_ns < s->fresh_ns;
    stop(s, FES_SESSION_END_WATCHDOG, "watchdog: no fresh %s sample for %.1f ms (limit %.9g ms)",
         of_angle ? "angle" : "force", (double)(s->wd_now - f) * 1e-6 * s->o.speed,
         s->o.watchdog_ms);
}

int64_t fes_session_sent(fes_session *s)
{
    if (s->state != ST_PULSE)
        return -1;
    int64_t sent = now(s);
    s->last_sent_ns = sent;
    s->st.pulses_sent = s->k + 1;
    s->last_t_ms = s->t;
    if (s->age > 0)
        s->st.stale_pulses++;
    s->st.max_age_ms = fmax(s->st.max_age_ms, s->age);
    s->state = ST_RUN;
    begin_pulse(s, s->k + 1);
    return sent;
}

fes_session_end fes_session_get_end(const fes_session *s) { return s->end; }

const char *fes_session_message(const fes_session *s) { return s->msg; }

int fes_session_signal(const fes_session *s) { return s->signo; }

double fes_session_stop_t_ms(const fes_session *s) { return s->zero.t_ms; }

void fes_session_get_stats(const fes_session *s, fes_session_stats *st) { *st = s->st; }

int64_t fes_session_t0_ns(const fes_session *s) { return s->t0; }

void fes_session_get_tracking(const fes_session *s, fes_session_tracking *tr)
{
    tr->n = s->tr_n;
    tr->mse = s->tr_n ? s->tr_e2 / (double)s->tr_n : FES_NAN;
    tr->rmse = sqrt(tr->mse);
    tr->iae = s->tr_iae;
}

int fes_session_angle(const fes_session *s) { return s->angle; }

double fes_session_hold_ms(const fes_session *s) { return s->o.hold_ms; }
