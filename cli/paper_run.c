/*
 * paper_run.c - the steps of `fes paper`, each a sequence of library calls
 * whose results go into the typed results P->R (paper_results.h) and CSV
 * traces into the stage:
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
#include <time.h>

#include "cli.h"
#include "fes/control.h"
#include "fes/identify.h"
#include "fes/paper.h"
#include "fes/sim.h"
#include "fes/tune.h"
#include "paper.h"

/* 100 (p - ref) / ref over the six base parameters. */
static void params_diff_pct(const fes_params *p, const fes_params *ref, double *out)
{
    for (int i = 0; i < FES_P_COUNT; i++)
        out[i] = fes_paper_pct(fes_params_get(p, i), fes_params_get(ref, i));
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
 * R0 = Km + 1.04 and tau_c = 20 ms; section 4.2 frees R0 too: the first 4 or
 * 5 of the library's order. */

static int fit_one(paper *P, fes_ident *id, int paper_way, size_t nfree, paper_fit *out,
                   fes_params *best, fes_params *mean)
{
    fes_error err;
    fes_fit_result res;
    memset(&res, 0, sizeof res);
    if (fes_ident_set_free(id, fes_iparam_free_order, nfree, &err) < 0) {
        cli_msg(P->cmd, "%s", err.msg);
        return FES_EXIT_FAIL;
    }
    fes_fit_options fo;
    if (paper_way)
        fes_fit_options_paper(&fo);
    else
        fes_fit_options_init(&fo);
    fo.seed = (unsigned long)P->seed;
    fo.runs = P->runs;
    fo.iters = P->iters;
    fo.n_threads = 1; /* the fits themselves run side by side (paper_steps) */
    double t0 = cli_now_s();
    int rc = fes_fit(id, &fo, &res, &err);
    double seconds = cli_now_s() - t0;
    if (rc < 0) {
        cli_msg(P->cmd, "identification: %s", err.msg);
        fes_fit_result_release(&res);
        return rc == FES_EBADFUNC ? FES_EXIT_USAGE : cli_exit_code(rc);
    }
    fes_params mp;
    fes_ident_params(id, res.mean, &mp, NULL);
    *best = res.params;
    *mean = mp;
    memset(out, 0, sizeof *out);
    out->n_free = res.nfree < PAPER_MAX_FREE ? res.nfree : PAPER_MAX_FREE;
    for (size_t k = 0; k < out->n_free; k++) {
        out->which[k] = res.which[k];
        out->se[k] = res.se[k];
        out->flags[k] = res.flags[k];
        out->sd[k] = res.sd[k];
    }
    fes_pso_options po;
    fes_pso_options_init_variant(&po, fo.variant);
    out->method = (paper_fit_method){.paper = paper_way,
                                 .pso = fes_pso_variant_name(fo.variant),
                                 .w = po.w,
                                 .c1 = po.c1,
                                 .c2 = po.c2,
                                 .swarm = fo.swarm,
                                 .iters = fo.iters,
                                 .runs = fo.runs,
                                 .runs_ran = res.nruns,
                                 .seed = fo.seed,
                                 .refine_lm = fo.refine_lm,
                                 .log_space = fo.space == FES_FIT_SPACE_LOG};
    out->params = res.params;
    params_diff_pct(&res.params, &P->table2, out->diff_pct);
    out->G = res.G;
    out->rmse = sqrt(res.G);
    out->mean = mp;
    params_diff_pct(&mp, &P->table2, out->mean_diff_pct);
    out->G_mean = res.G_mean;
    out->G_sd = res.G_sd;
    out->evals = res.evals;
    out->seconds = seconds;
    paper_progress(P, "identification, %s method, %zu free: G %.4g N^2 (runs: mean %.4g) in "
                      "%.2f s",
                   paper_way ? "the paper's" : "the default", nfree, res.G, res.G_mean,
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

/* The identification problem: every identification recording, tau_c = 20 ms
 * held (the paper, section 3.2), R0 tied to Km unless free. Each fit gets
 * its own (a fit sets the free parameters of its problem), so that fits run
 * side by side. */
static int ident_problem(const paper *P, fes_ident **out)
{
    fes_error err;
    fes_ident *id = fes_ident_alloc();
    *out = id;
    if (!id) {
        cli_msg(P->cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    if (fes_ident_set_model(id, &P->table2, &err) < 0)
        goto bad;
    for (size_t i = 0; i < P->n_ident; i++) {
        const paper_rec *r = &P->ident[i];
        if (fes_ident_add_record(id, r->path, r->train, r->series->t_ms, r->series->force_n,
                                 r->series->n, &err) < 0)
            goto bad;
    }
    return 0;
bad:
    cli_error(P->cmd, &err);
    return cli_exit_code(err.code);
}

/* ident<i>.csv, the fit on the identification recordings themselves. */
static int identify_outputs(paper *P)
{
    paper_ident_results *I = &P->R.identify;
    double worst = 0;
    for (int i = 0; i < 4; i++)
        worst = fmax(worst, fabs(I->free4.def.diff_pct[i]));
    I->max_abs_diff_pct = worst;
    for (size_t i = 0; i < P->n_ident; i++) {
        const paper_rec *r = &P->ident[i];
        const fes_params *models[4] = {&P->model, &P->model_paper, &P->model5, &P->table2};
        char name[96];
        snprintf(name, sizeof name, "%s.csv", r->stem);
        int rc = write_fit_csv(P, r, name, models, 4,
                               "t_ms,data_n,default_n,paper_mean_n,default_free5_n,table2_n",
                               I->records[i]);
        if (rc != 0)
            return rc;
    }
    return 0;
}

/* The force the fitted muscle can reach, and the default references if
 * the run needs them (fes_paper_reach). */
static int paper_reach(paper *P)
{
    fes_error err;
    if (fes_paper_reach(&P->R.setup, &P->model, &err) < 0) {
        cli_msg(P->cmd, "reach: %s", err.msg);
        return cli_exit_code(err.code);
    }
    return 0;
}

/* ====================================================================== */
/* Validation (Fig. 4)                                                    */
/* ====================================================================== */

static int paper_validate(paper *P)
{
    paper_validation_results *V = &P->R.validation;
    double t0 = cli_now_s();
    for (size_t i = 0; i < P->n_val; i++) {
        const paper_rec *r = &P->val[i];
        const fes_params *models[3] = {&P->model, &P->model_paper, &P->table2};
        char name[96];
        snprintf(name, sizeof name, "%s.csv", r->stem);
        int rc = write_fit_csv(P, r, name, models, 3, "t_ms,data_n,default_n,paper_mean_n,table2_n",
                               V->records[i]);
        if (rc != 0)
            return rc;
        V->mse_diff[i] = V->records[i][0].mse - V->records[i][2].mse;
    }
    V->seconds = cli_now_s() - t0;
    paper_progress(P, "validation on %zu recording%s", P->n_val, P->n_val == 1 ? "" : "s");
    return 0;
}

/* ====================================================================== */
/* Tuning (Table 1)                                                       */
/* ====================================================================== */

static int tune_case(paper *P, const fes_paper_case *lc, fes_ref *const *refs,
                     paper_tune_case *out)
{
    fes_control_options ctl;
    fes_paper_case_options(lc, &P->R.setup, &P->model, &ctl);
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
    int rc = fes_tune_set(t, &P->model, (const fes_ref *const *)refs, P->R.setup.n_scen, &ctl,
                          &to, &err);
    if (rc < 0) {
        cli_msg(P->cmd, "tuning (%s): %s", lc->key, err.msg);
        fes_tune_free(t);
        return cli_exit_code(rc);
    }
    double t0 = cli_now_s();
    fes_tune_result res;
    fes_tune_run(t, &res);
    double seconds = cli_now_s() - t0;
    fes_pid_gains t1;
    fes_pid_gains_table1(&t1);
    fes_tune_score s1;
    fes_tune_eval(t, &res.best, NULL, out->mse_per_ref_tuned);
    fes_tune_eval(t, &t1, &s1, out->mse_per_ref_paper_gains);
    fes_tune_free(t);
    paper_settings_of(lc, &ctl, &out->settings);
    out->gains = res.best;
    out->gains_diff_pct[0] = fes_paper_pct(res.best.Kp, t1.Kp);
    out->gains_diff_pct[1] = fes_paper_pct(res.best.Ki, t1.Ki);
    out->gains_diff_pct[2] = fes_paper_pct(res.best.Kd, t1.Kd);
    out->mse_tuned = res.score.mse;
    out->mse_paper_gains = s1.mse;
    out->mse_diff = res.score.mse - s1.mse;
    out->mse_diff_pct = fes_paper_pct(res.score.mse, s1.mse);
    /* the report flags 0.1 % of the width, the library's on_bound 1e-9 */
    const double gb[3] = {res.best.Kp, res.best.Ki, res.best.Kd};
    for (int i = 0; i < 3; i++) {
        out->on_bound[i] = res.on_bound[i];
        out->lb[i] = to.lb[i];
        out->ub[i] = to.ub[i];
        out->near_bound[i] = res.on_bound[i] || fes_paper_near_bound(gb[i], to.lb[i], to.ub[i]);
    }
    out->evals = res.evals;
    out->seconds = seconds;
    out->done = 1;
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

/* ====================================================================== */
/* Control (Fig. 5, Fig. 6)                                               */
/* ====================================================================== */

static void get_metrics(const fes_control *c, double first_alpha, paper_metrics *out)
{
    fes_control_get_metrics(c, &out->m);
    out->first_alpha = first_alpha;
    out->n_steps = fes_control_n_steps(c);
    for (size_t i = 0; i < out->n_steps && i < PAPER_MAX_STEPS; i++)
        fes_control_get_step(c, i, &out->steps[i]);
}

/*
 * Run the tuned and Table 1's gains side by side on one reference: the two
 * sessions share the pulse times and the 1 ms grid, so their events come in
 * the same order and one CSV row holds both. ctl_<case>_<ref>.csv is the
 * grid trace, pulses_<case>_<ref>.csv the per-pulse program.
 */
static int control_pair(paper *P, const fes_paper_case *lc, const fes_pid_gains *g2,
                        const char *spec, const char *refname, paper_control_run *out)
{
    fes_control_options ctl;
    fes_paper_case_options(lc, &P->R.setup, &P->model, &ctl);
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
    int r;
    while ((r = fes_paper_pair_next(c[0], c[1], &ev[0], &ev[1], &err)) == FES_CONTINUE) {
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
    if (r < 0) {
        cli_msg(P->cmd, "control (%s, %s): %s", lc->key, spec, err.msg);
        goto done;
    }
    if (paper_commit(P, &ot) < 0 || paper_commit(P, &op) < 0)
        goto done;
    for (int k = 0; k < 2; k++) {
        paper_metrics *m = k == 0 ? &out->tuned : &out->table1;
        get_metrics(c[k], first[k], m);
        if (m->n_steps > PAPER_MAX_STEPS) {
            cli_msg(P->cmd, "control (%s, %s): %zu steps, more than the %d the results hold",
                    lc->key, spec, m->n_steps, PAPER_MAX_STEPS);
            goto done;
        }
    }
    out->ref = spec;
    out->name = refname;
    snprintf(out->pulses, sizeof out->pulses, "%s", name);
    snprintf(out->trace, sizeof out->trace, "ctl_%s_%s.csv", lc->key, refname);
    out->mse_diff = out->tuned.m.mse - out->table1.m.mse;
    out->mse_diff_pct = fes_paper_pct(out->tuned.m.mse, out->table1.m.mse);
    rc = 0;
done:
    fes_ofile_abort(&ot);
    fes_ofile_abort(&op);
    fes_control_free(c[0]);
    fes_control_free(c[1]);
    fes_ref_free(ref);
    return rc;
}


/* The closed loop of case c, after its tuning: each reference with the tuned
 * gains beside Table 1's. */
static int control_case(paper *P, size_t c)
{
    const fes_paper_case *lc = &fes_paper_cases[c];
    const paper_tune_case *tc = &P->R.tune.cases[c];
    if (!tc->done) {
        cli_msg(P->cmd, "control (%s): the case has no tuned gains", lc->key);
        return FES_EXIT_FAIL;
    }
    paper_control_case *cc = &P->R.control.cases[c];
    fes_pid_gains g[2];
    g[0] = tc->gains;
    fes_pid_gains_table1(&g[1]);
    fes_control_options o;
    fes_paper_case_options(lc, &P->R.setup, &P->model, &o);
    paper_settings_of(lc, &o, &cc->settings);
    cc->gains_tuned = g[0];
    cc->gains_table1 = g[1];
    const paper_setup *su = &P->R.setup;
    cc->n_runs = su->n_runs;
    for (size_t r = 0; r < su->n_runs; r++) {
        int rc = control_pair(P, lc, g, su->run_ref[r], su->run_name[r], &cc->runs[r]);
        if (rc != 0)
            return rc;
    }
    cc->done = 1;
    paper_progress(P, "closed loop, %s: Fig. 5%s", lc->key,
                   c == FES_PAPER_CASE_PAPER || c == FES_PAPER_CASE_DEFAULT ? " and Fig. 6" : "");
    return 0;
}

/* ====================================================================== */
/* The steps side by side                                                 */
/* ====================================================================== */

/* What the jobs of a run share (fes_paper_jobs_run runs them). */
typedef struct steps {
    paper *P;
    fes_ident *id[4];                        /* one problem per fit */
    fes_ref *refs[FES_PAPER_MAX_SCENARIOS];  /* the tuning references */
} steps;

/* The default 4-free fit is the model the loops are tuned on: the
 * references drawn from it (a user's subject without refs) and parsed. */
static int after_default_fit(steps *S)
{
    paper *P = S->P;
    int rc = paper_reach(P);
    const paper_setup *su = &P->R.setup;
    for (size_t i = 0; i < su->n_scen && rc == 0; i++)
        rc = make_ref(P, su->scen_ref[i], &S->refs[i]);
    return rc;
}

static int run_job(void *ctx, int j)
{
    steps *S = ctx;
    paper *P = S->P;
    paper_ident_results *I = &P->R.identify;
    fes_params unused;
    int rc;
    switch (j) {
    case FES_PAPER_JOB_FIT_DEFAULT4:
        rc = fit_one(P, S->id[0], 0, 4, &I->free4.def, &P->model, &unused);
        return rc != 0 ? rc : after_default_fit(S);
    case FES_PAPER_JOB_FIT_PAPER4:
        return fit_one(P, S->id[1], 1, 4, &I->free4.paper, &unused, &P->model_paper);
    case FES_PAPER_JOB_FIT_DEFAULT5:
        return fit_one(P, S->id[2], 0, 5, &I->free5.def, &P->model5, &unused);
    case FES_PAPER_JOB_FIT_PAPER5:
        return fit_one(P, S->id[3], 1, 5, &I->free5.paper, &unused, &unused);
    case FES_PAPER_JOB_FIT_OUTPUTS:
        if ((rc = identify_outputs(P)) != 0 || (rc = paper_validate(P)) != 0)
            return rc;
        return paper_figures_fits(P);
    default: {
        size_t c = (size_t)(j - FES_PAPER_JOB_CASE);
        const fes_paper_case *lc = &fes_paper_cases[c];
        if ((rc = tune_case(P, lc, S->refs, &P->R.tune.cases[c])) != 0 || !lc->control)
            return rc;
        double t0 = cli_now_s();
        rc = control_case(P, c);
        P->R.control.cases[c].seconds = cli_now_s() - t0;
        return rc != 0 ? rc : paper_figures_case(P, c);
    }
    }
}

int paper_steps(paper *P)
{
    steps *S = calloc(1, sizeof *S);
    if (!S) {
        cli_msg(P->cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    S->P = P;
    int rc = 0;
    for (size_t k = 0; k < 4 && rc == 0; k++)
        rc = ident_problem(P, &S->id[k]);
    paper_ident_results *I = &P->R.identify;
    I->table2 = P->table2;
    I->r0_km_offset = FES_R0_KM_OFFSET;
    if (rc == 0)
        I->n_samples = fes_ident_sample_count(S->id[0]);
    paper_tune_results *T = &P->R.tune;
    fes_tune_options to;
    fes_tune_options_init(&to);
    T->pso = fes_pso_variant_name(FES_PSO_LDIW); /* fes_tune_options_init's */
    T->refine = fes_tune_refine_name(to.refine);
    T->w = to.pso.w;
    T->w_end = to.pso.w_end;
    T->c1 = to.pso.c1;
    T->c2 = to.pso.c2;
    T->swarm = to.swarm;
    T->iters = P->iters;
    T->runs = to.runs;
    T->seed = P->seed;
    fes_pid_gains_table1(&T->table1);
    paper_control_results *C = &P->R.control;
    C->grid_ms = FES_CONTROL_GRID_MS;
    C->settle_band_pct = 2; /* fes_control_step's band */
    if (rc == 0) {
        int job_rc[FES_PAPER_N_JOBS];
        rc = fes_paper_jobs_run(run_job, S, job_rc);
    }
    /* each step's time is the sum of its parts': they ran side by side */
    I->seconds = I->free4.def.seconds + I->free4.paper.seconds + I->free5.def.seconds +
                 I->free5.paper.seconds;
    T->seconds = 0;
    C->seconds = 0;
    for (size_t c = 0; c < FES_PAPER_N_CASES; c++) {
        T->seconds += T->cases[c].seconds;
        C->seconds += C->cases[c].seconds;
    }
    for (size_t k = 0; k < 4; k++)
        fes_ident_free(S->id[k]);
    for (size_t i = 0; i < FES_PAPER_MAX_SCENARIOS; i++)
        fes_ref_free(S->refs[i]);
    free(S);
    return rc;
}

/* ====================================================================== */
/* What no step stores: the recordings, the data, provenance and timing   */
/* ====================================================================== */

void paper_finish_results(paper *P)
{
    paper_results *R = &P->R;
    /* the recordings, as the results name them */
    R->n_ident = P->n_ident;
    R->n_val = P->n_val;
    for (int l = 0; l < 2; l++) {
        const paper_rec *src = l == 0 ? P->ident : P->val;
        paper_rec_info *dst = l == 0 ? R->ident : R->val;
        size_t n = l == 0 ? P->n_ident : P->n_val;
        for (size_t i = 0; i < n; i++)
            dst[i] = (paper_rec_info){src[i].label, src[i].data, src[i].train_spec,
                                      src[i].stem, src[i].series->n};
    }
    /* what the manifest said of the data */
    paper_data_info *d = &R->data;
    const fes_manifest *m = P->manifest;
    d->dir = P->data_dir;
    d->description = m->description;
    d->has_noise = m->has_noise;
    d->noise_sd_n = m->noise_sd_n;
    d->n_truth = m->n_truth;
    for (size_t k = 0; k < m->n_truth; k++) {
        d->truth_key[k] = m->truth_key[k];
        d->truth_value[k] = m->truth_value[k];
        d->truth_is_int[k] = m->truth_is_int[k];
    }
    /* provenance and timing */
    paper_provenance *pv = &R->provenance;
    pv->fes_version = FES_VERSION;
    pv->command = cli_command_line();
    pv->utc[0] = '\0';
    time_t now = time(NULL);
    struct tm tm;
    if (gmtime_r(&now, &tm))
        strftime(pv->utc, sizeof pv->utc, "%Y-%m-%dT%H:%M:%SZ", &tm);
    pv->seed = P->seed;
    R->timing = (paper_timing){R->identify.seconds, R->validation.seconds, R->tune.seconds,
                               R->control.seconds, R->figures_seconds,
                               cli_now_s() - P->t_start};
}
