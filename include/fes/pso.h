/*
 * fes/pso.h - particle swarm optimization: a generic, seeded, reproducible
 * minimizer of a cost f(x) over a box lb <= x <= ub in R^dim.
 *
 * The velocity and position updates are Eqs. 4-5 of the paper (Ben Hmed et
 * al., section 3.1, Algorithm 1), i.e. the inertia-weight PSO:
 *     v <- w v + c1 r1 (pbest - x) + c2 r2 (gbest - x)
 *     x <- x + v
 * with r1, r2 drawn per particle and per dimension, a global-best topology
 * and a synchronous update (evaluate the whole swarm, update the personal
 * bests, then the global best, then move every particle). The variants only
 * differ in their coefficients and in the choices the paper leaves open
 * (initial velocity, velocity clamp, boundary handling); docs/pso.md lists
 * them with the stability note and measured accuracy.
 *
 * References:
 *   Kennedy J, Eberhart R (1995). Particle swarm optimization. Proc. IEEE
 *     ICNN, 1942-1948.
 *   Shi Y, Eberhart R (1998). A modified particle swarm optimizer. Proc.
 *     IEEE ICEC, 69-73 (inertia weight, linearly decreasing inertia).
 *   Clerc M, Kennedy J (2002). The particle swarm - explosion, stability,
 *     and convergence in a multidimensional complex space. IEEE Trans.
 *     Evol. Comput. 6(1):58-73 (constriction, chi = 0.7298).
 *   Eberhart R, Shi Y (2000). Comparing inertia weights and constriction
 *     factors in particle swarm optimization. Proc. CEC, 84-88 (Vmax = Xmax).
 *   Poli R (2009). Mean and variance of the sampling distribution of
 *     particle swarm optimizers during stagnation. IEEE Trans. Evol.
 *     Comput. 13(4):712-721 (second-order stability region).
 *   Engelbrecht AP (2012). Particle swarm optimization: velocity
 *     initialization. Proc. IEEE CEC (zero initial velocities).
 *
 * Life cycle: fes_pso_alloc -> fes_pso_set -> fes_pso_iterate until it
 * returns something else than FES_CONTINUE -> fes_pso_get_best ->
 * fes_pso_free. fes_pso_reset starts an independent run without
 * reallocating; fes_pso_multi does several and their statistics.
 *
 * Thread-safety: a fes_pso object is not safe to use from two threads at
 * once; distinct objects are independent (no globals, the RNG lives in the
 * object). The swarm's cost evaluations may run on an OpenMP team
 * (fes_pso_options.n_threads); the result does not depend on the team size.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_PSO_H
#define FES_PSO_H

#include <stddef.h>

#include "fes/base.h"

#ifdef __cplusplus
extern "C" {
#endif

/**
 * fes_cost_fn - the function to minimize.
 *
 * Writes f(x) to *f_out and returns 0, or returns a negative value to abort
 * the optimization (fes_pso_iterate then returns FES_EBADFUNC). x has dim
 * entries, all within [lb, ub]; it is only valid during the call.
 *
 * A non-finite *f_out (NaN or +-Inf) is not an abort: it is taken as +Inf,
 * a point worse than any finite one, so a cost may simply return NaN where
 * its model is undefined (a simulation that blew up) and the swarm moves
 * away. -Inf is also taken as +Inf, because a "perfect" point that is an
 * overflow artefact would otherwise capture the swarm for good. Positive
 * return values are reserved and treated as 0.
 *
 * With fes_pso_options.n_threads != 1 the cost is called concurrently from
 * several threads: with one ctx for all (fes_pso_set) it must then be
 * reentrant for that ctx; fes_pso_set_thread_contexts gives each thread
 * its own.
 */
typedef int (*fes_cost_fn)(const double *x, void *ctx, double *f_out);

/**
 * fes_pso_variant - named sets of coefficients and open choices, applied
 * by fes_pso_options_init_variant. Every value can be changed afterwards
 * in the options struct; a variant is only a preset.
 */
typedef enum fes_pso_variant {
    /* Clerc-Kennedy constriction: w = 0.7298, c1 = c2 = 1.49618, zero
     * initial velocity, |v_d| <= (ub_d - lb_d), clip at the bounds. The
     * default: inside the stability region, robust on the test battery. */
    FES_PSO_CONSTRICTION = 0,
    /* The paper's PSO (section 3.1): w = 0.9, c1 = c2 = 1.2, zero initial
     * velocity, no velocity clamp, clip at the bounds, 100 iterations. Its
     * coefficients lie outside the stability region (docs/pso.md). */
    FES_PSO_PAPER = 1,
    /* Shi-Eberhart linearly decreasing inertia: w from 0.9 down to 0.4
     * over the run, c1 = c2 = 2.0, |v_d| <= (ub_d - lb_d) / 2, clip. */
    FES_PSO_LDIW = 2
} fes_pso_variant;

/** Number of fes_pso_variant values (for loops and help texts). */
#define FES_PSO_VARIANT_COUNT 3

/**
 * fes_pso_boundary - what happens to a coordinate that a move takes out of
 * [lb_d, ub_d]. Whatever the mode, every position is within [lb, ub]
 * before it is evaluated.
 */
typedef enum fes_pso_boundary {
    /* Set x_d to the bound it crossed and v_d to 0 (absorbing wall). Lets
     * the swarm sit exactly on a bound when the optimum is there. */
    FES_PSO_BOUNDARY_CLIP = 0,
    /* Fold x_d back into the box as a mirror would (several times if the
     * step spans more than the range) and reverse v_d on an odd number of
     * reflections. */
    FES_PSO_BOUNDARY_REFLECT = 1,
    /* Draw x_d afresh, uniformly in [lb_d, ub_d), and set v_d to 0. */
    FES_PSO_BOUNDARY_RANDOM = 2
} fes_pso_boundary;

/**
 * fes_pso_options - everything about a run but the problem. Fill with
 * fes_pso_options_init (or _init_variant), change fields, pass to
 * fes_pso_set, which validates and copies the whole struct.
 */
typedef struct fes_pso_options {
    size_t max_iter;     /* [iterations] budget, >= 1; one iteration is
                            one evaluation of the whole swarm, the initial
                            one included. Default 100. */
    unsigned long seed;  /* seed of the object's mt19937. GSL maps 0 to
                            4357, then keeps the low 32 bits: seeds 0 and
                            4357 (or 1 and 2^32 + 1) give the same run.
                            Default 1. */
    double w;            /* [-] inertia weight of the first move, in
                            [-1, 1]. Default 0.7298. */
    double w_end;        /* [-] inertia weight of the last move, in [-1, 1];
                            moves in between interpolate linearly, so
                            w_end == w is a constant inertia. Default 0.7298. */
    double c1;           /* [-] cognitive (personal best) coefficient, >= 0.
                            Default 1.49618. */
    double c2;           /* [-] social (global best) coefficient, >= 0;
                            c1 + c2 > 0. Default 1.49618. */
    double v_init_frac;  /* [-] initial velocity v_d uniform in
                            +-v_init_frac (ub_d - lb_d); 0 starts at rest.
                            Finite, >= 0. Default 0. */
    double v_max_frac;   /* [-] velocity clamp |v_d| <= v_max_frac
                            (ub_d - lb_d); 0 turns the clamp off. Finite,
                            >= 0. Default 1. */
    fes_pso_boundary boundary; /* Default FES_PSO_BOUNDARY_CLIP. */
    size_t stall_iters;  /* [iterations] convergence test: stop with FES_OK
                            when the best value has not improved by more
                            than ftol_rel |f| + ftol_abs over this many
                            iterations; 0 turns the test off. Default 0. */
    double ftol_rel;     /* [-] finite, >= 0. Default 1e-6. */
    double ftol_abs;     /* [units of f] finite, >= 0. Default 0. */
    double f_stop;       /* [units of f] stop with FES_OK as soon as the
                            best value is <= f_stop; not NaN. Default -Inf
                            (off). */
    size_t n_threads;    /* cost evaluations of one swarm run on this many
                            OpenMP threads: 1 serial, 0 the OpenMP default
                            (usually all cores). Ignored without OpenMP.
                            Default 1, so a cost that is not reentrant
                            stays safe. */
    const fes_cancel *cancel; /* borrowed; once *cancel is nonzero the next
                            iteration does not start and returns
                            FES_ECANCELED. NULL (default) = never. */
} fes_pso_options;

/* ---- Options ---- */

/**
 * fes_pso_options_init - fill *o with the defaults documented in
 * fes_pso_options (the FES_PSO_CONSTRICTION variant, 100 iterations, seed
 * 1, serial, no convergence test). Does not allocate; thread-safe (touches
 * only *o).
 */
FES_API void fes_pso_options_init(fes_pso_options *o);

/**
 * fes_pso_options_init_variant - fill *o with the defaults, then with the
 * coefficients and open choices of variant v (see fes_pso_variant).
 * Returns FES_OK, or FES_EINVAL (and leaves *o unchanged) for an unknown
 * variant. Does not allocate; thread-safe.
 */
FES_API int fes_pso_options_init_variant(fes_pso_options *o, fes_pso_variant v);

/**
 * fes_pso_variant_name - a static lowercase name of v ("constriction",
 * "paper", "ldiw"), or NULL for an unknown value. Thread-safe.
 */
FES_API const char *fes_pso_variant_name(fes_pso_variant v);

/**
 * fes_pso_variant_parse - the variant called name (as given by
 * fes_pso_variant_name; "default" is accepted for FES_PSO_CONSTRICTION).
 * Returns FES_OK and sets *v, or FES_EINVAL (NULL or unknown name, *v
 * untouched). Thread-safe.
 */
FES_API int fes_pso_variant_parse(const char *name, fes_pso_variant *v);

/* ---- Life cycle ---- */

/** fes_pso - an opaque swarm of n_particles points in R^dim. */
typedef struct fes_pso fes_pso;

/**
 * fes_pso_alloc - allocate a swarm; its sizes are fixed for its lifetime.
 *
 * Returns NULL only when memory runs out (or n_particles * dim overflows),
 * after freeing whatever it had allocated. Sizes of 0 are accepted here and
 * rejected by fes_pso_set, so NULL always means out of memory. The object
 * must be configured with fes_pso_set before it can iterate. The caller
 * owns it: release it with fes_pso_free.
 *
 * Also turns off GSL's aborting error handler (fes_gsl_quiet: process-wide
 * and idempotent, as in every fes module that calls GSL). Thread-safe
 * otherwise: distinct objects share nothing.
 */
FES_API fes_pso *fes_pso_alloc(size_t n_particles, size_t dim);

/**
 * fes_pso_free - release a swarm and the copies it owns (not the borrowed
 * ctx and per-thread contexts). NULL is a no-op.
 */
FES_API void fes_pso_free(fes_pso *p);

/**
 * fes_pso_set - define the problem and the run, and initialize the swarm.
 *
 * lb and ub (dim entries each) are copied; opt is validated and copied
 * (NULL means the defaults of fes_pso_options_init). cost and ctx are
 * borrowed: keep them valid until fes_pso_free or the next fes_pso_set.
 * Then does what fes_pso_reset(p, opt->seed) does: draws the initial
 * positions uniformly in [lb, ub) and the initial velocities, and clears
 * the counters and bests.
 *
 * Returns FES_OK, or FES_EINVAL, leaving the object as it was, when
 * n_particles or dim is 0, a bound is not finite, lb_d >= ub_d, ub_d - lb_d
 * overflows, or an option is out of its documented range. Does not
 * allocate. Like every call on one object, not to be made while another
 * thread uses it.
 */
FES_API int fes_pso_set(fes_pso *p, fes_cost_fn cost, void *ctx, const double *lb,
                        const double *ub, const fes_pso_options *opt);

/**
 * fes_pso_set_thread_contexts - give thread i of the evaluating OpenMP
 * team the context ctxs[i] (instead of the ctx of fes_pso_set), so a cost
 * with a preallocated workspace gets one per thread. The team is then at
 * most n threads. In a serial evaluation ctxs[0] is used.
 *
 * The array of pointers is copied; the contexts themselves are borrowed
 * (keep them valid until fes_pso_free or the next call). n == 0 (ctxs may
 * then be NULL) goes back to the single ctx. Survives fes_pso_set and
 * fes_pso_reset. Returns FES_OK, or FES_ENOMEM with the previous contexts
 * kept. Allocates n pointers.
 */
FES_API int fes_pso_set_thread_contexts(fes_pso *p, void *const *ctxs, size_t n);

/**
 * fes_pso_reset - start a new independent run with this seed (it replaces
 * opt.seed): the RNG is reseeded, positions and velocities are drawn
 * again, the counters and bests are cleared. The same seed and options
 * give a bit-identical run. Returns FES_OK, or FES_ESTATE if fes_pso_set
 * has not succeeded yet. Does not allocate.
 */
FES_API int fes_pso_reset(fes_pso *p, unsigned long seed);

/* ---- Iteration ---- */

/**
 * fes_pso_iterate - one iteration: evaluate the whole swarm once (possibly
 * in parallel), update the personal bests (a strictly lower value
 * replaces), then the global best (the lowest personal best, the lowest
 * index on ties), run the stop tests and, if the run goes on, move every
 * particle (velocity clamp, boundary handling). All random numbers are
 * drawn serially, in a fixed order, so the run does not depend on the
 * number of threads.
 *
 * Returns FES_CONTINUE when another iteration may follow; FES_OK when a
 * stop test (stall_iters, f_stop) passed; FES_MAXITER when max_iter
 * iterations are done (FES_OK wins if both hold at once); FES_EBADFUNC if
 * the cost returned < 0 for some particle (this iteration's values are
 * then discarded: the bests stay those of the previous iteration);
 * FES_ECANCELED if opt.cancel was set before it started (nothing done);
 * FES_ESTATE before a successful fes_pso_set. Once it has returned
 * anything else than FES_CONTINUE, it does nothing and returns the same
 * code until the next fes_pso_set or fes_pso_reset.
 *
 * Does not allocate and does no I/O (the OpenMP runtime may allocate its
 * thread pool on the first parallel evaluation, outside fes's allocator).
 */
FES_API int fes_pso_iterate(fes_pso *p);

/**
 * fes_pso_run - call fes_pso_iterate until it returns anything but
 * FES_CONTINUE, and return that code. Does not allocate.
 */
FES_API int fes_pso_run(fes_pso *p);

/**
 * fes_pso_multi - n_runs independent runs with seeds seed0, seed0 + 1, ...
 * (each a fes_pso_reset then fes_pso_run), with their statistics.
 *
 * Copies run k's best point to x_runs_out[k * dim ...] and its value to
 * f_runs_out[k] (both required). If non-NULL, x_mean and x_sd (dim each)
 * receive the mean and the sample standard deviation (divisor n_runs - 1,
 * gsl_stats_mean / gsl_stats_sd) of each coordinate over the runs; x_sd is
 * NaN when n_runs is 1. The object is left in the state of the last run.
 *
 * Returns FES_OK when every run ended with FES_OK or FES_MAXITER;
 * FES_EBADFUNC when a run's cost aborted, FES_ECANCELED when the cancel
 * flag was set (the runs before it are filled, the statistics are not); FES_EINVAL for n_runs == 0; FES_ESTATE before
 * a successful fes_pso_set. Does not allocate.
 */
FES_API int fes_pso_multi(fes_pso *p, size_t n_runs, unsigned long seed0, double *x_runs_out,
                          double *f_runs_out, double *x_mean, double *x_sd);

/* ---- Results ---- */

/**
 * fes_pso_get_best - copy the best point found so far to x_out (dim
 * entries) and its value to *f_out (either may be NULL). The value is +Inf
 * when every evaluation so far was non-finite; the point is then the first
 * particle's first position. Returns FES_OK, or FES_ESTATE when no
 * iteration has completed since the last set/reset. Does not allocate.
 */
FES_API int fes_pso_get_best(const fes_pso *p, double *x_out, double *f_out);

/**
 * fes_pso_get_evals - the number of cost calls since the last set/reset
 * (n_particles per iteration, the calls of an aborted iteration included).
 */
FES_API size_t fes_pso_get_evals(const fes_pso *p);

/** fes_pso_get_iter - the number of completed iterations since the last set/reset. */
FES_API size_t fes_pso_get_iter(const fes_pso *p);

/** fes_pso_get_dim - the dimension given to fes_pso_alloc. */
FES_API size_t fes_pso_get_dim(const fes_pso *p);

/** fes_pso_get_n_particles - the swarm size given to fes_pso_alloc. */
FES_API size_t fes_pso_get_n_particles(const fes_pso *p);

#ifdef __cplusplus
}
#endif

#endif /* FES_PSO_H */
