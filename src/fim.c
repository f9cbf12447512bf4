/*
 * fim.c - the force's forward sensitivities to the model's parameters and
 * the Fisher information of a protocol (see fes/design.h).
 *
 * The integration repeats the simulator's decisions step for step (the same
 * step lengths: one step per sample where it fits, else uniform steps of
 * at most dt_max, refined where x = C_N/(Km + C_N) moves fast; the same
 * flushing of tiny values), so the force is fes_sim_eval's to rounding and
 * the sensitivities are the derivative of that discrete map:
 *  - the calcium (E, C_N) is exact over a step, and so is its derivative
 *    (in tau_c through the decay exp(-h/tau_c), in R0 through each pulse's
 *    R_i);
 *  - the force and the fatigue states (F, A, tau1, Km) take classical RK4
 *    steps, and their sensitivities the RK4 stages of the variational
 *    equation dS/dt = f_y S + f_c dC_N + f_theta, evaluated at the state's
 *    own stage values (the derivative of the RK4 map, not of the ODE).
 * The force equation, its partials and the calcium step are
 * ding_force.h's and the step decisions sim_kernel.h's, the simulator's
 * own. Without fatigue A, tau1 and Km are constant states (their
 * sensitivities are the direction's own components) and a lean step
 * (sstep_plain) is RK4 on the force equation alone, as the simulator's
 * step_plain; without a width block either the force is linear in A, so
 * A's sensitivity is F / A.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include <gsl/gsl_eigen.h>
#include <gsl/gsl_linalg.h>
#include <gsl/gsl_matrix.h>

#include "fes/design.h"
#include "ding_force.h"
#include "fes/sim.h"
#include "fes_internal.h"
#include "sim_kernel.h"

#define ND_MAX FES_IP_COUNT

/* How a direction enters the force equation without fatigue: one of its
 * parameters (an index into dir_q, its weight the direction's component;
 * R0 and tau_c may move too, through the calcium), the calcium alone (R0,
 * tau_c), A alone on a force linear in A (nothing to propagate), or any
 * mix. */
enum { DIR_GENERAL = -1, DIR_CALCIUM = -2, DIR_LIN_A = -3 };
/* The partials a step computes for its directions (bits of sconst.need). */
enum { NEED_A = 1, NEED_T1 = 2, NEED_KM = 4, NEED_T2 = 8, NEED_Q = 16, NEED_C = 32 };
static const int dir_q[4] = {FES_IP_A, FES_IP_TAU1, FES_IP_KM, FES_IP_TAU2};

/* Constants of a run. */
typedef struct sconst {
    kconst kc; /* the simulator's: its step decisions are made on it */
    double A, tau1, tau2, Km, R0, itc, tau_c;
    int fat, r0km, width;
    double aA, aT, aK, ifat, tau_fat;
    fes_width w;
    size_t nd;
    /* each direction's components, by quantity */
    double v[ND_MAX][FES_IP_COUNT];
    double ditc[ND_MAX]; /* d(1/tau_c) along the direction */
    int kind[ND_MAX];    /* DIR_* or an index into dir_q (without fatigue) */
    double wq[ND_MAX];   /* the weight of dir_q[kind] */
    int need;            /* NEED_*: what the directions use */
    int cal[ND_MAX];     /* the calcium moves along it (R0, tau_c, or Km with R0
                            following it under fatigue) */
} sconst;

/* The state and its sensitivities. y = (F, A, tau1, Km). */
typedef struct sstate {
    double t, E, c, y[4], wf, t_prev;
    size_t npulses;
    double hc, dec, dech; /* the step whose decay factors are cached */
    struct xat {
        double c, x, iD;
    } x0; /* x and 1/D at the present C_N (without fatigue) */
    double dE[ND_MAX], dc[ND_MAX], dy[ND_MAX][4], dwf[ND_MAX];
} sstate;

/* f(y) at calcium c, its Jacobian in y (rows F, A, tau1, Km), its partial
 * in c and in wf (force row only) and the force row's partial in tau2. */
typedef struct stage {
    double f[4];
    double J0[4];  /* dfF/dy */
    double fc, fwf, ftau2;
} stage;

static void stage_eval(const sconst *k, double wf, double c, const double y[4], stage *s)
{
    const double F = y[0], A = y[1], T1 = y[2], K = y[3];
    fes_ding_force_partials d;
    s->f[0] = fes_ding_force_partials_at(A * wf, T1, k->tau2, K, c, F, &d);
    s->J0[0] = d.dF;
    s->J0[1] = wf * d.dA; /* df/da_scale = q x */
    s->J0[2] = d.dtau1;
    s->J0[3] = d.dKm;
    s->fc = d.dc;
    s->fwf = A * d.dA;
    s->ftau2 = d.dtau2;
    if (k->fat) {
        s->f[1] = fes_ding_fatigue_rate(A, k->A, k->ifat, k->aA, F);
        s->f[2] = fes_ding_fatigue_rate(T1, k->tau1, k->ifat, k->aT, F);
        s->f[3] = fes_ding_fatigue_rate(K, k->Km, k->ifat, k->aK, F);
    } else {
        s->f[1] = s->f[2] = s->f[3] = 0.0;
    }
}

/* The stage's derivative along direction d: J dy + f_c dc + f_wf dwf +
 * f_theta v. */
static void stage_dir(const sconst *k, const stage *s, const double y[4], const double dy[4],
                      double dc, double dwf, size_t d, double out[4])
{
    const double *v = k->v[d];
    out[0] = s->J0[0] * dy[0] + s->J0[1] * dy[1] + s->J0[2] * dy[2] + s->J0[3] * dy[3] +
             s->fc * dc + s->fwf * dwf + s->ftau2 * v[FES_IP_TAU2];
    if (!k->fat) {
        out[1] = out[2] = out[3] = 0.0;
        return;
    }
    const double i2 = k->ifat * k->ifat, vt = v[FES_IP_TAU_FAT];
    out[1] = -dy[1] * k->ifat + k->aA * dy[0] + v[FES_IP_A] * k->ifat +
             v[FES_IP_ALPHA_A] * y[0] + vt * (y[1] - k->A) * i2;
    out[2] = -dy[2] * k->ifat + k->aT * dy[0] + v[FES_IP_TAU1] * k->ifat +
             v[FES_IP_ALPHA_TAU1] * y[0] + vt * (y[2] - k->tau1) * i2;
    out[3] = -dy[3] * k->ifat + k->aK * dy[0] + v[FES_IP_KM] * k->ifat +
             v[FES_IP_ALPHA_KM] * y[0] + vt * (y[3] - k->Km) * i2;
}

/* One RK4 step of h with no pulse inside. */
/* The decay over a step of h (cached: on a uniform grid exp runs once). */
static inline void decay(sstate *st, const sconst *k, double h)
{
    if (h != st->hc) {
        st->hc = h;
        st->dech = exp(-0.5 * h * k->itc);
        st->dec = st->dech * st->dech;
    }
}

/* the simulator's flush_tiny: a flushed value is a constant 0 */
static inline void flush(sstate *st, const sconst *k)
{
    if (st->y[0] < FLUSH_BELOW) {
        st->y[0] = 0.0;
        for (size_t d = 0; d < k->nd; d++)
            st->dy[d][0] = 0.0;
    }
    if (st->E < FLUSH_BELOW) {
        st->E = 0.0;
        for (size_t d = 0; d < k->nd; d++)
            st->dE[d] = 0.0;
    }
    if (st->c < FLUSH_BELOW) {
        st->c = 0.0;
        for (size_t d = 0; d < k->nd; d++)
            st->dc[d] = 0.0;
    }
}

/* x = C_N/(Km + C_N) and 1/D = 1/(tau1 + tau2 x) at one calcium, by the
 * simulator's one-division form (fes_ding_force_coeffs at A = 1). */
typedef struct xat xat;

static inline void x_at(xat *p, const sconst *k, double T1, double K, double c)
{
    p->c = c;
    fes_ding_force_coeffs(1.0, T1, k->tau2, K, c, &p->x, &p->iD);
}

/* One RK4 step of h without fatigue: only the force evolves (A, tau1 and
 * Km are the parameters), so each direction carries dF, dE, dC_N and the
 * width fraction's derivative, and a stage's derivative is
 *     dF_s' = f_F dF_s + f_A dA + f_tau1 dtau1 + f_Km dKm + f_tau2 dtau2
 *             + f_c dC_N,s + f_q dq
 * with ding_force.h's partials (df/dKm = -x (1 - x) g / Km and df/dC_N =
 * (1 - x)^2 g / Km, g = df/dx, since Km/(Km + C_N) = 1 - x). x and 1/D
 * depend on C_N only: once at C_N(t + h/2) and C_N(t + h), the latter
 * kept for the next step (C_N is continuous across pulses). The
 * identification's LM calls this for every Jacobian: it is kept lean. */
static void sstep_plain(sstate *restrict st, const sconst *restrict k, double h)
{
    decay(st, k, h);
    const double itc = k->itc, ht = h * itc, hh = 0.5 * h, h6 = h / 6.0;
    const double dech = st->dech, dec = st->dec, E = st->E, c0 = st->c, F = st->y[0];
    const double A = st->y[1], wf = st->wf, Aw = A * wf, T1 = st->y[2], K = st->y[3];
    const double t2 = k->tau2, iK = 1.0 / K;
    if (st->x0.c != c0)
        x_at(&st->x0, k, T1, K, c0);
    xat xh, x1;
    x_at(&xh, k, T1, K, fes_ding_cn_after(c0, 0.5 * E, ht, dech));
    x_at(&x1, k, T1, K, fes_ding_cn_after(c0, E, ht, dec));
    /* the stages: F_s and f_s, and the partials the directions need, at
     * (C_N,s, F_s) */
    double fF[4], fc[4], par[5][4]; /* par: df/d(A, tau1, Km, tau2, q) */
    double kk[4], Fs[4], g[4];
    const xat *xs[4] = {&st->x0, &xh, &xh, &x1};
    Fs[0] = F;
    kk[0] = Aw * xs[0]->x - F * xs[0]->iD;
    Fs[1] = F + hh * kk[0];
    kk[1] = Aw * xh.x - Fs[1] * xh.iD;
    Fs[2] = F + hh * kk[1];
    kk[2] = Aw * xh.x - Fs[2] * xh.iD;
    Fs[3] = F + h * kk[2];
    kk[3] = Aw * x1.x - Fs[3] * x1.iD;
    const int need = k->need;
    for (int s = 0; s < 4; s++) {
        const double x = xs[s]->x, iD = xs[s]->iD, iD2 = iD * iD;
        g[s] = (Aw + Fs[s] * t2 * iD2) * iK;
        fF[s] = -iD;
        par[1][s] = Fs[s] * iD2;
        par[2][s] = -x * (1.0 - x) * g[s];
        par[3][s] = Fs[s] * x * iD2;
    }
    if (need & NEED_C)
        for (int s = 0; s < 4; s++)
            fc[s] = (1.0 - xs[s]->x) * (1.0 - xs[s]->x) * g[s];
    if (need & (NEED_A | NEED_Q))
        for (int s = 0; s < 4; s++) {
            par[0][s] = wf * xs[s]->x;
            par[4][s] = A * xs[s]->x;
        }
    for (size_t j = 0; j < k->nd; j++) {
        const int kind = k->kind[j];
        if (kind == DIR_LIN_A)
            continue;
        double P[4];
        if (kind >= 0) {
            /* one parameter of the force equation (and maybe R0, tau_c) */
            const double w = k->wq[j], *pr = par[kind];
            P[0] = w * pr[0];
            P[1] = w * pr[1];
            P[2] = w * pr[2];
            P[3] = w * pr[3];
        } else if (kind == DIR_CALCIUM) {
            P[0] = P[1] = P[2] = P[3] = 0.0;
        } else {
            const double *v = k->v[j], dq = st->dwf[j];
            for (int s = 0; s < 4; s++)
                P[s] = par[0][s] * v[FES_IP_A] + par[1][s] * v[FES_IP_TAU1] +
                       par[2][s] * v[FES_IP_KM] + par[3][s] * v[FES_IP_TAU2] + par[4][s] * dq;
        }
        const double dF = st->dy[j][0];
        double d1, d2, d3, d4;
        if (!k->cal[j]) {
            /* the calcium does not move along it: no f_c terms */
            d1 = fF[0] * dF + P[0];
            d2 = fF[1] * (dF + hh * d1) + P[1];
            d3 = fF[2] * (dF + hh * d2) + P[2];
            d4 = fF[3] * (dF + h * d3) + P[3];
        } else {
            const double di = k->ditc[j] * h, dE = st->dE[j], dc0 = st->dc[j];
            const double dch = (dc0 + 0.5 * (dE * ht + E * di)) * dech - 0.5 * di * xh.c;
            const double dc1 = (dc0 + dE * ht + E * di) * dec - di * x1.c;
            d1 = fF[0] * dF + fc[0] * dc0 + P[0];
            d2 = fF[1] * (dF + hh * d1) + fc[1] * dch + P[1];
            d3 = fF[2] * (dF + hh * d2) + fc[2] * dch + P[2];
            d4 = fF[3] * (dF + h * d3) + fc[3] * dc1 + P[3];
            st->dc[j] = dc1;
            st->dE[j] = (dE - di * E) * dec;
        }
        st->dy[j][0] = dF + h6 * (d1 + 2.0 * d2 + 2.0 * d3 + d4);
    }
    st->y[0] = F + h6 * (kk[0] + 2.0 * kk[1] + 2.0 * kk[2] + kk[3]);
    st->c = x1.c;
    st->E = E * dec;
    st->x0 = x1;
    flush(st, k);
}

/* One RK4 step of h with fatigue: (F, A, tau1, Km) and their
 * sensitivities. */
static void sstep(sstate *restrict st, const sconst *restrict k, double h)
{
    if (!k->fat) {
        sstep_plain(st, k, h);
        return;
    }
    decay(st, k, h);
    const double itc = k->itc, ht = h * itc, hh = 0.5 * h, h6 = h / 6.0;
    const double dech = st->dech, dec = st->dec;
    const double E = st->E, c0 = st->c;
    const double ch = fes_ding_cn_after(c0, 0.5 * E, ht, dech);
    const double c1 = fes_ding_cn_after(c0, E, ht, dec);
    const double cs[4] = {c0, ch, ch, c1}, as[4] = {0.0, hh, hh, h};
    double ys[4][4];
    stage sg[4];
    for (int s = 0; s < 4; s++) {
        for (int r = 0; r < 4; r++)
            ys[s][r] = st->y[r] + (s ? as[s] * sg[s - 1].f[r] : 0.0);
        stage_eval(k, st->wf, cs[s], ys[s], &sg[s]);
    }
    for (size_t d = 0; d < k->nd; d++) {
        /* the calcium's derivative: exact, through the decay too */
        const double di = k->ditc[d], dE = st->dE[d], dc0 = st->dc[d];
        /* d(c dec)/d = (dc) dec + c ddec, ddec = -h di dec */
        const double dch = (dc0 + 0.5 * (dE * ht + E * h * di)) * dech - 0.5 * h * di * ch;
        const double dc1 = (dc0 + dE * ht + E * h * di) * dec - h * di * c1;
        const double dcs[4] = {dc0, dch, dch, dc1};
        double dk[4][4], dys[4];
        for (int s = 0; s < 4; s++) {
            for (int r = 0; r < 4; r++)
                dys[r] = st->dy[d][r] + (s ? as[s] * dk[s - 1][r] : 0.0);
            stage_dir(k, &sg[s], ys[s], dys, dcs[s], st->dwf[d], d, dk[s]);
        }
        for (int r = 0; r < 4; r++)
            st->dy[d][r] += h6 * (dk[0][r] + 2.0 * dk[1][r] + 2.0 * dk[2][r] + dk[3][r]);
        st->dc[d] = dc1;
        st->dE[d] = dE * dec - h * di * E * dec;
    }
    for (int r = 0; r < 4; r++)
        st->y[r] += h6 * (sg[0].f[r] + 2.0 * sg[1].f[r] + 2.0 * sg[2].f[r] + sg[3].f[r]);
    st->c = c1;
    st->E = E * dec;
    flush(st, k);
}

/* The x-scale test of the simulator's kadvance: a step of h is too long
 * where x moves fast. */
static int too_fast(const sstate *st, const sconst *k, double h)
{
    return fabs(st->E - st->c) * h > k->kc.kscale * (st->y[3] + st->c);
}

/* The simulator's kadvance: integrate to t with the same steps. */
static void sadvance(sstate *st, const sconst *k, double t)
{
    double now = st->t;
    const double span = t - now;
    if (span > 0 && span <= k->kc.dt_max && !too_fast(st, k, span)) {
        sstep(st, k, span);
        st->t = t;
        return;
    }
    while (t > now) {
        const double rem = t - now;
        const double n = uniform_steps(&k->kc, rem);
        const double h = n == 1.0 ? rem : rem / n;
        double j = 0.0;
        for (; j < n; j += 1.0) {
            if (too_fast(st, k, h))
                break;
            sstep(st, k, h);
        }
        if (j == n)
            break;
        if (j > 0.0)
            now += j * h;
        int last;
        double hr = next_step(&k->kc, t - now, st->y[3], st->E, st->c, &last);
        sstep(st, k, hr);
        if (last)
            break;
        now += hr;
    }
    if (t > st->t)
        st->t = t;
}

/* the simulator's kpulse, with the derivative of R_i and of the width fraction. */
static int spulse(sstate *st, const sconst *k, double scale, double width_us)
{
    double R = 1.0, efac = 0.0, dtp = 0.0, R0 = k->R0;
    if (st->npulses > 0) {
        dtp = st->t - st->t_prev;
        if (!(dtp > 0))
            return -1;
        efac = exp(-dtp * k->itc);
        R0 = fes_ding_R0(k->R0, k->Km, st->y[3], k->r0km);
        R = fes_ding_R(R0, efac);
    }
    st->E += scale * R;
    double u = 0.0, eu = 0.0;
    if (k->width) {
        st->wf = fes_width_fraction(&k->w, width_us);
        if (width_us > k->w.pd0_us) {
            u = (width_us - k->w.pd0_us) / k->w.pdt_us;
            eu = exp(-u);
        }
    }
    for (size_t d = 0; d < k->nd; d++) {
        const double *v = k->v[d];
        if (st->npulses > 0) {
            double dR0 = v[FES_IP_R0] + (k->r0km ? st->dy[d][3] - v[FES_IP_KM] : 0.0);
            st->dE[d] += scale * (dR0 * efac - (R0 - 1.0) * efac * dtp * k->ditc[d]);
        }
        if (k->width) {
            /* wf = 1 - exp(-u), u = (pd - pd0)/pdt; 0 at or below pd0 */
            double du = -v[FES_IP_PD0] / k->w.pdt_us - u * v[FES_IP_PDT] / k->w.pdt_us;
            st->dwf[d] = eu * du;
        }
    }
    st->t_prev = st->t;
    st->npulses++;
    return 0;
}

int fes_sens_supported(const fes_params *p, int i)
{
    if (i >= FES_IP_A && i <= FES_IP_TAU_C)
        return 1;
    if (i >= FES_IP_ALPHA_A && i <= FES_IP_TAU_FAT)
        return p->has_fatigue;
    if (i == FES_IP_PD0 || i == FES_IP_PDT)
        return p->has_width;
    return 0;
}

static int dir_kind(const sconst *k, const double *v)
{
    int nq = 0, q = 0, other = 0;
    for (int i = 0; i < FES_IP_COUNT; i++) {
        if (v[i] == 0.0)
            continue;
        int found = -1;
        for (int j = 0; j < 4; j++)
            found = dir_q[j] == i ? j : found;
        if (found >= 0) {
            nq++;
            q = found;
        } else if (i != FES_IP_R0 && i != FES_IP_TAU_C) {
            other = 1; /* pd0, pdt (through q), fatigue rates */
        }
    }
    if (other || nq > 1)
        return DIR_GENERAL;
    if (nq == 0)
        return DIR_CALCIUM;
    if (q == 0 && !k->fat && !k->width && v[FES_IP_R0] == 0.0 && v[FES_IP_TAU_C] == 0.0)
        return DIR_LIN_A;
    return q;
}

static int sconst_init(sconst *k, const fes_params *p, double dt_max_ms, size_t nd,
                       const double *dir, fes_error *err)
{
    fes_sim s;
    int rc = fes_sim_init(&s, p, dt_max_ms, err);
    if (rc < 0)
        return rc;
    if (nd > ND_MAX)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%zu directions: at most %d", nd, ND_MAX);
    memset(k, 0, sizeof *k);
    k->A = p->A;
    k->tau1 = p->tau1_ms;
    k->tau2 = p->tau2_ms;
    k->Km = p->Km;
    k->R0 = p->R0;
    k->tau_c = p->tau_c_ms;
    k->itc = 1.0 / p->tau_c_ms;
    kconst_load(&k->kc, &s);
    k->fat = p->has_fatigue;
    if (k->fat) {
        k->aA = p->fatigue.alpha_A;
        k->aT = p->fatigue.alpha_tau1;
        k->aK = p->fatigue.alpha_Km;
        k->tau_fat = p->fatigue.tau_fat_ms;
        k->ifat = 1.0 / p->fatigue.tau_fat_ms;
        k->r0km = p->fatigue.r0_follows_km;
    }
    k->width = p->has_width;
    k->w = p->width;
    k->nd = nd;
    for (size_t d = 0; d < nd; d++) {
        for (int i = 0; i < FES_IP_COUNT; i++) {
            double vi = dir[d * FES_IP_COUNT + (size_t)i];
            if (!isfinite(vi) || (vi != 0.0 && !fes_sens_supported(p, i)))
                return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                     "direction %zu: %s = %.9g: no sensitivity to it", d + 1,
                                     fes_iparam_name(p, i), vi);
            k->v[d][i] = vi;
        }
        k->ditc[d] = -k->v[d][FES_IP_TAU_C] * k->itc * k->itc;
        k->kind[d] = dir_kind(k, k->v[d]);
        k->wq[d] = k->kind[d] >= 0 ? k->v[d][dir_q[k->kind[d]]] : 0.0;
        k->cal[d] = k->v[d][FES_IP_R0] != 0.0 || k->v[d][FES_IP_TAU_C] != 0.0 ||
                    (k->r0km && k->v[d][FES_IP_KM] != 0.0) || k->fat;
        static const int bit[4] = {NEED_A, NEED_T1, NEED_KM, NEED_T2};
        if (k->kind[d] >= 0)
            k->need |= bit[k->kind[d]]; /* tau1, Km, tau2: always computed */
        else if (k->kind[d] == DIR_GENERAL)
            k->need |= NEED_A | NEED_T1 | NEED_KM | NEED_T2 | NEED_Q;
        if (k->cal[d] && k->kind[d] != DIR_LIN_A)
            k->need |= NEED_C;
    }
    return FES_OK;
}

static void sstate_init(sstate *st, const sconst *k)
{
    memset(st, 0, sizeof *st);
    st->hc = -1.0;
    st->x0.c = -1.0;
    st->y[1] = k->A;
    st->y[2] = k->tau1;
    st->y[3] = k->Km;
    st->wf = k->width ? 0.0 : 1.0;
    for (size_t d = 0; d < k->nd; d++) {
        st->dy[d][1] = k->v[d][FES_IP_A];
        st->dy[d][2] = k->v[d][FES_IP_TAU1];
        st->dy[d][3] = k->v[d][FES_IP_KM];
    }
}

int fes_sens_eval(const fes_params *p, const fes_train *tr, double dt_max_ms, const double *t_ms,
                  size_t n, size_t nd, const double *dir, double *force_n, double *S,
                  fes_error *err)
{
    sconst k;
    int rc = sconst_init(&k, p, dt_max_ms, nd, dir, err);
    if (rc < 0)
        return rc;
    if ((rc = fes_sim_check_train(p, tr, err)) < 0)
        return rc;
    if (tr->current_ma)
        for (size_t i = 0; i < tr->n; i++)
            if (!isnan(tr->current_ma[i]))
                return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                     "pulse %zu gives a current: the sensitivities take "
                                     "alpha scales only",
                                     i + 1);
    sstate st;
    sstate_init(&st, &k);
    size_t next = 0;
    double tlast = -FES_INF, acc = 0.0, lin[ND_MAX];
    for (size_t d = 0; d < nd; d++)
        lin[d] = k.v[d][FES_IP_A] / k.A; /* dF = F dA / A where the force is linear in A */
    for (size_t i = 0; i < n; i++) {
        const double t = t_ms[i];
        if (!isfinite(t) || t < tlast)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "sample %zu: time %.9g ms is not finite or out of order", i + 1,
                                 t);
        tlast = t;
        if (t < 0) {
            if (force_n)
                force_n[i] = 0.0;
            for (size_t d = 0; d < nd; d++)
                S[i * nd + d] = 0.0;
            continue;
        }
        while (next < tr->n && tr->t_ms[next] <= t) {
            sadvance(&st, &k, tr->t_ms[next]);
            if (spulse(&st, &k, tr->alpha[next], fes_train_pulse_width(tr, next)) < 0)
                return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                     "pulse %zu: at the time of the previous one", next + 1);
            next++;
        }
        sadvance(&st, &k, t);
        if (force_n)
            force_n[i] = st.y[0];
        /* a non-finite value stays so: one test of their sum at the end */
        acc += st.y[0];
        for (size_t d = 0; d < nd; d++) {
            const double v = k.kind[d] == DIR_LIN_A ? st.y[0] * lin[d] : st.dy[d][0];
            S[i * nd + d] = v;
            acc += v;
        }
    }
    if (!isfinite(acc) || !isfinite(st.y[1]))
        return fes_error_set(err, FES_FAIL(FES_ERANGE), NULL, 0,
                             "the force or a sensitivity became non-finite: parameters too "
                             "extreme");
    return FES_OK;
}

/* ---- the information ---- */

/* A free parameter that may take negative values has no log coordinate. */
static int may_be_negative(int i)
{
    return i == FES_IP_OFFSET || i == FES_IP_ALPHA_A || i == FES_IP_ALPHA_TAU1 ||
           i == FES_IP_ALPHA_KM || i == FES_IP_IS || i == FES_IP_CR;
}

double fes_iparam_value(const fes_params *p, int i)
{
    if (i >= FES_IP_A && i <= FES_IP_TAU_C)
        return fes_params_get(p, i); /* FES_IP_* and FES_P_* agree there */
    switch (i) {
    case FES_IP_ALPHA_A: return p->fatigue.alpha_A;
    case FES_IP_ALPHA_TAU1: return p->fatigue.alpha_tau1;
    case FES_IP_ALPHA_KM: return p->fatigue.alpha_Km;
    case FES_IP_TAU_FAT: return p->fatigue.tau_fat_ms;
    case FES_IP_PD0: return p->width.pd0_us;
    case FES_IP_PDT: return p->width.pdt_us;
    case FES_IP_DAMPING: return p->joint.damping_nms_per_rad;
    case FES_IP_PASSIVE_SCALE: return p->joint.passive_scale;
    case FES_IP_THETA0: return p->joint.theta0_deg;
    default: return FES_NAN;
    }
}

int fes_fim_setup_init(fes_fim_setup *s, const fes_params *p, const int *which, size_t nfree,
                       int r0_tie, double dt_max_ms, fes_error *err)
{
    int rc = fes_params_validate(p, err);
    if (rc < 0)
        return rc;
    if (nfree < 1 || nfree > FES_IP_COUNT)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%zu free parameters: give 1 to %d", nfree, FES_IP_COUNT);
    memset(s, 0, sizeof *s);
    s->model = *p;
    s->nfree = nfree;
    s->dt_max_ms = dt_max_ms;
    int r0_free = 0;
    for (size_t k = 0; k < nfree; k++) {
        int i = which[k];
        if (i < 0 || i >= FES_IP_COUNT)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "free parameter %zu: no such quantity (%d)", k + 1, i);
        const char *name = fes_iparam_name(p, i);
        for (size_t j = 0; j < k; j++)
            if (which[j] == i)
                return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                     "%s: listed twice among the free parameters", name);
        if (may_be_negative(i))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "%s may be negative: the information is taken in log "
                                 "coordinates, so a free parameter must be positive",
                                 name);
        if (!fes_sens_supported(p, i))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "%s: the model has no such parameter, or its sensitivity is "
                                 "not propagated",
                                 name);
        double v = fes_iparam_value(p, i);
        if (!(v > 0) || !isfinite(v))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "%s = %.9g: a free parameter must be > 0 (log coordinates)",
                                 name, v);
        s->which[k] = i;
        s->value[k] = v;
        r0_free |= i == FES_IP_R0;
    }
    s->r0_tie = r0_tie && !r0_free;
    return FES_OK;
}

const char *fes_fim_name(const fes_fim_setup *s, size_t k)
{
    return fes_iparam_name(&s->model, s->which[k]);
}

/* The directions of the log coordinates: theta_k e_k (and e_R0 for Km
 * under the tie, since R0 = Km + 1.04 moves with it). */
static void log_dirs(const fes_fim_setup *s, double *dir)
{
    memset(dir, 0, s->nfree * FES_IP_COUNT * sizeof *dir);
    for (size_t k = 0; k < s->nfree; k++) {
        int i = s->which[k];
        dir[k * FES_IP_COUNT + (size_t)i] = s->value[k];
        if (i == FES_IP_KM && s->r0_tie)
            dir[k * FES_IP_COUNT + FES_IP_R0] = s->value[k];
    }
}

int fes_fim_add(const fes_fim_setup *s, const fes_train *tr, const double *t_ms, size_t n,
                double *work, double *M, double *peak_n, fes_error *err)
{
    const size_t p = s->nfree;
    double dir[FES_IP_COUNT * FES_IP_COUNT];
    log_dirs(s, dir);
    double *force = work, *S = work + n;
    int rc = fes_sens_eval(&s->model, tr, s->dt_max_ms, t_ms, n, p, dir, force, S, err);
    if (rc < 0)
        return rc;
    double peak = 0.0;
    for (size_t i = 0; i < n; i++)
        if (force[i] > peak)
            peak = force[i];
    fes_fim_add_rows(p, S, n, M);
    if (peak_n)
        *peak_n = peak;
    return FES_OK;
}

void fes_fim_add_rows(size_t p, const double *J, size_t n, double *M)
{
    for (size_t i = 0; i < n; i++) {
        const double *r = J + i * p;
        for (size_t a = 0; a < p; a++)
            for (size_t b = a; b < p; b++)
                M[a * p + b] += r[a] * r[b];
    }
    for (size_t a = 0; a < p; a++)
        for (size_t b = 0; b < a; b++)
            M[a * p + b] = M[b * p + a];
}

/* The relative step of fes_fim_add_fd's central differences: their
 * truncation error (h^2 ~ 1e-10 relative) and the rounding of the
 * model's values (1e-16 / h) both stay far below a figure's digits. */
#define FD_STEP 1e-5

int fes_fim_add_fd(const fes_fim_setup *s, fes_fim_model_fn model, void *ctx, size_t n,
                   double *work, double *M, fes_error *err)
{
    const size_t p = s->nfree;
    double *J = work, *up = work + n * p, *dn = up + n;
    double x[FES_IP_COUNT];
    memcpy(x, s->value, p * sizeof *x);
    for (size_t j = 0; j < p; j++) {
        /* d y / d log theta_j = (y(theta e^h) - y(theta e^-h)) / 2h */
        x[j] = s->value[j] * exp(FD_STEP);
        int rc = model(ctx, x, up);
        x[j] = s->value[j] * exp(-FD_STEP);
        if (rc >= 0)
            rc = model(ctx, x, dn);
        x[j] = s->value[j];
        if (rc < 0)
            return fes_error_set(err, rc, NULL, 0,
                                 "%s: the model cannot be evaluated about its value %.9g",
                                 fes_fim_name(s, j), s->value[j]);
        for (size_t i = 0; i < n; i++)
            J[i * p + j] = (up[i] - dn[i]) / (2.0 * FD_STEP);
    }
    fes_fim_add_rows(p, J, n, M);
    return FES_OK;
}

size_t fes_fim_grid_count(const fes_train *tr)
{
    double end = tr->end_ms;
    if (tr->n && tr->t_ms[tr->n - 1] > end)
        end = tr->t_ms[tr->n - 1];
    return (size_t)floor(end + 1e-9) + 1;
}

int fes_fim_add_train(const fes_fim_setup *s, const fes_train *tr, double *M, double *peak_n,
                      fes_error *err)
{
    const size_t n = fes_fim_grid_count(tr), p = s->nfree;
    double *t = fes_malloc(n * sizeof *t), *work = fes_malloc(n * (p + 1) * sizeof *work);
    int rc = FES_OK;
    if (!t || !work) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    } else {
        for (size_t i = 0; i < n; i++)
            t[i] = (double)i;
        rc = fes_fim_add(s, tr, t, n, work, M, peak_n, err);
    }
    fes_free(t);
    fes_free(work);
    return rc;
}

/* Rank-deficient beyond this condition number (double precision). */
#define COND_SINGULAR 1e14

int fes_fim_stats_compute(const fes_fim_setup *s, const double *M, double sd_n,
                          fes_fim_stats *st, fes_error *err)
{
    const size_t p = s->nfree;
    if (!(sd_n > 0) || !isfinite(sd_n))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "noise sd %.9g N: must be finite and > 0", sd_n);
    memset(st, 0, sizeof *st);
    st->p = p;
    st->singular = 1;
    st->d_criterion = FES_NAN;
    st->cond = FES_INF;
    for (size_t a = 0; a < FES_IP_COUNT; a++) {
        st->se[a] = st->rel_se[a] = FES_NAN;
        for (size_t b = 0; b < FES_IP_COUNT; b++)
            st->corr[a][b] = FES_NAN;
    }
    gsl_matrix *m = gsl_matrix_alloc(p, p), *ev = gsl_matrix_alloc(p, p);
    gsl_vector *eval = gsl_vector_alloc(p);
    gsl_eigen_symm_workspace *w = gsl_eigen_symm_alloc(p);
    int rc = FES_OK;
    if (!m || !ev || !eval || !w) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        goto out;
    }
    const double iv = 1.0 / (sd_n * sd_n);
    int finite = 1;
    for (size_t a = 0; a < p; a++)
        for (size_t b = 0; b < p; b++) {
            double x = M[a * p + b] * iv;
            finite &= isfinite(x);
            gsl_matrix_set(m, a, b, x);
            gsl_matrix_set(ev, a, b, x);
        }
    if (!finite)
        goto out;
    fes_gsl_quiet();
    gsl_eigen_symm(ev, eval, w);
    double lo = FES_INF, hi = 0.0;
    for (size_t a = 0; a < p; a++) {
        double e = gsl_vector_get(eval, a);
        lo = e < lo ? e : lo;
        hi = e > hi ? e : hi;
    }
    if (!(lo > 0) || !(hi / lo < COND_SINGULAR)) {
        st->cond = lo > 0 ? hi / lo : FES_INF;
        goto out;
    }
    st->cond = hi / lo;
    if (gsl_linalg_cholesky_decomp1(m) != GSL_SUCCESS)
        goto out;
    double ld = 0.0;
    for (size_t a = 0; a < p; a++)
        ld += 2.0 * log(gsl_matrix_get(m, a, a));
    if (gsl_linalg_cholesky_invert(m) != GSL_SUCCESS)
        goto out;
    st->singular = 0;
    st->d_criterion = ld / (double)p;
    for (size_t a = 0; a < p; a++) {
        st->rel_se[a] = sqrt(gsl_matrix_get(m, a, a));
        st->se[a] = s->value[a] * st->rel_se[a];
    }
    for (size_t a = 0; a < p; a++)
        for (size_t b = 0; b < p; b++)
            st->corr[a][b] = a == b ? 1.0
                                    : gsl_matrix_get(m, a, b) / (st->rel_se[a] * st->rel_se[b]);
out:
    gsl_matrix_free(m);
    gsl_matrix_free(ev);
    gsl_vector_free(eval);
    gsl_eigen_symm_free(w);
    return rc;
}
