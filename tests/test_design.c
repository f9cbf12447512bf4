/*
 * test_design.c - the D-optimal search against an exhaustive one on a small
 * budget, its limits, and the train time of a SPEC.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fes/design.h"
#include "fes_internal.h"
#include "test_util.h"

static void train_time_of_specs(void **state)
{
    (void)state;
    fes_error err;
    double ms;
    assert_int_equal(fes_spec_train_ms("cft80:1000,rest:500,cft30:1000,rest:500", NULL, NULL, &ms,
                                       &err),
                     FES_OK);
    fes_assert_abs(ms, 2500.0, 1e-9);
    fes_spec_train_ms("rest:300,vft25:400,rest:500", NULL, NULL, &ms, &err);
    fes_assert_abs(ms, 400.0, 1e-9);
    fes_spec_train_ms("rest:300", NULL, NULL, &ms, &err);
    fes_assert_abs(ms, 0.0, 0.0);
    assert_int_equal(fes_spec_train_ms("cft0:100", NULL, NULL, &ms, &err), FES_EINVAL);
}

static double d_of(const fes_fim_setup *s, const char *const *specs, size_t n)
{
    double M[FES_IP_COUNT * FES_IP_COUNT];
    fes_error err;
    if (fes_design_specs_info(s, specs, n, NULL, NULL, M, NULL, NULL, NULL, &err) < 0)
        fail_msg("%s", err.msg);
    fes_fim_stats st;
    fes_fim_stats_compute(s, M, 2.0, &st, &err);
    return st.d_criterion;
}

/* Budget 400 ms, no faster than 30 ms: every single train (intervals every
 * 5 ms, durations every 50 ms) and every pair of 200 ms trains (intervals
 * every 2 ms), with and without a doublet. The search's plan must be at
 * least as good as the best of them, less 0.01 (it steps by 1 ms). */
static void search_matches_an_exhaustive_one(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    const int w4[] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM};
    fes_fim_setup s;
    fes_error err;
    assert_int_equal(fes_fim_setup_init(&s, &p, w4, 4, 0, 0.0, &err), FES_OK);
    double best = -INFINITY;
    char a[64];
    for (int db = 0; db < 2; db++)
        for (int ipi = 30; ipi <= 100; ipi += 5)
            for (int dur = 200; dur <= 400; dur += 50) {
                snprintf(a, sizeof a, "%s%d:%d,rest:500", db ? "vft" : "cft", ipi, dur);
                const char *one[1] = {a};
                double d = d_of(&s, one, 1);
                best = d > best ? d : best;
            }
    /* pairs: the information of each 200 ms train once, then sums */
    enum { NC = 72 };
    static double Mc[NC][16];
    size_t nc = 0;
    for (int db = 0; db < 2; db++)
        for (int ipi = 30; ipi <= 100; ipi += 2) {
            snprintf(a, sizeof a, "%s%d:200,rest:500", db ? "vft" : "cft", ipi);
            const char *one[1] = {a};
            assert_int_equal(
                fes_design_specs_info(&s, one, 1, NULL, NULL, Mc[nc], NULL, NULL, NULL, &err),
                FES_OK);
            nc++;
        }
    assert_int_equal(nc, NC);
    for (size_t i = 0; i < nc; i++)
        for (size_t j = i; j < nc; j++) {
            double M[16];
            for (int k = 0; k < 16; k++)
                M[k] = Mc[i][k] + Mc[j][k];
            fes_fim_stats st;
            fes_fim_stats_compute(&s, M, 2.0, &st, &err);
            best = st.d_criterion > best ? st.d_criterion : best;
        }
    fes_design_options o;
    fes_design_options_init(&o);
    o.budget_ms = 400;
    o.ipi_min_ms = 30;
    fes_design_result r;
    assert_int_equal(fes_design_run(&s, &o, NULL, &r, &err), FES_OK);
    assert_true(r.train_ms <= 400 + 1e-9);
    if (r.stats.d_criterion < best - 0.01)
        fail_msg("the search's D %.5f, the exhaustive one's %.5f", r.stats.d_criterion, best);
    /* the plan's information is that of its SPECs */
    const char *specs[FES_DESIGN_MAX_TRAINS];
    for (size_t i = 0; i < r.ntrains; i++)
        specs[i] = r.train[i].spec;
    fes_assert_rel(d_of(&s, specs, r.ntrains), r.stats.d_criterion, 1e-12);
    fes_design_result_release(&r);
}

static void limits_hold(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    const int w4[] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM};
    fes_fim_setup s;
    fes_error err;
    fes_fim_setup_init(&s, &p, w4, 4, 0, 0.0, &err);
    fes_design_options o;
    fes_design_options_init(&o);
    o.budget_ms = 1000;
    o.ipi_min_ms = 40;
    o.doublets = 0;
    o.force_max_n = 60;
    o.refine = 0;
    fes_design_result r;
    assert_int_equal(fes_design_run(&s, &o, NULL, &r, &err), FES_OK);
    assert_true(r.ntrains > 0 && r.train_ms <= 1000 + 1e-9);
    for (size_t i = 0; i < r.ntrains; i++) {
        assert_false(r.train[i].doublet);
        assert_true(r.train[i].ipi_ms >= 40 && r.train[i].peak_n <= 60);
        assert_non_null(strstr(r.train[i].spec, "cft"));
    }
    fes_design_result_release(&r);
    o.force_max_n = 0.1;
    assert_int_equal(fes_design_run(&s, &o, NULL, &r, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "no candidate train"));
    o.force_max_n = INFINITY;
    o.budget_ms = 100;
    assert_int_equal(fes_design_run(&s, &o, NULL, &r, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "budget 100 ms"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(train_time_of_specs),
        cmocka_unit_test(search_matches_an_exhaustive_one),
        cmocka_unit_test(limits_hold),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
