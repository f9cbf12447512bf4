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

/* ---- the injection loop ---- */

/*
 * A case: `setup` builds what the call needs (not under injection),
 * `call` is the entry point (under injection; returns a status, FES_ENOMEM
 * for a NULL allocator result), `teardown` frees what setup and call made.
 */
typedef struct fault_case {
    const char *name;
    void (*setup)(void *ctx);
    int (*call)(void *ctx);
    void (*teardown)(void *ctx);
} fault_case;

static void nothing(void *ctx) { (void)ctx; }

/* Run c for k = 1, 2, ...; returns the number of failures injected. */
static size_t inject(const fault_case *c, void *ctx)
{
    size_t k;
    for (k = 1; k < 100000; k++) {
        size_t live0 = fes_alloc_live();
        c->setup(ctx);
        fes_alloc_reset();
        fes_alloc_fail_at(k);
        int rc = c->call(ctx);
        size_t failed = fes_alloc_failures();
        fes_alloc_fail_at(0);
        if (failed == 0) {
            /* the k-th allocation was never made: the call ran to the end */
            if (rc < 0)
                fail_msg("%s: failed with %d (%s) without an injected failure", c->name, rc,
                         fes_strerror(rc));
            c->teardown(ctx);
            assert_int_equal(fes_alloc_live(), live0);
            break;
        }
        if (rc != FES_ENOMEM)
            fail_msg("%s: allocation %zu failed, the call returned %d (%s), not FES_ENOMEM",
                     c->name, k, rc, fes_strerror(rc));
        c->teardown(ctx);
        if (fes_alloc_live() != live0)
            fail_msg("%s: allocation %zu failed: %zu blocks left, %zu before", c->name, k,
                     fes_alloc_live(), live0);
    }
    print_message("fault: %-34s %3zu allocations failed in turn\n", c->name, k - 1);
    assert_true(k > 1); /* every case allocates */
    return k - 1;
}

/* Under injection, an error struct must carry FES_ENOMEM too. */
static int nomem(int rc, const fes_error *err)
{
    if (rc == FES_ENOMEM && err->code != FES_ENOMEM)
        fail_msg("status FES_ENOMEM but err->code %d ('%s')", err->code, err->msg);
    return rc;
}

/* Write text to a scratch file (outside any injection); the path stays
 * valid for the whole test (fes_scratch_file reuses its 8 buffers). */
static const char *file_with(const char *name, const char *text)
{
    static char paths[32][4096];
    static size_t used;
    assert_true(used < 32);
    snprintf(paths[used], sizeof paths[used], "%s", fes_scratch_file(name, text));
    return paths[used++];
}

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
    rc = nomem(rc, &c->err);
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
            return nomem(rc, &c->err);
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
    return nomem(fes_train_append(c->tr, c->src, &c->err), &c->err);
}

static int call_train_from_spec(void *v)
{
    train_ctx *c = v;
    int rc = nomem(fes_train_from_spec(c->tr, c->spec, "--train", &c->err), &c->err);
    if (rc < 0)
        assert_int_equal(c->tr->n, 0); /* a failed parse clears the train */
    return rc;
}

static void train_entry_points(void **state)
{
    (void)state;
    train_ctx c;
    memset(&c, 0, sizeof c);
    const fault_case alloc = {"fes_train_alloc", nothing, call_train_alloc, train_free_all};
    inject(&alloc, &c);
    const fault_case build = {"fes_train_add_cft/rest/vft/dft", setup_empty_train,
                              call_train_builders, train_free_all};
    inject(&build, &c);
    const fault_case pulse = {"fes_train_add_pulse", setup_empty_train, call_train_add_pulse,
                              train_free_all};
    inject(&pulse, &c);
    const fault_case append = {"fes_train_append", setup_src_train, call_train_append,
                               train_free_all};
    inject(&append, &c);
    char pulses[8192] = "t_ms,alpha\n";
    for (int i = 0; i < 300; i++) {
        size_t u = strlen(pulses);
        snprintf(pulses + u, sizeof pulses - u, "%d,%.3f\n", 2000 + 7 * i, 0.5 + 0.001 * i);
    }
    static char spec[4200];
    snprintf(spec, sizeof spec, "cft30:1000,rest:500,file:%s,rest:50,cft2:400",
             file_with("pulses.csv", pulses));
    c.spec = spec;
    const fault_case parse = {"fes_train_parse / fes_train_from_spec", setup_empty_train,
                              call_train_from_spec, train_free_all};
    inject(&parse, &c);
}

/* ---- io: CSV ---- */

typedef struct io_ctx {
    const char *path, *text;
    fes_table *table;
    fes_series *series;
    fes_train *tr;
    fes_ref *ref;
    fes_params p;
    fes_model_file m;
    fes_pid_gains g;
    json_t *json;
    fes_error err;
} io_ctx;

static void io_free_all(void *v)
{
    io_ctx *c = v;
    fes_table_free(c->table);
    fes_series_free(c->series);
    fes_train_free(c->tr);
    fes_ref_free(c->ref);
    json_decref(c->json);
    c->table = NULL;
    c->series = NULL;
    c->tr = NULL;
    c->ref = NULL;
    c->json = NULL;
}

static int call_csv_parse(void *v)
{
    io_ctx *c = v;
    int rc = fes_csv_parse(c->text, strlen(c->text), "mem.csv", FES_CSV_HEADER_AUTO, &c->table,
                           &c->err);
    if (rc < 0)
        assert_null(c->table);
    return nomem(rc, &c->err);
}

static int call_csv_read(void *v)
{
    io_ctx *c = v;
    int rc = fes_csv_read(c->path, FES_CSV_HEADER_REQUIRED, &c->table, &c->err);
    if (rc < 0)
        assert_null(c->table);
    return nomem(rc, &c->err);
}

static int call_series_read(void *v)
{
    io_ctx *c = v;
    int rc = fes_series_read(c->path, NULL, &c->series, &c->err);
    if (rc < 0)
        assert_null(c->series);
    return nomem(rc, &c->err);
}

static void setup_io_train(void *v)
{
    io_ctx *c = v;
    c->tr = fes_train_alloc();
    assert_non_null(c->tr);
}

static int call_pulses_read(void *v)
{
    io_ctx *c = v;
    return nomem(fes_pulses_read(c->path, c->tr, NULL, &c->err), &c->err);
}

static void setup_io_ref(void *v)
{
    io_ctx *c = v;
    c->ref = fes_ref_alloc();
    assert_non_null(c->ref);
}

static int call_ref_read(void *v)
{
    io_ctx *c = v;
    return nomem(fes_ref_read(c->path, c->ref, NULL, &c->err), &c->err);
}

static char *big_table(size_t rows, const char *header, int with_third)
{
    size_t cap = rows * 48 + 64;
    char *s = malloc(cap);
    assert_non_null(s);
    size_t u = (size_t)snprintf(s, cap, "%s\n", header);
    for (size_t i = 0; i < rows; i++)
        u += (size_t)snprintf(s + u, cap - u, with_third ? "%zu.5,%.6f,%zu\n" : "%zu.5,%.6f\n",
                              i, 1.0 + 0.001 * (double)i, i % 7);
    return s;
}

static void csv_readers(void **state)
{
    (void)state;
    io_ctx c;
    memset(&c, 0, sizeof c);
    char *text = big_table(3000, "t_ms,force_n,x", 1);
    c.text = text;
    const fault_case parse = {"fes_csv_parse", nothing, call_csv_parse, io_free_all};
    inject(&parse, &c);
    c.path = file_with("table.csv", text);
    const fault_case read = {"fes_csv_read", nothing, call_csv_read, io_free_all};
    inject(&read, &c);
    free(text);
    text = big_table(2000, "t_ms,force_n", 0);
    c.path = file_with("series.csv", text);
    free(text);
    const fault_case series = {"fes_series_read", nothing, call_series_read, io_free_all};
    inject(&series, &c);
    char pulses[16384] = "t_ms,current_ma\n";
    for (int i = 0; i < 500; i++) {
        size_t u = strlen(pulses);
        snprintf(pulses + u, sizeof pulses - u, "%d,%d\n", 20 * i, 20 + i % 40);
    }
    c.path = file_with("currents.csv", pulses);
    const fault_case pr = {"fes_pulses_read", setup_io_train, call_pulses_read, io_free_all};
    inject(&pr, &c);
    char ref[16384] = "t_ms,ref_n\n";
    for (int i = 0; i < 400; i++) {
        size_t u = strlen(ref);
        snprintf(ref + u, sizeof ref - u, "%d,%d\n", 10 * (i / 2) + (i % 2), 40 + i % 9);
    }
    c.path = file_with("ref.csv", ref);
    const fault_case rr = {"fes_ref_read", setup_io_ref, call_ref_read, io_free_all};
    inject(&rr, &c);
}

/* ---- io: JSON ---- */

static const char model_json[] =
    "{\"params\": {\"A\": 2.5, \"tau1\": 40.25, \"tau2\": 90.5, \"Km\": 0.25, \"tau_c\": 21},"
    " \"fatigue\": {\"alpha_A\": -4e-7, \"tau_fat\": 120000, \"r0_follows_km\": false},"
    " \"recruitment\": {\"ar\": 0.6, \"bs\": 0.03, \"Is\": 60, \"cr\": 0.8},"
    " \"runs\": [{\"G\": 1.5, \"params\": {\"A\": 2}}, {\"G\": 2.5}], \"note\": \"a string\"}";

static int call_params_text(void *v)
{
    io_ctx *c = v;
    return nomem(fes_params_from_json_text(model_json, "mem.json", &c->p, &c->err), &c->err);
}

static int call_params_file(void *v)
{
    io_ctx *c = v;
    return nomem(fes_params_from_json_file(c->path, &c->p, &c->err), &c->err);
}

static int call_model_load(void *v)
{
    io_ctx *c = v;
    return nomem(fes_model_load(c->path, &c->p, &c->err), &c->err);
}

static int call_json_read(void *v)
{
    io_ctx *c = v;
    int rc = fes_json_load_file(c->path, &c->json, &c->err);
    if (rc < 0)
        assert_null(c->json);
    return nomem(rc, &c->err);
}

static int call_model_resolve(void *v)
{
    io_ctx *c = v;
    return nomem(fes_model_resolve(c->path, &c->m, &c->err), &c->err);
}

static int call_model_json(void *v)
{
    io_ctx *c = v;
    c->json = fes_model_json(&c->p);
    return c->json ? FES_OK : FES_ENOMEM;
}

static int call_model_params_json(void *v)
{
    io_ctx *c = v;
    c->json = fes_model_params_json(&c->p);
    return c->json ? FES_OK : FES_ENOMEM;
}

static int call_gains_read(void *v)
{
    io_ctx *c = v;
    return nomem(fes_gains_read_file(c->path, &c->g, &c->err), &c->err);
}

static int call_params_to_json(void *v)
{
    io_ctx *c = v;
    c->json = fes_params_to_json(&c->p);
    return c->json ? FES_OK : FES_ENOMEM;
}

static void setup_root(void *v)
{
    io_ctx *c = v;
    c->json = json_object();
    assert_non_null(c->json);
}

static int call_extensions_to_json(void *v)
{
    io_ctx *c = v;
    return fes_params_extensions_to_json(&c->p, c->json);
}

static void setup_document(void *v)
{
    io_ctx *c = v;
    assert_int_equal(fes_json_load_file(c->path, &c->json, NULL), FES_OK);
}

static int call_json_write(void *v)
{
    io_ctx *c = v;
    static const char *out;
    if (!out)
        out = file_with("out.json", NULL);
    int rc = nomem(fes_json_write_file(c->json, out, &c->err), &c->err);
    if (rc < 0) {
        /* nothing is left behind: no output, no temporary file */
        FILE *f = fopen(out, "r");
        if (f) {
            fclose(f);
            fail_msg("fes_json_write_file left %s after a failure", out);
        }
    } else {
        remove(out);
    }
    return rc;
}

static int call_json_write_stream(void *v)
{
    io_ctx *c = v;
    FILE *f = tmpfile();
    assert_non_null(f);
    int rc = nomem(fes_json_write(c->json, f, &c->err), &c->err);
    if (rc < 0)
        assert_int_equal(ftell(f), 0); /* nothing half written */
    fclose(f);
    return rc;
}

static void json_readers_and_writers(void **state)
{
    (void)state;
    fes_io_init();
    io_ctx c;
    memset(&c, 0, sizeof c);
    const fault_case text = {"fes_params_from_json_text", nothing, call_params_text,
                             io_free_all};
    inject(&text, &c);
    c.path = file_with("model.json", model_json);
    const fault_case file = {"fes_params_from_json_file", nothing, call_params_file,
                             io_free_all};
    inject(&file, &c);
    const fault_case load = {"fes_model_load", nothing, call_model_load, io_free_all};
    inject(&load, &c);
    const fault_case resolve = {"fes_model_resolve", nothing, call_model_resolve, io_free_all};
    inject(&resolve, &c);
    const fault_case read = {"fes_json_load_file", nothing, call_json_read, io_free_all};
    inject(&read, &c);
    assert_int_equal(fes_params_from_json_text(model_json, "m", &c.p, NULL), FES_OK);
    assert_true(c.p.has_fatigue && c.p.has_recruitment);
    const fault_case to = {"fes_params_to_json", nothing, call_params_to_json, io_free_all};
    inject(&to, &c);
    const fault_case ext = {"fes_params_extensions_to_json", setup_root,
                            call_extensions_to_json, io_free_all};
    inject(&ext, &c);
    const fault_case write = {"fes_json_write_file", setup_document, call_json_write,
                              io_free_all};
    inject(&write, &c);
    const fault_case stream = {"fes_json_write", setup_document, call_json_write_stream,
                               io_free_all};
    inject(&stream, &c);
    const fault_case mj = {"fes_model_json", nothing, call_model_json, io_free_all};
    inject(&mj, &c);
    const fault_case mpj = {"fes_model_params_json", nothing, call_model_params_json,
                            io_free_all};
    inject(&mpj, &c);
    c.path = file_with("gains.json", "{\"Kp\": 0.1, \"Ki\": 0.01, \"Kd\": 0.2, \"mse\": 3}");
    const fault_case gains = {"fes_gains_read_file", nothing, call_gains_read, io_free_all};
    inject(&gains, &c);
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
            return nomem(rc, &c->err);
    }
    for (int i = 0; i < 60; i++) {
        int rc = fes_ref_add_knot(c->ref, 750.0 + 3.0 * (double)i, 20.0 + (double)i, &c->err);
        if (rc < 0)
            return nomem(rc, &c->err);
    }
    return FES_OK;
}

static int call_ref_from_spec(void *v)
{
    ref_ctx *c = v;
    int rc = nomem(fes_ref_from_spec(c->ref, c->spec, "--ref", &c->err), &c->err);
    if (rc < 0)
        assert_int_equal(c->ref->n, 0); /* a failed parse clears the reference */
    return rc;
}

static void reference_entry_points(void **state)
{
    (void)state;
    ref_ctx c;
    memset(&c, 0, sizeof c);
    const fault_case alloc = {"fes_ref_alloc", nothing, call_ref_alloc, ref_free_all};
    inject(&alloc, &c);
    const fault_case build = {"fes_ref_add_hold/add_knot", setup_ref, call_ref_builders,
                              ref_free_all};
    inject(&build, &c);
    static char stairs[2048];
    stairs[0] = '\0';
    for (int i = 0; i < 40; i++) {
        size_t u = strlen(stairs);
        snprintf(stairs + u, sizeof stairs - u, "%s%d@%d", i ? "," : "", 50 + 3 * i, 25 + i);
    }
    c.spec = stairs;
    const fault_case parse = {"fes_ref_parse (staircase)", setup_ref, call_ref_from_spec,
                              ref_free_all};
    inject(&parse, &c);
    static char file_spec[4200];
    snprintf(file_spec, sizeof file_spec, "file:%s",
             file_with("r.csv", "t_ms,ref_n\n0,10\n100,40\n100,60\n300,60\n500,20\n"));
    c.spec = file_spec;
    const fault_case parse_file = {"fes_ref_parse / fes_ref_from_spec (file)", setup_ref,
                                   call_ref_from_spec, ref_free_all};
    inject(&parse_file, &c);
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
    const fault_case alloc = {"fes_noise_alloc (gsl_rng: not hooked)", nothing,
                              call_noise_alloc, noise_free_all};
    inject(&alloc, &c);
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
    const fault_case alloc = {"fes_pso_alloc (gsl_rng: not hooked)", nothing, call_pso_alloc,
                              pso_free_all};
    inject(&alloc, &c);
    const fault_case th = {"fes_pso_set_thread_contexts", setup_pso, call_thread_contexts,
                           pso_free_all};
    inject(&th, &c);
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
            nomem(rc, &c->err);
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
    return nomem(rc, &c->err);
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
    const fault_case alloc = {"fes_ident_alloc", nothing, call_ident_alloc, ident_free_all};
    inject(&alloc, &c);
    const fault_case add = {"fes_ident_add_record", setup_ident, call_add_record,
                            ident_free_all};
    inject(&add, &c);
    const fault_case ws = {"fes_ident_ws_alloc", setup_ident_records, call_ws_alloc,
                           ident_free_all};
    inject(&ws, &c);
    const fault_case fit = {"fes_fit (GSL's LM: not hooked)", setup_ident_records, call_fit,
                            ident_free_all};
    inject(&fit, &c);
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
        nomem(rc, &c->err);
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
        nomem(rc, &c->err);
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
    const fault_case alloc = {"fes_control_alloc", nothing, call_control_alloc, loop_free_all};
    inject(&alloc, &c);
    const fault_case set = {"fes_control_set (noise: gsl_rng)", setup_control,
                            call_control_set, loop_free_all};
    inject(&set, &c);
    fes_tune_options_init(&c.to);
    c.to.swarm = 4;
    c.to.pso.max_iter = 2;
    c.to.runs = 2;
    c.to.pso.n_threads = 1;
    c.o.noise_sd_n = 0;
    const fault_case talloc = {"fes_tune_alloc", nothing, call_tune_alloc, loop_free_all};
    inject(&talloc, &c);
    const fault_case tset = {"fes_tune_set / fes_tune_run", setup_tune, call_tune_set,
                             loop_free_all};
    inject(&tset, &c);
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
        cmocka_unit_test(csv_readers),
        cmocka_unit_test(json_readers_and_writers),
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
