/*
 * fes/estimator.h - the controller's own copy of the muscle, corrected by
 * the measured force: an extended Kalman filter on the force, an output
 * disturbance and, with a fatigue model, the fatigue states A, tau1, Km.
 *
 * The estimator plays the pulses the controller delivered on its model
 * (calcium in closed form, as fes/sim.h; the rest by RK4 on the exact C_N)
 * and, at each measurement y of the force, corrects the state
 *
 *     z = (F, A, tau1, Km, d),     y = F + d + v,   v ~ N(0, meas_sd^2)
 *
 * where d is an output disturbance (a sensor offset, or whatever the model
 * gets wrong at steady state; a random walk) and A, tau1, Km follow the
 * model's fatigue equations (Ding 2003, fes/model.h) plus a random walk, or
 * stay constant without fatigue. With a width block (Ding 2007) A is
 * a_scale, the quantity fatigue acts on: the force follows a_scale q with q
 * the width fraction A(pd)/a_scale of the last pulse, which the pulses
 * bring (fes_estimator_pulse_w), so the filter estimates a_scale. The covariance is propagated with the
 * exact tangent of the RK4 steps (the variational equations integrated by
 * the same RK4 stages). docs/nmpc.md gives the equations and the defaults.
 *
 * A fes_estimator is a value struct in caller storage: no allocation, no
 * I/O, O(1) per ms of model time.
 *
 * Units: time ms, force N, A N/ms.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_ESTIMATOR_H
#define FES_ESTIMATOR_H

#include <stddef.h>

#include "fes/base.h"
#include "fes/model.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Size of the estimated state z = (F, A, tau1, Km, d). */
#define FES_EST_DIM 5
/** Indices into z. */
enum { FES_EST_F = 0, FES_EST_A, FES_EST_TAU1, FES_EST_KM, FES_EST_D };

/**
 * fes_estimator_options - noise levels of the filter. Fill with
 * fes_estimator_options_init; fes_estimator_init validates and copies.
 */
typedef struct fes_estimator_options {
    double meas_sd_n;   /* [N] sd of the measurement noise assumed; > 0 (default 1) */
    double q_force;     /* [N^2/ms] process noise on F: model error between two
                           measurements; >= 0 (default 0.5) */
    double q_dist;      /* [N^2/ms] random walk of the output disturbance d;
                           >= 0 (default 0.05) */
    double d0_sd_n;     /* [N] initial sd of d; >= 0 (default 2) */
    int estimate_params; /* estimate A, tau1, Km: -1 (default) when the model has
                            fatigue, 0 never, 1 always (random walks on constant
                            parameters otherwise) */
    double q_param_rel; /* [1/ms] random walk of A, tau1, Km: variance per ms as a
                           fraction squared of the rest value; >= 0 (default 1e-7,
                           about 1 % in 1 s) */
    double p0_param_rel; /* [-] initial sd of A, tau1, Km as a fraction of the rest
                            value; >= 0 (default 0.05) */
    double dt_max_ms;   /* [ms] largest internal step; <= 0 selects
                           fes_sim_default_dt (default 0) */
} fes_estimator_options;

/** fes_estimator_options_init - the defaults documented above. */
FES_API void fes_estimator_options_init(fes_estimator_options *o);

/**
 * fes_estimator - one estimated muscle. Fields are read-only outside
 * fes_estimator_* (use the accessors).
 */
typedef struct fes_estimator {
    fes_params p;                  /* the model (rest values) */
    fes_estimator_options o;       /* copy of the options */
    double dt_max_ms;              /* [ms] */
    int est_params;                /* A, tau1, Km are estimated */
    double t_ms;                   /* [ms] current time */
    double E;                      /* [-] calcium drive */
    double cn;                     /* [-] C_N */
    double t_prev_ms;              /* [ms] previous pulse */
    size_t n_pulses;               /* pulses played */
    double last_R;                 /* [-] R_i of the last pulse */
    double last_scale;             /* [-] its scale */
    double wf;                     /* [-] width fraction A(pd)/a_scale of the last
                                      pulse (1 without a width block, 0 with one
                                      before the first pulse) */
    double z[FES_EST_DIM];         /* F [N], A [N/ms] (a_scale with a width
                                      block), tau1 [ms], Km [-], d [N] */
    double P[FES_EST_DIM * FES_EST_DIM]; /* covariance of z, row-major */
    double innovation_n;           /* [N] y - (F + d) at the last update */
    size_t n_updates;              /* measurements taken */
} fes_estimator;

/**
 * fes_estimator_init - validate p and o (NULL for the defaults) and set the
 * muscle at rest at t = 0 (F = 0, d = 0, the rest values). Returns FES_OK
 * or FES_EINVAL with err naming the value. Does not allocate.
 */
FES_API int fes_estimator_init(fes_estimator *e, const fes_params *p,
                               const fes_estimator_options *o, fes_error *err);

/** fes_estimator_reset - back to rest at t = 0, same model and options. */
FES_API void fes_estimator_reset(fes_estimator *e);

/**
 * fes_estimator_advance - predict from the current time to t_ms (>= it):
 * the model and the covariance. Returns FES_OK, FES_EINVAL (t_ms earlier or
 * not finite) or FES_ERANGE (a non-finite state). Does not allocate.
 */
FES_API int fes_estimator_advance(fes_estimator *e, double t_ms);

/**
 * fes_estimator_pulse - the pulse of calcium scale `scale` (>= 0, finite)
 * delivered at the current time. Returns FES_OK or FES_EINVAL (bad scale,
 * a second pulse at the same time, or a model with a width block, whose
 * pulses need their width: fes_estimator_pulse_w).
 */
FES_API int fes_estimator_pulse(fes_estimator *e, double scale);

/**
 * fes_estimator_pulse_w - fes_estimator_pulse with the pulse's phase width
 * width_us [us]: with a width block it sets the force scale a_scale q,
 * q = fes_width_fraction(width_us), until the next pulse (as fes_sim_pulse_w);
 * without one the width is ignored. Returns FES_OK or FES_EINVAL (bad
 * scale, a width model and a width that is not finite and >= 0, or a
 * second pulse at the same time).
 */
FES_API int fes_estimator_pulse_w(fes_estimator *e, double scale, double width_us);

/**
 * fes_estimator_rescale_last - the last pulse was delivered with `scale`
 * after all (a fallback or a limit changed it after fes_estimator_pulse);
 * valid until the model advances. Its width is unchanged. Returns FES_OK
 * or FES_EINVAL.
 */
FES_API int fes_estimator_rescale_last(fes_estimator *e, double scale);

/**
 * fes_estimator_rescale_last_w - fes_estimator_rescale_last with the width
 * width_us [us] the pulse went out with (with a width block: finite, >= 0;
 * ignored without one). Returns FES_OK or FES_EINVAL.
 */
FES_API int fes_estimator_rescale_last_w(fes_estimator *e, double scale, double width_us);

/**
 * fes_estimator_update - correct the state with the force measured_n [N]
 * at the current time. A NaN or infinite measurement is skipped (returns
 * FES_EINVAL, state unchanged). A, tau1 and Km are kept above 1e-3 of
 * their rest values. Does not allocate.
 */
FES_API int fes_estimator_update(fes_estimator *e, double measured_n);

/** Model force F [N] (without the disturbance). */
static inline double fes_estimator_force(const fes_estimator *e) { return e->z[FES_EST_F]; }
/** Output disturbance d [N]: the measurement is expected at F + d. */
static inline double fes_estimator_disturbance(const fes_estimator *e) { return e->z[FES_EST_D]; }
/** Estimated A [N/ms] (a_scale with a width block). */
static inline double fes_estimator_A(const fes_estimator *e) { return e->z[FES_EST_A]; }
/** Estimated tau1 [ms]. */
static inline double fes_estimator_tau1(const fes_estimator *e) { return e->z[FES_EST_TAU1]; }
/** Estimated Km [-]. */
static inline double fes_estimator_Km(const fes_estimator *e) { return e->z[FES_EST_KM]; }
/** Standard deviation of component i (FES_EST_...) of z. */
FES_API double fes_estimator_sd(const fes_estimator *e, int i);

#ifdef __cplusplus
}
#endif

#endif /* FES_ESTIMATOR_H */
