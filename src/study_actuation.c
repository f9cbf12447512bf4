/*
 * study_actuation.c - control by width against control by current under
 * fatigue (fes/study.h): the band hold test, the two loops, their tuning
 * by one rule, and the sessions measured pulse by pulse.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/study.h"
#include "fes/study_protocol.h"
#include "fes/tune.h"
#include "fes_internal.h"

/* ====================================================================== */
/* The band hold test                                                     */
/* ====================================================================== */

int fes_band_hold_init(fes_band_hold *h, double band, double out_ms, double grid_ms,
                       fes_error *err)
{
    if (!(isfinite(band) && band > 0 && band < 1))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "band %.9g: must be a fraction of the reference in (0, 1)", band);
    if (!(isfinite(out_ms) && out_ms >= 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "time out of the band %.9g ms: must be finite and >= 0", out_ms);
    if (!(isfinite(grid_ms) && grid_ms > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "grid %.9g ms: must be finite and > 0", grid_ms);
    memset(h, 0, sizeof *h);
    h->band = band;
    h->out_ms = out_ms;
    h->grid_ms = grid_ms;
    h->t_enter_ms = FES_NAN;
    h->t_fail_ms = FES_NAN;
    h->t_out_ms = FES_NAN;
    h->t_last_ms = FES_NAN;
    return FES_OK;
}

int fes_band_hold_push(fes_band_hold *h, double t_ms, double ref_n, double force_n)
{
    int in = fabs(force_n - ref_n) <= h->band * ref_n;
    h->n++;
    h->t_last_ms = t_ms;
    if (in) {
        h->n_in_band++;
        if (isnan(h->t_enter_ms))
            h->t_enter_ms = t_ms;
        h->t_out_ms = FES_NAN;
        return 1;
    }
    if (isnan(h->t_out_ms))
        h->t_out_ms = t_ms;
    /* a failure needs a hold to end, and ends it once */
    if (!isnan(h->t_enter_ms) && isnan(h->t_fail_ms) && t_ms - h->t_out_ms >= h->out_ms)
        h->t_fail_ms = h->t_out_ms;
    return 0;
}

void fes_band_hold_get(const fes_band_hold *h, fes_hold_result *r)
{
    r->n_samples = h->n;
    r->end_ms = h->t_last_ms;
    r->t_enter_ms = h->t_enter_ms;
    r->t_fail_ms = h->t_fail_ms;
    r->in_band_ms = (double)h->n_in_band * h->grid_ms;
    r->held_to_end = !isnan(h->t_enter_ms) && isnan(h->t_fail_ms);
    if (isnan(h->t_enter_ms))
        r->held_ms = 0.0;
    else
        r->held_ms = (r->held_to_end ? h->t_last_ms : h->t_fail_ms) - h->t_enter_ms;
}

/* ====================================================================== */
/* The loops                                                              */
/* ====================================================================== */

void fes_width_study_options_init(fes_width_study_options *o)
{
    o->period_ms = FES_WIDTH_STUDY_PERIOD_MS_DEFAULT;
    o->i_ident_ma = FES_CONTROL_I_IDENT_DEFAULT_MA;
    o->i_max_ma = FES_CONTROL_I_MAX_DEFAULT_MA;
    o->pulse_width_us = 500.0;
    o->current_ma = FES_NAN;
    o->width_min_us = FES_CTL_WIDTH_MIN_DEFAULT_US;
    o->width_max_us = FES_CTL_WIDTH_MAX_DEFAULT_US;
    o->track_n = FES_WIDTH_STUDY_TRACK_N_DEFAULT;
    o->track_ms = FES_WIDTH_STUDY_TRACK_MS_DEFAULT;
    o->hold_n = FES_WIDTH_STUDY_HOLD_N_DEFAULT;
    o->hold_ms = FES_WIDTH_STUDY_HOLD_MS_DEFAULT;
    o->band = FES_BAND_HOLD_BAND_DEFAULT;
    o->out_ms = FES_BAND_HOLD_OUT_MS_DEFAULT;
    o->seed = 1;
    o->scale = 1.0;
    o->n_threads = 1;
}

int fes_width_study_loop(const fes_params *plant, const fes_width_study_options *o,
                         fes_actuate act, fes_control_options *loop, fes_error *err)
{
    if (!plant->has_width)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "the model has no width block: its force does not depend on "
                             "the pulse width");
    if (!(isfinite(o->i_max_ma) && o->i_max_ma > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "current limit %.9g mA: must be finite and > 0", o->i_max_ma);
    double cur = isnan(o->current_ma) ? o->i_ident_ma : o->current_ma;
    if (act == FES_ACTUATE_WIDTH && !(cur <= o->i_max_ma))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "current %.9g mA: above the limit %.9g mA", cur, o->i_max_ma);
    fes_study_loop_safe(plant, o->period_ms, o->pulse_width_us, loop);
    loop->i_ident_ma = o->i_ident_ma;
    loop->i_max_ma = o->i_max_ma;
    loop->gains = (fes_pid_gains){0.0, 0.0, 0.0};
    loop->pid.alpha_max = fes_ctl_alpha_max_for(plant, o->i_ident_ma, o->i_max_ma);
    if (act == FES_ACTUATE_WIDTH) {
        fes_ctl_actuation *a = &loop->actuation;
        a->actuate = FES_ACTUATE_WIDTH;
        a->current_ma = cur;
        a->width_min_us = o->width_min_us;
        a->width_max_us = o->width_max_us;
        /* the law's output is the fraction A/a_scale: its limit is the
         * fraction of the largest width, so the anti-windup sees it */
        loop->pid.alpha_max = fes_width_fraction(&plant->width, o->width_max_us);
    }
    return fes_ctl_check_actuation(&loop->actuation, plant, err);
}

/* ====================================================================== */
/* One session                                                            */
/* ====================================================================== */

int fes_width_study_session(const fes_params *plant, const fes_ref *ref,
                            const fes_control_options *ctl, double band, double out_ms,
                            fes_width_session *res, fes_study_event_fn fn, void *ctx,
                            fes_error *err)
{
    memset(res, 0, sizeof *res);
    fes_band_hold h;
    int rc = fes_band_hold_init(&h, band, out_ms, FES_CONTROL_GRID_MS, err);
    if (rc < 0)
        return rc;
    fes_control *c = fes_control_alloc();
    if (!c)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    if ((rc = fes_control_set(c, plant, ref, ctl, err)) < 0)
        goto out;
    int by_width = ctl->actuation.actuate == FES_ACTUATE_WIDTH;
    /* the actuator's upper limit: what saturates */
    double limit = by_width ? ctl->actuation.width_max_us : ctl->i_max_ma;
    double q_sum = 0, q_held = FES_NAN, q_out = 0, q_last = 0, t_last_pulse = FES_NAN, w_sum = 0;
    double i_lo = FES_NAN, i_hi = FES_NAN, w_lo = FES_NAN, w_hi = FES_NAN;
    res->t_sat_first_ms = FES_NAN;
    res->t_sat_from_ms = FES_NAN;
    fes_control_event ev;
    while ((rc = fes_control_next(c, &ev)) == FES_CONTINUE) {
        if (ev.kind == FES_CONTROL_EVENT_SAMPLE) {
            double t = ev.sample.t_ms;
            int failed = !isnan(h.t_fail_ms);
            if (!fes_band_hold_push(&h, t, ev.sample.ref_n, ev.sample.force_n) &&
                h.t_out_ms == t) {
                /* a stretch out of the band starts: the charge of the pulses
                 * before it (a pulse at t comes before the sample at t) */
                q_out = q_sum - (t_last_pulse == t ? q_last : 0.0);
            }
            if (!failed && !isnan(h.t_fail_ms))
                q_held = q_out;
        } else {
            const fes_control_pulse *p = &ev.pulse;
            /* the charge of what was commanded, pulse by pulse */
            double q = p->current_ma * p->width_us * 1e-3;
            q_sum += q;
            q_last = q;
            t_last_pulse = p->t_ms;
            w_sum += p->width_us;
            i_lo = res->n_pulses ? fmin(i_lo, p->current_ma) : p->current_ma;
            i_hi = res->n_pulses ? fmax(i_hi, p->current_ma) : p->current_ma;
            w_lo = res->n_pulses ? fmin(w_lo, p->width_us) : p->width_us;
            w_hi = res->n_pulses ? fmax(w_hi, p->width_us) : p->width_us;
            res->n_pulses++;
            double v = by_width ? p->width_us : p->current_ma;
            if (v >= limit * (1.0 - 1e-9)) {
                res->n_sat++;
                if (isnan(res->t_sat_first_ms))
                    res->t_sat_first_ms = p->t_ms;
                if (isnan(res->t_sat_from_ms))
                    res->t_sat_from_ms = p->t_ms;
            } else {
                res->t_sat_from_ms = FES_NAN;
            }
        }
        if (fn && fn(&ev, FES_NAN, ctx) < 0) {
            rc = fes_error_set(err, FES_FAIL(FES_EBADFUNC), NULL, 0,
                               "the event callback aborted");
            goto out;
        }
    }
    if (rc < 0) {
        fes_error_set(err, rc, NULL, 0, rc == FES_ERANGE ? "the muscle's state became non-finite"
                                                         : "the closed loop failed");
        goto out;
    }
    fes_control_get_metrics(c, &res->metrics);
    fes_band_hold_get(&h, &res->hold);
    res->charge_uc = q_sum;
    res->charge_held_uc = isnan(res->hold.t_fail_ms) ? q_sum : q_held;
    res->charge_uc_per_s =
        res->metrics.duration_ms > 0 ? q_sum / (1e-3 * res->metrics.duration_ms) : FES_NAN;
    res->current_min_ma = i_lo;
    res->current_max_ma = i_hi;
    res->width_min_us = w_lo;
    res->width_max_us = w_hi;
    res->width_mean_us = res->n_pulses ? w_sum / (double)res->n_pulses : FES_NAN;
    rc = FES_OK;
out:
    fes_control_free(c);
    return rc;
}

/* ====================================================================== */
/* The tuning and the whole comparison                                    */
/* ====================================================================== */

int fes_width_study_tune(const fes_params *fresh, const fes_control_options *loop,
                         double f_op_n, unsigned long seed, double scale, size_t n_threads,
                         fes_study_tuned *out, double *lb, double *ub, fes_error *err)
{
    fes_tune_fopdt fit;
    fes_pid_gains simc;
    int rc = fes_tune_baseline(fresh, loop, f_op_n, &fit, &simc, NULL, err);
    if (rc < 0)
        return rc;
    double k = FES_WIDTH_STUDY_BOX_FACTOR;
    double l[FES_TUNE_DIM] = {0.0, 0.0, 0.0};
    double u[FES_TUNE_DIM] = {k * simc.Kp, k * simc.Ki, k * simc.Kp};
    if (!(u[0] > 0 && u[1] > 0 && isfinite(u[0]) && isfinite(u[1])))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "the loop's SIMC gains (Kp %.9g, Ki %.9g) give no search box",
                             simc.Kp, simc.Ki);
    if (lb)
        memcpy(lb, l, sizeof l);
    if (ub)
        memcpy(ub, u, sizeof u);
    return fes_study_tune_box(fresh, loop, l, u, seed, scale, n_threads, out, err);
}

/* The sessions' lengths: scaled, at least two times out of the band and 1 s,
 * so that a hold can be entered and lost. */
static double scaled_ms(double ms, const fes_width_study_options *o)
{
    double v = ms * o->scale;
    double least = fmax(2.0 * o->out_ms, 1000.0);
    return v < least ? fmin(least, ms) : v;
}

static int check_options(const fes_width_study_options *o, fes_error *err)
{
    const char *bad = NULL;
    double v = 0;
    if (!(isfinite(o->period_ms) && o->period_ms > 0))
        bad = "period", v = o->period_ms;
    else if (!(isfinite(o->track_n) && o->track_n > 0))
        bad = "tracking force", v = o->track_n;
    else if (!(isfinite(o->track_ms) && o->track_ms > 0))
        bad = "tracking length", v = o->track_ms;
    else if (!(isfinite(o->hold_n) && o->hold_n > 0))
        bad = "hold force", v = o->hold_n;
    else if (!(isfinite(o->hold_ms) && o->hold_ms > 0))
        bad = "hold length", v = o->hold_ms;
    else if (!(isfinite(o->scale) && o->scale > 0 && o->scale <= 1))
        bad = "scale", v = o->scale;
    if (bad)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "%s %.9g: must be finite and "
                             "> 0%s", bad, v, strcmp(bad, "scale") ? "" : " and <= 1");
    if (!(isfinite(o->width_min_us) && isfinite(o->width_max_us) && o->width_min_us >= 0 &&
          o->width_min_us < o->width_max_us))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "width limits %.9g .. %.9g us: need 0 <= min < max", o->width_min_us,
                             o->width_max_us);
    return FES_OK;
}

int fes_width_study_run(const fes_params *plant, const fes_width_study_options *o,
                        const fes_ref *track, fes_width_study_result *r, fes_error *err)
{
    memset(r, 0, sizeof *r);
    int rc = check_options(o, err);
    if (rc < 0)
        return rc;
    fes_params fresh = *plant;
    fresh.has_fatigue = 0;
    for (int a = 0; a < FES_WIDTH_STUDY_NACT; a++)
        if ((rc = fes_width_study_loop(plant, o, (fes_actuate)a, &r->loop[a], err)) < 0)
            return rc;
    fes_ref *ref[FES_WIDTH_STUDY_NREF] = {fes_ref_alloc(), fes_ref_alloc()};
    if (!ref[0] || !ref[1]) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        goto out;
    }
    if (!track)
        rc = fes_ref_add_hold(ref[0], o->track_n, scaled_ms(o->track_ms, o), err);
    if (rc < 0 || (rc = fes_ref_add_hold(ref[1], o->hold_n, scaled_ms(o->hold_ms, o), err)) < 0)
        goto out;
    for (int a = 0; a < FES_WIDTH_STUDY_NACT; a++) {
        if ((rc = fes_width_study_tune(&fresh, &r->loop[a], o->hold_n, o->seed, o->scale,
                                       o->n_threads, &r->tuned[a], r->box_lb[a], r->box_ub[a],
                                       err)) < 0)
            goto out;
        r->loop[a].gains = r->tuned[a].gains;
        for (int k = 0; k < FES_WIDTH_STUDY_NREF; k++) {
            const fes_ref *rk = k == 0 && track ? track : ref[k];
            if ((rc = fes_width_study_session(plant, rk, &r->loop[a], o->band, o->out_ms,
                                              &r->s[a][k], NULL, NULL, err)) < 0)
                goto out;
            r->duration_ms[k] = r->s[a][k].metrics.duration_ms;
        }
    }
    rc = FES_OK;
out:
    fes_ref_free(ref[0]);
    fes_ref_free(ref[1]);
    return rc;
}
