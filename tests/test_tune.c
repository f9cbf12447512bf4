/*
 * test_tune.c - PID tuning: reproducibility by seed and thread count, an
 * optimum found independently (exhaustive grid + Nelder-Mead) reached by the
 * swarm, the effort penalty, the run statistics, bound flags, validation,
 * no allocation while tuning, and the FOPDT / SIMC / Ziegler-Nichols
 * baseline on a muscle whose step response is first order.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include <gsl/gsl_multimin.h>

#include "fes/sim.h"
#include "fes/tune.h"
#include "fes_internal.h"
#include "test_util.h"

typedef struct problem {
    fes_params p;
    fes_ref *refs[3];
    size_t n;
    fes_control_options ctl;
} problem;

static void problem_init(problem *pb, const char *model, const char *const *specs, size_t n,
                         int paper)
{
    memset(pb, 0, sizeof *pb);
    assert_int_equal(fes_params_preset(model, &pb->p), FES_OK);
    pb->n = n;
    for (size_t i = 0; i < n; i++) {
        pb->refs[i] = fes_ref_alloc();
        assert_int_equal(fes_ref_parse(pb->refs[i], specs[i], NULL, NULL, NULL), FES_OK);
    }
    fes_control_options_init(&pb->ctl);
    if (paper)
        fes_pid_options_paper(&pb->ctl.pid);
}

static void problem_free(problem *pb)
{
    for (size_t i = 0; i < pb->n; i++)
        fes_ref_free(pb->refs[i]);
}

static fes_tune *tuner(const problem *pb, const fes_tune_options *o)
{
    fes_tune *t = fes_tune_alloc();
    assert_non_null(t);
    fes_error err;
    if (fes_tune_set(t, &pb->p, (const fes_ref *const *)pb->refs, pb->n, &pb->ctl, o, &err) < 0)
        fail_msg("tune_set: %s", err.msg);
    return t;
}

static fes_tune_options small_search(size_t swarm, size_t iters)
{
    fes_tune_options o;
    fes_tune_options_init(&o);
    o.swarm = swarm;
    o.pso.max_iter = iters;
    return o;
}

static size_t scaled(size_t n, size_t lo)
{
    double v = (double)n * fes_test_scale();
    return v < (double)lo ? lo : (size_t)v;
}

/* One search of options o on pb into *r (a fresh tuner each time). */
static void tune_once(problem *pb, const fes_tune_options *o, fes_tune_result *r)
{
    fes_tune *t = tuner(pb, o);
    assert_int_equal(fes_tune_run(t, r), FES_OK);
    fes_tune_free(t);
}

static void same_seed_same_gains_other_seed_other_gains(void **state)
{
    (void)state;
    const char *specs[] = {"80@300", "120@300"};
    problem pb;
    problem_init(&pb, "paper", specs, 2, 0);
    fes_tune_options o = small_search(6, scaled(20, 5));
    o.pso.seed = 11;
    o.pso.n_threads = 1;
    o.refine = FES_TUNE_REFINE_NONE; /* the swarm's answer, which the seed moves */
    fes_tune_result r1, r2, r4;
    fes_tune *t = tuner(&pb, &o);
    assert_int_equal(fes_tune_run(t, &r1), FES_OK);
    assert_int_equal(fes_tune_run(t, &r2), FES_OK); /* a second run on the same object */
    fes_tune_free(t);
    o.pso.seed = 12;
    tune_once(&pb, &o, &r4);
    assert_memory_equal(&r1.best, &r2.best, sizeof r1.best);
    assert_true(memcmp(&r1.best, &r4.best, sizeof r1.best) != 0);
    problem_free(&pb);
}

/* Only a build with OpenMP runs two threads: without it the comparison
 * would hold vacuously, so the test is skipped, visibly. */
static void same_gains_whatever_the_threads(void **state)
{
    (void)state;
#ifdef _OPENMP
    const char *specs[] = {"80@300", "120@300"};
    problem pb;
    problem_init(&pb, "paper", specs, 2, 0);
    fes_tune_options o = small_search(6, scaled(20, 5));
    o.pso.seed = 11;
    fes_tune_result r1, r3;
    o.pso.n_threads = 1;
    tune_once(&pb, &o, &r1);
    o.pso.n_threads = 2;
    tune_once(&pb, &o, &r3);
    assert_memory_equal(&r1.best, &r3.best, sizeof r1.best);
    fes_assert_abs(r1.score.cost, r3.score.cost, 0);
    problem_free(&pb);
#else
    print_message("built without OpenMP: one thread only, nothing to compare\n");
    skip();
#endif
}

static double nm_cost(const gsl_vector *v, void *ctx)
{
    fes_pid_gains g = {gsl_vector_get(v, 0), gsl_vector_get(v, 1), gsl_vector_get(v, 2)};
    if (!(g.Kp >= 0 && g.Ki >= 0 && g.Kd >= 0))
        return 1e300;
    fes_tune_score s;
    if (fes_tune_eval(ctx, &g, &s, NULL) < 0)
        return 1e300;
    return s.cost;
}

static void swarm_reaches_an_independently_found_optimum(void **state)
{
    (void)state;
    const char *specs[] = {"100@400"};
    problem pb;
    problem_init(&pb, "paper", specs, 1, 1);
    fes_tune_options o = small_search(20, scaled(100, 40));
    o.ub[0] = 0.3;
    o.ub[1] = 0.01;
    o.ub[2] = 0.3;
    fes_tune *t = tuner(&pb, &o);
    /* The known optimum: the best of a 12^3 grid, polished by Nelder-Mead. */
    double best = INFINITY, x0[3] = {0, 0, 0};
    const int n = 12;
    for (int i = 0; i <= n; i++)
        for (int j = 0; j <= n; j++)
            for (int k = 0; k <= n; k++) {
                fes_pid_gains g = {0.3 * i / n, 0.01 * j / n, 0.3 * k / n};
                fes_tune_score s;
                assert_int_equal(fes_tune_eval(t, &g, &s, NULL), FES_OK);
                if (s.cost < best) {
                    best = s.cost;
                    x0[0] = g.Kp;
                    x0[1] = g.Ki;
                    x0[2] = g.Kd;
                }
            }
    gsl_multimin_function fn = {nm_cost, 3, t};
    gsl_vector *x = gsl_vector_alloc(3), *step = gsl_vector_alloc(3);
    for (size_t d = 0; d < 3; d++) {
        gsl_vector_set(x, d, x0[d]);
        gsl_vector_set(step, d, (d == 1 ? 0.01 : 0.3) / n / 2);
    }
    gsl_multimin_fminimizer *nm = gsl_multimin_fminimizer_alloc(gsl_multimin_fminimizer_nmsimplex2, 3);
    gsl_multimin_fminimizer_set(nm, &fn, x, step);
    for (int it = 0; it < 2000; it++) {
        if (gsl_multimin_fminimizer_iterate(nm))
            break;
        if (gsl_multimin_test_size(gsl_multimin_fminimizer_size(nm), 1e-9) == GSL_SUCCESS)
            break;
    }
    double known = gsl_multimin_fminimizer_minimum(nm);
    assert_true(known <= best);
    fes_tune_result r;
    assert_int_equal(fes_tune_run(t, &r), FES_OK);
    if (!(r.score.cost <= known * (1 + 1e-3)))
        fail_msg("swarm %.9g N^2 vs known optimum %.9g N^2", r.score.cost, known);
    /* ... and near the same gains (the minimum is a single basin here). */
    const gsl_vector *xm = gsl_multimin_fminimizer_x(nm);
    fes_assert_abs(r.best.Kp, gsl_vector_get(xm, 0), 0.02);
    fes_assert_abs(r.best.Kd, gsl_vector_get(xm, 2), 0.03);
    gsl_multimin_fminimizer_free(nm);
    gsl_vector_free(x);
    gsl_vector_free(step);
    fes_tune_free(t);
    problem_free(&pb);
}

static void paper_scenarios_beat_table1_and_the_baseline(void **state)
{
    (void)state;
    const char *specs[] = {"80@1000", "120@1000", "150@1000"};
    for (int paper = 1; paper >= 0; paper--) {
        problem pb;
        problem_init(&pb, "paper", specs, 3, paper);
        fes_tune_options o;
        fes_tune_options_init(&o); /* 10 particles x 100 iterations, seed 1 */
        o.pso.max_iter = scaled(100, 30);
        fes_tune *t = tuner(&pb, &o);
        fes_pid_gains g1;
        fes_pid_gains_table1(&g1);
        fes_tune_score s1;
        double mse[3];
        assert_int_equal(fes_tune_eval(t, &g1, &s1, mse), FES_OK);
        fes_assert_abs(s1.mse, paper ? 465.953 : 668.414, 1e-3);
        fes_assert_rel(s1.mse, (mse[0] + mse[1] + mse[2]) / 3, 1e-15);
        fes_tune_result r;
        fes_tune_run(t, &r);
        if (fes_test_scale() >= 1 && !(r.score.mse <= s1.mse))
            fail_msg("tuned %.6g N^2 > Table 1 %.6g N^2", r.score.mse, s1.mse);
        /* ... and the classical baseline, at the mean reference level. */
        fes_tune_fopdt fit;
        fes_pid_gains simc, zn;
        assert_int_equal(fes_tune_baseline(&pb.p, &pb.ctl, 350.0 / 3, &fit, &simc, &zn, NULL),
                         FES_OK);
        fes_assert_rel(fit.f_ss_n, 350.0 / 3, 1e-6);
        assert_true(fit.tau_ms > 50 && fit.tau_ms < 300 && fit.theta_ms > 0);
        fes_tune_score ss, sz;
        fes_tune_eval(t, &simc, &ss, NULL);
        fes_tune_eval(t, &zn, &sz, NULL);
        assert_true(r.score.mse < ss.mse && r.score.mse < sz.mse);
        fes_tune_free(t);
        problem_free(&pb);
    }
}

static void effort_penalty_trades_error_for_amplitude(void **state)
{
    (void)state;
    const char *specs[] = {"120@500"};
    problem pb;
    problem_init(&pb, "paper", specs, 1, 0);
    fes_tune_options o = small_search(10, scaled(40, 15));
    fes_tune_result r0, r1;
    fes_tune *t = tuner(&pb, &o);
    fes_tune_run(t, &r0);
    fes_tune_free(t);
    o.effort_weight = 2000;
    t = tuner(&pb, &o);
    fes_tune_run(t, &r1);
    fes_assert_rel(r1.score.cost, r1.score.mse + 2000 * r1.score.effort, 1e-14);
    assert_true(r1.score.effort < r0.score.effort);
    assert_true(r1.score.mse > r0.score.mse);
    fes_assert_abs(r0.score.cost, r0.score.mse, 0);
    fes_tune_free(t);
    problem_free(&pb);
}

static void runs_carry_statistics_and_bound_flags(void **state)
{
    (void)state;
    const char *specs[] = {"90@300"};
    problem pb;
    problem_init(&pb, "paper", specs, 1, 0);
    fes_tune_options o = small_search(5, 8);
    o.runs = 4;
    o.pso.seed = 3;
    o.refine = FES_TUNE_REFINE_NONE; /* the runs' own statistics */
    /* Gains far too small to track: the best sits at the upper corner. */
    o.ub[0] = 1e-3;
    o.ub[1] = 1e-5;
    o.ub[2] = 1e-3;
    fes_tune *t = tuner(&pb, &o);
    fes_tune_result r;
    assert_int_equal(fes_tune_get_run(t, 0, NULL, NULL), FES_ESTATE);
    assert_int_equal(fes_tune_run(t, &r), FES_OK);
    assert_int_equal(r.n_runs, 4);
    assert_int_equal(r.evals, 4 * 5 * 8);
    double kp[4], mse[4], lo = INFINITY;
    for (size_t i = 0; i < 4; i++) {
        fes_pid_gains g;
        fes_tune_score s;
        assert_int_equal(fes_tune_get_run(t, i, &g, &s), FES_OK);
        kp[i] = g.Kp;
        mse[i] = s.mse;
        lo = fmin(lo, s.cost);
    }
    assert_int_equal(fes_tune_get_run(t, 4, NULL, NULL), FES_EINVAL);
    fes_assert_abs(r.score.cost, lo, 0);
    double m = (kp[0] + kp[1] + kp[2] + kp[3]) / 4, v = 0, mm = 0;
    for (int i = 0; i < 4; i++) {
        v += (kp[i] - m) * (kp[i] - m) / 3;
        mm += mse[i] / 4;
    }
    fes_assert_rel(r.mean.Kp, m, 1e-14);
    fes_assert_rel(r.sd.Kp, sqrt(v), 1e-12);
    fes_assert_rel(r.mse_mean, mm, 1e-14);
    assert_true(r.on_bound[0] && r.on_bound[2]);
    fes_assert_abs(r.best.Kp, 1e-3, 1e-12);
    fes_tune_free(t);
    /* One run: sd is NaN. */
    o.runs = 1;
    t = tuner(&pb, &o);
    fes_tune_run(t, &r);
    assert_true(isnan(r.sd.Kp) && isnan(r.mse_sd));
    fes_tune_free(t);
    problem_free(&pb);
}

/* The refinement (FES_TUNE_REFINE_NM): never worse than the PSO's answer
 * nor than the clipped SIMC and Ziegler-Nichols gains it may start from; on
 * a width loop, whose useful gains (Kp near 0.01) sit in a corner of the
 * default bounds that ten particles miss, it finds far better gains than
 * the PSO alone; with FES_TUNE_REFINE_NONE the PSO's answer is untouched. */
static void refinement_is_never_worse_than_its_starts(void **state)
{
    (void)state;
    const char *specs[] = {"100@1000"};
    problem pb;
    problem_init(&pb, "ding2007", specs, 1, 0);
    pb.ctl.period_ms = 25.0;
    pb.ctl.pulse_width_us = 500.0;
    pb.ctl.actuation.actuate = FES_ACTUATE_WIDTH;
    pb.ctl.actuation.current_ma = pb.ctl.i_ident_ma;
    pb.ctl.actuation.width_min_us = 20.0;
    pb.ctl.actuation.width_max_us = 500.0;
    pb.ctl.pid.alpha_max = fes_width_fraction(&pb.p.width, 500.0);
    fes_tune_options o = small_search(10, scaled(100, 20));
    fes_tune_result plain, nm;
    o.refine = FES_TUNE_REFINE_NONE;
    tune_once(&pb, &o, &plain);
    assert_int_equal(plain.refine, FES_TUNE_REFINE_NONE);
    assert_int_equal(plain.evals, o.swarm * o.pso.max_iter);
    assert_true(plain.score.cost == plain.pso_score.cost);
    o.refine = FES_TUNE_REFINE_NM;
    fes_tune *t = tuner(&pb, &o);
    assert_int_equal(fes_tune_run(t, &nm), FES_OK);
    assert_int_equal(nm.refine, FES_TUNE_REFINE_NM);
    /* the same PSO ran first: its answer is the plain run's */
    assert_true(nm.pso_score.cost == plain.score.cost);
    /* the budget, overrun by at most a last simplex iteration per descent */
    assert_true(nm.refine_evals >= 1 && nm.refine_evals <= o.refine_evals + 4 * 6);
    assert_int_equal(nm.evals, o.swarm * o.pso.max_iter + nm.refine_evals);
    assert_true(nm.score.cost <= nm.pso_score.cost);
    fes_tune_fopdt fit;
    fes_pid_gains g[2];
    fes_error err;
    assert_int_equal(fes_tune_baseline(&pb.p, &pb.ctl, 100.0, &fit, &g[0], &g[1], &err), FES_OK);
    for (int c = 0; c < 2; c++) {
        double *x = &g[c].Kp;
        for (int d = 0; d < FES_TUNE_DIM; d++)
            x[d] = fmin(fmax(x[d], o.lb[d]), o.ub[d]);
        fes_tune_score sc;
        assert_int_equal(fes_tune_eval(t, &g[c], &sc, NULL), FES_OK);
        assert_true(nm.score.cost <= sc.cost);
    }
    /* the score reported is the score of the gains reported */
    fes_tune_score again;
    assert_int_equal(fes_tune_eval(t, &nm.best, &again, NULL), FES_OK);
    assert_true(again.cost == nm.score.cost);
    print_message("width loop, 100 N: PSO alone %.4g N^2, refined from %s %.4g N^2 "
                  "(Kp %.4g Ki %.4g Kd %.4g) in %zu evaluations\n",
                  plain.score.mse, fes_tune_from_name(nm.refine_from), nm.score.mse, nm.best.Kp,
                  nm.best.Ki, nm.best.Kd, nm.refine_evals);
    if (fes_test_scale() >= 1.0 && !(nm.score.mse < 0.9 * plain.score.mse))
        fail_msg("the refinement did not improve the width loop: %.6g against %.6g N^2",
                 nm.score.mse, plain.score.mse);
    fes_tune_free(t);
    o.refine = 7;
    fes_tune *bad = fes_tune_alloc();
    assert_int_equal(fes_tune_set(bad, &pb.p, (const fes_ref *const *)pb.refs, 1, &pb.ctl, &o,
                                  &err),
                     FES_FAIL(FES_EINVAL));
    fes_tune_free(bad);
    problem_free(&pb);
}

static void tuning_allocates_nothing_after_set(void **state)
{
    (void)state;
    const char *specs[] = {"80@200", "100@200"};
    problem pb;
    problem_init(&pb, "paper", specs, 2, 0);
    fes_tune_options o = small_search(5, 6);
    o.runs = 2;
    fes_tune *t = tuner(&pb, &o);
    fes_alloc_reset();
    fes_tune_result r;
    assert_int_equal(fes_tune_run(t, &r), FES_OK);
    fes_pid_gains g = {0.1, 0.001, 0.1};
    assert_int_equal(fes_tune_eval(t, &g, NULL, NULL), FES_OK);
    assert_int_equal(fes_alloc_count(), 0);
    fes_tune_free(t);
    problem_free(&pb);
}

static void set_rejects_bad_problems(void **state)
{
    (void)state;
    const char *specs[] = {"80@200", "100@200"};
    problem pb;
    problem_init(&pb, "paper", specs, 2, 0);
    fes_tune *t = fes_tune_alloc();
    fes_error err;
    fes_tune_score s;
    fes_pid_gains g = {0.1, 0, 0};
    assert_int_equal(fes_tune_eval(t, &g, &s, NULL), FES_ESTATE);
    fes_tune_result r;
    assert_int_equal(fes_tune_run(t, &r), FES_ESTATE);
    const struct {
        int what;
        const char *msg;
    } cases[] = {
        {0, "bounds of Kp [0, 0]"},   {1, "bounds of Ki [-1, 0.05]"},
        {2, "bounds of Kd [0, nan]"}, {3, "effort weight -2"},
        {4, "swarm (0)"},             {5, "runs (0)"},
        {6, "no reference"},          {7, "reference 2: period 0 ms"},
        {8, "PSO options"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        fes_tune_options o;
        fes_tune_options_init(&o);
        fes_control_options ctl = pb.ctl;
        size_t n = pb.n;
        switch (cases[i].what) {
        case 0: o.ub[0] = 0; break;
        case 1: o.lb[1] = -1; break;
        case 2: o.ub[2] = (double)NAN; break;
        case 3: o.effort_weight = -2; break;
        case 4: o.swarm = 0; break;
        case 5: o.runs = 0; break;
        case 6: n = 0; break;
        case 7: ctl.period_ms = 0; break;
        default: o.pso.max_iter = 0; break;
        }
        fes_error_clear(&err);
        int rc = fes_tune_set(t, &pb.p, (const fes_ref *const *)pb.refs, n, &ctl, &o, &err);
        assert_int_equal(rc, FES_EINVAL);
        if (cases[i].what == 7)
            assert_non_null(strstr(err.msg, "reference 1: period 0 ms"));
        else if (!strstr(err.msg, cases[i].msg))
            fail_msg("case %zu: '%s' lacks '%s'", i, err.msg, cases[i].msg);
        assert_int_equal(fes_tune_eval(t, &g, &s, NULL), FES_ESTATE);
    }
    fes_pid_gains neg = {-0.1, 0, 0};
    fes_tune_free(t);
    t = tuner(&pb, NULL);
    assert_int_equal(fes_tune_eval(t, &neg, &s, NULL), FES_EINVAL);
    fes_tune_free(t);
    fes_tune_free(NULL);
    problem_free(&pb);
}

static void set_survives_allocation_failures(void **state)
{
    (void)state;
    const char *specs[] = {"80@100", "100@100"};
    problem pb;
    problem_init(&pb, "paper", specs, 2, 0);
    fes_tune_options o = small_search(4, 3);
    o.pso.n_threads = 2;
    size_t live = fes_alloc_live();
    for (size_t k = 1; k < 40; k++) {
        fes_tune *t = fes_tune_alloc();
        fes_alloc_fail_at(k);
        int rc = t ? fes_tune_set(t, &pb.p, (const fes_ref *const *)pb.refs, 2, &pb.ctl, &o,
                                  NULL)
                   : FES_ENOMEM;
        fes_alloc_fail_at(0);
        assert_true(rc == FES_OK || rc == FES_ENOMEM);
        if (rc == FES_OK) {
            fes_tune_result r;
            assert_int_equal(fes_tune_run(t, &r), FES_OK);
        }
        fes_tune_free(t);
        assert_int_equal(fes_alloc_live(), live);
    }
    problem_free(&pb);
}

/* ---- baseline ---- */

static void fopdt_fit_recovers_a_first_order_muscle(void **state)
{
    (void)state;
    /* tau2 = 0 and a huge Km make Eq. 2 linear in C_N; fast calcium (tau_c
     * 0.5 ms) and 1 ms pulses make the drive nearly constant: the force is
     * then first order with time constant tau1 = 80 ms. */
    fes_params p;
    fes_params_preset("paper", &p);
    p.tau1_ms = 80;
    p.tau2_ms = 0;
    p.Km = 1e4;
    p.tau_c_ms = 0.5;
    p.R0 = 1;
    p.A = 1e4;
    fes_control_options ctl;
    fes_control_options_init(&ctl);
    ctl.period_ms = 1;
    ctl.pid.alpha_max = 1e3;
    fes_tune_fopdt fit;
    fes_pid_gains simc, zn;
    fes_error err;
    assert_int_equal(fes_tune_baseline(&p, &ctl, 50, &fit, &simc, &zn, &err), FES_OK);
    fes_assert_rel(fit.f_ss_n, 50, 1e-6);
    fes_assert_rel(fit.gain * fit.alpha_step, fit.f_ss_n, 1e-12);
    fes_assert_rel(fit.tau_ms, 80, 0.005); /* measured 80.04 ms */
    assert_true(fit.theta_ms < 2);
    /* The rules, with theta + T/2 for the hold. */
    double th = fit.theta_ms + 0.5, K = fit.gain, tau = fit.tau_ms;
    fes_assert_rel(simc.Kp, tau / (2 * K * th), 1e-12);
    fes_assert_rel(simc.Ki, simc.Kp * 1 / fmin(tau, 8 * th), 1e-12);
    fes_assert_abs(simc.Kd, 0, 0);
    fes_assert_rel(zn.Kp, 1.2 * tau / (K * th), 1e-12);
    fes_assert_rel(zn.Ki, zn.Kp / (2 * th), 1e-12);
    fes_assert_rel(zn.Kd, zn.Kp * 0.5 * th, 1e-12);
    /* Out of reach: the step is at the limit. */
    ctl.pid.alpha_max = 0.01;
    assert_int_equal(fes_tune_baseline(&p, &ctl, 50, &fit, NULL, NULL, &err), FES_OK);
    fes_assert_abs(fit.alpha_step, 0.01, 0);
    assert_true(fit.f_ss_n < 50);
    assert_int_equal(fes_tune_baseline(&p, &ctl, 0, &fit, NULL, NULL, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "operating force 0 N"));
    ctl.period_ms = 0;
    assert_int_equal(fes_tune_baseline(&p, &ctl, 50, &fit, NULL, NULL, &err), FES_EINVAL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(same_seed_same_gains_other_seed_other_gains),
        cmocka_unit_test(same_gains_whatever_the_threads),
        cmocka_unit_test(swarm_reaches_an_independently_found_optimum),
        cmocka_unit_test(paper_scenarios_beat_table1_and_the_baseline),
        cmocka_unit_test(effort_penalty_trades_error_for_amplitude),
        cmocka_unit_test(runs_carry_statistics_and_bound_flags),
        cmocka_unit_test(refinement_is_never_worse_than_its_starts),
        cmocka_unit_test(tuning_allocates_nothing_after_set),
        cmocka_unit_test(set_rejects_bad_problems),
        cmocka_unit_test(set_survives_allocation_failures),
        cmocka_unit_test(fopdt_fit_recovers_a_first_order_muscle),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
