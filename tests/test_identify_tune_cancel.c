/*
 * test_identify_tune_cancel.c - the cancel flag of fes_fit, fes_tune_run
 * and fes_pso_run: set before the call, it returns FES_ECANCELED at once;
 * set from another thread while a long fit (plain or staged) or tuning
 * runs, the call returns within 200 ms of it; fes_fit_cv passes it on; never set, the results are bit for bit
 * those of a call without a flag.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L /* clock_gettime, nanosleep */
#include <math.h>
#include <pthread.h>
#include <string.h>
#include <time.h>

#include "fes/identify.h"
#include "fes/noise.h"
#include "fes/pso.h"
#include "fes/sim.h"
#include "fes/tune.h"
#include "fes_internal.h"
#include "test_util.h"

#define NMAX 1001

static double T[NMAX], F[NMAX];

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The most a call may take after its flag is set [s]: 200 ms, more under
 * the sanitizers and valgrind (FES_TEST_SCALE < 1 there). */
static double latency_max_s(void) { return 0.2 / fmin(1.0, fes_test_scale()); }

/* A noisy Ding 2003 recording of 900 ms at 1 kHz; *tr owned by the caller. */
static fes_ident *fit_problem(fes_train **tr)
{
    fes_params p;
    assert_int_equal(fes_params_preset("ding2003", &p), FES_OK);
    *tr = fes_train_alloc();
    assert_int_equal(fes_train_parse(*tr, "cft50:600,rest:300", NULL, NULL, NULL), FES_OK);
    size_t n = (size_t)(*tr)->end_ms + 1;
    for (size_t k = 0; k < n; k++)
        T[k] = (double)k;
    assert_int_equal(fes_sim_eval(&p, *tr, 0, T, n, F, NULL, NULL), FES_OK);
    fes_noise *nz = fes_noise_alloc(9, 3.0);
    for (size_t k = 0; k < n; k++)
        F[k] += fes_noise_draw(nz);
    fes_noise_free(nz);
    fes_ident *id = fes_ident_alloc();
    assert_non_null(id);
    assert_int_equal(fes_ident_add_record(id, "synthetic", *tr, T, F, n, NULL), FES_OK);
    return id;
}

typedef struct tune_problem {
    fes_params p;
    fes_ref *refs[2];
    fes_control_options ctl;
} tune_problem;

static fes_tune *tuner(tune_problem *pb, const fes_tune_options *o)
{
    const char *specs[] = {"80@300", "120@300"};
    memset(pb, 0, sizeof *pb);
    assert_int_equal(fes_params_preset("paper", &pb->p), FES_OK);
    for (size_t i = 0; i < 2; i++) {
        pb->refs[i] = fes_ref_alloc();
        assert_int_equal(fes_ref_parse(pb->refs[i], specs[i], NULL, NULL, NULL), FES_OK);
    }
    fes_control_options_init(&pb->ctl);
    fes_tune *t = fes_tune_alloc();
    assert_non_null(t);
    fes_error err;
    if (fes_tune_set(t, &pb->p, (const fes_ref *const *)pb->refs, 2, &pb->ctl, o, &err) < 0)
        fail_msg("tune_set: %s", err.msg);
    return t;
}

static void tune_problem_free(tune_problem *pb, fes_tune *t)
{
    fes_tune_free(t);
    for (size_t i = 0; i < 2; i++)
        fes_ref_free(pb->refs[i]);
}

/* A thread that sets *flag after delay_s and records when. */
typedef struct setter {
    fes_cancel *flag;
    double delay_s, set_at_s;
    pthread_t th;
} setter;

static void *set_later(void *v)
{
    setter *s = v;
    struct timespec d = {0, (long)(s->delay_s * 1e9)};
    nanosleep(&d, NULL);
    s->set_at_s = now_s();
    atomic_store(s->flag, 1);
    return NULL;
}

static void setter_start(setter *s, fes_cancel *flag, double delay_s)
{
    s->flag = flag;
    s->delay_s = delay_s;
    s->set_at_s = 0;
    assert_int_equal(pthread_create(&s->th, NULL, set_later, s), 0);
}

/* Joins s; the seconds between the flag and t_end. */
static double setter_latency(setter *s, double t_end)
{
    assert_int_equal(pthread_join(s->th, NULL), 0);
    assert_true(s->set_at_s > 0);
    return t_end - s->set_at_s;
}

static int cost_sphere(const double *x, void *ctx, double *f)
{
    (void)ctx;
    *f = x[0] * x[0] + x[1] * x[1];
    return 0;
}

static void a_flag_set_before_the_call_cancels_at_once(void **state)
{
    (void)state;
    fes_cancel flag = 1;
    /* PSO */
    fes_pso *p = fes_pso_alloc(5, 2);
    assert_non_null(p);
    fes_pso_options po;
    fes_pso_options_init(&po);
    po.cancel = &flag;
    double lb[2] = {-1, -1}, ub[2] = {1, 1};
    assert_int_equal(fes_pso_set(p, cost_sphere, NULL, lb, ub, &po), FES_OK);
    assert_int_equal(fes_pso_run(p), FES_ECANCELED);
    assert_int_equal(fes_pso_get_evals(p), 0);
    assert_int_equal(fes_pso_iterate(p), FES_ECANCELED); /* it stays canceled */
    fes_pso_free(p);
    /* fit */
    fes_train *tr;
    fes_ident *id = fit_problem(&tr);
    fes_fit_options o;
    fes_fit_options_init(&o);
    o.n_threads = 1;
    o.cancel = &flag;
    fes_fit_result res;
    fes_error err;
    fes_error_clear(&err);
    double t0 = now_s();
    assert_int_equal(fes_fit(id, &o, &res, &err), FES_ECANCELED);
    assert_true(now_s() - t0 < latency_max_s());
    assert_string_equal(err.msg, "the fit was canceled");
    assert_string_equal(fes_strerror(FES_ECANCELED), "canceled by the caller");
    fes_fit_result_release(&res);
    fes_ident_free(id);
    fes_train_free(tr);
    /* tuning */
    fes_tune_options to;
    fes_tune_options_init(&to);
    to.pso.n_threads = 1;
    to.pso.cancel = &flag;
    tune_problem pb;
    fes_tune *t = tuner(&pb, &to);
    fes_tune_result tr2;
    t0 = now_s();
    assert_int_equal(fes_tune_run(t, &tr2), FES_ECANCELED);
    assert_true(now_s() - t0 < latency_max_s());
    tune_problem_free(&pb, t);
}

static void a_flag_set_during_a_long_fit_stops_it_promptly(void **state)
{
    (void)state;
    fes_train *tr;
    fes_ident *id = fit_problem(&tr);
    fes_fit_options o;
    fes_fit_options_init(&o);
    o.n_threads = 2;
    o.runs = 50; /* minutes of work: only the flag ends it within the test */
    o.iters = 1000;
    o.stall = 0;
    o.agree = 0;
    fes_cancel flag = 0;
    o.cancel = &flag;
    setter s;
    setter_start(&s, &flag, 0.05);
    fes_fit_result res;
    int rc = fes_fit(id, &o, &res, NULL);
    double lat = setter_latency(&s, now_s());
    assert_int_equal(rc, FES_ECANCELED);
    printf("# fit returned %.1f ms after the flag\n", 1e3 * lat);
    assert_true(lat < latency_max_s());
    fes_fit_result_release(&res);
    fes_ident_free(id);
    fes_train_free(tr);
}

static void a_flag_set_during_a_long_tuning_stops_it_promptly(void **state)
{
    (void)state;
    fes_tune_options o;
    fes_tune_options_init(&o);
    o.pso.n_threads = 1;
    o.runs = 100; /* 100 x 1000 closed-loop evaluations: minutes */
    fes_cancel flag = 0;
    o.pso.cancel = &flag;
    tune_problem pb;
    fes_tune *t = tuner(&pb, &o);
    setter s;
    setter_start(&s, &flag, 0.05);
    fes_tune_result r;
    int rc = fes_tune_run(t, &r);
    double lat = setter_latency(&s, now_s());
    assert_int_equal(rc, FES_ECANCELED);
    printf("# tuning returned %.1f ms after the flag\n", 1e3 * lat);
    assert_true(lat < latency_max_s());
    tune_problem_free(&pb, t);
}

/* fes_fit of id with o, without a flag and with one never set: the same
 * bits (staged: whether it is a staged fit). */
static void fits_alike_with_a_flag_never_set(fes_ident *id, fes_fit_options *o, int staged)
{
    fes_cancel flag = 0;
    fes_fit_result a, b;
    o->cancel = NULL;
    assert_int_equal(fes_fit(id, o, &a, NULL), FES_OK);
    o->cancel = &flag;
    assert_int_equal(fes_fit(id, o, &b, NULL), FES_OK);
    assert_int_equal(a.staged, staged);
    assert_int_equal(a.nruns, b.nruns);
    assert_memory_equal(a.x, b.x, sizeof a.x);
    assert_memory_equal(&a.G, &b.G, sizeof a.G);
    assert_memory_equal(a.se, b.se, sizeof a.se);
    assert_memory_equal(a.runs, b.runs, a.nruns * sizeof *a.runs);
    fes_fit_result_release(&a);
    fes_fit_result_release(&b);
}

/* The staged fatigue fit's two stages and cross-validation's folds hear
 * the flag too: set before, and set while stage 1 runs. */
static void staged_fits_and_cross_validation_are_canceled(void **state)
{
    (void)state;
    fes_train *tr;
    fes_ident *id = fit_problem(&tr);
    fes_params p;
    assert_int_equal(fes_params_preset("ding2003-fatigue", &p), FES_OK);
    assert_int_equal(fes_ident_set_model(id, &p, NULL), FES_OK);
    const int which[] = {FES_IP_A, FES_IP_TAU1, FES_IP_ALPHA_A};
    assert_int_equal(fes_ident_set_free(id, which, 3, NULL), FES_OK);
    fes_fit_options o;
    fes_fit_options_init(&o);
    o.n_threads = 1;
    fes_cancel flag = 1;
    o.cancel = &flag;
    fes_fit_result res;
    assert_int_equal(fes_fit(id, &o, &res, NULL), FES_ECANCELED);
    assert_int_equal(res.staged, 1);
    fes_fit_result_release(&res);

    atomic_store(&flag, 0);
    o.runs = 50;
    o.iters = 1000;
    o.stall = 0;
    o.agree = 0;
    setter s;
    setter_start(&s, &flag, 0.05);
    int rc = fes_fit(id, &o, &res, NULL);
    double lat = setter_latency(&s, now_s());
    assert_int_equal(rc, FES_ECANCELED);
    assert_true(lat < latency_max_s());
    fes_fit_result_release(&res);

    /* two recordings, two folds */
    assert_int_equal(fes_ident_add_record(id, "again", tr, T, F, (size_t)tr->end_ms + 1, NULL),
                     FES_OK);
    fes_cv_result cv;
    fes_error err;
    fes_error_clear(&err);
    assert_int_equal(fes_fit_cv(id, 2, &o, &cv, &err), FES_ECANCELED);
    assert_string_equal(err.msg, "fold 1: the fit was canceled");
    fes_cv_result_release(&cv);

    /* never set: the staged fit's bits are those without a flag */
    o.runs = 2;
    o.iters = 20;
    fits_alike_with_a_flag_never_set(id, &o, 1);
    fes_ident_free(id);
    fes_train_free(tr);
}

static void a_flag_never_set_changes_no_bit(void **state)
{
    (void)state;
    fes_cancel flag = 0;
    fes_train *tr;
    fes_ident *id = fit_problem(&tr);
    fes_fit_options o;
    fes_fit_options_init(&o);
    o.n_threads = 1;
    o.runs = 3;
    o.iters = 30;
    o.agree = 0;
    fits_alike_with_a_flag_never_set(id, &o, 0);
    fes_ident_free(id);
    fes_train_free(tr);

    fes_tune_options to;
    fes_tune_options_init(&to);
    to.swarm = 6;
    to.pso.max_iter = 8;
    to.pso.n_threads = 1;
    to.refine_evals = 120; /* the grid and the descents too */
    tune_problem pa, pc;
    fes_tune *ta = tuner(&pa, &to);
    to.pso.cancel = &flag;
    fes_tune *tc = tuner(&pc, &to);
    fes_tune_result ra, rc;
    assert_int_equal(fes_tune_run(ta, &ra), FES_OK);
    assert_int_equal(fes_tune_run(tc, &rc), FES_OK);
    assert_memory_equal(&ra.best, &rc.best, sizeof ra.best);
    assert_memory_equal(&ra.score, &rc.score, sizeof ra.score);
    assert_int_equal(ra.evals, rc.evals);
    assert_int_equal(ra.refine_from, rc.refine_from);
    tune_problem_free(&pa, ta);
    tune_problem_free(&pc, tc);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(a_flag_set_before_the_call_cancels_at_once),
        cmocka_unit_test(a_flag_set_during_a_long_fit_stops_it_promptly),
        cmocka_unit_test(a_flag_set_during_a_long_tuning_stops_it_promptly),
        cmocka_unit_test(staged_fits_and_cross_validation_are_canceled),
        cmocka_unit_test(a_flag_never_set_changes_no_bit),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
