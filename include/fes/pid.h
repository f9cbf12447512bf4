/*
 * fes/pid.h - the discrete PID controller that sets, once per stimulation
 * pulse, the amplitude scale alpha of that pulse.
 *
 * The law is Eq. 8 of Ben Hmed et al. (PSO-based PID for FES), in positional
 * form with per-pulse gains (there is no sampling period in it):
 *
 *     e(k) = F_ref(t_k) - F(t_k)                                 [N]
 *     u(k) = Kp e(k) + Ki sum_{i<=k} e(i) + Kd (e(k) - e(k-1)),  e(-1) = 0
 *     alpha_k = u(k) limited to [alpha_min, upper(k)] and the rate limit
 *
 * with the usual industrial refinements of Astrom & Hagglund ("Advanced PID
 * Control", ISA 2006, ch. 3): anti-windup by conditional integration
 * (clamping) or by back-calculation, and the derivative taken on the
 * measurement, -Kd (y(k) - y(k-1)), so a set-point step gives no kick.
 * Both are the defaults; the paper's literal controller is one call away
 * (fes_pid_options_paper). docs/pid.md gives the law in full, with numbers.
 *
 * Units: forces in newtons; alpha is dimensionless (alpha = 1 is the
 * identification amplitude I_ident, 50 mA in the paper, so the current is
 * alpha * I_ident); gains are alpha per newton, per pulse.
 *
 * This module depends on libc and libm only (src/pid.c calls no other fes
 * function; tests/cli/pid_standalone.sh checks it), never allocates and does
 * no I/O, so it can run on a stimulator's microcontroller. A fes_pid is a
 * value struct in caller storage; one per controlled muscle; not shared
 * between threads without a lock (nothing in it is global).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_PID_H
#define FES_PID_H

#include <stddef.h>

#include "fes/base.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Default upper limit: 130 mA / 50 mA (the default i_max / i_ident of fes/control.h). */
#define FES_PID_ALPHA_MAX_DEFAULT 2.6
/** The paper's "unbounded" upper limit (`--alpha-max 1e9`, docs/pid.md). */
#define FES_PID_ALPHA_MAX_PAPER 1e9
/** Default back-calculation tracking gain [-/pulse]; see fes_pid_options. */
#define FES_PID_KB_DEFAULT 1.0

/** Table 1 of the paper: the PSO-tuned gains [alpha/N, per pulse]. */
#define FES_PID_TABLE1_KP 0.0935
#define FES_PID_TABLE1_KI 0.0012
#define FES_PID_TABLE1_KD 0.1511

/** fes_pid_gains - the three gains of Eq. 8 [alpha per N of error, per
 *  pulse]; finite and >= 0. They do not depend on the pulse period. */
typedef struct fes_pid_gains {
    double Kp; /* [1/N] proportional */
    double Ki; /* [1/N] integral: added to the integral term each pulse */
    double Kd; /* [1/N] derivative: on the change over one pulse */
} fes_pid_gains;

/** fes_pid_anti_windup - what the integral does while the output is limited. */
typedef enum fes_pid_anti_windup {
    FES_PID_AW_NONE = 0,    /* integrate every error (the paper) */
    FES_PID_AW_CLAMP = 1,   /* conditional integration (default) */
    FES_PID_AW_BACKCALC = 2 /* back-calculation with gain kb */
} fes_pid_anti_windup;

/** fes_pid_derivative - what the derivative term differentiates. */
typedef enum fes_pid_derivative {
    FES_PID_D_MEASUREMENT = 0, /* -Kd (y(k) - y(k-1)): no set-point kick (default) */
    FES_PID_D_ERROR = 1        /* Kd (e(k) - e(k-1)), e(-1) = 0 (the paper) */
} fes_pid_derivative;

/** fes_pid_integral - how the integral term accumulates the errors. */
typedef enum fes_pid_integral {
    FES_PID_I_SUM = 0,      /* Ki sum_{i<=k} e(i): Eq. 8 as printed (default) */
    FES_PID_I_TRAPEZOID = 1 /* Ki sum_{i<=k} (e(i) + e(i-1)) / 2, e(-1) = 0: the
                               "trapezoidal approximation" the paper's text names */
} fes_pid_integral;

/**
 * fes_pid_options - output limits and controller variants. Fill with
 * fes_pid_options_init (safe defaults) or fes_pid_options_paper, then change
 * fields; fes_pid_init validates the whole struct and copies it.
 */
typedef struct fes_pid_options {
    double alpha_min;                /* [-] lower limit, finite, >= 0 (default 0) */
    double alpha_max;                /* [-] upper limit, finite, > alpha_min (default 2.6) */
    fes_pid_anti_windup anti_windup; /* default FES_PID_AW_CLAMP */
    double kb;                       /* [-/pulse] back-calculation gain, 0 < kb <= 1
                                        (default 1); checked even when unused */
    fes_pid_derivative derivative;   /* default FES_PID_D_MEASUREMENT */
    double rate_max;                 /* [-/pulse] largest |alpha_k - alpha_{k-1}|;
                                        0 or +inf = off (default 0) */
    size_t soft_start_pulses;        /* upper limit ramps from alpha_min to alpha_max
                                        over this many pulses; 0 = off (default) */
    fes_pid_integral integral;       /* default FES_PID_I_SUM (Eq. 8 as printed) */
} fes_pid_options;

/** fes_pid_fault - why a controller stopped stimulating (see fes_pid_update). */
typedef enum fes_pid_fault {
    FES_PID_FAULT_NONE = 0,     /* running */
    FES_PID_FAULT_INPUT = 1,    /* a reference or measurement was NaN or infinite */
    FES_PID_FAULT_OVERFLOW = 2, /* finite inputs, but the arithmetic overflowed */
    FES_PID_FAULT_CONFIG = 3    /* fes_pid_init rejected its arguments */
} fes_pid_fault;

/**
 * fes_pid - one controller. Fields are read-only outside fes_pid_* (use the
 * accessors); gains and options change only through fes_pid_init.
 */
typedef struct fes_pid {
    fes_pid_gains gains;  /* copy of the gains */
    fes_pid_options opt;  /* copy of the options */
    int rate_on;          /* rate_max is > 0 and finite */
    double integral;      /* [-] integral term I_k = Ki sum e (+ back-calculation) */
    double e_prev;        /* [N] e(k-1); 0 before the first pulse */
    double y_prev;        /* [N] y(k-1); meaningful once k > 0 */
    double u_unsat;       /* [-] unlimited output of the last pulse */
    double alpha_prev;    /* [-] last output; alpha_min before the first pulse */
    double upper;         /* [-] upper limit applied at the last pulse */
    size_t k;             /* good pulses since init or reset (saturates at SIZE_MAX) */
    fes_pid_fault fault;  /* latched fault, FES_PID_FAULT_NONE while running */
} fes_pid;

/* ---- Configuration ---- */

/**
 * fes_pid_options_init - the safe defaults (docs/pid.md): alpha_min
 * 0, alpha_max 2.6 (= 130 mA / 50 mA), anti-windup by clamping, kb 1,
 * derivative on the measurement, no rate limit, no soft start, the integral
 * as the plain sum of Eq. 8. Does not allocate.
 */
FES_API void fes_pid_options_init(fes_pid_options *o);

/**
 * fes_pid_options_paper - the paper's literal controller: Eq. 8 as printed,
 * with e(-1) = 0 (derivative on the error, so the first pulse carries the
 * kick Kd e(0)), the integral summing every error (anti-windup none), and
 * alpha limited below at 0 only (alpha_max 1e9, effectively unbounded).
 * No rate limit, no soft start, kb 1 (unused), the integral as printed (a
 * plain sum; FES_PID_I_TRAPEZOID is the other reading). Does not allocate.
 */
FES_API void fes_pid_options_paper(fes_pid_options *o);

/** fes_pid_gains_table1 - the gains of the paper's Table 1 (Kp 0.0935,
 *  Ki 0.0012, Kd 0.1511 per N, per pulse). Does not allocate. */
FES_API void fes_pid_gains_table1(fes_pid_gains *g);

/* ---- Life cycle ---- */

/**
 * fes_pid_init - validate and copy the gains g and the options o (NULL for
 * fes_pid_options_init's defaults), then reset the controller.
 *
 * Checks, in this order: Kp, Ki, Kd finite and >= 0; alpha_min finite and
 * >= 0; alpha_max finite and > alpha_min (equal limits would make alpha a
 * constant: that is open-loop stimulation, not control, and more likely a
 * units mistake); rate_max >= 0 (+inf allowed, NaN not); kb finite with
 * 0 < kb <= 1; anti_windup, derivative and integral among their
 * enumerators.
 *
 * Returns FES_OK, or FES_EINVAL with *why (unless why is NULL) set to a
 * static message naming the first bad field, e.g. "Kd must be finite and
 * >= 0". On failure *pid is still written, as a controller latched in
 * FES_PID_FAULT_CONFIG that returns 0 from every update (reset does not
 * clear it), so a caller that ignores the status cannot stimulate.
 * g and pid must not be NULL. Does not allocate.
 */
FES_API int fes_pid_init(fes_pid *pid, const fes_pid_gains *g, const fes_pid_options *o,
                         const char **why);

/**
 * fes_pid_reset - back to the state right after fes_pid_init: integral 0,
 * e(-1) = 0, no previous measurement, previous output alpha_min, pulse
 * count 0 (a soft start starts again), and an input or overflow fault
 * cleared. Gains and options are kept. Does not allocate.
 */
FES_API void fes_pid_reset(fes_pid *pid);

/* ---- The control step ---- */

/**
 * fes_pid_update - compute the amplitude scale alpha [-] of pulse k from the
 * reference ref_n [N] and the measured force measured_n [N] at the pulse
 * time (Eq. 12), and advance to pulse k + 1.
 *
 * With e = ref_n - measured_n, P = Kp e, dI = Ki e (FES_PID_I_SUM) or
 * dI = Ki (e + e(k-1)) / 2 with e(-1) = 0 (FES_PID_I_TRAPEZOID), and I the
 * integral term:
 *  - D = Kd (e - e(k-1)) on the error, with e(-1) = 0, so the first pulse
 *    has D = Kd e(0) (the "derivative kick"); on the measurement
 *    D = -Kd (y - y(k-1)), and D = 0 on the first pulse.
 *  - The limits of pulse k are lo = max(alpha_min, alpha_{k-1} - rate_max),
 *    hi = min(upper(k), alpha_{k-1} + rate_max), with alpha_{-1} = alpha_min
 *    and upper(k) = alpha_min + (alpha_max - alpha_min) k / N for k < N =
 *    soft_start_pulses, alpha_max after (and always when N = 0).
 *  - none: I += dI, u = P + I + D. Every error is summed, the current one
 *    included (Eq. 8).
 *  - clamp: u' = P + I + dI + D; if u' > hi and dI > 0, or u' < lo and
 *    dI < 0, the error is not integrated (I unchanged), else I += dI;
 *    u = P + I + D. So the integral never grows while the output is limited
 *    in the error's direction, by any of the limits above.
 *  - backcalc: u = P + I + dI + D, then I += dI + kb (alpha - u) after alpha
 *    is known; kb = 1 puts the integral where u would sit on the limit.
 *    With Ki = 0 the integral stays 0 (no integral action, nothing to wind).
 *  - alpha = u limited to [lo, hi]; the rate limit holds in floating point
 *    too: |alpha - alpha_{k-1}| <= rate_max as computed in double.
 *
 * So while running the result is finite, within [alpha_min, upper(k)] and
 * within rate_max of the previous output.
 *
 * Faults: a NaN or infinite ref_n or measured_n (FES_PID_FAULT_INPUT), or
 * finite inputs whose arithmetic overflows (FES_PID_FAULT_OVERFLOW), turn
 * stimulation off at once: the call returns 0.0 (no current, even when
 * alpha_min > 0) and latches the fault; every later call returns 0.0 until
 * fes_pid_reset (or fes_pid_init). The state of the last good pulse is kept
 * for logging, except the output, which reads 0.
 *
 * Pure arithmetic in O(1): does not allocate, print or block.
 */
FES_API double fes_pid_update(fes_pid *pid, double ref_n, double measured_n);

/* ---- Accessors (for logging) ---- */

/** fes_pid_faulted - nonzero once a fault is latched. */
static inline int fes_pid_faulted(const fes_pid *pid) { return pid->fault != FES_PID_FAULT_NONE; }
/** fes_pid_get_fault - the latched fault, FES_PID_FAULT_NONE while running. */
static inline fes_pid_fault fes_pid_get_fault(const fes_pid *pid) { return pid->fault; }
/** fes_pid_get_error - e [N] of the last good pulse (0 before the first). */
static inline double fes_pid_get_error(const fes_pid *pid) { return pid->e_prev; }
/** fes_pid_get_integral - the integral term I [-] after the last good pulse
 *  (in alpha units: Ki times the sum of integrated errors, plus any
 *  back-calculation). */
static inline double fes_pid_get_integral(const fes_pid *pid) { return pid->integral; }
/** fes_pid_get_unsaturated - u [-] of the last good pulse, before limiting
 *  (for backcalc, before the integral's correction). */
static inline double fes_pid_get_unsaturated(const fes_pid *pid) { return pid->u_unsat; }
/** fes_pid_get_output - the last alpha returned [-] (0 after a fault;
 *  alpha_min before the first pulse). */
static inline double fes_pid_get_output(const fes_pid *pid) { return pid->alpha_prev; }
/** fes_pid_get_upper - the upper limit upper(k) [-] of the last good pulse,
 *  before the rate limit (before the first pulse: upper(0), the one the first
 *  pulse will get). */
static inline double fes_pid_get_upper(const fes_pid *pid) { return pid->upper; }
/** fes_pid_get_pulses - pulses computed while running since init or reset
 *  (a faulted update does not count). */
static inline size_t fes_pid_get_pulses(const fes_pid *pid) { return pid->k; }

#ifdef __cplusplus
}
#endif

#endif /* FES_PID_H */
