/*
 * test_faults.c - fault injection along every public entry point that
 * allocates (after SQLite's faultsim; see docs/hardening.md).
 *
 * For each entry point: fail its k-th allocation through fes_malloc, for
 * k = 1, 2, ... until a call reaches no injected failure, and require
 *  - a clean error: FES_ENOMEM (with err->code FES_ENOMEM where there is an
 *    fes_error), or NULL from an allocator;
 *  - everything the call took given back: fes_alloc_live() returns to its
 *    value before the call once the caller has freed its own objects;
 *  - an object left usable: the same call made again without injection
 *    succeeds (so a failure leaves no half-built state behind);
 *  - no crash, and no invalid access (this test also runs under ASan and
 *    valgrind).
 * jansson allocates through the same hook (fes_io_init), so the JSON
 * readers and writers are covered too. GSL allocates with its own malloc
 * (gsl_rng in fes_pso_alloc and fes_noise_alloc, the LM workspace and
 * matrices in fes_fit): those calls cannot be made to fail here, and are
 * covered for leaks by ASan and valgrind only. The OpenMP runtime's thread
 * pool is likewise outside the hook (every fit and tuning here runs on one
 * thread, so the k-th allocation is the same one on every run).
 *
 * The free functions must accept NULL; so must the release functions.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "fes/control.h"
#include "fes/identify.h"
#include "fes/io.h"
#include "fes/noise.h"
#include "fes/pso.h"
#include "fes/sim.h"
#include "fes/train.h"
#include "fes/tune.h"
#include "fes_internal.h"
#include "test_util.h"

/* ---- train ---- */

typedef struct train_ctx {
    fes_train *tr, *src;
    const char *spec;
    fes_error err;
} train_ctx;

static void train_free_all(void *v)
{
    train_ctx *c = v;
    fes_train_free(c->tr);
    fes_train_free(c->src);
    c->tr = c->src = NULL;
}

static int call_train_alloc(void *v)
{
    train_ctx *c = v;
    c->tr = fes_train_alloc();
    return c->tr ? FES_OK : FES_ENOMEM;
}

static void setup_empty_train(void *v)
{
    train_ctx *c = v;
    c->tr = fes_train_alloc();
    assert_non_null(c->tr);
}

static int call_train_builders(void *v)
{
    train_ctx *c = v;
    int rc = fes_train_add_cft(c->tr, 0.7, 900, &c->err);
    if (rc >= 0)
        rc = fes_train_add_rest(c->tr, 10, &c->err);
    if (rc >= 0)
        rc = fes_train_add_vft(c->tr, 2.5, 400, &c->err);
    if (rc >= 0)
        rc = fes_train_add_dft(c->tr, 7.5, 600, &c->err);
    rc = fes_nomem(rc, &c->err);
    if (rc == FES_ENOMEM) {
        /* a failed builder leaves a valid train: it can still grow */
        fes_alloc_fail_at(0);
        assert_true(c->tr->n <= c->tr->cap);
        assert_int_equal(fes_train_add_cft(c->tr, 1, 50, NULL), FES_OK);
    }
    return rc;
}

static int call_train_add_pulse(void *v)
{
    train_ctx *c = v;
    /* a current on pulse 70: the current array appears after the first grow */
    for (size_t i = 0; i < 200; i++) {
        double cur = i >= 70 ? 20.0 + 0.125 * (double)i : FES_NAN;
        int rc = fes_train_add_pulse(c->tr, 2.5 * (double)i, 0.875, cur, &c->err);
        if (rc < 0)
            return fes_nomem(rc, &c->err);
    }
    return FES_OK;
}

static void setup_src_train(void *v)
{
    train_ctx *c = v;
    setup_empty_train(v);
    c->src = fes_train_alloc();
    assert_non_null(c->src);
    for (size_t i = 0; i < 300; i++)
        assert_int_equal(fes_train_add_pulse(c->src, 1000.0 + 3.0 * (double)i, 1.0,
                                             i % 2 ? 30.0 : FES_NAN, NULL),
                         FES_OK);
}

static int call_train_append(void *v)
{
    train_ctx *c = v;
    return fes_nomem(fes_train_append(c->tr, c->src, &c->err), &c->err);
}

static int call_train_from_spec(void *v)
{
    train_ctx *c = v;
    int rc = fes_nomem(fes_train_from_spec(c->tr, c->spec, "--train", &c->err), &c->err);
    if (rc < 0)
        assert_int_equal(c->tr->n, 0); /* a failed parse clears the train */
    return rc;
}

static void train_entry_points(void **state)
{
    (void)state;
    train_ctx c;
    memset(&c, 0, sizeof c);
    const fes_fault_case alloc = {"fes_train_alloc", fes_fault_nothing, call_train_alloc, train_free_all};
    fes_inject(&alloc, &c);
    const fes_fault_case build = {"fes_train_add_cft/rest/vft/dft", setup_empty_train,
                              call_train_builders, train_free_all};
    fes_inject(&build, &c);
    const fes_fault_case pulse = {"fes_train_add_pulse", setup_empty_train, call_train_add_pulse,
                              train_free_all};
    fes_inject(&pulse, &c);
    const fes_fault_case append = {"fes_train_append", setup_src_train, call_train_append,
                               train_free_all};
    fes_inject(&append, &c);
    char pulses[8192] = "t_ms,alpha\n";
    for (int i = 0; i < 300; i++) {
        size_t u = strlen(pulses);
        snprintf(pulses + u, sizeof pulses - u, "%d,%.3f\n", 2000 + 7 * i, 0.5 + 0.001 * i);
    }
    static char spec[4200];
    snprintf(spec, sizeof spec, "cft30:1000,rest:500,file:%s,rest:50,cft2:400",
             fes_scratch_keep("pulses.csv", pulses));
    c.spec = spec;
    const fes_fault_case parse = {"fes_train_parse / fes_train_from_spec", setup_empty_train,
                              call_train_from_spec, train_free_all};
    fes_inject(&parse, &c);
}

/* ---- references ---- */

typedef struct ref_ctx {
    fes_ref *ref;
    const char *spec;
    fes_error err;
} ref_ctx;

static void ref_free_all(void *v)
{
    ref_ctx *c = v;
    fes_ref_free(c->ref);
    c->ref = NULL;
}

static int call_ref_alloc(void *v)
{
    ref_ctx *c = v;
    c->ref = fes_ref_alloc();
    return c->ref ? FES_OK : FES_ENOMEM;
}

static void setup_ref(void *v)
{
    ref_ctx *c = v;
    c->ref = fes_ref_alloc();
    assert_non_null(c->ref);
}

static int call_ref_builders(void *v)
{
    ref_ctx *c = v;
    for (int i = 0; i < 60; i++) {
        int rc = fes_ref_add_hold(c->ref, 10.0 + (double)(i % 5), 12.5, &c->err);
        if (rc < 0)
            return fes_nomem(rc, &c->err);
    }
    for (int i = 0; i < 60; i++) {
        int rc = fes_ref_add_knot(c->ref, 750.0 + 3.0 * (double)i, 20.0 + (double)i, &c->err);
        if (rc < 0)
            return fes_nomem(rc, &c->err);
    }
    return FES_OK;
}

static int call_ref_from_spec(void *v)
{
    ref_ctx *c = v;
    int rc = fes_nomem(fes_ref_from_spec(c->ref, c->spec, "--ref", &c->err), &c->err);
    if (rc < 0)
        assert_int_equal(c->ref->n, 0); /* a failed parse clears the reference */
    return rc;
}

static void reference_entry_points(void **state)
{
    (void)state;
    ref_ctx c;
    memset(&c, 0, sizeof c);
    const fes_fault_case alloc = {"fes_ref_alloc", fes_fault_nothing, call_ref_alloc, ref_free_all};
    fes_inject(&alloc, &c);
    const fes_fault_case build = {"fes_ref_add_hold/add_knot", setup_ref, call_ref_builders,
                              ref_free_all};
    fes_inject(&build, &c);
    static char stairs[2048];
    stairs[0] = '\0';
    for (int i = 0; i < 40; i++) {
        size_t u = strlen(stairs);
        snprintf(stairs + u, sizeof stairs - u, "%s%d@%d", i ? "," : "", 50 + 3 * i, 25 + i);
    }
    c.spec = stairs;
    const fes_fault_case parse = {"fes_ref_parse (staircase)", setup_ref, call_ref_from_spec,
                              ref_free_all};
    fes_inject(&parse, &c);
    static char file_spec[4200];
    snprintf(file_spec, sizeof file_spec, "file:%s",
             fes_scratch_keep("r.csv", "t_ms,ref_n\n0,10\n100,40\n100,60\n300,60\n500,20\n"));
    c.spec = file_spec;
    const fes_fault_case parse_file = {"fes_ref_parse / fes_ref_from_spec (file)", setup_ref,
                                   call_ref_from_spec, ref_free_all};
    fes_inject(&parse_file, &c);
}

/* ---- sim and noise ---- */

typedef struct noise_ctx {
    fes_noise *n;
} noise_ctx;

static int call_noise_alloc(void *v)
{
    noise_ctx *c = v;
    c->n = fes_noise_alloc(7, 2.5);
    return c->n ? FES_OK : FES_ENOMEM;
}

static void noise_free_all(void *v)
{
    noise_ctx *c = v;
    fes_noise_free(c->n);
    c->n = NULL;
}

static void sim_and_noise(void **state)
{
    (void)state;
    /* fes_run_init and fes_sim_eval take no memory at all */
    fes_params p;
    fes_params_preset("ding2003-fatigue", &p);
    fes_train *tr = fes_train_alloc();
    assert_int_equal(fes_train_parse(tr, "cft20:2000,rest:500", NULL, NULL, NULL), FES_OK);
    double t[64], f[64];
    for (int i = 0; i < 64; i++)
        t[i] = 40.0 * i;
    fes_alloc_reset();
    fes_run run;
    assert_int_equal(fes_run_init(&run, &p, tr, 0, 1, FES_NAN, NULL), FES_OK);
    fes_sample s;
    while (fes_run_next(&run, &s) == FES_CONTINUE) {
    }
    assert_int_equal(fes_sim_eval(&p, tr, 0, t, 64, f, NULL, NULL), FES_OK);
    assert_int_equal(fes_alloc_count(), 0);
    fes_train_free(tr);
    noise_ctx c = {NULL};
    const fes_fault_case alloc = {"fes_noise_alloc (gsl_rng: not hooked)", fes_fault_nothing,
                              call_noise_alloc, noise_free_all};
    fes_inject(&alloc, &c);
}

/* ---- pso ---- */

static int sphere(const double *x, void *ctx, double *f)
{
    (void)ctx;
    *f = x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
    return 0;
}

typedef struct pso_ctx {
    fes_pso *pso;
    void *ctxs[4];
} pso_ctx;

static void pso_free_all(void *v)
{
    pso_ctx *c = v;
    fes_pso_free(c->pso);
    c->pso = NULL;
}

static int call_pso_alloc(void *v)
{
    pso_ctx *c = v;
    c->pso = fes_pso_alloc(12, 3);
    return c->pso ? FES_OK : FES_ENOMEM;
}

static void setup_pso(void *v)
{
    pso_ctx *c = v;
    static const double lb[3] = {-1, -2, -3}, ub[3] = {1, 2, 3};
    c->pso = fes_pso_alloc(12, 3);
    assert_non_null(c->pso);
    assert_int_equal(fes_pso_set(c->pso, sphere, NULL, lb, ub, NULL), FES_OK);
}

static int call_thread_contexts(void *v)
{
    pso_ctx *c = v;
    int rc = fes_pso_set_thread_contexts(c->pso, c->ctxs, 4);
    if (rc == FES_OK)
        rc = fes_pso_set_thread_contexts(c->pso, c->ctxs, 2); /* replaced */
    if (rc == FES_ENOMEM) {
        /* the previous contexts are kept: the swarm still runs */
        fes_alloc_fail_at(0);
        assert_int_equal(fes_pso_run(c->pso), FES_MAXITER);
    }
    return rc;
}

static void pso_entry_points(void **state)
{
    (void)state;
    pso_ctx c;
    memset(&c, 0, sizeof c);
    const fes_fault_case alloc = {"fes_pso_alloc (gsl_rng: not hooked)", fes_fault_nothing, call_pso_alloc,
                              pso_free_all};
    fes_inject(&alloc, &c);
    const fes_fault_case th = {"fes_pso_set_thread_contexts", setup_pso, call_thread_contexts,
                           pso_free_all};
    fes_inject(&th, &c);
    /* fes_pso_set, reset, iterate and run take no memory */
    setup_pso(&c);
    static const double lb[3] = {-1, -2, -3}, ub[3] = {1, 2, 3};
    fes_alloc_reset();
    assert_int_equal(fes_pso_set(c.pso, sphere, NULL, lb, ub, NULL), FES_OK);
    assert_int_equal(fes_pso_reset(c.pso, 3), FES_OK);
    assert_int_equal(fes_pso_run(c.pso), FES_MAXITER);
    assert_int_equal(fes_alloc_count(), 0);
    pso_free_all(&c);
}

/* ---- identify ---- */

typedef struct ident_ctx {
    fes_train *tr;
    double t[300], f[300];
    size_t n;
    fes_ident *id;
    fes_ident_ws *ws;
    fes_fit_result res;
    fes_error err;
} ident_ctx;

static void ident_free_all(void *v)
{
    ident_ctx *c = v;
    fes_ident_ws_free(c->ws);
    fes_ident_free(c->id);
    fes_fit_result_release(&c->res);
    c->ws = NULL;
    c->id = NULL;
}

static int call_ident_alloc(void *v)
{
    ident_ctx *c = v;
    c->id = fes_ident_alloc();
    return c->id ? FES_OK : FES_ENOMEM;
}

static void setup_ident(void *v)
{
    ident_ctx *c = v;
    c->id = fes_ident_alloc();
    assert_non_null(c->id);
}

static int call_add_record(void *v)
{
    ident_ctx *c = v;
    for (int r = 0; r < 9; r++) {
        int rc = fes_ident_add_record(c->id, "rec.csv", c->tr, c->t, c->f, c->n, &c->err);
        if (rc < 0) {
            fes_nomem(rc, &c->err);
            /* the recordings before are kept */
            assert_int_equal(fes_ident_record_count(c->id), (size_t)r);
            return rc;
        }
    }
    return FES_OK;
}

static void setup_ident_records(void *v)
{
    ident_ctx *c = v;
    setup_ident(v);
    assert_int_equal(fes_ident_add_record(c->id, "rec.csv", c->tr, c->t, c->f, c->n, NULL),
                     FES_OK);
    assert_int_equal(fes_ident_add_record(c->id, "rec2.csv", c->tr, c->t, c->f, c->n / 2, NULL),
                     FES_OK);
}

static int call_ws_alloc(void *v)
{
    ident_ctx *c = v;
    c->ws = fes_ident_ws_alloc(c->id);
    return c->ws ? FES_OK : FES_ENOMEM;
}

static int call_fit(void *v)
{
    ident_ctx *c = v;
    fes_fit_options o;
    fes_fit_options_init(&o);
    o.swarm = 4;
    o.iters = 3;
    o.runs = 2;
    o.lm_max_iter = 3;
    o.n_threads = 1;
    int rc = fes_fit(c->id, &o, &c->res, &c->err);
    return fes_nomem(rc, &c->err);
}

static void identify_entry_points(void **state)
{
    (void)state;
    ident_ctx c;
    memset(&c, 0, sizeof c);
    c.tr = fes_train_alloc();
    assert_int_equal(fes_train_parse(c.tr, "cft30:200,rest:100", NULL, NULL, NULL), FES_OK);
    c.n = 300;
    for (size_t k = 0; k < c.n; k++)
        c.t[k] = (double)k;
    fes_params p;
    fes_params_preset("paper", &p);
    assert_int_equal(fes_sim_eval(&p, c.tr, 0, c.t, c.n, c.f, NULL, NULL), FES_OK);
    const fes_fault_case alloc = {"fes_ident_alloc", fes_fault_nothing, call_ident_alloc, ident_free_all};
    fes_inject(&alloc, &c);
    const fes_fault_case add = {"fes_ident_add_record", setup_ident, call_add_record,
                            ident_free_all};
    fes_inject(&add, &c);
    const fes_fault_case ws = {"fes_ident_ws_alloc", setup_ident_records, call_ws_alloc,
                           ident_free_all};
    fes_inject(&ws, &c);
    const fes_fault_case fit = {"fes_fit (GSL's LM: not hooked)", setup_ident_records, call_fit,
                            ident_free_all};
    fes_inject(&fit, &c);
    fes_train_free(c.tr);
}

/* ---- control and tune ---- */

typedef struct loop_ctx {
    fes_params p;
    fes_ref *refs[3];
    fes_control_options o;
    fes_control *ctl;
    fes_tune *tune;
    fes_tune_options to;
    fes_error err;
} loop_ctx;

static void loop_free_all(void *v)
{
    loop_ctx *c = v;
    fes_control_free(c->ctl);
    fes_tune_free(c->tune);
    c->ctl = NULL;
    c->tune = NULL;
}

static int call_control_alloc(void *v)
{
    loop_ctx *c = v;
    c->ctl = fes_control_alloc();
    return c->ctl ? FES_OK : FES_ENOMEM;
}

static void setup_control(void *v)
{
    loop_ctx *c = v;
    c->ctl = fes_control_alloc();
    assert_non_null(c->ctl);
}

static int call_control_set(void *v)
{
    loop_ctx *c = v;
    /* a small session, then a larger one on the same object (its buffers
     * grow), then a run */
    int rc = fes_control_set(c->ctl, &c->p, c->refs[0], &c->o, &c->err);
    if (rc >= 0)
        rc = fes_control_set(c->ctl, &c->p, c->refs[2], &c->o, &c->err);
    if (rc == FES_ENOMEM) {
        fes_nomem(rc, &c->err);
        /* an empty session refuses to run, then a set without injection works */
        assert_int_equal(fes_control_start(c->ctl), FES_ESTATE);
        fes_alloc_fail_at(0);
        assert_int_equal(fes_control_set(c->ctl, &c->p, c->refs[1], &c->o, NULL), FES_OK);
        assert_int_equal(fes_control_run(c->ctl), FES_OK);
        return FES_ENOMEM;
    }
    if (rc >= 0)
        rc = fes_control_run(c->ctl);
    return rc;
}

static int call_tune_alloc(void *v)
{
    loop_ctx *c = v;
    c->tune = fes_tune_alloc();
    return c->tune ? FES_OK : FES_ENOMEM;
}

static void setup_tune(void *v)
{
    loop_ctx *c = v;
    c->tune = fes_tune_alloc();
    assert_non_null(c->tune);
}

static int call_tune_set(void *v)
{
    loop_ctx *c = v;
    int rc = fes_tune_set(c->tune, &c->p, (const fes_ref *const *)c->refs, 3, &c->o, &c->to,
                          &c->err);
    if (rc == FES_ENOMEM) {
        fes_nomem(rc, &c->err);
        fes_tune_result r;
        assert_int_equal(fes_tune_run(c->tune, &r), FES_ESTATE);
        return rc;
    }
    if (rc >= 0) {
        /* the search itself takes no memory */
        size_t before = fes_alloc_count();
        fes_tune_result r;
        assert_int_equal(fes_tune_run(c->tune, &r), FES_OK);
        assert_int_equal(fes_alloc_count(), before);
    }
    return rc;
}

static void control_and_tune(void **state)
{
    (void)state;
    loop_ctx c;
    memset(&c, 0, sizeof c);
    fes_params_preset("hmed2018", &c.p);
    const char *specs[3] = {"60@100,90@50", "40@80,70@60,100@80", "20@30"};
    for (int i = 0; i < 3; i++) {
        c.refs[i] = fes_ref_alloc();
        assert_int_equal(fes_ref_parse(c.refs[i], specs[i], NULL, NULL, NULL), FES_OK);
    }
    /* a larger last reference, so the second set grows every buffer */
    for (int i = 0; i < 30; i++)
        assert_int_equal(fes_ref_add_hold(c.refs[2], 30.0 + (double)i, 17.5, NULL), FES_OK);
    fes_control_options_init(&c.o);
    c.o.noise_sd_n = 1.5;
    c.o.delay_pulses = 2;
    c.o.pid.rate_max = 0.4;
    const fes_fault_case alloc = {"fes_control_alloc", fes_fault_nothing, call_control_alloc, loop_free_all};
    fes_inject(&alloc, &c);
    const fes_fault_case set = {"fes_control_set (noise: gsl_rng)", setup_control,
                            call_control_set, loop_free_all};
    fes_inject(&set, &c);
    fes_tune_options_init(&c.to);
    c.to.swarm = 4;
    c.to.pso.max_iter = 2;
    c.to.runs = 2;
    c.to.pso.n_threads = 1;
    c.o.noise_sd_n = 0;
    const fes_fault_case talloc = {"fes_tune_alloc", fes_fault_nothing, call_tune_alloc, loop_free_all};
    fes_inject(&talloc, &c);
    const fes_fault_case tset = {"fes_tune_set / fes_tune_run", setup_tune, call_tune_set,
                             loop_free_all};
    fes_inject(&tset, &c);
    for (int i = 0; i < 3; i++)
        fes_ref_free(c.refs[i]);
}

/* ---- NULL-safe release ---- */

static void frees_accept_null(void **state)
{
    (void)state;
    size_t live = fes_alloc_live();
    fes_train_free(NULL);
    fes_table_free(NULL);
    fes_series_free(NULL);
    fes_ref_free(NULL);
    fes_noise_free(NULL);
    fes_pso_free(NULL);
    fes_ident_free(NULL);
    fes_ident_ws_free(NULL);
    fes_fit_result_release(NULL);
    fes_control_free(NULL);
    fes_tune_free(NULL);
    fes_free(NULL);
    fes_fit_result res;
    memset(&res, 0, sizeof res);
    fes_fit_result_release(&res);
    fes_fit_result_release(&res); /* idempotent */
    fes_ofile o;
    memset(&o, 0, sizeof o);
    fes_ofile_abort(&o);
    fes_ofile_abort(&o);
    assert_int_equal(fes_alloc_live(), live);
}

/* An array whose size in bytes overflows size_t is refused, never wrapped
 * to a small buffer; the block passed in stays the caller's. */
static void realloc_array_refuses_overflow(void **state)
{
    (void)state;
    size_t live = fes_alloc_live();
    double *p = fes_realloc_array(NULL, 4, sizeof *p);
    assert_non_null(p);
    assert_null(fes_realloc_array(p, SIZE_MAX / sizeof *p + 1, sizeof *p));
    assert_null(fes_realloc_array(p, SIZE_MAX, 2));
    p[3] = 1.0; /* still valid */
    double *q = fes_realloc_array(p, 8, sizeof *q);
    assert_non_null(q);
    assert_true(q[3] == 1.0);
    fes_free(q);
    assert_int_equal(fes_alloc_live(), live);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(train_entry_points),
        cmocka_unit_test(reference_entry_points),
        cmocka_unit_test(sim_and_noise),
        cmocka_unit_test(pso_entry_points),
        cmocka_unit_test(identify_entry_points),
        cmocka_unit_test(control_and_tune),
        cmocka_unit_test(frees_accept_null),
        cmocka_unit_test(realloc_array_refuses_overflow),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
