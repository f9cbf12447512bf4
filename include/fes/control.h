/*
 * fes/control.h - closed-loop control of the pulse amplitude: reference
 * force profiles, the per-pulse PID loop on a simulated muscle, and the
 * tracking metrics.
 *
 * The loop is the paper's (Ben Hmed et al., section 3.4, Eqs. 8-12, Fig. 2):
 * a pulse every T ms, at t_k = k T for every k with k T < D (D the duration
 * of the reference), and at each pulse
 *
 *     advance the muscle to t_k            (fes_sim, allocation-free)
 *     y_k     = F(t_k) [+ sensor] [+ noise] the measurement
 *     the controller step (fes_ctl_step, fes/ctl.h):
 *       a_k     = PID(F_ref(t_k), y_k)     (fes_pid, Eq. 8, once per pulse)
 *       alpha_k = a_{k-d} (0 for k < d)    an optional delay of d whole pulses
 *       current alpha_k * I_ident and calcium scale alpha_k (Eq. 11); with a
 *               recruitment curve, the current lambda^-1(alpha_k) limited
 *               to [0, I_max] and the scale lambda(current)
 *     deliver the pulse                    (fes_sim_pulse)
 *
 * while the metrics are taken on the true force on the 1 ms grid
 * t_j = j ms, j = 0 .. floor(D), both ends included (Eq. 10).
 *
 * Everything piecewise is right-continuous (docs/control.md): at a step
 * instant the new reference holds, and a grid sample at a pulse instant
 * shows that pulse's alpha, current and stimulus.
 *
 * Output is streamed: fes_control_next yields the pulses and the grid
 * samples one event at a time, in time order (at equal times the pulse
 * first), so a session of any length needs no output storage and the CLI
 * writes both CSVs as it goes. The metrics accumulate on the way and are
 * read at the end (fes_control_get_metrics, fes_control_get_step).
 *
 * Life cycle: fes_control_alloc -> fes_control_set (validates, sizes the
 * workspace: the only call that allocates) -> fes_control_start ->
 * fes_control_next until it returns FES_OK (or fes_control_run) ->
 * fes_control_get_metrics -> fes_control_free. fes_control_set_gains and a
 * new start replay the same session with other gains, allocation-free
 * (the tuning hot path).
 *
 * Units: time ms, force N, current mA, voltage V, charge uC; alpha and the
 * gains as in fes/pid.h.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CONTROL_H
#define FES_CONTROL_H

#include "fes/limits.h"
#include <stddef.h>
#include <stdint.h>

#include "fes/base.h"
#include "fes/ctl.h"
#include "fes/model.h"
#include "fes/pid.h"
#include "fes/ref.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Spacing of the grid the metrics and the sample events use [ms]. */
#define FES_CONTROL_GRID_MS 1.0
/** The end of a step whose largest error fes_control_step reports [ms]. */
#define FES_CONTROL_TAIL_MS 500.0

/* ====================================================================== */
/* The closed loop                                                        */
/* ====================================================================== */

/** Default identification amplitude I_ident [mA] (alpha = 1; the paper's 50 mA). */
#define FES_CONTROL_I_IDENT_DEFAULT_MA FES_LIMIT_I_IDENT_DEFAULT_MA
/** Default largest current I_max [mA] (docs/control.md). */
#define FES_CONTROL_I_MAX_DEFAULT_MA FES_LIMIT_I_MAX_DEFAULT_MA

/** fes_control_law_kind - which controller decides each pulse. */
typedef enum fes_control_law_kind {
    FES_CONTROL_LAW_PID = 0, /* the PID of fes/pid.h (default) */
    FES_CONTROL_LAW_NMPC = 1 /* the predictive controller of fes/nmpc.h */
} fes_control_law_kind;

/**
 * fes_control_sensor_fn - an optional force sensor between the muscle and
 * the controller: writes the measurement of the true force force_n [N] at
 * pulse k (time t_ms) to *measured_n. Returns 0, or < 0 to abort the run
 * (fes_control_next then returns FES_EBADFUNC). A NaN or infinite
 * measurement is not an abort: it is what a broken sensor gives, and the
 * controller's fault latch turns stimulation off (see fes_control_pulse).
 */
typedef int (*fes_control_sensor_fn)(size_t k, double t_ms, double force_n, void *ctx,
                                     double *measured_n);

/**
 * fes_control_options - the session but the muscle and the reference. Fill
 * with fes_control_options_init, change fields, pass to fes_control_set,
 * which validates and copies the whole struct.
 */
typedef struct fes_control_options {
    double period_ms;          /* [ms] T, pulse k at k T; finite, > 0. Default 20
                                  (the paper's CFT20). */
    fes_pid_gains gains;       /* default Table 1 (fes_pid_gains_table1) */
    fes_pid_options pid;       /* limits and variants; default fes_pid_options_init
                                  (safe: alpha in [0, 2.6], clamp, derivative on
                                  the measurement) */
    double i_ident_ma;         /* [mA] the current alpha = 1 stands for (no
                                  recruitment curve); finite, > 0. Default 50. */
    double i_max_ma;           /* [mA] with a recruitment curve, the current is
                                  limited to [0, i_max]; finite, > 0. Default 130.
                                  Without one, the limit is pid.alpha_max alone
                                  (set it to i_max / i_ident: see
                                  fes_ctl_alpha_max_for). */
    double noise_sd_n;         /* [N] sd of white Gaussian noise added to each
                                  measurement; finite, >= 0. Default 0. */
    uint64_t noise_seed;       /* seed of that noise (fes_noise). Default 1. */
    size_t delay_pulses;       /* d: the alpha computed at pulse k is delivered at
                                  pulse k + d; the first d pulses get 0. At most
                                  the number of pulses. Default 0. */
    double volts_per_ma;       /* [V/mA] analogue control voltage = current x this,
                                  for a DS8R-style stimulator; NaN (the default)
                                  for none: there is no safe guess. Else finite,
                                  > 0. */
    double pulse_width_us;     /* [us] the width of every pulse whose current the
                                  controller sets: a width model plays it, the
                                  charge per pulse (current x width) uses it. NaN
                                  (default) for none (a width model then needs
                                  actuation by width). Else finite, > 0. */
    fes_ctl_actuation actuation; /* what the controller sets: the current (default)
                                    or, for a width model, the width at a fixed
                                    current (fes/ctl.h; its pulse_width_us is this
                                    struct's, set by fes_control_set). With width,
                                    set pid.alpha_max to fes_width_fraction of the
                                    largest width. PID only. */
    double dt_max_ms;          /* [ms] largest internal step of the muscle model;
                                  <= 0 selects fes_sim_default_dt. Default 0. */
    fes_control_sensor_fn sensor; /* NULL (default): the measurement is the true
                                     force (plus noise) */
    void *sensor_ctx;          /* borrowed: kept until fes_control_free or set */
    fes_control_law_kind controller; /* FES_CONTROL_LAW_PID (default) or
                                        FES_CONTROL_LAW_NMPC (fes/nmpc.h: the muscle
                                        model p, alpha in [pid.alpha_min,
                                        pid.alpha_max], its filter expecting at
                                        least noise_sd_n, `gains` unused) */
    size_t horizon;            /* [pulses] the NMPC's horizon, 1 .. 200. Default 10 */
    double w_rate;             /* [N^2] the NMPC's rate weight (fes_nmpc_options);
                                  finite, >= 0. Default FES_NMPC_W_RATE_DEFAULT */
    double w_effort;           /* [N^2] its effort weight; finite, >= 0. Default
                                  FES_NMPC_W_EFFORT_DEFAULT */
    int has_plant;             /* nonzero: the muscle simulated is `plant`, not the
                                  controller's model p (default 0) */
    fes_params plant;          /* with has_plant: the simulated muscle (validated) */
    double settle_band_pct;    /* [%] the settling band of the steps' settle_ms, in %
                                  of the step size; finite, > 0, <= 100. Default
                                  FES_CONTROL_SETTLE_BAND_DEFAULT_PCT */
    int angle;                 /* nonzero: control the knee angle (the model, and
                                  the plant, need a joint; the PID or the NMPC,
                                  fes/nmpc.h's angle mode): the
                                  reference is in degrees, the PID runs on
                                  y = -theta against -theta_ref (more current
                                  extends), the metrics and the steps are in
                                  degrees (docs/knee.md). Default 0. */
    double angle_min_deg;      /* [deg] with angle: a fresh angle below it gives
                                  zero current (a hard stop); finite. Default 0 */
} fes_control_options;

/** The default settling band [%] of the step size. */
#define FES_CONTROL_SETTLE_BAND_DEFAULT_PCT 2.0

/**
 * fes_control_options_init - the defaults documented in
 * fes_control_options. Does not allocate.
 */
FES_API void fes_control_options_init(fes_control_options *o);

/**
 * fes_control_nmpc_options - the NMPC options (fes/nmpc.h) that
 * fes_control_set gives its predictive controller for session options o:
 * the period, horizon, weights, bounds [pid.alpha_min, pid.alpha_max],
 * step, delay, the actuation (o->actuation with o->pulse_width_us) and
 * i_ident, and a filter expecting at least the noise sd. So another
 * loop (the real-time session) runs the same controller. Pure; not
 * validated (fes_nmpc_set does).
 */
struct fes_nmpc_options;
FES_API void fes_control_nmpc_options(const fes_control_options *o,
                                      struct fes_nmpc_options *no);
/**
 * fes_control_nmpc_defaults - the NMPC's default horizon [pulses] and rate
 * weight for session options o (its angle and period): for the force
 * FES_NMPC_HORIZON_DEFAULT and FES_NMPC_W_RATE_DEFAULT [N^2]; for the
 * angle fes_nmpc_angle_horizon(period) and FES_NMPC_ANGLE_W_RATE_DEFAULT
 * [deg^2]. A front end sets o->angle and o->period_ms, then fills with
 * these what its user did not give. Pure.
 */
FES_API void fes_control_nmpc_defaults(const fes_control_options *o, size_t *horizon,
                                       double *w_rate);

/** fes_control - one closed-loop session (opaque). */
typedef struct fes_control fes_control;

/** fes_control_alloc - an empty session; NULL if out of memory. The caller
 *  owns it: release it with fes_control_free. */
FES_API fes_control *fes_control_alloc(void);

/** fes_control_free - release a session. NULL is a no-op. */
FES_API void fes_control_free(fes_control *c);

/**
 * fes_control_set - define a session: muscle p, reference ref and options
 * o (NULL for the defaults). p, ref and o are copied (the sensor context
 * stays borrowed). Validates everything: the parameters and step
 * (fes_sim_init), the gains and PID options (fes_pid_init), every field of
 * o, a reference with a positive duration, at most FES_TRAIN_MAX_PULSES
 * pulses and FES_RUN_MAX_SAMPLES grid samples. Then sizes the workspace
 * (the reference, the delay line, the pre-drawn measurement noise, the
 * per-step metrics) and starts the session (fes_control_start).
 *
 * Returns FES_OK; FES_EINVAL with err naming the bad value (the session is
 * then empty: start and next return FES_ESTATE); or FES_ENOMEM. This is the
 * only call that allocates.
 */
FES_API int fes_control_set(fes_control *c, const fes_params *p, const fes_ref *ref,
                            const fes_control_options *o, fes_error *err);

/**
 * fes_control_set_gains - replace the gains (same PID options) and start
 * the session again. Returns FES_OK, FES_EINVAL (a gain negative or not
 * finite; err set; the gains are kept) or FES_ESTATE (no successful set).
 * Does not allocate.
 */
FES_API int fes_control_set_gains(fes_control *c, const fes_pid_gains *g, fes_error *err);

/**
 * fes_control_start - back to t = 0: muscle at rest, controller reset, delay
 * line empty, the same noise sequence, metrics cleared. Returns FES_OK or
 * FES_ESTATE (no successful set). Does not allocate.
 */
FES_API int fes_control_start(fes_control *c);

/** fes_control_pulse - what happened at one pulse. */
typedef struct fes_control_pulse {
    size_t k;          /* pulse index, from 0 */
    double t_ms;       /* [ms] k T */
    double ref_n;      /* [N] F_ref(t_k) */
    double force_n;    /* [N] the true force at t_k */
    double measured_n; /* [N] what the controller received (sensor, noise) */
    double error_n;    /* [N] ref_n - measured_n, the PID's e(k) */
    double alpha_cmd;  /* [-] the PID's output at this pulse */
    double alpha;      /* [-] the amplitude delivered: alpha_cmd of pulse
                          k - d (0 for k < d); 0 from a fault on */
    double current_ma; /* [mA] alpha I_ident, or lambda^-1(alpha) limited to
                          [0, I_max] with a recruitment curve (0 for alpha 0) */
    double scale;      /* [-] the calcium scale the muscle received: alpha, or
                          lambda(current_ma) */
    double width_us;   /* [us] the pulse's width (by width: within its limits;
                          by current: pulse_width_us, NaN without) */
    double voltage_v;  /* [V] current x volts_per_ma; NaN without it */
    double charge_uc;  /* [uC] current x pulse width; NaN without it */
    double decision_us; /* [us] wall time the controller step took at this
                           pulse (for the decision_us figures; measured for
                           fes_control_next with an event only) */
    double theta_deg;  /* [deg] the knee's angle at t_k (0 without a joint) */
    int faulted;       /* nonzero from the pulse whose measurement (or
                          arithmetic) tripped the controller's fault latch */
} fes_control_pulse;

/** fes_control_sample - one row of the 1 ms grid. */
typedef struct fes_control_sample {
    double t_ms;       /* [ms] j x FES_CONTROL_GRID_MS */
    double ref_n;      /* [N] F_ref(t) */
    double force_n;    /* [N] true force */
    double alpha;      /* [-] held from the last pulse at or before t */
    double current_ma; /* [mA] held likewise */
    double stim;       /* [1/ms] u*(t) of Eq. 11 (fes_sim_stim) */
    double theta_deg;  /* [deg] the knee's angle (0 without a joint) */
    double omega_deg_s; /* [deg/s] its rate */
} fes_control_sample;

/** What an event holds. */
typedef enum fes_control_event_kind {
    FES_CONTROL_EVENT_PULSE = 1, /* `pulse` is filled */
    FES_CONTROL_EVENT_SAMPLE = 2 /* `sample` is filled */
} fes_control_event_kind;

/** fes_control_event - one step of the stream: a pulse or a grid sample. */
typedef struct fes_control_event {
    fes_control_event_kind kind;
    fes_control_pulse pulse;   /* valid when kind is FES_CONTROL_EVENT_PULSE */
    fes_control_sample sample; /* valid when kind is FES_CONTROL_EVENT_SAMPLE */
} fes_control_event;

/**
 * fes_control_next - produce the next event into *ev (may be NULL when only
 * the metrics matter). Pulses and samples come in time order, the pulse
 * first at equal times. Returns FES_CONTINUE with *ev filled; FES_OK when
 * the session is over (every sample up to and including D produced; *ev
 * untouched; the metrics are final); FES_ERANGE if the muscle's state
 * became non-finite; FES_EBADFUNC if the sensor aborted; FES_ESTATE before
 * a successful set. An error ends the session until the next start.
 * Does not allocate.
 */
FES_API int fes_control_next(fes_control *c, fes_control_event *ev);

/**
 * fes_control_run - start, then play the whole session without reporting
 * events; returns what the last fes_control_next returned (FES_OK on
 * success). Does not allocate.
 */
FES_API int fes_control_run(fes_control *c);

/**
 * fes_control_metrics - the tracking and effort figures of a session. The
 * tracking error is e = F_ref - F on the TRUE force (not the noisy
 * measurement), on the grid t_j = j ms from 0 to D both included.
 */
typedef struct fes_control_metrics {
    size_t n_samples;        /* grid samples: floor(D) + 1 */
    size_t n_pulses;         /* pulses delivered (count of k with k T < D) */
    double duration_ms;      /* [ms] D */
    double mse;              /* [N^2] mean of e^2 over the grid (Eq. 10) */
    double rmse;             /* [N] sqrt(mse) */
    double iae;              /* [N ms] integral of |e| dt, trapezoidal rule on
                                the grid (a step at t = 0 counts from F_ref(0)) */
    double alpha_min;        /* [-] smallest delivered alpha */
    double alpha_max;        /* [-] largest delivered alpha */
    double alpha_mean;       /* [-] mean delivered alpha */
    double alpha2_mean;      /* [-] mean of alpha^2 (the effort of fes_tune) */
    double dalpha2_mean;     /* [-] mean of (alpha_k - alpha_{k-1})^2, alpha_{-1} = 0 */
    double current_min_ma;   /* [mA] over the pulses */
    double current_max_ma;   /* [mA] */
    double current_mean_ma;  /* [mA] */
    double voltage_max_v;    /* [V] largest control voltage; NaN without volts_per_ma */
    double charge_mean_uc;   /* [uC] mean charge per pulse; NaN without a pulse width */
    double charge_max_uc;    /* [uC] largest charge of one pulse; NaN likewise */
    double charge_total_uc;  /* [uC] total charge delivered; NaN likewise */
    fes_pid_fault fault;     /* FES_PID_FAULT_NONE, or why stimulation stopped */
    size_t fault_pulse;      /* pulse index of the fault (valid when fault != 0) */
    double fault_t_ms;       /* [ms] its time (NaN without a fault) */
} fes_control_metrics;

/**
 * fes_control_get_metrics - copy the metrics of the session so far into *m
 * (final once fes_control_next returned FES_OK). Does not allocate.
 * Returns FES_OK or FES_ESTATE (no successful set).
 */
FES_API int fes_control_get_metrics(const fes_control *c, fes_control_metrics *m);

/**
 * fes_control_step - the response to one constant piece of the reference:
 * a maximal interval [t_ms, end_ms) of positive length on which F_ref is
 * constant (adjacent pieces of equal value are one piece; a ramp belongs to
 * no piece). Its grid samples are those in [t_ms, end_ms), and the last
 * piece also has the sample at D.
 *
 *  - step_n = ref_n - F_ref(t_ms-), the step size, where F_ref(0-) is 0
 *    (the muscle starts at rest).
 *  - overshoot_pct: the largest excursion of the force beyond ref_n in the
 *    direction of the step, over the piece's samples, in % of |step_n|
 *    (0 if it never passes ref_n); NaN for step_n = 0.
 *  - settle_ms: the band is b % OF THE STEP SIZE (b the options'
 *    settle_band_pct, default 2), |F - ref_n| <= b/100 |step_n| (b/100
 *    ref_n when step_n = 0). settle_ms is the time from
 *    t_ms to the first sample from which every later sample of the piece
 *    is in the band; NaN if the last sample of the piece is out of it
 *    ("never settles").
 *  - mse: the mean of e^2 over the piece's samples.
 *  - max_abs_err_tail: how well the piece is held at its end, the largest
 *    |e| over its samples in its last FES_CONTROL_TAIL_MS.
 */
typedef struct fes_control_step {
    double t_ms;          /* [ms] start of the piece */
    double end_ms;        /* [ms] its end */
    double ref_n;         /* [N] its value */
    double step_n;        /* [N] step size */
    double overshoot_pct; /* [%] of |step_n|; NaN for a zero step */
    double settle_ms;     /* [ms] from t_ms; NaN if it never settles */
    double mse;           /* [N^2] over the piece */
    size_t n_samples;     /* grid samples of the piece */
    double max_abs_err_tail; /* [N] the largest |e| over the piece's last
                                FES_CONTROL_TAIL_MS (its samples t >= end_ms
                                - 500; all of them in a shorter piece); NaN
                                without samples */
} fes_control_step;

/** fes_control_n_steps - the number of constant pieces of the reference. */
FES_API size_t fes_control_n_steps(const fes_control *c);

/**
 * fes_control_get_step - copy piece i's figures (0 <= i < n_steps) into *s;
 * final once the session is over. Returns FES_OK, FES_EINVAL (i out of
 * range) or FES_ESTATE. Does not allocate.
 */
FES_API int fes_control_get_step(const fes_control *c, size_t i, fes_control_step *s);

/** fes_control_n_pulses - pulses of the session (k T < D). 0 before set. */
FES_API size_t fes_control_n_pulses(const fes_control *c);

/** fes_control_n_samples - grid samples of the session. 0 before set. */
FES_API size_t fes_control_n_samples(const fes_control *c);

/** fes_control_get_pid - the session's controller, read-only (for
 *  logging: integral, fault). NULL before a successful set. */
FES_API const fes_pid *fes_control_get_pid(const fes_control *c);

/** fes_control_get_ctl - the session's controller step (fes/ctl.h),
 *  read-only: its fault latch. NULL before a successful set. */
FES_API const fes_ctl *fes_control_get_ctl(const fes_control *c);

#ifdef __cplusplus
}
#endif

#endif /* FES_CONTROL_H */
