/*
 * nmpc_knee.c - the NMPC's model over a window when it controls the knee
 * angle (fes_nmpc_options.angle; see nmpc_internal.h, docs/nmpc.md).
 *
 * The model is the one fes_sim integrates: the muscle and the knee as one
 * ODE (knee.c), whatever the muscle's family. A window starts from the
 * estimate (a fes_sim, copied: a value struct, so a snapshot is an
 * assignment and nothing is allocated), plays the planned pulses and
 * records the angle on the window's 1 ms grid, stopping at every grid time
 * and every pulse as the closed loop's plant does, so that the prediction
 * of what was delivered is the plant's own trajectory, bit for bit, when
 * the plant is the model.
 *
 * The derivatives d theta(t_j)/du_i are forward differences, restarted at
 * the pulse: a change of u_i changes nothing before pulse i, so the base
 * run keeps its state just before each pulse and the run with u_i + h
 * starts there (a step back at the box's top). The runs cost about N/2
 * windows instead of N. An exact
 * tangent of the coupled RK4 map (through F, theta and omega and, for each
 * family, its own states) would cost about as much per window and be
 * exact to rounding; the differences are within 1e-5 of the largest
 * derivative (the central differences of tests/test_nmpc_knee.c), far
 * below what the Gauss-Newton step needs, and serve every family the knee
 * takes, Veltink's held current included, with one code.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes_internal.h"
#include "nmpc_internal.h"

/* The forward-difference step in the scale (or width fraction): about
 * sqrt(eps) of the scales' range, so rounding (1e-16 deg) and the
 * truncation of the difference (h/2 of the second derivative) are both
 * far below the derivative's 1e-5. */
#define FD_STEP 1e-6

void fes_nmpc_knee_free(fes_nmpc_knee *k)
{
    fes_free(k->snap);
    fes_free(k->th);
    fes_free(k->tp);
    fes_free(k->S);
    fes_free(k->up);
    memset(k, 0, sizeof *k);
}

int fes_nmpc_knee_alloc(fes_nmpc_knee *k, size_t cap_n, size_t cap_m)
{
    memset(k, 0, sizeof *k);
    if (!(k->snap = fes_calloc(cap_n, sizeof *k->snap)) ||
        !(k->th = fes_calloc(cap_m, sizeof(double))) ||
        !(k->tp = fes_calloc(cap_m, sizeof(double))) ||
        !(k->S = fes_calloc(cap_m * cap_n, sizeof(double))) ||
        !(k->up = fes_calloc(cap_n, sizeof(double)))) {
        fes_nmpc_knee_free(k);
        return FES_FAIL(FES_ENOMEM);
    }
    k->cap_n = cap_n;
    k->cap_m = cap_m;
    k->width_us = FES_NAN;
    k->u_hi = FES_INF;
    return FES_OK;
}

int fes_nmpc_knee_pulse(const fes_nmpc_knee *k, const fes_nmpc_work *w, fes_sim *s, double u)
{
    if (w->by_width) /* the continuous width of the fraction: smooth in u */
        return fes_sim_pulse_w(s, w->sfix, fes_width_inverse(k->wc, u < 0 ? 0.0 : u));
    return fes_sim_pulse_w(s, u < 0 ? 0.0 : u, k->width_us);
}

/*
 * Play the window on s from pulse i (s just before it) and grid point j
 * with scales u, the angle [deg] into out[j ..]; with snap, the state
 * just before each pulse into snap[i ..]. FES_OK or FES_ERANGE.
 */
static int play(const fes_nmpc_work *w, const fes_nmpc_knee *k, fes_sim *s, const double *u,
                size_t i, size_t j, double *out, fes_sim *snap)
{
    const size_t n = w->n, m = w->m;
    while (j < m) {
        double tn = w->tg[j];
        if (i < n && w->tp[i] < tn - T_EPS)
            tn = w->tp[i];
        if (tn > s->t_ms && fes_sim_advance(s, tn) < 0)
            return FES_FAIL(FES_ERANGE);
        if (fabs(w->tg[j] - tn) <= T_EPS) {
            out[j] = fes_sim_theta_deg(s);
            j++;
        }
        if (i < n && fabs(w->tp[i] - tn) <= T_EPS) {
            if (snap)
                snap[i] = *s;
            if (fes_nmpc_knee_pulse(k, w, s, u[i]) < 0)
                return FES_FAIL(FES_ERANGE);
            i++;
        }
    }
    return FES_OK;
}

double fes_nmpc_knee_forward(fes_nmpc_work *w, double w_effort, double w_rate, const double *u,
                             double *H, double *g)
{
    fes_nmpc_knee *k = w->knee;
    const size_t n = w->n, m = w->m;
    const int sens = H != NULL || w->dfdu != NULL;
    fes_sim s = k->start;
    if (play(w, k, &s, u, 0, 0, k->th, sens ? k->snap : NULL) < 0)
        return FES_NAN;
    double cost = 0.0;
    for (size_t j = 0; j < m; j++) {
        const double f = k->th[j] + k->d, e = w->rg[j] - f;
        if (!isfinite(f))
            return FES_NAN;
        cost += e * e;
        if (w->force)
            w->force[j] = f;
    }
    if (sens) {
        /* u_i + h from pulse i on: the grid before it does not move */
        memcpy(k->up, u, n * sizeof(double));
        size_t j0 = 0;
        for (size_t i = 0; i < n; i++) {
            while (j0 < m && w->tg[j0] <= w->tp[i] + T_EPS)
                j0++;
            double *Si = k->S + i;
            for (size_t j = 0; j < j0; j++)
                Si[j * n] = 0.0;
            if (i < w->n_pin || j0 >= m) { /* fixed, or after the last grid time */
                for (size_t j = j0; j < m; j++)
                    Si[j * n] = 0.0;
                continue;
            }
            /* the pulse of snap[i] is the plan's i-th: the snapshots hold
             * only the base run's states before it */
            s = k->snap[i];
            /* into the box: at its top a step out of it may see a flat
             * model (Veltink's saturation) */
            const double h = u[i] + FD_STEP <= k->u_hi ? FD_STEP : -FD_STEP;
            k->up[i] = u[i] + h;
            int rc = play(w, k, &s, k->up, i, j0, k->tp, NULL);
            k->up[i] = u[i];
            if (rc < 0)
                return FES_NAN;
            for (size_t j = j0; j < m; j++)
                Si[j * n] = (k->tp[j] - k->th[j]) * (1.0 / h);
        }
        if (w->dfdu)
            memcpy(w->dfdu, k->S, m * n * sizeof(double));
        if (H) {
            memset(H, 0, n * n * sizeof *H);
            memset(g, 0, n * sizeof *g);
            for (size_t j = 0; j < m; j++) {
                const double e = w->rg[j] - k->th[j] - k->d;
                const double *Sj = k->S + j * n;
                for (size_t a = 0; a < n; a++) {
                    const double Sa = Sj[a];
                    if (Sa == 0.0)
                        continue;
                    g[a] -= e * Sa;
                    double *Ha = H + a * n;
                    for (size_t b = a; b < n; b++)
                        Ha[b] += Sa * Sj[b];
                }
            }
        }
    }
    return fes_nmpc_penalties(w, w_effort, w_rate, u, cost, H, g);
}
