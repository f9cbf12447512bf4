/*
 * test_nmpc_knee.c - the predictive controller on the knee angle
 * (fes_nmpc_options.angle): its prediction against the simulator, its
 * sensitivities d theta/du against central differences for every family
 * the knee takes, the controller's copy of the knee against the plant
 * (the same bits, the output disturbance exactly 0), the disturbance's
 * correction of a plant mismatch (no steady offset), no allocation per
 * decision, the closed loop through fes_control, refusals.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fes/control.h"
#include "fes/joint.h"
#include "fes/nmpc.h"
#include "fes/sim.h"
#include "fes_internal.h"
#include "test_util.h"

#define T_MS 25.0

static fes_params knee_model(const char *name)
{
    fes_params p;
    assert_int_equal(fes_params_preset(name, &p), FES_OK);
    assert_int_equal(fes_joint_preset("knee", &p.joint), FES_OK);
    p.has_joint = 1;
    return p;
}

static fes_nmpc_options angle_options(void)
{
    fes_control_options co;
    fes_control_options_init(&co);
    co.period_ms = T_MS;
    co.angle = 1;
    fes_control_nmpc_defaults(&co, &co.horizon, &co.w_rate);
    fes_nmpc_options o;
    fes_control_nmpc_options(&co, &o);
    return o;
}

static fes_ref *ref_of(const char *spec)
{
    fes_ref *r = fes_ref_alloc();
    assert_non_null(r);
    assert_int_equal(fes_ref_parse(r, spec, NULL, NULL, NULL), FES_OK);
    return r;
}

/* The prediction is fes_sim's knee played on the same pulses; its
 * derivatives agree with central differences of the prediction. */
static void sensitivities_match_central_differences(void **state)
{
    (void)state;
    static const char *models[] = {"ding2003", "ding2003-fatigue", "paper", "marion2009",
                                   "marion2009-fatigue", "veltink1992", "veltink1992-riener"};
    enum { N = 10, M = 320 };
    static double th[M], S[M * N], tp[M], tm[M];
    for (size_t mi = 0; mi < sizeof models / sizeof models[0]; mi++) {
        fes_params p = knee_model(models[mi]);
        fes_nmpc_options o = angle_options();
        double u[N];
        for (size_t i = 0; i < N; i++) /* Veltink: between threshold and saturation */
            u[i] = p.family == FES_FAMILY_VELTINK ? 0.6 + 0.05 * (double)i
                                                  : 0.6 + 0.17 * (double)i;
        fes_error err;
        if (fes_nmpc_predict_opts(&p, &o, u, N, M, th, S, &err) != FES_OK)
            fail_msg("%s: %s", models[mi], err.msg);
        /* the angle is the simulator's on the grid */
        fes_sim s;
        assert_int_equal(fes_sim_init(&s, &p, 0, NULL), FES_OK);
        size_t k = 0;
        for (size_t j = 0; j < M; j++) {
            double t = (double)(j + 1);
            while (k < N && (double)k * T_MS <= t - 1.0 + 1e-9 && (double)k * T_MS < t) {
                assert_int_equal(fes_sim_advance(&s, (double)k * T_MS), FES_OK);
                assert_int_equal(fes_sim_pulse(&s, u[k]), FES_OK);
                k++;
            }
            assert_int_equal(fes_sim_advance(&s, t), FES_OK);
            assert_true(th[j] == fes_sim_theta_deg(&s));
        }
        double smax = 0.0, emax = 0.0;
        for (size_t i = 0; i < N; i++) {
            const double h = 1e-4;
            double up[N], um[N];
            memcpy(up, u, sizeof up);
            memcpy(um, u, sizeof um);
            up[i] += h;
            um[i] -= h;
            assert_int_equal(fes_nmpc_predict_opts(&p, &o, up, N, M, tp, NULL, NULL), FES_OK);
            assert_int_equal(fes_nmpc_predict_opts(&p, &o, um, N, M, tm, NULL, NULL), FES_OK);
            for (size_t j = 0; j < M; j++) {
                const double cd = (tp[j] - tm[j]) / (2.0 * h), sd = S[j * N + i];
                /* nothing before the pulse: exact zeros */
                if ((double)(j + 1) <= (double)i * T_MS)
                    assert_true(sd == 0.0 && cd == 0.0);
                smax = fmax(smax, fabs(cd));
                emax = fmax(emax, fabs(cd - sd));
            }
        }
        assert_true(smax > 1.0); /* degrees per unit scale: the knee moves */
        if (!(emax <= 1e-5 * smax))
            fail_msg("%s: derivative error %.3g of %.3g", models[mi], emax, smax);
    }
}

/* One loop on the plant q with the controller's model p, the NMPC
 * decided at every pulse from -theta, the plant stepped on the 1 ms grid
 * (fes_control's stops). Returns the angle at the end; *d_max the
 * largest |d| seen. */
static double run_loop(const fes_params *p, const fes_params *q, const char *spec, double *d_max,
                       int check_bits)
{
    fes_ref *r = ref_of(spec);
    fes_nmpc_options o = angle_options();
    fes_nmpc *m = fes_nmpc_alloc();
    fes_error err;
    if (fes_nmpc_set(m, p, r, &o, &err) != FES_OK)
        fail_msg("set: %s", err.msg);
    fes_sim s;
    assert_int_equal(fes_sim_init(&s, q, 0, NULL), FES_OK);
    *d_max = 0.0;
    size_t k = 0, ng = (size_t)r->end_ms;
    fes_alloc_reset();
    for (size_t j = 0; j <= ng; j++) {
        const double t = (double)j;
        if ((double)k * T_MS <= t && (double)k * T_MS < r->end_ms) {
            assert_int_equal(fes_sim_advance(&s, t), FES_OK);
            double u, d;
            int rc = fes_nmpc_decide(m, t, -fes_sim_theta_deg(&s), &u);
            assert_true(rc == FES_OK || rc == FES_MAXITER);
            assert_true(u >= 0.0 && u <= o.u_max);
            if (p->family == FES_FAMILY_VELTINK) /* no current or a recruiting one */
                assert_true(u == 0.0 ||
                            (u > 0.4 && u <= p->veltink.I_sat_ma / o.i_ident_ma + 1e-12));
            const fes_sim *ks = fes_nmpc_get_knee(m, &d);
            assert_non_null(ks);
            if (check_bits)
                assert_true(ks->theta_rad == s.theta_rad && ks->F == s.F);
            *d_max = fmax(*d_max, fabs(d));
            assert_int_equal(fes_sim_pulse(&s, u), FES_OK);
            assert_int_equal(fes_nmpc_delivered(m, u), FES_OK);
            k++;
        }
        assert_int_equal(fes_sim_advance(&s, t), FES_OK);
    }
    assert_int_equal(fes_alloc_count(), 0);
    assert_null(fes_nmpc_get_estimator(m));
    fes_nmpc_free(m);
    fes_ref_free(r);
    return fes_sim_theta_deg(&s);
}

/* With the plant the model, the controller's knee is the plant's, bit for
 * bit, and the disturbance stays 0; it holds the reference. */
static void the_model_plant_keeps_the_disturbance_at_zero(void **state)
{
    (void)state;
    fes_params p = knee_model("ding2003");
    double dmax;
    double th = run_loop(&p, &p, "55@1500", &dmax, 1);
    assert_true(dmax == 0.0);
    assert_true(fabs(th - 55.0) < 0.05);
    /* Veltink's current-driven muscle (its box the currents between I_th
     * and I_sat, the threshold delivered as no current) */
    fes_params v = knee_model("veltink1992-riener");
    th = run_loop(&v, &v, "50@1500", &dmax, 1);
    assert_true(dmax == 0.0);
    if (!(fabs(th - 50.0) < 0.05))
        fail_msg("veltink ends at %.4g deg", th);
}

/* A plant whose muscle is 25 % weaker and whose passive moment is 30 %
 * stiffer: the disturbance takes up the difference and the knee ends at
 * the reference, where the model alone would leave an offset. */
static void the_disturbance_removes_a_plant_offset(void **state)
{
    (void)state;
    fes_params p = knee_model("ding2003"), q = p;
    q.A *= 0.75;
    q.joint.passive_scale = 1.3;
    double dmax;
    double th = run_loop(&p, &q, "50@2500", &dmax, 0);
    assert_true(dmax > 1.0); /* the mismatch is seen */
    if (!(fabs(th - 50.0) < 0.05))
        fail_msg("mismatched plant ends at %.4g deg, not 50", th);
}

/* Through fes_control on a staircase: every step held over its last
 * 500 ms, the current within the limit; the hard stop still applies. */
static void holds_a_staircase_through_fes_control(void **state)
{
    (void)state;
    fes_params p = knee_model("ding2003");
    fes_ref *r = ref_of("60@1500,45@1500");
    fes_control_options co;
    fes_control_options_init(&co);
    co.period_ms = T_MS;
    co.angle = 1;
    co.controller = FES_CONTROL_LAW_NMPC;
    fes_control_nmpc_defaults(&co, &co.horizon, &co.w_rate);
    assert_int_equal(co.horizon, 18);
    fes_control *c = fes_control_alloc();
    fes_error err;
    if (fes_control_set(c, &p, r, &co, &err) != FES_OK)
        fail_msg("set: %s", err.msg);
    assert_int_equal(fes_control_run(c), FES_OK);
    fes_control_metrics mt;
    fes_control_get_metrics(c, &mt);
    assert_true(mt.current_max_ma <= co.i_max_ma + 1e-9);
    assert_int_equal(fes_control_n_steps(c), 2);
    for (size_t i = 0; i < 2; i++) {
        fes_control_step st;
        assert_int_equal(fes_control_get_step(c, i, &st), FES_OK);
        if (!(st.max_abs_err_tail < 0.5))
            fail_msg("step %zu: %.3g deg off in its last 500 ms", i, st.max_abs_err_tail);
    }
    /* refusals: a model without a joint, the open loop on the angle */
    fes_params bare;
    fes_params_preset("ding2003", &bare);
    fes_nmpc_options o = angle_options();
    fes_nmpc *m = fes_nmpc_alloc();
    assert_int_equal(fes_nmpc_set(m, &bare, r, &o, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "no joint"));
    double u[200];
    fes_nmpc_open_loop_result res;
    assert_int_equal(fes_nmpc_open_loop(&p, r, &o, u, 200, &res, &err), FES_EINVAL);
    o.preview_ms = (double)NAN;
    assert_int_equal(fes_nmpc_set(m, &p, r, &o, &err), FES_EINVAL);
    fes_nmpc_free(m);
    fes_control_free(c);
    fes_ref_free(r);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(sensitivities_match_central_differences),
        cmocka_unit_test(the_model_plant_keeps_the_disturbance_at_zero),
        cmocka_unit_test(the_disturbance_removes_a_plant_offset),
        cmocka_unit_test(holds_a_staircase_through_fes_control),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
