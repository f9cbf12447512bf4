/*
 * pulse_file.c - pulse files (`t_ms[,alpha]` or `t_ms,current_ma`, each
 * with an optional `width_us` column) and
 * the SPEC reader that loads them for `file:` segments (see fes/io.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdio.h>

#include "fes/io.h"
#include "fes_internal.h"
#include "io_internal.h"

int fes_pulses_read(const char *path, fes_train *tr, void *ctx, fes_error *err)
{
    (void)ctx;
    fes_table *t;
    int rc = fes_csv_read(path, FES_CSV_HEADER_AUTO, &t, err);
    if (rc < 0)
        return rc;
    int jt = 0, ja = -1, jc = -1, jw = -1;
    if (t->has_header) {
        jt = fes_table_column(t, "t_ms");
        ja = fes_table_column(t, "alpha");
        jc = fes_table_column(t, "current_ma");
        jw = fes_table_column(t, "width_us");
        if (jt < 0 && t->ncols == 1)
            jt = 0;
        if (jt < 0) {
            rc = fes_table_missing_column(t, path, "t_ms", "a header 't_ms[,alpha|current_ma]'", err);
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
        double w = jw >= 0 ? t->cols[jw][i] : FES_NAN;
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
        if (jw >= 0 && !(isfinite(w) && w >= 0)) {
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), path, t->lines[i],
                               "pulse %zu: width_us %.9g: must be finite and >= 0", i + 1, w);
            goto out;
        }
        fes_error sub;
        fes_error_clear(&sub);
        rc = fes_train_add_pulse_w(tr, tm, a, c, w, &sub);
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

int fes_train_from_spec(fes_train *tr, const char *spec, const char *what, fes_error *err)
{
    fes_error_clear(err);
    return fes_error_name_source(fes_train_parse(tr, spec, fes_pulses_read, NULL, err), what, err);
}
