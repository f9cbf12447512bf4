/*
 * test_train.c - builders, the SPEC grammar and its error messages.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/train.h"
#include "fes_internal.h"
#include "test_util.h"

static fes_train *parse_ok(const char *spec)
{
    fes_train *tr = fes_train_alloc();
    fes_error err;
    if (fes_train_parse(tr, spec, NULL, NULL, &err) != FES_OK)
        fail_msg("%s: %s", spec, err.msg);
    return tr;
}

static void cft30_for_1000ms_has_34_pulses(void **state)
{
    (void)state;
    fes_train *tr = parse_ok("cft30:1000");
    assert_int_equal(tr->n, 34);
    fes_assert_abs(tr->t_ms[0], 0, 0);
    fes_assert_abs(tr->t_ms[33], 990, 0);
    fes_assert_abs(tr->end_ms, 1000, 0);
    for (size_t i = 0; i < tr->n; i++)
        fes_assert_abs(tr->alpha[i], 1.0, 0);
    assert_null(tr->current_ma);
    fes_train_free(tr);
}

static void paper_protocol_layout(void **state)
{
    (void)state;
    fes_train *tr = parse_ok("cft80:1000,rest:500,cft30:1000,rest:500");
    /* cft80: 0..960 (13 pulses); cft30 from 1500: 1500..2490 (34 pulses). */
    assert_int_equal(tr->n, 13 + 34);
    fes_assert_abs(tr->t_ms[12], 960, 0);
    fes_assert_abs(tr->t_ms[13], 1500, 0);
    fes_assert_abs(tr->t_ms[46], 2490, 0);
    fes_assert_abs(tr->end_ms, 3000, 0);
    fes_train_free(tr);
}

static void fractional_periods_and_offsets(void **state)
{
    (void)state;
    fes_train *tr = parse_ok("cft33.3:1000");
    assert_int_equal(tr->n, 31); /* 30 * 33.3 = 999 < 1000 */
    fes_assert_abs(tr->t_ms[30], 999.0, 1e-9);
    fes_train_free(tr);
    /* An offset equal to D up to rounding is not kept. */
    tr = parse_ok("cft0.1:1");
    assert_int_equal(tr->n, 10);
    fes_train_free(tr);
    tr = parse_ok("cft20:1000");
    assert_int_equal(tr->n, 50);
    fes_train_free(tr);
}

static void vft_and_dft(void **state)
{
    (void)state;
    fes_train *tr = parse_ok("vft30:100");
    /* 0, 5, 35, 65, 95 */
    assert_int_equal(tr->n, 5);
    fes_assert_abs(tr->t_ms[1], 5, 0);
    fes_assert_abs(tr->t_ms[4], 95, 0);
    fes_train_free(tr);
    tr = parse_ok("dft40:100");
    /* 0,5, 40,45, 80,85 */
    assert_int_equal(tr->n, 6);
    fes_assert_abs(tr->t_ms[3], 45, 0);
    fes_assert_abs(tr->t_ms[5], 85, 0);
    fes_train_free(tr);
    tr = parse_ok("rest:100,dft40:83");
    /* 100,105, 140,145, 180 (185 is beyond 83 ms) */
    assert_int_equal(tr->n, 5);
    fes_assert_abs(tr->t_ms[4], 180, 0);
    fes_assert_abs(tr->end_ms, 183, 0);
    fes_train_free(tr);
}

static void bad_specs_name_the_segment(void **state)
{
    (void)state;
    static const struct {
        const char *spec;
        const char *needle;
    } cases[] = {
        {"cft0:1000", "period"},       {"cft30:-5", "duration"},
        {"cft30", "expected"},         {"banana", "expected"},
        {"cft30:1e999", "finite"},     {"cft1e999:10", "finite"},
        {"cft30:100,", "empty"},       {",cft30:100", "empty"},
        {"cft30:100,,rest:5", "empty"}, {"cftabc:100", "period"},
        {"cft30:nan", "finite"},       {"cft30:inf", "finite"},
        {"rest:0", "duration"},        {"dft5:100", "doublet"},
        {"cft30:2e8", "limit"},        {"cft1e-7:1e7", "pulses"},
        {"file:x.csv", "not allowed"}, {"CFT30:100", "expected"},
        {"cft 30:100", "period"},      {"", "empty"},
        {"cft30:0x10", "finite"},      {"rest:1e8,rest:1", "limit"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        fes_train *tr = fes_train_alloc();
        fes_error err;
        fes_error_clear(&err);
        int rc = fes_train_parse(tr, cases[i].spec, NULL, NULL, &err);
        if (rc >= 0)
            fail_msg("'%s' was accepted", cases[i].spec);
        if (!strstr(err.msg, cases[i].needle))
            fail_msg("'%s': message '%s' lacks '%s'", cases[i].spec, err.msg, cases[i].needle);
        /* a failed parse leaves an empty train */
        assert_int_equal(tr->n, 0);
        fes_train_free(tr);
    }
}

static int load_fixed(const char *path, fes_train *dst, void *ctx, fes_error *err)
{
    const double *t = ctx;
    (void)path;
    for (int i = 0; i < 3; i++) {
        int rc = fes_train_add_pulse(dst, t[i], 0.5 + i, FES_NAN, err);
        if (rc < 0)
            return rc;
    }
    return FES_OK;
}

static void file_segments_use_absolute_times(void **state)
{
    (void)state;
    double t[3] = {1000.0, 1020.5, 1041.0};
    fes_train *tr = fes_train_alloc();
    fes_error err;
    assert_int_equal(fes_train_parse(tr, "cft30:1000,file:p.csv,rest:100", load_fixed, t, &err),
                     FES_OK);
    assert_int_equal(tr->n, 34 + 3);
    fes_assert_abs(tr->t_ms[34], 1000.0, 0);
    fes_assert_abs(tr->alpha[36], 2.5, 0);
    fes_assert_abs(tr->end_ms, 1141.0, 0); /* file ends at its last pulse */
    fes_train_free(tr);
    /* Pulses earlier than the end of the previous segment are refused. */
    double early[3] = {500.0, 600.0, 700.0};
    tr = fes_train_alloc();
    assert_true(fes_train_parse(tr, "cft30:1000,file:p.csv", load_fixed, early, &err) < 0);
    assert_non_null(strstr(err.msg, "before the end"));
    fes_train_free(tr);
}

static void add_pulse_checks_values(void **state)
{
    (void)state;
    fes_train *tr = fes_train_alloc();
    fes_error err;
    assert_int_equal(fes_train_add_pulse(tr, 10, 1, FES_NAN, &err), FES_OK);
    assert_int_equal(fes_train_add_pulse(tr, 10, 1, FES_NAN, &err), FES_EINVAL);
    assert_int_equal(fes_train_add_pulse(tr, 5, 1, FES_NAN, &err), FES_EINVAL);
    assert_int_equal(fes_train_add_pulse(tr, 20, -1, FES_NAN, &err), FES_EINVAL);
    assert_int_equal(fes_train_add_pulse(tr, 20, FES_NAN, FES_NAN, &err), FES_EINVAL);
    assert_int_equal(fes_train_add_pulse(tr, 20, 1, -3, &err), FES_EINVAL);
    assert_int_equal(fes_train_add_pulse(tr, -1, 1, FES_NAN, &err), FES_EINVAL);
    assert_int_equal(fes_train_add_pulse(tr, 20, 1, 40, &err), FES_OK);
    assert_non_null(tr->current_ma);
    assert_true(isnan(tr->current_ma[0]));
    fes_assert_abs(tr->current_ma[1], 40, 0);
    assert_int_equal(fes_train_set_end(tr, 15, &err), FES_EINVAL);
    assert_int_equal(fes_train_set_end(tr, 25, &err), FES_OK);
    fes_train_free(tr);
    fes_train_free(NULL);
}

static void out_of_memory_is_clean(void **state)
{
    (void)state;
    size_t live = fes_alloc_live();
    int failures = 0;
    for (size_t k = 1; k < 40; k++) {
        fes_alloc_fail_at(k);
        fes_train *tr = fes_train_alloc();
        int rc = tr ? fes_train_parse(tr, "cft1:500,rest:10,cft2:300", NULL, NULL, NULL)
                    : FES_ENOMEM;
        fes_alloc_fail_at(0);
        if (rc == FES_ENOMEM)
            failures++;
        else
            assert_int_equal(rc, FES_OK);
        fes_train_free(tr);
        assert_int_equal(fes_alloc_live(), live);
    }
    assert_true(failures >= 3);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(cft30_for_1000ms_has_34_pulses),
        cmocka_unit_test(paper_protocol_layout),
        cmocka_unit_test(fractional_periods_and_offsets),
        cmocka_unit_test(vft_and_dft),
        cmocka_unit_test(bad_specs_name_the_segment),
        cmocka_unit_test(file_segments_use_absolute_times),
        cmocka_unit_test(add_pulse_checks_values),
        cmocka_unit_test(out_of_memory_is_clean),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
