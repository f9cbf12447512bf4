/*
 * test_nmpc.c - the predictive controller: its prediction against the
 * library's simulator, its derivatives against finite differences, the
 * open-loop optimum against the figures of the paper's muscle, and closed
 * loops on fes_sim (staircase, sine, ramp-and-hold, +-30 % model error)
 * against that optimum and the PID; bounds, no allocation per decision,
 * the overridden pulse, bad options.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fes/control.h"
#include "fes/nmpc.h"
#include "fes/sim.h"
#include "fes_internal.h"
#include "test_util.h"

#define TWO_PI 6.283185307179586

/* ---- helpers ---- */

static fes_params preset(const char *name)
{
    fes_params p;
    assert_int_equal(fes_params_preset(name, &p), FES_OK);
    return p;
}

static fes_ref *ref_of(const char *spec)
{
    fes_ref *r = fes_ref_alloc();
    assert_non_null(r);
    fes_error err;
    if (fes_ref_parse(r, spec, NULL, NULL, &err) != FES_OK)
        fail_msg("ref '%s': %s", spec, err.msg);
    return r;
}

/* 100 + 40 sin(2 pi t / 1 s) N for 3 s, knots every 10 ms. */
static fes_ref *ref_sine(void)
{
    fes_ref *r = fes_ref_alloc();
    assert_non_null(r);
    for (int i = 0; i <= 300; i++) {
        double t = 10.0 * i;
        assert_int_equal(fes_ref_add_knot(r, t, 100.0 + 40.0 * sin(TWO_PI * t / 1000.0), NULL),
                         FES_OK);
    }
    return r;
}

/* 0 to 120 N in 1 s, held for 2 s. */
static fes_ref *ref_ramp(void)
{
    fes_ref *r = fes_ref_alloc();
    assert_non_null(r);
    assert_int_equal(fes_ref_add_knot(r, 0.0, 0.0, NULL), FES_OK);
    assert_int_equal(fes_ref_add_knot(r, 1000.0, 120.0, NULL), FES_OK);
    assert_int_equal(fes_ref_add_knot(r, 3000.0, 120.0, NULL), FES_OK);
    return r;
}

static double open_loop_mse(const fes_params *p, const fes_ref *r)
{
    fes_nmpc_options o;
    fes_nmpc_options_init(&o);
    o.w_effort = o.w_rate = 0.0; /* the best MSE, nothing else */
    static double u[FES_NMPC_OPEN_LOOP_MAX_PULSES];
    fes_nmpc_open_loop_result res;
    fes_error err;
    int rc = fes_nmpc_open_loop(p, r, &o, u, FES_NMPC_OPEN_LOOP_MAX_PULSES, &res, &err);
    if (rc < 0)
        fail_msg("open loop: %s", err.msg);
    return res.mse;
}

typedef struct loop_result {
    double mse;
    double u_min, u_max;
    size_t n_pulses;
    size_t allocs; /* allocations during the decisions */
} loop_result;

/* The closed loop as fes_control runs it, with the NMPC: the plant is
 * fes_sim on `plant`, the controller's model `model`; at each pulse k T < D:
 * advance the plant, measure F(t_k) (+ noise), decide, deliver; the MSE on
 * the true force on the 1 ms grid 0 .. D. */
static loop_result closed_loop(const fes_params *model, const fes_params *plant, const fes_ref *r,
                               const fes_nmpc_options *o, double noise_sd)
{
    fes_nmpc *m = fes_nmpc_alloc();
    assert_non_null(m);
    fes_error err;
    if (fes_nmpc_set(m, model, r, o, &err) != FES_OK)
        fail_msg("set: %s", err.msg);
    fes_sim s;
    assert_int_equal(fes_sim_init(&s, plant, 0, NULL), FES_OK);
    double T = o ? o->period_ms : 20.0, D = r->end_ms, sum = 0.0;
    size_t ng = (size_t)floor(D) + 1, k = 0;
    loop_result lr = {0.0, INFINITY, -INFINITY, 0, 0};
    uint64_t st = 7;
    fes_alloc_reset();
    for (size_t j = 0; j < ng; j++) {
        double tj = (double)j;
        while ((double)k * T < D && (double)k * T <= tj) {
            double tk = (double)k * T;
            assert_int_equal(fes_sim_advance(&s, tk), FES_OK);
            double y = fes_sim_force(&s);
            if (noise_sd > 0) {
                /* Irwin-Hall: the sum of 12 uniforms, centred, sd 1 */
                double z = -6.0;
                for (int q = 0; q < 12; q++) {
                    st = st * 6364136223846793005ULL + 1442695040888963407ULL;
                    z += (double)(st >> 11) * (1.0 / 9007199254740992.0);
                }
                y += noise_sd * z;
            }
            double u;
            int rc = fes_nmpc_decide(m, tk, y, &u);
            assert_true(rc == FES_OK || rc == FES_MAXITER);
            lr.u_min = fmin(lr.u_min, u);
            lr.u_max = fmax(lr.u_max, u);
            assert_int_equal(fes_sim_pulse(&s, u), FES_OK);
            k++;
        }
        assert_int_equal(fes_sim_advance(&s, tj), FES_OK);
        double e = fes_ref_eval(r, tj) - fes_sim_force(&s);
        sum += e * e;
    }
    lr.allocs = fes_alloc_count();
    lr.mse = sum / (double)ng;
    lr.n_pulses = k;
    fes_nmpc_free(m);
    return lr;
}

/* The MSE of the Table 1 PID (default safe options) on the plant. */
static double pid_mse(const fes_params *plant, const fes_ref *r)
{
    fes_control *c = fes_control_alloc();
    assert_non_null(c);
    fes_error err;
    if (fes_control_set(c, plant, r, NULL, &err) != FES_OK)
        fail_msg("control: %s", err.msg);
    assert_int_equal(fes_control_run(c), FES_OK);
    fes_control_metrics mt;
    assert_int_equal(fes_control_get_metrics(c, &mt), FES_OK);
    fes_control_free(c);
    return mt.mse;
}

/* ---- prediction and derivatives ---- */

/* A sequence of scales that visits the whole range, 0 and 2.6 included. */
static void test_scales(double *u, size_t n)
{
    for (size_t i = 0; i < n; i++)
        u[i] = fmod(0.37 * (double)(i * i) + 0.9 * (double)i, 2.8);
    for (size_t i = 0; i < n; i++)
        u[i] = u[i] > 2.6 ? 2.6 : u[i];
    u[3] = 0.0;
}

static void prediction_matches_the_simulator(void **state)
{
    (void)state;
    const char *models[] = {"paper", "ding2003", "ding2003-fatigue"};
    /* The simulator refines its steps after pulses that find C_N small
     * beside Km (docs/model.md); the prediction keeps the 1 ms grid, so it
     * differs by RK4's error at 1 ms (measured 1.1e-5 N on paper, 1.4e-3 N
     * on ding2003, whose small Km makes x rise fast), and both converge on
     * the same solution with the step (below, both near 1e-5 N: the
     * simulator's own error). */
    const double tol[] = {5e-5, 5e-3, 5e-3};
    enum { NP = 40, NG = 1000 };
    double u[NP], f[NG];
    test_scales(u, NP);
    for (size_t mi = 0; mi < 3; mi++) {
        fes_params p = preset(models[mi]);
        fes_error err;
        assert_int_equal(fes_nmpc_predict(&p, 25.0, u, NP, NG, 0.0, f, NULL, &err), FES_OK);
        fes_sim s;
        assert_int_equal(fes_sim_init(&s, &p, 0, NULL), FES_OK);
        size_t k = 0;
        double worst = 0.0, fpeak = 0.0;
        for (size_t j = 1; j <= NG; j++) {
            while (k < NP && 25.0 * (double)k <= (double)j - 1.0 + 1e-9) {
                assert_int_equal(fes_sim_advance(&s, 25.0 * (double)k), FES_OK);
                assert_int_equal(fes_sim_pulse(&s, u[k]), FES_OK);
                k++;
            }
            assert_int_equal(fes_sim_advance(&s, (double)j), FES_OK);
            worst = fmax(worst, fabs(f[j - 1] - fes_sim_force(&s)));
            fpeak = fmax(fpeak, fes_sim_force(&s));
        }
        assert_true(fpeak > 50.0);
        if (!(worst < tol[mi]))
            fail_msg("%s: prediction differs from fes_sim by %g N", models[mi], worst);
        /* A finer prediction step converges on the simulator. */
        assert_int_equal(fes_nmpc_predict(&p, 25.0, u, NP, NG, 0.05, f, NULL, &err), FES_OK);
        fes_sim_reset(&s);
        k = 0;
        worst = 0.0;
        for (size_t j = 1; j <= NG; j++) {
            while (k < NP && 25.0 * (double)k <= (double)j - 1.0 + 1e-9) {
                assert_int_equal(fes_sim_advance(&s, 25.0 * (double)k), FES_OK);
                assert_int_equal(fes_sim_pulse(&s, u[k]), FES_OK);
                k++;
            }
            assert_int_equal(fes_sim_advance(&s, (double)j), FES_OK);
            worst = fmax(worst, fabs(f[j - 1] - fes_sim_force(&s)));
        }
        if (!(worst < 5e-5))
            fail_msg("%s: at 0.05 ms the prediction differs by %g N", models[mi], worst);
    }
}

static void derivatives_match_finite_differences(void **state)
{
    (void)state;
    enum { NP = 12, NG = 300 };
    static double u[NP], f[NG], fp[NG], fm[NG], J[NG * NP];
    const char *models[] = {"paper", "ding2003"};
    for (size_t mi = 0; mi < 2; mi++) {
        fes_params p = preset(models[mi]);
        test_scales(u, NP);
        /* near the bound 0: the derivative is still two-sided */
        for (size_t i = 0; i < NP; i++)
            u[i] = fmax(u[i], 2e-6);
        assert_int_equal(fes_nmpc_predict(&p, 20.0, u, NP, NG, 0.0, f, J, NULL), FES_OK);
        double worst = 0.0, jmax = 0.0;
        for (size_t i = 0; i < NP; i++) {
            double h = 1e-6, ui = u[i];
            u[i] = ui + h;
            assert_int_equal(fes_nmpc_predict(&p, 20.0, u, NP, NG, 0.0, fp, NULL, NULL), FES_OK);
            u[i] = ui - h;
            assert_int_equal(fes_nmpc_predict(&p, 20.0, u, NP, NG, 0.0, fm, NULL, NULL), FES_OK);
            u[i] = ui;
            for (size_t j = 0; j < NG; j++) {
                double fd = (fp[j] - fm[j]) / (2.0 * h);
                worst = fmax(worst, fabs(fd - J[j * NP + i]));
                jmax = fmax(jmax, fabs(J[j * NP + i]));
                /* causality: nothing before the pulse */
                if ((double)(j + 1) <= 20.0 * (double)i)
                    assert_true(J[j * NP + i] == 0.0);
            }
        }
        assert_true(jmax > 1.0);
        if (!(worst < 1e-6 * jmax))
            fail_msg("%s: |exact - finite difference| = %g (largest %g)", models[mi], worst, jmax);
    }
}

/* ---- the open-loop optimum ---- */

static void open_loop_reaches_the_issue_figures(void **state)
{
    (void)state;
    fes_params p = preset("paper");
    const char *specs[] = {"80@1000", "120@1000", "150@1000", "80@1000,130@1000,180@1000"};
    const double expect[] = {185.5, 597.8, 1168.0, 74.6};
    for (size_t i = 0; i < 4; i++) {
        fes_ref *r = ref_of(specs[i]);
        double mse = open_loop_mse(&p, r);
        if (!(fabs(mse - expect[i]) < 0.05))
            fail_msg("%s: open-loop MSE %.3f, expected %.1f", specs[i], mse, expect[i]);
        fes_ref_free(r);
    }
}

static void open_loop_respects_bounds_and_sizes(void **state)
{
    (void)state;
    fes_params p = preset("paper");
    fes_ref *r = ref_of("80@1000,130@1000,180@1000");
    fes_nmpc_options o;
    fes_nmpc_options_init(&o);
    o.u_max = 1.5;
    double u[150];
    fes_nmpc_open_loop_result res;
    fes_error err;
    int rc = fes_nmpc_open_loop(&p, r, &o, u, 150, &res, &err);
    assert_true(rc == FES_OK || rc == FES_MAXITER);
    assert_int_equal(res.n_pulses, 150);
    for (size_t i = 0; i < 150; i++)
        assert_true(u[i] >= 0.0 && u[i] <= 1.5);
    /* less room than pulses: refused, the size said */
    assert_int_equal(fes_nmpc_open_loop(&p, r, &o, u, 149, &res, &err), FES_EINVAL);
    assert_int_equal(res.n_pulses, 150);
    assert_non_null(strstr(err.msg, "150"));
    fes_ref_free(r);
}

/* ---- closed loops ---- */

static void staircase_within_5_percent_of_the_optimum(void **state)
{
    (void)state;
    fes_params p = preset("paper");
    fes_ref *r = ref_of("80@1000,130@1000,180@1000");
    double opt = open_loop_mse(&p, r);
    loop_result lr = closed_loop(&p, &p, r, NULL, 0.0);
    if (!(lr.mse <= 1.05 * opt && lr.mse <= 78.0))
        fail_msg("staircase: NMPC %.3f, optimum %.3f", lr.mse, opt);
    assert_true(lr.mse < pid_mse(&p, r));
    assert_true(lr.u_min >= 0.0 && lr.u_max <= FES_PID_ALPHA_MAX_DEFAULT);
    assert_int_equal(lr.n_pulses, 150);
    assert_int_equal(lr.allocs, 0);
    fes_ref_free(r);
}

static void sine_within_3_percent_and_ramp_within_15(void **state)
{
    (void)state;
    fes_params p = preset("paper");
    fes_ref *r = ref_sine();
    double opt = open_loop_mse(&p, r);
    loop_result lr = closed_loop(&p, &p, r, NULL, 0.0);
    if (!(lr.mse <= 1.03 * opt))
        fail_msg("sine: NMPC %.3f, optimum %.3f", lr.mse, opt);
    fes_ref_free(r);

    r = ref_ramp();
    opt = open_loop_mse(&p, r);
    lr = closed_loop(&p, &p, r, NULL, 0.0);
    if (!(lr.mse <= 1.15 * opt || lr.mse <= opt + 0.01))
        fail_msg("ramp: NMPC %.4f, optimum %.4f", lr.mse, opt);
    assert_true(lr.u_min >= 0.0 && lr.u_max <= FES_PID_ALPHA_MAX_DEFAULT);
    fes_ref_free(r);
}

static void stable_under_30_percent_model_error(void **state)
{
    (void)state;
    fes_params p = preset("paper");
    fes_ref *r = ref_of("80@1000,130@1000,180@1000");
    for (int sign = -1; sign <= 1; sign += 2) {
        fes_params q = p;
        q.A *= 1.0 + 0.3 * sign;
        q.tau1_ms *= 1.0 - 0.3 * sign;
        q.Km *= 1.0 + 0.3 * sign;
        double opt = open_loop_mse(&q, r);
        loop_result lr = closed_loop(&p, &q, r, NULL, 0.5);
        double pid = pid_mse(&q, r);
        /* stable: near the plant's own optimum, better than the PID */
        if (!(isfinite(lr.mse) && lr.mse < 1.3 * opt && lr.mse < pid))
            fail_msg("model error %+d: NMPC %.2f, plant optimum %.2f, PID %.2f", sign, lr.mse,
                     opt, pid);
        assert_true(lr.u_min >= 0.0 && lr.u_max <= FES_PID_ALPHA_MAX_DEFAULT);
    }
    fes_ref_free(r);
}

static void other_bounds_and_period_hold(void **state)
{
    (void)state;
    fes_params p = preset("ding2003");
    fes_ref *r = ref_of("150@500,250@700");
    fes_nmpc_options o;
    fes_nmpc_options_init(&o);
    o.period_ms = 33.3;
    o.u_min = 0.2;
    o.u_max = 1.1;
    o.horizon = 4;
    loop_result lr = closed_loop(&p, &p, r, &o, 0.0);
    assert_true(lr.u_min >= 0.2 && lr.u_max <= 1.1);
    assert_int_equal(lr.n_pulses, 37); /* k 33.3 < 1200 */
    assert_true(lr.mse < 2.0 * open_loop_mse(&p, r) + 50.0);
    fes_ref_free(r);
}

/* ---- the interface ---- */

static void delivered_override_and_open_loop_measurements(void **state)
{
    (void)state;
    fes_params p = preset("paper");
    fes_ref *r = ref_of("100@400");
    fes_nmpc *m = fes_nmpc_alloc();
    assert_non_null(m);
    assert_int_equal(fes_nmpc_delivered(m, 1.0), FES_ESTATE);
    double u;
    assert_int_equal(fes_nmpc_decide(m, 0.0, 0.0, &u), FES_ESTATE);
    assert_int_equal(fes_nmpc_set(m, &p, r, NULL, NULL), FES_OK);
    int rc = fes_nmpc_decide(m, 0.0, 0.0, &u);
    assert_true(rc >= 0);
    assert_true(u > 1.0); /* a 100 N step starts at full drive */
    /* the stimulator gave 0.5 instead: the estimator plays that */
    assert_int_equal(fes_nmpc_delivered(m, 0.5), FES_OK);
    const fes_estimator *e = fes_nmpc_get_estimator(m);
    fes_estimator ref;
    assert_int_equal(fes_estimator_init(&ref, &p, NULL, NULL), FES_OK);
    assert_int_equal(fes_estimator_pulse(&ref, 0.5), FES_OK);
    fes_assert_rel(e->E, ref.E, 1e-15);
    /* NaN: no measurement taken, the model runs on */
    size_t upd = e->n_updates;
    rc = fes_nmpc_decide(m, 20.0, NAN, &u);
    assert_true(rc >= 0 && u >= 0.0 && u <= 2.6);
    assert_int_equal(e->n_updates, upd);
    /* time must move forward */
    assert_int_equal(fes_nmpc_decide(m, 20.0, 1.0, &u), FES_EINVAL);
    assert_int_equal(fes_nmpc_decide(m, 10.0, 1.0, &u), FES_EINVAL);
    double plan[20];
    assert_int_equal(fes_nmpc_get_plan(m, plan, 20), FES_NMPC_HORIZON_DEFAULT);
    fes_nmpc_stats st;
    fes_nmpc_get_stats(m, &st);
    assert_int_equal(st.decisions, 2);
    assert_true(st.evaluations >= 2);
    /* reset replays identically */
    assert_int_equal(fes_nmpc_reset(m), FES_OK);
    double u2;
    assert_true(fes_nmpc_decide(m, 0.0, 0.0, &u2) >= 0);
    fes_nmpc_reset(m);
    double u3;
    assert_true(fes_nmpc_decide(m, 0.0, 0.0, &u3) >= 0);
    assert_true(u2 == u3);
    fes_nmpc_free(m);
    fes_nmpc_free(NULL);
    fes_ref_free(r);
}

static void a_delay_commits_pulses_ahead(void **state)
{
    (void)state;
    fes_params p = preset("paper");
    fes_ref *r = ref_of("100@400");
    fes_nmpc_options o;
    fes_nmpc_options_init(&o);
    o.delay_pulses = 2;
    fes_nmpc *m = fes_nmpc_alloc();
    assert_non_null(m);
    assert_int_equal(fes_nmpc_set(m, &p, r, &o, NULL), FES_OK);
    const fes_estimator *e = fes_nmpc_get_estimator(m);
    double u[3];
    for (size_t k = 0; k < 3; k++) {
        assert_true(fes_nmpc_decide(m, 20.0 * (double)k, e->z[FES_EST_F], &u[k]) >= 0);
        assert_true(u[k] >= 0.0 && u[k] <= 2.6);
        /* what the model played at pulse k: 0 for the first two */
        if (k < 2)
            assert_true(e->last_scale == 0.0);
        else
            assert_true(e->last_scale == u[0]);
    }
    assert_true(u[0] > 1.0); /* the step needs full drive as soon as it can */
    fes_nmpc_options_init(&o);
    o.delay_pulses = FES_NMPC_HORIZON_MAX + 1;
    fes_error err;
    assert_int_equal(fes_nmpc_set(m, &p, r, &o, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "delay"));
    fes_nmpc_free(m);
    fes_ref_free(r);
}

static void set_rejects_bad_options(void **state)
{
    (void)state;
    fes_params p = preset("paper");
    fes_ref *r = ref_of("100@400");
    fes_nmpc *m = fes_nmpc_alloc();
    assert_non_null(m);
    fes_error err;
    fes_nmpc_options o;
#define BAD(stmt, word)                                                              \
    do {                                                                             \
        fes_nmpc_options_init(&o);                                                   \
        stmt;                                                                        \
        assert_int_equal(fes_nmpc_set(m, &p, r, &o, &err), FES_EINVAL);              \
        if (!strstr(err.msg, word))                                                  \
            fail_msg("'%s' does not name %s", err.msg, word);                       \
    } while (0)
    BAD(o.horizon = 0, "horizon");
    BAD(o.horizon = FES_NMPC_HORIZON_MAX + 1, "horizon");
    BAD(o.period_ms = 0.0, "period");
    BAD(o.u_min = -1.0, "lower bound");
    BAD(o.u_max = 0.0, "upper bound");
    BAD(o.w_rate = NAN, "rate weight");
    BAD(o.w_effort = -1.0, "effort weight");
    BAD(o.max_iter = 0, "iterations");
    BAD(o.est.meas_sd_n = 0.0, "measurement sd");
#undef BAD
    /* a failed set leaves the controller unusable, not half set */
    double u;
    assert_int_equal(fes_nmpc_decide(m, 0.0, 0.0, &u), FES_ESTATE);
    fes_ref *empty = fes_ref_alloc();
    assert_int_equal(fes_nmpc_set(m, &p, empty, NULL, &err), FES_EINVAL);
    fes_params bp = p;
    bp.tau1_ms = -1.0;
    assert_int_equal(fes_nmpc_set(m, &bp, r, NULL, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "tau1"));
    fes_ref_free(empty);
    fes_ref_free(r);
    fes_nmpc_free(m);
}

/* ---- in fes_control ---- */

static double control_mse(const fes_params *model, const fes_control_options *o, const char *spec,
                          double *dec_us_max, double *a_lo, double *a_hi)
{
    fes_ref *r = ref_of(spec);
    fes_control *c = fes_control_alloc();
    assert_non_null(c);
    fes_error err;
    if (fes_control_set(c, model, r, o, &err) != FES_OK)
        fail_msg("control: %s", err.msg);
    fes_control_event ev;
    int rc;
    *dec_us_max = 0.0;
    while ((rc = fes_control_next(c, &ev)) == FES_CONTINUE)
        if (ev.kind == FES_CONTROL_EVENT_PULSE)
            *dec_us_max = fmax(*dec_us_max, ev.pulse.decision_us);
    assert_int_equal(rc, FES_OK);
    fes_control_metrics mt;
    assert_int_equal(fes_control_get_metrics(c, &mt), FES_OK);
    *a_lo = mt.alpha_min;
    *a_hi = mt.alpha_max;
    fes_control_free(c);
    fes_ref_free(r);
    return mt.mse;
}

static void fes_control_runs_the_nmpc_and_other_plants(void **state)
{
    (void)state;
    fes_params p = preset("paper");
    fes_control_options o;
    fes_control_options_init(&o);
    assert_int_equal(o.controller, FES_CONTROL_LAW_PID);
    assert_int_equal(o.horizon, FES_NMPC_HORIZON_DEFAULT);
    double dmax, lo, hi;
    double pid = control_mse(&p, &o, "80@1000,130@1000,180@1000", &dmax, &lo, &hi);
    assert_true(dmax > 0.0);
    o.controller = FES_CONTROL_LAW_NMPC;
    double nmpc = control_mse(&p, &o, "80@1000,130@1000,180@1000", &dmax, &lo, &hi);
    fes_ref *r = ref_of("80@1000,130@1000,180@1000");
    loop_result lr = closed_loop(&p, &p, r, NULL, 0.0);
    fes_ref_free(r);
    /* the same loop as the test's own */
    fes_assert_rel(nmpc, lr.mse, 1e-9);
    assert_true(nmpc < 0.7 * pid);
    assert_true(lo >= 0.0 && hi <= 2.6);
    /* tighter limits hold for the NMPC */
    o.pid.alpha_max = 1.5;
    control_mse(&p, &o, "80@1000,130@1000,180@1000", &dmax, &lo, &hi);
    assert_true(hi <= 1.5);
    o.pid.alpha_max = 2.6;
    /* a plant other than the model, for both controllers */
    fes_params q = p;
    q.A *= 1.3;
    q.tau1_ms *= 0.7;
    q.Km *= 1.3;
    o.has_plant = 1;
    o.plant = q;
    double nmpc_q = control_mse(&p, &o, "80@1000,130@1000,180@1000", &dmax, &lo, &hi);
    o.controller = FES_CONTROL_LAW_PID;
    double pid_q = control_mse(&p, &o, "80@1000,130@1000,180@1000", &dmax, &lo, &hi);
    /* the PID needs no model: with plant q it is the PID on q */
    r = ref_of("80@1000,130@1000,180@1000");
    fes_assert_rel(pid_q, pid_mse(&q, r), 1e-12);
    fes_ref_free(r);
    assert_true(nmpc_q < pid_q);
    assert_true(fabs(nmpc_q - nmpc) > 1e-3); /* the plant did change */
    /* a delay: the NMPC's model plays what was delivered */
    o.controller = FES_CONTROL_LAW_NMPC;
    o.has_plant = 0;
    o.delay_pulses = 1;
    double nmpc_d = control_mse(&p, &o, "80@1000,130@1000,180@1000", &dmax, &lo, &hi);
    o.controller = FES_CONTROL_LAW_PID;
    double pid_d = control_mse(&p, &o, "80@1000,130@1000,180@1000", &dmax, &lo, &hi);
    /* it plans around the delay line (114 N^2; 238 when it did not, the
     * PID 413) */
    assert_true(isfinite(nmpc_d) && nmpc_d < 0.4 * pid_d);
    o.controller = FES_CONTROL_LAW_NMPC;
    /* bad controller, bad plant */
    fes_control *c = fes_control_alloc();
    fes_error err;
    r = ref_of("100@200");
    o.delay_pulses = 0;
    o.controller = (fes_control_law_kind)7;
    assert_int_equal(fes_control_set(c, &p, r, &o, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "controller"));
    o.controller = FES_CONTROL_LAW_NMPC;
    o.horizon = 0;
    assert_int_equal(fes_control_set(c, &p, r, &o, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "horizon"));
    o.horizon = 10;
    o.has_plant = 1;
    o.plant.Km = -1.0;
    assert_int_equal(fes_control_set(c, &p, r, &o, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "plant"));
    fes_control_free(c);
    fes_ref_free(r);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(prediction_matches_the_simulator),
        cmocka_unit_test(derivatives_match_finite_differences),
        cmocka_unit_test(open_loop_reaches_the_issue_figures),
        cmocka_unit_test(open_loop_respects_bounds_and_sizes),
        cmocka_unit_test(staircase_within_5_percent_of_the_optimum),
        cmocka_unit_test(sine_within_3_percent_and_ramp_within_15),
        cmocka_unit_test(stable_under_30_percent_model_error),
        cmocka_unit_test(other_bounds_and_period_hold),
        cmocka_unit_test(delivered_override_and_open_loop_measurements),
        cmocka_unit_test(a_delay_commits_pulses_ahead),
        cmocka_unit_test(set_rejects_bad_options),
        cmocka_unit_test(fes_control_runs_the_nmpc_and_other_plants),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
