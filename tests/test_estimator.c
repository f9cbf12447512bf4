/*
 * test_estimator.c - the controller's model and its Kalman filter: without
 * noise it plays the pulses as fes_sim does; an offset on the sensor ends
 * in the disturbance; on a tiring ding2003-fatigue muscle measured with
 * noise it follows A, tau1 and Km over three minutes, and with wrong
 * fatigue rates the measurements pull A towards the truth; on Ding 2007's
 * width models it plays each pulse's width (the force follows a_scale q)
 * and on a tiring ding2007-fatigue muscle follows a_scale, tau1 and Km;
 * its covariance stays symmetric with a non-negative diagonal; bad options
 * are named.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fes/estimator.h"
#include "fes/sim.h"
#include "test_util.h"

static fes_params preset(const char *name)
{
    fes_params p;
    assert_int_equal(fes_params_preset(name, &p), FES_OK);
    return p;
}

/* Gaussian draws (Box-Muller on a 64-bit LCG): reproducible everywhere. */
static double gauss(uint64_t *s)
{
    double r[2];
    for (int i = 0; i < 2; i++) {
        *s = *s * 6364136223846793005ULL + 1442695040888963407ULL;
        r[i] = ((double)(*s >> 11) + 0.5) * (1.0 / 9007199254740992.0);
    }
    return sqrt(-2.0 * log(r[0])) * cos(6.283185307179586 * r[1]);
}

/* A stimulation that moves: what a controller's pulses look like. */
static double scale_at(size_t k)
{
    return 0.6 + 0.4 * sin((double)k / 28.0) + 0.3 * (double)((k / 7) % 2);
}

/* Widths that move across Ding 2007's curve [us], 140 to 500. */
static double width_at(size_t k)
{
    return 320.0 + 180.0 * sin((double)k / 19.0);
}

/* A pulse on the simulator and the estimator, with its width on a width
 * model. */
static void pulse_both(fes_sim *s, fes_estimator *e, double u, size_t k)
{
    if (e->p.has_width) {
        assert_int_equal(fes_sim_pulse_w(s, u, width_at(k)), FES_OK);
        assert_int_equal(fes_estimator_pulse_w(e, u, width_at(k)), FES_OK);
    } else {
        assert_int_equal(fes_sim_pulse(s, u), FES_OK);
        assert_int_equal(fes_estimator_pulse(e, u), FES_OK);
    }
}

static void plays_the_pulses_as_the_simulator(void **state)
{
    (void)state;
    const char *models[] = {"paper", "ding2003-fatigue", "ding2007", "ding2007-fatigue"};
    for (size_t mi = 0; mi < 4; mi++) {
        fes_params p = preset(models[mi]);
        fes_sim s;
        fes_estimator e;
        assert_int_equal(fes_sim_init(&s, &p, 0, NULL), FES_OK);
        assert_int_equal(fes_estimator_init(&e, &p, NULL, NULL), FES_OK);
        double worst = 0.0;
        for (size_t k = 0; k < 100; k++) {
            double t = 20.0 * (double)k;
            assert_int_equal(fes_sim_advance(&s, t), FES_OK);
            assert_int_equal(fes_estimator_advance(&e, t), FES_OK);
            worst = fmax(worst, fabs(fes_estimator_force(&e) - fes_sim_force(&s)));
            pulse_both(&s, &e, scale_at(k), k);
        }
        /* the simulator refines steps after pulses; the estimator keeps 1 ms */
        if (!(worst < 5e-3))
            fail_msg("%s: estimator's open-loop force differs by %g N", models[mi], worst);
        if (p.has_fatigue) {
            fes_assert_rel(fes_estimator_A(&e), s.A, 1e-5);
            fes_assert_rel(fes_estimator_tau1(&e), s.tau1_ms, 1e-5);
            fes_assert_rel(fes_estimator_Km(&e), s.Km, 1e-5);
        } else {
            assert_true(fes_estimator_A(&e) == p.A);
        }
    }
}

static void a_sensor_offset_ends_in_the_disturbance(void **state)
{
    (void)state;
    fes_params p = preset("paper");
    fes_sim s;
    fes_estimator e;
    assert_int_equal(fes_sim_init(&s, &p, 0, NULL), FES_OK);
    assert_int_equal(fes_estimator_init(&e, &p, NULL, NULL), FES_OK);
    uint64_t seed = 3;
    for (size_t k = 0; k < 500; k++) {
        double t = 20.0 * (double)k;
        assert_int_equal(fes_sim_advance(&s, t), FES_OK);
        assert_int_equal(fes_estimator_advance(&e, t), FES_OK);
        double y = fes_sim_force(&s) + 5.0 + 0.5 * gauss(&seed);
        assert_int_equal(fes_estimator_update(&e, y), FES_OK);
        assert_int_equal(fes_sim_pulse(&s, scale_at(k)), FES_OK);
        assert_int_equal(fes_estimator_pulse(&e, scale_at(k)), FES_OK);
    }
    fes_assert_abs(fes_estimator_disturbance(&e), 5.0, 1.0);
    fes_assert_abs(fes_estimator_force(&e), fes_sim_force(&s), 1.0);
    /* a broken sensor is not taken */
    double d = fes_estimator_disturbance(&e);
    assert_int_equal(fes_estimator_update(&e, NAN), FES_EINVAL);
    assert_true(fes_estimator_disturbance(&e) == d);
    /* covariance symmetric, diagonal >= 0 */
    for (int i = 0; i < FES_EST_DIM; i++) {
        assert_true(e.P[i * FES_EST_DIM + i] >= 0.0);
        for (int j = 0; j < FES_EST_DIM; j++)
            assert_true(e.P[i * FES_EST_DIM + j] == e.P[j * FES_EST_DIM + i]);
    }
}

/* Three minutes of a fatigue plant (ding2003-fatigue, or ding2007-fatigue
 * for a width model m, pulses of moving widths) with 2 N of sensor noise,
 * one measurement per pulse every 25 ms; the estimator's model is `m`. Returns
 * the largest relative error of the estimate of A, tau1 and Km at the
 * 15 s checkpoints (err[3]) and, at the end, the error of A for the filter
 * and for the same model run open loop. */
static void fatigue_run(const fes_params *m, double err[3], double *a_ekf, double *a_open)
{
    fes_params p = preset(m->has_width ? "ding2007-fatigue" : "ding2003-fatigue");
    fes_sim s;
    fes_estimator e, ol;
    fes_estimator_options o;
    fes_estimator_options_init(&o);
    o.meas_sd_n = 2.0;
    assert_int_equal(fes_sim_init(&s, &p, 0, NULL), FES_OK);
    assert_int_equal(fes_estimator_init(&e, m, &o, NULL), FES_OK);
    assert_true(e.est_params); /* a fatigue model: estimated by default */
    o.estimate_params = 0;
    assert_int_equal(fes_estimator_init(&ol, m, &o, NULL), FES_OK);
    uint64_t seed = 12345;
    err[0] = err[1] = err[2] = 0.0;
    double T = 25.0;
    /* Not scaled down by FES_TEST_SCALE: the filter needs the whole three
     * minutes of fatigue to show it follows it (0.3 s here, 20 s under
     * valgrind). */
    size_t n = (size_t)(180000.0 / T);
    for (size_t k = 0; k < n; k++) {
        double t = T * (double)k;
        assert_int_equal(fes_sim_advance(&s, t), FES_OK);
        assert_int_equal(fes_estimator_advance(&e, t), FES_OK);
        assert_int_equal(fes_estimator_advance(&ol, t), FES_OK);
        assert_int_equal(fes_estimator_update(&e, fes_sim_force(&s) + 2.0 * gauss(&seed)),
                         FES_OK);
        double u = scale_at(k);
        pulse_both(&s, &e, u, k);
        if (m->has_width)
            assert_int_equal(fes_estimator_pulse_w(&ol, u, width_at(k)), FES_OK);
        else
            assert_int_equal(fes_estimator_pulse(&ol, u), FES_OK);
        if (k % 600 == 599) {
            err[0] = fmax(err[0], fabs(fes_estimator_A(&e) / s.A - 1.0));
            err[1] = fmax(err[1], fabs(fes_estimator_tau1(&e) / s.tau1_ms - 1.0));
            err[2] = fmax(err[2], fabs(fes_estimator_Km(&e) / s.Km - 1.0));
        }
    }
    /* the muscle did tire: A fell by more than half */
    assert_true(s.A < 0.5 * p.A);
    *a_ekf = fabs(fes_estimator_A(&e) - s.A);
    *a_open = fabs(fes_estimator_A(&ol) - s.A);
}

static void follows_a_tiring_muscle(void **state)
{
    (void)state;
    fes_params p = preset("ding2003-fatigue");
    double err[3], a_ekf, a_open;
    fatigue_run(&p, err, &a_ekf, &a_open);
    if (!(err[0] < 0.06 && err[1] < 0.06 && err[2] < 0.06))
        fail_msg("largest relative errors: A %.3f, tau1 %.3f, Km %.3f", err[0], err[1], err[2]);
}

/* On Ding 2007's model fatigue acts on a_scale: the filter's A is a_scale
 * (the force a_scale q, q the width's fraction), and it follows it. */
static void follows_a_tiring_width_muscle(void **state)
{
    (void)state;
    fes_params p = preset("ding2007-fatigue");
    double err[3], a_ekf, a_open;
    fatigue_run(&p, err, &a_ekf, &a_open);
    print_message("ding2007-fatigue: largest relative errors a_scale %.4f, tau1 %.4f, Km %.4f\n",
                  err[0], err[1], err[2]);
    if (!(err[0] < 0.06 && err[1] < 0.06 && err[2] < 0.06))
        fail_msg("largest relative errors: a_scale %.3f, tau1 %.3f, Km %.3f", err[0], err[1],
                 err[2]);
    /* with the fatigue rates halved, the measurements pull a_scale back */
    fes_params m = p;
    m.fatigue.alpha_A *= 0.5;
    m.fatigue.alpha_tau1 *= 0.5;
    m.fatigue.alpha_Km *= 0.5;
    fatigue_run(&m, err, &a_ekf, &a_open);
    print_message("halved rates: a_scale error filter %.4f, open loop %.4f N/ms\n", a_ekf,
                  a_open);
    if (!(a_ekf < 0.5 * a_open))
        fail_msg("a_scale error: filter %.4f, open loop %.4f N/ms", a_ekf, a_open);
    /* a width model's pulses need their width */
    fes_estimator e;
    assert_int_equal(fes_estimator_init(&e, &p, NULL, NULL), FES_OK);
    assert_true(e.wf == 0.0);
    assert_int_equal(fes_estimator_pulse(&e, 1.0), FES_EINVAL);
    assert_int_equal(fes_estimator_pulse_w(&e, 1.0, NAN), FES_EINVAL);
    assert_int_equal(fes_estimator_pulse_w(&e, 1.0, 300.0), FES_OK);
    fes_assert_rel(e.wf, fes_width_fraction(&p.width, 300.0), 1e-15);
    assert_int_equal(fes_estimator_rescale_last_w(&e, 0.5, 200.0), FES_OK);
    fes_assert_rel(e.wf, fes_width_fraction(&p.width, 200.0), 1e-15);
    fes_assert_rel(e.E, 0.5, 1e-15);
    assert_int_equal(fes_estimator_rescale_last_w(&e, 0.5, -1.0), FES_EINVAL);
}

static void corrects_wrong_fatigue_rates(void **state)
{
    (void)state;
    fes_params m = preset("ding2003-fatigue");
    m.fatigue.alpha_A *= 0.5;
    m.fatigue.alpha_tau1 *= 0.5;
    m.fatigue.alpha_Km *= 0.5;
    double err[3], a_ekf, a_open;
    fatigue_run(&m, err, &a_ekf, &a_open);
    /* the measurements pull A most of the way; tau1 and Km are weakly
     * observable from one sample per pulse (docs/nmpc.md) */
    if (!(a_ekf < 0.5 * a_open))
        fail_msg("A error: filter %.4f, open loop %.4f N/ms", a_ekf, a_open);
}

static void init_rejects_bad_options(void **state)
{
    (void)state;
    fes_params p = preset("paper");
    fes_estimator e;
    fes_estimator_options o;
    fes_error err;
#define BAD(stmt, word)                                                        \
    do {                                                                       \
        fes_estimator_options_init(&o);                                        \
        stmt;                                                                  \
        assert_int_equal(fes_estimator_init(&e, &p, &o, &err), FES_EINVAL);    \
        if (!strstr(err.msg, word))                                            \
            fail_msg("'%s' does not name %s", err.msg, word);                 \
    } while (0)
    BAD(o.meas_sd_n = 0.0, "measurement sd");
    BAD(o.q_force = -1.0, "q_force");
    BAD(o.q_dist = NAN, "q_dist");
    BAD(o.estimate_params = 2, "estimate_params");
    BAD(o.q_param_rel = INFINITY, "q_param_rel");
    BAD(o.dt_max_ms = 1e-9, "step");
#undef BAD
    assert_int_equal(fes_estimator_init(&e, &p, NULL, NULL), FES_OK);
    assert_int_equal(e.est_params, 0); /* no fatigue: parameters fixed */
    assert_int_equal(fes_estimator_advance(&e, -1.0), FES_EINVAL);
    assert_int_equal(fes_estimator_pulse(&e, -1.0), FES_EINVAL);
    assert_int_equal(fes_estimator_pulse(&e, 1.0), FES_OK);
    assert_int_equal(fes_estimator_pulse(&e, 1.0), FES_EINVAL); /* same instant */
    assert_int_equal(fes_estimator_rescale_last(&e, 0.5), FES_OK);
    fes_assert_rel(e.E, 0.5, 1e-15);
    assert_int_equal(fes_estimator_advance(&e, 5.0), FES_OK);
    assert_int_equal(fes_estimator_rescale_last(&e, 0.5), FES_EINVAL); /* model moved on */
    assert_true(isnan(fes_estimator_sd(&e, 7)));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(plays_the_pulses_as_the_simulator),
        cmocka_unit_test(a_sensor_offset_ends_in_the_disturbance),
        cmocka_unit_test(follows_a_tiring_muscle),
        cmocka_unit_test(corrects_wrong_fatigue_rates),
        cmocka_unit_test(follows_a_tiring_width_muscle),
        cmocka_unit_test(init_rejects_bad_options),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
