/*
 * test_study.c - beyond the paper: the fatigue and recruitment models over
 * long sessions against GSL's rk8pd at 1e-12 (tests/ref_ding.c); fatigue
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
#include "fes/noise.h"
#include "fes/sim.h"
#include "fes_internal.h"
#include "ref_ding.h"
#include "test_util.h"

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
    fes_train *tr = spec_repeat("cft30:1000,rest:1000", 15); /* 30 s */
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

/* A subject unlike the ding2003-fatigue preset the fits start from: every
 * base value 15-45 % away, every fatigue rate 25-60 % away. */
static void subject(fes_params *p)
{
    memset(p, 0, sizeof *p);
    p->A = 2.5;
    p->tau1_ms = 60.0;
    p->tau2_ms = 100.0;
    p->Km = 0.15;
    p->R0 = p->Km + FES_R0_KM_OFFSET;
    p->tau_c_ms = 20.0;
    p->has_fatigue = 1;
    fes_fatigue_default(&p->fatigue);
    p->fatigue.alpha_A = -6e-7;
    p->fatigue.alpha_tau1 = 1.5e-5;
    p->fatigue.alpha_Km = 3e-8;
    p->fatigue.tau_fat_ms = 90000.0;
}

/* n_on bursts of 1 s CFT30, each followed by 1 s of rest. */
static fes_train *on_off_train(size_t n_on)
{
    fes_train *tr = fes_train_alloc();
    assert_non_null(tr);
    for (size_t i = 0; i < n_on; i++) {
        assert_int_equal(fes_train_add_cft(tr, 30.0, 1000.0, NULL), FES_OK);
        assert_int_equal(fes_train_add_rest(tr, 1000.0, NULL), FES_OK);
    }
    return tr;
}

/* A 1 kHz recording of p on tr with seeded noise sigma [N]. */
static size_t record(const fes_params *p, const fes_train *tr, double sigma, unsigned long seed)
{
    size_t n = (size_t)tr->end_ms + 1;
    assert_true(n <= SESSION_MAX);
    for (size_t k = 0; k < n; k++)
        ST[k] = (double)k;
    assert_int_equal(fes_sim_eval(p, tr, 0, ST, n, SF, NULL, NULL), FES_OK);
    if (sigma > 0) {
        fes_noise *nz = fes_noise_alloc(seed, sigma);
        assert_non_null(nz);
        for (size_t k = 0; k < n; k++)
            SF[k] += fes_noise_draw(nz);
        fes_noise_free(nz);
    }
    return n;
}

static const int fatigue_free[8] = {FES_IP_A,       FES_IP_TAU1,       FES_IP_TAU2,
                                    FES_IP_KM,      FES_IP_ALPHA_A,    FES_IP_ALPHA_TAU1,
                                    FES_IP_ALPHA_KM, FES_IP_TAU_FAT};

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
        fes_ident_set_free(id, fatigue_free, 8, &err) != FES_OK ||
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
    subject(&s->truth);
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

/* The truth, in the order of fatigue_free. */
static void truth_vector(const fes_params *p, double x[8])
{
    double v[8] = {p->A,
                   p->tau1_ms,
                   p->tau2_ms,
                   p->Km,
                   p->fatigue.alpha_A,
                   p->fatigue.alpha_tau1,
                   p->fatigue.alpha_Km,
                   p->fatigue.tau_fat_ms};
    memcpy(x, v, sizeof v);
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
            fail_msg("%s = %.9g, se %.3g, truth %.9g", fes_iparam_names[fatigue_free[k]], r.x[k],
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
