/*
 * fes/tune.h - tuning the PID gains (Kp, Ki, Kd) of the per-pulse
 * controller: particle swarm optimization of the tracking MSE over one or
 * more closed-loop scenarios (the paper's offline tuning, section 3.3,
 * Fig. 1, Eq. 10, Table 1), and a classical baseline to compare it with.
 *
 * The PSO objective is, over the R references of the problem,
 *
 *     cost(Kp, Ki, Kd) = (1/R) sum_r [ MSE_r + W mean_k alpha_{r,k}^2 ]
 *
 * where MSE_r is Eq. 10 on the 1 ms grid of reference r (fes_control
 * metrics) and the optional effort term (W >= 0, in N^2, default 0) prices
 * the mean squared amplitude of the delivered pulses (the control energy:
 * W = 100 makes one unit of mean alpha^2, i.e. (50 mA)^2, worth 100 N^2 of
 * MSE). Each scenario runs the closed loop exactly as fes_control will
 * with the same fes_control_options (period, limits, anti-windup,
 * derivative, delay, noise), so the gains are tuned for the controller that
 * will use them.
 *
 * Every evaluation reuses a workspace allocated once by fes_tune_set (one
 * fes_control per reference per thread), so the PSO loop allocates
 * nothing; the swarm may be evaluated on several OpenMP threads
 * (fes_pso_options.n_threads), with results that do not depend on their
 * number.
 *
 * The baseline (fes_tune_baseline) is textbook process control: a
 * first-order-plus-dead-time model K e^{-theta s}/(tau s + 1) fitted by
 * Smith's two-point method (28.3 % and 63.2 % of the response; Seborg,
 * Edgar & Mellichamp, "Process Dynamics and Control", 2nd ed., 7.2) to an
 * open-loop step of the muscle model sampled at the pulse times, then
 *   - SIMC PI (Skogestad, J. Process Control 13:291, 2003), tau_c = theta:
 *       Kc = tau / (K (tau_c + theta)),  Ti = min(tau, 4 (tau_c + theta));
 *   - Ziegler-Nichols open-loop (reaction-curve) PID (Ziegler & Nichols,
 *     Trans. ASME 64:759, 1942): Kc = 1.2 tau / (K theta), Ti = 2 theta,
 *     Td = theta / 2;
 * converted to Eq. 8's per-pulse gains with the pulse period T:
 *   Kp = Kc, Ki = Kc T / Ti, Kd = Kc Td / T,
 * with theta increased by T/2 for the hold between pulses (the usual
 * allowance for a sampled controller; Astrom & Wittenmark, "Computer-
 * Controlled Systems", 3rd ed., 8.2).
 *
 * Units: gains in alpha per N, per pulse; time ms; force N.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_TUNE_H
#define FES_TUNE_H

#include <stddef.h>

#include "fes/base.h"
#include "fes/control.h"
#include "fes/model.h"
#include "fes/pid.h"
#include "fes/pso.h"

#ifdef __cplusplus
extern "C" {
#endif

/** The search space: (Kp, Ki, Kd). */
#define FES_TUNE_DIM 3

/** Default search bounds [alpha/N per pulse]: they hold Table 1's gains
 *  (0.0935, 0.0012, 0.1511) well inside; see docs/control.md for the
 *  optima measured inside them. */
#define FES_TUNE_KP_MAX_DEFAULT 0.5
#define FES_TUNE_KI_MAX_DEFAULT 0.05
#define FES_TUNE_KD_MAX_DEFAULT 0.5

/**
 * fes_tune_options - the search. Fill with fes_tune_options_init, change
 * fields, pass to fes_tune_set (validated and copied).
 */
typedef struct fes_tune_options {
    double lb[FES_TUNE_DIM];  /* lower bounds of Kp, Ki, Kd; finite, >= 0. Default 0. */
    double ub[FES_TUNE_DIM];  /* upper bounds; finite, > lb. Default 0.5, 0.05, 0.5. */
    double effort_weight;     /* [N^2] W of the effort term; finite, >= 0. Default 0. */
    size_t swarm;             /* particles, >= 1. Default 10 (the paper). */
    size_t runs;              /* independent runs, seeds pso.seed, pso.seed + 1, ...;
                                 >= 1. Default 1 (the paper's budget). */
    int refine;               /* FES_TUNE_REFINE_NM (default) or FES_TUNE_REFINE_NONE
                                 (the PSO's answer as it is: the paper's method) */
    size_t refine_evals;      /* closed-loop evaluations of the refinement, >= 1 (each
                                 descent may overrun by its last simplex step).
                                 Default 300 */
    fes_pso_options pso;      /* coefficients, max_iter (default 100: the paper's
                                 10 x 100 = 1000 evaluations per run), seed
                                 (default 1), n_threads (default 1; 0 = one per
                                 core); default variant FES_PSO_LDIW, the most
                                 reliable at this budget (docs/control.md);
                                 cancel (default NULL): fes_tune_run's and
                                 fes_tune_nmpc's cancel flag */
} fes_tune_options;

/**
 * How the PSO's answer is polished (fes_tune_options.refine). With
 * FES_TUNE_REFINE_NM, up to four starts (the PSO's best run; the classical
 * baseline's SIMC and Ziegler-Nichols gains at the mean reference level,
 * fes_tune_baseline, clipped to the bounds; the best of a 6 x 6 PI grid
 * log-spaced over three decades below the upper bounds, when refine_evals
 * >= 100) each start a Nelder-Mead descent (GSL's nmsimplex2) on the same
 * cost, inside the bounds, with steps proportional to each gain; they
 * share refine_evals evaluations and the best point of all is the answer.
 * Why: the useful gains of a loop can sit in a corner of the default bounds
 * three decades wide (a width loop's Kp of 0.01 in [0, 0.5]) that ten
 * particles do not sample, and the answer is then never worse than the
 * textbook rules beside it.
 */
enum { FES_TUNE_REFINE_NONE = 0, FES_TUNE_REFINE_NM = 1 };

/** Where the refinement started (fes_tune_result.refine_from). */
enum { FES_TUNE_FROM_PSO = 0, FES_TUNE_FROM_SIMC = 1, FES_TUNE_FROM_ZN = 2, FES_TUNE_FROM_GRID = 3 };

/** fes_tune_refine_name - "none" or "nm"; NULL otherwise. */
FES_API const char *fes_tune_refine_name(int refine);

/**
 * fes_tune_options_set_variant - the PSO variant v's coefficients (its
 * budget, seed and threads kept) and the defaults it brings: the paper's
 * method (FES_PSO_PAPER) is its PSO alone (refine none), every other
 * variant is refined by Nelder-Mead. The one place of the `pso=paper`
 * defaults of a tuning; an explicit refine set afterwards wins.
 */
FES_API void fes_tune_options_set_variant(fes_tune_options *o, fes_pso_variant v);

/** fes_tune_from_name - "pso", "simc", "zn" or "grid"; NULL otherwise. */
FES_API const char *fes_tune_from_name(int from);

/**
 * fes_tune_options_init - the defaults documented in fes_tune_options.
 * Does not allocate.
 */
FES_API void fes_tune_options_init(fes_tune_options *o);

/** The angle loop's default upper bounds [alpha per deg, per pulse]. */
#define FES_TUNE_ANGLE_KP_MAX_DEFAULT 0.02
#define FES_TUNE_ANGLE_KI_MAX_DEFAULT 0.01
#define FES_TUNE_ANGLE_KD_MAX_DEFAULT 0.3

/**
 * fes_tune_options_angle - the search box of the knee's angle loop
 * (fes_control_options.angle): 0 to FES_TUNE_ANGLE_*_MAX_DEFAULT. One
 * degree is worth far less current than one newton, and the lightly damped
 * leg wants a large derivative gain: the force loop's box (0.5, 0.05, 0.5)
 * puts the useful gains in a corner the swarm does not sample
 * (docs/knee.md). Does not allocate.
 */
FES_API void fes_tune_options_angle(fes_tune_options *o);

/** fes_tune_gain_name - "Kp", "Ki", "Kd" for d = 0, 1, 2 (the order of
 *  lb, ub); "?" otherwise. */
FES_API const char *fes_tune_gain_name(int d);

/**
 * fes_tune_bounds_parse - read NAME=LO:HI[,NAME=LO:HI...] (NAME Kp, Ki or
 * Kd, each at most once; LO, HI finite decimal numbers with 0 <= LO < HI)
 * into lb[d], ub[d] of the gains named; the others are kept. Returns FES_OK,
 * or FES_EPARSE / FES_EINVAL with err naming the piece (lb, ub untouched).
 * Does not allocate.
 */
FES_API int fes_tune_bounds_parse(const char *text, double *lb, double *ub, fes_error *err);

/** fes_tune_score - how a set of gains does on the tuning problem. */
typedef struct fes_tune_score {
    double cost;   /* [N^2] the PSO objective: mean over references of MSE + W effort */
    double mse;    /* [N^2] mean over references of their MSE (Eq. 10) */
    double effort; /* [-] mean over references of mean_k alpha_k^2 */
} fes_tune_score;

/** fes_tune_result - the outcome of fes_tune_run. */
typedef struct fes_tune_result {
    fes_pid_gains best;           /* the gains of the run with the lowest cost */
    fes_tune_score score;         /* their score */
    size_t best_run;              /* its index (seed = pso.seed + best_run) */
    size_t n_runs;
    fes_pid_gains mean, sd;       /* mean and sample sd of each gain over the runs
                                     (sd NaN for one run) */
    double mse_mean, mse_sd;      /* [N^2] of the runs' mean MSE */
    double cost_mean, cost_sd;    /* [N^2] of the runs' cost */
    size_t evals;                 /* cost evaluations, all runs together */
    int on_bound[FES_TUNE_DIM];   /* the best gain sits on (within 1e-9 of the width
                                     of) a bound: the search did not determine it */
    int refine;                   /* FES_TUNE_REFINE_*: what was done after the PSO */
    int refine_from;              /* FES_TUNE_FROM_*: the refinement's start */
    fes_tune_score pso_score;     /* the PSO's best run's score, before refining */
    size_t refine_evals;          /* evaluations the refinement took (in evals too) */
} fes_tune_result;

/** fes_tune - a tuning problem and its workspace (opaque). */
typedef struct fes_tune fes_tune;

/** fes_tune_alloc - an empty problem; NULL if out of memory. Free with
 *  fes_tune_free. */
FES_API fes_tune *fes_tune_alloc(void);

/** fes_tune_free - release a problem and its workspace. NULL is a no-op. */
FES_API void fes_tune_free(fes_tune *t);

/**
 * fes_tune_set - define the problem: muscle p, the n_refs references refs[]
 * (copied), the loop every scenario runs (ctl, copied; its gains are
 * ignored) and the search (o, NULL for the defaults; copied). Validates
 * everything (each scenario through fes_control_set, the bounds, the PSO
 * options through fes_pso_set) and allocates the workspace: one fes_control
 * per reference for each evaluating thread, the swarm, the run records.
 * Returns FES_OK, FES_EINVAL with err naming the bad value (for a scenario,
 * "reference i: ..."), or FES_ENOMEM. The only call that allocates.
 * A sensor in ctl is called from the evaluating threads concurrently.
 */
FES_API int fes_tune_set(fes_tune *t, const fes_params *p, const fes_ref *const *refs,
                         size_t n_refs, const fes_control_options *ctl,
                         const fes_tune_options *o, fes_error *err);

/**
 * fes_tune_eval - score gains g on the problem (serially): *s (unless NULL)
 * and the MSE of each reference into mse_ref[n_refs] (unless NULL). Gains
 * outside the search bounds are allowed (e.g. Table 1 beside a tuned
 * result). Returns FES_OK, FES_EINVAL (a gain negative or not finite),
 * FES_ERANGE (a scenario's muscle state became non-finite) or FES_ESTATE
 * (no successful set). Does not allocate.
 */
FES_API int fes_tune_eval(fes_tune *t, const fes_pid_gains *g, fes_tune_score *s,
                          double *mse_ref);

/**
 * fes_tune_run - the PSO runs (fes_pso_multi: seeds pso.seed + i), the
 * refinement (fes_tune_options.refine) of the best, then the best gains,
 * their score and the statistics (of the PSO runs) into *res. A scenario
 * whose simulation fails scores +inf (the swarm moves away); it does not
 * abort. Once o->pso.cancel is set it stops at the next PSO or Nelder-Mead
 * iteration (*res is then not meaningful).
 * Returns FES_OK, FES_ESTATE (no successful set) or FES_ECANCELED. Does not
 * allocate.
 */
FES_API int fes_tune_run(fes_tune *t, fes_tune_result *res);

/** fes_tune_ref_count - the references of the problem (0 before a
 *  successful fes_tune_set). */
FES_API size_t fes_tune_ref_count(const fes_tune *t);

/** fes_tune_mean_ref - [N] the mean over the references of their time
 *  average (fes_ref_mean): the baseline's operating force. */
FES_API double fes_tune_mean_ref(const fes_tune *t);

/**
 * fes_tune_get_run - run i's best gains and score (after fes_tune_run).
 * Returns FES_OK, FES_EINVAL (i out of range) or FES_ESTATE.
 */
FES_API int fes_tune_get_run(const fes_tune *t, size_t i, fes_pid_gains *g,
                             fes_tune_score *s);

/* ---- The classical baseline ---- */

/** fes_tune_fopdt - a first-order-plus-dead-time fit of a step response. */
typedef struct fes_tune_fopdt {
    double alpha_step; /* [-] the open-loop amplitude of the step */
    double gain;       /* [N per unit alpha] K = F_ss / alpha_step */
    double tau_ms;     /* [ms] time constant: 1.5 (t63 - t28) */
    double theta_ms;   /* [ms] dead time: t63 - tau (>= 0), before the T/2 allowance */
    double f_ss_n;     /* [N] the steady force at the pulse times */
} fes_tune_fopdt;

/**
 * fes_tune_baseline - the classical tuning of the loop ctl on muscle p:
 * the open-loop step (constant alpha, a pulse every ctl->period_ms from
 * rest, the force read at the pulse times, until it changes by less than
 * 1e-9 relative over 10 pulses or for 20 s) at the amplitude alpha_step
 * whose steady force is f_op_n, found by bisection within
 * (0, min(alpha_max, 1e3)] (the largest if f_op_n is out of reach),
 * the FOPDT fit into *fit, and the SIMC PI and Ziegler-Nichols PID gains
 * (see the file comment) into *simc and *zn (either may be NULL).
 * Returns FES_OK or FES_EINVAL (bad parameters, period or f_op_n not
 * finite and > 0; or a response too fast to fit: err says which). Does not
 * allocate.
 */
FES_API int fes_tune_baseline(const fes_params *p, const fes_control_options *ctl,
                              double f_op_n, fes_tune_fopdt *fit, fes_pid_gains *simc,
                              fes_pid_gains *zn, fes_error *err);

/* ---- Tuning the NMPC's weights ---- */

/** The NMPC's search space: (log10 w_rate, log10 w_effort). */
#define FES_TUNE_NMPC_DIM 2
/** Default bounds of log10 w_rate [log10 N^2]: 1e-3 .. 1e3 N^2. */
#define FES_TUNE_NMPC_LOG_RATE_LO (-3.0)
#define FES_TUNE_NMPC_LOG_RATE_HI 3.0
/** Default bounds of log10 w_effort: 1e-4 .. 1e2 N^2 (a log space cannot
 *  hold 0; 1e-4 N^2 per alpha^2 is nothing beside the tracking term). */
#define FES_TUNE_NMPC_LOG_EFFORT_LO (-4.0)
#define FES_TUNE_NMPC_LOG_EFFORT_HI 2.0

/** fes_tune_nmpc_result - the outcome of fes_tune_nmpc. */
typedef struct fes_tune_nmpc_result {
    double w_rate, w_effort; /* [N^2] the best weights */
    fes_tune_score score;    /* their score (the objective of fes_tune_eval) */
    size_t best_run, n_runs;
    size_t evals;            /* closed loops played, all runs and references */
    int on_bound[FES_TUNE_NMPC_DIM]; /* the best sits on a bound (log space) */
} fes_tune_nmpc_result;

/**
 * fes_tune_nmpc - tune the NMPC's rate and effort weights (fes/nmpc.h) by
 * PSO in log space, on the objective of the PID's tuning (the mean over
 * the n_refs references of MSE + W mean alpha^2, W = o->effort_weight):
 * every evaluation runs the closed loop of fes_control with ctl (its
 * controller set to the NMPC, ctl->horizon kept) and the particle's
 * weights 10^x. lb, ub: bounds of (log10 w_rate, log10 w_effort), finite,
 * lb < ub (NULL: the defaults above). o (NULL: defaults): swarm, runs, pso
 * (seed pso.seed + i for run i; n_threads is not used: one thread); its
 * lb, ub (the gains') are not used. Allocates (each evaluation sets up a
 * session: the NMPC's workspace depends on nothing tuned, but the weights
 * are validated on set). Returns FES_OK, FES_EINVAL (err names the value,
 * "reference i: ..." for a scenario), FES_ENOMEM or FES_ECANCELED
 * (o->pso.cancel set).
 */
FES_API int fes_tune_nmpc(const fes_params *p, const fes_ref *const *refs, size_t n_refs,
                          const fes_control_options *ctl, const fes_tune_options *o,
                          const double *lb, const double *ub, fes_tune_nmpc_result *res,
                          fes_error *err);

#ifdef __cplusplus
}
#endif

#endif /* FES_TUNE_H */
