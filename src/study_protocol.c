/*
 * study_protocol.c - the experiments of `fes study` (fes/study_protocol.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fes/study.h"
#include "fes/study_protocol.h"
#include "fes/tune.h"
#include "fes_internal.h"

const double fes_study_tune_levels_n[FES_STUDY_TUNE_NREF] = {80.0, 120.0, 150.0};

int fes_protocol_on_off(fes_train *tr, size_t n, double alpha, fes_error *err)
{
    fes_train_clear(tr);
    for (size_t i = 0; i < n; i++) {
        for (int k = 0; k < FES_ON_OFF_PULSES; k++) {
            int rc = fes_train_add_pulse(tr, FES_ON_OFF_CYCLE_MS * (double)i +
                                                 FES_ON_OFF_INTERVAL_MS * k,
                                         alpha, (double)NAN, err);
            if (rc < 0)
                return rc;
        }
    }
    return fes_train_set_end(tr, FES_ON_OFF_CYCLE_MS * (double)n, err);
}

size_t fes_study_scaled(size_t n, double scale, size_t least)
{
    double v = floor((double)n * scale + 0.5);
    return v < (double)least ? least : (size_t)v;
}

void fes_study_loop_safe(const fes_params *plant, double period_ms, double pulse_width_us,
                         fes_control_options *o)
{
    fes_control_options_init(o);
    o->period_ms = period_ms;
    o->pulse_width_us = pulse_width_us;
    o->pid.alpha_max = fes_ctl_alpha_max_for(plant, o->i_ident_ma, o->i_max_ma);
}

void fes_study_loop_paper(const fes_params *plant, double period_ms, double pulse_width_us,
                          fes_control_options *o)
{
    fes_study_loop_safe(plant, period_ms, pulse_width_us, o);
    fes_pid_options_paper(&o->pid);
}

int fes_study_tune(const fes_params *fresh, const fes_control_options *loop,
                   unsigned long seed, double scale, size_t n_threads, fes_study_tuned *out,
                   fes_error *err)
{
    return fes_study_tune_box(fresh, loop, NULL, NULL, seed, scale, n_threads, out, err);
}

int fes_study_tune_box(const fes_params *fresh, const fes_control_options *loop,
                       const double *lb, const double *ub, unsigned long seed, double scale,
                       size_t n_threads, fes_study_tuned *out, fes_error *err)
{
    fes_ref *refs[FES_STUDY_TUNE_NREF] = {NULL};
    fes_tune *t = fes_tune_alloc();
    int rc = FES_ENOMEM;
    if (!t)
        goto out;
    for (int i = 0; i < FES_STUDY_TUNE_NREF; i++) {
        rc = FES_ENOMEM;
        if (!(refs[i] = fes_ref_alloc()))
            goto out;
        if ((rc = fes_ref_add_hold(refs[i], fes_study_tune_levels_n[i], FES_STUDY_TUNE_HOLD_MS,
                                   err)) < 0)
            goto out;
    }
    fes_tune_options o;
    fes_tune_options_init(&o);
    o.pso.seed = seed;
    o.pso.max_iter = fes_study_scaled(o.pso.max_iter, scale, 5);
    o.pso.n_threads = n_threads;
    for (int d = 0; d < FES_TUNE_DIM; d++) {
        if (lb)
            o.lb[d] = lb[d];
        if (ub)
            o.ub[d] = ub[d];
    }
    const fes_ref *const cr[FES_STUDY_TUNE_NREF] = {refs[0], refs[1], refs[2]};
    if ((rc = fes_tune_set(t, fresh, cr, FES_STUDY_TUNE_NREF, loop, &o, err)) < 0)
        goto out;
    fes_tune_result r;
    if ((rc = fes_tune_run(t, &r)) < 0) {
        fes_error_set(err, rc, NULL, 0, "tuning failed");
        goto out;
    }
    out->gains = r.best;
    out->mse = r.score.mse;
    out->evals = r.evals;
    fes_pid_gains t1;
    fes_pid_gains_table1(&t1);
    fes_tune_score sc;
    if ((rc = fes_tune_eval(t, &t1, &sc, NULL)) < 0)
        goto out;
    out->mse_table1 = sc.mse;
    rc = FES_OK;
out:
    if (rc == FES_ENOMEM)
        fes_error_set(err, rc, NULL, 0, "out of memory");
    for (int i = 0; i < FES_STUDY_TUNE_NREF; i++)
        fes_ref_free(refs[i]);
    fes_tune_free(t);
    return rc;
}

static void set_strategy(fes_study_strategy *st, const char *key, const char *label,
                         const fes_control_options *ctl)
{
    memset(st, 0, sizeof *st);
    st->key = key;
    st->label = label;
    st->ctl = *ctl;
    st->alpha = (double)NAN;
}

int fes_study_strategies(const fes_params *plant, const fes_control_options *safe,
                         const fes_control_options *paper, double target_n,
                         const fes_pid_gains *paper_gains, const fes_pid_gains *safe_gains,
                         fes_study_strategy out[FES_STUDY_N_STRATEGIES], fes_error *err)
{
    fes_study_strategy *st = out;
    set_strategy(&st[0], "constant", "constant amplitude (open loop)", safe);
    int rc = fes_strategy_constant(plant, safe, target_n, &st[0].ctl, &st[0].alpha, err);
    if (rc < 0)
        return rc;
    set_strategy(&st[1], "paper_table1", "paper's PID (Table 1, literal loop)", paper);
    fes_pid_gains_table1(&st[1].ctl.gains);
    set_strategy(&st[2], "pso_paper", "PSO-tuned PID (paper loop)", paper);
    st[2].ctl.gains = *paper_gains;
    set_strategy(&st[3], "table1_safe", "Table 1 gains, safe loop (130 mA, clamp)", safe);
    fes_pid_gains_table1(&st[3].ctl.gains);
    set_strategy(&st[4], "pso_safe", "PSO-tuned PID, safe loop (knows the limits)", safe);
    st[4].ctl.gains = *safe_gains;
    return FES_OK;
}

double fes_study_endurance_ms(double duration_ms, double window_ms)
{
    return duration_ms < 2.0 * window_ms ? 2.0 * window_ms : duration_ms;
}

static const char *const nmpc_ref_names[FES_STUDY_NMPC_NREF] = {"staircase", "sine", "ramp"};

const char *fes_study_nmpc_ref_name(int i)
{
    return i >= 0 && i < FES_STUDY_NMPC_NREF ? nmpc_ref_names[i] : "?";
}

int fes_study_nmpc_condition(const fes_params *fresh, int c, double error_pct,
                             const double *noise_n, size_t n_noise, size_t delay_pulses,
                             fes_params *plant, fes_control_options *o, char *name, size_t cap,
                             fes_error *err)
{
    if (c < 0 || c >= FES_STUDY_NMPC_NCOND)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "comparison condition %d: there are %d", c, FES_STUDY_NMPC_NCOND);
    double e = 1e-2 * error_pct;
    *plant = *fresh;
    switch (c) {
    case 1:
    case 2: {
        double f = c == 1 ? 1.0 + e : 1.0 - e; /* A+, tau1-, Km+ or the other way */
        plant->A = fresh->A * f;
        plant->tau1_ms = fresh->tau1_ms * (2.0 - f);
        plant->Km = fresh->Km * f;
        plant->R0 = fresh->R0 + (plant->Km - fresh->Km);
        snprintf(name, cap, "A%c tau1%c Km%c %.0f %%", c == 1 ? '+' : '-', c == 1 ? '-' : '+',
                 c == 1 ? '+' : '-', error_pct);
        break;
    }
    case 3:
        o->noise_sd_n = n_noise ? noise_n[n_noise - 1] : 2.0;
        snprintf(name, cap, "noise %g N", o->noise_sd_n);
        break;
    case 4:
        o->delay_pulses = delay_pulses ? delay_pulses : 1;
        snprintf(name, cap, "delay %zu pulse%s", o->delay_pulses, o->delay_pulses > 1 ? "s" : "");
        break;
    default: snprintf(name, cap, "nominal"); break;
    }
    return FES_OK;
}

int fes_study_nmpc_ref(fes_ref *ref, int i, fes_error *err)
{
    fes_ref_clear(ref);
    int rc = FES_OK;
    switch (i) {
    case 0:
        for (int k = 0; k < 3 && rc >= 0; k++)
            rc = fes_ref_add_hold(ref, 80.0 + 50.0 * k, 1000.0, err);
        return rc;
    case 1:
        /* knots every 10 ms: the interpolated sine is within 0.02 N of sin() */
        for (int k = 0; k <= 300 && rc >= 0; k++) {
            double t = 10.0 * k;
            rc = fes_ref_add_knot(ref, t, 100.0 + 40.0 * sin(6.283185307179586 * t / 1000.0), err);
        }
        return rc;
    case 2:
        if ((rc = fes_ref_add_knot(ref, 0.0, 0.0, err)) < 0 ||
            (rc = fes_ref_add_knot(ref, 1000.0, 120.0, err)) < 0)
            return rc;
        return fes_ref_add_knot(ref, 3000.0, 120.0, err);
    default:
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "comparison reference %d: there are %d", i, FES_STUDY_NMPC_NREF);
    }
}

int fes_study_nmpc_pair(const fes_params *model, const fes_params *plant, const fes_ref *ref,
                        const fes_control_options *loop, double mse[2], fes_error *err)
{
    fes_control *c = fes_control_alloc();
    if (!c)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    fes_control_options o = *loop;
    o.has_plant = 1;
    o.plant = *plant;
    int rc = FES_OK;
    for (int k = 0; k < 2 && rc >= 0; k++) {
        o.controller = k ? FES_CONTROL_LAW_NMPC : FES_CONTROL_LAW_PID;
        if ((rc = fes_control_set(c, model, ref, &o, err)) >= 0 && (rc = fes_control_run(c)) >= 0) {
            fes_control_metrics m;
            fes_control_get_metrics(c, &m);
            mse[k] = m.mse;
        }
    }
    fes_control_free(c);
    return rc;
}
