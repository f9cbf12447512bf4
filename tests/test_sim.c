/*
 * test_sim.c - the simulator against independent references: GSL rk8pd at
 * 1e-12 on Eq. 1 written with its explicit sum, the closed form of a single
 * twitch, the observed order of convergence, linearity in alpha, R_i across
 * rests and zero-amplitude pulses, fatigue and recruitment, the sampling
 * grid, error paths, and zero allocations in the stepper.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fes/sim.h"
#include "fes_internal.h"
#include "ref_ding.h"
#include "test_util.h"

#define MAXN 20001

static double tgrid[MAXN], fs[MAXN], fr[MAXN], cs[MAXN], cr_[MAXN];

static fes_train *spec_train(const char *spec)
{
    fes_train *tr = fes_train_alloc();
    fes_error err;
    assert_non_null(tr);
    if (fes_train_parse(tr, spec, NULL, NULL, &err) != FES_OK)
        fail_msg("spec %s: %s", spec, err.msg);
    return tr;
}

/* Max |fes - rk8pd| over the 1 ms grid of the train, at step dt (0 = default). */
static double max_error(const fes_params *p, const fes_train *tr, double dt, double *fmax)
{
    size_t n = (size_t)tr->end_ms + 1;
    assert_true(n <= MAXN);
    for (size_t k = 0; k < n; k++)
        tgrid[k] = (double)k;
    assert_int_equal(fes_sim_eval(p, tr, dt, tgrid, n, fs, cs, NULL), FES_OK);
    assert_int_equal(ref_ding_eval(p, tr, tgrid, n, fr, cr_, 1e-12), 0);
    double e = 0, m = 0;
    for (size_t k = 0; k < n; k++) {
        double d = fabs(fs[k] - fr[k]);
        if (d > e)
            e = d;
        if (fr[k] > m)
            m = fr[k];
        /* C_N is exact up to rounding. */
        fes_assert_abs(cs[k], cr_[k], 1e-10);
    }
    if (fmax)
        *fmax = m;
    return e;
}

static void matches_rk8pd_on_both_presets(void **state)
{
    (void)state;
    static const char *specs[] = {
        "cft80:1000,rest:500,cft30:1000,rest:500",
        "cft100:1000,rest:500", "cft50:1000,rest:500", "cft20:1000,rest:500",
        "cft33.3:1000,rest:500", "vft25:800,rest:300", "dft40:800,rest:300",
        "cft12.5:400,rest:250,cft30:400",
    };
    static const char *presets[] = {"paper", "ding2003"};
    /* rk8pd at 1e-12 is slow under valgrind: there, the first three trains */
    size_t nspec = fes_test_scale() < 1.0 ? 3 : sizeof specs / sizeof specs[0];
    for (size_t i = 0; i < 2; i++) {
        fes_params p;
        fes_params_preset(presets[i], &p);
        for (size_t j = 0; j < nspec; j++) {
            fes_train *tr = spec_train(specs[j]);
            double fmax, e = max_error(&p, tr, 0.0, &fmax);
            if (!(e < 1e-4))
                fail_msg("%s %s: max error %.3g N (force up to %.1f N)", presets[i], specs[j], e,
                         fmax);
            assert_true(fmax > 10.0); /* the test is not vacuous */
            fes_train_free(tr);
        }
    }
}

static void matches_rk8pd_on_other_parameters_and_alpha_ramp(void **state)
{
    (void)state;
    /* A fast, stiff-ish muscle with R0 free and a per-pulse alpha ramp. */
    fes_params p = {.A = 4.2, .R0 = 2.3, .tau_c_ms = 11.0, .tau1_ms = 23.5, .tau2_ms = 310.0,
                    .Km = 0.037};
    fes_train *tr = fes_train_alloc();
    for (int i = 0; i < 40; i++)
        assert_int_equal(fes_train_add_pulse(tr, 3.7 + 24.6 * i, 0.25 + 0.05 * i, FES_NAN, NULL),
                         FES_OK);
    assert_int_equal(fes_train_set_end(tr, 1500.0, NULL), FES_OK);
    double fmax, e = max_error(&p, tr, 0.0, &fmax);
    if (!(e < 1e-4))
        fail_msg("max error %.3g N (force up to %.1f N)", e, fmax);
    fes_train_free(tr);
}

static void short_time_constants_stay_accurate(void **state)
{
    (void)state;
    /* tau1 far below the 1 ms step: the default step shrinks to tau1/4. */
    static const double tau1s[] = {0.3, 1.0, 2.0, 5.0};
    static const double tau2s[] = {0.0, 124.0};
    fes_train *tr = spec_train("cft80:1000,rest:500,cft30:1000,rest:500");
    /* under valgrind the shortest and the longest tau1 */
    size_t stride = fes_test_scale() < 1.0 ? 3 : 1;
    for (size_t i = 0; i < 4; i += stride)
        for (size_t j = 0; j < 2; j++) {
            fes_params p = {.A = 3.0, .R0 = 1.14, .tau_c_ms = 20.0, .tau1_ms = tau1s[i],
                            .tau2_ms = tau2s[j], .Km = 0.1};
            double fmax, e = max_error(&p, tr, 0.0, &fmax);
            if (!(e < 1e-4))
                fail_msg("tau1 %g tau2 %g: max error %.3g N", tau1s[i], tau2s[j], e);
        }
    /* a short calcium time constant too */
    fes_params q = {.A = 2.0, .R0 = 1.5, .tau_c_ms = 4.0, .tau1_ms = 40.0, .tau2_ms = 80.0,
                    .Km = 0.3};
    double e = max_error(&q, tr, 0.0, NULL);
    if (!(e < 1e-4))
        fail_msg("tau_c 4 ms: max error %.3g N", e);
    fes_train_free(tr);
}

static void fourth_order_convergence(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    fes_train *tr = spec_train("cft80:1000,rest:500,cft30:1000,rest:500");
    double e1 = max_error(&p, tr, 1.0, NULL);
    double e2 = max_error(&p, tr, 0.5, NULL);
    double e3 = max_error(&p, tr, 0.25, NULL);
    double o1 = log2(e1 / e2), o2 = log2(e2 / e3);
    if (!(o1 > 3.7 && o1 < 4.3 && o2 > 3.7 && o2 < 4.3))
        fail_msg("observed orders %.3f, %.3f (errors %.3g %.3g %.3g)", o1, o2, e1, e2, e3);
    fes_train_free(tr);
}

static void single_twitch_calcium_closed_form(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("ding2003", &p);
    fes_sim s;
    assert_int_equal(fes_sim_init(&s, &p, 0, NULL), FES_OK);
    assert_int_equal(fes_sim_pulse(&s, 1.0), FES_OK);
    double prevF = 0;
    for (double t = 0.37; t < 400; t += 3.11) {
        assert_int_equal(fes_sim_advance(&s, t), FES_OK);
        double x = t / p.tau_c_ms;
        fes_assert_abs(fes_sim_cn(&s), x * exp(-x), 1e-14);
        fes_assert_abs(fes_sim_stim(&s), exp(-x) / p.tau_c_ms, 1e-15);
        if (t < 40)
            assert_true(fes_sim_force(&s) > prevF); /* the twitch rises first */
        prevF = fes_sim_force(&s);
    }
}

static void calcium_is_linear_in_alpha(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    fes_sim a, b;
    fes_sim_init(&a, &p, 0, NULL);
    fes_sim_init(&b, &p, 0, NULL);
    for (int i = 0; i < 30; i++) {
        double t = 17.0 * i;
        fes_sim_advance(&a, t);
        fes_sim_advance(&b, t);
        fes_sim_pulse(&a, 0.8);
        fes_sim_pulse(&b, 1.6);
    }
    fes_sim_advance(&a, 700.25);
    fes_sim_advance(&b, 700.25);
    fes_assert_rel(fes_sim_cn(&b), 2.0 * fes_sim_cn(&a), 1e-13);
}

static void zero_alpha_pulse_still_counts_for_R(void **state)
{
    (void)state;
    /* Pulses at 0 (alpha 1), 10 (alpha 0), 25 (alpha 1): the third pulse's
     * R uses the 15 ms interval since the zero pulse, not 25 ms. */
    fes_params p;
    fes_params_preset("paper", &p);
    fes_sim s;
    fes_sim_init(&s, &p, 0, NULL);
    fes_sim_pulse(&s, 1.0);
    fes_sim_advance(&s, 10.0);
    fes_sim_pulse(&s, 0.0);
    fes_sim_advance(&s, 25.0);
    double before = s.E;
    fes_sim_pulse(&s, 1.0);
    double R3 = 1.0 + (p.R0 - 1.0) * exp(-15.0 / p.tau_c_ms);
    fes_assert_rel(s.E - before, R3, 1e-14);
    fes_assert_rel(before, exp(-25.0 / p.tau_c_ms), 1e-14);
}

static void R_uses_previous_pulse_across_rests(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    fes_train *tr = spec_train("cft30:100,rest:400,cft30:60");
    /* pulses 0,30,60,90 then 500,530: pulse at 500 follows the one at 90. */
    assert_int_equal(tr->n, 6);
    fes_assert_abs(tr->t_ms[4], 500.0, 0);
    fes_sim s;
    fes_sim_init(&s, &p, 0, NULL);
    for (size_t i = 0; i < 4; i++) {
        fes_sim_advance(&s, tr->t_ms[i]);
        fes_sim_pulse(&s, 1.0);
    }
    fes_sim_advance(&s, 500.0);
    double before = s.E;
    fes_sim_pulse(&s, 1.0);
    fes_assert_rel(s.E - before, 1.0 + (p.R0 - 1.0) * exp(-410.0 / p.tau_c_ms), 1e-13);
    fes_train_free(tr);
}

static void fatigue_matches_rk8pd(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("ding2003-fatigue", &p);
    fes_train *tr = spec_train("cft30:1000,rest:1000,cft30:1000,rest:1000,cft25:1000,rest:500");
    double fmax, e = max_error(&p, tr, 0.0, &fmax);
    if (!(e < 1e-4))
        fail_msg("fatigue: max error %.3g N", e);
    /* and with R0 held at its rest value */
    p.fatigue.r0_follows_km = 0;
    e = max_error(&p, tr, 0.0, &fmax);
    if (!(e < 1e-4))
        fail_msg("fatigue (R0 fixed): max error %.3g N", e);
    /* The muscle did fatigue: A fell. */
    fes_run r;
    fes_sample row;
    assert_int_equal(fes_run_init(&r, &p, tr, 0, 1.0, FES_NAN, NULL), FES_OK);
    while (fes_run_next(&r, &row) == FES_CONTINUE) {
    }
    assert_true(row.A < p.A - 1e-3);
    assert_true(row.tau1_ms > p.tau1_ms);
    assert_true(row.Km > p.Km);
    fes_train_free(tr);
}

static void recruitment_current_scales_calcium(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("hmed2018", &p);
    fes_train *tr = fes_train_alloc();
    for (int i = 0; i < 34; i++)
        fes_train_add_pulse(tr, 30.0 * i, 1.0, 20.0 + 3.0 * i, NULL);
    fes_train_set_end(tr, 1500, NULL);
    double fmax, e = max_error(&p, tr, 0.0, &fmax);
    if (!(e < 1e-4))
        fail_msg("recruitment: max error %.3g N", e);
    /* The same with alpha = lambda(I) and no currents. */
    fes_train *tb = fes_train_alloc();
    for (size_t i = 0; i < tr->n; i++)
        fes_train_add_pulse(tb, tr->t_ms[i], fes_recruit_lambda(&p.recruitment, tr->current_ma[i]),
                            FES_NAN, NULL);
    fes_train_set_end(tb, 1500, NULL);
    double fb[1501], ta[1501];
    for (int k = 0; k <= 1500; k++)
        ta[k] = k;
    fes_sim_eval(&p, tr, 0, ta, 1501, fs, NULL, NULL);
    fes_sim_eval(&p, tb, 0, ta, 1501, fb, NULL, NULL);
    for (int k = 0; k <= 1500; k++)
        fes_assert_abs(fs[k], fb[k], 0);
    /* A model without recruitment refuses currents. */
    fes_params q;
    fes_params_preset("paper", &q);
    fes_error err;
    assert_int_equal(fes_sim_eval(&q, tr, 0, ta, 10, fs, NULL, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "recruitment"));
    fes_train_free(tr);
    fes_train_free(tb);
}

static void run_grid_includes_the_end(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    fes_train *tr = spec_train("cft80:1000,rest:500,cft30:1000,rest:500");
    fes_run r;
    fes_sample row;
    assert_int_equal(fes_run_init(&r, &p, tr, 0, 1.0, FES_NAN, NULL), FES_OK);
    assert_int_equal(fes_run_count(&r), 3001);
    size_t n = 0;
    double last = -1;
    while (fes_run_next(&r, &row) == FES_CONTINUE) {
        n++;
        last = row.t_ms;
    }
    assert_int_equal(n, 3001);
    fes_assert_abs(last, 3000.0, 0);
    assert_int_equal(fes_run_init(&r, &p, tr, 0, 0.1, 2.0, NULL), FES_OK);
    assert_int_equal(fes_run_count(&r), 21);
    assert_int_equal(fes_run_init(&r, &p, tr, 0, 7.0, FES_NAN, NULL), FES_OK);
    assert_int_equal(fes_run_count(&r), 429); /* 0..2996 */
    /* Samples do not depend on dt: run at dt 0.5 and sample 1 vs sample 0.5. */
    fes_run a, b;
    fes_sample ra, rb;
    fes_run_init(&a, &p, tr, 0.5, 1.0, FES_NAN, NULL);
    fes_run_init(&b, &p, tr, 0.5, 0.5, FES_NAN, NULL);
    while (fes_run_next(&a, &ra) == FES_CONTINUE) {
        fes_run_next(&b, &rb);
        if (ra.t_ms > 0)
            fes_run_next(&b, &rb);
        fes_assert_abs(rb.t_ms, ra.t_ms, 0);
        fes_assert_abs(rb.force_n, ra.force_n, 1e-9);
    }
    fes_train_free(tr);
}

static void eval_and_run_agree_bit_for_bit(void **state)
{
    (void)state;
    /* fes_sim_eval and fes_run play a train through the same kernel:
     * pulses between samples (CFT33.3), refined steps (small Km), fatigue. */
    static const char *presets[] = {"paper", "ding2003", "ding2003-fatigue"};
    for (size_t i = 0; i < 3; i++) {
        fes_params p;
        fes_params_preset(presets[i], &p);
        fes_train *tr = spec_train("cft33.3:700,rest:200,dft40:300,rest:100");
        fes_run r;
        fes_sample row;
        assert_int_equal(fes_run_init(&r, &p, tr, 0, 1.0, FES_NAN, NULL), FES_OK);
        size_t n = fes_run_count(&r);
        for (size_t k = 0; k < n; k++)
            tgrid[k] = (double)k;
        assert_int_equal(fes_sim_eval(&p, tr, 0, tgrid, n, fs, cs, NULL), FES_OK);
        for (size_t k = 0; fes_run_next(&r, &row) == FES_CONTINUE; k++) {
            assert_memory_equal(&row.force_n, &fs[k], sizeof fs[k]);
            assert_memory_equal(&row.cn, &cs[k], sizeof cs[k]);
        }
        fes_train_free(tr);
    }
}

/* The bounded sum of squared residuals is the full sum when the limit is
 * not reached, and stops above the limit, below the full sum, when it is:
 * identification relies on both (a PSO particle's value is either exact or
 * a bound above its best). */
static void sse_matches_eval_and_stops_above_its_limit(void **state)
{
    (void)state;
    fes_params p, q;
    fes_params_preset("paper", &p);
    fes_params_preset("ding2003", &q);
    fes_train *tr = spec_train("cft80:1000,rest:500,cft30:1000,rest:500");
    const size_t n = 3001;
    for (size_t k = 0; k < n; k++)
        tgrid[k] = (double)k - 5.0; /* a few times before 0 */
    assert_int_equal(fes_sim_eval(&p, tr, 0, tgrid, n, fs, NULL, NULL), FES_OK);
    assert_int_equal(fes_sim_eval(&q, tr, 0, tgrid, n, fr, NULL, NULL), FES_OK);
    const double off = 1.5;
    double full = 0.0;
    for (size_t k = 0; k < n; k++) {
        double d = (fs[k] + off) - fr[k];
        full += d * d;
    }
    double sse = 0.0;
    assert_int_equal(fes_sim_sse_sorted(&p, tr, 0, tgrid, n, fr, off, FES_INF, &sse), FES_OK);
    assert_true(sse == full);
    /* it adds to what *sse held */
    sse = 2.0;
    assert_int_equal(fes_sim_sse_sorted(&p, tr, 0, tgrid, n, fr, off, FES_INF, &sse), FES_OK);
    assert_true(sse == 2.0 + full);
    const double limit = 0.1 * full;
    sse = 0.0;
    assert_int_equal(fes_sim_sse_sorted(&p, tr, 0, tgrid, n, fr, off, limit, &sse), FES_OK);
    assert_true(sse > limit && sse < full);
    /* bad parameters are refused */
    p.tau1_ms = -1.0;
    assert_true(fes_sim_sse_sorted(&p, tr, 0, tgrid, n, fr, off, FES_INF, &sse) < 0);
    fes_train_free(tr);
}

static void bad_calls_are_rejected(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    fes_sim s;
    fes_error err;
    assert_int_equal(fes_sim_init(&s, &p, 1e-9, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "step"));
    p.tau_c_ms = -1;
    assert_int_equal(fes_sim_init(&s, &p, 0, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "tau_c"));
    fes_params_preset("paper", &p);
    assert_int_equal(fes_sim_init(&s, &p, 0, NULL), FES_OK);
    assert_int_equal(fes_sim_advance(&s, 10), FES_OK);
    assert_int_equal(fes_sim_advance(&s, 5), FES_EINVAL);
    assert_int_equal(fes_sim_advance(&s, FES_NAN), FES_EINVAL);
    assert_int_equal(fes_sim_pulse(&s, -0.1), FES_EINVAL);
    assert_int_equal(fes_sim_pulse(&s, FES_INF), FES_EINVAL);
    assert_int_equal(fes_sim_pulse(&s, 1), FES_OK);
    assert_int_equal(fes_sim_pulse(&s, 1), FES_EINVAL); /* same instant */
    assert_int_equal(fes_sim_pulse_current(&s, 50), FES_EINVAL); /* no recruitment */
    double t[3] = {0, 5, 4}, f[3];
    fes_train *tr = spec_train("cft30:100");
    assert_int_equal(fes_sim_eval(&p, tr, 0, t, 3, f, NULL, &err), FES_EINVAL);
    t[2] = FES_NAN;
    assert_int_equal(fes_sim_eval(&p, tr, 0, t, 3, f, NULL, &err), FES_EINVAL);
    /* times before 0 give 0 N */
    t[0] = -5;
    t[1] = -1;
    t[2] = 0;
    assert_int_equal(fes_sim_eval(&p, tr, 0, t, 3, f, NULL, &err), FES_OK);
    fes_assert_abs(f[0], 0, 0);
    fes_run r;
    assert_int_equal(fes_run_init(&r, &p, tr, 0, 0, FES_NAN, &err), FES_EINVAL);
    assert_int_equal(fes_run_init(&r, &p, tr, 0, 1e-9, FES_NAN, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "limit"));
    fes_train_free(tr);
}

static void stepper_allocates_nothing(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("ding2003-fatigue", &p);
    fes_sim s;
    fes_sim_init(&s, &p, 0, NULL);
    fes_params q;
    fes_params_preset("paper", &q);
    fes_sim s2;
    fes_sim_init(&s2, &q, 0, NULL);
    size_t before = fes_alloc_count();
    for (int i = 0; i < 100000; i++) {
        double t = 0.5 * i;
        fes_sim_advance(&s, t);
        fes_sim_advance(&s2, t);
        if (i % 40 == 0) {
            fes_sim_pulse(&s, 1.0);
            fes_sim_pulse(&s2, 0.7);
        }
    }
    assert_int_equal(fes_alloc_count(), before);
    assert_true(isfinite(fes_sim_force(&s)) && fes_sim_force(&s2) > 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(matches_rk8pd_on_both_presets),
        cmocka_unit_test(matches_rk8pd_on_other_parameters_and_alpha_ramp),
        cmocka_unit_test(short_time_constants_stay_accurate),
        cmocka_unit_test(fourth_order_convergence),
        cmocka_unit_test(single_twitch_calcium_closed_form),
        cmocka_unit_test(calcium_is_linear_in_alpha),
        cmocka_unit_test(zero_alpha_pulse_still_counts_for_R),
        cmocka_unit_test(R_uses_previous_pulse_across_rests),
        cmocka_unit_test(fatigue_matches_rk8pd),
        cmocka_unit_test(recruitment_current_scales_calcium),
        cmocka_unit_test(run_grid_includes_the_end),
        cmocka_unit_test(eval_and_run_agree_bit_for_bit),
        cmocka_unit_test(sse_matches_eval_and_stops_above_its_limit),
        cmocka_unit_test(bad_calls_are_rejected),
        cmocka_unit_test(stepper_allocates_nothing),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
