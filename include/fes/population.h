/*
 * fes/population.h - virtual subjects: a controller judged on many muscles,
 * not on the one it was tuned for.
 *
 * A population is a model and a spread: each named parameter of subject i
 * is log-normal with its median at the model's value and the given
 * coefficient of variation CV, i.e. log(x_i) = log(x) + s z_i with
 * s = sqrt(ln(1 + CV^2)) and z_i standard normal (independent, or with the
 * correlations given, fes_pop_options_correlate). R0 follows its rule
 * unless it is named: R0_i = R0 + (Km_i - Km), which is Km_i + 1.04 for
 * Ding's models whose R0 is Km + 1.04. Subject i's draws come from its own
 * generator (GSL's MT19937 through fes_noise) seeded from (seed, i), so
 * subject i is the same whatever the number of subjects and however the
 * work is split into chunks or threads.
 *
 * On every subject the scenarios run the closed loop of fes/control.h on
 * one reference, in the study's safe loop (fes_study_loop_safe: 130 mA,
 * clamping anti-windup, derivative on the measurement):
 *   - pid        the given gains;
 *   - pid_tuned  gains tuned on the subject's own model (without its
 *                fatigue) as `fes tune` would, on the study's tuning
 *                references (fes_study_tune: 80, 120 and 150 N for 1 s),
 *                seeded from (seed, i);
 *   - nmpc       the NMPC (fes/nmpc.h, default horizon and weights) whose
 *                model is the subject's own (the ideal identification).
 * The subjects keep the model's fatigue block, or drop it (options.fatigue).
 * Each scenario scores mse, rmse and iae (fes_control_metrics) on the true
 * force; a loop that faulted, failed or gave a non-finite metric is a
 * failed subject of that scenario: counted, listed, and left out of the
 * statistics (median, 5th and 95th percentiles by linear interpolation
 * between order statistics as numpy's default, the worst subject).
 *
 * With a knee (options.angle; the joint of options.joint, or the model's
 * own joint block) every subject's muscle drives the knee (the joint's own
 * parameters are not spread) and the scenarios control its angle on the
 * reference in degrees (fes_control_options.angle, the hard stop
 * options.angle_min_deg): pid the given gains per degree; pid_tuned tuned
 * on the population's reference itself in the angle loop's search box
 * (fes_tune_options_angle); nmpc with the angle's default horizon and rate
 * weight (fes_control_nmpc_defaults). The metrics are then in degrees:
 * mse_deg2, rmse_deg, iae_deg_ms (fes_population_metric_name).
 *
 * Units: time ms, force N; mse N^2, rmse N, iae N ms (the knee: deg^2, deg,
 * deg ms).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_POPULATION_H
#define FES_POPULATION_H

#include <stddef.h>
#include <stdint.h>

#include "fes/base.h"
#include "fes/identify.h"
#include "fes/joint.h"
#include "fes/model.h"
#include "fes/pid.h"
#include "fes/ref.h"

#ifdef __cplusplus
extern "C" {
#endif

/** The scenarios, in the order they appear in results. */
typedef enum fes_pop_scenario {
    FES_POP_PID = 0,   /* "pid": the given gains */
    FES_POP_PID_TUNED, /* "pid_tuned": gains tuned per subject */
    FES_POP_NMPC,      /* "nmpc": the NMPC on the subject's own model */
    FES_POP_NSCEN
} fes_pop_scenario;

/** The metrics of a scenario: mse [N^2], rmse [N], iae [N ms]. */
enum { FES_POP_MSE = 0, FES_POP_RMSE, FES_POP_IAE, FES_POP_NMETRIC };

/** Why a subject failed a scenario (fes_pop_subject.status). */
enum {
    FES_POP_OK = 0,
    FES_POP_FAULT = 1,     /* the controller's fault latch tripped */
    FES_POP_ERROR = 2,     /* the loop or the tuning returned an error (a drawn
                              subject outside the model's ranges, a muscle state
                              that became non-finite) */
    FES_POP_NONFINITE = 3  /* a metric was not finite */
};

/** fes_pop_scenario_name - "pid", "pid_tuned", "nmpc"; NULL otherwise. */
FES_API const char *fes_pop_scenario_name(int s);

/** fes_pop_metric_name - "mse", "rmse", "iae"; NULL otherwise. */
FES_API const char *fes_pop_metric_name(int m);

/** fes_pop_status_name - "ok", "fault", "error", "nonfinite"; NULL otherwise. */
FES_API const char *fes_pop_status_name(int st);

/** The default reference: the paper's staircase. */
#define FES_POP_REF_DEFAULT "80@1000,130@1000,180@1000"
/** [ms] the default pulse period. */
#define FES_POP_PERIOD_MS_DEFAULT 20.0
/** The largest population one call may describe. */
#define FES_POP_MAX_SUBJECTS 100000000u
/** The largest coefficient of variation accepted (a log sd of 2.1). */
#define FES_POP_CV_MAX 10.0

/** The most correlated pairs: every pair of quantities. */
#define FES_POP_MAX_CORR (FES_IP_COUNT * (FES_IP_COUNT - 1) / 2)

/**
 * fes_pop_options - a population and its scenarios. Fill with
 * fes_pop_options_init, add the spread with fes_pop_options_spread (or
 * fes_pop_spread_parse), choose scenarios, pass to fes_population_set.
 */
typedef struct fes_pop_options {
    size_t n_subjects;           /* 1 .. FES_POP_MAX_SUBJECTS (no default: 0) */
    uint64_t seed;               /* seed of the draws and the tunings; default 1 */
    size_t n_spread;             /* parameters spread, 0 .. FES_IP_COUNT */
    int spread_which[FES_IP_COUNT]; /* FES_IP_* of each, no duplicates */
    double spread_cv[FES_IP_COUNT]; /* [-] its CV, finite, 0 < CV <= FES_POP_CV_MAX */
    size_t n_corr;               /* correlated pairs, 0 .. FES_POP_MAX_CORR */
    int corr_a[FES_POP_MAX_CORR], corr_b[FES_POP_MAX_CORR]; /* FES_IP_* of each pair,
                                    both spread, a != b, no pair twice */
    double corr_r[FES_POP_MAX_CORR]; /* the correlation of their logarithms, -1 < r < 1;
                                    the matrix of all must be positive definite */
    size_t n_pool;               /* fitted subjects to resample from (0: none) */
    size_t pool_cols;            /* quantities of each, 1 .. FES_IP_COUNT */
    int pool_which[FES_IP_COUNT]; /* FES_IP_* of each column, no duplicates */
    const double *pool;          /* borrowed until fes_population_set copies it:
                                    n_pool rows of pool_cols values, row-major */
    int run[FES_POP_NSCEN];      /* nonzero: run the scenario (at least one) */
    fes_pid_gains gains;         /* the pid scenario's gains; default Table 1's */
    int fatigue;                 /* nonzero (default): the subjects keep the
                                    model's fatigue block; 0: they drop it */
    double period_ms;            /* [ms] pulse period; finite, > 0. Default 20 */
    double pulse_width_us;       /* [us] for the charge; default 500 */
    int has_joint;               /* nonzero: the subjects drive `joint` (it replaces
                                    the model's joint block); 0 (default): the
                                    model's own joint, if any */
    fes_joint joint;             /* with has_joint (validated by fes_population_set) */
    int angle;                   /* nonzero: the scenarios control the knee's angle
                                    (the subjects need a joint); the reference and
                                    the metrics in degrees. Default 0: the force */
    double angle_min_deg;        /* [deg] with angle: the hard stop (a fresh angle
                                    below it latches the fault); finite, default 0 */
    fes_cancel *cancel;          /* borrowed; NULL (default) for none. Once set,
                                    fes_population_run starts no more subjects
                                    and returns FES_ECANCELED */
} fes_pop_options;

/** fes_pop_options_init - the defaults above, no spread, no scenario.
 *  Does not allocate. */
FES_API void fes_pop_options_init(fes_pop_options *o);

/**
 * fes_pop_options_spread - spread quantity `name` (a name of
 * fes_iparam_index: A, tau1, tau2, Km, R0, tau_c, alpha_tau1, tau_fat, ...)
 * of model with coefficient of variation cv. Refused (FES_EINVAL, err names
 * the value): an unknown name, the offset, a name given twice, a CV not
 * finite or outside (0, FES_POP_CV_MAX], a quantity of a block the model
 * lacks, or one whose value in the model is not positive (only positive
 * parameters can be spread: alpha_A, negative, cannot). Does not allocate.
 */
FES_API int fes_pop_options_spread(fes_pop_options *o, const fes_params *model,
                                   const char *name, double cv, fes_error *err);

/**
 * fes_pop_spread_parse - NAME=CV[,NAME=CV...] through fes_pop_options_spread
 * (CV a decimal number). Returns FES_OK, FES_EPARSE (err names the piece)
 * or FES_EINVAL. Does not allocate.
 */
FES_API int fes_pop_spread_parse(fes_pop_options *o, const fes_params *model,
                                 const char *text, fes_error *err);

/**
 * fes_pop_options_correlate - correlate the logarithms of spread quantities
 * a and b (names as fes_pop_options_spread's; both already spread) with r:
 * their normal deviates are then z = L u with L the Cholesky factor of the
 * correlation matrix (checked positive definite by fes_population_set).
 * Refused (FES_EINVAL, err names the value): a name not spread, a == b, r
 * not finite or outside (-1, 1), a pair given twice (in either order).
 * Does not allocate.
 */
FES_API int fes_pop_options_correlate(fes_pop_options *o, const char *a, const char *b,
                                      double r, fes_error *err);

/**
 * fes_pop_corr_parse - A:B=R[,A:B=R...] through fes_pop_options_correlate.
 * Returns FES_OK, FES_EPARSE (err names the piece) or FES_EINVAL. Does not
 * allocate.
 */
FES_API int fes_pop_corr_parse(fes_pop_options *o, const char *text, fes_error *err);

/**
 * fes_pop_options_pool - resample from n fitted subjects: names[0 .. ncols-1]
 * (quantities as fes_pop_options_spread's) and values, n rows of ncols,
 * row-major (borrowed: keep them until fes_population_set, which copies
 * them and checks every row as a muscle of model). Subject i is then row j
 * of the pool, j uniform from its stream, with the spread applied around
 * the row's values (the model's for quantities the pool lacks). Refused
 * (FES_EINVAL, err names the value): no row, no column, an unknown name,
 * the offset, a name twice, a quantity of a block model lacks. Does not
 * allocate.
 */
FES_API int fes_pop_options_pool(fes_pop_options *o, const fes_params *model,
                                 const char *const *names, size_t ncols, const double *values,
                                 size_t n, fes_error *err);

/**
 * fes_pop_subject - one subject's draw and scores. Fields of scenarios not
 * run are NaN (status FES_POP_OK).
 */
typedef struct fes_pop_subject {
    size_t index;                 /* i, from 0 */
    size_t pool_row;              /* the fitted subject it was resampled from
                                     (SIZE_MAX without a pool) */
    double x[FES_IP_COUNT];       /* the drawn values: the pool's quantities, then
                                     the spread's not in the pool
                                     (fes_population_column_name's order) */
    double m[FES_POP_NSCEN][FES_POP_NMETRIC]; /* mse, rmse, iae of each scenario */
    int status[FES_POP_NSCEN];    /* FES_POP_OK or why it failed */
    fes_pid_gains tuned;          /* the pid_tuned scenario's gains (NaN without) */
} fes_pop_subject;

/** fes_population - a population ready to run (opaque). */
typedef struct fes_population fes_population;

/**
 * fes_population_metric_name - metric m's name in the results of pop: "mse",
 * "rmse", "iae" for the force; "mse_deg2", "rmse_deg", "iae_deg_ms" for
 * the knee's angle (options.angle). NULL for m out of range.
 */
FES_API const char *fes_population_metric_name(const fes_population *pop, int m);

/** fes_population_alloc - an empty population; NULL if out of memory. Free
 *  with fes_population_free. */
FES_API fes_population *fes_population_alloc(void);

/** fes_population_free - release it. NULL is a no-op. */
FES_API void fes_population_free(fes_population *pop);

/**
 * fes_population_set - define the population: model (validated, copied),
 * the reference every scenario tracks (copied), the options (validated,
 * copied: a subject count, at least one scenario, the gains, the period,
 * the spread against model). Returns FES_OK, FES_EINVAL (err names the
 * value) or FES_ENOMEM. Allocates.
 */
FES_API int fes_population_set(fes_population *pop, const fes_params *model,
                               const fes_ref *ref, const fes_pop_options *o, fes_error *err);

/** fes_population_options - the options of the last successful set. */
FES_API const fes_pop_options *fes_population_options(const fes_population *pop);

/** fes_population_model - the model of the last successful set. */
FES_API const fes_params *fes_population_model(const fes_population *pop);

/** fes_population_n_drawn - the quantities a subject's x holds (the pool's,
 *  then the spread's not in the pool); fes_population_drawn - quantity k
 *  of them (FES_IP_*), -1 for k out of range. */
FES_API size_t fes_population_n_drawn(const fes_population *pop);
FES_API int fes_population_drawn(const fes_population *pop, size_t k);

/**
 * fes_population_draw - subject i's muscle into *subject (with the fatigue
 * block or without, as the options say), its drawn values into x (unless
 * NULL; as fes_pop_subject.x) and its pool row into *row (unless NULL). Any i, even >= n_subjects: subject i does not
 * depend on the population's size. Returns FES_OK, FES_ESTATE (no set) or
 * FES_ENOMEM. Allocates a generator and frees it.
 */
FES_API int fes_population_draw(const fes_population *pop, size_t i, fes_params *subject,
                                double *x, size_t *row);

/**
 * fes_population_run - subjects i0 .. i1 - 1 (i0 <= i1 <= n_subjects) into
 * out[0 .. i1 - i0 - 1], on n_threads OpenMP threads (0: one per core; 1 without
 * OpenMP). The numbers do not depend on n_threads nor on the split into
 * calls. A subject that fails a scenario is recorded in its status, not
 * returned as an error. Returns FES_OK, FES_ESTATE, FES_EINVAL (a bad
 * range; err set), FES_ENOMEM or FES_ECANCELED (o.cancel was set: the
 * subjects not started are left as they were). Allocates per subject and
 * frees.
 */
FES_API int fes_population_run(const fes_population *pop, size_t i0, size_t i1,
                               size_t n_threads, fes_pop_subject *out, fes_error *err);

/** fes_pop_stat - the distribution of one metric over the subjects that did
 *  not fail. With none, every value NaN and worst_subject SIZE_MAX. */
typedef struct fes_pop_stat {
    size_t n;              /* subjects in the statistics */
    double median, p5, p95;
    double worst;          /* the largest value */
    size_t worst_subject;  /* its subject (the first of equal values) */
} fes_pop_stat;

/**
 * fes_percentile - the q-th quantile (0 <= q <= 1) of sorted[0 .. n-1]
 * (ascending, n >= 1) by linear interpolation between order statistics:
 * h = q (n - 1), x[floor h] + (h - floor h)(x[floor h + 1] - x[floor h]),
 * numpy's default. NaN for n = 0. Does not allocate.
 */
FES_API double fes_percentile(const double *sorted, size_t n, double q);

/**
 * fes_population_stats - the distribution of metric m of scenario s over
 * subjects[0 .. n-1] (any order; their `index` names the worst), the failed
 * ones left out, into *st; the number of failed ones into *n_failed (unless
 * NULL). Returns FES_OK or FES_ENOMEM (a sorting buffer). Allocates and frees.
 */
FES_API int fes_population_stats(const fes_pop_subject *subjects, size_t n, int s, int m,
                                 fes_pop_stat *st, size_t *n_failed);

/**
 * fes_population_json - the result as a JSON object (a json_t, owned by the
 * caller: json_decref): "subjects", "seed", "spread" (name to CV), "model",
 * "correlation" ("A:B" to r), "pool" (with one: "subjects", "columns"), "ref", "period_ms", "fatigue",
 * with the knee's angle "ref_angle" (true) and "angle_min_deg", "gains" (with
 * pid), and "scenarios": for
 * each scenario run, per metric (fes_population_metric_name's) "median",
 * "p5", "p95", "worst" {"subject",
 * "value", "params" (the worst subject's drawn values by name)} and "n",
 * then "failed" (the failed subjects' indices, ascending) and "n_failed".
 * subjects[0 .. n-1] must be subjects 0 .. n-1 in order. ref_text is the
 * reference as given (copied into "ref"). NULL if out of memory.
 */
FES_API struct json_t *fes_population_json(const fes_population *pop,
                                           const fes_pop_subject *subjects, size_t n,
                                           const char *ref_text);

/**
 * fes_population_column_name - the per-subject table's columns, in order:
 * "subject", "pool_row" (with a pool), each drawn quantity by its name (the
 * pool's, then the spread's not in the pool), then SCENARIO_mse,
 * SCENARIO_rmse, SCENARIO_iae for each scenario run (the knee's:
 * SCENARIO_mse_deg2, ...). Column k's name into
 * buf (cap bytes); returns the number of columns, or 0 with buf empty for k
 * out of range (k = SIZE_MAX asks for the count alone).
 */
FES_API size_t fes_population_column_name(const fes_population *pop, size_t k, char *buf,
                                          size_t cap);

/**
 * fes_population_column_value - the value of column k (as
 * fes_population_column_name) for subject s: its index, a drawn value or a
 * metric (the metric as computed even for a failed subject; NaN when it
 * was not). Does not allocate.
 */
FES_API double fes_population_column_value(const fes_population *pop,
                                           const fes_pop_subject *s, size_t k);

#ifdef __cplusplus
}
#endif

#endif /* FES_POPULATION_H */
