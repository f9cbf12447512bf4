/*
 * identify_cv.c - k-fold cross-validation of a fit (fes_fit_cv): each fold
 * fits a copy of the problem without its recordings and scores the model
 * on them, so a user sees how well the parameters carry over to data the
 * fit did not see, and how much they move between folds.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "identify_internal.h"

void fes_cv_result_release(fes_cv_result *res)
{
    if (!res)
        return;
    fes_free(res->fold_of);
    fes_free(res->folds);
    res->fold_of = NULL;
    res->folds = NULL;
    res->k = 0;
}

/* Into *out, a problem with id's model, free set, bounds and step, and the
 * recordings of id not held out by fold f. FES_OK or FES_ENOMEM (err set). */
static int training_set(const fes_ident *id, const size_t *fold_of, size_t f, fes_ident **out,
                        fes_error *err)
{
    fes_ident *t = *out = fes_ident_alloc();
    if (!t)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    t->model = id->model;
    t->r0_tie = id->r0_tie;
    t->dt_ms = id->dt_ms;
    t->observe = id->observe;
    t->nfree = id->nfree;
    memcpy(t->which, id->which, sizeof t->which);
    memcpy(t->lb, id->lb, sizeof t->lb);
    memcpy(t->ub, id->ub, sizeof t->ub);
    for (size_t r = 0; r < id->nrec; r++) {
        const record *rc = &id->rec[r];
        int st = fold_of[r] == f ? FES_OK
                                 : fes_ident_add_record(t, rc->name, rc->tr, rc->t_ms,
                                                        rc->force_n, rc->n, err);
        if (st < 0) {
            fes_ident_free(t);
            *out = NULL;
            return st;
        }
    }
    return FES_OK;
}

/* Mean and sample sd of n values. */
static void mean_sd(const double *v, size_t n, double *mean, double *sd)
{
    double m = 0, ss = 0;
    for (size_t i = 0; i < n; i++)
        m += v[i];
    m /= (double)n;
    for (size_t i = 0; i < n; i++)
        ss += (v[i] - m) * (v[i] - m);
    *mean = m;
    *sd = n > 1 ? sqrt(ss / (double)(n - 1)) : FES_NAN;
}

int fes_fit_cv(const fes_ident *id, size_t k, const fes_fit_options *o, fes_cv_result *res,
               fes_error *err)
{
    memset(res, 0, sizeof *res);
    if (id->nrec < 2)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "cross-validation needs at least 2 recordings, got %zu", id->nrec);
    if (k < 2 || k > id->nrec || k > FES_CV_MAX_FOLDS)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%zu folds: need 2 to %zu (the number of recordings)", k, id->nrec);
    res->nrec = id->nrec;
    res->nfree = id->nfree;
    memcpy(res->which, id->which, sizeof res->which);
    res->fold_of = fes_calloc(id->nrec, sizeof *res->fold_of);
    res->folds = fes_calloc(k, sizeof *res->folds);
    double *data = fes_malloc(id->n_samples * sizeof *data);
    double *pred = fes_malloc(id->n_samples * sizeof *pred);
    fes_ident_ws *ws = fes_ident_ws_alloc(id);
    int rc = FES_OK;
    if (!res->fold_of || !res->folds || !data || !pred || !ws) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        goto out;
    }
    res->k = k;
    for (size_t r = 0; r < id->nrec; r++)
        res->fold_of[r] = r % k;
    double sse_all = 0;
    size_t n_all = 0;
    for (size_t f = 0; f < k; f++) {
        fes_cv_fold *fd = &res->folds[f];
        fes_ident *t;
        if ((rc = training_set(id, res->fold_of, f, &t, err)) < 0)
            goto out;
        fes_fit_result fr;
        rc = fes_fit(t, o, &fr, err);
        fes_ident_free(t);
        if (rc < 0) {
            fes_fit_result_release(&fr);
            if (err) {
                char msg[sizeof err->msg];
                snprintf(msg, sizeof msg, "%s", err->msg);
                snprintf(err->msg, sizeof err->msg, "fold %zu: %.*s", f + 1,
                         (int)sizeof msg - 32, msg);
            }
            goto out;
        }
        memcpy(fd->x, fr.x, sizeof fd->x);
        memcpy(fd->flags, fr.flags, sizeof fd->flags);
        fd->params = fr.params;
        fd->offset_n = fr.offset_n;
        fd->G = fr.G;
        fes_fit_result_release(&fr);
        /* pool the held-out recordings: one MSE and R^2 per fold */
        size_t m = 0;
        for (size_t r = 0; r < id->nrec; r++) {
            if (res->fold_of[r] != f)
                continue;
            const record *rec = &id->rec[r];
            rc = fes_ident_predict(ws, fd->x, r, pred + m);
            if (rc < 0) {
                rc = fes_error_set(err, rc, rec->name, 0,
                                   "fold %zu: the fold's model cannot play this recording",
                                   f + 1);
                goto out;
            }
            memcpy(data + m, rec->force_n, rec->n * sizeof *data);
            m += rec->n;
            fd->n_held++;
        }
        fes_fit_score_compute(data, pred, m, &fd->score);
        sse_all += fd->score.mse * (double)m;
        n_all += m;
    }
    double v[2][FES_CV_MAX_FOLDS];
    for (size_t j = 0; j < id->nfree; j++) {
        for (size_t f = 0; f < k; f++)
            v[0][f] = res->folds[f].x[j];
        mean_sd(v[0], k, &res->mean[j], &res->sd[j]);
    }
    for (size_t f = 0; f < k; f++) {
        v[0][f] = res->folds[f].score.mse;
        v[1][f] = res->folds[f].score.r2;
    }
    mean_sd(v[0], k, &res->mse_mean, &res->mse_sd);
    mean_sd(v[1], k, &res->r2_mean, &res->r2_sd);
    res->mse_pooled = sse_all / (double)n_all;
out:
    fes_ident_ws_free(ws);
    fes_free(data);
    fes_free(pred);
    return rc;
}
