/*
 * pso_problems.h - the test problems of test_pso.c and test_pso_errors.c:
 * costs with known minima (sphere, Rosenbrock, Rastrigin, Ackley) and
 * costs that misbehave, each recording what it was called with.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_TEST_PSO_PROBLEMS_H
#define FES_TEST_PSO_PROBLEMS_H

#include <math.h>
#include <stddef.h>
#include <string.h>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "fes/pso.h"
#include "test_util.h"

#define MAX_DIM 8
#define PI 3.14159265358979323846
#define TRACE 64

/* ---- problems ---- */

typedef struct problem {
    size_t dim;
    size_t calls;         /* cost calls seen (serial runs only) */
    size_t out_of_bounds; /* calls with some x_d outside [lb_d, ub_d] */
    const double *lb, *ub;
    size_t abort_at;      /* return -1 on this call (1-based); 0 never */
    double first_x[MAX_DIM]; /* the first point evaluated */
    double trace[TRACE];     /* x_0 of the first TRACE calls */
    int team;                /* the largest OpenMP team a call ran in */
} problem;

static inline void observe(problem *pb, const double *x)
{
    if (pb->calls == 0)
        memcpy(pb->first_x, x, pb->dim * sizeof *x);
    if (pb->calls < TRACE)
        pb->trace[pb->calls] = x[0];
    pb->calls++;
#ifdef _OPENMP
    if (omp_get_num_threads() > pb->team)
        pb->team = omp_get_num_threads();
#endif
    if (pb->lb) {
        for (size_t d = 0; d < pb->dim; d++) {
            if (!(x[d] >= pb->lb[d] && x[d] <= pb->ub[d]))
                pb->out_of_bounds++;
        }
    }
}

static inline int sphere(const double *x, void *ctx, double *f)
{
    problem *pb = ctx;
    observe(pb, x);
    double s = 0;
    for (size_t d = 0; d < pb->dim; d++)
        s += x[d] * x[d];
    *f = s;
    return pb->abort_at != 0 && pb->calls == pb->abort_at ? -1 : 0;
}

static inline int rosenbrock(const double *x, void *ctx, double *f)
{
    problem *pb = ctx;
    observe(pb, x);
    double s = 0;
    for (size_t d = 0; d + 1 < pb->dim; d++) {
        double a = x[d + 1] - x[d] * x[d], b = 1.0 - x[d];
        s += 100.0 * a * a + b * b;
    }
    *f = s;
    return 0;
}

static inline int rastrigin(const double *x, void *ctx, double *f)
{
    problem *pb = ctx;
    observe(pb, x);
    double s = 10.0 * (double)pb->dim;
    for (size_t d = 0; d < pb->dim; d++)
        s += x[d] * x[d] - 10.0 * cos(2.0 * PI * x[d]);
    *f = s;
    return 0;
}

static inline int ackley(const double *x, void *ctx, double *f)
{
    problem *pb = ctx;
    observe(pb, x);
    double s1 = 0, s2 = 0, n = (double)pb->dim;
    for (size_t d = 0; d < pb->dim; d++) {
        s1 += x[d] * x[d];
        s2 += cos(2.0 * PI * x[d]);
    }
    *f = -20.0 * exp(-0.2 * sqrt(s1 / n)) - exp(s2 / n) + 20.0 + exp(1.0);
    return 0;
}

/* NaN where x_0 < 0.5, -Inf where x_0 > 2.5: neither may win. */
static inline int holey_sphere(const double *x, void *ctx, double *f)
{
    sphere(x, ctx, f);
    if (x[0] < 0.5)
        *f = FES_NAN;
    else if (x[0] > 2.5)
        *f = -FES_INF;
    return 0;
}

static inline int always_nan(const double *x, void *ctx, double *f)
{
    observe(ctx, x);
    *f = FES_NAN;
    return 0;
}

static inline int constant(const double *x, void *ctx, double *f)
{
    observe(ctx, x);
    *f = 2.385;
    return 0;
}

/* Every point is better than the last, so a lone particle's personal and
 * global bests are always where it is: the attraction terms vanish and
 * v_{k+1} = w_k v_k exactly, which lays the inertia and the walls bare. */
static inline int escalator(const double *x, void *ctx, double *f)
{
    problem *pb = ctx;
    observe(pb, x);
    *f = -(double)pb->calls;
    return 0;
}

/* Run a default swarm of n particles on cost; the best point and value. */
static inline int solve(fes_cost_fn cost, problem *pb, size_t n, const double *lb, const double *ub,
                        double *x, double *f)
{
    fes_pso *p = fes_pso_alloc(n, pb->dim);
    assert_non_null(p);
    assert_int_equal(fes_pso_set(p, cost, pb, lb, ub, NULL), FES_OK);
    int rc = fes_pso_run(p);
    assert_int_equal(fes_pso_get_best(p, x, f), FES_OK);
    fes_pso_free(p);
    return rc;
}

#endif /* FES_TEST_PSO_PROBLEMS_H */
