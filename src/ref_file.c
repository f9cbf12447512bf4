/*
 * ref_file.c - reference force files (`t_ms,ref_n`) and the REF reader
 * that loads them for `file:` (see fes/io.h; the reference itself is
 * fes_ref of fes/control.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdio.h>

#include "fes/control.h"
#include "fes/io.h"
#include "fes_internal.h"
#include "io_internal.h"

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
            rc = fes_table_missing_column(t, path, jt < 0 ? "t_ms" : "ref_n",
                                          "a header 't_ms,ref_n'", err);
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
    return fes_error_name_source(fes_ref_parse(ref, spec, fes_ref_read, NULL, err), what, err);
}
