/*
 * sim_kernel.h - the simulator's hot loops, shared by sim.c (the fes_sim
 * step, fes_sim_eval and the fit's residuals) and sim_run.c (the fes_run
 * iterator). Internal: not installed.
 *
 * Ding J, Wexler AS, Binder-Macleod SA (2000), J Appl Physiol 88:917, Eqs. 1-3;
 * fatigue after Ding et al. (2003), J Electromyogr Kinesiol 13:575; the
 * force equation and its partials in ding_force.h.
 * RK4: Abramowitz & Stegun 25.5.10.
 *
 * The hot loops copy the state into a small local struct (`kern`) and the
 * constants into another (`kconst`), run always-inlined step functions on
 * them and store the state back once: stores through a fes_sim pointer
 * could alias its parameters, which would force a reload of every constant
 * at every step. One step per 1 ms sample then costs a few tens of
 * instructions. Everything here is static inline: each file that includes
 * it gets its own specialised copies, the same arithmetic and the same bits.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_SIM_KERNEL_H
#define FES_SIM_KERNEL_H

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

static inline void kconst_load(kconst *kc, const fes_sim *s)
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

static inline void kern_load(kern *k, const fes_sim *s)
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

static inline void kern_store(const kern *k, fes_sim *s)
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

#endif
