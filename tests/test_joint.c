/*
 * test_joint.c - the seated knee and Marion's angle factor: the preset and
 * its rest angle, the energy of the free undamped leg, the order of
 * convergence, whole traces against the independent rk8pd reference
 * (tests/ref_knee.c) for Ding 2003 with and without fatigue, both moment
 * arms, the hyperextension term, Marion 2009 coupled and at fixed angles;
 * no allocation in the step; the model file's joint and angle blocks;
 * Veltink's family with Riener's fitness against the reference, its
 * current held over a segment or one pulse interval, its model file.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "fes/control.h"
#include "fes/io.h"
#include "fes/ref.h"
#include "fes/joint_json.h"
#include "fes/model_json.h"
#include "fes/sim.h"
#include "fes_internal.h"
#include "ref_knee.h"
#include "test_util.h"

static const double PI = 3.14159265358979323846;

static fes_train *spec_train(const char *spec)
{
    fes_train *tr = fes_train_alloc();
    fes_error err;
    assert_non_null(tr);
    if (fes_train_from_spec(tr, spec, "spec", &err) < 0)
        fail_msg("%s", err.msg);
    return tr;
}

static void knee_params(const char *model, fes_params *p)
{
    assert_int_equal(fes_params_preset(model, p), FES_OK);
    assert_int_equal(fes_joint_preset("knee", &p->joint), FES_OK);
    p->has_joint = 1;
}

/* The cubic fit to the vastus intermedius' moment arm (docs/knee.md). */
static void cubic_arm(fes_joint *j)
{
    static const double c[4] = {0.052116, 0.0050376, -0.018346, 0.0046758};
    j->cubic = 1;
    memcpy(j->arm_cubic, c, sizeof c);
}

/* Largest errors of force [N] and angle [deg] of fes_run against the
 * reference over the 1 ms grid of tr (the held angle hold_deg without a
 * joint). */
static void trace_errors(const fes_params *p, const fes_train *tr, double dt, double hold_deg,
                         double *ef, double *eth)
{
    size_t n = (size_t)tr->end_ms + 1;
    double *t = malloc(n * sizeof *t), *f = malloc(n * sizeof *f), *th = malloc(n * sizeof *th);
    assert_non_null(t);
    assert_non_null(f);
    assert_non_null(th);
    for (size_t k = 0; k < n; k++)
        t[k] = (double)k;
    assert_int_equal(ref_knee_eval(p, tr, hold_deg, t, n, f, th, 1e-12), 0);
    fes_run r;
    fes_error err;
    if (fes_run_init(&r, p, tr, dt, 1.0, FES_NAN, &err) < 0)
        fail_msg("%s", err.msg);
    if (!isnan(hold_deg))
        assert_int_equal(fes_sim_hold_angle(&r.sim, hold_deg), FES_OK);
    fes_sample s;
    *ef = *eth = 0.0;
    for (size_t k = 0; k < n; k++) {
        assert_int_equal(fes_run_next(&r, &s), FES_CONTINUE);
        *ef = fmax(*ef, fabs(s.force_n - f[k]));
        *eth = fmax(*eth, fabs(s.theta_deg - th[k]));
    }
    assert_int_equal(fes_run_next(&r, &s), FES_OK);
    free(t);
    free(f);
    free(th);
}

static void preset_rests_at_its_equilibrium(void **state)
{
    (void)state;
    fes_joint j;
    assert_int_equal(fes_joint_preset("knee", &j), FES_OK);
    /* the rest posture of the seated leg: 77.19 deg */
    fes_assert_abs(j.theta0_deg, 77.19, 0.005);
    assert_int_equal(fes_joint_validate(&j, NULL), FES_OK);
    /* Riener & Edrich at hip 90, ankle 0: -3.54 N m at 90 deg, 0 near 61.2 deg */
    fes_assert_abs(fes_knee_passive_nm(90.0, 90.0, 0.0), -3.54, 0.01);
    fes_assert_abs(fes_knee_passive_nm(61.2, 90.0, 0.0), 0.0, 0.02);
    fes_assert_abs(fes_knee_passive_nm(0.0, 90.0, 0.0), 47.0, 0.1);
    /* without the passive moment the shank hangs vertical */
    j.passive_scale = 0.0;
    fes_assert_abs(fes_joint_equilibrium_deg(&j), 90.0, 1e-9);
    assert_int_equal(fes_joint_preset("hip", &j), FES_EINVAL);

    /* at rest the leg stays at rest */
    fes_params p;
    knee_params("ding2003", &p);
    fes_sim s;
    assert_int_equal(fes_sim_init(&s, &p, 0.0, NULL), FES_OK);
    assert_int_equal(fes_sim_advance(&s, 5000.0), FES_OK);
    fes_assert_abs(fes_sim_theta_deg(&s), p.joint.theta0_deg, 1e-9);
    fes_assert_abs(fes_sim_omega_deg_s(&s), 0.0, 1e-9);
}

static void moment_arms(void **state)
{
    (void)state;
    fes_joint j;
    fes_joint_preset("knee", &j);
    fes_assert_abs(fes_joint_moment_arm_m(&j, 1.0), 0.045, 0.0);
    cubic_arm(&j);
    /* the sheet's table: 0.0521 m at 0, 0.0329 at 90, 0.0251 at 120 deg */
    fes_assert_abs(fes_joint_moment_arm_m(&j, 0.0), 0.0521, 1e-4);
    fes_assert_abs(fes_joint_moment_arm_m(&j, 90.0 * PI / 180.0), 0.0329, 1e-4);
    fes_assert_abs(fes_joint_moment_arm_m(&j, 120.0 * PI / 180.0), 0.0251, 1e-4);
    /* clamped outside the fitted range */
    fes_assert_abs(fes_joint_moment_arm_m(&j, -0.3), fes_joint_moment_arm_m(&j, 0.0), 0.0);
    fes_assert_abs(fes_joint_moment_arm_m(&j, 3.0),
                   fes_joint_moment_arm_m(&j, 120.0 * PI / 180.0), 0.0);
    j.arm_cubic[0] = -0.1;
    fes_error err;
    assert_int_equal(fes_joint_validate(&j, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "moment_arm_cubic_m"));
}

/* The potential of gravity and the passive moment [J] at theta [rad]:
 * minus the integral of their torque from 0, the passive moment's
 * exponentials integrated in closed form (angles in degrees inside). */
static double potential(const fes_joint *j, double th)
{
    const double d = 180.0 / PI, x = th * d, H = j->hip_deg, An = j->ankle_deg;
    const double e1 = exp(1.800 - 0.0460 * An + 0.0217 * H), e2 = exp(-3.971 - 0.0004 * An - 0.0128 * H),
                 e3 = exp(2.220);
    /* int_0^th M dth' = (1/d) int_0^x M dx' */
    const double I = (1.0 / d) * (e1 * (exp(-0.0352 * x) - 1.0) / -0.0352 -
                          e2 * (exp(0.0495 * x) - 1.0) / 0.0495 - 4.820 * x +
                          e3 * (exp(-0.150 * x) - 1.0) / -0.150);
    return -(j->mass_kg * FES_GRAVITY * j->com_m * sin(th) + j->passive_scale * I);
}

static void free_leg_conserves_energy(void **state)
{
    (void)state;
    fes_params p;
    knee_params("ding2003", &p);
    p.joint.damping_nms_per_rad = 0.0;
    p.joint.theta0_deg = 20.0; /* released from near extension: a wide swing */
    fes_sim s;
    assert_int_equal(fes_sim_init(&s, &p, 0.0, NULL), FES_OK);
    const fes_joint *j = &p.joint;
    double th = 20.0 * PI / 180.0, e0 = potential(j, th), emax = 0.0, thmax = 0.0;
    for (int k = 1; k <= 3000; k++) {
        assert_int_equal(fes_sim_advance(&s, (double)k), FES_OK);
        double om = fes_sim_omega_deg_s(&s) * PI / 180.0;
        th = fes_sim_theta_deg(&s) * PI / 180.0;
        double e = 0.5 * j->inertia_kgm2 * om * om + potential(j, th);
        emax = fmax(emax, fabs(e - e0));
        thmax = fmax(thmax, fes_sim_theta_deg(&s));
    }
    /* it swings (past the rest angle) and keeps its energy */
    if (!(thmax > 110.0))
        fail_msg("the leg swung only to %.3f deg", thmax);
    if (!(emax < 1e-9))
        fail_msg("energy drift %.3g J", emax);
}

static void fourth_order_convergence(void **state)
{
    (void)state;
    fes_params p;
    knee_params("paper", &p);
    fes_train *tr = spec_train("cft80:1000,rest:500,cft30:1000,rest:500");
    double ef[3], eth[3];
    const double dts[3] = {1.0, 0.5, 0.25};
    for (int i = 0; i < 3; i++)
        trace_errors(&p, tr, dts[i], FES_NAN, &ef[i], &eth[i]);
    double o1 = log2(eth[0] / eth[1]), o2 = log2(eth[1] / eth[2]);
    if (!(o1 > 3.5 && o1 < 4.5 && o2 > 3.5 && o2 < 4.5))
        fail_msg("angle: observed orders %.3f, %.3f (errors %.3g %.3g %.3g deg)", o1, o2, eth[0],
                 eth[1], eth[2]);
    o1 = log2(ef[0] / ef[1]);
    o2 = log2(ef[1] / ef[2]);
    if (!(o1 > 3.5 && o1 < 4.5 && o2 > 3.5 && o2 < 4.5))
        fail_msg("force: observed orders %.3f, %.3f", o1, o2);
    fes_train_free(tr);
}

static void check_against_reference(const fes_params *p, const char *spec, double hold,
                                    const char *what)
{
    fes_train *tr = spec_train(spec);
    double ef, eth;
    trace_errors(p, tr, 0.0, hold, &ef, &eth);
    /* the acceptance is 1e-3 N and 1e-3 deg; the margin is the point */
    if (!(ef < 3e-4 && eth < 1e-4))
        fail_msg("%s: max errors %.3g N, %.3g deg", what, ef, eth);
    fes_train_free(tr);
}

static void ding_drives_the_knee_as_the_reference(void **state)
{
    (void)state;
    static const char *const models[2] = {"ding2003", "ding2003-fatigue"};
    static const char spec[] = "vft25:1500,rest:500,cft40:800,rest:700";
    for (int m = 0; m < 2; m++)
        for (int cubic = 0; cubic < 2; cubic++) {
            fes_params p;
            knee_params(models[m], &p);
            if (cubic)
                cubic_arm(&p.joint);
            char what[64];
            snprintf(what, sizeof what, "%s, %s arm", models[m], cubic ? "cubic" : "constant");
            check_against_reference(&p, spec, FES_NAN, what);
        }
    /* a stronger lever drives the knee 30 deg into hyperextension, where
     * the passive stiffness is ten times the seated one */
    fes_params p;
    knee_params("ding2003", &p);
    p.joint.moment_arm_m = 0.38;
    p.joint.damping_nms_per_rad = 0.0;
    check_against_reference(&p, "cft25:1000,rest:1000", FES_NAN, "lever 0.38 m");
    /* from a moving start, no passive moment */
    knee_params("paper", &p);
    p.joint.passive_scale = 0.0;
    p.joint.omega0_deg_s = -200.0;
    check_against_reference(&p, "cft30:600,rest:400", FES_NAN, "no passive, moving start");
}

static void marion_as_the_reference(void **state)
{
    (void)state;
    fes_params p;
    static const char *const models[2] = {"marion2009", "marion2009-fatigue"};
    for (int m = 0; m < 2; m++) {
        knee_params(models[m], &p);
        check_against_reference(&p, "cft30:1000,rest:500,cft50:800", FES_NAN, "marion coupled");
        p.has_joint = 0;
        static const double angles[] = {20.0, 40.0, 65.0, 90.0, 115.0};
        for (size_t i = 0; i < sizeof angles / sizeof angles[0]; i++)
            check_against_reference(&p, "cft30:1000", angles[i], "marion held");
    }
    /* the factor (1 - 0.000449 d^2 + 0.0344 d, d = 90 - theta), its clamp at 0 */
    fes_params_preset("marion2009", &p);
    fes_assert_abs(fes_angle_factor(&p.angle, 20.0), 1.2079, 1e-12);
    fes_assert_abs(fes_angle_factor(&p.angle, 40.0), 1.5975, 1e-12);
    fes_assert_abs(fes_angle_factor(&p.angle, 65.0), 1.579375, 1e-12);
    fes_assert_abs(fes_angle_factor(&p.angle, 90.0), 1.0, 0.0);
    fes_assert_abs(fes_angle_factor(&p.angle, 120.0), 0.0, 0.0);
    fes_assert_abs(p.R0, p.Km + FES_R0_KM_OFFSET_MARION, 1e-15);
    /* held at 40 deg a fused train is 1.6 times as strong as at 90 */
    fes_sim s;
    double f[2];
    for (int k = 0; k < 2; k++) {
        assert_int_equal(fes_sim_init(&s, &p, 0.0, NULL), FES_OK);
        assert_int_equal(fes_sim_hold_angle(&s, k ? 40.0 : 90.0), FES_OK);
        for (int i = 0; i < 40; i++) {
            assert_int_equal(fes_sim_advance(&s, 20.0 * i), FES_OK);
            assert_int_equal(fes_sim_pulse(&s, 1.0), FES_OK);
        }
        assert_int_equal(fes_sim_advance(&s, 800.0), FES_OK);
        f[k] = fes_sim_force(&s);
    }
    if (!(f[1] > 1.3 * f[0]))
        fail_msg("40 deg %.3f N, 90 deg %.3f N", f[1], f[0]);
    assert_int_equal(fes_sim_hold_angle(&s, 200.0), FES_EINVAL);
    knee_params("marion2009", &p);
    assert_int_equal(fes_sim_init(&s, &p, 0.0, NULL), FES_OK);
    assert_int_equal(fes_sim_hold_angle(&s, 40.0), FES_EINVAL);
}

static void eval_agrees_with_the_run(void **state)
{
    (void)state;
    fes_params p;
    knee_params("ding2003-fatigue", &p);
    fes_train *tr = spec_train("cft25:700,rest:300");
    double t[1001], f[1001];
    for (int k = 0; k <= 1000; k++)
        t[k] = k;
    assert_int_equal(fes_sim_eval(&p, tr, 0.0, t, 1001, f, NULL, NULL), FES_OK);
    fes_run r;
    fes_sample s;
    assert_int_equal(fes_run_init(&r, &p, tr, 0.0, 1.0, FES_NAN, NULL), FES_OK);
    double sse = 0.0, want = 0.0;
    for (int k = 0; k <= 1000; k++) {
        assert_int_equal(fes_run_next(&r, &s), FES_CONTINUE);
        assert_true(s.force_n == f[k]);
        want += (f[k] - 1.0) * (f[k] - 1.0);
    }
    double zeros[1001] = {0};
    assert_int_equal(fes_sim_sse_sorted(&p, tr, 0.0, t, 1001, zeros, -1.0, FES_INF, &sse), FES_OK);
    fes_assert_rel(sse, want, 1e-15);
    fes_train_free(tr);
}

static void the_step_allocates_nothing(void **state)
{
    (void)state;
    fes_params p;
    knee_params("marion2009-fatigue", &p);
    cubic_arm(&p.joint);
    fes_sim s;
    assert_int_equal(fes_sim_init(&s, &p, 0.0, NULL), FES_OK);
    size_t before = fes_alloc_count();
    for (int i = 0; i < 100; i++) {
        assert_int_equal(fes_sim_advance(&s, 25.0 * i), FES_OK);
        assert_int_equal(fes_sim_pulse(&s, 1.0), FES_OK);
    }
    assert_int_equal(fes_alloc_count(), before);
    /* the knee extended, and the torque is r F */
    assert_true(fes_sim_theta_deg(&s) < 60.0);
    fes_assert_rel(fes_sim_torque_nm(&s),
                   fes_joint_moment_arm_m(&p.joint, fes_sim_theta_deg(&s) * PI / 180.0) *
                       fes_sim_force(&s),
                   1e-15);
}

static int read_model(const char *text, fes_params *p, fes_error *err)
{
    fes_model_file m;
    int rc = fes_model_read_text(text, "m.json", &m, err);
    if (rc >= 0)
        *p = m.params;
    return rc;
}

static void model_file_blocks(void **state)
{
    (void)state;
    fes_params p;
    fes_error err;
    assert_int_equal(read_model("{\"params\": {\"A\": 3, \"tau1\": 50, \"tau2\": 120, \"Km\": 0.1},"
                                " \"joint\": {\"type\": \"knee\", \"damping_nms_per_rad\": 0.5,"
                                " \"moment_arm_cubic_m\": [0.05, 0.005, -0.018, 0.0047]},"
                                " \"angle\": {\"a\": -0.0004, \"b\": 0.03}}",
                                &p, &err),
                     FES_OK);
    assert_true(p.has_joint && p.has_angle && p.joint.cubic);
    fes_assert_abs(p.joint.damping_nms_per_rad, 0.5, 0.0);
    fes_assert_abs(p.joint.mass_kg, 4.161, 0.0);            /* the preset's */
    fes_assert_abs(p.joint.theta0_deg, 77.19, 0.005);        /* its rest angle */
    fes_assert_abs(p.angle.theta_ref_deg, 90.0, 0.0);
    fes_assert_abs(p.R0, 0.1 + FES_R0_KM_OFFSET_MARION, 1e-15); /* Marion's rule */
    /* written and read back, the same model */
    json_t *j = fes_model_json(&p);
    char *text = json_dumps(j, JSON_REAL_PRECISION(17));
    fes_params q;
    assert_int_equal(read_model(text, &q, &err), FES_OK);
    assert_true(q.has_joint && q.has_angle && q.joint.cubic);
    assert_memory_equal(&q.joint, &p.joint, sizeof q.joint);
    assert_memory_equal(&q.angle, &p.angle, sizeof q.angle);
    free(text);
    json_decref(j);

    static const struct {
        const char *text, *msg;
    } bad[] = {
        {"{\"params\": {\"A\": 3, \"tau1\": 50, \"tau2\": 120, \"Km\": 0.1}, \"joint\": {\"mass\": 4}}",
         "unknown key 'mass'"},
        {"{\"params\": {\"A\": 3, \"tau1\": 50, \"tau2\": 120, \"Km\": 0.1}, \"joint\": {\"mass_kg\": -4}}",
         "mass_kg = -4"},
        {"{\"params\": {\"A\": 3, \"tau1\": 50, \"tau2\": 120, \"Km\": 0.1}, \"joint\": {\"type\": \"hip\"}}",
         "'type' must be"},
        {"{\"params\": {\"A\": 3, \"tau1\": 50, \"tau2\": 120, \"Km\": 0.1}, \"joint\": {\"moment_arm_m\": "
         "0.04, \"moment_arm_cubic_m\": [0.05, 0, 0, 0]}}",
         "give one of them"},
        {"{\"params\": {\"A\": 3, \"tau1\": 50, \"tau2\": 120, \"Km\": 0.1}, \"joint\": "
         "{\"moment_arm_cubic_m\": [0.05, 0, 0]}}",
         "array of 4"},
        {"{\"params\": {\"A\": 3, \"tau1\": 50, \"tau2\": 120, \"Km\": 0.1}, \"joint\": {\"hip_deg\": \"90\"}}",
         "must be a number"},
        {"{\"params\": {\"A\": 3, \"tau1\": 50, \"tau2\": 120, \"Km\": 0.1}, \"angle\": {\"a\": 0}}",
         "missing 'b'"},
        {"{\"params\": {\"A\": 3, \"tau1\": 50, \"tau2\": 120, \"Km\": 0.1}, \"angle\": {\"a\": 0, \"b\": "
         "0, \"ref\": 90}}",
         "unknown key 'ref'"},
        {"{\"params\": {\"A\": 3, \"tau1\": 50, \"tau2\": 120, \"Km\": 0.1}, \"angle\": {\"a\": 0, \"b\": "
         "0, \"theta_ref_deg\": 400}}",
         "theta_ref_deg = 400"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        if (read_model(bad[i].text, &p, &err) >= 0)
            fail_msg("accepted %s", bad[i].text);
        if (!strstr(err.msg, bad[i].msg))
            fail_msg("'%s': message '%s' lacks '%s'", bad[i].text, err.msg, bad[i].msg);
    }
}

static void joint_resolve(void **state)
{
    (void)state;
    fes_joint j;
    fes_error err;
    assert_int_equal(fes_joint_resolve("knee", &j, &err), FES_OK);
    const char *f1 = fes_scratch_file("j1.json", "{\"joint\": {\"theta0_deg\": 60}}");
    assert_int_equal(fes_joint_resolve(f1, &j, &err), FES_OK);
    fes_assert_abs(j.theta0_deg, 60.0, 0.0);
    const char *f2 = fes_scratch_file("j2.json", "{\"passive_scale\": 0}");
    assert_int_equal(fes_joint_resolve(f2, &j, &err), FES_OK);
    fes_assert_abs(j.theta0_deg, 90.0, 1e-9);
    const char *f3 = fes_scratch_file("j3.json", "{\"omega0_deg_s\": 1e9}");
    assert_true(fes_joint_resolve(f3, &j, &err) < 0);
    assert_non_null(strstr(err.msg, "omega0_deg_s"));
    assert_true(fes_joint_resolve("elbow", &j, &err) < 0);
    assert_non_null(strstr(err.msg, "neither a joint preset"));
}

/* Veltink over a SPEC against the reference: the segments' current i_ma
 * over their whole durations. */
static void veltink_case(const fes_params *p, const char *spec, double i_ma, const double *t0,
                         const double *t1, size_t nseg, double end_ms, const char *what)
{
    size_t n = (size_t)end_ms + 1;
    double *t = malloc(n * sizeof *t), *f = malloc(n * sizeof *f), *th = malloc(n * sizeof *th);
    double cur[8];
    assert_true(t && f && th && nseg <= 8);
    for (size_t k = 0; k < n; k++)
        t[k] = (double)k;
    for (size_t i = 0; i < nseg; i++)
        cur[i] = i_ma;
    assert_int_equal(ref_knee_veltink(p, nseg, t0, t1, cur, t, n, f, th, NULL, 1e-12), 0);
    fes_train_lazy *lz = fes_train_lazy_alloc();
    fes_error err;
    if (fes_train_lazy_parse(lz, spec, fes_pulses_read, NULL, &err) < 0)
        fail_msg("%s", err.msg);
    fes_run r;
    if (fes_run_init_lazy(&r, p, lz, 0.0, 1.0, FES_NAN, &err) < 0)
        fail_msg("%s", err.msg);
    assert_int_equal(fes_sim_set_i_ident(&r.sim, i_ma), FES_OK);
    fes_sample s;
    double ef = 0.0, eth = 0.0;
    for (size_t k = 0; k < n; k++) {
        assert_int_equal(fes_run_next(&r, &s), FES_CONTINUE);
        ef = fmax(ef, fabs(s.force_n - f[k]));
        if (p->has_joint)
            eth = fmax(eth, fabs(s.theta_deg - th[k]));
        assert_true(s.mu >= (p->has_riener ? p->riener.mu_min : 1.0) && s.mu <= 1.0);
    }
    if (!(ef < 1e-5 && eth < 1e-5))
        fail_msg("%s at %g mA: max errors %.3g N, %.3g deg", what, i_ma, ef, eth);
    fes_train_lazy_free(lz);
    free(t);
    free(f);
    free(th);
}

static void veltink_as_the_reference(void **state)
{
    (void)state;
    static const char spec[] = "cft30:1000,rest:500,vft25:700,dft40:600,rest:200";
    static const double t0[3] = {0, 1500, 2200}, t1[3] = {1000, 2200, 2800};
    static const char *const models[2] = {"veltink1992", "veltink1992-riener"};
    /* 10 mA is below the threshold and 80 mA above saturation: the clamp */
    static const double currents[3] = {50.0, 80.0, 10.0};
    for (int m = 0; m < 2; m++)
        for (int j = 0; j < 3; j++) {
            fes_params p;
            assert_int_equal(fes_params_preset(models[m], &p), FES_OK);
            if (j) {
                fes_joint_preset("knee", &p.joint);
                p.has_joint = 1;
                if (j == 2)
                    cubic_arm(&p.joint);
            }
            for (int c = 0; c < 3; c++)
                veltink_case(&p, spec, currents[c], t0, t1, 3, 3000.0, models[m]);
        }
}

static void veltink_pulse_holds_one_interval(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("veltink1992", &p);
    fes_sim s;
    assert_int_equal(fes_sim_init(&s, &p, 0.0, NULL), FES_OK);
    /* 40 mA: u = 0.5 from 0 ms; pulses every 25 ms to 50 ms, then none: the
     * last pulse's current holds one interval, to 75 ms */
    for (int i = 0; i <= 2; i++) {
        assert_int_equal(fes_sim_advance(&s, 25.0 * i), FES_OK);
        assert_int_equal(fes_sim_pulse_current(&s, 40.0), FES_OK);
    }
    const double Ta = p.veltink.Ta_ms;
    assert_int_equal(fes_sim_advance(&s, 75.0), FES_OK);
    double a75 = 0.5 * -expm1(-75.0 / Ta);
    fes_assert_abs(fes_sim_activation(&s), a75, 1e-12);
    assert_int_equal(fes_sim_advance(&s, 200.0), FES_OK);
    fes_assert_abs(fes_sim_activation(&s), a75 * exp(-125.0 / Ta), 1e-12);
    fes_assert_rel(fes_sim_force(&s), p.veltink.Fmax_n * fes_sim_activation(&s), 1e-15);
    /* alpha x i_ident, and the clamp of the normalised current */
    assert_int_equal(fes_sim_set_i_ident(&s, 120.0), FES_OK);
    assert_int_equal(fes_sim_pulse(&s, 1.0), FES_OK); /* 120 mA: u = 1 */
    assert_int_equal(fes_sim_advance(&s, 201.0), FES_OK);
    double a = a75 * exp(-125.0 / Ta);
    fes_assert_abs(fes_sim_activation(&s), 1.0 + (a - 1.0) * exp(-1.0 / Ta), 1e-12);
    fes_assert_abs(fes_veltink_input(&p.veltink, 0.0), 0.0, 0.0);
    fes_assert_abs(fes_veltink_input(&p.veltink, 30.0), 0.25, 0.0);
    fes_assert_abs(fes_veltink_input(&p.veltink, 600.0), 1.0, 0.0);
    assert_int_equal(fes_sim_pulse(&s, 1.0), FES_OK);
    assert_int_equal(fes_sim_pulse(&s, 1.0), FES_EINVAL); /* the same instant */
    assert_int_equal(fes_sim_set_i_ident(&s, -1.0), FES_EINVAL);
}

static void veltink_model_file(void **state)
{
    (void)state;
    fes_params p;
    fes_error err;
    assert_int_equal(read_model("{\"params\": {\"family\": \"veltink1992\", \"Ta_ms\": 200, "
                                "\"I_th_ma\": 15, \"I_sat_ma\": 70, \"Fmax_n\": 300}, "
                                "\"riener\": {\"mu_min\": 0.3, \"T_fat_ms\": 20000, "
                                "\"T_rec_ms\": 40000}, \"joint\": {\"theta0_deg\": 80}}",
                                &p, &err),
                     FES_OK);
    assert_int_equal(p.family, FES_FAMILY_VELTINK);
    assert_true(p.has_riener && p.has_joint);
    fes_assert_abs(p.veltink.I_sat_ma, 70.0, 0.0);
    fes_assert_abs(p.riener.mu_min, 0.3, 0.0);
    json_t *j = fes_model_json(&p);
    char *text = json_dumps(j, JSON_REAL_PRECISION(17));
    fes_params q;
    assert_int_equal(read_model(text, &q, &err), FES_OK);
    assert_memory_equal(&q.veltink, &p.veltink, sizeof q.veltink);
    assert_memory_equal(&q.riener, &p.riener, sizeof q.riener);
    assert_true(q.has_riener && q.has_joint && q.family == FES_FAMILY_VELTINK);
    free(text);
    json_decref(j);
    static const struct {
        const char *text, *msg;
    } bad[] = {
        {"{\"params\": {\"family\": \"veltink1992\", \"Ta_ms\": 200, \"I_th_ma\": 15, "
         "\"I_sat_ma\": 70}}",
         "missing 'Fmax_n'"},
        {"{\"params\": {\"family\": \"veltink1992\", \"Ta_ms\": 200, \"I_th_ma\": 15, "
         "\"I_sat_ma\": 70, \"Fmax_n\": 300, \"A\": 3}}",
         "unknown key 'A' for the veltink1992 family"},
        {"{\"params\": {\"family\": \"veltink1992\", \"Ta_ms\": 200, \"I_th_ma\": 15, "
         "\"I_sat_ma\": 10, \"Fmax_n\": 300}}",
         "I_sat_ma = 10 mA: must be finite and > I_th_ma"},
        {"{\"params\": {\"family\": \"veltink1992\", \"Ta_ms\": 200, \"I_th_ma\": 15, "
         "\"I_sat_ma\": 70, \"Fmax_n\": 300}, \"riener\": {\"mu_min\": 0.3, \"T_fat\": 1, "
         "\"T_rec_ms\": 1}}",
         "riener: unknown key 'T_fat'"},
        {"{\"params\": {\"family\": \"veltink1992\", \"Ta_ms\": 200, \"I_th_ma\": 15, "
         "\"I_sat_ma\": 70, \"Fmax_n\": 300}, \"riener\": {\"mu_min\": 1.5, \"T_fat_ms\": 1, "
         "\"T_rec_ms\": 1}}",
         "mu_min = 1.5: must be within 0 and 1"},
        {"{\"params\": {\"family\": \"veltink1992\", \"Ta_ms\": 200, \"I_th_ma\": 15, "
         "\"I_sat_ma\": 70, \"Fmax_n\": 300}, \"fatigue\": {}}",
         "'fatigue' is a block of Ding's family"},
        {"{\"params\": {\"family\": \"hill\"}}", "'family' must be"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        if (read_model(bad[i].text, &p, &err) >= 0)
            fail_msg("accepted %s", bad[i].text);
        if (!strstr(err.msg, bad[i].msg))
            fail_msg("'%s': message '%s' lacks '%s'", bad[i].text, err.msg, bad[i].msg);
    }
}

static void angle_loop(void **state)
{
    (void)state;
    fes_params p;
    knee_params("ding2003", &p);
    fes_ref *ref = fes_ref_alloc();
    fes_control *c = fes_control_alloc();
    assert_true(ref && c);
    assert_int_equal(fes_ref_add_hold(ref, 60.0, 2000.0, NULL), FES_OK);
    assert_int_equal(fes_ref_add_hold(ref, 40.0, 2000.0, NULL), FES_OK);
    fes_control_options o;
    fes_control_options_init(&o);
    o.period_ms = 25.0;
    o.gains.Kp = 0.0005;
    o.gains.Ki = 0.0002;
    o.gains.Kd = 0.0;
    o.angle = 1;
    o.angle_min_deg = 45.0;
    fes_error err;
    /* a model without a joint has no angle to control */
    fes_params iso;
    fes_params_preset("ding2003", &iso);
    assert_int_equal(fes_control_set(c, &iso, ref, &o, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "needs a joint"));
    assert_int_equal(fes_control_set(c, &p, ref, &o, &err), FES_OK);
    assert_int_equal(fes_control_start(c), FES_OK);
    fes_control_event ev;
    double sum = 0.0;
    size_t n = 0, stopped = 0;
    int rc;
    while ((rc = fes_control_next(c, &ev)) == FES_CONTINUE) {
        if (ev.kind == FES_CONTROL_EVENT_SAMPLE) {
            double e = ev.sample.ref_n - ev.sample.theta_deg;
            sum += e * e;
            n++;
        } else {
            /* the hard stop, and the error in degrees */
            fes_assert_abs(ev.pulse.error_n, ev.pulse.ref_n - ev.pulse.theta_deg, 1e-12);
            if (ev.pulse.theta_deg < 45.0) {
                assert_true(ev.pulse.current_ma == 0.0);
                stopped++;
            }
        }
    }
    assert_int_equal(rc, FES_OK);
    assert_true(stopped > 0); /* the 40 deg step needs the knee below 45 */
    fes_control_metrics m;
    assert_int_equal(fes_control_get_metrics(c, &m), FES_OK);
    fes_assert_rel(m.mse, sum / (double)n, 1e-12);
    fes_control_free(c);
    fes_ref_free(ref);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(preset_rests_at_its_equilibrium),
        cmocka_unit_test(moment_arms),
        cmocka_unit_test(free_leg_conserves_energy),
        cmocka_unit_test(fourth_order_convergence),
        cmocka_unit_test(ding_drives_the_knee_as_the_reference),
        cmocka_unit_test(marion_as_the_reference),
        cmocka_unit_test(eval_agrees_with_the_run),
        cmocka_unit_test(the_step_allocates_nothing),
        cmocka_unit_test(model_file_blocks),
        cmocka_unit_test(joint_resolve),
        cmocka_unit_test(veltink_as_the_reference),
        cmocka_unit_test(veltink_pulse_holds_one_interval),
        cmocka_unit_test(veltink_model_file),
        cmocka_unit_test(angle_loop),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
