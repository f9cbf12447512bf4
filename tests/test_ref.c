/*
 * test_ref.c - reference profiles (fes/ref.h): the grammar and its errors,
 * right-continuous steps, file knots with line numbers, and the cursor
 * evaluation against the binary search.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fes/io.h"
#include "fes/ref.h"
#include "fes_internal.h"
#include "test_util.h"

/* A parsed REF (the test fails on a parse error). */
static fes_ref *parsed(const char *spec)
{
    fes_ref *r = fes_ref_alloc();
    assert_non_null(r);
    assert_int_equal(fes_ref_parse(r, spec, NULL, NULL, NULL), FES_OK);
    return r;
}

/* ---- reference profiles ---- */

static void staircase_is_right_continuous(void **state)
{
    (void)state;
    fes_ref *r = parsed("80@1000,130@1000,180@1000");
    fes_assert_abs(r->end_ms, 3000, 0);
    fes_assert_abs(fes_ref_eval(r, -5), 80, 0);
    fes_assert_abs(fes_ref_eval(r, 0), 80, 0);
    fes_assert_abs(fes_ref_eval(r, 999.999), 80, 0);
    fes_assert_abs(fes_ref_eval(r, 1000), 130, 0); /* the new value holds at the step */
    fes_assert_abs(fes_ref_eval(r, 1999.5), 130, 0);
    fes_assert_abs(fes_ref_eval(r, 2000), 180, 0);
    fes_assert_abs(fes_ref_eval(r, 3000), 180, 0);
    fes_assert_abs(fes_ref_eval(r, 1e6), 180, 0);
    fes_assert_rel(fes_ref_mean(r), 130, 1e-15);
    fes_ref_free(r);
    r = parsed("12.5@33.25,0@1e3");
    fes_assert_abs(r->end_ms, 1033.25, 1e-12);
    fes_assert_abs(fes_ref_eval(r, 33.25), 0, 0);
    fes_assert_abs(fes_ref_eval(r, 33.2), 12.5, 0);
    fes_ref_free(r);
}

static void reference_errors_name_the_piece(void **state)
{
    (void)state;
    static const struct {
        const char *spec, *msg;
    } bad[] = {
        {"", "empty reference"},
        {"80", "piece 1 '80': expected V@D"},
        {"80@", "piece 1 '80@': duration is not a finite number"},
        {"@100", "piece 1 '@100': force is not a finite number"},
        {"abc@100", "force is not a finite number"},
        {"-5@100", "piece 1 '-5@100': reference -5 N: must be finite and >= 0"},
        {"80@0", "duration 0 ms: must be finite and > 0"},
        {"80@-3", "duration -3 ms"},
        {"nan@100", "force is not a finite number"},
        {"80@inf", "duration is not a finite number"},
        {"80@1e999", "duration is not a finite number"},
        {"80@100,", "piece 2 '': empty piece"},
        {",80@100", "piece 1 '': empty piece"},
        {"80@100,,90@100", "piece 2 '': empty piece"},
        {"80@100, 90@100", "piece 2 ' 90@100': force is not a finite number"},
        {"80@6e7,90@6e7", "piece 2 '90@6e7': reference would last 120000000 ms"},
        {"file:x.csv", "file references are not allowed here"},
        {"80@100,file:x.csv", "piece 2 'file:x.csv': a file reference must be the whole"},
        {"80@100x", "duration is not a finite number"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        fes_ref *r = fes_ref_alloc();
        fes_error err;
        fes_error_clear(&err);
        int rc = fes_ref_parse(r, bad[i].spec, NULL, NULL, &err);
        if (rc >= 0)
            fail_msg("'%s' was accepted", bad[i].spec);
        if (!strstr(err.msg, bad[i].msg))
            fail_msg("'%s': message '%s' lacks '%s'", bad[i].spec, err.msg, bad[i].msg);
        assert_int_equal(r->n, 0); /* cleared */
        assert_int_equal(err.code, rc);
        fes_ref_free(r);
    }
}

/* A loader that hands in fixed knots (ctx: a NULL-terminated list of
 * "t,v" texts), as a file reader would. */
static int fake_loader(const char *path, fes_ref *dst, void *ctx, fes_error *err)
{
    assert_string_equal(path, "knots");
    for (const char *const *k = ctx; *k; k++) {
        double t = strtod(*k, NULL), v = strtod(strchr(*k, ',') + 1, NULL);
        int rc = fes_ref_add_knot(dst, t, v, err);
        if (rc < 0)
            return rc;
    }
    return FES_OK;
}

static void file_references_interpolate_linearly(void **state)
{
    (void)state;
    const char *ramp[] = {"10,20", "110,120", "110,60", "210,60", NULL};
    fes_ref *r = fes_ref_alloc();
    assert_int_equal(fes_ref_parse(r, "file:knots", fake_loader, (void *)ramp, NULL), FES_OK);
    fes_assert_abs(r->end_ms, 210, 0);
    fes_assert_abs(fes_ref_eval(r, 0), 20, 0); /* the first value holds from 0 */
    fes_assert_abs(fes_ref_eval(r, 10), 20, 0);
    fes_assert_abs(fes_ref_eval(r, 35), 45, 1e-12);
    fes_assert_abs(fes_ref_eval(r, 109.5), 119.5, 1e-12);
    fes_assert_abs(fes_ref_eval(r, 110), 60, 0); /* a step: the second row holds */
    fes_assert_abs(fes_ref_eval(r, 300), 60, 0);
    /* mean: 10 ms at 20, a ramp 20 -> 120 over 100 ms, 100 ms at 60 */
    fes_assert_rel(fes_ref_mean(r), (200.0 + 7000.0 + 6000.0) / 210.0, 1e-14);
    fes_ref_free(r);

    const char *three[] = {"0,1", "5,1", "5,2", "5,3", NULL};
    const char *back[] = {"0,1", "5,1", "4,2", NULL};
    const char *neg[] = {"0,1", "5,-1", NULL};
    const char *only0[] = {"0,5", NULL};
    const char *const *bad[] = {three, back, neg, only0};
    const char *msg[] = {"appears three times", "before the previous one", "must be finite and >= 0",
                         "must last more than 0 ms"};
    for (int i = 0; i < 4; i++) {
        fes_error err;
        r = fes_ref_alloc();
        assert_true(fes_ref_parse(r, "file:knots", fake_loader, (void *)bad[i], &err) < 0);
        if (!strstr(err.msg, msg[i]))
            fail_msg("case %d: '%s' lacks '%s'", i, err.msg, msg[i]);
        assert_int_equal(r->n, 0);
        fes_ref_free(r);
    }
}

static void reference_files_are_read_with_line_numbers(void **state)
{
    (void)state;
    fes_ref *r = fes_ref_alloc();
    fes_error err;
    const char *ok = fes_scratch_file("ref.csv", "t_ms,ref_n\n0,0\n500,100\n1000,100\n");
    char spec[4200];
    snprintf(spec, sizeof spec, "file:%s", ok);
    assert_int_equal(fes_ref_from_spec(r, spec, "--ref", &err), FES_OK);
    fes_assert_abs(fes_ref_eval(r, 250), 50, 1e-12);
    fes_assert_abs(r->end_ms, 1000, 0);
    fes_ref_free(r);

    r = fes_ref_alloc();
    const char *bare = fes_scratch_file("bare.csv", "0;10\n100;10\n");
    snprintf(spec, sizeof spec, "file:%s", bare);
    assert_int_equal(fes_ref_from_spec(r, spec, "--ref", &err), FES_OK);
    fes_assert_abs(fes_ref_eval(r, 50), 10, 0);
    fes_ref_free(r);

    const char *bad = fes_scratch_file("bad.csv", "t_ms,ref_n\n0,0\n500,100\n400,100\n");
    snprintf(spec, sizeof spec, "file:%s", bad);
    r = fes_ref_alloc();
    assert_int_equal(fes_ref_from_spec(r, spec, "--ref", &err), FES_EPARSE);
    assert_int_equal(err.line, 4);
    assert_string_equal(err.source, bad);
    assert_non_null(strstr(err.msg, "before the previous one"));
    fes_ref_free(r);

    const char *cols = fes_scratch_file("cols.csv", "time,force\n0,0\n5,1\n");
    snprintf(spec, sizeof spec, "file:%s", cols);
    r = fes_ref_alloc();
    assert_int_equal(fes_ref_from_spec(r, spec, "--ref", &err), FES_EPARSE);
    assert_non_null(strstr(err.msg, "no column 't_ms'"));
    fes_ref_free(r);

    r = fes_ref_alloc();
    assert_int_equal(fes_ref_from_spec(r, "80@100,90", "--ref", &err), FES_EPARSE);
    assert_string_equal(err.source, "--ref");
    fes_ref_free(r);
}

/* ---- the loop ---- */

/* The cursor walk gives fes_ref_eval's value bit for bit, on steps and
 * ramps, also when time goes back (it starts again). */
static void cursor_evaluation_is_the_binary_search(void **state)
{
    (void)state;
    fes_ref *r = fes_ref_alloc();
    assert_non_null(r);
    const double kt[] = {0, 10, 10, 35.5, 60, 60, 200};
    const double kv[] = {5, 25, 40, 12.25, 90, 3, 3};
    for (size_t i = 0; i < sizeof kt / sizeof kt[0]; i++)
        assert_int_equal(fes_ref_add_knot(r, kt[i], kv[i], NULL), FES_OK);
    size_t cur = 0;
    for (double t = -3.0; t <= 230.0; t += 0.25) {
        double a = fes_ref_eval(r, t), b = fes_ref_eval_at(r, &cur, t);
        assert_memory_equal(&a, &b, sizeof a);
    }
    assert_true(cur == r->n - 1);
    double back = fes_ref_eval_at(r, &cur, 10.0); /* back in time */
    assert_true(back == 40.0);
    assert_true(fes_ref_eval_at(r, &cur, 35.5) == 12.25);
    fes_ref_free(r);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(staircase_is_right_continuous),
        cmocka_unit_test(reference_errors_name_the_piece),
        cmocka_unit_test(file_references_interpolate_linearly),
        cmocka_unit_test(reference_files_are_read_with_line_numbers),
        cmocka_unit_test(cursor_evaluation_is_the_binary_search),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
