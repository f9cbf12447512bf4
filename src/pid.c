/*
 * pid.c - the per-pulse discrete PID of fes/pid.h: Eq. 8 of Ben Hmed et al.
 * in positional form, with output limits, a rate limit, a soft start, and
 * anti-windup by conditional integration or back-calculation and the
 * derivative on the measurement after Astrom & Hagglund, "Advanced PID
 * Control" (ISA 2006), ch. 3 (set-point weighting, integrator windup).
 *
 * Standalone on purpose: this file uses libc and libm only (no fes_fail, no
 * fes_malloc), so a stimulator can build it alone; tests/cli/pid_standalone.sh
 * compiles and links it with nothing but -lm.
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes/pid.h"

#include <assert.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

void fes_pid_options_init(fes_pid_options *o)
{
    assert(o);
    o->alpha_min = 0.0;
    o->alpha_max = FES_PID_ALPHA_MAX_DEFAULT;
    o->anti_windup = FES_PID_AW_CLAMP;
    o->kb = FES_PID_KB_DEFAULT;
    o->derivative = FES_PID_D_MEASUREMENT;
    o->rate_max = 0.0;
    o->soft_start_pulses = 0;
    o->integral = FES_PID_I_SUM;
}

void fes_pid_options_paper(fes_pid_options *o)
{
    fes_pid_options_init(o);
    o->alpha_max = FES_PID_ALPHA_MAX_PAPER;
    o->anti_windup = FES_PID_AW_NONE;
    o->derivative = FES_PID_D_ERROR;
}

void fes_pid_gains_table1(fes_pid_gains *g)
{
    assert(g);
    g->Kp = FES_PID_TABLE1_KP;
    g->Ki = FES_PID_TABLE1_KI;
    g->Kd = FES_PID_TABLE1_KD;
}

static int finite_nonneg(double x) { return isfinite(x) && x >= 0.0; }

/* The first bad field as a static message, or NULL when all are valid. */
static const char *check(const fes_pid_gains *g, const fes_pid_options *o)
{
    if (!finite_nonneg(g->Kp))
        return "Kp must be finite and >= 0";
    if (!finite_nonneg(g->Ki))
        return "Ki must be finite and >= 0";
    if (!finite_nonneg(g->Kd))
        return "Kd must be finite and >= 0";
    if (!finite_nonneg(o->alpha_min))
        return "alpha_min must be finite and >= 0";
    if (!isfinite(o->alpha_max))
        return "alpha_max must be finite";
    if (!(o->alpha_max > o->alpha_min))
        return "alpha_max must be > alpha_min";
    if (!(o->rate_max >= 0.0)) /* +inf passes (off); NaN fails */
        return "rate_max must be >= 0 (0 or inf: off)";
    if (!(o->kb > 0.0 && o->kb <= 1.0))
        return "kb must be in (0, 1]";
    switch (o->anti_windup) {
    case FES_PID_AW_NONE:
    case FES_PID_AW_CLAMP:
    case FES_PID_AW_BACKCALC:
        break;
    default:
        return "anti_windup must be none, clamp or backcalc";
    }
    switch (o->derivative) {
    case FES_PID_D_MEASUREMENT:
    case FES_PID_D_ERROR:
        break;
    default:
        return "derivative must be on the measurement or on the error";
    }
    switch (o->integral) {
    case FES_PID_I_SUM:
    case FES_PID_I_TRAPEZOID:
        break;
    default:
        return "integral must be the sum or the trapezoid";
    }
    return NULL;
}

/*
 * upper(k): alpha_min + (alpha_max - alpha_min) k / N during a soft start.
 * Every operation is monotone in k, so the limit never decreases; fmin makes
 * "never above alpha_max" hold whatever the rounding (or k/N rounding to 1).
 * Since the previous output lies below upper(k-1) <= upper(k), the
 * rate-limited band stays non-empty.
 */
static double upper_limit(const fes_pid *pid, size_t k)
{
    const fes_pid_options *o = &pid->opt;
    if (k >= o->soft_start_pulses)
        return o->alpha_max;
    double frac = (double)k / (double)o->soft_start_pulses;
    return fmin(o->alpha_min + (o->alpha_max - o->alpha_min) * frac, o->alpha_max);
}

int fes_pid_init(fes_pid *pid, const fes_pid_gains *g, const fes_pid_options *o,
                 const char **why)
{
    assert(pid && g);
    fes_pid_options defaults;
    if (!o) {
        fes_pid_options_init(&defaults);
        o = &defaults;
    }
    const char *msg = check(g, o);
    memset(pid, 0, sizeof *pid);
    if (why)
        *why = msg;
    if (msg) {
        /* A controller that fails to configure must not stimulate, even if
         * the caller ignores the status and calls update anyway. */
        pid->fault = FES_PID_FAULT_CONFIG;
        return FES_EINVAL;
    }
    pid->gains = *g;
    pid->opt = *o;
    pid->rate_on = o->rate_max > 0.0 && isfinite(o->rate_max);
    fes_pid_reset(pid);
    return FES_OK;
}

void fes_pid_reset(fes_pid *pid)
{
    assert(pid);
    pid->integral = 0.0;
    pid->e_prev = 0.0; /* e(-1) = 0 (fes/pid.h) */
    pid->y_prev = 0.0; /* unused until k > 0 */
    pid->u_unsat = 0.0;
    pid->alpha_prev = pid->opt.alpha_min; /* alpha_{-1}: where the rate limit starts */
    pid->k = 0;
    pid->upper = upper_limit(pid, 0);
    /* Only init can repair a bad configuration. */
    if (pid->fault != FES_PID_FAULT_CONFIG)
        pid->fault = FES_PID_FAULT_NONE;
}

/* Stimulation off, latched. */
static double trip(fes_pid *pid, fes_pid_fault why)
{
    pid->fault = why;
    pid->alpha_prev = 0.0;
    return 0.0;
}

/*
 * The band [prev - r, prev + r] was rounded when lo and hi were formed, so
 * alpha may sit one ulp outside it as measured by fabs(alpha - prev). One
 * step toward prev always suffices (the step lands strictly inside the exact
 * band, and rounding the difference is monotone); prev itself is the
 * fallback, and it always satisfies both the band and the amplitude limits.
 */
static double within_rate(double alpha, double prev, double r)
{
    for (int i = 0; i < 4 && fabs(alpha - prev) > r; i++)
        alpha = nextafter(alpha, prev);
    return fabs(alpha - prev) > r ? prev : alpha;
}

double fes_pid_update(fes_pid *pid, double ref_n, double measured_n)
{
    assert(pid);
    if (pid->fault != FES_PID_FAULT_NONE)
        return 0.0;
    if (!isfinite(ref_n) || !isfinite(measured_n))
        return trip(pid, FES_PID_FAULT_INPUT);

    const fes_pid_gains *g = &pid->gains;
    const fes_pid_options *o = &pid->opt;
    double e = ref_n - measured_n;
    double p = g->Kp * e;
    /* The paper calls Eq. 8 a trapezoidal approximation but prints a plain
     * sum; both readings are offered. With e(-1) = 0 the trapezoid's sum is
     * the plain sum less e(k)/2. */
    double di = o->integral == FES_PID_I_TRAPEZOID ? g->Ki * (0.5 * e + 0.5 * pid->e_prev)
                                                   : g->Ki * e;
    double d;
    if (o->derivative == FES_PID_D_ERROR)
        d = g->Kd * (e - pid->e_prev);
    else /* y(-1) = y(0): the first pulse has no derivative at all */
        d = pid->k == 0 ? 0.0 : -g->Kd * (measured_n - pid->y_prev);

    double upper = upper_limit(pid, pid->k);
    double lo = o->alpha_min, hi = upper;
    double prev = pid->alpha_prev;
    if (pid->rate_on) {
        lo = fmax(lo, prev - o->rate_max);
        hi = fmin(hi, prev + o->rate_max);
    }

    double integral = pid->integral;
    double u = p + (integral + di) + d; /* Eq. 8: the sum includes e(k) */
    switch (o->anti_windup) {
    case FES_PID_AW_CLAMP:
        /* Conditional integration: drop this error if integrating it would
         * drive the output further into the limit it is already beyond. */
        if ((u > hi && di > 0.0) || (u < lo && di < 0.0))
            u = p + integral + d;
        else
            integral += di;
        break;
    case FES_PID_AW_BACKCALC:
        break; /* needs alpha: below */
    case FES_PID_AW_NONE:
    default:
        integral += di;
        break;
    }
    /* A finite u means every term was finite (an infinite or NaN addend
     * cannot cancel), so only u and the new integral need checking. */
    if (!isfinite(u))
        return trip(pid, FES_PID_FAULT_OVERFLOW);

    double alpha = fmin(fmax(u, lo), hi);
    if (pid->rate_on)
        alpha = within_rate(alpha, prev, o->rate_max);

    /* Back-calculation: the integral tracks the limited output with gain kb.
     * With Ki = 0 there is no integrator, so nothing may wind up. */
    if (o->anti_windup == FES_PID_AW_BACKCALC && g->Ki > 0.0)
        integral = integral + di + o->kb * (alpha - u);
    if (!isfinite(integral))
        return trip(pid, FES_PID_FAULT_OVERFLOW);

    pid->integral = integral;
    pid->e_prev = e;
    pid->y_prev = measured_n;
    pid->u_unsat = u;
    pid->alpha_prev = alpha;
    pid->upper = upper;
    if (pid->k < SIZE_MAX)
        pid->k++; /* a wrap would restart the soft start after 2^32 pulses */
    return alpha;
}
