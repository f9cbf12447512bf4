/*
 * fes/session.h - a real-time closed-loop session: the schedule of the
 * pulses on a monotonic clock, the watchdog on the force samples, the
 * per-pulse controller step (fes/ctl.h) and the safe stop, as a state
 * machine that does no I/O. `fes run` drives it over a socket; a test
 * drives it with a fake clock; a device bridge could drive it over a
 * serial line. docs/realtime.md draws the state machine and gives the
 * timing design.
 *
 * The caller (the transport) does three things in a loop:
 *
 *   feed      every force sample that came in (fes_session_on_sample, with
 *             its receipt time) and every event it saw (fes_session_abort
 *             for a lost peer, a malformed line, a peer's stop or error;
 *             fes_session_on_signal for SIGINT/SIGTERM)
 *   ask       fes_session_poll, which says what to do next (fes_session_cmd)
 *   do it     FES_SESSION_WAIT: wait for input, a signal or cmd.until_ns;
 *             FES_SESSION_CHECK_INPUT: the watchdog is due, read what is
 *               already waiting (without blocking): feed it, or, if there
 *               was none, call fes_session_no_input (the watchdog stops);
 *             FES_SESSION_SEND_PULSE: send the pulse, then fes_session_sent
 *               (or fes_session_abort when the send failed);
 *             FES_SESSION_SEND_ZERO: send the zero-current command and a
 *               stop (the safe stop: every fault ends here, once);
 *             FES_SESSION_SEND_END: send the stop of a complete session;
 *             FES_SESSION_DONE: the session is over.
 *
 * Time: plant time t [ms] (the stamps of the samples, the pulses' t_k =
 * k T) sits at t0 + t / speed on the caller's clock [ns], with t0 the
 * earliest (receipt - stamp / speed) of the fresh samples so far, never
 * before the start. Pulse k is due at t_k; its command leaves once the
 * sample acquired at t_k is in, but not before t_k + guard and not after
 * t_k + hold, with the newest sample then, and never within half a period
 * of the previous pulse. Every instant is absolute, so a late wake-up never
 * shifts the schedule.
 *
 * Fail safe: the session ends in FES_SESSION_SEND_ZERO on no fresh sample
 * for watchdog_ms (FES_SESSION_END_WATCHDOG), a pulse whose newest sample
 * is older than watchdog_ms (STALE), the controller's fault latch
 * (CONTROLLER), a sample that breaks the order or the clock (PROTOCOL), and
 * whatever the caller reports (PEER_LOST, PEER_STOP, PEER_ERROR, PROTOCOL,
 * SIGNAL). The first cause wins; the zero command is returned once.
 *
 * The angle (fes_session_set_angle): the session controls a knee's angle
 * instead of the force. The reference is in degrees, the measurement is
 * the plant's angle lines (fes_session_on_angle, docs/protocol.md section
 * 3b), the controller steps on y = -theta against -theta_ref as fes
 * control's angle loop, the pulses wait for the angle taken at t_k, the
 * watchdog covers both streams, and a fresh angle below the minimum stops
 * the session (ANGLE_MIN). Without it, an angle line is a protocol error.
 *
 * Units: plant time ms, clock ns, force N, current mA, voltage V, angle deg. Nothing
 * here allocates, prints or blocks; a fes_session is a value in caller
 * storage, one per session, not shared between threads.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_SESSION_H
#define FES_SESSION_H

#include <stddef.h>
#include <stdint.h>

#include "fes/base.h"
#include "fes/ctl.h"
#include "fes/proto.h"
#include "fes/ref.h"

#ifdef __cplusplus
extern "C" {
#endif

/**
 * fes_clock - the session's clock, injected: now_ns(ctx) is a monotonic
 * instant [ns] (CLOCK_MONOTONIC in `fes run`, a variable in a test).
 */
typedef struct fes_clock {
    int64_t (*now_ns)(void *ctx);
    void *ctx;
} fes_clock;

/** Default watchdog [plant ms]: no fresh sample for longer stops the session. */
#define FES_SESSION_WATCHDOG_DEFAULT_MS 50.0

/**
 * fes_session_device - what the session's device can play: the width of
 * each phase in whole us within [width_min_us, width_max_us], and at most
 * charge_max_uc per phase (current x width). fes_session_device_line is the
 * line protocol's (1-10000 us, 65 uC), fes_session_device_stim a
 * ScienceMode stimulator's (20-500 us, 65 uC). `name` says whose range it
 * is in messages ("the line protocol", "the stimulator").
 */
typedef struct fes_session_device {
    const char *name;     /* static */
    double width_min_us;  /* [us] whole, >= 1 */
    double width_max_us;  /* [us] whole, >= width_min_us */
    double charge_max_uc; /* [uC] per phase, > 0 */
} fes_session_device;

/** The charge per phase no device of a session exceeds by default [uC]:
 *  130 mA for 500 us. */
#define FES_SESSION_CHARGE_MAX_DEFAULT_UC FES_LIMIT_CHARGE_MAX_UC

/** fes_session_device_line - the line protocol's range (1-10000 us, 65 uC). */
FES_API void fes_session_device_line(fes_session_device *d);

/** fes_session_device_stim - a ScienceMode stimulator's (20-500 us, 65 uC). */
FES_API void fes_session_device_stim(fes_session_device *d);

/** What fes_session_check_device found outside the device's range. */
typedef enum fes_session_device_fault {
    FES_SESSION_DEVICE_OK = 0,
    FES_SESSION_DEVICE_PULSE_WIDTH = 1, /* the pulse width of actuation by current */
    FES_SESSION_DEVICE_WIDTH_MIN = 2,   /* the smallest width of actuation by width */
    FES_SESSION_DEVICE_WIDTH_MAX = 3,   /* the largest */
    FES_SESSION_DEVICE_CHARGE = 4       /* the largest pulse's charge */
} fes_session_device_fault;

/**
 * fes_session_check_device - can device d play every pulse a controller
 * with actuation act and current limit i_max_ma [mA] may command? By
 * current: the pulse width (unless NaN) in d's range, whole us, and i_max
 * for it within the charge; by width: the width limits in d's range, whole
 * us, and the fixed current for the largest width within the charge.
 * FES_OK, or FES_EINVAL with err naming the values and *why (may be NULL)
 * saying which, so that a front end can name its option first (the
 * message of a width begins with its value: "600 is not a whole number of
 * us in 20-500 (the stimulator's range)"). Does not allocate.
 */
FES_API int fes_session_check_device(const fes_session_device *d, double i_max_ma,
                                     const fes_ctl_actuation *act, fes_session_device_fault *why,
                                     fes_error *err);

/**
 * fes_session_options - the schedule and its limits. Fill with
 * fes_session_options_init, set period_ms, n_pulses and end_ms (and what
 * else differs), pass to fes_session_init, which validates and copies it.
 */
typedef struct fes_session_options {
    double period_ms;    /* [ms] T: pulse k at k T; finite, > 0 (no default) */
    size_t n_pulses;     /* pulses of the session (fes_control_n_pulses: k T < D) */
    double end_ms;       /* [ms] D, the reference's end: the session completes
                            there; finite, > 0 */
    double speed;        /* plant ms per clock ms; finite, > 0 (default 1) */
    double watchdog_ms;  /* [plant ms] longest time without a fresh sample, and
                            largest age of a pulse's sample; finite, > 0
                            (default 50) */
    double guard_ms;     /* [plant ms] pulse k never leaves before t_k + guard;
                            finite, >= 0, below the period (default 0) */
    double hold_ms;      /* [plant ms] nor after t_k + hold (waiting for the
                            sample taken at t_k); NaN (default): 3/4 of the
                            sample period, at most half the pulse period, at
                            least guard; else finite, >= guard, below the period */
    double volts_per_ma; /* [V/mA] voltage of each command = current x this;
                            NaN (default): none */
    double i_max_ma;     /* [mA] no command above this current; finite, > 0
                            (default 130) */
    fes_session_device device; /* what the device plays (default: the line
                            protocol's): fes_session_init refuses a
                            controller (and set_fallback a fallback) that
                            could command a pulse outside it */
} fes_session_options;

/** fes_session_options_init - the defaults above (period, pulses and end 0:
 *  the caller's to set). Does not allocate. */
FES_API void fes_session_options_init(fes_session_options *o);

/** How a session ended (fes_session_end_name gives the log's name). */
typedef enum fes_session_end {
    FES_SESSION_RUNNING = 0,        /* "running": not ended */
    FES_SESSION_END_COMPLETE = 1,   /* "complete": every pulse, then the end */
    FES_SESSION_END_WATCHDOG = 2,   /* "watchdog": no fresh sample in time */
    FES_SESSION_END_STALE = 3,      /* "stale": a pulse's sample too old */
    FES_SESSION_END_CONTROLLER = 4, /* "controller": the fault latch tripped */
    FES_SESSION_END_PROTOCOL = 5,   /* "protocol": a malformed or contradictory input */
    FES_SESSION_END_PEER_LOST = 6,  /* "plant_lost": the peer's stream ended or failed */
    FES_SESSION_END_PEER_STOP = 7,  /* "plant_stop": the peer stopped the session */
    FES_SESSION_END_PEER_ERROR = 8, /* "plant_error": the peer reported an error */
    FES_SESSION_END_SIGNAL = 9,     /* "signal": SIGINT, SIGTERM */
    FES_SESSION_END_DEVICE = 10,    /* "device": the stimulator failed or reported an error */
    FES_SESSION_END_ANGLE_MIN = 11  /* "angle_min": a fresh angle below the minimum */
} fes_session_end;

/** fes_session_end_name - "running", "complete", "watchdog", "stale",
 *  "controller", "protocol", "plant_lost", "plant_stop", "plant_error",
 *  "signal", "device", "angle_min"; "?" for another value. */
FES_API const char *fes_session_end_name(int end);

/** What fes_session_poll asks the caller to do. */
typedef enum fes_session_action {
    FES_SESSION_DONE = 0,        /* the session is over */
    FES_SESSION_WAIT = 1,        /* wait for input or a signal until cmd.until_ns */
    FES_SESSION_CHECK_INPUT = 2, /* read input already waiting, or fes_session_no_input */
    FES_SESSION_SEND_PULSE = 3,  /* send the pulse in cmd, then fes_session_sent */
    FES_SESSION_SEND_ZERO = 4,   /* send cmd's zero-current command, then a stop */
    FES_SESSION_SEND_END = 5     /* send the stop of a complete session */
} fes_session_action;

/** fes_session_sample - a force (or angle) sample as the session holds it. */
typedef struct fes_session_sample {
    int have;        /* 0: none yet (the other fields are 0) */
    double t_ms;     /* [plant ms] its stamp: when it was acquired */
    double force_n;  /* [N] (an angle sample: its angle [deg]) */
    uint64_t seq;    /* its sequence number */
    int64_t recv_ns; /* [clock ns] when it was received */
} fes_session_sample;

/** fes_session_cmd - the answer of fes_session_poll. */
typedef struct fes_session_cmd {
    fes_session_action action;
    int64_t until_ns;          /* WAIT: wake at this instant at the latest */
    size_t k;                  /* SEND_PULSE, SEND_ZERO: the command's number */
    double t_ms;               /* [plant ms] its stated time: t_k; for the zero
                                  command, the plant time of the stop (not before
                                  the last pulse's, at most FES_PROTO_T_MAX_MS) */
    double ref_n;              /* [N] F_ref(t_k) (NaN for the zero command and
                                  in an angle session) */
    double force_n;            /* [N] the sample the pulse used (NaN likewise;
                                  in an angle session the newest force sample,
                                  NaN without one) */
    double error_n;            /* [N] ref_n - force_n (NaN likewise) */
    double ref_deg;            /* [deg] an angle session's theta_ref(t_k) (NaN
                                  for the zero command and without the angle) */
    double theta_deg;          /* [deg] the angle the pulse used (NaN likewise) */
    double error_deg;          /* [deg] ref_deg - theta_deg (NaN likewise) */
    double alpha;              /* [-] the amplitude (0 for the zero command) */
    double current_ma;         /* [mA] in [0, i_max] (0 for the zero command) */
    double voltage_v;          /* [V] current x volts_per_ma; NaN without it */
    double width_us;           /* [us] the pulse's width (the controller's with
                                  actuation by width, limited again to its
                                  [width_min, width_max] as the current is to
                                  i_max; else its pulse width; NaN for none
                                  and for the zero command) */
    int trigger;               /* 1 a pulse; 0 the zero command */
    int64_t deadline_ns;       /* SEND_PULSE: t0 + (t_k + guard) / speed */
    fes_session_sample sample; /* the newest sample (the pulse's: with the
                                  angle, the angle sample, its angle in
                                  force_n) */
    fes_session_end end;       /* SEND_ZERO, SEND_END: why */
    double decision_us;        /* SEND_PULSE: [us of clock time] the controller
                                  step took (0 for the zero command) */
    int fallback;              /* SEND_PULSE: a fes_session_fallback: what went
                                  out instead of an overrunning decision */
} fes_session_cmd;

/** What a pulse carried instead of an overrunning decision
 *  (fes_session_fallback_name gives the log's name). */
typedef enum fes_session_fallback {
    FES_SESSION_FALLBACK_NONE = 0, /* "none": the decision itself */
    FES_SESSION_FALLBACK_PID = 1,  /* "pid": the fallback step's */
    FES_SESSION_FALLBACK_ZERO = 2  /* "zero": zero current */
} fes_session_fallback;

/** fes_session_fallback_name - "none", "pid", "zero"; "?" for another value. */
FES_API const char *fes_session_fallback_name(int fallback);

/** fes_session_stats - counts of a session so far. */
typedef struct fes_session_stats {
    size_t received;     /* fresh samples */
    size_t duplicates;   /* samples with the newest's number again (ignored) */
    size_t out_of_order; /* samples with an older number (ignored) */
    size_t stale_pulses; /* pulses sent on a sample older than their t_k */
    double max_age_ms;   /* [ms] largest t_k - sample stamp of a pulse sent (0
                            before the first) */
    size_t pulses_sent;  /* pulses confirmed by fes_session_sent */
    size_t fallbacks;    /* decisions over the budget (fes_session_set_fallback) */
    size_t angles;       /* fresh angle samples (an angle session) */
    size_t angle_duplicates, angle_out_of_order; /* angle samples ignored */
} fes_session_stats;

/**
 * fes_session_tracking - how the controlled quantity followed the
 * reference, on the fresh samples the session received (the plant's
 * measurement, at their stamps, up to the reference's end): e = ref(t) - y
 * with y the force [N], or with the angle the angle [deg].
 */
typedef struct fes_session_tracking {
    size_t n;   /* samples */
    double mse; /* [N^2 or deg^2] mean of e^2 (NaN without a sample) */
    double rmse; /* [N or deg] sqrt(mse) */
    double iae; /* [N ms or deg ms] integral of |e| dt, trapezoidal between the
                   samples (0 with one) */
} fes_session_tracking;

/** fes_session - one session (fields private: use the functions). */
typedef struct fes_session {
    fes_session_options o;
    const fes_ref *ref; /* borrowed */
    fes_ctl *ctl;       /* borrowed */
    fes_clock clock;
    int state, phase;
    double ts_ms;       /* the plant's sample period */
    int64_t wd_ns, start_ns, t0, fresh_ns, last_sent_ns, wd_now;
    int64_t deadline, hold, spacing, end_at;
    double due, t, age;
    size_t k, cursor;
    fes_session_sample s;
    fes_proto_order order;
    fes_session_stats st;
    double last_t_ms;
    fes_session_cmd pending; /* the pulse awaiting fes_session_sent */
    fes_session_cmd zero;    /* the safe stop's command */
    fes_session_end end;
    int signo;
    char msg[400];
    /* fes_session_set_fallback */
    int64_t budget_ns;  /* INT64_MAX: none */
    fes_ctl *fallback;  /* borrowed; NULL: zero current */
    void (*delivered)(void *ctx, double scale, double width_us);
    void *delivered_ctx;
    /* fes_session_set_angle */
    int angle;
    double angle_min_deg;
    fes_session_sample a;  /* the newest angle sample */
    fes_proto_order aorder;
    int64_t afresh_ns;
    /* the tracking on the measured samples */
    size_t tr_cursor, tr_n;
    double tr_e2, tr_iae, tr_t, tr_e;
} fes_session;

/**
 * fes_session_init - a session of options o (copied) on reference ref and
 * controller step ctl (both borrowed until the session is over; ctl is reset
 * at the start and stepped once per pulse), timed by clock (copied).
 * Returns FES_OK or FES_EINVAL with err naming the bad value (among them a
 * pulse ctl could command that o->device cannot play: fes_session_check_device
 * at the smaller of o->i_max_ma and ctl's limit). Does not allocate.
 */
FES_API int fes_session_init(fes_session *s, const fes_session_options *o, const fes_ref *ref,
                             fes_ctl *ctl, const fes_clock *clock, fes_error *err);

/**
 * fes_session_set_fallback - a budget for each decision (call after init,
 * before start): a controller step (fes_ctl_step of the session's ctl,
 * timed on the session's clock) that takes longer than budget_us [us of
 * clock time] is too late to trust, so its pulse carries instead the step
 * of `fallback` (another fes_ctl, e.g. the PID of fes_ctl_init_pid: it is
 * stepped at every pulse on the same measurement and reference, so its
 * state is current when it is needed: its current and, actuating by width,
 * its width) or, with fallback NULL, zero current (alpha 0; by width, the
 * smallest width, as fes_ctl's own zero). The pulse says so (cmd.fallback) and the stats count it. After
 * every step, delivered(ctx, scale, width_us) (unless NULL) tells the main
 * law the calcium scale and the width [us] that went out (for the NMPC:
 * fes_nmpc_delivered_w; the width is NaN when the pulse has none). A fallback step that faults gives zero
 * current for that pulse, not a stop. budget_us NaN selects the period
 * minus the guard, on the clock: (period_ms - guard_ms) 1000 / speed; else
 * finite and > 0. Without this call there is no budget (cmd.decision_us is
 * still measured). Returns FES_OK, FES_EINVAL (err names the value) or
 * FES_ESTATE (started already). Does not allocate.
 */
FES_API int fes_session_set_fallback(fes_session *s, double budget_us, fes_ctl *fallback,
                                     void (*delivered)(void *ctx, double scale,
                                                       double width_us),
                                     void *ctx,
                                     fes_error *err);

/**
 * fes_session_set_angle - the session controls the knee's angle (call after
 * init, before start): the reference is theta_ref [deg], the measurement
 * the angle samples (fes_session_on_angle), the controller (and a
 * fallback) stepped on -theta against -theta_ref, the pulse waits for the
 * angle taken at t_k, the stale check and the watchdog cover the angle
 * (and the watchdog the force samples too), and a fresh angle below
 * angle_min_deg [deg] stops the session (FES_SESSION_END_ANGLE_MIN). The
 * force samples still place the clock and are checked for order. Returns
 * FES_OK, FES_EINVAL (angle_min_deg not finite; err says so) or FES_ESTATE
 * (started already). Does not allocate.
 */
FES_API int fes_session_set_angle(fes_session *s, double angle_min_deg, fes_error *err);

/**
 * fes_session_start - the session starts now (call it right before sending
 * the start: the peer's clock cannot start sooner): sample_period_ms [ms]
 * is the peer's (1000 / its rate; finite, > 0), which sets the default hold.
 * Returns FES_OK, FES_EINVAL (a bad period) or FES_ESTATE (already started).
 */
FES_API int fes_session_start(fes_session *s, double sample_period_ms);

/**
 * fes_session_on_sample - a force sample (number seq, stamp t_ms [plant
 * ms], force_n [N]) received at recv_ns [clock ns]. A duplicate or older
 * number is counted and ignored; a fresh one becomes the newest, feeds the
 * watchdog and places t0. Returns FES_OK, or FES_ESTATE when the sample
 * ended the session (a broken order, a first stamp other than 0, a clock
 * running ahead of real time) or the session was already over.
 */
FES_API int fes_session_on_sample(fes_session *s, int64_t recv_ns, uint64_t seq, double t_ms,
                                  double force_n);

/**
 * fes_session_on_angle - an angle sample (its own number seq, stamp t_ms
 * [plant ms], theta_deg [deg]) received at recv_ns [clock ns], by the rules
 * of the force samples: a duplicate or older number is counted and ignored,
 * a higher number with a time not later ends the session (PROTOCOL), a
 * fresh one becomes the newest, feeds the watchdog and places t0. Also
 * ends the session: an angle sample in a session without the angle
 * (PROTOCOL: the plant sent what was not negotiated), a non-finite angle
 * or one beyond +-FES_PROTO_ANGLE_MAX_DEG (PROTOCOL), and a fresh angle
 * below the minimum (ANGLE_MIN). Returns FES_OK, or FES_ESTATE when the
 * sample ended the session or it was already over.
 */
FES_API int fes_session_on_angle(fes_session *s, int64_t recv_ns, uint64_t seq, double t_ms,
                                 double theta_deg);

/**
 * fes_session_abort - end the session for `end` (a FES_SESSION_END_* but
 * COMPLETE) with a message (printf-style, naming values, kept for
 * fes_session_message): the next poll returns the zero command. Returns
 * FES_OK, or FES_ESTATE if the session had already ended (the first cause
 * is kept).
 */
FES_API int fes_session_abort(fes_session *s, fes_session_end end, const char *fmt, ...)
    FES_PRINTF(3, 4);

/** fes_session_on_signal - fes_session_abort(SIGNAL, "signal N") and keep
 *  signo (fes_session_signal). Returns as fes_session_abort. */
FES_API int fes_session_on_signal(fes_session *s, int signo);

/**
 * fes_session_poll - what to do now (see the top of this file), in *cmd.
 * Reads the clock; computes a pulse (the controller step) when it is due.
 * Returns cmd->action. Does not allocate or block.
 */
FES_API fes_session_action fes_session_poll(fes_session *s, fes_session_cmd *cmd);

/** fes_session_no_input - after FES_SESSION_CHECK_INPUT: nothing was
 *  waiting, so the watchdog stops the session. A no-op otherwise. */
FES_API void fes_session_no_input(fes_session *s);

/**
 * fes_session_sent - the pulse of the last FES_SESSION_SEND_PULSE went out:
 * counted, and the schedule moves to the next pulse. Returns the clock's
 * instant of the send [ns] (read now), or -1 when no pulse was waiting.
 */
FES_API int64_t fes_session_sent(fes_session *s);

/** fes_session_ended - nonzero once the session has ended or is ending. */
FES_API int fes_session_ended(const fes_session *s);

/** fes_session_get_end - why it ended (FES_SESSION_RUNNING before). */
FES_API fes_session_end fes_session_get_end(const fes_session *s);

/** fes_session_message - the message of a stop ("" while running or after a
 *  complete session). */
FES_API const char *fes_session_message(const fes_session *s);

/** fes_session_signal - the signal of a SIGNAL end, else 0. */
FES_API int fes_session_signal(const fes_session *s);

/** fes_session_stop_t_ms - [plant ms] the stated time of the zero command
 *  (NaN unless the session was stopped). */
FES_API double fes_session_stop_t_ms(const fes_session *s);

/** fes_session_get_stats - the counts so far into *st. */
FES_API void fes_session_get_stats(const fes_session *s, fes_session_stats *st);

/** fes_session_get_tracking - the tracking so far into *tr (final once the
 *  session is over). */
FES_API void fes_session_get_tracking(const fes_session *s, fes_session_tracking *tr);

/** fes_session_angle - nonzero for a session on the angle (set_angle). */
FES_API int fes_session_angle(const fes_session *s);

/** fes_session_t0_ns - [clock ns] plant time 0 on the clock (INT64_MAX
 *  before the first sample). */
FES_API int64_t fes_session_t0_ns(const fes_session *s);

/** fes_session_hold_ms - [plant ms] the hold in use (after start: the
 *  default filled in). */
FES_API double fes_session_hold_ms(const fes_session *s);

#ifdef __cplusplus
}
#endif

#endif /* FES_SESSION_H */
