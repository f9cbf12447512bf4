/*
 * fes/limits.h - every bound fes applies to what a user gives it, written
 * once, with its unit. The library's checks, the command's option parsing
 * and the Python module read these macros and no other number, so one
 * front end cannot accept what another refuses. The older names in the
 * modules' headers (FES_TRAIN_MAX_MS, FES_PROTO_*_MAX, FES_SM_*, ...) are
 * defined from these. docs/hardening.md lists them for users.
 *
 * Three kinds of bound:
 *  - work: how much a call may compute (times, pulse and sample counts,
 *    search budgets), so that no input can run for hours or overflow;
 *  - safety: what may be commanded to a stimulator or a muscle model
 *    (currents, widths, the charge of one phase);
 *  - format: what the line protocol carries.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_LIMITS_H
#define FES_LIMITS_H

/* ---- work: times and counts ---------------------------------------- */

/** Longest train, reference, recording or simulation [ms] (27.8 hours). */
#define FES_LIMIT_TIME_MAX_MS 1e8
/** Largest |time| a recording's row may carry [ms]: ten times the above,
 *  so that a recording that starts late is still read. */
#define FES_LIMIT_RECORD_TIME_MAX_MS (10.0 * FES_LIMIT_TIME_MAX_MS)
/** Most pulses in one train or one closed-loop session. */
#define FES_LIMIT_PULSES_MAX 10000000u
/** Most samples one simulation or session yields (on its grid). */
#define FES_LIMIT_SAMPLES_MAX 50000000u
/** Longest pulse period of a closed loop [ms] (16.7 minutes): also the
 *  line protocol's PERIOD_MS bound. A longer one is not a pulse train. */
#define FES_LIMIT_PERIOD_MAX_MS 1e6

/* ---- work: searches ------------------------------------------------- */

/** Most independent runs (restarts) of a PSO search. */
#define FES_LIMIT_RUNS_MAX 100000u
/** Most particles of a swarm. */
#define FES_LIMIT_SWARM_MAX 100000u
/** Most iterations of a PSO run, and evaluations of a refinement. */
#define FES_LIMIT_ITERS_MAX 10000000u
/** Most worker threads (0: as many as the machine has). */
#define FES_LIMIT_THREADS_MAX 1024u
/** Most folds of a cross-validation. */
#define FES_LIMIT_CV_FOLDS_MAX 1024u
/** Longest horizon of the predictive controller [pulses]. */
#define FES_LIMIT_HORIZON_MAX 200u
/** Largest noise standard deviation [N] (a larger one overflows a square). */
#define FES_LIMIT_NOISE_SD_MAX 1e300

/* ---- work: option text ----------------------------------------------- */

/** Longest list option (free, fix, bounds) [bytes], and most items in it. */
#define FES_LIMIT_LIST_TEXT_MAX 1023u
#define FES_LIMIT_LIST_ITEMS_MAX 64u

/* ---- safety: currents, widths, charge -------------------------------- */

/** Default current alpha = 1 stands for, I_ident [mA] (the paper's 50 mA). */
#define FES_LIMIT_I_IDENT_DEFAULT_MA 50.0
/** Default largest current I_max [mA]: no current in use (given or
 *  defaulted, whatever the actuation) may exceed the I_max of a session. */
#define FES_LIMIT_I_MAX_DEFAULT_MA 130.0
/** Default pulse width [us] where the width is not controlled (the paper's). */
#define FES_LIMIT_WIDTH_DEFAULT_US 500.0
/** Default width range of actuation by width [us] (a RehaStim 2's range);
 *  a range may be one width (min = max), never inverted or negative. */
#define FES_LIMIT_WIDTH_MIN_DEFAULT_US 20.0
#define FES_LIMIT_WIDTH_MAX_DEFAULT_US 500.0
/** Largest charge of one phase [uC]: current x width (130 mA for 500 us).
 *  Checked on every path that commands a pulse at a fixed current. */
#define FES_LIMIT_CHARGE_MAX_UC 65.0

/* The stimulators' own range (RehaStim 2, RehaMove 3), enforced by their
 * drivers below every other check. */
/** Largest current a stimulator plays [mA]. */
#define FES_LIMIT_STIM_CURRENT_MAX_MA 130.0
/** Narrowest and widest phase a stimulator plays [us]. */
#define FES_LIMIT_STIM_WIDTH_MIN_US 20u
#define FES_LIMIT_STIM_WIDTH_MAX_US 500u

/* ---- format: the line protocol (docs/protocol.md) -------------------- */

/** Plant time on the line [ms] (11.6 days). */
#define FES_LIMIT_PROTO_T_MAX_MS 1e9
/** |force| on the line [N]. */
#define FES_LIMIT_PROTO_FORCE_MAX_N 1e6
/** Current on the line [mA]: a format bound, not a safe current (the
 *  session's I_max and the charge bound what is commanded). */
#define FES_LIMIT_PROTO_CURRENT_MAX_MA 1e4
/** Voltage on the line [V]. */
#define FES_LIMIT_PROTO_VOLTAGE_MAX_V 1e4
/** Volts per mA of an analogue stimulator [V/mA]. */
#define FES_LIMIT_PROTO_VPM_MAX 1e3
/** Plant speed factor (simulated time per wall time). */
#define FES_LIMIT_PROTO_SPEED_MAX 1e3
/** Sample rate [Hz]. */
#define FES_LIMIT_PROTO_RATE_MAX_HZ 1e6
/** Widths on the line: whole us, 0 (no pulse) or 1 to this [us]. */
#define FES_LIMIT_PROTO_WIDTH_MAX_US 10000u
/** |knee angle| on the line (the angle extension) [deg]. */
#define FES_LIMIT_PROTO_ANGLE_MAX_DEG 360.0

#endif
