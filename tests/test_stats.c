/*
 * test_stats.c - the summaries of fes/stats.h on numbers worked by hand:
 * an estimate against its truth and the well-determined rule at its edges,
 * a fit's summary, a robustness study's extremes, mean and sd, and the name
 * tables.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/identify.h"
#include "fes/stats.h"
#include "fes/names.h"
#include "fes/control.h"
#include "fes/study.h"
#include "test_util.h"

static void an_estimate_against_its_truth(void **state)
{
    (void)state;
    fes_estimate e;
    fes_estimate_compute(2.0, 1.5, 2.1, 0.05, 0, &e);
    fes_assert_abs(e.truth, 2.0, 0);
    fes_assert_abs(e.start, 1.5, 0);
    fes_assert_rel(e.error_pct, 5.0, 1e-12);   /* 0.1 of 2 */
    fes_assert_rel(e.error_se, 2.0, 1e-12);    /* 0.1 / 0.05 */
    fes_assert_rel(e.se_pct, 100.0 * 0.05 / 2.1, 1e-12);
    assert_true(e.well_determined);
    /* signs: an estimate below a negative truth */
    fes_estimate_compute(-6e-7, -4e-7, -6.6e-7, 3e-8, 0, &e);
    fes_assert_rel(e.error_pct, -10.0, 1e-9);
    fes_assert_rel(e.error_se, -2.0, 1e-9);
    fes_assert_rel(e.se_pct, 100.0 * 3e-8 / 6.6e-7, 1e-12);
    /* the rule's edges: a standard error of 10 % of the value is poor, just
     * under it good; any flag is poor */
    fes_estimate_compute(1.0, 1.0, 1.0, 0.1, 0, &e);
    assert_false(e.well_determined);
    fes_estimate_compute(1.0, 1.0, 1.0, 0.0999, 0, &e);
    assert_true(e.well_determined);
    fes_estimate_compute(1.0, 1.0, 1.0, 0.001, FES_FIT_CORRELATED, &e);
    assert_false(e.well_determined);
    assert_int_equal(e.flags, FES_FIT_CORRELATED);
}

static void a_fits_summary(void **state)
{
    (void)state;
    fes_estimate e[3];
    fes_estimate_compute(1.0, 1.0, 1.02, 0.01, 0, &e[0]);   /* 2 %, 2 se, good */
    fes_estimate_compute(1.0, 1.0, 0.95, 0.01, 0, &e[1]);   /* -5 %, -5 se, good */
    fes_estimate_compute(1.0, 1.0, 1.5, 0.4, 0, &e[2]);     /* 50 %, 1.25 se, poor */
    fes_estimates_summary s;
    fes_estimates_summarise(e, 3, &s);
    assert_int_equal(s.n_well, 2);
    fes_assert_rel(s.worst_error_pct, 5.0, 1e-9);  /* not the poor one's 50 % */
    fes_assert_rel(s.worst_error_se, 5.0, 1e-9);
    fes_estimates_summarise(e, 0, &s);
    assert_int_equal(s.n_well, 0);
    fes_assert_abs(s.worst_error_pct, 0, 0);
}

static void a_robustness_studys_extremes(void **state)
{
    (void)state;
    fes_robust_result r[4];
    memset(r, 0, sizeof r);
    const double mse[4] = {10, 4, 25, 12}, os[4] = {1, 7, 3, 2}, imax[4] = {90, 130, 120, 100};
    const size_t uns[4] = {0, 1, 3, 0};
    for (int i = 0; i < 4; i++) {
        r[i].mse = mse[i];
        r[i].overshoot_pct = os[i];
        r[i].current_max_ma = imax[i];
        r[i].n_unsettled = uns[i];
    }
    fes_robust_summary s;
    fes_robust_summarise(r, 4, &s);
    fes_assert_abs(s.mse_lo, 4, 0);
    fes_assert_abs(s.mse_hi, 25, 0);
    assert_int_equal(s.i_worst, 2);
    fes_assert_abs(s.overshoot_max_pct, 7, 0);
    fes_assert_abs(s.current_max_ma, 130, 0);
    assert_int_equal(s.n_unsettled_cases, 2);
}

static void mean_sd_and_differences(void **state)
{
    (void)state;
    const double x[8] = {1, -1, 2, -1, 3, -1, 4, -1};
    double m, sd;
    fes_mean_sd(x, 4, 2, &m, &sd); /* 1, 2, 3, 4 */
    fes_assert_rel(m, 2.5, 1e-15);
    fes_assert_rel(sd, sqrt(5.0 / 3.0), 1e-15);
    fes_mean_sd(x, 1, 1, &m, &sd);
    fes_assert_abs(m, 1, 0);
    assert_true(isnan(sd));
    const double a[3] = {1, 2, 3}, b[3] = {1.5, 2, 0};
    fes_assert_abs(fes_max_abs_diff(a, b, 3), 3, 0);
    fes_assert_abs(fes_max_abs_diff(a, b, 2), 0.5, 0);
    fes_assert_abs(fes_max_abs_diff(a, b, 0), 0, 0);
}

static void name_tables(void **state)
{
    (void)state;
    assert_string_equal(fes_fit_flag_names[0], "at_bound");
    assert_string_equal(fes_fit_flag_names[1], "large_se");
    assert_string_equal(fes_fit_flag_names[2], "correlated");
    assert_string_equal(fes_fit_flag_names[3], "undetermined");
    /* the loop's choices: one table each, names both ways */
    int v = -1;
    assert_int_equal(fes_actuate_parse("width", &v), FES_OK);
    assert_int_equal(v, FES_ACTUATE_WIDTH);
    assert_string_equal(fes_actuate_name(FES_ACTUATE_CURRENT), "current");
    assert_true(fes_actuate_parse("Width", &v) < 0);
    assert_int_equal(fes_control_law_parse("nmpc", &v), FES_OK);
    assert_int_equal(v, FES_CONTROL_LAW_NMPC);
    assert_string_equal(fes_control_law_name(FES_CONTROL_LAW_PID), "pid");
    assert_null(fes_control_law_name(2));
    assert_int_equal(1 << 2, FES_FIT_CORRELATED); /* bit b is the name b */
    assert_string_equal(fes_robust_kind_name(FES_ROBUST_NOMINAL), "nominal");
    assert_string_equal(fes_robust_kind_name(FES_ROBUST_CORNER), "corner");
    assert_string_equal(fes_robust_kind_name(FES_ROBUST_DELAY), "delay");
    assert_string_equal(fes_robust_kind_name((fes_robust_kind)17), "?");
}

/* Nearest rank in integers: at n = 100 the 99th percentile is the 99th
 * value (ceil(0.99 * 100) in floating point is 100); the median of an
 * even count is the mean of the middle two. */
static void percentiles_by_nearest_rank(void **state)
{
    (void)state;
    double v[100];
    for (size_t i = 0; i < 100; i++)
        v[i] = (double)(100 - i); /* 100 .. 1 */
    fes_sort(v, 100);
    assert_true(v[0] == 1.0 && v[99] == 100.0);
    assert_true(fes_percentile_sorted(v, 100, 99) == 99.0);
    assert_true(fes_percentile_sorted(v, 100, 50) == 50.0);
    assert_true(fes_percentile_sorted(v, 100, 100) == 100.0);
    assert_true(fes_median_sorted(v, 100) == 50.5);
    assert_true(fes_median_sorted(v, 99) == 50.0);
    assert_true(fes_percentile_sorted(v, 1, 99) == 1.0);
    assert_true(isnan(fes_percentile_sorted(v, 0, 99)));
    assert_true(isnan(fes_median_sorted(v, 0)));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(an_estimate_against_its_truth),
        cmocka_unit_test(a_fits_summary),
        cmocka_unit_test(a_robustness_studys_extremes),
        cmocka_unit_test(mean_sd_and_differences),
        cmocka_unit_test(name_tables),
        cmocka_unit_test(percentiles_by_nearest_rank),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
