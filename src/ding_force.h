/*
 * ding_force.h - Ding's force dynamics and their partial derivatives,
 * written once for the simulator (sim_kernel.h), the NMPC (nmpc.c) and its
 * estimator (estimator.c). Internal: not installed.
 *
 * Ding J, Wexler AS, Binder-Macleod SA (2000), J Appl Physiol 88:917,
 * Eqs. 1-3; fatigue after Ding et al. (2003), J Electromyogr Kinesiol
 * 13:575 (Eqs. 9-11 there).
 *
 * Units: t, tau1, tau2, tau_c, tau_fat in ms; F in N; A in N/ms; C_N, Km and
 * R0 dimensionless. The model:
 *
 *     x       = C_N / (Km + C_N)                         (bound fraction)
 *     dF/dt   = A x - F / (tau1 + tau2 x)                (Eq. 2)
 *     dC_N/dt = (E - C_N) / tau_c,  dE/dt = -E / tau_c   (Eq. 1, with the
 *               calcium drive E = sum_i R_i exp(-(t - t_i)/tau_c))
 *     R_i     = 1 + (R0 - 1) exp(-(t_i - t_{i-1}) / tau_c)   (Eq. 3)
 *     dA/dt   = -(A - A_rest) / tau_fat + alpha_A F      (and tau1, Km alike)
 *
 * With a width model (Ding 2007) the force equation's A is A q, q the
 * width fraction of the last pulse; with a scaled pulse (Eq. 11) E jumps by
 * scale R_i.
 *
 * Everything here is static inline and allocation-free so that the hot
 * loops keep their registers; the expressions are the ones each caller had,
 * so the results are the same bits (the tests compare paths bit for bit).
 * Two forms of the force rate exist on purpose: the division form
 * (fes_ding_force_rate: the simulator and the estimator's state) and the
 * reciprocal form that comes with the partials (fes_ding_force_partials:
 * the NMPC's window), which saves a division when 1/D is needed anyway.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_DING_FORCE_H
#define FES_DING_FORCE_H

/* x = C_N/(Km + C_N) (dimensionless). */
static inline double fes_ding_x(double c, double Km) { return c / (Km + c); }

/* dF/dt in N/ms at force F (N) and calcium c, the division form:
 * A x - F/(tau1 + tau2 x). A (N/ms) is the effective one (A q with a width
 * model). */
static inline double fes_ding_force_rate(double A, double tau1, double tau2, double Km, double c,
                                         double F)
{
    const double x = fes_ding_x(c, Km);
    return A * x - F / (tau1 + tau2 * x);
}

/* The force equation written as dF/dt = a - k F (linear in F, the fatigue
 * states held): a = A x (N/ms), k = 1/(tau1 + tau2 x) (1/ms). One
 * division: a = A c d2/(d1 d2), k = d1^2/(d1 d2) with d1 = Km + c,
 * d2 = tau1 d1 + tau2 c; where d1 d2 would overflow (a huge Km or C_N),
 * two divisions instead. sim_kernel.h also has this in pairs of lanes. */
static inline void fes_ding_force_coeffs(double A, double tau1, double tau2, double Km, double c,
                                         double *a, double *k)
{
    const double d1 = Km + c;
    const double d2 = tau1 * d1 + tau2 * c;
    const double dd = d1 * d2;
    if (dd < 1e300) {
        const double inv = 1.0 / dd;
        *a = A * c * d2 * inv;
        *k = d1 * d1 * inv;
    } else {
        *a = A * (c / d1);
        *k = d1 / d2;
    }
}

/* The partial derivatives of f = dF/dt (N/ms) at one point. */
typedef struct fes_ding_force_partials {
    double x;     /* C_N/(Km + C_N), dimensionless */
    double dF;    /* df/dF = -1/D, 1/ms (D = tau1 + tau2 x) */
    double dc;    /* df/dC_N = Km/(Km + C_N)^2 (A + F tau2/D^2), N/ms */
    double dA;    /* df/dA = x, dimensionless ((N/ms) per (N/ms)); with a width
                   * model, df/dq = A dA and df/da_scale = q dA */
    double dtau1; /* df/dtau1 = F/D^2, N/ms^2 */
    double dtau2; /* df/dtau2 = F x/D^2, N/ms^2 */
    double dKm;   /* df/dKm = -C_N/(Km + C_N)^2 (A + F tau2/D^2), N/ms */
} fes_ding_force_partials;

/* f = dF/dt (N/ms) in the reciprocal form A x - F (1/D), and its partials
 * in the states (F, C_N) and the parameters (A, tau1, tau2, Km) into *d.
 * A caller that reads only some fields pays only for those once inlined. */
static inline double fes_ding_force_partials_at(double A, double tau1, double tau2, double Km,
                                                double c, double F, fes_ding_force_partials *d)
{
    const double d1 = Km + c, x = c / d1, D = tau1 + tau2 * x, iD = 1.0 / D;
    const double g = A + F * tau2 * iD * iD; /* df/dx */
    const double d12 = d1 * d1;
    const double F_D2 = F * iD * iD;
    d->x = x;
    d->dF = -iD;
    d->dc = Km / d12 * g;
    d->dA = x;
    d->dtau1 = F_D2;
    d->dtau2 = F_D2 * x;
    d->dKm = -c / d12 * g;
    return A * x - F * iD;
}

/* The rate of a fatigue state v (A, tau1 or Km) at force F (N):
 * -(v - rest)/tau_fat + alpha F, ifat = 1/tau_fat (1/ms), alpha the
 * state's fatigue rate (its unit per N ms). Partials: d/dv = -ifat,
 * d/dF = alpha, d/drest = ifat, d/dalpha = F. */
static inline double fes_ding_fatigue_rate(double v, double rest, double ifat, double alpha,
                                           double F)
{
    return -(v - rest) * ifat + alpha * F;
}

/* C_N after a step of h with no pulse inside, exactly: (c0 + E ht) dec,
 * ht = h/tau_c, dec = exp(-h/tau_c); E decays to E dec. The half step is
 * fes_ding_cn_after(c0, 0.5 * E, ht, exp(-h/(2 tau_c))). Partials of
 * c1 = fes_ding_cn_after(c0, E, ht, dec): dc1/dc0 = dec, dc1/dE = ht dec,
 * dc1/dtau_c = (h/tau_c^2) (c1 - E dec) (1/ms); of E1 = E dec:
 * dE1/dE = dec, dE1/dtau_c = E1 h/tau_c^2. */
static inline double fes_ding_cn_after(double c0, double E, double ht, double dec)
{
    return (c0 + E * ht) * dec;
}

/* R_i of Eq. 3 given decay = exp(-(t_i - t_{i-1})/tau_c) (1 for the first
 * pulse: callers pass R = 1 then). Partials: dR/dR0 = decay,
 * dR/dtau_c = (R0 - 1) decay dt/tau_c^2 (1/ms, dt = t_i - t_{i-1}). */
static inline double fes_ding_R(double R0, double decay) { return 1.0 + (R0 - 1.0) * decay; }

/* R0 in use with fatigue: Ding 2003 lets R0 follow Km (R0 = R0_rest + Km -
 * Km_rest, so dR0/dKm = 1) when `follows` is set. */
static inline double fes_ding_R0(double R0_rest, double Km_rest, double Km, int follows)
{
    return follows ? R0_rest + (Km - Km_rest) : R0_rest;
}

#endif
