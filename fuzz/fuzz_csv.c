/*
 * fuzz_csv.c - libFuzzer target for the CSV reader: fes_csv_parse in both
 * header modes, then the readers built on it, fes_series_read (a force
 * recording) and fes_pulses_read (a pulse file, the SPEC `file:` loader),
 * on the same bytes served from an in-memory file.
 *
 * Invariants: a table has 1..FES_CSV_MAX_COLS columns, >= 1 row, finite
 * values, names that fes_table_column finds, and strictly increasing source
 * line numbers that name lines with content (the first such line being the
 * header or the first row); a failure's line number names the line at
 * fault (the NUL byte's, the over-long one, or a line with content); the two header modes agree (where line 1 is a
 * header under both, the tables are identical; where AUTO reads it as data,
 * REQUIRED holds the same rows but the first); a series is >= 2 samples
 * with strictly increasing finite times, taken from the REQUIRED table; a
 * pulse file gives a valid train (fes_fuzz_check_train) with one pulse per
 * row of the AUTO table, ending at its last pulse, and the same train (or
 * error) when read through a SPEC `file:` segment (fes_train_from_spec). Every failure sets a
 * message naming the input, on one printable line. Nothing leaks.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fes/io.h"
#include "fes_internal.h"
#include "fuzz.h"

#define NAME "fuzz.csv"

/* The input and its lines as the reader numbers them (LF, CRLF or a lone
 * CR ends a line; the last needs no end; a UTF-8 BOM is not part of line
 * 1), so that the line numbers in a table or a message can be checked
 * against the text they name. Line k (1-based) is [start[k-1], end[k-1]). */
typedef struct input {
    const uint8_t *data;
    size_t size;
    size_t n; /* lines */
    size_t *start, *end;
} input;

static size_t scan_lines(const uint8_t *data, size_t size, input *in)
{
    size_t p = 0, n = 0;
    if (size >= 3 && data[0] == 0xEF && data[1] == 0xBB && data[2] == 0xBF)
        p = 3;
    while (p < size) {
        size_t s = p;
        while (p < size && data[p] != '\n' && data[p] != '\r')
            p++;
        if (in) {
            in->start[n] = s;
            in->end[n] = p;
        }
        n++;
        if (p < size && data[p] == '\r')
            p++;
        if (p < size && data[p] == '\n')
            p++;
    }
    return n;
}

static void input_init(input *in, const uint8_t *data, size_t size)
{
    in->data = data;
    in->size = size;
    in->n = scan_lines(data, size, NULL);
    in->start = malloc((in->n + 1) * sizeof *in->start);
    in->end = malloc((in->n + 1) * sizeof *in->end);
    FUZZ_CHECK(in->start && in->end);
    scan_lines(data, size, in);
}

static void input_release(input *in)
{
    free(in->start);
    free(in->end);
}

/* Line k holds a header or data: neither blank nor a '#' comment. */
static int has_content(const input *in, size_t k)
{
    size_t p = in->start[k - 1], e = in->end[k - 1];
    while (p < e && (in->data[p] == ' ' || in->data[p] == '\t'))
        p++;
    return p < e && in->data[p] != '#';
}

/* The first line with content (the header or first row), 0 if none. */
static size_t first_content(const input *in)
{
    for (size_t k = 1; k <= in->n; k++)
        if (has_content(in, k))
            return k;
    return 0;
}

/* A failure names the input and, where it gives a line, the line at fault:
 * the one holding the first NUL, the over-long one, or one with content (a
 * bad header or row). */
static void check_failure(int rc, const fes_error *err, const char *source, const input *in)
{
    fes_fuzz_check_error(rc, err);
    FUZZ_CHECK(strcmp(err->source, source) == 0);
    FUZZ_CHECK(err->line <= in->n);
    const uint8_t *nul = memchr(in->data, '\0', in->size);
    if (nul) {
        size_t off = (size_t)(nul - in->data);
        FUZZ_CHECK(err->line >= 1 && in->start[err->line - 1] <= off &&
                   off < in->end[err->line - 1]);
    } else if (err->line > 0 && strncmp(err->msg, "line longer than", 16) == 0) {
        /* (A prefix test: a column name in a message may hold any text.) */
        FUZZ_CHECK(in->end[err->line - 1] - in->start[err->line - 1] > FES_CSV_MAX_LINE);
    } else if (err->line > 0) {
        FUZZ_CHECK(has_content(in, err->line));
    }
}

static void check_table(const fes_table *t, fes_csv_header mode, const input *in)
{
    FUZZ_CHECK(t->ncols >= 1 && t->ncols <= FES_CSV_MAX_COLS);
    FUZZ_CHECK(t->nrows >= 1);
    FUZZ_CHECK(t->delim == ',' || t->delim == ';' || t->delim == '\t');
    FUZZ_CHECK(t->has_header == 0 || t->has_header == 1);
    FUZZ_CHECK(mode == FES_CSV_HEADER_AUTO || t->has_header);
    for (size_t j = 0; j < t->ncols; j++) {
        FUZZ_CHECK(t->names[j] != NULL);
        if (!t->has_header) {
            char nm[32];
            snprintf(nm, sizeof nm, "%zu", j + 1);
            FUZZ_CHECK(strcmp(t->names[j], nm) == 0);
        }
        int k = fes_table_column(t, t->names[j]);
        FUZZ_CHECK(k >= 0 && (size_t)k <= j && strcmp(t->names[k], t->names[j]) == 0);
        for (size_t i = 0; i < t->nrows; i++)
            FUZZ_CHECK(isfinite(t->cols[j][i]));
    }
    /* Rows name their own lines; the first content line is the header or
     * the first row. */
    size_t first = first_content(in);
    FUZZ_CHECK(t->has_header ? t->lines[0] > first : t->lines[0] == first);
    for (size_t i = 0; i < t->nrows; i++) {
        FUZZ_CHECK(t->lines[i] >= 1 && t->lines[i] <= in->n);
        FUZZ_CHECK(has_content(in, t->lines[i]));
        FUZZ_CHECK(i == 0 || t->lines[i] > t->lines[i - 1]);
    }
}

/* Rows [skip, nrows) of a equal rows [0, ...) of b, bit for bit. */
static void check_same_rows(const fes_table *a, size_t skip, const fes_table *b)
{
    FUZZ_CHECK(a->ncols == b->ncols && a->nrows == b->nrows + skip && a->delim == b->delim);
    for (size_t i = 0; i < b->nrows; i++) {
        FUZZ_CHECK(a->lines[i + skip] == b->lines[i]);
        for (size_t j = 0; j < a->ncols; j++)
            FUZZ_CHECK(memcmp(&a->cols[j][i + skip], &b->cols[j][i], sizeof(double)) == 0);
    }
}

static void check_series(const char *path, const fes_series_options *o, const fes_table *req,
                         const input *in)
{
    size_t live = fes_alloc_live();
    static fes_series sentinel;
    fes_series *s = &sentinel; /* not NULL: the reader must set it */
    fes_error err;
    fes_error_clear(&err);
    int rc = fes_series_read(path, o, &s, &err);
    if (rc < 0) {
        check_failure(rc, &err, path, in);
        FUZZ_CHECK(s == NULL);
    } else {
        /* A recording is a REQUIRED-header table with the two columns. */
        FUZZ_CHECK(rc == FES_OK && s != NULL && req != NULL);
        FUZZ_CHECK(s->n >= 2 && s->n == req->nrows);
        FUZZ_CHECK(strcmp(s->name, path) == 0);
        for (size_t i = 0; i < s->n; i++) {
            FUZZ_CHECK(isfinite(s->t_ms[i]) && fabs(s->t_ms[i]) <= 10.0 * FES_TRAIN_MAX_MS);
            FUZZ_CHECK(i == 0 || s->t_ms[i] > s->t_ms[i - 1]);
            FUZZ_CHECK(isfinite(s->force_n[i]));
        }
        fes_series_free(s);
    }
    FUZZ_CHECK(fes_alloc_live() == live);
}

static int same_doubles(const double *a, const double *b, size_t n)
{
    return n == 0 || memcmp(a, b, n * sizeof *a) == 0;
}

static void check_pulses(const char *path, const fes_table *autot, const input *in)
{
    size_t live = fes_alloc_live();
    fes_train *tr = fes_train_alloc();
    FUZZ_CHECK(tr != NULL);
    fes_error err;
    fes_error_clear(&err);
    int rc = fes_pulses_read(path, tr, NULL, &err);
    if (rc < 0) {
        check_failure(rc, &err, path, in);
        FUZZ_CHECK(rc == FES_EPARSE || rc == FES_EINVAL);
    } else {
        FUZZ_CHECK(rc == FES_OK && autot != NULL);
        fes_fuzz_check_train(tr);
        FUZZ_CHECK(tr->n == autot->nrows);
        FUZZ_CHECK(tr->end_ms == tr->t_ms[tr->n - 1]);
    }

    /* The same file as a SPEC's only segment, as `--train file:PATH` reads
     * it: the same train, or the same error naming the file. */
    char spec[128];
    snprintf(spec, sizeof spec, "file:%s", path);
    fes_train *viaspec = fes_train_alloc();
    FUZZ_CHECK(viaspec != NULL);
    fes_error serr;
    int src = fes_train_from_spec(viaspec, spec, "--train", &serr);
    FUZZ_CHECK((src < 0) == (rc < 0));
    if (src < 0) {
        FUZZ_CHECK(src == rc && serr.line == err.line && strcmp(serr.msg, err.msg) == 0 &&
                   strcmp(serr.source, path) == 0);
        FUZZ_CHECK(viaspec->n == 0);
    } else {
        FUZZ_CHECK(viaspec->n == tr->n && viaspec->end_ms == tr->end_ms);
        FUZZ_CHECK(same_doubles(viaspec->t_ms, tr->t_ms, tr->n) &&
                   same_doubles(viaspec->alpha, tr->alpha, tr->n));
        FUZZ_CHECK((viaspec->current_ma == NULL) == (tr->current_ma == NULL));
        FUZZ_CHECK(!tr->current_ma || same_doubles(viaspec->current_ma, tr->current_ma, tr->n));
    }
    fes_train_free(viaspec);
    fes_train_free(tr);
    FUZZ_CHECK(fes_alloc_live() == live);
}

static fes_table *parse_checked(const input *in, fes_csv_header mode)
{
    static fes_table sentinel;
    fes_table *t = &sentinel; /* not NULL: the parser must set it */
    fes_error err;
    fes_error_clear(&err);
    int rc = fes_csv_parse((const char *)in->data, in->size, NAME, mode, &t, &err);
    if (rc < 0) {
        check_failure(rc, &err, NAME, in);
        FUZZ_CHECK(rc == FES_EPARSE && t == NULL);
        return NULL;
    }
    FUZZ_CHECK(rc == FES_OK && t != NULL);
    check_table(t, mode, in);
    return t;
}

int fes_fuzz_csv(const uint8_t *data, size_t size)
{
    size_t live = fes_alloc_live();
    input in;
    input_init(&in, data, size);
    fes_table *req = parse_checked(&in, FES_CSV_HEADER_REQUIRED);
    fes_table *autot = parse_checked(&in, FES_CSV_HEADER_AUTO);
    if (autot && autot->has_header) {
        FUZZ_CHECK(req != NULL);
        check_same_rows(autot, 0, req);
        for (size_t j = 0; j < req->ncols; j++)
            FUZZ_CHECK(strcmp(autot->names[j], req->names[j]) == 0);
    } else if (autot) {
        /* Line 1 was data: REQUIRED takes it for the header. */
        FUZZ_CHECK((req != NULL) == (autot->nrows >= 2));
        if (req)
            check_same_rows(autot, 1, req);
    }

    const char *path = fes_fuzz_memfile(data, size);
    check_series(path, NULL, req, &in);
    if (req && req->ncols >= 2) {
        /* The first and last columns, in seconds for odd sizes: a choice
         * that depends only on the input keeps the run reproducible. */
        fes_series_options o;
        fes_series_options_init(&o);
        o.time_col = req->names[0];
        o.force_col = req->names[req->ncols - 1];
        o.time_scale = (size & 1) ? 1000.0 : 1.0;
        check_series(path, &o, req, &in);
    }
    check_pulses(path, autot, &in);

    fes_table_free(req);
    fes_table_free(autot);
    input_release(&in);
    FUZZ_CHECK(fes_alloc_live() == live);
    return 0;
}

FES_FUZZ_MAIN(fes_fuzz_csv)
