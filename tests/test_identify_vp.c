/*
 * test_identify_vp.c - variable projection in identification: the force is
 * linear in A with fatigue off (for every model structure the projection
 * is used on), the closed-form A (and offset) is the least-squares one
 * within its bounds and its G is the plain objective's at that point, and
 * it applies only where it should.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/identify.h"
#include "fes/noise.h"
#include "fes/sim.h"
#include "fes_internal.h"
#include "identify_internal.h"
#include "test_util.h"

#define NMAX 3001

static double T[NMAX], F[NMAX], F1[NMAX], F3[NMAX];

static fes_train *train_of(const char *spec)
{
    fes_train *tr = fes_train_alloc();
    assert_int_equal(fes_train_parse(tr, spec, NULL, NULL, NULL), FES_OK);
    return tr;
}

/* F(t; 3 A) = 3 F(t; A) to rounding, for each structure without fatigue. */
static void force_is_linear_in_a(void **state)
{
    (void)state;
    static const struct {
        const char *preset, *spec;
    } cases[] = {{"paper", "cft80:1000,rest:500,cft30:1000,rest:499"},
                 {"ding2003", "cft20:700,rest:300,dft25:1000,rest:500"},
                 {"hmed2018", "cft30:1500,rest:500"},
                 {"ding2007", "cft30:700:w180,cft30:700:w450,rest:500"}};
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        fes_params p;
        assert_int_equal(fes_params_preset(cases[c].preset, &p), FES_OK);
        assert_false(p.has_fatigue);
        fes_train *tr = train_of(cases[c].spec);
        size_t n = (size_t)tr->end_ms + 1;
        for (size_t k = 0; k < n; k++)
            T[k] = (double)k;
        p.A = 1.0;
        assert_int_equal(fes_sim_eval(&p, tr, 0, T, n, F1, NULL, NULL), FES_OK);
        p.A = 3.0;
        assert_int_equal(fes_sim_eval(&p, tr, 0, T, n, F3, NULL, NULL), FES_OK);
        double peak = 0;
        for (size_t k = 0; k < n; k++)
            peak = fmax(peak, F3[k]);
        assert_true(peak > 10.0);
        for (size_t k = 0; k < n; k++)
            if (!(fabs(F3[k] - 3.0 * F1[k]) <= 1e-12 * peak))
                fail_msg("%s at %zu ms: %.17g against 3 x %.17g", cases[c].preset, k, F3[k],
                         F1[k]);
        fes_train_free(tr);
    }
}

/* A recording of the paper preset on the 3 s protocol, 2 N noise, offset. */
static fes_ident *paper_problem(fes_train **tr, double offset)
{
    fes_params truth;
    fes_params_preset("paper", &truth);
    *tr = train_of("cft80:1000,rest:500,cft30:1000,rest:500");
    for (size_t k = 0; k < NMAX; k++)
        T[k] = (double)k;
    assert_int_equal(fes_sim_eval(&truth, *tr, 0, T, NMAX, F, NULL, NULL), FES_OK);
    fes_noise *nz = fes_noise_alloc(5, 2.0);
    for (size_t k = 0; k < NMAX; k++)
        F[k] += fes_noise_draw(nz) + offset;
    fes_noise_free(nz);
    fes_ident *id = fes_ident_alloc();
    assert_int_equal(fes_ident_add_record(id, "a", *tr, T, F, NMAX, NULL), FES_OK);
    /* a second recording: the sums run over every sample of both */
    assert_int_equal(fes_ident_add_record(id, "b", *tr, T, F, 2000, NULL), FES_OK);
    return id;
}

static double cost(fes_ident_ws *ws, const double *x)
{
    double g;
    assert_int_equal(fes_ident_cost(x, ws, &g), 0);
    assert_true(isfinite(g));
    return g;
}

/* The projected G is G at the returned point, and no step of A (or of the
 * offset) that stays in the bounds lowers it. */
static void check_projection(fes_ident *id, const double *x0, int a_at, int c_at)
{
    fes_ident_vp vp;
    assert_true(fes_ident_projectable(id, &vp));
    const size_t p = fes_ident_nfree(id);
    double lb[FES_IP_COUNT], ub[FES_IP_COUNT];
    fes_ident_bounds(id, lb, ub);
    fes_ident_ws *ws = fes_ident_ws_alloc(id);
    assert_non_null(ws);
    double x[FES_IP_COUNT];
    memcpy(x, x0, p * sizeof *x);
    double gp;
    assert_int_equal(fes_ident_cost_projected(x, ws, &vp, &gp), 0);
    for (size_t k = 0; k < p; k++)
        if (k != vp.ka && k != vp.kc)
            assert_true(x[k] == x0[k]);
    double g = cost(ws, x);
    fes_assert_rel(gp, g, 1e-9);
    /* on a bound exactly when asked */
    assert_int_equal(x[vp.ka] == lb[vp.ka] || x[vp.ka] == ub[vp.ka], a_at);
    if (vp.kc < p)
        assert_int_equal(x[vp.kc] == lb[vp.kc] || x[vp.kc] == ub[vp.kc], c_at);
    for (int d = -1; d <= 1; d += 2)
        for (size_t j = 0; j < p; j++) {
            if (j != vp.ka && j != vp.kc)
                continue;
            double y[FES_IP_COUNT];
            memcpy(y, x, sizeof y);
            /* small: a best A 0.1 % off is caught */
            y[j] += d * 1e-5 * (fabs(y[j]) + 1.0);
            if (y[j] < lb[j] || y[j] > ub[j])
                continue;
            if (!(cost(ws, y) >= g))
                fail_msg("a step of value %zu lowers G from %.12g", j, g);
        }
    fes_ident_ws_free(ws);
}

static void projected_a_is_the_best_within_bounds(void **state)
{
    (void)state;
    fes_train *tr;
    fes_ident *id = paper_problem(&tr, 0.0);
    /* A, tau1, tau2, Km: off the optimum, so the best A is not the truth's */
    const double x0[4] = {7.0, 60.0, 110.0, 0.5};
    check_projection(id, x0, 0, 0);
    /* a bound that holds the best A off: clipped */
    assert_int_equal(fes_ident_set_bounds(id, FES_IP_A, 0.05, 1.0, NULL), FES_OK);
    check_projection(id, x0, 1, 0);
    fes_ident_free(id);
    fes_train_free(tr);
}

static void projected_a_and_offset(void **state)
{
    (void)state;
    fes_train *tr;
    fes_ident *id = paper_problem(&tr, -3.25);
    static const int which[] = {FES_IP_A, FES_IP_TAU1, FES_IP_OFFSET, FES_IP_TAU2, FES_IP_KM};
    assert_int_equal(fes_ident_set_free(id, which, 5, NULL), FES_OK);
    const double x0[5] = {7.0, 60.0, 50.0, 110.0, 0.5};
    check_projection(id, x0, 0, 0);
    /* the offset held at its bound: the best A for that offset */
    assert_int_equal(fes_ident_set_bounds(id, FES_IP_OFFSET, -1.0, 1.0, NULL), FES_OK);
    check_projection(id, x0, 0, 1);
    /* both at bounds */
    assert_int_equal(fes_ident_set_bounds(id, FES_IP_A, 0.05, 1.0, NULL), FES_OK);
    check_projection(id, x0, 1, 1);
    fes_ident_free(id);
    fes_train_free(tr);
}

static void projection_applies_only_where_linear(void **state)
{
    (void)state;
    fes_train *tr;
    fes_ident *id = paper_problem(&tr, 0.0);
    fes_ident_vp vp;
    assert_true(fes_ident_projectable(id, &vp));
    assert_int_equal(vp.ka, 0);
    assert_int_equal(vp.kc, 4);
    /* A held: nothing linear to project */
    static const int no_a[] = {FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM};
    assert_int_equal(fes_ident_set_free(id, no_a, 3, NULL), FES_OK);
    assert_false(fes_ident_projectable(id, &vp));
    /* only linear values free: nothing left for the swarm */
    static const int lin[] = {FES_IP_A, FES_IP_OFFSET};
    assert_int_equal(fes_ident_set_free(id, lin, 2, NULL), FES_OK);
    assert_false(fes_ident_projectable(id, &vp));
    /* fatigue: A changes with the force */
    static const int four[] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM};
    assert_int_equal(fes_ident_set_free(id, four, 4, NULL), FES_OK);
    fes_params p;
    fes_params_preset("ding2003-fatigue", &p);
    assert_int_equal(fes_ident_set_model(id, &p, NULL), FES_OK);
    assert_false(fes_ident_projectable(id, &vp));
    fes_ident_free(id);
    fes_train_free(tr);
}

/* The paper's method keeps its literal swarm over every parameter: the
 * option is off, and setting it does nothing without LM. */
static void paper_method_does_not_project(void **state)
{
    (void)state;
    fes_fit_options o;
    fes_fit_options_init(&o);
    assert_int_equal(o.project, 1);
    fes_fit_options_paper(&o);
    assert_int_equal(o.project, 0);
    fes_train *tr;
    fes_ident *id = paper_problem(&tr, 0.0);
    o.runs = 2;
    o.iters = 10;
    o.n_threads = 1;
    fes_fit_result a, b;
    assert_int_equal(fes_fit(id, &o, &a, NULL), FES_OK);
    o.project = 1;
    assert_int_equal(fes_fit(id, &o, &b, NULL), FES_OK);
    assert_memory_equal(a.x, b.x, sizeof a.x);
    assert_int_equal(a.evals, o.runs * o.swarm * o.iters);
    assert_int_equal(b.evals, a.evals);
    fes_fit_result_release(&a);
    fes_fit_result_release(&b);
    fes_ident_free(id);
    fes_train_free(tr);
}

/* A projected swarm stops once it stalls, and the fit lands where the full
 * budget, with or without the projection, does. */
static void a_stalled_swarm_hands_over_to_lm(void **state)
{
    (void)state;
    fes_train *tr;
    fes_ident *id = paper_problem(&tr, 0.0);
    fes_fit_options o;
    fes_fit_options_init(&o);
    assert_int_equal(o.stall, FES_FIT_STALL_DEFAULT);
    o.n_threads = 1;
    o.runs = 3;
    fes_fit_result a, full, plain;
    assert_int_equal(fes_fit(id, &o, &a, NULL), FES_OK);
    o.stall = 0;
    assert_int_equal(fes_fit(id, &o, &full, NULL), FES_OK);
    o.project = 0;
    assert_int_equal(fes_fit(id, &o, &plain, NULL), FES_OK);
    /* the full budget: every iteration, and one more simulation for the best's A */
    for (size_t r = 0; r < full.nruns; r++)
        assert_true(full.runs[r].evals > o.swarm * o.iters + 1);
    size_t stalled = 0;
    for (size_t r = 0; r < a.nruns; r++)
        stalled += a.runs[r].evals < o.swarm * o.iters;
    assert_true(stalled > 0);
    assert_true(a.evals < full.evals);
    fes_assert_rel(a.G, plain.G, 1e-9);
    fes_assert_rel(full.G, plain.G, 1e-9);
    for (size_t k = 0; k < 4; k++) {
        fes_assert_rel(a.x[k], plain.x[k], 1e-5);
        fes_assert_rel(full.x[k], plain.x[k], 1e-5);
    }
    fes_fit_result_release(&a);
    fes_fit_result_release(&full);
    fes_fit_result_release(&plain);
    fes_ident_free(id);
    fes_train_free(tr);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(force_is_linear_in_a),
        cmocka_unit_test(projected_a_is_the_best_within_bounds),
        cmocka_unit_test(projected_a_and_offset),
        cmocka_unit_test(projection_applies_only_where_linear),
        cmocka_unit_test(paper_method_does_not_project),
        cmocka_unit_test(a_stalled_swarm_hands_over_to_lm),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
