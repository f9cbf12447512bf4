/*
 * nmpc_solve.c - the NMPC's bounded subproblem and its Levenberg-Marquardt
 * (see nmpc_internal.h, docs/nmpc.md).
 *
 * fes_nmpc_solve() is a projected Levenberg-Marquardt method: each iteration solves
 * the box-constrained quadratic model (H + lambda diag H) by an active set
 * with GSL's Cholesky factorisation of the free block, then evaluates the
 * model at the new point, accepting it if the cost fell. The number of
 * evaluations is capped, so a decision has a bounded time.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>

#include <gsl/gsl_errno.h>
#include <gsl/gsl_linalg.h>

#include "fes_internal.h"
#include "nmpc_internal.h"

/* ---- the bounded quadratic subproblem ---- */

/* Solve B_FF x = rhs for the free set by Cholesky; 0 or -1 (not positive
 * definite). */
static int chol_solve(fes_nmpc_work *w, size_t nf)
{
    gsl_matrix_view Bv = gsl_matrix_view_array(w->B, nf, nf);
    gsl_vector_view bv = gsl_vector_view_array(w->bf, nf);
    gsl_vector_view xv = gsl_vector_view_array(w->xf, nf);
    if (gsl_linalg_cholesky_decomp1(&Bv.matrix) != GSL_SUCCESS)
        return -1;
    if (gsl_linalg_cholesky_solve(&Bv.matrix, &bv.vector, &xv.vector) != GSL_SUCCESS)
        return -1;
    return 0;
}

/*
 * min 1/2 d' M d + g' d subject to lo <= d <= hi (lo <= 0 <= hi), with
 * M = H + lambda diag(H) + jitter: active-set iterations (fix the variables
 * that leave their box, release those whose multiplier has the wrong sign),
 * a bounded number of them. d is always feasible. Returns 0, or -1 if a
 * factorisation failed (the caller raises lambda).
 */
static int box_qp(fes_nmpc_work *w, double lambda, double *d)
{
    const size_t n = w->n;
    const double *H = w->H, *g = w->g;
    double dmax = 0.0;
    for (size_t a = 0; a < n; a++)
        dmax = fmax(dmax, H[a * n + a]);
    const double jitter = 1e-12 * (1.0 + dmax);
    for (size_t a = 0; a < n; a++) {
        d[a] = 0.0;
        w->state[a] = 0;
        if (a < w->n_pin)
            w->state[a] = -1; /* lo = hi = 0: never released */
        else if (w->lo[a] >= 0 && g[a] > 0)
            w->state[a] = -1;
        else if (w->hi[a] <= 0 && g[a] < 0)
            w->state[a] = 1;
    }
    for (size_t it = 0; it < 3 * n + 3; it++) {
        size_t nf = 0;
        for (size_t a = 0; a < n; a++)
            if (!w->state[a])
                w->fidx[nf++] = a;
        for (size_t r = 0; r < nf; r++) {
            size_t a = w->fidx[r];
            double s = -g[a];
            for (size_t b = 0; b < n; b++)
                if (w->state[b])
                    s -= H[a * n + b] * d[b];
            w->bf[r] = s;
            for (size_t q = 0; q < nf; q++) {
                size_t b = w->fidx[q];
                w->B[r * nf + q] = H[a * n + b] + (a == b ? lambda * H[a * n + a] + jitter : 0.0);
            }
        }
        if (nf && chol_solve(w, nf) < 0)
            return -1;
        int clipped = 0;
        for (size_t r = 0; r < nf; r++) {
            size_t a = w->fidx[r];
            double x = w->xf[r];
            if (x <= w->lo[a]) {
                d[a] = w->lo[a];
                w->state[a] = -1;
                clipped = 1;
            } else if (x >= w->hi[a]) {
                d[a] = w->hi[a];
                w->state[a] = 1;
                clipped = 1;
            } else {
                d[a] = x;
            }
        }
        if (clipped)
            continue;
        /* Every free variable inside its box: release the fixed one whose
         * multiplier says the cost falls by leaving the bound. */
        size_t rel = n;
        double worst = 0.0;
        for (size_t a = w->n_pin; a < n; a++) {
            if (!w->state[a])
                continue;
            double gr = g[a] + lambda * H[a * n + a] * d[a];
            for (size_t b = 0; b < n; b++)
                gr += H[a * n + b] * d[b];
            double v = w->state[a] < 0 ? -gr : gr; /* > 0: wants to move inside */
            if (v > worst) {
                worst = v;
                rel = a;
            }
        }
        if (rel == n)
            break;
        w->state[rel] = 0;
    }
    return 0;
}

/* One evaluation of the window: the knee's in angle mode, else the
 * muscle's (whose bits the force loop keeps). */
static double evaluate(fes_nmpc_work *w, const fes_params *p, const fes_nmpc_start *st,
                       const fes_nmpc_options *o, double dt, const double *u, double *H,
                       double *g)
{
    if (w->knee)
        return fes_nmpc_knee_forward(w, o->w_effort, o->w_rate, u, H, g);
    return fes_nmpc_forward(w, p, st, dt, o->w_effort, o->w_rate, u, H, g);
}

/*
 * Optimise w->u (warm start, inside the bounds) for at most max_eval
 * evaluations. Returns FES_OK (converged), FES_MAXITER or FES_ERANGE.
 */
int fes_nmpc_solve(fes_nmpc_work *w, const fes_params *p, const fes_nmpc_start *st,
                   const fes_nmpc_options *o, double dt, size_t max_eval, double *lambda,
                   size_t *evals, double *cost_out)
{
    const size_t n = w->n;
    double cost = evaluate(w, p, st, o, dt, w->u, w->H, w->g);
    size_t ev = 1;
    int rc = FES_MAXITER;
    if (!isfinite(cost)) {
        *evals = ev;
        return FES_FAIL(FES_ERANGE);
    }
    double lam = *lambda;
    for (;;) {
        for (size_t a = 0; a < n; a++) {
            w->lo[a] = a < w->n_pin ? 0.0 : o->u_min - w->u[a];
            w->hi[a] = a < w->n_pin ? 0.0 : o->u_max - w->u[a];
        }
        if (box_qp(w, lam, w->dl) < 0) {
            lam = lam * 10.0 + 1e-6;
            if (lam > 1e12)
                break;
            continue;
        }
        double step = 0.0;
        for (size_t a = 0; a < n; a++)
            step = fmax(step, fabs(w->dl[a]));
        if (step <= o->tol_u) {
            rc = FES_OK;
            break;
        }
        if (ev >= max_eval)
            break;
        for (size_t a = 0; a < n; a++) {
            double v = w->u[a] + w->dl[a];
            w->ut[a] = a < w->n_pin ? w->u[a] : fes_nmpc_clampu(o, v);
        }
        double ct = evaluate(w, p, st, o, dt, w->ut, w->Ht, w->gt);
        ev++;
        if (isfinite(ct) && ct < cost) {
            double *s;
            s = w->u, w->u = w->ut, w->ut = s;
            s = w->H, w->H = w->Ht, w->Ht = s;
            s = w->g, w->g = w->gt, w->gt = s;
            double drop = cost - ct;
            cost = ct;
            lam = fmax(lam * 0.25, 1e-9);
            if (drop <= 1e-12 * (1.0 + cost) && step <= 10.0 * o->tol_u) {
                rc = FES_OK;
                break;
            }
        } else {
            lam = lam * 8.0 + 1e-6;
        }
    }
    /* The quantities the failed trial wrote are discarded; H and g match u. */
    *lambda = fmin(fmax(lam, 1e-9), 1e3);
    *evals = ev;
    *cost_out = cost;
    return rc;
}
