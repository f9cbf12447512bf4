/*
 * io.c - CSV and JSON readers and writers for fes (see fes/io.h).
 *
 * The CSV reader is strict about values (every field a finite number, the
 * same number of fields on every row) and lenient about layout (separator,
 * line ends, comments, BOM, quotes), which is what real lab exports need.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <jansson.h>

#include "fes/control.h"
#include "fes/io.h"
#include "fes_internal.h"

/* Largest input file read into memory [bytes]. */
#define MAX_FILE_BYTES ((size_t)1 << 30)

/* ---- jansson allocation through the library's choke point ---- */

/* jansson reports some of its allocation failures as syntax errors (a key
 * that cannot be copied gives "string or '}' expected"), so the allocator
 * notes a failure, per thread, and a load that fails after one reports
 * FES_ENOMEM. Reset before each load; nothing else reads it. */
static _Thread_local int json_alloc_failed;

static void *json_alloc(size_t n)
{
    void *p = fes_malloc(n);
    if (!p)
        json_alloc_failed = 1;
    return p;
}
static void json_release(void *p) { fes_free(p); }

void fes_io_init(void)
{
    json_set_alloc_funcs(json_alloc, json_release);
}

/* ---- whole-file reading ---- */

/* The 1-based line of the first NUL byte of text, or 0 if there is none:
 * neither a CSV nor a JSON text holds one, so it marks a binary file. */
static size_t nul_line(const char *text, size_t len)
{
    const char *nul = memchr(text, '\0', len);
    if (!nul)
        return 0;
    /* Lines end as in fes_csv_parse's loop: LF, CRLF or a lone CR. p[1]
     * exists, since p < nul. */
    size_t line = 1;
    for (const char *p = text; p < nul; p++)
        line += *p == '\n' || (*p == '\r' && p[1] != '\n');
    return line;
}

static int read_all(const char *path, char **buf_out, size_t *len_out, fes_error *err)
{
    FILE *f = strcmp(path, "-") == 0 ? stdin : fopen(path, "rb");
    if (!f)
        return fes_error_set(err, FES_FAIL(FES_EIO), path, 0, "cannot open: %s", strerror(errno));
    if (f != stdin) {
        struct stat st;
        if (fstat(fileno(f), &st) == 0 && S_ISDIR(st.st_mode)) {
            fclose(f);
            return fes_error_set(err, FES_FAIL(FES_EIO), path, 0, "is a directory");
        }
    }
    size_t cap = 1 << 16, len = 0;
    char *buf = fes_malloc(cap + 1);
    int rc = FES_OK;
    if (!buf) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), path, 0, "out of memory");
        goto out;
    }
    for (;;) {
        if (len == cap) {
            if (cap >= MAX_FILE_BYTES) {
                rc = fes_error_set(err, FES_FAIL(FES_EPARSE), path, 0,
                                   "file larger than %zu bytes", MAX_FILE_BYTES);
                goto out;
            }
            size_t ncap = cap * 2;
            char *nb = fes_realloc(buf, ncap + 1);
            if (!nb) {
                rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), path, 0, "out of memory");
                goto out;
            }
            buf = nb;
            cap = ncap;
        }
        size_t got = fread(buf + len, 1, cap - len, f);
        /* No text file holds a NUL byte: stop at the first one instead of
         * reading on (--data /dev/zero took 1 GB before being refused). */
        if (got && memchr(buf + len, '\0', got)) {
            len += got;
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), path, nul_line(buf, len),
                               "binary data (a NUL byte): not a text file");
            goto out;
        }
        len += got;
        if (got == 0) {
            if (ferror(f))
                rc = fes_error_set(err, FES_FAIL(FES_EIO), path, 0, "read error: %s",
                                   strerror(errno));
            break;
        }
    }
out:
    if (f != stdin)
        fclose(f);
    if (rc < 0) {
        fes_free(buf);
        return rc;
    }
    buf[len] = '\0';
    *buf_out = buf;
    *len_out = len;
    return FES_OK;
}

/* ---- CSV ---- */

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
    size_t nul = nul_line(text, len);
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
    int rc = read_all(path, &buf, &len, err);
    if (rc < 0)
        return rc;
    rc = fes_csv_parse(buf, len, path, header, out, err);
    fes_free(buf);
    return rc;
}

/* ---- force recordings ---- */

void fes_series_options_init(fes_series_options *o)
{
    o->time_col = "t_ms";
    o->force_col = "force_n";
    o->time_scale = 1.0;
}

void fes_series_free(fes_series *s)
{
    if (!s)
        return;
    fes_free(s->t_ms);
    fes_free(s->force_n);
    fes_free(s->name);
    fes_free(s);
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

static int missing_column(const fes_table *t, const char *path, const char *col,
                          const char *option, fes_error *err)
{
    char cols[256];
    list_columns(t, cols, sizeof cols);
    /* The header need not be line 1: comments and blank lines may precede it. */
    if (!t->has_header)
        return fes_error_set(err, FES_FAIL(FES_EPARSE), path, t->lines[0],
                             "no header line: expected column names such as '%s'", col);
    return fes_error_set(err, FES_FAIL(FES_EPARSE), path, t->header_line,
                         "no column '%s' (columns: %s); choose one with %s", col, cols, option);
}

int fes_series_read(const char *path, const fes_series_options *o, fes_series **out,
                    fes_error *err)
{
    fes_series_options def;
    if (!o) {
        fes_series_options_init(&def);
        o = &def;
    }
    *out = NULL;
    if (!(isfinite(o->time_scale) && o->time_scale > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), path, 0, "bad time unit scale %g",
                             o->time_scale);
    fes_table *t;
    int rc = fes_csv_read(path, FES_CSV_HEADER_REQUIRED, &t, err);
    if (rc < 0)
        return rc;
    int jt = fes_table_column(t, o->time_col);
    int jf = fes_table_column(t, o->force_col);
    fes_series *s = NULL;
    if (jt < 0) {
        rc = missing_column(t, path, o->time_col, "--time-col", err);
        goto out;
    }
    if (jf < 0) {
        rc = missing_column(t, path, o->force_col, "--force-col", err);
        goto out;
    }
    if (t->nrows < 2) {
        rc = fes_error_set(err, FES_FAIL(FES_EPARSE), path, t->lines[0],
                           "only one data row: a recording needs at least 2 samples");
        goto out;
    }
    s = fes_calloc(1, sizeof *s);
    if (!s || !(s->t_ms = fes_malloc(t->nrows * sizeof *s->t_ms)) ||
        !(s->force_n = fes_malloc(t->nrows * sizeof *s->force_n)) ||
        !(s->name = fes_strdup(path))) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), path, 0, "out of memory");
        goto out;
    }
    s->n = t->nrows;
    for (size_t i = 0; i < t->nrows; i++) {
        double tm = t->cols[jt][i] * o->time_scale;
        if (!isfinite(tm) || fabs(tm) > 10.0 * FES_TRAIN_MAX_MS) {
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), path, t->lines[i],
                               "time %.9g ms is out of range", tm);
            goto out;
        }
        if (i > 0 && !(tm > s->t_ms[i - 1])) {
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), path, t->lines[i],
                               "time %.9g is %s the previous sample's (%.9g): times must "
                               "increase",
                               t->cols[jt][i], tm == s->t_ms[i - 1] ? "equal to" : "before",
                               t->cols[jt][i - 1]);
            goto out;
        }
        s->t_ms[i] = tm;
        s->force_n[i] = t->cols[jf][i];
    }
    *out = s;
    s = NULL;
    rc = FES_OK;
out:
    fes_series_free(s);
    fes_table_free(t);
    return rc;
}

/* ---- pulse files ---- */

int fes_pulses_read(const char *path, fes_train *tr, void *ctx, fes_error *err)
{
    (void)ctx;
    fes_table *t;
    int rc = fes_csv_read(path, FES_CSV_HEADER_AUTO, &t, err);
    if (rc < 0)
        return rc;
    int jt = 0, ja = -1, jc = -1;
    if (t->has_header) {
        jt = fes_table_column(t, "t_ms");
        ja = fes_table_column(t, "alpha");
        jc = fes_table_column(t, "current_ma");
        if (jt < 0 && t->ncols == 1)
            jt = 0;
        if (jt < 0) {
            rc = missing_column(t, path, "t_ms", "a header 't_ms[,alpha|current_ma]'", err);
            goto out;
        }
        if (ja >= 0 && jc >= 0) {
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), path, t->header_line,
                               "both 'alpha' and 'current_ma' columns: give one per pulse file");
            goto out;
        }
    } else {
        if (t->ncols > 2) {
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), path, t->lines[0],
                               "%zu columns without a header: expected t_ms[,alpha]", t->ncols);
            goto out;
        }
        if (t->ncols == 2)
            ja = 1;
    }
    for (size_t i = 0; i < t->nrows; i++) {
        double tm = t->cols[jt][i];
        double a = ja >= 0 ? t->cols[ja][i] : 1.0;
        double c = jc >= 0 ? t->cols[jc][i] : FES_NAN;
        if (!(tm >= 0) || tm > FES_TRAIN_MAX_MS) {
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), path, t->lines[i],
                               "pulse time %.9g ms: must be >= 0 and <= %.0f", tm,
                               FES_TRAIN_MAX_MS);
            goto out;
        }
        if (tr->n > 0 && !(tm > tr->t_ms[tr->n - 1])) {
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), path, t->lines[i],
                               "pulse time %.9g ms is %s the previous one (%.9g ms): times must "
                               "increase",
                               tm, tm == tr->t_ms[tr->n - 1] ? "equal to" : "before",
                               tr->t_ms[tr->n - 1]);
            goto out;
        }
        if (!(a >= 0)) {
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), path, t->lines[i],
                               "alpha %.9g: must be >= 0", a);
            goto out;
        }
        if (jc >= 0 && !(c >= 0)) {
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), path, t->lines[i],
                               "current_ma %.9g: must be >= 0", c);
            goto out;
        }
        fes_error sub;
        fes_error_clear(&sub);
        rc = fes_train_add_pulse(tr, tm, a, c, &sub);
        if (rc < 0) {
            fes_error_set(err, rc, path, t->lines[i], "%s", sub.msg);
            goto out;
        }
    }
    rc = FES_OK;
out:
    fes_table_free(t);
    return rc;
}

/* A grammar error names the option it came from (a file error already
 * names its file). Returns rc. */
static int name_source(int rc, const char *what, fes_error *err)
{
    if (rc < 0 && err && err->source[0] == '\0')
        snprintf(err->source, sizeof err->source, "%s", what);
    return rc;
}

int fes_train_from_spec(fes_train *tr, const char *spec, const char *what, fes_error *err)
{
    fes_error_clear(err);
    return name_source(fes_train_parse(tr, spec, fes_pulses_read, NULL, err), what, err);
}

/* ---- reference force files ---- */

int fes_ref_read(const char *path, fes_ref *ref, void *ctx, fes_error *err)
{
    (void)ctx;
    fes_table *t;
    int rc = fes_csv_read(path, FES_CSV_HEADER_AUTO, &t, err);
    if (rc < 0)
        return rc;
    int jt = 0, jv = 1;
    if (t->has_header) {
        jt = fes_table_column(t, "t_ms");
        jv = fes_table_column(t, "ref_n");
        if (jt < 0 || jv < 0) {
            rc = missing_column(t, path, jt < 0 ? "t_ms" : "ref_n", "a header 't_ms,ref_n'",
                                err);
            goto out;
        }
    } else if (t->ncols != 2) {
        rc = fes_error_set(err, FES_FAIL(FES_EPARSE), path, t->lines[0],
                           "%zu columns without a header: expected t_ms,ref_n", t->ncols);
        goto out;
    }
    for (size_t i = 0; i < t->nrows; i++) {
        fes_error sub;
        fes_error_clear(&sub);
        rc = fes_ref_add_knot(ref, t->cols[jt][i], t->cols[jv][i], &sub);
        if (rc < 0) {
            rc = fes_error_set(err, rc == FES_EINVAL ? FES_EPARSE : rc, path, t->lines[i], "%s",
                               sub.msg);
            goto out;
        }
    }
    rc = FES_OK;
out:
    fes_table_free(t);
    return rc;
}

int fes_ref_from_spec(fes_ref *ref, const char *spec, const char *what, fes_error *err)
{
    fes_error_clear(err);
    return name_source(fes_ref_parse(ref, spec, fes_ref_read, NULL, err), what, err);
}

/* ---- JSON parameters ---- */

static int json_number(json_t *v, const char *where, const char *key, double *out,
                       fes_error *err)
{
    if (!json_is_number(v))
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                             "%s: '%s' must be a number", where, key);
    double x = json_number_value(v);
    if (!isfinite(x))
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                             "%s: '%s' must be finite", where, key);
    *out = x;
    return FES_OK;
}

static int read_fatigue(json_t *o, fes_params *p, fes_error *err)
{
    if (!json_is_object(o))
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "'fatigue' must be an object");
    fes_fatigue_default(&p->fatigue);
    p->has_fatigue = 1;
    const char *key;
    json_t *v;
    json_object_foreach(o, key, v)
    {
        double *dst = NULL;
        if (strcmp(key, "alpha_A") == 0)
            dst = &p->fatigue.alpha_A;
        else if (strcmp(key, "alpha_tau1") == 0)
            dst = &p->fatigue.alpha_tau1;
        else if (strcmp(key, "alpha_Km") == 0)
            dst = &p->fatigue.alpha_Km;
        else if (strcmp(key, "tau_fat") == 0 || strcmp(key, "tau_fat_ms") == 0)
            dst = &p->fatigue.tau_fat_ms;
        else if (strcmp(key, "r0_follows_km") == 0) {
            if (!json_is_boolean(v))
                return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                     "fatigue: 'r0_follows_km' must be true or false");
            p->fatigue.r0_follows_km = json_is_true(v);
            continue;
        } else
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                 "fatigue: unknown key '%s' (known: alpha_A, alpha_tau1, "
                                 "alpha_Km, tau_fat, r0_follows_km)",
                                 key);
        int rc = json_number(v, "fatigue", key, dst, err);
        if (rc < 0)
            return rc;
    }
    return FES_OK;
}

static int read_recruitment(json_t *o, fes_params *p, fes_error *err)
{
    if (!json_is_object(o))
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                             "'recruitment' must be an object");
    fes_recruitment_default(&p->recruitment);
    p->has_recruitment = 1;
    const char *key;
    json_t *v;
    json_object_foreach(o, key, v)
    {
        double *dst = NULL;
        if (strcmp(key, "ar") == 0)
            dst = &p->recruitment.ar;
        else if (strcmp(key, "bs") == 0)
            dst = &p->recruitment.bs_per_ma;
        else if (strcmp(key, "Is") == 0)
            dst = &p->recruitment.Is_ma;
        else if (strcmp(key, "cr") == 0)
            dst = &p->recruitment.cr;
        else
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                 "recruitment: unknown key '%s' (known: ar, bs, Is, cr)", key);
        int rc = json_number(v, "recruitment", key, dst, err);
        if (rc < 0)
            return rc;
    }
    return FES_OK;
}

/* Read the params object `po` (and extension blocks found in it or in root). */
static int read_params_object(json_t *root, json_t *po, fes_params *p, fes_error *err)
{
    memset(p, 0, sizeof *p);
    int seen[FES_P_COUNT] = {0};
    json_t *fat = NULL, *rec = NULL;
    const char *key;
    json_t *v;
    json_object_foreach(po, key, v)
    {
        if (strcmp(key, "fatigue") == 0) {
            fat = v;
            continue;
        }
        if (strcmp(key, "recruitment") == 0) {
            rec = v;
            continue;
        }
        int i = fes_param_index(key);
        if (i < 0)
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                 "params: unknown key '%s' (known: A, tau1, tau2, Km, R0, tau_c)",
                                 key);
        if (seen[i])
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                 "params: '%s' given twice", fes_param_names[i]);
        double x;
        int rc = json_number(v, "params", key, &x, err);
        if (rc < 0)
            return rc;
        fes_params_set(p, i, x);
        seen[i] = 1;
    }
    static const int required[] = {FES_P_A, FES_P_TAU1, FES_P_TAU2, FES_P_KM};
    for (size_t k = 0; k < sizeof required / sizeof required[0]; k++)
        if (!seen[required[k]])
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "params: missing '%s'",
                                 fes_param_names[required[k]]);
    if (!seen[FES_P_R0])
        p->R0 = p->Km + FES_R0_KM_OFFSET;
    if (!seen[FES_P_TAU_C])
        p->tau_c_ms = 20.0;
    if (root != po) {
        json_t *f2 = json_object_get(root, "fatigue"), *r2 = json_object_get(root, "recruitment");
        if (f2 && !json_is_null(f2)) {
            if (fat)
                return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                     "'fatigue' given both inside and beside 'params'");
            fat = f2;
        }
        if (r2 && !json_is_null(r2)) {
            if (rec)
                return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                     "'recruitment' given both inside and beside 'params'");
            rec = r2;
        }
    }
    int rc;
    if (fat && !json_is_null(fat) && (rc = read_fatigue(fat, p, err)) < 0)
        return rc;
    if (rec && !json_is_null(rec) && (rc = read_recruitment(rec, p, err)) < 0)
        return rc;
    return fes_params_validate(p, err);
}

/* A jansson load error: out of memory, or malformed text at a line.
 * jansson describes every parse error, but when the allocation of its lexer
 * fails it returns NULL and leaves the (zeroed) error untouched: an empty
 * text means out of memory too, not "malformed input". */
static int json_failure(const json_error_t *je, const char *name, fes_error *err)
{
    if (json_alloc_failed || json_error_code(je) == json_error_out_of_memory ||
        je->text[0] == '\0')
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), name, 0, "out of memory");
    return fes_error_set(err, FES_FAIL(FES_EPARSE), name, (size_t)(je->line > 0 ? je->line : 0),
                         "%s", je->text);
}

static int params_from_root(json_t *root, const char *name, fes_params *p, fes_error *err)
{
    int rc;
    if (!json_is_object(root)) {
        rc = fes_error_set(err, FES_FAIL(FES_EPARSE), name, 0,
                           "expected a JSON object with a 'params' object");
    } else {
        json_t *po = json_object_get(root, "params");
        if (po && !json_is_object(po))
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), name, 0, "'params' must be an object");
        else if (!po && !json_object_get(root, "A"))
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), name, 0,
                               "no 'params' object (expected {\"params\": {\"A\": ..., "
                               "\"tau1\": ..., \"tau2\": ..., \"Km\": ...}})");
        else
            rc = read_params_object(root, po ? po : root, p, err);
        if (rc < 0 && err && err->source[0] == '\0')
            snprintf(err->source, sizeof err->source, "%s", name);
    }
    return rc;
}

int fes_params_from_json_text(const char *text, const char *name, fes_params *p, fes_error *err)
{
    fes_io_init();
    fes_error_clear(err);
    json_error_t je;
    memset(&je, 0, sizeof je); /* jansson leaves the error code unset on some failures */
    json_alloc_failed = 0;
    json_t *root = json_loads(text, JSON_REJECT_DUPLICATES, &je);
    if (!root)
        return json_failure(&je, name, err);
    int rc = params_from_root(root, name, p, err);
    json_decref(root);
    return rc;
}

int fes_json_read_file(const char *path, void **out, fes_error *err)
{
    fes_io_init();
    char *buf;
    size_t len;
    *out = NULL;
    int rc = read_all(path, &buf, &len, err);
    if (rc < 0)
        return rc;
    /* jansson reads a raw NUL byte after a number as the end of the token
     * and goes on ({"Kp": 0.1<NUL>, ...} loaded): no JSON text holds one. */
    size_t nul = nul_line(buf, len);
    if (nul) {
        fes_free(buf);
        return fes_error_set(err, FES_FAIL(FES_EPARSE), path, nul,
                             "binary data (a NUL byte): not a JSON text file");
    }
    json_error_t je;
    memset(&je, 0, sizeof je); /* jansson leaves the error code unset on some failures */
    json_alloc_failed = 0;
    json_t *root = json_loadb(buf, len, JSON_REJECT_DUPLICATES, &je);
    fes_free(buf);
    if (!root)
        return json_failure(&je, path, err);
    *out = root;
    return FES_OK;
}

int fes_params_from_json_file(const char *path, fes_params *p, fes_error *err)
{
    fes_error_clear(err);
    void *root;
    int rc = fes_json_read_file(path, &root, err);
    if (rc < 0)
        return rc;
    rc = params_from_root(root, path, p, err);
    json_decref(root);
    return rc;
}

int fes_model_load(const char *model, fes_params *p, fes_error *err)
{
    fes_error_clear(err);
    if (!model || !*model)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), "--model", 0, "empty model name");
    if (fes_params_preset(model, p) == FES_OK)
        return FES_OK;
    if (access(model, F_OK) != 0 && !strchr(model, '/') && !strchr(model, '.')) {
        char names[200] = "";
        for (size_t i = 0; fes_preset_names[i]; i++) {
            size_t u = strlen(names);
            snprintf(names + u, sizeof names - u, "%s%s", i ? ", " : "", fes_preset_names[i]);
        }
        return fes_error_set(err, FES_FAIL(FES_EINVAL), "--model", 0,
                             "'%.200s%s' is neither a preset (%s) nor a file", model,
                             strlen(model) > 200 ? "..." : "", names);
    }
    return fes_params_from_json_file(model, p, err);
}

void *fes_params_to_json(const fes_params *p)
{
    fes_io_init();
    json_t *o = json_object();
    if (!o)
        return NULL;
    for (int i = 0; i < FES_P_COUNT; i++) {
        if (json_object_set_new(o, fes_param_names[i], json_real(fes_params_get(p, i))) < 0) {
            json_decref(o);
            return NULL;
        }
    }
    return o;
}

int fes_params_extensions_to_json(const fes_params *p, void *rootv)
{
    json_t *root = rootv;
    if (p->has_fatigue) {
        json_t *f = json_pack("{s:f,s:f,s:f,s:f,s:b}", "alpha_A", p->fatigue.alpha_A, "alpha_tau1",
                              p->fatigue.alpha_tau1, "alpha_Km", p->fatigue.alpha_Km, "tau_fat",
                              p->fatigue.tau_fat_ms, "r0_follows_km", p->fatigue.r0_follows_km);
        if (!f || json_object_set_new(root, "fatigue", f) < 0)
            return FES_FAIL(FES_ENOMEM);
    }
    if (p->has_recruitment) {
        json_t *r = json_pack("{s:f,s:f,s:f,s:f}", "ar", p->recruitment.ar, "bs",
                              p->recruitment.bs_per_ma, "Is", p->recruitment.Is_ma, "cr",
                              p->recruitment.cr);
        if (!r || json_object_set_new(root, "recruitment", r) < 0)
            return FES_FAIL(FES_ENOMEM);
    }
    return FES_OK;
}

/* ---- atomic output files ---- */

int fes_ofile_open(fes_ofile *o, const char *path, fes_error *err)
{
    memset(o, 0, sizeof *o);
    if (!path || !*path)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "empty output path");
    if (strcmp(path, "-") == 0) {
        o->fp = stdout;
        o->is_stdout = 1;
        return FES_OK;
    }
    if (strlen(path) >= sizeof o->path)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "output path too long");
    struct stat st;
    if (stat(path, &st) == 0 && S_ISDIR(st.st_mode))
        return fes_error_set(err, FES_FAIL(FES_EIO), path, 0, "cannot write: is a directory");
    snprintf(o->path, sizeof o->path, "%s", path);
    if (stat(path, &st) == 0 && !S_ISREG(st.st_mode)) {
        /* A device or a FIFO (/dev/null, /dev/stdout, a pipe): write to it
         * directly; renaming a temporary file over it would replace the
         * device with a regular file. tmp stays empty: nothing to rename. */
        o->tmp[0] = '\0';
        o->fp = fopen(path, "w");
        if (!o->fp)
            return fes_error_set(err, FES_FAIL(FES_EIO), path, 0, "cannot open: %s",
                                 strerror(errno));
        return FES_OK;
    }
    snprintf(o->tmp, sizeof o->tmp, "%s.tmp.XXXXXX", path);
    int fd = mkstemp(o->tmp);
    if (fd < 0) {
        int e = errno;
        o->tmp[0] = '\0';
        return fes_error_set(err, FES_FAIL(FES_EIO), path, 0, "cannot create: %s", strerror(e));
    }
    /* mkstemp makes the file 0600; give it the permissions a plain fopen
     * would have (0666 minus the umask). */
    mode_t mask = umask(0);
    umask(mask);
    if (fchmod(fd, (mode_t)(0666 & ~mask)) != 0) {
        /* not fatal: the file stays private */
    }
    o->fp = fdopen(fd, "w");
    if (!o->fp) {
        int e = errno;
        close(fd);
        unlink(o->tmp);
        o->tmp[0] = '\0';
        return fes_error_set(err, FES_FAIL(FES_EIO), path, 0, "cannot open: %s", strerror(e));
    }
    return FES_OK;
}

int fes_ofile_commit(fes_ofile *o, fes_error *err)
{
    if (!o->fp)
        return fes_error_set(err, FES_FAIL(FES_EIO), NULL, 0, "output not open");
    if (o->is_stdout) {
        int bad = fflush(stdout) != 0 || ferror(stdout);
        o->fp = NULL;
        return bad ? fes_error_set(err, FES_FAIL(FES_EIO), "stdout", 0, "write error") : FES_OK;
    }
    int bad = ferror(o->fp);
    int e = errno;
    if (fclose(o->fp) != 0 && !bad) {
        bad = 1;
        e = errno;
    }
    o->fp = NULL;
    if (bad) {
        if (o->tmp[0])
            unlink(o->tmp);
        o->tmp[0] = '\0';
        return fes_error_set(err, FES_FAIL(FES_EIO), o->path, 0, "write error: %s", strerror(e));
    }
    if (!o->tmp[0])
        return FES_OK; /* written in place (a device or FIFO) */
    if (rename(o->tmp, o->path) != 0) {
        e = errno;
        unlink(o->tmp);
        o->tmp[0] = '\0';
        return fes_error_set(err, FES_FAIL(FES_EIO), o->path, 0, "cannot rename into place: %s",
                             strerror(e));
    }
    o->tmp[0] = '\0';
    return FES_OK;
}

void fes_ofile_abort(fes_ofile *o)
{
    if (o->fp && !o->is_stdout)
        fclose(o->fp);
    if (o->tmp[0])
        unlink(o->tmp);
    o->fp = NULL;
    o->tmp[0] = '\0';
}

/* The document as text, or NULL. jansson skips some allocation failures
 * while dumping (a key it cannot copy is left out: '": -4e-07,'), which
 * would write invalid JSON; a dump during which an allocation failed is
 * discarded. */
static char *json_text(const void *json)
{
    json_alloc_failed = 0;
    char *s = json_dumps(json, JSON_INDENT(2) | JSON_REAL_PRECISION(17) | JSON_PRESERVE_ORDER);
    if (s && json_alloc_failed) {
        fes_free(s);
        s = NULL;
    }
    return s;
}

int fes_json_write(const void *json, FILE *f, fes_error *err)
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

int fes_json_write_file(const void *json, const char *path, fes_error *err)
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
