/*
 * paper_warnings.c - what `fes paper` warns about, from the typed results
 * (paper_results.h): a fitted parameter on its search bound, R0 = Km + 1.04
 * outside R0's own bound, a value outside the published ones, tuned gains on
 * their search bounds, references the muscle cannot reach at the current
 * limit, currents above the limit in the paper's unbounded loop, a poor
 * validation. The report prints them first and summary.json holds them
 * (`warnings`: kind and message). docs/paper.md lists every kind.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fes/identify.h"
#include "paper.h"

static void warn(paper_results *R, const char *kind, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static void warn(paper_results *R, const char *kind, const char *fmt, ...)
{
    if (R->n_warnings == PAPER_MAX_WARNINGS)
        return;
    paper_warning *w = &R->warnings[R->n_warnings++];
    snprintf(w->kind, sizeof w->kind, "%s", kind);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(w->message, sizeof w->message, fmt, ap);
    va_end(ap);
}

static void fit_warnings(paper_results *R, const paper_fit *f)
{
    for (size_t k = 0; k < f->n_free; k++) {
        int ip = f->which[k];
        if (ip >= FES_P_COUNT)
            continue; /* the base parameters only */

        const char *nm = fes_iparam_names[ip];
        double v = fes_params_get(&f->params, ip), lb, ub;
        fes_iparam_default_bounds(ip, &lb, &ub);
        if (f->flags[k] & FES_FIT_AT_BOUND)
            warn(R, "param_at_bound",
                 "%s ended at its search bound (%.4g, bounds %.4g:%.4g): the data push it "
                 "there, so its standard error is not meaningful; hold it (fes identify "
                 "--fix %s=V) or widen the bound (--bounds %s=LO:HI) and check the fit",
                 nm, v, lb, ub, nm, nm);
        double lo, hi;
        if (fes_iparam_published_range(ip, &lo, &hi) == FES_OK && (v < lo || v > hi))
            warn(R, "outside_published_range",
                 "%s = %.4g lies outside the published values (%.4g to %.4g: Ding et al. "
                 "2003's typical values and Ben Hmed et al.'s Table 2, a factor 3 either "
                 "way)",
                 nm, v, lo, hi);
    }
    /* R0 tied to Km when it is not free */
    int r0_free = 0;
    for (size_t k = 0; k < f->n_free; k++)
        r0_free |= f->which[k] == FES_IP_R0;
    if (!r0_free) {
        double lb, ub, r0 = f->params.R0;
        fes_iparam_default_bounds(FES_IP_R0, &lb, &ub);
        if (r0 < lb || r0 > ub)
            warn(R, "derived_out_of_bounds",
                 "R0 = Km + %.4g = %.4g lies outside R0's own bounds (%.4g:%.4g): the "
                 "Km found is not one the R0 = Km + %.4g rule was made for",
                 FES_R0_KM_OFFSET, r0, lb, ub, FES_R0_KM_OFFSET);
    }
}

void paper_warnings(paper *P)
{
    paper_results *R = &P->R;
    const paper_setup *su = &R->setup;
    R->n_warnings = 0;
    fit_warnings(R, &R->identify.free4.def);

    /* validation */
    for (size_t i = 0; i < R->n_val; i++) {
        const fes_fit_score *s = &R->validation.records[i][0];
        if (!(s->r2 >= PAPER_POOR_R2))
            warn(R, "poor_validation",
                 "the model predicts the validation recording '%s' poorly: R^2 %.4g (below "
                 "%.4g), RMSE %.4g N",
                 R->val[i].label, s->r2, PAPER_POOR_R2, s->rmse);
    }

    /* references the muscle cannot reach at the current limit */
    for (size_t i = 0; i <= su->n_scen; i++) {
        double mx = i < su->n_scen ? su->scen_max_n[i] : su->staircase_max_n;
        const char *ref = i < su->n_scen ? su->scen_ref[i] : su->staircase;
        if (mx > su->reach_n)
            warn(R, "ref_out_of_reach",
                 "the reference '%s' asks for %.4g N, more than the %.4g N the fitted muscle "
                 "makes at %.4g mA (a pulse every %.4g ms): no controller can track it "
                 "within the limit",
                 ref, mx, su->reach_n, su->i_max_ma, su->period_ms);
    }

    /* gains on their search bounds */
    static const char *const gname[3] = {"Kp", "Ki", "Kd"};
    for (size_t c = 0; c < FES_PAPER_N_CASES; c++) {
        const paper_tune_case *tc = &R->tune.cases[c];
        if (!tc->done || (c != FES_PAPER_CASE_PAPER && c != FES_PAPER_CASE_DEFAULT))
            continue;
        for (int g = 0; g < 3; g++)
            if (tc->near_bound[g]) {
                const double gv[3] = {tc->gains.Kp, tc->gains.Ki, tc->gains.Kd};
                warn(R, "gain_at_bound",
                     "the tuned %s (%s loop) ended at %.4g, on its search bound (%.4g:%.4g): "
                     "the best gains may lie beyond it (fes tune --bounds %s=LO:HI widens it)",
                     gname[g], fes_paper_cases[c].key, gv[g], tc->lb[g], tc->ub[g], gname[g]);
            }
    }

    /* currents above the limit in the paper's unbounded loop */
    const paper_control_case *cp = &R->control.cases[FES_PAPER_CASE_PAPER];
    if (cp->done) {
        double worst = 0;
        const char *at = NULL;
        for (size_t r = 0; r < cp->n_runs; r++)
            if (cp->runs[r].tuned.m.current_max_ma > worst) {
                worst = cp->runs[r].tuned.m.current_max_ma;
                at = cp->runs[r].ref;
            }
        if (at && worst > su->i_max_ma)
            warn(R, "current_above_limit",
                 "in the paper's loop (no amplitude limit) the tuned gains command up to "
                 "%.4g mA (reference '%s'), above the %.4g mA limit: only the default loop's "
                 "gains are safe to use",
                 worst, at, su->i_max_ma);
    }
}
