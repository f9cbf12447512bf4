/*
 * test_faults_io.c - fault injection along the file readers and writers:
 * CSV tables, recordings, pulse and reference files, JSON documents, the
 * model file and gain files (the injection loop and its requirements are
 * test_faults.c's, in tests/test_util.c). jansson allocates through the
 * library's hook (fes_io_init), so its allocations fail in turn too.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "fes/control.h"
#include "fes/io.h"
#include "fes/train.h"
#include "fes_internal.h"
#include "test_util.h"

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
    return fes_nomem(rc, &c->err);
}

static int call_csv_read(void *v)
{
    io_ctx *c = v;
    int rc = fes_csv_read(c->path, FES_CSV_HEADER_REQUIRED, &c->table, &c->err);
    if (rc < 0)
        assert_null(c->table);
    return fes_nomem(rc, &c->err);
}

static int call_series_read(void *v)
{
    io_ctx *c = v;
    int rc = fes_series_read(c->path, NULL, &c->series, &c->err);
    if (rc < 0)
        assert_null(c->series);
    return fes_nomem(rc, &c->err);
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
    return fes_nomem(fes_pulses_read(c->path, c->tr, NULL, &c->err), &c->err);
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
    return fes_nomem(fes_ref_read(c->path, c->ref, NULL, &c->err), &c->err);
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
    const fes_fault_case parse = {"fes_csv_parse", fes_fault_nothing, call_csv_parse, io_free_all};
    fes_inject(&parse, &c);
    c.path = fes_scratch_keep("table.csv", text);
    const fes_fault_case read = {"fes_csv_read", fes_fault_nothing, call_csv_read, io_free_all};
    fes_inject(&read, &c);
    free(text);
    text = big_table(2000, "t_ms,force_n", 0);
    c.path = fes_scratch_keep("series.csv", text);
    free(text);
    const fes_fault_case series = {"fes_series_read", fes_fault_nothing, call_series_read, io_free_all};
    fes_inject(&series, &c);
    char pulses[16384] = "t_ms,current_ma\n";
    for (int i = 0; i < 500; i++) {
        size_t u = strlen(pulses);
        snprintf(pulses + u, sizeof pulses - u, "%d,%d\n", 20 * i, 20 + i % 40);
    }
    c.path = fes_scratch_keep("currents.csv", pulses);
    const fes_fault_case pr = {"fes_pulses_read", setup_io_train, call_pulses_read, io_free_all};
    fes_inject(&pr, &c);
    char ref[16384] = "t_ms,ref_n\n";
    for (int i = 0; i < 400; i++) {
        size_t u = strlen(ref);
        snprintf(ref + u, sizeof ref - u, "%d,%d\n", 10 * (i / 2) + (i % 2), 40 + i % 9);
    }
    c.path = fes_scratch_keep("ref.csv", ref);
    const fes_fault_case rr = {"fes_ref_read", setup_io_ref, call_ref_read, io_free_all};
    fes_inject(&rr, &c);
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
    return fes_nomem(fes_params_from_json_text(model_json, "mem.json", &c->p, &c->err), &c->err);
}

static int call_params_file(void *v)
{
    io_ctx *c = v;
    return fes_nomem(fes_params_from_json_file(c->path, &c->p, &c->err), &c->err);
}

static int call_model_load(void *v)
{
    io_ctx *c = v;
    return fes_nomem(fes_model_load(c->path, &c->p, &c->err), &c->err);
}

static int call_json_read(void *v)
{
    io_ctx *c = v;
    int rc = fes_json_load_file(c->path, &c->json, &c->err);
    if (rc < 0)
        assert_null(c->json);
    return fes_nomem(rc, &c->err);
}

static int call_model_resolve(void *v)
{
    io_ctx *c = v;
    return fes_nomem(fes_model_resolve(c->path, &c->m, &c->err), &c->err);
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
    return fes_nomem(fes_gains_read_file(c->path, &c->g, &c->err), &c->err);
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
        out = fes_scratch_keep("out.json", NULL);
    int rc = fes_nomem(fes_json_write_file(c->json, out, &c->err), &c->err);
    if (rc < 0) {
        /* fes_fault_nothing is left behind: no output, no temporary file */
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
    int rc = fes_nomem(fes_json_write(c->json, f, &c->err), &c->err);
    if (rc < 0)
        assert_int_equal(ftell(f), 0); /* fes_fault_nothing half written */
    fclose(f);
    return rc;
}

static void json_readers_and_writers(void **state)
{
    (void)state;
    fes_io_init();
    io_ctx c;
    memset(&c, 0, sizeof c);
    const fes_fault_case text = {"fes_params_from_json_text", fes_fault_nothing, call_params_text,
                             io_free_all};
    fes_inject(&text, &c);
    c.path = fes_scratch_keep("model.json", model_json);
    const fes_fault_case file = {"fes_params_from_json_file", fes_fault_nothing, call_params_file,
                             io_free_all};
    fes_inject(&file, &c);
    const fes_fault_case load = {"fes_model_load", fes_fault_nothing, call_model_load, io_free_all};
    fes_inject(&load, &c);
    const fes_fault_case resolve = {"fes_model_resolve", fes_fault_nothing, call_model_resolve, io_free_all};
    fes_inject(&resolve, &c);
    const fes_fault_case read = {"fes_json_load_file", fes_fault_nothing, call_json_read, io_free_all};
    fes_inject(&read, &c);
    assert_int_equal(fes_params_from_json_text(model_json, "m", &c.p, NULL), FES_OK);
    assert_true(c.p.has_fatigue && c.p.has_recruitment);
    const fes_fault_case to = {"fes_params_to_json", fes_fault_nothing, call_params_to_json, io_free_all};
    fes_inject(&to, &c);
    const fes_fault_case ext = {"fes_params_extensions_to_json", setup_root,
                            call_extensions_to_json, io_free_all};
    fes_inject(&ext, &c);
    const fes_fault_case write = {"fes_json_write_file", setup_document, call_json_write,
                              io_free_all};
    fes_inject(&write, &c);
    const fes_fault_case stream = {"fes_json_write", setup_document, call_json_write_stream,
                               io_free_all};
    fes_inject(&stream, &c);
    const fes_fault_case mj = {"fes_model_json", fes_fault_nothing, call_model_json, io_free_all};
    fes_inject(&mj, &c);
    const fes_fault_case mpj = {"fes_model_params_json", fes_fault_nothing, call_model_params_json,
                            io_free_all};
    fes_inject(&mpj, &c);
    c.path = fes_scratch_keep("gains.json", "{\"Kp\": 0.1, \"Ki\": 0.01, \"Kd\": 0.2, \"mse\": 3}");
    const fes_fault_case gains = {"fes_gains_read_file", fes_fault_nothing, call_gains_read, io_free_all};
    fes_inject(&gains, &c);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(csv_readers),
        cmocka_unit_test(json_readers_and_writers),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
