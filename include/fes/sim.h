/*
 * fes/sim.h - integrating Ding's model over a pulse train.
 *
 * Calcium (Eq. 1, with the per-pulse scale s_i of Eq. 11) has a closed form:
 * with E(t) = sum_i s_i R_i exp(-(t - t_i)/tau_c), C_N(t) is the sum of
 * alpha functions s_i R_i ((t - t_i)/tau_c) exp(-(t - t_i)/tau_c), and over
 * a step h with no pulse inside
 *     C_N(t+h) = (C_N(t) + E(t) h/tau_c) exp(-h/tau_c),  E(t+h) = E(t) exp(-h/tau_c),
 * exactly, in O(1). A pulse adds s_i R_i to E (C_N is continuous).
 * The force (Eq. 2) and, with fatigue, A, tau1 and Km are integrated by the
 * classical 4th-order Runge-Kutta method on the exact C_N, with steps of at
 * most dt_max that always end on pulse times, so the integrand is smooth
 * inside each step.
 *
 * Two interfaces:
 *  - fes_sim, a value struct for the closed loop: advance to t, deliver a
 *    pulse with a scale, read C_N and F. No allocation, no I/O: it can run
 *    on a stimulator's microcontroller.
 *  - fes_run, an iterator that plays a whole fes_train and yields samples on
 *    a uniform grid; and fes_sim_eval, which plays a train and records the
 *    force at given times (the identification hot path).
 *
 * With a joint or an angle factor (fes/joint.h) the muscle and the knee
 * are one ODE: the force, the fatigue states, the angle and its rate by
 * RK4 on the exact C_N, in steps that also resolve the joint's fastest
 * mode (docs/knee.md).
 *
 * Units: time ms, force N.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_SIM_H
#define FES_SIM_H

#include "fes/limits.h"
#include <stddef.h>

#include "fes/base.h"
#include "fes/model.h"
#include "fes/train.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Largest default internal step [ms]; see fes_sim_default_dt. */
#define FES_SIM_DT_DEFAULT_MS 1.0
/** Smallest accepted internal step [ms]. */
#define FES_SIM_DT_MIN_MS 1e-4

/**
 * fes_sim - the state of one simulated muscle. Fields are read-only outside
 * fes_sim_* (use the accessors).
 */
typedef struct fes_sim {
    fes_params p;        /* copy of the parameters (rest values) */
    double dt_max_ms;    /* [ms] largest internal step */
    double t_ms;         /* [ms] current time */
    double E;            /* [-] calcium drive sum_i s_i R_i exp(-(t-t_i)/tau_c) */
    double cn;           /* [-] C_N */
    double F;            /* [N] force */
    double A;            /* [N/ms] current A (fatigue state) */
    double tau1_ms;      /* [ms] current tau1 (fatigue state) */
    double Km;           /* [-] current Km (fatigue state) */
    double width_frac;   /* [-] A(pd)/a_scale of the last pulse (1 without
                            a width block) */
    double t_prev_ms;    /* [ms] time of the previous pulse */
    size_t n_pulses;     /* pulses delivered so far */
    size_t n_steps;      /* RK4 steps taken so far (diagnostics) */
    double inv_tau_c;    /* [1/ms] 1/tau_c */
    double h_cached;     /* [ms] step whose decay factors are cached */
    double dec;          /* exp(-h_cached/tau_c) */
    double dec_half;     /* exp(-h_cached/(2 tau_c)) */
    double a_now;        /* [N/ms] A x at t_ms (fatigue off) */
    double k_now;        /* [1/ms] 1/(tau1 + tau2 x) at t_ms (fatigue off) */
    double dtp_cached;   /* [ms] pulse interval whose decay is cached */
    double pulse_decay;  /* exp(-dtp_cached/tau_c) */
    double theta_rad;    /* [rad] knee flexion (with a joint) */
    double omega_rad_s;  /* [rad/s] its rate */
    double hold_deg;     /* [deg] the fixed angle of an angle-dependent model
                            without a joint (NaN: its theta_ref) */
    double act;          /* [-] Veltink's activation a */
    double mu;           /* [-] Riener's fitness (1 without) */
    double u_held;       /* [-] Veltink's normalised input, held ... */
    double u_until_ms;   /* [ms] ... until this time, then 0 */
    double i_ident_ma;   /* [mA] the current of alpha = 1 (Veltink) */
} fes_sim;

/**
 * fes_sim_default_dt - the default largest step [ms] for a parameter set:
 * 1 ms, or min(tau_c/20, tau1/4) if that is smaller, which keeps the error
 * of the force below about 1e-4 N (see docs/model.md for the measured
 * figures).
 */
FES_API double fes_sim_default_dt(const fes_params *p);

/**
 * fes_sim_init - validate p and set the muscle at rest at t = 0.
 * dt_max_ms <= 0 (or NaN) selects fes_sim_default_dt(p); otherwise it must
 * be >= FES_SIM_DT_MIN_MS. The step must also be at most 2.5 tau1, where
 * RK4 is stable on the force's decay (so tau1 >= 4e-5 ms with the default
 * step). Returns FES_OK or FES_EINVAL with err set. Does not allocate.
 */
FES_API int fes_sim_init(fes_sim *s, const fes_params *p, double dt_max_ms, fes_error *err);

/** fes_sim_reset - back to rest at t = 0 with the same parameters. */
FES_API void fes_sim_reset(fes_sim *s);

/**
 * fes_sim_advance - integrate from the current time to t_ms (>= current).
 * Returns FES_OK, FES_EINVAL if t_ms is earlier or not finite, FES_ERANGE if
 * the state became non-finite (parameters too extreme). Does not allocate.
 */
FES_API int fes_sim_advance(fes_sim *s, double t_ms);

/**
 * fes_sim_pulse - deliver a pulse at the current time with calcium scale
 * `scale` (alpha_i of Eq. 11, or lambda(I) with recruitment; >= 0; for
 * Veltink's family a current of scale x i_ident, held until the next
 * pulse and for at most the interval since the previous one). The
 * pulse counts as the previous pulse for the next R_i even if scale is 0.
 * Returns FES_OK or FES_EINVAL (scale negative or not finite; or a second
 * pulse at the same time; or a model with a width block, which needs
 * fes_sim_pulse_w). Does not allocate.
 */
FES_API int fes_sim_pulse(fes_sim *s, double scale);

/**
 * fes_sim_pulse_w - fes_sim_pulse with the pulse's phase width width_us
 * [us]: with a width block (Ding 2007) it sets A = a_scale (1 - exp(-(pd -
 * pd0)/pdt)) until the next pulse (0 at or below pd0, the pulse still
 * counting for the next R_i), and must be finite and >= 0; a model without
 * one ignores it (NaN allowed). The scale (alpha or lambda(I)) still scales
 * the calcium. Returns FES_OK or FES_EINVAL. Does not allocate.
 */
FES_API int fes_sim_pulse_w(fes_sim *s, double scale, double width_us);

/** fes_sim_pulse_current - deliver a pulse of current_ma [mA] through the
 *  model's recruitment curve (or Veltink's recruitment, held as
 *  fes_sim_pulse says). FES_EINVAL if the model has neither. */
FES_API int fes_sim_pulse_current(fes_sim *s, double current_ma);

/**
 * fes_sim_hold_angle - hold the knee at theta_deg [deg] for a model with an
 * angle factor and no joint (isometric at that angle); NaN returns to the
 * factor's theta_ref. FES_EINVAL for a model with a joint (its angle is a
 * state) or an angle beyond +-180 deg. Takes effect from the current time.
 */
FES_API int fes_sim_hold_angle(fes_sim *s, double theta_deg);

/**
 * fes_sim_set_i_ident - the current [mA] a pulse of scale alpha = 1 stands
 * for in a current-driven model (Veltink: a pulse of scale alpha without a
 * current of its own is a current of alpha x i_ident_ma; default 50 mA).
 * FES_EINVAL unless finite and >= 0.
 */
FES_API int fes_sim_set_i_ident(fes_sim *s, double i_ident_ma);

/** Veltink's activation a [-] (0 for Ding's family). */
FES_API double fes_sim_activation(const fes_sim *s);
/** Riener's fitness mu [-] (1 without). */
FES_API double fes_sim_fitness(const fes_sim *s);

/** Knee angle [deg]: the joint's state, or the held angle (0 for a model
 *  with neither a joint nor an angle factor). */
FES_API double fes_sim_theta_deg(const fes_sim *s);
/** Knee angular velocity [deg/s] (0 without a joint). */
FES_API double fes_sim_omega_deg_s(const fes_sim *s);
/** Quadriceps torque r(theta) F [N m], extending, >= 0 (0 without a joint). */
FES_API double fes_sim_torque_nm(const fes_sim *s);

/** Current time [ms]. */
static inline double fes_sim_time(const fes_sim *s) { return s->t_ms; }
/** Current force [N]. */
static inline double fes_sim_force(const fes_sim *s) { return s->F; }
/** Current C_N [-]. */
static inline double fes_sim_cn(const fes_sim *s) { return s->cn; }
/** Stimulus output u*(t) of Eq. 11 [1/ms]: E / tau_c. */
static inline double fes_sim_stim(const fes_sim *s) { return s->E * s->inv_tau_c; }

/**
 * fes_train_pulse_scale - the calcium scale of pulse i of tr under p:
 * lambda(current) when the pulse has a current (p must then have a
 * recruitment curve), otherwise alpha_i.
 */
static inline double fes_train_pulse_scale(const fes_train *tr, size_t i, const fes_params *p)
{
    if (tr->current_ma && !isnan(tr->current_ma[i]) && p->has_recruitment)
        return fes_recruit_lambda(&p->recruitment, tr->current_ma[i]);
    return tr->alpha[i];
}

/**
 * fes_sim_check_train - FES_OK if every pulse of tr can be played on p;
 * FES_EINVAL with err naming the first pulse that gives a current when p
 * has no recruitment curve, or, when p has a width block, the first pulse
 * without a width or with a negative or non-finite one.
 */
FES_API int fes_sim_check_train(const fes_params *p, const fes_train *tr, fes_error *err);

/**
 * fes_sim_eval - play tr on p from rest and record the force [N] at each of
 * the n times t_ms[] (non-decreasing; times before 0 give 0 N) into
 * force_n[] (and C_N into cn[] unless NULL). Pulses after the last time are
 * ignored. Does not allocate. Returns FES_OK, FES_EINVAL (bad p, dt, train
 * or times; err set), or FES_ERANGE (non-finite state).
 */
FES_API int fes_sim_eval(const fes_params *p, const fes_train *tr, double dt_max_ms,
                         const double *t_ms, size_t n, double *force_n, double *cn,
                         fes_error *err);

/**
 * fes_sim_sse_sorted - play tr on p from rest as fes_sim_eval does, but add
 * the squared residuals ((F(t_k) + offset_n) - data[k])^2 [N^2] at the n
 * times t_ms[] to *sse, in sample order, and stop as soon as *sse exceeds
 * limit (*sse is then a partial sum, above limit and at most the full
 * one). The objective of identification, with the early stop a minimizer
 * can use when only values below its limit matter. The times must be
 * non-decreasing and finite (not checked: the caller validated them once;
 * out of order they give a meaningless sum, not an error). Does not
 * allocate. Returns FES_OK, FES_EINVAL (bad p or dt, or a current without
 * a recruitment curve) or FES_ERANGE (non-finite state), without a message.
 */
FES_API int fes_sim_sse_sorted(const fes_params *p, const fes_train *tr, double dt_max_ms,
                               const double *t_ms, size_t n, const double *data,
                               double offset_n, double limit, double *sse);

/** fes_sample - one row of a simulation. */
typedef struct fes_sample {
    double t_ms;    /* [ms] */
    double cn;      /* [-] C_N */
    double force_n; /* [N] */
    double stim;    /* [1/ms] u*(t) of Eq. 11 */
    double A;       /* [N/ms] current A (= A_rest without fatigue; with a
                       width block a_scale(t), before the width's fraction) */
    double tau1_ms; /* [ms] current tau1 */
    double Km;      /* [-] current Km */
    double act;         /* [-] Veltink's activation (0 for Ding's family) */
    double mu;          /* [-] Riener's fitness (1 without) */
    double theta_deg;   /* [deg] knee flexion (fes_sim_theta_deg) */
    double omega_deg_s; /* [deg/s] its rate */
    double torque_nm;   /* [N m] quadriceps torque r(theta) F */
} fes_sample;

/**
 * fes_run - iterator playing a train and sampling every sample_ms from 0 up
 * to and including the end. Holds a borrowed pointer to the train: keep it
 * alive and unchanged while iterating.
 */
typedef struct fes_run {
    fes_sim sim;
    const fes_train *train; /* borrowed; NULL when playing a lazy train */
    size_t next;            /* next pulse to deliver */
    double sample_ms;       /* [ms] */
    size_t k;               /* next sample index */
    size_t n;               /* number of samples */
    const fes_train_lazy *lazy; /* borrowed, or NULL */
    fes_train_cursor cursor;    /* the lazy train's next pulse */
} fes_run;

/**
 * fes_run_init - prepare to play tr on p. Samples are at k * sample_ms for
 * k = 0 .. n-1 where the last is the end: until_ms if finite (>= 0), else
 * tr->end_ms (a sample within 1e-9 relative of the end counts as the end).
 * dt_max_ms <= 0 selects the default. Returns FES_OK or FES_EINVAL with err
 * set (bad parameters, sample not > 0, more than FES_RUN_MAX_SAMPLES rows,
 * a current with no recruitment curve).
 */
FES_API int fes_run_init(fes_run *r, const fes_params *p, const fes_train *tr, double dt_max_ms,
                         double sample_ms, double until_ms, fes_error *err);

/**
 * fes_run_init_lazy - fes_run_init for a lazy train (fes/train.h): the
 * same samples, bit for bit, as fes_run_init on the train fes_train_parse
 * builds from the same SPEC, and the same errors, without an array of
 * pulses. Keep lz alive and unchanged while iterating.
 */
FES_API int fes_run_init_lazy(fes_run *r, const fes_params *p, const fes_train_lazy *lz,
                              double dt_max_ms, double sample_ms, double until_ms,
                              fes_error *err);

/** fes_sim_check_lazy - fes_sim_check_train for a lazy train. */
FES_API int fes_sim_check_lazy(const fes_params *p, const fes_train_lazy *lz, fes_error *err);

/** Most samples fes_run will produce (about 1.2 GB of CSV). */
#define FES_RUN_MAX_SAMPLES FES_LIMIT_SAMPLES_MAX

/** fes_run_count - number of samples the iterator will produce. */
static inline size_t fes_run_count(const fes_run *r) { return r->n; }

/**
 * fes_run_next - produce the next sample into *out. Returns FES_CONTINUE
 * with *out filled, FES_OK when every sample was produced (out untouched),
 * or FES_ERANGE if the state became non-finite. Does not allocate.
 */
FES_API int fes_run_next(fes_run *r, fes_sample *out);

/** fes_sim_pulses - the pulses delivered since init or reset. */
FES_API size_t fes_sim_pulses(const fes_sim *s);

/** fes_sim_last_pulse_ms - [ms] the time of the last pulse delivered
 *  (meaningful once fes_sim_pulses is > 0): a second pulse at that time
 *  is refused. */
FES_API double fes_sim_last_pulse_ms(const fes_sim *s);

#ifdef __cplusplus
}
#endif

#endif /* FES_SIM_H */
