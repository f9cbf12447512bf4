/*
 * fes/ctl.h - the per-pulse controller step: what happens between "the
 * force measured at pulse k" and "the current of pulse k", written once and
 * used by the offline closed loop (fes/control.h), the real-time session
 * (fes/session.h, `fes run`) and the tests.
 *
 * At pulse k, at time t_k [ms], with the measurement y_k [N] and the
 * reference r_k [N]:
 *
 *     a_k     = law(t_k, y_k, r_k)          the control law (the PID, or any
 *                                           fes_ctl_law: an NMPC, ...)
 *     alpha_k = a_{k-d} (0 for k < d)       an optional delay of d pulses
 *     alpha_k = 0 from a fault on           the fault latch
 *     current = alpha_k I_ident, or lambda^-1(alpha_k) limited to [0, I_max]
 *               with a recruitment curve; scale alpha_k, or lambda(current)
 *   or, actuating by width (Ding 2007 models, fes_ctl_set_actuation):
 *     width   = the inverse of the width curve at alpha_k (alpha_k is the
 *               fraction A/a_scale), limited to [width_min, width_max];
 *               the current fixed, scale its calcium scale
 *
 * The law is a small "type object" (fes_ctl_law: reset, step, fault) with
 * its state in the caller's storage, so a second controller plugs in beside
 * the PID without touching the loops that call fes_ctl_step. The PID's
 * limits, rate limit, soft start and anti-windup are the PID's own
 * (fes/pid.h); the delay line, the fault latch and the actuation (the
 * recruitment inverse) are this module's, the same for every law.
 *
 * The fault latch: a law that reports a fault (fes_ctl_law.fault), returns
 * an error from its step, or gives a non-finite alpha, and any non-finite
 * reference or measurement, turn stimulation off at once and for good
 * (until fes_ctl_reset): alpha 0, current 0, and what the delay line held
 * is dropped.
 *
 * Units: time ms, force N, current mA; alpha and scale dimensionless.
 * Nothing here allocates, prints or blocks (the delay line is the
 * caller's buffer).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CTL_H
#define FES_CTL_H

#include "fes/limits.h"
#include <stddef.h>

#include "fes/base.h"
#include "fes/model.h"
#include "fes/pid.h"
#include "fes/names.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ====================================================================== */
/* Actuation: amplitude <-> current <-> calcium scale                     */
/* ====================================================================== */

/**
 * fes_ctl_alpha_max_for - the upper limit of alpha that stands for
 * i_max_ma on muscle p: i_max / i_ident without a recruitment curve
 * (130 / 50 = 2.6 by default); with one, lambda(i_max), the calcium scale
 * of the largest current, so that the controller's own limit (and its
 * anti-windup) coincides with the current limit. Pure arithmetic.
 */
FES_API double fes_ctl_alpha_max_for(const fes_params *p, double i_ident_ma,
                                         double i_max_ma);

/**
 * fes_ctl_current_for - the current [mA] that delivers amplitude alpha
 * on muscle p, as the closed loop computes it: alpha * i_ident_ma without a
 * recruitment curve; with one, lambda^-1(alpha) limited to [0, i_max_ma]
 * (0 for alpha <= 0). The calcium scale the muscle then receives (alpha, or
 * lambda(current)) goes to *scale unless scale is NULL. Pure arithmetic.
 */
FES_API double fes_ctl_current_for(const fes_params *p, double i_ident_ma, double i_max_ma,
                                       double alpha, double *scale);

/**
 * fes_ctl_scale_for - the calcium scale [-] a pulse of current_ma [mA]
 * gives muscle p: lambda(current) with a recruitment curve (0 for a current
 * <= 0: no pulse), current / i_ident_ma without one; never negative (a
 * lambda below the threshold is no calcium) and 0 for a NaN current. What a
 * device model (fes plant) applies for a commanded current. Pure arithmetic.
 */
FES_API double fes_ctl_scale_for(const fes_params *p, double i_ident_ma, double current_ma);

/** What the controller sets on each pulse. */
typedef enum fes_actuate {
    FES_ACTUATE_CURRENT = 0, /* the current (or amplitude alpha), the default */
    FES_ACTUATE_WIDTH = 1    /* the width, at a fixed current (a width model) */
} fes_actuate;

/**
 * fes_ctl_actuation - how a law's output becomes a pulse.
 *  - current: the current as above; every pulse has the width
 *    pulse_width_us [us] (NaN: none given, which a width model refuses).
 *  - width: each pulse has the fixed current current_ma [mA] and the width
 *    fes_width_inverse(alpha) limited to [width_min_us, width_max_us]; alpha
 *    is then the fraction A(pd)/a_scale, so the loop gain is the same at
 *    every width (the width curve is inverted, not the law retuned). Set the
 *    law's upper limit to fes_width_fraction(width_max_us) for its
 *    anti-windup to see the width limit.
 */
typedef struct fes_ctl_actuation {
    fes_actuate actuate;
    double current_ma;     /* [mA] width: the fixed current, finite, > 0 */
    double width_min_us;   /* [us] width: the limits, 0 <= min <= max, finite */
    double width_max_us;
    double pulse_width_us; /* [us] current: every pulse's width (NaN none) */
} fes_ctl_actuation;

/** FES_CTL_WIDTH_MIN_DEFAULT_US, ..._MAX_: the default width limits [us]
 *  (a RehaStim 2's range, 20-500 us). */
#define FES_CTL_WIDTH_MIN_DEFAULT_US FES_LIMIT_WIDTH_MIN_DEFAULT_US
#define FES_CTL_WIDTH_MAX_DEFAULT_US FES_LIMIT_WIDTH_MAX_DEFAULT_US

/** fes_ctl_actuation_init - actuation by current, no pulse width given. */
FES_API void fes_ctl_actuation_init(fes_ctl_actuation *a);

/**
 * fes_ctl_check_actuation - FES_OK if actuation a can drive muscle p;
 * FES_EINVAL with err saying why (width needs a width block, a current > 0
 * and limits 0 <= min <= max; a pulse width, when given, finite and > 0).
 */
FES_API int fes_ctl_check_actuation(const fes_ctl_actuation *a, const fes_params *p,
                                    fes_error *err);

/**
 * fes_ctl_check_current - FES_OK if the fixed current of actuation by width
 * (a->current_ma) is at most i_max_ma [mA] and its charge at the widest
 * pulse, current x width_max, at most FES_LIMIT_CHARGE_MAX_UC; FES_EINVAL
 * with err saying which otherwise. Actuation by current: FES_OK (its
 * current is bounded by the law's limit). fes_ctl_set_actuation and
 * fes_control_set apply it, so no caller can command a current above the
 * limit by width.
 */
FES_API int fes_ctl_check_current(const fes_ctl_actuation *a, double i_max_ma, fes_error *err);

/**
 * fes_ctl_width_for - the width [us] that delivers the fraction q =
 * A(pd)/a_scale, to the nearest whole us, within [width_min_us,
 * width_max_us] of a (q <= 0 or NaN: width_min; beyond the curve:
 * width_max). Pure arithmetic.
 */
FES_API double fes_ctl_width_for(const fes_width *w, const fes_ctl_actuation *a, double q);

/* ====================================================================== */
/* The control law: a type object                                         */
/* ====================================================================== */

/**
 * fes_ctl_law - the operations of one kind of controller; `self` is the
 * law's state (a fes_pid for fes_ctl_pid_law), owned by the caller.
 *
 *  - reset: back to the state before the first pulse (fes_ctl_reset calls
 *    it). May be NULL for a stateless law.
 *  - step: the amplitude *alpha [-] of the pulse at t_ms from the
 *    measurement measured_n [N] and the reference ref_n [N]; called once per
 *    pulse, in time order, also after a fault (so a law keeps its own count
 *    of pulses). alpha is the calcium scale the law asks for (Eq. 11's
 *    alpha_i; with a recruitment curve, lambda of the current, which
 *    fes_ctl_step inverts); a law that computes a scale returns it as alpha.
 *    Returns FES_OK, or a negative fes_status: the fault latch then trips.
 *    Must not allocate, print or block.
 *  - fault: the law's latched fault (a fes_pid_fault kind: input, overflow,
 *    config), FES_PID_FAULT_NONE while running. May be NULL.
 *  - name: "pid", "nmpc", ... for messages and logs.
 */
typedef struct fes_ctl_law {
    const char *name;
    void (*reset)(void *self);
    int (*step)(void *self, double t_ms, double measured_n, double ref_n, double *alpha);
    fes_pid_fault (*fault)(const void *self);
} fes_ctl_law;

/** fes_ctl_pid_law - the PID of fes/pid.h as a law (self is a fes_pid *):
 *  step is fes_pid_update, reset fes_pid_reset, fault fes_pid_get_fault. */
FES_API extern const fes_ctl_law fes_ctl_pid_law;

/* ====================================================================== */
/* The step                                                               */
/* ====================================================================== */

/**
 * fes_ctl - one controller step with its delay line, fault latch and
 * actuation. A value in caller storage; fields are read-only outside
 * fes_ctl_* (use the accessors). Do not copy an initialised fes_ctl:
 * fes_ctl_init_pid points it at its own `pid` member.
 */
typedef struct fes_ctl {
    const fes_ctl_law *law; /* borrowed */
    void *self;             /* the law's state (borrowed, or &pid) */
    fes_pid pid;            /* storage of the built-in PID (fes_ctl_init_pid) */
    fes_params p;           /* copy of the muscle (its recruitment curve) */
    double i_ident_ma, i_max_ma;
    double *queue;          /* delay line of `delay` commands (caller's buffer) */
    size_t delay, qhead;
    size_t k;               /* pulses stepped since reset */
    fes_pid_fault fault;    /* latched: FES_PID_FAULT_NONE while running */
    size_t fault_pulse;     /* index of the pulse that tripped it */
    double fault_t_ms;      /* [ms] its time (NaN without a fault) */
    fes_ctl_actuation act;  /* current (default) or width */
} fes_ctl;

/** fes_ctl_out - what one step decided for its pulse. */
typedef struct fes_ctl_out {
    double alpha_cmd;  /* [-] the law's output at this pulse (0 from a fault on) */
    double alpha;      /* [-] the amplitude delivered: alpha_cmd of pulse k - d
                          (0 for k < d); 0 from a fault on */
    double current_ma; /* [mA] fes_ctl_current_for(alpha) */
    double scale;      /* [-] the calcium scale the muscle receives */
    double width_us;   /* [us] the pulse's width: by width, in the limits;
                          by current, the pulse width (NaN none) */
    int faulted;       /* nonzero from the pulse that tripped the latch on */
    int tripped;       /* nonzero on that pulse only */
} fes_ctl_out;

/**
 * fes_ctl_init - a step around law `law` with state `self` (both borrowed,
 * kept until the next init), for muscle p (copied: its recruitment curve,
 * if any), the current i_ident_ma [mA] alpha = 1 stands for and the
 * limit i_max_ma [mA] of a recruitment curve's inverse (both finite,
 * > 0), and a delay of `delay` pulses held in queue[0 .. delay) (NULL when
 * delay is 0; the caller's, kept until the next init). Resets the law.
 * Returns FES_OK or FES_EINVAL (err says which value). Does not allocate.
 */
FES_API int fes_ctl_init(fes_ctl *c, const fes_ctl_law *law, void *self, const fes_params *p,
                         double i_ident_ma, double i_max_ma, size_t delay, double *queue,
                         fes_error *err);

/**
 * fes_ctl_init_pid - fes_ctl_init with the PID of gains g and options o
 * (NULL for the defaults) held in c->pid. Returns FES_OK or FES_EINVAL with
 * err saying "controller: " and fes_pid_init's reason. Does not allocate.
 */
FES_API int fes_ctl_init_pid(fes_ctl *c, const fes_pid_gains *g, const fes_pid_options *o,
                             const fes_params *p, double i_ident_ma, double i_max_ma,
                             size_t delay, double *queue, fes_error *err);

/**
 * fes_ctl_set_actuation - actuate by a (fes_ctl_check_actuation on the
 * muscle of init). Call after init; kept across resets. Returns FES_OK or
 * FES_EINVAL (err set; the actuation is unchanged). Does not allocate.
 */
FES_API int fes_ctl_set_actuation(fes_ctl *c, const fes_ctl_actuation *a, fes_error *err);

/** fes_ctl_reset - before the first pulse again: the law reset, the delay
 *  line emptied (zeros), the fault latch cleared. Does not allocate. */
FES_API void fes_ctl_reset(fes_ctl *c);

/**
 * fes_ctl_step - pulse k (the k-th call since reset) at t_ms [ms]: the
 * law's command from measured_n and ref_n [N], the delay, the fault latch
 * and the actuation, into *out (see fes_ctl_out). Returns FES_OK while
 * running, FES_ESTATE once the latch has tripped (*out is still filled:
 * zero current). O(1); does not allocate, print or block.
 */
FES_API int fes_ctl_step(fes_ctl *c, double t_ms, double measured_n, double ref_n,
                         fes_ctl_out *out);

/** fes_ctl_faulted - nonzero once the latch has tripped. */
static inline int fes_ctl_faulted(const fes_ctl *c) { return c->fault != FES_PID_FAULT_NONE; }
/** fes_ctl_get_fault - the latched fault (FES_PID_FAULT_NONE while running). */
static inline fes_pid_fault fes_ctl_get_fault(const fes_ctl *c) { return c->fault; }
/** fes_ctl_get_fault_pulse - index of the pulse that tripped the latch. */
static inline size_t fes_ctl_get_fault_pulse(const fes_ctl *c) { return c->fault_pulse; }
/** fes_ctl_get_fault_t_ms - its time [ms]; NaN without a fault. */
static inline double fes_ctl_get_fault_t_ms(const fes_ctl *c) { return c->fault_t_ms; }
/** fes_ctl_get_pid - the built-in PID (valid after fes_ctl_init_pid). */
static inline const fes_pid *fes_ctl_get_pid(const fes_ctl *c) { return &c->pid; }

/* ====================================================================== */
/* Names                                                                  */
/* ====================================================================== */

/**
 * fes_pid_gains_parse - read "KP,KI,KD" (three finite decimal numbers,
 * comma-separated, nothing else) into *g. Range is not checked (fes_pid_init
 * does). Returns FES_OK, or FES_EPARSE with *g untouched. Does not allocate.
 */
FES_API int fes_pid_gains_parse(const char *text, fes_pid_gains *g);

/* The names of the PID choices and faults (for logs and JSON) are in
 * fes/names.h: fes_pid_fault_name, fes_pid_anti_windup_name, ... */

#ifdef __cplusplus
}
#endif

/* The names before this round (they said "control", the simulated loop's
 * prefix, for the controller step's actuation). */
#define fes_control_alpha_max_for fes_ctl_alpha_max_for
#define fes_control_current_for fes_ctl_current_for
#define fes_control_scale_for fes_ctl_scale_for

#endif /* FES_CTL_H */
