/*
 * nmpc_window.c - the NMPC's model over a window and its exact
 * sensitivities (see nmpc_internal.h, docs/nmpc.md).
 *
 * One routine, fes_nmpc_forward(), plays a window (a start state, pulses at given
 * times with scales u, grid points with reference values) on the model and
 * returns the cost J(u), with, on request, the Gauss-Newton normal
 * equations: H = S^T S + penalties and g = -S^T e + penalties, where
 * S_ji = dF(t_j)/du_i. S is exact for the discrete model: C_N is linear in
 * the scales, so pulse i's unit calcium response (E_i, c_i) evolves by the
 * same exact decay as the state's, and the force's sensitivity to u_i
 * follows the RK4 stages of the variational equation
 *     dS/dt = f_F(c, F) S + f_c(c, F) c_i,
 * evaluated at the state's own stage values: that is the derivative of the
 * RK4 map itself, not of the ODE (so finite differences of the prediction
 * agree to rounding). By width the scales are the width fractions q_i of a
 * Ding 2007 model: the force equation has A q for A, q that of the last
 * pulse, the calcium does not depend on q, and the sensitivity to q_i is
 *     dS/dt = f_F S + A x   while pulse i is the last one, f_F S after,
 * through the same RK4 stages.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "ding_force.h"
#include "fes_internal.h"
#include "nmpc_internal.h"

/* ---- workspace ---- */

void fes_nmpc_work_free(fes_nmpc_work *w)
{
    double **d[] = {&w->tp, &w->tg, &w->rg, &w->u,  &w->ut, &w->dl, &w->H,  &w->Ht,
                    &w->B,  &w->g,  &w->gt, &w->bf, &w->xf, &w->lo, &w->hi, &w->Ei,
                    &w->ci, &w->S,  &w->force};
    for (size_t i = 0; i < sizeof d / sizeof d[0]; i++) {
        fes_free(*d[i]);
        *d[i] = NULL;
    }
    fes_free(w->fidx);
    fes_free(w->state);
    w->fidx = NULL;
    w->state = NULL;
    w->cap_n = w->cap_m = 0;
}

int fes_nmpc_work_alloc(fes_nmpc_work *w, size_t cap_n, size_t cap_m, int with_force)
{
    memset(w, 0, sizeof *w);
    double **vn[] = {&w->tp, &w->u,  &w->ut, &w->dl, &w->g,  &w->gt, &w->bf,
                     &w->xf, &w->lo, &w->hi, &w->Ei, &w->ci, &w->S};
    for (size_t i = 0; i < sizeof vn / sizeof vn[0]; i++)
        if (!(*vn[i] = fes_calloc(cap_n, sizeof(double))))
            goto fail;
    double **vnn[] = {&w->H, &w->Ht, &w->B};
    for (size_t i = 0; i < sizeof vnn / sizeof vnn[0]; i++)
        if (!(*vnn[i] = fes_calloc(cap_n * cap_n, sizeof(double))))
            goto fail;
    if (!(w->tg = fes_calloc(cap_m, sizeof(double))) ||
        !(w->rg = fes_calloc(cap_m, sizeof(double))) ||
        !(w->fidx = fes_calloc(cap_n, sizeof(size_t))) ||
        !(w->state = fes_calloc(cap_n, sizeof(int))))
        goto fail;
    if (with_force && !(w->force = fes_calloc(cap_m, sizeof(double))))
        goto fail;
    w->cap_n = cap_n;
    w->cap_m = cap_m;
    w->hc = -1.0;
    return FES_OK;
fail:
    fes_nmpc_work_free(w);
    return FES_FAIL(FES_ENOMEM);
}

/* ---- the model over a window ---- */

/* dF/dt and its partial derivatives in F and c (fes_ding_force_partials_at,
 * the reciprocal form); x goes to *xo. */
static inline double fstage(double A, double tau1, double tau2, double Km, double c, double F,
                            double *fF, double *fc, double *xo)
{
    fes_ding_force_partials d;
    const double f = fes_ding_force_partials_at(A, tau1, tau2, Km, c, F, &d);
    *fF = d.dF;
    *fc = d.dc;
    *xo = d.x;
    return f;
}

/*
 * Play the window from st with scales u. Returns the cost J (or NaN if the
 * state went non-finite). With H and g non-NULL, fills the (half) normal
 * equations: g = J'/2, H = the Gauss-Newton Hessian / 2, full symmetric.
 */
double fes_nmpc_forward(fes_nmpc_work *w, const fes_params *p, const fes_nmpc_start *st,
                        double dt_max, double w_effort, double w_rate, const double *u, double *H,
                        double *g)
{
    const size_t n = w->n, m = w->m;
    const double tau2 = p->tau2_ms, itc = 1.0 / p->tau_c_ms;
    const int fat = p->has_fatigue;
    const double ifat = fat ? 1.0 / p->fatigue.tau_fat_ms : 0.0;
    const int r0km = fat && p->fatigue.r0_follows_km;
    const int sens = H != NULL;
    double t = st->t, E = st->E, c = st->c, F = st->F, A = st->A, tau1 = st->tau1, Km = st->Km;
    double t_prev = st->t_prev;
    const int byw = w->by_width;
    double q = st->wf; /* the width fraction the last pulse set */
    size_t npulses = st->npulses;
    size_t i = 0, j = 0, lo = 0, hi = 0;
    double cost = 0.0;
    if (sens) {
        memset(H, 0, n * n * sizeof *H);
        memset(g, 0, n * sizeof *g);
    }
    while (j < m) {
        double tn = w->tg[j];
        if (i < n && w->tp[i] < tn - T_EPS)
            tn = w->tp[i];
        /* integrate to tn in even steps of at most dt_max */
        double span = tn - t;
        if (span > T_EPS) {
            double ns = ceil(span / dt_max * (1.0 - 1e-12));
            double h = span / ns;
            if (h != w->hc) {
                w->hc = h;
                w->dech = exp(-0.5 * h * itc);
                w->dec = w->dech * w->dech;
            }
            const double dec = w->dec, dech = w->dech, ht = h * itc, hh = 0.5 * h,
                         h6 = h / 6.0;
            for (double s = 0; s < ns; s++) {
                const double c0 = c, ch = fes_ding_cn_after(c0, 0.5 * E, ht, dech),
                             c1 = fes_ding_cn_after(c0, E, ht, dec);
                double fF1, fF2, fF3, fF4, fc1, fc2, fc3, fc4;
                /* fq: the stage's partial in q, A x (by width) */
                double fq1, fq2, fq3, fq4;
                if (!fat) {
                    const double Aq = A * q;
                    double k1 = fstage(Aq, tau1, tau2, Km, c0, F, &fF1, &fc1, &fq1);
                    double F2 = F + hh * k1;
                    double k2 = fstage(Aq, tau1, tau2, Km, ch, F2, &fF2, &fc2, &fq2);
                    double F3 = F + hh * k2;
                    double k3 = fstage(Aq, tau1, tau2, Km, ch, F3, &fF3, &fc3, &fq3);
                    double F4 = F + h * k3;
                    double k4 = fstage(Aq, tau1, tau2, Km, c1, F4, &fF4, &fc4, &fq4);
                    F += h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
                    fq1 *= A;
                    fq2 *= A;
                    fq3 *= A;
                    fq4 *= A;
                } else {
                    /* (F, A, tau1, Km) by RK4, as src/sim.c; the force's
                     * partials at each stage's own values. */
                    const fes_fatigue *fa = &p->fatigue;
                    double y0[4] = {F, A, tau1, Km}, ys[4], k[4][4];
                    const double cs[4] = {c0, ch, ch, c1}, as[4] = {0.0, hh, hh, h};
                    double *fFs[4] = {&fF1, &fF2, &fF3, &fF4}, *fcs[4] = {&fc1, &fc2, &fc3, &fc4};
                    double *fqs[4] = {&fq1, &fq2, &fq3, &fq4};
                    for (int sg = 0; sg < 4; sg++) {
                        for (int r = 0; r < 4; r++)
                            ys[r] = y0[r] + (sg ? as[sg] * k[sg - 1][r] : 0.0);
                        k[sg][0] = fstage(ys[1] * q, ys[2], tau2, ys[3], cs[sg], ys[0], fFs[sg],
                                         fcs[sg], fqs[sg]);
                        *fqs[sg] *= ys[1];
                        k[sg][1] = fes_ding_fatigue_rate(ys[1], p->A, ifat, fa->alpha_A, ys[0]);
                        k[sg][2] =
                            fes_ding_fatigue_rate(ys[2], p->tau1_ms, ifat, fa->alpha_tau1, ys[0]);
                        k[sg][3] = fes_ding_fatigue_rate(ys[3], p->Km, ifat, fa->alpha_Km, ys[0]);
                    }
                    double y1[4];
                    for (int r = 0; r < 4; r++)
                        y1[r] = y0[r] + h6 * (k[0][r] + 2.0 * k[1][r] + 2.0 * k[2][r] + k[3][r]);
                    F = y1[0];
                    A = y1[1];
                    tau1 = y1[2];
                    Km = y1[3];
                }
                if (sens && byw) {
                    /* only the last pulse's q drives the force; the others'
                     * sensitivities decay */
                    for (size_t l = lo; l < hi; l++) {
                        const double on = l + 1 == hi ? 1.0 : 0.0, Sl = w->S[l];
                        const double s1 = fF1 * Sl + on * fq1;
                        const double s2 = fF2 * (Sl + hh * s1) + on * fq2;
                        const double s3 = fF3 * (Sl + hh * s2) + on * fq3;
                        const double s4 = fF4 * (Sl + h * s3) + on * fq4;
                        w->S[l] = Sl + h6 * (s1 + 2.0 * s2 + 2.0 * s3 + s4);
                    }
                    while (lo + 1 < hi && fabs(w->S[lo]) < S_NEGLIGIBLE)
                        lo++;
                } else if (sens) {
                    for (size_t l = lo; l < hi; l++) {
                        const double Sl = w->S[l], e0 = w->Ei[l], d0 = w->ci[l];
                        const double dh = fes_ding_cn_after(d0, 0.5 * e0, ht, dech),
                                     d1 = fes_ding_cn_after(d0, e0, ht, dec);
                        const double s1 = fF1 * Sl + fc1 * d0;
                        const double s2 = fF2 * (Sl + hh * s1) + fc2 * dh;
                        const double s3 = fF3 * (Sl + hh * s2) + fc3 * dh;
                        const double s4 = fF4 * (Sl + h * s3) + fc4 * d1;
                        w->S[l] = Sl + h6 * (s1 + 2.0 * s2 + 2.0 * s3 + s4);
                        w->ci[l] = d1;
                        w->Ei[l] = e0 * dec;
                    }
                    while (lo < hi && fabs(w->S[lo]) < S_NEGLIGIBLE &&
                           w->ci[lo] < C_NEGLIGIBLE && w->Ei[lo] < C_NEGLIGIBLE)
                        lo++;
                }
                c = c1 < 1e-200 ? 0.0 : c1;
                E = E * dec < 1e-200 ? 0.0 : E * dec;
            }
            if (!isfinite(F) || !isfinite(A))
                return FES_NAN;
        }
        t = tn;
        if (fabs(w->tg[j] - tn) <= T_EPS) {
            double f = F + st->d;
            double e = w->rg[j] - f;
            cost += e * e;
            if (w->force)
                w->force[j] = f;
            if (sens) {
                for (size_t a = lo; a < hi; a++) {
                    const double Sa = w->S[a];
                    g[a] -= e * Sa;
                    double *Ha = H + a * n;
                    for (size_t b = a; b < hi; b++)
                        Ha[b] += Sa * w->S[b];
                }
                if (w->dfdu)
                    for (size_t a = 0; a < n; a++)
                        w->dfdu[j * n + a] = (a >= lo && a < hi) ? w->S[a] : 0.0;
            }
            j++;
        }
        if (i < n && fabs(w->tp[i] - tn) <= T_EPS) {
            double R = 1.0;
            if (npulses > 0) {
                R = fes_ding_R(fes_ding_R0(p->R0, p->Km, Km, r0km), exp(-(t - t_prev) * itc));
            }
            if (byw) {
                E += w->sfix * R;
                q = u[i];
            } else {
                E += u[i] * R;
                q = w->qfix;
            }
            if (sens) {
                w->Ei[i] = byw ? 0.0 : R;
                w->ci[i] = 0.0;
                w->S[i] = 0.0;
                hi = i + 1;
            }
            t_prev = t;
            npulses++;
            i++;
        }
    }
    return fes_nmpc_penalties(w, w_effort, w_rate, u, cost, sens ? H : NULL, g);
}

double fes_nmpc_penalties(const fes_nmpc_work *w, double w_effort, double w_rate,
                          const double *u, double cost, double *H, double *g)
{
    const size_t n = w->n;
    const int sens = H != NULL;
    for (size_t a = 0; a < n; a++) {
        double du = u[a] - (a ? u[a - 1] : w->u_prev);
        cost += w_effort * u[a] * u[a] + w_rate * du * du;
        if (sens) {
            g[a] += w_effort * u[a] + w_rate * du;
            H[a * n + a] += w_effort + w_rate;
            if (a) {
                g[a - 1] -= w_rate * du;
                H[(a - 1) * n + a - 1] += w_rate;
                H[(a - 1) * n + a] -= w_rate;
            }
        }
    }
    if (sens)
        for (size_t a = 0; a < n; a++)
            for (size_t b = 0; b < a; b++)
                H[a * n + b] = H[b * n + a];
    return cost;
}
