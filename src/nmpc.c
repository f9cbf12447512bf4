/*
 * nmpc.c - pulse-by-pulse nonlinear model predictive control and the
 * open-loop optimum (see fes/nmpc.h, docs/nmpc.md).
 *
 * One routine, forward(), plays a window (a start state, pulses at given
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
 * solve() is a projected Levenberg-Marquardt method: each iteration solves
 * the box-constrained quadratic model (H + lambda diag H) by an active set
 * with GSL's Cholesky factorisation of the free block, then evaluates the
 * model at the new point, accepting it if the cost fell. The number of
 * evaluations is capped, so a decision has a bounded time.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include <gsl/gsl_errno.h>
#include <gsl/gsl_linalg.h>

#include "ding_force.h"
#include "fes/nmpc.h"
#include "fes/sim.h"
#include "fes_internal.h"

/* Two event times closer than this are one instant [ms]. */
#define T_EPS 1e-9
/* A pulse whose influence is below these leaves the active set of the
 * derivatives (its sensitivity is then exactly 0 in the normal equations:
 * an error far below the solver's tolerance). */
#define S_NEGLIGIBLE 1e-10
#define C_NEGLIGIBLE 1e-14

/* The state a window starts from. */
typedef struct start {
    double t, E, c, F, A, tau1, Km, t_prev, d;
    double wf; /* width fraction of the last pulse (1 without a width block) */
    size_t npulses;
} start;

/* Workspace of one window: sizes fixed at allocation. */
typedef struct work {
    size_t cap_n, cap_m;
    size_t n, m;        /* pulses and grid points of the window */
    size_t n_pin;       /* the first n_pin scales are fixed (already committed) */
    double *tp;         /* [cap_n] pulse times */
    double *tg, *rg;    /* [cap_m] grid times and reference values */
    double u_prev;      /* scale before the window's first pulse (rate term) */
    double *u, *ut, *dl;                /* [cap_n] plan, trial, step */
    double *H, *Ht, *B;                 /* [cap_n^2] */
    double *g, *gt, *bf, *xf, *lo, *hi; /* [cap_n] */
    double *Ei, *ci, *S;                /* [cap_n] per-pulse sensitivities */
    size_t *fidx;                       /* [cap_n] free variables */
    int *state;                         /* [cap_n] -1 at lo, 0 free, +1 at hi */
    double *force;                      /* [cap_m] predicted force, or NULL */
    double *dfdu;                       /* [cap_m * n], or NULL (fes_nmpc_predict) */
    double hc, dec, dech;               /* cached decay factors of step hc */
    int by_width;       /* u are width fractions (else calcium scales) */
    double qfix;        /* by current: every pulse's width fraction */
    double sfix;        /* by width: every pulse's calcium scale */
} work;

/* How the scales become pulses (fes_nmpc_options.act on the model). */
typedef struct actuation {
    int by_width;
    double qfix, sfix;
    double lo, hi; /* the bounds of u, by width narrowed to the width limits */
} actuation;

struct fes_nmpc {
    int ready;
    fes_params p;
    fes_nmpc_options o;
    const fes_ref *ref;
    fes_estimator est;
    double dt;       /* [ms] prediction step */
    work w;
    double *plan;    /* [cap_n] last decision's plan */
    double *pending; /* [delay] commands decided, not yet delivered (a ring) */
    size_t phead;    /* the one delivered at the next pulse */
    size_t plan_n;
    double plan_t;   /* [ms] time of its first pulse */
    double u_last;   /* scale delivered at the last pulse */
    double t_last;   /* [ms] time of the last decision (-inf before) */
    double lambda;   /* LM damping carried between decisions */
    fes_nmpc_stats stats;
};

/* ---- options ---- */

void fes_nmpc_options_init(fes_nmpc_options *o)
{
    o->period_ms = 20.0;
    o->horizon = FES_NMPC_HORIZON_DEFAULT;
    o->u_min = 0.0;
    o->u_max = FES_PID_ALPHA_MAX_DEFAULT;
    o->w_effort = FES_NMPC_W_EFFORT_DEFAULT;
    o->w_rate = FES_NMPC_W_RATE_DEFAULT;
    o->max_iter = FES_NMPC_MAX_ITER_DEFAULT;
    o->tol_u = 1e-4;
    o->dt_max_ms = 0.0;
    o->delay_pulses = 0;
    fes_estimator_options_init(&o->est);
    fes_ctl_actuation_init(&o->act);
    o->i_ident_ma = FES_CONTROL_I_IDENT_DEFAULT_MA;
}

static int bad(fes_error *err, const char *name, double v, const char *why)
{
    return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "nmpc %s = %.9g: %s", name, v, why);
}

static int check_options(const fes_nmpc_options *o, int need_horizon, fes_error *err)
{
    if (!(isfinite(o->period_ms) && o->period_ms > 0))
        return bad(err, "period", o->period_ms, "must be finite and > 0 ms");
    if (need_horizon && (o->horizon < 1 || o->horizon > FES_NMPC_HORIZON_MAX))
        return bad(err, "horizon", (double)o->horizon, "must be 1 to 200 pulses");
    if (!(isfinite(o->u_min) && o->u_min >= 0))
        return bad(err, "lower bound", o->u_min, "must be finite and >= 0");
    if (!(isfinite(o->u_max) && o->u_max > o->u_min))
        return bad(err, "upper bound", o->u_max, "must be finite and above the lower bound");
    if (!(isfinite(o->w_effort) && o->w_effort >= 0))
        return bad(err, "effort weight", o->w_effort, "must be finite and >= 0");
    if (!(isfinite(o->w_rate) && o->w_rate >= 0))
        return bad(err, "rate weight", o->w_rate, "must be finite and >= 0");
    if (o->max_iter < 1)
        return bad(err, "iterations", (double)o->max_iter, "must be >= 1");
    if (need_horizon && o->delay_pulses > FES_NMPC_HORIZON_MAX)
        return bad(err, "delay", (double)o->delay_pulses, "must be at most 200 pulses");
    if (!(isfinite(o->tol_u) && o->tol_u >= 0))
        return bad(err, "tolerance", o->tol_u, "must be finite and >= 0");
    if (!(isfinite(o->i_ident_ma) && o->i_ident_ma > 0))
        return bad(err, "i_ident", o->i_ident_ma, "must be finite and > 0 mA");
    if (isnan(o->dt_max_ms) ||
        (o->dt_max_ms > 0 && !(isfinite(o->dt_max_ms) && o->dt_max_ms >= FES_SIM_DT_MIN_MS)))
        return bad(err, "step", o->dt_max_ms, "must be <= 0 (default) or finite and >= 1e-4 ms");
    return FES_OK;
}

/* The actuation of o on p: by width the fixed current's scale and the
 * fractions of the width limits; by current the pulse width's fraction. */
static int setup_actuation(const fes_params *p, const fes_nmpc_options *o, actuation *a,
                           fes_error *err)
{
    int rc = fes_ctl_check_actuation(&o->act, p, err);
    if (rc < 0)
        return rc;
    a->lo = o->u_min;
    a->hi = o->u_max;
    a->sfix = 1.0;
    a->qfix = 1.0;
    a->by_width = o->act.actuate == FES_ACTUATE_WIDTH;
    if (a->by_width) {
        const fes_ctl_actuation *c = &o->act;
        a->sfix = fes_control_scale_for(p, o->i_ident_ma, c->current_ma);
        a->lo = fmax(a->lo, fes_width_fraction(&p->width, c->width_min_us));
        a->hi = fmin(a->hi, fes_width_fraction(&p->width, c->width_max_us));
        if (!(a->hi > a->lo))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "nmpc widths %.9g to %.9g us: their fractions of the width "
                                 "curve leave nothing between the bounds %.9g and %.9g",
                                 c->width_min_us, c->width_max_us, o->u_min, o->u_max);
    } else if (p->has_width) {
        if (isnan(o->act.pulse_width_us))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "nmpc: the model's force depends on the pulse width: give one");
        a->qfix = fes_width_fraction(&p->width, o->act.pulse_width_us);
    }
    return FES_OK;
}

static void work_actuation(work *w, const actuation *a)
{
    w->by_width = a->by_width;
    w->qfix = a->qfix;
    w->sfix = a->sfix;
}

/* ---- workspace ---- */

static void work_free(work *w)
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

static int work_alloc(work *w, size_t cap_n, size_t cap_m, int with_force)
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
    work_free(w);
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
static double forward(work *w, const fes_params *p, const start *st, double dt_max,
                      double w_effort, double w_rate, const double *u, double *H, double *g)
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

static double clampu(const fes_nmpc_options *o, double u)
{
    return u < o->u_min ? o->u_min : u > o->u_max ? o->u_max : u;
}

/* ---- the bounded quadratic subproblem ---- */

/* Solve B_FF x = rhs for the free set by Cholesky; 0 or -1 (not positive
 * definite). */
static int chol_solve(work *w, size_t nf)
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
static int box_qp(work *w, double lambda, double *d)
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

/*
 * Optimise w->u (warm start, inside the bounds) for at most max_eval
 * evaluations. Returns FES_OK (converged), FES_MAXITER or FES_ERANGE.
 */
static int solve(work *w, const fes_params *p, const start *st, const fes_nmpc_options *o,
                 double dt, size_t max_eval, double *lambda, size_t *evals, double *cost_out)
{
    const size_t n = w->n;
    double cost = forward(w, p, st, dt, o->w_effort, o->w_rate, w->u, w->H, w->g);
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
            w->ut[a] = a < w->n_pin ? w->u[a] : clampu(o, v);
        }
        double ct = forward(w, p, st, dt, o->w_effort, o->w_rate, w->ut, w->Ht, w->gt);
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

/* ---- the controller ---- */

fes_nmpc *fes_nmpc_alloc(void)
{
    return fes_calloc(1, sizeof(fes_nmpc));
}

void fes_nmpc_free(fes_nmpc *m)
{
    if (!m)
        return;
    work_free(&m->w);
    fes_free(m->plan);
    fes_free(m->pending);
    fes_free(m);
}

static double dt_for(const fes_params *p, double dt_max_ms)
{
    return dt_max_ms > 0 ? dt_max_ms : fes_sim_default_dt(p);
}

int fes_nmpc_set(fes_nmpc *m, const fes_params *p, const fes_ref *ref, const fes_nmpc_options *o,
                 fes_error *err)
{
    fes_nmpc_options def;
    if (!o) {
        fes_nmpc_options_init(&def);
        o = &def;
    }
    m->ready = 0;
    int rc;
    if ((rc = check_options(o, 1, err)) < 0)
        return rc;
    if (!ref || ref->n == 0 || !(ref->end_ms > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "nmpc reference: must have a positive duration");
    if ((rc = fes_estimator_init(&m->est, p, &o->est, err)) < 0)
        return rc;
    actuation act;
    if ((rc = setup_actuation(p, o, &act, err)) < 0)
        return rc;
    double dt = dt_for(p, o->dt_max_ms);
    if (dt > 2.5 * p->tau1_ms)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "nmpc step %.9g ms: unstable for tau1 = %.9g ms", dt, p->tau1_ms);
    fes_gsl_quiet();
    size_t cap_n = o->horizon + o->delay_pulses;
    size_t cap_m = (size_t)ceil((double)cap_n * o->period_ms / FES_CONTROL_GRID_MS) + 2;
    work_free(&m->w);
    fes_free(m->plan);
    fes_free(m->pending);
    m->plan = m->pending = NULL;
    if ((rc = work_alloc(&m->w, cap_n, cap_m, 0)) < 0)
        return fes_error_set(err, rc, NULL, 0, "out of memory");
    if (!(m->plan = fes_calloc(cap_n, sizeof(double))) ||
        (o->delay_pulses && !(m->pending = fes_calloc(o->delay_pulses, sizeof(double))))) {
        work_free(&m->w);
        fes_free(m->plan);
        m->plan = NULL;
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    }
    work_actuation(&m->w, &act);
    m->p = *p;
    m->o = *o;
    m->o.u_min = act.lo; /* by width, the fractions of the width limits */
    m->o.u_max = act.hi;
    m->ref = ref;
    m->dt = dt;
    m->ready = 1;
    return fes_nmpc_reset(m);
}

int fes_nmpc_reset(fes_nmpc *m)
{
    if (!m->ready)
        return FES_FAIL(FES_ESTATE);
    fes_estimator_reset(&m->est);
    m->plan_n = 0;
    m->plan_t = 0.0;
    m->u_last = 0.0;
    m->t_last = -FES_INF;
    m->lambda = 1e-3;
    if (m->pending)
        memset(m->pending, 0, m->o.delay_pulses * sizeof(double));
    m->phead = 0;
    memset(&m->stats, 0, sizeof m->stats);
    return FES_OK;
}

/* The pulse that scale u stands for: its calcium scale and width [us]
 * (NaN without a width block and by current on one without: ignored). */
static void pulse_of(const fes_nmpc *m, double u, double *scale, double *width_us)
{
    if (m->w.by_width) {
        *scale = m->w.sfix;
        *width_us = fes_ctl_width_for(&m->p.width, &m->o.act, u);
    } else {
        *scale = u;
        *width_us = m->o.act.pulse_width_us;
    }
}

int fes_nmpc_decide(fes_nmpc *m, double t_ms, double measured_n, double *u)
{
    if (!m->ready)
        return FES_FAIL(FES_ESTATE);
    const fes_nmpc_options *o = &m->o;
    if (!isfinite(t_ms) || !(t_ms > m->t_last) || t_ms < m->est.t_ms)
        return FES_FAIL(FES_EINVAL);
    *u = o->u_min;
    int rc = fes_estimator_advance(&m->est, t_ms);
    if (rc < 0)
        return rc;
    if (isfinite(measured_n))
        fes_estimator_update(&m->est, measured_n);

    work *w = &m->w;
    const double T = o->period_ms, D = m->ref->end_ms;
    const size_t dl = o->delay_pulses, span = o->horizon + dl;
    size_t n = 0;
    while (n < span && (n == 0 || t_ms + (double)n * T < D - T_EPS)) {
        w->tp[n] = t_ms + (double)n * T;
        n++;
    }
    double t_end = fmin(t_ms + (double)span * T, D);
    size_t mm = 0;
    double j0 = floor(t_ms / FES_CONTROL_GRID_MS + T_EPS) + 1.0;
    for (double j = j0; mm < w->cap_m; j++) {
        double tj = j * FES_CONTROL_GRID_MS;
        if (tj > t_end + T_EPS)
            break;
        w->tg[mm] = tj;
        w->rg[mm] = fes_ref_eval(m->ref, tj);
        mm++;
    }
    w->n = n;
    w->m = mm;
    w->u_prev = m->u_last;

    /* Warm start: the last plan shifted by the pulses elapsed since it was
     * made, its last scale repeated. */
    size_t shift = m->plan_n ? (size_t)floor((t_ms - m->plan_t) / T + 0.5) : 0;
    double first = clampu(o, 1.0);
    for (size_t a = 0; a < n; a++) {
        double v = first;
        if (m->plan_n) {
            size_t s = a + shift;
            v = m->plan[s < m->plan_n ? s : m->plan_n - 1];
        }
        w->u[a] = clampu(o, v);
    }
    /* With a delay of d pulses, the next d pulses are what was commanded
     * d pulses ago: fixed in the plan, the first one delivered now. */
    w->n_pin = dl < n ? dl : n;
    for (size_t a = 0; a < w->n_pin; a++)
        w->u[a] = m->pending[(m->phead + a) % dl];

    start st = {.t = t_ms, .E = m->est.E, .c = m->est.cn, .F = m->est.z[FES_EST_F],
                .A = m->est.z[FES_EST_A], .tau1 = m->est.z[FES_EST_TAU1],
                .Km = m->est.z[FES_EST_KM], .t_prev = m->est.t_prev_ms,
                .d = m->est.z[FES_EST_D], .wf = m->est.wf, .npulses = m->est.n_pulses};
    size_t ev = 0;
    double cost = 0.0;
    if (mm > 0) {
        rc = solve(w, &m->p, &st, o, m->dt, o->max_iter, &m->lambda, &ev, &cost);
    } else {
        rc = FES_OK;
    }
    m->stats.decisions++;
    m->stats.evaluations += ev;
    if (rc == FES_MAXITER)
        m->stats.capped++;
    m->stats.last_cost = cost;
    double now = dl ? m->pending[m->phead] : o->u_min; /* delivered at t_ms */
    double cmd = o->u_min;                                /* for pulse k + d */
    if (rc >= 0) {
        memcpy(m->plan, w->u, n * sizeof(double));
        m->plan_n = n;
        m->plan_t = t_ms;
        if (dl < n)
            cmd = clampu(o, w->u[dl]);
        if (!dl)
            now = cmd;
    }
    if (dl) {
        m->pending[m->phead] = cmd;
        m->phead = (m->phead + 1) % dl;
    }
    /* the estimator plays the pulse as fes_ctl_step makes it (by width, the
     * whole-us width), and the rate penalty starts from what it delivers */
    double sc, wd;
    pulse_of(m, now, &sc, &wd);
    int prc = fes_estimator_pulse_w(&m->est, sc, wd);
    m->u_last = w->by_width ? fes_width_fraction(&m->p.width, wd) : now;
    m->t_last = t_ms;
    *u = cmd;
    return prc < 0 ? prc : rc;
}

int fes_nmpc_delivered(fes_nmpc *m, double u)
{
    if (!m->ready)
        return FES_FAIL(FES_ESTATE);
    if (m->w.by_width) {
        /* u is the calcium scale; no current is fes_ctl_step's fault, whose
         * width is the smallest */
        if (!(u > 0))
            return fes_nmpc_delivered_w(m, u, m->o.act.width_min_us);
        int rc = fes_estimator_rescale_last(&m->est, u);
        return rc < 0 ? rc : FES_OK;
    }
    int rc = fes_estimator_rescale_last(&m->est, u);
    if (rc < 0)
        return rc;
    m->u_last = u;
    return FES_OK;
}

int fes_nmpc_delivered_w(fes_nmpc *m, double scale, double width_us)
{
    if (!m->ready)
        return FES_FAIL(FES_ESTATE);
    int rc = fes_estimator_rescale_last_w(&m->est, scale, width_us);
    if (rc < 0)
        return rc;
    m->u_last = m->w.by_width ? fes_width_fraction(&m->p.width, width_us) : scale;
    return FES_OK;
}

const fes_estimator *fes_nmpc_get_estimator(const fes_nmpc *m)
{
    return m->ready ? &m->est : NULL;
}

size_t fes_nmpc_get_plan(const fes_nmpc *m, double *u, size_t cap)
{
    size_t n = m->plan_n < cap ? m->plan_n : cap;
    if (n)
        memcpy(u, m->plan, n * sizeof(double));
    return m->plan_n;
}

void fes_nmpc_get_stats(const fes_nmpc *m, fes_nmpc_stats *s)
{
    *s = m->stats;
}

/* ---- the controller as a law of fes/ctl.h ---- */

static void law_reset(void *self)
{
    fes_nmpc_reset(self);
}

static int law_step(void *self, double t_ms, double measured_n, double ref_n, double *alpha)
{
    (void)ref_n;
    int rc = fes_nmpc_decide(self, t_ms, measured_n, alpha);
    return rc < 0 ? rc : FES_OK;
}

const fes_ctl_law fes_ctl_nmpc_law = {"nmpc", law_reset, law_step, NULL};

/* ---- tools ---- */

static start rest_state(const fes_params *p)
{
    start st = {.t = 0.0, .E = 0.0, .c = 0.0, .F = 0.0, .A = p->A, .tau1 = p->tau1_ms,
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
        return bad(err, "period", period_ms, "must be finite and > 0 ms");
    if (n == 0 || m == 0)
        return bad(err, "size", 0.0, "need at least one pulse and one grid point");
    if ((rc = check_options(o, 0, err)) < 0)
        return rc;
    actuation act;
    if ((rc = setup_actuation(p, o, &act, err)) < 0)
        return rc;
    for (size_t i = 0; i < n; i++)
        if (!(u[i] >= 0) || !isfinite(u[i]) || (act.by_width && !(u[i] < 1.0)))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 act.by_width ? "pulse %zu: width fraction %.9g must be in [0, 1)"
                                              : "pulse %zu: scale %.9g must be finite and >= 0",
                                 i + 1, u[i]);
    work w;
    if ((rc = work_alloc(&w, n, m, 0)) < 0)
        return fes_error_set(err, rc, NULL, 0, "out of memory");
    work_actuation(&w, &act);
    for (size_t i = 0; i < n; i++)
        w.tp[i] = (double)i * period_ms;
    for (size_t j = 0; j < m; j++)
        w.tg[j] = (double)(j + 1) * FES_CONTROL_GRID_MS;
    w.n = n;
    w.m = m;
    w.force = force;
    w.dfdu = dfdu;
    start st = rest_state(p);
    double cost = forward(&w, p, &st, dt_for(p, dt_max_ms), 0.0, 0.0, u,
                          dfdu ? w.H : NULL, dfdu ? w.g : NULL);
    w.force = NULL;
    work_free(&w);
    if (!isfinite(cost))
        return fes_error_set(err, FES_FAIL(FES_ERANGE), NULL, 0, "the model's state overflowed");
    return FES_OK;
}

/* MSE of scales u at pulses k T on the library's simulator, grid 0 .. D;
 * by width u are fractions, played as the widths of their inverse within
 * the limits (continuous). */
static int sim_mse(const fes_params *p, const fes_ref *ref, const fes_nmpc_options *o,
                   const actuation *a, const double *u, size_t n, double *mse)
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
    if ((rc = check_options(o, 0, err)) < 0)
        return rc;
    if (!ref || ref->n == 0 || !(ref->end_ms > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "open loop reference: must have a positive duration");
    actuation act;
    if ((rc = setup_actuation(p, o, &act, err)) < 0)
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
    work w;
    if ((rc = work_alloc(&w, n, mg, 0)) < 0)
        return fes_error_set(err, rc, NULL, 0, "out of memory");
    fes_gsl_quiet();
    work_actuation(&w, &act);
    for (size_t i = 0; i < n; i++) {
        w.tp[i] = (double)i * T;
        w.u[i] = clampu(o, 1.0);
    }
    for (size_t j = 0; j < mg; j++) {
        w.tg[j] = (double)j * FES_CONTROL_GRID_MS;
        w.rg[j] = fes_ref_eval(ref, w.tg[j]);
    }
    w.n = n;
    w.m = mg;
    w.u_prev = 0.0;
    start st = rest_state(p);
    double dt = dt_for(p, o->dt_max_ms), lambda = 1e-3, cost = 0.0;
    size_t ev = 0;
    size_t cap = o->max_iter < 200 ? 200 : o->max_iter;
    rc = solve(&w, p, &st, o, dt, cap, &lambda, &ev, &cost);
    if (rc >= 0) {
        memcpy(u, w.u, n * sizeof(double));
        res->cost = cost;
        res->iterations = ev;
        res->converged = rc == FES_OK;
        int r2 = sim_mse(p, ref, o, &act, u, n, &res->mse);
        if (r2 < 0)
            rc = r2;
    }
    work_free(&w);
    if (rc < 0)
        return fes_error_set(err, rc, NULL, 0, "open loop: the model's state overflowed");
    return rc;
}
