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
 *  parameter, a fatigue rate, pd0, pdt or the joint's damping, passive
 *  scale and theta0; NaN for the others (the recruitment curve's and the offset,
 *  which p does not hold). */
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

/** fes_fim_add_rows - add J^T J of n rows of a Jacobian J (n x p,
 *  row-major: row i the derivative of value i along each log coordinate)
 *  to M (p x p, row-major). What fes_fim_add does with the force's
 *  propagated sensitivities, for any other model's. Does not allocate. */
FES_API void fes_fim_add_rows(size_t p, const double *J, size_t n, double *M);

/**
 * fes_fim_model_fn - a model's n values (every sample of every
 * recording, in order: e.g. the knee's angle [deg]) at the free values
 * x[] (s->nfree of them, parameter units, in s's order) into out[].
 * FES_OK or an error status.
 */
typedef int (*fes_fim_model_fn)(void *ctx, const double *x, double *out);

/**
 * fes_fim_add_fd - fes_fim_add for a model with no propagated
 * sensitivity: J^T J, J the model's n values' derivatives along the log
 * coordinates of s's free values about s->value (central differences of
 * relative step 1e-5), added to M. s need not come from
 * fes_fim_setup_init (its nfree, which, model and positive values are
 * used). work holds n (p + 2) doubles. Returns FES_OK or the model's
 * error (err names the parameter).
 */
FES_API int fes_fim_add_fd(const fes_fim_setup *s, fes_fim_model_fn model, void *ctx, size_t n,
                           double *work, double *M, fes_error *err);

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
 * under white noise of sd_n [N] (> 0; in the model values' unit for
 * fes_fim_add_fd's M, deg for the knee's angle): M / sd_n^2 inverted by
 * Cholesky.
 * Allocates GSL workspaces. Returns FES_OK (also for a singular M: see
 * st->singular), FES_EINVAL (sd_n) or FES_ENOMEM.
 */
FES_API int fes_fim_stats_compute(const fes_fim_setup *s, const double *M, double sd_n,
                                  fes_fim_stats *st, fes_error *err);


/* ---- Train time ---- */

/**
 * fes_spec_train_ms - the train time [ms] of a SPEC played as one
 * recording: from the start of its first stimulating segment to the end of
 * its last (rests between its own segments count; a leading or trailing
 * rest does not; a `file:` segment runs from its first pulse to its last).
 * 0 for a SPEC without a stimulating segment. load as fes_train_parse.
 * Returns FES_OK or the parse error (err set).
 */
FES_API int fes_spec_train_ms(const char *spec, fes_train_loader_fn load, void *ctx,
                              double *train_ms, fes_error *err);

/* ---- The search (D-optimal design) ---- */

/** The candidate family's limits [ms, us]. */
#define FES_DESIGN_IPI_LO_MS 10.0
#define FES_DESIGN_IPI_HI_MS 100.0
#define FES_DESIGN_DUR_LO_MS 200.0
#define FES_DESIGN_DUR_HI_MS 2000.0
#define FES_DESIGN_WIDTH_LO_US 100.0
#define FES_DESIGN_WIDTH_HI_US 500.0
/** Most trains a plan holds. */
#define FES_DESIGN_MAX_TRAINS 32

/** Options of fes_design_run (fes_design_options_init gives the defaults). */
typedef struct fes_design_options {
    double budget_ms;    /* total train time of the plan, > 0 (no default: 0) */
    double noise_sd_n;   /* [N] white noise of the recordings, default 2 */
    double rest_ms;      /* [ms] between one recording's end and the next one's
                            start (counts for fatigue only), default 2000 */
    double tail_ms;      /* [ms] relaxation recorded after each train (its
                            trailing rest), default 500 */
    double ipi_min_ms;   /* [ms] least pulse interval (a doublet's 5 ms
                            excepted), default 10 */
    int doublets;        /* candidates with a starting doublet, default 1 */
    double force_max_n;  /* [N] most predicted peak force of a train, default inf */
    double fatigue_max;  /* with a fatigue model: most predicted loss of A over
                            the plan, as a fraction of A, default 0.1 */
    int refine;          /* 1: refine the chosen trains' interval and duration
                            by 1 ms steps after the grid search (default); 0:
                            the grid only (faster) */
} fes_design_options;

/** fes_design_options_init - the defaults above (budget 0: set it). */
FES_API void fes_design_options_init(fes_design_options *o);

/** One train of a plan. */
typedef struct fes_design_train {
    char spec[96];       /* its SPEC, e.g. "vft25:800,rest:500" */
    double ipi_ms;       /* [ms] */
    double dur_ms;       /* [ms] its train time */
    double width_us;     /* [us] NaN for a model without a width block */
    int doublet;         /* starts with a 5 ms doublet (vft) */
    double peak_n;       /* [N] predicted peak force */
    double info_gain;    /* D-criterion of the plan minus that without this train
                            (p times it is the log of the determinant's ratio) */
} fes_design_train;

/** fes_design_result - a plan and what it determines. Release with
 *  fes_design_result_release. */
typedef struct fes_design_result {
    size_t ntrains;
    fes_design_train train[FES_DESIGN_MAX_TRAINS];
    double train_ms;        /* [ms] total train time */
    double *M;              /* p x p: J^T J of the plan plus the given information */
    fes_fim_stats stats;    /* its figures at noise_sd_n */
    double fatigue_loss;    /* predicted loss of A over the plan (fraction; 0
                               without a fatigue model) */
    size_t candidates;      /* candidates whose information was computed */
    size_t evaluations;     /* simulations in all (the refinement's included) */
} fes_design_result;

/**
 * fes_design_run - the plan of constant-frequency trains (inter-pulse
 * interval FES_DESIGN_IPI_*, duration FES_DESIGN_DUR_*, with or without a
 * starting doublet; on a width model widths FES_DESIGN_WIDTH_*), each its
 * own recording with o->tail_ms of relaxation, of total train time at most
 * o->budget_ms, that maximises the D-criterion of s's free parameters,
 * M_given (J^T J, p x p, may be NULL) added to the plan's: greedy additions
 * (by gain and by gain per ms), then exchanges of one train for another,
 * then (o->refine) 1 ms steps of each train's interval and duration, each
 * kept while the D-criterion grows. Limits: o->ipi_min_ms, o->doublets,
 * o->force_max_n on each train's peak and, with a fatigue model, the
 * plan's predicted loss of A (the trains played one after another with
 * o->rest_ms between recordings) at most o->fatigue_max. Allocates.
 * Returns FES_OK, FES_EINVAL (bad options, or no candidate within the
 * limits; err set), FES_ENOMEM, or a simulation error.
 */
FES_API int fes_design_run(const fes_fim_setup *s, const fes_design_options *o,
                           const double *M_given, fes_design_result *res, fes_error *err);

/** fes_design_result_release - free what a result owns. NULL-safe. */
FES_API void fes_design_result_release(fes_design_result *res);

/**
 * fes_design_specs_info - J^T J (p x p, overwritten) of n SPECs, each its
 * own recording on the 1 ms grid, and the largest peak force [N] of them
 * (may be NULL); *train_ms (may be NULL) their total train time. load as
 * fes_train_parse. Returns FES_OK or the first error, *failed (may be
 * NULL) then the index of the SPEC that failed.
 */
FES_API int fes_design_specs_info(const fes_fim_setup *s, const char *const *specs, size_t n,
                                  fes_train_loader_fn load, void *ctx, double *M,
                                  double *peak_n, double *train_ms, size_t *failed,
                                  fes_error *err);

/* ---- As JSON ---- */

struct json_t;

/**
 * fes_fim_stats_json - set on obj what an information says, in s's free
 * parameters' names: "d_criterion" (null when singular), "predicted_se"
 * (name to se in the parameter's units, null when singular),
 * "correlation" (name to name to r: the form of fes identify's),
 * "condition_number" (null when singular beyond numbers). Returns FES_OK
 * or FES_ENOMEM.
 */
FES_API int fes_fim_stats_json(const fes_fim_setup *s, const fes_fim_stats *st,
                               struct json_t *obj);

/**
 * fes_design_json - a new object with a plan: "trains" (its SPECs),
 * "free", the figures of fes_fim_stats_json, "train_ms", "noise_sd_n",
 * "peak_force_n" (per train), "fatigue_loss" (with a fatigue model), and
 * "compare" (may be NULL: then absent), an object the caller built with
 * fes_fim_stats_json, set as is (the new object owns it). NULL if out of
 * memory.
 */
FES_API struct json_t *fes_design_json(const fes_fim_setup *s, const fes_design_options *o,
                                       const fes_design_result *res, struct json_t *compare);

/**
 * fes_identifiability_json - the identifiability of a fit of id, set on
 * root: "identifiability" = {"noise_sd_n" (the residual RMS, sqrt(G)),
 * "parameters" (the free parameters it covers: positive ones with a
 * propagated sensitivity), "condition_number" of the log-coordinate
 * information at the fit, "predicted_se" (name to se), "train_ms" (the
 * recordings' train time, first to last pulse of each plus its last
 * interval), "design" {"trains", "predicted_se", "shrink" (name to the
 * ratio designed se / present se)}: a plan of fes_design_run at the fit
 * with the same train time, no faster than the recordings' least pulse
 * interval (at least 10 ms)}; and appends to root's "warnings" array
 * (made if absent) one line per parameter the data do not determine
 * (predicted se above half its value, or flagged at_bound, correlated or
 * undetermined), naming it and the shrink, with the advice to run fes
 * design. Returns FES_OK, FES_ENOMEM, or FES_OK with "identifiability"
 * null when the information cannot be computed (an error message then in
 * its place under "identifiability_error").
 */
FES_API int fes_identifiability_json(const fes_ident *id, const fes_fit_result *res,
                                     struct json_t *root);

#ifdef __cplusplus
}
#endif

#endif /* FES_DESIGN_H */
