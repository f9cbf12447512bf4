/*
 * test_identify.c - identification: the objective against a hand-computed
 * MSE, recovery of known parameters (noise-free to 1e-6, noisy within 3%),
 * the best least-squares fit checked against an independent minimiser (GSL
 * Nelder-Mead from the truth), joint fits, R0 free, the offset, bound
 * flags, reproducibility across seeds and thread counts, and errors.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include <gsl/gsl_multimin.h>

#include "fes/identify.h"
#include "fes/noise.h"
#include "fes/sim.h"
#include "fes_internal.h"
#include "test_util.h"

#define PROTOCOL "cft80:1000,rest:500,cft30:1000,rest:500"
#define NMAX 4001

static double T[NMAX], F[NMAX];

static fes_train *train_of(const char *spec)
{
    fes_train *tr = fes_train_alloc();
    assert_int_equal(fes_train_parse(tr, spec, NULL, NULL, NULL), FES_OK);
    return tr;
}

/* Synthetic recording of p on spec at 1 kHz with noise sigma (seeded). */
static size_t synth(const fes_params *p, const fes_train *tr, double sigma, unsigned seed,
                    double offset)
{
    size_t n = (size_t)tr->end_ms + 1;
    assert_true(n <= NMAX);
    for (size_t k = 0; k < n; k++)
        T[k] = (double)k;
    assert_int_equal(fes_sim_eval(p, tr, 0, T, n, F, NULL, NULL), FES_OK);
    fes_noise *nz = fes_noise_alloc(seed, sigma);
    for (size_t k = 0; k < n; k++)
        F[k] += fes_noise_draw(nz) + offset;
    fes_noise_free(nz);
    return n;
}

/* Fewer runs and iterations in the instrumented passes. */
static void quick_options(fes_fit_options *o)
{
    o->n_threads = 1; /* ctest runs tests side by side */
    double s = fes_test_scale();
    if (s < 1.0) {
        o->runs = 2;
        o->iters = 60;
    }
}

static fes_ident *problem(const fes_train *tr, size_t n)
{
    fes_ident *id = fes_ident_alloc();
    assert_non_null(id);
    fes_error err;
    if (fes_ident_add_record(id, "synthetic", tr, T, F, n, &err) != FES_OK)
        fail_msg("%s", err.msg);
    return id;
}

static void objective_is_the_mse(void **state)
{
    (void)state;
    fes_params truth;
    fes_params_preset("paper", &truth);
    fes_train *tr = train_of(PROTOCOL);
    size_t n = synth(&truth, tr, 2.0, 5, 0.0);
    fes_ident *id = problem(tr, n);
    fes_ident_ws *ws = fes_ident_ws_alloc(id);
    double x[4] = {2.0, 60.0, 90.0, 0.4}, G;
    fes_ident_cost(x, ws, &G);
    /* by hand: R0 tied to Km */
    fes_params p = truth;
    p.A = 2.0;
    p.tau1_ms = 60.0;
    p.tau2_ms = 90.0;
    p.Km = 0.4;
    p.R0 = 1.44;
    static double pred[NMAX];
    fes_sim_eval(&p, tr, 0, T, n, pred, NULL, NULL);
    double sse = 0;
    for (size_t k = 0; k < n; k++)
        sse += (pred[k] - F[k]) * (pred[k] - F[k]);
    fes_assert_rel(G, sse / (double)n, 1e-12);
    assert_int_equal(fes_ident_sample_count(id), n);
    fes_ident_ws_free(ws);
    fes_ident_free(id);
    fes_train_free(tr);
}

static void noise_free_paper_data_recover_table2(void **state)
{
    (void)state;
    fes_params truth;
    fes_params_preset("paper", &truth);
    fes_train *tr = train_of(PROTOCOL);
    size_t n = synth(&truth, tr, 0.0, 1, 0.0);
    fes_ident *id = problem(tr, n);
    fes_fit_options o;
    fes_fit_options_init(&o);
    quick_options(&o);
    fes_fit_result r;
    assert_int_equal(fes_fit(id, &o, &r, NULL), FES_OK);
    fes_assert_rel(r.params.A, truth.A, 1e-6);
    fes_assert_rel(r.params.tau1_ms, truth.tau1_ms, 1e-6);
    fes_assert_rel(r.params.tau2_ms, truth.tau2_ms, 1e-6);
    fes_assert_rel(r.params.Km, truth.Km, 1e-6);
    fes_assert_rel(r.params.R0, truth.R0, 1e-6);
    assert_true(r.G < 1e-10);
    for (size_t k = 0; k < r.nruns; k++)
        assert_true(r.runs[k].G <= r.runs[k].G_pso);
    fes_fit_result_release(&r);
    fes_ident_free(id);
    fes_train_free(tr);
}

/* Nelder-Mead on G from a start, to convergence: an independent minimiser. */
typedef struct nm_ctx {
    fes_ident_ws *ws;
} nm_ctx;

static double nm_f(const gsl_vector *v, void *vctx)
{
    nm_ctx *c = vctx;
    double x[4], g;
    for (size_t i = 0; i < 4; i++)
        x[i] = gsl_vector_get(v, i);
    if (x[0] <= 0 || x[1] <= 0 || x[2] < 0 || x[3] <= 0)
        return 1e300;
    fes_ident_cost(x, c->ws, &g);
    return isfinite(g) ? g : 1e300;
}

static double nelder_mead(fes_ident *id, const double *x0, double *xout)
{
    fes_ident_ws *ws = fes_ident_ws_alloc(id);
    nm_ctx c = {ws};
    gsl_multimin_function fn = {nm_f, 4, &c};
    gsl_vector *x = gsl_vector_alloc(4), *step = gsl_vector_alloc(4);
    for (size_t i = 0; i < 4; i++) {
        gsl_vector_set(x, i, x0[i]);
        gsl_vector_set(step, i, 0.05 * x0[i]);
    }
    gsl_multimin_fminimizer *m = gsl_multimin_fminimizer_alloc(gsl_multimin_fminimizer_nmsimplex2, 4);
    double best = 0;
    /* restarts make Nelder-Mead converge for real */
    for (int restart = 0; restart < 4; restart++) {
        gsl_multimin_fminimizer_set(m, &fn, x, step);
        for (int it = 0; it < 4000; it++) {
            if (gsl_multimin_fminimizer_iterate(m))
                break;
            if (gsl_multimin_test_size(gsl_multimin_fminimizer_size(m), 1e-12) == GSL_SUCCESS)
                break;
        }
        gsl_vector_memcpy(x, gsl_multimin_fminimizer_x(m));
        best = gsl_multimin_fminimizer_minimum(m);
        for (size_t i = 0; i < 4; i++)
            gsl_vector_set(step, i, 0.01 * gsl_vector_get(x, i));
    }
    for (size_t i = 0; i < 4; i++)
        xout[i] = gsl_vector_get(x, i);
    gsl_multimin_fminimizer_free(m);
    gsl_vector_free(x);
    gsl_vector_free(step);
    fes_ident_ws_free(ws);
    return best;
}

static void noisy_other_subject_within_3_percent_and_at_the_ls_optimum(void **state)
{
    (void)state;
    fes_params truth = {.A = 2.4, .tau1_ms = 45.0, .tau2_ms = 150.0, .Km = 0.25,
                        .tau_c_ms = 20.0};
    truth.R0 = truth.Km + 1.04;
    fes_train *tr = train_of("cft100:1000,rest:400,cft50:800,rest:300,cft25:600,rest:500");
    size_t n = synth(&truth, tr, 1.5, 77, 0.0);
    fes_ident *id = problem(tr, n);
    fes_fit_options o;
    fes_fit_options_init(&o);
    quick_options(&o);
    o.seed = 11;
    fes_fit_result r;
    assert_int_equal(fes_fit(id, &o, &r, NULL), FES_OK);
    double want[4] = {truth.A, truth.tau1_ms, truth.tau2_ms, truth.Km};
    for (size_t i = 0; i < 4; i++) {
        fes_assert_rel(r.x[i], want[i], 0.03);
        /* the truth lies within 4 standard errors */
        assert_true(fabs(r.x[i] - want[i]) < 4 * r.se[i]);
        assert_int_equal(r.flags[i], 0);
    }
    /* G matches an independent minimiser started at the truth */
    double xnm[4];
    double g_nm = nelder_mead(id, want, xnm);
    if (!(r.G <= g_nm * (1 + 1e-4)))
        fail_msg("G %.10g above Nelder-Mead's %.10g", r.G, g_nm);
    for (size_t i = 0; i < 4; i++)
        fes_assert_rel(r.x[i], xnm[i], 1e-3);
    /* the residual variance is the noise's */
    fes_assert_rel(r.G, 1.5 * 1.5, 0.1);
    /* correlations are symmetric with a unit diagonal */
    for (size_t i = 0; i < 4; i++)
        for (size_t j = 0; j < 4; j++) {
            if (i == j)
                fes_assert_abs(r.corr[i][j], 1.0, 0);
            else
                fes_assert_abs(r.corr[i][j], r.corr[j][i], 1e-12);
        }
    fes_fit_result_release(&r);
    fes_ident_free(id);
    fes_train_free(tr);
}

static void joint_fit_of_two_recordings_and_free_R0(void **state)
{
    (void)state;
    fes_params truth = {.A = 1.2, .tau1_ms = 80.0, .tau2_ms = 60.0, .Km = 0.35, .R0 = 2.1,
                        .tau_c_ms = 20.0};
    fes_train *t1 = train_of("cft80:1000,rest:500");
    fes_train *t2 = train_of("cft25:800,rest:400");
    fes_ident *id = fes_ident_alloc();
    size_t n1 = synth(&truth, t1, 0.0, 1, 0.0);
    assert_int_equal(fes_ident_add_record(id, "a", t1, T, F, n1, NULL), FES_OK);
    size_t n2 = synth(&truth, t2, 0.0, 1, 0.0);
    assert_int_equal(fes_ident_add_record(id, "b", t2, T, F, n2, NULL), FES_OK);
    assert_int_equal(fes_ident_record_count(id), 2);
    assert_int_equal(fes_ident_sample_count(id), n1 + n2);
    static const int five[] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM, FES_IP_R0};
    assert_int_equal(fes_ident_set_free(id, five, 5, NULL), FES_OK);
    fes_fit_options o;
    fes_fit_options_init(&o);
    quick_options(&o);
    fes_fit_result r;
    assert_int_equal(fes_fit(id, &o, &r, NULL), FES_OK);
    fes_assert_rel(r.params.A, truth.A, 1e-5);
    fes_assert_rel(r.params.R0, truth.R0, 1e-5);
    fes_assert_rel(r.params.tau2_ms, truth.tau2_ms, 1e-5);
    fes_fit_result_release(&r);
    fes_ident_free(id);
    fes_train_free(t1);
    fes_train_free(t2);
}

static void offset_is_identified(void **state)
{
    (void)state;
    fes_params truth;
    fes_params_preset("paper", &truth);
    fes_train *tr = train_of(PROTOCOL);
    size_t n = synth(&truth, tr, 0.0, 1, -3.25);
    fes_ident *id = problem(tr, n);
    static const int which[] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM, FES_IP_OFFSET};
    assert_int_equal(fes_ident_set_free(id, which, 5, NULL), FES_OK);
    fes_fit_options o;
    fes_fit_options_init(&o);
    quick_options(&o);
    fes_fit_result r;
    assert_int_equal(fes_fit(id, &o, &r, NULL), FES_OK);
    fes_assert_abs(r.offset_n, -3.25, 1e-6);
    fes_assert_rel(r.params.A, truth.A, 1e-6);
    fes_fit_result_release(&r);
    fes_ident_free(id);
    fes_train_free(tr);
}

static void a_parameter_on_a_bound_is_flagged(void **state)
{
    (void)state;
    fes_params truth;
    fes_params_preset("paper", &truth);
    fes_train *tr = train_of(PROTOCOL);
    size_t n = synth(&truth, tr, 1.0, 3, 0.0);
    fes_ident *id = problem(tr, n);
    fes_error err;
    assert_int_equal(fes_ident_set_bounds(id, FES_IP_A, 0.5, 1.2, &err), FES_OK);
    fes_fit_options o;
    fes_fit_options_init(&o);
    quick_options(&o);
    fes_fit_result r;
    assert_int_equal(fes_fit(id, &o, &r, NULL), FES_OK);
    assert_true(r.flags[0] & FES_FIT_AT_BOUND);
    fes_assert_abs(r.x[0], 1.2, 1e-5);
    fes_fit_result_release(&r);
    fes_ident_free(id);
    fes_train_free(tr);
}

static void paper_method_reports_runs_honestly(void **state)
{
    (void)state;
    fes_params truth;
    fes_params_preset("paper", &truth);
    fes_train *tr = train_of(PROTOCOL);
    size_t n = synth(&truth, tr, 2.0, 1, 0.0);
    fes_ident *id = problem(tr, n);
    fes_fit_options o;
    fes_fit_options_paper(&o);
    assert_int_equal(o.variant, FES_PSO_PAPER);
    assert_false(o.refine_lm);
    assert_true(o.runs == 10 && o.swarm == 10 && o.iters == 100);
    if (fes_test_scale() < 1.0) {
        /* the paper's 10,000 evaluations are minutes under valgrind */
        o.runs = 3;
        o.iters = 20;
    }
    fes_fit_result r;
    assert_int_equal(fes_fit(id, &o, &r, NULL), FES_OK);
    assert_int_equal(r.nruns, o.runs);
    assert_int_equal(r.evals, o.runs * o.swarm * o.iters);
    double mean_A = 0, best = INFINITY;
    for (size_t k = 0; k < r.nruns; k++) {
        fes_assert_abs(r.runs[k].G, r.runs[k].G_pso, 0);
        assert_int_equal(r.runs[k].evals, o.swarm * o.iters);
        mean_A += r.runs[k].x[0] / (double)o.runs;
        if (r.runs[k].G < best)
            best = r.runs[k].G;
    }
    fes_assert_rel(r.mean[0], mean_A, 1e-12);
    fes_assert_abs(r.G, best, 0);
    assert_true(isnan(r.se[0]));
    fes_fit_result_release(&r);
    fes_ident_free(id);
    fes_train_free(tr);
}

/* A noisy synthetic CFT50 recording of a preset, as a problem. */
static fes_ident *preset_problem(const char *preset, double sigma, unsigned seed, fes_train **tr)
{
    fes_params truth;
    fes_params_preset(preset, &truth);
    *tr = train_of("cft50:600,rest:300");
    return problem(*tr, synth(&truth, *tr, sigma, seed, 0.0));
}

static void same_seed_same_bits_any_thread_count(void **state)
{
    (void)state;
    fes_train *tr;
    fes_ident *id = preset_problem("ding2003", 3.0, 9, &tr);
    fes_fit_options o;
    fes_fit_options_init(&o);
    o.runs = 2;
    o.iters = 30;
    fes_fit_result a, b;
    o.n_threads = 1;
    assert_int_equal(fes_fit(id, &o, &a, NULL), FES_OK);
    /* Another seed, another search: the comparison below can fail. */
    o.seed = 2;
    assert_int_equal(fes_fit(id, &o, &b, NULL), FES_OK);
    assert_true(memcmp(&a.runs[0].G_pso, &b.runs[0].G_pso, sizeof a.G) != 0);
    fes_fit_result_release(&b);
    o.seed = 1;
    /* Free before a skip: a skipped test must not leak. */
    if (fes_test_threads() < 2) {
        fes_fit_result_release(&a);
        fes_ident_free(id);
        fes_train_free(tr);
    }
    fes_skip_unless_threads(2);
    o.n_threads = 2;
    assert_int_equal(fes_fit(id, &o, &b, NULL), FES_OK);
    assert_memory_equal(a.x, b.x, sizeof a.x);
    assert_memory_equal(&a.G, &b.G, sizeof a.G);
    fes_fit_result_release(&a);
    fes_fit_result_release(&b);
    fes_ident_free(id);
    fes_train_free(tr);
}

/* With LM, the runs stop at the first prefix in which `agree` runs reach
 * its best point, whatever the number of threads, and the runs kept are
 * those a fit without the stop runs first; the paper's method (no LM)
 * always runs them all. */
static void runs_stop_once_they_agree(void **state)
{
    (void)state;
    fes_train *tr;
    fes_ident *id = preset_problem("paper", 2.0, 4, &tr);
    fes_fit_options o;
    fes_fit_options_init(&o);
    assert_int_equal(o.agree, FES_FIT_AGREE_DEFAULT);
    o.runs = 5;
    o.iters = 40;
    fes_fit_result a, b, all;
    o.n_threads = 1;
    assert_int_equal(fes_fit(id, &o, &a, NULL), FES_OK);
    o.n_threads = 2;
    assert_int_equal(fes_fit(id, &o, &b, NULL), FES_OK);
    assert_int_equal(a.stop, FES_FIT_STOP_AGREE);
    assert_string_equal(fes_fit_stop_name(a.stop), "agree");
    assert_true(a.nruns >= o.agree && a.nruns < o.runs);
    assert_int_equal(a.nruns, b.nruns);
    assert_memory_equal(a.x, b.x, sizeof a.x);
    assert_memory_equal(&a.G, &b.G, sizeof a.G);
    o.agree = 0;
    assert_int_equal(fes_fit(id, &o, &all, NULL), FES_OK);
    assert_int_equal(all.stop, FES_FIT_STOP_ALL);
    assert_string_equal(fes_fit_stop_name(all.stop), "all");
    assert_int_equal(all.nruns, o.runs);
    for (size_t r = 0; r < a.nruns; r++)
        assert_memory_equal(&a.runs[r].G, &all.runs[r].G, sizeof a.G);
    fes_fit_result_release(&a);
    fes_fit_result_release(&b);
    fes_fit_result_release(&all);
    /* the paper's method: every run, even when asked to stop */
    fes_fit_options_paper(&o);
    assert_int_equal(o.agree, 0);
    o.agree = 2;
    o.runs = 3;
    o.iters = 20;
    o.n_threads = 1;
    assert_int_equal(fes_fit(id, &o, &a, NULL), FES_OK);
    assert_int_equal(a.nruns, 3);
    assert_int_equal(a.stop, FES_FIT_STOP_ALL);
    fes_fit_result_release(&a);
    fes_ident_free(id);
    fes_train_free(tr);
}

static void bad_problems_are_rejected(void **state)
{
    (void)state;
    fes_ident *id = fes_ident_alloc();
    fes_error err;
    fes_fit_options o;
    fes_fit_options_init(&o);
    fes_fit_result r;
    assert_int_equal(fes_fit(id, &o, &r, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "no recording"));
    fes_fit_result_release(&r);
    assert_int_equal(fes_ident_set_bounds(id, FES_IP_A, 2, 1, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "lower < upper"));
    assert_int_equal(fes_ident_set_bounds(id, FES_IP_TAU1, -5, 10, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "> 0"));
    assert_int_equal(fes_ident_set_bounds(id, FES_IP_TAU2, -1, 10, &err), FES_EINVAL);
    assert_int_equal(fes_ident_set_bounds(id, FES_IP_R0, 0.5, 2, &err), FES_EINVAL); /* not free */
    assert_non_null(strstr(err.msg, "not a free"));
    assert_int_equal(fes_ident_set_bounds(id, FES_IP_A, 0, FES_INF, &err), FES_EINVAL);
    static const int fat[] = {FES_IP_A, FES_IP_ALPHA_A};
    assert_int_equal(fes_ident_set_free(id, fat, 2, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "fatigue"));
    static const int dup[] = {FES_IP_A, FES_IP_A};
    assert_int_equal(fes_ident_set_free(id, dup, 2, &err), FES_EINVAL);
    double t[3] = {0, 1, 1}, f[3] = {0, 1, 2};
    fes_train *tr = train_of("cft30:100");
    assert_int_equal(fes_ident_add_record(id, "x", tr, t, f, 3, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "increase"));
    f[1] = FES_NAN;
    t[2] = 2;
    assert_int_equal(fes_ident_add_record(id, "x", tr, t, f, 3, &err), FES_EINVAL);
    assert_int_equal(fes_ident_add_record(id, "x", tr, t, f, 1, &err), FES_EINVAL);
    /* 3 samples cannot determine 4 parameters */
    f[1] = 1;
    assert_int_equal(fes_ident_add_record(id, "x", tr, t, f, 3, &err), FES_OK);
    assert_int_equal(fes_fit(id, &o, &r, &err), FES_EINVAL);
    fes_fit_result_release(&r);
    assert_int_equal(fes_iparam_index("tau_fat_ms"), FES_IP_TAU_FAT);
    assert_int_equal(fes_iparam_index("offset"), FES_IP_OFFSET);
    assert_int_equal(fes_iparam_index("bogus"), -1);
    fes_train_free(tr);
    fes_ident_free(id);
    fes_ident_free(NULL);
    fes_fit_result_release(NULL);
}

static void scores(void **state)
{
    (void)state;
    double d[4] = {1, 2, 3, 10}, m[4] = {1, 2, 4, 8};
    fes_fit_score s;
    fes_fit_score_compute(d, m, 4, &s);
    fes_assert_rel(s.mse, 5.0 / 4.0, 1e-15);
    fes_assert_rel(s.rmse, sqrt(1.25), 1e-15);
    /* SST about the mean 4: 9 + 4 + 1 + 36 = 50 */
    fes_assert_rel(s.r2, 1.0 - 5.0 / 50.0, 1e-15);
    fes_assert_abs(s.peak_err, -2.0, 0);
    fes_assert_rel(s.peak_err_pct, -20.0, 1e-15);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(objective_is_the_mse),
        cmocka_unit_test(noise_free_paper_data_recover_table2),
        cmocka_unit_test(noisy_other_subject_within_3_percent_and_at_the_ls_optimum),
        cmocka_unit_test(joint_fit_of_two_recordings_and_free_R0),
        cmocka_unit_test(offset_is_identified),
        cmocka_unit_test(a_parameter_on_a_bound_is_flagged),
        cmocka_unit_test(paper_method_reports_runs_honestly),
        cmocka_unit_test(same_seed_same_bits_any_thread_count),
        cmocka_unit_test(runs_stop_once_they_agree),
        cmocka_unit_test(bad_problems_are_rejected),
        cmocka_unit_test(scores),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
