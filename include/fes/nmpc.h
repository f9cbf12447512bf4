/*
 * fes/nmpc.h - nonlinear model predictive control of the pulse amplitude,
 * one decision per pulse, and the open-loop optimum of a whole reference.
 *
 * At pulse k (time t_k), from the state estimate of the controller's own
 * muscle model (fes/estimator.h: the model played on the delivered pulses
 * and corrected by the measured force), the controller chooses the scales
 * u_k .. u_{k+N-1} of the next N pulses (N the horizon) that minimise
 *
 *   J(u) = sum_j (F_ref(t_j) - F(t_j; u) - d)^2
 *        + w_effort sum_i u_i^2 + w_rate sum_i (u_i - u_{i-1})^2
 *
 * over the 1 ms grid points t_j in (t_k, t_k + N T] (and not after the end
 * of the reference), with u_{k-1} the scale delivered at the previous pulse
 * and d the estimated output disturbance, subject to u_min <= u_i <= u_max;
 * it delivers u_k and keeps the rest to warm-start the next decision.
 *
 * The prediction is the model of docs/model.md: C_N in closed form (linear
 * in the scales), the force by RK4 on the exact C_N on the 1 ms grid, and,
 * with a fatigue model, A, tau1 and Km integrated with it. The derivatives
 * dF(t_j)/du_i are exact for that discrete model: each pulse's unit calcium
 * response is carried beside the state and the RK4 stages are applied to
 * the variational equation of the force (with fatigue, the small feedback
 * of u on A, tau1 and Km over the horizon is left out of the derivatives,
 * not out of the prediction). The solver is a projected Levenberg-Marquardt
 * (Gauss-Newton) method with an active set for the bounds, its linear
 * systems solved by GSL's Cholesky factorisation, for at most max_iter
 * model evaluations per decision. docs/nmpc.md has the details and the
 * figures.
 *
 * The actuation u is, by current (the default), the pulse's calcium scale
 * (alpha of Eq. 11, or lambda(I) with a recruitment curve): a generic
 * per-pulse scale with bounds; a model with a width block (Ding 2007) then
 * plays the fixed pulse width on every pulse. By width (a width model,
 * fes_nmpc_options.act), u is the width fraction q = A(pd)/a_scale of the
 * pulse, the calcium scale that of the fixed current and the width the
 * inverse of the width curve at q, as fes_ctl_step maps the PID's output:
 * the force is linear in q (without fatigue), so the problem stays smooth
 * and its Gauss-Newton Hessian exact, where the width itself enters
 * through an exponential with a kink at pd0.
 *
 * On the knee angle (fes_nmpc_options.angle, a model with a joint), the
 * cost is in deg^2 on the angle, the model is fes_sim's muscle and knee
 * played from the controller's own copy of them (corrected by the measured
 * angle), and the derivatives d theta(t_j)/du_i are forward differences
 * restarted at each pulse (docs/nmpc.md, "On the knee angle").
 *
 * Life cycle: fes_nmpc_alloc -> fes_nmpc_set (validates, sizes every
 * workspace: the only call that allocates) -> per pulse fes_nmpc_decide ->
 * fes_nmpc_free. fes_nmpc_reset starts again at rest.
 *
 * Units: time ms, force N; weights N^2 per unit scale^2.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_NMPC_H
#define FES_NMPC_H

#include "fes/limits.h"
#include <stddef.h>

#include "fes/base.h"
#include "fes/control.h"
#include "fes/ctl.h"
#include "fes/estimator.h"
#include "fes/model.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Default horizon [pulses]. */
#define FES_NMPC_HORIZON_DEFAULT 10
/** Largest horizon of fes_nmpc_set [pulses]. */
#define FES_NMPC_HORIZON_MAX FES_LIMIT_HORIZON_MAX
/** Most pulses fes_nmpc_open_loop optimises at once. */
#define FES_NMPC_OPEN_LOOP_MAX_PULSES 1000
/** Default effort weight [N^2 per scale^2 per pulse]. */
#define FES_NMPC_W_EFFORT_DEFAULT 0.0
/** Default rate weight [N^2 per scale^2 per pulse]. */
#define FES_NMPC_W_RATE_DEFAULT 1.0
/** Default model evaluations per decision. */
#define FES_NMPC_MAX_ITER_DEFAULT 10
/** The angle's default horizon [ms] (fes_nmpc_angle_horizon): the knee is a
 *  lightly damped pendulum of about 1 s period, and a plan must see its
 *  swing back to damp it (docs/nmpc.md). */
#define FES_NMPC_ANGLE_HORIZON_MS 450.0
/** The angle's default rate weight [deg^2 per scale^2 per pulse]. */
#define FES_NMPC_ANGLE_W_RATE_DEFAULT 100.0
/** The angle's observer, per decision, on the innovation r = theta_measured
 *  - theta_model - d [deg]: theta_model += GAIN_THETA r, omega_model +=
 *  GAIN_OMEGA r / T, d += D_GAIN r (docs/nmpc.md). */
#define FES_NMPC_ANGLE_GAIN_THETA 0.7
#define FES_NMPC_ANGLE_GAIN_OMEGA 0.3
#define FES_NMPC_ANGLE_D_GAIN 0.6

/**
 * fes_nmpc_options - the controller. Fill with fes_nmpc_options_init,
 * change fields, pass to fes_nmpc_set (validated and copied).
 */
typedef struct fes_nmpc_options {
    double period_ms;   /* [ms] T: pulses at k T; finite, > 0 (default 20) */
    size_t horizon;     /* N [pulses], 1 .. FES_NMPC_HORIZON_MAX (default 10) */
    double u_min;       /* [-] lower bound of the scale, finite, >= 0 (default 0) */
    double u_max;       /* [-] upper bound, finite, > u_min (default 2.6) */
    double w_effort;    /* [N^2] weight of u_i^2; finite, >= 0 (default 0) */
    double w_rate;      /* [N^2] weight of (u_i - u_{i-1})^2; finite, >= 0
                           (default 1) */
    size_t max_iter;    /* model evaluations per decision (each with its
                           derivatives), >= 1 (default 10) */
    double tol_u;       /* [-] stop when no scale moves more than this;
                           finite, >= 0 (default 1e-4) */
    double dt_max_ms;   /* [ms] largest step of the prediction; <= 0 selects
                           fes_sim_default_dt (default 0) */
    size_t delay_pulses; /* d: the scale decided at pulse k is delivered at pulse
                            k + d (0 for the first d pulses), as fes_ctl's delay
                            line does; the plan holds the d committed pulses
                            fixed. 0 .. 200 (default 0) */
    fes_estimator_options est; /* the state estimator (fes_estimator_options_init) */
    fes_ctl_actuation act; /* how u becomes a pulse (fes/ctl.h; default
                              fes_ctl_actuation_init: by current, no width).
                              By current: u is the calcium scale and every pulse
                              has the width act.pulse_width_us (required by a
                              model with a width block, ignored without). By
                              width: u is the fraction q, the pulse has the
                              calcium scale of act.current_ma and the width
                              fes_ctl_width_for(q) (whole us in [width_min_us,
                              width_max_us]); [u_min, u_max] is narrowed to the
                              fractions of those widths */
    double i_ident_ma;  /* [mA] the current of scale 1 (by width, the fixed
                           current's scale is fes_ctl_scale_for of it);
                           finite, > 0 (default 50) */
    int angle;          /* nonzero: control the knee angle (the model p must
                           have a joint; any family the knee takes). The
                           reference is in degrees, the measurement of
                           fes_nmpc_decide is -theta [deg] (the angle loop's
                           y, as the PID takes it), the cost sums squared
                           degrees (weights in deg^2), the prediction is
                           fes_sim's muscle and knee from the controller's
                           own copy of them, corrected by the measured
                           angle (an observer on the angle, its rate and an
                           output disturbance: FES_NMPC_ANGLE_GAIN_*); est is
                           unused. Default 0: the force */
    double preview_ms;  /* [ms] how far beyond the decision's time t_k the plan
                           sees the reference: at t_j > t_k + preview_ms it
                           takes the value at t_k + preview_ms. >= 0, not NaN
                           (default +inf: the whole horizon; the angle loop of
                           fes_control_nmpc_options 0, so the knee holds each
                           step to its end instead of swinging early towards
                           the next: docs/nmpc.md) */
} fes_nmpc_options;

/** fes_nmpc_options_init - the defaults documented above. */
FES_API void fes_nmpc_options_init(fes_nmpc_options *o);

/** fes_nmpc_angle_horizon - the angle's default horizon [pulses] at period
 *  period_ms [ms]: FES_NMPC_ANGLE_HORIZON_MS rounded up to whole pulses,
 *  within 1 .. FES_NMPC_HORIZON_MAX (18 at 25 ms, 23 at 20 ms). */
FES_API size_t fes_nmpc_angle_horizon(double period_ms);

/** fes_nmpc - one controller (opaque). */
typedef struct fes_nmpc fes_nmpc;

/** fes_nmpc_alloc - an empty controller; NULL if out of memory. */
FES_API fes_nmpc *fes_nmpc_alloc(void);

/** fes_nmpc_free - release a controller. NULL is a no-op. */
FES_API void fes_nmpc_free(fes_nmpc *m);

/**
 * fes_nmpc_set - the controller's model p, reference ref (borrowed: keep it
 * alive and unchanged while deciding) and options o (NULL: defaults).
 * Validates, sizes the workspace for the horizon and resets. Returns
 * FES_OK, FES_EINVAL (err names the value) or FES_ENOMEM. The only call
 * that allocates.
 */
FES_API int fes_nmpc_set(fes_nmpc *m, const fes_params *p, const fes_ref *ref,
                         const fes_nmpc_options *o, fes_error *err);

/** fes_nmpc_reset - back to rest at t = 0: estimator, warm start, counters.
 *  Does not allocate. FES_ESTATE before a successful set. */
FES_API int fes_nmpc_reset(fes_nmpc *m);

/**
 * fes_nmpc_decide - the decision at a pulse: the estimator advances to t_ms
 * (the pulse time, not before the previous decision's) and takes the force
 * measured_n [N] measured there just before the pulse (NaN or infinite:
 * not taken, the model runs open loop), the plan is optimised, and its
 * first scale goes to *u (within [u_min, u_max]; by width the fraction q,
 * for fes_ctl_step to map to the width) and to the estimator as
 * the delivered pulse (with a delay of d pulses, *u is the scale of pulse
 * k + d, and the estimator plays the one decided d pulses ago). Returns FES_OK (converged), FES_MAXITER (stopped on
 * the iteration cap; *u valid), FES_EINVAL (time before the last decision),
 * FES_ERANGE (a non-finite model state; *u = u_min) or FES_ESTATE. Does
 * not allocate. In angle mode measured_n is -theta [deg] (the angle
 * loop's measurement), and the controller's copy of the knee plays the
 * delivered pulses on the 1 ms grid as fes_control's plant does.
 */
FES_API int fes_nmpc_decide(fes_nmpc *m, double t_ms, double measured_n, double *u);

/**
 * fes_nmpc_delivered - the last pulse went out with scale u after all (a
 * fallback, a limit or a fault changed it): the estimator plays that one
 * and the next decision's rate penalty starts from it. Returns FES_OK,
 * FES_EINVAL or FES_ESTATE.
 */
FES_API int fes_nmpc_delivered(fes_nmpc *m, double u);

/**
 * fes_nmpc_delivered_w - fes_nmpc_delivered with the whole pulse: its
 * calcium scale `scale` (not the fraction: by width, the fixed current's,
 * 0 for no current) and its width width_us [us] (what fes_ctl_out gives);
 * by width the next rate penalty starts from the width's fraction. Without
 * a width block the width is ignored. fes_nmpc_delivered(m, u) by width
 * takes u as the scale and keeps the planned width (the width limit's
 * smallest for u = 0, as fes_ctl_step's fault does). Returns FES_OK,
 * FES_EINVAL or FES_ESTATE.
 */
FES_API int fes_nmpc_delivered_w(fes_nmpc *m, double scale, double width_us);

/** fes_nmpc_get_estimator - the controller's state estimate, read-only;
 *  NULL before a successful set and in angle mode (fes_nmpc_get_knee). */
FES_API const fes_estimator *fes_nmpc_get_estimator(const fes_nmpc *m);

/** fes_nmpc_get_knee - angle mode: the controller's copy of the muscle and
 *  knee (at the last decision's time, before its pulse), read-only, and its
 *  output disturbance [deg] into *d_deg unless NULL; NULL otherwise. */
FES_API const struct fes_sim *fes_nmpc_get_knee(const fes_nmpc *m, double *d_deg);

/** fes_nmpc_get_plan - the current plan u_k .. u_{k+n-1}: copies at most
 *  cap scales into u and returns their number. */
FES_API size_t fes_nmpc_get_plan(const fes_nmpc *m, double *u, size_t cap);

/** fes_nmpc_stats - counters since the last reset. */
typedef struct fes_nmpc_stats {
    size_t decisions;   /* calls of fes_nmpc_decide */
    size_t evaluations; /* model evaluations (with derivatives) */
    size_t capped;      /* decisions stopped by max_iter */
    double last_cost;   /* [N^2] J at the last decision's plan */
} fes_nmpc_stats;

/** fes_nmpc_get_stats - copy the counters into *s. */
FES_API void fes_nmpc_get_stats(const fes_nmpc *m, fes_nmpc_stats *s);

/**
 * fes_ctl_nmpc_law - the NMPC as a controller law of fes/ctl.h (self is a
 * fes_nmpc * after a successful fes_nmpc_set): step is fes_nmpc_decide (the
 * law's ref_n is not used: the controller reads its whole horizon from its
 * own reference; FES_MAXITER counts as success), reset fes_nmpc_reset. The
 * caller that delivers something else than the law's output (a delay, the
 * fault latch, a current limit) tells it with fes_nmpc_delivered.
 */
FES_API extern const fes_ctl_law fes_ctl_nmpc_law;

/* ====================================================================== */
/* Prediction (exposed for tests and tools)                               */
/* ====================================================================== */

/**
 * fes_nmpc_predict - from rest at t = 0, play n pulses of scales u[] at
 * times i T on p and record the force [N] at the m grid times t_j = j g
 * (j = 1 .. m, g = FES_CONTROL_GRID_MS) into force[] and, unless dfdu is
 * NULL, the exact derivatives dF(t_j)/du_i into dfdu[j * n + i]. dt_max_ms
 * as in fes_nmpc_options. Allocates a workspace for the n sensitivities.
 * Returns FES_OK, FES_EINVAL (err set), FES_ENOMEM or FES_ERANGE.
 */
FES_API int fes_nmpc_predict(const fes_params *p, double period_ms, const double *u, size_t n,
                             size_t m, double dt_max_ms, double *force, double *dfdu,
                             fes_error *err);

/**
 * fes_nmpc_predict_opts - fes_nmpc_predict with o's period, step,
 * actuation and i_ident (the bounds are not applied): by width u[] are the
 * fractions q (finite, 0 <= q < 1, played as given, not rounded to whole
 * us) and dfdu their derivatives; on a width model by current every pulse
 * has o->act.pulse_width_us. With o->angle, the knee angle [deg] (p must
 * have a joint) in force[] and d theta(t_j)/du_i [deg] in dfdu, by the
 * controller's restarted forward differences. Returns as fes_nmpc_predict.
 */
FES_API int fes_nmpc_predict_opts(const fes_params *p, const fes_nmpc_options *o,
                                  const double *u, size_t n, size_t m, double *force,
                                  double *dfdu, fes_error *err);

/* ====================================================================== */
/* The open-loop optimum                                                  */
/* ====================================================================== */

/** fes_nmpc_open_loop_result - what fes_nmpc_open_loop found. */
typedef struct fes_nmpc_open_loop_result {
    size_t n_pulses;     /* pulses k T < D */
    double mse;          /* [N^2] of the optimum on the grid 0 .. D, both ends
                            included (Eq. 10), played on fes_sim */
    double cost;         /* [N^2] J of the optimum on the prediction model */
    size_t iterations;   /* model evaluations */
    int converged;       /* the last step moved no scale more than tol_u */
} fes_nmpc_open_loop_result;

/**
 * fes_nmpc_open_loop - the best scales of every pulse k T < D (D =
 * ref->end_ms) for muscle p from rest with perfect knowledge of the model:
 * the solver of fes_nmpc_decide over the whole reference at once (all
 * pulses in one horizon, the grid 0 .. D), with o's period, bounds and
 * weights (o->horizon, o->est unused; o->max_iter is raised to at least
 * 200). The scales go to u[0 .. n_pulses-1] (cap_u of room; the needed
 * size is returned in res->n_pulses even when too small, with FES_EINVAL).
 * res->mse is the MSE of the optimum played on the library's simulator.
 * By width (o->act) u[] are the fractions q and the simulator plays the
 * widths fes_width_inverse(q) as they are (continuous widths, a lower
 * bound on what whole us reach), within the width limits.
 * At most FES_NMPC_OPEN_LOOP_MAX_PULSES pulses. Allocates its workspace.
 * Returns FES_OK, FES_MAXITER (stopped on the cap; result valid),
 * FES_EINVAL, FES_ENOMEM or FES_ERANGE.
 */
FES_API int fes_nmpc_open_loop(const fes_params *p, const fes_ref *ref,
                               const fes_nmpc_options *o, double *u, size_t cap_u,
                               fes_nmpc_open_loop_result *res, fes_error *err);

#ifdef __cplusplus
}
#endif

#endif /* FES_NMPC_H */
