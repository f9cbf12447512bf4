/*
 * test_nmpc.c - the predictive controller: its prediction against the
 * library's simulator, its derivatives against finite differences, the
 * open-loop optimum against the figures of the paper's muscle, and closed
 * loops on fes_sim (staircase, sine, ramp-and-hold, +-30 % model error)
 * against that optimum and the PID; bounds, no allocation per decision,
 * the overridden pulse, bad options. On Ding 2007's width models: the
 * prediction against fes_sim_pulse_w by current (a fixed pulse width) and
 * by width (the decision is the width fraction q = A(pd)/a_scale), exact
 * derivatives in q, the fixed width as a scaled A, closed loops through
 * fes_control against the tuned PID and the open-loop optimum, widths
 * within their limits (and the fault latch) on a property sweep with
 * mismatched plants, refusals.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fes/control.h"
#include "fes/nmpc.h"
#include "fes/noise.h"
#include "fes/sim.h"
#include "fes/tune.h"
#include "fes_internal.h"
#include "test_util.h"

#define TWO_PI 6.283185307179586
/* the reference and period of the width loops (docs/control.md's) */
#define STAIR "60@600,120@600,40@600"
#define PERIOD 25.0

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

/* fes_sim with the pulses of predict's u[] (by width: fractions at the
 * scale sc; by current: scales at the width w), worst difference. */
static double predict_vs_sim(const fes_params *p, const fes_nmpc_options *o, const double *u,
                             size_t np, size_t ng, double sc)
{
    double *f = malloc(ng * sizeof *f);
    assert_non_null(f);
    fes_error err;
    if (fes_nmpc_predict_opts(p, o, u, np, ng, f, NULL, &err) != FES_OK)
        fail_msg("predict: %s", err.msg);
    fes_sim s;
    assert_int_equal(fes_sim_init(&s, p, o->dt_max_ms, NULL), FES_OK);
    int byw = o->act.actuate == FES_ACTUATE_WIDTH;
    size_t k = 0;
    double worst = 0.0, fpeak = 0.0;
    for (size_t j = 1; j <= ng; j++) {
        while (k < np && o->period_ms * (double)k <= (double)j - 1.0 + 1e-9) {
            assert_int_equal(fes_sim_advance(&s, o->period_ms * (double)k), FES_OK);
            double w = byw ? fes_width_inverse(&p->width, u[k]) : o->act.pulse_width_us;
            assert_int_equal(fes_sim_pulse_w(&s, byw ? sc : u[k], w), FES_OK);
            k++;
        }
        assert_int_equal(fes_sim_advance(&s, (double)j), FES_OK);
        worst = fmax(worst, fabs(f[j - 1] - fes_sim_force(&s)));
        fpeak = fmax(fpeak, fes_sim_force(&s));
    }
    assert_true(fpeak > 30.0);
    free(f);
    return worst;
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
    double u[NP];
    test_scales(u, NP);
    for (size_t mi = 0; mi < 3; mi++) {
        fes_params p = preset(models[mi]);
        fes_nmpc_options o;
        fes_nmpc_options_init(&o);
        o.period_ms = 25.0;
        double worst = predict_vs_sim(&p, &o, u, NP, NG, 1.0);
        if (!(worst < tol[mi]))
            fail_msg("%s: prediction differs from fes_sim by %g N", models[mi], worst);
        /* A finer prediction step converges on the simulator. */
        o.dt_max_ms = 0.05;
        worst = predict_vs_sim(&p, &o, u, NP, NG, 1.0);
        if (!(worst < 5e-5))
            fail_msg("%s: at 0.05 ms the prediction differs by %g N", models[mi], worst);
    }
}

/* The largest |exact - central difference| of dF(t_j)/du_i over the
 * prediction of u[0 .. np) on ng grid points (u is restored), the largest
 * derivative in *jmax; causality (nothing before the pulse) asserted. */
static double derivative_error(const fes_params *p, const fes_nmpc_options *o, double *u,
                               size_t np, size_t ng, double *jmax)
{
    enum { NPM = 12, NGM = 300 };
    static double f[NGM], fp[NGM], fm[NGM], J[NGM * NPM];
    assert_true(np <= NPM && ng <= NGM);
    assert_int_equal(fes_nmpc_predict_opts(p, o, u, np, ng, f, J, NULL), FES_OK);
    double worst = 0.0;
    *jmax = 0.0;
    for (size_t i = 0; i < np; i++) {
        double h = 1e-6, ui = u[i];
        u[i] = ui + h;
        assert_int_equal(fes_nmpc_predict_opts(p, o, u, np, ng, fp, NULL, NULL), FES_OK);
        u[i] = ui - h;
        assert_int_equal(fes_nmpc_predict_opts(p, o, u, np, ng, fm, NULL, NULL), FES_OK);
        u[i] = ui;
        for (size_t j = 0; j < ng; j++) {
            double fd = (fp[j] - fm[j]) / (2.0 * h);
            worst = fmax(worst, fabs(fd - J[j * np + i]));
            *jmax = fmax(*jmax, fabs(J[j * np + i]));
            if ((double)(j + 1) <= o->period_ms * (double)i)
                assert_true(J[j * np + i] == 0.0);
        }
    }
    return worst;
}

static void derivatives_match_finite_differences(void **state)
{
    (void)state;
    enum { NP = 12, NG = 300 };
    double u[NP];
    const char *models[] = {"paper", "ding2003"};
    for (size_t mi = 0; mi < 2; mi++) {
        fes_params p = preset(models[mi]);
        test_scales(u, NP);
        /* near the bound 0: the derivative is still two-sided */
        for (size_t i = 0; i < NP; i++)
            u[i] = fmax(u[i], 2e-6);
        fes_nmpc_options o;
        fes_nmpc_options_init(&o);
        o.period_ms = 20.0;
        double jmax, worst = derivative_error(&p, &o, u, NP, NG, &jmax);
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

typedef struct run_out {
    double mse;
    double w_lo, w_hi, a_lo, a_hi; /* [us], [-] the pulses' extremes */
    double dec_max;                /* [us] the longest decision */
    int whole_us;                  /* every width a whole us */
} run_out;

static run_out control_run(const fes_params *p, const fes_control_options *o, const fes_ref *r)
{
    fes_control *c = fes_control_alloc();
    assert_non_null(c);
    fes_error err;
    if (fes_control_set(c, p, r, o, &err) != FES_OK)
        fail_msg("control: %s", err.msg);
    run_out ro = {0.0, INFINITY, -INFINITY, INFINITY, -INFINITY, 0.0, 1};
    fes_control_event ev;
    int rc;
    while ((rc = fes_control_next(c, &ev)) == FES_CONTINUE)
        if (ev.kind == FES_CONTROL_EVENT_PULSE) {
            ro.w_lo = fmin(ro.w_lo, ev.pulse.width_us);
            ro.w_hi = fmax(ro.w_hi, ev.pulse.width_us);
            ro.a_lo = fmin(ro.a_lo, ev.pulse.alpha);
            ro.a_hi = fmax(ro.a_hi, ev.pulse.alpha);
            ro.dec_max = fmax(ro.dec_max, ev.pulse.decision_us);
            /* NaN (no width) is not whole: by current, checked apart */
            ro.whole_us &= ev.pulse.width_us == floor(ev.pulse.width_us);
        }
    assert_int_equal(rc, FES_OK);
    fes_control_metrics mt;
    assert_int_equal(fes_control_get_metrics(c, &mt), FES_OK);
    ro.mse = mt.mse;
    fes_control_free(c);
    return ro;
}

static double control_mse(const fes_params *model, const fes_control_options *o, const char *spec,
                          double *dec_us_max, double *a_lo, double *a_hi)
{
    fes_ref *r = ref_of(spec);
    run_out ro = control_run(model, o, r);
    fes_ref_free(r);
    *dec_us_max = ro.dec_max;
    *a_lo = ro.a_lo;
    *a_hi = ro.a_hi;
    return ro.mse;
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

/* ====================================================================== */
/* Width models (Ding 2007)                                               */
/* ====================================================================== */

/* fes control's loop on a width model: T = 25 ms, by current at 500 us
 * (alpha in [0, 2.6]) or by width at 50 mA within [20, 500] us (q in [0,
 * q(500)], as cli/loop.c sets it). */
static void loop_options(fes_control_options *o, const fes_params *p, int by_width)
{
    fes_control_options_init(o);
    o->period_ms = PERIOD;
    o->pulse_width_us = 500.0;
    if (by_width) {
        o->actuation.actuate = FES_ACTUATE_WIDTH;
        o->actuation.current_ma = o->i_ident_ma;
        o->actuation.width_min_us = 20.0;
        o->actuation.width_max_us = 500.0;
        o->pid.alpha_max = fes_width_fraction(&p->width, 500.0);
    }
}

/* A sequence of fractions over [0, 0.85], 0 included. */
static void test_fractions(double *q, size_t n)
{
    for (size_t i = 0; i < n; i++)
        q[i] = fmod(0.137 * (double)(i * i) + 0.31 * (double)i, 0.85);
    q[2] = 0.0;
}

static void prediction_plays_the_widths_as_the_simulator(void **state)
{
    (void)state;
    enum { NP = 40, NG = 1000 };
    double q[NP], a[NP];
    test_fractions(q, NP);
    for (size_t i = 0; i < NP; i++)
        a[i] = 2.6 * q[i] / 0.85;
    const char *models[] = {"ding2007", "ding2007-fatigue"};
    for (size_t mi = 0; mi < 2; mi++) {
        fes_params p = preset(models[mi]);
        fes_nmpc_options o;
        fes_nmpc_options_init(&o);
        o.period_ms = PERIOD;
        /* by current at a fixed width: the prediction plays that width */
        o.act.pulse_width_us = 300.0;
        double wc = predict_vs_sim(&p, &o, a, NP, NG, 1.0);
        /* by width at 40 mA (scale 0.8) */
        o.act.actuate = FES_ACTUATE_WIDTH;
        o.act.current_ma = 40.0;
        double ww = predict_vs_sim(&p, &o, q, NP, NG, 0.8);
        /* at 0.05 ms both converge on the simulator's solution */
        o.dt_max_ms = 0.05;
        double wf = predict_vs_sim(&p, &o, q, NP, NG, 0.8);
        print_message("%s: prediction - fes_sim: by current %.2g N, by width %.2g N, at "
                      "0.05 ms %.2g N\n",
                      models[mi], wc, ww, wf);
        /* the 1 ms RK4 against the simulator's refined steps (docs/nmpc.md:
         * 1.4e-3 N on ding2003, whose Km is as small) */
        if (!(wc < 5e-3 && ww < 5e-3 && wf < 1e-4))
            fail_msg("%s: prediction differs from fes_sim by %g, %g, %g N", models[mi], wc, ww,
                     wf);
    }
}

static void derivatives_in_the_fractions_are_exact(void **state)
{
    (void)state;
    enum { NP = 12, NG = 300 };
    double u[NP];
    fes_params p = preset("ding2007");
    for (int byw = 0; byw <= 1; byw++) {
        fes_nmpc_options o;
        fes_nmpc_options_init(&o);
        o.period_ms = 20.0;
        test_fractions(u, NP);
        if (byw) {
            o.act.actuate = FES_ACTUATE_WIDTH;
            o.act.current_ma = 65.0;
        } else {
            /* by current on a width model: scales, width 250 us */
            o.act.pulse_width_us = 250.0;
            for (size_t i = 0; i < NP; i++)
                u[i] *= 3.0;
        }
        for (size_t i = 0; i < NP; i++)
            u[i] = fmax(u[i], 2e-6);
        double jmax, worst = derivative_error(&p, &o, u, NP, NG, &jmax);
        assert_true(jmax > 1.0);
        if (!(worst < 1e-6 * jmax))
            fail_msg("%s: |exact - finite difference| = %g (largest %g)",
                     byw ? "by width" : "by current", worst, jmax);
    }
}

/* ---- by current: the fixed width is a scaled A ---- */

/* By current at a fixed width w, Ding 2007's model is the model without a
 * width block whose A is a_scale q(w): the NMPC on either gives the same
 * decisions. */
static void a_fixed_width_is_a_scaled_a(void **state)
{
    (void)state;
    fes_params p = preset("ding2007");
    fes_params s = p;
    s.has_width = 0;
    s.A = p.A * fes_width_fraction(&p.width, 350.0);
    fes_ref *r = ref_of(STAIR);
    fes_nmpc_options o;
    fes_nmpc_options_init(&o);
    o.period_ms = PERIOD;
    o.act.pulse_width_us = 350.0;
    fes_nmpc *m = fes_nmpc_alloc(), *n = fes_nmpc_alloc();
    assert_int_equal(fes_nmpc_set(m, &p, r, &o, NULL), FES_OK);
    fes_nmpc_options on;
    fes_nmpc_options_init(&on);
    on.period_ms = PERIOD;
    assert_int_equal(fes_nmpc_set(n, &s, r, &on, NULL), FES_OK);
    fes_sim sim;
    assert_int_equal(fes_sim_init(&sim, &p, 0, NULL), FES_OK);
    double worst = 0.0;
    for (size_t k = 0; (double)k * PERIOD < r->end_ms; k++) {
        double t = (double)k * PERIOD, um, un;
        assert_int_equal(fes_sim_advance(&sim, t), FES_OK);
        assert_true(fes_nmpc_decide(m, t, fes_sim_force(&sim), &um) >= 0);
        assert_true(fes_nmpc_decide(n, t, fes_sim_force(&sim), &un) >= 0);
        worst = fmax(worst, fabs(um - un));
        assert_int_equal(fes_sim_pulse_w(&sim, um, 350.0), FES_OK);
    }
    if (!(worst < 1e-9))
        fail_msg("width 350 us vs A = a_scale q(350): decisions differ by %g", worst);
    /* a width model needs the pulses' width */
    fes_nmpc_options_init(&o);
    fes_error err;
    assert_int_equal(fes_nmpc_set(m, &p, r, &o, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "width"));
    fes_nmpc_free(m);
    fes_nmpc_free(n);
    fes_ref_free(r);
}

/* ---- closed loops through fes_control ---- */

/* The PID tuned by the library's tuning (fes tune) on r with options o. */
static double tuned_pid_mse(const fes_params *p, fes_control_options o, const fes_ref *r)
{
    const fes_ref *refs[1] = {r};
    fes_tune_options to;
    fes_tune_options_init(&to);
    int full = fes_test_scale() >= 1.0;
    to.runs = full ? 4 : 1;
    to.swarm = full ? 30 : 20;
    to.pso.max_iter = full ? 200 : 50;
    fes_tune *t = fes_tune_alloc();
    fes_error err;
    o.controller = FES_CONTROL_LAW_PID;
    if (fes_tune_set(t, p, refs, 1, &o, &to, &err) < 0)
        fail_msg("tune: %s", err.msg);
    fes_tune_result tr;
    assert_int_equal(fes_tune_run(t, &tr), FES_OK);
    fes_tune_free(t);
    o.gains = tr.best;
    return control_run(p, &o, r).mse;
}

/* The open-loop optimum of the loop's actuation (continuous widths). */
static double optimum_mse(const fes_params *p, const fes_control_options *o, const fes_ref *r)
{
    fes_nmpc_options no;
    fes_control_nmpc_options(o, &no);
    no.w_rate = no.w_effort = 0.0;
    static double u[FES_NMPC_OPEN_LOOP_MAX_PULSES];
    fes_nmpc_open_loop_result res;
    fes_error err;
    int rc = fes_nmpc_open_loop(p, r, &no, u, FES_NMPC_OPEN_LOOP_MAX_PULSES, &res, &err);
    if (rc < 0)
        fail_msg("open loop: %s", err.msg);
    for (size_t i = 0; i < res.n_pulses; i++)
        assert_true(u[i] >= no.u_min && u[i] <= no.u_max);
    return res.mse;
}

static void tracks_at_least_as_well_as_the_tuned_pid(void **state)
{
    (void)state;
    fes_params p = preset("ding2007");
    const char *specs[] = {"100@1000", STAIR};
    for (int byw = 0; byw <= 1; byw++)
        for (size_t si = 0; si < 2; si++) {
            fes_ref *r = ref_of(specs[si]);
            fes_control_options o;
            loop_options(&o, &p, byw);
            double pid = tuned_pid_mse(&p, o, r);
            double opt = optimum_mse(&p, &o, r);
            o.controller = FES_CONTROL_LAW_NMPC;
            run_out n = control_run(&p, &o, r);
            print_message("ding2007 by %s, %s: NMPC %.4f N^2, tuned PID %.4f, open-loop "
                          "optimum %.4f (NMPC / optimum %.4f)\n",
                          byw ? "width" : "current", specs[si], n.mse, pid, opt, n.mse / opt);
            if (!(n.mse <= pid))
                fail_msg("by %s, %s: NMPC %.6g N^2 above the tuned PID's %.6g",
                         byw ? "width" : "current", specs[si], n.mse, pid);
            /* near the best any sequence does (whole us against continuous) */
            if (!(n.mse <= 1.02 * opt))
                fail_msg("by %s, %s: NMPC %.6g N^2, optimum %.6g", byw ? "width" : "current",
                         specs[si], n.mse, opt);
            if (byw) {
                assert_true(n.w_lo >= 20.0 && n.w_hi <= 500.0 && n.whole_us);
                assert_true(n.a_lo >= 0.0 && n.a_hi <= o.pid.alpha_max);
            } else {
                assert_true(n.w_lo == 500.0 && n.w_hi == 500.0);
                assert_true(n.a_lo >= 0.0 && n.a_hi <= 2.6);
            }
            fes_ref_free(r);
        }
}

/* The loop of fes_nmpc_decide by width, on fes_sim: no allocation per
 * decision, and the estimator plays the whole-us widths the plant gets. */
static void a_width_decision_allocates_nothing(void **state)
{
    (void)state;
    fes_params p = preset("ding2007-fatigue");
    fes_ref *r = ref_of(STAIR);
    fes_control_options co;
    loop_options(&co, &p, 1);
    fes_nmpc_options o;
    fes_control_nmpc_options(&co, &o);
    fes_nmpc *m = fes_nmpc_alloc();
    fes_error err;
    if (fes_nmpc_set(m, &p, r, &o, &err) != FES_OK)
        fail_msg("set: %s", err.msg);
    fes_sim s;
    assert_int_equal(fes_sim_init(&s, &p, 0, NULL), FES_OK);
    const fes_estimator *e = fes_nmpc_get_estimator(m);
    fes_alloc_reset();
    for (size_t k = 0; (double)k * PERIOD < r->end_ms; k++) {
        double t = (double)k * PERIOD, q;
        assert_int_equal(fes_sim_advance(&s, t), FES_OK);
        int rc = fes_nmpc_decide(m, t, fes_sim_force(&s), &q);
        assert_true(rc == FES_OK || rc == FES_MAXITER);
        assert_true(q >= 0.0 && q <= fes_width_fraction(&p.width, 500.0));
        double w = fes_ctl_width_for(&p.width, &o.act, q);
        assert_true(e->wf == fes_width_fraction(&p.width, w));
        assert_int_equal(fes_sim_pulse_w(&s, 1.0, w), FES_OK);
    }
    assert_int_equal(fes_alloc_count(), 0);
    /* delivered: no current (a fault) plays the smallest width */
    assert_int_equal(fes_nmpc_delivered(m, 0.0), FES_OK);
    assert_true(e->last_scale == 0.0 && e->wf == fes_width_fraction(&p.width, 20.0));
    assert_int_equal(fes_nmpc_delivered_w(m, 1.0, 300.0), FES_OK);
    assert_true(e->last_scale == 1.0 && e->wf == fes_width_fraction(&p.width, 300.0));
    assert_int_equal(fes_nmpc_delivered_w(m, 1.0, (double)NAN), FES_EINVAL);
    fes_nmpc_free(m);
    fes_ref_free(r);
}

/* ---- limits ---- */

/* A sensor that fails (NaN) from pulse `at` on, or adds an offset. */
typedef struct sensor_ctx {
    size_t at;
    double offset;
} sensor_ctx;

static int sensor(size_t k, double t_ms, double force_n, void *ctx, double *y)
{
    (void)t_ms;
    const sensor_ctx *s = ctx;
    *y = k >= s->at ? (double)NAN : force_n + s->offset;
    return 0;
}

/* Property: whatever the limits, current, reference, noise, delay and a
 * plant unlike the model (a_scale, tau1, Km, pd0, pdt off by up to 40 %),
 * every width is a whole us within [width_min, width_max], the fraction
 * within its bounds; from a failed measurement on the current is 0 for
 * good. */
static void widths_stay_within_limits_on_a_sweep(void **state)
{
    (void)state;
    fes_params p = preset("ding2007");
    fes_noise *nz = fes_noise_alloc(17, 1.0);
    int trials = fes_test_scale() < 1.0 ? 12 : 40;
    for (int trial = 0; trial < trials; trial++) {
        double u1 = fabs(fes_noise_draw(nz)), u2 = fabs(fes_noise_draw(nz));
        double wmin = floor(10.0 + 150.0 * fmin(u1, 1.5));
        double wmax = wmin + 40.0 + floor(300.0 * fmin(u2, 1.5));
        if (wmax <= p.width.pd0_us + 5.0)
            wmax = p.width.pd0_us + 60.0;
        fes_control_options o;
        loop_options(&o, &p, 1);
        o.controller = FES_CONTROL_LAW_NMPC;
        o.actuation.width_min_us = wmin;
        o.actuation.width_max_us = wmax;
        o.actuation.current_ma = 20.0 + 25.0 * fabs(fes_noise_draw(nz));
        o.pid.alpha_max = fes_width_fraction(&p.width, wmax);
        o.period_ms = trial % 3 ? 25.0 : 33.0;
        o.noise_sd_n = trial % 4 ? 0.0 : 3.0;
        o.delay_pulses = (size_t)(trial % 5 == 1);
        o.horizon = (size_t)(3 + trial % 8);
        fes_params q = p;
        q.A *= 1.0 + 0.4 * tanh(fes_noise_draw(nz));
        q.tau1_ms *= 1.0 + 0.4 * tanh(fes_noise_draw(nz));
        q.Km *= 1.0 + 0.4 * tanh(fes_noise_draw(nz));
        q.width.pd0_us *= 1.0 + 0.4 * tanh(fes_noise_draw(nz));
        q.width.pdt_us *= 1.0 + 0.4 * tanh(fes_noise_draw(nz));
        o.has_plant = trial % 2;
        o.plant = q;
        sensor_ctx sc = {(size_t)-1, 0.0};
        if (trial % 3 == 2) {
            sc.at = 3 + (size_t)(trial % 10);
            o.sensor = sensor;
            o.sensor_ctx = &sc;
        } else if (trial % 3 == 1) {
            sc.offset = 8.0 * fes_noise_draw(nz);
            o.sensor = sensor;
            o.sensor_ctx = &sc;
        }
        char spec[96];
        snprintf(spec, sizeof spec, "%.0f@%d,%.0f@%d", 20.0 + 150.0 * fabs(fes_noise_draw(nz)),
                 300 + 50 * (trial % 7), 300.0 * fabs(fes_noise_draw(nz)), 400);
        fes_ref *r = ref_of(spec);
        fes_control *c = fes_control_alloc();
        fes_error err;
        if (fes_control_set(c, &p, r, &o, &err) != FES_OK)
            fail_msg("trial %d: %s", trial, err.msg);
        fes_control_event ev;
        int rc, faulted = 0;
        while ((rc = fes_control_next(c, &ev)) == FES_CONTINUE) {
            if (ev.kind != FES_CONTROL_EVENT_PULSE)
                continue;
            const fes_control_pulse *pu = &ev.pulse;
            if (!(pu->width_us >= wmin && pu->width_us <= wmax &&
                  pu->width_us == floor(pu->width_us)))
                fail_msg("trial %d pulse %zu: width %.9g us outside [%g, %g] or not whole",
                         trial, pu->k, pu->width_us, wmin, wmax);
            if (!(pu->alpha >= 0.0 && pu->alpha <= o.pid.alpha_max))
                fail_msg("trial %d pulse %zu: fraction %.9g outside [0, %g]", trial, pu->k,
                         pu->alpha, o.pid.alpha_max);
            faulted |= pu->faulted;
            if (faulted)
                assert_true(pu->current_ma == 0.0 && pu->width_us == wmin);
            else
                assert_true(pu->current_ma == o.actuation.current_ma);
        }
        assert_int_equal(rc, FES_OK);
        if (sc.at != (size_t)-1)
            assert_true(faulted);
        fes_control_free(c);
        fes_ref_free(r);
    }
    fes_noise_free(nz);
}

static void refusals_name_the_width(void **state)
{
    (void)state;
    fes_params p = preset("ding2007");
    fes_ref *r = ref_of("100@400");
    fes_nmpc *m = fes_nmpc_alloc();
    fes_error err;
    fes_nmpc_options o;
    fes_nmpc_options_init(&o);
    o.act.actuate = FES_ACTUATE_WIDTH;
    o.act.current_ma = 50.0;
    o.act.width_max_us = 120.0; /* below pd0: no width gives force */
    assert_int_equal(fes_nmpc_set(m, &p, r, &o, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "widths"));
    o.act.width_max_us = 500.0;
    o.act.current_ma = (double)NAN;
    assert_int_equal(fes_nmpc_set(m, &p, r, &o, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "current"));
    o.act.current_ma = 50.0;
    o.i_ident_ma = 0.0;
    assert_int_equal(fes_nmpc_set(m, &p, r, &o, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "i_ident"));
    o.i_ident_ma = 50.0;
    assert_int_equal(fes_nmpc_set(m, &p, r, &o, &err), FES_OK);
    /* the bounds are the fractions of the limits */
    double q;
    assert_true(fes_nmpc_decide(m, 0.0, 0.0, &q) >= 0);
    assert_true(q > 0.0 && q <= fes_width_fraction(&p.width, 500.0));
    /* by width on a model without a width block */
    fes_params d = preset("ding2003");
    assert_int_equal(fes_nmpc_set(m, &d, r, &o, &err), FES_EINVAL);
    /* predict by width takes fractions in [0, 1) */
    double u[2] = {0.5, 1.0}, f[10];
    assert_int_equal(fes_nmpc_predict_opts(&p, &o, u, 2, 10, f, NULL, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "fraction"));
    /* the old entry point on a width model asks for the width */
    assert_int_equal(fes_nmpc_predict(&p, 20.0, u, 1, 10, 0.0, f, NULL, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "width"));
    fes_nmpc_free(m);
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
        cmocka_unit_test(prediction_plays_the_widths_as_the_simulator),
        cmocka_unit_test(derivatives_in_the_fractions_are_exact),
        cmocka_unit_test(a_fixed_width_is_a_scaled_a),
        cmocka_unit_test(tracks_at_least_as_well_as_the_tuned_pid),
        cmocka_unit_test(a_width_decision_allocates_nothing),
        cmocka_unit_test(widths_stay_within_limits_on_a_sweep),
        cmocka_unit_test(refusals_name_the_width),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
