/*
 * paper_report.c - report.md of `fes paper`, written from the typed
 * results (paper_results.h) alone: every number it prints is a field of
 * the results printed with %.4g, and summary.json holds the same field
 * (tests/cli/paper.sh checks this). A number the report needs that is not
 * finite fails the report (exit 1, nothing written); its tables are
 * paper_tables.c.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cli.h"
#include "paper.h"
#include "paper_tables.h"
#include "paper_text.h"

/* A count as the report prints numbers (%.4g). */
static double cnt(size_t n) { return (double)n; }

static void write_report(const paper *P, FILE *f, paper_text *T)
{
    if (P->R.setup.user) {
        paper_user_report(P, f, T);
        return;
    }
    const paper_results *R = &P->R;
    const paper_ident_results *I = &R->identify;
    const paper_fit *d4 = &I->free4.def, *p4 = &I->free4.paper, *d5 = &I->free5.def,
                    *p5 = &I->free5.paper;
    const paper_tune_results *Tu = &R->tune;
    const paper_tune_case *tp = &Tu->cases[FES_PAPER_CASE_PAPER],
                          *td = &Tu->cases[FES_PAPER_CASE_DEFAULT];
    const paper_control_results *C = &R->control;
    fprintf(f, "# Ben Hmed et al., reproduced by fes\n\n"
               "The paper: *A Novel Strategy for Adjusting Current Pulse Amplitude of "
               "FES-Systems with PID based on PSO Algorithm Method to Control the Muscle "
               "Force*. This report was written by ");
    paper_text_code(f, "fes paper");
    fputs(" from the recordings in ", f);
    paper_text_code(f, R->data.dir);
    if (R->data.description && R->data.description[0]) {
        fputs(": ", f);
        paper_text_code(f, R->data.description);
    }
    fprintf(f, ".\n\n**How to read it.** Every table puts the paper's value beside ours and "
               "the difference (ours − paper, and in %% of the paper's value where it "
               "helps). Numbers are printed with `%%.4g`; each one is in "
               "`summary.json`, at the path named above each table. "
               "Where the paper gives no number (its figures only), the column compares with "
               "the paper's own choice run on our model (Table 2's parameters, Table 1's "
               "gains). `docs/paper.md` explains the readings and the defaults.\n\n");

    paper_report_warnings(f, R);

    /* ---- in short ---- */
    fprintf(f, "**In short.** The default method (%s free, PSO + LM) lands within %s %% of "
               "Table 2 on every parameter; the paper's method (mean of %s runs) is %s %% off "
               "on A. The gains tuned on the identified model give a mean MSE of %s N² against "
               "%s N² for Table 1's gains in the paper's loop, and %s N² against %s N² under "
               "the default safety limits.\n\n",
            TNUM(T, cnt(d4->n_free)), TNUM(T, I->max_abs_diff_pct),
            TNUM(T, cnt(p4->method.runs)), TDIF(T, p4->mean_diff_pct[FES_P_A]),
            TNUM(T, tp->mse_tuned), TNUM(T, tp->mse_paper_gains), TNUM(T, td->mse_tuned),
            TNUM(T, td->mse_paper_gains));

    /* ---- identification ---- */
    fprintf(f, "## Identification (Table 2)\n\n"
               "The model is fitted to the identification recording%s (G, Eq. 6, over %s "
               "samples). Two methods:\n\n"
               "- **the paper's method**: the paper's PSO (w %s, c1 %s, c2 %s, %s particles "
               "× %s iterations), %s independent runs, no refinement; Table 2 is the mean of "
               "the runs' best parameters, so the mean ± sd is what compares with it;\n"
               "- **the default method** (ours): up to %s runs of the constriction PSO in log "
               "space, each polished by Levenberg-Marquardt, stopping once two runs agree on "
               "the best point (%s ran here); the best run, with its standard errors.\n\n",
            R->n_ident > 1 ? "s" : "", TNUM(T, cnt(I->n_samples)), TNUM(T, p4->method.w),
            TNUM(T, p4->method.c1), TNUM(T, p4->method.c2), TNUM(T, cnt(p4->method.swarm)),
            TNUM(T, cnt(p4->method.iters)), TNUM(T, cnt(p4->method.runs)),
            TNUM(T, cnt(d4->method.runs)), TNUM(T, cnt(d4->method.runs_ran)));
    fprintf(f, "Two readings of the paper: **section 3.2** frees %s parameters (A, tau1, "
               "tau2, Km; tau_c = %s ms, R0 = Km + %s), **section 4.2** frees %s (R0 too). "
               "**Our default is %s free with the default method**: that model is the one "
               "validated, tuned and controlled below. Its largest difference from Table 2 "
               "is %s %%.\n\n",
            TNUM(T, cnt(d4->n_free)), TNUM(T, I->table2.tau_c_ms), TNUM(T, I->r0_km_offset),
            TNUM(T, cnt(d5->n_free)), TNUM(T, cnt(d4->n_free)), TNUM(T, I->max_abs_diff_pct));
    fprintf(f, "**Reading of section 3.2: %s free (the default).** `identify.default`, "
               "`identify.paper`:\n\n",
            TNUM(T, cnt(d4->n_free)));
    paper_ident_table(f, T, I, &I->free4);
    fprintf(f, "**Reading of section 4.2: %s free.** `identify.free5`:\n\n",
            TNUM(T, cnt(d5->n_free)));
    paper_ident_table(f, T, I, &I->free5);
    if (R->data.has_noise)
        fprintf(f, "The recordings carry white noise of %s N sd, so G cannot go below about "
                   "%s N² (the noise floor).\n\n",
                TNUM(T, R->data.noise_sd_n), TNUM(T, R->data.noise_sd_n * R->data.noise_sd_n));
    paper_report_figure(f, R, "fig_ident", "The identification recording, data against the models");

    /* ---- validation ---- */
    if (R->n_val > 0) {
        const paper_validation_results *V = &R->validation;
        fprintf(f, "## Validation (Fig. 4)\n\n"
                   "The default model (%s free, PSO + LM) predicts the other recordings. "
                   "The paper computed an MSE per train but printed none: the paper's column "
                   "is Table 2's parameters played on the same recordings. "
                   "`validation.records`:\n\n"
                   "| recording | samples | MSE, Table 2's model (N²) | MSE, ours (N²) | "
                   "difference (N²) | RMSE, ours (N) | R², ours | peak force error, ours | "
                   "MSE, paper's method (mean of runs) (N²) |\n"
                   "| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
                TNUM(T, cnt(d4->n_free)));
        for (size_t i = 0; i < R->n_val; i++) {
            const fes_fit_score *ours = &V->records[i][0], *pm = &V->records[i][1],
                                *t2 = &V->records[i][2];
            fputs("| ", f);
            paper_text_code(f, R->val[i].label); /* text of the manifest, not a number of ours */
            fprintf(f, " | %s | %s | %s | %s | %s | %s | %s %% | %s |\n",
                    TNUM(T, cnt(R->val[i].n)), TNUM(T, t2->mse), TNUM(T, ours->mse),
                    TDIF(T, V->mse_diff[i]), TNUM(T, ours->rmse), TNUM(T, ours->r2),
                    TDIF(T, ours->peak_err_pct), TNUM(T, pm->mse));
        }
        paper_report_figure(f, R, "fig4", "Fig. 4: recorded against predicted force");
    }

    /* ---- tuning ---- */
    fprintf(f, "## PID tuning (Table 1)\n\n"
               "The gains are tuned by PSO (%s, %s particles × %s iterations, one run, seed "
               "%s: the paper's budget) on the identified model, minimising the mean MSE "
               "(Eq. 10, on a grid of %s ms) over the three scenarios of Fig. 5 (%s, %s and "
               "%s N for %s ms each), with a pulse every %s ms (CFT20), in two loops:\n\n"
               "- **the paper's loop** (Eq. 8 as printed): ",
            Tu->pso, TNUM(T, cnt(Tu->swarm)), TNUM(T, cnt(Tu->iters)),
            TNUM(T, (double)Tu->seed), TNUM(T, C->grid_ms), TNUM(T, fes_paper_scenario_n[0]),
            TNUM(T, fes_paper_scenario_n[1]), TNUM(T, fes_paper_scenario_n[2]),
            TNUM(T, FES_PAPER_SCENARIO_MS), TNUM(T, tp->settings.period_ms));
    paper_settings_words(f, T, &tp->settings);
    fputs(";\n- **default safety limits** (ours): ", f);
    paper_settings_words(f, T, &td->settings);
    fprintf(f, " (%s mA / %s mA).\n\nTable 1's gains are scored in the same loops. "
               "`tune.cases.paper`, `tune.cases.default`:\n\n",
            TNUM(T, td->settings.i_max_ma), TNUM(T, td->settings.i_ident_ma));
    fprintf(f, "| gain (per pulse, alpha per N) | Table 1 (paper) | tuned, paper's loop | "
               "difference | tuned, default limits | difference |\n"
               "| --- | --- | --- | --- | --- | --- |\n");
    static const char *const gains[3] = {"Kp", "Ki", "Kd"};
    const double t1[3] = {Tu->table1.Kp, Tu->table1.Ki, Tu->table1.Kd};
    const double gp[3] = {tp->gains.Kp, tp->gains.Ki, tp->gains.Kd};
    const double gd[3] = {td->gains.Kp, td->gains.Ki, td->gains.Kd};
    for (int g = 0; g < 3; g++)
        fprintf(f, "| %s | %s | %s | %s %% | %s | %s %% |\n", gains[g], TNUM(T, t1[g]),
                TNUM(T, gp[g]), TDIF(T, tp->gains_diff_pct[g]), TNUM(T, gd[g]),
                TDIF(T, td->gains_diff_pct[g]));
    fprintf(f, "\nThe mean MSE of the three scenarios (`tune.mse_tuned` and "
               "`tune.mse_paper_gains` are the paper's loop):\n\n"
               "| loop | MSE, Table 1's gains (N²) | MSE, tuned gains (N²) | difference (N²) "
               "| difference |\n| --- | --- | --- | --- | --- |\n");
    const paper_tune_case *lk[2] = {tp, td};
    for (int l = 0; l < 2; l++)
        fprintf(f, "| %s | %s | %s | %s | %s %% |\n", paper_loop_words(l == 0),
                TNUM(T, lk[l]->mse_paper_gains), TNUM(T, lk[l]->mse_tuned),
                TDIF(T, lk[l]->mse_diff), TDIF(T, lk[l]->mse_diff_pct));
    fprintf(f, "\nPer scenario (N²):\n\n| loop | reference (N) | Table 1's gains | tuned gains "
               "|\n| --- | --- | --- | --- |\n");
    for (int l = 0; l < 2; l++)
        for (int r = 0; r < FES_PAPER_N_SCENARIOS; r++)
            fprintf(f, "| %s | %s | %s | %s |\n", paper_loop_words(l == 0),
                    TNUM(T, fes_paper_scenario_n[r]), TNUM(T, lk[l]->mse_per_ref_paper_gains[r]),
                    TNUM(T, lk[l]->mse_per_ref_tuned[r]));

    /* ---- control ---- */
    const paper_control_case *cp = &C->cases[FES_PAPER_CASE_PAPER],
                             *cd = &C->cases[FES_PAPER_CASE_DEFAULT];
    const paper_metrics *stair = &cp->runs[3].tuned;
    fprintf(f, "\n## Control (Fig. 5 and Fig. 6)\n\n"
               "The closed loop on the identified model with the tuned gains of each loop "
               "beside Table 1's: Fig. 5's three scenarios and Fig. 6's staircase (%s, %s "
               "and %s N, %s N more every %s ms). The paper shows these as figures only, so "
               "the paper's column is Table 1's gains. Overshoot is in %% of the step, "
               "settling is into a band of %s %% of the step (never: it does not settle within the "
               "step).\n\n",
            TNUM(T, stair->steps[0].ref_n), TNUM(T, stair->steps[1].ref_n),
            TNUM(T, stair->steps[2].ref_n), TNUM(T, stair->steps[1].step_n),
            TNUM(T, FES_PAPER_SCENARIO_MS), TNUM(T, C->settle_band_pct));
    static const char *const lkey[2] = {"paper", "default"};
    const paper_control_case *cc[2] = {cp, cd};
    for (int l = 0; l < 2; l++) {
        fprintf(f, "### %s%s\n\n`control.cases.%s`: ",
                l == 0 ? "As the paper ran them: " : "With the ", paper_loop_words(l == 0),
                lkey[l]);
        paper_settings_words(f, T, &cc[l]->settings);
        fputs(".\n\n", f);
        paper_control_table(f, T, C, cc[l]);
        char cap[160];
        snprintf(cap, sizeof cap, "Fig. 5 A/B/C, %s", paper_loop_words(l == 0));
        char nm[32];
        snprintf(nm, sizeof nm, "fig5_%s", lkey[l]);
        paper_report_figure(f, R, nm, cap);
        snprintf(cap, sizeof cap, "Fig. 6, the staircase, %s", paper_loop_words(l == 0));
        snprintf(nm, sizeof nm, "fig6_%s", lkey[l]);
        paper_report_figure(f, R, nm, cap);
        fputc('\n', f);
    }

    /* ---- readings ---- */
    const paper_tune_case *tp30 = &Tu->cases[FES_PAPER_CASE_PAPER_T30];
    fprintf(f, "## Where the paper disagrees with itself\n\n"
               "| question | one reading | the other | our default |\n"
               "| --- | --- | --- | --- |\n"
               "| free parameters | section 3.2: %s (A, tau1, tau2, Km; R0 = Km + %s, tau_c = "
               "%s ms) | section 4.2: %s (R0 too) | %s |\n"
               "| pulse period of the control runs | section 4.3: CFT20, %s ms | Fig. 5's "
               "caption: MCFT30, %s ms | %s ms |\n"
               "| the integral of Eq. 8 | as printed: a plain sum | the text: a "
               "\"trapezoidal approximation\" | the plain sum |\n\n",
            TNUM(T, cnt(d4->n_free)), TNUM(T, I->r0_km_offset), TNUM(T, I->table2.tau_c_ms),
            TNUM(T, cnt(d5->n_free)), TNUM(T, cnt(d4->n_free)), TNUM(T, tp->settings.period_ms),
            TNUM(T, tp30->settings.period_ms), TNUM(T, tp->settings.period_ms));
    fprintf(f, "**%s or %s free parameters.** The two tables of the identification give "
               "both. With the default method, G is %s N² (%s free) against %s N² (%s free); "
               "the paper's method's runs have G %s ± %s N² against %s ± %s N².\n\n",
            TNUM(T, cnt(d4->n_free)), TNUM(T, cnt(d5->n_free)), TNUM(T, d4->G),
            TNUM(T, cnt(d4->n_free)), TNUM(T, d5->G), TNUM(T, cnt(d5->n_free)),
            TNUM(T, p4->G_mean), TSD(T, p4->G_sd, p4->method.runs), TNUM(T, p5->G_mean),
            TSD(T, p5->G_sd, p5->method.runs));
    fprintf(f, "**CFT20 or MCFT30.** The same tuning and closed loop at a pulse every %s ms "
               "(`tune.cases.*_T30`, `control.cases.*_T30`). The gains are per pulse (Eq. 8 "
               "has no period), so Table 1's gains act differently at the two periods:\n\n"
               "| loop | period | settings | MSE, Table 1's gains (N²) | MSE, tuned (N²) | "
               "difference (N²) | difference | tuned Kp / Ki / Kd |\n"
               "| --- | --- | --- | --- | --- | --- | --- | --- |\n",
            TNUM(T, tp30->settings.period_ms));
    static const int t30[4] = {FES_PAPER_CASE_PAPER, FES_PAPER_CASE_PAPER_T30, FES_PAPER_CASE_DEFAULT,
                               FES_PAPER_CASE_DEFAULT_T30};
    for (int k = 0; k < 4; k++)
        paper_tune_row(f, T, &Tu->cases[t30[k]]);
    fputc('\n', f);
    paper_report_figure(f, R, "fig5_paper_T30", "Fig. 5 at MCFT30, the paper's loop");
    paper_report_figure(f, R, "fig5_default_T30", "Fig. 5 at MCFT30, default safety limits");
    fprintf(f, "\n**A plain sum or a trapezoid.** Eq. 8 as printed sums the errors; with the "
               "trapezoid the text names, the integral adds `Ki (e(k) + e(k-1))/2`. With "
               "`e(-1) = 0` that is the sum less `e(k)/2`, i.e. Kp lowered by `Ki/2`, so the "
               "readings barely differ (`tune.cases.*_trapezoid`):\n\n"
               "| loop | period | settings | MSE, Table 1's gains (N²) | MSE, tuned (N²) | "
               "difference (N²) | difference | tuned Kp / Ki / Kd |\n"
               "| --- | --- | --- | --- | --- | --- | --- | --- |\n");
    static const int trap[4] = {FES_PAPER_CASE_PAPER, FES_PAPER_CASE_PAPER_TRAPEZOID,
                                FES_PAPER_CASE_DEFAULT, FES_PAPER_CASE_DEFAULT_TRAPEZOID};
    for (int k = 0; k < 4; k++)
        paper_tune_row(f, T, &Tu->cases[trap[k]]);

    paper_report_tail(f, T, R);
}

int paper_report(paper *P)
{
    paper_text T = {0};
    fes_ofile of = {0};
    if (paper_open(P, "report.md", &of) < 0)
        return FES_EXIT_FAIL;
    write_report(P, of.fp, &T);
    if (T.missing) {
        cli_msg(P->cmd, "report.md: %s is not a number", T.missing);
        fes_ofile_abort(&of);
        return FES_EXIT_FAIL;
    }
    if (ferror(of.fp) || paper_commit(P, &of) < 0) {
        fes_ofile_abort(&of);
        return FES_EXIT_FAIL;
    }
    return 0;
}
