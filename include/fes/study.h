/*
 * fes/study.h - beyond the paper: long sessions of a fatiguing muscle, how
 * long a stimulation strategy holds a target force, and how a controller
 * holds up when the plant is not the model it was tuned on.
 *
 * The paper's motivation is fatigue (section 1: stimulation with constant
 * parameters fatigues the muscle fast, and control should delay it), but
 * its model has none. With Ding et al.'s 2003 fatigue model (fes/model.h)
 * these questions become numbers:
 *
 *  - Sessions: play a long train (say 1 s on / 1 s off CFT30 for five
 *    minutes) and summarise it burst by burst: the peak force of each
 *    burst (the force capacity left) and the fatigue states A, tau1, Km
 *    at its start (fes_burst_run).
 *  - Holding a target: a target is held while the moving mean of the force
 *    (1 s by default) stays within a band around it (5 % by default); the
 *    time held runs from the first time the mean enters the band to the
 *    first time it leaves (fes_hold). fes_endurance_run plays a
 *    closed-loop session (fes/control.h) on a constant target and reports
 *    the time held with the current and charge it took; the open-loop
 *    strategy, a constant amplitude, is a session with zero gains
 *    (fes_strategy_constant), so every strategy runs through the same loop
 *    and is measured the same way.
 *  - Robustness: the tuned controller on plants with parameter errors (one
 *    parameter at a time and every corner), measurement noise and a delay
 *    (fes_robust_cases, fes_robust_run).
 *
 * The experiments built from these (the trains, loops, tunings and
 * strategies of `fes study`) are fes/study_protocol.h's; the subject whose
 * fatigue a fit recovers fes/subject.h's; the summaries fes/stats.h's.
 *
 * Units: time ms, force N, current mA, charge uC.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_STUDY_H
#define FES_STUDY_H

#include <stddef.h>

#include "fes/base.h"
#include "fes/control.h"
#include "fes/model.h"
#include "fes/sim.h"
#include "fes/study_protocol.h"
#include "fes/train.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ====================================================================== */
/* Holding a target force                                                 */
/* ====================================================================== */

/** Default half-width of the hold band, as a fraction of the target. */
#define FES_HOLD_BAND_DEFAULT 0.05
/** Default window of the moving mean [ms]. */
#define FES_HOLD_WINDOW_MS_DEFAULT 1000.0

/**
 * fes_hold_options - what "holds" means. Fill with fes_hold_options_init,
 * set target_n, pass to fes_hold_init (validated and copied).
 */
typedef struct fes_hold_options {
    double target_n;  /* [N] the force to hold; finite, > 0 (no default: 0) */
    double band;      /* [-] the band is target (1 - band) .. target (1 + band);
                         finite, 0 < band < 1. Default 0.05 */
    double window_ms; /* [ms] the moving mean spans the last window_ms / grid_ms
                         samples (rounded); finite, >= grid_ms. Default 1000 */
    double grid_ms;   /* [ms] spacing of the samples pushed; finite, > 0.
                         Default FES_CONTROL_GRID_MS (1) */
} fes_hold_options;

/** fes_hold_options_init - the defaults above (target 0: set it). Does not
 *  allocate. */
FES_API void fes_hold_options_init(fes_hold_options *o);

/**
 * fes_hold_window_len - the number of samples w of the moving mean:
 * window_ms / grid_ms rounded to the nearest integer (at least 1); 0 if
 * the options are not valid. The ring buffer of fes_hold_init needs w
 * doubles.
 */
FES_API size_t fes_hold_window_len(const fes_hold_options *o);

/**
 * fes_hold - the hold test on a stream of force samples, sample j at
 * t_j = j grid_ms. The moving mean at t_j (j >= w - 1) is the mean of
 * samples j - w + 1 .. j; before that there is none. Fields are read-only
 * outside fes_hold_* (use fes_hold_get).
 */
typedef struct fes_hold {
    fes_hold_options o;
    double *ring;      /* borrowed: the caller's w doubles */
    size_t w;          /* window length [samples] */
    size_t n;          /* samples pushed */
    double sum;        /* [N] sum of the samples in the window */
    double lo, hi;     /* [N] the band */
    double mean_n;     /* [N] the moving mean at the last sample (NaN before) */
    double t_enter_ms; /* [ms] NaN until the mean first enters the band */
    double t_fail_ms;  /* [ms] NaN until it first leaves it after that */
    size_t n_in_band;  /* samples with the mean in the band */
} fes_hold;

/**
 * fes_hold_init - validate o and start the test with no sample. ring (len
 * doubles, at least fes_hold_window_len(o)) is borrowed: keep it alive and
 * unused by others while pushing. Returns FES_OK or FES_EINVAL with err
 * naming the bad value. Does not allocate.
 */
FES_API int fes_hold_init(fes_hold *h, const fes_hold_options *o, double *ring, size_t len,
                          fes_error *err);

/**
 * fes_hold_push - the next force sample [N] (at t = n grid_ms). Returns the
 * moving mean [N] after it (NaN while the window is not full). O(1)
 * amortised (the window's sum is recomputed exactly once per w samples, so
 * rounding does not accumulate over hours). Does not allocate.
 */
FES_API double fes_hold_push(fes_hold *h, double force_n);

/** fes_hold_result - the outcome of a hold test. */
typedef struct fes_hold_result {
    double t_enter_ms; /* [ms] first sample with the moving mean in the band;
                          NaN if it never was */
    double t_fail_ms;  /* [ms] first sample after t_enter with the mean out of
                          the band; NaN if it never left (or never entered) */
    double held_ms;    /* [ms] t_fail - t_enter, or end - t_enter when it
                          never left; 0 if it never entered */
    int held_to_end;   /* 1 if it entered and never left: held_ms is then a
                          lower bound (the session ended first) */
    double in_band_ms; /* [ms] all the time with the mean in the band, re-entries
                          included (samples x grid) */
    double end_ms;     /* [ms] time of the last sample (NaN without any) */
    size_t n_samples;  /* samples pushed */
} fes_hold_result;

/** fes_hold_get - the outcome so far into *r. Does not allocate. */
FES_API void fes_hold_get(const fes_hold *h, fes_hold_result *r);

/* ====================================================================== */
/* Holding a target under fatigue: one strategy, one session              */
/* ====================================================================== */

/**
 * fes_study_event_fn - called with every event of a closed-loop session
 * (fes_control_next's pulses and 1 ms samples, in time order) and, for a
 * sample, the moving mean of the hold test after it (NaN for pulses and
 * while the window fills; NaN throughout where no hold test runs). Returns
 * 0, or < 0 to abort (the run then returns FES_EBADFUNC).
 */
typedef int (*fes_study_event_fn)(const fes_control_event *ev, double mean_n, void *ctx);

/** fes_endurance_result - how a strategy held a target. */
typedef struct fes_endurance_result {
    fes_hold_result hold;    /* the hold test on the true force */
    size_t n_pulses;         /* pulses up to and including t_fail (all of them if it
                                never failed): the stimulation the hold took */
    double current_mean_ma;  /* [mA] mean current of those pulses */
    double current_max_ma;   /* [mA] largest current of those pulses */
    double charge_uc;        /* [uC] total charge of those pulses (NaN without a
                                pulse width in the options) */
    double t_over_ms;        /* [ms] first pulse with a current above the options'
                                i_max_ma (the paper's unbounded loop goes there);
                                NaN if none */
    size_t n_over_held;      /* of the n_pulses, those above i_max_ma */
    size_t n_over;           /* pulses of the whole session above i_max_ma */
    fes_control_metrics session; /* the metrics of the whole session */
} fes_endurance_result;

/**
 * fes_endurance_run - hold target hold->target_n for duration_ms on plant
 * (usually one with fatigue) with the loop ctl (fes_control_options: gains,
 * limits, period, noise, pulse width): a closed-loop session on the
 * constant reference, the hold test on its true force on the 1 ms grid
 * (hold->grid_ms must be FES_CONTROL_GRID_MS), and the current and charge
 * up to the failure. fn (may be NULL) sees every event. Allocates the
 * session and the window and frees them before returning. Returns FES_OK,
 * FES_EINVAL (err names the bad value), FES_ENOMEM, FES_ERANGE (the
 * muscle's state became non-finite) or FES_EBADFUNC (fn aborted).
 */
FES_API int fes_endurance_run(const fes_params *plant, double duration_ms,
                              const fes_control_options *ctl, const fes_hold_options *hold,
                              fes_endurance_result *res, fes_study_event_fn fn, void *ctx,
                              fes_error *err);

/**
 * fes_strategy_constant - the open-loop strategy: the constant amplitude
 * that reaches target_n on the fresh muscle, as loop options. The
 * amplitude is fes_tune_baseline's: a pulse every base->period_ms from
 * rest on plant without its fatigue block, whose steady force at the pulse
 * times is target_n (the force the PID regulates), found by bisection up
 * to base->pid.alpha_max. *out is base with zero gains and alpha_min set
 * to it (the PID's output is then alpha_min at every pulse: no feedback),
 * no rate limit, no soft start; *alpha (unless NULL) receives it. Returns
 * FES_OK, or FES_EINVAL (err set: bad parameters, or a target the fresh
 * muscle does not reach below alpha_max). Does not allocate.
 */
FES_API int fes_strategy_constant(const fes_params *plant, const fes_control_options *base,
                                  double target_n, fes_control_options *out, double *alpha,
                                  fes_error *err);

/* ====================================================================== */
/* Robustness: the controller on plants that are not its model            */
/* ====================================================================== */

/** The four parameters perturbed, as indices FES_P_* (A, tau1, tau2, Km). */
#define FES_ROBUST_NPARAM 4

/** What a case changes. */
typedef enum fes_robust_kind {
    FES_ROBUST_NOMINAL = 0, /* the model itself */
    FES_ROBUST_PARAM = 1,   /* one parameter off by +-rel */
    FES_ROBUST_CORNER = 2,  /* all four off by +-rel, every sign combination */
    FES_ROBUST_NOISE = 3,   /* measurement noise */
    FES_ROBUST_DELAY = 4    /* a delay of whole pulses */
} fes_robust_kind;

/** fes_robust_kind_name - "nominal", "param", "corner", "noise", "delay";
 *  "?" for a value out of the enum. */
FES_API const char *fes_robust_kind_name(fes_robust_kind kind);

/** fes_robust_case - one plant and sensor the controller meets. */
typedef struct fes_robust_case {
    char name[48];                      /* "nominal", "A -30%", "A+ tau1- tau2+ Km-",
                                           "noise 2 N", "delay 1 pulse" */
    fes_robust_kind kind;
    double factor[FES_ROBUST_NPARAM];   /* [-] A, tau1, tau2, Km of the plant over
                                           the model's (1 = unchanged) */
    fes_params plant;                   /* the plant; R0 keeps its offset from Km */
    double noise_sd_n;                  /* [N] measurement noise (0: none) */
    size_t delay_pulses;                /* delay (0: none) */
} fes_robust_case;

/**
 * fes_robust_cases - the cases of a robustness study of model p, in this
 * order: the nominal plant; each of A, tau1, tau2, Km alone at (1 - rel)
 * and (1 + rel); the 16 corners with every one of them at (1 +- rel); the
 * nominal plant with each of the n_noise noise levels noise_n[] (> 0, N);
 * and with a delay of 1 .. max_delay pulses. R0 keeps its offset from Km
 * (R0 = Km + 1.04 stays so). Writes at most cap cases to out (may be NULL
 * with cap 0) and returns how many there are: 1 + 8 + 16 + n_noise +
 * max_delay. rel must be in (0, 1). Does not allocate.
 */
FES_API size_t fes_robust_cases(const fes_params *p, double rel, const double *noise_n,
                                size_t n_noise, size_t max_delay, fes_robust_case *out,
                                size_t cap);

/** fes_robust_result - how the controller tracked on one case. */
typedef struct fes_robust_result {
    double mse;            /* [N^2] Eq. 10 on the true force */
    double overshoot_pct;  /* [%] the largest over the reference's steps */
    double settle_ms;      /* [ms] the longest settling time over the steps; NaN
                              if some step never settles */
    size_t n_unsettled;    /* steps that never settle */
    double current_max_ma; /* [mA] */
    fes_control_metrics metrics; /* everything else */
} fes_robust_result;

/**
 * fes_robust_run - the loop ctl (its gains and limits; the case's noise
 * and delay replace ctl's) on case c's plant tracking ref, with the
 * noise seeded by ctl->noise_seed. fn (may be NULL) sees every event
 * (mean_n NaN). Allocates the session and frees it before returning.
 * Returns FES_OK, FES_EINVAL (err set), FES_ENOMEM, FES_ERANGE or
 * FES_EBADFUNC.
 */
FES_API int fes_robust_run(const fes_robust_case *c, const fes_ref *ref,
                           const fes_control_options *ctl, fes_robust_result *r,
                           fes_study_event_fn fn, void *ctx, fes_error *err);

/* ====================================================================== */
/* Long sessions, burst by burst                                          */
/* ====================================================================== */

/** fes_burst - one burst of a session: pulses closer than the gap. */
typedef struct fes_burst {
    size_t first_pulse;  /* index of its first pulse in the train */
    size_t n_pulses;
    double t_start_ms;   /* [ms] its first pulse */
    double t_end_ms;     /* [ms] the next burst's first pulse, or the session's end */
    double peak_n;       /* [N] largest force on the sample grid in [t_start, t_end)
                            (the last burst: up to and including the end) */
    double t_peak_ms;    /* [ms] where */
    double mean_n;       /* [N] mean force over those samples */
    double A;            /* [N/ms] fatigue state A at the burst's first sample (the
                            rest value without fatigue) */
    double tau1_ms;      /* [ms] tau1 there */
    double Km;           /* [-] Km there */
} fes_burst;

/**
 * fes_burst_count - the number of bursts of tr: a pulse more than
 * gap_ms after the previous one starts a new burst (the first pulse starts
 * the first). 0 for a train without pulses. Does not allocate.
 */
FES_API size_t fes_burst_count(const fes_train *tr, double gap_ms);

/** fes_burst_fn - called with every sample of a burst session; 0 to go on, < 0
 *  to abort. */
typedef int (*fes_burst_fn)(const fes_sample *s, void *ctx);

/**
 * fes_burst_run - play tr on p from rest (fes_run, step dt_max_ms, 0 for
 * the default), sampling every sample_ms up to the train's end, and fill
 * bursts[] (cap entries; fes_burst_count(tr, gap_ms) of them
 * exist) with each burst's peak and mean force and the fatigue states at
 * its start; *n_bursts receives the number filled. Samples before the first
 * pulse belong to no burst. fn (may be NULL) sees every sample. gap_ms must
 * be finite and > 0. Does not allocate. Returns FES_OK, FES_EINVAL (err
 * set), FES_ERANGE or FES_EBADFUNC (fn aborted).
 */
FES_API int fes_burst_run(const fes_params *p, const fes_train *tr, double gap_ms,
                          double dt_max_ms, double sample_ms, fes_burst *bursts, size_t cap,
                          size_t *n_bursts, fes_burst_fn fn, void *ctx, fes_error *err);

/* ====================================================================== */
/* Control by width against control by current, under fatigue            */
/* ====================================================================== */

/*
 * On a width model (Ding 2007, fes/model.h) with fatigue, the same PID loop
 * run twice: (a) actuating the current at a fixed pulse width, (b) the
 * width at a fixed current (fes/ctl.h), each tuned the same way on the
 * fresh muscle (fes_width_study_tune), each on a tracking reference and on
 * a long fatiguing hold. For each session: the tracking error, the charge
 * the pulses delivered (the commanded current x the commanded width of
 * every pulse), the time the force was held in a band around the
 * reference (fes_band_hold) and where the actuator saturated.
 */

/** Default half-width of the band of fes_band_hold, a fraction of the
 *  reference. */
#define FES_BAND_HOLD_BAND_DEFAULT 0.10
/** Default time the force must stay out of the band to end a hold [ms]. */
#define FES_BAND_HOLD_OUT_MS_DEFAULT 1000.0

/**
 * fes_band_hold - the hold test of the width study, on the true force of
 * each 1 ms sample (no moving mean). A sample at t is in the band when
 * |F(t) - F_ref(t)| <= band F_ref(t). The hold starts at the first sample
 * in the band (t_enter) and ends at the start t_fail of the first stretch
 * of consecutive samples out of the band that lasts out_ms: a sample at
 * t >= t_fail + out_ms is still out with every sample since t_fail. Shorter
 * excursions (the ripple between pulses, a transient) do not end it.
 * Fields are read-only outside fes_band_hold_* (use fes_band_hold_get).
 */
typedef struct fes_band_hold {
    double band;       /* [-] half-width, a fraction of the reference */
    double out_ms;     /* [ms] the time out of the band that ends the hold */
    double t_enter_ms; /* [ms] NaN until a sample is in the band */
    double t_fail_ms;  /* [ms] NaN until the hold ends */
    double t_out_ms;   /* [ms] start of the stretch out of the band the last
                          sample belongs to (NaN when it is in the band) */
    double t_last_ms;  /* [ms] the last sample (NaN before any) */
    size_t n;          /* samples pushed */
    size_t n_in_band;  /* of them, in the band */
    double grid_ms;    /* [ms] spacing of the samples (for in_band_ms) */
} fes_band_hold;

/**
 * fes_band_hold_init - start the test with no sample: band finite in (0, 1),
 * out_ms finite and >= 0, grid_ms (the spacing of the samples, for the time
 * in the band) finite and > 0. Returns FES_OK or FES_EINVAL (err names the
 * value). Does not allocate.
 */
FES_API int fes_band_hold_init(fes_band_hold *h, double band, double out_ms, double grid_ms,
                               fes_error *err);

/** fes_band_hold_push - the sample at t_ms [ms] (increasing): reference ref_n
 *  and force force_n [N]. Returns 1 if it is in the band, else 0. O(1);
 *  does not allocate. */
FES_API int fes_band_hold_push(fes_band_hold *h, double t_ms, double ref_n, double force_n);

/**
 * fes_band_hold_get - the outcome so far, as a fes_hold_result: t_enter,
 * t_fail (NaN if the hold never ended; a last stretch out of the band
 * shorter than out_ms does not end it), held_ms = t_fail - t_enter, or the
 * last sample's time - t_enter when it never ended (held_to_end 1: a lower
 * bound), 0 if no sample was in the band; in_band_ms = samples in the band
 * x grid_ms. Does not allocate.
 */
FES_API void fes_band_hold_get(const fes_band_hold *h, fes_hold_result *r);

/** The two ways of actuating the loop, in the order of the study's results. */
#define FES_WIDTH_STUDY_NACT 2
/** Its two sessions: the tracking reference, the fatiguing hold. */
#define FES_WIDTH_STUDY_NREF 2

/** Defaults of fes_width_study_options. */
#define FES_WIDTH_STUDY_PERIOD_MS_DEFAULT 25.0
#define FES_WIDTH_STUDY_TRACK_N_DEFAULT 100.0
#define FES_WIDTH_STUDY_TRACK_MS_DEFAULT 10000.0
#define FES_WIDTH_STUDY_HOLD_N_DEFAULT 100.0
#define FES_WIDTH_STUDY_HOLD_MS_DEFAULT 300000.0
/** The tuning's search box: this many times the SIMC PI gains of the loop. */
#define FES_WIDTH_STUDY_BOX_FACTOR 10.0

/**
 * fes_width_study_options - the comparison. Fill with
 * fes_width_study_options_init, change fields, pass to fes_width_study_run
 * (validated).
 */
typedef struct fes_width_study_options {
    double period_ms;      /* [ms] a pulse every period_ms; finite, > 0. Default 25 */
    double i_ident_ma;     /* [mA] the current alpha = 1 stands for; default 50 */
    double i_max_ma;       /* [mA] the current limit of (a); default 130 */
    double pulse_width_us; /* [us] (a): the width of every pulse; default 500 */
    double current_ma;     /* [mA] (b): the fixed current, finite, > 0 and
                              <= i_max_ma; NaN (default) for i_ident_ma */
    double width_min_us;   /* [us] (b): the width limits, 0 <= min < max; */
    double width_max_us;   /*      default 20 and 500 */
    double track_n;        /* [N] the tracking reference: track_n for track_ms */
    double track_ms;       /*      (default 100 N for 10 s); see `track` below */
    double hold_n;         /* [N] the fatiguing hold: hold_n for hold_ms */
    double hold_ms;        /*      (default 100 N for 300 s) */
    double band;           /* [-] fes_band_hold's band; default 0.10 */
    double out_ms;         /* [ms] fes_band_hold's out_ms; default 1000 */
    unsigned long seed;    /* seed of the tunings (default 1) */
    double scale;          /* in (0, 1]: the sessions' lengths (at least 2 out_ms
                              and 1 s) and the PSO budget (fes_study_scaled)
                              shortened by it; default 1 */
    size_t n_threads;      /* threads of the tunings (results do not depend on
                              it); default 1 */
} fes_width_study_options;

/** fes_width_study_options_init - the defaults above. Does not allocate. */
FES_API void fes_width_study_options_init(fes_width_study_options *o);

/**
 * fes_width_study_loop - the loop of actuation act on plant (a width model)
 * for options o: the safe defaults of fes_control_options_init (clamping
 * anti-windup, derivative on the measurement) with o's period and currents;
 * by current, every pulse o->pulse_width_us wide and alpha_max the current
 * limit (fes_ctl_alpha_max_for); by width, the fixed current and the
 * width limits, alpha_max the fraction of the largest width. Zero gains.
 * Returns FES_OK, or FES_EINVAL (err set: no width block, a bad current,
 * width or limit). Does not allocate.
 */
FES_API int fes_width_study_loop(const fes_params *plant, const fes_width_study_options *o,
                                 fes_actuate act, fes_control_options *loop, fes_error *err);

/** fes_width_session - one session of the width study. */
typedef struct fes_width_session {
    fes_control_metrics metrics; /* the whole session: mse, rmse, n_samples, ... */
    fes_hold_result hold;        /* fes_band_hold on the true force */
    size_t n_pulses;
    double charge_uc;            /* [uC] sum over the pulses of the commanded current
                                    [mA] x the commanded width [us] x 1e-3 */
    double charge_uc_per_s;      /* [uC/s] charge_uc over the session's duration */
    double charge_held_uc;       /* [uC] of the pulses before t_fail (all of them if
                                    the hold never ended) */
    double current_min_ma, current_max_ma; /* [mA] over the pulses */
    double width_min_us, width_max_us, width_mean_us; /* [us] likewise */
    size_t n_sat;                /* pulses at the actuator's upper limit: the
                                    current at i_max (by current) or the width at
                                    width_max (by width), to 1e-9 relative */
    double t_sat_first_ms;       /* [ms] the first of them; NaN if none */
    double t_sat_from_ms;        /* [ms] the first pulse of the saturated stretch
                                    that ends the session (the actuator stays at
                                    its limit from there on); NaN if the last
                                    pulse is not saturated */
} fes_width_session;

/**
 * fes_width_study_session - the loop ctl (fes_width_study_loop with gains)
 * on plant tracking ref, measured: the metrics, fes_band_hold (band,
 * out_ms) on the true force, and the charge, widths, currents and
 * saturation of the pulses delivered. fn (may be NULL) sees every event
 * (mean_n NaN). Allocates a session and frees it. Returns FES_OK,
 * FES_EINVAL (err set), FES_ENOMEM, FES_ERANGE or FES_EBADFUNC.
 */
FES_API int fes_width_study_session(const fes_params *plant, const fes_ref *ref,
                                    const fes_control_options *ctl, double band, double out_ms,
                                    fes_width_session *res, fes_study_event_fn fn, void *ctx,
                                    fes_error *err);

/**
 * fes_width_study_tune - the tuning rule of the study, the same for both
 * actuations: fes_study_tune_box (part 2's references, 80, 120 and 150 N
 * for 1 s, on fresh) in the search box Kp, Kd in [0, 10 Kc], Ki in [0, 10
 * Ki'] where Kc, Ki' are the SIMC PI gains (fes_tune_baseline) of the same
 * loop at operating force f_op_n: a box scaled to the loop's own gain, so
 * neither actuation is searched in a box too wide or too narrow for it.
 * The box goes to lb[3], ub[3] (unless NULL). Allocates and frees.
 * Returns FES_OK, FES_EINVAL (err set) or FES_ENOMEM.
 */
FES_API int fes_width_study_tune(const fes_params *fresh, const fes_control_options *loop,
                                 double f_op_n, unsigned long seed, double scale,
                                 size_t n_threads, fes_study_tuned *out, double *lb,
                                 double *ub, fes_error *err);

/** fes_width_study_result - the whole comparison; index a by
 *  fes_actuate (FES_ACTUATE_CURRENT, FES_ACTUATE_WIDTH), r by 0 (tracking)
 *  and 1 (fatiguing hold). */
typedef struct fes_width_study_result {
    fes_control_options loop[FES_WIDTH_STUDY_NACT]; /* with the tuned gains */
    fes_study_tuned tuned[FES_WIDTH_STUDY_NACT];
    double box_lb[FES_WIDTH_STUDY_NACT][3], box_ub[FES_WIDTH_STUDY_NACT][3];
    double duration_ms[FES_WIDTH_STUDY_NREF];      /* the sessions' lengths */
    fes_width_session s[FES_WIDTH_STUDY_NACT][FES_WIDTH_STUDY_NREF];
} fes_width_study_result;

/**
 * fes_width_study_run - the comparison on plant (a width model, usually
 * with fatigue): both loops tuned on plant without its fatigue
 * (fes_width_study_tune at o->hold_n), then each on the tracking
 * reference (track, or o->track_n for o->track_ms when track is NULL) and
 * on the hold of o->hold_n for o->hold_ms, both on plant (the lengths
 * scaled by o->scale). Returns FES_OK, FES_EINVAL (err set: a model
 * without width block, bad options), FES_ENOMEM or FES_ERANGE. Allocates
 * and frees.
 */
FES_API int fes_width_study_run(const fes_params *plant, const fes_width_study_options *o,
                                const fes_ref *track, fes_width_study_result *r,
                                fes_error *err);


#ifdef __cplusplus
}
#endif

#endif /* FES_STUDY_H */
