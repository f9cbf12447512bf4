/*
 * fes/stats.h - summaries of estimates and of study results: how an
 * estimate compares with the truth it should recover (and whether the data
 * determined it), the extremes of a robustness study, and the mean and
 * spread of repeated estimates.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_STATS_H
#define FES_STATS_H

#include <stddef.h>

#include "fes/base.h"
#include "fes/study.h"

#ifdef __cplusplus
extern "C" {
#endif

/** [%] A standard error at least this share of its value leaves an estimate
 *  poorly determined, flagged or not. */
#define FES_POORLY_DETERMINED_PCT 10.0

/** Names of the four flags of fes_fit_result (FES_FIT_AT_BOUND, _LARGE_SE,
 *  _CORRELATED, _UNDETERMINED: bit b is 1 << b). */
#define FES_FIT_NFLAGS 4
FES_API extern const char *const fes_fit_flag_names[FES_FIT_NFLAGS];

/** fes_estimate - one estimate against the truth. */
typedef struct fes_estimate {
    double truth, start, estimate, se; /* in the quantity's unit */
    double se_pct;     /* [%] se of |estimate| */
    double error_se;   /* (estimate - truth) / se */
    double error_pct;  /* [%] (estimate - truth) of |truth| */
    int flags;         /* FES_FIT_* */
    int well_determined; /* unflagged, se_pct below FES_POORLY_DETERMINED_PCT */
} fes_estimate;

/** fes_estimate_compute - fill *e from the truth, the start of the fit,
 *  the estimate, its standard error and its flags. Does not allocate. */
FES_API void fes_estimate_compute(double truth, double start, double estimate, double se,
                                  int flags, fes_estimate *e);

/** fes_estimates_summary - a fit's estimates at a glance. */
typedef struct fes_estimates_summary {
    size_t n_well;             /* well-determined estimates */
    double worst_error_pct;    /* [%] the largest |error_pct| of the well-determined ones
                                  (0 without any) */
    double worst_error_se;     /* the largest |error_se| of all (0 without any) */
} fes_estimates_summary;

/** fes_estimates_summarise - the summary of e[0..n). Does not allocate. */
FES_API void fes_estimates_summarise(const fes_estimate *e, size_t n,
                                     fes_estimates_summary *s);

/** fes_robust_summary - the extremes of a robustness study. */
typedef struct fes_robust_summary {
    double mse_lo, mse_hi;       /* [N^2] the smallest and largest MSE */
    size_t i_worst;              /* the case with the largest */
    double overshoot_max_pct;    /* [%] the largest overshoot (0 or more) */
    double current_max_ma;       /* [mA] the largest current (0 or more) */
    size_t n_unsettled_cases;    /* cases with a step that never settles */
} fes_robust_summary;

/** fes_robust_summarise - the summary of r[0..n) (n >= 1). Does not
 *  allocate. */
FES_API void fes_robust_summarise(const fes_robust_result *r, size_t n,
                                  fes_robust_summary *s);

/**
 * fes_mean_sd - the mean and the sample standard deviation (n - 1; NaN for
 * n < 2) of x[0], x[stride], ..., x[(n - 1) stride]. Does not allocate.
 */
FES_API void fes_mean_sd(const double *x, size_t n, size_t stride, double *mean, double *sd);

/** fes_sort - sort v[0..n) in increasing order, in place (NaN last). */
FES_API void fes_sort(double *v, size_t n);

/**
 * fes_percentile_sorted - the q-th percentile (0 < q <= 100) of the sorted
 * v[0..n) by nearest rank: the value at 1-based rank ceil(q n / 100),
 * computed in integers (0.99 n in floating point can land on either side
 * of an integer). NaN for n = 0. The one percentile of fes: the JSONs'
 * decision_us and a session's latencies.
 */
FES_API double fes_percentile_sorted(const double *v, size_t n, unsigned q);

/** fes_median_sorted - the median of the sorted v[0..n): the middle
 *  value, or the mean of the middle two for an even n. NaN for n = 0. */
FES_API double fes_median_sorted(const double *v, size_t n);

/** fes_max_abs_diff - max |a[k] - b[k]| over k < n (0 for n = 0). */
FES_API double fes_max_abs_diff(const double *a, const double *b, size_t n);

#ifdef __cplusplus
}
#endif

#endif /* FES_STATS_H */
