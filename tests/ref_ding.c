/*
 * ref_ding.c - see ref_ding.h.
 *
 * SPDX-License-Identifier: MIT
 */
#include "ref_ding.h"

#include <math.h>
#include <stdlib.h>

#include <gsl/gsl_errno.h>
#include <gsl/gsl_odeiv2.h>

typedef struct ref_ctx {
    const fes_params *p;
    const double *tp; /* pulse times */
    const double *w;  /* scale_i * R_i of each pulse */
    size_t np;        /* pulses delivered so far */
    size_t first;     /* pulses before this one are negligible (see rhs) */
    double wf;        /* Ding 2007: A(pd)/a_scale of the latest pulse (1 without) */
} ref_ctx;

/* A pulse older than this many tau_c adds w exp(-60) < 1e-26 w to the sum:
 * far below the 1e-12 tolerance, so the sum starts after such pulses and a
 * minutes-long session costs O(n), not O(n^2). */
#define NEGLIGIBLE_TAU_C 60.0

/* y = (C_N, F, A, tau1, Km). */
static int rhs(double t, const double y[], double dy[], void *vctx)
{
    ref_ctx *c = vctx;
    const fes_params *p = c->p;
    double sum = 0.0;
    while (c->first < c->np && t - c->tp[c->first] > NEGLIGIBLE_TAU_C * p->tau_c_ms)
        c->first++;
    for (size_t i = c->first; i < c->np; i++)
        sum += c->w[i] * exp(-(t - c->tp[i]) / p->tau_c_ms);
    dy[0] = sum / p->tau_c_ms - y[0] / p->tau_c_ms;
    double A = y[2], tau1 = y[3], Km = y[4];
    double x = y[0] / (Km + y[0]);
    dy[1] = A * c->wf * x - y[1] / (tau1 + p->tau2_ms * x);
    if (p->has_fatigue) {
        const fes_fatigue *f = &p->fatigue;
        dy[2] = -(A - p->A) / f->tau_fat_ms + f->alpha_A * y[1];
        dy[3] = -(tau1 - p->tau1_ms) / f->tau_fat_ms + f->alpha_tau1 * y[1];
        dy[4] = -(Km - p->Km) / f->tau_fat_ms + f->alpha_Km * y[1];
    } else {
        dy[2] = dy[3] = dy[4] = 0.0;
    }
    return GSL_SUCCESS;
}

int ref_integrate(gsl_odeiv2_system *sys, double *t, double t1, double y[], double tol)
{
    if (!(t1 > *t))
        return 0;
    gsl_odeiv2_driver *d =
        gsl_odeiv2_driver_alloc_y_new(sys, gsl_odeiv2_step_rk8pd, 1e-3, tol, tol);
    int s = gsl_odeiv2_driver_apply(d, t, t1, y);
    gsl_odeiv2_driver_free(d);
    return s == GSL_SUCCESS ? 0 : -1;
}

double ref_ding_r(const fes_params *p, double km_now, const double *t_ms, size_t i)
{
    if (i == 0)
        return 1.0;
    double R0 = p->R0;
    if (p->has_fatigue && p->fatigue.r0_follows_km)
        R0 = p->R0 + (km_now - p->Km);
    return 1.0 + (R0 - 1.0) * exp(-(t_ms[i] - t_ms[i - 1]) / p->tau_c_ms);
}

int ref_ding_eval(const fes_params *p, const fes_train *tr, const double *t, size_t n,
                  double *force, double *cn, double tol)
{
    gsl_set_error_handler_off();
    double *w = malloc((tr->n ? tr->n : 1) * sizeof *w);
    if (!w)
        return -1;
    ref_ctx c = {p, tr->t_ms, w, 0, 0, p->has_width ? 0.0 : 1.0};
    gsl_odeiv2_system sys = {rhs, NULL, 5, &c};
    double y[5] = {0.0, 0.0, p->A, p->tau1_ms, p->Km};
    double now = 0.0;
    int bad = 0;
    for (size_t k = 0; k < n && !bad; k++) {
        while (c.np < tr->n && tr->t_ms[c.np] <= t[k]) {
            size_t i = c.np;
            if (ref_integrate(&sys, &now, tr->t_ms[i], y, tol) < 0)
                bad = 1;
            double scale = tr->alpha[i];
            if (p->has_recruitment && tr->current_ma && !isnan(tr->current_ma[i])) {
                const fes_recruitment *r = &p->recruitment;
                scale = r->ar * (tanh(r->bs_per_ma * (tr->current_ma[i] - r->Is_ma)) + r->cr);
                if (scale < 0)
                    scale = 0;
            }
            w[i] = scale * ref_ding_r(p, y[4], tr->t_ms, i);
            if (p->has_width) {
                /* Ding et al. 2007, Eq. for A(pd), written out here */
                double pd = tr->width_us ? tr->width_us[i] : (double)NAN;
                if (isnan(pd))
                    bad = 1;
                c.wf = pd > p->width.pd0_us
                           ? 1.0 - exp(-(pd - p->width.pd0_us) / p->width.pdt_us)
                           : 0.0;
            }
            c.np++;
        }
        if (ref_integrate(&sys, &now, t[k], y, tol) < 0)
            bad = 1;
        force[k] = y[1];
        if (cn)
            cn[k] = y[0];
    }
    free(w);
    return bad ? -1 : 0;
}

/* The staircase level at t, right-continuous at the steps. */
static double stair(const double *levels, const double *dur_ms, size_t n_levels, double t)
{
    double end = 0.0;
    for (size_t i = 0; i < n_levels; i++) {
        end += dur_ms[i];
        if (t < end)
            return levels[i];
    }
    return levels[n_levels - 1];
}

int ref_ding_closed_loop(const fes_params *p, const double gains[3], double alpha_max,
                         double period_ms, const double *levels, const double *dur_ms,
                         size_t n_levels, double *force, size_t n, double *alpha,
                         size_t max_pulses, size_t *n_pulses, double tol)
{
    gsl_set_error_handler_off();
    double D = 0.0;
    for (size_t i = 0; i < n_levels; i++)
        D += dur_ms[i];
    size_t np = 0;
    while ((double)np * period_ms < D)
        np++;
    if (np > max_pulses)
        return -1;
    double *w = malloc(np * sizeof *w), *tp = malloc(np * sizeof *tp);
    if (!w || !tp) {
        free(w);
        free(tp);
        return -1;
    }
    ref_ctx c = {p, tp, w, 0, 0, 1.0};
    gsl_odeiv2_system sys = {rhs, NULL, 5, &c};
    double y[5] = {0.0, 0.0, p->A, p->tau1_ms, p->Km};
    double now = 0.0, sum_e = 0.0, e_prev = 0.0;
    int bad = 0;
    for (size_t k = 0; k < n && !bad; k++) {
        double t = (double)k;
        while (c.np < np && (double)c.np * period_ms <= t) {
            size_t i = c.np;
            tp[i] = (double)i * period_ms;
            if (ref_integrate(&sys, &now, tp[i], y, tol) < 0)
                bad = 1;
            /* Eq. 8 as printed, e(-1) = 0, then the output limits. */
            double e = stair(levels, dur_ms, n_levels, tp[i]) - y[1];
            sum_e += e;
            double u = gains[0] * e + gains[1] * sum_e + gains[2] * (e - e_prev);
            e_prev = e;
            double a = u < 0 ? 0 : u > alpha_max ? alpha_max : u;
            alpha[i] = a;
            double R = i == 0 ? 1.0 : 1.0 + (p->R0 - 1.0) * exp(-period_ms / p->tau_c_ms);
            w[i] = a * R;
            c.np++;
        }
        if (ref_integrate(&sys, &now, t, y, tol) < 0)
            bad = 1;
        force[k] = y[1];
    }
    *n_pulses = c.np;
    free(w);
    free(tp);
    return bad ? -1 : 0;
}
