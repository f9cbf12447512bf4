/*
 * json.c - JSON documents in and out through jansson, with its
 * allocations routed through the library's choke point: loading a file or
 * a text (errors name the file and line), dumping at 17 significant digits
 * to a stream or atomically to a file (see fes/io.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdio.h>
#include <string.h>

#include <jansson.h>

#include "fes/io.h"
#include "fes/json.h"
#include "fes_internal.h"
#include "io_internal.h"

_Thread_local int fes_json_alloc_failed;

static void *json_alloc(size_t n)
{
    void *p = fes_malloc(n);
    if (!p)
        fes_json_alloc_failed = 1;
    return p;
}
static void json_release(void *p) { fes_free(p); }

void fes_io_init(void)
{
    json_set_alloc_funcs(json_alloc, json_release);
}

/* A jansson load error: out of memory, or malformed text at a line.
 * jansson describes every parse error, but when the allocation of its lexer
 * fails it returns NULL and leaves the (zeroed) error untouched: an empty
 * text means out of memory too, not "malformed input". */
static int json_failure(const json_error_t *je, const char *name, fes_error *err)
{
    if (fes_json_alloc_failed || json_error_code(je) == json_error_out_of_memory ||
        je->text[0] == '\0')
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), name, 0, "out of memory");
    return fes_error_set(err, FES_FAIL(FES_EPARSE), name, (size_t)(je->line > 0 ? je->line : 0),
                         "%s", je->text);
}

int fes_json_load_file(const char *path, json_t **out, fes_error *err)
{
    fes_io_init();
    char *buf;
    size_t len;
    *out = NULL;
    int rc = fes_read_all(path, &buf, &len, err);
    if (rc < 0)
        return rc;
    /* jansson reads a raw NUL byte after a number as the end of the token
     * and goes on ({"Kp": 0.1<NUL>, ...} loaded): no JSON text holds one. */
    size_t nul = fes_nul_line(buf, len);
    if (nul) {
        fes_free(buf);
        return fes_error_set(err, FES_FAIL(FES_EPARSE), path, nul,
                             "binary data (a NUL byte): not a JSON text file");
    }
    json_error_t je;
    memset(&je, 0, sizeof je); /* jansson leaves the error code unset on some failures */
    fes_json_alloc_failed = 0;
    json_t *root = json_loadb(buf, len, JSON_REJECT_DUPLICATES, &je);
    fes_free(buf);
    if (!root)
        return json_failure(&je, path, err);
    *out = root;
    return FES_OK;
}

int fes_json_read_file(const char *path, void **out, fes_error *err)
{
    json_t *root = NULL;
    int rc = fes_json_load_file(path, &root, err);
    *out = root;
    return rc;
}

int fes_json_parse(const char *text, const char *name, json_t **out, fes_error *err)
{
    fes_io_init();
    *out = NULL;
    json_error_t je;
    memset(&je, 0, sizeof je); /* jansson leaves the error code unset on some failures */
    fes_json_alloc_failed = 0;
    json_t *root = json_loads(text, JSON_REJECT_DUPLICATES, &je);
    if (!root)
        return json_failure(&je, name, err);
    *out = root;
    return FES_OK;
}

/* The document as text, or NULL. jansson skips some allocation failures
 * while dumping (a key it cannot copy is left out: '": -4e-07,'), which
 * would write invalid JSON; a dump during which an allocation failed is
 * discarded. */
static char *json_text(const json_t *json)
{
    fes_json_alloc_failed = 0;
    char *s = json_dumps(json, JSON_INDENT(2) | JSON_REAL_PRECISION(17) | JSON_PRESERVE_ORDER);
    if (s && fes_json_alloc_failed) {
        fes_free(s);
        s = NULL;
    }
    return s;
}

int fes_json_write(const json_t *json, FILE *f, fes_error *err)
{
    fes_io_init();
    char *s = json_text(json);
    if (!s)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "cannot serialise JSON");
    fputs(s, f);
    fputc('\n', f);
    fes_free(s);
    return FES_OK;
}

int fes_json_write_file(const json_t *json, const char *path, fes_error *err)
{
    fes_io_init();
    char *s = json_text(json);
    if (!s)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), path, 0, "cannot serialise JSON");
    fes_ofile o;
    int rc = fes_ofile_open(&o, path, err);
    if (rc >= 0) {
        fputs(s, o.fp);
        fputc('\n', o.fp);
        rc = fes_ofile_commit(&o, err);
    }
    fes_free(s);
    return rc;
}
