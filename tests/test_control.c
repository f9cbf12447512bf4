/*
 * test_control.c - the closed loop (hand-checked first pulses, pulse and
 * sample times, delay, noise, recruitment, faults, no allocation), every
 * metric on cases with a known answer, and the paper's loop against an
 * independent rk8pd closed loop. The references are test_ref.c's.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fes/control.h"
#include "fes/io.h"
#include "fes/sim.h"
#include "fes_internal.h"
#include "ref_ding.h"
#include "test_util.h"

#define KP FES_PID_TABLE1_KP
#define KI FES_PID_TABLE1_KI
#define KD FES_PID_TABLE1_KD

/* ---- helpers ---- */

static fes_ref *ref_of(const char *spec)
{
    fes_ref *r = fes_ref_alloc();
    assert_non_null(r);
    fes_error err;
    if (fes_ref_parse(r, spec, NULL, NULL, &err) != FES_OK)
        fail_msg("ref '%s': %s", spec, err.msg);
    return r;
}

static fes_control_options paper_options(void)
{
    fes_control_options o;
    fes_control_options_init(&o);
    fes_pid_options_paper(&o.pid);
    return o;
}

/* A whole session's events. */
typedef struct trace {
    size_t np, ns;
    fes_control_pulse pulse[400];
    fes_control_sample sample[3002];
} trace;

static trace tr_a, tr_b; /* static: too big for the stack of a test */

static fes_control *session(const char *model, const char *spec, const fes_control_options *o)
{
    fes_params p;
    assert_int_equal(fes_params_preset(model, &p), FES_OK);
    fes_ref *r = ref_of(spec);
    fes_control *c = fes_control_alloc();
    fes_error err;
    if (fes_control_set(c, &p, r, o, &err) != FES_OK)
        fail_msg("set: %s", err.msg);
    fes_ref_free(r);
    return c;
}

static void play(fes_control *c, trace *t)
{
    memset(t, 0, sizeof *t);
    fes_control_event ev;
    int rc;
    assert_int_equal(fes_control_start(c), FES_OK);
    while ((rc = fes_control_next(c, &ev)) == FES_CONTINUE) {
        if (ev.kind == FES_CONTROL_EVENT_PULSE) {
            assert_true(t->np < 400);
            t->pulse[t->np++] = ev.pulse;
        } else {
            assert_true(t->ns < 3002);
            t->sample[t->ns++] = ev.sample;
        }
    }
    assert_int_equal(rc, FES_OK);
}

/* Field by field (struct padding is not part of a trace). */
static int same_double(double x, double y) { return memcmp(&x, &y, sizeof x) == 0; }

static void assert_same_trace(const trace *a, const trace *b)
{
    assert_int_equal(a->np, b->np);
    assert_int_equal(a->ns, b->ns);
    for (size_t k = 0; k < a->np; k++) {
        const fes_control_pulse *x = &a->pulse[k], *y = &b->pulse[k];
        assert_int_equal(x->k, y->k);
        assert_int_equal(x->faulted, y->faulted);
        assert_true(same_double(x->t_ms, y->t_ms) && same_double(x->ref_n, y->ref_n) &&
                    same_double(x->force_n, y->force_n) &&
                    same_double(x->measured_n, y->measured_n) &&
                    same_double(x->error_n, y->error_n) &&
                    same_double(x->alpha_cmd, y->alpha_cmd) && same_double(x->alpha, y->alpha) &&
                    same_double(x->current_ma, y->current_ma) &&
                    same_double(x->scale, y->scale) && same_double(x->voltage_v, y->voltage_v) &&
                    same_double(x->charge_uc, y->charge_uc));
    }
    for (size_t j = 0; j < a->ns; j++) {
        const fes_control_sample *x = &a->sample[j], *y = &b->sample[j];
        assert_true(same_double(x->t_ms, y->t_ms) && same_double(x->ref_n, y->ref_n) &&
                    same_double(x->force_n, y->force_n) && same_double(x->alpha, y->alpha) &&
                    same_double(x->current_ma, y->current_ma) && same_double(x->stim, y->stim));
    }
}

static fes_control_metrics metrics(const fes_control *c)
{
    fes_control_metrics m;
    assert_int_equal(fes_control_get_metrics(c, &m), FES_OK);
    return m;
}

static void first_pulses_follow_eq8_by_hand(void **state)
{
    (void)state;
    fes_control_options o = paper_options();
    fes_control *c = session("paper", "80@1000", &o);
    play(c, &tr_a);
    assert_int_equal(tr_a.np, 50);
    assert_int_equal(tr_a.ns, 1001);
    /* Pulse 0: from rest, e = 80, alpha = (Kp + Ki + Kd) 80 (the kick). */
    const fes_control_pulse *p0 = &tr_a.pulse[0];
    fes_assert_abs(p0->t_ms, 0, 0);
    fes_assert_abs(p0->force_n, 0, 0);
    fes_assert_rel(p0->alpha, 80 * (KP + KI + KD), 1e-15);
    fes_assert_rel(p0->alpha, 19.664, 1e-12);
    fes_assert_rel(p0->current_ma, 19.664 * 50, 1e-12);
    /* The sample at 0 already shows pulse 0 (right-continuous). */
    fes_assert_abs(tr_a.sample[0].alpha, p0->alpha, 0);
    fes_assert_rel(tr_a.sample[0].stim, 19.664 / 20.0, 1e-12);
    /* The force at 20 ms is the open-loop response to that one pulse. */
    fes_params p;
    fes_params_preset("paper", &p);
    fes_train *tr = fes_train_alloc();
    fes_train_add_pulse(tr, 0, p0->alpha, FES_NAN, NULL);
    double t[21], f[21];
    for (int j = 0; j <= 20; j++)
        t[j] = j; /* the loop's 1 ms grid, so the same steps */
    fes_sim_eval(&p, tr, 0, t, 21, f, NULL, NULL);
    fes_assert_abs(tr_a.pulse[1].force_n, f[20], 0);
    /* Pulses 1 and 2 by hand, from the force the loop measured. */
    double e0 = 80, e1 = 80 - tr_a.pulse[1].force_n, e2 = 80 - tr_a.pulse[2].force_n;
    double a1 = KP * e1 + KI * (e0 + e1) + KD * (e1 - e0);
    double a2 = KP * e2 + KI * (e0 + e1 + e2) + KD * (e2 - e1);
    fes_assert_abs(tr_a.pulse[1].alpha, fmax(a1, 0), 1e-12);
    fes_assert_abs(tr_a.pulse[2].alpha, fmax(a2, 0), 1e-12);
    fes_assert_abs(tr_a.pulse[1].error_n, e1, 0);
    /* alpha and current are held on the grid until the next pulse. */
    for (size_t j = 0; j < 20; j++)
        fes_assert_abs(tr_a.sample[j].alpha, p0->alpha, 0);
    fes_assert_abs(tr_a.sample[20].alpha, tr_a.pulse[1].alpha, 0);
    /* The default controller: no kick, the first pulse at the limit. */
    fes_control_options d;
    fes_control_options_init(&d);
    fes_control *c2 = session("paper", "80@1000", &d);
    play(c2, &tr_b);
    fes_assert_abs(tr_b.pulse[0].alpha, 2.6, 0);
    fes_assert_abs(tr_b.pulse[0].current_ma, 130, 1e-12);
    fes_train_free(tr);
    fes_control_free(c);
    fes_control_free(c2);
}

static void pulses_sit_at_k_t_below_d(void **state)
{
    (void)state;
    static const struct {
        double T;
        const char *ref;
        size_t np, ns;
    } cases[] = {
        {20, "80@1000", 50, 1001},   {30, "80@1000", 34, 1001}, {33.3, "80@1000", 31, 1001},
        {1000, "80@1000", 1, 1001},  {7, "50@20.5", 3, 21},     {0.5, "50@3", 6, 4},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        fes_control_options o;
        fes_control_options_init(&o);
        o.period_ms = cases[i].T;
        fes_control *c = session("paper", cases[i].ref, &o);
        assert_int_equal(fes_control_n_pulses(c), cases[i].np);
        assert_int_equal(fes_control_n_samples(c), cases[i].ns);
        play(c, &tr_a);
        assert_int_equal(tr_a.np, cases[i].np);
        assert_int_equal(tr_a.ns, cases[i].ns);
        for (size_t k = 0; k < tr_a.np; k++)
            fes_assert_abs(tr_a.pulse[k].t_ms, (double)k * cases[i].T, 0);
        for (size_t j = 0; j < tr_a.ns; j++)
            fes_assert_abs(tr_a.sample[j].t_ms, (double)j, 0);
        fes_control_free(c);
    }
}

static void delay_shifts_the_commands_by_whole_pulses(void **state)
{
    (void)state;
    fes_control_options o;
    fes_control_options_init(&o);
    o.delay_pulses = 3;
    fes_control *c = session("paper", "100@1000", &o);
    play(c, &tr_a);
    for (size_t k = 0; k < tr_a.np; k++) {
        double want = k < 3 ? 0.0 : tr_a.pulse[k - 3].alpha_cmd;
        fes_assert_abs(tr_a.pulse[k].alpha, want, 0);
    }
    fes_assert_abs(tr_a.pulse[0].alpha_cmd, 2.6, 0);
    /* The muscle gets nothing for 3 pulses: no force before 60 ms. */
    fes_assert_abs(tr_a.sample[60].force_n, 0, 0);
    assert_true(tr_a.sample[61].force_n > 0);
    /* A delay longer than the session is refused. */
    fes_params p;
    fes_params_preset("paper", &p);
    fes_ref *r = ref_of("100@100");
    o.delay_pulses = 6;
    fes_error err;
    assert_int_equal(fes_control_set(c, &p, r, &o, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "only 5"));
    assert_int_equal(fes_control_start(c), FES_ESTATE);
    fes_ref_free(r);
    fes_control_free(c);
}

static void noise_is_reproducible_by_seed_and_spares_the_metrics(void **state)
{
    (void)state;
    fes_control_options o;
    fes_control_options_init(&o);
    o.noise_sd_n = 2.5;
    o.noise_seed = 7;
    fes_control *c = session("paper", "90@600", &o);
    play(c, &tr_a);
    play(c, &tr_b); /* a restart replays the same noise */
    assert_same_trace(&tr_a, &tr_b);
    fes_control *c2 = session("paper", "90@600", &o);
    play(c2, &tr_b);
    assert_same_trace(&tr_a, &tr_b);
    o.noise_seed = 8;
    fes_control *c3 = session("paper", "90@600", &o);
    play(c3, &tr_b);
    assert_true(tr_a.pulse[1].measured_n != tr_b.pulse[1].measured_n);
    /* The measurement is the force plus noise; the metrics use the force. */
    double sum = 0, sq = 0, mse = 0;
    for (size_t k = 0; k < tr_a.np; k++) {
        double n = tr_a.pulse[k].measured_n - tr_a.pulse[k].force_n;
        fes_assert_abs(tr_a.pulse[k].error_n, tr_a.pulse[k].ref_n - tr_a.pulse[k].measured_n, 0);
        sum += n;
        sq += n * n;
    }
    assert_true(fabs(sum / (double)tr_a.np) < 2.5);
    assert_true(sq / (double)tr_a.np > 0.5 && sq / (double)tr_a.np < 20);
    for (size_t j = 0; j < tr_a.ns; j++)
        mse += (tr_a.sample[j].ref_n - tr_a.sample[j].force_n) *
               (tr_a.sample[j].ref_n - tr_a.sample[j].force_n);
    fes_control_metrics m = metrics(c);
    fes_assert_rel(m.mse, mse / (double)tr_a.ns, 1e-13);
    fes_control_free(c);
    fes_control_free(c2);
    fes_control_free(c3);
}

static void recruitment_maps_alpha_to_current_through_the_inverse(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("hmed2018", &p);
    const fes_recruitment *rc = &p.recruitment;
    fes_control_options o;
    fes_control_options_init(&o);
    o.pid.alpha_max = fes_ctl_alpha_max_for(&p, o.i_ident_ma, o.i_max_ma);
    fes_assert_rel(o.pid.alpha_max, fes_recruit_lambda(rc, 130), 1e-15);
    fes_control *c = session("hmed2018", "150@800", &o);
    play(c, &tr_a);
    int saw_max = 0, saw_mid = 0;
    for (size_t k = 0; k < tr_a.np; k++) {
        const fes_control_pulse *q = &tr_a.pulse[k];
        assert_true(q->current_ma >= 0 && q->current_ma <= 130);
        if (q->alpha == 0) {
            fes_assert_abs(q->current_ma, 0, 0);
            fes_assert_abs(q->scale, 0, 0);
            continue;
        }
        double want = fmin(fes_recruit_current(rc, q->alpha), 130);
        fes_assert_rel(q->current_ma, want, 1e-14);
        fes_assert_rel(q->scale, fes_recruit_lambda(rc, q->current_ma), 1e-15);
        fes_assert_rel(q->scale, q->alpha, 1e-9); /* lambda(lambda^-1(alpha)) */
        saw_max |= q->current_ma == 130;
        saw_mid |= q->current_ma > 20 && q->current_ma < 125;
    }
    assert_true(saw_max && saw_mid);
    /* Above the curve's supremum ar (1 + cr) the current is capped at i_max. */
    o.pid.alpha_max = 2.0;
    fes_control *c2 = session("hmed2018", "400@100", &o);
    play(c2, &tr_b);
    fes_assert_abs(tr_b.pulse[0].alpha, 2.0, 0);
    fes_assert_abs(tr_b.pulse[0].current_ma, 130, 0);
    fes_assert_rel(tr_b.pulse[0].scale, fes_recruit_lambda(rc, 130), 1e-15);
    fes_control_free(c);
    fes_control_free(c2);
}

static int nan_at_pulse_5(size_t k, double t_ms, double force_n, void *ctx, double *measured)
{
    (void)t_ms;
    (*(int *)ctx)++;
    *measured = k == 5 ? (double)NAN : force_n;
    return 0;
}

static int sensor_abort(size_t k, double t_ms, double force_n, void *ctx, double *measured)
{
    (void)t_ms;
    (void)ctx;
    *measured = force_n;
    return k == 2 ? -1 : 0;
}

static void a_non_finite_measurement_stops_stimulation_at_once(void **state)
{
    (void)state;
    int calls = 0;
    fes_control_options o;
    fes_control_options_init(&o);
    o.sensor = nan_at_pulse_5;
    o.sensor_ctx = &calls;
    o.delay_pulses = 2; /* queued commands must not be delivered either */
    fes_control *c = session("paper", "100@400", &o);
    play(c, &tr_a);
    assert_int_equal(calls, 20);
    for (size_t k = 0; k < tr_a.np; k++) {
        assert_int_equal(tr_a.pulse[k].faulted, k >= 5);
        if (k >= 5) {
            fes_assert_abs(tr_a.pulse[k].alpha, 0, 0);
            fes_assert_abs(tr_a.pulse[k].current_ma, 0, 0);
            fes_assert_abs(tr_a.pulse[k].alpha_cmd, 0, 0);
        }
    }
    assert_true(tr_a.pulse[4].alpha > 0);
    fes_control_metrics m = metrics(c);
    assert_int_equal(m.fault, FES_PID_FAULT_INPUT);
    assert_int_equal(m.fault_pulse, 5);
    fes_assert_abs(m.fault_t_ms, 100, 0);
    assert_true(fes_pid_faulted(fes_control_get_pid(c)));
    /* The force decays after the fault. */
    assert_true(tr_a.sample[400].force_n < tr_a.sample[150].force_n);
    /* A restart clears the fault (the NaN comes again at pulse 5). */
    play(c, &tr_b);
    assert_same_trace(&tr_a, &tr_b);
    /* A sensor that aborts ends the session with FES_EBADFUNC. */
    o.sensor = sensor_abort;
    fes_control *c2 = session("paper", "100@400", &o);
    int rc;
    while ((rc = fes_control_next(c2, NULL)) == FES_CONTINUE) {
    }
    assert_int_equal(rc, FES_EBADFUNC);
    assert_int_equal(fes_control_next(c2, NULL), FES_EBADFUNC);
    assert_int_equal(fes_control_run(c2), FES_EBADFUNC);
    fes_control_free(c);
    fes_control_free(c2);
}

static void sessions_replay_without_allocating(void **state)
{
    (void)state;
    fes_control_options o;
    fes_control_options_init(&o);
    o.noise_sd_n = 1.0;
    o.delay_pulses = 1;
    fes_control *c = session("paper", "80@1000,130@1000", &o);
    fes_control_metrics m0 = metrics(c);
    (void)m0;
    fes_alloc_reset();
    for (int i = 0; i < 5; i++) {
        fes_pid_gains g = {0.05 * i, 0.001 * i, 0.02 * i};
        assert_int_equal(fes_control_set_gains(c, &g, NULL), FES_OK);
        assert_int_equal(fes_control_run(c), FES_OK);
        fes_control_metrics m = metrics(c);
        assert_true(m.mse > 0);
    }
    assert_int_equal(fes_alloc_count(), 0);
    fes_pid_gains bad = {-1, 0, 0};
    fes_error err;
    assert_int_equal(fes_control_set_gains(c, &bad, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "Kp must be finite and >= 0"));
    fes_control_free(c);
}

static void set_rejects_every_bad_option(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    fes_ref *r = ref_of("80@100");
    fes_control *c = fes_control_alloc();
    static const char *const msgs[] = {
        "period 0 ms",         "period nan ms",       "i_ident 0 mA",
        "i_max -1 mA",         "noise sd -1 N",       "volts per mA 0 V/mA",
        "pulse width -5 us",   "Kd must be finite",   "alpha_max must be > alpha_min",
        "alpha_min must be finite and >= 0",
    };
    for (int i = 0; i < 10; i++) {
        fes_control_options o;
        fes_control_options_init(&o);
        switch (i) {
        case 0: o.period_ms = 0; break;
        case 1: o.period_ms = (double)NAN; break;
        case 2: o.i_ident_ma = 0; break;
        case 3: o.i_max_ma = -1; break;
        case 4: o.noise_sd_n = -1; break;
        case 5: o.volts_per_ma = 0; break;
        case 6: o.pulse_width_us = -5; break;
        case 7: o.gains.Kd = (double)NAN; break;
        case 8: o.pid.alpha_min = 3; break;
        default: o.pid.alpha_min = -0.5; break;
        }
        fes_error err;
        fes_error_clear(&err);
        assert_int_equal(fes_control_set(c, &p, r, &o, &err), FES_EINVAL);
        if (!strstr(err.msg, msgs[i]))
            fail_msg("case %d: '%s' lacks '%s'", i, err.msg, msgs[i]);
    }
    fes_ref *empty = fes_ref_alloc();
    assert_int_equal(fes_control_set(c, &p, empty, NULL, NULL), FES_EINVAL);
    p.tau1_ms = -1;
    assert_int_equal(fes_control_set(c, &p, r, NULL, NULL), FES_EINVAL);
    assert_int_equal(fes_control_next(c, NULL), FES_ESTATE);
    fes_control_metrics m;
    assert_int_equal(fes_control_get_metrics(c, &m), FES_ESTATE);
    assert_null(fes_control_get_pid(c));
    fes_ref_free(empty);
    fes_ref_free(r);
    fes_control_free(c);
    fes_control_free(NULL);
}

static void set_survives_allocation_failures(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    fes_ref *r = ref_of("80@100,120@100");
    fes_control_options o;
    fes_control_options_init(&o);
    o.noise_sd_n = 1;
    o.delay_pulses = 2;
    size_t live = fes_alloc_live();
    for (size_t k = 1; k < 20; k++) {
        fes_control *c = fes_control_alloc();
        fes_alloc_fail_at(k);
        int rc = c ? fes_control_set(c, &p, r, &o, NULL) : FES_ENOMEM;
        fes_alloc_fail_at(0);
        assert_true(rc == FES_OK || rc == FES_ENOMEM);
        if (rc == FES_OK)
            assert_int_equal(fes_control_run(c), FES_OK);
        fes_control_free(c);
        assert_int_equal(fes_alloc_live(), live);
    }
    fes_ref_free(r);
}

/* ---- metrics with known answers ---- */

static void metrics_of_no_stimulation_are_exact(void **state)
{
    (void)state;
    fes_control_options o;
    fes_control_options_init(&o);
    o.gains = (fes_pid_gains){0, 0, 0};
    o.pulse_width_us = 300;
    o.volts_per_ma = 0.02;
    fes_control *c = session("paper", "80@500,40@500", &o);
    play(c, &tr_a);
    fes_control_metrics m = metrics(c);
    /* F = 0: e = 80 on 0..499 (500 samples), 40 on 500..1000 (501). */
    fes_assert_rel(m.mse, (500 * 6400.0 + 501 * 1600.0) / 1001, 1e-15);
    fes_assert_rel(m.rmse, sqrt((500 * 6400.0 + 501 * 1600.0) / 1001), 1e-15);
    fes_assert_rel(m.iae, 499 * 80.0 + 60.0 + 500 * 40.0, 1e-15); /* trapezoids, N ms */
    assert_int_equal(m.n_samples, 1001);
    assert_int_equal(m.n_pulses, 50);
    fes_assert_abs(m.alpha_min, 0, 0);
    fes_assert_abs(m.alpha_max, 0, 0);
    fes_assert_abs(m.alpha_mean, 0, 0);
    fes_assert_abs(m.charge_total_uc, 0, 0);
    fes_assert_abs(m.voltage_max_v, 0, 0);
    assert_int_equal(fes_control_n_steps(c), 2);
    fes_control_step s;
    fes_control_get_step(c, 0, &s);
    fes_assert_abs(s.t_ms, 0, 0);
    fes_assert_abs(s.end_ms, 500, 0);
    fes_assert_abs(s.step_n, 80, 0);
    fes_assert_abs(s.overshoot_pct, 0, 0);
    assert_true(isnan(s.settle_ms)); /* never settles */
    fes_assert_abs(s.mse, 6400, 0);
    assert_int_equal(s.n_samples, 500);
    fes_control_get_step(c, 1, &s);
    fes_assert_abs(s.step_n, -40, 0);
    fes_assert_abs(s.overshoot_pct, 100, 1e-13); /* a step down that stays 40 N below */
    assert_int_equal(s.n_samples, 501);
    assert_true(isnan(s.settle_ms));
    assert_int_equal(fes_control_get_step(c, 2, &s), FES_EINVAL);
    fes_control_free(c);

    /* A zero reference at rest: no error, settled at once, no step. */
    c = session("paper", "0@200", &o);
    play(c, &tr_a);
    m = metrics(c);
    fes_assert_abs(m.mse, 0, 0);
    fes_assert_abs(m.iae, 0, 0);
    fes_control_get_step(c, 0, &s);
    fes_assert_abs(s.settle_ms, 0, 0);
    assert_true(isnan(s.overshoot_pct));
    fes_control_free(c);

    /* Adjacent equal pieces are one piece; a ramp belongs to none. */
    const double rt[] = {0, 100, 300, 300, 400}, rv[] = {0, 50, 50, 80, 80};
    fes_ref *r = fes_ref_alloc();
    for (size_t i = 0; i < 5; i++)
        assert_int_equal(fes_ref_add_knot(r, rt[i], rv[i], NULL), FES_OK);
    fes_params p;
    fes_params_preset("paper", &p);
    c = fes_control_alloc();
    fes_control_set(c, &p, r, &o, NULL);
    play(c, &tr_a);
    assert_int_equal(fes_control_n_steps(c), 2);
    fes_control_get_step(c, 0, &s);
    fes_assert_abs(s.t_ms, 100, 0);
    fes_assert_abs(s.step_n, 0, 0);    /* after a ramp: no step */
    assert_true(isnan(s.settle_ms)); /* band 2 % of 50 N, F = 0: never in it */
    fes_control_get_step(c, 1, &s);
    fes_assert_abs(s.step_n, 30, 0);
    fes_control_free(c);
    fes_ref_free(r);
    c = session("paper", "80@500,80@500", &o);
    assert_int_equal(fes_control_n_steps(c), 1);
    fes_control_free(c);
}

/* The metric definitions, computed here from an independent open-loop
 * simulation of the same (constant-amplitude) train. */
static void metrics_match_their_definitions_on_a_known_trace(void **state)
{
    (void)state;
    const double a = 0.3, ref_v = 59.5; /* the late ripple straddles 59.5 N */
    fes_control_options o;
    fes_control_options_init(&o);
    o.gains = (fes_pid_gains){0, 0, 0};
    o.pid.alpha_min = a; /* the PID's output is 0, limited to alpha_min: open loop */
    o.period_ms = 25;
    o.pulse_width_us = 400;
    o.volts_per_ma = 0.01;
    fes_control *c = session("paper", "59.5@800", &o);
    play(c, &tr_a);
    fes_control_metrics m = metrics(c);

    fes_params p;
    fes_params_preset("paper", &p);
    fes_train *tr = fes_train_alloc();
    fes_train_add_cft(tr, 25, 800, NULL);
    for (size_t k = 0; k < tr->n; k++)
        tr->alpha[k] = a;
    double t[801], f[801];
    for (int j = 0; j <= 800; j++)
        t[j] = j;
    fes_sim_eval(&p, tr, 0, t, 801, f, NULL, NULL);
    double sq = 0, iae = 0, exc = 0, settle = 0;
    int out_last = 0;
    for (int j = 0; j <= 800; j++) {
        fes_assert_abs(tr_a.sample[j].force_n, f[j], 1e-12);
        double e = ref_v - f[j];
        sq += e * e;
        if (j > 0)
            iae += 0.5 * (fabs(e) + fabs(ref_v - f[j - 1]));
        exc = fmax(exc, f[j] - ref_v);
        int out = fabs(e) > 0.02 * ref_v;
        if (!out && out_last)
            settle = j;
        out_last = out;
    }
    if (out_last)
        settle = (double)NAN;
    assert_true(exc > 0 && settle > 100); /* a case with both: it overshoots, then settles */
    fes_assert_rel(m.mse, sq / 801, 1e-13);
    fes_assert_rel(m.iae, iae, 1e-13);
    fes_assert_abs(m.alpha_min, a, 0);
    fes_assert_abs(m.alpha_max, a, 0);
    fes_assert_rel(m.alpha_mean, a, 1e-15);
    fes_assert_rel(m.alpha2_mean, a * a, 1e-15);
    fes_assert_rel(m.dalpha2_mean, a * a / 32, 1e-15); /* one step from 0, 32 pulses */
    fes_assert_rel(m.current_mean_ma, a * 50, 1e-15);
    fes_assert_rel(m.voltage_max_v, a * 50 * 0.01, 1e-15);
    fes_assert_rel(m.charge_mean_uc, a * 50 * 400 * 1e-3, 1e-15); /* mA x us = nC */
    fes_assert_rel(m.charge_max_uc, a * 50 * 0.4, 1e-15);
    fes_assert_rel(m.charge_total_uc, 32 * a * 50 * 0.4, 1e-14);
    fes_control_step s;
    fes_control_get_step(c, 0, &s);
    fes_assert_rel(s.overshoot_pct, 100 * exc / ref_v, 1e-13);
    assert_true(settle >= 0); /* not NaN: it settles */
    fes_assert_abs(s.settle_ms, settle, 0);
    fes_assert_rel(s.mse, m.mse, 1e-15);
    /* Without a width or a factor, charge and voltage are unknown. */
    o.pulse_width_us = (double)NAN;
    o.volts_per_ma = (double)NAN;
    fes_control *c2 = session("paper", "59.5@800", &o);
    fes_control_run(c2);
    m = metrics(c2);
    assert_true(isnan(m.charge_total_uc) && isnan(m.charge_mean_uc) && isnan(m.voltage_max_v));
    play(c2, &tr_b);
    assert_true(isnan(tr_b.pulse[3].voltage_v) && isnan(tr_b.pulse[3].charge_uc));
    fes_train_free(tr);
    fes_control_free(c);
    fes_control_free(c2);
}

static void default_limits_hold_in_every_output(void **state)
{
    (void)state;
    const char *refs[] = {"80@1000", "150@1000", "80@1000,130@1000,180@1000", "300@500"};
    for (int mode = 0; mode < 4; mode++)
        for (int i = 0; i < 4; i++) {
            fes_control_options o;
            fes_control_options_init(&o);
            if (mode & 1)
                o.pid.anti_windup = FES_PID_AW_BACKCALC;
            if (mode & 2) {
                o.noise_sd_n = 5;
                o.pid.derivative = FES_PID_D_ERROR;
                o.gains = (fes_pid_gains){0.5, 0.05, 0.5};
            }
            fes_control *c = session("paper", refs[i], &o);
            play(c, &tr_a);
            for (size_t k = 0; k < tr_a.np; k++)
                assert_true(tr_a.pulse[k].alpha >= 0 && tr_a.pulse[k].alpha <= 2.6 &&
                            tr_a.pulse[k].current_ma <= 130);
            for (size_t j = 0; j < tr_a.ns; j++)
                assert_true(tr_a.sample[j].alpha >= 0 && tr_a.sample[j].alpha <= 2.6);
            fes_control_metrics m = metrics(c);
            assert_true(m.alpha_max <= 2.6 && m.alpha_min >= 0 && m.current_max_ma <= 130);
            fes_control_free(c);
        }
}

/* ---- against an independent closed loop ---- */

static void paper_loop_matches_an_independent_rk8pd_closed_loop(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    const double g[3] = {KP, KI, KD};
    static double f[1001], a[64];
    for (int i = 0; i < 2; i++) {
        double level = i ? 150 : 120, dur = 1000;
        size_t np;
        assert_int_equal(ref_ding_closed_loop(&p, g, 1e9, 20, &level, &dur, 1, f, 1001, a, 64,
                                              &np, 1e-12),
                         0);
        fes_control_options o = paper_options();
        fes_control *c = session("paper", i ? "150@1000" : "120@1000", &o);
        play(c, &tr_a);
        assert_int_equal(np, tr_a.np);
        double worst = 0;
        for (size_t j = 0; j < 1001; j++)
            worst = fmax(worst, fabs(tr_a.sample[j].force_n - f[j]));
        if (!(worst < 1e-4)) /* the acceptance bound is 1e-3 N */
            fail_msg("%g N: max |F - rk8pd closed loop| = %g N", level, worst);
        for (size_t k = 0; k < np; k++)
            fes_assert_abs(tr_a.pulse[k].alpha, a[k], 1e-5);
        fes_control_free(c);
    }
}

/* 80 N and the staircase chatter at alpha = 0, so tiny differences grow:
 * check the law on our own force and the plant on our own alphas. */
static void chattering_cases_check_law_and_plant_separately(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    const char *refs[] = {"80@1000", "80@1000,130@1000,180@1000"};
    static double t[3001], f[3001];
    for (int i = 0; i < 2; i++) {
        fes_control_options o = paper_options();
        fes_control *c = session("paper", refs[i], &o);
        play(c, &tr_a);
        double sum = 0, e_prev = 0;
        int zeros = 0;
        fes_train *tr = fes_train_alloc();
        for (size_t k = 0; k < tr_a.np; k++) {
            const fes_control_pulse *q = &tr_a.pulse[k];
            double e = q->ref_n - q->force_n;
            sum += e;
            double u = KP * e + KI * sum + KD * (e - e_prev);
            e_prev = e;
            fes_assert_abs(q->alpha, fmax(u, 0), 1e-12 * fmax(1, fabs(u)));
            zeros += q->alpha == 0;
            fes_train_add_pulse(tr, q->t_ms, q->alpha, FES_NAN, NULL);
        }
        assert_true(zeros > 3); /* it does chatter at 0 */
        for (size_t j = 0; j < tr_a.ns; j++)
            t[j] = (double)j;
        assert_int_equal(ref_ding_eval(&p, tr, t, tr_a.ns, f, NULL, 1e-12), 0);
        for (size_t j = 0; j < tr_a.ns; j++)
            fes_assert_abs(tr_a.sample[j].force_n, f[j], 1e-4);
        fes_train_free(tr);
        fes_control_free(c);
    }
}

static void table1_gains_give_the_papers_mse(void **state)
{
    (void)state;
    const char *refs[] = {"80@1000", "120@1000", "150@1000"};
    double sum = 0;
    for (int i = 0; i < 3; i++) {
        fes_control_options o = paper_options();
        fes_control *c = session("paper", refs[i], &o);
        assert_int_equal(fes_control_run(c), FES_OK);
        sum += metrics(c).mse;
        fes_control_free(c);
    }
    fes_assert_abs(sum / 3, 466, 0.5); /* "about 466 N^2" (issue 4) */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(first_pulses_follow_eq8_by_hand),
        cmocka_unit_test(pulses_sit_at_k_t_below_d),
        cmocka_unit_test(delay_shifts_the_commands_by_whole_pulses),
        cmocka_unit_test(noise_is_reproducible_by_seed_and_spares_the_metrics),
        cmocka_unit_test(recruitment_maps_alpha_to_current_through_the_inverse),
        cmocka_unit_test(a_non_finite_measurement_stops_stimulation_at_once),
        cmocka_unit_test(sessions_replay_without_allocating),
        cmocka_unit_test(set_rejects_every_bad_option),
        cmocka_unit_test(set_survives_allocation_failures),
        cmocka_unit_test(metrics_of_no_stimulation_are_exact),
        cmocka_unit_test(metrics_match_their_definitions_on_a_known_trace),
        cmocka_unit_test(default_limits_hold_in_every_output),
        cmocka_unit_test(paper_loop_matches_an_independent_rk8pd_closed_loop),
        cmocka_unit_test(chattering_cases_check_law_and_plant_separately),
        cmocka_unit_test(table1_gains_give_the_papers_mse),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
