/*
 * identify_stats.c - the statistics of a fit: the best run and the spread over
 * the runs, standard errors cov = s^2 (J^T J)^-1 with s^2 = SSE/(N - p), J
 * the Jacobian of the predicted force in parameter units through its SVD,
 * the correlations and flags, and the scores of a validation (Fig. 4).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include <gsl/gsl_blas.h>
#include <gsl/gsl_linalg.h>
#include <gsl/gsl_matrix.h>
#include <gsl/gsl_statistics_double.h>
#include <gsl/gsl_vector.h>

#include "fes/identify.h"
#include "fes_internal.h"
#include "identify_internal.h"

/* Singular values of the equilibrated Jacobian below this fraction of the
 * largest are taken as 0: central differences of step 1e-6 leave errors of
 * about 1e-10 relative in its entries, so smaller values are noise. */
#define SINGULAR 1e-9

/* Returns FES_OK, or FES_ENOMEM when a buffer could not be allocated (a
 * singular or non-finite Jacobian is not an error: the errors stay NaN). */
static int estimate_errors(fes_ident_ws *ws, fes_fit_result *res)
{
    const fes_ident *id = ws->id;
    const size_t n = id->n_samples, p = id->nfree;
    for (size_t i = 0; i < p; i++) {
        res->se[i] = FES_NAN;
        for (size_t j = 0; j < p; j++)
            res->corr[i][j] = i == j ? 1.0 : FES_NAN;
    }
    res->cond = FES_NAN;
    if (n <= p)
        return FES_OK;
    int rc = FES_OK;
    gsl_matrix *J = gsl_matrix_alloc(n, p);
    gsl_matrix *V = gsl_matrix_alloc(p, p);
    gsl_vector *S = gsl_vector_alloc(p), *work = gsl_vector_alloc(p);
    double *base = fes_malloc(n * sizeof *base), *col = fes_malloc(n * sizeof *col);
    if (!J || !V || !S || !work || !base || !col) {
        rc = FES_FAIL(FES_ENOMEM);
        goto out;
    }
    double x[FES_IP_COUNT];
    memcpy(x, res->x, p * sizeof *x);
    /* base prediction */
    size_t off = 0;
    for (size_t r = 0; r < id->nrec; r++) {
        if (fes_ident_predict(ws, x, r, base + off) < 0)
            goto out;
        off += id->rec[r].n;
    }
    for (size_t j = 0; j < p; j++) {
        double range = id->ub[j] - id->lb[j];
        double h = 1e-6 * fmax(fabs(x[j]), 1e-3 * range);
        double xp = x[j] + h, xm = x[j] - h;
        if (xp > id->ub[j])
            xp = x[j];
        if (xm < id->lb[j])
            xm = x[j];
        double xs[FES_IP_COUNT];
        memcpy(xs, x, p * sizeof *xs);
        /* column = (F(xp) - F(xm)) / (xp - xm) */
        xs[j] = xp;
        off = 0;
        for (size_t r = 0; r < id->nrec; r++) {
            if (fes_ident_predict(ws, xs, r, col + off) < 0)
                goto out;
            off += id->rec[r].n;
        }
        if (xm != x[j]) {
            xs[j] = xm;
            off = 0;
            for (size_t r = 0; r < id->nrec; r++) {
                if (fes_ident_predict(ws, xs, r, ws->pred) < 0)
                    goto out;
                for (size_t k = 0; k < id->rec[r].n; k++)
                    col[off + k] -= ws->pred[k];
                off += id->rec[r].n;
            }
        } else {
            for (size_t k = 0; k < n; k++)
                col[k] -= base[k];
        }
        for (size_t k = 0; k < n; k++)
            gsl_matrix_set(J, k, j, col[k] / (xp - xm));
    }
    /* Equilibrate the columns before the SVD: the fatigue rates (1e-8 ms^-1
     * N^-1) and tau_fat (1e5 ms) differ by 13 orders of magnitude in their
     * units, which alone would make J look singular. With d_j the norm of
     * column j, J = Js D and cov = s^2 D^-1 (Js^T Js)^-1 D^-1. */
    double d[FES_IP_COUNT];
    for (size_t j = 0; j < p; j++) {
        gsl_vector_view cj = gsl_matrix_column(J, j);
        d[j] = gsl_blas_dnrm2(&cj.vector);
        if (d[j] > 0)
            gsl_vector_scale(&cj.vector, 1.0 / d[j]);
    }
    if (gsl_linalg_SV_decomp(J, V, S, work) != GSL_SUCCESS)
        goto out;
    double smax = gsl_vector_get(S, 0), smin = gsl_vector_get(S, p - 1);
    res->cond = smin > 0 ? smax / smin : FES_INF;
    double sigma2 = res->G * (double)n / (double)(n - p); /* SSE/(N - p) */
    double cov[FES_IP_COUNT][FES_IP_COUNT];
    for (size_t i = 0; i < p; i++)
        for (size_t j = 0; j < p; j++) {
            double c = 0;
            for (size_t k = 0; k < p; k++) {
                double sk = gsl_vector_get(S, k);
                if (sk > smax * SINGULAR)
                    c += gsl_matrix_get(V, i, k) * gsl_matrix_get(V, j, k) / (sk * sk);
            }
            cov[i][j] = d[i] > 0 && d[j] > 0 ? sigma2 * c / (d[i] * d[j]) : FES_INF;
        }
    for (size_t k = 0; k < p; k++) {
        double sk = gsl_vector_get(S, k);
        if (!(sk > smax * SINGULAR))
            for (size_t i = 0; i < p; i++)
                if (fabs(gsl_matrix_get(V, i, k)) > 0.1)
                    res->flags[i] |= FES_FIT_UNDETERMINED;
    }
    for (size_t i = 0; i < p; i++) {
        if (!(d[i] > 0))
            res->flags[i] |= FES_FIT_UNDETERMINED; /* the force does not depend on it */
        res->se[i] = (res->flags[i] & FES_FIT_UNDETERMINED) ? FES_INF : sqrt(cov[i][i]);
        for (size_t j = 0; j < p; j++)
            if (i != j)
                res->corr[i][j] = cov[i][j] / sqrt(cov[i][i] * cov[j][j]);
    }
out:
    fes_free(base);
    fes_free(col);
    gsl_matrix_free(J);
    gsl_matrix_free(V);
    gsl_vector_free(S);
    gsl_vector_free(work);
    return rc;
}

static void set_flags(const fes_ident *id, fes_fit_result *res)
{
    const size_t p = id->nfree;
    for (size_t i = 0; i < p; i++) {
        double range = id->ub[i] - id->lb[i];
        if (res->x[i] - id->lb[i] <= 1e-6 * range || id->ub[i] - res->x[i] <= 1e-6 * range)
            res->flags[i] |= FES_FIT_AT_BOUND;
        if (isfinite(res->se[i]) ? res->se[i] > 0.5 * fabs(res->x[i]) : !isnan(res->se[i]))
            res->flags[i] |= FES_FIT_LARGE_SE;
        for (size_t j = 0; j < p; j++)
            if (j != i && fabs(res->corr[i][j]) > 0.99)
                res->flags[i] |= FES_FIT_CORRELATED;
    }
}

int fes_ident_finish(fes_ident *id, const fes_fit_options *o, fes_fit_result *res,
                     fes_ident_ws *ws, fes_error *err)
{
    const size_t p = id->nfree;
    size_t best = 0;
    res->evals = 0;
    for (size_t r = 0; r < res->nruns; r++) {
        res->evals += res->runs[r].evals;
        if (res->runs[r].G < res->runs[best].G || !isfinite(res->runs[best].G))
            best = r;
    }
    if (!isfinite(res->runs[best].G))
        return fes_error_set(err, FES_FAIL(FES_EBADFUNC), NULL, 0,
                             "no parameter set in the bounds gave a finite simulation");
    memcpy(res->which, id->which, p * sizeof *res->which);
    memcpy(res->x, res->runs[best].x, p * sizeof *res->x);
    res->G = res->runs[best].G;
    fes_ident_params(id, res->x, &res->params, &res->offset_n);
    /* statistics over the runs */
    double *col = fes_malloc(res->nruns * sizeof *col);
    if (!col)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    for (size_t i = 0; i <= p; i++) {
        for (size_t r = 0; r < res->nruns; r++)
            col[r] = i < p ? res->runs[r].x[i] : res->runs[r].G;
        double m = gsl_stats_mean(col, 1, res->nruns);
        double sd = res->nruns > 1 ? gsl_stats_sd(col, 1, res->nruns) : FES_NAN;
        if (i < p) {
            res->mean[i] = m;
            res->sd[i] = sd;
        } else {
            res->G_mean = m;
            res->G_sd = sd;
        }
    }
    fes_free(col);
    if (o->refine_lm) {
        int erc = estimate_errors(ws, res);
        if (erc < 0)
            return fes_error_set(err, erc, NULL, 0, "out of memory");
    } else {
        for (size_t i = 0; i < p; i++) {
            res->se[i] = FES_NAN;
            for (size_t j = 0; j < p; j++)
                res->corr[i][j] = i == j ? 1.0 : FES_NAN;
        }
        res->cond = FES_NAN;
    }
    set_flags(id, res);
    fes_ident_flag_width_curve(id, res);
    return FES_OK;
}

void fes_fit_score_compute(const double *data, const double *model, size_t n, fes_fit_score *s)
{
    memset(s, 0, sizeof *s);
    s->n = n;
    if (n == 0)
        return;
    double mean = 0, sse = 0, sst = 0;
    s->peak_data = -FES_INF;
    s->peak_model = -FES_INF;
    for (size_t k = 0; k < n; k++)
        mean += data[k];
    mean /= (double)n;
    for (size_t k = 0; k < n; k++) {
        double d = model[k] - data[k];
        sse += d * d;
        sst += (data[k] - mean) * (data[k] - mean);
        if (data[k] > s->peak_data)
            s->peak_data = data[k];
        if (model[k] > s->peak_model)
            s->peak_model = model[k];
    }
    s->mse = sse / (double)n;
    s->rmse = sqrt(s->mse);
    s->r2 = sst > 0 ? 1.0 - sse / sst : FES_NAN;
    s->peak_err = s->peak_model - s->peak_data;
    s->peak_err_pct = s->peak_data != 0 ? 100.0 * s->peak_err / fabs(s->peak_data) : FES_NAN;
}

const char *fes_fit_se_note(const fes_fit_result *res, size_t k)
{
    if (!res || k >= res->nfree || !(res->flags[k] & FES_FIT_AT_BOUND))
        return NULL;
    return "at its search bound: the standard error is not meaningful (widen the bound or "
           "hold the parameter)";
}

int fes_fit_r0_out_of_bounds(const fes_fit_result *res, double *lb, double *ub)
{
    if (!res)
        return 0;
    for (size_t k = 0; k < res->nfree; k++)
        if (res->which[k] == FES_IP_R0)
            return 0; /* fitted within its own bounds */
    double l, u;
    fes_iparam_default_bounds(FES_IP_R0, &l, &u);
    if (lb)
        *lb = l;
    if (ub)
        *ub = u;
    return res->params.R0 < l || res->params.R0 > u;
}

int fes_iparam_published_range(int i, double *lo, double *hi)
{
    if (i < 0 || i >= FES_P_COUNT)
        return FES_EINVAL;
    fes_params a, b;
    fes_params_preset("ding2003", &a);
    fes_params_preset("paper", &b);
    double x = fes_params_get(&a, i), y = fes_params_get(&b, i);
    /* a factor 3 either way: muscles differ, but beyond that the protocol
     * or the model is more likely at fault than the muscle */
    *lo = fmin(x, y) / 3;
    *hi = fmax(x, y) * 3;
    if (i == FES_P_R0)
        *lo = fmax(*lo, 1);
    return FES_OK;
}
