/*
 * fes/design.h - the information a stimulation protocol carries about a
 * muscle's parameters, and the search for the protocol that carries most
 * (D-optimal experiment design).
 *
 * Sensitivities: the force's derivative along directions of parameter
 * space, by forward sensitivities propagated through the simulator's own
 * numerics: the same steps as fes_sim_eval (1 ms on the usual models,
 * refined where C_N/(Km + C_N) moves fast), the exact calcium and its exact
 * derivative, and the RK4 stages of the variational equation at the
 * state's own stage values. That is the derivative of the discrete
 * simulation itself, so central finite differences of fes_sim_eval agree
 * with it to their own truncation error.
 *
 * Information: for free parameters theta_1..theta_p (all positive) and
 * recordings sampled on the 1 ms grid, J_kj = dF(t_k)/d log theta_j and
 * the Fisher information under white Gaussian noise of sd_n newtons is
 * M = J^T J / sd_n^2. Its inverse is the Cramer-Rao bound of the log
 * parameters: se(theta_j) = theta_j sqrt((M^-1)_jj) in theta's units. The
 * D-criterion is log det M / p (natural log).
 *
 * Units: ms, N; A in N/ms; widths in us.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_DESIGN_H
#define FES_DESIGN_H

#include <stddef.h>

#include "fes/base.h"
#include "fes/identify.h"
#include "fes/model.h"
#include "fes/train.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Default noise sd of the information [N]. */
#define FES_FIM_SD_DEFAULT_N 2.0

/**
 * fes_sens_supported - 1 if the force's sensitivity to quantity i
 * (FES_IP_*) can be propagated on model p: the six base parameters; with a
 * fatigue block its four rates; with a width block pd0 and pdt. Not the
 * recruitment curve's or the offset.
 */
FES_API int fes_sens_supported(const fes_params *p, int i);

/** fes_iparam_value - the value of quantity i (FES_IP_*) at p: a base
 *  parameter, a fatigue rate, pd0 or pdt; NaN for the others (the
 *  recruitment curve's and the offset, which p does not hold). */
FES_API double fes_iparam_value(const fes_params *p, int i);

/**
 * fes_sens_eval - play tr on p from rest, as fes_sim_eval does, and record
 * at the n times t_ms[] (non-decreasing, finite) the force [N] into
 * force_n[] (may be NULL) and its derivatives along nd directions of
 * parameter space into S[k nd + d] (row-major, n x nd). Direction d is
 * dir[d FES_IP_COUNT + i], the rate of change of quantity i (FES_IP_*,
 * parameter units) per unit step; quantities that fes_sens_supported
 * refuses must have 0 there, and so must the offset. A direction with
 * dKm = dR0 = 1 follows the R0 = Km + 1.04 tie. nd <= FES_IP_COUNT.
 * dt_max_ms as fes_sim_eval. Does not allocate. Returns FES_OK, FES_EINVAL
 * (bad p, train, times or direction; err set) or FES_ERANGE (non-finite
 * state).
 */
FES_API int fes_sens_eval(const fes_params *p, const fes_train *tr, double dt_max_ms,
                          const double *t_ms, size_t n, size_t nd, const double *dir,
                          double *force_n, double *S, fes_error *err);

/* ---- The information of a protocol ---- */

/** fes_fim_setup - the model and the free parameters of an information. */
typedef struct fes_fim_setup {
    fes_params model;          /* where the information is taken */
    size_t nfree;              /* p, 1..FES_IP_COUNT */
    int which[FES_IP_COUNT];   /* FES_IP_* of each free parameter */
    int r0_tie;                /* R0 (not free) follows Km: R0 = Km + 1.04 */
    double dt_max_ms;          /* simulation step; <= 0 the default */
    double value[FES_IP_COUNT]; /* each free parameter's value at the model */
} fes_fim_setup;

/**
 * fes_fim_setup_init - validate and fill s: p must be a valid model, every
 * free quantity supported (fes_sens_supported), listed once, and one that
 * cannot be negative (not an offset, a fatigue rate alpha_*, Is or cr) and
 * is > 0 at p (the information is in log coordinates). r0_tie as
 * fes_ident_set_r0_tie (ignored when R0 is free). Returns FES_OK or
 * FES_EINVAL with err naming the parameter and its value.
 */
FES_API int fes_fim_setup_init(fes_fim_setup *s, const fes_params *p, const int *which,
                               size_t nfree, int r0_tie, double dt_max_ms, fes_error *err);

/** fes_fim_name - the name of free parameter k of s (a_scale for A on a
 *  width model). */
FES_API const char *fes_fim_name(const fes_fim_setup *s, size_t k);

/**
 * fes_fim_add - add J^T J (not yet divided by the noise variance) of one
 * recording, tr played from rest on s's model and sampled at t_ms[0..n-1],
 * to M (p x p, row-major, p = s->nfree). work holds n (p + 1) doubles.
 * *peak_n (may be NULL) gets the largest force of the samples [N]. Returns
 * FES_OK or the error of fes_sens_eval.
 */
FES_API int fes_fim_add(const fes_fim_setup *s, const fes_train *tr, const double *t_ms,
                        size_t n, double *work, double *M, double *peak_n, fes_error *err);

/** The samples of a recording of tr on the 1 ms grid: 0, 1, ..., up to
 *  and including its end (tr->end_ms, or its last pulse). */
FES_API size_t fes_fim_grid_count(const fes_train *tr);

/**
 * fes_fim_add_train - fes_fim_add on the 1 ms grid from 0 to the train's
 * end (the train is its own recording: the muscle at rest at its start).
 * Allocates its work buffer. Returns FES_OK, FES_ENOMEM or the error of
 * fes_sens_eval.
 */
FES_API int fes_fim_add_train(const fes_fim_setup *s, const fes_train *tr, double *M,
                              double *peak_n, fes_error *err);

/** fes_fim_stats - what an information says. */
typedef struct fes_fim_stats {
    size_t p;
    int singular;                 /* the information has no inverse (or is
                                     numerically rank-deficient: cond > 1e14) */
    double d_criterion;           /* log det M / p; NaN when singular */
    double cond;                  /* largest / smallest eigenvalue of M (inf when
                                     singular) */
    double se[FES_IP_COUNT];      /* in each parameter's units; NaN when singular */
    double rel_se[FES_IP_COUNT];  /* se / value (the se of log theta) */
    double corr[FES_IP_COUNT][FES_IP_COUNT]; /* from M^-1; NaN when singular */
} fes_fim_stats;

/**
 * fes_fim_stats_compute - the figures of the information M (J^T J, p x p)
 * under white noise of sd_n [N] (> 0): M / sd_n^2 inverted by Cholesky.
 * Allocates GSL workspaces. Returns FES_OK (also for a singular M: see
 * st->singular), FES_EINVAL (sd_n) or FES_ENOMEM.
 */
FES_API int fes_fim_stats_compute(const fes_fim_setup *s, const double *M, double sd_n,
                                  fes_fim_stats *st, fes_error *err);

#ifdef __cplusplus
}
#endif

#endif /* FES_DESIGN_H */
