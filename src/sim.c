/*
 * sim.c - Ding model integration: exact calcium, RK4 force (see fes/sim.h).
 *
 * Ding J, Wexler AS, Binder-Macleod SA (2000), J Appl Physiol 88:917, Eqs. 1-3;
 * fatigue after Ding et al. (2003), J Electromyogr Kinesiol 13:575.
 * RK4: Abramowitz & Stegun 25.5.10.
 *
 * The hot loops copy the state into a small local struct (`kern`) and the
 * constants into another (`kconst`), run always-inlined step functions on
 * them and store the state back once: stores through a fes_sim pointer
 * could alias its parameters, which would force a reload of every constant
 * at every step. One step per 1 ms sample then costs a few tens of
 * instructions.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "ding_force.h"
#include "fes/sim.h"
#include "fes_internal.h"

#if defined(__GNUC__) || defined(__clang__)
#define HOT static inline __attribute__((always_inline))
#else
#define HOT static inline
#endif

/* Pairs of doubles. The RK4 step handles two independent quantities side by
 * side (C_N at t + h/2 and t + h; and each stage's (alpha, beta) of the
 * linear force equation), so one SSE2 instruction does the work of two.
 * Each lane rounds exactly as the scalar operation would. */
#if defined(__GNUC__) || defined(__clang__)
typedef double v2 __attribute__((vector_size(16)));
HOT v2 v2_set(double a, double b) { return (v2){a, b}; }
HOT v2 v2_add(v2 x, v2 y) { return x + y; }
HOT v2 v2_sub(v2 x, v2 y) { return x - y; }
HOT v2 v2_mul(v2 x, v2 y) { return x * y; }
HOT v2 v2_div(v2 x, v2 y) { return x / y; }
HOT double v2_lo(v2 x) { return x[0]; }
HOT double v2_hi(v2 x) { return x[1]; }
#else
typedef struct v2 {
    double v[2];
} v2;
HOT v2 v2_set(double a, double b) { return (v2){{a, b}}; }
HOT v2 v2_add(v2 x, v2 y) { return v2_set(x.v[0] + y.v[0], x.v[1] + y.v[1]); }
HOT v2 v2_sub(v2 x, v2 y) { return v2_set(x.v[0] - y.v[0], x.v[1] - y.v[1]); }
HOT v2 v2_mul(v2 x, v2 y) { return v2_set(x.v[0] * y.v[0], x.v[1] * y.v[1]); }
HOT v2 v2_div(v2 x, v2 y) { return v2_set(x.v[0] / y.v[0], x.v[1] / y.v[1]); }
HOT double v2_lo(v2 x) { return x.v[0]; }
HOT double v2_hi(v2 x) { return x.v[1]; }
#endif
HOT v2 v2_dup(double a) { return v2_set(a, a); }

/* Fraction of the time scale of x = C_N/(Km + C_N) that one step may span.
 * Right after a pulse, when C_N is small beside Km, x rises on the scale
 * (Km + C_N) tau_c / |E - C_N| (about 2 ms for ding2003's Km = 0.103), far
 * below 1 ms steps; the limit refines only those few steps. 0.1 keeps the
 * error of ding2003 trains below 3e-5 N (docs/model.md). */
#define X_SCALE_FRACTION 0.1

/* Largest step in units of tau1 for which RK4 stays stable on the force's
 * decay (the stability interval of RK4 on the real axis is 2.785). */
#define STABLE_STEPS_PER_TAU1 2.5

/* Constants of a run. */
typedef struct kconst {
    double A, tau1, tau2, Km, R0, itc; /* rest values; itc = 1/tau_c */
    double kscale;                      /* X_SCALE_FRACTION tau_c */
    double dt_max;
    double h_floor;                     /* smallest refined step */
    double a_fat, t_fat, k_fat, ifat; /* fatigue rates; ifat = 1/tau_fat */
    int r0_follows_km;
    int has_width;                    /* Ding 2007: A set by each pulse's width */
    fes_width width;
} kconst;

/* The evolving state of a run (mirrors the fields of fes_sim). */
typedef struct kern {
    double t, E, c, F;
    double a0, k0;       /* force coefficients at t (fatigue off) */
    double A, tau1, Km;  /* fatigue states */
    double wf, Aw;       /* width fraction of the last pulse; A wf (fatigue off) */
    double t_prev;
    size_t npulses, nsteps;
    double hc, dec, dech; /* step whose decay factors are cached */
    double dtpc, efac;    /* pulse interval whose exp(-dt/tau_c) is cached */
} kern;

static void kconst_load(kconst *kc, const fes_sim *s)
{
    const fes_params *p = &s->p;
    kc->A = p->A;
    kc->tau1 = p->tau1_ms;
    kc->tau2 = p->tau2_ms;
    kc->Km = p->Km;
    kc->R0 = p->R0;
    kc->itc = s->inv_tau_c;
    kc->kscale = X_SCALE_FRACTION * p->tau_c_ms;
    kc->dt_max = s->dt_max_ms;
    kc->h_floor = s->dt_max_ms < 1e-3 ? s->dt_max_ms : 1e-3;
    kc->a_fat = p->fatigue.alpha_A;
    kc->t_fat = p->fatigue.alpha_tau1;
    kc->k_fat = p->fatigue.alpha_Km;
    kc->ifat = p->has_fatigue ? 1.0 / p->fatigue.tau_fat_ms : 0.0;
    kc->r0_follows_km = p->has_fatigue && p->fatigue.r0_follows_km;
    kc->has_width = p->has_width;
    kc->width = p->width;
}

static void kern_load(kern *k, const fes_sim *s)
{
    k->t = s->t_ms;
    k->E = s->E;
    k->c = s->cn;
    k->F = s->F;
    k->a0 = s->a_now;
    k->k0 = s->k_now;
    k->A = s->A;
    k->tau1 = s->tau1_ms;
    k->Km = s->Km;
    k->wf = s->width_frac;
    k->Aw = s->p.A * s->width_frac;
    k->t_prev = s->t_prev_ms;
    k->npulses = s->n_pulses;
    k->nsteps = s->n_steps;
    k->hc = s->h_cached;
    k->dec = s->dec;
    k->dech = s->dec_half;
    k->dtpc = s->dtp_cached;
    k->efac = s->pulse_decay;
}

static void kern_store(const kern *k, fes_sim *s)
{
    s->t_ms = k->t;
    s->E = k->E;
    s->cn = k->c;
    s->F = k->F;
    s->a_now = k->a0;
    s->k_now = k->k0;
    s->A = k->A;
    s->tau1_ms = k->tau1;
    s->Km = k->Km;
    s->width_frac = k->wf;
    s->t_prev_ms = k->t_prev;
    s->n_pulses = k->npulses;
    s->n_steps = k->nsteps;
    s->h_cached = k->hc;
    s->dec = k->dec;
    s->dec_half = k->dech;
    s->dtp_cached = k->dtpc;
    s->pulse_decay = k->efac;
}

/* The force equation at calcium c, fatigue off, as dF/dt = a - k F
 * (fes_ding_force_coeffs) with the run's rest values. */
HOT void force_coeffs(const kconst *kc, double A, double c, double *a, double *k)
{
    fes_ding_force_coeffs(A, kc->tau1, kc->tau2, kc->Km, c, a, k);
}

/* Length of the next step towards t: the whole span if allowed, else the
 * span split evenly into steps of at most dt_max and of at most
 * X_SCALE_FRACTION of x's time scale. Sets *last when it reaches t. */
HOT double next_step(const kconst *kc, double span, double km, double E, double c, int *last)
{
    double hmax = kc->dt_max;
    double rate = fabs(E - c); /* tau_c |dC_N/dt| */
    if (rate * hmax > kc->kscale * (km + c)) {
        hmax = kc->kscale * (km + c) / rate;
        /* A vanishing Km would ask for vanishing steps: the floor bounds
         * the work (at most 1000 steps per ms) at some accuracy for Km far
         * below any muscle's. */
        if (!(hmax >= kc->h_floor))
            hmax = kc->h_floor;
    }
    if (span <= hmax * (1.0 + 1e-12)) {
        *last = 1;
        return span;
    }
    *last = 0;
    return span / ceil(span / hmax);
}

/* Decay factors of a step of h: on a uniform grid every step has the same
 * h and exp() runs once per run. A step within 1e-12 relative of the
 * cached one differs by rounding only. */
HOT void step_factors(kern *k, const kconst *kc, double h)
{
    if (fabs(h - k->hc) > 1e-12 * h) {
        k->hc = h;
        k->dech = exp(-0.5 * h * kc->itc);
        k->dec = k->dech * k->dech;
    }
}

/* One RK4 step of h, no pulse inside, fatigue off, on the exact C_N at t,
 * t + h/2 and t + h. The equation is linear in F, dF/dt = a - k F, so each
 * RK4 stage is alpha_i + beta_i F and the step is F <- P F + Q with P and Q
 * independent of F: only one multiply-add on the chain from one step's F to
 * the next. With u = k(t+h/2) h/2 and v = k(t+h) h, the stages are
 *     (alpha_2, beta_2) = (a_h, -k_h) - u (a_0, -k_0)
 *     (alpha_3, beta_3) = (a_h, -k_h) - u (alpha_2, beta_2)
 *     (alpha_4, beta_4) = (a_1, -k_1) - v (alpha_3, beta_3)
 *     (Q, P - 1) = h/6 ((a_0, -k_0) + 2 (alpha_2, beta_2) + 2 (alpha_3, beta_3)
 *                       + (alpha_4, beta_4))
 * (textbook RK4, Abramowitz & Stegun 25.5.10), pairs computed as one.
 * The coefficients at t + h start the next step (C_N is continuous across a
 * pulse, so they stay valid). */
HOT void step_plain(kern *k, const kconst *kc, double h)
{
    step_factors(k, kc, h);
    const double E = k->E, c0 = k->c, ht = h * kc->itc;
    /* C_N at t + h/2 and t + h, and the force coefficients there */
    const v2 c = v2_mul(v2_add(v2_dup(c0), v2_mul(v2_set(0.5 * E, E), v2_dup(ht))),
                        v2_set(k->dech, k->dec));
    const v2 d1 = v2_add(v2_dup(kc->Km), c);
    const v2 d2 = v2_add(v2_mul(v2_dup(kc->tau1), d1), v2_mul(v2_dup(kc->tau2), c));
    const v2 dd = v2_mul(d1, d2);
    double ah, kh, a1, k1;
    if (v2_lo(dd) < 1e300 && v2_hi(dd) < 1e300) {
        const v2 inv = v2_div(v2_dup(1.0), dd);
        const v2 a = v2_mul(v2_mul(v2_mul(v2_dup(k->Aw), c), d2), inv);
        const v2 kk = v2_mul(v2_mul(d1, d1), inv);
        ah = v2_lo(a);
        a1 = v2_hi(a);
        kh = v2_lo(kk);
        k1 = v2_hi(kk);
    } else {
        force_coeffs(kc, k->Aw, v2_lo(c), &ah, &kh);
        force_coeffs(kc, k->Aw, v2_hi(c), &a1, &k1);
    }
    const v2 s0 = v2_set(k->a0, -k->k0), sh = v2_set(ah, -kh), s1 = v2_set(a1, -k1);
    const v2 u = v2_dup(kh * (0.5 * h)), v = v2_dup(k1 * h);
    const v2 s2 = v2_sub(sh, v2_mul(u, s0));
    const v2 s3 = v2_sub(sh, v2_mul(u, s2));
    const v2 s4 = v2_sub(s1, v2_mul(v, s3));
    const v2 sum = v2_add(v2_add(v2_add(s0, v2_add(s2, s2)), v2_add(s3, s3)), s4);
    const v2 qp = v2_mul(v2_dup(h * (1.0 / 6.0)), sum);
    k->F = (1.0 + v2_hi(qp)) * k->F + v2_lo(qp);
    k->c = v2_hi(c);
    k->E = E * k->dec;
    k->a0 = a1;
    k->k0 = k1;
}

/* Right-hand side of (F, A, tau1, Km) with fatigue, at calcium c. */
HOT void rhs_fatigue(const kconst *kc, double wf, double c, const double y[4], double dy[4])
{
    dy[0] = fes_ding_force_rate(y[1] * wf, y[2], kc->tau2, y[3], c, y[0]);
    dy[1] = fes_ding_fatigue_rate(y[1], kc->A, kc->ifat, kc->a_fat, y[0]);
    dy[2] = fes_ding_fatigue_rate(y[2], kc->tau1, kc->ifat, kc->t_fat, y[0]);
    dy[3] = fes_ding_fatigue_rate(y[3], kc->Km, kc->ifat, kc->k_fat, y[0]);
}

/* One classical RK4 step of h for the fatigue model. */
HOT void step_fatigue(kern *k, const kconst *kc, double h)
{
    step_factors(k, kc, h);
    const double E = k->E, c0 = k->c, ht = h * kc->itc;
    const double ch = fes_ding_cn_after(c0, 0.5 * E, ht, k->dech);
    const double c1 = fes_ding_cn_after(c0, E, ht, k->dec);
    double y[4] = {k->F, k->A, k->tau1, k->Km};
    double d1[4], d2[4], d3[4], d4[4], yt[4];
    rhs_fatigue(kc, k->wf, c0, y, d1);
    for (int i = 0; i < 4; i++)
        yt[i] = y[i] + 0.5 * h * d1[i];
    rhs_fatigue(kc, k->wf, ch, yt, d2);
    for (int i = 0; i < 4; i++)
        yt[i] = y[i] + 0.5 * h * d2[i];
    rhs_fatigue(kc, k->wf, ch, yt, d3);
    for (int i = 0; i < 4; i++)
        yt[i] = y[i] + h * d3[i];
    rhs_fatigue(kc, k->wf, c1, yt, d4);
    const double h6 = h * (1.0 / 6.0);
    k->F = y[0] + h6 * (d1[0] + 2.0 * d2[0] + 2.0 * d3[0] + d4[0]);
    k->A = y[1] + h6 * (d1[1] + 2.0 * d2[1] + 2.0 * d3[1] + d4[1]);
    k->tau1 = y[2] + h6 * (d1[2] + 2.0 * d2[2] + 2.0 * d3[2] + d4[2]);
    k->Km = y[3] + h6 * (d1[3] + 2.0 * d2[3] + 2.0 * d3[3] + d4[3]);
    k->c = c1;
    k->E = E * k->dec;
}

/* Values that decay for long enough become subnormal (a 1 ms tau1 takes
 * the force to 1e-308 N within a 700 ms rest), and subnormal arithmetic is
 * about a hundred times slower on common CPUs. The states are >= 0, and
 * anything below 1e-200 (newtons, or calcium) is physically 0. */
#define FLUSH_BELOW 1e-200

HOT void flush_tiny(kern *k)
{
    if (k->F < FLUSH_BELOW)
        k->F = 0.0;
    if (k->E < FLUSH_BELOW)
        k->E = 0.0;
    if (k->c < FLUSH_BELOW) {
        k->c = 0.0;
        k->a0 = 0.0;
    }
}

/* One step of h and its bookkeeping. */
HOT void kstep(kern *k, const kconst *kc, double h, int fat)
{
    if (fat)
        step_fatigue(k, kc, h);
    else
        step_plain(k, kc, h);
    flush_tiny(k);
    k->nsteps++;
}

/* The fast loops' form of step_plain and flush_tiny (fatigue off), for
 * runs of steps with no pulse inside: the same arithmetic, lane for lane
 * (the same bits), with what the run holds fixed out of the loop, the state
 * in registers, and each stage's beta kept negated (k - ..., where
 * step_plain has -k + ...: negation is exact and rounding symmetric, so
 * the values are step_plain's up to their sign), which saves the sign
 * flips and the packing of the pairs: about 40 % fewer instructions a step
 * than kstep. step_plain's test of an overflowing product is made once for
 * the run (pfast_ok). */
typedef struct pfast {
    double E, c0, F;
    double d10; /* Km + c0, the refinement test's */
    v2 s0;      /* (alpha, -beta) of the step's first stage */
} pfast;

/* The run's constants; the decay factors are those cached in k. */
typedef struct pfast_const {
    v2 fac, vkm, vt1, vt2, vaw, one;
    double dec, km, ks;
} pfast_const;

/* With no pulse inside a run, C_N(t) = (c0 + E t/tau_c) exp(-t/tau_c)
 * stays below c0 + E and the product d1 d2 grows with C_N: if it is far
 * from overflowing there, no step of the run needs step_plain's test. */
HOT int pfast_ok(const kern *k, const kconst *kc)
{
    const double cmax = (k->c + k->E) * (1.0 + 1e-12);
    const double d1max = kc->Km + cmax;
    return d1max * (kc->tau1 * d1max + kc->tau2 * cmax) < 1e299;
}

HOT void pfast_load(pfast *f, pfast_const *pc, const kern *k, const kconst *kc)
{
    f->E = k->E;
    f->c0 = k->c;
    f->F = k->F;
    f->d10 = kc->Km + k->c;
    f->s0 = v2_set(k->a0, k->k0);
    pc->fac = v2_set(k->dech, k->dec);
    pc->vkm = v2_dup(kc->Km);
    pc->vt1 = v2_dup(kc->tau1);
    pc->vt2 = v2_dup(kc->tau2);
    pc->vaw = v2_dup(k->Aw);
    pc->one = v2_dup(1.0);
    pc->dec = k->dec;
    pc->km = kc->Km;
    pc->ks = kc->kscale;
}

HOT void pfast_store(const pfast *f, kern *k, size_t steps)
{
    k->E = f->E;
    k->c = f->c0;
    k->F = f->F;
    k->a0 = v2_lo(f->s0);
    k->k0 = v2_hi(f->s0);
    k->nsteps += steps;
}

/* x's time scale allows a step of h (kadvance's test). */
HOT int pfast_fits(const pfast *f, const pfast_const *pc, double h)
{
    return !(fabs(f->E - f->c0) * h > pc->ks * f->d10);
}

/* One step of h: vht = h/tau_c, uvh = (h/2, h), h6 = h/6 (both lanes). */
HOT void pfast_step(pfast *f, const pfast_const *pc, v2 vht, v2 uvh, v2 h6)
{
    const double E = f->E;
    const v2 c = v2_mul(v2_add(v2_dup(f->c0), v2_mul(v2_set(0.5 * E, E), vht)), pc->fac);
    const v2 d1 = v2_add(pc->vkm, c);
    const v2 d2 = v2_add(v2_mul(pc->vt1, d1), v2_mul(pc->vt2, c));
    const v2 inv = v2_div(pc->one, v2_mul(d1, d2));
    const v2 a = v2_mul(v2_mul(v2_mul(pc->vaw, c), d2), inv);
    const v2 kk = v2_mul(v2_mul(d1, d1), inv);
    /* sh = (a_h, k_h), s1 = (a_1, k_1); u = k_h h/2, v = k_1 h */
    const v2 sh = v2_set(v2_lo(a), v2_lo(kk)), s1 = v2_set(v2_hi(a), v2_hi(kk));
    const v2 uv = v2_mul(kk, uvh);
    const v2 u = v2_dup(v2_lo(uv)), v = v2_dup(v2_hi(uv));
    const v2 s0 = f->s0;
    const v2 s2 = v2_sub(sh, v2_mul(u, s0));
    const v2 s3 = v2_sub(sh, v2_mul(u, s2));
    const v2 s4 = v2_sub(s1, v2_mul(v, s3));
    const v2 sum = v2_add(v2_add(v2_add(s0, v2_add(s2, s2)), v2_add(s3, s3)), s4);
    const v2 qp = v2_mul(h6, sum);
    double F = (1.0 - v2_hi(qp)) * f->F + v2_lo(qp);
    double c0 = v2_hi(c), En = E * pc->dec;
    f->d10 = v2_hi(d1);
    f->s0 = s1;
    /* flush_tiny, one test in the common case (a NaN state ends the run
     * anyway: kern_finite) */
    double m = F < En ? F : En;
    m = m < c0 ? m : c0;
    if (m < FLUSH_BELOW) {
        if (F < FLUSH_BELOW)
            F = 0.0;
        if (En < FLUSH_BELOW)
            En = 0.0;
        if (c0 < FLUSH_BELOW) {
            c0 = 0.0;
            f->d10 = pc->km;
            f->s0 = v2_set(0.0, v2_hi(s1));
        }
    }
    f->F = F;
    f->c0 = c0;
    f->E = En;
}

/* Up to n steps of h, fatigue off, while x's time scale allows them;
 * returns the number taken. */
HOT double uniform_plain(kern *k, const kconst *kc, double h, double n)
{
    if (!pfast_ok(k, kc)) {
        double j = 0.0;
        for (; j < n; j += 1.0) {
            if (fabs(k->E - k->c) * h > kc->kscale * (kc->Km + k->c))
                break;
            kstep(k, kc, h, 0);
        }
        return j;
    }
    pfast f;
    pfast_const pc;
    pfast_load(&f, &pc, k, kc);
    /* the decay factors are cached only once a step of h is taken, as
     * kstep does (the cache's state decides later steps' factors) */
    if (n < 1.0 || !pfast_fits(&f, &pc, h))
        return 0.0;
    step_factors(k, kc, h);
    pc.fac = v2_set(k->dech, k->dec);
    pc.dec = k->dec;
    const v2 vht = v2_dup(h * kc->itc), uvh = v2_set(0.5 * h, h), h6 = v2_dup(h * (1.0 / 6.0));
    const size_t nn = (size_t)n;
    size_t j = 0;
    for (; j < nn && pfast_fits(&f, &pc, h); j++)
        pfast_step(&f, &pc, vht, uvh, h6);
    pfast_store(&f, k, j);
    return (double)j;
}

/* Steps of a span of uniform steps of at most dt_max (the span itself if
 * it fits, within rounding). */
HOT double uniform_steps(const kconst *kc, double span)
{
    if (span <= kc->dt_max * (1.0 + 1e-12))
        return 1.0;
    return ceil(span / kc->dt_max);
}

/* Integrate to t (>= k->t). `fat` is a compile-time constant at each call
 * site, so each loop is specialised. The span is cut into n uniform steps
 * once (no division per step); a step that x's time scale refuses hands the
 * rest of the span to next_step, one refined step at a time, and the
 * uniform steps resume from there. */
HOT void kadvance(kern *k, const kconst *kc, double t, int fat)
{
    double now = k->t;
    /* one sample per step (identification's 1 kHz data): a single step */
    const double span = t - now;
    if (span > 0 && span <= kc->dt_max &&
        fabs(k->E - k->c) * span <= kc->kscale * ((fat ? k->Km : kc->Km) + k->c)) {
        kstep(k, kc, span, fat);
        k->t = t;
        return;
    }
    while (t > now) {
        const double n = uniform_steps(kc, t - now);
        const double h = n == 1.0 ? t - now : (t - now) / n;
        double j = 0.0;
        if (!fat)
            j = uniform_plain(k, kc, h, n);
        else
            for (; j < n; j += 1.0) {
                if (fabs(k->E - k->c) * h > kc->kscale * (k->Km + k->c))
                    break;
                kstep(k, kc, h, fat);
            }
        if (j == n)
            break;
        if (j > 0.0)
            now += j * h;
        /* one refined step where x moves fast */
        int last;
        double hr = next_step(kc, t - now, fat ? k->Km : kc->Km, k->E, k->c, &last);
        kstep(k, kc, hr, fat);
        if (last)
            break;
        now += hr;
    }
    if (t > k->t)
        k->t = t;
}

/* Deliver a pulse of calcium scale `scale` (>= 0, finite) at k->t: Eq. 3's
 * R_i, scaled (Eq. 11), joins the calcium drive E; with a width model the
 * pulse's width (finite, >= 0 us) sets A until the next pulse (Ding 2007).
 * Returns 0, or -1 for a second pulse at the same instant. */
HOT int kpulse(kern *k, const kconst *kc, double scale, double width_us)
{
    double R = 1.0;
    if (k->npulses > 0) {
        double dtp = k->t - k->t_prev;
        if (!(dtp > 0))
            return -1;
        if (dtp != k->dtpc) {
            k->dtpc = dtp;
            k->efac = exp(-dtp * kc->itc);
        }
        R = fes_ding_R(fes_ding_R0(kc->R0, kc->Km, k->Km, kc->r0_follows_km), k->efac);
    }
    k->E += scale * R;
    if (kc->has_width) {
        /* C_N is continuous across the pulse but A x jumps with A */
        double kk;
        k->wf = fes_width_fraction(&kc->width, width_us);
        k->Aw = kc->A * k->wf;
        force_coeffs(kc, k->Aw, k->c, &k->a0, &kk);
    }
    k->t_prev = k->t;
    k->npulses++;
    return 0;
}

/* Every state a caller can read is finite: the force, C_N, the fatigue
 * states, and the calcium drive E with the stimulus E / tau_c (right after
 * a pulse E can overflow while C_N is still finite: R0 = 1.7e308 gave
 * stim = inf at a sample). */
HOT int kern_finite(const kern *k, double itc)
{
    return isfinite(k->F) && isfinite(k->c) && isfinite(k->A) && isfinite(k->tau1) &&
           isfinite(k->Km) && isfinite(k->E * itc);
}

/* ---- public API ---- */

double fes_sim_default_dt(const fes_params *p)
{
    /* C_N is exact, but x = C_N/(Km + C_N) varies on the scale of tau_c:
     * tau_c/20 keeps RK4 accurate on it. tau1 bounds the force's decay
     * rate (dF/dt = ... - F/(tau1 + tau2 x)): h <= tau1/4 keeps h k <= 0.25,
     * well inside RK4's stability interval (2.78); accuracy needs no more
     * (below 4e-5 N in tests down to tau1 = 0.3 ms), because the force follows its smooth quasi-static value when it
     * decays faster than x changes. */
    double h = p->tau_c_ms / 20.0;
    if (p->tau1_ms / 4.0 < h)
        h = p->tau1_ms / 4.0;
    if (!(h < FES_SIM_DT_DEFAULT_MS))
        h = FES_SIM_DT_DEFAULT_MS;
    if (h < FES_SIM_DT_MIN_MS)
        h = FES_SIM_DT_MIN_MS;
    return h;
}

void fes_sim_reset(fes_sim *s)
{
    s->t_ms = 0.0;
    s->E = 0.0;
    s->cn = 0.0;
    s->F = 0.0;
    s->A = s->p.A;
    s->tau1_ms = s->p.tau1_ms;
    s->Km = s->p.Km;
    /* without a width block A is A; with one, no pulse has set it yet */
    s->width_frac = s->p.has_width ? 0.0 : 1.0;
    s->t_prev_ms = 0.0;
    s->n_pulses = 0;
    s->n_steps = 0;
    s->a_now = 0.0;                 /* A x at C_N = 0 */
    s->k_now = 1.0 / s->p.tau1_ms; /* 1/(tau1 + tau2 x) at C_N = 0 */
}

int fes_sim_init(fes_sim *s, const fes_params *p, double dt_max_ms, fes_error *err)
{
    int rc = fes_params_validate(p, err);
    if (rc < 0)
        return rc;
    int given = dt_max_ms > 0;
    if (!given) {
        dt_max_ms = fes_sim_default_dt(p);
    } else if (!isfinite(dt_max_ms) || dt_max_ms < FES_SIM_DT_MIN_MS) {
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "step %.9g ms: must be finite and >= %g ms", dt_max_ms,
                             FES_SIM_DT_MIN_MS);
    }
    /* Between pulses the force decays at rate up to 1/tau1, and RK4 is
     * stable only for steps below 2.785 tau1: beyond, the force grows by a
     * factor (h/tau1)^4/24 per step and overflows mid-run (a 1e-6 ms tau1 on
     * the smallest step went to inf after 2.4 s). Refuse it up front. */
    if (dt_max_ms > STABLE_STEPS_PER_TAU1 * p->tau1_ms) {
        if (!given)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "tau1 = %.9g ms: too short to integrate (the smallest "
                                 "step, %g ms, needs tau1 >= %g ms)",
                                 p->tau1_ms, FES_SIM_DT_MIN_MS,
                                 FES_SIM_DT_MIN_MS / STABLE_STEPS_PER_TAU1);
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "step %.9g ms: unstable for tau1 = %.9g ms (at most %.9g ms, "
                             "%g tau1)",
                             dt_max_ms, p->tau1_ms, STABLE_STEPS_PER_TAU1 * p->tau1_ms,
                             STABLE_STEPS_PER_TAU1);
    }
    memset(s, 0, sizeof *s);
    s->p = *p;
    s->dt_max_ms = dt_max_ms;
    s->inv_tau_c = 1.0 / p->tau_c_ms;
    s->h_cached = -1.0;
    s->dtp_cached = -1.0;
    fes_sim_reset(s);
    return FES_OK;
}

int fes_sim_advance(fes_sim *s, double t_ms)
{
    if (!(t_ms >= s->t_ms) || !isfinite(t_ms))
        return FES_FAIL(FES_EINVAL);
    if (t_ms > s->t_ms) {
        kconst kc;
        kern k;
        kconst_load(&kc, s);
        kern_load(&k, s);
        if (s->p.has_fatigue)
            kadvance(&k, &kc, t_ms, 1);
        else
            kadvance(&k, &kc, t_ms, 0);
        kern_store(&k, s);
    }
    kern k;
    kern_load(&k, s);
    if (!kern_finite(&k, s->inv_tau_c))
        return FES_FAIL(FES_ERANGE);
    return FES_OK;
}

int fes_sim_pulse(fes_sim *s, double scale)
{
    if (s->p.has_width)
        return FES_FAIL(FES_EINVAL);
    return fes_sim_pulse_w(s, scale, FES_NAN);
}

int fes_sim_pulse_w(fes_sim *s, double scale, double width_us)
{
    if (!(scale >= 0) || !isfinite(scale))
        return FES_FAIL(FES_EINVAL);
    if (s->p.has_width && !(isfinite(width_us) && width_us >= 0))
        return FES_FAIL(FES_EINVAL);
    kconst kc;
    kern k;
    kconst_load(&kc, s);
    kern_load(&k, s);
    if (kpulse(&k, &kc, scale, width_us) < 0)
        return FES_FAIL(FES_EINVAL);
    kern_store(&k, s);
    return FES_OK;
}

int fes_sim_pulse_current(fes_sim *s, double current_ma)
{
    if (!s->p.has_recruitment || !(current_ma >= 0) || !isfinite(current_ma))
        return FES_FAIL(FES_EINVAL);
    return fes_sim_pulse(s, fes_recruit_lambda(&s->p.recruitment, current_ma));
}

double fes_train_pulse_scale(const fes_train *tr, size_t i, const fes_params *p)
{
    if (tr->current_ma && !isnan(tr->current_ma[i]) && p->has_recruitment)
        return fes_recruit_lambda(&p->recruitment, tr->current_ma[i]);
    return tr->alpha[i];
}

static int bad_width(fes_error *err, size_t i, double t_ms, double w)
{
    return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                         "pulse %zu at %.9g ms: the model's A depends on the pulse width, and %s",
                         i + 1, t_ms, isnan(w) ? "this pulse has none" : "its width is invalid");
}

static int bad_current(fes_error *err, size_t i, double t_ms, double c)
{
    return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                         "pulse %zu at %.9g ms gives a current (%.9g mA) but the model has no "
                         "recruitment curve",
                         i + 1, t_ms, c);
}

int fes_sim_check_train(const fes_params *p, const fes_train *tr, fes_error *err)
{
    if (p->has_width)
        for (size_t i = 0; i < tr->n; i++) {
            double w = fes_train_pulse_width(tr, i);
            if (!(isfinite(w) && w >= 0))
                return bad_width(err, i, tr->t_ms[i], w);
        }
    if (!tr->current_ma || p->has_recruitment)
        return FES_OK;
    for (size_t i = 0; i < tr->n; i++)
        if (!isnan(tr->current_ma[i]))
            return bad_current(err, i, tr->t_ms[i], tr->current_ma[i]);
    return FES_OK;
}

int fes_sim_check_lazy(const fes_params *p, const fes_train_lazy *lz, fes_error *err)
{
    /* as fes_sim_check_train: every width first, then every current; a
     * periodic part's pulses all have its width and no current */
    const fes_train *tr = lz->pulses;
    size_t before = 0;
    for (size_t j = 0; p->has_width && j < lz->nparts; j++) {
        const fes_train_part *pt = &lz->part[j];
        if (pt->periodic) {
            if (!(isfinite(pt->width_us) && pt->width_us >= 0)) {
                fes_train_cursor c;
                fes_train_cursor_init(&c, lz);
                while (c.part < j)
                    fes_train_cursor_next(&c);
                return bad_width(err, before, c.t_ms, pt->width_us);
            }
        } else {
            for (size_t i = 0; i < pt->n; i++) {
                double w = fes_train_pulse_width(tr, pt->i0 + i);
                if (!(isfinite(w) && w >= 0))
                    return bad_width(err, before + i, tr->t_ms[pt->i0 + i], w);
            }
        }
        before += pt->n;
    }
    if (!tr->current_ma || p->has_recruitment)
        return FES_OK;
    before = 0;
    for (size_t j = 0; j < lz->nparts; j++) {
        const fes_train_part *pt = &lz->part[j];
        for (size_t i = 0; !pt->periodic && i < pt->n; i++)
            if (!isnan(tr->current_ma[pt->i0 + i]))
                return bad_current(err, before + i, tr->t_ms[pt->i0 + i],
                                   tr->current_ma[pt->i0 + i]);
        before += pt->n;
    }
    return FES_OK;
}

/* Play pulses of tr up to and including time t, then integrate to t. */
HOT void play_to(kern *k, const kconst *kc, const fes_train *tr, const fes_params *p,
                 size_t *next, double t, int fat)
{
    while (*next < tr->n && tr->t_ms[*next] <= t) {
        kadvance(k, kc, tr->t_ms[*next], fat);
        kpulse(k, kc, fes_train_pulse_scale(tr, *next, p), fes_train_pulse_width(tr, *next));
        (*next)++;
    }
    kadvance(k, kc, t, fat);
}

/* play_to for a lazy train: the same pulses, from the cursor. */
HOT void play_lazy(kern *k, const kconst *kc, fes_train_cursor *c, const fes_params *p, double t,
                   int fat)
{
    while (c->t_ms <= t) {
        kadvance(k, kc, c->t_ms, fat);
        double scale = !isnan(c->current_ma) && p->has_recruitment
                           ? fes_recruit_lambda(&p->recruitment, c->current_ma)
                           : c->alpha;
        kpulse(k, kc, scale, c->width_us);
        fes_train_cursor_next(c);
    }
    kadvance(k, kc, t, fat);
}

/* Samples i, i+1, ... of eval_loop (sse = 0) or sse_loop (sse = 1),
 * fatigue off, for as long as each is one step of kadvance's fast path from
 * the previous and comes before the next pulse (at tp): the force (and
 * C_N) into force_n (and cn), or the squared residuals into *acc, stopping
 * (*stop = 1) once *acc exceeds limit. At 1 kHz data and 1 ms steps
 * (identification) this is nearly every sample. Returns the first sample
 * it did not take. */
HOT size_t samples_plain(kern *k, const kconst *kc, const double *t_ms, size_t i, size_t n,
                         double tp, double *force_n, double *cn, const double *data,
                         double offset, double limit, double *acc, int *stop, int sse)
{
    if (i >= n || !pfast_ok(k, kc))
        return i;
    pfast f;
    pfast_const pc;
    pfast_load(&f, &pc, k, kc);
    const double hc = k->hc, dtm = kc->dt_max, itc = kc->itc;
    double now = k->t, hprev = -1.0, a = sse ? *acc : 0.0;
    v2 vht = v2_dup(0.0), uvh = vht, h6 = vht;
    const size_t i0 = i;
    for (; i < n; i++) {
        const double t = t_ms[i];
        if (!(t < tp))
            break;
        const double span = t - now;
        if (span != hprev) {
            /* kadvance's fast path with step_factors' cached decay (a span
             * equal to the last one passed this already) */
            if (!(span > 0 && span <= dtm) || fabs(span - hc) > 1e-12 * span)
                break;
            hprev = span;
            vht = v2_dup(span * itc);
            uvh = v2_set(0.5 * span, span);
            h6 = v2_dup(span * (1.0 / 6.0));
        }
        if (!pfast_fits(&f, &pc, span))
            break;
        pfast_step(&f, &pc, vht, uvh, h6);
        now = t;
        if (sse) {
            const double d = (f.F + offset) - data[i];
            a += d * d;
            if (a > limit) {
                *stop = 1;
                i++;
                break;
            }
        } else {
            force_n[i] = f.F;
            if (cn)
                cn[i] = f.c0;
        }
    }
    pfast_store(&f, k, i - i0);
    k->t = now;
    if (sse)
        *acc = a;
    return i;
}

HOT void eval_loop(kern *k, const kconst *kc, const fes_train *tr, const fes_params *p,
                   const double *t_ms, size_t n, double *force_n, double *cn, int fat)
{
    size_t next = 0;
    for (size_t i = 0; i < n; i++) {
        if (!fat) {
            i = samples_plain(k, kc, t_ms, i, n, next < tr->n ? tr->t_ms[next] : FES_INF, force_n,
                              cn, NULL, 0.0, 0.0, NULL, NULL, 0);
            if (i >= n)
                break;
        }
        double t = t_ms[i];
        if (t < 0) {
            force_n[i] = 0.0;
            if (cn)
                cn[i] = 0.0;
            continue;
        }
        play_to(k, kc, tr, p, &next, t, fat);
        force_n[i] = k->F;
        if (cn)
            cn[i] = k->c;
    }
}

/* A validated muscle at rest, as the hot loops' state and constants. */
static int kstart(const fes_params *p, const fes_train *tr, double dt_max_ms, kconst *kc, kern *k,
                  fes_error *err)
{
    fes_sim s;
    int rc = fes_sim_init(&s, p, dt_max_ms, err);
    if (rc < 0)
        return rc;
    if ((rc = fes_sim_check_train(p, tr, err)) < 0)
        return rc;
    kconst_load(kc, &s);
    kern_load(k, &s);
    return FES_OK;
}

int fes_sim_eval_sorted(const fes_params *p, const fes_train *tr, double dt_max_ms,
                        const double *t_ms, size_t n, double *force_n, double *cn, fes_error *err)
{
    kconst kc;
    kern k;
    int rc = kstart(p, tr, dt_max_ms, &kc, &k, err);
    if (rc < 0)
        return rc;
    if (p->has_fatigue)
        eval_loop(&k, &kc, tr, p, t_ms, n, force_n, cn, 1);
    else
        eval_loop(&k, &kc, tr, p, t_ms, n, force_n, cn, 0);
    if (!kern_finite(&k, kc.itc))
        return fes_error_set(err, FES_FAIL(FES_ERANGE), NULL, 0,
                             "the force became non-finite: parameters too extreme");
    return FES_OK;
}

/* Squared residuals of the force (plus offset) against data, summed into
 * *sse in sample order, until the sum exceeds limit. */
HOT int sse_loop(kern *k, const kconst *kc, const fes_train *tr, const fes_params *p,
                 const double *t_ms, size_t n, const double *data, double offset, double limit,
                 double *sse, int fat)
{
    size_t next = 0;
    double acc = *sse;
    for (size_t i = 0; i < n; i++) {
        if (!fat) {
            int stop = 0;
            i = samples_plain(k, kc, t_ms, i, n, next < tr->n ? tr->t_ms[next] : FES_INF, NULL,
                              NULL, data, offset, limit, &acc, &stop, 1);
            if (stop) {
                *sse = acc;
                return 1;
            }
            if (i >= n)
                break;
        }
        double t = t_ms[i], f = 0.0;
        if (t >= 0) {
            play_to(k, kc, tr, p, &next, t, fat);
            f = k->F;
        }
        const double d = (f + offset) - data[i];
        acc += d * d;
        if (acc > limit) {
            *sse = acc;
            return 1;
        }
    }
    *sse = acc;
    return 0;
}

int fes_sim_sse_sorted(const fes_params *p, const fes_train *tr, double dt_max_ms,
                       const double *t_ms, size_t n, const double *data, double offset,
                       double limit, double *sse)
{
    kconst kc;
    kern k;
    int rc = kstart(p, tr, dt_max_ms, &kc, &k, NULL);
    if (rc < 0)
        return rc;
    int stopped = p->has_fatigue
                      ? sse_loop(&k, &kc, tr, p, t_ms, n, data, offset, limit, sse, 1)
                      : sse_loop(&k, &kc, tr, p, t_ms, n, data, offset, limit, sse, 0);
    if (!stopped && !kern_finite(&k, kc.itc))
        return FES_FAIL(FES_ERANGE);
    return FES_OK;
}

int fes_sim_eval(const fes_params *p, const fes_train *tr, double dt_max_ms, const double *t_ms,
                 size_t n, double *force_n, double *cn, fes_error *err)
{
    double prev = -FES_INF;
    for (size_t i = 0; i < n; i++) {
        if (!(t_ms[i] >= prev && t_ms[i] <= 10.0 * FES_TRAIN_MAX_MS))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "sample time %.9g ms: times must be finite and non-decreasing",
                                 t_ms[i]);
        prev = t_ms[i];
    }
    return fes_sim_eval_sorted(p, tr, dt_max_ms, t_ms, n, force_n, cn, err);
}

/* The samples of a run ending at tr_end_ms (or until_ms), after the train's check. */
static int run_grid(fes_run *r, double tr_end_ms, double sample_ms, double until_ms,
                    fes_error *err)
{
    if (!(isfinite(sample_ms) && sample_ms > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "sample interval %.9g ms: must be finite and > 0", sample_ms);
    double end = tr_end_ms;
    if (!isnan(until_ms)) {
        if (!(isfinite(until_ms) && until_ms >= 0 && until_ms <= FES_TRAIN_MAX_MS))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "end time %.9g ms: must be finite, >= 0 and <= %.0f", until_ms,
                                 FES_TRAIN_MAX_MS);
        end = until_ms;
    }
    double q = floor(end / sample_ms * (1.0 + 1e-9) + 1e-9);
    if (q + 1.0 > (double)FES_RUN_MAX_SAMPLES)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%.0f samples of %.9g ms up to %.9g ms: the limit is %u rows",
                             q + 1.0, sample_ms, end, FES_RUN_MAX_SAMPLES);
    r->sample_ms = sample_ms;
    r->n = (size_t)q + 1;
    return FES_OK;
}

int fes_run_init(fes_run *r, const fes_params *p, const fes_train *tr, double dt_max_ms,
                 double sample_ms, double until_ms, fes_error *err)
{
    memset(r, 0, sizeof *r);
    int rc = fes_sim_init(&r->sim, p, dt_max_ms, err);
    if (rc < 0)
        return rc;
    if ((rc = fes_sim_check_train(p, tr, err)) < 0)
        return rc;
    if ((rc = run_grid(r, tr->end_ms, sample_ms, until_ms, err)) < 0)
        return rc;
    r->train = tr;
    return FES_OK;
}

int fes_run_init_lazy(fes_run *r, const fes_params *p, const fes_train_lazy *lz,
                      double dt_max_ms, double sample_ms, double until_ms, fes_error *err)
{
    memset(r, 0, sizeof *r);
    int rc = fes_sim_init(&r->sim, p, dt_max_ms, err);
    if (rc < 0)
        return rc;
    if ((rc = fes_sim_check_lazy(p, lz, err)) < 0)
        return rc;
    if ((rc = run_grid(r, fes_train_lazy_end(lz), sample_ms, until_ms, err)) < 0)
        return rc;
    r->lazy = lz;
    fes_train_cursor_init(&r->cursor, lz);
    return FES_OK;
}

int fes_run_next(fes_run *r, fes_sample *out)
{
    if (r->k >= r->n)
        return FES_OK;
    fes_sim *s = &r->sim;
    double t = (double)r->k * r->sample_ms;
    kconst kc;
    kern k;
    kconst_load(&kc, s);
    kern_load(&k, s);
    if (r->lazy) {
        if (s->p.has_fatigue)
            play_lazy(&k, &kc, &r->cursor, &s->p, t, 1);
        else
            play_lazy(&k, &kc, &r->cursor, &s->p, t, 0);
    } else if (s->p.has_fatigue) {
        play_to(&k, &kc, r->train, &s->p, &r->next, t, 1);
    } else {
        play_to(&k, &kc, r->train, &s->p, &r->next, t, 0);
    }
    kern_store(&k, s);
    if (!kern_finite(&k, kc.itc))
        return FES_FAIL(FES_ERANGE);
    out->t_ms = t;
    out->cn = s->cn;
    out->force_n = s->F;
    out->stim = fes_sim_stim(s);
    out->A = s->A;
    out->tau1_ms = s->tau1_ms;
    out->Km = s->Km;
    r->k++;
    return FES_CONTINUE;
}

size_t fes_sim_pulses(const fes_sim *s) { return s->n_pulses; }

double fes_sim_last_pulse_ms(const fes_sim *s) { return s->t_prev_ms; }
