/*
 * test_session.c - the controller step (fes/ctl.h) and the real-time
 * session (fes/session.h) on a fake clock, without sockets: the normal run
 * and its bit-identity with fes_control's loop on the same samples; a
 * stalled sensor, a late wake-up, a stale sample, a signal, a lost peer, a
 * controller fault and a bad clock each end in one zero-current command and
 * the stop; the schedule's instants (guard, hold, spacing); the angle
 * session (its own stream and rules, the watchdog on both, the minimum's
 * stop, an angle nobody asked for).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "fes/control.h"
#include "fes/session.h"
#include "fes_internal.h"
#include "test_util.h"

#define MS 1000000LL /* ns */

/* ---- a fake clock ---- */

static int64_t fake_now;
static int64_t fake_clock(void *ctx)
{
    (void)ctx;
    return fake_now;
}
static const fes_clock fake = {fake_clock, NULL};

/* ---- the offline loop, recorded ---- */

#define NP_MAX 200
#define NS_MAX 3100

typedef struct offline {
    size_t np, ns;
    double pulse_t[NP_MAX], measured[NP_MAX], alpha[NP_MAX], current[NP_MAX], width[NP_MAX];
    double sample_t[NS_MAX], force[NS_MAX]; /* the 1 ms grid, with the pulses' measurements */
} offline;

static offline off; /* static: too big for a test's stack */

/* A staircase of n holds of dur_ms each: 80, 130, 180 N, ... */
static fes_ref *staircase(size_t n, double dur_ms)
{
    fes_ref *r = fes_ref_alloc();
    assert_non_null(r);
    for (size_t i = 0; i < n; i++)
        assert_int_equal(fes_ref_add_hold(r, 80.0 + 50.0 * (double)i, dur_ms, NULL), FES_OK);
    return r;
}

static void run_offline(const fes_params *p, const fes_ref *ref, const fes_control_options *o)
{
    fes_control *c = fes_control_alloc();
    fes_error err;
    if (fes_control_set(c, p, ref, o, &err) != FES_OK)
        fail_msg("set: %s", err.msg);
    memset(&off, 0, sizeof off);
    fes_control_event ev;
    int rc;
    while ((rc = fes_control_next(c, &ev)) == FES_CONTINUE) {
        if (ev.kind == FES_CONTROL_EVENT_PULSE) {
            assert_true(off.np < NP_MAX);
            off.pulse_t[off.np] = ev.pulse.t_ms;
            off.measured[off.np] = ev.pulse.measured_n;
            off.alpha[off.np] = ev.pulse.alpha;
            off.current[off.np] = ev.pulse.current_ma;
            off.width[off.np] = ev.pulse.width_us;
            off.np++;
        } else {
            assert_true(off.ns < NS_MAX);
            off.sample_t[off.ns] = ev.sample.t_ms;
            off.force[off.ns] = ev.sample.force_n;
            off.ns++;
        }
    }
    assert_int_equal(rc, FES_OK);
    /* What the controller saw at a pulse is the sample stamped then. */
    for (size_t k = 0, j = 0; k < off.np; k++) {
        while (off.sample_t[j] < off.pulse_t[k])
            j++;
        assert_true(off.sample_t[j] == off.pulse_t[k]);
        off.force[j] = off.measured[k];
    }
    fes_control_free(c);
}

/* ---- a driven session ---- */

typedef struct drive {
    size_t n_sent, n_zero, n_end, n_check;
    fes_session_cmd sent[NP_MAX];
    fes_session_cmd zero;
    /* the peer: samples j = 0 .. stall_j - 1 of the grid, each received at
     * its stamp, or from j = 100 on later and later: lag_slope ms more per
     * sample (a sensor falling behind); none from stall_j on */
    size_t j, stall_j;
    double lag_slope;
    int64_t wake_late_at, wake_late_by; /* one late wake-up of the caller */
    int fail_send_k;                     /* the send of this pulse fails (-1: none) */
    int signal_at_k;                     /* a signal before this pulse (-1: none) */
} drive;

static int64_t recv_time(const drive *d, size_t j)
{
    double lag = j > 100 ? d->lag_slope * (double)(j - 100) : 0.0;
    return (int64_t)llround((off.sample_t[j] + lag) * 1e6);
}

/* Feed every sample received by now (what the caller reads once woken). */
static void feed(fes_session *s, drive *d)
{
    while (d->j < off.ns && d->j < d->stall_j && recv_time(d, d->j) <= fake_now) {
        fes_session_on_sample(s, recv_time(d, d->j), d->j, off.sample_t[d->j], off.force[d->j]);
        d->j++;
        if (fes_session_ended(s))
            return;
    }
}

/* The caller's loop of fes/session.h, with time jumping to what comes
 * next: the next sample's receipt or the session's instant. */
static void play(fes_session *s, drive *d)
{
    fes_session_cmd cmd;
    for (int guard = 0; guard < 100000; guard++) {
        fes_session_action a = fes_session_poll(s, &cmd);
        switch (a) {
        case FES_SESSION_WAIT: {
            int64_t until = cmd.until_ns;
            assert_true(until > fake_now);
            int64_t next = d->j < off.ns && d->j < d->stall_j ? recv_time(d, d->j) : INT64_MAX;
            fake_now = next < until ? next : until;
            if (d->wake_late_at && fake_now >= d->wake_late_at) {
                /* The caller was not running: it wakes late, and what came
                 * meanwhile waits unread. */
                fake_now += d->wake_late_by;
                d->wake_late_at = 0;
                break;
            }
            feed(s, d);
            break;
        }
        case FES_SESSION_CHECK_INPUT: {
            d->n_check++;
            size_t before = d->j;
            feed(s, d);
            if (d->j == before)
                fes_session_no_input(s);
            break;
        }
        case FES_SESSION_SEND_PULSE:
            if ((int)cmd.k == d->signal_at_k) {
                fes_session_on_signal(s, 15);
                break;
            }
            if ((int)cmd.k == d->fail_send_k) {
                fes_session_abort(s, FES_SESSION_END_PEER_LOST,
                                  "plant lost: cannot send pulse %zu (%s)", cmd.k, "gone");
                break;
            }
            assert_true(d->n_sent < NP_MAX);
            d->sent[d->n_sent++] = cmd;
            fake_now += 20000; /* 20 us to send */
            assert_int_equal(fes_session_sent(s), fake_now);
            break;
        case FES_SESSION_SEND_ZERO:
            d->n_zero++;
            d->zero = cmd;
            break;
        case FES_SESSION_SEND_END: d->n_end++; break;
        case FES_SESSION_DONE: return;
        }
    }
    fail_msg("the session did not end");
}

static fes_params params;
static fes_control_options copt;
static fes_ctl ctl;
static fes_session sess;

/* Actuation by width for setup (ding2007, a fixed 50 mA, widths 20-500 us,
 * gains for it), or by current (the paper's muscle and PID). */
static int by_width;

/* A session like `fes run` on the paper's staircase: offline loop recorded
 * first, then the session set up for the same pulses. */
static fes_ref *setup(size_t n, double dur_ms, fes_session_options *so)
{
    assert_int_equal(fes_params_preset(by_width ? "ding2007" : "paper", &params), FES_OK);
    fes_control_options_init(&copt);
    copt.period_ms = 20.0;
    if (by_width) {
        copt.gains = (fes_pid_gains){0.01, 0.001, 0.005};
        copt.actuation.actuate = FES_ACTUATE_WIDTH;
        copt.actuation.current_ma = copt.i_ident_ma;
        copt.actuation.width_min_us = 20.0;
        copt.actuation.width_max_us = 500.0;
        copt.pid.alpha_max = fes_width_fraction(&params.width, 500.0);
    }
    fes_ref *ref = staircase(n, dur_ms);
    run_offline(&params, ref, &copt);
    fes_error err;
    assert_int_equal(fes_ctl_init_pid(&ctl, &copt.gains, &copt.pid, &params, copt.i_ident_ma,
                                      copt.i_max_ma, 0, NULL, &err),
                     FES_OK);
    if (by_width)
        assert_int_equal(fes_ctl_set_actuation(&ctl, &copt.actuation, &err), FES_OK);
    fes_session_options_init(so);
    so->period_ms = copt.period_ms;
    so->n_pulses = off.np;
    so->end_ms = ref->end_ms;
    so->i_max_ma = copt.i_max_ma;
    return ref;
}

static void start(fes_session_options *so, const fes_ref *ref, drive *d)
{
    fes_error err;
    if (fes_session_init(&sess, so, ref, &ctl, &fake, &err) != FES_OK)
        fail_msg("init: %s", err.msg);
    memset(d, 0, sizeof *d);
    d->stall_j = SIZE_MAX;
    d->fail_send_k = -1;
    d->signal_at_k = -1;
    /* The start at 0 on the clock; the sample stamped 0 comes at once. */
    fake_now = 0;
    assert_int_equal(fes_session_start(&sess, 1.0), FES_OK);
}

/* ---- the normal run ---- */

static void normal_run_is_bit_identical_to_fes_control(void **state)
{
    (void)state;
    fes_session_options so;
    fes_ref *ref = setup(3, 400.0, &so);
    drive d;
    start(&so, ref, &d);
    play(&sess, &d);
    assert_int_equal(fes_session_get_end(&sess), FES_SESSION_END_COMPLETE);
    assert_int_equal(d.n_zero, 0);
    assert_int_equal(d.n_end, 1);
    assert_int_equal(d.n_sent, off.np);
    for (size_t k = 0; k < off.np; k++) {
        const fes_session_cmd *c = &d.sent[k];
        assert_int_equal(c->k, k);
        assert_true(c->t_ms == off.pulse_t[k]);
        assert_true(c->force_n == off.measured[k]);
        /* bit for bit: the same step on the same sample */
        assert_memory_equal(&c->alpha, &off.alpha[k], sizeof(double));
        assert_memory_equal(&c->current_ma, &off.current[k], sizeof(double));
        assert_int_equal(c->trigger, 1);
        assert_true(c->sample.t_ms == off.pulse_t[k]);
        assert_true(isnan(c->voltage_v));
    }
    /* Something happened: the currents are not all the same. */
    assert_true(off.current[0] != off.current[off.np - 1]);
    fes_session_stats st;
    fes_session_get_stats(&sess, &st);
    assert_int_equal(st.pulses_sent, off.np);
    assert_int_equal(st.stale_pulses, 0);
    assert_int_equal(st.received, off.ns);
    assert_string_equal(fes_session_message(&sess), "");
    assert_int_equal(fes_session_poll(&sess, &d.zero), FES_SESSION_DONE);
    fes_ref_free(ref);
}

/* By width: each pulse's width is fes control's to the bit, whole us in
 * the limits, at the fixed current (what fes run sends over the link). */
static void a_width_run_is_bit_identical_to_fes_control(void **state)
{
    (void)state;
    fes_session_options so;
    by_width = 1;
    fes_ref *ref = setup(3, 400.0, &so);
    by_width = 0;
    drive d;
    start(&so, ref, &d);
    play(&sess, &d);
    assert_int_equal(fes_session_get_end(&sess), FES_SESSION_END_COMPLETE);
    assert_int_equal(d.n_sent, off.np);
    size_t varied = 0;
    for (size_t k = 0; k < off.np; k++) {
        const fes_session_cmd *c = &d.sent[k];
        assert_true(c->force_n == off.measured[k]);
        assert_memory_equal(&c->alpha, &off.alpha[k], sizeof(double));
        assert_memory_equal(&c->width_us, &off.width[k], sizeof(double));
        assert_true(c->current_ma == 50.0 && off.current[k] == 50.0);
        assert_true(c->width_us >= 20 && c->width_us <= 500 && c->width_us == floor(c->width_us));
        varied += k > 0 && c->width_us != d.sent[k - 1].width_us;
    }
    assert_true(varied > 10);
    fes_ref_free(ref);
}

/* The pulse leaves when its sample is in, not before the guard, and never
 * within half a period of the previous pulse. */
static void pulses_keep_the_guard_and_the_spacing(void **state)
{
    (void)state;
    fes_session_options so;
    fes_ref *ref = setup(1, 200.0, &so);
    so.guard_ms = 5.0;
    drive d;
    start(&so, ref, &d);
    play(&sess, &d);
    assert_int_equal(fes_session_get_end(&sess), FES_SESSION_END_COMPLETE);
    assert_int_equal(d.n_sent, 10);
    for (size_t k = 0; k < d.n_sent; k++) {
        int64_t due = (int64_t)llround((20.0 * (double)k + 5.0) * 1e6);
        assert_int_equal(d.sent[k].deadline_ns, due);
        /* with the guard, the newest sample is the one at the deadline */
        assert_true(d.sent[k].sample.t_ms == 20.0 * (double)k + 5.0);
    }
    assert_true(fes_session_hold_ms(&sess) == 5.0); /* max(guard, min(0.75, 10)) */
    fes_ref_free(ref);
}

/* ---- every fault ends in one zero command and the stop ---- */

static void check_stopped(const drive *d, fes_session_end end, const char *msg_part)
{
    assert_int_equal(fes_session_get_end(&sess), end);
    assert_int_equal(d->n_zero, 1);
    assert_int_equal(d->n_end, 0);
    assert_int_equal(d->zero.action, FES_SESSION_SEND_ZERO);
    assert_int_equal(d->zero.trigger, 0);
    assert_true(d->zero.current_ma == 0.0);
    assert_true(d->zero.alpha == 0.0);
    assert_int_equal(d->zero.end, end);
    assert_int_equal(d->zero.k, d->n_sent);
    if (!strstr(fes_session_message(&sess), msg_part))
        fail_msg("message '%s' lacks '%s'", fes_session_message(&sess), msg_part);
    fes_session_cmd c;
    assert_int_equal(fes_session_poll(&sess, &c), FES_SESSION_DONE);
    /* the first cause is kept */
    assert_int_equal(fes_session_abort(&sess, FES_SESSION_END_PEER_LOST, "late"), FES_ESTATE);
    assert_int_equal(fes_session_get_end(&sess), end);
}

static void a_stalled_sensor_trips_the_watchdog(void **state)
{
    (void)state;
    fes_session_options so;
    fes_ref *ref = setup(1, 1000.0, &so);
    drive d;
    start(&so, ref, &d);
    d.stall_j = 301; /* the last sample is stamped 300 ms */
    play(&sess, &d);
    check_stopped(&d, FES_SESSION_END_WATCHDOG, "no fresh force sample for 50.0");
    /* pulses at 0 .. 340 ms went (the last two on the sample of 300 ms, at
     * most 40 ms old), none after the watchdog's 350 ms */
    assert_int_equal(d.n_sent, 18);
    fes_session_stats st;
    fes_session_get_stats(&sess, &st);
    assert_int_equal(st.stale_pulses, 2);
    assert_true(st.max_age_ms == 40.0);
    assert_true(d.n_check >= 1);
    /* the zero command is stated at the plant's present, after 350 ms */
    assert_true(d.zero.t_ms > 350.0 && d.zero.t_ms < 351.0);
    assert_true(fes_session_stop_t_ms(&sess) == d.zero.t_ms);
    assert_true(d.zero.sample.t_ms == 300.0);
    fes_ref_free(ref);
}

static void a_late_wake_up_without_input_trips_the_watchdog(void **state)
{
    (void)state;
    fes_session_options so;
    fes_ref *ref = setup(1, 1000.0, &so);
    drive d;
    start(&so, ref, &d);
    d.stall_j = 101;           /* the sensor stops at 100 ms ... */
    d.wake_late_at = 105 * MS; /* ... and the caller sleeps through the rest */
    d.wake_late_by = 400 * MS;
    play(&sess, &d);
    check_stopped(&d, FES_SESSION_END_WATCHDOG, "watchdog");
    assert_int_equal(d.n_sent, 6); /* 0 .. 100 ms; the pulse at 120 ms never went */
    fes_ref_free(ref);
}

static void a_late_wake_up_with_input_waiting_goes_on(void **state)
{
    (void)state;
    fes_session_options so;
    fes_ref *ref = setup(1, 400.0, &so);
    drive d;
    start(&so, ref, &d);
    d.wake_late_at = 105 * MS; /* samples keep coming, unread, meanwhile */
    d.wake_late_by = 70 * MS;
    play(&sess, &d);
    assert_int_equal(fes_session_get_end(&sess), FES_SESSION_END_COMPLETE);
    assert_int_equal(d.n_sent, off.np);
    assert_true(d.n_check >= 1); /* the watchdog looked at the input first */
    fes_ref_free(ref);
}

static void a_stale_sample_with_fresh_arrivals_is_stale(void **state)
{
    (void)state;
    fes_session_options so;
    fes_ref *ref = setup(1, 400.0, &so);
    so.watchdog_ms = 30.0;
    drive d;
    start(&so, ref, &d);
    /* From 100 ms on the sensor falls behind: samples keep coming (every
     * 1.2 ms: fresh for the watchdog), but their stamps lag more and more
     * behind the pulses, until one pulse's newest sample is 30 ms old. */
    d.lag_slope = 0.2;
    play(&sess, &d);
    check_stopped(&d, FES_SESSION_END_STALE, "older than pulse");
    assert_true(d.n_sent >= 13 && d.n_sent <= 16); /* about 280 ms */
    assert_true(d.sent[d.n_sent - 1].t_ms - d.sent[d.n_sent - 1].sample.t_ms > 0);
    fes_session_stats st;
    fes_session_get_stats(&sess, &st);
    assert_true(st.stale_pulses > 0 && st.max_age_ms <= 30.0);
    fes_ref_free(ref);
}

static void a_signal_stops_with_zero_current(void **state)
{
    (void)state;
    fes_session_options so;
    fes_ref *ref = setup(1, 400.0, &so);
    so.volts_per_ma = 0.1;
    drive d;
    start(&so, ref, &d);
    d.signal_at_k = 7;
    play(&sess, &d);
    check_stopped(&d, FES_SESSION_END_SIGNAL, "signal 15");
    assert_int_equal(fes_session_signal(&sess), 15);
    assert_int_equal(d.n_sent, 7);
    assert_true(d.zero.voltage_v == 0.0); /* with a factor, 0 V, not '-' */
    assert_true(d.sent[3].voltage_v == d.sent[3].current_ma * 0.1);
    assert_true(d.zero.t_ms >= d.sent[6].t_ms);
    fes_ref_free(ref);
}

static void a_lost_peer_stops_with_zero_current(void **state)
{
    (void)state;
    fes_session_options so;
    fes_ref *ref = setup(1, 400.0, &so);
    drive d;
    start(&so, ref, &d);
    d.fail_send_k = 4;
    play(&sess, &d);
    check_stopped(&d, FES_SESSION_END_PEER_LOST, "cannot send pulse 4");
    assert_int_equal(d.n_sent, 4);
    assert_int_equal(d.zero.k, 4); /* the pulse that did not go is the zero's number */
    assert_string_equal(fes_session_end_name(FES_SESSION_END_PEER_LOST), "plant_lost");
    fes_ref_free(ref);
}

static void a_non_finite_sample_trips_the_controller(void **state)
{
    (void)state;
    fes_session_options so;
    fes_ref *ref = setup(1, 400.0, &so);
    off.force[100] = (double)NAN; /* the sample of pulse 5 */
    drive d;
    start(&so, ref, &d);
    play(&sess, &d);
    check_stopped(&d, FES_SESSION_END_CONTROLLER, "the PID faulted (input) at pulse 5");
    assert_int_equal(d.n_sent, 5);
    assert_int_equal(fes_ctl_get_fault(&ctl), FES_PID_FAULT_INPUT);
    assert_int_equal(fes_ctl_get_fault_pulse(&ctl), 5);
    fes_ref_free(ref);
}

static void a_bad_first_stamp_is_a_protocol_stop(void **state)
{
    (void)state;
    fes_session_options so;
    fes_ref *ref = setup(1, 400.0, &so);
    drive d;
    start(&so, ref, &d);
    assert_int_equal(fes_session_on_sample(&sess, 0, 0, 3.0, 0.0), FES_ESTATE);
    fes_session_cmd c;
    assert_int_equal(fes_session_poll(&sess, &c), FES_SESSION_SEND_ZERO);
    assert_int_equal(c.k, 0);
    assert_true(c.t_ms == 0.0);
    assert_int_equal(fes_session_get_end(&sess), FES_SESSION_END_PROTOCOL);
    assert_non_null(strstr(fes_session_message(&sess), "stamped 3 ms"));
    assert_int_equal(fes_session_poll(&sess, &c), FES_SESSION_DONE);
    /* a sample after the end is refused */
    assert_int_equal(fes_session_on_sample(&sess, 1, 1, 1.0, 0.0), FES_ESTATE);
    fes_ref_free(ref);
}

static void a_clock_ahead_of_real_time_is_a_protocol_stop(void **state)
{
    (void)state;
    fes_session_options so;
    fes_ref *ref = setup(1, 400.0, &so);
    drive d;
    start(&so, ref, &d);
    assert_int_equal(fes_session_on_sample(&sess, 0, 0, 0.0, 0.0), FES_OK);
    /* stamped 10 ms, received 5 ms after the start: 5 ms early */
    assert_int_equal(fes_session_on_sample(&sess, 5 * MS, 1, 10.0, 0.0), FES_ESTATE);
    assert_int_equal(fes_session_get_end(&sess), FES_SESSION_END_PROTOCOL);
    assert_non_null(strstr(fes_session_message(&sess), "runs ahead"));
    /* duplicates and older numbers are counted, not used */
    fes_ref_free(ref);
}

static void duplicates_and_old_samples_are_counted(void **state)
{
    (void)state;
    fes_session_options so;
    fes_ref *ref = setup(1, 400.0, &so);
    drive d;
    start(&so, ref, &d);
    assert_int_equal(fes_session_on_sample(&sess, 0, 0, 0.0, 1.0), FES_OK);
    assert_int_equal(fes_session_on_sample(&sess, 2 * MS, 2, 2.0, 2.0), FES_OK);
    assert_int_equal(fes_session_on_sample(&sess, 2 * MS, 2, 2.0, 9.0), FES_OK);
    assert_int_equal(fes_session_on_sample(&sess, 3 * MS, 1, 1.0, 9.0), FES_OK);
    fes_session_stats st;
    fes_session_get_stats(&sess, &st);
    assert_int_equal(st.received, 2);
    assert_int_equal(st.duplicates, 1);
    assert_int_equal(st.out_of_order, 1);
    assert_int_equal(fes_session_ended(&sess), 0);
    assert_int_equal(fes_session_t0_ns(&sess), 0);
    fes_ref_free(ref);
}

/* ---- the angle ---- */

/* A session on setup's PID (the paper's reference, read as degrees), with
 * the angle when `angle` (minimum angle_min), started at 0. */
static fes_ref *angle_session(int angle, double angle_min)
{
    fes_session_options so;
    fes_ref *ref = setup(1, 200.0, &so);
    fes_error err;
    assert_int_equal(fes_session_init(&sess, &so, ref, &ctl, &fake, &err), FES_OK);
    if (angle) {
        assert_int_equal(fes_session_set_angle(&sess, FES_NAN, &err), FES_EINVAL);
        assert_int_equal(fes_session_set_angle(&sess, angle_min, &err), FES_OK);
        assert_true(fes_session_angle(&sess));
    }
    fake_now = 0;
    assert_int_equal(fes_session_start(&sess, 1.0), FES_OK);
    assert_int_equal(fes_session_set_angle(&sess, 0.0, &err), FES_ESTATE);
    return ref;
}

/* Poll until an action other than WAIT (moving the clock to its instant). */
static fes_session_action poll_to(fes_session_cmd *cmd)
{
    for (int i = 0; i < 1000; i++) {
        fes_session_action a = fes_session_poll(&sess, cmd);
        if (a == FES_SESSION_CHECK_INPUT) {
            fes_session_no_input(&sess);
            continue;
        }
        if (a != FES_SESSION_WAIT)
            return a;
        fake_now = cmd->until_ns;
    }
    fail_msg("the session never acted");
    return FES_SESSION_DONE;
}

static void the_angle_session_steps_on_the_angle(void **state)
{
    (void)state;
    fes_ref *ref = angle_session(1, 0.0);
    fes_session_cmd cmd;
    /* the force alone does not let pulse 0 go: it waits for the angle */
    assert_int_equal(fes_session_on_sample(&sess, 0, 0, 0.0, 5.0), FES_OK);
    assert_int_equal(fes_session_poll(&sess, &cmd), FES_SESSION_WAIT);
    assert_int_equal(fes_session_on_angle(&sess, 0, 0, 0.0, 77.0), FES_OK);
    assert_int_equal(fes_session_poll(&sess, &cmd), FES_SESSION_SEND_PULSE);
    assert_true(cmd.theta_deg == 77.0 && cmd.ref_deg == 80.0 && cmd.error_deg == 3.0);
    assert_true(isnan(cmd.ref_n) && isnan(cmd.error_n) && cmd.force_n == 5.0);
    assert_true(cmd.sample.seq == 0 && cmd.sample.force_n == 77.0);
    /* the law is the force loop's on -theta against -theta_ref */
    fes_ctl twin;
    fes_error err;
    assert_int_equal(fes_ctl_init_pid(&twin, &copt.gains, &copt.pid, &params, copt.i_ident_ma,
                                      copt.i_max_ma, 0, NULL, &err),
                     FES_OK);
    fes_ctl_out u;
    fes_ctl_step(&twin, 0.0, -77.0, -80.0, &u);
    assert_true(cmd.alpha == u.alpha && cmd.current_ma == u.current_ma);
    fes_session_sent(&sess);
    /* an angle stream by the force's rules: duplicates and older numbers
     * ignored and counted, a gap allowed */
    fake_now = 10 * MS;
    assert_int_equal(fes_session_on_angle(&sess, fake_now, 0, 0.0, 70.0), FES_OK);
    assert_int_equal(fes_session_on_angle(&sess, fake_now, 5, 5.0, 76.0), FES_OK);
    assert_int_equal(fes_session_on_angle(&sess, fake_now, 3, 3.0, 76.5), FES_OK);
    fes_session_stats st;
    fes_session_get_stats(&sess, &st);
    assert_true(st.angles == 2 && st.angle_duplicates == 1 && st.angle_out_of_order == 1);
    assert_int_equal(fes_session_on_angle(&sess, fake_now, 5, 5.0, 1.0), FES_OK);
    fes_session_get_stats(&sess, &st);
    assert_true(st.angle_duplicates == 2);
    /* the tracking on the fresh angles: e = 3 at 0 ms, 4 at 5 ms */
    fes_session_tracking tr;
    fes_session_get_tracking(&sess, &tr);
    assert_true(tr.n == 2 && tr.mse == 12.5 && tr.iae == 17.5);
    /* a newer number that is not later: the protocol stop */
    assert_int_equal(fes_session_on_angle(&sess, fake_now, 6, 5.0, 76.0), FES_ESTATE);
    assert_int_equal(fes_session_poll(&sess, &cmd), FES_SESSION_SEND_ZERO);
    assert_int_equal(cmd.end, FES_SESSION_END_PROTOCOL);
    assert_true(strstr(fes_session_message(&sess), "angle sample number 6") != NULL);
    fes_ref_free(ref);

    /* not an angle: refused even by a library caller that did not parse */
    ref = angle_session(1, 0.0);
    assert_int_equal(fes_session_on_angle(&sess, 0, 0, 0.0, 400.0), FES_ESTATE);
    assert_int_equal(fes_session_get_end(&sess), FES_SESSION_END_PROTOCOL);
    fes_ref_free(ref);
    ref = angle_session(1, 0.0);
    assert_int_equal(fes_session_on_angle(&sess, 0, 0, 0.0, FES_NAN), FES_ESTATE);
    assert_int_equal(fes_session_get_end(&sess), FES_SESSION_END_PROTOCOL);
    fes_ref_free(ref);
}

static void an_angle_below_the_minimum_stops(void **state)
{
    (void)state;
    fes_ref *ref = angle_session(1, 60.0);
    fes_session_cmd cmd;
    assert_int_equal(fes_session_on_sample(&sess, 0, 0, 0.0, 0.0), FES_OK);
    assert_int_equal(fes_session_on_angle(&sess, 0, 0, 0.0, 77.0), FES_OK);
    assert_int_equal(poll_to(&cmd), FES_SESSION_SEND_PULSE);
    fes_session_sent(&sess);
    /* 60 itself is allowed; below it, the zero command at once */
    fake_now = 3 * MS;
    assert_int_equal(fes_session_on_angle(&sess, fake_now, 1, 1.0, 60.0), FES_OK);
    assert_int_equal(fes_session_on_angle(&sess, fake_now, 2, 2.0, 59.999), FES_ESTATE);
    assert_int_equal(fes_session_poll(&sess, &cmd), FES_SESSION_SEND_ZERO);
    assert_true(cmd.end == FES_SESSION_END_ANGLE_MIN && cmd.current_ma == 0 && cmd.trigger == 0);
    assert_string_equal(fes_session_end_name(FES_SESSION_END_ANGLE_MIN), "angle_min");
    assert_string_equal(fes_session_message(&sess),
                        "the knee's angle 59.999 deg at 2 ms is below the minimum 60 deg");
    assert_int_equal(fes_session_poll(&sess, &cmd), FES_SESSION_DONE);
    fes_ref_free(ref);
}

static void the_watchdog_covers_the_angle(void **state)
{
    (void)state;
    /* force samples keep coming, the angle stops after 20 ms */
    fes_ref *ref = angle_session(1, 0.0);
    fes_session_cmd cmd;
    int64_t t;
    for (t = 0; t <= 200; t++) {
        fake_now = t * MS;
        if (fes_session_on_sample(&sess, fake_now, (uint64_t)t, (double)t, 1.0) < 0 ||
            (t <= 20 && fes_session_on_angle(&sess, fake_now, (uint64_t)t, (double)t, 70.0) < 0))
            break;
        fes_session_action a;
        while ((a = fes_session_poll(&sess, &cmd)) != FES_SESSION_WAIT) {
            if (a == FES_SESSION_SEND_PULSE)
                fes_session_sent(&sess);
            else if (a == FES_SESSION_CHECK_INPUT)
                fes_session_no_input(&sess);
            else
                break;
        }
        if (a == FES_SESSION_SEND_ZERO)
            break;
    }
    assert_int_equal(fes_session_get_end(&sess), FES_SESSION_END_WATCHDOG);
    assert_true(strstr(fes_session_message(&sess), "no fresh angle sample for") != NULL);
    assert_true(t > 20 + 50 && t <= 20 + 52);
    fes_ref_free(ref);

    /* an angle line in a session that did not ask for the angle */
    ref = angle_session(0, 0.0);
    assert_int_equal(fes_session_on_sample(&sess, 0, 0, 0.0, 0.0), FES_OK);
    assert_int_equal(fes_session_on_angle(&sess, 0, 0, 0.0, 77.0), FES_ESTATE);
    assert_int_equal(fes_session_poll(&sess, &cmd), FES_SESSION_SEND_ZERO);
    assert_int_equal(cmd.end, FES_SESSION_END_PROTOCOL);
    assert_string_equal(fes_session_message(&sess),
                        "an angle sample (0 ms), but the configuration asked for no angle");
    fes_ref_free(ref);
}

static void options_are_validated(void **state)
{
    (void)state;
    fes_session_options so;
    fes_ref *ref = setup(1, 400.0, &so);
    fes_error err;
    fes_session_options bad = so;
    bad.guard_ms = 20.0;
    assert_int_equal(fes_session_init(&sess, &bad, ref, &ctl, &fake, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "guard 20"));
    assert_null(strstr(err.msg, "--"));
    bad = so;
    bad.hold_ms = -1.0;
    assert_int_equal(fes_session_init(&sess, &bad, ref, &ctl, &fake, &err), FES_EINVAL);
    bad = so;
    bad.watchdog_ms = 0.0;
    assert_int_equal(fes_session_init(&sess, &bad, ref, &ctl, &fake, &err), FES_EINVAL);
    assert_int_equal(fes_session_init(&sess, &so, ref, &ctl, NULL, &err), FES_EINVAL);
    assert_int_equal(fes_session_init(&sess, &so, ref, &ctl, &fake, &err), FES_OK);
    /* nothing before the start */
    assert_int_equal(fes_session_on_signal(&sess, 2), FES_ESTATE);
    assert_int_equal(fes_session_start(&sess, 0.0), FES_EINVAL);
    assert_int_equal(fes_session_start(&sess, 1.0), FES_OK);
    assert_int_equal(fes_session_start(&sess, 1.0), FES_ESTATE);
    fes_ref_free(ref);
}

/* One rule for every width: the session's device range and the charge per
 * phase, refused before the first pulse. */
static void what_the_device_cannot_play_is_refused(void **state)
{
    (void)state;
    fes_session_device line, stim;
    fes_session_device_line(&line);
    fes_session_device_stim(&stim);
    fes_ctl_actuation a;
    fes_ctl_actuation_init(&a);
    fes_session_device_fault why;
    fes_error err;
    a.pulse_width_us = 600.0;
    assert_int_equal(fes_session_check_device(&line, 100.0, &a, &why, &err), FES_OK);
    assert_int_equal(fes_session_check_device(&stim, 100.0, &a, &why, &err), FES_EINVAL);
    assert_int_equal(why, FES_SESSION_DEVICE_PULSE_WIDTH);
    assert_string_equal(err.msg, "600 is not a whole number of us in 20-500 (the stimulator's range)");
    /* 130 mA for 600 us: 78 uC per phase, over the line protocol too */
    assert_int_equal(fes_session_check_device(&line, 130.0, &a, &why, &err), FES_EINVAL);
    assert_int_equal(why, FES_SESSION_DEVICE_CHARGE);
    assert_string_equal(err.msg, "a pulse of 130 mA for 600 us is 78 uC per phase, above the 65 "
                                 "uC of the line protocol");
    a.pulse_width_us = 500.0;
    assert_int_equal(fes_session_check_device(&stim, 130.0, &a, &why, &err), FES_OK);
    assert_int_equal(why, FES_SESSION_DEVICE_OK);
    a.pulse_width_us = 0.5;
    assert_int_equal(fes_session_check_device(&line, 130.0, &a, &why, &err), FES_EINVAL);
    a.actuate = FES_ACTUATE_WIDTH;
    a.current_ma = 50.0;
    a.width_min_us = 20.0;
    a.width_max_us = 1000.0;
    assert_int_equal(fes_session_check_device(&line, 130.0, &a, &why, &err), FES_OK);
    assert_int_equal(fes_session_check_device(&stim, 130.0, &a, &why, &err), FES_EINVAL);
    assert_int_equal(why, FES_SESSION_DEVICE_WIDTH_MAX);
    a.width_min_us = 20.5;
    assert_int_equal(fes_session_check_device(&line, 130.0, &a, &why, &err), FES_EINVAL);
    assert_int_equal(why, FES_SESSION_DEVICE_WIDTH_MIN);
    a.width_min_us = 20.0;
    a.current_ma = 100.0; /* 100 mA for 1000 us */
    assert_int_equal(fes_session_check_device(&line, 130.0, &a, &why, &err), FES_EINVAL);
    assert_int_equal(why, FES_SESSION_DEVICE_CHARGE);
    /* fes_session_init applies it: a PID whose pulses are 600 us wide */
    fes_session_options so;
    fes_ref *ref = setup(1, 400.0, &so);
    fes_ctl_actuation act;
    fes_ctl_actuation_init(&act);
    act.pulse_width_us = 600.0;
    assert_int_equal(fes_ctl_set_actuation(&ctl, &act, &err), FES_OK);
    so.i_max_ma = 100.0;
    assert_int_equal(fes_session_init(&sess, &so, ref, &ctl, &fake, &err), FES_OK);
    fes_session_device_stim(&so.device);
    assert_int_equal(fes_session_init(&sess, &so, ref, &ctl, &fake, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "the stimulator's range"));
    fes_session_device_line(&so.device);
    so.i_max_ma = 130.0;
    assert_int_equal(fes_session_init(&sess, &so, ref, &ctl, &fake, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "78 uC per phase"));
    fes_ref_free(ref);
}

/* ---- the decision budget and its fallback ---- */

/* A law that gives alpha 0.7 and, at the pulses k % 3 == 1, takes 5 ms of
 * the fake clock to do it (a decision that overruns). */
static size_t slow_calls;
static int slow_step(void *self, double t_ms, double y, double r, double *alpha)
{
    (void)self, (void)t_ms, (void)y, (void)r;
    if (slow_calls++ % 3 == 1)
        fake_now += 5 * MS;
    *alpha = 0.7;
    return FES_OK;
}
static void slow_reset(void *self)
{
    (void)self;
    slow_calls = 0;
}
static const fes_ctl_law slow = {"slow", slow_reset, slow_step, NULL};

static double delivered_scale[NP_MAX], delivered_width[NP_MAX];
static size_t n_delivered;
static void record_delivered(void *ctx, double scale, double width_us)
{
    (void)ctx;
    if (n_delivered < NP_MAX) {
        delivered_scale[n_delivered] = scale;
        delivered_width[n_delivered] = width_us;
    }
    n_delivered++;
}

static void run_with_budget(int with_pid)
{
    fes_session_options so;
    fes_ref *ref = setup(2, 400.0, &so);
    fes_ctl main_step;
    fes_error err;
    assert_int_equal(fes_ctl_init(&main_step, &slow, NULL, &params, copt.i_ident_ma,
                                  copt.i_max_ma, 0, NULL, &err),
                     FES_OK);
    if (by_width)
        assert_int_equal(fes_ctl_set_actuation(&main_step, &copt.actuation, &err), FES_OK);
    const double main_w = by_width ? fes_ctl_width_for(&params.width, &copt.actuation, 0.7) : 0;
    assert_int_equal(fes_session_init(&sess, &so, ref, &main_step, &fake, &err), FES_OK);
    /* a budget is finite and > 0 */
    assert_int_equal(fes_session_set_fallback(&sess, -1.0, NULL, NULL, NULL, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "decision budget -1"));
    assert_int_equal(fes_session_set_fallback(&sess, 1000.0, with_pid ? &ctl : NULL,
                                              record_delivered, NULL, &err),
                     FES_OK);
    drive d;
    memset(&d, 0, sizeof d);
    d.stall_j = SIZE_MAX;
    d.fail_send_k = -1;
    d.signal_at_k = -1;
    fake_now = 0;
    n_delivered = 0;
    assert_int_equal(fes_session_start(&sess, 1.0), FES_OK);
    assert_int_equal(fes_session_set_fallback(&sess, 1000.0, NULL, NULL, NULL, &err),
                     FES_ESTATE);
    play(&sess, &d);
    assert_int_equal(fes_session_get_end(&sess), FES_SESSION_END_COMPLETE);
    assert_int_equal(d.n_sent, off.np);
    assert_int_equal(n_delivered, off.np);
    size_t overruns = 0;
    for (size_t k = 0; k < off.np; k++) {
        const fes_session_cmd *c = &d.sent[k];
        if (k % 3 == 1) {
            overruns++;
            assert_true(c->decision_us == 5000.0);
            assert_int_equal(c->fallback, with_pid ? FES_SESSION_FALLBACK_PID
                                                   : FES_SESSION_FALLBACK_ZERO);
            /* the PID, stepped at every pulse on the same samples, is the
             * offline PID's to the bit */
            double want = with_pid ? off.alpha[k] : 0.0;
            assert_memory_equal(&c->alpha, &want, sizeof(double));
            double want_i = with_pid ? off.current[k] : 0.0;
            assert_memory_equal(&c->current_ma, &want_i, sizeof(double));
            /* by width, the width is the decision: the PID's, or the
             * smallest with zero current (as fes_ctl's own zero) */
            if (by_width) {
                double want_w = with_pid ? off.width[k] : 20.0;
                assert_memory_equal(&c->width_us, &want_w, sizeof(double));
            }
        } else {
            assert_true(c->decision_us == 0.0);
            assert_int_equal(c->fallback, FES_SESSION_FALLBACK_NONE);
            assert_true(c->alpha == 0.7 && c->current_ma == (by_width ? 50.0 : 35.0));
            if (by_width)
                assert_true(c->width_us == main_w);
        }
        /* the law hears what went out (by width, the current's calcium scale
         * and the width, the fallback's when it stood in) */
        assert_true(delivered_scale[k] == (by_width ? c->current_ma / 50.0 : c->alpha));
        if (by_width)
            assert_memory_equal(&delivered_width[k], &c->width_us, sizeof(double));
    }
    fes_session_stats st;
    fes_session_get_stats(&sess, &st);
    assert_int_equal(st.fallbacks, overruns);
    assert_true(overruns > 5);
    assert_string_equal(fes_session_fallback_name(FES_SESSION_FALLBACK_PID), "pid");
    assert_string_equal(fes_session_fallback_name(7), "?");
    fes_ref_free(ref);
}

static void an_overrun_decision_falls_back_to_the_pid(void **state)
{
    (void)state;
    run_with_budget(1);
}

static void an_overrun_decision_without_a_pid_is_zero_current(void **state)
{
    (void)state;
    run_with_budget(0);
}

static void an_overrun_width_decision_falls_back_to_the_pids_width(void **state)
{
    (void)state;
    by_width = 1;
    run_with_budget(1);
    run_with_budget(0);
    by_width = 0;
}

/* ---- the controller step alone ---- */

/* A law that counts its calls and returns what it is told. */
typedef struct fixed_law {
    double out;
    int rc, resets;
    size_t calls;
} fixed_law;

static void fixed_reset(void *self) { ((fixed_law *)self)->resets++; }
static int fixed_step(void *self, double t_ms, double y, double r, double *alpha)
{
    (void)t_ms, (void)y, (void)r;
    fixed_law *f = self;
    f->calls++;
    *alpha = f->out;
    return f->rc;
}
static const fes_ctl_law fixed = {"fixed", fixed_reset, fixed_step, NULL};

static void a_second_law_plugs_into_the_step(void **state)
{
    (void)state;
    fes_params p;
    assert_int_equal(fes_params_preset("paper", &p), FES_OK);
    fixed_law f = {0.5, FES_OK, 0, 0};
    double q[2];
    fes_ctl c;
    fes_error err;
    assert_int_equal(fes_ctl_init(&c, &fixed, &f, &p, 50.0, 130.0, 2, q, &err), FES_OK);
    assert_int_equal(f.resets, 1);
    fes_ctl_out u;
    /* a delay of two pulses: 0, 0, then the law's output */
    assert_int_equal(fes_ctl_step(&c, 0.0, 0.0, 10.0, &u), FES_OK);
    assert_true(u.alpha == 0.0 && u.alpha_cmd == 0.5);
    assert_int_equal(fes_ctl_step(&c, 20.0, 0.0, 10.0, &u), FES_OK);
    assert_true(u.alpha == 0.0);
    assert_int_equal(fes_ctl_step(&c, 40.0, 0.0, 10.0, &u), FES_OK);
    assert_true(u.alpha == 0.5);
    assert_true(u.current_ma == 25.0 && u.scale == 0.5);
    /* the law fails: zero at once, the queue dropped, for good */
    f.rc = FES_ERANGE;
    assert_int_equal(fes_ctl_step(&c, 60.0, 0.0, 10.0, &u), FES_ESTATE);
    assert_true(u.tripped && u.faulted && u.alpha == 0.0 && u.current_ma == 0.0);
    assert_int_equal(fes_ctl_get_fault(&c), FES_PID_FAULT_OVERFLOW);
    assert_true(fes_ctl_get_fault_t_ms(&c) == 60.0);
    f.rc = FES_OK;
    assert_int_equal(fes_ctl_step(&c, 80.0, 0.0, 10.0, &u), FES_ESTATE);
    assert_true(!u.tripped && u.faulted && u.alpha == 0.0);
    assert_int_equal(f.calls, 5);
    /* a reset clears the latch and the queue */
    fes_ctl_reset(&c);
    assert_int_equal(f.resets, 2);
    assert_int_equal(fes_ctl_step(&c, 0.0, 0.0, 10.0, &u), FES_OK);
    assert_true(u.alpha == 0.0 && !u.faulted);
    /* non-finite input trips the latch whatever the law says */
    assert_int_equal(fes_ctl_step(&c, 20.0, (double)INFINITY, 10.0, &u), FES_ESTATE);
    assert_int_equal(fes_ctl_get_fault(&c), FES_PID_FAULT_INPUT);
    /* a non-finite output too */
    fes_ctl_reset(&c);
    f.out = (double)NAN;
    assert_int_equal(fes_ctl_step(&c, 0.0, 0.0, 10.0, &u), FES_ESTATE);
    assert_true(u.alpha_cmd == 0.0 && u.current_ma == 0.0);
    /* bad arguments */
    assert_int_equal(fes_ctl_init(&c, &fixed, &f, &p, 50.0, 130.0, 2, NULL, &err), FES_EINVAL);
    assert_int_equal(fes_ctl_init(&c, &fixed, &f, &p, 0.0, 130.0, 0, NULL, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "i_ident 0"));
}

static void the_step_allocates_nothing(void **state)
{
    (void)state;
    fes_params p;
    assert_int_equal(fes_params_preset("hmed2018", &p), FES_OK);
    fes_ctl c;
    fes_pid_gains g;
    fes_pid_gains_table1(&g);
    fes_error err;
    assert_int_equal(fes_ctl_init_pid(&c, &g, NULL, &p, 50.0, 130.0, 0, NULL, &err), FES_OK);
    fes_alloc_reset();
    fes_ctl_out u;
    for (int k = 0; k < 100; k++)
        fes_ctl_step(&c, 20.0 * k, 0.3 * k, 80.0, &u);
    assert_int_equal(fes_alloc_count(), 0);
    /* the recruitment inverse: the current's lambda is the scale */
    assert_true(u.current_ma > 0 && u.current_ma <= 130.0);
    assert_true(u.scale == fes_recruit_lambda(&p.recruitment, u.current_ma));
    assert_true(fes_ctl_scale_for(&p, 50.0, u.current_ma) == u.scale);
}

static void current_and_scale_rules_agree(void **state)
{
    (void)state;
    fes_params p;
    assert_int_equal(fes_params_preset("paper", &p), FES_OK);
    double sc;
    assert_true(fes_ctl_current_for(&p, 50.0, 130.0, 1.5, &sc) == 75.0 && sc == 1.5);
    assert_true(fes_ctl_scale_for(&p, 50.0, 75.0) == 1.5);
    assert_true(fes_ctl_scale_for(&p, 50.0, -3.0) == 0.0);
    assert_true(fes_ctl_scale_for(&p, 50.0, (double)NAN) == 0.0);
    assert_int_equal(fes_params_preset("hmed2018", &p), FES_OK);
    assert_true(fes_ctl_scale_for(&p, 50.0, 0.0) == 0.0);
    assert_true(fes_ctl_scale_for(&p, 50.0, 1.0) == 0.0); /* below the threshold */
    assert_true(fes_ctl_current_for(&p, 50.0, 130.0, 0.0, &sc) == 0.0 && sc == 0.0);
    assert_string_equal(fes_pid_fault_name(FES_PID_FAULT_INPUT), "input");
    assert_string_equal(fes_pid_anti_windup_name(FES_PID_AW_BACKCALC), "backcalc");
    assert_null(fes_pid_derivative_name(7)); /* unknown: NULL (fes/names.h) */
    assert_string_equal(fes_session_end_name(FES_SESSION_END_STALE), "stale");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(normal_run_is_bit_identical_to_fes_control),
        cmocka_unit_test(pulses_keep_the_guard_and_the_spacing),
        cmocka_unit_test(a_stalled_sensor_trips_the_watchdog),
        cmocka_unit_test(a_late_wake_up_without_input_trips_the_watchdog),
        cmocka_unit_test(a_late_wake_up_with_input_waiting_goes_on),
        cmocka_unit_test(a_stale_sample_with_fresh_arrivals_is_stale),
        cmocka_unit_test(a_signal_stops_with_zero_current),
        cmocka_unit_test(a_lost_peer_stops_with_zero_current),
        cmocka_unit_test(a_non_finite_sample_trips_the_controller),
        cmocka_unit_test(a_bad_first_stamp_is_a_protocol_stop),
        cmocka_unit_test(a_clock_ahead_of_real_time_is_a_protocol_stop),
        cmocka_unit_test(duplicates_and_old_samples_are_counted),
        cmocka_unit_test(options_are_validated),
        cmocka_unit_test(the_angle_session_steps_on_the_angle),
        cmocka_unit_test(an_angle_below_the_minimum_stops),
        cmocka_unit_test(the_watchdog_covers_the_angle),
        cmocka_unit_test(a_second_law_plugs_into_the_step),
        cmocka_unit_test(an_overrun_decision_falls_back_to_the_pid),
        cmocka_unit_test(an_overrun_decision_without_a_pid_is_zero_current),
        cmocka_unit_test(an_overrun_width_decision_falls_back_to_the_pids_width),
        cmocka_unit_test(a_width_run_is_bit_identical_to_fes_control),
        cmocka_unit_test(the_step_allocates_nothing),
        cmocka_unit_test(current_and_scale_rules_agree),
        cmocka_unit_test(what_the_device_cannot_play_is_refused),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
