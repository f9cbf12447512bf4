/*
 * csv.c - numeric CSV tables (see fes/io.h). Strict about values
 * (every field a finite number, the same number of fields on every row) and
 * lenient about layout (separator, line ends, comments, BOM, quotes), which
 * is what real lab exports need.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fes/io.h"
#include "fes_internal.h"
#include "io_internal.h"

void fes_table_free(fes_table *t)
{
    if (!t)
        return;
    for (size_t j = 0; j < t->ncols; j++) {
        if (t->names)
            fes_free(t->names[j]);
        if (t->cols)
            fes_free(t->cols[j]);
    }
    fes_free(t->names);
    fes_free(t->cols);
    fes_free(t->lines);
    fes_free(t);
}

int fes_table_column(const fes_table *t, const char *name)
{
    for (size_t j = 0; j < t->ncols; j++)
        if (strcmp(t->names[j], name) == 0)
            return (int)j;
    return -1;
}

/* A field of a line: [s, e) after trimming spaces and one pair of quotes. */
typedef struct field {
    const char *s, *e;
} field;

static void trim(field *f)
{
    while (f->s < f->e && (*f->s == ' ' || *f->s == '\t'))
        f->s++;
    while (f->e > f->s && (f->e[-1] == ' ' || f->e[-1] == '\t'))
        f->e--;
    if (f->e - f->s >= 2 && *f->s == '"' && f->e[-1] == '"') {
        f->s++;
        f->e--;
    }
}

/* Split [s, e) on delim into at most max fields; returns the count, or
 * max + 1 if there were more. Tabs are not trimmed when they separate. */
static size_t split(const char *s, const char *e, char delim, field *out, size_t max)
{
    size_t n = 0;
    const char *p = s;
    for (;;) {
        const char *q = p;
        while (q < e && *q != delim)
            q++;
        if (n == max)
            return max + 1;
        out[n].s = p;
        out[n].e = q;
        if (delim != '\t')
            trim(&out[n]);
        else {
            /* trim spaces only */
            while (out[n].s < out[n].e && *out[n].s == ' ')
                out[n].s++;
            while (out[n].e > out[n].s && out[n].e[-1] == ' ')
                out[n].e--;
            if (out[n].e - out[n].s >= 2 && *out[n].s == '"' && out[n].e[-1] == '"') {
                out[n].s++;
                out[n].e--;
            }
        }
        n++;
        if (q >= e)
            break;
        p = q + 1;
    }
    return n;
}

/* Strict decimal number: [+-] digits [. digits] [(e|E) [+-] digits], at
 * least one digit in the mantissa. With decimal_comma, one ',' stands for
 * the point. Returns 0 and *v, -1 (not a number) or -2 (out of range). */
static int parse_double(const field *f, int decimal_comma, double *v)
{
    char buf[128];
    size_t n = (size_t)(f->e - f->s);
    if (n == 0 || n >= sizeof buf)
        return -1;
    memcpy(buf, f->s, n);
    buf[n] = '\0';
    size_t i = 0, digits = 0;
    int seen_point = 0;
    if (buf[i] == '+' || buf[i] == '-')
        i++;
    for (; buf[i]; i++) {
        char c = buf[i];
        if (c >= '0' && c <= '9') {
            digits++;
        } else if ((c == '.' || (decimal_comma && c == ',')) && !seen_point) {
            seen_point = 1;
            buf[i] = '.';
        } else {
            break;
        }
    }
    if (digits == 0)
        return -1;
    if (buf[i] == 'e' || buf[i] == 'E') {
        i++;
        if (buf[i] == '+' || buf[i] == '-')
            i++;
        size_t ed = 0;
        for (; buf[i] >= '0' && buf[i] <= '9'; i++)
            ed++;
        if (ed == 0)
            return -1;
    }
    if (buf[i] != '\0')
        return -1;
    errno = 0;
    char *end;
    double x = strtod(buf, &end);
    if (*end != '\0')
        return -1;
    if (!isfinite(x) || (errno == ERANGE && fabs(x) > 1.0))
        return -2;
    if (errno == ERANGE)
        x = 0.0; /* underflow to a denormal or zero: harmless */
    *v = x;
    return 0;
}

static char pick_delim(const char *s, const char *e)
{
    int comma = 0, semi = 0, tab = 0;
    for (const char *p = s; p < e; p++) {
        if (*p == '\t')
            tab++;
        else if (*p == ';')
            semi++;
        else if (*p == ',')
            comma++;
    }
    /* ';' and tab never occur inside a number; ',' may (decimal comma). */
    if (tab)
        return '\t';
    if (semi)
        return ';';
    (void)comma;
    return ',';
}

static int table_alloc_cols(fes_table *t, size_t ncols)
{
    t->ncols = ncols;
    t->names = fes_calloc(ncols, sizeof *t->names);
    t->cols = fes_calloc(ncols, sizeof *t->cols);
    if (!t->names || !t->cols)
        return FES_FAIL(FES_ENOMEM);
    return FES_OK;
}

static int table_grow(fes_table *t, size_t *cap)
{
    if (t->nrows < *cap)
        return FES_OK;
    size_t ncap = *cap ? *cap * 2 : 1024;
    for (size_t j = 0; j < t->ncols; j++) {
        double *c = fes_realloc_array(t->cols[j], ncap, sizeof *c);
        if (!c)
            return FES_FAIL(FES_ENOMEM);
        t->cols[j] = c;
    }
    size_t *l = fes_realloc_array(t->lines, ncap, sizeof *l);
    if (!l)
        return FES_FAIL(FES_ENOMEM);
    t->lines = l;
    *cap = ncap;
    return FES_OK;
}

static char *dup_range(const char *s, const char *e)
{
    size_t n = (size_t)(e - s);
    char *d = fes_malloc(n + 1);
    if (d) {
        memcpy(d, s, n);
        d[n] = '\0';
    }
    return d;
}

/* Show at most 40 bytes of a field, replacing control bytes. */
static const char *show(const field *f, char *buf, size_t n)
{
    size_t len = (size_t)(f->e - f->s);
    size_t k = len < 40 ? len : 40;
    if (k >= n)
        k = n - 1;
    for (size_t i = 0; i < k; i++) {
        unsigned char c = (unsigned char)f->s[i];
        buf[i] = (c < 32 || c >= 127) ? '?' : (char)c;
    }
    buf[k] = '\0';
    if (len > k && k + 4 < n)
        strcat(buf, "...");
    return buf;
}

int fes_csv_parse(const char *text, size_t len, const char *name, fes_csv_header header,
                  fes_table **out, fes_error *err)
{
    *out = NULL;
    size_t nul = fes_nul_line(text, len);
    if (nul)
        return fes_error_set(err, FES_FAIL(FES_EPARSE), name, nul,
                             "binary data (a NUL byte): not a CSV text file");
    fes_table *t = fes_calloc(1, sizeof *t);
    if (!t)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), name, 0, "out of memory");
    field *fields = fes_malloc((FES_CSV_MAX_COLS + 1) * sizeof *fields);
    int rc = FES_OK;
    size_t cap = 0, lineno = 0;
    int decimal_comma = 0;
    char shown[64];
    if (!fields) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), name, 0, "out of memory");
        goto fail;
    }
    const char *p = text, *end = text + len;
    if (len >= 3 && (unsigned char)p[0] == 0xEF && (unsigned char)p[1] == 0xBB &&
        (unsigned char)p[2] == 0xBF)
        p += 3;
    while (p < end) {
        const char *ls = p;
        while (p < end && *p != '\n' && *p != '\r')
            p++;
        const char *le = p;
        lineno++;
        /* LF, CRLF or a lone CR ends a line. */
        if (p < end && *p == '\r')
            p++;
        if (p < end && *p == '\n')
            p++;
        if ((size_t)(le - ls) > FES_CSV_MAX_LINE) {
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), name, lineno,
                               "line longer than %u bytes", FES_CSV_MAX_LINE);
            goto fail;
        }
        const char *q = ls;
        while (q < le && (*q == ' ' || *q == '\t'))
            q++;
        if (q == le || *q == '#')
            continue; /* blank line or comment */
        if (t->ncols == 0) {
            t->delim = pick_delim(ls, le);
            decimal_comma = t->delim != ',';
        }
        size_t nf = split(ls, le, t->delim, fields, FES_CSV_MAX_COLS);
        if (nf > FES_CSV_MAX_COLS) {
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), name, lineno,
                               "more than %u columns", FES_CSV_MAX_COLS);
            goto fail;
        }
        if (t->ncols == 0) {
            int is_header = header == FES_CSV_HEADER_REQUIRED;
            if (!is_header) {
                for (size_t j = 0; j < nf; j++) {
                    double v;
                    if (parse_double(&fields[j], decimal_comma, &v) == -1)
                        is_header = 1;
                }
            }
            if ((rc = table_alloc_cols(t, nf)) < 0) {
                fes_error_set(err, rc, name, 0, "out of memory");
                goto fail;
            }
            for (size_t j = 0; j < nf; j++) {
                if (is_header) {
                    t->names[j] = dup_range(fields[j].s, fields[j].e);
                } else {
                    char nm[32];
                    snprintf(nm, sizeof nm, "%zu", j + 1);
                    t->names[j] = fes_strdup(nm);
                }
                if (!t->names[j]) {
                    rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), name, 0, "out of memory");
                    goto fail;
                }
            }
            t->has_header = is_header;
            t->header_line = is_header ? lineno : 0;
            if (is_header)
                continue;
        }
        if (nf != t->ncols) {
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), name, lineno,
                               "expected %zu fields, found %zu", t->ncols, nf);
            goto fail;
        }
        if ((rc = table_grow(t, &cap)) < 0) {
            fes_error_set(err, rc, name, 0, "out of memory");
            goto fail;
        }
        for (size_t j = 0; j < nf; j++) {
            double v;
            int pr = parse_double(&fields[j], decimal_comma, &v);
            if (pr < 0) {
                if (fields[j].s == fields[j].e)
                    rc = fes_error_set(err, FES_FAIL(FES_EPARSE), name, lineno,
                                       "empty field in column '%s'", t->names[j]);
                else
                    rc = fes_error_set(err, FES_FAIL(FES_EPARSE), name, lineno,
                                       "column '%s': '%s' is %s", t->names[j],
                                       show(&fields[j], shown, sizeof shown),
                                       pr == -2 ? "out of range" : "not a finite number");
                goto fail;
            }
            t->cols[j][t->nrows] = v;
        }
        t->lines[t->nrows] = lineno;
        t->nrows++;
    }
    if (t->ncols == 0) {
        rc = fes_error_set(err, FES_FAIL(FES_EPARSE), name, 0, "empty file: no header, no data");
        goto fail;
    }
    if (t->nrows == 0) {
        rc = fes_error_set(err, FES_FAIL(FES_EPARSE), name, 0, "no data rows after the header");
        goto fail;
    }
    fes_free(fields);
    *out = t;
    return FES_OK;
fail:
    fes_free(fields);
    fes_table_free(t);
    return rc;
}

int fes_csv_read(const char *path, fes_csv_header header, fes_table **out, fes_error *err)
{
    char *buf;
    size_t len;
    *out = NULL;
    int rc = fes_read_all(path, &buf, &len, err);
    if (rc < 0)
        return rc;
    rc = fes_csv_parse(buf, len, path, header, out, err);
    fes_free(buf);
    return rc;
}

static void list_columns(const fes_table *t, char *buf, size_t n)
{
    buf[0] = '\0';
    for (size_t j = 0; j < t->ncols; j++) {
        size_t used = strlen(buf);
        if (used + 4 >= n)
            break;
        snprintf(buf + used, n - used, "%s'%s'", j ? ", " : "", t->names[j]);
    }
}

int fes_table_missing_column(const fes_table *t, const char *path, const char *col,
                             const char *hint, fes_error *err)
{
    char cols[256];
    list_columns(t, cols, sizeof cols);
    /* The header need not be line 1: comments and blank lines may precede it. */
    if (!t->has_header)
        return fes_error_set(err, FES_FAIL(FES_EPARSE), path, t->lines[0],
                             "no header line: expected column names such as '%s'", col);
    return fes_error_set(err, FES_FAIL(FES_EPARSE), path, t->header_line,
                         "no column '%s' (columns: %s)%s%s", col, cols,
                         hint ? "; choose one with " : "", hint ? hint : "");
}
