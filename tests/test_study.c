/*
 * test_study.c - beyond the paper: the hold test on traces with known
 * answers; strategies held on plants with and without fatigue; the
 * robustness cases; sessions burst by burst; the fatigue and recruitment
 * models over long sessions against GSL's rk8pd at 1e-12
 * (tests/ref_ding.c); fatigue
 * identification on synthetic fatiguing sessions (the staged fit recovers a
 * subject unlike the start values; the standard errors say which fatigue
 * rates a recording determines).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fes/identify.h"
#include "fes/sim.h"
#include "fes/study.h"
#include "fes/study_protocol.h"
#include "fes/subject.h"
#include "fes_internal.h"
#include "ref_ding.h"
#include "test_util.h"

/* n_on bursts of 1 s CFT30, each followed by 1 s of rest (the study's
 * protocol). */
static fes_train *on_off_train(size_t n_on)
{
    fes_train *tr = fes_train_alloc();
    assert_non_null(tr);
    assert_int_equal(fes_protocol_on_off(tr, n_on, 1.0, NULL), FES_OK);
    return tr;
}

/* ====================================================================== */
/* The hold test                                                          */
/* ====================================================================== */

static double ring[100000];

static void hold_start(fes_hold *h, double target)
{
    fes_hold_options o;
    fes_hold_options_init(&o);
    o.target_n = target;
    assert_int_equal(fes_hold_window_len(&o), 1000);
    assert_int_equal(fes_hold_init(h, &o, ring, 1000, NULL), FES_OK);
}

/* 0 N until 500 ms, 100 N until 10 s, then down by 0.01 N/ms: the 1 s mean
 * reaches 95 N at 1449 ms ((t - 499) / 10 >= 95) and falls below it at
 * 11000 ms (100 - (t - 10499.5) / 100 < 95 first for t = 11000). */
static double known_trace(size_t j)
{
    double t = (double)j;
    if (t < 500)
        return 0.0;
    if (t < 10000)
        return 100.0;
    double f = 100.0 - 0.01 * (t - 10000.0);
    return f > 0 ? f : 0.0;
}

static void hold_time_of_a_known_trace(void **state)
{
    (void)state;
    fes_hold h;
    hold_start(&h, 100.0);
    for (size_t j = 0; j <= 30000; j++) {
        double m = fes_hold_push(&h, known_trace(j));
        if (j < 999)
            assert_true(isnan(m));
        if (j == 10999)
            fes_assert_abs(m, 95.005, 1e-9);
        if (j == 11000)
            fes_assert_abs(m, 94.995, 1e-9);
    }
    fes_hold_result r;
    fes_hold_get(&h, &r);
    assert_true(r.t_enter_ms == 1449.0);
    assert_true(r.t_fail_ms == 11000.0);
    assert_true(r.held_ms == 11000.0 - 1449.0);
    assert_false(r.held_to_end);
    assert_true(r.in_band_ms == 11000.0 - 1449.0);
    assert_true(r.end_ms == 30000.0);
    assert_int_equal(r.n_samples, 30001);
}

static void hold_edges_reentry_and_never(void **state)
{
    (void)state;
    fes_hold h;
    fes_hold_result r;
    /* never enters: a steady 94.9 N */
    hold_start(&h, 100.0);
    for (int j = 0; j < 5000; j++)
        fes_hold_push(&h, 94.9);
    fes_hold_get(&h, &r);
    assert_true(isnan(r.t_enter_ms) && isnan(r.t_fail_ms));
    assert_true(r.held_ms == 0.0 && r.in_band_ms == 0.0 && !r.held_to_end);
    /* the band's edges are in it; held to the end is a lower bound */
    hold_start(&h, 100.0);
    for (int j = 0; j < 3000; j++)
        fes_hold_push(&h, j < 1500 ? 95.0 : 105.0);
    fes_hold_get(&h, &r);
    assert_true(r.t_enter_ms == 999.0 && isnan(r.t_fail_ms) && r.held_to_end);
    assert_true(r.held_ms == 2999.0 - 999.0);
    /* out and back in: held until the first exit, in band counts both */
    hold_start(&h, 100.0);
    for (int j = 0; j < 6000; j++)
        fes_hold_push(&h, j >= 2000 && j < 3000 ? 50.0 : 100.0);
    fes_hold_get(&h, &r);
    /* the mean leaves once 101 samples of 50 N are in it (95 - 50 x 101/1000 < 95) */
    assert_true(r.t_enter_ms == 999.0);
    assert_true(r.t_fail_ms == 2100.0);
    assert_true(r.in_band_ms > r.held_ms);
    /* no drift over ten million samples of a value with no exact binary form:
     * the mean stays what one window's sum gives */
    hold_start(&h, 0.1);
    double m = 0, m0 = 0;
    for (int j = 0; j < 10000000; j++) {
        m = fes_hold_push(&h, 0.1);
        if (j == 1999)
            m0 = m;
    }
    fes_assert_rel(m, m0, 0);
    fes_assert_rel(m, 0.1, 1e-13);
}

static void hold_rejects_bad_options(void **state)
{
    (void)state;
    fes_hold h;
    fes_hold_options o;
    fes_error err;
    fes_hold_options_init(&o);
    assert_int_equal(fes_hold_init(&h, &o, ring, 1000, &err), FES_EINVAL); /* no target */
    assert_non_null(strstr(err.msg, "target"));
    o.target_n = 100;
    o.band = 1.0;
    assert_int_equal(fes_hold_init(&h, &o, ring, 1000, &err), FES_EINVAL);
    o.band = 0.05;
    o.window_ms = 0.5;
    assert_int_equal(fes_hold_window_len(&o), 0);
    assert_int_equal(fes_hold_init(&h, &o, ring, 1000, &err), FES_EINVAL);
    o.window_ms = (double)NAN;
    assert_int_equal(fes_hold_init(&h, &o, ring, 1000, &err), FES_EINVAL);
    o.window_ms = 2000;
    assert_int_equal(fes_hold_init(&h, &o, ring, 1000, &err), FES_EINVAL); /* buffer */
    assert_non_null(strstr(err.msg, "2000"));
    o.grid_ms = 2.0;
    assert_int_equal(fes_hold_init(&h, &o, ring, 1000, &err), FES_OK);
}

/* ====================================================================== */
/* Strategies under fatigue                                               */
/* ====================================================================== */

static void paper_muscle(fes_params *p, int fatigue)
{
    fes_params_preset("paper", p);
    if (fatigue) {
        p->has_fatigue = 1;
        fes_fatigue_default(&p->fatigue);
    }
}

static void constant_amplitude_without_fatigue_holds_to_the_end(void **state)
{
    (void)state;
    fes_params p;
    paper_muscle(&p, 0);
    fes_control_options base, c;
    fes_control_options_init(&base);
    base.pulse_width_us = 500.0;
    double alpha;
    assert_int_equal(fes_strategy_constant(&p, &base, 100.0, &c, &alpha, NULL), FES_OK);
    /* its steady force at the pulse times is the target (an independent
     * open-loop simulation of the same amplitude) */
    fes_train *tr = fes_train_alloc();
    for (int k = 0; k < 200; k++)
        fes_train_add_pulse(tr, 20.0 * k, alpha, FES_NAN, NULL);
    double t = 3980.0, f;
    fes_sim_eval(&p, tr, 0, &t, 1, &f, NULL, NULL);
    fes_assert_rel(f, 100.0, 1e-7);
    fes_train_free(tr);
    fes_hold_options h;
    fes_hold_options_init(&h);
    h.target_n = 100.0;
    fes_endurance_result r;
    assert_int_equal(fes_endurance_run(&p, 30000.0, &c, &h, &r, NULL, NULL, NULL), FES_OK);
    assert_true(r.hold.held_to_end);
    assert_true(r.hold.held_ms > 28000.0);
    /* every pulse at alpha: 1500 pulses of alpha x 50 mA, 500 us each */
    assert_int_equal(r.n_pulses, 1500);
    fes_assert_rel(r.current_mean_ma, alpha * 50.0, 1e-12);
    fes_assert_rel(r.current_max_ma, alpha * 50.0, 1e-12);
    fes_assert_rel(r.charge_uc, 1500 * alpha * 50.0 * 500.0 * 1e-3, 1e-12);
    assert_true(isnan(r.t_over_ms) && r.n_over == 0);
    fes_assert_rel(r.session.alpha_min, alpha, 1e-15);
    fes_assert_rel(r.session.alpha_max, alpha, 1e-15);
}

static void fatigue_ends_a_constant_hold_and_control_lasts_longer(void **state)
{
    (void)state;
    fes_params p;
    paper_muscle(&p, 1);
    fes_control_options base, c;
    fes_control_options_init(&base);
    assert_int_equal(fes_strategy_constant(&p, &base, 100.0, &c, NULL, NULL), FES_OK);
    fes_hold_options h;
    fes_hold_options_init(&h);
    h.target_n = 100.0;
    fes_endurance_result open, pid;
    assert_int_equal(fes_endurance_run(&p, 45000.0, &c, &h, &open, NULL, NULL, NULL), FES_OK);
    assert_false(open.hold.held_to_end);
    assert_true(open.hold.t_fail_ms > 2000.0 && open.hold.t_fail_ms < 20000.0);
    /* pulses counted up to the failure, k T <= t_fail */
    assert_int_equal(open.n_pulses, (size_t)(open.hold.t_fail_ms / 20.0) + 1);
    assert_true(isnan(open.charge_uc)); /* no pulse width given */
    /* the safe PID (Table 1) compensates until even 130 mA falls short */
    assert_int_equal(fes_endurance_run(&p, 45000.0, &base, &h, &pid, NULL, NULL, NULL), FES_OK);
    assert_false(pid.hold.held_to_end);
    assert_true(pid.hold.held_ms > 3.0 * open.hold.held_ms);
    assert_true(pid.current_max_ma <= 130.0 * (1 + 1e-12));
    assert_true(pid.current_mean_ma > open.current_mean_ma);
    /* the paper's unbounded loop goes above 130 mA (first at its first pulse) */
    fes_pid_options_paper(&base.pid);
    assert_int_equal(fes_endurance_run(&p, 45000.0, &base, &h, &pid, NULL, NULL, NULL), FES_OK);
    assert_true(pid.t_over_ms == 0.0 && pid.n_over > 1);
}

static void constant_strategy_errors(void **state)
{
    (void)state;
    fes_params p;
    paper_muscle(&p, 1);
    fes_control_options base, c;
    fes_control_options_init(&base);
    fes_error err;
    /* out of reach: the fresh muscle gives about 231 N at 130 mA */
    assert_int_equal(fes_strategy_constant(&p, &base, 400.0, &c, NULL, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "reaches"));
    assert_int_equal(fes_strategy_constant(&p, &base, -1.0, &c, NULL, &err), FES_EINVAL);
    /* the hold grid must be the loop's */
    fes_hold_options h;
    fes_hold_options_init(&h);
    h.target_n = 100;
    h.grid_ms = 2;
    fes_endurance_result r;
    assert_int_equal(fes_endurance_run(&p, 1000, &base, &h, &r, NULL, NULL, &err), FES_EINVAL);
    h.grid_ms = 1;
    assert_int_equal(fes_endurance_run(&p, -5, &base, &h, &r, NULL, NULL, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "duration"));
}

static int abort_at_pulse_3(const fes_control_event *ev, double mean, void *ctx)
{
    (void)mean;
    size_t *n = ctx;
    if (ev->kind == FES_CONTROL_EVENT_PULSE && ++*n == 3)
        return -1;
    return 0;
}

static void a_callback_sees_events_and_may_abort(void **state)
{
    (void)state;
    fes_params p;
    paper_muscle(&p, 1);
    fes_control_options base;
    fes_control_options_init(&base);
    fes_hold_options h;
    fes_hold_options_init(&h);
    h.target_n = 100;
    fes_endurance_result r;
    size_t n = 0;
    fes_error err;
    assert_int_equal(fes_endurance_run(&p, 1000, &base, &h, &r, abort_at_pulse_3, &n, &err),
                     FES_EBADFUNC);
    assert_int_equal(n, 3);
    /* no leak on the way out: the allocation count is back */
    size_t live = fes_alloc_live();
    for (size_t k = 1; k <= 6; k++) {
        fes_alloc_fail_at(k);
        int rc = fes_endurance_run(&p, 1000, &base, &h, &r, NULL, NULL, NULL);
        fes_alloc_fail_at(0);
        assert_true(rc == FES_ENOMEM || rc == FES_OK);
        assert_int_equal(fes_alloc_live(), live);
    }
}

/* ====================================================================== */
/* Robustness                                                             */
/* ====================================================================== */

static void robust_cases_cover_params_corners_noise_delay(void **state)
{
    (void)state;
    fes_params p;
    paper_muscle(&p, 0);
    const double noise[3] = {1, 2, 5};
    size_t n = fes_robust_cases(&p, 0.3, noise, 3, 1, NULL, 0);
    assert_int_equal(n, 1 + 8 + 16 + 3 + 1);
    fes_robust_case cs[29];
    assert_int_equal(fes_robust_cases(&p, 0.3, noise, 3, 1, cs, 29), 29);
    assert_string_equal(cs[0].name, "nominal");
    assert_memory_equal(&cs[0].plant, &p, sizeof p);
    assert_string_equal(cs[1].name, "A -30%");
    fes_assert_rel(cs[1].plant.A, 0.7 * p.A, 1e-15);
    assert_string_equal(cs[8].name, "Km +30%");
    fes_assert_rel(cs[8].plant.Km, 1.3 * p.Km, 1e-15);
    /* R0 = Km + 1.04 stays so */
    fes_assert_rel(cs[8].plant.R0, cs[8].plant.Km + 1.04, 1e-15);
    fes_assert_rel(cs[8].plant.tau1_ms, p.tau1_ms, 0);
    assert_string_equal(cs[9].name, "A- tau1- tau2- Km-");
    assert_string_equal(cs[24].name, "A+ tau1+ tau2+ Km+");
    for (size_t i = 9; i < 25; i++) {
        assert_int_equal(cs[i].kind, FES_ROBUST_CORNER);
        for (size_t j = 9; j < i; j++)
            assert_string_not_equal(cs[i].name, cs[j].name);
        for (int k = 0; k < 4; k++)
            assert_true(cs[i].factor[k] == 0.7 || cs[i].factor[k] == 1.3);
    }
    assert_string_equal(cs[26].name, "noise 2 N");
    assert_true(cs[26].noise_sd_n == 2.0);
    assert_string_equal(cs[28].name, "delay 1 pulse");
    assert_int_equal(cs[28].delay_pulses, 1);
    /* a short buffer gets the first cases, the count is still the total */
    fes_robust_case few[2];
    assert_int_equal(fes_robust_cases(&p, 0.3, noise, 3, 1, few, 2), 29);
    assert_string_equal(few[1].name, "A -30%");
}

static void robust_run_is_the_closed_loop_and_summarises_its_steps(void **state)
{
    (void)state;
    fes_params p;
    paper_muscle(&p, 0);
    const double noise[1] = {2};
    fes_robust_case cs[27];
    fes_robust_cases(&p, 0.3, noise, 1, 1, cs, 27);
    fes_ref *ref = fes_ref_alloc();
    assert_int_equal(fes_ref_parse(ref, "80@1000,130@1000,180@1000", NULL, NULL, NULL), FES_OK);
    fes_control_options o;
    fes_control_options_init(&o);
    fes_robust_result r;
    assert_int_equal(fes_robust_run(&cs[0], ref, &o, &r, NULL, NULL, NULL), FES_OK);
    /* the same session through fes_control directly */
    fes_control *c = fes_control_alloc();
    assert_int_equal(fes_control_set(c, &p, ref, &o, NULL), FES_OK);
    assert_int_equal(fes_control_run(c), FES_OK);
    fes_control_metrics m;
    fes_control_get_metrics(c, &m);
    assert_true(r.mse == m.mse);
    double os = 0, st = 0;
    size_t unsettled = 0;
    for (size_t i = 0; i < fes_control_n_steps(c); i++) {
        fes_control_step s;
        fes_control_get_step(c, i, &s);
        os = fmax(os, s.overshoot_pct);
        if (isnan(s.settle_ms))
            unsettled++;
        else
            st = fmax(st, s.settle_ms);
    }
    assert_true(r.overshoot_pct == os);
    assert_int_equal(r.n_unsettled, unsettled);
    assert_true(unsettled ? isnan(r.settle_ms) : r.settle_ms == st);
    fes_control_free(c);
    /* A -30 %: 180 N is beyond 130 mA, that step never settles */
    assert_int_equal(fes_robust_run(&cs[1], ref, &o, &r, NULL, NULL, NULL), FES_OK);
    assert_true(r.n_unsettled >= 1 && isnan(r.settle_ms));
    assert_true(r.current_max_ma <= 130.0 * (1 + 1e-12));
    /* noise and delay replace the loop's own */
    fes_robust_result rn, rd;
    o.noise_sd_n = 50.0;
    o.delay_pulses = 3;
    assert_int_equal(fes_robust_run(&cs[25], ref, &o, &rn, NULL, NULL, NULL), FES_OK);
    assert_int_equal(fes_robust_run(&cs[26], ref, &o, &rd, NULL, NULL, NULL), FES_OK);
    assert_true(rn.mse != rd.mse);
    assert_true(rd.metrics.alpha_min == 0.0); /* the delayed first pulse */
    fes_ref_free(ref);
}

/* ====================================================================== */
/* Sessions burst by burst                                                */
/* ====================================================================== */

static int count_samples(const fes_sample *s, void *ctx)
{
    size_t *n = ctx;
    (void)s;
    return ++*n == 5000 ? -1 : 0;
}

static void session_bursts_repeat_without_fatigue_and_decline_with_it(void **state)
{
    (void)state;
    fes_train *tr = on_off_train(10);
    assert_int_equal(fes_burst_count(tr, 100.0), 10);
    assert_int_equal(fes_burst_count(tr, 1e6), 1);
    fes_burst b[10];
    size_t nb;
    fes_params p;
    paper_muscle(&p, 0);
    assert_int_equal(fes_burst_run(&p, tr, 100.0, 0, 1.0, b, 10, &nb, NULL, NULL, NULL),
                     FES_OK);
    assert_int_equal(nb, 10);
    for (size_t i = 0; i < nb; i++) {
        assert_int_equal(b[i].first_pulse, 34 * i);
        assert_int_equal(b[i].n_pulses, 34);
        assert_true(b[i].t_start_ms == 2000.0 * (double)i);
        assert_true(b[i].t_end_ms == (i + 1 < nb ? 2000.0 * (double)(i + 1) : 20000.0));
        /* a second of rest leaves exp(-1000/68) of the force: the bursts repeat
         * (the last one also has the sample at the end) */
        fes_assert_rel(b[i].peak_n, b[0].peak_n, 1e-5);
        if (i + 1 < nb)
            fes_assert_rel(b[i].mean_n, b[0].mean_n, 1e-5);
        assert_true(b[i].A == p.A && b[i].Km == p.Km);
    }
    /* the peak is the largest sample of the burst */
    static double t[2001], f[2001];
    for (size_t k = 0; k <= 2000; k++)
        t[k] = (double)k;
    fes_sim_eval(&p, tr, 0, t, 2000, f, NULL, NULL);
    double pk = 0, mean = 0;
    for (size_t k = 0; k < 2000; k++) {
        pk = fmax(pk, f[k]);
        mean += f[k] / 2000.0;
    }
    fes_assert_rel(b[0].peak_n, pk, 1e-15);
    fes_assert_rel(b[0].mean_n, mean, 1e-12);
    /* with fatigue every burst is weaker, A lower, tau1 and Km higher */
    paper_muscle(&p, 1);
    assert_int_equal(fes_burst_run(&p, tr, 100.0, 0, 1.0, b, 10, &nb, NULL, NULL, NULL),
                     FES_OK);
    for (size_t i = 1; i < nb; i++) {
        assert_true(b[i].peak_n < b[i - 1].peak_n);
        assert_true(b[i].A < b[i - 1].A && b[i].tau1_ms > b[i - 1].tau1_ms &&
                    b[i].Km > b[i - 1].Km);
    }
    /* a short buffer, a bad gap, an aborting callback */
    assert_int_equal(fes_burst_run(&p, tr, 100.0, 0, 1.0, b, 3, &nb, NULL, NULL, NULL),
                     FES_OK);
    assert_int_equal(nb, 3);
    assert_true(b[2].t_end_ms == 6000.0);
    fes_error err;
    assert_int_equal(fes_burst_run(&p, tr, 0.0, 0, 1.0, b, 10, &nb, NULL, NULL, &err),
                     FES_EINVAL);
    assert_non_null(strstr(err.msg, "gap"));
    size_t ns = 0;
    assert_int_equal(fes_burst_run(&p, tr, 100.0, 0, 1.0, b, 10, &nb, count_samples, &ns,
                                     &err),
                     FES_EBADFUNC);
    assert_int_equal(ns, 5000);
    fes_train_free(tr);
}

/* ====================================================================== */
/* Long sessions against rk8pd                                            */
/* ====================================================================== */

#define LONG_MAX_N 40001

static double LT[LONG_MAX_N], LF[LONG_MAX_N], LR[LONG_MAX_N];

/* Max |fes - rk8pd at 1e-12| [N] over the 1 ms grid of tr (at most 40 s). */
static double long_error(const fes_params *p, const fes_train *tr)
{
    size_t n = (size_t)tr->end_ms + 1;
    assert_true(n <= LONG_MAX_N);
    for (size_t k = 0; k < n; k++)
        LT[k] = (double)k;
    assert_int_equal(fes_sim_eval(p, tr, 0, LT, n, LF, NULL, NULL), FES_OK);
    assert_int_equal(ref_ding_eval(p, tr, LT, n, LR, NULL, 1e-12), 0);
    double e = 0;
    for (size_t k = 0; k < n; k++)
        if (fabs(LF[k] - LR[k]) > e)
            e = fabs(LF[k] - LR[k]);
    return e;
}

/* `times`, scaled down by FES_TEST_SCALE (valgrind), at least 2. */
static size_t scaled(size_t times)
{
    double t = floor((double)times * fes_test_scale() + 0.5);
    return t < 2 ? 2 : (size_t)t;
}

static fes_train *spec_repeat(const char *segment, size_t times)
{
    times = scaled(times);
    fes_train *tr = fes_train_alloc();
    assert_non_null(tr);
    for (size_t i = 0; i < times; i++)
        assert_int_equal(fes_train_parse(tr, segment, NULL, NULL, NULL), FES_OK);
    return tr;
}

static void fatigue_sessions_match_rk8pd_both_r0_rules(void **state)
{
    (void)state;
    static const char *const presets[] = {"ding2003", "paper"};
    fes_train *tr = spec_repeat("cft30:1000,rest:1000", 10); /* 20 s */
    for (size_t i = 0; i < 2; i++)
        for (int follows = 0; follows <= 1; follows++) {
            fes_params p;
            fes_params_preset(presets[i], &p);
            p.has_fatigue = 1;
            fes_fatigue_default(&p.fatigue);
            p.fatigue.r0_follows_km = follows;
            double e = long_error(&p, tr);
            if (!(e < 1e-4))
                fail_msg("%s, r0_follows_km %d: max error %.3g N", presets[i], follows, e);
        }
    fes_train_free(tr);
}

static void fatigue_dft_vft_and_current_ramps_match_rk8pd(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("ding2003-fatigue", &p);
    fes_train *dft = spec_repeat("dft50:800,rest:700", 8);
    fes_train *vft = spec_repeat("vft40:1000,rest:1000", 6);
    double e1 = long_error(&p, dft), e2 = long_error(&p, vft);
    if (!(e1 < 1e-4 && e2 < 1e-4))
        fail_msg("DFT %.3g N, VFT %.3g N", e1, e2);
    /* fatigue and recruitment together: sawtooth current ramps from 10 mA
     * (below the threshold, lambda = 0) to 157.5 mA, R0 fixed and following */
    p.has_recruitment = 1;
    fes_recruitment_default(&p.recruitment);
    fes_train *ramp = fes_train_alloc();
    fes_train *cft = spec_repeat("cft25:1500,rest:1000", 6);
    for (size_t i = 0; i < cft->n; i++)
        assert_int_equal(fes_train_add_pulse(ramp, cft->t_ms[i], 1.0,
                                             10.0 + 2.5 * (double)(i % 60), NULL),
                         FES_OK);
    assert_int_equal(fes_train_set_end(ramp, cft->end_ms, NULL), FES_OK);
    for (int follows = 0; follows <= 1; follows++) {
        p.fatigue.r0_follows_km = follows;
        double e = long_error(&p, ramp);
        if (!(e < 1e-4))
            fail_msg("current ramps, r0_follows_km %d: max error %.3g N", follows, e);
    }
    fes_train_free(dft);
    fes_train_free(vft);
    fes_train_free(cft);
    fes_train_free(ramp);
}

/* ====================================================================== */
/* Fatigue identification                                                 */
/* ====================================================================== */

#define SESSION_MAX 60001

static double ST[SESSION_MAX], SF[SESSION_MAX];

/* A 1 kHz recording of p on tr with seeded noise sigma [N]. */
static size_t record(const fes_params *p, const fes_train *tr, double sigma, unsigned long seed)
{
    size_t n = fes_subject_samples(tr);
    assert_true(n <= SESSION_MAX);
    fes_error err;
    if (fes_subject_record(p, tr, seed, sigma, ST, SF, n, &err) != FES_OK)
        fail_msg("%s", err.msg);
    return n;
}

/* The problem: one recording, the ding2003-fatigue preset as the model
 * (the start of the fatigue rates), the eight quantities free. */
static fes_ident *fatigue_problem(const fes_train *tr, size_t n)
{
    fes_ident *id = fes_ident_alloc();
    assert_non_null(id);
    fes_params start;
    fes_params_preset("ding2003-fatigue", &start);
    fes_error err;
    if (fes_ident_set_model(id, &start, &err) != FES_OK ||
        fes_ident_set_free(id, fes_subject_free, FES_SUBJECT_NFREE, &err) != FES_OK ||
        fes_ident_add_record(id, "session", tr, ST, SF, n, &err) != FES_OK)
        fail_msg("%s", err.msg);
    return id;
}

/* A synthetic fatiguing session of the subject and its fit problem. */
typedef struct session {
    fes_params truth;
    fes_train *tr;
    fes_ident *id;
    fes_fit_options o; /* the defaults, 3 runs on one thread */
} session;

static void session_open(session *s, size_t n_on, double sigma, unsigned long seed)
{
    fes_subject_test(&s->truth); /* unlike the ding2003-fatigue preset the fit starts from */
    s->tr = on_off_train(n_on);
    s->id = fatigue_problem(s->tr, record(&s->truth, s->tr, sigma, seed));
    fes_fit_options_init(&s->o);
    s->o.n_threads = 1; /* ctest runs tests side by side */
    s->o.runs = 3;
}

static void session_close(session *s)
{
    fes_ident_free(s->id);
    fes_train_free(s->tr);
}

/* The truth, in the order of fes_subject_free. */
static void truth_vector(const fes_params *p, double x[FES_SUBJECT_NFREE])
{
    for (int k = 0; k < FES_SUBJECT_NFREE; k++)
        x[k] = fes_subject_value(p, fes_subject_free[k]);
}

static void staged_fit_recovers_a_noise_free_fatiguing_subject(void **state)
{
    (void)state;
    session s;
    session_open(&s, 15, 0.0, 0); /* 30 s */
    fes_fit_result r;
    fes_error err;
    if (fes_fit(s.id, &s.o, &r, &err) != FES_OK)
        fail_msg("%s", err.msg);
    double want[8];
    truth_vector(&s.truth, want);
    for (size_t k = 0; k < 8; k++)
        fes_assert_rel(r.x[k], want[k], 1e-5);
    fes_assert_rel(r.params.R0, s.truth.R0, 1e-5);
    assert_true(r.G < 1e-8);
    /* G_pso is stage 1's, on the fresh window; G the whole session's */
    for (size_t k = 0; k < r.nruns; k++)
        assert_true(isfinite(r.runs[k].G_pso));
    fes_fit_result_release(&r);
    session_close(&s);
}

static void staged_fit_is_the_default_and_needs_lm(void **state)
{
    (void)state;
    session s;
    session_open(&s, 3, 1.0, 5);
    fes_ident *id = s.id;
    fes_fit_options o = s.o;
    assert_true(o.fresh_ms == FES_FIT_FRESH_MS_DEFAULT);
    o.runs = 1;
    fes_fit_result r;
    assert_int_equal(fes_fit(id, &o, &r, NULL), FES_OK);
    /* at the noise floor (1 N^2) of the whole session */
    assert_true(r.G < 1.02 && r.G > 0.95);
    fes_fit_result_release(&r);
    /* PSO alone (no LM) is one stage: its G is the whole session's */
    o.refine_lm = 0;
    o.iters = 5;
    assert_int_equal(fes_fit(id, &o, &r, NULL), FES_OK);
    assert_true(r.G == r.runs[0].G_pso);
    fes_fit_result_release(&r);
    /* bad fresh windows */
    fes_error err;
    o.fresh_ms = -1.0;
    assert_int_equal(fes_fit(id, &o, &r, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "fresh window"));
    o.fresh_ms = (double)NAN;
    assert_int_equal(fes_fit(id, &o, &r, &err), FES_EINVAL);
    fes_fit_result_release(&r);
    session_close(&s);
}

static void staged_fit_needs_samples_in_the_fresh_window(void **state)
{
    (void)state;
    session s;
    session_open(&s, 3, 0.0, 0);
    s.o.fresh_ms = 2.5; /* 3 samples for 4 parameters */
    fes_fit_result r;
    fes_error err;
    assert_int_equal(fes_fit(s.id, &s.o, &r, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "fresh window"));
    fes_fit_result_release(&r);
    session_close(&s);
}

/* What a 30 s session determines: every quantity, the truth within 4
 * standard errors. The Jacobian is equilibrated before its SVD: in their
 * units the fatigue rates (1e-8) and tau_fat (1e5 ms) made it look
 * singular (a condition number of 1e13), which flagged tau_fat
 * "undetermined" with an infinite standard error. */
static void a_30_s_session_determines_every_fatigue_rate(void **state)
{
    (void)state;
    session s;
    session_open(&s, 15, 2.0, 3);
    fes_fit_result r;
    assert_int_equal(fes_fit(s.id, &s.o, &r, NULL), FES_OK);
    double want[8];
    truth_vector(&s.truth, want);
    for (size_t k = 0; k < 8; k++) {
        if (!(isfinite(r.se[k]) && fabs(r.x[k] - want[k]) < 4 * r.se[k]))
            fail_msg("%s = %.9g, se %.3g, truth %.9g", fes_iparam_names[fes_subject_free[k]], r.x[k],
                     r.se[k], want[k]);
        assert_false(r.flags[k] & (FES_FIT_UNDETERMINED | FES_FIT_AT_BOUND));
    }
    assert_true(r.cond < 1e3);
    fes_fit_result_release(&r);
    session_close(&s);
}

/* What a 4 s session does not determine: the recovery time constant (A
 * has hardly left its rest value, so the recovery term is a small part of
 * its rate), flagged, with the truth inside its wide error bar. */
static void a_4_s_session_leaves_tau_fat_undetermined(void **state)
{
    (void)state;
    session s;
    session_open(&s, 2, 2.0, 3);
    s.o.runs = 1;
    fes_fit_result r;
    assert_int_equal(fes_fit(s.id, &s.o, &r, NULL), FES_OK);
    assert_true(r.flags[7] & FES_FIT_LARGE_SE);
    assert_true(r.se[7] > 0.5 * r.x[7]);
    assert_true(fabs(r.x[7] - s.truth.fatigue.tau_fat_ms) < 2 * r.se[7]);
    fes_fit_result_release(&r);
    session_close(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(hold_time_of_a_known_trace),
        cmocka_unit_test(hold_edges_reentry_and_never),
        cmocka_unit_test(hold_rejects_bad_options),
        cmocka_unit_test(constant_amplitude_without_fatigue_holds_to_the_end),
        cmocka_unit_test(fatigue_ends_a_constant_hold_and_control_lasts_longer),
        cmocka_unit_test(constant_strategy_errors),
        cmocka_unit_test(a_callback_sees_events_and_may_abort),
        cmocka_unit_test(robust_cases_cover_params_corners_noise_delay),
        cmocka_unit_test(robust_run_is_the_closed_loop_and_summarises_its_steps),
        cmocka_unit_test(session_bursts_repeat_without_fatigue_and_decline_with_it),
        cmocka_unit_test(fatigue_sessions_match_rk8pd_both_r0_rules),
        cmocka_unit_test(fatigue_dft_vft_and_current_ramps_match_rk8pd),
        cmocka_unit_test(staged_fit_recovers_a_noise_free_fatiguing_subject),
        cmocka_unit_test(staged_fit_is_the_default_and_needs_lm),
        cmocka_unit_test(staged_fit_needs_samples_in_the_fresh_window),
        cmocka_unit_test(a_30_s_session_determines_every_fatigue_rate),
        cmocka_unit_test(a_4_s_session_leaves_tau_fat_undetermined),
    };
    /* FES_TEST_FILTER=pattern runs the matching tests only (when timing) */
    if (getenv("FES_TEST_FILTER"))
        cmocka_set_test_filter(getenv("FES_TEST_FILTER"));
    return cmocka_run_group_tests(tests, NULL, NULL);
}
