/*
 * test_model.c - presets, validation messages, recruitment inverse.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/model.h"
#include "test_util.h"

static void paper_preset_is_table2(void **state)
{
    (void)state;
    fes_params p;
    assert_int_equal(fes_params_preset("paper", &p), FES_OK);
    fes_assert_rel(p.A, 1.755, 0);
    fes_assert_rel(p.tau1_ms, 68.32, 0);
    fes_assert_rel(p.tau2_ms, 102.2, 0);
    fes_assert_rel(p.Km, 0.5631, 0);
    fes_assert_rel(p.R0, 0.5631 + 1.04, 1e-15);
    fes_assert_rel(p.tau_c_ms, 20.0, 0);
    assert_false(p.has_fatigue);
    assert_false(p.has_recruitment);
}

static void ding2003_presets(void **state)
{
    (void)state;
    fes_params p;
    assert_int_equal(fes_params_preset("ding2003", &p), FES_OK);
    fes_assert_rel(p.A, 3.009, 0);
    fes_assert_rel(p.R0, 1.143, 0);
    assert_int_equal(fes_params_preset("ding2003-fatigue", &p), FES_OK);
    assert_true(p.has_fatigue);
    fes_assert_rel(p.fatigue.alpha_A, -4.0e-7, 0);
    fes_assert_rel(p.fatigue.tau_fat_ms, 127000, 0);
    assert_int_equal(fes_params_preset("hmed2018", &p), FES_OK);
    assert_true(p.has_recruitment);
    fes_assert_rel(p.recruitment.Is_ma, 63.1, 0);
    assert_int_equal(fes_params_preset("banana", &p), FES_EINVAL);
    assert_int_equal(fes_params_preset(NULL, &p), FES_EINVAL);
}

static void validation_names_the_parameter(void **state)
{
    (void)state;
    fes_params p;
    fes_error err;
    fes_params_preset("paper", &p);
    assert_int_equal(fes_params_validate(&p, &err), FES_OK);

    p.tau1_ms = -5.25;
    assert_int_equal(fes_params_validate(&p, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "tau1"));
    assert_non_null(strstr(err.msg, "-5.25"));

    fes_params_preset("paper", &p);
    p.R0 = 0.5;
    assert_int_equal(fes_params_validate(&p, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "R0"));

    fes_params_preset("paper", &p);
    p.tau2_ms = 0.0; /* allowed */
    assert_int_equal(fes_params_validate(&p, &err), FES_OK);
    p.A = NAN;
    assert_int_equal(fes_params_validate(&p, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "finite"));

    fes_params_preset("ding2003-fatigue", &p);
    p.fatigue.tau_fat_ms = 0;
    assert_int_equal(fes_params_validate(&p, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "tau_fat"));

    fes_params_preset("hmed2018", &p);
    p.recruitment.bs_per_ma = -1;
    assert_int_equal(fes_params_validate(&p, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "bs"));
    /* A NULL error struct is accepted. */
    assert_int_equal(fes_params_validate(&p, NULL), FES_EINVAL);
}

static void names_round_trip(void **state)
{
    (void)state;
    fes_params p;
    memset(&p, 0, sizeof p);
    for (int i = 0; i < FES_P_COUNT; i++) {
        assert_int_equal(fes_param_index(fes_param_names[i]), i);
        fes_params_set(&p, i, 1.5 + i);
        fes_assert_rel(fes_params_get(&p, i), 1.5 + i, 0);
    }
    assert_int_equal(fes_param_index("tau1_ms"), FES_P_TAU1);
    assert_int_equal(fes_param_index("nope"), -1);
}

static void recruitment_inverse(void **state)
{
    (void)state;
    fes_recruitment r;
    fes_recruitment_default(&r);
    /* lambda(I) = 0 near 17 mA for the typical curve. */
    double i0 = fes_recruit_current(&r, 0.0);
    fes_assert_abs(i0, 63.1 + atanh(-0.833) / 0.026, 1e-12);
    assert_true(i0 > 16.9 && i0 < 17.1);
    assert_true(fes_recruit_lambda(&r, 10.0) == 0.0);
    for (double I = 20; I < 200; I += 7.3) {
        double l = fes_recruit_lambda(&r, I);
        fes_assert_rel(fes_recruit_current(&r, l), I, 1e-9);
    }
    assert_true(isinf(fes_recruit_current(&r, r.ar * (r.cr + 1.0))));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(paper_preset_is_table2),
        cmocka_unit_test(ding2003_presets),
        cmocka_unit_test(validation_names_the_parameter),
        cmocka_unit_test(names_round_trip),
        cmocka_unit_test(recruitment_inverse),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
