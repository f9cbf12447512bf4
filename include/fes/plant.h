/*
 * fes/plant.h - the device side of a real-time session: a muscle model
 * that receives pulses and yields force samples at times, as a state
 * machine that does no I/O. `fes plant` drives it over a socket
 * (docs/protocol.md) or with a simulated stimulator's pulses; a test
 * drives it on a fake clock. fes/session.h is the controller's side.
 *
 * The opening: fes_plant_configure checks the controller's config against
 * the device (speed, current limit, widths, charge per phase, the angle)
 * and fills the ready answer;
 * fes_plant_check_ready is the controller's check of that answer. Both
 * sides' rules of the opening live here.
 *
 * The session runs in ticks j = 0, 1, 2, ... at plant time t_j = j / rate:
 *
 *   fes_plant_begin_tick  t_j (the session ends when t_j passes the
 *                         protocol's last time)
 *   (the transport waits until t_j on its clock, then feeds)
 *   fes_plant_on_msg      every message the controller sent by then (a pulse
 *                         command is checked and queued for its stated
 *                         time, a zero command cancels what is queued, a
 *                         stop or an error ends the session)
 *   fes_plant_on_fired    every pulse a simulated stimulator fired
 *   fes_plant_end_tick    the pulses due fire, the model runs to t_j and
 *                         sample j is acquired (noise, loss) behind the
 *                         sensor delay
 *   fes_plant_next_force  the samples whose delay is over, to send (then
 *                         fes_plant_force_sent for each one that went):
 *                         force lines and, in a session that asked for
 *                         the angle, an angle line after each
 *
 * Pulse commands: one that arrives after the plant has passed its time is
 * late: fired at once if at most late_max_ms late, else dropped; two pulses
 * never share an instant; duplicates and older numbers are ignored and
 * counted; a current above either side's limit, a voltage that does not
 * match the current, or a width outside both sides' limits (or a width
 * where the config named none) is a protocol error that ends the session
 * (the charge per phase of any pulse within both limits was bounded at the
 * configuration).
 * Every command received, and what became of it, goes to the pulse log
 * (fes_plant_set_log).
 *
 * The model is fes_sim stopped at every 1 ms grid point of fes control and
 * at every pulse and sample time: with every command on time (and a sample
 * period dividing the grid) the plant computes exactly what the offline
 * closed loop computes.
 *
 * The angle (docs/protocol.md section 3b): a config that asks for it
 * needs a model with a joint; the ready then says so, and every sample j
 * yields an angle line too (the knee's angle at t_j, its own number j,
 * behind the same sensor delay; never lost, no noise: --noise and --loss
 * are the force sensor's). A session that did not ask sees nothing of it.
 *
 * Units: plant time ms, force N, current mA, voltage V, width us, angle deg.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_PLANT_H
#define FES_PLANT_H

#include <stddef.h>
#include <stdint.h>

#include "fes/base.h"
#include "fes/model.h"
#include "fes/proto.h"
#include "fes/sim.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Pulse commands that may wait for their time at once. */
#define FES_PLANT_PENDING_MAX 16

/**
 * fes_plant_options - the device. Fill with fes_plant_options_init, change
 * what differs, pass to fes_plant_set (which checks and copies it).
 */
typedef struct fes_plant_options {
    double dt_ms;          /* [ms] the model's largest step; <= 0: fes_sim_default_dt */
    double rate_hz;        /* [Hz] force samples per second of plant time; > 0, at
                              most the protocol's 1e6 (default 1000) */
    double speed;          /* plant ms per clock ms (the config must say the same;
                              default 1) */
    double i_ident_ma;     /* [mA] the current of alpha = 1 for a model without
                              recruitment; > 0 (default 50) */
    double i_max_ma;       /* [mA] the device's own limit; > 0, at most the
                              protocol's 1e4 (default 130) */
    double pulse_width_us; /* [us] the width of a pulse that comes without one;
                              >= 0 (default 500) */
    double width_min_us;   /* [us] the device's own width limits: whole us, */
    double width_max_us;   /* 1 to 1e4, min <= max (default 20 and 500) */
    double charge_max_uc;  /* [uC] the device's charge per phase: a config whose
                              largest pulse (its current limit for the largest
                              width played) exceeds it is refused; > 0
                              (default 65) */
    double noise_sd_n;     /* [N] white Gaussian noise on each sample; >= 0 */
    uint64_t seed;         /* of the noise and the losses (default 1) */
    double delay_ms;       /* [ms] sensor delay: acquired at t, sent at t + delay
                              (rounded up to the sample period); >= 0, at most
                              a million samples */
    double loss;           /* probability that a sample is lost, in [0, 1) */
    double late_max_ms;    /* [ms] how late a command may be and still fire;
                              >= 0; NaN (default): the config's period */
    int external_pulses;   /* the pulses come from a simulated stimulator
                              (fes_plant_on_fired): pulse commands and widths
                              over the link are refused */
} fes_plant_options;

/** fes_plant_options_init - the defaults above. Does not allocate. */
FES_API void fes_plant_options_init(fes_plant_options *o);

/** The options a check may name (the index of fes_plant_options_check's names). */
typedef enum fes_plant_opt {
    FES_PLANT_OPT_RATE = 0,
    FES_PLANT_OPT_I_MAX,
    FES_PLANT_OPT_WIDTH_MIN,
    FES_PLANT_OPT_WIDTH_MAX,
    FES_PLANT_OPT_LOSS,
    FES_PLANT_OPT_DELAY,
    FES_PLANT_OPT_COUNT
} fes_plant_opt;

/**
 * fes_plant_options_check - every rule of the options: FES_OK, or FES_EINVAL
 * with err naming the value and, for the rules a caller may break with a
 * plain number, the option by names[i] (i a fes_plant_opt; names NULL: the
 * field's name, e.g. "rate_hz"): "NAME: 1 must be below 1", "NAME is above
 * the protocol's 1e+06", "NAME_MIN 300 us is above NAME_MAX 200 us", "NAME:
 * 2e+06 ms is more than a million samples". Does not allocate.
 */
FES_API int fes_plant_options_check(const fes_plant_options *o,
                                    const char *const names[FES_PLANT_OPT_COUNT], fes_error *err);

/** What became of a pulse command (fes_plant_status_name gives the log's word). */
typedef enum fes_plant_status {
    FES_PLANT_ON_TIME = 0,   /* "on_time": fired at its stated time */
    FES_PLANT_LATE = 1,      /* "late": fired at once, after its time */
    FES_PLANT_DROPPED = 2,   /* "dropped": too late, or on the instant of another */
    FES_PLANT_ZERO = 3,      /* "zero": the zero command (cancels the queue) */
    FES_PLANT_CANCELLED = 4, /* "cancelled": queued when a zero, a stop or a fault came */
    FES_PLANT_DUPLICATE = 5, /* "duplicate": the newest number again (ignored) */
    FES_PLANT_OLD = 6        /* "old": an older number (ignored) */
} fes_plant_status;

/** fes_plant_status_name - "on_time", "late", "dropped", "zero",
 *  "cancelled", "duplicate", "old"; "?" for another value. */
FES_API const char *fes_plant_status_name(int status);

/** fes_plant_pulse_log - one command received, and what became of it. */
typedef struct fes_plant_pulse_log {
    uint64_t k;          /* the command's number (a simulated stimulator's: 0, 1, ...) */
    double t_ms;         /* [ms] its stated time */
    double applied_ms;   /* [ms] when it fired (NaN: it did not) */
    double current_ma;   /* [mA] as commanded */
    double voltage_v;    /* [V] as commanded (NaN: none) */
    int trigger;         /* 1 a pulse, 0 the zero command */
    double scale;        /* the calcium scale played (0 for the zero command; NaN:
                            none played) */
    double late_ms;      /* [ms] how late it fired or was dropped (NaN: unknown) */
    fes_plant_status status;
    double width_us;     /* [us] the width it plays: its own, else pulse_width_us
                            (NaN for the zero command) */
} fes_plant_pulse_log;

/** fes_plant_log_fn - receives every pulse log entry, in order. */
typedef void (*fes_plant_log_fn)(void *ctx, const fes_plant_pulse_log *e);

/** How a plant's session ended (fes_plant_end_name gives the name). */
typedef enum fes_plant_end {
    FES_PLANT_RUNNING = 0,        /* "running" */
    FES_PLANT_END_STOP = 1,       /* "stop": the controller's stop */
    FES_PLANT_END_PROTOCOL = 2,   /* "protocol": the controller broke the protocol
                                     (fes_plant_reply says what to answer) */
    FES_PLANT_END_PEER_ERROR = 3, /* "controller_error": it reported an error */
    FES_PLANT_END_PEER_LOST = 4,  /* "controller_lost": its stream ended, or a
                                     sample could not go out */
    FES_PLANT_END_MODEL = 5,      /* "model": the model became non-finite */
    FES_PLANT_END_CLOCK = 6,      /* "clock": plant time passed the protocol's end */
    FES_PLANT_END_SIGNAL = 7      /* "signal": SIGINT, SIGTERM */
} fes_plant_end;

/** fes_plant_end_name - "running", "stop", "protocol", "controller_error",
 *  "controller_lost", "model", "clock", "signal"; "?" for another value. */
FES_API const char *fes_plant_end_name(int end);

/** fes_plant_sample - a sample as acquired (before the delay and the loss). */
typedef struct fes_plant_sample {
    double t_ms;       /* [ms] when it was acquired */
    double force_n;    /* [N] the model's force */
    double measured_n; /* [N] with the noise */
    uint64_t seq;      /* its number: j */
    int sent;          /* 0: lost (never sent) */
    double theta_deg;  /* [deg] the knee's angle at t_ms (0 without a joint) */
} fes_plant_sample;

/** fes_plant_stats - counts of a session so far. */
typedef struct fes_plant_stats {
    size_t sent, lost;       /* samples sent (fes_plant_force_sent), lost */
    size_t applied, late;    /* pulses fired; of them, late */
    size_t dropped, cancelled;
    size_t zeros;            /* zero commands */
    size_t duplicates, olds; /* pulse commands ignored */
    size_t angles_sent;      /* angle lines sent (a session with the angle) */
} fes_plant_stats;

/** fes_plant - the device (opaque: use the functions). */
typedef struct fes_plant fes_plant;

/** fes_plant_alloc - an empty plant (fes_plant_set makes it one); NULL when
 *  out of memory. */
FES_API fes_plant *fes_plant_alloc(void);

/** fes_plant_free - release it; NULL is a no-op. */
FES_API void fes_plant_free(fes_plant *pl);

/**
 * fes_plant_set - the model p (validated, copied) with options o (checked
 * with fes_plant_options_check and field names, copied): allocates the
 * sensor's queue and the noise sources, and puts the muscle at rest before
 * any session. Returns FES_OK, FES_EINVAL or FES_ENOMEM (err says which).
 */
FES_API int fes_plant_set(fes_plant *pl, const fes_params *p, const fes_plant_options *o,
                          fes_error *err);

/** fes_plant_set_log - every pulse log entry goes to fn(ctx, entry) (NULL:
 *  none). */
FES_API void fes_plant_set_log(fes_plant *pl, fes_plant_log_fn fn, void *ctx);

/**
 * fes_plant_configure - the controller's config (a FES_PROTO_CONFIG
 * message) against the device: the speed must be the plant's, its current
 * limit at most the device's, and widths only with a width model, within
 * the device's limits, and not with external pulses; the largest pulse (the
 * config's current limit for the largest width played) within the charge. On FES_OK the session
 * takes the config (its period sets the default late_max_ms) and *ready is
 * the answer (FES_PROTO_READY; with the device's width limits when the
 * config named widths). FES_EINVAL: refused, err's message is what to
 * answer (`error config MESSAGE`).
 */
FES_API int fes_plant_configure(fes_plant *pl, const fes_proto_msg *config, fes_proto_msg *ready,
                                fes_error *err);

/**
 * fes_plant_check_ready - the controller's side of the opening: the
 * plant's ready (a FES_PROTO_READY message) answers the config it sent. A
 * config with widths needs a ready that names widths covering them, one
 * without needs a ready that names none (a plant that answers otherwise
 * would play widths of its own); likewise a config that asks for the angle
 * needs a ready that offers it, and one that does not a ready that does not. what_min, what_max name the config's width
 * limits in the message (NULL: "width_min", "width_max"). FES_OK, or
 * FES_EINVAL with err's message (`error config MESSAGE`).
 */
FES_API int fes_plant_check_ready(const fes_proto_msg *config, const fes_proto_msg *ready,
                                  const char *what_min, const char *what_max, fes_error *err);

/**
 * fes_plant_begin_tick - tick j starts: *t_ms = j / rate [ms]. Returns
 * FES_OK, or FES_ESTATE when the session is over or t_j passes the
 * protocol's last time (then it ends, FES_PLANT_END_CLOCK).
 */
FES_API int fes_plant_begin_tick(fes_plant *pl, uint64_t j, double *t_ms);

/**
 * fes_plant_on_msg - a message from the controller during the session, at
 * the plant's present now_ms (the tick being served): a pulse command is
 * checked and queued (one already due fires at once, so a later zero or
 * stop cancels only what is still to come); a zero command cancels the
 * queue; a stop ends the session (STOP), an error too (PEER_ERROR); any
 * other message, or a pulse that breaks a rule, is a protocol error
 * (PROTOCOL). Returns FES_OK, or FES_ESTATE once the session has ended.
 */
FES_API int fes_plant_on_msg(fes_plant *pl, const fes_proto_msg *m, double now_ms);

/**
 * fes_plant_on_fired - a pulse the simulated stimulator fired at t_ms
 * [ms] with current_ma [mA] and width_us [us, as fired]: into the model at
 * its own time, or at once if the model has passed it (at most now_ms).
 * Works after the end too (the last pulses before a stop). Returns FES_OK,
 * or FES_ESTATE when the model became non-finite (the session ends, MODEL).
 */
FES_API int fes_plant_on_fired(fes_plant *pl, double t_ms, double current_ma, double width_us,
                               double now_ms);

/**
 * fes_plant_end_tick - the pulses due by t_j fire, the model runs to t_j
 * and sample j is acquired into *acq (noise, loss: sample 0 is never lost
 * and never delayed, since the controller sets its clock by it). Returns
 * FES_OK, or FES_ESTATE when the session has ended (the model became
 * non-finite: MODEL).
 */
FES_API int fes_plant_end_tick(fes_plant *pl, fes_plant_sample *acq);

/**
 * fes_plant_next_force - the next line whose delay is over at the current
 * tick: a sample as a FES_PROTO_FORCE message (the force clamped to the
 * protocol's range) and, in a session with the angle, right after it the
 * same tick's FES_PROTO_ANGLE message (the angle clamped likewise; it comes
 * also when the force sample was lost): 1, or 0 when none is due. Does not
 * count it: call fes_plant_force_sent once it went out (or fes_plant_abort
 * if it could not).
 */
FES_API int fes_plant_next_force(fes_plant *pl, fes_proto_msg *m);

/** fes_plant_force_sent - the line fes_plant_next_force gave last went out
 *  (counted as a sample or an angle line). */
FES_API void fes_plant_force_sent(fes_plant *pl);

/**
 * fes_plant_abort - the transport ends the session for `end` (PEER_LOST:
 * the message becomes "controller lost: CAUSE"; PROTOCOL: "protocol error
 * from the controller: CAUSE", with CAUSE the reply), CAUSE printf-style.
 * The queued pulses are cancelled. Returns FES_OK, or FES_ESTATE if the
 * session had already ended (the first cause is kept).
 */
FES_API int fes_plant_abort(fes_plant *pl, fes_plant_end end, const char *fmt, ...)
    FES_PRINTF(3, 4);

/** fes_plant_on_signal - the session ends on signal signo ("stopped by
 *  signal N"). Returns as fes_plant_abort. */
FES_API int fes_plant_on_signal(fes_plant *pl, int signo);

/** fes_plant_get_end - why the session ended (FES_PLANT_RUNNING before). */
FES_API fes_plant_end fes_plant_get_end(const fes_plant *pl);

/** fes_plant_message - how it ended, in words ("" while running). */
FES_API const char *fes_plant_message(const fes_plant *pl);

/** fes_plant_reply - after a PROTOCOL end, what to answer the controller
 *  (`error proto REPLY`); NULL otherwise. */
FES_API const char *fes_plant_reply(const fes_plant *pl);

/** fes_plant_signal - the signal of a SIGNAL end, else 0. */
FES_API int fes_plant_signal(const fes_plant *pl);

/** fes_plant_get_stats - the counts so far into *st. */
FES_API void fes_plant_get_stats(const fes_plant *pl, fes_plant_stats *st);

/** fes_plant_time_ms - [ms] the model's present. */
FES_API double fes_plant_time_ms(const fes_plant *pl);

/** fes_plant_sample_ms - [ms] the sample period, 1000 / rate. */
FES_API double fes_plant_sample_ms(const fes_plant *pl);

/** fes_plant_late_max_ms - [ms] the late limit in use (after the config:
 *  the default filled in). */
FES_API double fes_plant_late_max_ms(const fes_plant *pl);

/** fes_plant_widths - nonzero when the config named widths (every pulse
 *  that fires carries its own). */
FES_API int fes_plant_widths(const fes_plant *pl);

/** fes_plant_angle - nonzero when the config asked for the angle (the
 *  session streams angle lines). */
FES_API int fes_plant_angle(const fes_plant *pl);

/** fes_plant_period_ms - [ms] the config's pulse period (0 before it). */
FES_API double fes_plant_period_ms(const fes_plant *pl);

#ifdef __cplusplus
}
#endif

#endif /* FES_PLANT_H */
