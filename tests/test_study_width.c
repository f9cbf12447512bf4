/*
 * test_study_width.c - control by width against control by current under
 * fatigue (fes_width_study_*, fes/study.h): the band hold test on traces
 * with known answers; a session's charge, widths, currents, hold and
 * saturation recomputed from the pulses and samples it streamed; a muscle
 * without fatigue holds to the end; the whole comparison; bad input.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fes/study.h"
#include "fes/study_protocol.h"
#include "fes_internal.h"
#include "test_util.h"

/* ====================================================================== */
/* The band hold test                                                     */
/* ====================================================================== */

/* Push f(t) for t = 0 .. n - 1 ms against a constant reference of 100 N. */
static void push_trace(fes_band_hold *h, size_t n, double (*f)(double t))
{
    for (size_t j = 0; j < n; j++)
        fes_band_hold_push(h, (double)j, 100.0, f((double)j));
}

/* Rises to 100 N at 50 ms, dips to 85 N for 400 ms at 1000 ms (shorter than
 * the 1 s out of the band that ends a hold), then falls below 90 N for good
 * at 5000 ms. */
static double trace_dip_then_fall(double t)
{
    if (t < 50)
        return 2.0 * t;
    if (t >= 1000 && t < 1400)
        return 85.0;
    if (t >= 5000)
        return 80.0;
    return 100.0;
}

static void band_hold_known_answer(void **state)
{
    (void)state;
    fes_band_hold h;
    assert_int_equal(fes_band_hold_init(&h, 0.10, 1000.0, 1.0, NULL), FES_OK);
    push_trace(&h, 8000, trace_dip_then_fall);
    fes_hold_result r;
    fes_band_hold_get(&h, &r);
    /* 2 t >= 90 first at t = 45 */
    fes_assert_abs(r.t_enter_ms, 45.0, 0);
    fes_assert_abs(r.t_fail_ms, 5000.0, 0);
    fes_assert_abs(r.held_ms, 4955.0, 0);
    assert_false(r.held_to_end);
    /* in band: 45..999, 1400..4999 */
    fes_assert_abs(r.in_band_ms, (1000.0 - 45.0) + (5000.0 - 1400.0), 0);
    assert_int_equal(r.n_samples, 8000);
}

/* Out of the band for exactly out_ms - 1 at the end: the session ended
 * first, the hold did not. */
static double trace_late_drop(double t) { return t < 1001 ? 100.0 : 50.0; }

static void band_hold_edges(void **state)
{
    (void)state;
    fes_band_hold h;
    fes_hold_result r;
    assert_int_equal(fes_band_hold_init(&h, 0.10, 1000.0, 1.0, NULL), FES_OK);
    push_trace(&h, 2001, trace_late_drop); /* out 1001 .. 2000: 999 ms */
    fes_band_hold_get(&h, &r);
    assert_true(r.held_to_end);
    assert_true(r.t_fail_ms != r.t_fail_ms);
    fes_assert_abs(r.held_ms, 2000.0, 0);
    /* one more sample: 1000 ms out, the hold ends where it left */
    fes_band_hold_push(&h, 2001.0, 100.0, 50.0);
    fes_band_hold_get(&h, &r);
    fes_assert_abs(r.t_fail_ms, 1001.0, 0);
    fes_assert_abs(r.held_ms, 1001.0, 0);
    /* never in the band: held 0, no failure */
    assert_int_equal(fes_band_hold_init(&h, 0.10, 0.0, 1.0, NULL), FES_OK);
    for (int j = 0; j < 100; j++)
        fes_band_hold_push(&h, j, 100.0, 10.0);
    fes_band_hold_get(&h, &r);
    assert_true(r.t_enter_ms != r.t_enter_ms);
    assert_true(r.t_fail_ms != r.t_fail_ms);
    fes_assert_abs(r.held_ms, 0.0, 0);
    assert_false(r.held_to_end);
    /* bad options */
    fes_error err;
    assert_int_equal(fes_band_hold_init(&h, 0.0, 1000.0, 1.0, &err), FES_EINVAL);
    assert_int_equal(fes_band_hold_init(&h, 1.0, 1000.0, 1.0, &err), FES_EINVAL);
    assert_int_equal(fes_band_hold_init(&h, NAN, 1000.0, 1.0, &err), FES_EINVAL);
    assert_int_equal(fes_band_hold_init(&h, 0.1, -1.0, 1.0, &err), FES_EINVAL);
    assert_int_equal(fes_band_hold_init(&h, 0.1, 1000.0, 0.0, &err), FES_EINVAL);
}

/* ====================================================================== */
/* One session, recomputed from its events                                */
/* ====================================================================== */

#define MAX_PULSES 20000
#define MAX_SAMPLES 400001

typedef struct record {
    size_t np, ns;
    double t_p[MAX_PULSES], i_p[MAX_PULSES], w_p[MAX_PULSES];
    double t_s[MAX_SAMPLES], r_s[MAX_SAMPLES], f_s[MAX_SAMPLES];
} record;

static record rec;

static int keep(const fes_control_event *ev, double mean_n, void *ctx)
{
    record *r = ctx;
    (void)mean_n;
    if (ev->kind == FES_CONTROL_EVENT_PULSE) {
        assert_true(r->np < MAX_PULSES);
        r->t_p[r->np] = ev->pulse.t_ms;
        r->i_p[r->np] = ev->pulse.current_ma;
        r->w_p[r->np++] = ev->pulse.width_us;
    } else {
        assert_true(r->ns < MAX_SAMPLES);
        r->t_s[r->ns] = ev->sample.t_ms;
        r->r_s[r->ns] = ev->sample.ref_n;
        r->f_s[r->ns++] = ev->sample.force_n;
    }
    return 0;
}

/* The hold recomputed from the trace by its definition, independently of
 * fes_band_hold: t_enter the first sample in the band; t_fail the first
 * sample after it that starts a stretch out of the band reaching out_ms. */
static void hold_from_trace(const record *r, double band, double out_ms, double *t_enter,
                            double *t_fail)
{
    *t_enter = NAN;
    *t_fail = NAN;
    size_t j = 0;
    while (j < r->ns && !(fabs(r->f_s[j] - r->r_s[j]) <= band * r->r_s[j]))
        j++;
    if (j == r->ns)
        return;
    *t_enter = r->t_s[j];
    for (; j < r->ns; j++) {
        if (fabs(r->f_s[j] - r->r_s[j]) <= band * r->r_s[j])
            continue;
        size_t k = j;
        while (k < r->ns && !(fabs(r->f_s[k] - r->r_s[k]) <= band * r->r_s[k]))
            k++;
        /* samples j .. k - 1 are out; k - 1 is the last */
        if (r->t_s[k - 1] - r->t_s[j] >= out_ms) {
            *t_fail = r->t_s[j];
            return;
        }
        j = k;
    }
}

static void check_session(const fes_params *plant, const fes_control_options *loop,
                          double target, double dur_ms, fes_width_session *s)
{
    fes_ref *ref = fes_ref_alloc();
    assert_non_null(ref);
    assert_int_equal(fes_ref_add_hold(ref, target, dur_ms, NULL), FES_OK);
    memset(&rec, 0, sizeof rec);
    fes_error err;
    int rc = fes_width_study_session(plant, ref, loop, 0.10, 1000.0, s, keep, &rec, &err);
    if (rc < 0)
        fail_msg("%s", err.msg);
    fes_ref_free(ref);
    /* the charge: every pulse's commanded current x commanded width */
    double q = 0, q_held = 0;
    double t_enter, t_fail;
    hold_from_trace(&rec, 0.10, 1000.0, &t_enter, &t_fail);
    int by_width = loop->actuation.actuate == FES_ACTUATE_WIDTH;
    size_t n_sat = 0;
    for (size_t k = 0; k < rec.np; k++) {
        q += rec.i_p[k] * rec.w_p[k] * 1e-3;
        if (isnan(t_fail) || rec.t_p[k] < t_fail)
            q_held += rec.i_p[k] * rec.w_p[k] * 1e-3;
        if (by_width) {
            /* widths within the limits, whole us, at the fixed current */
            assert_true(rec.w_p[k] >= loop->actuation.width_min_us);
            assert_true(rec.w_p[k] <= loop->actuation.width_max_us);
            fes_assert_abs(rec.w_p[k], floor(rec.w_p[k]), 0);
            fes_assert_abs(rec.i_p[k], loop->actuation.current_ma, 0);
            n_sat += rec.w_p[k] >= loop->actuation.width_max_us;
        } else {
            assert_true(rec.i_p[k] >= 0 && rec.i_p[k] <= loop->i_max_ma);
            fes_assert_abs(rec.w_p[k], loop->pulse_width_us, 0);
            n_sat += rec.i_p[k] >= loop->i_max_ma * (1 - 1e-9);
        }
    }
    assert_int_equal(s->n_pulses, rec.np);
    fes_assert_rel(s->charge_uc, q, 1e-12);
    fes_assert_rel(s->charge_held_uc, q_held, 1e-12);
    fes_assert_rel(s->charge_uc_per_s, q / (1e-3 * dur_ms), 1e-12);
    assert_int_equal(s->n_sat, n_sat);
    assert_int_equal(s->metrics.n_samples, rec.ns);
    if (isnan(t_enter))
        assert_true(s->hold.t_enter_ms != s->hold.t_enter_ms);
    else
        fes_assert_abs(s->hold.t_enter_ms, t_enter, 0);
    if (isnan(t_fail)) {
        assert_true(s->hold.t_fail_ms != s->hold.t_fail_ms);
    } else {
        fes_assert_abs(s->hold.t_fail_ms, t_fail, 0);
        fes_assert_abs(s->hold.held_ms, t_fail - t_enter, 0);
    }
    /* the MSE on the trace */
    double e2 = 0;
    for (size_t j = 0; j < rec.ns; j++)
        e2 += (rec.f_s[j] - rec.r_s[j]) * (rec.f_s[j] - rec.r_s[j]);
    fes_assert_rel(s->metrics.mse, e2 / (double)rec.ns, 1e-9);
    fes_assert_rel(s->metrics.rmse, sqrt(e2 / (double)rec.ns), 1e-9);
}

static fes_pid_gains gains_current = {0.0158, 0.0015, 0.0048};
static fes_pid_gains gains_width = {0.014, 0.013, 0.0};

static void sessions_agree_with_their_pulses_and_trace(void **state)
{
    (void)state;
    fes_params p;
    assert_int_equal(fes_params_preset("ding2007-fatigue", &p), FES_OK);
    fes_width_study_options o;
    fes_width_study_options_init(&o);
    double dur = 300000.0 * fes_test_scale();
    if (dur < 20000)
        dur = 20000;
    for (int a = 0; a < 2; a++) {
        fes_control_options loop;
        assert_int_equal(fes_width_study_loop(&p, &o, (fes_actuate)a, &loop, NULL), FES_OK);
        loop.gains = a ? gains_width : gains_current;
        fes_width_session s;
        /* 150 N: out of the width loop's reach on the fresh muscle (its first
         * pulses saturate) and lost by both under fatigue */
        check_session(&p, &loop, 150.0, dur, &s);
        /* the width loop from its first pulse; the current loop once tired */
        if (a || dur >= 300000)
            assert_true(s.n_sat > 0);
        if (a) {
            assert_true(s.width_max_us <= o.width_max_us);
            assert_true(s.width_min_us >= o.width_min_us);
        } else {
            assert_true(s.current_max_ma <= o.i_max_ma);
        }
        if (dur >= 300000) {
            /* both lose 150 N well before 300 s and end saturated */
            assert_false(s.hold.held_to_end);
            assert_true(s.hold.t_fail_ms < 200000);
            assert_true(s.t_sat_from_ms >= 0);
            assert_true(s.t_sat_from_ms <= s.hold.t_fail_ms);
        }
    }
}

static void without_fatigue_the_hold_lasts(void **state)
{
    (void)state;
    fes_params p;
    assert_int_equal(fes_params_preset("ding2007", &p), FES_OK);
    fes_width_study_options o;
    fes_width_study_options_init(&o);
    for (int a = 0; a < 2; a++) {
        fes_control_options loop;
        assert_int_equal(fes_width_study_loop(&p, &o, (fes_actuate)a, &loop, NULL), FES_OK);
        loop.gains = a ? gains_width : gains_current;
        fes_width_session s;
        check_session(&p, &loop, 100.0, 60000.0, &s);
        assert_true(s.hold.held_to_end);
        fes_assert_abs(s.hold.held_ms, 60000.0 - s.hold.t_enter_ms, 0);
        assert_true(s.hold.t_enter_ms < 1000);
        assert_true(s.t_sat_from_ms != s.t_sat_from_ms);
        fes_assert_rel(s.charge_held_uc, s.charge_uc, 0);
    }
}

/* ====================================================================== */
/* The whole comparison                                                   */
/* ====================================================================== */

static void the_comparison_runs_both_loops(void **state)
{
    (void)state;
    fes_params p;
    assert_int_equal(fes_params_preset("ding2007-fatigue", &p), FES_OK);
    fes_width_study_options o;
    fes_width_study_options_init(&o);
    o.scale = 0.1 * fes_test_scale();
    static fes_width_study_result r, r2;
    fes_error err;
    int rc = fes_width_study_run(&p, &o, NULL, &r, &err);
    if (rc < 0)
        fail_msg("%s", err.msg);
    for (int a = 0; a < FES_WIDTH_STUDY_NACT; a++) {
        assert_int_equal(r.loop[a].actuation.actuate, a);
        /* the tuned gains inside the box of the rule */
        const fes_pid_gains *g = &r.tuned[a].gains;
        assert_true(g->Kp >= 0 && g->Kp <= r.box_ub[a][0]);
        assert_true(g->Ki >= 0 && g->Ki <= r.box_ub[a][1]);
        assert_true(g->Kd >= 0 && g->Kd <= r.box_ub[a][2]);
        for (int k = 0; k < FES_WIDTH_STUDY_NREF; k++) {
            const fes_width_session *s = &r.s[a][k];
            assert_true(s->n_pulses > 0);
            assert_true(s->charge_uc > 0);
            fes_assert_abs(s->metrics.duration_ms, r.duration_ms[k], 0);
        }
    }
    /* 10 s x 0.1, but at least two times out of the band */
    fes_assert_abs(r.duration_ms[0], 2000.0, 0);
    /* the same seed, the same numbers; threads do not matter */
    o.n_threads = 2;
    assert_int_equal(fes_width_study_run(&p, &o, NULL, &r2, &err), FES_OK);
    fes_assert_abs(r2.s[1][1].charge_uc, r.s[1][1].charge_uc, 0);
    fes_assert_abs(r2.tuned[0].gains.Kp, r.tuned[0].gains.Kp, 0);
}

static void bad_input_is_refused(void **state)
{
    (void)state;
    fes_params p, paper;
    assert_int_equal(fes_params_preset("ding2007-fatigue", &p), FES_OK);
    assert_int_equal(fes_params_preset("paper", &paper), FES_OK);
    fes_width_study_options o;
    fes_width_study_options_init(&o);
    static fes_width_study_result r;
    fes_error err;
    fes_control_options loop;
    /* a model without width block */
    assert_int_equal(fes_width_study_run(&paper, &o, NULL, &r, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "width block"));
    assert_int_equal(fes_width_study_loop(&paper, &o, FES_ACTUATE_CURRENT, &loop, &err),
                     FES_EINVAL);
    /* a fixed current above the limit */
    fes_width_study_options b = o;
    b.current_ma = 131.0;
    assert_int_equal(fes_width_study_loop(&p, &b, FES_ACTUATE_WIDTH, &loop, &err), FES_EINVAL);
    assert_int_equal(fes_width_study_run(&p, &b, NULL, &r, &err), FES_EINVAL);
    /* width limits the wrong way round */
    b = o;
    b.width_min_us = 500.0;
    b.width_max_us = 400.0;
    assert_int_equal(fes_width_study_run(&p, &b, NULL, &r, &err), FES_EINVAL);
    /* a band, a length, a scale */
    b = o;
    b.band = 1.5;
    assert_int_equal(fes_width_study_run(&p, &b, NULL, &r, &err), FES_EINVAL);
    b = o;
    b.hold_ms = -1.0;
    assert_int_equal(fes_width_study_run(&p, &b, NULL, &r, &err), FES_EINVAL);
    b = o;
    b.scale = 2.0;
    assert_int_equal(fes_width_study_run(&p, &b, NULL, &r, &err), FES_EINVAL);
    b = o;
    b.period_ms = NAN;
    assert_int_equal(fes_width_study_run(&p, &b, NULL, &r, &err), FES_EINVAL);
}

static int abort_at_pulse_3(const fes_control_event *ev, double mean_n, void *ctx)
{
    size_t *n = ctx;
    (void)mean_n;
    if (ev->kind == FES_CONTROL_EVENT_PULSE && ++*n == 3)
        return -1;
    return 0;
}

static void aborts_and_allocation_failures_leak_nothing(void **state)
{
    (void)state;
    fes_params p;
    assert_int_equal(fes_params_preset("ding2007-fatigue", &p), FES_OK);
    fes_width_study_options o;
    fes_width_study_options_init(&o);
    fes_control_options loop;
    assert_int_equal(fes_width_study_loop(&p, &o, FES_ACTUATE_WIDTH, &loop, NULL), FES_OK);
    loop.gains = gains_width;
    fes_ref *ref = fes_ref_alloc();
    assert_non_null(ref);
    assert_int_equal(fes_ref_add_hold(ref, 100.0, 1000.0, NULL), FES_OK);
    fes_width_session s;
    size_t n = 0;
    fes_error err;
    assert_int_equal(fes_width_study_session(&p, ref, &loop, 0.1, 100.0, &s, abort_at_pulse_3,
                                             &n, &err),
                     FES_EBADFUNC);
    assert_int_equal(n, 3);
    size_t live = fes_alloc_live();
    for (size_t k = 1; k <= 8; k++) {
        fes_alloc_fail_at(k);
        int rc = fes_width_study_session(&p, ref, &loop, 0.1, 100.0, &s, NULL, NULL, NULL);
        fes_alloc_fail_at(0);
        assert_true(rc == FES_ENOMEM || rc == FES_OK);
        assert_int_equal(fes_alloc_live(), live);
    }
    fes_ref_free(ref);
    /* the whole comparison, shortened */
    o.scale = 0.01;
    static fes_width_study_result r;
    live = fes_alloc_live();
    int rc = FES_ENOMEM;
    for (size_t k = 1; k <= 200 && rc == FES_ENOMEM; k++) {
        fes_alloc_fail_at(k);
        rc = fes_width_study_run(&p, &o, NULL, &r, NULL);
        fes_alloc_fail_at(0);
        assert_true(rc == FES_ENOMEM || rc == FES_OK);
        assert_int_equal(fes_alloc_live(), live);
    }
    assert_int_equal(rc, FES_OK);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(band_hold_known_answer),
        cmocka_unit_test(band_hold_edges),
        cmocka_unit_test(sessions_agree_with_their_pulses_and_trace),
        cmocka_unit_test(without_fatigue_the_hold_lasts),
        cmocka_unit_test(the_comparison_runs_both_loops),
        cmocka_unit_test(bad_input_is_refused),
        cmocka_unit_test(aborts_and_allocation_failures_leak_nothing),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
