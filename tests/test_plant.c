/*
 * test_plant.c - the device side of a session (fes/plant.h) on a fake
 * clock (its ticks), without sockets: the opening's checks of both sides;
 * on-time pulses give exactly the simulator's force on the 1 ms grid; the
 * late and drop rules; the zero command, the stop and the controller's
 * error; every pulse check ending in a protocol error with its reply;
 * duplicates and older numbers ignored; the sensor's delay and loss (sample
 * 0 never delayed or lost); a simulated stimulator's pulses; the clock's
 * end; failed allocations; the angle extension (asked, agreed, an angle
 * line after each force line, the lost force's angle still sent, nothing
 * of it for a controller that did not ask).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "fes/control.h"
#include "fes/plant.h"
#include "fes_internal.h"
#include "test_util.h"

static fes_params preset(const char *name)
{
    fes_params p;
    assert_int_equal(fes_params_preset(name, &p), FES_OK);
    return p;
}

/* ---- the pulse log, recorded ---- */

#define LOG_MAX 64

typedef struct logbook {
    size_t n;
    fes_plant_pulse_log e[LOG_MAX];
} logbook;

static void record(void *ctx, const fes_plant_pulse_log *e)
{
    logbook *b = ctx;
    assert_true(b->n < LOG_MAX);
    b->e[b->n++] = *e;
}

static fes_proto_msg config(double period_ms, double i_max_ma, double wmin, double wmax)
{
    fes_proto_msg m;
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_CONFIG;
    m.u.config.period_ms = period_ms;
    m.u.config.i_max_ma = i_max_ma;
    m.u.config.volts_per_ma = FES_NAN;
    m.u.config.speed = 1.0;
    m.u.config.width_min_us = wmin;
    m.u.config.width_max_us = wmax;
    return m;
}

static fes_proto_msg pulse(uint64_t k, double t_ms, double i_ma, int trigger, double width_us)
{
    fes_proto_msg m;
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_PULSE;
    m.u.pulse.k = k;
    m.u.pulse.t_ms = t_ms;
    m.u.pulse.current_ma = i_ma;
    m.u.pulse.voltage_v = FES_NAN;
    m.u.pulse.trigger = trigger;
    m.u.pulse.width_us = width_us;
    return m;
}

/* A configured plant of model `name` with options o (NULL: defaults),
 * logging into b (NULL: none). */
static fes_plant *plant_of(const char *name, const fes_plant_options *o, logbook *b,
                           const fes_proto_msg *cfg)
{
    fes_params p = preset(name);
    fes_plant_options d;
    if (!o) {
        fes_plant_options_init(&d);
        o = &d;
    }
    fes_plant *pl = fes_plant_alloc();
    assert_non_null(pl);
    fes_error err;
    if (fes_plant_set(pl, &p, o, &err) != FES_OK)
        fail_msg("set: %s", err.msg);
    if (b) {
        memset(b, 0, sizeof *b);
        fes_plant_set_log(pl, record, b);
    }
    fes_proto_msg ready, c = cfg ? *cfg : config(20.0, 100.0, 0, 0);
    if (fes_plant_configure(pl, &c, &ready, &err) != FES_OK)
        fail_msg("configure: %s", err.msg);
    return pl;
}

/* Ticks j0 .. j1 (inclusive) with nothing from the controller; the forces
 * sent into f[seq] (NULL: dropped). Returns how many were sent. */
static size_t ticks(fes_plant *pl, uint64_t j0, uint64_t j1, double *f)
{
    size_t sent = 0;
    for (uint64_t j = j0; j <= j1; j++) {
        double t;
        fes_plant_sample acq;
        if (fes_plant_begin_tick(pl, j, &t) < 0 || fes_plant_end_tick(pl, &acq) < 0)
            break;
        assert_true(acq.seq == j && acq.t_ms == t);
        fes_proto_msg m;
        while (fes_plant_next_force(pl, &m) == 1) {
            assert_int_equal(m.kind, FES_PROTO_FORCE);
            if (f)
                f[m.u.force.seq] = m.u.force.force_n;
            fes_plant_force_sent(pl);
            sent++;
        }
    }
    return sent;
}

/* Tick j with message m fed after the wait. */
static int tick_with(fes_plant *pl, uint64_t j, const fes_proto_msg *m)
{
    double t;
    fes_plant_sample acq;
    assert_int_equal(fes_plant_begin_tick(pl, j, &t), FES_OK);
    int rc = fes_plant_on_msg(pl, m, t);
    if (rc < 0)
        return rc;
    rc = fes_plant_end_tick(pl, &acq);
    fes_proto_msg f;
    while (fes_plant_next_force(pl, &f) == 1)
        fes_plant_force_sent(pl);
    return rc;
}

/* ---- the opening ---- */

static void configure_checks_the_device(void **state)
{
    (void)state;
    fes_params p = preset("paper"), w = preset("ding2007");
    fes_plant_options o;
    fes_plant_options_init(&o);
    o.i_max_ma = 100.0;
    o.width_min_us = 50.0;
    o.width_max_us = 400.0;
    fes_plant *pl = fes_plant_alloc(), *pw = fes_plant_alloc();
    assert_non_null(pl);
    assert_non_null(pw);
    fes_error err;
    assert_int_equal(fes_plant_set(pl, &p, &o, &err), FES_OK);
    assert_int_equal(fes_plant_set(pw, &w, &o, &err), FES_OK);
    fes_proto_msg ready, c = config(20.0, 130.0, 0, 0);
    assert_int_equal(fes_plant_configure(pl, &c, &ready, &err), FES_EINVAL);
    assert_string_equal(err.msg, "current limit 130 mA is above this device's 100 mA");
    c = config(20.0, 100.0, 0, 0);
    c.u.config.speed = 2.0;
    assert_int_equal(fes_plant_configure(pl, &c, &ready, &err), FES_EINVAL);
    assert_string_equal(err.msg, "speed 2 differs from this plant's 1");
    c = config(20.0, 100.0, 20, 500);
    assert_int_equal(fes_plant_configure(pl, &c, &ready, &err), FES_EINVAL);
    assert_string_equal(err.msg, "widths for a model whose force does not depend on the width "
                                 "(no width block)");
    assert_int_equal(fes_plant_configure(pw, &c, &ready, &err), FES_EINVAL);
    assert_string_equal(err.msg, "widths 20 to 500 us are outside this device's 50 to 400 us");
    /* accepted: the ready names the device's widths only when asked */
    c = config(25.0, 90.0, 100, 300);
    assert_int_equal(fes_plant_configure(pw, &c, &ready, &err), FES_OK);
    assert_int_equal(ready.kind, FES_PROTO_READY);
    assert_true(ready.u.ready.rate_hz == 1000.0 && ready.u.ready.i_max_ma == 100.0);
    assert_true(ready.u.ready.width_min_us == 50.0 && ready.u.ready.width_max_us == 400.0);
    assert_true(fes_plant_widths(pw) && fes_plant_late_max_ms(pw) == 25.0);
    assert_int_equal(fes_plant_check_ready(&c, &ready, NULL, NULL, &err), FES_OK);
    c = config(20.0, 90.0, 0, 0);
    assert_int_equal(fes_plant_configure(pl, &c, &ready, &err), FES_OK);
    assert_true(ready.u.ready.width_max_us == 0.0 && !fes_plant_widths(pl));
    assert_int_equal(fes_plant_check_ready(&c, &ready, NULL, NULL, &err), FES_OK);
    /* the largest pulse within the charge per phase: 100 mA for 700 us is 70 uC */
    o.pulse_width_us = 700.0;
    assert_int_equal(fes_plant_set(pl, &p, &o, &err), FES_OK);
    c = config(20.0, 100.0, 0, 0);
    assert_int_equal(fes_plant_configure(pl, &c, &ready, &err), FES_EINVAL);
    assert_string_equal(err.msg, "current limit 100 mA for 700 us is 70 uC per phase, above this "
                                 "device's 65 uC");
    c = config(20.0, 90.0, 0, 0);
    assert_int_equal(fes_plant_configure(pl, &c, &ready, &err), FES_OK);
    o.pulse_width_us = 500.0;
    /* widths and a simulated stimulator do not mix */
    o.external_pulses = 1;
    assert_int_equal(fes_plant_set(pw, &w, &o, &err), FES_OK);
    c = config(25.0, 90.0, 100, 300);
    assert_int_equal(fes_plant_configure(pw, &c, &ready, &err), FES_EINVAL);
    assert_string_equal(err.msg, "widths over this link: its pulses go to the simulated stimulator");
    fes_plant_free(pl);
    fes_plant_free(pw);
    fes_plant_free(NULL);
}

static void check_ready_is_the_controllers_side(void **state)
{
    (void)state;
    fes_error err;
    fes_proto_msg c = config(20.0, 100.0, 20, 500), r;
    memset(&r, 0, sizeof r);
    r.kind = FES_PROTO_READY;
    r.u.ready.rate_hz = 1000.0;
    r.u.ready.i_max_ma = 130.0;
    assert_int_equal(fes_plant_check_ready(&c, &r, NULL, NULL, &err), FES_EINVAL);
    assert_string_equal(err.msg, "its ready names no widths: it would not play the widths sent");
    r.u.ready.width_min_us = 30.0;
    r.u.ready.width_max_us = 500.0;
    assert_int_equal(fes_plant_check_ready(&c, &r, "--width-min", "--width-max", &err),
                     FES_EINVAL);
    assert_string_equal(err.msg,
                        "its widths 30 to 500 us do not cover --width-min 20 to --width-max 500 us");
    c = config(20.0, 100.0, 0, 0);
    assert_int_equal(fes_plant_check_ready(&c, &r, NULL, NULL, &err), FES_EINVAL);
    assert_string_equal(err.msg, "its ready names widths, the configuration none");
}

static void options_are_checked_with_the_callers_names(void **state)
{
    (void)state;
    static const char *const names[FES_PLANT_OPT_COUNT] = {"--rate",      "--i-max",
                                                           "--width-min", "--width-max",
                                                           "--loss",      "--delay"};
    fes_plant_options o;
    fes_error err;
    fes_plant_options_init(&o);
    assert_int_equal(fes_plant_options_check(&o, names, &err), FES_OK);
    o.loss = 1.0;
    assert_int_equal(fes_plant_options_check(&o, names, &err), FES_EINVAL);
    assert_string_equal(err.msg, "--loss: 1 must be below 1");
    assert_int_equal(fes_plant_options_check(&o, NULL, &err), FES_EINVAL);
    assert_string_equal(err.msg, "loss: 1 must be below 1");
    fes_plant_options_init(&o);
    o.rate_hz = 2e6;
    assert_int_equal(fes_plant_options_check(&o, names, &err), FES_EINVAL);
    assert_string_equal(err.msg, "--rate is above the protocol's 1e+06");
    fes_plant_options_init(&o);
    o.width_min_us = 300.0;
    o.width_max_us = 200.0;
    assert_int_equal(fes_plant_options_check(&o, names, &err), FES_EINVAL);
    assert_string_equal(err.msg, "--width-min 300 us is above --width-max 200 us");
    o.width_max_us = 400.5;
    assert_int_equal(fes_plant_options_check(&o, names, &err), FES_EINVAL);
    assert_string_equal(err.msg, "--width-max: 400.5 is not a whole number of us in 1-10000");
    fes_plant_options_init(&o);
    o.delay_ms = 2e6;
    assert_int_equal(fes_plant_options_check(&o, names, &err), FES_EINVAL);
    assert_string_equal(err.msg, "--delay: 2e+06 ms is more than a million samples");
    fes_plant_options_init(&o);
    o.noise_sd_n = FES_NAN;
    assert_int_equal(fes_plant_options_check(&o, names, &err), FES_EINVAL);
    fes_plant_options_init(&o);
    o.late_max_ms = -1.0;
    assert_int_equal(fes_plant_options_check(&o, names, &err), FES_EINVAL);
}

/* ---- the session ---- */

/* Commands sent ahead of their time fire at it: the samples are the
 * simulator's force on the 1 ms grid, bit for bit. */
static void on_time_pulses_are_the_simulator(void **state)
{
    (void)state;
    logbook b;
    fes_plant *pl = plant_of("paper", NULL, &b, NULL);
    enum { N = 300 };
    double f[N + 1];
    /* the reference: fes_sim stopped on the grid, pulses of 40 mA every 20 ms */
    fes_params p = preset("paper");
    fes_sim s;
    assert_int_equal(fes_sim_init(&s, &p, 0.0, NULL), FES_OK);
    double ref[N + 1];
    const double scale = fes_ctl_scale_for(&p, FES_CONTROL_I_IDENT_DEFAULT_MA, 40.0);
    for (int j = 0; j <= N; j++) {
        assert_int_equal(fes_sim_advance(&s, (double)j), FES_OK);
        if (j % 20 == 0 && j > 0 && j < N)
            assert_int_equal(fes_sim_pulse(&s, scale), FES_OK);
        ref[j] = fes_sim_force(&s);
    }
    /* each command arrives 5 ms before its time */
    uint64_t k = 0;
    for (uint64_t j = 0; j <= N; j++) {
        double t;
        fes_plant_sample acq;
        assert_int_equal(fes_plant_begin_tick(pl, j, &t), FES_OK);
        if ((j + 5) % 20 == 0 && j + 5 < N) {
            fes_proto_msg m = pulse(k++, (double)(j + 5), 40.0, 1, 0);
            assert_int_equal(fes_plant_on_msg(pl, &m, t), FES_OK);
        }
        assert_int_equal(fes_plant_end_tick(pl, &acq), FES_OK);
        fes_proto_msg m;
        assert_int_equal(fes_plant_next_force(pl, &m), 1);
        assert_true(m.u.force.seq == j && m.u.force.t_ms == t);
        f[j] = m.u.force.force_n;
        fes_plant_force_sent(pl);
        assert_int_equal(fes_plant_next_force(pl, &m), 0);
    }
    for (int j = 0; j <= N; j++)
        if (f[j] != ref[j])
            fail_msg("sample %d: %a N, the simulator %a N", j, f[j], ref[j]);
    fes_plant_stats st;
    fes_plant_get_stats(pl, &st);
    assert_int_equal(st.applied, 14);
    assert_int_equal(st.late, 0);
    assert_int_equal(st.sent, N + 1);
    assert_int_equal(b.n, 14);
    for (size_t i = 0; i < b.n; i++) {
        assert_int_equal(b.e[i].status, FES_PLANT_ON_TIME);
        assert_true(b.e[i].applied_ms == b.e[i].t_ms && b.e[i].late_ms == 0.0);
        assert_true(b.e[i].scale == scale && b.e[i].width_us == 500.0);
    }
    assert_string_equal(fes_plant_status_name(FES_PLANT_ON_TIME), "on_time");
    assert_string_equal(fes_plant_status_name(99), "?");
    fes_plant_free(pl);
}

static void late_commands_fire_at_once_or_drop(void **state)
{
    (void)state;
    logbook b;
    fes_plant_options o;
    fes_plant_options_init(&o);
    o.late_max_ms = 15.0;
    fes_plant *pl = plant_of("paper", &o, &b, NULL);
    ticks(pl, 0, 109, NULL);
    /* 9 ms late (the model is at 109, the last sample's time): fired now */
    fes_proto_msg m = pulse(0, 100.0, 40.0, 1, 0);
    assert_int_equal(tick_with(pl, 110, &m), FES_OK);
    ticks(pl, 111, 139, NULL);
    /* 19 ms late: dropped */
    m = pulse(1, 120.0, 40.0, 1, 0);
    assert_int_equal(tick_with(pl, 140, &m), FES_OK);
    assert_int_equal(b.n, 2);
    assert_int_equal(b.e[0].status, FES_PLANT_LATE);
    assert_true(b.e[0].applied_ms == 109.0 && b.e[0].late_ms == 9.0);
    assert_int_equal(b.e[1].status, FES_PLANT_DROPPED);
    assert_true(isnan(b.e[1].applied_ms) && b.e[1].late_ms == 19.0);
    fes_plant_stats st;
    fes_plant_get_stats(pl, &st);
    assert_true(st.applied == 1 && st.late == 1 && st.dropped == 1);
    /* the default late limit is the config's period */
    fes_plant *p2 = plant_of("paper", NULL, NULL, NULL);
    assert_true(fes_plant_late_max_ms(p2) == 20.0 && fes_plant_period_ms(p2) == 20.0);
    fes_plant_free(p2);
    fes_plant_free(pl);
}

static void zero_stop_and_error_cancel_the_queue(void **state)
{
    (void)state;
    logbook b;
    fes_plant *pl = plant_of("paper", NULL, &b, NULL);
    ticks(pl, 0, 9, NULL);
    fes_proto_msg m = pulse(0, 40.0, 40.0, 1, 0);
    assert_int_equal(tick_with(pl, 10, &m), FES_OK);
    m = pulse(1, 60.0, 40.0, 1, 0);
    assert_int_equal(tick_with(pl, 11, &m), FES_OK);
    m = pulse(2, 60.0, 0.0, 0, 0); /* the zero command */
    assert_int_equal(tick_with(pl, 12, &m), FES_OK);
    assert_int_equal(b.n, 3);
    assert_true(b.e[0].status == FES_PLANT_CANCELLED && b.e[1].status == FES_PLANT_CANCELLED);
    assert_true(b.e[2].status == FES_PLANT_ZERO && b.e[2].scale == 0.0 && isnan(b.e[2].width_us));
    m = pulse(3, 80.0, 40.0, 1, 0);
    assert_int_equal(tick_with(pl, 13, &m), FES_OK);
    fes_proto_msg stop;
    memset(&stop, 0, sizeof stop);
    stop.kind = FES_PROTO_STOP;
    strcpy(stop.u.stop.reason, "complete");
    assert_int_equal(tick_with(pl, 14, &stop), FES_ESTATE);
    assert_int_equal(fes_plant_get_end(pl), FES_PLANT_END_STOP);
    assert_string_equal(fes_plant_message(pl), "stopped by the controller (complete)");
    assert_null(fes_plant_reply(pl));
    assert_int_equal(b.e[3].status, FES_PLANT_CANCELLED);
    fes_plant_stats st;
    fes_plant_get_stats(pl, &st);
    assert_true(st.cancelled == 3 && st.zeros == 1 && st.applied == 0);
    /* over: nothing more happens, the first cause stays */
    double t;
    assert_int_equal(fes_plant_begin_tick(pl, 15, &t), FES_ESTATE);
    assert_int_equal(fes_plant_on_signal(pl, 2), FES_ESTATE);
    assert_int_equal(fes_plant_get_end(pl), FES_PLANT_END_STOP);
    assert_int_equal(fes_plant_signal(pl), 0);
    fes_plant_free(pl);

    pl = plant_of("paper", NULL, &b, NULL);
    fes_proto_msg e;
    memset(&e, 0, sizeof e);
    e.kind = FES_PROTO_ERROR;
    strcpy(e.u.error.code, "fault");
    strcpy(e.u.error.text, "sensor");
    assert_int_equal(tick_with(pl, 0, &e), FES_ESTATE);
    assert_int_equal(fes_plant_get_end(pl), FES_PLANT_END_PEER_ERROR);
    assert_string_equal(fes_plant_message(pl), "the controller reported an error: fault sensor");
    assert_string_equal(fes_plant_end_name(fes_plant_get_end(pl)), "controller_error");
    fes_plant_free(pl);
}

/* A pulse that breaks a rule ends the session with the reply to send. */
static void expect_protocol(fes_plant *pl, const fes_proto_msg *m, const char *reply)
{
    double t;
    assert_int_equal(fes_plant_begin_tick(pl, 1, &t), FES_OK);
    assert_int_equal(fes_plant_on_msg(pl, m, t), FES_ESTATE);
    assert_int_equal(fes_plant_get_end(pl), FES_PLANT_END_PROTOCOL);
    if (strcmp(fes_plant_reply(pl), reply) != 0)
        fail_msg("reply '%s', expected '%s'", fes_plant_reply(pl), reply);
    char msg[512];
    snprintf(msg, sizeof msg, "protocol error from the controller: %s", reply);
    assert_string_equal(fes_plant_message(pl), msg);
    fes_plant_free(pl);
}

static void broken_pulses_are_protocol_errors(void **state)
{
    (void)state;
    fes_proto_msg m = pulse(0, 20.0, 120.0, 1, 0), c;
    expect_protocol(plant_of("paper", NULL, NULL, NULL), &m,
                    "pulse 0: 120 mA is above the limit (100 mA)");
    m = pulse(0, 20.0, 40.0, 1, 0);
    m.u.pulse.voltage_v = 4.0;
    expect_protocol(plant_of("paper", NULL, NULL, NULL), &m,
                    "pulse 0: voltage given does not match 40 mA x none V/mA");
    m = pulse(0, 20.0, 40.0, 1, 300);
    expect_protocol(plant_of("paper", NULL, NULL, NULL), &m,
                    "pulse 0 has a width (300 us) but the configuration named none");
    c = config(20.0, 100.0, 100, 400);
    m = pulse(0, 20.0, 40.0, 1, 0);
    expect_protocol(plant_of("ding2007", NULL, NULL, &c), &m,
                    "pulse 0 has no width but the configuration named widths");
    m = pulse(0, 20.0, 40.0, 1, 450);
    expect_protocol(plant_of("ding2007", NULL, NULL, &c), &m,
                    "pulse 0: width 450 us is outside 100 to 400 us");
    fes_proto_msg start;
    memset(&start, 0, sizeof start);
    start.kind = FES_PROTO_START;
    expect_protocol(plant_of("paper", NULL, NULL, NULL), &start,
                    "unexpected 'start' during the session");
    fes_plant_options o;
    fes_plant_options_init(&o);
    o.external_pulses = 1;
    m = pulse(0, 20.0, 40.0, 1, 0);
    expect_protocol(plant_of("paper", &o, NULL, NULL), &m,
                    "pulse commands go to the simulated stimulator, not over this link");

    /* a second pulse at one instant; a queue over its bound */
    fes_plant *pl = plant_of("paper", NULL, NULL, NULL);
    double t;
    assert_int_equal(fes_plant_begin_tick(pl, 0, &t), FES_OK);
    m = pulse(0, 20.0, 40.0, 1, 0);
    assert_int_equal(fes_plant_on_msg(pl, &m, t), FES_OK);
    m = pulse(1, 20.0, 40.0, 1, 0);
    expect_protocol(pl, &m, "pulse 1: a second pulse at 20 ms");
    pl = plant_of("paper", NULL, NULL, NULL);
    assert_int_equal(fes_plant_begin_tick(pl, 0, &t), FES_OK);
    for (uint64_t k = 0; k < FES_PLANT_PENDING_MAX; k++) {
        m = pulse(k, 20.0 * (double)(k + 1), 40.0, 1, 0);
        assert_int_equal(fes_plant_on_msg(pl, &m, t), FES_OK);
    }
    m = pulse(FES_PLANT_PENDING_MAX, 1000.0, 40.0, 1, 0);
    expect_protocol(pl, &m, "more than 16 pulses waiting for their time");
}

static void duplicates_and_old_numbers_are_ignored(void **state)
{
    (void)state;
    logbook b;
    fes_plant *pl = plant_of("paper", NULL, &b, NULL);
    fes_proto_msg m = pulse(5, 20.0, 40.0, 1, 0);
    assert_int_equal(tick_with(pl, 0, &m), FES_OK);
    assert_int_equal(tick_with(pl, 1, &m), FES_OK);
    m = pulse(4, 40.0, 40.0, 1, 0);
    assert_int_equal(tick_with(pl, 2, &m), FES_OK);
    ticks(pl, 3, 30, NULL);
    fes_plant_stats st;
    fes_plant_get_stats(pl, &st);
    assert_true(st.duplicates == 1 && st.olds == 1 && st.applied == 1);
    assert_int_equal(b.n, 3);
    assert_true(b.e[0].status == FES_PLANT_DUPLICATE && b.e[1].status == FES_PLANT_OLD);
    assert_true(b.e[2].status == FES_PLANT_ON_TIME && b.e[2].k == 5);
    assert_int_equal(fes_plant_get_end(pl), FES_PLANT_RUNNING);
    fes_plant_free(pl);
}

static void the_sensor_delays_and_loses_samples(void **state)
{
    (void)state;
    fes_plant_options o;
    fes_plant_options_init(&o);
    o.delay_ms = 5.0;
    fes_plant *pl = plant_of("paper", &o, NULL, NULL);
    /* sample 0 at once; then sample j at tick j + 5 */
    for (uint64_t j = 0; j <= 20; j++) {
        double t;
        fes_plant_sample acq;
        assert_int_equal(fes_plant_begin_tick(pl, j, &t), FES_OK);
        assert_int_equal(fes_plant_end_tick(pl, &acq), FES_OK);
        fes_proto_msg m;
        size_t n = 0;
        while (fes_plant_next_force(pl, &m) == 1) {
            if (j == 0)
                assert_true(m.u.force.seq == 0);
            else
                assert_true(m.u.force.seq + 5 == j);
            fes_plant_force_sent(pl);
            n++;
        }
        assert_int_equal(n, j == 0 || j >= 6 ? 1 : 0);
    }
    fes_plant_free(pl);

    fes_plant_options_init(&o);
    o.loss = 0.5;
    o.noise_sd_n = 1.0;
    o.seed = 7;
    pl = plant_of("paper", &o, NULL, NULL);
    size_t lost = 0, noisy = 0;
    for (uint64_t j = 0; j < 1000; j++) {
        double t;
        fes_plant_sample acq;
        assert_int_equal(fes_plant_begin_tick(pl, j, &t), FES_OK);
        assert_int_equal(fes_plant_end_tick(pl, &acq), FES_OK);
        if (j == 0)
            assert_true(acq.sent);
        lost += !acq.sent;
        noisy += acq.measured_n != acq.force_n;
        fes_proto_msg m;
        int got = fes_plant_next_force(pl, &m);
        assert_int_equal(got, acq.sent);
        if (got) {
            assert_true(m.u.force.force_n == acq.measured_n);
            fes_plant_force_sent(pl);
        }
    }
    fes_plant_stats st;
    fes_plant_get_stats(pl, &st);
    assert_true(st.lost == lost && st.sent + st.lost == 1000);
    assert_true(lost > 400 && lost < 600);
    assert_true(noisy == 1000);
    fes_plant_free(pl);
}

/* The angle extension: the config asks, the ready agrees, then every tick
 * gives its force line and its angle line (the simulator's angle, number
 * j); a session that did not ask gets the force lines of before. */
static void the_angle_goes_only_when_asked(void **state)
{
    (void)state;
    fes_params p = preset("ding2003"), knee = p;
    assert_int_equal(fes_joint_preset("knee", &knee.joint), FES_OK);
    knee.has_joint = 1;
    fes_plant_options o;
    fes_plant_options_init(&o);
    o.loss = 0.3;
    o.seed = 3;
    o.delay_ms = 2.0;
    fes_plant *pl = fes_plant_alloc(), *iso = fes_plant_alloc();
    assert_non_null(pl);
    assert_non_null(iso);
    fes_error err;
    assert_int_equal(fes_plant_set(pl, &knee, &o, &err), FES_OK);
    assert_int_equal(fes_plant_set(iso, &p, &o, &err), FES_OK);
    fes_proto_msg ready, c = config(25.0, 100.0, 0, 0);
    c.u.config.angle = 1;
    /* a muscle without a joint has no angle to give */
    assert_int_equal(fes_plant_configure(iso, &c, &ready, &err), FES_EINVAL);
    assert_string_equal(err.msg,
                        "the angle of a model without a joint (no joint block): nothing moves");
    assert_int_equal(fes_plant_configure(pl, &c, &ready, &err), FES_OK);
    assert_true(ready.u.ready.angle == 1 && fes_plant_angle(pl));
    assert_int_equal(fes_plant_check_ready(&c, &ready, NULL, NULL, &err), FES_OK);
    /* the controller's side: each half of the agreement needs the other */
    fes_proto_msg r2 = ready;
    r2.u.ready.angle = 0;
    assert_int_equal(fes_plant_check_ready(&c, &r2, NULL, NULL, &err), FES_EINVAL);
    assert_string_equal(err.msg, "its ready does not offer the angle: it would not stream the angle");
    fes_proto_msg c0 = config(25.0, 100.0, 0, 0);
    assert_int_equal(fes_plant_check_ready(&c0, &ready, NULL, NULL, &err), FES_EINVAL);
    assert_string_equal(err.msg, "its ready offers the angle, the configuration asked for none");
    /* the lines: force j (unless lost), then angle j, behind the delay */
    fes_sim ref;
    assert_int_equal(fes_sim_init(&ref, &knee, 0, &err), FES_OK);
    uint64_t want = 0;
    size_t lost = 0, forces = 0;
    double theta[300];
    for (uint64_t j = 0; j < 300; j++) {
        double t;
        fes_plant_sample acq;
        fes_proto_msg pm = pulse(j / 25, (double)(j / 25) * 25.0, 60.0, 1, 0);
        assert_int_equal(fes_plant_begin_tick(pl, j, &t), FES_OK);
        if (j % 25 == 0)
            assert_int_equal(fes_plant_on_msg(pl, &pm, t), FES_OK);
        assert_int_equal(fes_plant_end_tick(pl, &acq), FES_OK);
        lost += !acq.sent;
        fes_proto_msg m;
        int force_next = 1;
        while (fes_plant_next_force(pl, &m) == 1) {
            if (m.kind == FES_PROTO_FORCE) {
                assert_true(force_next && m.u.force.seq == want);
                force_next = 0;
                forces++;
            } else {
                assert_int_equal(m.kind, FES_PROTO_ANGLE);
                assert_true(m.u.angle.seq == want && m.u.angle.t_ms == (double)want);
                force_next = 1;
                want++;
            }
            fes_plant_force_sent(pl);
        }
        /* sample 0 at once, then j - 2 */
        assert_true(want == (j < 2 ? 1 : j - 1));
        theta[j] = acq.theta_deg;
        /* the angles are the simulator's on the same pulses (0, 25, ... ms) */
        if (j % 25 == 0) {
            assert_int_equal(fes_sim_advance(&ref, (double)j), FES_OK);
            assert_int_equal(fes_sim_pulse(&ref, fes_ctl_scale_for(&knee, o.i_ident_ma, 60.0)),
                             FES_OK);
        }
        assert_int_equal(fes_sim_advance(&ref, (double)j), FES_OK);
        assert_true(fabs(fes_sim_theta_deg(&ref) - theta[j]) <= 1e-12 * fabs(theta[j]));
    }
    /* the knee moved: the angle lines carry something */
    assert_true(theta[299] < theta[0] - 10);
    fes_plant_stats st;
    fes_plant_get_stats(pl, &st);
    assert_true(lost > 50 && st.lost == lost && st.sent == forces && st.angles_sent == want);
    assert_true(st.angles_sent == 298 && st.sent < want && st.sent + st.lost >= want);
    fes_plant_free(pl);
    /* a controller that does not ask: force lines only, as before */
    o.loss = 0;
    assert_int_equal(fes_plant_set(iso, &knee, &o, &err), FES_OK);
    assert_int_equal(fes_plant_configure(iso, &c0, &ready, &err), FES_OK);
    assert_true(ready.u.ready.angle == 0 && !fes_plant_angle(iso));
    assert_int_equal(ticks(iso, 0, 50, NULL), 49);
    fes_plant_get_stats(iso, &st);
    assert_true(st.angles_sent == 0);
    /* an angle line from the controller is out of place */
    fes_proto_msg a;
    memset(&a, 0, sizeof a);
    a.kind = FES_PROTO_ANGLE;
    assert_int_equal(tick_with(iso, 51, &a), FES_ESTATE);
    assert_int_equal(fes_plant_get_end(iso), FES_PLANT_END_PROTOCOL);
    assert_string_equal(fes_plant_reply(iso), "unexpected 'angle' during the session");
    fes_plant_free(iso);
}

static void a_stimulators_pulses_fire_at_their_time(void **state)
{
    (void)state;
    logbook b;
    fes_plant_options o;
    fes_plant_options_init(&o);
    o.external_pulses = 1;
    fes_plant *pl = plant_of("ding2007", &o, &b, NULL);
    ticks(pl, 0, 20, NULL);
    /* fired at 12 ms, seen after the model passed 20: into it at 20 (late 8) */
    assert_int_equal(fes_plant_on_fired(pl, 12.0, 40.0, 300.0, 21.0), FES_OK);
    /* and one at the same instant: dropped */
    assert_int_equal(fes_plant_on_fired(pl, 13.0, 40.0, 300.0, 21.0), FES_OK);
    /* one ahead of the model: at its own time */
    assert_int_equal(fes_plant_on_fired(pl, 25.0, 40.0, 250.0, 30.0), FES_OK);
    assert_int_equal(b.n, 3);
    assert_true(b.e[0].status == FES_PLANT_LATE && b.e[0].applied_ms == 20.0 &&
                b.e[0].late_ms == 8.0 &&
                b.e[0].width_us == 300.0 && b.e[0].k == 0);
    assert_true(b.e[1].status == FES_PLANT_DROPPED && b.e[1].k == 1);
    assert_true(b.e[2].status == FES_PLANT_ON_TIME && b.e[2].applied_ms == 25.0 &&
                b.e[2].width_us == 250.0);
    assert_true(fes_plant_time_ms(pl) == 25.0);
    fes_plant_free(pl);
}

static void the_clock_ends_and_transport_faults(void **state)
{
    (void)state;
    fes_plant *pl = plant_of("paper", NULL, NULL, NULL);
    double t;
    assert_int_equal(fes_plant_begin_tick(pl, (uint64_t)1e9 + 1, &t), FES_ESTATE);
    assert_int_equal(fes_plant_get_end(pl), FES_PLANT_END_CLOCK);
    assert_string_equal(fes_plant_message(pl), "the plant's clock reached 1000000000 ms");
    fes_plant_free(pl);
    pl = plant_of("paper", NULL, NULL, NULL);
    assert_int_equal(fes_plant_abort(pl, FES_PLANT_END_PEER_LOST, "end of stream"), FES_OK);
    assert_string_equal(fes_plant_message(pl), "controller lost: end of stream");
    assert_int_equal(fes_plant_abort(pl, FES_PLANT_END_PROTOCOL, "x"), FES_ESTATE);
    assert_null(fes_plant_reply(pl));
    fes_plant_free(pl);
    pl = plant_of("paper", NULL, NULL, NULL);
    assert_int_equal(fes_plant_on_signal(pl, 15), FES_OK);
    assert_int_equal(fes_plant_signal(pl), 15);
    assert_string_equal(fes_plant_message(pl), "stopped by signal 15");
    fes_plant_free(pl);
}

static void failed_allocations_leave_nothing(void **state)
{
    (void)state;
    fes_params p = preset("paper");
    fes_plant_options o;
    fes_plant_options_init(&o);
    o.noise_sd_n = 1.0;
    o.loss = 0.1;
    fes_error err;
    for (size_t k = 1; k < 10; k++) {
        fes_alloc_fail_at(k);
        fes_plant *pl = fes_plant_alloc();
        int rc = pl ? fes_plant_set(pl, &p, &o, &err) : FES_ENOMEM;
        fes_alloc_fail_at(0);
        assert_true(rc == FES_OK || rc == FES_ENOMEM);
        fes_plant_free(pl);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(configure_checks_the_device),
        cmocka_unit_test(check_ready_is_the_controllers_side),
        cmocka_unit_test(options_are_checked_with_the_callers_names),
        cmocka_unit_test(on_time_pulses_are_the_simulator),
        cmocka_unit_test(late_commands_fire_at_once_or_drop),
        cmocka_unit_test(zero_stop_and_error_cancel_the_queue),
        cmocka_unit_test(broken_pulses_are_protocol_errors),
        cmocka_unit_test(duplicates_and_old_numbers_are_ignored),
        cmocka_unit_test(the_sensor_delays_and_loses_samples),
        cmocka_unit_test(the_angle_goes_only_when_asked),
        cmocka_unit_test(a_stimulators_pulses_fire_at_their_time),
        cmocka_unit_test(the_clock_ends_and_transport_faults),
        cmocka_unit_test(failed_allocations_leave_nothing),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
