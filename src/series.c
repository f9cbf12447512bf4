/*
 * series.c - force recordings: a time and a force column of a CSV with
 * a header, checked for increasing times (see fes/io.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/io.h"
#include "fes/options.h"
#include "fes/train.h"
#include "fes_internal.h"
#include "io_internal.h"

void fes_series_options_init(fes_series_options *o)
{
    o->time_col = "t_ms";
    o->force_col = "force_n";
    o->time_scale = 1.0;
    o->time_col_hint = NULL;
    o->force_col_hint = NULL;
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
        rc = fes_table_missing_column(t, path, o->time_col, o->time_col_hint, err);
        goto out;
    }
    if (jf < 0) {
        rc = fes_table_missing_column(t, path, o->force_col, o->force_col_hint, err);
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
        if (!isfinite(tm) || fabs(tm) > FES_LIMIT_RECORD_TIME_MAX_MS) {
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

int fes_series_mean_before(const fes_series *s, double t_ms, double *mean_n, fes_error *err)
{
    size_t m = 0;
    double sum = 0;
    for (size_t k = 0; k < s->n && s->t_ms[k] < t_ms; k++, m++)
        sum += s->force_n[k];
    if (m == 0)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), s->name, 0,
                             "no sample before %.9g ms: the recording starts at %.9g ms", t_ms,
                             s->t_ms[0]);
    *mean_n = sum / (double)m;
    return FES_OK;
}

int fes_record_prepare(fes_series *s, const fes_train *tr, fes_baseline mode, double value,
                       fes_option_namer namer, double *baseline_n, fes_error *err)
{
    const char *opt = namer ? namer("baseline") : NULL;
    if (tr->n == 0)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), s->name, 0, "its train has no pulse");
    if (tr->t_ms[0] > s->t_ms[s->n - 1] ||
        tr->t_ms[tr->n - 1] < s->t_ms[0] - FES_RECORD_LEAD_MAX_MS)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), s->name, 0,
                             "the recording (%.9g..%.9g ms) and its train (pulses %.9g..%.9g ms) "
                             "do not overlap: they must share one clock",
                             s->t_ms[0], s->t_ms[s->n - 1], tr->t_ms[0], tr->t_ms[tr->n - 1]);
    double b = 0.0;
    if (mode == FES_BASELINE_VALUE) {
        if (!isfinite(value))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), s->name, 0,
                                 "%s %.9g N: must be finite", opt ? opt : "baseline", value);
        b = value;
    } else if (mode == FES_BASELINE_PRE && fes_series_mean_before(s, tr->t_ms[0], &b, NULL) < 0) {
        return fes_error_set(err, FES_FAIL(FES_EINVAL), s->name, 0,
                             "%s pre needs samples before the first pulse (%.9g ms); the "
                             "recording starts at %.9g ms",
                             opt ? opt : "baseline", tr->t_ms[0], s->t_ms[0]);
    }
    if (b != 0.0)
        for (size_t k = 0; k < s->n; k++)
            s->force_n[k] -= b;
    if (baseline_n)
        *baseline_n = b;
    return FES_OK;
}
