/*
 * paper_summary.c - summary.json of `fes paper`, written from the typed
 * results (paper_results.h): every number of report.md and more, under the
 * keys docs/paper.md lists. Nothing here computes: each value is a field
 * of the results.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "cli.h"
#include "fes/io.h"
#include "fes/text.h"
#include "loop.h"
#include "paper.h"

/* A number, null when not finite (an unsettled step, a missing se). */
static json_t *num(double x) { return cli_num(x); }

static void set(json_t *o, const char *key, json_t *v) { json_object_set_new(o, key, v); }

/* A user's text (a path, the command line) as a JSON string: jansson
 * refuses bytes that are not UTF-8, and the member would be lost. */
static json_t *text(const char *s)
{
    size_t n = fes_text_utf8(NULL, 0, s) + 1;
    char *u = malloc(n);
    json_t *j = NULL;
    if (u) {
        fes_text_utf8(u, n, s);
        j = json_string(u);
        free(u);
    }
    return j;
}

static json_t *params_json(const fes_params *p) { return (json_t *)fes_params_to_json(p); }

/* {name: x[i]} over the six base parameters. */
static json_t *per_param(const double *x)
{
    json_t *o = json_object();
    for (int i = 0; i < FES_P_COUNT; i++)
        set(o, fes_param_names[i], num(x[i]));
    return o;
}

static json_t *score_json(const fes_fit_score *s)
{
    return json_pack("{s:I,s:o,s:o,s:o,s:o,s:o,s:o,s:o}", "n", (json_int_t)s->n, "mse",
                     num(s->mse), "rmse", num(s->rmse), "r2", num(s->r2), "peak_data_n",
                     num(s->peak_data), "peak_model_n", num(s->peak_model), "peak_err_n",
                     num(s->peak_err), "peak_err_pct", num(s->peak_err_pct));
}

static json_t *fit_json(const paper_fit *f, int with_max_diff, double max_diff)
{
    const paper_fit_method *m = &f->method;
    json_t *o = json_object(), *jfree = json_array(), *se = json_object(), *sd = json_object();
    json_t *at_bound = json_array(), *se_note = json_object();
    for (size_t k = 0; k < f->n_free; k++) {
        const char *nm = fes_iparam_names[f->which[k]];
        json_array_append_new(jfree, json_string(nm));
        /* a value stuck on its bound has no meaningful standard error: the
         * curvature there says nothing of where the optimum lies */
        int bound = (f->flags[k] & FES_FIT_AT_BOUND) != 0;
        set(se, nm, bound ? json_null() : num(f->se[k]));
        if (bound) {
            json_array_append_new(at_bound, json_string(nm));
            set(se_note, nm, json_string("at its search bound: the standard error is not "
                                         "meaningful"));
        }
        set(sd, nm, num(f->sd[k]));
    }
    set(o, "at_bound", at_bound);
    set(o, "free", jfree);
    set(o, "n_free", json_integer((json_int_t)f->n_free));
    set(o, "method",
        json_pack("{s:s,s:s,s:f,s:f,s:f,s:I,s:I,s:I,s:I,s:I,s:s,s:s}", "name",
                  m->paper ? "paper" : "default", "pso", m->pso, "w", m->w, "c1", m->c1, "c2",
                  m->c2, "swarm", (json_int_t)m->swarm, "iters", (json_int_t)m->iters, "runs",
                  (json_int_t)m->runs, "runs_ran", (json_int_t)m->runs_ran, "seed", (json_int_t)m->seed, "refine",
                  m->refine_lm ? "lm" : "none", "space", m->log_space ? "log" : "linear"));
    set(o, "params", params_json(&f->params));
    set(o, "diff_pct", per_param(f->diff_pct));
    set(o, "G", num(f->G));
    set(o, "rmse", num(f->rmse));
    if (m->refine_lm) {
        set(o, "se", se);
        set(o, "se_note", se_note);
    } else {
        json_decref(se);
        json_decref(se_note);
    }
    set(o, "mean", params_json(&f->mean));
    set(o, "mean_diff_pct", per_param(f->mean_diff_pct));
    set(o, "sd", sd);
    set(o, "G_mean", num(f->G_mean));
    set(o, "G_sd", num(f->G_sd));
    set(o, "evals", json_integer((json_int_t)f->evals));
    set(o, "seconds", num(f->seconds));
    if (with_max_diff)
        set(o, "max_abs_diff_pct", num(max_diff));
    return o;
}

static json_t *rec_json(const paper_rec_info *r)
{
    return json_pack("{s:s,s:s,s:s,s:I,s:s}", "label", r->label, "data", r->data, "train",
                     r->train_spec, "n", (json_int_t)r->n, "csv", r->stem);
}

static json_t *identify_json(const paper_results *R)
{
    const paper_ident_results *I = &R->identify;
    json_t *ident = json_object();
    set(ident, "table2", params_json(&I->table2));
    set(ident, "n_samples", json_integer((json_int_t)I->n_samples));
    set(ident, "default", fit_json(&I->free4.def, 1, I->max_abs_diff_pct));
    set(ident, "paper", fit_json(&I->free4.paper, 0, 0));
    json_t *f5 = json_object();
    set(f5, "default", fit_json(&I->free5.def, 0, 0));
    set(f5, "paper", fit_json(&I->free5.paper, 0, 0));
    set(ident, "free5", f5);
    json_t *recs = json_array();
    static const char *const models[4] = {"default", "paper_mean", "default_free5", "table2"};
    for (size_t i = 0; i < R->n_ident; i++) {
        json_t *jr = rec_json(&R->ident[i]);
        for (int m = 0; m < 4; m++)
            set(jr, models[m], score_json(&I->records[i][m]));
        json_array_append_new(recs, jr);
    }
    set(ident, "records", recs);
    set(ident, "seconds", num(I->seconds));
    set(ident, "r0_km_offset", num(I->r0_km_offset));
    return ident;
}

static json_t *validation_json(const paper_results *R)
{
    const paper_validation_results *V = &R->validation;
    json_t *v = json_object(), *recs = json_array();
    set(v, "model", json_string("identify.default.params"));
    static const char *const models[3] = {"default", "paper_mean", "table2"};
    for (size_t i = 0; i < R->n_val; i++) {
        json_t *jr = rec_json(&R->val[i]);
        for (int m = 0; m < 3; m++)
            set(jr, models[m], score_json(&V->records[i][m]));
        set(jr, "mse_diff", num(V->mse_diff[i]));
        json_array_append_new(recs, jr);
    }
    set(v, "records", recs);
    set(v, "seconds", num(V->seconds));
    return v;
}

static json_t *settings_json(const paper_settings *s)
{
    return json_pack("{s:s,s:f,s:f,s:f,s:s,s:s,s:s,s:f,s:f}", "loop",
                     s->paper_loop ? "paper" : "default", "period_ms", s->period_ms,
                     "alpha_min", s->alpha_min, "alpha_max", s->alpha_max, "anti_windup",
                     cli_anti_windup_name((int)s->anti_windup), "derivative",
                     cli_derivative_name((int)s->derivative), "integral",
                     cli_integral_name((int)s->integral), "i_ident_ma", s->i_ident_ma,
                     "i_max_ma", s->i_max_ma);
}

static json_t *gains_json(const fes_pid_gains *g)
{
    return json_pack("{s:f,s:f,s:f}", "Kp", g->Kp, "Ki", g->Ki, "Kd", g->Kd);
}

static json_t *array_of(const double *x, size_t n)
{
    json_t *a = json_array();
    for (size_t i = 0; i < n; i++)
        json_array_append_new(a, num(x[i]));
    return a;
}

static json_t *tune_case_json(const paper_tune_case *c, size_t n_scen)
{
    json_t *o = json_object();
    set(o, "settings", settings_json(&c->settings));
    set(o, "gains", gains_json(&c->gains));
    set(o, "gains_diff_pct",
        json_pack("{s:o,s:o,s:o}", "Kp", num(c->gains_diff_pct[0]), "Ki",
                  num(c->gains_diff_pct[1]), "Kd", num(c->gains_diff_pct[2])));
    set(o, "mse_tuned", num(c->mse_tuned));
    set(o, "mse_paper_gains", num(c->mse_paper_gains));
    set(o, "mse_diff", num(c->mse_diff));
    set(o, "mse_diff_pct", num(c->mse_diff_pct));
    set(o, "mse_per_ref_tuned", array_of(c->mse_per_ref_tuned, n_scen));
    set(o, "mse_per_ref_paper_gains", array_of(c->mse_per_ref_paper_gains, n_scen));
    set(o, "on_bound",
        json_pack("{s:b,s:b,s:b}", "Kp", c->on_bound[0], "Ki", c->on_bound[1], "Kd",
                  c->on_bound[2]));
    set(o, "near_bound",
        json_pack("{s:b,s:b,s:b}", "Kp", c->near_bound[0], "Ki", c->near_bound[1], "Kd",
                  c->near_bound[2]));
    set(o, "bounds",
        json_pack("{s:[o,o],s:[o,o],s:[o,o]}", "Kp", num(c->lb[0]), num(c->ub[0]), "Ki",
                  num(c->lb[1]), num(c->ub[1]), "Kd", num(c->lb[2]), num(c->ub[2])));
    set(o, "evals", json_integer((json_int_t)c->evals));
    set(o, "seconds", num(c->seconds));
    return o;
}

static json_t *tune_json(const paper_results *R)
{
    const paper_tune_results *T = &R->tune;
    json_t *tune = json_object(), *jc = json_object(), *jrefs = json_array();
    const paper_setup *su = &R->setup;
    for (size_t i = 0; i < su->n_scen; i++)
        json_array_append_new(jrefs, json_string(su->scen_ref[i]));
    set(tune, "refs", jrefs);
    json_t *jn = json_array(), *jd = json_array();
    for (size_t i = 0; i < su->n_scen; i++) {
        json_array_append_new(jn, json_real(su->scen_max_n[i]));
        json_array_append_new(jd, json_real(su->scen_ms[i]));
    }
    set(tune, "ref_n", jn);
    set(tune, "durations_ms", jd);
    if (su->n_scen > 0)
        set(tune, "duration_ms", json_real(su->scen_ms[0]));
    set(tune, "model", json_string("identify.default.params"));
    set(tune, "pso",
        json_pack("{s:s,s:f,s:f,s:f,s:f,s:I,s:I,s:I,s:I,s:s}", "variant", T->pso, "w", T->w,
                  "w_end", T->w_end, "c1", T->c1, "c2", T->c2, "swarm", (json_int_t)T->swarm,
                  "iters", (json_int_t)T->iters, "runs", (json_int_t)T->runs, "seed",
                  (json_int_t)T->seed, "refine", T->refine));
    set(tune, "table1", gains_json(&T->table1));
    for (size_t c = 0; c < FES_PAPER_N_CASES; c++)
        set(jc, fes_paper_cases[c].key, tune_case_json(&T->cases[c], su->n_scen));
    set(tune, "cases", jc);
    /* The reproduction of Table 1: the paper's loop at the text's period. */
    const paper_tune_case *lit = &T->cases[FES_PAPER_CASE_PAPER];
    set(tune, "loop", json_string("paper"));
    set(tune, "gains", gains_json(&lit->gains));
    set(tune, "mse_tuned", num(lit->mse_tuned));
    set(tune, "mse_paper_gains", num(lit->mse_paper_gains));
    set(tune, "seconds", num(T->seconds));
    return tune;
}

static json_t *metrics_json(const paper_metrics *pm)
{
    const fes_control_metrics *m = &pm->m;
    json_t *steps = json_array();
    for (size_t i = 0; i < pm->n_steps; i++) {
        const fes_control_step *s = &pm->steps[i];
        json_array_append_new(steps, json_pack("{s:f,s:f,s:f,s:o,s:o,s:o}", "t_ms", s->t_ms,
                                               "ref_n", s->ref_n, "step_n", s->step_n,
                                               "overshoot_pct", num(s->overshoot_pct),
                                               "settle_ms", num(s->settle_ms), "mse",
                                               num(s->mse)));
    }
    return json_pack("{s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:I,s:o}", "mse", num(m->mse), "rmse",
                     num(m->rmse), "iae", num(m->iae), "first_alpha", num(pm->first_alpha),
                     "alpha_max", num(m->alpha_max), "alpha_mean", num(m->alpha_mean),
                     "current_max_ma", num(m->current_max_ma), "current_mean_ma",
                     num(m->current_mean_ma), "n_pulses", (json_int_t)m->n_pulses, "steps",
                     steps);
}

static json_t *control_json(const paper_results *R)
{
    const paper_control_results *C = &R->control;
    json_t *ctl = json_object(), *jc = json_object();
    for (size_t c = 0; c < FES_PAPER_N_CASES; c++) {
        const paper_control_case *cc = &C->cases[c];
        if (!fes_paper_cases[c].control)
            continue;
        json_t *jcase = json_object(), *runs = json_array();
        set(jcase, "settings", settings_json(&cc->settings));
        set(jcase, "gains_tuned", gains_json(&cc->gains_tuned));
        set(jcase, "gains_table1", gains_json(&cc->gains_table1));
        for (size_t r = 0; r < cc->n_runs; r++) {
            const paper_control_run *pr = &cc->runs[r];
            json_t *jr = json_object();
            set(jr, "ref", json_string(pr->ref));
            set(jr, "name", json_string(pr->name));
            set(jr, "pulses", json_string(pr->pulses));
            set(jr, "trace", json_string(pr->trace));
            set(jr, "tuned", metrics_json(&pr->tuned));
            set(jr, "table1", metrics_json(&pr->table1));
            set(jr, "mse_diff", num(pr->mse_diff));
            set(jr, "mse_diff_pct", num(pr->mse_diff_pct));
            json_array_append_new(runs, jr);
        }
        set(jcase, "runs", runs);
        set(jc, fes_paper_cases[c].key, jcase);
    }
    set(ctl, "cases", jc);
    set(ctl, "staircase", json_string(R->setup.staircase));
    set(ctl, "staircase_ms", num(R->setup.staircase_ms));
    set(ctl, "grid_ms", json_real(C->grid_ms));
    set(ctl, "settle_band_pct", json_real(C->settle_band_pct));
    set(ctl, "seconds", num(C->seconds));
    return ctl;
}

static json_t *data_json(const paper_data_info *d)
{
    json_t *data = json_object();
    set(data, "dir", text(d->dir));
    if (d->description)
        set(data, "description", json_string(d->description));
    if (d->has_noise) {
        set(data, "noise_sd_n", num(d->noise_sd_n));
        set(data, "noise_var_n2", num(d->noise_sd_n * d->noise_sd_n));
    }
    if (d->n_truth > 0) {
        json_t *t = json_object();
        for (size_t i = 0; i < d->n_truth; i++)
            set(t, d->truth_key[i], d->truth_is_int[i]
                                        ? json_integer((json_int_t)d->truth_value[i])
                                        : json_real(d->truth_value[i]));
        set(data, "truth", t);
    }
    return data;
}

static json_t *warnings_json(const paper_results *R)
{
    json_t *a = json_array();
    for (size_t i = 0; i < R->n_warnings; i++)
        json_array_append_new(a, json_pack("{s:s,s:s}", "kind", R->warnings[i].kind, "message",
                                           R->warnings[i].message));
    return a;
}

static json_t *setup_json(const paper_setup *su)
{
    json_t *o = json_object(), *refs = json_array();
    for (size_t i = 0; i < su->n_scen; i++)
        json_array_append_new(refs, json_string(su->scen_ref[i]));
    json_array_append_new(refs, json_string(su->staircase));
    set(o, "subject", json_string(su->user ? "user" : "embedded"));
    set(o, "refs", refs);
    set(o, "refs_from", json_string(su->refs_from));
    set(o, "period_ms", num(su->period_ms));
    set(o, "i_ident_ma", num(su->i_ident_ma));
    set(o, "i_max_ma", num(su->i_max_ma));
    set(o, "reach_n", num(su->reach_n));
    set(o, "poor_validation_r2", num(PAPER_POOR_R2));
    return o;
}

static json_t *summary_json(const paper_results *R)
{
    json_t *S = json_object();
    set(S, "warnings", warnings_json(R));
    set(S, "setup", setup_json(&R->setup));
    set(S, "identify", identify_json(R));
    set(S, "validation", validation_json(R));
    set(S, "tune", tune_json(R));
    set(S, "control", control_json(R));
    json_t *figs = json_array();
    for (size_t i = 0; i < R->n_figures; i++)
        json_array_append_new(figs, json_string(R->figures[i]));
    set(S, "figures", figs);
    set(S, "figures_seconds", num(R->figures_seconds));
    set(S, "data", data_json(&R->data));
    const paper_provenance *p = &R->provenance;
    set(S, "provenance",
        json_pack("{s:s,s:o,s:s,s:I}", "fes_version", p->fes_version, "command", text(p->command),
                  "utc", p->utc, "seed", (json_int_t)p->seed));
    const paper_timing *t = &R->timing;
    set(S, "timing",
        json_pack("{s:o,s:o,s:o,s:o,s:o,s:o}", "identify_s", num(t->identify_s), "validate_s",
                  num(t->validate_s), "tune_s", num(t->tune_s), "control_s",
                  num(t->control_s), "figures_s", num(t->figures_s), "total_s",
                  num(t->total_s)));
    return S;
}

int paper_summary(paper *P)
{
    json_t *S = summary_json(&P->R);
    if (!S) {
        cli_msg(P->cmd, "summary.json: out of memory");
        return FES_EXIT_FAIL;
    }
    fes_ofile oj = {0};
    int rc = FES_EXIT_FAIL;
    if (paper_open(P, "summary.json", &oj) < 0)
        goto done;
    if (cli_json_put(&oj, S) < 0 || paper_commit(P, &oj) < 0) {
        fes_ofile_abort(&oj);
        goto done;
    }
    paper_progress(P, "report.md and summary.json");
    rc = 0;
done:
    json_decref(S);
    return rc;
}
