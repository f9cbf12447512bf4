/*
 * result_json.c - results as JSON (fes/result_json.h): the command's --json
 * and the Python module's dicts both come from here.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "fes/result_json.h"
#include "fes/model_json.h"
#include "fes/names.h"
#include "fes/pid.h"
#include "fes/pso.h"

/* JSON has no NaN or infinity: a number that is not finite is unknown. */
static json_t *num(double v) { return isfinite(v) ? json_real(v) : json_null(); }

/* json_object_set_new that remembers a failure instead of returning it. */
static void set(json_t *o, const char *key, json_t *v, int *bad)
{
    if (!v || json_object_set_new(o, key, v) < 0)
        *bad = 1;
}

static void append(json_t *a, json_t *v, int *bad)
{
    if (!v || json_array_append_new(a, v) < 0)
        *bad = 1;
}

static int offset_free(const fes_fit_result *res)
{
    for (size_t k = 0; k < res->nfree; k++)
        if (res->which[k] == FES_IP_OFFSET)
            return 1;
    return 0;
}

static json_t *method_json(const fes_fit_options *o, const fes_fit_result *res, double seconds)
{
    return json_pack("{s:s,s:I,s:I,s:I,s:I,s:s,s:I,s:s,s:s,s:I,s:o,s:b,s:o}", "pso",
                     fes_pso_variant_name(o->variant), "swarm", (json_int_t)o->swarm, "iters",
                     (json_int_t)o->iters, "runs", (json_int_t)o->runs, "runs_ran",
                     (json_int_t)res->nruns, "stop", fes_fit_stop_name(res->stop), "seed",
                     (json_int_t)o->seed, "refine", fes_fit_refine_name(o->refine_lm), "space",
                     fes_fit_space_name((int)o->space), "evaluations", (json_int_t)res->evals,
                     "seconds", num(seconds), "staged", res->staged, "fresh_ms",
                     res->staged ? num(o->fresh_ms) : json_null());
}

int fes_fit_result_json(const fes_ident *id, const fes_fit_options *o,
                        const fes_fit_result *res, double seconds, json_t *root)
{
    if (!root)
        return FES_ENOMEM;
    const fes_params *p = &res->params;
    int bad = 0, with_offset = offset_free(res);
    double lb[FES_IP_COUNT], ub[FES_IP_COUNT];
    fes_ident_bounds(id, lb, ub);
    set(root, "method", method_json(o, res, seconds), &bad);
    json_t *jfree = json_array(), *jb = json_object(), *jse = json_object(),
           *jflags = json_object(), *jcorr = json_object(), *jsd = json_object(),
           *jnote = json_object();
    if (!jfree || !jb || !jse || !jflags || !jcorr || !jsd || !jnote)
        bad = 1;
    for (size_t k = 0; !bad && k < res->nfree; k++) {
        const char *nm = fes_iparam_name(p, res->which[k]);
        append(jfree, json_string(nm), &bad);
        set(jb, nm, json_pack("[o,o]", num(lb[k]), num(ub[k])), &bad);
        /* no number where the se is not meaningful, and the reason beside it */
        const char *note = fes_fit_se_note(res, k);
        set(jse, nm, note ? json_null() : num(res->se[k]), &bad);
        if (note)
            set(jnote, nm, json_string(note), &bad);
        set(jsd, nm, num(res->sd[k]), &bad);
        json_t *fl = json_array();
        for (int f = 0; fl && fes_fit_flag_name(f); f++)
            if (res->flags[k] & (1 << f))
                append(fl, json_string(fes_fit_flag_name(f)), &bad);
        set(jflags, nm, fl, &bad);
        json_t *row = json_object();
        for (size_t j = 0; row && j < res->nfree; j++)
            set(row, fes_iparam_name(p, res->which[j]), num(res->corr[k][j]), &bad);
        set(jcorr, nm, row, &bad);
    }
    set(root, "free", jfree, &bad);
    set(root, "bounds", jb, &bad);
    if (fes_model_to_json(p, root) < 0)
        bad = 1;
    if (with_offset)
        set(root, "offset_n", num(res->offset_n), &bad);
    set(root, "G", num(res->G), &bad);
    set(root, "rmse", num(sqrt(res->G)), &bad);
    set(root, "n_samples", json_integer((json_int_t)res->n_samples), &bad);
    if (o->refine_lm) {
        set(root, "se", jse, &bad);
        set(root, "se_note", jnote, &bad);
        set(root, "correlation", jcorr, &bad);
        set(root, "condition_number", num(res->cond), &bad);
    } else {
        json_decref(jse);
        json_decref(jnote);
        json_decref(jcorr);
    }
    set(root, "flags", jflags, &bad);
    json_t *runs = json_array();
    for (size_t r = 0; runs && !bad && r < res->nruns; r++) {
        fes_params rp;
        double roff;
        fes_ident_params(id, res->runs[r].x, &rp, &roff);
        json_t *jr = json_pack("{s:o,s:o,s:o,s:I,s:I,s:I}", "params", fes_model_params_json(&rp),
                               "G", num(res->runs[r].G), "G_pso", num(res->runs[r].G_pso),
                               "seed", (json_int_t)(o->seed + r), "evals",
                               (json_int_t)res->runs[r].evals, "lm_iters",
                               (json_int_t)res->runs[r].lm_iters);
        if (jr && with_offset)
            set(jr, "offset_n", num(roff), &bad);
        append(runs, jr, &bad);
    }
    set(root, "runs", runs, &bad);
    fes_params mean_p;
    fes_ident_params(id, res->mean, &mean_p, NULL);
    set(root, "mean", fes_model_params_json(&mean_p), &bad);
    set(root, "sd", jsd, &bad);
    set(root, "G_mean", num(res->G_mean), &bad);
    set(root, "G_sd", num(res->G_sd), &bad);
    return bad ? FES_ENOMEM : FES_OK;
}

json_t *fes_control_settings_json(const fes_params *p, const fes_control_options *o)
{
    const fes_pid_options *po = &o->pid;
    json_t *j = json_pack("{s:o,s:o,s:o,s:s,s:o,s:s,s:s,s:o,s:I,s:o,s:o,s:b,s:I,s:o,s:I}",
                          "period_ms", num(o->period_ms), "alpha_min", num(po->alpha_min),
                          "alpha_max", num(po->alpha_max), "anti_windup",
                          fes_pid_anti_windup_name((int)po->anti_windup), "kb", num(po->kb),
                          "derivative", fes_pid_derivative_name((int)po->derivative),
                          "integral", fes_pid_integral_name((int)po->integral), "rate_max",
                          num(po->rate_max), "soft_start_pulses",
                          (json_int_t)po->soft_start_pulses, "i_ident_ma", num(o->i_ident_ma),
                          "i_max_ma", num(o->i_max_ma), "recruitment", p->has_recruitment,
                          "delay_pulses", (json_int_t)o->delay_pulses, "noise_sd_n",
                          num(o->noise_sd_n), "noise_seed", (json_int_t)o->noise_seed);
    if (!j)
        return NULL;
    const fes_ctl_actuation *a = &o->actuation;
    int w = a->actuate == FES_ACTUATE_WIDTH, bad = 0;
    set(j, "actuate", json_string(fes_actuate_name(w ? FES_ACTUATE_WIDTH : FES_ACTUATE_CURRENT)), &bad);
    set(j, "current_ma", w ? num(a->current_ma) : json_null(), &bad);
    set(j, "width_min_us", w ? num(a->width_min_us) : json_null(), &bad);
    set(j, "width_max_us", w ? num(a->width_max_us) : json_null(), &bad);
    if (bad) {
        json_decref(j);
        return NULL;
    }
    return j;
}

/* {Kp, Ki, Kd, mse, cost, effort, mse_per_ref} of gains g on t. */
static json_t *scored(fes_tune *t, const fes_pid_gains *g, size_t n, double *mse)
{
    fes_tune_score s;
    if (fes_tune_eval(t, g, &s, mse) < 0) {
        s.mse = s.cost = s.effort = (double)NAN;
        for (size_t r = 0; r < n; r++)
            mse[r] = (double)NAN;
    }
    json_t *per = json_array();
    for (size_t r = 0; per && r < n; r++)
        if (json_array_append_new(per, num(mse[r])) < 0)
            break;
    return json_pack("{s:f,s:f,s:f,s:o,s:o,s:o,s:o}", "Kp", g->Kp, "Ki", g->Ki, "Kd", g->Kd,
                     "mse", num(s.mse), "cost", num(s.cost), "effort", num(s.effort),
                     "mse_per_ref", per ? per : json_null());
}

static json_t *gains_stats(const fes_pid_gains *g, double mse, double cost)
{
    return json_pack("{s:o,s:o,s:o,s:o,s:o}", "Kp", num(g->Kp), "Ki", num(g->Ki), "Kd",
                     num(g->Kd), "mse", num(mse), "cost", num(cost));
}

static json_t *refine_json(const fes_tune_result *res)
{
    if (res->refine == FES_TUNE_REFINE_NONE)
        return json_pack("{s:s}", "method", "none");
    return json_pack("{s:s,s:s,s:o,s:o,s:I}", "method", fes_tune_refine_name(res->refine),
                     "from", fes_tune_from_name(res->refine_from), "pso_mse",
                     num(res->pso_score.mse), "pso_cost", num(res->pso_score.cost), "evals",
                     (json_int_t)res->refine_evals);
}

json_t *fes_tune_result_json(fes_tune *t, const fes_tune_result *res, const fes_params *p,
                             const fes_control_options *ctl, const fes_tune_options *o,
                             fes_pso_variant v, unsigned long long seed, double seconds,
                             const char *const *ref_names, fes_error *baseline_err)
{
    size_t n = fes_tune_ref_count(t);
    double *mse = malloc((n ? n : 1) * sizeof *mse);
    json_t *root = json_object();
    if (!mse || !root) {
        free(mse);
        json_decref(root);
        return NULL;
    }
    int bad = 0;
    set(root, "Kp", json_real(res->best.Kp), &bad);
    set(root, "Ki", json_real(res->best.Ki), &bad);
    set(root, "Kd", json_real(res->best.Kd), &bad);
    set(root, "mse", num(res->score.mse), &bad);
    set(root, "cost", num(res->score.cost), &bad);
    set(root, "effort", num(res->score.effort), &bad);
    fes_tune_score s;
    if (fes_tune_eval(t, &res->best, &s, mse) < 0)
        for (size_t r = 0; r < n; r++)
            mse[r] = (double)NAN;
    json_t *per = json_array(), *on_bound = json_object(), *bounds = json_object();
    for (size_t r = 0; per && r < n; r++)
        append(per, num(mse[r]), &bad);
    set(root, "mse_per_ref", per, &bad);
    for (int d = 0; on_bound && bounds && d < FES_TUNE_DIM; d++) {
        set(on_bound, fes_tune_gain_name(d), json_boolean(res->on_bound[d]), &bad);
        set(bounds, fes_tune_gain_name(d), json_pack("[f,f]", o->lb[d], o->ub[d]), &bad);
    }
    set(root, "on_bound", on_bound, &bad);
    json_t *runs = json_array();
    for (size_t i = 0; runs && i < res->n_runs; i++) {
        fes_pid_gains g;
        fes_tune_score rs;
        fes_tune_get_run(t, i, &g, &rs);
        append(runs,
               json_pack("{s:I,s:f,s:f,s:f,s:o,s:o}", "seed", (json_int_t)(seed + i), "Kp", g.Kp,
                         "Ki", g.Ki, "Kd", g.Kd, "mse", num(rs.mse), "cost", num(rs.cost)),
               &bad);
    }
    set(root, "runs", runs, &bad);
    set(root, "mean", gains_stats(&res->mean, res->mse_mean, res->cost_mean), &bad);
    set(root, "sd", gains_stats(&res->sd, res->mse_sd, res->cost_sd), &bad);
    fes_pid_gains table1, simc, zn;
    fes_pid_gains_table1(&table1);
    set(root, "table1", scored(t, &table1, n, mse), &bad);
    double f_op = fes_tune_mean_ref(t);
    fes_tune_fopdt fit;
    fes_error berr;
    fes_error_clear(&berr);
    json_t *base = NULL;
    if (!(f_op > 0))
        fes_error_set(&berr, FES_EINVAL, NULL, 0, "the references are all 0 N");
    else if (fes_tune_baseline(p, ctl, f_op, &fit, &simc, &zn, &berr) >= 0)
        base = json_pack("{s:{s:f,s:f,s:f,s:f,s:f,s:f},s:o,s:o}", "fopdt", "f_op_n", f_op,
                         "alpha_step", fit.alpha_step, "gain_n", fit.gain, "tau_ms", fit.tau_ms,
                         "theta_ms", fit.theta_ms, "f_ss_n", fit.f_ss_n, "simc",
                         scored(t, &simc, n, mse), "zn", scored(t, &zn, n, mse));
    if (base)
        set(root, "baseline", base, &bad);
    else
        set(root, "baseline", json_null(), &bad);
    if (baseline_err)
        *baseline_err = berr;
    json_t *refs = json_array();
    for (size_t r = 0; refs && ref_names && r < n; r++)
        append(refs, ref_names[r] ? json_string(ref_names[r]) : json_null(), &bad);
    set(root, "refs", refs, &bad);
    set(root, "bounds", bounds, &bad);
    set(root, "effort_weight", json_real(o->effort_weight), &bad);
    set(root, "pso",
        json_pack("{s:s,s:I,s:I,s:I,s:I,s:I,s:o}", "variant", fes_pso_variant_name(v), "swarm",
                  (json_int_t)o->swarm, "iters", (json_int_t)o->pso.max_iter, "runs",
                  (json_int_t)o->runs, "seed", (json_int_t)seed, "evals", (json_int_t)res->evals,
                  "time_s", num(seconds)),
        &bad);
    set(root, "settings", fes_control_settings_json(p, ctl), &bad);
    set(root, "model", fes_model_json(p), &bad);
    set(root, "refine", refine_json(res), &bad);
    free(mse);
    if (bad) {
        json_decref(root);
        return NULL;
    }
    return root;
}

const char *const fes_angle_result_keys[][2] = {
    {"mse", "mse_deg2"},
    {"rmse", "rmse_deg"},
    {"iae", "iae_deg_ms"},
    {"ref_n", "ref_deg"},
    {"max_abs_err_last500_n", "max_abs_err_last500_deg"},
    {"mse_per_ref", "mse_deg2_per_ref"},
    {NULL, NULL}};

void fes_angle_result_json(json_t *r)
{
    if (json_is_array(r)) {
        size_t i;
        json_t *v;
        json_array_foreach(r, i, v)
            fes_angle_result_json(v);
        return;
    }
    if (!json_is_object(r))
        return;
    for (size_t k = 0; fes_angle_result_keys[k][0]; k++) {
        json_t *v = json_object_get(r, fes_angle_result_keys[k][0]);
        if (v) {
            json_object_set(r, fes_angle_result_keys[k][1], v);
            json_object_del(r, fes_angle_result_keys[k][0]);
        }
    }
    const char *key;
    json_t *v;
    void *tmp;
    json_object_foreach_safe(r, tmp, key, v)
    {
        if (strcmp(key, "settings") != 0 && strcmp(key, "model") != 0)
            fes_angle_result_json(v);
    }
}

json_t *fes_control_metrics_json(const fes_control *c, const fes_control_options *o)
{
    fes_control_metrics m;
    fes_control_get_metrics(c, &m);
    json_t *steps = json_array();
    int bad = !steps;
    for (size_t i = 0; !bad && i < fes_control_n_steps(c); i++) {
        fes_control_step st;
        fes_control_get_step(c, i, &st);
        append(steps,
               json_pack("{s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:o}", "t_ms", num(st.t_ms), "end_ms",
                         num(st.end_ms), "ref_n", num(st.ref_n), "step_n", num(st.step_n),
                         "overshoot_pct", num(st.overshoot_pct), "settle_ms", num(st.settle_ms),
                         "mse", num(st.mse), "max_abs_err_last500_n",
                         num(st.max_abs_err_tail)),
               &bad);
    }
    json_t *fault = m.fault == FES_PID_FAULT_NONE
                        ? json_null()
                        : json_pack("{s:s,s:I,s:o}", "kind", fes_pid_fault_name((int)m.fault),
                                    "pulse", (json_int_t)m.fault_pulse, "t_ms",
                                    num(m.fault_t_ms));
    int nmpc = o->controller == FES_CONTROL_LAW_NMPC;
    const fes_pid_gains *g = &o->gains;
    json_t *r = json_pack(
        "{s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:I,s:I,s:o,s:o,s:o,"
        "s:o,s:o,s:o}",
        "mse", num(m.mse), "rmse", num(m.rmse), "iae", num(m.iae), "alpha_min",
        num(m.alpha_min), "alpha_max", num(m.alpha_max), "alpha_mean", num(m.alpha_mean),
        "alpha2_mean", num(m.alpha2_mean), "dalpha2_mean", num(m.dalpha2_mean),
        "current_min_ma", num(m.current_min_ma), "current_max_ma", num(m.current_max_ma),
        "current_mean_ma", num(m.current_mean_ma), "voltage_max_v", num(m.voltage_max_v),
        "pulse_width_us", num(o->pulse_width_us), "charge_per_pulse_uc", num(m.charge_mean_uc),
        "charge_per_pulse_max_uc", num(m.charge_max_uc), "charge_total_uc",
        num(m.charge_total_uc), "n_pulses", (json_int_t)m.n_pulses, "n_samples",
        (json_int_t)m.n_samples, "duration_ms", num(m.duration_ms), "steps",
        bad ? NULL : steps, "fault", fault, "Kp", nmpc ? json_null() : num(g->Kp), "Ki",
        nmpc ? json_null() : num(g->Ki), "Kd", nmpc ? json_null() : num(g->Kd));
    if (bad)
        json_decref(steps);
    return r;
}

/* ---- cross-validation ---- */

json_t *fes_cv_result_json(const fes_cv_result *cv, const char *const *names,
                           const fes_params *base)
{
    json_t *folds = json_array(), *mean = json_object(), *sd = json_object();
    for (size_t f = 0; f < cv->k; f++) {
        const fes_cv_fold *fd = &cv->folds[f];
        json_t *held = json_array(), *jflags = json_object();
        for (size_t r = 0; r < cv->nrec; r++)
            if (cv->fold_of[r] == f)
                json_array_append_new(held, json_string(names[r]));
        for (size_t j = 0; j < cv->nfree; j++) {
            json_t *fl = json_array();
            for (int b = 0; fes_fit_flag_name(b); b++)
                if (fd->flags[j] & (1 << b))
                    json_array_append_new(fl, json_string(fes_fit_flag_name(b)));
            json_object_set_new(jflags, fes_iparam_name(base, cv->which[j]), fl);
        }
        json_t *jf = json_pack("{s:I,s:o,s:o,s:o,s:o,s:o,s:I,s:o}", "fold", (json_int_t)(f + 1),
                               "held_out", held, "params", fes_model_params_json(&fd->params),
                               "mse", num(fd->score.mse), "r2", num(fd->score.r2),
                               "G_train", num(fd->G), "n_held_samples",
                               (json_int_t)fd->score.n, "flags", jflags);
        for (size_t j = 0; j < cv->nfree; j++)
            if (cv->which[j] == FES_IP_OFFSET)
                json_object_set_new(jf, "offset_n", num(fd->offset_n));
        json_array_append_new(folds, jf);
    }
    for (size_t j = 0; j < cv->nfree; j++) {
        json_object_set_new(mean, fes_iparam_name(base, cv->which[j]), num(cv->mean[j]));
        json_object_set_new(sd, fes_iparam_name(base, cv->which[j]), num(cv->sd[j]));
    }
    return json_pack("{s:I,s:s,s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:o}", "k", (json_int_t)cv->k,
                     "assignment", "round robin: recording i (from 0) in fold i mod k",
                     "folds", folds, "mean", mean, "sd", sd, "mse_mean", num(cv->mse_mean),
                     "mse_sd", num(cv->mse_sd), "r2_mean", num(cv->r2_mean), "r2_sd",
                     num(cv->r2_sd), "mse_pooled", num(cv->mse_pooled));
}
