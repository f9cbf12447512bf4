/*
 * test_identify_notes.c - what a fit's flags mean for its numbers
 * (fes/identify.h): no meaningful standard error on a bound, R0 = Km + 1.04
 * against R0's own bounds, and the envelope of the published values.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/identify.h"
#include "test_util.h"

static void se_note_only_at_a_bound(void **state)
{
    (void)state;
    fes_fit_result r;
    memset(&r, 0, sizeof r);
    r.nfree = 2;
    r.which[0] = FES_IP_A;
    r.which[1] = FES_IP_KM;
    r.flags[0] = FES_FIT_LARGE_SE;
    r.flags[1] = FES_FIT_AT_BOUND | FES_FIT_CORRELATED;
    assert_null(fes_fit_se_note(&r, 0));
    assert_non_null(fes_fit_se_note(&r, 1));
    assert_non_null(strstr(fes_fit_se_note(&r, 1), "not meaningful"));
    assert_null(fes_fit_se_note(&r, 2)); /* not a free value */
    assert_null(fes_fit_se_note(NULL, 0));
}

static void r0_tied_to_km_against_its_bounds(void **state)
{
    (void)state;
    fes_fit_result r;
    memset(&r, 0, sizeof r);
    fes_params_preset("paper", &r.params);
    r.nfree = 1;
    r.which[0] = FES_IP_KM;
    double lb = 0, ub = 0;
    assert_int_equal(fes_fit_r0_out_of_bounds(&r, &lb, &ub), 0); /* 1.6031 */
    fes_assert_abs(lb, 1, 0);
    fes_assert_abs(ub, 5, 0);
    r.params.Km = 5;
    r.params.R0 = 6.04; /* Km at its bound, R0 = Km + 1.04 */
    assert_int_equal(fes_fit_r0_out_of_bounds(&r, NULL, NULL), 1);
    r.which[1] = FES_IP_R0; /* fitted: within its bounds by construction */
    r.nfree = 2;
    assert_int_equal(fes_fit_r0_out_of_bounds(&r, NULL, NULL), 0);
}

static void published_envelope(void **state)
{
    (void)state;
    double lo, hi;
    /* Km: ding2003 0.103, Table 2 0.5631 */
    assert_int_equal(fes_iparam_published_range(FES_P_KM, &lo, &hi), FES_OK);
    fes_assert_rel(lo, 0.103 / 3, 1e-12);
    fes_assert_rel(hi, 0.5631 * 3, 1e-12);
    /* R0: ding2003 1.143 / 3 is below the model's floor of 1 */
    assert_int_equal(fes_iparam_published_range(FES_P_R0, &lo, &hi), FES_OK);
    fes_assert_abs(lo, 1, 0);
    /* tau2: 102.2 and 124.4 */
    assert_int_equal(fes_iparam_published_range(FES_P_TAU2, &lo, &hi), FES_OK);
    fes_assert_rel(lo, 102.2 / 3, 1e-12);
    fes_assert_rel(hi, 124.4 * 3, 1e-12);
    lo = hi = -1;
    assert_int_equal(fes_iparam_published_range(FES_IP_ALPHA_A, &lo, &hi), FES_EINVAL);
    assert_int_equal(fes_iparam_published_range(-1, &lo, &hi), FES_EINVAL);
    fes_assert_abs(lo, -1, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(se_note_only_at_a_bound),
        cmocka_unit_test(r0_tied_to_km_against_its_bounds),
        cmocka_unit_test(published_envelope),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
