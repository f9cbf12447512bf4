/*
 * paper_tables.c - the tables of report.md of `fes paper` (paper_tables.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include "paper_tables.h"

#include <math.h>

#include "loop.h"

const char *paper_loop_words(int paper_loop)
{
    return paper_loop ? "the paper's loop" : "default safety limits";
}

void paper_settings_words(FILE *f, paper_text *T, const paper_settings *s)
{
    fprintf(f, "alpha in [%s, %s], anti-windup %s, derivative on the %s, integral: %s",
            TNUM(T, s->alpha_min), TNUM(T, s->alpha_max),
            cli_anti_windup_name((int)s->anti_windup), cli_derivative_name((int)s->derivative),
            cli_integral_name((int)s->integral));
}

/* v[k] for the free quantity k that is FES_IP_* ip (the first base
 * parameters share their FES_P_* index), or NaN if ip was not free. */
static double free_value(const paper_fit *f, const double *v, int ip)
{
    for (size_t k = 0; k < f->n_free; k++)
        if (f->which[k] == ip)
            return v[k];
    return (double)NAN;
}

static int free_flags(const paper_fit *f, int ip)
{
    for (size_t k = 0; k < f->n_free; k++)
        if (f->which[k] == ip)
            return f->flags[k];
    return 0;
}

const char *paper_se_text(paper_text *T, double se, int flags)
{
    if (flags & FES_FIT_AT_BOUND)
        return "se not meaningful (at its bound)";
    if (!isfinite(se))
        return "se undetermined";
    return TNUM(T, se);
}

void paper_ident_table(FILE *f, paper_text *T, const paper_ident_results *I,
                       const paper_reading *rd)
{
    static const char *const units[6] = {"N/ms", "ms", "ms", "", "", "ms"};
    const paper_fit *pm = &rd->paper, *df = &rd->def;
    size_t nfree = df->n_free;
    fprintf(f, "| parameter | unit | Table 2 (paper) | paper's method: mean ± sd of the runs "
               "| difference | paper's method: best run | difference | default method "
               "(PSO + LM) ± se | difference |\n"
               "| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for (int i = 0; i < FES_P_COUNT; i++) {
        const char *nm = fes_param_names[i];
        int is_free = (size_t)i < nfree;
        char held[64] = "";
        if (!is_free)
            snprintf(held, sizeof held, " (%s)", i == FES_P_R0 ? "= Km + 1.04" : "held");
        fprintf(f, "| %s | %s | %s%s |", nm, units[i], TNUM(T, fes_params_get(&I->table2, i)),
                i == FES_P_R0 ? " (= Km + 1.04)" : i == FES_P_TAU_C ? " (fixed)" : "");
        /* the free quantities are the first n_free base parameters, in order */
        if (is_free)
            fprintf(f, " %s ± %s | %s %% | %s | %s %% | %s ± %s | %s %% |\n",
                    TNUM(T, fes_params_get(&pm->mean, i)),
                    TSD(T, free_value(pm, pm->sd, i), pm->method.runs),
                    TDIF(T, pm->mean_diff_pct[i]), TNUM(T, fes_params_get(&pm->params, i)),
                    TDIF(T, pm->diff_pct[i]), TNUM(T, fes_params_get(&df->params, i)),
                    paper_se_text(T, free_value(df, df->se, i), free_flags(df, i)),
                    TDIF(T, df->diff_pct[i]));
        else
            fprintf(f, " %s%s | %s %% | %s%s | %s %% | %s%s | %s %% |\n",
                    TNUM(T, fes_params_get(&pm->mean, i)), held, TDIF(T, pm->mean_diff_pct[i]),
                    TNUM(T, fes_params_get(&pm->params, i)), held, TDIF(T, pm->diff_pct[i]),
                    TNUM(T, fes_params_get(&df->params, i)), held, TDIF(T, df->diff_pct[i]));
    }
    fprintf(f, "| G (Eq. 6) | N² | not reported | %s ± %s | | %s | | %s | |\n\n",
            TNUM(T, pm->G_mean), TSD(T, pm->G_sd, pm->method.runs), TNUM(T, pm->G),
            TNUM(T, df->G));
}

/* " T1 / tuned |": one quantity of a closed-loop run with both gains. */
static void pair(FILE *f, const char *table1, const char *tuned)
{
    fprintf(f, " %s / %s |", table1, tuned);
}

void paper_control_table(FILE *f, paper_text *T, const paper_control_results *C,
                         const paper_control_case *cc)
{
    fprintf(f, "| reference | MSE, Table 1's gains (N²) | MSE, tuned gains (N²) | difference "
               "(N²) | difference | first pulse alpha, Table 1 / tuned | largest current "
               "(mA), Table 1 / tuned | overshoot of the first step (%%), Table 1 / tuned | "
               "settling, %s %% band (ms), Table 1 / tuned |\n"
               "| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
            TNUM(T, C->settle_band_pct));
    size_t n_runs = cc->n_runs;
    for (size_t r = 0; r < n_runs; r++) {
        const paper_control_run *run = &cc->runs[r];
        const paper_metrics *a = &run->table1, *b = &run->tuned;
        fputs("| ", f);
        paper_text_code(f, run->ref);
        fprintf(f, " | %s | %s | %s | %s %% |", TNUM(T, a->m.mse), TNUM(T, b->m.mse),
                TDIF(T, run->mse_diff), TDIF(T, run->mse_diff_pct));
        pair(f, TNUM(T, a->first_alpha), TNUM(T, b->first_alpha));
        pair(f, TNUM(T, a->m.current_max_ma), TNUM(T, b->m.current_max_ma));
        pair(f, TNUM(T, a->steps[0].overshoot_pct), TNUM(T, b->steps[0].overshoot_pct));
        pair(f, TSETTLE(T, a->steps[0].settle_ms), TSETTLE(T, b->steps[0].settle_ms));
        fputc('\n', f);
    }
    fprintf(f, "\nThe staircase, step by step:\n\n"
               "| step to (N) | overshoot (%%), Table 1 / tuned | settling (ms), Table 1 / "
               "tuned | MSE over the step (N²), Table 1 / tuned |\n"
               "| --- | --- | --- | --- |\n");
    const paper_metrics *a = &cc->runs[n_runs - 1].table1, *b = &cc->runs[n_runs - 1].tuned;
    for (size_t i = 0; i < b->n_steps; i++) {
        fprintf(f, "| %s |", TNUM(T, b->steps[i].ref_n));
        pair(f, TNUM(T, a->steps[i].overshoot_pct), TNUM(T, b->steps[i].overshoot_pct));
        pair(f, TSETTLE(T, a->steps[i].settle_ms), TSETTLE(T, b->steps[i].settle_ms));
        pair(f, TNUM(T, a->steps[i].mse), TNUM(T, b->steps[i].mse));
        fputc('\n', f);
    }
    fputc('\n', f);
}

void paper_tune_row(FILE *f, paper_text *T, const paper_tune_case *c)
{
    fprintf(f, "| %s | %s ms | ", paper_loop_words(c->settings.paper_loop),
            TNUM(T, c->settings.period_ms));
    paper_settings_words(f, T, &c->settings);
    fprintf(f, " | %s | %s | %s | %s %% | %s / %s / %s |\n", TNUM(T, c->mse_paper_gains),
            TNUM(T, c->mse_tuned), TDIF(T, c->mse_diff), TDIF(T, c->mse_diff_pct),
            TNUM(T, c->gains.Kp), TNUM(T, c->gains.Ki), TNUM(T, c->gains.Kd));
}
