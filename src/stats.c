/*
 * stats.c - summaries of estimates and study results (fes/stats.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdlib.h>

#include "fes/stats.h"

const char *const fes_fit_flag_names[FES_FIT_NFLAGS] = {"at_bound", "large_se", "correlated",
                                                        "undetermined"};

void fes_estimate_compute(double truth, double start, double estimate, double se, int flags,
                          fes_estimate *e)
{
    e->truth = truth;
    e->start = start;
    e->estimate = estimate;
    e->se = se;
    e->error_pct = 100.0 * (estimate - truth) / fabs(truth);
    e->error_se = (estimate - truth) / se;
    e->se_pct = 100.0 * se / fabs(estimate);
    e->flags = flags;
    e->well_determined = !flags && e->se_pct < FES_POORLY_DETERMINED_PCT;
}

void fes_estimates_summarise(const fes_estimate *e, size_t n, fes_estimates_summary *s)
{
    s->n_well = 0;
    s->worst_error_pct = 0;
    s->worst_error_se = 0;
    for (size_t k = 0; k < n; k++) {
        if (e[k].well_determined) {
            s->n_well++;
            if (fabs(e[k].error_pct) > s->worst_error_pct)
                s->worst_error_pct = fabs(e[k].error_pct);
        }
        if (fabs(e[k].error_se) > s->worst_error_se)
            s->worst_error_se = fabs(e[k].error_se);
    }
}

void fes_robust_summarise(const fes_robust_result *r, size_t n, fes_robust_summary *s)
{
    s->mse_lo = (double)INFINITY;
    s->mse_hi = 0;
    s->i_worst = 0;
    s->overshoot_max_pct = 0;
    s->current_max_ma = 0;
    s->n_unsettled_cases = 0;
    for (size_t i = 0; i < n; i++) {
        if (r[i].mse < s->mse_lo)
            s->mse_lo = r[i].mse;
        if (r[i].mse > s->mse_hi) {
            s->mse_hi = r[i].mse;
            s->i_worst = i;
        }
        s->overshoot_max_pct = fmax(s->overshoot_max_pct, r[i].overshoot_pct);
        s->current_max_ma = fmax(s->current_max_ma, r[i].current_max_ma);
        s->n_unsettled_cases += r[i].n_unsettled > 0;
    }
}

void fes_mean_sd(const double *x, size_t n, size_t stride, double *mean, double *sd)
{
    double m = 0, v = 0;
    for (size_t k = 0; k < n; k++)
        m += x[k * stride] / (double)n;
    for (size_t k = 0; k < n; k++)
        v += (x[k * stride] - m) * (x[k * stride] - m) / ((double)n - 1);
    *mean = n ? m : (double)NAN;
    *sd = n < 2 ? (double)NAN : sqrt(v);
}

double fes_max_abs_diff(const double *a, const double *b, size_t n)
{
    double e = 0;
    for (size_t k = 0; k < n; k++)
        e = fmax(e, fabs(a[k] - b[k]));
    return e;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    if (isnan(x) || isnan(y))
        return isnan(x) - isnan(y); /* NaN last, and a total order */
    return (x > y) - (x < y);
}

void fes_sort(double *v, size_t n)
{
    if (n > 1)
        qsort(v, n, sizeof *v, cmp_double);
}

double fes_percentile_sorted(const double *v, size_t n, unsigned q)
{
    if (n == 0)
        return (double)NAN;
    size_t r = ((size_t)q * n + 99) / 100;
    if (r < 1)
        r = 1;
    return v[(r > n ? n : r) - 1];
}

double fes_median_sorted(const double *v, size_t n)
{
    if (n == 0)
        return (double)NAN;
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}
