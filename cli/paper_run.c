/*
 * paper_run.c - the steps of `fes paper`, each a sequence of library calls
 * whose results go into the summary (and CSV traces into the stage):
 * identification (fes_fit, both methods, both readings of the free
 * parameters), validation (fes_sim_eval, fes_fit_score_compute), tuning
 * (fes_tune, in the paper's loop and under the default limits, at both
 * pulse periods and both readings of Eq. 8's integral) and the closed loop
 * (fes_control) with the tuned gains beside Table 1's.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "cli.h"
#include "fes/control.h"
#include "fes/identify.h"
#include "fes/sim.h"
#include "fes/tune.h"
#include "loop.h"
#include "paper.h"

static json_t *num(double x) { return cli_json_num(x); }

static void set(json_t *o, const char *key, json_t *v) { json_object_set_new(o, key, v); }

/* Percent difference of ours from the paper's value. */
static double pct(double ours, double theirs) { return 100.0 * (ours - theirs) / theirs; }

static json_t *params_json(const fes_params *p) { return (json_t *)fes_params_to_json(p); }

/* {name: 100 (p - ref) / ref} over the six base parameters. */
static json_t *params_diff_pct(const fes_params *p, const fes_params *ref)
{
    json_t *o = json_object();
    for (int i = 0; i < FES_P_COUNT; i++)
        set(o, fes_param_names[i], num(pct(fes_params_get(p, i), fes_params_get(ref, i))));
    return o;
}

static json_t *score_json(const fes_fit_score *s)
{
    return json_pack("{s:I,s:o,s:o,s:o,s:o,s:o,s:o,s:o}", "n", (json_int_t)s->n, "mse",
                     num(s->mse), "rmse", num(s->rmse), "r2", num(s->r2), "peak_data_n",
                     num(s->peak_data), "peak_model_n", num(s->peak_model), "peak_err_n",
                     num(s->peak_err), "peak_err_pct", num(s->peak_err_pct));
}

/* Predict recording r with model p into out (r's n samples); 0 or an exit code. */
static int predict(const paper *P, const paper_rec *r, const fes_params *p, double *out)
{
    fes_error err;
    int rc = fes_sim_eval(p, r->train, 0, r->series->t_ms, r->series->n, out, NULL, &err);
    if (rc < 0) {
        cli_msg(P->cmd, "%s: %s", r->path, err.msg);
        return cli_exit_code(rc);
    }
    return 0;
}

/* ====================================================================== */
/* Identification (Table 2)                                               */
/* ====================================================================== */

/* The two readings of the paper: section 3.2 frees A, tau1, tau2 and Km with
 * R0 = Km + 1.04 and tau_c = 20 ms; section 4.2 frees R0 too. */
static const int free_order[5] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM, FES_IP_R0};

static int fit_one(paper *P, fes_ident *id, int paper_method, size_t nfree, json_t **out,
                   fes_params *best, fes_params *mean)
{
    fes_error err;
    fes_fit_result res;
    memset(&res, 0, sizeof res);
    if (fes_ident_set_free(id, free_order, nfree, &err) < 0) {
        cli_msg(P->cmd, "%s", err.msg);
        return FES_EXIT_FAIL;
    }
    fes_fit_options fo;
    if (paper_method)
        fes_fit_options_paper(&fo);
    else
        fes_fit_options_init(&fo);
    fo.seed = (unsigned long)P->seed;
    fo.runs = P->runs;
    fo.iters = P->iters;
    double t0 = paper_now();
    int rc = fes_fit(id, &fo, &res, &err);
    double seconds = paper_now() - t0;
    if (rc < 0) {
        cli_msg(P->cmd, "identification: %s", err.msg);
        fes_fit_result_release(&res);
        return rc == FES_EBADFUNC ? FES_EXIT_USAGE : cli_exit_code(rc);
    }
    fes_params mp;
    fes_ident_params(id, res.mean, &mp, NULL);
    *best = res.params;
    *mean = mp;
    json_t *o = json_object(), *jfree = json_array(), *se = json_object(), *sd = json_object();
    for (size_t k = 0; k < res.nfree; k++) {
        const char *nm = fes_iparam_names[res.which[k]];
        json_array_append_new(jfree, json_string(nm));
        set(se, nm, num(res.se[k]));
        set(sd, nm, num(res.sd[k]));
    }
    set(o, "free", jfree);
    set(o, "n_free", json_integer((json_int_t)nfree));
    fes_pso_options po;
    fes_pso_options_init_variant(&po, fo.variant);
    set(o, "method",
        json_pack("{s:s,s:s,s:f,s:f,s:f,s:I,s:I,s:I,s:I,s:s,s:s}", "name",
                  paper_method ? "paper" : "default", "pso", fes_pso_variant_name(fo.variant),
                  "w", po.w, "c1", po.c1, "c2", po.c2, "swarm", (json_int_t)fo.swarm, "iters",
                  (json_int_t)fo.iters, "runs", (json_int_t)fo.runs, "seed",
                  (json_int_t)fo.seed, "refine", fo.refine_lm ? "lm" : "none", "space",
                  fo.space == FES_FIT_SPACE_LOG ? "log" : "linear"));
    set(o, "params", params_json(&res.params));
    set(o, "diff_pct", params_diff_pct(&res.params, &P->table2));
    set(o, "G", num(res.G));
    set(o, "rmse", num(sqrt(res.G)));
    if (fo.refine_lm)
        set(o, "se", se);
    else
        json_decref(se);
    set(o, "mean", params_json(&mp));
    set(o, "mean_diff_pct", params_diff_pct(&mp, &P->table2));
    set(o, "sd", sd);
    set(o, "G_mean", num(res.G_mean));
    set(o, "G_sd", num(res.G_sd));
    set(o, "evals", json_integer((json_int_t)res.evals));
    set(o, "seconds", num(seconds));
    *out = o;
    paper_progress(P, "identification, %s method, %zu free: G %.4g N^2 (runs: mean %.4g) in "
                      "%.2f s",
                   paper_method ? "the paper's" : "the default", nfree, res.G, res.G_mean,
                   seconds);
    fes_fit_result_release(&res);
    return 0;
}

/* ident<i>.csv: t_ms, data and the identified models' force on it. */
static int write_fit_csv(const paper *P, const paper_rec *r, const char *name,
                         const fes_params *const *models, size_t nm, const char *header,
                         fes_fit_score *scores)
{
    size_t n = r->series->n;
    double *pred = malloc(nm * n * sizeof *pred);
    fes_ofile of = {0};
    int rc = FES_EXIT_FAIL;
    if (!pred) {
        cli_msg(P->cmd, "out of memory");
        return rc;
    }
    for (size_t m = 0; m < nm; m++) {
        if ((rc = predict(P, r, models[m], pred + m * n)) != 0)
            goto done;
        fes_fit_score_compute(r->series->force_n, pred + m * n, n, &scores[m]);
    }
    rc = FES_EXIT_FAIL;
    if (paper_open(P, name, &of) < 0)
        goto done;
    fprintf(of.fp, "%s\n", header);
    for (size_t k = 0; k < n; k++) {
        cli_put_num(of.fp, r->series->t_ms[k]);
        fputc(',', of.fp);
        cli_put_num(of.fp, r->series->force_n[k]);
        for (size_t m = 0; m < nm; m++) {
            fputc(',', of.fp);
            cli_put_num(of.fp, pred[m * n + k]);
        }
        fputc('\n', of.fp);
    }
    if (paper_commit(P, &of) < 0)
        goto done;
    rc = 0;
done:
    fes_ofile_abort(&of);
    free(pred);
    return rc;
}

static json_t *rec_json(const paper_rec *r)
{
    return json_pack("{s:s,s:s,s:s,s:I,s:s}", "label", r->label, "data", r->data, "train",
                     r->train_spec, "n", (json_int_t)r->series->n, "csv", r->stem);
}

int paper_identify(paper *P)
{
    json_t *S = P->summary;
    fes_error err;
    int rc = FES_EXIT_FAIL;
    double t0 = paper_now();
    fes_ident *id = fes_ident_alloc();
    if (!id) {
        cli_msg(P->cmd, "out of memory");
        return rc;
    }
    /* tau_c = 20 ms held (the paper, section 3.2); R0 tied to Km unless free */
    if (fes_ident_set_model(id, &P->table2, &err) < 0)
        goto bad;
    for (size_t i = 0; i < P->n_ident; i++) {
        const paper_rec *r = &P->ident[i];
        if (fes_ident_add_record(id, r->path, r->train, r->series->t_ms, r->series->force_n,
                                 r->series->n, &err) < 0)
            goto bad;
    }
    json_t *ident = json_object();
    set(S, "identify", ident);
    set(ident, "table2", params_json(&P->table2));
    set(ident, "n_samples", json_integer((json_int_t)fes_ident_sample_count(id)));
    json_t *j4d, *j4p, *j5d, *j5p;
    fes_params best, mean, unused;
    if ((rc = fit_one(P, id, 0, 4, &j4d, &P->model, &mean)) != 0)
        goto done;
    set(ident, "default", j4d);
    if ((rc = fit_one(P, id, 1, 4, &j4p, &best, &P->model_paper)) != 0)
        goto done;
    set(ident, "paper", j4p);
    json_t *f5 = json_object();
    set(ident, "free5", f5);
    if ((rc = fit_one(P, id, 0, 5, &j5d, &best, &unused)) != 0)
        goto done;
    set(f5, "default", j5d);
    fes_params model5 = best;
    if ((rc = fit_one(P, id, 1, 5, &j5p, &best, &unused)) != 0)
        goto done;
    set(f5, "paper", j5p);

    /* the fit on the identification recordings themselves */
    json_t *recs = json_array();
    set(ident, "records", recs);
    for (size_t i = 0; i < P->n_ident; i++) {
        const paper_rec *r = &P->ident[i];
        const fes_params *models[4] = {&P->model, &P->model_paper, &model5, &P->table2};
        fes_fit_score sc[4];
        char name[96];
        snprintf(name, sizeof name, "%s.csv", r->stem);
        if ((rc = write_fit_csv(P, r, name, models, 4,
                                "t_ms,data_n,default_n,paper_mean_n,default_free5_n,table2_n",
                                sc)) != 0)
            goto done;
        json_t *jr = rec_json(r);
        set(jr, "default", score_json(&sc[0]));
        set(jr, "paper_mean", score_json(&sc[1]));
        set(jr, "default_free5", score_json(&sc[2]));
        set(jr, "table2", score_json(&sc[3]));
        json_array_append_new(recs, jr);
    }
    set(ident, "seconds", num(paper_now() - t0));
    rc = 0;
    goto done;
bad:
    cli_error(P->cmd, &err);
    rc = cli_exit_code(err.code);
done:
    fes_ident_free(id);
    return rc;
}

/* ====================================================================== */
/* Validation (Fig. 4)                                                    */
/* ====================================================================== */

int paper_validate(paper *P)
{
    double t0 = paper_now();
    json_t *v = json_object(), *recs = json_array();
    set(P->summary, "validation", v);
    set(v, "model", json_string("identify.default.params"));
    set(v, "records", recs);
    for (size_t i = 0; i < P->n_val; i++) {
        const paper_rec *r = &P->val[i];
        const fes_params *models[3] = {&P->model, &P->model_paper, &P->table2};
        fes_fit_score sc[3];
        char name[96];
        snprintf(name, sizeof name, "%s.csv", r->stem);
        int rc = write_fit_csv(P, r, name, models, 3, "t_ms,data_n,default_n,paper_mean_n,table2_n",
                               sc);
        if (rc != 0)
            return rc;
        json_t *jr = rec_json(r);
        set(jr, "default", score_json(&sc[0]));
        set(jr, "paper_mean", score_json(&sc[1]));
        set(jr, "table2", score_json(&sc[2]));
        set(jr, "mse_diff", num(sc[0].mse - sc[2].mse));
        json_array_append_new(recs, jr);
    }
    set(v, "seconds", num(paper_now() - t0));
    paper_progress(P, "validation on %zu recording%s", P->n_val, P->n_val == 1 ? "" : "s");
    return 0;
}

/* ====================================================================== */
/* Tuning (Table 1)                                                       */
/* ====================================================================== */

/* The paper's three scenarios (section 4.3, Fig. 5) and Fig. 6's staircase. */
static const char *const scenario_refs[3] = {"80@1000", "120@1000", "150@1000"};
static const double scenario_n[3] = {80, 120, 150};
#define STAIRCASE "80@1000,130@1000,180@1000"

/* The loop settings of each reading: the paper's literal loop or the
 * default safety limits; the pulse period of the text (CFT20) or of Fig. 5's
 * caption (MCFT30); Eq. 8's sum as printed or the trapezoid of the text. */
typedef struct loop_case {
    const char *key;
    int paper_loop;
    double period_ms;
    fes_pid_integral integral;
    int control; /* also run the closed-loop figures */
} loop_case;

static const loop_case cases[] = {
    {"paper", 1, 20, FES_PID_I_SUM, 1},
    {"default", 0, 20, FES_PID_I_SUM, 1},
    {"paper_T30", 1, 30, FES_PID_I_SUM, 1},
    {"default_T30", 0, 30, FES_PID_I_SUM, 1},
    {"paper_trapezoid", 1, 20, FES_PID_I_TRAPEZOID, 0},
    {"default_trapezoid", 0, 20, FES_PID_I_TRAPEZOID, 0},
};
#define N_CASES (sizeof cases / sizeof cases[0])

static void loop_options(const paper *P, const loop_case *lc, fes_control_options *ctl)
{
    fes_control_options_init(ctl);
    ctl->period_ms = lc->period_ms;
    if (lc->paper_loop)
        fes_pid_options_paper(&ctl->pid); /* alpha in [0, 1e9], no anti-windup, D on e */
    else
        ctl->pid.alpha_max = fes_control_alpha_max_for(&P->model, ctl->i_ident_ma,
                                                      ctl->i_max_ma);
    ctl->pid.integral = lc->integral;
}

static json_t *settings_json(const loop_case *lc, const fes_control_options *ctl)
{
    return json_pack("{s:s,s:f,s:f,s:f,s:s,s:s,s:s,s:f,s:f}", "loop",
                     lc->paper_loop ? "paper" : "default", "period_ms", ctl->period_ms,
                     "alpha_min", ctl->pid.alpha_min, "alpha_max", ctl->pid.alpha_max,
                     "anti_windup", cli_anti_windup_name((int)ctl->pid.anti_windup),
                     "derivative", cli_derivative_name((int)ctl->pid.derivative), "integral",
                     cli_integral_name((int)lc->integral), "i_ident_ma",
                     ctl->i_ident_ma, "i_max_ma", ctl->i_max_ma);
}

static json_t *gains_json(const fes_pid_gains *g)
{
    return json_pack("{s:f,s:f,s:f}", "Kp", g->Kp, "Ki", g->Ki, "Kd", g->Kd);
}

static json_t *array3(const double *x)
{
    json_t *a = json_array();
    for (int i = 0; i < 3; i++)
        json_array_append_new(a, num(x[i]));
    return a;
}

static int tune_case(paper *P, const loop_case *lc, fes_ref *const *refs, json_t **out)
{
    fes_control_options ctl;
    loop_options(P, lc, &ctl);
    fes_tune_options to;
    fes_tune_options_init(&to);
    to.pso.seed = (unsigned long)P->seed;
    to.pso.max_iter = P->iters;
    fes_error err;
    fes_tune *t = fes_tune_alloc();
    if (!t) {
        cli_msg(P->cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    int rc = fes_tune_set(t, &P->model, (const fes_ref *const *)refs, 3, &ctl, &to, &err);
    if (rc < 0) {
        cli_msg(P->cmd, "tuning (%s): %s", lc->key, err.msg);
        fes_tune_free(t);
        return cli_exit_code(rc);
    }
    double t0 = paper_now();
    fes_tune_result res;
    fes_tune_run(t, &res);
    double seconds = paper_now() - t0;
    fes_pid_gains t1;
    fes_pid_gains_table1(&t1);
    fes_tune_score s1;
    double mse_tuned[3], mse_t1[3];
    fes_tune_eval(t, &res.best, NULL, mse_tuned);
    fes_tune_eval(t, &t1, &s1, mse_t1);
    fes_tune_free(t);
    json_t *o = json_object();
    set(o, "settings", settings_json(lc, &ctl));
    set(o, "gains", gains_json(&res.best));
    set(o, "gains_diff_pct",
        json_pack("{s:o,s:o,s:o}", "Kp", num(pct(res.best.Kp, t1.Kp)), "Ki",
                  num(pct(res.best.Ki, t1.Ki)), "Kd", num(pct(res.best.Kd, t1.Kd))));
    set(o, "mse_tuned", num(res.score.mse));
    set(o, "mse_paper_gains", num(s1.mse));
    set(o, "mse_diff", num(res.score.mse - s1.mse));
    set(o, "mse_diff_pct", num(pct(res.score.mse, s1.mse)));
    set(o, "mse_per_ref_tuned", array3(mse_tuned));
    set(o, "mse_per_ref_paper_gains", array3(mse_t1));
    set(o, "on_bound",
        json_pack("{s:b,s:b,s:b}", "Kp", res.on_bound[0], "Ki", res.on_bound[1], "Kd",
                  res.on_bound[2]));
    set(o, "evals", json_integer((json_int_t)res.evals));
    set(o, "seconds", num(seconds));
    *out = o;
    paper_progress(P, "tuning, %s: Kp %.4g Ki %.4g Kd %.4g, mean MSE %.4g N^2 (Table 1 %.4g) "
                      "in %.2f s",
                   lc->key, res.best.Kp, res.best.Ki, res.best.Kd, res.score.mse, s1.mse,
                   seconds);
    return 0;
}

static int make_ref(const paper *P, const char *spec, fes_ref **out)
{
    fes_error err;
    if (!(*out = fes_ref_alloc())) {
        cli_msg(P->cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    if (fes_ref_parse(*out, spec, NULL, NULL, &err) < 0) {
        cli_msg(P->cmd, "reference '%s': %s", spec, err.msg);
        return FES_EXIT_FAIL;
    }
    return 0;
}

int paper_tune(paper *P)
{
    double t0 = paper_now();
    fes_ref *refs[3] = {0};
    int rc = 0;
    for (int i = 0; i < 3 && rc == 0; i++)
        rc = make_ref(P, scenario_refs[i], &refs[i]);
    json_t *tune = json_object(), *jc = json_object(), *jrefs = json_array(),
           *jn = json_array();
    set(P->summary, "tune", tune);
    for (int i = 0; i < 3; i++) {
        json_array_append_new(jrefs, json_string(scenario_refs[i]));
        json_array_append_new(jn, json_real(scenario_n[i]));
    }
    set(tune, "refs", jrefs);
    set(tune, "ref_n", jn);
    set(tune, "duration_ms", json_real(1000));
    set(tune, "model", json_string("identify.default.params"));
    fes_tune_options to;
    fes_tune_options_init(&to);
    set(tune, "pso",
        json_pack("{s:s,s:f,s:f,s:f,s:f,s:I,s:I,s:I,s:I}", "variant",
                  fes_pso_variant_name(FES_PSO_LDIW) /* fes_tune_options_init */, "w", to.pso.w, "w_end", to.pso.w_end,
                  "c1", to.pso.c1, "c2", to.pso.c2, "swarm", (json_int_t)to.swarm, "iters",
                  (json_int_t)P->iters, "runs", (json_int_t)to.runs, "seed",
                  (json_int_t)P->seed));
    fes_pid_gains t1;
    fes_pid_gains_table1(&t1);
    set(tune, "table1", gains_json(&t1));
    set(tune, "cases", jc);
    /* The cases are independent problems: tune them side by side, one
     * serial swarm each (no per-iteration barrier for a busy core to hold
     * up), then file the results in order. */
    json_t *res[N_CASES] = {0};
    int crc[N_CASES] = {0};
    if (rc == 0) {
#ifdef _OPENMP
#pragma omp parallel for schedule(dynamic, 1)
#endif
        for (int c = 0; c < (int)N_CASES; c++)
            crc[c] = tune_case(P, &cases[c], refs, &res[c]);
    }
    for (size_t c = 0; c < N_CASES; c++) {
        if (rc == 0 && crc[c] != 0)
            rc = crc[c];
        if (res[c])
            set(jc, cases[c].key, res[c]);
    }
    if (rc == 0) {
        /* The reproduction of Table 1: the paper's loop at the text's period. */
        json_t *lit = json_object_get(jc, "paper");
        set(tune, "loop", json_string("paper"));
        set(tune, "gains", json_deep_copy(json_object_get(lit, "gains")));
        set(tune, "mse_tuned", json_deep_copy(json_object_get(lit, "mse_tuned")));
        set(tune, "mse_paper_gains", json_deep_copy(json_object_get(lit, "mse_paper_gains")));
        set(tune, "seconds", num(paper_now() - t0));
    }
    for (int i = 0; i < 3; i++)
        fes_ref_free(refs[i]);
    return rc;
}

/* ====================================================================== */
/* Control (Fig. 5, Fig. 6)                                               */
/* ====================================================================== */

static json_t *metrics_json(const fes_control *c, double first_alpha)
{
    fes_control_metrics m;
    fes_control_get_metrics(c, &m);
    json_t *steps = json_array();
    for (size_t i = 0; i < fes_control_n_steps(c); i++) {
        fes_control_step s;
        fes_control_get_step(c, i, &s);
        json_array_append_new(steps, json_pack("{s:f,s:f,s:f,s:o,s:o,s:o}", "t_ms", s.t_ms,
                                               "ref_n", s.ref_n, "step_n", s.step_n,
                                               "overshoot_pct", num(s.overshoot_pct),
                                               "settle_ms", num(s.settle_ms), "mse", num(s.mse)));
    }
    return json_pack("{s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:I,s:o}", "mse", num(m.mse), "rmse",
                     num(m.rmse), "iae", num(m.iae), "first_alpha", num(first_alpha),
                     "alpha_max", num(m.alpha_max), "alpha_mean", num(m.alpha_mean),
                     "current_max_ma", num(m.current_max_ma), "current_mean_ma",
                     num(m.current_mean_ma), "n_pulses", (json_int_t)m.n_pulses, "steps",
                     steps);
}

/*
 * Run the tuned and Table 1's gains side by side on one reference: the two
 * sessions share the pulse times and the 1 ms grid, so their events come in
 * the same order and one CSV row holds both. ctl_<case>_<ref>.csv is the
 * grid trace, pulses_<case>_<ref>.csv the per-pulse program.
 */
static int control_pair(paper *P, const loop_case *lc, const fes_pid_gains *g2,
                        const char *spec, const char *refname, json_t *out)
{
    fes_control_options ctl;
    loop_options(P, lc, &ctl);
    fes_ref *ref = NULL;
    fes_control *c[2] = {fes_control_alloc(), fes_control_alloc()};
    fes_ofile ot = {0}, op = {0};
    fes_error err;
    int rc = FES_EXIT_FAIL;
    if (!c[0] || !c[1]) {
        cli_msg(P->cmd, "out of memory");
        goto done;
    }
    if ((rc = make_ref(P, spec, &ref)) != 0)
        goto done;
    rc = FES_EXIT_FAIL;
    for (int k = 0; k < 2; k++) {
        ctl.gains = g2[k];
        if (fes_control_set(c[k], &P->model, ref, &ctl, &err) < 0) {
            cli_msg(P->cmd, "control (%s, %s): %s", lc->key, spec, err.msg);
            rc = cli_exit_code(err.code);
            goto done;
        }
    }
    char name[128];
    snprintf(name, sizeof name, "ctl_%s_%s.csv", lc->key, refname);
    if (paper_open(P, name, &ot) < 0)
        goto done;
    snprintf(name, sizeof name, "pulses_%s_%s.csv", lc->key, refname);
    if (paper_open(P, name, &op) < 0)
        goto done;
    fputs("t_ms,ref_n,force_tuned_n,alpha_tuned,current_tuned_ma,stim_tuned,force_table1_n,"
          "alpha_table1,current_table1_ma,stim_table1\n",
          ot.fp);
    fputs("k,t_ms,ref_n,force_tuned_n,alpha_tuned,current_tuned_ma,force_table1_n,"
          "alpha_table1,current_table1_ma\n",
          op.fp);
    fes_control_event ev[2];
    double first[2] = {(double)NAN, (double)NAN};
    int r0, r1 = FES_CONTINUE;
    while ((r0 = fes_control_next(c[0], &ev[0])) == FES_CONTINUE &&
           (r1 = fes_control_next(c[1], &ev[1])) == FES_CONTINUE) {
        if (ev[0].kind != ev[1].kind) {
            cli_msg(P->cmd, "control (%s, %s): the two sessions went out of step", lc->key,
                    spec);
            goto done;
        }
        if (ev[0].kind == FES_CONTROL_EVENT_SAMPLE) {
            const fes_control_sample *a = &ev[0].sample, *b = &ev[1].sample;
            const double row[10] = {a->t_ms,  a->ref_n,      a->force_n, a->alpha,
                                    a->current_ma, a->stim,  b->force_n, b->alpha,
                                    b->current_ma, b->stim};
            for (int i = 0; i < 10; i++) {
                cli_put_num(ot.fp, row[i]);
                fputc(i < 9 ? ',' : '\n', ot.fp);
            }
        } else {
            const fes_control_pulse *a = &ev[0].pulse, *b = &ev[1].pulse;
            if (a->k == 0) {
                first[0] = a->alpha;
                first[1] = b->alpha;
            }
            fprintf(op.fp, "%zu", a->k);
            const double row[8] = {a->t_ms,     a->ref_n,   a->force_n, a->alpha,
                                   a->current_ma, b->force_n, b->alpha,   b->current_ma};
            for (int i = 0; i < 8; i++) {
                fputc(',', op.fp);
                cli_put_num(op.fp, row[i]);
            }
            fputc('\n', op.fp);
        }
    }
    if (r0 < 0 || r1 < 0) {
        cli_msg(P->cmd, "control (%s, %s): the simulation became non-finite", lc->key, spec);
        goto done;
    }
    if (r0 != FES_OK || fes_control_next(c[1], NULL) != FES_OK) {
        cli_msg(P->cmd, "control (%s, %s): the two sessions went out of step", lc->key, spec);
        goto done;
    }
    if (paper_commit(P, &ot) < 0 || paper_commit(P, &op) < 0)
        goto done;
    json_t *mt = metrics_json(c[0], first[0]), *m1 = metrics_json(c[1], first[1]);
    double d = json_real_value(json_object_get(mt, "mse")) -
               json_real_value(json_object_get(m1, "mse"));
    set(out, "ref", json_string(spec));
    set(out, "name", json_string(refname));
    set(out, "pulses", json_string(name));
    snprintf(name, sizeof name, "ctl_%s_%s.csv", lc->key, refname);
    set(out, "trace", json_string(name));
    set(out, "tuned", mt);
    set(out, "table1", m1);
    set(out, "mse_diff", num(d));
    set(out, "mse_diff_pct",
        num(pct(json_real_value(json_object_get(mt, "mse")),
                json_real_value(json_object_get(m1, "mse")))));
    rc = 0;
done:
    fes_ofile_abort(&ot);
    fes_ofile_abort(&op);
    fes_control_free(c[0]);
    fes_control_free(c[1]);
    fes_ref_free(ref);
    return rc;
}

int paper_control(paper *P)
{
    double t0 = paper_now();
    json_t *ctl = json_object(), *jc = json_object();
    set(P->summary, "control", ctl);
    set(ctl, "cases", jc);
    set(ctl, "staircase", json_string(STAIRCASE));
    set(ctl, "grid_ms", json_real(FES_CONTROL_GRID_MS));
    set(ctl, "settle_band_pct", json_real(2)); /* fes_control_step's band */
    static const char *const names[4] = {"80", "120", "150", "staircase"};
    const char *specs[4] = {scenario_refs[0], scenario_refs[1], scenario_refs[2], STAIRCASE};
    for (size_t c = 0; c < N_CASES; c++) {
        const loop_case *lc = &cases[c];
        if (!lc->control)
            continue;
        fes_pid_gains g[2];
        g[0].Kp = paper_get(P, "tune.cases.%s.gains.Kp", lc->key);
        g[0].Ki = paper_get(P, "tune.cases.%s.gains.Ki", lc->key);
        g[0].Kd = paper_get(P, "tune.cases.%s.gains.Kd", lc->key);
        fes_pid_gains_table1(&g[1]);
        fes_control_options o;
        loop_options(P, lc, &o);
        json_t *jcase = json_object(), *runs = json_array();
        set(jc, lc->key, jcase);
        set(jcase, "settings", settings_json(lc, &o));
        set(jcase, "gains_tuned", gains_json(&g[0]));
        set(jcase, "gains_table1", gains_json(&g[1]));
        set(jcase, "runs", runs);
        for (int r = 0; r < 4; r++) {
            json_t *jr = json_object();
            json_array_append_new(runs, jr);
            int rc = control_pair(P, lc, g, specs[r], names[r], jr);
            if (rc != 0)
                return rc;
        }
    }
    set(ctl, "seconds", num(paper_now() - t0));
    paper_progress(P, "closed loop: Fig. 5 and Fig. 6 in %zu settings", (size_t)4);
    return 0;
}
