/*
 * ref_knee.c - see ref_knee.h.
 *
 * SPDX-License-Identifier: MIT
 */
#include "ref_knee.h"
#include "ref_ding.h"

#include <math.h>
#include <stdlib.h>

#include <gsl/gsl_errno.h>
#include <gsl/gsl_odeiv2.h>

typedef struct kref {
    const fes_params *p;
    const double *tp, *w; /* pulse times, scale_i R_i */
    size_t np;
    double hold_deg;
} kref;

static const double PI = 3.14159265358979323846;

/* Riener & Edrich (1999), knee, angles in degrees, N m flexing-positive. */
static double passive(double knee, double hip, double ankle)
{
    return exp(1.800 - 0.0460 * ankle - 0.0352 * knee + 0.0217 * hip) -
           exp(-3.971 - 0.0004 * ankle + 0.0495 * knee - 0.0128 * hip) - 4.820 +
           exp(2.220 - 0.150 * knee);
}

static double arm(const fes_joint *j, double th)
{
    if (!j->cubic)
        return j->moment_arm_m;
    double q = fmin(fmax(th, 0.0), 120.0 * PI / 180.0);
    return j->arm_cubic[0] + j->arm_cubic[1] * q + j->arm_cubic[2] * q * q +
           j->arm_cubic[3] * q * q * q;
}

/* Time in ms; theta in rad; omega in rad/ms. */
static int rhs(double t, const double y[], double dy[], void *vctx)
{
    kref *c = vctx;
    const fes_params *p = c->p;
    double sum = 0.0;
    for (size_t i = 0; i < c->np; i++)
        sum += c->w[i] * exp(-(t - c->tp[i]) / p->tau_c_ms);
    dy[0] = (sum - y[0]) / p->tau_c_ms;
    double A = y[2], tau1 = y[3], Km = y[4];
    double x = y[0] / (Km + y[0]);
    double s = 1.0;
    if (p->has_angle) {
        double th = p->has_joint ? y[5] * 180.0 / PI : c->hold_deg;
        double d = p->angle.theta_ref_deg - th;
        s = 1.0 + p->angle.a * d * d + p->angle.b * d;
        if (s < 0)
            s = 0;
    }
    dy[1] = A * s * x - y[1] / (tau1 + p->tau2_ms * x);
    if (p->has_fatigue) {
        const fes_fatigue *f = &p->fatigue;
        dy[2] = -(A - p->A) / f->tau_fat_ms + f->alpha_A * y[1];
        dy[3] = -(tau1 - p->tau1_ms) / f->tau_fat_ms + f->alpha_tau1 * y[1];
        dy[4] = -(Km - p->Km) / f->tau_fat_ms + f->alpha_Km * y[1];
    } else {
        dy[2] = dy[3] = dy[4] = 0.0;
    }
    if (p->has_joint) {
        const fes_joint *j = &p->joint;
        double th = y[5], om_s = y[6] * 1e3; /* rad/s */
        double tq = j->mass_kg * 9.80665 * j->com_m * cos(th) +
                    j->passive_scale * passive(th * 180.0 / PI, j->hip_deg, j->ankle_deg) -
                    j->damping_nms_per_rad * om_s - arm(j, th) * y[1];
        dy[5] = y[6];
        dy[6] = tq / j->inertia_kgm2 * 1e-6; /* rad/s^2 to rad/ms^2 */
    } else {
        dy[5] = dy[6] = 0.0;
    }
    return GSL_SUCCESS;
}


int ref_knee_eval(const fes_params *p, const fes_train *tr, double hold_deg, const double *t,
                  size_t n, double *force, double *theta_deg, double tol)
{
    gsl_set_error_handler_off();
    double *w = malloc((tr->n ? tr->n : 1) * sizeof *w);
    if (!w)
        return -1;
    kref c = {p, tr->t_ms, w, 0, isnan(hold_deg) && p->has_angle ? p->angle.theta_ref_deg
                                                                 : hold_deg};
    gsl_odeiv2_system sys = {rhs, NULL, 7, &c};
    double y[7] = {0.0, 0.0, p->A, p->tau1_ms, p->Km, 0.0, 0.0};
    if (p->has_joint) {
        y[5] = p->joint.theta0_deg * PI / 180.0;
        y[6] = p->joint.omega0_deg_s * PI / 180.0 * 1e-3;
    }
    double now = 0.0;
    int bad = 0;
    for (size_t k = 0; k < n && !bad; k++) {
        while (c.np < tr->n && tr->t_ms[c.np] <= t[k]) {
            size_t i = c.np;
            if (ref_integrate(&sys, &now, tr->t_ms[i], y, tol) < 0)
                bad = 1;
            w[i] = tr->alpha[i] * ref_ding_r(p, y[4], tr->t_ms, i);
            c.np++;
        }
        if (ref_integrate(&sys, &now, t[k], y, tol) < 0)
            bad = 1;
        force[k] = y[1];
        if (theta_deg)
            theta_deg[k] = p->has_joint ? y[5] * 180.0 / PI : c.hold_deg;
    }
    free(w);
    return bad ? -1 : 0;
}

/* Veltink and Riener, y = (a, mu, theta, omega [rad/ms]); the input u in
 * the context. */
typedef struct vref {
    const fes_params *p;
    double u;
} vref;

static int vrhs(double t, const double y[], double dy[], void *vctx)
{
    (void)t;
    const vref *c = vctx;
    const fes_params *p = c->p;
    double a = y[0], mu = y[1];
    dy[0] = (c->u - a) / p->veltink.Ta_ms;
    dy[1] = 0.0;
    if (p->has_riener)
        dy[1] = (p->riener.mu_min - mu) * a / p->riener.T_fat_ms +
                (1.0 - mu) * (1.0 - a) / p->riener.T_rec_ms;
    double F = p->veltink.Fmax_n * a * mu;
    if (p->has_joint) {
        const fes_joint *j = &p->joint;
        double th = y[2];
        double tq = j->mass_kg * 9.80665 * j->com_m * cos(th) +
                    j->passive_scale * passive(th * 180.0 / PI, j->hip_deg, j->ankle_deg) -
                    j->damping_nms_per_rad * y[3] * 1e3 - arm(j, th) * F;
        dy[2] = y[3];
        dy[3] = tq / j->inertia_kgm2 * 1e-6;
    } else {
        dy[2] = dy[3] = 0.0;
    }
    return GSL_SUCCESS;
}

int ref_knee_veltink(const fes_params *p, size_t nseg, const double *t0, const double *t1,
                     const double *cur_ma, const double *t, size_t n, double *force,
                     double *theta_deg, double *act, double tol)
{
    gsl_set_error_handler_off();
    vref c = {p, 0.0};
    gsl_odeiv2_system sys = {vrhs, NULL, 4, &c};
    double y[4] = {0.0, 1.0, 0.0, 0.0};
    if (p->has_joint) {
        y[2] = p->joint.theta0_deg * PI / 180.0;
        y[3] = p->joint.omega0_deg_s * PI / 180.0 * 1e-3;
    }
    double now = 0.0;
    size_t s = 0;
    for (size_t k = 0; k < n; k++) {
        /* segment boundaries up to t[k], each a restart with the new input */
        for (;;) {
            while (s < nseg && now >= t1[s])
                s++;
            int in = s < nseg && now >= t0[s];
            double next = s < nseg ? (in ? t1[s] : t0[s]) : INFINITY;
            c.u = 0.0;
            if (in) {
                double u =
                    (cur_ma[s] - p->veltink.I_th_ma) / (p->veltink.I_sat_ma - p->veltink.I_th_ma);
                c.u = u < 0 ? 0 : u > 1 ? 1 : u;
            }
            if (!(next <= t[k]))
                break;
            if (ref_integrate(&sys, &now, next, y, tol) < 0)
                return -1;
            now = next;
        }
        if (ref_integrate(&sys, &now, t[k], y, tol) < 0)
            return -1;
        force[k] = p->veltink.Fmax_n * y[0] * y[1];
        if (theta_deg)
            theta_deg[k] = y[2] * 180.0 / PI;
        if (act)
            act[k] = y[0];
    }
    return 0;
}
