/*
 * study_knee.c - the knee part of `fes study` (fes/study_knee.h): the
 * references the muscle can hold, the PID tuned on the fresh muscle, and
 * the PID and the NMPC holding the staircase while the muscle tires.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>
#include <time.h>

#include "fes/ctl.h"
#include "fes/joint.h"
#include "fes/ref.h"
#include "fes/sim.h"
#include "fes/study_knee.h"
#include "fes/tune.h"
#include "fes_internal.h"

const double fes_knee_study_depth[FES_KNEE_STUDY_NSTEP] = {0.30, 0.70, 0.50};


const char *fes_knee_study_ctl_name(int i)
{
    static const char *const names[FES_KNEE_STUDY_NCTL] = {"pid", "nmpc_fresh_model",
                                                           "nmpc_fatigue_model"};
    return i >= 0 && i < FES_KNEE_STUDY_NCTL ? names[i] : NULL;
}

void fes_knee_study_options_init(fes_knee_study_options *o)
{
    o->period_ms = 25.0;
    o->pulse_width_us = 500.0;
    o->step_ms = 3000.0;
    o->cycles = 4;
    o->reach = 0.5;
    o->tail_ms = 500.0;
    o->tol_deg = 3.0;
    o->seed = 1;
    o->scale = 1.0;
    o->n_threads = 1;
}

void fes_knee_study_loop(const fes_params *plant, const fes_knee_study_options *o,
                         fes_control_options *loop)
{
    fes_study_loop_safe(plant, o->period_ms, o->pulse_width_us, loop);
    loop->angle = 1;
    loop->angle_min_deg = 0.0;
}

static int bad(fes_error *err, const char *what, double v, const char *rule)
{
    return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "knee study %s %.9g: %s", what, v,
                         rule);
}

static int check(const fes_params *plant, const fes_knee_study_options *o, fes_error *err)
{
    if (!plant->has_joint)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "knee study: the plant has no joint (add --joint knee)");
    if (!(isfinite(o->period_ms) && o->period_ms > 0 && o->period_ms <= 1000))
        return bad(err, "period", o->period_ms, "must be finite, > 0 and <= 1000 ms");
    if (!(isfinite(o->tail_ms) && o->tail_ms > 0))
        return bad(err, "tail", o->tail_ms, "must be finite and > 0 ms");
    if (!(isfinite(o->step_ms) && o->step_ms >= 2 * o->tail_ms && o->step_ms <= 600000))
        return bad(err, "step", o->step_ms, "must be at least twice the tail and <= 600 s");
    if (o->cycles < 1 || o->cycles > FES_KNEE_STUDY_MAX_CYCLES)
        return bad(err, "cycles", (double)o->cycles, "must be 1 to 100");
    if (!(o->reach > 0 && o->reach <= 1))
        return bad(err, "reach", o->reach, "must be in (0, 1]");
    if (!(isfinite(o->tol_deg) && o->tol_deg > 0))
        return bad(err, "tolerance", o->tol_deg, "must be finite and > 0 deg");
    if (!(o->scale > 0 && o->scale <= 1))
        return bad(err, "scale", o->scale, "must be in (0, 1]");
    return FES_OK;
}

double fes_knee_study_steady_deg(const fes_params *p, const fes_control_options *loop,
                                 double alpha)
{
    fes_sim s;
    if (fes_sim_init(&s, p, loop->dt_max_ms, NULL) < 0 ||
        fes_sim_set_i_ident(&s, loop->i_ident_ma) < 0)
        return FES_NAN;
    const double T = loop->period_ms, end = 4000.0, from = 3000.0;
    const double current = fmin(alpha * loop->i_ident_ma, loop->i_max_ma);
    const double scale =
        p->has_recruitment ? fes_ctl_scale_for(p, loop->i_ident_ma, current) : alpha;
    double sum = 0.0;
    size_t n = 0;
    for (size_t k = 0;; k++) {
        double tk = (double)k * T;
        if (tk >= end)
            break;
        /* the mean over the last second, on the 1 ms grid up to the pulse */
        for (double t = ceil(fmax(from, tk - T + 1e-9)); t < tk; t += 1.0) {
            if (fes_sim_advance(&s, t) < 0)
                return FES_NAN;
            sum += fes_sim_theta_deg(&s);
            n++;
        }
        if (fes_sim_advance(&s, tk) < 0 || fes_sim_pulse_w(&s, scale, loop->pulse_width_us) < 0)
            return FES_NAN;
    }
    for (double t = fmax(from, ceil(fes_sim_last_pulse_ms(&s) + 1e-9)); t <= end; t += 1.0) {
        if (fes_sim_advance(&s, t) < 0)
            return FES_NAN;
        sum += fes_sim_theta_deg(&s);
        n++;
    }
    return n ? sum / (double)n : FES_NAN;
}

/* The staircase: `cycles` times the three levels, step_ms each. */
static int staircase(fes_ref *ref, const double *levels, size_t cycles, double step_ms,
                     fes_error *err)
{
    fes_ref_clear(ref);
    for (size_t c = 0; c < cycles; c++)
        for (int i = 0; i < FES_KNEE_STUDY_NSTEP; i++) {
            int rc = fes_ref_add_hold(ref, levels[i], step_ms, err);
            if (rc < 0)
                return rc;
        }
    return FES_OK;
}

static double now_s(void)
{
    struct timespec ts;
    timespec_get(&ts, TIME_UTC);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* One session: model p (the NMPC's; the plant unless loop->has_plant). */
static int session(const fes_params *p, const fes_ref *ref, const fes_control_options *loop,
                   const fes_knee_study_options *o, size_t cycles, fes_knee_study_session *out,
                   int k, fes_knee_study_event_fn fn, void *ctx, fes_error *err)
{
    fes_control *c = fes_control_alloc();
    if (!c)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "knee study: out of memory");
    memset(out, 0, sizeof *out);
    const size_t n_steps = cycles * FES_KNEE_STUDY_NSTEP;
    const double cycle_ms = o->step_ms * FES_KNEE_STUDY_NSTEP;
    double e2[2] = {0, 0}, isum[2] = {0, 0};
    size_t ne[2] = {0, 0}, ni[2] = {0, 0};
    for (size_t i = 0; i < n_steps; i++)
        out->tail_err_deg[i] = 0.0;
    double t0 = now_s();
    int rc = fes_control_set(c, p, ref, loop, err);
    if (rc < 0)
        goto done;
    fes_control_event ev;
    while ((rc = fes_control_next(c, &ev)) == FES_CONTINUE) {
        if (fn && fn(k, &ev, ctx) < 0) {
            rc = fes_error_set(err, FES_FAIL(FES_EBADFUNC), NULL, 0,
                               "knee study: the output aborted the session");
            goto done;
        }
        if (ev.kind == FES_CONTROL_EVENT_PULSE) {
            /* the first cycle and the last one (the same with one cycle) */
            double t = ev.pulse.t_ms;
            if (t < cycle_ms)
                isum[0] += ev.pulse.current_ma, ni[0]++;
            if (t >= cycle_ms * (double)(cycles - 1))
                isum[1] += ev.pulse.current_ma, ni[1]++;
            continue;
        }
        const fes_control_sample *s = &ev.sample;
        double e = s->ref_n - s->theta_deg;
        size_t step = (size_t)(s->t_ms / o->step_ms);
        if (step >= n_steps)
            step = n_steps - 1; /* the closing sample at D */
        double end = (double)(step + 1) * o->step_ms;
        if (s->t_ms >= end - o->tail_ms)
            out->tail_err_deg[step] = fmax(out->tail_err_deg[step], fabs(e));
        if (s->t_ms < cycle_ms)
            e2[0] += e * e, ne[0]++;
        if (s->t_ms >= cycle_ms * (double)(cycles - 1))
            e2[1] += e * e, ne[1]++;
    }
    if (rc < 0) {
        fes_error_set(err, rc, NULL, 0, "knee study: the %s session failed",
                      loop->controller == FES_CONTROL_LAW_NMPC ? "NMPC" : "PID");
        goto done;
    }
    fes_control_get_metrics(c, &out->metrics);
    out->n_steps = n_steps;
    for (size_t i = 0; i < n_steps; i++)
        out->n_held += out->tail_err_deg[i] <= o->tol_deg;
    out->mse_first_deg2 = ne[0] ? e2[0] / (double)ne[0] : FES_NAN;
    out->mse_last_deg2 = ne[1] ? e2[1] / (double)ne[1] : FES_NAN;
    out->current_first_ma = ni[0] ? isum[0] / (double)ni[0] : FES_NAN;
    out->current_last_ma = ni[1] ? isum[1] / (double)ni[1] : FES_NAN;
    rc = FES_OK;
done:
    out->decide_s = now_s() - t0;
    fes_control_free(c);
    return rc;
}

static int tune_pid(const fes_params *fresh, const fes_ref *cycle, const fes_control_options *loop,
                    const fes_knee_study_options *o, fes_study_tuned *out, fes_error *err)
{
    fes_tune *t = fes_tune_alloc();
    if (!t)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "knee study: out of memory");
    fes_tune_options to;
    fes_tune_options_init(&to);
    to.pso.seed = o->seed;
    to.pso.max_iter = fes_study_scaled(to.pso.max_iter, o->scale, 5);
    to.refine_evals = fes_study_scaled(to.refine_evals, o->scale, 20);
    to.pso.n_threads = o->n_threads;
    fes_tune_options_angle(&to);
    const fes_ref *const refs[1] = {cycle};
    int rc = fes_tune_set(t, fresh, refs, 1, loop, &to, err);
    fes_tune_result r;
    if (rc >= 0 && (rc = fes_tune_run(t, &r)) < 0)
        fes_error_set(err, rc, NULL, 0, "knee study: the tuning failed");
    if (rc >= 0) {
        out->gains = r.best;
        out->mse = r.score.mse;
        out->mse_table1 = FES_NAN;
        out->evals = r.evals;
        rc = FES_OK;
    }
    fes_tune_free(t);
    return rc;
}

int fes_knee_study_run(const fes_params *plant, const fes_knee_study_options *o,
                       fes_knee_study_result *r, fes_knee_study_event_fn fn, void *ctx,
                       fes_error *err)
{
    int rc = check(plant, o, err);
    if (rc < 0)
        return rc;
    memset(r, 0, sizeof *r);
    fes_params fresh = *plant;
    fresh.has_fatigue = 0;
    fes_control_options loop;
    fes_knee_study_loop(plant, o, &loop);
    r->alpha_max = loop.pid.alpha_max;
    r->theta_rest_deg = fes_knee_study_steady_deg(&fresh, &loop, 0.0);
    r->theta_reach_deg = fes_knee_study_steady_deg(&fresh, &loop, o->reach * loop.pid.alpha_max);
    const double span = r->theta_rest_deg - r->theta_reach_deg;
    if (!(isfinite(span) && span >= 4 * o->tol_deg))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "knee study: %.3g x the current limit holds the knee at %.4g deg "
                             "against %.4g deg at rest: too little movement for steps %.3g deg "
                             "wide",
                             o->reach, r->theta_reach_deg, r->theta_rest_deg, o->tol_deg);
    for (int i = 0; i < FES_KNEE_STUDY_NSTEP; i++)
        r->levels_deg[i] = r->theta_rest_deg - fes_knee_study_depth[i] * span;
    r->cycles = fes_study_scaled(o->cycles, o->scale, 1);
    r->duration_ms = (double)r->cycles * FES_KNEE_STUDY_NSTEP * o->step_ms;

    fes_ref *cycle = fes_ref_alloc(), *ref = fes_ref_alloc();
    rc = FES_FAIL(FES_ENOMEM);
    if (!cycle || !ref) {
        fes_error_set(err, rc, NULL, 0, "knee study: out of memory");
        goto out;
    }
    if ((rc = staircase(cycle, r->levels_deg, 1, o->step_ms, err)) < 0 ||
        (rc = staircase(ref, r->levels_deg, r->cycles, o->step_ms, err)) < 0 ||
        (rc = tune_pid(&fresh, cycle, &loop, o, &r->pid, err)) < 0)
        goto out;
    for (int k = 0; k < FES_KNEE_STUDY_NCTL; k++) {
        fes_control_options lo = loop;
        lo.gains = r->pid.gains;
        lo.controller = k ? FES_CONTROL_LAW_NMPC : FES_CONTROL_LAW_PID;
        /* k = 1: the NMPC's model is the fresh muscle, the plant tires */
        lo.has_plant = k == 1;
        lo.plant = *plant;
        if ((rc = session(k == 1 ? &fresh : plant, ref, &lo, o, r->cycles, &r->s[k],
                          k, fn, ctx, err)) < 0)
            goto out;
    }
    rc = FES_OK;
out:
    fes_ref_free(cycle);
    fes_ref_free(ref);
    return rc;
}
