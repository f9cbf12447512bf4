/*
 * test_pso.c - the PSO minimizer: a problem x seed matrix on sphere,
 * Rosenbrock, Rastrigin and Ackley with known minima; bounds; bit-exact
 * reproducibility across seeds and thread counts; exact budgets; every
 * error path; allocation failures and an allocation-free iterate.
 *
 * SPDX-License-Identifier: MIT
 */
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "fes/pso.h"
#include "fes_internal.h"
#include "test_util.h"

#include "pso_problems.h"

/* ---- helpers ---- */

static size_t n_seeds(void)
{
    size_t n = (size_t)(10.0 * fes_test_scale() + 0.5);
    return n < 3 ? 3 : (n > 10 ? 10 : n);
}

/* Teams of more than one thread only where the environment allows them:
 * the valgrind pass sets OMP_NUM_THREADS=1, and libgomp's pooled threads,
 * alive at exit, would show up there as "possibly lost" TLS blocks. */
static size_t threads_allowed(void) { return (size_t)fes_test_threads(); }

static void fill_box(double *lb, double *ub, size_t dim, double lo, double hi)
{
    for (size_t d = 0; d < dim; d++) {
        lb[d] = lo;
        ub[d] = hi;
    }
}

/* One run of the default variant; returns the max |x_d - xstar| and the
 * best value in *f. */
typedef struct battery {
    fes_cost_fn cost;
    size_t dim, n_particles, max_iter;
    double lo, hi, xstar;
} battery;

static double run_once(const battery *b, fes_pso_variant v, unsigned long seed, double *f)
{
    double lb[MAX_DIM], ub[MAX_DIM], x[MAX_DIM];
    fill_box(lb, ub, b->dim, b->lo, b->hi);
    problem pb = {.dim = b->dim, .lb = lb, .ub = ub};
    fes_pso_options o;
    assert_int_equal(fes_pso_options_init_variant(&o, v), FES_OK);
    o.max_iter = b->max_iter;
    o.seed = seed;
    fes_pso *p = fes_pso_alloc(b->n_particles, b->dim);
    assert_non_null(p);
    assert_int_equal(fes_pso_set(p, b->cost, &pb, lb, ub, &o), FES_OK);
    assert_int_equal(fes_pso_run(p), FES_MAXITER);
    assert_int_equal(fes_pso_get_best(p, x, f), FES_OK);
    assert_int_equal(pb.out_of_bounds, 0);
    assert_int_equal(pb.calls, b->n_particles * b->max_iter);
    fes_pso_free(p);
    double err = 0;
    for (size_t d = 0; d < b->dim; d++)
        err = fmax(err, fabs(x[d] - b->xstar));
    return err;
}

/* alloc, set with the default options, run, copy out the best, free;
 * returns what fes_pso_run returned. */
/* Every seed must reach f <= ftol and max |x - x*| <= xtol. */
static void solves_every_seed(const battery *b, double ftol, double xtol)
{
    for (unsigned long s = 1; s <= n_seeds(); s++) {
        double f;
        double err = run_once(b, FES_PSO_CONSTRICTION, s, &f);
        fes_assert_abs(f, 0.0, ftol);
        fes_assert_abs(err, 0.0, xtol);
    }
}

/* The number of seeds whose best value is <= ftol. */
static size_t successes(const battery *b, double ftol)
{
    size_t ok = 0;
    for (unsigned long s = 1; s <= n_seeds(); s++) {
        double f;
        run_once(b, FES_PSO_CONSTRICTION, s, &f);
        ok += f <= ftol;
    }
    return ok;
}

/* ---- options ---- */

typedef struct coefficients {
    double w, w_end, c1, c2, v_init_frac, v_max_frac;
    fes_pso_boundary boundary;
} coefficients;

static void assert_coefficients(const fes_pso_options *o, coefficients want)
{
    fes_assert_rel(o->w, want.w, 0);
    fes_assert_rel(o->w_end, want.w_end, 0);
    fes_assert_rel(o->c1, want.c1, 0);
    fes_assert_rel(o->c2, want.c2, 0);
    fes_assert_rel(o->v_init_frac, want.v_init_frac, 0);
    fes_assert_rel(o->v_max_frac, want.v_max_frac, 0);
    assert_int_equal(o->boundary, want.boundary);
}

/* The rest of the defaults, shared by every variant. */
static void assert_run_defaults(const fes_pso_options *o)
{
    assert_int_equal(o->max_iter, 100);
    assert_int_equal(o->seed, 1);
    assert_int_equal(o->stall_iters, 0);
    fes_assert_rel(o->ftol_rel, 1e-6, 0);
    fes_assert_rel(o->ftol_abs, 0, 0);
    assert_true(isinf(o->f_stop) && o->f_stop < 0);
    assert_int_equal(o->n_threads, 1);
}

static void options_init_sets_documented_defaults(void **state)
{
    (void)state;
    fes_pso_options o;
    fes_pso_options_init(&o);
    assert_coefficients(&o, (coefficients){0.7298, 0.7298, 1.49618, 1.49618, 0, 1.0,
                                           FES_PSO_BOUNDARY_CLIP});
    assert_run_defaults(&o);
}

static void variants_carry_their_coefficients(void **state)
{
    (void)state;
    fes_pso_options o;
    assert_int_equal(fes_pso_options_init_variant(&o, FES_PSO_CONSTRICTION), FES_OK);
    assert_coefficients(&o, (coefficients){0.7298, 0.7298, 1.49618, 1.49618, 0, 1.0,
                                           FES_PSO_BOUNDARY_CLIP});
    assert_run_defaults(&o);
    assert_int_equal(fes_pso_options_init_variant(&o, FES_PSO_PAPER), FES_OK);
    assert_coefficients(&o, (coefficients){0.9, 0.9, 1.2, 1.2, 0, 0, FES_PSO_BOUNDARY_CLIP});
    assert_run_defaults(&o);
    assert_int_equal(fes_pso_options_init_variant(&o, FES_PSO_LDIW), FES_OK);
    assert_coefficients(&o, (coefficients){0.9, 0.4, 2.0, 2.0, 0, 0.5, FES_PSO_BOUNDARY_CLIP});
    assert_run_defaults(&o);

    o.max_iter = 77;
    assert_int_equal(fes_pso_options_init_variant(&o, (fes_pso_variant)FES_PSO_VARIANT_COUNT),
                     FES_EINVAL);
    assert_int_equal(o.max_iter, 77);

    for (int i = 0; i < FES_PSO_VARIANT_COUNT; i++) {
        fes_pso_variant v = (fes_pso_variant)i, back;
        const char *name = fes_pso_variant_name(v);
        assert_non_null(name);
        assert_int_equal(fes_pso_variant_parse(name, &back), FES_OK);
        assert_int_equal(back, v);
    }
    fes_pso_variant v = FES_PSO_PAPER;
    assert_int_equal(fes_pso_variant_parse("default", &v), FES_OK);
    assert_int_equal(v, FES_PSO_CONSTRICTION);
    assert_int_equal(fes_pso_variant_parse("Paper", &v), FES_EINVAL);
    assert_int_equal(fes_pso_variant_parse(NULL, &v), FES_EINVAL);
    assert_null(fes_pso_variant_name((fes_pso_variant)-1));
}

/* ---- the known-answer battery (default variant) ---- */

static void default_solves_sphere_5d(void **state)
{
    (void)state;
    battery b = {sphere, 5, 20, 200, -5.12, 5.12, 0.0};
    solves_every_seed(&b, 1e-8, 1e-4);
}

static void default_solves_rosenbrock_2d_and_3d(void **state)
{
    (void)state;
    battery b2 = {rosenbrock, 2, 20, 300, -5.0, 10.0, 1.0};
    solves_every_seed(&b2, 1e-3, 0.1);
    battery b3 = {rosenbrock, 3, 30, 1000, -2.048, 2.048, 1.0};
    solves_every_seed(&b3, 1e-3, 0.05);
}

/* gbest PSO sometimes settles in 4-D Rosenbrock's local minimum (f = 3.70
 * near x = (-0.78, 0.61, 0.38, 0.15)): 98 of 100 seeds reach f < 0.01. */
static void default_mostly_solves_rosenbrock_4d(void **state)
{
    (void)state;
    battery b = {rosenbrock, 4, 40, 1000, -2.048, 2.048, 1.0};
    size_t n = n_seeds();
    assert_true(successes(&b, 1e-2) >= n * 8 / 10);
}

/* Rastrigin 2-D: 96 of 100 seeds end in the global basin (f < 1e-6);
 * the others in a neighbouring one (f = 0.995). */
static void default_mostly_finds_rastrigin_2d_global_basin(void **state)
{
    (void)state;
    battery b = {rastrigin, 2, 20, 200, -5.12, 5.12, 0.0};
    size_t n = n_seeds();
    assert_true(successes(&b, 1e-6) >= n * 8 / 10);
}

static void default_solves_ackley_3d_and_5d(void **state)
{
    (void)state;
    battery b3 = {ackley, 3, 20, 300, -32.768, 32.768, 0.0};
    solves_every_seed(&b3, 1e-6, 1e-6);
    battery b5 = {ackley, 5, 20, 300, -32.768, 32.768, 0.0};
    solves_every_seed(&b5, 1e-6, 1e-6);
}

static void ldiw_solves_sphere_and_rastrigin_2d(void **state)
{
    (void)state;
    battery b = {sphere, 5, 20, 200, -5.12, 5.12, 0.0};
    battery r = {rastrigin, 2, 20, 200, -5.12, 5.12, 0.0};
    for (unsigned long s = 1; s <= n_seeds(); s++) {
        double f;
        fes_assert_abs(run_once(&b, FES_PSO_LDIW, s, &f), 0.0, 1e-3);
        fes_assert_abs(f, 0.0, 1e-6);
        run_once(&r, FES_PSO_LDIW, s, &f);
        fes_assert_abs(f, 0.0, 1e-6);
    }
}

/* The paper's coefficients are outside the stability region, so only ask
 * that it runs its budget, stays in bounds and gets near the minimum. */
static void paper_variant_runs_in_bounds(void **state)
{
    (void)state;
    battery b = {sphere, 4, 10, 100, -5.12, 5.12, 0.0};
    for (unsigned long s = 1; s <= n_seeds(); s++) {
        double f;
        run_once(&b, FES_PSO_PAPER, s, &f);
        assert_true(f < 0.5);
    }
}

/* The optimum (3.25, ...) lies beyond ub = 2 on every axis but the last:
 * the swarm pushes against the walls in every boundary mode. */
static void every_boundary_mode_keeps_points_in_bounds(void **state)
{
    (void)state;
    const size_t dim = 3;
    const double lb[3] = {-1.5, -0.75, -4.0}, ub[3] = {2.0, 1.0, 4.0};
    for (int v = 0; v < FES_PSO_VARIANT_COUNT; v++) {
        for (int m = FES_PSO_BOUNDARY_CLIP; m <= FES_PSO_BOUNDARY_RANDOM; m++) {
            problem pb = {.dim = dim, .lb = lb, .ub = ub};
            fes_pso_options o;
            fes_pso_options_init_variant(&o, (fes_pso_variant)v);
            o.boundary = (fes_pso_boundary)m;
            o.v_init_frac = 0.8; /* fast starts overshoot the walls */
            fes_pso *p = fes_pso_alloc(12, dim);
            assert_non_null(p);
            assert_int_equal(fes_pso_set(p, rosenbrock, &pb, lb, ub, &o), FES_OK);
            assert_int_equal(fes_pso_run(p), FES_MAXITER);
            double x[3], f;
            fes_pso_get_best(p, x, &f);
            for (size_t d = 0; d < dim; d++)
                assert_true(x[d] >= lb[d] && x[d] <= ub[d]);
            assert_int_equal(pb.out_of_bounds, 0);
            assert_int_equal(pb.calls, 1200);
            fes_pso_free(p);
        }
    }
}

/* The minimum of a sphere centred outside the box is on its corner; clip
 * can hit it exactly. */
static void clip_reaches_an_optimum_on_the_bound(void **state)
{
    (void)state;
    const double lb[2] = {0.5, 0.25}, ub[2] = {1.5, 2.0};
    problem pb = {.dim = 2, .lb = lb, .ub = ub};
    double x[2], f;
    assert_int_equal(solve(sphere, &pb, 10, lb, ub, x, &f), FES_MAXITER);
    assert_true(x[0] == 0.5 && x[1] == 0.25);
    fes_assert_rel(f, 0.3125, 1e-15);
    assert_int_equal(pb.out_of_bounds, 0);
}

/* x folded into [lo, hi] as by a mirror at each wall. */
static double mirror(double x, double lo, double hi)
{
    double r = hi - lo, t = fmod(x - lo, 2.0 * r);
    if (t < 0)
        t += 2.0 * r;
    return t <= r ? lo + t : hi - (t - r);
}

static void lone_particle(problem *pb, fes_pso_boundary mode, double w, double w_end,
                          size_t max_iter)
{
    const double lb[1] = {-1.0}, ub[1] = {2.0};
    fes_pso_options o;
    fes_pso_options_init(&o);
    o.w = w;
    o.w_end = w_end;
    o.v_max_frac = 0;
    o.v_init_frac = 0.05; /* x_0 = -0.459, v_0 = -0.1295: no wall at step 1 */
    o.boundary = mode;
    o.max_iter = max_iter;
    o.seed = 11;
    fes_pso *p = fes_pso_alloc(1, 1);
    assert_non_null(p);
    assert_int_equal(fes_pso_set(p, escalator, pb, lb, ub, &o), FES_OK);
    assert_int_equal(fes_pso_run(p), FES_MAXITER);
    fes_pso_free(p);
    for (size_t k = 0; k < max_iter; k++)
        assert_true(pb->trace[k] >= lb[0] && pb->trace[k] <= ub[0]);
}

/* With w = 1 the particle keeps its speed: reflect makes a triangle wave
 * through the box, clip stops it at the first wall, random leaves it at
 * rest at a fresh point. */
static void boundary_modes_act_as_documented(void **state)
{
    (void)state;
    problem pr = {.dim = 1};
    lone_particle(&pr, FES_PSO_BOUNDARY_REFLECT, 1.0, 1.0, TRACE);
    double v0 = pr.trace[1] - pr.trace[0];
    assert_true(fabs(v0) > 0.1); /* 63 steps of it cross the box twice */
    size_t bounces = 0;
    for (size_t k = 1; k < TRACE; k++) {
        fes_assert_abs(pr.trace[k], mirror(pr.trace[0] + (double)k * v0, -1.0, 2.0), 1e-12);
        bounces += fabs(pr.trace[k] - pr.trace[k - 1] - v0) > 1e-9;
    }
    assert_true(bounces >= 2);

    problem pc = {.dim = 1};
    lone_particle(&pc, FES_PSO_BOUNDARY_CLIP, 1.0, 1.0, TRACE);
    double wall = v0 > 0 ? 2.0 : -1.0; /* same seed: same start and speed */
    assert_memory_equal(pc.trace, pr.trace, 2 * sizeof(double));
    assert_true(pc.trace[TRACE - 1] == wall && pc.trace[TRACE - 2] == wall);

    problem pn = {.dim = 1};
    lone_particle(&pn, FES_PSO_BOUNDARY_RANDOM, 1.0, 1.0, TRACE);
    double last = pn.trace[TRACE - 1];
    assert_true(last != wall && pn.trace[TRACE - 2] == last);
}

/* The k-th move (k = 1 .. max_iter - 1) uses w + (w_end - w)(k-1)/(max_iter-2). */
static void inertia_decreases_linearly(void **state)
{
    (void)state;
    enum { ITERS = 12 };
    problem pb = {.dim = 1};
    lone_particle(&pb, FES_PSO_BOUNDARY_CLIP, 0.9, 0.4, ITERS);
    /* The particle slows down geometrically and never reaches a wall: step
     * k (from call k to call k + 1) is the previous one times w_k. */
    for (size_t k = 2; k < ITERS; k++) {
        double step = pb.trace[k] - pb.trace[k - 1], prev = pb.trace[k - 1] - pb.trace[k - 2];
        double w = 0.9 + (0.4 - 0.9) * (double)(k - 1) / (double)(ITERS - 2);
        fes_assert_rel(step / prev, w, 1e-9);
    }
    fes_assert_rel((pb.trace[ITERS - 1] - pb.trace[ITERS - 2]) /
                       (pb.trace[ITERS - 2] - pb.trace[ITERS - 3]), 0.4, 1e-9);
}

/* ---- reproducibility ---- */

typedef struct outcome {
    double x[MAX_DIM];
    double f;
    size_t evals, iter;
} outcome;

static outcome run_with(fes_pso *p, const fes_pso_options *o, problem *pb, fes_cost_fn cost)
{
    double lb[MAX_DIM], ub[MAX_DIM];
    outcome r;
    memset(&r, 0, sizeof r);
    fill_box(lb, ub, pb->dim, -5.12, 5.12);
    assert_int_equal(fes_pso_set(p, cost, pb, lb, ub, o), FES_OK);
    int rc = fes_pso_run(p);
    assert_true(rc == FES_MAXITER || rc == FES_OK);
    assert_int_equal(fes_pso_get_best(p, r.x, &r.f), FES_OK);
    r.evals = fes_pso_get_evals(p);
    r.iter = fes_pso_get_iter(p);
    return r;
}

static void same_seed_reproduces_a_run_bit_for_bit(void **state)
{
    (void)state;
    problem pa = {.dim = 4}, pc = {.dim = 4};
    fes_pso_options o;
    fes_pso_options_init(&o);
    o.seed = 2385;
    o.v_init_frac = 0.3;
    o.boundary = FES_PSO_BOUNDARY_RANDOM; /* draws inside the move too */
    fes_pso *a = fes_pso_alloc(10, 4), *c = fes_pso_alloc(10, 4);
    assert_non_null(a);
    assert_non_null(c);
    outcome ra = run_with(a, &o, &pa, rastrigin);
    outcome rc = run_with(c, &o, &pc, rastrigin);
    assert_memory_equal(ra.x, rc.x, 4 * sizeof(double));
    assert_memory_equal(&ra.f, &rc.f, sizeof(double));

    /* reset to the same seed replays the run in the same object */
    assert_int_equal(fes_pso_reset(a, 2385), FES_OK);
    assert_int_equal(fes_pso_get_iter(a), 0);
    assert_int_equal(fes_pso_run(a), FES_MAXITER);
    outcome again;
    fes_pso_get_best(a, again.x, &again.f);
    assert_memory_equal(ra.x, again.x, 4 * sizeof(double));
    assert_memory_equal(&ra.f, &again.f, sizeof(double));

    /* another seed is another run */
    o.seed = 2386;
    outcome rb = run_with(c, &o, &pc, rastrigin);
    assert_memory_not_equal(ra.x, rb.x, 4 * sizeof(double));
    fes_pso_free(a);
    fes_pso_free(c);
}

static void thread_counts_give_bit_identical_results(void **state)
{
    (void)state;
    fes_skip_unless_threads(2);
    const size_t dim = 3, n = 13; /* n odd: uneven static chunks */
    fes_pso_options o;
    fes_pso_options_init(&o);
    o.seed = 77;
    o.max_iter = 60;
    fes_pso *p = fes_pso_alloc(n, dim);
    assert_non_null(p);

    problem serial = {.dim = dim};
    o.n_threads = 1;
    outcome r1 = run_with(p, &o, &serial, rastrigin);

    problem ctxs[4] = {{.dim = dim}, {.dim = dim}, {.dim = dim}, {.dim = dim}};
    void *ptrs[4] = {&ctxs[0], &ctxs[1], &ctxs[2], &ctxs[3]};
    assert_int_equal(fes_pso_set_thread_contexts(p, ptrs, 4), FES_OK);
    const size_t threads[3] = {2, 0, 4};
    for (size_t t = 0; t < 3; t++) {
        if (threads[t] > threads_allowed())
            continue;
        memset(ctxs, 0, sizeof ctxs);
        for (size_t k = 0; k < 4; k++)
            ctxs[k].dim = dim;
        o.n_threads = threads[t];
        outcome r2 = run_with(p, &o, &ctxs[0], rastrigin);
        assert_memory_equal(r1.x, r2.x, dim * sizeof(double));
        assert_memory_equal(&r1.f, &r2.f, sizeof(double));
        assert_int_equal(r2.evals, r1.evals);
        size_t calls = 0;
        for (size_t k = 0; k < 4; k++)
            calls += ctxs[k].calls;
        assert_int_equal(calls, n * o.max_iter);
#ifdef _OPENMP
        /* a real team ran, unless the environment forbids one. Asked of
         * the team, not of thread 1's share: with schedule(dynamic) on a
         * loaded machine thread 0 may take every particle (this failed
         * on a machine shared with other builds). */
        if (threads[t] >= 2 && omp_get_thread_limit() > 1 && !omp_get_dynamic()) {
            int team = 0;
            for (size_t k = 0; k < 4; k++)
                team = ctxs[k].team > team ? ctxs[k].team : team;
            assert_true(team >= 2);
        }
#endif
    }
    /* back to the single context */
    assert_int_equal(fes_pso_set_thread_contexts(p, NULL, 0), FES_OK);
    problem back = {.dim = dim};
    o.n_threads = 1;
    outcome r3 = run_with(p, &o, &back, rastrigin);
    assert_memory_equal(&r1.f, &r3.f, sizeof(double));
    assert_int_equal(back.calls, n * o.max_iter);
    fes_pso_free(p);
}

/* ---- budget and state ---- */

static void evaluations_are_particles_times_iterations(void **state)
{
    (void)state;
    problem pb = {.dim = 4};
    fes_pso_options o;
    fes_pso_options_init_variant(&o, FES_PSO_PAPER);
    fes_pso *p = fes_pso_alloc(10, 4);
    assert_non_null(p);
    outcome r = run_with(p, &o, &pb, sphere);
    assert_int_equal(r.iter, 100);
    assert_int_equal(r.evals, 1000);
    assert_int_equal(pb.calls, 1000);
    /* finished: further calls do nothing */
    assert_int_equal(fes_pso_iterate(p), FES_MAXITER);
    assert_int_equal(fes_pso_get_evals(p), 1000);
    assert_int_equal(pb.calls, 1000);

    /* max_iter = 1: the initial evaluation only */
    o.max_iter = 1;
    pb.calls = 0;
    r = run_with(p, &o, &pb, sphere);
    assert_int_equal(r.evals, 10);
    assert_int_equal(pb.calls, 10);
    assert_int_equal(fes_pso_get_n_particles(p), 10);
    assert_int_equal(fes_pso_get_dim(p), 4);
    fes_pso_free(p);
}

static void calls_out_of_order_return_estate(void **state)
{
    (void)state;
    double x[2], f, lb[2] = {-1, -1}, ub[2] = {1, 1};
    problem pb = {.dim = 2};
    fes_pso *p = fes_pso_alloc(5, 2);
    assert_non_null(p);
    assert_int_equal(fes_pso_iterate(p), FES_ESTATE);
    assert_int_equal(fes_pso_run(p), FES_ESTATE);
    assert_int_equal(fes_pso_reset(p, 3), FES_ESTATE);
    assert_int_equal(fes_pso_get_best(p, x, &f), FES_ESTATE);
    assert_int_equal(fes_pso_multi(p, 2, 1, x, &f, NULL, NULL), FES_ESTATE);
    assert_int_equal(fes_pso_set(p, sphere, &pb, lb, ub, NULL), FES_OK);
    assert_int_equal(fes_pso_get_best(p, x, &f), FES_ESTATE); /* nothing evaluated */
    assert_int_equal(fes_pso_iterate(p), FES_CONTINUE);
    assert_int_equal(fes_pso_get_best(p, NULL, NULL), FES_OK);
    fes_pso_free(p);
    fes_pso_free(NULL);
}

static void stop_tests_end_the_run_early(void **state)
{
    (void)state;
    problem pb = {.dim = 3};
    fes_pso_options o;
    fes_pso_options_init(&o);
    o.max_iter = 5000;
    o.stall_iters = 20;
    o.ftol_rel = 1e-3;
    fes_pso *p = fes_pso_alloc(10, 3);
    assert_non_null(p);
    outcome r = run_with(p, &o, &pb, constant); /* flat: stalls at once */
    assert_int_equal(r.iter, 21);
    assert_int_equal(fes_pso_iterate(p), FES_OK);

    pb.calls = 0;
    r = run_with(p, &o, &pb, sphere); /* converges, then stalls */
    assert_true(r.iter > 21 && r.iter < 5000);
    assert_true(r.f < 1e-6);

    o.stall_iters = 0;
    o.f_stop = 1e-4;
    r = run_with(p, &o, &pb, sphere);
    assert_true(r.iter < 5000);
    assert_true(r.f <= 1e-4);
    fes_pso_free(p);
}

/* ---- independent runs ---- */

static void multi_matches_single_runs_and_their_statistics(void **state)
{
    (void)state;
    enum { DIM = 3, RUNS = 4 };
    problem pb = {.dim = DIM};
    double lb[DIM], ub[DIM], xr[RUNS * DIM], fr[RUNS], mean[DIM], sd[DIM];
    fill_box(lb, ub, DIM, -2.048, 2.048);
    fes_pso_options o;
    fes_pso_options_init(&o);
    o.max_iter = 40;
    fes_pso *p = fes_pso_alloc(10, DIM);
    assert_non_null(p);
    assert_int_equal(fes_pso_set(p, rosenbrock, &pb, lb, ub, &o), FES_OK);
    assert_int_equal(fes_pso_multi(p, RUNS, 50, xr, fr, mean, sd), FES_OK);
    for (size_t k = 0; k < RUNS; k++) {
        double x[DIM], f;
        fes_pso_reset(p, 50 + (unsigned long)k);
        fes_pso_run(p);
        fes_pso_get_best(p, x, &f);
        assert_memory_equal(x, xr + k * DIM, sizeof x);
        assert_memory_equal(&f, fr + k, sizeof f);
    }
    for (size_t d = 0; d < DIM; d++) {
        double m = 0, ss = 0;
        for (size_t k = 0; k < RUNS; k++)
            m += xr[k * DIM + d] / RUNS;
        for (size_t k = 0; k < RUNS; k++)
            ss += (xr[k * DIM + d] - m) * (xr[k * DIM + d] - m);
        fes_assert_rel(mean[d], m, 1e-12);
        fes_assert_rel(sd[d], sqrt(ss / (RUNS - 1)), 1e-10);
    }
    assert_int_equal(fes_pso_multi(p, 1, 9, xr, fr, mean, sd), FES_OK);
    assert_true(isnan(sd[0]));
    fes_assert_rel(mean[0], xr[0], 0);
    assert_int_equal(fes_pso_multi(p, 0, 9, xr, fr, NULL, NULL), FES_EINVAL);
    assert_int_equal(fes_pso_multi(p, 2, 9, xr, fr, NULL, NULL), FES_OK);
    fes_pso_free(p);
}

int main(void)
{
    fes_gsl_quiet();
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(options_init_sets_documented_defaults),
        cmocka_unit_test(variants_carry_their_coefficients),
        cmocka_unit_test(default_solves_sphere_5d),
        cmocka_unit_test(default_solves_rosenbrock_2d_and_3d),
        cmocka_unit_test(default_mostly_solves_rosenbrock_4d),
        cmocka_unit_test(default_mostly_finds_rastrigin_2d_global_basin),
        cmocka_unit_test(default_solves_ackley_3d_and_5d),
        cmocka_unit_test(ldiw_solves_sphere_and_rastrigin_2d),
        cmocka_unit_test(paper_variant_runs_in_bounds),
        cmocka_unit_test(every_boundary_mode_keeps_points_in_bounds),
        cmocka_unit_test(clip_reaches_an_optimum_on_the_bound),
        cmocka_unit_test(boundary_modes_act_as_documented),
        cmocka_unit_test(inertia_decreases_linearly),
        cmocka_unit_test(same_seed_reproduces_a_run_bit_for_bit),
        cmocka_unit_test(thread_counts_give_bit_identical_results),
        cmocka_unit_test(evaluations_are_particles_times_iterations),
        cmocka_unit_test(calls_out_of_order_return_estate),
        cmocka_unit_test(stop_tests_end_the_run_early),
        cmocka_unit_test(multi_matches_single_runs_and_their_statistics),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
