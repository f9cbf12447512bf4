/*
 * test_limits.c - numerical limits: extreme but valid parameters give
 * finite results or a clear error, never a NaN or an infinity handed out as
 * a result; and a long session allocates nothing once it is set up (the
 * hot paths of an hour at 50 Hz).
 *
 * The grid crosses each base parameter's extremes (very short and very long
 * time constants, tiny and huge A, Km near 0 and huge, R0 at 1 and huge)
 * with a dense and a sparse train, through fes_run (fes simulate), and
 * through the closed loop (fes control) with the safe and the paper's
 * limits. A run must either be refused by its init/set with FES_EINVAL and
 * a message, or produce only finite samples and end with FES_OK, or stop
 * with FES_ERANGE (the CLI's "became non-finite" error) without having
 * yielded a non-finite value.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fes/control.h"
#include "fes/sim.h"
#include "fes/train.h"
#include "fes_internal.h"
#include "test_util.h"

/* ---- an hour at 50 Hz allocates nothing ---- */

static double hour_ms(void)
{
    /* an hour; at least 6 minutes in the instrumented passes */
    double s = fes_test_scale();
    return 3600000.0 * (s < 0.1 ? 0.1 : s > 1 ? 1 : s);
}

static void an_hour_of_fes_run_allocates_nothing(void **state)
{
    (void)state;
    double dur = hour_ms();
    char spec[64];
    snprintf(spec, sizeof spec, "cft20:%.0f", dur);
    fes_train *tr = fes_train_alloc();
    assert_int_equal(fes_train_parse(tr, spec, NULL, NULL, NULL), FES_OK);
    fes_params p;
    fes_params_preset("ding2003-fatigue", &p);
    fes_alloc_reset();
    fes_run run;
    assert_int_equal(fes_run_init(&run, &p, tr, 0, 1.0, FES_NAN, NULL), FES_OK);
    fes_sample s;
    size_t n = 0;
    int rc;
    while ((rc = fes_run_next(&run, &s)) == FES_CONTINUE) {
        n++;
        if (!isfinite(s.force_n))
            fail_msg("sample %zu: force %g", n, s.force_n);
    }
    assert_int_equal(rc, FES_OK);
    assert_int_equal(n, (size_t)dur + 1);
    assert_int_equal(fes_alloc_count(), 0);
    print_message("limits: %zu samples of fes_run (%.0f min at 50 Hz, fatigue): 0 allocations\n",
                  n, dur / 60000.0);
    fes_train_free(tr);
}

static void a_long_closed_loop_allocates_nothing_after_set(void **state)
{
    (void)state;
    double dur = hour_ms() / 6; /* ten minutes: the loop is fes_sim's steps and pulses */
    fes_params p;
    fes_params_preset("hmed2018", &p);
    fes_ref *ref = fes_ref_alloc();
    for (int i = 0; i < 6; i++)
        assert_int_equal(fes_ref_add_hold(ref, 40.0 + 15.0 * (i % 4), dur / 6, NULL), FES_OK);
    fes_control_options o;
    fes_control_options_init(&o);
    o.noise_sd_n = 2.0;
    o.delay_pulses = 1;
    o.pid.rate_max = 0.2;
    fes_control *c = fes_control_alloc();
    assert_int_equal(fes_control_set(c, &p, ref, &o, NULL), FES_OK);
    fes_alloc_reset();
    fes_control_event ev;
    size_t pulses = 0;
    int rc;
    while ((rc = fes_control_next(c, &ev)) == FES_CONTINUE)
        pulses += ev.kind == FES_CONTROL_EVENT_PULSE;
    assert_int_equal(rc, FES_OK);
    assert_int_equal(fes_alloc_count(), 0);
    /* and a replay with other gains (the tuning hot path) neither */
    fes_pid_gains g = {0.05, 0.002, 0.1};
    assert_int_equal(fes_control_set_gains(c, &g, NULL), FES_OK);
    assert_int_equal(fes_control_run(c), FES_OK);
    assert_int_equal(fes_alloc_count(), 0);
    print_message("limits: %zu pulses of the closed loop (%.0f min): 0 allocations\n", pulses,
                  dur / 60000.0);
    fes_control_free(c);
    fes_ref_free(ref);
}

/* ---- extreme parameters ---- */

typedef struct extreme {
    const char *what;
    double A, tau1, tau2, Km, R0, tau_c;
} extreme;

/* Around the paper's muscle (A 1.755, tau1 68.32, tau2 102.2, Km 0.5631,
 * R0 1.6031, tau_c 20), one parameter at a time, then together. */
static const extreme grid[] = {
    {"paper", 1.755, 68.32, 102.2, 0.5631, 1.6031, 20},
    {"tau1 4e-5 ms (the shortest the smallest step follows)", 1.755, 4e-5, 102.2, 0.5631, 1.6031, 20},
    {"tau1 1e-6 ms (refused)", 1.755, 1e-6, 102.2, 0.5631, 1.6031, 20},
    {"tau1 0.05 ms", 1.755, 0.05, 102.2, 0.5631, 1.6031, 20},
    {"tau1 1e6 ms", 1.755, 1e6, 102.2, 0.5631, 1.6031, 20},
    {"tau1 1e300 ms", 1.755, 1e300, 102.2, 0.5631, 1.6031, 20},
    {"tau2 0", 1.755, 68.32, 0, 0.5631, 1.6031, 20},
    {"tau2 1e7 ms", 1.755, 68.32, 1e7, 0.5631, 1.6031, 20},
    {"tau2 1e300 ms", 1.755, 68.32, 1e300, 0.5631, 1.6031, 20},
    {"tau_c 1e-3 ms", 1.755, 68.32, 102.2, 0.5631, 1.6031, 1e-3},
    {"tau_c 1e-300 ms", 1.755, 68.32, 102.2, 0.5631, 1.6031, 1e-300},
    {"tau_c 1e6 ms", 1.755, 68.32, 102.2, 0.5631, 1.6031, 1e6},
    {"tau_c 1e300 ms", 1.755, 68.32, 102.2, 0.5631, 1.6031, 1e300},
    {"A 1e-300", 1e-300, 68.32, 102.2, 0.5631, 1.6031, 20},
    {"A 1e6", 1e6, 68.32, 102.2, 0.5631, 1.6031, 20},
    {"A 1e300", 1e300, 68.32, 102.2, 0.5631, 1.6031, 20},
    {"A 1.7e308", 1.7e308, 68.32, 102.2, 0.5631, 1.6031, 20},
    {"Km 1e-300", 1.755, 68.32, 102.2, 1e-300, 1.6031, 20},
    {"Km 1e-9", 1.755, 68.32, 102.2, 1e-9, 1.6031, 20},
    {"Km 1e6", 1.755, 68.32, 102.2, 1e6, 1.6031, 20},
    {"Km 1e300", 1.755, 68.32, 102.2, 1e300, 1.6031, 20},
    {"R0 1", 1.755, 68.32, 102.2, 0.5631, 1, 20},
    {"R0 1 + 1e-15", 1.755, 68.32, 102.2, 0.5631, 1 + 1e-15, 20},
    {"R0 1e6", 1.755, 68.32, 102.2, 0.5631, 1e6, 20},
    {"R0 1e300", 1.755, 68.32, 102.2, 0.5631, 1e300, 20},
    {"R0 1.7e308", 1.755, 68.32, 102.2, 0.5631, 1.7e308, 20},
    {"all tiny", 1e-300, 4e-5, 0, 1e-300, 1, 1e-300},
    {"all huge", 1e300, 1e300, 1e300, 1e300, 1e300, 1e300},
    {"huge A, short tau1, tiny Km, huge R0", 1e300, 1e-3, 1e300, 1e-300, 1e300, 1e-3},
};

typedef struct outcome {
    size_t refused, finite, erange;
} outcome;

/* Play the train on p with fes_run: refused, finite, or stopped (ERANGE). */
static void run_extreme(const extreme *x, const fes_params *p, const char *spec, outcome *out)
{
    fes_train *tr = fes_train_alloc();
    assert_int_equal(fes_train_parse(tr, spec, NULL, NULL, NULL), FES_OK);
    fes_run run;
    fes_error err;
    fes_error_clear(&err);
    int rc = fes_run_init(&run, p, tr, 0, 1.0, FES_NAN, &err);
    if (rc < 0) {
        if (rc != FES_EINVAL || !err.msg[0])
            fail_msg("%s, %s: init returned %d without a message", x->what, spec, rc);
        out->refused++;
    } else {
        fes_sample s;
        while ((rc = fes_run_next(&run, &s)) == FES_CONTINUE)
            if (!(isfinite(s.force_n) && isfinite(s.cn) && isfinite(s.stim) && isfinite(s.A) &&
                  isfinite(s.tau1_ms) && isfinite(s.Km)))
                fail_msg("%s, %s: sample at %g ms: F %g cn %g stim %g", x->what, spec, s.t_ms,
                         s.force_n, s.cn, s.stim);
        if (rc == FES_OK)
            out->finite++;
        else if (rc == FES_ERANGE)
            out->erange++;
        else
            fail_msg("%s, %s: fes_run_next returned %d", x->what, spec, rc);
    }
    fes_train_free(tr);
}

/* The closed loop on p: refused, finite, or stopped (ERANGE). */
static void loop_extreme(const extreme *x, const fes_params *p, int paper, outcome *out)
{
    fes_ref *ref = fes_ref_alloc();
    assert_int_equal(fes_ref_parse(ref, "100@250,150@150", NULL, NULL, NULL), FES_OK);
    fes_control_options o;
    fes_control_options_init(&o);
    if (paper) {
        fes_pid_options_paper(&o.pid);
        o.volts_per_ma = 0.01;
        o.pulse_width_us = 300;
    }
    fes_control *c = fes_control_alloc();
    fes_error err;
    fes_error_clear(&err);
    int rc = fes_control_set(c, p, ref, &o, &err);
    if (rc < 0) {
        if (rc != FES_EINVAL || !err.msg[0])
            fail_msg("%s: control set returned %d without a message", x->what, rc);
        out->refused++;
    } else {
        fes_control_event ev;
        while ((rc = fes_control_next(c, &ev)) == FES_CONTINUE) {
            if (ev.kind == FES_CONTROL_EVENT_SAMPLE) {
                const fes_control_sample *s = &ev.sample;
                if (!(isfinite(s->force_n) && isfinite(s->alpha) && isfinite(s->current_ma) &&
                      isfinite(s->stim)))
                    fail_msg("%s%s: sample at %g ms: F %g alpha %g I %g stim %g", x->what,
                             paper ? " (paper)" : "", s->t_ms, s->force_n, s->alpha,
                             s->current_ma, s->stim);
            } else {
                const fes_control_pulse *q = &ev.pulse;
                /* the measured force and the error may be whatever the sensor
                 * gave; what is written and delivered must be finite */
                if (!(isfinite(q->force_n) && isfinite(q->alpha) && isfinite(q->current_ma) &&
                      (isnan(o.volts_per_ma) || isfinite(q->voltage_v))))
                    fail_msg("%s%s: pulse %zu: F %g alpha %g I %g V %g", x->what,
                             paper ? " (paper)" : "", q->k, q->force_n, q->alpha,
                             q->current_ma, q->voltage_v);
            }
        }
        if (rc == FES_OK)
            out->finite++;
        else if (rc == FES_ERANGE)
            out->erange++;
        else
            fail_msg("%s: fes_control_next returned %d", x->what, rc);
    }
    fes_control_free(c);
    fes_ref_free(ref);
}

static void extreme_parameters_give_finite_results_or_an_error(void **state)
{
    (void)state;
    outcome sim = {0, 0, 0}, loop = {0, 0, 0};
    size_t n = sizeof grid / sizeof grid[0];
    for (size_t i = 0; i < n; i++) {
        const extreme *x = &grid[i];
        fes_params p;
        memset(&p, 0, sizeof p);
        p.A = x->A;
        p.tau1_ms = x->tau1;
        p.tau2_ms = x->tau2;
        p.Km = x->Km;
        p.R0 = x->R0;
        p.tau_c_ms = x->tau_c;
        assert_int_equal(fes_params_validate(&p, NULL), FES_OK); /* valid, if extreme */
        run_extreme(x, &p, "cft20:700,rest:500", &sim);
        run_extreme(x, &p, "cft5:200,rest:100,dft30:200", &sim);
        loop_extreme(x, &p, 0, &loop);
        loop_extreme(x, &p, 1, &loop);
    }
    print_message("limits: %zu extreme parameter sets: fes_run %zu finite, %zu refused, %zu "
                  "stopped (ERANGE); closed loop %zu finite, %zu refused, %zu stopped\n",
                  n, sim.finite, sim.refused, sim.erange, loop.finite, loop.refused,
                  loop.erange);
    assert_true(sim.finite > 0 && sim.refused > 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(an_hour_of_fes_run_allocates_nothing),
        cmocka_unit_test(a_long_closed_loop_allocates_nothing_after_set),
        cmocka_unit_test(extreme_parameters_give_finite_results_or_an_error),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
