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
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/control.h"
#include "fes/model.h"
#include "fes/pid.h"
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
    fes_pid pid;
    fes_pid_gains g;
    double hist[3100];
    size_t grid = 0;
    assert_int_equal(fes_sim_init(&s, p, 0, NULL), FES_OK);
    fes_pid_gains_table1(&g);
    assert_int_equal(fes_pid_init(&pid, &g, NULL, NULL), FES_OK);
    for (int k = 0; k < N_PULSES; k++) {
        double t = k * PERIOD_MS;
        for (; (double)grid <= t; grid++) {
            assert_int_equal(fes_sim_advance(&s, (double)grid), FES_OK);
            hist[grid] = fes_sim_force(&s);
        }
        double y = k == m && age_ms > 0 ? hist[(size_t)t - (size_t)age_ms] : fes_sim_force(&s);
        double a = fes_pid_update(&pid, ref_at(t), y);
        force[k] = y;
        alpha[k] = a;
        if (k == m && late_ms > 0)
            for (; (double)grid <= t + late_ms; grid++) {
                assert_int_equal(fes_sim_advance(&s, (double)grid), FES_OK);
                hist[grid] = fes_sim_force(&s);
            }
        double scale;
        fes_control_current_for(p, 50.0, 130.0, a, &scale);
        assert_int_equal(fes_sim_pulse(&s, scale), FES_OK);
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
    /* and without an anomaly the replay is the loop itself, bit for bit */
    double f0[N_PULSES], a0[N_PULSES], f1[N_PULSES], a1[N_PULSES];
    loop(&p, -1, 0, 0, f0, a0);
    loop(&p, 40, 0, 0, f1, a1);
    assert_memory_equal(f0, f1, sizeof f0);
    assert_memory_equal(a0, a1, sizeof a0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(one_anomaly_moves_the_staircase_by_newtons),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
