/*
 * identify_lm.c - Levenberg-Marquardt refinement of a fit's estimate: GSL's
 * gsl_multifit_nlinear trust-region solver with the LM step and More's
 * scaling; each bounded coordinate is s = lo + (hi - lo) / (1 + exp(-z))
 * of an unbounded z. The Jacobian is exact where fim.c propagates the
 * force's sensitivities (the base parameters, the fatigue rates, the width
 * curve; the offset's column is 1): one simulation with its sensitivities
 * per recording instead of two per free value. Otherwise (a recruitment
 * curve's quantity is free) it is central differences, with A's and the
 * offset's columns analytic; for the knee's angle, central differences.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include <gsl/gsl_blas.h>
#include <gsl/gsl_multifit_nlinear.h>
#include <gsl/gsl_vector.h>

#include "fes/design.h"
#include "fes/identify.h"
#include "fes_internal.h"
#include "identify_internal.h"

typedef struct lm_ctx {
    fes_ident_ws *ws;
    const space *sp;
    double scale; /* 1/sqrt(N): the residual norm squared is G */
    size_t evals;
    /* The Jacobian: the columns of A (fatigue off) and of the offset are
     * analytic (the force is linear in them), the others central
     * differences as GSL's own. */
    size_t ka, kc;     /* their indices among the free values, p when not analytic */
    gsl_vector *zl, *fl; /* the last point the residuals were computed at, and them */
    gsl_vector *zh, *fp, *fm;
    int have_fl;
    /* the exact Jacobian: each free value's direction in parameter space
     * (natural units; R0 moves with Km under the tie) and a buffer of the
     * sensitivities of the longest recording */
    int exact;
    double dir[FES_IP_COUNT * FES_IP_COUNT];
    double *S;
    const fes_cancel *cancel; /* borrowed: a set flag fails the next evaluation */
} lm_ctx;

static void z_to_x(const lm_ctx *c, const gsl_vector *z, double *x)
{
    double s[FES_IP_COUNT];
    for (size_t k = 0; k < c->sp->n; k++) {
        double zk = gsl_vector_get(z, k);
        double sig = zk >= 0 ? 1.0 / (1.0 + exp(-zk)) : exp(zk) / (1.0 + exp(zk));
        s[k] = c->sp->lo[k] + (c->sp->hi[k] - c->sp->lo[k]) * sig;
    }
    s_to_x(c->sp, c->ws->id, s, x);
}

static int lm_resid(const gsl_vector *z, void *vctx, gsl_vector *f)
{
    lm_ctx *c = vctx;
    const fes_ident *id = c->ws->id;
    /* GSL's driver ends at the first failed evaluation: a set flag stops
     * LM within one simulation, not at the end of its iterations. */
    if (fes_canceled(c->cancel))
        return GSL_EBADFUNC;
    double x[FES_IP_COUNT];
    z_to_x(c, z, x);
    c->evals++;
    size_t off = 0;
    for (size_t r = 0; r < id->nrec; r++) {
        if (fes_ident_predict(c->ws, x, r, c->ws->pred) < 0)
            return GSL_EDOM;
        const double *F = id->rec[r].force_n;
        for (size_t k = 0; k < id->rec[r].n; k++) {
            double d = (c->ws->pred[k] - F[k]) * c->scale;
            if (!isfinite(d))
                return GSL_EDOM;
            gsl_vector_set(f, off + k, d);
        }
        off += id->rec[r].n;
    }
    return GSL_SUCCESS;
}

/* GSL's f: the residuals, kept for lm_jac */
static int lm_f(const gsl_vector *z, void *vctx, gsl_vector *f)
{
    lm_ctx *c = vctx;
    int rc = lm_resid(z, c, f);
    if (rc == GSL_SUCCESS) {
        gsl_vector_memcpy(c->zl, z);
        gsl_vector_memcpy(c->fl, f);
        c->have_fl = 1;
    }
    return rc;
}

/* d s_k / d z_k of the logistic transform */
static double ds_dz(const space *sp, size_t k, double zk)
{
    double sig = zk >= 0 ? 1.0 / (1.0 + exp(-zk)) : exp(zk) / (1.0 + exp(zk));
    return (sp->hi[k] - sp->lo[k]) * sig * (1.0 - sig);
}

static int lm_jac(const gsl_vector *z, void *vctx, gsl_matrix *J)
{
    lm_ctx *c = vctx;
    const fes_ident *id = c->ws->id;
    const size_t p = c->sp->n;
    int rc;
    /* GSL asks for J where it last asked for f: reuse those residuals */
    int same = c->have_fl;
    for (size_t k = 0; k < p && same; k++)
        same = gsl_vector_get(c->zl, k) == gsl_vector_get(z, k);
    if (!same) {
        if ((rc = lm_resid(z, c, c->fl)) != GSL_SUCCESS)
            return rc;
        gsl_vector_memcpy(c->zl, z);
        c->have_fl = 1;
    }
    double x[FES_IP_COUNT];
    z_to_x(c, z, x);
    const double off = c->kc < p ? x[c->kc] : 0.0;
    gsl_vector_memcpy(c->zh, z);
    for (size_t j = 0; j < p; j++) {
        gsl_vector_view col = gsl_matrix_column(J, j);
        const double zj = gsl_vector_get(z, j), d = ds_dz(c->sp, j, zj);
        if (j == c->ka) {
            /* dF/dA = (F - offset) / A, F - offset = r / scale + data - offset */
            const double da = c->sp->is_log[j] ? 1.0 : 1.0 / x[j];
            size_t o = 0;
            for (size_t r = 0; r < id->nrec; r++) {
                const double *F = id->rec[r].force_n;
                for (size_t k = 0; k < id->rec[r].n; k++, o++) {
                    double fk = gsl_vector_get(c->fl, o) + c->scale * (F[k] - off);
                    gsl_vector_set(&col.vector, o, fk * da * d);
                }
            }
            continue;
        }
        if (j == c->kc) {
            gsl_vector_set_all(&col.vector, c->scale * d);
            continue;
        }
        /* GSL_MULTIFIT_NLINEAR_CTRDIFF with h_df = 1e-6 */
        double h = 1e-6 * fabs(zj);
        if (h == 0.0)
            h = 1e-6;
        gsl_vector_set(c->zh, j, zj + 0.5 * h);
        if ((rc = lm_resid(c->zh, c, c->fp)) != GSL_SUCCESS)
            return rc;
        gsl_vector_set(c->zh, j, zj - 0.5 * h);
        if ((rc = lm_resid(c->zh, c, c->fm)) != GSL_SUCCESS)
            return rc;
        gsl_vector_set(c->zh, j, zj);
        gsl_vector_memcpy(&col.vector, c->fp);
        gsl_vector_sub(&col.vector, c->fm);
        gsl_vector_scale(&col.vector, 1.0 / h);
    }
    return GSL_SUCCESS;
}

/* The exact Jacobian: dr_k/dz_j = scale dF(t_k)/dx_j dx_j/ds_j ds_j/dz_j. */
static int lm_jac_exact(const gsl_vector *z, void *vctx, gsl_matrix *J)
{
    lm_ctx *c = vctx;
    const fes_ident *id = c->ws->id;
    const size_t p = c->sp->n;
    double x[FES_IP_COUNT], chain[FES_IP_COUNT];
    z_to_x(c, z, x);
    fes_params pm;
    double off;
    fes_ident_params(id, x, &pm, &off);
    for (size_t j = 0; j < p; j++)
        chain[j] = c->scale * ds_dz(c->sp, j, gsl_vector_get(z, j)) *
                   (c->sp->is_log[j] ? x[j] : 1.0);
    size_t o = 0;
    for (size_t r = 0; r < id->nrec; r++) {
        const record *rec = &id->rec[r];
        if (fes_sens_eval(&pm, rec->tr, id->dt_ms, rec->t_ms, rec->n, p, c->dir, NULL, c->S,
                          NULL) < 0)
            return GSL_EDOM;
        c->evals++;
        for (size_t k = 0; k < rec->n; k++, o++) {
            double *row = J->data + o * J->tda; /* gsl_matrix_set's checks, once */
            const double *sk = c->S + k * p;
            for (size_t j = 0; j < p; j++)
                row[j] = sk[j] * chain[j];
            if (c->kc < p)
                row[c->kc] = chain[c->kc];
        }
    }
    return GSL_SUCCESS;
}

/* Every free value has a propagated sensitivity (or is the offset): fill
 * the directions. */
static int exact_dirs(lm_ctx *c, const fes_ident *id)
{
    int r0_free = 0;
    for (size_t k = 0; k < id->nfree; k++)
        r0_free |= id->which[k] == FES_IP_R0;
    memset(c->dir, 0, sizeof c->dir);
    for (size_t k = 0; k < id->nfree; k++) {
        const int i = id->which[k];
        if (i == FES_IP_OFFSET)
            continue; /* its column is 1; the direction stays 0 */
        if (!fes_sens_supported(&id->model, i))
            return 0;
        c->dir[k * FES_IP_COUNT + (size_t)i] = 1.0;
        if (i == FES_IP_KM && id->r0_tie && !r0_free)
            c->dir[k * FES_IP_COUNT + FES_IP_R0] = 1.0;
    }
    return 1;
}

size_t fes_ident_lm_polish(fes_ident_ws *ws, const space *sp, size_t max_iter,
                           const fes_cancel *cancel, double *x, double *G, size_t *evals,
                           int *oom)
{
    const fes_ident *id = ws->id;
    const size_t n = id->n_samples, p = id->nfree;
    if (n <= p)
        return 0;
    lm_ctx c;
    memset(&c, 0, sizeof c);
    c.ws = ws;
    c.sp = sp;
    c.cancel = cancel;
    c.scale = 1.0 / sqrt((double)n);
    c.ka = c.kc = p;
    /* the angle is linear in nothing and has no propagated sensitivity:
     * GSL's central differences */
    const int force = id->observe == FES_IDENT_FORCE;
    for (size_t k = 0; k < p && force; k++) {
        if (id->which[k] == FES_IP_A && !id->model.has_fatigue)
            c.ka = k;
        if (id->which[k] == FES_IP_OFFSET)
            c.kc = k;
    }
    const int analytic = c.ka < p || c.kc < p;
    c.exact = force && exact_dirs(&c, id);
    gsl_multifit_nlinear_fdf fdf;
    memset(&fdf, 0, sizeof fdf);
    fdf.f = analytic && !c.exact ? lm_f : lm_resid;
    /* NULL: GSL's finite differences */
    fdf.df = c.exact ? lm_jac_exact : analytic ? lm_jac : NULL;
    fdf.fvv = NULL;
    fdf.n = n;
    fdf.p = p;
    fdf.params = &c;
    gsl_multifit_nlinear_parameters fp = gsl_multifit_nlinear_default_parameters();
    fp.trs = gsl_multifit_nlinear_trs_lm;
    fp.scale = gsl_multifit_nlinear_scale_more;
    fp.solver = gsl_multifit_nlinear_solver_qr;
    fp.fdtype = GSL_MULTIFIT_NLINEAR_CTRDIFF;
    fp.h_df = 1e-6;
    gsl_multifit_nlinear_workspace *w =
        gsl_multifit_nlinear_alloc(gsl_multifit_nlinear_trust, &fp, n, p);
    gsl_vector *z = gsl_vector_alloc(p);
    size_t iters = 0;
    if (c.exact && !(c.S = fes_malloc(id->max_n * p * sizeof *c.S))) {
        *oom = 1;
        goto out;
    }
    if (analytic && !c.exact && (!(c.zl = gsl_vector_alloc(p)) || !(c.zh = gsl_vector_alloc(p)) ||
                     !(c.fl = gsl_vector_alloc(n)) || !(c.fp = gsl_vector_alloc(n)) ||
                     !(c.fm = gsl_vector_alloc(n)))) {
        *oom = 1;
        goto out;
    }
    if (!w || !z) {
        *oom = 1;
        goto out;
    }
    double s[FES_IP_COUNT];
    x_to_s(sp, x, s);
    for (size_t k = 0; k < p; k++) {
        double u = (s[k] - sp->lo[k]) / (sp->hi[k] - sp->lo[k]);
        /* a point on a bound maps to an infinite z: start just inside */
        if (u < 1e-9)
            u = 1e-9;
        if (u > 1 - 1e-9)
            u = 1 - 1e-9;
        gsl_vector_set(z, k, log(u / (1 - u)));
    }
    if (gsl_multifit_nlinear_init(z, &fdf, w) != GSL_SUCCESS)
        goto out;
    int info;
    gsl_multifit_nlinear_driver(max_iter, 1e-12, 1e-12, 1e-14, NULL, NULL, &info, w);
    iters = gsl_multifit_nlinear_niter(w);
    const gsl_vector *zf = gsl_multifit_nlinear_position(w);
    const gsl_vector *rf = gsl_multifit_nlinear_residual(w);
    double g;
    gsl_blas_ddot(rf, rf, &g);
    if (isfinite(g) && g < *G) {
        z_to_x(&c, zf, x);
        /* re-evaluate at the returned x (the clamps of s_to_x) for an exact G */
        double g2;
        fes_ident_cost(x, ws, &g2);
        c.evals++;
        if (isfinite(g2))
            *G = g2;
    }
out:
    *evals += c.evals;
    gsl_vector_free(z);
    gsl_vector_free(c.zl);
    gsl_vector_free(c.zh);
    gsl_vector_free(c.fl);
    gsl_vector_free(c.fp);
    gsl_vector_free(c.fm);
    fes_free(c.S);
    gsl_multifit_nlinear_free(w);
    return iters;
}
