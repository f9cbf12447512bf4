/*
 * estimator.c - extended Kalman filter on the controller's muscle model
 * (see fes/estimator.h, docs/nmpc.md).
 *
 * Between measurements the state (F, A, tau1, Km) is integrated by RK4 on
 * the exact C_N, as src/sim.c does, and its tangent Phi = dz(t+h)/dz(t) by
 * the same RK4 stages applied to the variational equations, which is the
 * exact derivative of the discrete step. d is a random walk (Phi row 1).
 * With a width block the force equation has A q for A, q the width
 * fraction of the last pulse (known: the pulses bring it), so A is a_scale,
 * on which Ding 2007's fatigue acts, and its estimate stays a_scale's.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "ding_force.h"
#include "fes/estimator.h"
#include "fes/sim.h"
#include "fes_internal.h"

#define N FES_EST_DIM
#define NS 4 /* integrated states: F, A, tau1, Km */

void fes_estimator_options_init(fes_estimator_options *o)
{
    o->meas_sd_n = 1.0;
    o->q_force = 0.5;
    o->q_dist = 0.05;
    o->d0_sd_n = 2.0;
    o->estimate_params = -1;
    o->q_param_rel = 1e-7;
    o->p0_param_rel = 0.05;
    o->dt_max_ms = 0.0;
}

static int bad(fes_error *err, const char *name, double v, const char *unit, const char *why)
{
    return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "estimator %s = %.9g%s%s: %s", name,
                         v, *unit ? " " : "", unit, why);
}

static int check_options(const fes_estimator_options *o, fes_error *err)
{
    if (!(isfinite(o->meas_sd_n) && o->meas_sd_n > 0))
        return bad(err, "measurement sd", o->meas_sd_n, "N", "must be finite and > 0");
    if (!(isfinite(o->q_force) && o->q_force >= 0))
        return bad(err, "q_force", o->q_force, "N^2/ms", "must be finite and >= 0");
    if (!(isfinite(o->q_dist) && o->q_dist >= 0))
        return bad(err, "q_dist", o->q_dist, "N^2/ms", "must be finite and >= 0");
    if (!(isfinite(o->d0_sd_n) && o->d0_sd_n >= 0))
        return bad(err, "d0 sd", o->d0_sd_n, "N", "must be finite and >= 0");
    if (o->estimate_params < -1 || o->estimate_params > 1)
        return bad(err, "estimate_params", o->estimate_params, "", "must be -1, 0 or 1");
    if (!(isfinite(o->q_param_rel) && o->q_param_rel >= 0))
        return bad(err, "q_param_rel", o->q_param_rel, "1/ms", "must be finite and >= 0");
    if (!(isfinite(o->p0_param_rel) && o->p0_param_rel >= 0))
        return bad(err, "p0_param_rel", o->p0_param_rel, "", "must be finite and >= 0");
    if (isnan(o->dt_max_ms) || (o->dt_max_ms > 0 && !(o->dt_max_ms >= FES_SIM_DT_MIN_MS &&
                                                       isfinite(o->dt_max_ms))))
        return bad(err, "step", o->dt_max_ms, "ms", "must be <= 0 (default) or finite and >= 1e-4");
    return FES_OK;
}

int fes_estimator_init(fes_estimator *e, const fes_params *p, const fes_estimator_options *o,
                       fes_error *err)
{
    fes_estimator_options def;
    if (!o) {
        fes_estimator_options_init(&def);
        o = &def;
    }
    int rc = fes_params_validate(p, err);
    if (rc < 0)
        return rc;
    if ((rc = check_options(o, err)) < 0)
        return rc;
    memset(e, 0, sizeof *e);
    e->p = *p;
    e->o = *o;
    e->dt_max_ms = o->dt_max_ms > 0 ? o->dt_max_ms : fes_sim_default_dt(p);
    e->est_params = o->estimate_params < 0 ? p->has_fatigue : o->estimate_params;
    fes_estimator_reset(e);
    return FES_OK;
}

void fes_estimator_reset(fes_estimator *e)
{
    const fes_params *p = &e->p;
    e->t_ms = 0.0;
    e->E = e->cn = 0.0;
    e->t_prev_ms = 0.0;
    e->n_pulses = 0;
    e->last_R = e->last_scale = 0.0;
    e->wf = p->has_width ? 0.0 : 1.0; /* no pulse has set A yet (as fes_sim) */
    e->z[FES_EST_F] = 0.0;
    e->z[FES_EST_A] = p->A;
    e->z[FES_EST_TAU1] = p->tau1_ms;
    e->z[FES_EST_KM] = p->Km;
    e->z[FES_EST_D] = 0.0;
    memset(e->P, 0, sizeof e->P);
    if (e->est_params) {
        double r = e->o.p0_param_rel;
        e->P[FES_EST_A * N + FES_EST_A] = (r * p->A) * (r * p->A);
        e->P[FES_EST_TAU1 * N + FES_EST_TAU1] = (r * p->tau1_ms) * (r * p->tau1_ms);
        e->P[FES_EST_KM * N + FES_EST_KM] = (r * p->Km) * (r * p->Km);
    }
    e->P[FES_EST_D * N + FES_EST_D] = e->o.d0_sd_n * e->o.d0_sd_n;
    e->innovation_n = 0.0;
    e->n_updates = 0;
}

/* Right-hand side of (F, A, tau1, Km) at calcium c, and its Jacobian J
 * (row-major NS x NS) when J is not NULL. Without fatigue the parameters
 * are constant. */
static void rhs(const fes_estimator *e, double c, const double y[NS], double dy[NS], double *J)
{
    const fes_params *p = &e->p;
    const double wf = e->wf;
    dy[0] = fes_ding_force_rate(y[1] * wf, y[2], p->tau2_ms, y[3], c, y[0]);
    int fat = p->has_fatigue;
    double ifat = fat ? 1.0 / p->fatigue.tau_fat_ms : 0.0;
    if (fat) {
        const fes_fatigue *fa = &p->fatigue;
        dy[1] = fes_ding_fatigue_rate(y[1], p->A, ifat, fa->alpha_A, y[0]);
        dy[2] = fes_ding_fatigue_rate(y[2], p->tau1_ms, ifat, fa->alpha_tau1, y[0]);
        dy[3] = fes_ding_fatigue_rate(y[3], p->Km, ifat, fa->alpha_Km, y[0]);
    } else {
        dy[1] = dy[2] = dy[3] = 0.0;
    }
    if (!J)
        return;
    memset(J, 0, NS * NS * sizeof *J);
    fes_ding_force_partials d;
    (void)fes_ding_force_partials_at(y[1] * wf, y[2], p->tau2_ms, y[3], c, y[0], &d);
    J[0] = d.dF;
    J[1] = wf * d.dA; /* the force equation's A is y[1] wf */
    J[2] = d.dtau1;
    J[3] = d.dKm;
    if (fat) {
        J[1 * NS + 0] = p->fatigue.alpha_A;
        J[1 * NS + 1] = -ifat;
        J[2 * NS + 0] = p->fatigue.alpha_tau1;
        J[2 * NS + 2] = -ifat;
        J[3 * NS + 0] = p->fatigue.alpha_Km;
        J[3 * NS + 3] = -ifat;
    }
}

/* C = A B for NS x NS matrices. */
static void mul4(const double *A, const double *B, double *C)
{
    for (int i = 0; i < NS; i++)
        for (int j = 0; j < NS; j++) {
            double s = 0.0;
            for (int k = 0; k < NS; k++)
                s += A[i * NS + k] * B[k * NS + j];
            C[i * NS + j] = s;
        }
}

/* One RK4 step of h with its tangent Phi (NS x NS). */
static void step(fes_estimator *e, double h)
{
    const double itc = 1.0 / e->p.tau_c_ms;
    const double dech = exp(-0.5 * h * itc), dec = dech * dech;
    const double c0 = e->cn, E = e->E, ht = h * itc;
    const double ch = fes_ding_cn_after(c0, 0.5 * E, ht, dech);
    const double c1 = fes_ding_cn_after(c0, E, ht, dec);
    double y[NS] = {e->z[0], e->z[1], e->z[2], e->z[3]};
    double k1[NS], k2[NS], k3[NS], k4[NS], yt[NS];
    double J1[NS * NS], J2[NS * NS], J3[NS * NS], J4[NS * NS];
    double T1[NS * NS], T2[NS * NS], T3[NS * NS], T4[NS * NS], M[NS * NS];
    rhs(e, c0, y, k1, J1);
    for (int i = 0; i < NS; i++)
        yt[i] = y[i] + 0.5 * h * k1[i];
    rhs(e, ch, yt, k2, J2);
    for (int i = 0; i < NS; i++)
        yt[i] = y[i] + 0.5 * h * k2[i];
    rhs(e, ch, yt, k3, J3);
    for (int i = 0; i < NS; i++)
        yt[i] = y[i] + h * k3[i];
    rhs(e, c1, yt, k4, J4);
    /* Tangent stages: T1 = J1, T2 = J2 (I + h/2 T1), T3 = J3 (I + h/2 T2),
     * T4 = J4 (I + h T3); Phi = I + h/6 (T1 + 2 T2 + 2 T3 + T4). */
    memcpy(T1, J1, sizeof T1);
    for (int i = 0; i < NS * NS; i++)
        M[i] = 0.5 * h * T1[i] + (i % (NS + 1) == 0);
    mul4(J2, M, T2);
    for (int i = 0; i < NS * NS; i++)
        M[i] = 0.5 * h * T2[i] + (i % (NS + 1) == 0);
    mul4(J3, M, T3);
    for (int i = 0; i < NS * NS; i++)
        M[i] = h * T3[i] + (i % (NS + 1) == 0);
    mul4(J4, M, T4);
    double Phi[N * N];
    memset(Phi, 0, sizeof Phi);
    for (int i = 0; i < NS; i++)
        for (int j = 0; j < NS; j++)
            Phi[i * N + j] = (i == j) + h / 6.0 *
                                            (T1[i * NS + j] + 2.0 * T2[i * NS + j] +
                                             2.0 * T3[i * NS + j] + T4[i * NS + j]);
    Phi[FES_EST_D * N + FES_EST_D] = 1.0;
    for (int i = 0; i < NS; i++)
        e->z[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    e->cn = c1 < 1e-200 ? 0.0 : c1;
    e->E = E * dec < 1e-200 ? 0.0 : E * dec;

    /* P <- Phi P Phi^T + Q h; parameters that are not estimated keep a
     * zero variance (their rows of Phi P vanish with P's). */
    double PP[N * N], Pn[N * N];
    for (int i = 0; i < N; i++)
        for (int j = 0; j < N; j++) {
            double s = 0.0;
            for (int k = 0; k < N; k++)
                s += Phi[i * N + k] * e->P[k * N + j];
            PP[i * N + j] = s;
        }
    for (int i = 0; i < N; i++)
        for (int j = 0; j < N; j++) {
            double s = 0.0;
            for (int k = 0; k < N; k++)
                s += PP[i * N + k] * Phi[j * N + k];
            Pn[i * N + j] = s;
        }
    Pn[0] += e->o.q_force * h;
    Pn[FES_EST_D * N + FES_EST_D] += e->o.q_dist * h;
    if (e->est_params) {
        double q = e->o.q_param_rel * h;
        Pn[FES_EST_A * N + FES_EST_A] += q * e->p.A * e->p.A;
        Pn[FES_EST_TAU1 * N + FES_EST_TAU1] += q * e->p.tau1_ms * e->p.tau1_ms;
        Pn[FES_EST_KM * N + FES_EST_KM] += q * e->p.Km * e->p.Km;
    } else {
        /* Without estimation the fatigue states still move (the model
         * says how), but no uncertainty is carried for them. */
        for (int i = FES_EST_A; i <= FES_EST_KM; i++)
            for (int j = 0; j < N; j++)
                Pn[i * N + j] = Pn[j * N + i] = 0.0;
    }
    memcpy(e->P, Pn, sizeof Pn);
}

int fes_estimator_advance(fes_estimator *e, double t_ms)
{
    if (!(t_ms >= e->t_ms) || !isfinite(t_ms))
        return FES_FAIL(FES_EINVAL);
    double span = t_ms - e->t_ms;
    if (span > 0) {
        double n = ceil(span / e->dt_max_ms * (1.0 - 1e-12));
        if (n < 1)
            n = 1;
        double h = span / n;
        for (double i = 0; i < n; i++)
            step(e, h);
        e->t_ms = t_ms;
        for (int i = 0; i < N; i++)
            if (!isfinite(e->z[i]))
                return FES_FAIL(FES_ERANGE);
    }
    return FES_OK;
}

int fes_estimator_pulse(fes_estimator *e, double scale)
{
    if (e->p.has_width)
        return FES_FAIL(FES_EINVAL);
    return fes_estimator_pulse_w(e, scale, FES_NAN);
}

/* A width valid for the model: any for a model without a width block. */
static int width_ok(const fes_estimator *e, double width_us)
{
    return !e->p.has_width || (isfinite(width_us) && width_us >= 0);
}

int fes_estimator_pulse_w(fes_estimator *e, double scale, double width_us)
{
    if (!(scale >= 0) || !isfinite(scale) || !width_ok(e, width_us))
        return FES_FAIL(FES_EINVAL);
    double R = 1.0;
    if (e->n_pulses > 0) {
        double dtp = e->t_ms - e->t_prev_ms;
        if (!(dtp > 0))
            return FES_FAIL(FES_EINVAL);
        const int follows = e->p.has_fatigue && e->p.fatigue.r0_follows_km;
        R = fes_ding_R(fes_ding_R0(e->p.R0, e->p.Km, e->z[FES_EST_KM], follows),
                       exp(-dtp / e->p.tau_c_ms));
    }
    e->E += scale * R;
    if (e->p.has_width)
        e->wf = fes_width_fraction(&e->p.width, width_us);
    e->last_R = R;
    e->last_scale = scale;
    e->t_prev_ms = e->t_ms;
    e->n_pulses++;
    return FES_OK;
}

int fes_estimator_rescale_last(fes_estimator *e, double scale)
{
    if (!(scale >= 0) || !isfinite(scale) || e->n_pulses == 0 || e->t_prev_ms != e->t_ms)
        return FES_FAIL(FES_EINVAL);
    e->E += (scale - e->last_scale) * e->last_R;
    if (e->E < 0)
        e->E = 0.0;
    e->last_scale = scale;
    return FES_OK;
}

int fes_estimator_rescale_last_w(fes_estimator *e, double scale, double width_us)
{
    if (!width_ok(e, width_us))
        return FES_FAIL(FES_EINVAL);
    int rc = fes_estimator_rescale_last(e, scale);
    if (rc == FES_OK && e->p.has_width)
        e->wf = fes_width_fraction(&e->p.width, width_us);
    return rc;
}

int fes_estimator_update(fes_estimator *e, double measured_n)
{
    if (!isfinite(measured_n))
        return FES_FAIL(FES_EINVAL);
    /* H = (1, 0, 0, 0, 1): y = F + d. */
    double PHt[N], S = e->o.meas_sd_n * e->o.meas_sd_n;
    for (int i = 0; i < N; i++)
        PHt[i] = e->P[i * N + FES_EST_F] + e->P[i * N + FES_EST_D];
    S += PHt[FES_EST_F] + PHt[FES_EST_D];
    double innov = measured_n - (e->z[FES_EST_F] + e->z[FES_EST_D]);
    double K[N];
    for (int i = 0; i < N; i++) {
        K[i] = PHt[i] / S;
        e->z[i] += K[i] * innov;
    }
    /* Joseph-free symmetric form P - K S K^T, symmetrised: the filter is
     * small and well conditioned (S >= meas_sd^2 > 0). */
    for (int i = 0; i < N; i++)
        for (int j = 0; j <= i; j++) {
            double v = e->P[i * N + j] - K[i] * K[j] * S;
            e->P[i * N + j] = e->P[j * N + i] = v;
        }
    for (int i = 0; i < N; i++)
        if (e->P[i * N + i] < 0)
            e->P[i * N + i] = 0.0;
    const double rest[3] = {e->p.A, e->p.tau1_ms, e->p.Km};
    for (int i = 0; i < 3; i++)
        if (!(e->z[FES_EST_A + i] >= 1e-3 * rest[i]))
            e->z[FES_EST_A + i] = 1e-3 * rest[i];
    if (e->z[FES_EST_F] < 0)
        e->z[FES_EST_F] = 0.0;
    e->innovation_n = innov;
    e->n_updates++;
    return FES_OK;
}

double fes_estimator_sd(const fes_estimator *e, int i)
{
    if (i < 0 || i >= N)
        return FES_NAN;
    double v = e->P[i * N + i];
    return v > 0 ? sqrt(v) : 0.0;
}
