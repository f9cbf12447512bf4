/*
 * series_angle.c - knee-angle recordings: a time and an angle column of a
 * CSV with a header, each angle within the joint's range (see
 * fes/motion.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "fes/motion.h"
#include "fes/options.h"
#include "fes_internal.h"
#include "io_internal.h"

/* The source line of data row k of path, 0 when it cannot be read again
 * (standard input). Only for a message: a second read of a bad file. */
static size_t line_of_row(const char *path, size_t k)
{
    fes_table *t;
    if (strcmp(path, "-") == 0 || fes_csv_read(path, FES_CSV_HEADER_REQUIRED, &t, NULL) < 0)
        return 0;
    size_t line = k < t->nrows ? t->lines[k] : 0;
    fes_table_free(t);
    return line;
}

int fes_angle_series_read(const char *path, const fes_series_options *o, fes_series **out,
                          fes_error *err)
{
    fes_series_options a;
    if (o)
        a = *o;
    else
        fes_series_options_init(&a);
    if (!a.force_col || strcmp(a.force_col, "force_n") == 0)
        a.force_col = FES_ANGLE_COL_DEFAULT;
    int rc = fes_series_read(path, &a, out, err);
    if (rc < 0)
        return rc;
    const fes_series *s = *out;
    for (size_t k = 0; k < s->n; k++) {
        /* the reader refused non-finite cells already */
        if (fabs(s->force_n[k]) <= FES_IDENT_ANGLE_MAX_DEG)
            continue;
        size_t line = line_of_row(path, k);
        rc = fes_error_set(err, FES_FAIL(FES_EPARSE), path, line,
                           "column '%s': angle %.9g deg is beyond +-%.9g deg%s", a.force_col,
                           s->force_n[k], FES_IDENT_ANGLE_MAX_DEG, line ? "" : " (a data row)");
        fes_series_free(*out);
        *out = NULL;
        return rc;
    }
    return FES_OK;
}

int fes_angle_record_check(const char *name, const fes_train *tr, const double *t_ms,
                           const double *theta_deg, size_t n, fes_error *err)
{
    const char *nm = name ? name : "recording";
    if (n < 2)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), nm, 0,
                             "a recording needs at least 2 samples, got %zu", n);
    for (size_t k = 0; k < n; k++)
        if (!isfinite(theta_deg[k]) || fabs(theta_deg[k]) > FES_IDENT_ANGLE_MAX_DEG)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), nm, 0,
                                 "sample %zu: angle %.9g deg is not within +-%.9g deg", k + 1,
                                 theta_deg[k], FES_IDENT_ANGLE_MAX_DEG);
    if (tr->n == 0)
        return FES_OK; /* a pendulum test: the recording is its own clock */
    /* the force's overlap rule, on a copy (no baseline is taken) */
    fes_series s = {n, (double *)(uintptr_t)t_ms, (double *)(uintptr_t)theta_deg,
                    (char *)(uintptr_t)nm};
    return fes_record_prepare(&s, tr, FES_BASELINE_NONE, 0.0, NULL, NULL, err);
}
