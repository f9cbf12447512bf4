/*
 * test_loop_sensitivity.c - why the real-time staircase test compares with
 * fes control exactly, up to the first timing anomaly, and not within a
 * force tolerance (docs/realtime.md, "Matching the offline loop").
 *
 * The paper's staircase loop (80, 130, 180 N; Table 1 gains, the default
 * safe PID, pulses every 20 ms) is replayed here with one timing anomaly of
 * the kind a loaded machine makes: at one pulse m, the measurement is the
 * force of a ms earlier (its own sample came in late), or the pulse fires
 * b ms late (its command came after the plant's next sample). Over every
 * m, the largest change of any later pulse's measured force and alpha is
 * printed and checked against bounds: one 1 ms anomaly moves later forces by
 * newtons and alpha by a large fraction of its range, because the loop
 * saturates and chatters at alpha = 0 early on. A tolerance wide enough for
 * that would accept a broken loop; equality would reject a correct one run
 * on a busy machine. Hence: exact before the first anomaly, and exact
 * replays of the run against its own inputs after it.
 *
 * The replay takes the controller step of the library (fes_ctl_step, the
 * one fes control and fes run take); without an anomaly it must be
 * fes_control's own loop bit for bit, which is checked against
 * fes_control itself, and an anomaly at pulse m must leave every pulse
 * before m as it was.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/control.h"
#include "fes/ctl.h"
#include "fes/model.h"
#include "fes/sim.h"
#include "test_util.h"

#define N_PULSES 150
#define PERIOD_MS 20.0

static double ref_at(double t) { return t < 1000 ? 80.0 : t < 2000 ? 130.0 : 180.0; }

/* The loop on the 1 ms grid, as fes control steps it; at pulse m the
 * measurement is F(t_m - age_ms) and the pulse fires late_ms late. */
static void loop(const fes_params *p, int m, int age_ms, int late_ms, double *force,
                 double *alpha)
{
    fes_sim s;
    fes_ctl c;
    fes_pid_gains g;
    double hist[3100];
    size_t grid = 0;
    assert_int_equal(fes_sim_init(&s, p, 0, NULL), FES_OK);
    fes_pid_gains_table1(&g);
    assert_int_equal(fes_ctl_init_pid(&c, &g, NULL, p, 50.0, 130.0, 0, NULL, NULL), FES_OK);
    for (int k = 0; k < N_PULSES; k++) {
        double t = k * PERIOD_MS;
        for (; (double)grid <= t; grid++) {
            assert_int_equal(fes_sim_advance(&s, (double)grid), FES_OK);
            hist[grid] = fes_sim_force(&s);
        }
        double y = k == m && age_ms > 0 ? hist[(size_t)t - (size_t)age_ms] : fes_sim_force(&s);
        fes_ctl_out u;
        assert_int_equal(fes_ctl_step(&c, t, y, ref_at(t), &u), FES_OK);
        force[k] = y;
        alpha[k] = u.alpha;
        if (k == m && late_ms > 0)
            for (; (double)grid <= t + late_ms; grid++) {
                assert_int_equal(fes_sim_advance(&s, (double)grid), FES_OK);
                hist[grid] = fes_sim_force(&s);
            }
        assert_int_equal(fes_sim_pulse(&s, u.scale), FES_OK);
    }
}

/* The worst change over every pulse m of one anomaly. */
static void worst(const fes_params *p, int age_ms, int late_ms, double *df, double *da)
{
    double f0[N_PULSES], a0[N_PULSES], f1[N_PULSES], a1[N_PULSES];
    loop(p, -1, 0, 0, f0, a0);
    *df = *da = 0;
    /* every pulse, or every few under valgrind (FES_TEST_SCALE < 1) */
    int step = fes_test_scale() < 1 ? (int)(1.0 / fes_test_scale()) : 1;
    for (int m = 1; m < N_PULSES; m += step) {
        loop(p, m, age_ms, late_ms, f1, a1);
        /* before the anomaly, nothing changed */
        assert_memory_equal(f0, f1, (size_t)m * sizeof f0[0]);
        assert_memory_equal(a0, a1, (size_t)m * sizeof a0[0]);
        for (int k = 0; k < N_PULSES; k++) {
            *df = fmax(*df, fabs(f1[k] - f0[k]));
            *da = fmax(*da, fabs(a1[k] - a0[k]));
        }
    }
}

static void one_anomaly_moves_the_staircase_by_newtons(void **state)
{
    (void)state;
    fes_params p;
    assert_int_equal(fes_params_preset("paper", &p), FES_OK);
    const int ms[] = {1, 2, 5};
    for (size_t i = 0; i < sizeof ms / sizeof ms[0]; i++) {
        double df, da;
        worst(&p, ms[i], 0, &df, &da);
        print_message("a sample %d ms old at one pulse: later forces move by up to %.2f N, "
                      "alpha by %.2f\n",
                      ms[i], df, da);
        assert_true(df > 1.0 && da > 0.2);
        worst(&p, 0, ms[i], &df, &da);
        print_message("a pulse %d ms late: later forces move by up to %.2f N, alpha by %.2f\n",
                      ms[i], df, da);
        assert_true(df > 1.0 && da > 0.2);
    }
}

/* Without an anomaly the replay is fes control's loop, bit for bit: the
 * baseline the anomalies are measured from is the real one. */
static void the_replay_is_fes_control_without_an_anomaly(void **state)
{
    (void)state;
    fes_params p;
    assert_int_equal(fes_params_preset("paper", &p), FES_OK);
    double f0[N_PULSES], a0[N_PULSES];
    loop(&p, -1, 0, 0, f0, a0);
    fes_ref *ref = fes_ref_alloc();
    assert_non_null(ref);
    for (int i = 0; i < 3; i++)
        assert_int_equal(fes_ref_add_hold(ref, ref_at(1000.0 * i), 1000.0, NULL), FES_OK);
    fes_control_options o;
    fes_control_options_init(&o);
    o.period_ms = PERIOD_MS;
    fes_control *c = fes_control_alloc();
    assert_int_equal(fes_control_set(c, &p, ref, &o, NULL), FES_OK);
    assert_int_equal(fes_control_n_pulses(c), N_PULSES);
    fes_control_event ev;
    size_t k = 0;
    int rc;
    while ((rc = fes_control_next(c, &ev)) == FES_CONTINUE)
        if (ev.kind == FES_CONTROL_EVENT_PULSE) {
            assert_true(k < N_PULSES);
            assert_memory_equal(&ev.pulse.measured_n, &f0[k], sizeof f0[k]);
            assert_memory_equal(&ev.pulse.alpha, &a0[k], sizeof a0[k]);
            k++;
        }
    assert_int_equal(rc, FES_OK);
    assert_int_equal(k, N_PULSES);
    fes_control_free(c);
    fes_ref_free(ref);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(one_anomaly_moves_the_staircase_by_newtons),
        cmocka_unit_test(the_replay_is_fes_control_without_an_anomaly),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
