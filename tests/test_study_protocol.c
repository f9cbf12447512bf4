/*
 * test_study_protocol.c - the experiments of `fes study` and its synthetic
 * subjects (fes/study_protocol.h, fes/subject.h): the on/off train pulse by
 * pulse, the scaling of a shortened study, the two loops, the five
 * strategies, the tuning on the fresh muscle (repeatable, Table 1 scored in
 * the same loop), the subjects' values and their recordings (noise-free =
 * the simulator, seeded noise repeatable, a wrong length refused).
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
#include "fes/tune.h"
#include "test_util.h"

static void on_off_train_pulse_by_pulse(void **state)
{
    (void)state;
    fes_train *tr = fes_train_alloc();
    assert_non_null(tr);
    assert_int_equal(fes_train_add_pulse(tr, 5.0, 0.5, (double)NAN, NULL), FES_OK);
    assert_int_equal(fes_protocol_on_off(tr, 3, 0.8, NULL), FES_OK); /* replaces it */
    assert_int_equal(tr->n, 3 * FES_ON_OFF_PULSES);
    fes_assert_abs(tr->end_ms, 6000.0, 0);
    for (size_t i = 0; i < 3; i++)
        for (size_t k = 0; k < FES_ON_OFF_PULSES; k++) {
            size_t j = i * FES_ON_OFF_PULSES + k;
            fes_assert_abs(tr->t_ms[j], 2000.0 * (double)i + 30.0 * (double)k, 0);
            fes_assert_abs(tr->alpha[j], 0.8, 0);
        }
    fes_assert_abs(tr->t_ms[FES_ON_OFF_PULSES - 1], 990.0, 0); /* 1 s of CFT30 */
    assert_int_equal(fes_burst_count(tr, FES_ON_OFF_GAP_MS), 3);
    fes_error err;
    assert_true(fes_protocol_on_off(tr, 2, -1.0, &err) < 0); /* a negative amplitude */
    fes_train_free(tr);
}

static void scaled_rounds_and_keeps_a_floor(void **state)
{
    (void)state;
    assert_int_equal(fes_study_scaled(150, 1.0, 3), 150);
    assert_int_equal(fes_study_scaled(150, 0.1, 3), 15);
    assert_int_equal(fes_study_scaled(90, 0.05, 3), 5);  /* 4.5 rounds up */
    assert_int_equal(fes_study_scaled(90, 0.01, 3), 3);  /* the floor */
    assert_int_equal(fes_study_scaled(100, 0.02, 5), 5); /* 2 -> 5 */
    fes_assert_abs(fes_study_endurance_ms(120000.0, 1000.0), 120000.0, 0);
    fes_assert_abs(fes_study_endurance_ms(1500.0, 1000.0), 2000.0, 0);
}

static void the_two_loops(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    fes_control_options safe, paper, def;
    fes_control_options_init(&def);
    fes_study_loop_safe(&p, 30.0, 250.0, &safe);
    fes_study_loop_paper(&p, 30.0, 250.0, &paper);
    fes_assert_abs(safe.period_ms, 30.0, 0);
    fes_assert_abs(safe.pulse_width_us, 250.0, 0);
    fes_assert_abs(safe.pid.alpha_max,
                   fes_ctl_alpha_max_for(&p, def.i_ident_ma, def.i_max_ma), 0);
    fes_assert_abs(safe.pid.alpha_max, 2.6, 1e-12); /* 130 mA / 50 mA */
    assert_int_equal(safe.pid.anti_windup, def.pid.anti_windup);
    fes_pid_options lit;
    fes_pid_options_init(&lit);
    fes_pid_options_paper(&lit);
    fes_assert_abs(paper.period_ms, 30.0, 0);
    fes_assert_abs(paper.pid.alpha_max, lit.alpha_max, 0);
    assert_int_equal(paper.pid.anti_windup, FES_PID_AW_NONE);
    assert_int_equal(paper.pid.derivative, lit.derivative);
    assert_true(paper.pid.alpha_max > 1e6);
}

static void five_strategies_in_order(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    p.has_fatigue = 1;
    fes_fatigue_default(&p.fatigue);
    fes_control_options safe, paper;
    fes_study_loop_safe(&p, 20.0, 500.0, &safe);
    fes_study_loop_paper(&p, 20.0, 500.0, &paper);
    fes_pid_gains gp = {0.1, 0.002, 0.2}, gs = {0.05, 0.01, 0.07}, t1;
    fes_pid_gains_table1(&t1);
    fes_study_strategy st[FES_STUDY_N_STRATEGIES];
    fes_error err;
    assert_int_equal(fes_study_strategies(&p, &safe, &paper, 100.0, &gp, &gs, st, &err), FES_OK);
    static const char *const keys[FES_STUDY_N_STRATEGIES] = {"constant", "paper_table1",
                                                             "pso_paper", "table1_safe",
                                                             "pso_safe"};
    for (int i = 0; i < FES_STUDY_N_STRATEGIES; i++) {
        assert_string_equal(st[i].key, keys[i]);
        assert_true(strlen(st[i].label) > 0);
        if (i > 0)
            assert_true(isnan(st[i].alpha));
    }
    /* the open loop: a constant amplitude, no feedback */
    assert_true(st[0].alpha > 0 && st[0].alpha < safe.pid.alpha_max);
    fes_assert_abs(st[0].ctl.gains.Kp, 0, 0);
    fes_assert_abs(st[0].ctl.pid.alpha_min, st[0].alpha, 0);
    double want_alpha;
    fes_control_options cst;
    assert_int_equal(fes_strategy_constant(&p, &safe, 100.0, &cst, &want_alpha, &err), FES_OK);
    fes_assert_abs(st[0].alpha, want_alpha, 0);
    /* the PIDs: their loops and gains */
    fes_assert_abs(st[1].ctl.gains.Kp, t1.Kp, 0);
    fes_assert_abs(st[1].ctl.pid.alpha_max, paper.pid.alpha_max, 0);
    fes_assert_abs(st[2].ctl.gains.Ki, gp.Ki, 0);
    fes_assert_abs(st[2].ctl.pid.alpha_max, paper.pid.alpha_max, 0);
    fes_assert_abs(st[3].ctl.gains.Kd, t1.Kd, 0);
    fes_assert_abs(st[3].ctl.pid.alpha_max, safe.pid.alpha_max, 0);
    fes_assert_abs(st[4].ctl.gains.Kp, gs.Kp, 0);
    fes_assert_abs(st[4].ctl.pid.alpha_max, safe.pid.alpha_max, 0);
    /* a target the fresh muscle cannot reach below the limit */
    assert_true(fes_study_strategies(&p, &safe, &paper, 1e4, &gp, &gs, st, &err) < 0);
    assert_true(strlen(err.msg) > 0);
}

static void tuning_on_the_fresh_muscle_repeats(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    fes_control_options safe;
    fes_study_loop_safe(&p, 20.0, 500.0, &safe);
    fes_study_tuned a, b;
    fes_error err;
    /* the least budget (5 iterations) */
    assert_int_equal(fes_study_tune(&p, &safe, 3, 0.01, 1, &a, &err), FES_OK);
    assert_int_equal(fes_study_tune(&p, &safe, 3, 0.01, 1, &b, &err), FES_OK);
    assert_memory_equal(&a.gains, &b.gains, sizeof a.gains);
    fes_assert_abs(a.mse, b.mse, 0);
    assert_true(a.evals > 0);
    assert_true(isfinite(a.mse) && a.mse > 0);
    /* Table 1's score is the mean MSE of its gains on the three holds */
    double sum = 0;
    fes_control_options o = safe;
    fes_pid_gains_table1(&o.gains);
    for (int i = 0; i < FES_STUDY_TUNE_NREF; i++) {
        fes_ref *ref = fes_ref_alloc();
        assert_non_null(ref);
        assert_int_equal(fes_ref_add_hold(ref, fes_study_tune_levels_n[i], 1000.0, NULL), FES_OK);
        fes_control *c = fes_control_alloc();
        assert_non_null(c);
        assert_int_equal(fes_control_set(c, &p, ref, &o, NULL), FES_OK);
        assert_int_equal(fes_control_run(c), FES_OK);
        fes_control_metrics m;
        fes_control_get_metrics(c, &m);
        sum += m.mse;
        fes_control_free(c);
        fes_ref_free(ref);
    }
    fes_assert_rel(a.mse_table1, sum / FES_STUDY_TUNE_NREF, 1e-9);
    /* a bad loop is refused with a message */
    fes_control_options bad = safe;
    bad.period_ms = -1;
    assert_true(fes_study_tune(&p, &bad, 3, 0.01, 1, &a, &err) < 0);
    assert_true(strlen(err.msg) > 0);
}

static void the_subjects(void **state)
{
    (void)state;
    fes_params plant, truth, start, t;
    fes_params_preset("paper", &plant);
    fes_subject_study(&plant, &truth);
    assert_true(truth.has_fatigue);
    fes_assert_abs(truth.A, plant.A, 0);
    fes_assert_abs(truth.Km, plant.Km, 0);
    fes_assert_abs(fes_subject_value(&truth, FES_IP_ALPHA_A), -6e-7, 0);
    fes_assert_abs(fes_subject_value(&truth, FES_IP_ALPHA_TAU1), 3e-5, 0);
    fes_assert_abs(fes_subject_value(&truth, FES_IP_ALPHA_KM), 3e-8, 0);
    fes_assert_abs(fes_subject_value(&truth, FES_IP_TAU_FAT), 90000.0, 0);
    fes_assert_abs(fes_subject_value(&truth, FES_IP_TAU2), plant.tau2_ms, 0);
    assert_int_equal(truth.fatigue.r0_follows_km, 1); /* a plant without fatigue */
    /* a fatiguing plant's R0 rule is kept, and the start takes it */
    plant.has_fatigue = 1;
    fes_fatigue_default(&plant.fatigue);
    plant.fatigue.r0_follows_km = 0;
    fes_subject_study(&plant, &truth);
    assert_int_equal(truth.fatigue.r0_follows_km, 0);
    fes_subject_start(&truth, &start);
    assert_int_equal(start.fatigue.r0_follows_km, 0);
    fes_params d;
    fes_params_preset("ding2003-fatigue", &d);
    fes_assert_abs(start.A, d.A, 0);
    fes_assert_abs(start.fatigue.alpha_A, d.fatigue.alpha_A, 0);
    /* the test subject is 15-45 % from the preset, its rates 25-60 % */
    fes_subject_test(&t);
    fes_assert_abs(t.R0, t.Km + FES_R0_KM_OFFSET, 1e-15);
    for (int k = 0; k < FES_SUBJECT_NFREE; k++) {
        int i = fes_subject_free[k];
        double r = fabs(fes_subject_value(&t, i) / fes_subject_value(&d, i) - 1);
        assert_true(r > (k < 4 ? 0.14 : 0.24));
        assert_true(r < (k < 4 ? 0.46 : 0.61));
    }
}

static void recordings(void **state)
{
    (void)state;
    fes_params p;
    fes_subject_test(&p);
    fes_train *tr = fes_train_alloc();
    assert_non_null(tr);
    assert_int_equal(fes_protocol_on_off(tr, 2, 1.0, NULL), FES_OK);
    size_t n = fes_subject_samples(tr);
    assert_int_equal(n, 4001);
    double *t = malloc(n * sizeof *t), *f0 = malloc(n * sizeof *f0),
           *f1 = malloc(n * sizeof *f1), *f2 = malloc(n * sizeof *f2),
           *ref = malloc(n * sizeof *ref);
    assert_true(t && f0 && f1 && f2 && ref);
    fes_error err;
    assert_int_equal(fes_subject_record(&p, tr, 1, 0.0, t, f0, n, &err), FES_OK);
    for (size_t k = 0; k < n; k++)
        fes_assert_abs(t[k], (double)k, 0);
    assert_int_equal(fes_sim_eval(&p, tr, 0, t, n, ref, NULL, NULL), FES_OK);
    assert_memory_equal(f0, ref, n * sizeof *ref);
    assert_int_equal(fes_subject_record(&p, tr, 7, 2.0, t, f1, n, &err), FES_OK);
    assert_int_equal(fes_subject_record(&p, tr, 7, 2.0, t, f2, n, &err), FES_OK);
    assert_memory_equal(f1, f2, n * sizeof *f1);
    double ss = 0;
    for (size_t k = 0; k < n; k++)
        ss += (f1[k] - f0[k]) * (f1[k] - f0[k]);
    fes_assert_rel(sqrt(ss / (double)n), 2.0, 0.1); /* the noise's sd */
    assert_int_equal(fes_subject_record(&p, tr, 8, 2.0, t, f2, n, &err), FES_OK);
    assert_memory_not_equal(f1, f2, n * sizeof *f1);
    assert_true(fes_subject_record(&p, tr, 7, 2.0, t, f2, n - 1, &err) < 0);
    assert_non_null(strstr(err.msg, "4000"));
    free(t);
    free(f0);
    free(f1);
    free(f2);
    free(ref);
    fes_train_free(tr);
}

/* The NMPC comparison: its references, and a pair on the paper's muscle
 * (the NMPC with the true model reaches the staircase's open-loop optimum,
 * 74.59 N^2 in docs/nmpc.md, the PID of Table 1 does not). */
static void nmpc_against_the_pid(void **state)
{
    (void)state;
    fes_ref *ref = fes_ref_alloc();
    assert_non_null(ref);
    fes_error err;
    assert_string_equal(fes_study_nmpc_ref_name(1), "sine");
    assert_string_equal(fes_study_nmpc_ref_name(3), "?");
    assert_int_equal(fes_study_nmpc_ref(ref, 3, &err), FES_EINVAL);
    assert_int_equal(fes_study_nmpc_ref(ref, 2, &err), FES_OK);
    assert_true(ref->end_ms == 3000.0 && fes_ref_eval(ref, 500.0) == 60.0);
    assert_int_equal(fes_study_nmpc_ref(ref, 1, &err), FES_OK);
    assert_true(fabs(fes_ref_eval(ref, 250.0) - 140.0) < 1e-9);
    assert_int_equal(fes_study_nmpc_ref(ref, 0, &err), FES_OK);
    assert_true(ref->end_ms == 3000.0 && fes_ref_eval(ref, 2500.0) == 180.0);
    fes_params p;
    assert_int_equal(fes_params_preset("paper", &p), FES_OK);
    fes_control_options o;
    fes_study_loop_safe(&p, 20.0, 500.0, &o);
    fes_pid_gains_table1(&o.gains);
    double mse[2];
    assert_int_equal(fes_study_nmpc_pair(&p, &p, ref, &o, mse, &err), FES_OK);
    assert_true(fabs(mse[1] - 74.59) < 0.01);
    assert_true(mse[0] > 1.5 * mse[1]);
    fes_ref_free(ref);
}

/* The NMPC comparison's conditions: each plant and loop change, named. */
static void the_nmpc_conditions(void **state)
{
    (void)state;
    fes_params fresh, plant;
    assert_int_equal(fes_params_preset("paper", &fresh), FES_OK);
    fes_control_options o;
    fes_control_options_init(&o);
    char name[48];
    fes_error err;
    const double noise[2] = {1.0, 4.0};
    assert_int_equal(fes_study_nmpc_condition(&fresh, 0, 30.0, noise, 2, 2, &plant, &o, name,
                                              sizeof name, &err),
                     FES_OK);
    assert_string_equal(name, "nominal");
    assert_memory_equal(&plant, &fresh, sizeof plant);
    assert_int_equal(fes_study_nmpc_condition(&fresh, 1, 30.0, noise, 2, 2, &plant, &o, name,
                                              sizeof name, &err),
                     FES_OK);
    assert_string_equal(name, "A+ tau1- Km+ 30 %");
    assert_true(plant.A == fresh.A * 1.3 && plant.Km == fresh.Km * 1.3);
    assert_true(plant.tau1_ms == fresh.tau1_ms * (2.0 - 1.3));
    assert_true(plant.R0 == fresh.R0 + (plant.Km - fresh.Km));
    assert_int_equal(fes_study_nmpc_condition(&fresh, 2, 30.0, noise, 2, 2, &plant, &o, name,
                                              sizeof name, &err),
                     FES_OK);
    assert_string_equal(name, "A- tau1+ Km- 30 %");
    assert_true(plant.A < fresh.A && plant.tau1_ms > fresh.tau1_ms);
    assert_int_equal(fes_study_nmpc_condition(&fresh, 3, 30.0, noise, 2, 2, &plant, &o, name,
                                              sizeof name, &err),
                     FES_OK);
    assert_string_equal(name, "noise 4 N");
    assert_true(o.noise_sd_n == 4.0);
    assert_int_equal(fes_study_nmpc_condition(&fresh, 3, 30.0, NULL, 0, 0, &plant, &o, name,
                                              sizeof name, &err),
                     FES_OK);
    assert_string_equal(name, "noise 2 N");
    assert_int_equal(fes_study_nmpc_condition(&fresh, 4, 30.0, NULL, 0, 0, &plant, &o, name,
                                              sizeof name, &err),
                     FES_OK);
    assert_string_equal(name, "delay 1 pulse");
    assert_int_equal(fes_study_nmpc_condition(&fresh, 4, 30.0, NULL, 0, 3, &plant, &o, name,
                                              sizeof name, &err),
                     FES_OK);
    assert_string_equal(name, "delay 3 pulses");
    assert_true(o.delay_pulses == 3);
    assert_int_equal(fes_study_nmpc_condition(&fresh, FES_STUDY_NMPC_NCOND, 30.0, NULL, 0, 0,
                                              &plant, &o, name, sizeof name, &err),
                     FES_EINVAL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(on_off_train_pulse_by_pulse),
        cmocka_unit_test(nmpc_against_the_pid),
        cmocka_unit_test(scaled_rounds_and_keeps_a_floor),
        cmocka_unit_test(the_two_loops),
        cmocka_unit_test(five_strategies_in_order),
        cmocka_unit_test(tuning_on_the_fresh_muscle_repeats),
        cmocka_unit_test(the_subjects),
        cmocka_unit_test(recordings),
        cmocka_unit_test(the_nmpc_conditions),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
