/*
 * test_pso_errors.c - the PSO minimizer's error paths: bad bounds, sizes
 * and options, costs that abort or return non-finite values, ties, and
 * allocation failures and an allocation-free iterate (the known answers
 * and reproducibility are test_pso.c's).
 *
 * SPDX-License-Identifier: MIT
 */
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "fes/pso.h"
#include "fes_internal.h"
#include "pso_problems.h"
#include "test_util.h"

static size_t threads_allowed(void) { return (size_t)fes_test_threads(); }

/* ---- bad values ---- */

static void bad_bounds_are_rejected(void **state)
{
    (void)state;
    problem pb = {.dim = 2};
    fes_pso *p = fes_pso_alloc(6, 2);
    assert_non_null(p);
    const double ok_lb[2] = {-1.25, 0.5}, ok_ub[2] = {2.5, 0.75};
    const double bad[][4] = {
        {1.0, 0.5, 1.0, 0.75},         /* lb == ub */
        {-1.25, 0.8, 2.5, 0.75},       /* lb > ub */
        {FES_NAN, 0.5, 2.5, 0.75},     /* NaN */
        {-1.25, 0.5, FES_INF, 0.75},   /* Inf */
        {-1.25, -FES_INF, 2.5, 0.75},  /* -Inf */
        {-1.7e308, 0.5, 1.7e308, 0.75} /* ub - lb overflows */
    };
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        const double lb[2] = {bad[k][0], bad[k][1]}, ub[2] = {bad[k][2], bad[k][3]};
        assert_int_equal(fes_pso_set(p, sphere, &pb, lb, ub, NULL), FES_EINVAL);
        assert_int_equal(fes_pso_iterate(p), FES_ESTATE); /* still unset */
    }
    /* a failed set leaves a configured object as it was */
    assert_int_equal(fes_pso_set(p, sphere, &pb, ok_lb, ok_ub, NULL), FES_OK);
    assert_int_equal(fes_pso_iterate(p), FES_CONTINUE);
    assert_int_equal(fes_pso_set(p, sphere, &pb, ok_ub, ok_lb, NULL), FES_EINVAL);
    assert_int_equal(fes_pso_get_iter(p), 1);
    assert_int_equal(fes_pso_iterate(p), FES_CONTINUE);
    fes_pso_free(p);
}

static void zero_sizes_are_rejected_by_set(void **state)
{
    (void)state;
    problem pb = {.dim = 1};
    const double lb[1] = {0}, ub[1] = {1};
    fes_pso *p0 = fes_pso_alloc(0, 1), *d0 = fes_pso_alloc(4, 0);
    assert_non_null(p0);
    assert_non_null(d0);
    assert_int_equal(fes_pso_set(p0, sphere, &pb, lb, ub, NULL), FES_EINVAL);
    assert_int_equal(fes_pso_set(d0, sphere, &pb, lb, ub, NULL), FES_EINVAL);
    fes_pso_free(p0);
    fes_pso_free(d0);
    assert_null(fes_pso_alloc(SIZE_MAX / 2, 3)); /* size overflow */
}

static void bad_options_are_rejected(void **state)
{
    (void)state;
    problem pb = {.dim = 2};
    const double lb[2] = {-1, -1}, ub[2] = {1, 1};
    fes_pso *p = fes_pso_alloc(4, 2);
    assert_non_null(p);
    for (int k = 0; k < 19; k++) {
        fes_pso_options o;
        fes_pso_options_init(&o);
        switch (k) {
        case 0: o.max_iter = 0; break;
        case 1: o.w = FES_NAN; break;
        case 2: o.w = 1.25; break;
        case 3: o.w_end = -1.5; break;
        case 4: o.c1 = -0.5; break;
        case 5: o.c2 = FES_INF; break;
        case 6: o.c1 = 0; o.c2 = 0; break;
        case 7: o.v_max_frac = -0.1; break;
        case 8: o.v_max_frac = FES_NAN; break;
        case 9: o.v_init_frac = FES_INF; break;
        case 10: o.v_init_frac = -1; break;
        case 11: o.boundary = (fes_pso_boundary)7; break;
        case 12: o.ftol_rel = -1e-3; break;
        case 13: o.ftol_abs = FES_NAN; break;
        case 14: o.f_stop = FES_NAN; break;
        case 15: o.n_threads = (size_t)INT_MAX + 1; break;
        case 16: o.c1 = FES_NAN; break;
        case 17: o.w_end = FES_INF; break;
        case 18: o.boundary = (fes_pso_boundary)-1; break;
        }
        assert_int_equal(fes_pso_set(p, sphere, &pb, lb, ub, &o), FES_EINVAL);
    }
    fes_pso_options o;
    fes_pso_options_init(&o);
    o.w = -1.0; /* the edges of the accepted ranges */
    o.w_end = 1.0;
    o.c1 = 0.0;
    o.f_stop = FES_INF;
    assert_int_equal(fes_pso_set(p, sphere, &pb, lb, ub, &o), FES_OK);
    assert_int_equal(fes_pso_iterate(p), FES_OK); /* f <= +Inf holds at once */
    fes_pso_free(p);
}

/* ---- bad cost functions ---- */

static void cost_abort_surfaces_as_ebadfunc(void **state)
{
    (void)state;
    const double lb[2] = {-3, -3}, ub[2] = {3, 3};
    problem pb = {.dim = 2, .abort_at = 25}; /* 3rd iteration of 10 */
    fes_pso *p = fes_pso_alloc(10, 2);
    assert_non_null(p);
    assert_int_equal(fes_pso_set(p, sphere, &pb, lb, ub, NULL), FES_OK);
    assert_int_equal(fes_pso_iterate(p), FES_CONTINUE);
    assert_int_equal(fes_pso_iterate(p), FES_CONTINUE);
    double x2[2], f2;
    fes_pso_get_best(p, x2, &f2);
    assert_int_equal(fes_pso_iterate(p), FES_EBADFUNC);
    assert_int_equal(fes_pso_get_iter(p), 2);
    assert_int_equal(fes_pso_get_evals(p), 30);
    double x3[2], f3;
    assert_int_equal(fes_pso_get_best(p, x3, &f3), FES_OK);
    assert_memory_equal(x2, x3, sizeof x2); /* aborted values discarded */
    assert_memory_equal(&f2, &f3, sizeof f2);
    assert_int_equal(fes_pso_iterate(p), FES_EBADFUNC); /* sticky */
    assert_int_equal(pb.calls, 30);

    /* reset clears it; multi reports it */
    pb.calls = 0;
    assert_int_equal(fes_pso_reset(p, 4), FES_OK);
    assert_int_equal(fes_pso_run(p), FES_EBADFUNC);
    double xr[4], fr[2];
    pb.calls = 0;
    assert_int_equal(fes_pso_multi(p, 2, 1, xr, fr, NULL, NULL), FES_EBADFUNC);
    fes_pso_free(p);
}

static void nonfinite_values_count_as_worst(void **state)
{
    (void)state;
    const double lb[2] = {-3, -3}, ub[2] = {3, 3};
    problem pb = {.dim = 2};
    double x[2], f;
    assert_int_equal(solve(holey_sphere, &pb, 10, lb, ub, x, &f), FES_MAXITER);
    assert_true(isfinite(f));
    assert_true(x[0] >= 0.5); /* at the edge of the NaN region */
    fes_assert_abs(x[0], 0.5, 1e-3);
    fes_assert_abs(x[1], 0.0, 1e-3);

    /* nothing finite at all: the run still completes, f = +Inf */
    pb.calls = 0;
    assert_int_equal(solve(always_nan, &pb, 10, lb, ub, x, &f), FES_MAXITER);
    assert_true(isinf(f) && f > 0);
    assert_memory_equal(x, pb.first_x, sizeof x); /* particle 0's start */
    assert_int_equal(pb.calls, 1000);
}

/* All values equal: particle 0 is the global best and keeps its start. */
static void ties_go_to_the_lowest_index(void **state)
{
    (void)state;
    const double lb[3] = {-3, -2, -1}, ub[3] = {3, 2, 1};
    problem pb = {.dim = 3};
    double x[3], f;
    assert_int_equal(solve(constant, &pb, 7, lb, ub, x, &f), FES_MAXITER);
    assert_memory_equal(x, pb.first_x, sizeof x);
    fes_assert_rel(f, 2.385, 0);
}

/* ---- memory ---- */

static void allocation_failures_unwind_cleanly(void **state)
{
    (void)state;
    size_t live = fes_alloc_live();
    size_t k = 1;
    fes_pso *p = NULL;
    for (; k < 20; k++) {
        fes_alloc_fail_at(k);
        p = fes_pso_alloc(9, 4);
        fes_alloc_fail_at(0);
        if (p)
            break;
        assert_int_equal(fes_alloc_live(), live);
    }
    assert_non_null(p);
    assert_true(k > 1); /* at least one failure was provoked */

    problem a = {.dim = 4}, b = {.dim = 4};
    void *one[1] = {&a}, *two[2] = {&a, &b};
    assert_int_equal(fes_pso_set_thread_contexts(p, one, 1), FES_OK);
    fes_alloc_fail_at(1);
    assert_int_equal(fes_pso_set_thread_contexts(p, two, 2), FES_ENOMEM);
    fes_alloc_fail_at(0);

    /* the old context array is still in use */
    const double lb[4] = {-1, -1, -1, -1}, ub[4] = {1, 1, 1, 1};
    assert_int_equal(fes_pso_set(p, sphere, &b, lb, ub, NULL), FES_OK);
    fes_pso_iterate(p);
    assert_int_equal(a.calls, 9);
    assert_int_equal(b.calls, 0);
    fes_pso_free(p);
    assert_int_equal(fes_alloc_live(), live);
}

static void iterate_allocates_nothing(void **state)
{
    (void)state;
    const double lb[3] = {-1, -1, -1}, ub[3] = {1, 2, 3};
    problem ctxs[2] = {{.dim = 3}, {.dim = 3}};
    void *ptrs[2] = {&ctxs[0], &ctxs[1]};
    fes_pso *p = fes_pso_alloc(8, 3);
    assert_non_null(p);
    assert_int_equal(fes_pso_set_thread_contexts(p, ptrs, 2), FES_OK);
    for (size_t t = 1; t <= 2 && t <= threads_allowed(); t++) {
        fes_pso_options o;
        fes_pso_options_init(&o);
        o.n_threads = t;
        o.boundary = FES_PSO_BOUNDARY_RANDOM;
        o.max_iter = 50;
        assert_int_equal(fes_pso_set(p, rastrigin, &ctxs[0], lb, ub, &o), FES_OK);
        size_t before = fes_alloc_count();
        while (fes_pso_iterate(p) == FES_CONTINUE)
            continue;
        double xr[6], fr[2];
        fes_pso_reset(p, 5);
        fes_pso_multi(p, 2, 8, xr, fr, NULL, NULL);
        assert_int_equal(fes_alloc_count(), before);
    }
    fes_pso_free(p);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(bad_bounds_are_rejected),
        cmocka_unit_test(zero_sizes_are_rejected_by_set),
        cmocka_unit_test(bad_options_are_rejected),
        cmocka_unit_test(cost_abort_surfaces_as_ebadfunc),
        cmocka_unit_test(nonfinite_values_count_as_worst),
        cmocka_unit_test(ties_go_to_the_lowest_index),
        cmocka_unit_test(allocation_failures_unwind_cleanly),
        cmocka_unit_test(iterate_allocates_nothing),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
