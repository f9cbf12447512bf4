/*
 * test_train_lazy.c - a lazy train (fes_train_lazy) plays exactly the
 * pulses fes_train_parse builds from the same SPEC: the cursor's pulses,
 * every sample of fes_run, bit for bit, and the same errors; on trains with
 * rests, widths (:wUS), every kind of periodic segment and pulse files.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/sim.h"
#include "fes/train.h"
#include "fes_internal.h"
#include "test_util.h"

/* A pulse file from ctx: "T0:STEP:N:KIND", N pulses from T0 every STEP ms,
 * KIND a (alphas), c (currents), w (widths) or p (plain). */
static int load_gen(const char *path, fes_train *dst, void *ctx, fes_error *err)
{
    (void)ctx;
    double t0, step;
    int n;
    char kind;
    if (sscanf(path, "%lf:%lf:%d:%c", &t0, &step, &n, &kind) != 4)
        return fes_error_set(err, FES_FAIL(FES_EPARSE), path, 1, "bad test file name");
    for (int i = 0; i < n; i++) {
        double t = t0 + step * i;
        double a = kind == 'a' ? 0.2 + 0.05 * i : 1.0;
        double c = kind == 'c' ? 20.0 + i : FES_NAN;
        double w = kind == 'w' ? 100.0 + 10.0 * i : FES_NAN;
        int rc = fes_train_add_pulse_w(dst, t, a, c, w, err);
        if (rc < 0)
            return rc;
    }
    return FES_OK;
}

static int same_bits(double a, double b) { return memcmp(&a, &b, sizeof a) == 0; }

/* Parse spec both ways; both succeed or both fail with the same message.
 * Returns 1 when both succeeded. */
static int parse_both(const char *spec, fes_train *tr, fes_train_lazy *lz)
{
    fes_error e1, e2;
    fes_error_clear(&e1);
    fes_error_clear(&e2);
    int r1 = fes_train_parse(tr, spec, load_gen, NULL, &e1);
    int r2 = fes_train_lazy_parse(lz, spec, load_gen, NULL, &e2);
    if ((r1 < 0) != (r2 < 0))
        fail_msg("%s: array %d (%s), lazy %d (%s)", spec, r1, e1.msg, r2, e2.msg);
    if (r1 < 0) {
        if (strcmp(e1.msg, e2.msg) != 0 || r1 != r2)
            fail_msg("%s: array '%s', lazy '%s'", spec, e1.msg, e2.msg);
        assert_int_equal(lz->n, 0);
        assert_int_equal(lz->nparts, 0);
        return 0;
    }
    return 1;
}

/* The cursor walks the array's pulses, bit for bit. */
static void same_pulses(const char *spec, const fes_train *tr, const fes_train_lazy *lz)
{
    assert_int_equal(lz->n, tr->n);
    if (!same_bits(fes_train_lazy_end(lz), tr->end_ms))
        fail_msg("%s: end %.17g vs %.17g", spec, fes_train_lazy_end(lz), tr->end_ms);
    if (tr->n && !same_bits(lz->last_ms, tr->t_ms[tr->n - 1]))
        fail_msg("%s: last %.17g vs %.17g", spec, lz->last_ms, tr->t_ms[tr->n - 1]);
    fes_train_cursor c;
    fes_train_cursor_init(&c, lz);
    for (size_t i = 0; i < tr->n; i++) {
        double cur = tr->current_ma ? tr->current_ma[i] : FES_NAN;
        if (!same_bits(c.t_ms, tr->t_ms[i]) || !same_bits(c.alpha, tr->alpha[i]) ||
            !same_bits(c.current_ma, cur) || !same_bits(c.width_us, fes_train_pulse_width(tr, i)))
            fail_msg("%s: pulse %zu: %.17g %g %g %g vs %.17g %g %g %g", spec, i, c.t_ms, c.alpha,
                     c.current_ma, c.width_us, tr->t_ms[i], tr->alpha[i], cur,
                     fes_train_pulse_width(tr, i));
        fes_train_cursor_next(&c);
    }
    assert_true(isinf(c.t_ms));
}

/* fes_run on both: the same samples, bit for bit, or the same error. */
static void same_run(const char *spec, const char *model, const fes_train *tr,
                     const fes_train_lazy *lz, double sample, double until)
{
    fes_params p;
    assert_int_equal(fes_params_preset(model, &p), FES_OK);
    fes_run a, b;
    fes_error e1, e2;
    fes_error_clear(&e1);
    fes_error_clear(&e2);
    int r1 = fes_run_init(&a, &p, tr, 0, sample, until, &e1);
    int r2 = fes_run_init_lazy(&b, &p, lz, 0, sample, until, &e2);
    if (r1 != r2 || strcmp(e1.msg, e2.msg) != 0)
        fail_msg("%s on %s: array %d '%s', lazy %d '%s'", spec, model, r1, e1.msg, r2, e2.msg);
    if (r1 < 0)
        return;
    assert_int_equal(fes_run_count(&a), fes_run_count(&b));
    fes_sample sa, sb;
    for (;;) {
        int ca = fes_run_next(&a, &sa), cb = fes_run_next(&b, &sb);
        assert_int_equal(ca, cb);
        if (ca != FES_CONTINUE)
            break;
        if (memcmp(&sa, &sb, sizeof sa) != 0)
            fail_msg("%s on %s: sample at %g ms: F %.17g vs %.17g", spec, model, sa.t_ms,
                     sa.force_n, sb.force_n);
    }
    assert_int_equal(fes_sim_pulses(&a.sim), fes_sim_pulses(&b.sim));
}

static const char *const specs[] = {
    "cft30:1000",
    "cft80:1000,rest:500,cft30:1000,rest:500",
    "cft30:600000",
    "cft33.3:1000,rest:0.7,cft0.1:1,cft20:1000",
    "vft40:1000,rest:300,dft60:1000,cft25:500",
    "vft3:20,vft7:4,dft5.5:100,dft12:17",
    "cft30:1000:w300,rest:500,vft40:600:w0,dft50:400:w250.5",
    "cft30:1000,file:1000:25:20:p,rest:200,cft40:500",
    "file:0:30:34:a,rest:500",
    "cft50:500:w200,file:600:40:10:w,rest:10,cft30:300:w150",
    "rest:100,file:150:20:15:c,rest:50,cft40:400",
    "file:0:30:3:p",
    "rest:10",
    "cft1e-3:2,rest:1",
    "cft7:99999.5,vft11:3333,rest:1e-9,dft13:777",
    "rest:0.1,dft13.7:1000,rest:0.3,vft33.3:500,dft7.1:300.3",
};

static void lazy_matches_array(void **state)
{
    (void)state;
    const char *models[] = {"paper", "ding2003-fatigue", "ding2007", "hmed2018"};
    for (size_t i = 0; i < sizeof specs / sizeof *specs; i++) {
        fes_train *tr = fes_train_alloc();
        fes_train_lazy *lz = fes_train_lazy_alloc();
        assert_non_null(tr);
        assert_non_null(lz);
        if (!parse_both(specs[i], tr, lz))
            fail_msg("%s: refused", specs[i]);
        same_pulses(specs[i], tr, lz);
        for (size_t m = 0; m < sizeof models / sizeof *models; m++) {
            /* the 10 min train sparsely, the others on a fine grid too */
            int longer = tr->end_ms > 10000;
            same_run(specs[i], models[m], tr, lz, longer ? 1000.0 : 3.0, FES_NAN);
            if (!longer)
                same_run(specs[i], models[m], tr, lz, 0.25, tr->end_ms + 50.0);
        }
        fes_train_lazy_free(lz);
        fes_train_free(tr);
    }
}

/* Errors: the same code and message, and an empty lazy train. */
static void lazy_errors_match(void **state)
{
    (void)state;
    const char *bad[] = {
        "",
        "cft0:1000",
        "cft30",
        "dft5:100",
        "rest:100:w20",
        "cft30:100:w-1",
        "cft30:100:x",
        "cft30:1e9",
        "cft1e-5:200",
        "file:0:30:5:p,file:100:10:3:p",
        "cft30:100,file:50:10:3:p",
        "file:0:30:5:p,cft30:100",
        "file:bad",
        "cft30:100,,rest:5",
    };
    for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
        fes_train *tr = fes_train_alloc();
        fes_train_lazy *lz = fes_train_lazy_alloc();
        if (parse_both(bad[i], tr, lz))
            same_pulses(bad[i], tr, lz);
        fes_train_lazy_free(lz);
        fes_train_free(tr);
    }
}

/* A lazy train that was cleared by an error can be parsed again. */
static void lazy_reuse_after_error(void **state)
{
    (void)state;
    fes_train_lazy *lz = fes_train_lazy_alloc();
    fes_error err;
    assert_true(fes_train_lazy_parse(lz, "cft30:100,banana", NULL, NULL, &err) < 0);
    assert_int_equal(lz->n, 0);
    assert_int_equal(fes_train_lazy_parse(lz, "cft30:100", NULL, NULL, &err), FES_OK);
    assert_int_equal(lz->n, 4);
    fes_assert_abs(fes_train_lazy_end(lz), 100, 0);
    fes_train_lazy_free(lz);
    fes_train_lazy_free(NULL);
}

/* Periods near the rounding of the times are refused lazily (FES_ERANGE),
 * not played wrong. */
static void lazy_refuses_sub_rounding_periods(void **state)
{
    (void)state;
    fes_train_lazy *lz = fes_train_lazy_alloc();
    fes_error err;
    int rc = fes_train_lazy_parse(lz, "rest:1e7,cft1e-9:1e-8", NULL, NULL, &err);
    assert_int_equal(rc, FES_FAIL(FES_ERANGE));
    assert_non_null(strstr(err.msg, "lazily"));
    assert_int_equal(lz->n, 0);
    fes_train_lazy_free(lz);
}

/* The 10 min train of docs/benchmarks.md costs no memory per pulse. */
static void lazy_holds_no_pulse_array(void **state)
{
    (void)state;
    fes_train_lazy *lz = fes_train_lazy_alloc();
    fes_error err;
    fes_alloc_reset();
    assert_int_equal(fes_train_lazy_parse(lz, "cft30:600000", NULL, NULL, &err), FES_OK);
    assert_int_equal(lz->n, 20000);
    assert_true(fes_alloc_count() <= 1); /* the list of parts */
    assert_null(lz->pulses->t_ms);
    fes_train_lazy_free(lz);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(lazy_matches_array),
        cmocka_unit_test(lazy_errors_match),
        cmocka_unit_test(lazy_reuse_after_error),
        cmocka_unit_test(lazy_refuses_sub_rounding_periods),
        cmocka_unit_test(lazy_holds_no_pulse_array),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
