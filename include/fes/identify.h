/*
 * fes/identify.h - fitting Ding model parameters to recorded force.
 *
 * The problem (fes_ident) holds one or more recordings, each with the pulse
 * train that produced it, the model structure and the values of the fixed
 * parameters, and the set of free parameters with their bounds. Its
 * objective is Eq. 6 of the paper,
 *
 *     G = (1/N) sum_k (F_p(t_k) - F_m(k))^2,
 *
 * over every sample of every recording (N in all), F_p evaluated at the
 * data's own time stamps. fes_ident_cost is a fes_cost_fn for fes_pso.
 *
 * The fit driver (fes_fit) runs independent PSO runs (seeds seed, seed+1,
 * ...) and, by default, polishes each run's best point with GSL's
 * Levenberg-Marquardt (gsl_multifit_nlinear; bounds through a logistic
 * transform), then returns the best point with the standard error of each
 * free parameter from the Jacobian, their correlations, the runs, their mean
 * and sd, and flags for parameters that end on a bound or that the data do
 * not determine. The paper's method is FES_PSO_PAPER with refine none.
 * With LM and fatigue off, the force is linear in A: the swarm searches the
 * other free values and takes each candidate's least-squares A (variable
 * projection, fes_fit_options.project), and LM's Jacobian has A's column
 * analytic.
 *
 * References: the paper, section 3.2 and Table 2; Ding et al. 2003
 * (R0 = Km + 1.04); More (1978) for the scaled LM used by GSL; Golub and
 * Pereyra (1973) for variable projection.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_IDENTIFY_H
#define FES_IDENTIFY_H

#include "fes/limits.h"
#include <stddef.h>

#include "fes/base.h"
#include "fes/model.h"
#include "fes/pso.h"
#include "fes/train.h"

#ifdef __cplusplus
extern "C" {
#endif

/**
 * Identifiable quantities. The first six are the base parameters, in the
 * order of FES_P_*; then Ding 2003's fatigue rates, Ben Hmed 2018's
 * recruitment curve, and a constant force offset [N] added to the model's
 * force (for recordings whose baseline is not 0 N).
 */
enum {
    FES_IP_A = 0,
    FES_IP_TAU1,
    FES_IP_TAU2,
    FES_IP_KM,
    FES_IP_R0,
    FES_IP_TAU_C,
    FES_IP_ALPHA_A,
    FES_IP_ALPHA_TAU1,
    FES_IP_ALPHA_KM,
    FES_IP_TAU_FAT,
    FES_IP_AR,
    FES_IP_BS,
    FES_IP_IS,
    FES_IP_CR,
    FES_IP_OFFSET,
    FES_IP_PD0, /* Ding 2007's width curve [us] (a_scale is FES_IP_A) */
    FES_IP_PDT,
    FES_IP_DAMPING,       /* the knee's viscous damping [N m s/rad] (joint block) */
    FES_IP_PASSIVE_SCALE, /* the factor on its passive moment [-] (joint block) */
    FES_IP_THETA0,        /* the knee's release angle [deg] (joint block's theta0_deg) */
    FES_IP_COUNT
};

/** fes_iparam_is_joint - 1 for the joint's own quantities (damping,
 *  passive_scale), which a fit takes from a pendulum test. */
static inline int fes_iparam_is_joint(int i)
{
    return i == FES_IP_DAMPING || i == FES_IP_PASSIVE_SCALE;
}

/** fes_iparam_in_joint_block - 1 for every quantity of the joint block a
 *  fit of the knee's angle may free: the joint's own and the release
 *  angle theta0 (a nuisance of any angle fit, beside either kind). */
static inline int fes_iparam_in_joint_block(int i)
{
    return fes_iparam_is_joint(i) || i == FES_IP_THETA0;
}

/** Names ("A", "tau1", ..., "alpha_A", ..., "offset") and units. */
FES_API extern const char *const fes_iparam_names[FES_IP_COUNT];
FES_API extern const char *const fes_iparam_units[FES_IP_COUNT];

/**
 * fes_iparam_free_order - the order in which `free` = 4, 5 or 6 takes the
 * parameters: A, tau1, tau2, Km, R0, tau_c (the paper's four, then R0 and
 * tau_c). The one copy of this table (fes/options.h's free sets use it).
 */
FES_API extern const int fes_iparam_free_order[6];

/** fes_iparam_index - index of a quantity by name (aliases as in
 *  fes_param_index, plus "tau_fat_ms", "Is_ma", "bs_per_ma", "pd0_us",
 *  "pdt_us", "a_scale" for FES_IP_A, and the joint block's keys
 *  "damping_nms_per_rad" for "damping" and "theta0_deg" for "theta0"),
 *  or -1. */
FES_API int fes_iparam_index(const char *name);

/** fes_iparam_name - the name of quantity i for model p: "a_scale" for
 *  FES_IP_A when p has a width block, else fes_iparam_names[i]. */
FES_API const char *fes_iparam_name(const fes_params *p, int i);

/**
 * fes_iparam_default_bounds - the documented default search bounds of
 * quantity i (docs/identify.md): A [0.05, 20] N/ms, tau1 [1, 500] ms,
 * tau2 [0, 1000] ms, Km [0.005, 5], R0 [1, 5], tau_c [1, 200] ms, alpha_A
 * [-1e-5, 1e-6] ms^-2, alpha_tau1 [-1e-4, 1e-3] N^-1, alpha_Km [-1e-6, 1e-6]
 * ms^-1 N^-1, tau_fat [1e3, 1e7] ms, ar [0.01, 5], bs [1e-4, 1] mA^-1,
 * Is [0, 200] mA, cr [-1, 3], offset [-100, 100] N, pd0 [0, 400] us,
 * pdt [5, 2000] us (a_scale has A's bounds), damping [0.001, 20] N m s/rad,
 * passive_scale [0.01, 10], theta0 [-180, 180] deg.
 */
FES_API void fes_iparam_default_bounds(int i, double *lb, double *ub);

/**
 * fes_iparam_set - set quantity i (FES_IP_*) of p to v; the offset goes to
 * *offset (which may be NULL if i is not FES_IP_OFFSET). Does not validate.
 */
FES_API void fes_iparam_set(fes_params *p, int i, double v, double *offset);

/* ---- The problem ---- */

/** fes_ident - recordings, model, free parameters and bounds (opaque). */
typedef struct fes_ident fes_ident;

/**
 * fes_ident_alloc - an empty problem: no recording, the `paper` preset as
 * the model (only its tau_c = 20 ms matters unless other parameters are
 * held), A, tau1, tau2 and Km free with the default bounds, R0 tied to Km
 * (R0 = Km + 1.04). NULL if out of memory. Free with fes_ident_free.
 */
FES_API fes_ident *fes_ident_alloc(void);

/** fes_ident_free - release a problem (and the copies it owns). NULL-safe. */
FES_API void fes_ident_free(fes_ident *id);

/**
 * What a problem's recordings hold, and what its objective compares:
 * the force [N] (Eq. 6, the default), or the knee's angle [deg] for a
 * model with a joint (identification from motion, docs/knee.md): G is
 * then the angle's mean squared error [deg^2].
 */
/** The largest knee angle a recording may hold [deg], either way: the
 *  range of the joint's own starting angle (fes_joint_validate). */
#define FES_IDENT_ANGLE_MAX_DEG 180.0

typedef enum fes_ident_observable {
    FES_IDENT_FORCE = 0,
    FES_IDENT_ANGLE = 1
} fes_ident_observable;

/**
 * fes_ident_set_observable - what the recordings hold; set it before the
 * first recording is added (FES_EINVAL after, or for an unknown value).
 * With FES_IDENT_ANGLE each recording is simulated from the knee at rest
 * (omega 0) from its first sample's time, at the mean angle of its samples
 * before the train's first pulse (the knee at rest before stimulation),
 * or at its first sample's angle when none lies before it (a pendulum
 * test: the release); the model's theta0_deg and omega0_deg_s are not
 * used, unless theta0 is free: every recording is then released at the
 * one fitted angle (a nuisance that frees the fit from the noise of a
 * pendulum test's first sample). fes_fit refuses a model without a joint.
 */
FES_API int fes_ident_set_observable(fes_ident *id, fes_ident_observable obs, fes_error *err);

/** fes_ident_observable_of - what id's recordings hold. */
FES_API fes_ident_observable fes_ident_observable_of(const fes_ident *id);

/**
 * fes_ident_theta0_deg - [deg] the angle recording r starts from (see
 * fes_ident_set_observable); NaN for a force problem or no such recording.
 */
FES_API double fes_ident_theta0_deg(const fes_ident *id, size_t r);

/**
 * fes_ident_add_record - add a recording: n samples at times t_ms[]
 * (strictly increasing, finite) of force_n[] (finite), produced by train tr
 * (pulse times on the same clock). The arrays and the train are copied;
 * `name` (may be NULL) is used in messages. n >= 2. With the angle
 * observable force_n[] holds the knee's angle [deg], each within
 * +-FES_IDENT_ANGLE_MAX_DEG, and no pulse of tr may come before the first
 * sample (the knee is released there); the copies are then on the
 * release's clock (times minus the first sample's). Returns FES_OK,
 * FES_EINVAL (err names the sample), or FES_ENOMEM.
 */
FES_API int fes_ident_add_record(fes_ident *id, const char *name, const fes_train *tr,
                                 const double *t_ms, const double *force_n, size_t n,
                                 fes_error *err);

/** fes_ident_record_count - number of recordings added. */
FES_API size_t fes_ident_record_count(const fes_ident *id);

/** fes_ident_sample_count - N, the number of samples over all recordings. */
FES_API size_t fes_ident_sample_count(const fes_ident *id);

/**
 * fes_ident_set_model - the model structure (fatigue and recruitment
 * blocks present or not) and the values of every held parameter. Validated.
 */
FES_API int fes_ident_set_model(fes_ident *id, const fes_params *p, fes_error *err);

/**
 * fes_ident_set_free - the free quantities (indices FES_IP_*, no
 * duplicates, 1..FES_IP_COUNT of them). Fatigue quantities need a model
 * with fatigue, recruitment quantities one with recruitment. Bounds are
 * reset to the defaults. Returns FES_OK or FES_EINVAL with err set.
 */
FES_API int fes_ident_set_free(fes_ident *id, const int *which, size_t n, fes_error *err);

/**
 * fes_ident_set_r0_tie - when R0 is not free, hold it at Km + 1.04 (tie =
 * 1, the default, after Ding et al. 2003) or at the model's R0 (tie = 0).
 */
FES_API void fes_ident_set_r0_tie(fes_ident *id, int tie);

/**
 * fes_ident_set_bounds - search bounds of free quantity i (finite, lb < ub;
 * time constants, A, Km, tau_fat and bs must stay > 0, R0 >= 1, tau2 >= 0).
 * Returns FES_EINVAL (err set) if i is not free or the bounds are impossible.
 */
FES_API int fes_ident_set_bounds(fes_ident *id, int i, double lb, double ub, fes_error *err);

/** fes_ident_set_dt - largest simulation step [ms] (0: the default). */
FES_API int fes_ident_set_dt(fes_ident *id, double dt_ms, fes_error *err);

/** fes_ident_nfree - number of free quantities; fes_ident_free_index(k)
 *  the index of the k-th; fes_ident_bounds copies the bounds of each. */
FES_API size_t fes_ident_nfree(const fes_ident *id);
FES_API int fes_ident_free_index(const fes_ident *id, size_t k);
FES_API void fes_ident_bounds(const fes_ident *id, double *lb, double *ub);

/**
 * fes_ident_params - the model for free values x[] (nfree entries, in
 * parameter units): the held values, x, and the R0 tie. *offset_n receives
 * the force offset [N] (0 unless "offset" is free). Does not allocate.
 */
FES_API void fes_ident_params(const fes_ident *id, const double *x, fes_params *p,
                              double *offset_n);

/* ---- Evaluation ---- */

/** fes_ident_ws - buffers for evaluating G (one per thread). */
typedef struct fes_ident_ws fes_ident_ws;

/** fes_ident_ws_alloc - buffers sized for id's recordings (add them all
 *  first). NULL if out of memory. The workspace borrows id. */
FES_API fes_ident_ws *fes_ident_ws_alloc(const fes_ident *id);
FES_API void fes_ident_ws_free(fes_ident_ws *ws);

/**
 * fes_ident_cost - a fes_cost_fn: G (Eq. 6) [N^2] at free values x (in
 * parameter units), ctx a fes_ident_ws. A simulation that fails (an
 * invalid or non-finite model) gives G = NaN, which PSO takes as +inf.
 * Returns 0. Does not allocate.
 */
FES_API int fes_ident_cost(const double *x, void *ctx, double *f_out);

/**
 * fes_ident_predict - the model's force [N] (offset included) at the
 * samples of recording r for free values x, into out (that recording's n
 * entries). Does not allocate. Returns FES_OK or a simulation error.
 */
FES_API int fes_ident_predict(fes_ident_ws *ws, const double *x, size_t r, double *out);

/* ---- Fitting ---- */

/** Where PSO searches: each coordinate as given, or log-scaled where its
 *  bounds are positive and span at least a factor 20. */
typedef enum fes_fit_space { FES_FIT_SPACE_LINEAR = 0, FES_FIT_SPACE_LOG = 1 } fes_fit_space;

/** Options of fes_fit (fes_fit_options_init gives the defaults). */
typedef struct fes_fit_options {
    fes_pso_variant variant; /* default FES_PSO_CONSTRICTION */
    size_t swarm;            /* particles, default 10 (the paper's) */
    size_t iters;            /* PSO iterations (swarm evaluations), default 100 */
    size_t runs;             /* independent runs, default 10 (the paper's) */
    unsigned long seed;      /* seed of run 0; run k uses seed + k. Default 1 */
    int refine_lm;           /* 1: polish every run with LM (default); 0: PSO only */
    fes_fit_space space;     /* default FES_FIT_SPACE_LOG (linear for the paper's method) */
    size_t lm_max_iter;      /* default 200 */
    size_t n_threads;        /* threads running independent runs in parallel;
                                0 = all cores (default); results do not depend on it */
    double fresh_ms;         /* [ms] the fresh window of a staged fatigue fit (see
                                fes_fit); finite, >= 0; 0 = one stage. Default
                                FES_FIT_FRESH_MS_DEFAULT */
    size_t agree;            /* with LM: stop once this many runs agree on the best
                                point (runs is then an upper bound; see fes_fit);
                                0 = always all runs. Default FES_FIT_AGREE_DEFAULT;
                                0 for the paper's method */
    int project;             /* with LM and the force linear in A (A free, no
                                fatigue, no free offset): 1 = variable projection,
                                the swarm searches the other free values and every
                                evaluation takes its least-squares A (default);
                                0 = the swarm searches A too (the paper's method) */
    size_t stall;            /* with variable projection: a run's swarm stops once its
                                best G has improved by less than FES_FIT_STALL_TOL
                                (relative) over the last `stall` iterations, and LM
                                takes over; iters stays the most. 0 = always iters.
                                Default FES_FIT_STALL_DEFAULT */
    const fes_cancel *cancel; /* borrowed; once *cancel is nonzero the fit stops at
                                the next PSO or LM iteration and returns
                                FES_ECANCELED. NULL (default) = never */
} fes_fit_options;

/** Default fes_fit_options.stall [iterations] and the relative improvement
 *  below which a projected swarm's best counts as stalled (docs/identify.md
 *  has what they were measured on). */
#define FES_FIT_STALL_DEFAULT 10
#define FES_FIT_STALL_TOL 1e-4

/** Default fes_fit_options.agree: two independent PSO + LM runs that end
 *  on the same point (G within 1e-9 relative, every free value within
 *  1e-6 of its bounds' width) are taken to have found the optimum; in the
 *  cases measured (docs/benchmarks.md) the runs not run found no better. */
#define FES_FIT_AGREE_DEFAULT 2

/** Default fresh window of a staged fatigue fit [ms]: the first second of
 *  stimulation and the second after it, in which Ding 2003's typical rates
 *  change A by about 2 % at 100 N. */
#define FES_FIT_FRESH_MS_DEFAULT 2000.0

/** fes_fit_options_init - the default method: PSO (constriction) then LM. */
FES_API void fes_fit_options_init(fes_fit_options *o);

/** fes_fit_options_paper - the paper's method: its PSO, linear space, no LM. */
FES_API void fes_fit_options_paper(fes_fit_options *o);

/** One run of a fit. Free values in parameter units. */
typedef struct fes_fit_run {
    double x[FES_IP_COUNT];  /* final free values (after LM if refined) */
    double G;                /* [N^2] at x */
    double G_pso;            /* [N^2] at the PSO best, before LM */
    size_t evals;            /* objective evaluations (PSO + LM) */
    size_t lm_iters;         /* LM iterations (0 without LM) */
} fes_fit_run;

/** Flags of a free parameter in a result. */
enum {
    FES_FIT_AT_BOUND = 1,      /* ended within 1e-6 of the range from a bound */
    FES_FIT_LARGE_SE = 2,      /* standard error above half its value */
    FES_FIT_CORRELATED = 4,    /* |correlation| > 0.99 with another */
    FES_FIT_UNDETERMINED = 8   /* the Jacobian has no rank for it */
};

/** fes_fit_result - what fes_fit found. Release with fes_fit_result_release. */
typedef struct fes_fit_result {
    size_t nfree;
    int which[FES_IP_COUNT];     /* FES_IP_* of each free value */
    double x[FES_IP_COUNT];      /* the best free values */
    fes_params params;           /* the best model */
    double offset_n;             /* [N] the force offset (0 unless free) */
    double G;                    /* [N^2] objective at the best */
    size_t n_samples;            /* N */
    double se[FES_IP_COUNT];     /* standard errors (NaN without LM or if singular) */
    double corr[FES_IP_COUNT][FES_IP_COUNT]; /* correlations of the estimates */
    int flags[FES_IP_COUNT];     /* FES_FIT_* of each free value */
    double cond;                 /* condition number of the Jacobian */
    size_t nruns;
    fes_fit_run *runs;           /* nruns runs, owned */
    double mean[FES_IP_COUNT];   /* mean of the runs' x */
    double sd[FES_IP_COUNT];     /* sample sd of the runs' x (NaN for one run) */
    double G_mean;               /* [N^2] mean of the runs' G */
    double G_sd;                 /* [N^2] sample sd of the runs' G */
    size_t evals;                /* objective evaluations in all */
    int staged;                  /* 1 if this was a staged fatigue fit */
    int stop;                    /* FES_FIT_STOP_*: why no more runs ran */
} fes_fit_result;

/** Why a fit ran the runs it ran (fes_fit_result.stop). */
enum {
    FES_FIT_STOP_ALL = 0,  /* every run asked for ran */
    FES_FIT_STOP_AGREE = 1 /* the first nruns runs held `agree` runs on the best point */
};

/** fes_fit_stop_name - "all" or "agree". */
FES_API const char *fes_fit_stop_name(int stop);

/**
 * fes_fit - identify the free parameters of id (see the file comment).
 *
 * Runs and their early stop: runs r = 0, 1, ... start in order (two at a
 * time on two threads). With LM and o->agree > 0, the fit ends at the
 * first count m of runs such that, among runs 0 .. m-1, o->agree runs reach
 * the best of them (G within 1e-9 relative, every free value within 1e-6
 * of its bounds' width): res->nruns = m, res->stop = FES_FIT_STOP_AGREE,
 * and runs started beyond m are dropped, so the result does not depend on
 * the number of threads. Without LM (the paper's method) every run runs.
 *
 * A staged fatigue fit: when fatigue quantities (alpha_A, alpha_tau1,
 * alpha_Km, tau_fat) are free beside others, LM is on and o->fresh_ms > 0,
 * the fit runs in two stages, as Ding et al. (2003) identified their model
 * (force parameters on the fresh muscle first, then the fatigue rates):
 *  1. every run's PSO and LM fit the other free quantities on the fresh
 *     window, the samples of each recording before its first pulse +
 *     fresh_ms, with the fatigue quantities held at the model's values;
 *  2. from each run's result and the model's fatigue values (brought into
 *     their bounds), LM fits every free quantity on every sample. Runs that
 *     end stage 1 at the same point share one stage 2.
 * A run's G is then the whole recording's, its G_pso the fresh window's.
 * One PSO evaluation of a minutes-long recording costs as much as a
 * thousand of its fresh window, and the fatigue rates barely act in it, so
 * the search runs where it is cheap and LM, which needs a good start, does
 * the rest. fresh_ms = 0 searches every quantity at once on everything.
 *
 * Allocates its workspaces; GSL's LM workspace allocates outside fes's
 * allocator. res is filled (release it with fes_fit_result_release, also
 * after a failure). Returns FES_OK, FES_EINVAL (no recording, bad options;
 * err set), FES_ENOMEM, FES_EBADFUNC if no evaluation was finite, or
 * FES_ECANCELED (o->cancel was set; err says so, nothing is kept).
 */
FES_API int fes_fit(fes_ident *id, const fes_fit_options *o, fes_fit_result *res,
                    fes_error *err);

/** fes_fit_result_release - free what a result owns. NULL-safe; idempotent. */
FES_API void fes_fit_result_release(fes_fit_result *res);

/* ---- What a result's flags mean for its numbers ---- */

/**
 * fes_fit_se_note - why the standard error of free value k of res is not
 * meaningful, or NULL when it is: a value on its search bound (FES_FIT_AT_BOUND)
 * has an se that measures the curvature along the bound, not an uncertainty
 * of the value. Static text; does not allocate.
 */
FES_API const char *fes_fit_se_note(const fes_fit_result *res, size_t k);

/**
 * fes_fit_r0_out_of_bounds - 1 if R0 was not free in res and its value
 * (Km + 1.04 unless held otherwise) lies outside R0's default search bounds
 * (fes_iparam_default_bounds), which then go to *lb, *ub (either may be
 * NULL); else 0.
 */
FES_API int fes_fit_r0_out_of_bounds(const fes_fit_result *res, double *lb, double *ub);

/**
 * fes_iparam_published_range - the envelope of the published values of base
 * parameter i (FES_P_*): from a third of the smaller to three times the
 * larger of Ding et al. (2003)'s typical values (the ding2003 preset) and
 * Ben Hmed et al.'s Table 2 (the paper preset), R0 at least 1
 * (docs/identify.md). Returns FES_OK, or FES_EINVAL if i is not a base
 * parameter (lo, hi untouched).
 */
FES_API int fes_iparam_published_range(int i, double *lo, double *hi);

/* ---- Validation (Fig. 4) ---- */

/** Scores of a model on one recording. */
typedef struct fes_fit_score {
    size_t n;            /* samples */
    double mse;          /* [N^2] mean squared error */
    double rmse;         /* [N] */
    double r2;           /* 1 - SSE/SST (SST about the data's mean) */
    double peak_data;    /* [N] largest recorded force */
    double peak_model;   /* [N] largest predicted force */
    double peak_err;     /* [N] peak_model - peak_data */
    double peak_err_pct; /* [%] of peak_data */
} fes_fit_score;

/**
 * fes_fit_score_compute - score predictions model[] against data[] (n
 * samples each). Does not allocate.
 */
FES_API void fes_fit_score_compute(const double *data, const double *model, size_t n,
                                   fes_fit_score *s);

/* ---- Cross-validation ---- */

/** The most folds fes_fit_cv runs. */
#define FES_CV_MAX_FOLDS FES_LIMIT_CV_FOLDS_MAX

/** One fold of a cross-validation: fitted on every other recording, scored
 *  on its own (the held-out ones, pooled). */
typedef struct fes_cv_fold {
    size_t n_held;             /* held-out recordings */
    double x[FES_IP_COUNT];    /* free values fitted on the others */
    fes_params params;         /* the fold's model */
    double offset_n;           /* [N] its force offset (0 unless free) */
    double G;                  /* [N^2] training objective */
    int flags[FES_IP_COUNT];   /* FES_FIT_* of each free value in the fold's fit */
    fes_fit_score score;       /* on the held-out samples, pooled (mse N^2, r2) */
} fes_cv_fold;

/** fes_cv_result - what fes_fit_cv found. Release with fes_cv_result_release. */
typedef struct fes_cv_result {
    size_t k;                  /* folds */
    size_t nrec;               /* recordings */
    size_t *fold_of;           /* nrec entries: the fold that holds recording r out */
    fes_cv_fold *folds;        /* k folds, owned */
    size_t nfree;
    int which[FES_IP_COUNT];   /* FES_IP_* of each free value */
    double mean[FES_IP_COUNT]; /* mean of the folds' x */
    double sd[FES_IP_COUNT];   /* sample sd of the folds' x */
    double mse_mean, mse_sd;   /* [N^2] of the folds' held-out MSE */
    double r2_mean, r2_sd;     /* of the folds' held-out R^2 */
    double mse_pooled;         /* [N^2] over every held-out sample of every fold */
} fes_cv_result;

/**
 * fes_fit_cv - k-fold cross-validation of the fit of id: recording r (in
 * the order added) is held out by fold r mod k (k = the number of
 * recordings is leave-one-out). Fold f fits id's free parameters with o
 * (fes_fit) on every recording not in f, then predicts the recordings of
 * f and scores them. 2 <= k <= number of recordings (and
 * FES_CV_MAX_FOLDS). id is not changed.
 * Returns FES_OK, FES_EINVAL (k out of range; err set), FES_ENOMEM, or a
 * fold's fes_fit failure (err names the fold; FES_ECANCELED once o->cancel
 * is set). res is filled; release it
 * (also after a failure).
 */
FES_API int fes_fit_cv(const fes_ident *id, size_t k, const fes_fit_options *o,
                       fes_cv_result *res, fes_error *err);
/** fes_cv_result_release - free what a result owns. NULL-safe; idempotent. */
FES_API void fes_cv_result_release(fes_cv_result *res);

#ifdef __cplusplus
}
#endif

#endif /* FES_IDENTIFY_H */
