/*
 * test_ding_force.c - the force dynamics written once (src/ding_force.h):
 * every partial derivative against a central difference, the two forms of
 * the rate and the linear form agreeing, the calcium step's and R_i's
 * stated partials against differences, and the fatigue rate.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>

#include "ding_force.h"
#include "test_util.h"

/* The points: (A N/ms, tau1 ms, tau2 ms, Km, C_N, F N), the paper's muscle
 * at rest and mid-train, and a stiff corner. */
static const double PTS[][6] = {
    {3.009, 50.957, 124.4, 0.103, 0.0, 0.0},
    {3.009, 50.957, 124.4, 0.103, 0.8, 120.0},
    {2.2815, 47.824, 102.2, 0.73203, 2.5, 300.0},
    {0.5, 0.3, 5.0, 1e-3, 1e-4, 1e-3},
};

/* f at the point with coordinate i (0 A, 1 tau1, 2 tau2, 3 Km, 4 C_N, 5 F) moved by d. */
static double f_at(const double *q, int i, double d)
{
    double v[6];
    for (int j = 0; j < 6; j++)
        v[j] = q[j] + (j == i ? d : 0.0);
    return fes_ding_force_rate(v[0], v[1], v[2], v[3], v[4], v[5]);
}

static void partials_match_differences(void **state)
{
    (void)state;
    for (size_t k = 0; k < sizeof PTS / sizeof PTS[0]; k++) {
        const double *q = PTS[k];
        fes_ding_force_partials d;
        const double f = fes_ding_force_partials_at(q[0], q[1], q[2], q[3], q[4], q[5], &d);
        const double fr = fes_ding_force_rate(q[0], q[1], q[2], q[3], q[4], q[5]);
        /* the reciprocal and the division forms differ by rounding only */
        assert_true(fabs(f - fr) <= 1e-14 * (fabs(fr) + 1.0));
        double a, kk;
        fes_ding_force_coeffs(q[0], q[1], q[2], q[3], q[4], &a, &kk);
        assert_true(fabs((a - kk * q[5]) - fr) <= 1e-13 * (fabs(fr) + fabs(a) + 1.0));
        const double got[6] = {d.dA, d.dtau1, d.dtau2, d.dKm, d.dc, d.dF};
        for (int i = 0; i < 6; i++) {
            const double h = 1e-6 * (fabs(q[i]) + 1e-3);
            const double fd = (f_at(q, i, h) - f_at(q, i, -h)) / (2.0 * h);
            if (fabs(got[i] - fd) > 1e-6 * (fabs(fd) + 1e-6))
                fail_msg("point %zu, coordinate %d: partial %.12g, difference %.12g", k, i,
                         got[i], fd);
        }
        assert_true(d.x == fes_ding_x(q[4], q[3]));
    }
}

static void calcium_step_partials_match_differences(void **state)
{
    (void)state;
    const double c0 = 0.4, E = 1.3, h = 1.0;
    for (double tc = 5.0; tc <= 40.0; tc *= 2.0) {
        const double dec = exp(-h / tc), c1 = fes_ding_cn_after(c0, E, h / tc, dec);
        /* the stated partials */
        const double dc_dtc = h / (tc * tc) * (c1 - E * dec);
        const double dt = 1e-6 * tc;
        const double cp = fes_ding_cn_after(c0, E, h / (tc + dt), exp(-h / (tc + dt)));
        const double cm = fes_ding_cn_after(c0, E, h / (tc - dt), exp(-h / (tc - dt)));
        assert_true(fabs(dc_dtc - (cp - cm) / (2.0 * dt)) < 1e-7);
        const double dE = 1e-6;
        const double ep = fes_ding_cn_after(c0, E + dE, h / tc, dec);
        assert_true(fabs((ep - c1) / dE - h / tc * dec) < 1e-7);
        /* the exact solution of dC/dt = (E - C)/tau_c, dE/dt = -E/tau_c:
         * a thousand RK4 steps of the pair agree with it */
        double c = c0, e = E;
        const int n = 1000;
        const double s = h / n;
        for (int i = 0; i < n; i++) {
            double k1c = (e - c) / tc, k1e = -e / tc;
            double c2 = c + 0.5 * s * k1c, e2 = e + 0.5 * s * k1e;
            double k2c = (e2 - c2) / tc, k2e = -e2 / tc;
            double c3 = c + 0.5 * s * k2c, e3 = e + 0.5 * s * k2e;
            double k3c = (e3 - c3) / tc, k3e = -e3 / tc;
            double c4 = c + s * k3c, e4 = e + s * k3e;
            double k4c = (e4 - c4) / tc, k4e = -e4 / tc;
            c += s / 6.0 * (k1c + 2.0 * k2c + 2.0 * k3c + k4c);
            e += s / 6.0 * (k1e + 2.0 * k2e + 2.0 * k3e + k4e);
        }
        assert_true(fabs(c - c1) < 1e-12);
    }
}

static void pulse_and_fatigue_rules(void **state)
{
    (void)state;
    /* R_i: 1 for an infinitely old pulse, R0 for a pulse on top of one */
    assert_true(fes_ding_R(1.7, 0.0) == 1.0);
    assert_true(fes_ding_R(1.7, 1.0) == 1.7);
    const double R0 = 1.9, tc = 20.0, dt = 12.5;
    const double dR = (R0 - 1.0) * exp(-dt / tc) * dt / (tc * tc);
    const double e = 1e-6;
    const double fd = (fes_ding_R(R0, exp(-dt / (tc + e))) - fes_ding_R(R0, exp(-dt / (tc - e)))) /
                      (2.0 * e);
    assert_true(fabs(dR - fd) < 1e-8);
    /* R0 follows Km only when asked */
    assert_true(fes_ding_R0(1.5, 0.1, 0.3, 0) == 1.5);
    assert_true(fabs(fes_ding_R0(1.5, 0.1, 0.3, 1) - 1.7) < 1e-15);
    /* a fatigue state relaxes to its rest value and moves with the force */
    assert_true(fes_ding_fatigue_rate(2.0, 2.0, 0.01, -1e-5, 0.0) == 0.0);
    assert_true(fes_ding_fatigue_rate(1.0, 2.0, 0.01, 0.0, 100.0) == 0.01);
    assert_true(fabs(fes_ding_fatigue_rate(2.0, 2.0, 0.01, -1e-5, 100.0) + 1e-3) < 1e-15);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(partials_match_differences),
        cmocka_unit_test(calcium_step_partials_match_differences),
        cmocka_unit_test(pulse_and_fatigue_rules),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
