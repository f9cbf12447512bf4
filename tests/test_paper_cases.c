/*
 * test_paper_cases.c - the experiments of `fes paper` in the library
 * (src/paper_cases.c, src/paper_jobs.c): the setup a manifest gives, the
 * reach and the references drawn from it, the cases' loop options, the two
 * controllers side by side, and the jobs taken in order once their needs
 * are done, none started after a failure.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fes/paper.h"
#include "fes/ref.h"
#include "test_util.h"

static void the_setup_follows_the_manifest(void **state)
{
    (void)state;
    fes_manifest m;
    memset(&m, 0, sizeof m);
    m.period_ms = 20;
    m.i_ident_ma = 50;
    m.i_max_ma = 130;
    m.has_truth = 1;
    fes_paper_setup su;
    fes_paper_setup_init(&su, &m); /* a known subject: the paper's scenarios */
    assert_string_equal(su.refs_from, "paper");
    assert_int_equal(su.n_scen, 3);
    assert_int_equal(su.n_runs, 4);
    assert_string_equal(su.scen_ref[2], "150@1000");
    assert_string_equal(su.run_name[3], "staircase");
    assert_string_equal(su.run_ref[3], FES_PAPER_STAIRCASE);
    assert_true(su.staircase_max_n == 180 && su.staircase_ms == 3000 && !su.user);
    char r0[] = "10@500", r1[] = "12@300", r2[] = "5@200,9@200";
    m.has_truth = 0;
    m.n_refs = 3;
    m.refs[0] = r0;
    m.refs[1] = r1;
    m.refs[2] = r2;
    m.ref_max_n[2] = 9;
    m.ref_ms[2] = 400;
    m.period_ms = 32;
    fes_paper_setup_init(&su, &m); /* a user's, with refs */
    assert_true(su.user && !su.refs_from_data && su.period_ms == 32);
    assert_string_equal(su.refs_from, "manifest");
    assert_int_equal(su.n_scen, 2);
    assert_string_equal(su.run_name[1], "ref2");
    assert_string_equal(su.staircase, "5@200,9@200");
    assert_true(su.staircase_max_n == 9 && su.staircase_ms == 400);
    m.n_refs = 0;
    fes_paper_setup_init(&su, &m); /* a user's without: after the fit */
    assert_true(su.refs_from_data && su.n_scen == 0);
}

static void references_are_drawn_within_reach(void **state)
{
    (void)state;
    fes_params p;
    assert_int_equal(fes_params_preset("paper", &p), FES_OK);
    fes_manifest m;
    memset(&m, 0, sizeof m);
    m.period_ms = 20;
    m.i_ident_ma = 50;
    m.i_max_ma = 130;
    fes_paper_setup su;
    fes_paper_setup_init(&su, &m);
    fes_error err;
    assert_int_equal(fes_paper_reach(&su, &p, &err), FES_OK);
    /* the paper's muscle at 2.6 x 50 mA holds well above the staircase */
    assert_true(su.reach_n > 180 && su.reach_n < 1000);
    assert_int_equal(su.n_scen, 3);
    for (size_t i = 0; i < 3; i++) {
        double frac = i == 0 ? 1.0 / 3 : i == 1 ? 0.5 : 2.0 / 3;
        fes_assert_rel(su.scen_max_n[i], su.reach_n * frac, 0.05);
        char want[64];
        snprintf(want, sizeof want, "%.4g@1000", su.scen_max_n[i]);
        assert_string_equal(su.scen_ref[i], want);
        /* two significant digits */
        double e = pow(10, floor(log10(su.scen_max_n[i])) - 1);
        assert_true(fabs(su.scen_max_n[i] / e - round(su.scen_max_n[i] / e)) < 1e-9);
    }
    assert_string_equal(su.run_name[0], "ref1");
    assert_true(su.staircase_max_n == su.scen_max_n[2] && su.staircase_ms == 3000);
    /* the paper's loop is unbounded; the default's alpha from the limit */
    fes_control_options o;
    fes_paper_case_options(&fes_paper_cases[FES_PAPER_CASE_PAPER_T30], &su, &p, &o);
    assert_true(o.period_ms == 30 && o.pid.alpha_max == 1e9);
    fes_paper_case_options(&fes_paper_cases[FES_PAPER_CASE_DEFAULT_TRAPEZOID], &su, &p, &o);
    fes_assert_rel(o.pid.alpha_max, 2.6, 1e-12);
    assert_int_equal(o.pid.integral, FES_PID_I_TRAPEZOID);
    assert_true(o.period_ms == 20);
    fes_assert_rel(fes_paper_pct(105, 100), 5, 1e-12);
    assert_true(fes_paper_near_bound(0.0005, 0, 1) && fes_paper_near_bound(0.9995, 0, 1));
    assert_false(fes_paper_near_bound(0.5, 0, 1));
}

static void two_controllers_go_in_step(void **state)
{
    (void)state;
    fes_params p;
    assert_int_equal(fes_params_preset("paper", &p), FES_OK);
    fes_ref *ref = fes_ref_alloc();
    fes_error err;
    assert_int_equal(fes_ref_parse(ref, "80@300", NULL, NULL, &err), FES_OK);
    fes_control *c[2] = {fes_control_alloc(), fes_control_alloc()};
    fes_control_options o;
    fes_control_options_init(&o);
    for (int k = 0; k < 2; k++) {
        o.gains.Kp = k == 0 ? 0.05 : 0.02;
        assert_int_equal(fes_control_set(c[k], &p, ref, &o, &err), FES_OK);
    }
    fes_control_event a, b;
    size_t pulses = 0, samples = 0;
    int rc;
    while ((rc = fes_paper_pair_next(c[0], c[1], &a, &b, &err)) == FES_CONTINUE) {
        assert_int_equal(a.kind, b.kind);
        if (a.kind == FES_CONTROL_EVENT_PULSE)
            pulses++;
        else
            samples++;
    }
    assert_int_equal(rc, FES_OK);
    assert_int_equal(pulses, 15); /* 0, 20, ..., 280 ms */
    assert_true(samples >= 300);
    /* another period: out of step */
    o.period_ms = 30;
    assert_int_equal(fes_control_set(c[1], &p, ref, &o, &err), FES_OK);
    o.period_ms = 20;
    assert_int_equal(fes_control_set(c[0], &p, ref, &o, &err), FES_OK);
    while ((rc = fes_paper_pair_next(c[0], c[1], &a, &b, &err)) == FES_CONTINUE)
        ;
    assert_int_equal(rc, FES_EINVAL);
    assert_non_null(strstr(err.msg, "out of step"));
    fes_control_free(c[0]);
    fes_control_free(c[1]);
    fes_ref_free(ref);
}

/* A job log: the order the jobs started and ended in, and a job to fail. */
typedef struct log_ctx {
    int started[FES_PAPER_N_JOBS], ended[FES_PAPER_N_JOBS];
    int done_at_start[FES_PAPER_N_JOBS][FES_PAPER_N_JOBS];
    int n_started, n_ended;
    int fail; /* the job that returns 7, or -1 */
} log_ctx;

static int log_job(void *ctx, int j)
{
    log_ctx *L = ctx;
#ifdef _OPENMP
#pragma omp critical(test_jobs)
#endif
    {
        L->started[j] = ++L->n_started;
        for (int d = 0; d < FES_PAPER_N_JOBS; d++)
            L->done_at_start[j][d] = L->ended[d] != 0;
    }
#ifdef _OPENMP
#pragma omp critical(test_jobs)
#endif
    L->ended[j] = ++L->n_ended;
    return j == L->fail ? 7 : 0;
}

static void jobs_wait_for_what_they_need(void **state)
{
    (void)state;
    log_ctx L;
    memset(&L, 0, sizeof L);
    L.fail = -1;
    int rc[FES_PAPER_N_JOBS];
    assert_int_equal(fes_paper_jobs_run(log_job, &L, rc), 0);
    assert_int_equal(L.n_started, FES_PAPER_N_JOBS);
    for (int j = 0; j < FES_PAPER_N_JOBS; j++)
        assert_int_equal(rc[j], 0);
    const int *done = L.done_at_start[FES_PAPER_JOB_FIT_OUTPUTS];
    assert_true(done[FES_PAPER_JOB_FIT_DEFAULT4] && done[FES_PAPER_JOB_FIT_PAPER4] &&
                done[FES_PAPER_JOB_FIT_DEFAULT5]);
    for (int c = 0; c < FES_PAPER_N_CASES; c++)
        assert_true(L.done_at_start[FES_PAPER_JOB_CASE + c][FES_PAPER_JOB_FIT_DEFAULT4]);
    /* the default 4-free fit starts first: everything else waits on it or
     * comes after it in the order */
    assert_int_equal(L.started[FES_PAPER_JOB_FIT_DEFAULT4], 1);
    /* a failure: nothing waiting starts, its code is returned */
    memset(&L, 0, sizeof L);
    L.fail = FES_PAPER_JOB_FIT_DEFAULT4;
    assert_int_equal(fes_paper_jobs_run(log_job, &L, rc), 7);
    assert_int_equal(rc[FES_PAPER_JOB_FIT_DEFAULT4], 7);
    for (int c = 0; c < FES_PAPER_N_CASES; c++)
        assert_int_equal(L.started[FES_PAPER_JOB_CASE + c], 0);
    assert_int_equal(L.started[FES_PAPER_JOB_FIT_OUTPUTS], 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(the_setup_follows_the_manifest),
        cmocka_unit_test(references_are_drawn_within_reach),
        cmocka_unit_test(two_controllers_go_in_step),
        cmocka_unit_test(jobs_wait_for_what_they_need),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
