/*
 * test_pid.c - the per-pulse PID: hand-computed sequences for every mode,
 * first-order plants in closed loop against their closed forms, the paper's
 * first-pulse kick, faults, validation, and seeded property tests of the
 * output bounds.
 *
 * SPDX-License-Identifier: MIT
 */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "fes/pid.h"
#include "test_util.h"

#define TOL 1e-12

/* One pulse of a hand-computed sequence: inputs, then what must come out. */
typedef struct step {
    double ref, y;          /* [N] */
    double e, integral, u;  /* [N], [-], [-] */
    double alpha;           /* [-] */
} step;

static void init_ok(fes_pid *pid, double Kp, double Ki, double Kd, const fes_pid_options *o)
{
    fes_pid_gains g = {Kp, Ki, Kd};
    const char *why = "unset";
    assert_int_equal(fes_pid_init(pid, &g, o, &why), FES_OK);
    assert_null(why);
}

/* The default options with the given limits. */
static fes_pid_options with_limits(double alpha_min, double alpha_max)
{
    fes_pid_options o;
    fes_pid_options_init(&o);
    o.alpha_min = alpha_min;
    o.alpha_max = alpha_max;
    return o;
}

static void play(fes_pid *pid, const step *s, size_t n)
{
    for (size_t k = 0; k < n; k++) {
        double alpha = fes_pid_update(pid, s[k].ref, s[k].y);
        fes_assert_abs(fes_pid_get_error(pid), s[k].e, TOL);
        fes_assert_abs(fes_pid_get_integral(pid), s[k].integral, TOL);
        fes_assert_abs(fes_pid_get_unsaturated(pid), s[k].u, TOL);
        fes_assert_abs(alpha, s[k].alpha, TOL);
        fes_assert_abs(fes_pid_get_output(pid), alpha, 0);
        assert_int_equal(fes_pid_get_pulses(pid), k + 1);
    }
    assert_false(fes_pid_faulted(pid));
}

/* ---- options ---- */

static void options_init_sets_the_safe_defaults(void **state)
{
    (void)state;
    fes_pid_options o;
    memset(&o, 0xA5, sizeof o);
    fes_pid_options_init(&o);
    fes_assert_abs(o.alpha_min, 0.0, 0);
    fes_assert_rel(o.alpha_max, 130.0 / 50.0, 1e-15);
    assert_int_equal(o.anti_windup, FES_PID_AW_CLAMP);
    assert_int_equal(o.derivative, FES_PID_D_MEASUREMENT);
    fes_assert_abs(o.rate_max, 0.0, 0);
    assert_int_equal(o.soft_start_pulses, 0);
    fes_assert_abs(o.kb, 1.0, 0);
    assert_int_equal(o.integral, FES_PID_I_SUM);
}

static void options_paper_is_the_literal_controller(void **state)
{
    (void)state;
    fes_pid_options o;
    fes_pid_options_paper(&o);
    fes_assert_abs(o.alpha_min, 0.0, 0);
    fes_assert_abs(o.alpha_max, 1e9, 0);
    assert_int_equal(o.anti_windup, FES_PID_AW_NONE);
    assert_int_equal(o.derivative, FES_PID_D_ERROR);
    fes_assert_abs(o.rate_max, 0.0, 0);
    assert_int_equal(o.soft_start_pulses, 0);
    assert_int_equal(o.integral, FES_PID_I_SUM); /* Eq. 8 as printed */
    fes_pid_gains g;
    fes_pid_gains_table1(&g);
    fes_assert_abs(g.Kp, 0.0935, 0);
    fes_assert_abs(g.Ki, 0.0012, 0);
    fes_assert_abs(g.Kd, 0.1511, 0);
}

/* ---- Eq. 8 term by term ---- */

/* Paper mode: u = Kp e + Ki sum_{i<=k} e(i) + Kd (e(k) - e(k-1)), e(-1) = 0,
 * alpha = max(u, 0); the integral keeps summing while alpha sits at 0. */
static void paper_mode_follows_eq8_term_by_term(void **state)
{
    (void)state;
    fes_pid_options o;
    fes_pid_options_paper(&o);
    fes_pid pid;
    init_ok(&pid, 0.37, 0.052, 0.81, &o);
    const step s[] = {
        /* I = 0.052*12.5; u = 0.37*12.5 + 0.65 + 0.81*(12.5 - 0) */
        {20, 7.5, 12.5, 0.65, 15.4, 15.4},
        /* I = 0.65 + 0.052*7.25; u = 2.6825 + 1.027 + 0.81*(7.25 - 12.5) */
        {20, 12.75, 7.25, 1.027, -0.543, 0.0},
        /* I = 1.027 - 0.182 (no anti-windup); u = -1.295 + 0.845 - 8.7075 */
        {20, 23.5, -3.5, 0.845, -9.1575, 0.0},
        /* I = 0.845 + 0.039; u = 0.2775 + 0.884 + 0.81*4.25 */
        {15, 14.25, 0.75, 0.884, 4.604, 4.604},
        /* I = 0.884 + 0.208; u = 1.48 + 1.092 + 0.81*3.25 */
        {15, 11.0, 4.0, 1.092, 5.2045, 5.2045},
    };
    play(&pid, s, sizeof s / sizeof s[0]);
}

/* The trapezoidal reading of Eq. 8: the integral adds Ki (e(k) + e(k-1))/2,
 * with e(-1) = 0; the same inputs as the paper-mode sequence above. */
static void trapezoid_integrates_the_mean_of_consecutive_errors(void **state)
{
    (void)state;
    fes_pid_options o;
    fes_pid_options_paper(&o);
    o.integral = FES_PID_I_TRAPEZOID;
    fes_pid pid;
    init_ok(&pid, 0.37, 0.052, 0.81, &o);
    const step s[] = {
        /* I = 0.052*(12.5 + 0)/2; u = 4.625 + 0.325 + 10.125 */
        {20, 7.5, 12.5, 0.325, 15.075, 15.075},
        /* I = 0.325 + 0.052*9.875; u = 2.6825 + 0.8385 - 4.2525 */
        {20, 12.75, 7.25, 0.8385, -0.7315, 0.0},
        /* I = 0.8385 + 0.052*1.875; u = -1.295 + 0.936 - 8.7075 */
        {20, 23.5, -3.5, 0.936, -9.0665, 0.0},
        /* I = 0.936 - 0.052*1.375; u = 0.2775 + 0.8645 + 3.4425 */
        {15, 14.25, 0.75, 0.8645, 4.5845, 4.5845},
        /* I = 0.8645 + 0.052*2.375; u = 1.48 + 0.988 + 2.6325 */
        {15, 11.0, 4.0, 0.988, 5.1005, 5.1005},
    };
    play(&pid, s, sizeof s / sizeof s[0]);
}

/* Without anti-windup the trapezoid's sum is the plain sum less e(k)/2, so
 * the trapezoidal controller is the summing one with Kp - Ki/2: the two
 * readings of Eq. 8 differ by Ki/2 in the proportional gain. */
static void trapezoid_is_the_sum_with_kp_less_half_ki(void **state)
{
    (void)state;
    fes_pid_options ot, os;
    fes_pid_options_paper(&ot);
    ot.integral = FES_PID_I_TRAPEZOID;
    fes_pid_options_paper(&os);
    fes_pid trap, sum;
    init_ok(&trap, 0.0935, 0.0012, 0.1511, &ot);
    init_ok(&sum, 0.0935 - 0.0006, 0.0012, 0.1511, &os);
    double y = 0.0;
    for (int k = 0; k < 200; k++) {
        double ref = k < 100 ? 80.0 : 130.0;
        double a = fes_pid_update(&trap, ref, y);
        double b = fes_pid_update(&sum, ref, y);
        fes_assert_abs(a, b, 1e-12 * (1.0 + fabs(b)));
        y += 0.31 * (60.0 * a - y) + 2.385 * sin(0.7 * k); /* a plant with a wobble */
    }
}

/* On the error, a reference step enters the derivative; on the measurement
 * it does not, and the first pulse has no derivative at all. Ki = 0 and
 * alpha_max = 1e9 isolate the derivative. */
static void derivative_on_measurement_ignores_reference_steps(void **state)
{
    (void)state;
    fes_pid_options o;
    fes_pid_options_paper(&o);
    fes_pid pe, pm;
    init_ok(&pe, 0.21, 0.0, 0.47, &o);
    o.derivative = FES_PID_D_MEASUREMENT;
    init_ok(&pm, 0.21, 0.0, 0.47, &o);
    const step on_error[] = {
        {10, 0.0, 10, 0, 2.1 + 4.7, 6.8},            /* kick: 0.47*(10 - 0) */
        {10, 3.5, 6.5, 0, 1.365 - 1.645, 0.0},       /* 0.47*(6.5 - 10) */
        {25, 6.25, 18.75, 0, 3.9375 + 5.7575, 9.695}, /* 0.47*(18.75 - 6.5) */
        {25, 9.0, 16, 0, 3.36 - 1.2925, 2.0675},      /* 0.47*(16 - 18.75) */
    };
    const step on_measurement[] = {
        {10, 0.0, 10, 0, 2.1, 2.1},                   /* y(-1) = y(0): no kick */
        {10, 3.5, 6.5, 0, 1.365 - 1.645, 0.0},        /* -0.47*(3.5 - 0) */
        {25, 6.25, 18.75, 0, 3.9375 - 1.2925, 2.645}, /* -0.47*(6.25 - 3.5) */
        {25, 9.0, 16, 0, 3.36 - 1.2925, 2.0675},      /* -0.47*(9 - 6.25) */
    };
    play(&pe, on_error, 4);
    play(&pm, on_measurement, 4);
}

/* The first pulse with Table 1 gains, an 80 N step from rest: the paper's
 * controller asks for 80*(0.0935 + 0.0012 + 0.1511) = 19.664, i.e. 983.2 mA
 * at 50 mA per unit; the defaults have no kick and stop at 2.6 (130 mA). */
static void table1_first_pulse_kick_only_in_paper_mode(void **state)
{
    (void)state;
    fes_pid_gains g;
    fes_pid_gains_table1(&g);
    fes_pid_options o;
    fes_pid pid;

    fes_pid_options_paper(&o);
    assert_int_equal(fes_pid_init(&pid, &g, &o, NULL), FES_OK);
    double alpha = fes_pid_update(&pid, 80.0, 0.0);
    fes_assert_rel(alpha, 19.664, TOL);
    fes_assert_rel(alpha * 50.0, 983.2, TOL);

    fes_pid_options_init(&o);
    assert_int_equal(fes_pid_init(&pid, &g, &o, NULL), FES_OK);
    alpha = fes_pid_update(&pid, 80.0, 0.0);
    fes_assert_abs(alpha, 2.6, 0);
    /* Saturated in the error's direction: the error is not integrated. */
    fes_assert_abs(fes_pid_get_integral(&pid), 0.0, 0);
    fes_assert_rel(fes_pid_get_unsaturated(&pid), 0.0935 * 80, TOL);

    /* The same defaults with the limit lifted: P + I, no D. */
    o.alpha_max = 1e9;
    assert_int_equal(fes_pid_init(&pid, &g, &o, NULL), FES_OK);
    fes_assert_rel(fes_pid_update(&pid, 80.0, 0.0), 7.576, TOL);
}

/* ---- anti-windup ---- */

/* Conditional integration, P + I only: an error is dropped when the output
 * including it would pass the limit it pushes towards. */
static void clamp_drops_errors_that_push_into_the_limit(void **state)
{
    (void)state;
    fes_pid_options o = with_limits(0.1, 1.0);
    fes_pid pid;
    init_ok(&pid, 0.05, 0.02, 0.0, &o);
    const step s[] = {
        {12, 2, 10, 0.2, 0.7, 0.7},       /* u' = 0.7 inside: integrate */
        {22, 2, 20, 0.2, 1.2, 1.0},       /* u' = 1.6 > 1, e > 0: hold */
        {17, 2, 15, 0.2, 0.95, 0.95},     /* u' = 1.25 > 1: hold, even though u < 1 */
        {0, 5, -5, 0.2, -0.05, 0.1},      /* u' = -0.15 < 0.1, e < 0: hold */
        {0, 2.5, -2.5, 0.2, 0.075, 0.1},  /* u' = 0.025 < 0.1: hold */
        {5, 2.5, 2.5, 0.25, 0.375, 0.375} /* inside again: integrate */
    };
    play(&pid, s, sizeof s / sizeof s[0]);
}

/* The other half of the rule: an error that pulls the output back out of
 * the limit is integrated even while the output is limited. A falling
 * measurement makes the derivative push alpha up while e < 0. */
static void clamp_integrates_errors_that_pull_out_of_the_limit(void **state)
{
    (void)state;
    fes_pid_options o = with_limits(0.0, 1.0);
    fes_pid pid;
    init_ok(&pid, 0.0, 0.1, 0.5, &o);
    const step s[] = {
        {2, 1.5, 0.5, 0.05, 0.05, 0.05},  /* D = 0 on the first pulse */
        {2, 9, -7, 0.05, -3.7, 0.0},      /* D = -3.75; u' = -4.4 < 0, e < 0: hold */
        {2, 5, -3, -0.25, 1.75, 1.0},     /* D = +2; u' = 1.75 > 1 but e < 0: integrate */
        {2, 5, -3, -0.25, -0.25, 0.0},    /* D = 0; u' = -0.55 < 0: hold */
    };
    play(&pid, s, sizeof s / sizeof s[0]);
}

/* Back-calculation: I += Ki e + kb (alpha - u), u taken before the
 * correction. kb = 0.5, P + I only. */
static void backcalc_feeds_the_saturation_excess_back(void **state)
{
    (void)state;
    fes_pid_options o = with_limits(0.1, 1.0);
    o.anti_windup = FES_PID_AW_BACKCALC;
    o.kb = 0.5;
    fes_pid pid;
    init_ok(&pid, 0.05, 0.02, 0.0, &o);
    const step s[] = {
        {12, 2, 10, 0.2, 0.7, 0.7},          /* inside: I = 0.2 + 0.5*0 */
        {22, 2, 20, 0.3, 1.6, 1.0},          /* I = 0.2 + 0.4 + 0.5*(1 - 1.6) */
        {17, 2, 15, 0.425, 1.35, 1.0},       /* I = 0.3 + 0.3 + 0.5*(1 - 1.35) */
        {0, 5, -5, 0.3375, 0.075, 0.1},      /* I = 0.425 - 0.1 + 0.5*(0.1 - 0.075) */
        {5, 2.5, 2.5, 0.3875, 0.5125, 0.5125} /* inside: I = 0.3375 + 0.05 */
    };
    play(&pid, s, sizeof s / sizeof s[0]);
}

/* kb = 1 leaves the integral exactly where u would sit on the limit; with
 * Ki = 0 there is no integrator and the integral stays 0. */
static void backcalc_gain_one_tracks_the_limit_and_zero_ki_never_winds(void **state)
{
    (void)state;
    fes_pid_options o;
    fes_pid_options_init(&o);
    o.anti_windup = FES_PID_AW_BACKCALC;
    fes_pid pid;
    init_ok(&pid, 0.0935, 0.0012, 0.0, &o);
    for (int k = 0; k < 20; k++) {
        /* A growing error keeps the output pinned at the limit. */
        double e = 80.0 + 3.25 * k;
        double alpha = fes_pid_update(&pid, e, 0.0);
        fes_assert_abs(alpha, 2.6, 0);
        fes_assert_rel(0.0935 * e + fes_pid_get_integral(&pid), 2.6, 1e-14);
    }
    init_ok(&pid, 0.0935, 0.0, 0.1511, &o);
    for (int k = 0; k < 20; k++) {
        fes_pid_update(&pid, 180.0, 1.5 * k);
        fes_assert_abs(fes_pid_get_integral(&pid), 0.0, 0);
    }
}

/* Without anti-windup the same saturated pulses wind the integral up. */
static void none_winds_up_while_saturated(void **state)
{
    (void)state;
    fes_pid_options o;
    fes_pid_options_init(&o);
    o.anti_windup = FES_PID_AW_NONE;
    fes_pid pid;
    init_ok(&pid, 0.0935, 0.0012, 0.1511, &o);
    for (int k = 0; k < 50; k++)
        fes_assert_abs(fes_pid_update(&pid, 80.0, 0.0), 2.6, 0);
    fes_assert_rel(fes_pid_get_integral(&pid), 50 * 0.0012 * 80, TOL);
}

/* ---- rate limit and soft start ---- */

static void rate_limit_bounds_each_step(void **state)
{
    (void)state;
    fes_pid_options o = with_limits(0.2, 2.0);
    o.rate_max = 0.25;
    fes_pid pid;
    init_ok(&pid, 0.1, 0.0, 0.0, &o);
    /* alpha_{-1} = alpha_min = 0.2, so the ramp starts there. */
    const step s[] = {
        {15, 0, 15, 0, 1.5, 0.45}, {15, 0, 15, 0, 1.5, 0.7}, {15, 0, 15, 0, 1.5, 0.95},
        {15, 0, 15, 0, 1.5, 1.2},  {11, 0, 11, 0, 1.1, 1.1}, {0, 0, 0, 0, 0, 0.85},
        {0, 0, 0, 0, 0, 0.6},      {0, 0, 0, 0, 0, 0.35},    {0, 0, 0, 0, 0, 0.2},
    };
    play(&pid, s, sizeof s / sizeof s[0]);
}

/* rate_max 0 and +inf both mean no rate limit. */
static void rate_limit_zero_and_inf_are_off(void **state)
{
    (void)state;
    fes_pid_options o;
    fes_pid_options_init(&o);
    const double off[] = {0.0, (double)INFINITY};
    for (size_t i = 0; i < 2; i++) {
        o.rate_max = off[i];
        fes_pid pid;
        init_ok(&pid, 1.0, 0.0, 0.0, &o);
        fes_assert_abs(fes_pid_update(&pid, 100.0, 0.0), 2.6, 0);
        fes_assert_abs(fes_pid_update(&pid, 0.0, 100.0), 0.0, 0);
    }
}

/* With 1 + rate_max not representable, the rounded band would allow a step
 * of one ulp (2.2e-16 > 1.5e-16): the output stays put instead. */
static void rate_limit_holds_in_floating_point(void **state)
{
    (void)state;
    fes_pid_options o = with_limits(1.0, 3.0);
    o.rate_max = 1.5e-16;
    fes_pid pid;
    init_ok(&pid, 1.0, 0.0, 0.0, &o);
    for (int k = 0; k < 5; k++)
        fes_assert_abs(fes_pid_update(&pid, 100.0, 0.0), 1.0, 0);
}

/* upper(k) = alpha_min + (alpha_max - alpha_min) k / N for k < N: with
 * alpha_min 0.1, alpha_max 2.1, N 4 the limits are 0.1 0.6 1.1 1.6 2.1.
 * Clamping keeps the integral still during the whole ramp, and a reset
 * starts the ramp again. */
static void soft_start_ramps_the_upper_limit(void **state)
{
    (void)state;
    fes_pid_options o = with_limits(0.1, 2.1);
    o.soft_start_pulses = 4;
    fes_pid pid;
    init_ok(&pid, 1.0, 0.01, 0.0, &o);
    const double limit[] = {0.1, 0.6, 1.1, 1.6, 2.1, 2.1, 2.1};
    for (int pass = 0; pass < 2; pass++) {
        fes_assert_abs(fes_pid_get_upper(&pid), 0.1, 0); /* before the first pulse */
        for (size_t k = 0; k < sizeof limit / sizeof limit[0]; k++) {
            fes_assert_abs(fes_pid_update(&pid, 100.0, 0.0), limit[k], 1e-15);
            fes_assert_abs(fes_pid_get_upper(&pid), limit[k], 1e-15);
            fes_assert_abs(fes_pid_get_integral(&pid), 0.0, 0);
        }
        fes_pid_reset(&pid);
    }
}

/* ---- closed loop on a first-order plant y(k+1) = a y(k) + b alpha(k) ---- */

/* Run n pulses from y(0) = 0 at constant reference r; y[k] is the force
 * measured at pulse k. Asserts the controller never limited its output. */
static void run_plant(fes_pid *pid, double a, double b, double r, double *y, size_t n)
{
    y[0] = 0.0;
    for (size_t k = 0; k + 1 < n; k++) {
        double alpha = fes_pid_update(pid, r, y[k]);
        assert_true(alpha == fes_pid_get_unsaturated(pid));
        y[k + 1] = a * y[k] + b * alpha;
    }
}

/*
 * P: y(k+1) = (a - b Kp) y(k) + b Kp r, so with c = a - b Kp
 * y(k) = y_ss (1 - c^k), y_ss = b Kp r / (1 - c).
 * Here c = 0.9 - 0.5*0.3 = 0.75 and y_ss = 0.6 r.
 */
static void p_control_of_a_first_order_plant_matches_closed_form(void **state)
{
    (void)state;
    const double a = 0.9, b = 0.5, Kp = 0.3, r = 83.75;
    fes_pid_options o = with_limits(0.0, 1e9);
    fes_pid pid;
    init_ok(&pid, Kp, 0.0, 0.0, &o);
    double y[80];
    run_plant(&pid, a, b, r, y, 80);
    const double c = a - b * Kp, yss = b * Kp * r / (1.0 - c);
    fes_assert_rel(yss, 0.6 * r, 1e-15);
    for (size_t k = 1; k < 80; k++)
        fes_assert_rel(y[k], yss * (1.0 - pow(c, (double)k)), TOL);
}

/*
 * PI, u(k) = Kp e(k) + Ki sum_{i<=k} e(i). Differencing u and the plant:
 *   y(k+1) = (1 + c - b Ki) y(k) - c y(k-1) + b Ki r,   c = a - b Kp,
 * so w = y - r obeys w(k+1) = (1 + c - b Ki) w(k) - c w(k-1), with roots
 * l1,2 of l^2 - (1 + c - b Ki) l + c, w(0) = -r, w(1) = b (Kp + Ki) r - r:
 *   w(k) = A l1^k + B l2^k, A = (w1 - l2 w0)/(l1 - l2), B = w0 - A.
 * a 0.9, b 0.5, Kp 0.3, Ki 0.02: l^2 - 1.74 l + 0.75, l = 0.953, 0.787.
 */
static void pi_control_of_a_first_order_plant_matches_closed_form(void **state)
{
    (void)state;
    const double a = 0.9, b = 0.5, Kp = 0.3, Ki = 0.02, r = 83.75;
    fes_pid_options o = with_limits(0.0, 1e9);
    fes_pid pid;
    init_ok(&pid, Kp, Ki, 0.0, &o);
    double y[200];
    run_plant(&pid, a, b, r, y, 200);

    const double c = a - b * Kp, s = 1.0 + c - b * Ki;
    const double disc = sqrt(s * s - 4.0 * c);
    const double l1 = 0.5 * (s + disc), l2 = 0.5 * (s - disc);
    const double w0 = -r, w1 = b * (Kp + Ki) * r - r;
    const double A = (w1 - l2 * w0) / (l1 - l2), B = w0 - A;
    for (size_t k = 1; k < 200; k++) {
        double w = A * pow(l1, (double)k) + B * pow(l2, (double)k);
        fes_assert_rel(y[k], r + w, TOL);
    }
    fes_assert_rel(y[199], r, 1e-3); /* integral action: no steady-state error */
}

/* Table 1 gains on the plant over a staircase, in both the default and the
 * paper settings with a 2.6 ceiling: never outside [0, 2.6]. */
static void saturation_is_never_exceeded(void **state)
{
    (void)state;
    fes_pid_gains g;
    fes_pid_gains_table1(&g);
    for (int mode = 0; mode < 2; mode++) {
        fes_pid_options o;
        if (mode)
            fes_pid_options_paper(&o);
        else
            fes_pid_options_init(&o);
        o.alpha_max = 2.6;
        fes_pid pid;
        assert_int_equal(fes_pid_init(&pid, &g, &o, NULL), FES_OK);
        double y = 0.0;
        int hits = 0;
        for (int k = 0; k < 300; k++) {
            double ref = k < 100 ? 80.0 : k < 200 ? 130.0 : 180.0;
            double alpha = fes_pid_update(&pid, ref, y);
            assert_true(alpha >= 0.0 && alpha <= 2.6);
            hits += alpha == 2.6;
            y = 0.8 * y + 9.5 * alpha;
        }
        assert_true(hits > 0);
    }
}

/* ---- faults ---- */

static void non_finite_input_latches_stimulation_off(void **state)
{
    (void)state;
    const double bad[] = {(double)NAN, (double)INFINITY, -(double)INFINITY};
    fes_pid_options o;
    fes_pid_options_init(&o);
    o.alpha_min = 0.3; /* "off" is 0, not alpha_min */
    for (size_t i = 0; i < 3; i++) {
        for (int in_ref = 0; in_ref < 2; in_ref++) {
            fes_pid pid;
            init_ok(&pid, 0.0935, 0.0012, 0.1511, &o);
            double a0 = fes_pid_update(&pid, 40.0, 12.5);
            double a1 = fes_pid_update(&pid, 40.0, 20.25);
            double integral = fes_pid_get_integral(&pid);
            assert_true(a0 > 0.3 && a1 > 0.3);
            double out = in_ref ? fes_pid_update(&pid, bad[i], 20.0)
                                : fes_pid_update(&pid, 40.0, bad[i]);
            fes_assert_abs(out, 0.0, 0);
            assert_true(fes_pid_faulted(&pid));
            assert_int_equal(fes_pid_get_fault(&pid), FES_PID_FAULT_INPUT);
            fes_assert_abs(fes_pid_get_output(&pid), 0.0, 0);
            /* Latched: good inputs do not bring it back, state is frozen. */
            for (int k = 0; k < 5; k++)
                fes_assert_abs(fes_pid_update(&pid, 40.0, 20.0), 0.0, 0);
            fes_assert_abs(fes_pid_get_integral(&pid), integral, 0);
            assert_int_equal(fes_pid_get_pulses(&pid), 2);
            /* Reset clears it and starts afresh. */
            fes_pid_reset(&pid);
            assert_false(fes_pid_faulted(&pid));
            fes_assert_abs(fes_pid_update(&pid, 40.0, 12.5), a0, 0);
        }
    }
}

/* Finite inputs whose arithmetic overflows also turn stimulation off. */
static void overflow_latches_stimulation_off(void **state)
{
    (void)state;
    fes_pid pid;
    init_ok(&pid, 0.0935, 0.0012, 0.1511, NULL);
    fes_assert_abs(fes_pid_update(&pid, 1e308, -1e308), 0.0, 0); /* e = inf */
    assert_int_equal(fes_pid_get_fault(&pid), FES_PID_FAULT_OVERFLOW);
    fes_assert_abs(fes_pid_update(&pid, 1.0, 0.0), 0.0, 0);

    init_ok(&pid, 1e300, 0.0, 0.0, NULL);
    fes_assert_abs(fes_pid_update(&pid, 1e10, 0.0), 0.0, 0); /* P = 1e310 */
    assert_int_equal(fes_pid_get_fault(&pid), FES_PID_FAULT_OVERFLOW);

    /* The paper's unbounded integral eventually overflows too. */
    fes_pid_options o;
    fes_pid_options_paper(&o);
    init_ok(&pid, 0.0, 1e4, 0.0, &o);
    int k = 0;
    while (!fes_pid_faulted(&pid) && k < 100) {
        assert_true(fes_pid_update(&pid, 1e303, 0.0) <= 1e9);
        k++;
    }
    assert_int_equal(fes_pid_get_fault(&pid), FES_PID_FAULT_OVERFLOW);
    assert_true(k > 1);
    fes_pid_reset(&pid);
    fes_assert_abs(fes_pid_update(&pid, 1.0, 0.5), 1e4 * 0.5, 0);
}

/* ---- validation ---- */

typedef struct bad_field {
    const char *field; /* which field to spoil */
    double value;
    const char *expect; /* substring of *why */
} bad_field;

static double *field_of(const char *name, fes_pid_gains *g, fes_pid_options *o)
{
    if (!strcmp(name, "Kp"))
        return &g->Kp;
    if (!strcmp(name, "Ki"))
        return &g->Ki;
    if (!strcmp(name, "Kd"))
        return &g->Kd;
    if (!strcmp(name, "alpha_min"))
        return &o->alpha_min;
    if (!strcmp(name, "alpha_max"))
        return &o->alpha_max;
    if (!strcmp(name, "rate_max"))
        return &o->rate_max;
    if (!strcmp(name, "kb"))
        return &o->kb;
    fail_msg("no field %s", name);
    return NULL;
}

static void expect_einval(const fes_pid_gains *g, const fes_pid_options *o, const char *expect)
{
    fes_pid pid;
    const char *why = NULL;
    assert_int_equal(fes_pid_init(&pid, g, o, &why), FES_EINVAL);
    assert_non_null(why);
    if (!strstr(why, expect))
        fail_msg("message '%s' does not name '%s'", why, expect);
    assert_int_equal(fes_pid_init(&pid, g, o, NULL), FES_EINVAL); /* why may be NULL */
    /* A rejected controller never stimulates, not even after a reset. */
    assert_int_equal(fes_pid_get_fault(&pid), FES_PID_FAULT_CONFIG);
    fes_assert_abs(fes_pid_update(&pid, 80.0, 0.0), 0.0, 0);
    fes_pid_reset(&pid);
    assert_int_equal(fes_pid_get_fault(&pid), FES_PID_FAULT_CONFIG);
    fes_assert_abs(fes_pid_update(&pid, 80.0, 0.0), 0.0, 0);
}

static void init_rejects_every_bad_field(void **state)
{
    (void)state;
    const double nan = (double)NAN, inf = (double)INFINITY;
    const bad_field cases[] = {
        {"Kp", -0.0935, "Kp"},         {"Kp", nan, "Kp"},           {"Kp", inf, "Kp"},
        {"Ki", -1e-9, "Ki"},           {"Ki", nan, "Ki"},           {"Ki", inf, "Ki"},
        {"Kd", -0.1511, "Kd"},         {"Kd", nan, "Kd"},           {"Kd", -inf, "Kd"},
        {"alpha_min", -0.25, "alpha_min"}, {"alpha_min", nan, "alpha_min"},
        {"alpha_min", inf, "alpha_min"},   {"alpha_max", nan, "alpha_max"},
        {"alpha_max", inf, "alpha_max"},   {"alpha_max", 0.0, "alpha_max must be > alpha_min"},
        {"alpha_max", -2.6, "alpha_max"},  {"rate_max", -0.05, "rate_max"},
        {"rate_max", nan, "rate_max"},     {"rate_max", -inf, "rate_max"},
        {"kb", 0.0, "kb"},             {"kb", 1.5, "kb"},           {"kb", nan, "kb"},
        {"kb", -0.5, "kb"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        fes_pid_gains g;
        fes_pid_gains_table1(&g);
        fes_pid_options o;
        fes_pid_options_init(&o);
        *field_of(cases[i].field, &g, &o) = cases[i].value;
        expect_einval(&g, &o, cases[i].expect);
    }

    fes_pid_gains g;
    fes_pid_gains_table1(&g);
    fes_pid_options o;
    fes_pid_options_init(&o);
    o.alpha_min = 1.25;
    o.alpha_max = 1.25; /* equal limits: no control range */
    expect_einval(&g, &o, "alpha_max must be > alpha_min");
    o.alpha_max = 1.0;
    expect_einval(&g, &o, "alpha_max must be > alpha_min");

    fes_pid_options_init(&o);
    o.anti_windup = (fes_pid_anti_windup)7;
    expect_einval(&g, &o, "anti_windup");
    fes_pid_options_init(&o);
    o.derivative = (fes_pid_derivative)-1;
    expect_einval(&g, &o, "derivative");
    fes_pid_options_init(&o);
    o.integral = (fes_pid_integral)2;
    expect_einval(&g, &o, "integral");
}

/* Edge values that are valid: zero gains, huge finite limits, rate +inf. */
static void init_accepts_edge_values(void **state)
{
    (void)state;
    fes_pid_options o = with_limits(0.0, DBL_MAX);
    o.rate_max = (double)INFINITY;
    o.kb = DBL_MIN;
    fes_pid pid;
    init_ok(&pid, 0.0, 0.0, 0.0, &o);
    fes_assert_abs(fes_pid_update(&pid, 80.0, 0.0), 0.0, 0);
    init_ok(&pid, 0.0935, 0.0012, 0.1511, NULL); /* NULL options: defaults */
    fes_assert_abs(fes_pid_update(&pid, 80.0, 0.0), 2.6, 0);
}

/* init copies: changing the caller's structs later changes nothing. */
static void init_copies_and_reset_replays(void **state)
{
    (void)state;
    fes_pid_gains g;
    fes_pid_gains_table1(&g);
    fes_pid_options o;
    fes_pid_options_init(&o);
    fes_pid pid;
    assert_int_equal(fes_pid_init(&pid, &g, &o, NULL), FES_OK);
    g.Kp = 100.0;
    o.alpha_max = 1e9;
    double first[40];
    double y = 0.0;
    for (int k = 0; k < 40; k++) {
        first[k] = fes_pid_update(&pid, k < 20 ? 80.0 : 130.0, y);
        assert_true(first[k] <= 2.6);
        y = 0.85 * y + 7.75 * first[k];
    }
    fes_pid_reset(&pid);
    assert_int_equal(fes_pid_get_pulses(&pid), 0);
    fes_assert_abs(fes_pid_get_integral(&pid), 0.0, 0);
    y = 0.0;
    for (int k = 0; k < 40; k++) {
        double alpha = fes_pid_update(&pid, k < 20 ? 80.0 : 130.0, y);
        fes_assert_abs(alpha, first[k], 0); /* bit-identical replay */
        y = 0.85 * y + 7.75 * alpha;
    }
}

/* ---- property tests ---- */

/* splitmix64 (Steele, Lea & Flood 2014): a local PRNG, so the library and
 * the test do not depend on libc's rand. */
static uint64_t splitmix64(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15u);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9u;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBu;
    return z ^ (z >> 31);
}

/* Uniform in [0, 1). */
static double uniform(uint64_t *s) { return (double)(splitmix64(s) >> 11) * 0x1.0p-53; }

/* Log-uniform in [10^lo, 10^hi). */
static double log_uniform(uint64_t *s, double lo, double hi)
{
    return pow(10.0, lo + (hi - lo) * uniform(s));
}

static size_t below(uint64_t *s, size_t n) { return (size_t)(splitmix64(s) % n); }

/* A gain over several decades, sometimes exactly 0. */
static double random_gain(uint64_t *s, double hi_exp)
{
    return below(s, 10) == 0 ? 0.0 : log_uniform(s, -6.0, hi_exp);
}

enum { MAG_NORMAL, MAG_HUGE, MAG_TINY };

typedef struct tally {
    size_t updates, at_upper, at_lower, at_rate, input_faults, overflow_faults;
} tally;

/* One random controller on one random signal, checking after every pulse:
 * finite; in [alpha_min, upper(k)]; upper(k) as documented; within the rate
 * limit of the previous output; and the clamping rule. */
static void random_case(uint64_t *s, tally *t)
{
    int mag_class = (int)below(s, 3);
    double mag = mag_class == MAG_HUGE ? 1e300 : mag_class == MAG_TINY ? 1e-300 : 300.0;
    double gain_exp = mag_class == MAG_HUGE ? 9.0 : 3.0;
    fes_pid_gains g = {random_gain(s, gain_exp), random_gain(s, gain_exp),
                       random_gain(s, gain_exp)};
    fes_pid_options o;
    fes_pid_options_init(&o);
    o.alpha_min = below(s, 2) ? 0.0 : log_uniform(s, -3.0, 1.0);
    o.alpha_max = o.alpha_min + log_uniform(s, -6.0, below(s, 4) ? 9.0 : 300.0);
    o.anti_windup = (fes_pid_anti_windup)below(s, 3);
    o.derivative = (fes_pid_derivative)below(s, 2);
    o.integral = (fes_pid_integral)below(s, 2);
    o.kb = 1.0 - uniform(s); /* (0, 1] */
    size_t rate_kind = below(s, 4);
    o.rate_max = rate_kind == 0   ? 0.0
                 : rate_kind == 1 ? (double)INFINITY
                                  : log_uniform(s, -17.0, rate_kind == 2 ? 0.0 : 300.0);
    o.soft_start_pulses = below(s, 2) ? 0 : 1 + below(s, 60);
    int rate_on = o.rate_max > 0.0 && isfinite(o.rate_max);

    fes_pid pid;
    const char *why = NULL;
    if (fes_pid_init(&pid, &g, &o, &why) != FES_OK)
        fail_msg("random options rejected: %s", why);

    size_t n = 50 + below(s, 250);
    size_t bad_at = below(s, 20) == 0 ? below(s, n) : SIZE_MAX; /* inject NaN/Inf */
    double ref = mag * uniform(s), y = 0.0, prev = o.alpha_min, upper_prev = 0.0;
    int faulted = 0;
    for (size_t k = 0; k < n; k++) {
        if (below(s, 20) == 0)
            ref = mag * (uniform(s) - 0.1);
        double meas = mag_class == MAG_NORMAL ? y + 2.0 * (uniform(s) - 0.5)
                                              : mag * (2.0 * uniform(s) - 1.0);
        double r_in = ref;
        if (k == bad_at) {
            const double bad[] = {(double)NAN, (double)INFINITY, -(double)INFINITY};
            if (below(s, 2))
                r_in = bad[below(s, 3)];
            else
                meas = bad[below(s, 3)];
        }
        double integral_before = fes_pid_get_integral(&pid);
        double alpha = fes_pid_update(&pid, r_in, meas);
        t->updates++;

        if (faulted || fes_pid_faulted(&pid)) {
            assert_true(alpha == 0.0);
            if (!faulted) {
                faulted = 1;
                if (k == bad_at) {
                    assert_int_equal(fes_pid_get_fault(&pid), FES_PID_FAULT_INPUT);
                    t->input_faults++;
                } else {
                    /* Overflow needs huge numbers; ordinary forces never fault. */
                    assert_int_equal(fes_pid_get_fault(&pid), FES_PID_FAULT_OVERFLOW);
                    assert_int_equal(mag_class, MAG_HUGE);
                    t->overflow_faults++;
                }
            }
            continue;
        }
        assert_true(k != bad_at);

        double upper = fes_pid_get_upper(&pid);
        assert_true(isfinite(alpha));
        if (!(alpha >= o.alpha_min && alpha <= upper))
            fail_msg("alpha %.17g outside [%.17g, %.17g] at pulse %zu", alpha, o.alpha_min,
                     upper, k);
        assert_true(upper <= o.alpha_max && upper >= upper_prev && upper >= o.alpha_min);
        if (k < o.soft_start_pulses) {
            double frac = (double)k / (double)o.soft_start_pulses;
            fes_assert_rel(upper, o.alpha_min + (o.alpha_max - o.alpha_min) * frac, 1e-15);
        } else {
            fes_assert_abs(upper, o.alpha_max, 0);
        }
        if (rate_on && !(fabs(alpha - prev) <= o.rate_max))
            fail_msg("step %.17g > rate %.17g at pulse %zu", fabs(alpha - prev), o.rate_max, k);

        /* Clamping: the integral moves only in a direction the limits let
         * the output follow (tolerance: the rate fix-up may move an ulp). */
        double u = fes_pid_get_unsaturated(&pid), integral = fes_pid_get_integral(&pid);
        double slack = 1e-12 * fabs(u) + 1e-300;
        if (o.anti_windup == FES_PID_AW_CLAMP && integral > integral_before)
            assert_true(alpha >= u - slack);
        if (o.anti_windup == FES_PID_AW_CLAMP && integral < integral_before)
            assert_true(alpha <= u + slack);

        t->at_upper += (size_t)(alpha == upper && u > upper);
        t->at_lower += (size_t)(alpha == o.alpha_min && u < o.alpha_min);
        t->at_rate += (size_t)(rate_on && fabs(alpha - prev) >= 0.5 * o.rate_max && alpha != u);
        prev = alpha;
        upper_prev = upper;
        if (mag_class == MAG_NORMAL)
            y = 0.9 * y + 40.0 * alpha / (1.0 + o.alpha_max); /* a bounded plant */
    }
}

static void random_controllers_stay_within_their_limits(void **state)
{
    (void)state;
    uint64_t seed = 0x5EEDF00Du;
    size_t cases = (size_t)(4000.0 * fes_test_scale());
    if (cases < 200)
        cases = 200;
    tally t = {0};
    for (size_t i = 0; i < cases; i++)
        random_case(&seed, &t);
    /* The cases reached every regime they are meant to test. */
    assert_true(t.updates > 50 * cases);
    assert_true(t.at_upper > cases);
    assert_true(t.at_lower > cases);
    assert_true(t.at_rate > cases / 10);
    assert_true(t.input_faults > cases / 40);
    assert_true(t.overflow_faults > 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(options_init_sets_the_safe_defaults),
        cmocka_unit_test(options_paper_is_the_literal_controller),
        cmocka_unit_test(paper_mode_follows_eq8_term_by_term),
        cmocka_unit_test(trapezoid_integrates_the_mean_of_consecutive_errors),
        cmocka_unit_test(trapezoid_is_the_sum_with_kp_less_half_ki),
        cmocka_unit_test(derivative_on_measurement_ignores_reference_steps),
        cmocka_unit_test(table1_first_pulse_kick_only_in_paper_mode),
        cmocka_unit_test(clamp_drops_errors_that_push_into_the_limit),
        cmocka_unit_test(clamp_integrates_errors_that_pull_out_of_the_limit),
        cmocka_unit_test(backcalc_feeds_the_saturation_excess_back),
        cmocka_unit_test(backcalc_gain_one_tracks_the_limit_and_zero_ki_never_winds),
        cmocka_unit_test(none_winds_up_while_saturated),
        cmocka_unit_test(rate_limit_bounds_each_step),
        cmocka_unit_test(rate_limit_zero_and_inf_are_off),
        cmocka_unit_test(rate_limit_holds_in_floating_point),
        cmocka_unit_test(soft_start_ramps_the_upper_limit),
        cmocka_unit_test(p_control_of_a_first_order_plant_matches_closed_form),
        cmocka_unit_test(pi_control_of_a_first_order_plant_matches_closed_form),
        cmocka_unit_test(saturation_is_never_exceeded),
        cmocka_unit_test(non_finite_input_latches_stimulation_off),
        cmocka_unit_test(overflow_latches_stimulation_off),
        cmocka_unit_test(init_rejects_every_bad_field),
        cmocka_unit_test(init_accepts_edge_values),
        cmocka_unit_test(init_copies_and_reset_replays),
        cmocka_unit_test(random_controllers_stay_within_their_limits),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
