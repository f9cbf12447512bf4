/*
 * fes/study_knee.h - the knee part of `fes study`: the tuned PID and the
 * NMPC holding knee extension steps while the muscle tires.
 *
 * The references are ones the muscle can hold: from the knee's rest
 * posture theta_rest (no stimulation) and the steady angle theta_reach
 * that a constant amplitude of `reach` x alpha_max (the current limit)
 * holds on the fresh muscle, a staircase of three steps at theta_rest -
 * {0.30, 0.70, 0.50} (theta_rest - theta_reach), each step_ms long,
 * repeated `cycles` times: the later cycles meet a tired muscle. The PID
 * is tuned (PSO + Nelder-Mead, fes/tune.h) on one cycle of the fresh
 * muscle; the NMPC (fes/nmpc.h, angle mode) runs with the fresh muscle as
 * its model (the fatigue unknown to it, absorbed by its disturbance
 * estimate) and with the plant's own fatigue model. A step is held when
 * every |theta_ref - theta| over its last tail_ms is within tol_deg.
 *
 * Units: angles deg, time ms, current mA.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_STUDY_KNEE_H
#define FES_STUDY_KNEE_H

#include <stddef.h>

#include "fes/base.h"
#include "fes/control.h"
#include "fes/model.h"
#include "fes/study.h"
#include "fes/study_protocol.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Steps of one cycle of the staircase. */
#define FES_KNEE_STUDY_NSTEP 3
/** The controllers compared, in the order of the results: the tuned PID,
 *  the NMPC with the fresh model, the NMPC with the plant's fatigue model. */
#define FES_KNEE_STUDY_NCTL 3
/** Most cycles of a study. */
#define FES_KNEE_STUDY_MAX_CYCLES 100

/** Where each step lies between rest (0) and the reach (1). */
FES_API extern const double fes_knee_study_depth[FES_KNEE_STUDY_NSTEP];

/** fes_knee_study_ctl_name - "pid", "nmpc_fresh_model", "nmpc_fatigue_model"
 *  for i = 0, 1, 2; NULL otherwise. */
FES_API const char *fes_knee_study_ctl_name(int i);

/**
 * fes_knee_study_options - the comparison. Fill with
 * fes_knee_study_options_init, change fields, pass to fes_knee_study_run
 * (validated).
 */
typedef struct fes_knee_study_options {
    double period_ms;      /* [ms] a pulse every period_ms; finite, > 0. Default 25 */
    double pulse_width_us; /* [us] every pulse's width (the charge); default 500 */
    double step_ms;        /* [ms] each step's length; >= 2 tail_ms. Default 3000 */
    size_t cycles;         /* staircases in a row, 1 .. FES_KNEE_STUDY_MAX_CYCLES
                              (default 4: 36 s) */
    double reach;          /* (0, 1]: the fraction of alpha_max whose steady
                              angle bounds the references (default 0.5: the
                              rest is headroom for fatigue) */
    double tail_ms;        /* [ms] the end of a step judged; default 500 */
    double tol_deg;        /* [deg] the hold band; default 3 */
    unsigned long seed;    /* the tuning's seed (default 1) */
    double scale;          /* in (0, 1]: the cycles (at least 1) and the PSO
                              budget shortened by it; default 1 */
    size_t n_threads;      /* threads of the tuning (results do not depend on
                              it); default 1 */
} fes_knee_study_options;

/** fes_knee_study_options_init - the defaults above. Does not allocate. */
FES_API void fes_knee_study_options_init(fes_knee_study_options *o);

/** fes_knee_study_session - one controller's session. */
typedef struct fes_knee_study_session {
    fes_control_metrics metrics; /* mse [deg^2], rmse [deg], iae [deg ms], currents */
    size_t n_steps;              /* cycles x FES_KNEE_STUDY_NSTEP */
    size_t n_held;               /* steps held (tail within tol_deg) */
    double tail_err_deg[FES_KNEE_STUDY_MAX_CYCLES * FES_KNEE_STUDY_NSTEP];
                                 /* [deg] each step's largest |error| over its tail */
    double mse_first_deg2;       /* [deg^2] over the first cycle */
    double mse_last_deg2;        /* [deg^2] over the last cycle */
    double current_first_ma;     /* [mA] mean current over the first cycle */
    double current_last_ma;      /* [mA] over the last cycle */
    double decide_s;             /* [s] wall time of the session */
} fes_knee_study_session;

/** fes_knee_study_result - the whole comparison. */
typedef struct fes_knee_study_result {
    double theta_rest_deg;       /* [deg] the rest posture */
    double theta_reach_deg;      /* [deg] the steady angle at reach x alpha_max */
    double alpha_max;            /* [-] the loop's limit */
    double levels_deg[FES_KNEE_STUDY_NSTEP]; /* [deg] the steps of a cycle */
    size_t cycles;               /* after scaling */
    double duration_ms;          /* [ms] the session's length */
    fes_study_tuned pid;         /* the tuned gains; mse [deg^2] on one fresh cycle
                                    (mse_table1: NaN, Table 1 being a force loop's) */
    fes_knee_study_session s[FES_KNEE_STUDY_NCTL];
} fes_knee_study_result;

/**
 * fes_knee_study_loop - the loop of the study on plant: the safe defaults
 * (fes_study_loop_safe: 130 mA, clamping anti-windup) with o's period and
 * width, angle control (the hard stop at 0 deg). Does not allocate.
 */
FES_API void fes_knee_study_loop(const fes_params *plant, const fes_knee_study_options *o,
                                 fes_control_options *loop);

/**
 * fes_knee_study_steady_deg - the knee's mean angle [deg] over the last
 * second of 4 s of pulses of constant amplitude alpha (every loop period,
 * from rest; the current alpha x i_ident, through the model's recruitment
 * curve if it has one) on p (a model with a joint). NaN if the state went
 * non-finite. Does not allocate.
 */
FES_API double fes_knee_study_steady_deg(const fes_params *p, const fes_control_options *loop,
                                         double alpha);

/**
 * fes_knee_study_event_fn - called with every event of controller ctl's
 * session (0 .. FES_KNEE_STUDY_NCTL - 1, in time order). Returns 0, or < 0
 * to abort (the run then returns FES_EBADFUNC).
 */
typedef int (*fes_knee_study_event_fn)(int ctl, const fes_control_event *ev, void *ctx);

/**
 * fes_knee_study_run - the comparison on plant (a model with a joint,
 * usually with fatigue): the references, the PID tuned on plant without
 * its fatigue, then the three sessions on plant. fn (may be NULL) sees
 * every event of every session with ctx. Allocates and
 * frees. Returns FES_OK, FES_EINVAL (err set: no joint, bad options, a
 * muscle too weak to move the knee), FES_ENOMEM, FES_ERANGE or
 * FES_EBADFUNC.
 */
FES_API int fes_knee_study_run(const fes_params *plant, const fes_knee_study_options *o,
                               fes_knee_study_result *r, fes_knee_study_event_fn fn, void *ctx,
                               fes_error *err);

#ifdef __cplusplus
}
#endif

#endif /* FES_STUDY_KNEE_H */
