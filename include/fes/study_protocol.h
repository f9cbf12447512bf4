/*
 * fes/study_protocol.h - the experiments of `fes study`, as library code
 * so that the command, the benchmarks and the tests run the same ones: the
 * 1 s on / 1 s off CFT30 train of the long sessions and of the fatigue
 * recordings, the two loops (the safe defaults and the paper's literal
 * one), the tuning of a loop on the fresh muscle, the five strategies that
 * hold a target under fatigue, and the staircase of the robustness study.
 * The measurements themselves are fes/study.h's; the synthetic subject is
 * fes/subject.h's; the summaries fes/stats.h's.
 *
 * Units: time ms, force N, current mA, pulse width us.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_STUDY_PROTOCOL_H
#define FES_STUDY_PROTOCOL_H

#include <stddef.h>

#include "fes/base.h"
#include "fes/control.h"
#include "fes/model.h"
#include "fes/pid.h"
#include "fes/ref.h"
#include "fes/train.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- the on/off train ---- */

/** Pulses of one burst of the on/off train: CFT30 over 1 s (t = 0 .. 990 ms). */
#define FES_ON_OFF_PULSES 34
/** [ms] interval of the pulses of a burst. */
#define FES_ON_OFF_INTERVAL_MS 30.0
/** [ms] one burst and its rest: 1 s on, 1 s off. */
#define FES_ON_OFF_CYCLE_MS 2000.0
/** [ms] a pulse this long after the previous one starts a new burst
 *  (fes_burst_count, fes_burst_run). */
#define FES_ON_OFF_GAP_MS 100.0
/** Bursts of the long session (5 minutes) and of the fatigue recording (3). */
#define FES_STUDY_SESSION_BURSTS 150
#define FES_STUDY_IDENT_BURSTS 90

/**
 * fes_protocol_on_off - replace tr with n bursts of CFT30 at amplitude
 * alpha, burst i starting at i * 2000 ms, and the end at n * 2000 ms.
 * Returns FES_OK, or the error of fes_train_add_pulse (err set: a bad
 * alpha, no memory). Allocates the train's storage.
 */
FES_API int fes_protocol_on_off(fes_train *tr, size_t n, double alpha, fes_error *err);

/**
 * fes_study_scaled - n scaled by scale (in (0, 1]) and rounded, at least
 * least: how a shortened study shortens every session and budget. Does not
 * allocate.
 */
FES_API size_t fes_study_scaled(size_t n, double scale, size_t least);

/* ---- the loops ---- */

/**
 * fes_study_loop_safe - the safe defaults of fes_control_options_init
 * (130 mA, clamping anti-windup, derivative on the measurement) with a
 * pulse every period_ms, pulses of pulse_width_us (for the charge), and
 * alpha_max the current limit on plant. Does not allocate.
 */
FES_API void fes_study_loop_safe(const fes_params *plant, double period_ms,
                                 double pulse_width_us, fes_control_options *o);

/**
 * fes_study_loop_paper - the safe loop above with the paper's literal PID
 * (fes_pid_options_paper: unbounded, no anti-windup, derivative on the
 * error). Does not allocate.
 */
FES_API void fes_study_loop_paper(const fes_params *plant, double period_ms,
                                  double pulse_width_us, fes_control_options *o);

/* ---- tuning on the fresh muscle ---- */

/** The tuning's references: holds of 80, 120 and 150 N for 1 s each. */
#define FES_STUDY_TUNE_NREF 3
FES_API extern const double fes_study_tune_levels_n[FES_STUDY_TUNE_NREF];
#define FES_STUDY_TUNE_HOLD_MS 1000.0

/** fes_study_tuned - a loop's tuned gains and how they score. */
typedef struct fes_study_tuned {
    fes_pid_gains gains;  /* the PSO's best */
    double mse;           /* [N^2] their mean MSE over the references */
    double mse_table1;    /* [N^2] Table 1's gains in the same loop */
    size_t evals;         /* cost evaluations */
} fes_study_tuned;

/**
 * fes_study_tune - tune loop's gains on fresh (a plant without fatigue) over
 * the references above with fes_tune's defaults, seed seed, the PSO budget
 * scaled by scale (fes_study_scaled, at least 5 iterations), n_threads
 * threads (results do not depend on it), and score Table 1's gains in the
 * same loop. Allocates the problem and frees it before returning. Returns
 * FES_OK, FES_EINVAL (err names the bad value) or FES_ENOMEM.
 */
FES_API int fes_study_tune(const fes_params *fresh, const fes_control_options *loop,
                           unsigned long seed, double scale, size_t n_threads,
                           fes_study_tuned *out, fes_error *err);

/**
 * fes_study_tune_box - fes_study_tune in the search box lb[3], ub[3] (Kp,
 * Ki, Kd; NULL for fes_tune's default box). Same returns.
 */
FES_API int fes_study_tune_box(const fes_params *fresh, const fes_control_options *loop,
                               const double *lb, const double *ub, unsigned long seed,
                               double scale, size_t n_threads, fes_study_tuned *out,
                               fes_error *err);

/* ---- the strategies that hold a target ---- */

#define FES_STUDY_N_STRATEGIES 5

/** fes_study_strategy - one way of holding a target. */
typedef struct fes_study_strategy {
    const char *key;          /* "constant", "paper_table1", "pso_paper", "table1_safe",
                                 "pso_safe" */
    const char *label;        /* a phrase for tables and figures */
    fes_control_options ctl;  /* the loop (zero gains for the open loop) */
    double alpha;             /* the constant amplitude; NaN for the PIDs */
} fes_study_strategy;

/**
 * fes_study_strategies - the five strategies, in this order: the constant
 * amplitude that reaches target_n on the fresh muscle (fes_strategy_constant
 * on the safe loop), Table 1's gains in the paper's loop, paper_gains (tuned
 * in the paper's loop) there, Table 1's gains in the safe loop, and
 * safe_gains (tuned in the safe loop) there. Returns FES_OK, or FES_EINVAL
 * (err set: a target the fresh muscle does not reach). Does not allocate.
 */
FES_API int fes_study_strategies(const fes_params *plant, const fes_control_options *safe,
                                 const fes_control_options *paper, double target_n,
                                 const fes_pid_gains *paper_gains,
                                 const fes_pid_gains *safe_gains,
                                 fes_study_strategy out[FES_STUDY_N_STRATEGIES],
                                 fes_error *err);

/**
 * fes_study_endurance_ms - the length of each endurance session [ms]:
 * duration_ms, but at least two windows of the hold test (window_ms), so
 * that a hold can be entered and lost.
 */
FES_API double fes_study_endurance_ms(double duration_ms, double window_ms);

/* ---- robustness ---- */

/** The robustness study's reference: the paper's staircase (Fig. 6). */
#define FES_STUDY_ROBUST_REF "80@1000,130@1000,180@1000"

/* ---- the NMPC against the PSO-tuned PID ---- */

/** The references of the comparison: the paper's staircase (80/130/180 N,
 *  1 s each), a sine 100 +- 40 N at 1 Hz for 3 s, and a ramp 0-120 N in
 *  1 s held for 2 s. */
#define FES_STUDY_NMPC_NREF 3

/** fes_study_nmpc_ref_name - "staircase", "sine", "ramp" (i = 0, 1, 2);
 *  "?" otherwise. */
FES_API const char *fes_study_nmpc_ref_name(int i);

/**
 * fes_study_nmpc_ref - reference i of the comparison into ref (cleared
 * first). Returns FES_OK, FES_EINVAL (i out of range) or FES_ENOMEM.
 * Allocates the reference's storage.
 */
FES_API int fes_study_nmpc_ref(fes_ref *ref, int i, fes_error *err);

/** The conditions of the comparison on the fresh muscle: nominal; A, tau1
 *  and Km off together both ways; sensor noise; a delay. */
#define FES_STUDY_NMPC_NCOND 5

/**
 * fes_study_nmpc_condition - condition c (0 to FES_STUDY_NMPC_NCOND - 1) of
 * the comparison: 0 the model right; 1 the plant with A and Km up by
 * error_pct % and tau1 down by as much, 2 the other way (R0 keeps its offset
 * from Km: the directions of docs/nmpc.md); 3 sensor noise, the last of the
 * n_noise levels noise_n[] [N] (2 N without any); 4 a delay of
 * delay_pulses pulses (1 if 0). The plant (from fresh) into *plant, the
 * loop's noise or delay into *o (the rest untouched), and the condition's
 * name ("nominal", "A+ tau1- Km+ 30 %", "noise 2 N", "delay 1 pulse") into
 * name (cap bytes). Returns FES_OK, or FES_EINVAL for c out of range (err
 * set). Does not allocate.
 */
FES_API int fes_study_nmpc_condition(const fes_params *fresh, int c, double error_pct,
                                     const double *noise_n, size_t n_noise, size_t delay_pulses,
                                     fes_params *plant, fes_control_options *o, char *name,
                                     size_t cap, fes_error *err);

/**
 * fes_study_nmpc_pair - the same closed loop (loop: period, limits,
 * noise, delay, gains) on reference ref run twice on plant, by the PID of
 * loop->gains and by the NMPC (fes/nmpc.h, default horizon and weights)
 * whose model is `model`: the MSE [N^2] of each into mse[0] (PID) and
 * mse[1] (NMPC). loop->controller and its plant are replaced. Allocates a
 * session and frees it. Returns FES_OK, FES_EINVAL (err set), FES_ENOMEM
 * or FES_ERANGE.
 */
FES_API int fes_study_nmpc_pair(const fes_params *model, const fes_params *plant,
                                const fes_ref *ref, const fes_control_options *loop,
                                double mse[2], fes_error *err);

#ifdef __cplusplus
}
#endif

#endif /* FES_STUDY_PROTOCOL_H */
