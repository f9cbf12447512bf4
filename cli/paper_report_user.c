/*
 * paper_report_user.c - report.md of `fes paper --data DIR` on a user's
 * subject (a manifest without a `truth` block): the warnings first, then
 * what the run used (recordings, references as REF strings, currents), the
 * fit, the validation, the tuning and the closed loop. Nothing is compared
 * with the paper's Table 1 or Table 2: they describe another muscle. Every
 * number is a field of the results (summary.json holds it).
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>

#include "paper.h"
#include "paper_tables.h"
#include "paper_text.h"

static double cnt(size_t n) { return (double)n; }

static void recordings(FILE *f, paper_text *T, const paper_rec_info *r, size_t n)
{
    fputs("| recording | file | train (SPEC) | samples |\n| --- | --- | --- | --- |\n", f);
    for (size_t i = 0; i < n; i++) {
        fputs("| ", f);
        paper_text_code(f, r[i].label);
        fputs(" | ", f);
        paper_text_code(f, r[i].data);
        fputs(" | ", f);
        paper_text_code(f, r[i].train_spec);
        fprintf(f, " | %s |\n", TNUM(T, cnt(r[i].n)));
    }
    fputc('\n', f);
}

static void used(FILE *f, paper_text *T, const paper_results *R)
{
    const paper_setup *su = &R->setup;
    fprintf(f, "## What this run used\n\nIdentification recordings (fitted jointly):\n\n");
    recordings(f, T, R->ident, R->n_ident);
    if (R->n_val > 0) {
        fputs("Validation recordings (predicted):\n\n", f);
        recordings(f, T, R->val, R->n_val);
    } else {
        fputs("No validation recording.\n\n", f);
    }
    fprintf(f, "Current: alpha = 1 stands for `%s mA`, the limit is `%s mA`; a pulse every "
               "%s ms. At the limit the fitted muscle makes at most %s N.\n\n",
            TNUM(T, su->i_ident_ma), TNUM(T, su->i_max_ma), TNUM(T, su->period_ms),
            TNUM(T, su->reach_n));
    fputs("References: the tuning uses ", f);
    for (size_t i = 0; i < su->n_scen; i++) {
        paper_text_code(f, su->scen_ref[i]);
        fputs(i + 1 < su->n_scen ? ", " : "", f);
    }
    fputs("; the staircase is ", f);
    paper_text_code(f, su->staircase);
    if (su->refs_from_data)
        fprintf(f, ". The manifest gives no `refs`, so these were drawn from the fitted muscle: "
                   "a third, a half and two thirds of the %s N it makes at %s mA, rounded to "
                   "two digits.\n\n",
                TNUM(T, su->reach_n), TNUM(T, su->i_max_ma));
    else
        fputs(" (the manifest's `refs`).\n\n", f);
}

static const char *flag_words(int flags)
{
    if (flags & FES_FIT_AT_BOUND)
        return "at its bound";
    if (flags & FES_FIT_UNDETERMINED)
        return "undetermined";
    if (flags & FES_FIT_CORRELATED)
        return "correlated";
    if (flags & FES_FIT_LARGE_SE)
        return "large se";
    return "";
}

static void fit(FILE *f, paper_text *T, const paper_results *R)
{
    static const char *const units[6] = {"N/ms", "ms", "ms", "", "", "ms"};
    const paper_ident_results *I = &R->identify;
    const paper_fit *d4 = &I->free4.def, *d5 = &I->free5.def, *p4 = &I->free4.paper;
    fprintf(f, "## Identification\n\nThe default method (up to %s runs of the constriction "
               "PSO in log space, each polished by Levenberg-Marquardt, stopping once two "
               "agree: %s ran) fits %s parameters (A, tau1, "
               "tau2, Km; tau_c = %s ms, R0 = Km + %s) over %s samples. "
               "`identify.default`:\n\n"
               "| parameter | unit | value | standard error | flag |\n"
               "| --- | --- | --- | --- | --- |\n",
            TNUM(T, cnt(d4->method.runs)), TNUM(T, cnt(d4->method.runs_ran)),
            TNUM(T, cnt(d4->n_free)),
            TNUM(T, d4->params.tau_c_ms), TNUM(T, I->r0_km_offset),
            TNUM(T, cnt(I->n_samples)));
    for (size_t k = 0; k < d4->n_free; k++) {
        int ip = d4->which[k];
        fprintf(f, "| %s | %s | %s | %s | %s |\n", fes_iparam_names[ip],
                ip < FES_P_COUNT ? units[ip] : "", TNUM(T, fes_params_get(&d4->params, ip)),
                paper_se_text(T, d4->se[k], d4->flags[k]), flag_words(d4->flags[k]));
    }
    fprintf(f, "| R0 (= Km + %s) | | %s | | |\n", TNUM(T, I->r0_km_offset),
            TNUM(T, d4->params.R0));
    fprintf(f, "\nG (Eq. 6) is %s N² (RMSE %s N). With R0 free too (%s parameters) G is %s "
               "N²; the paper's method (its PSO, %s runs, no refinement) reaches %s N² at its "
               "best run (mean of the runs %s N²).\n\n",
            TNUM(T, d4->G), TNUM(T, d4->rmse), TNUM(T, cnt(d5->n_free)), TNUM(T, d5->G),
            TNUM(T, cnt(p4->method.runs)), TNUM(T, p4->G), TNUM(T, p4->G_mean));
    if (R->data.has_noise)
        fprintf(f, "The manifest gives a sensor noise of %s N sd: G cannot go much below %s "
                   "N².\n\n",
                TNUM(T, R->data.noise_sd_n), TNUM(T, R->data.noise_sd_n * R->data.noise_sd_n));
    paper_report_figure(f, R, "fig_ident", "The identification recordings, data against the models");
}

static void validation(FILE *f, paper_text *T, const paper_results *R)
{
    if (R->n_val == 0)
        return;
    fprintf(f, "## Validation\n\nThe fitted model predicts the other recordings. A R² below "
               "%s is warned about. `validation.records`:\n\n"
               "| recording | samples | MSE (N²) | RMSE (N) | R² | peak force error |\n"
               "| --- | --- | --- | --- | --- | --- |\n",
            TNUM(T, PAPER_POOR_R2));
    for (size_t i = 0; i < R->n_val; i++) {
        const fes_fit_score *s = &R->validation.records[i][0];
        fputs("| ", f);
        paper_text_code(f, R->val[i].label);
        fprintf(f, " | %s | %s | %s | %s | %s %% |\n", TNUM(T, cnt(R->val[i].n)),
                TNUM(T, s->mse), TNUM(T, s->rmse), TNUM(T, s->r2), TDIF(T, s->peak_err_pct));
    }
    paper_report_figure(f, R, "fig4", "The validation recordings, recorded against predicted force");
}

static void tuning(FILE *f, paper_text *T, const paper_results *R)
{
    const paper_tune_results *Tu = &R->tune;
    const paper_setup *su = &R->setup;
    fprintf(f, "\n## PID tuning\n\nThe gains are tuned by PSO (%s, %s particles × %s "
               "iterations, seed %s) on the fitted model, minimising the mean MSE over the "
               "tuning references, in two loops: **default safety limits** (",
            Tu->pso, TNUM(T, cnt(Tu->swarm)), TNUM(T, cnt(Tu->iters)),
            TNUM(T, (double)Tu->seed));
    paper_settings_words(f, T, &Tu->cases[FES_PAPER_CASE_DEFAULT].settings);
    fputs("; the gains to use) and **the paper's loop** (", f);
    paper_settings_words(f, T, &Tu->cases[FES_PAPER_CASE_PAPER].settings);
    fputs("; no amplitude limit, for comparison only). `tune.cases`:\n\n"
          "| loop | Kp | Ki | Kd | mean MSE (N²) | gains on a search bound |\n"
          "| --- | --- | --- | --- | --- | --- |\n",
          f);
    static const int lk[2] = {FES_PAPER_CASE_DEFAULT, FES_PAPER_CASE_PAPER};
    for (int l = 0; l < 2; l++) {
        const paper_tune_case *c = &Tu->cases[lk[l]];
        fprintf(f, "| %s | %s | %s | %s | %s | %s%s%s%s |\n",
                paper_loop_words(lk[l] == FES_PAPER_CASE_PAPER), TNUM(T, c->gains.Kp),
                TNUM(T, c->gains.Ki), TNUM(T, c->gains.Kd), TNUM(T, c->mse_tuned),
                c->near_bound[0] ? "Kp " : "", c->near_bound[1] ? "Ki " : "",
                c->near_bound[2] ? "Kd" : "",
                c->near_bound[0] || c->near_bound[1] || c->near_bound[2] ? "" : "none");
    }
    fputs("\nPer reference (N²):\n\n| loop | reference | MSE, tuned gains |\n"
          "| --- | --- | --- |\n",
          f);
    for (int l = 0; l < 2; l++)
        for (size_t r = 0; r < su->n_scen; r++) {
            fprintf(f, "| %s | ", paper_loop_words(lk[l] == FES_PAPER_CASE_PAPER));
            paper_text_code(f, su->scen_ref[r]);
            fprintf(f, " | %s |\n", TNUM(T, Tu->cases[lk[l]].mse_per_ref_tuned[r]));
        }
}

static void control(FILE *f, paper_text *T, const paper_results *R)
{
    const paper_control_results *C = &R->control;
    fprintf(f, "\n## Closed loop\n\nThe tuned gains of each loop on the fitted model, for "
               "each reference. Overshoot is in %% of the first step; settling is into a band "
               "of %s %% of the step (never: it does not settle within the step).\n\n",
            TNUM(T, C->settle_band_pct));
    static const int lk[2] = {FES_PAPER_CASE_DEFAULT, FES_PAPER_CASE_PAPER};
    static const char *const key[2] = {"default", "paper"};
    for (int l = 0; l < 2; l++) {
        const paper_control_case *cc = &C->cases[lk[l]];
        fprintf(f, "### %s\n\n`control.cases.%s`:\n\n"
                   "| reference | MSE (N²) | largest current (mA) | overshoot (%%) | settling "
                   "(ms) |\n| --- | --- | --- | --- | --- |\n",
                paper_loop_words(lk[l] == FES_PAPER_CASE_PAPER), key[l]);
        for (size_t r = 0; r < cc->n_runs; r++) {
            const paper_metrics *m = &cc->runs[r].tuned;
            fputs("| ", f);
            paper_text_code(f, cc->runs[r].ref);
            fprintf(f, " | %s | %s | %s | %s |\n", TNUM(T, m->m.mse),
                    TNUM(T, m->m.current_max_ma), TNUM(T, m->steps[0].overshoot_pct),
                    TSETTLE(T, m->steps[0].settle_ms));
        }
        char nm[32], cap[96];
        snprintf(nm, sizeof nm, "fig5_%s", key[l]);
        snprintf(cap, sizeof cap, "The tuning references, %s", paper_loop_words(l == 1));
        paper_report_figure(f, R, nm, cap);
        snprintf(nm, sizeof nm, "fig6_%s", key[l]);
        snprintf(cap, sizeof cap, "The staircase, %s", paper_loop_words(l == 1));
        paper_report_figure(f, R, nm, cap);
        fputc('\n', f);
    }
    fputs("The figures and CSV traces also show the paper's Table 1 gains (for another "
          "muscle) beside the tuned ones; the report does not compare them.\n",
          f);
}

void paper_user_report(const paper *P, FILE *f, paper_text *T)
{
    const paper_results *R = &P->R;
    fputs("# fes paper on a user's subject\n\nThe pipeline of Ben Hmed et al. (identification, "
          "validation, PID tuning by PSO, closed loop), run by ",
          f);
    paper_text_code(f, "fes paper");
    fputs(" on the recordings in ", f);
    paper_text_code(f, R->data.dir);
    if (R->data.description && R->data.description[0]) {
        fputs(": ", f);
        paper_text_code(f, R->data.description);
    }
    fputs(". The manifest has no `truth` block, so this is a user's subject: nothing here is "
          "compared with the paper's Table 1 or Table 2. Numbers are printed with `%.4g`; "
          "each one is in `summary.json`.\n\n",
          f);
    paper_report_warnings(f, R);
    used(f, T, R);
    fit(f, T, R);
    validation(f, T, R);
    tuning(f, T, R);
    control(f, T, R);
    paper_report_tail(f, T, R);
}
