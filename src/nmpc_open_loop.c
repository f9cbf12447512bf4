/*
 * nmpc_open_loop.c - the NMPC's model as a tool (see fes/nmpc.h,
 * docs/nmpc.md): the prediction of a window from rest with its exact
 * sensitivities, and the open-loop optimum over a whole reference (one
 * solve over every pulse, scored on the library's simulator).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/sim.h"
#include "fes_internal.h"
#include "nmpc_internal.h"

/* ---- tools ---- */

static fes_nmpc_start rest_state(const fes_params *p)
{
    fes_nmpc_start st = {.t = 0.0, .E = 0.0, .c = 0.0, .F = 0.0, .A = p->A, .tau1 = p->tau1_ms,
                .Km = p->Km, .t_prev = 0.0, .d = 0.0, .wf = p->has_width ? 0.0 : 1.0,
                .npulses = 0};
    return st;
}

int fes_nmpc_predict(const fes_params *p, double period_ms, const double *u, size_t n, size_t m,
                     double dt_max_ms, double *force, double *dfdu, fes_error *err)
{
    fes_nmpc_options o;
    fes_nmpc_options_init(&o);
    o.period_ms = period_ms;
    o.dt_max_ms = dt_max_ms;
    return fes_nmpc_predict_opts(p, &o, u, n, m, force, dfdu, err);
}

int fes_nmpc_predict_opts(const fes_params *p, const fes_nmpc_options *o, const double *u,
                          size_t n, size_t m, double *force, double *dfdu, fes_error *err)
{
    int rc = fes_params_validate(p, err);
    if (rc < 0)
        return rc;
    const double period_ms = o->period_ms, dt_max_ms = o->dt_max_ms;
    if (!(isfinite(period_ms) && period_ms > 0))
        return fes_nmpc_bad(err, "period", period_ms, "must be finite and > 0 ms");
    if (n == 0 || m == 0)
        return fes_nmpc_bad(err, "size", 0.0, "need at least one pulse and one grid point");
    if ((rc = fes_nmpc_check_options(o, 0, err)) < 0)
        return rc;
    fes_nmpc_act act;
    if ((rc = fes_nmpc_setup_actuation(p, o, &act, err)) < 0)
        return rc;
    for (size_t i = 0; i < n; i++)
        if (!(u[i] >= 0) || !isfinite(u[i]) || (act.by_width && !(u[i] < 1.0)))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 act.by_width ? "pulse %zu: width fraction %.9g must be in [0, 1)"
                                              : "pulse %zu: scale %.9g must be finite and >= 0",
                                 i + 1, u[i]);
    fes_nmpc_work w;
    if ((rc = fes_nmpc_work_alloc(&w, n, m, 0)) < 0)
        return fes_error_set(err, rc, NULL, 0, "out of memory");
    fes_nmpc_work_actuation(&w, &act);
    for (size_t i = 0; i < n; i++)
        w.tp[i] = (double)i * period_ms;
    for (size_t j = 0; j < m; j++)
        w.tg[j] = (double)(j + 1) * FES_CONTROL_GRID_MS;
    w.n = n;
    w.m = m;
    w.force = force;
    w.dfdu = dfdu;
    double cost;
    if (o->angle) {
        /* the knee from rest: the controller's window, as it plays it */
        fes_nmpc_knee k;
        if (!p->has_joint || (rc = fes_nmpc_knee_alloc(&k, n, m)) < 0) {
            fes_nmpc_work_free(&w);
            return p->has_joint ? fes_error_set(err, rc, NULL, 0, "out of memory")
                                : fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                                "nmpc on the angle: the model has no joint");
        }
        if ((rc = fes_sim_init(&k.start, p, dt_max_ms, err)) < 0) {
            fes_nmpc_knee_free(&k);
            fes_nmpc_work_free(&w);
            return rc;
        }
        fes_sim_set_i_ident(&k.start, o->i_ident_ma);
        k.width_us = o->act.pulse_width_us;
        k.act = &o->act;
        k.wc = &p->width;
        w.knee = &k;
        cost = fes_nmpc_knee_forward(&w, 0.0, 0.0, u, NULL, NULL);
        fes_nmpc_knee_free(&k);
    } else {
        fes_nmpc_start st = rest_state(p);
        cost = fes_nmpc_forward(&w, p, &st, fes_nmpc_dt_for(p, dt_max_ms), 0.0, 0.0, u,
                                dfdu ? w.H : NULL, dfdu ? w.g : NULL);
    }
    w.force = NULL;
    w.dfdu = NULL;
    fes_nmpc_work_free(&w);
    if (!isfinite(cost))
        return fes_error_set(err, FES_FAIL(FES_ERANGE), NULL, 0, "the model's state overflowed");
    return FES_OK;
}

/* MSE of scales u at pulses k T on the library's simulator, grid 0 .. D;
 * by width u are fractions, played as the widths of their inverse within
 * the limits (continuous). */
static int sim_mse(const fes_params *p, const fes_ref *ref, const fes_nmpc_options *o,
                   const fes_nmpc_act *a, const double *u, size_t n, double *mse)
{
    const double T = o->period_ms, dt = o->dt_max_ms;
    const fes_ctl_actuation *c = &o->act;
    fes_sim s;
    int rc = fes_sim_init(&s, p, dt, NULL);
    if (rc < 0)
        return rc;
    size_t ng = (size_t)floor(ref->end_ms / FES_CONTROL_GRID_MS + T_EPS) + 1;
    double sum = 0.0;
    size_t k = 0;
    for (size_t j = 0; j < ng; j++) {
        double tj = (double)j * FES_CONTROL_GRID_MS;
        while (k < n && (double)k * T <= tj + T_EPS) {
            double sc = u[k], wd = c->pulse_width_us;
            if (a->by_width) {
                sc = a->sfix;
                wd = fmin(fmax(fes_width_inverse(&p->width, u[k]), c->width_min_us),
                          c->width_max_us);
            }
            if ((rc = fes_sim_advance(&s, (double)k * T)) < 0 ||
                (rc = fes_sim_pulse_w(&s, sc, wd)) < 0)
                return rc;
            k++;
        }
        if ((rc = fes_sim_advance(&s, tj)) < 0)
            return rc;
        double e = fes_ref_eval(ref, tj) - fes_sim_force(&s);
        sum += e * e;
    }
    *mse = sum / (double)ng;
    return FES_OK;
}

int fes_nmpc_open_loop(const fes_params *p, const fes_ref *ref, const fes_nmpc_options *o,
                       double *u, size_t cap_u, fes_nmpc_open_loop_result *res, fes_error *err)
{
    fes_nmpc_options def;
    if (!o) {
        fes_nmpc_options_init(&def);
        o = &def;
    }
    memset(res, 0, sizeof *res);
    int rc = fes_params_validate(p, err);
    if (rc < 0)
        return rc;
    if (o->angle)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "open loop: the force only (not the angle)");
    if ((rc = fes_nmpc_check_options(o, 0, err)) < 0)
        return rc;
    if (!ref || ref->n == 0 || !(ref->end_ms > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "open loop reference: must have a positive duration");
    fes_nmpc_act act;
    if ((rc = fes_nmpc_setup_actuation(p, o, &act, err)) < 0)
        return rc;
    fes_nmpc_options ob = *o; /* the bounds of the actuation */
    ob.u_min = act.lo;
    ob.u_max = act.hi;
    o = &ob;
    const double T = o->period_ms, D = ref->end_ms;
    size_t n = (size_t)ceil(D / T - T_EPS);
    while (n > 0 && (double)(n - 1) * T >= D - T_EPS)
        n--;
    while ((double)n * T < D - T_EPS)
        n++;
    res->n_pulses = n;
    if (n > FES_NMPC_OPEN_LOOP_MAX_PULSES)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "open loop: %zu pulses, at most %d at once", n,
                             FES_NMPC_OPEN_LOOP_MAX_PULSES);
    if (cap_u < n)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "open loop: room for %zu scales, %zu needed", cap_u, n);
    size_t mg = (size_t)floor(D / FES_CONTROL_GRID_MS + T_EPS) + 1;
    fes_nmpc_work w;
    if ((rc = fes_nmpc_work_alloc(&w, n, mg, 0)) < 0)
        return fes_error_set(err, rc, NULL, 0, "out of memory");
    fes_gsl_quiet();
    fes_nmpc_work_actuation(&w, &act);
    for (size_t i = 0; i < n; i++) {
        w.tp[i] = (double)i * T;
        w.u[i] = fes_nmpc_clampu(o, 1.0);
    }
    for (size_t j = 0; j < mg; j++) {
        w.tg[j] = (double)j * FES_CONTROL_GRID_MS;
        w.rg[j] = fes_ref_eval(ref, w.tg[j]);
    }
    w.n = n;
    w.m = mg;
    w.u_prev = 0.0;
    fes_nmpc_start st = rest_state(p);
    double dt = fes_nmpc_dt_for(p, o->dt_max_ms), lambda = 1e-3, cost = 0.0;
    size_t ev = 0;
    size_t cap = o->max_iter < 200 ? 200 : o->max_iter;
    rc = fes_nmpc_solve(&w, p, &st, o, dt, cap, &lambda, &ev, &cost);
    if (rc >= 0) {
        memcpy(u, w.u, n * sizeof(double));
        res->cost = cost;
        res->iterations = ev;
        res->converged = rc == FES_OK;
        int r2 = sim_mse(p, ref, o, &act, u, n, &res->mse);
        if (r2 < 0)
            rc = r2;
    }
    fes_nmpc_work_free(&w);
    if (rc < 0)
        return fes_error_set(err, rc, NULL, 0, "open loop: the model's state overflowed");
    return rc;
}
