/*
 * test_stim.c - the stimulator limits and the two state machines of
 * fes/stim.h driven against each other on a fake clock: property tests of
 * fes_stim_check over random values (NaN, inf, negative, huge), sessions
 * on both protocols (handshake first, one command per pulse with the
 * checked current and width, keep-alive, the stop at the end), every
 * injected fault (SM2 electrode, emergency, module; SM4 electrode), a
 * garbled byte, a device that stops acknowledging, a lost link, the
 * caller's fault, a refused pulse, the device's watchdog, and no
 * allocation in a session.
 *
 * A recorder decodes every byte the driver sends and checks, after the
 * fact, what an outside observer would: no gap over 1200 ms, nothing above
 * the limits, after a fault no command with a current, then the stop.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fes/stim.h"
#include "fes_internal.h"
#include "test_util.h"

/* ---------------- limits ---------------- */

static double random_value(void)
{
    switch (rand() % 10) {
    case 0: return FES_NAN;
    case 1: return (rand() & 1) ? FES_INF : -FES_INF;
    case 2: return -(double)rand() / RAND_MAX * 200;
    case 3: return (double)rand() * 1e6;
    default: return (double)rand() / RAND_MAX * 700;
    }
}

static void check_property(void **state)
{
    (void)state;
    srand(99);
    fes_stim_limits lim;
    for (int i = 0; i < 200000; i++) {
        fes_stim_limits_default(&lim);
        if (i % 3 == 0)
            lim.current_max_ma = (double)(rand() % 1301) / 10; /* 0-130 mA */
        if (i % 5 == 0)
            lim.charge_max_uc = (double)(rand() % 651) / 10;
        fes_stim_proto proto = (i & 1) ? FES_STIM_SM4 : FES_STIM_SM2;
        unsigned ch = (unsigned)(rand() % 11);
        double ma = random_value(), w = random_value() * (rand() % 2 ? 1 : 0.8);
        double prev = (rand() % 3) ? FES_NAN : -(double)(rand() % 12);
        fes_stim_pulse p = {99, 99, -1};
        fes_error err;
        int rc = fes_stim_check(&lim, proto, ch, ma, w, 0.0, prev, &p, &err);
        uint8_t frame[FES_SM4_FRAME_MAX];
        if (rc < 0) {
            assert_int_equal(rc, FES_ERANGE);
            assert_true(err.msg[0] != '\0');
            assert_int_equal(p.channel, 99); /* untouched */
            continue;
        }
        double step = fes_stim_step_ma(proto);
        assert_true(isfinite(ma) && ma >= 0 && ma <= lim.current_max_ma);
        assert_true(p.current_ma >= 0 && p.current_ma <= lim.current_max_ma);
        assert_true(fmod(p.current_ma, step) == 0);
        assert_true(fabs(p.current_ma - ma) < step); /* nearest, or one step below */
        assert_true(p.width_us >= 20 && p.width_us <= 500);
        assert_true(fabs(p.width_us - w) <= 0.5);
        assert_true(p.current_ma * p.width_us / 1000 <= lim.charge_max_uc);
        assert_true(ch >= 1 && ch <= 8);
        assert_true(isnan(prev) || -prev >= 8);
        assert_true(fes_stim_encode_pulse(proto, 1, &p, frame, sizeof frame) > 0);
    }
}

static void check_rounding_and_refusals(void **state)
{
    (void)state;
    fes_stim_limits lim;
    fes_stim_limits_default(&lim);
    fes_stim_pulse p;
    fes_error err;
    assert_int_equal(fes_stim_check(&lim, FES_STIM_SM4, 1, 20.26, 300.4, 0, FES_NAN, &p, &err),
                     FES_OK);
    assert_true(p.current_ma == 20.5 && p.width_us == 300);
    assert_int_equal(fes_stim_check(&lim, FES_STIM_SM2, 1, 20.26, 300, 0, FES_NAN, &p, &err),
                     FES_OK);
    assert_true(p.current_ma == 20);
    /* the nearest step not above the limit */
    lim.current_max_ma = 59.7;
    assert_int_equal(fes_stim_check(&lim, FES_STIM_SM2, 1, 59.7, 300, 0, FES_NAN, &p, &err),
                     FES_OK);
    assert_true(p.current_ma == 59);
    assert_int_equal(fes_stim_check(&lim, FES_STIM_SM4, 1, 59.7, 300, 0, FES_NAN, &p, &err),
                     FES_OK);
    assert_true(p.current_ma == 59.5);
    assert_int_equal(fes_stim_check(&lim, FES_STIM_SM2, 1, 59.71, 300, 0, FES_NAN, &p, &err),
                     FES_ERANGE);
    fes_stim_limits_default(&lim);
    /* 130 mA at 500 us is 65 uC: allowed; the charge limit lowered: not */
    assert_int_equal(fes_stim_check(&lim, FES_STIM_SM2, 8, 130, 500, 0, FES_NAN, &p, &err),
                     FES_OK);
    lim.charge_max_uc = 50;
    assert_int_equal(fes_stim_check(&lim, FES_STIM_SM2, 8, 130, 500, 0, FES_NAN, &p, &err),
                     FES_ERANGE);
    assert_non_null(strstr(err.msg, "charge"));
    fes_stim_limits_default(&lim);
    assert_int_equal(fes_stim_check(&lim, FES_STIM_SM2, 1, 10, 300, 7.9, 0, &p, &err), FES_ERANGE);
    assert_int_equal(fes_stim_check(&lim, FES_STIM_SM2, 1, 10, 300, 8, 0, &p, &err), FES_OK);
    assert_int_equal(fes_stim_check(&lim, FES_STIM_SM2, 0, 10, 300, 8, 0, &p, &err), FES_ERANGE);
    assert_int_equal(fes_stim_check(&lim, FES_STIM_SM2, 9, 10, 300, 8, 0, &p, &err), FES_ERANGE);
    assert_int_equal(fes_stim_check(&lim, FES_STIM_SM2, 1, 10, 19.4, 8, 0, &p, &err), FES_ERANGE);
    assert_int_equal(fes_stim_check(&lim, FES_STIM_SM2, 1, 10, 500.6, 8, 0, &p, &err), FES_ERANGE);
    assert_int_equal(fes_stim_check(&lim, FES_STIM_SM2, 1, -0.1, 300, 8, 0, &p, &err), FES_ERANGE);
    /* limits cannot be loosened */
    lim.current_max_ma = 131;
    assert_int_equal(fes_stim_limits_validate(&lim, &err), FES_EINVAL);
    fes_stim_limits_default(&lim);
    lim.width_max_us = 600;
    assert_int_equal(fes_stim_limits_validate(&lim, &err), FES_EINVAL);
    fes_stim_limits_default(&lim);
    lim.period_min_ms = 5;
    assert_int_equal(fes_stim_limits_validate(&lim, &err), FES_EINVAL);
    /* a pulse not from the check (off the step, over the limit) is not encoded */
    uint8_t frame[FES_SM4_FRAME_MAX];
    fes_stim_pulse bad = {1, 300, 20.5};
    assert_int_equal(fes_stim_encode_pulse(FES_STIM_SM2, 1, &bad, frame, sizeof frame), FES_ERANGE);
    bad = (fes_stim_pulse){1, 300, 130.5};
    assert_int_equal(fes_stim_encode_pulse(FES_STIM_SM4, 1, &bad, frame, sizeof frame), FES_ERANGE);
    bad = (fes_stim_pulse){1, 10, 20};
    assert_int_equal(fes_stim_encode_pulse(FES_STIM_SM4, 1, &bad, frame, sizeof frame), FES_ERANGE);
    bad = (fes_stim_pulse){1, 300, FES_NAN};
    assert_int_equal(fes_stim_encode_pulse(FES_STIM_SM4, 1, &bad, frame, sizeof frame), FES_ERANGE);
}

/* ---------------- sessions on a fake clock ---------------- */

/* What the recorder saw go to the device. */
typedef struct seen {
    double t_ms;
    unsigned command;
    int has_current; /* a pulse command with a current above 0 */
    double current_ma;
    unsigned width_us;
} seen;

typedef struct rig {
    fes_stim_proto proto;
    fes_stim_driver drv;
    fes_stim_device dev;
    fes_sm2_decoder rec2;
    fes_sm4_decoder rec4;
    seen log[4096];
    size_t nlog;
    int garbled_to_device; /* frames the recorder could not decode */
    int link_up;           /* bytes move at all */
    int pc_silent;         /* the driver is not polled */
    double fault_at;       /* when the driver entered FAULT (NaN: never) */
    size_t fault_log;      /* log entries before the fault */
    fes_stim_fired fired[1024];
    size_t nfired;
} rig;

static void record(rig *r, double t, const uint8_t *b, size_t n)
{
    while (n > 0) {
        size_t used;
        fes_sm_why why;
        seen s = {t, 0, 0, 0, 0};
        int rc;
        if (r->proto == FES_STIM_SM2) {
            fes_sm2_packet p;
            fes_sm2_msg m;
            rc = fes_sm2_decoder_feed(&r->rec2, b, n, &used, &p, &why, NULL);
            if (rc == 1) {
                assert_int_equal(fes_sm2_parse(&p, &m), FES_OK);
                s.command = m.command;
                if (m.command == FES_SM2_SINGLE_PULSE) {
                    s.current_ma = m.current_ma;
                    s.width_us = m.width_us;
                    s.has_current = m.current_ma > 0;
                }
            }
        } else {
            fes_sm4_packet p;
            fes_sm4_msg m;
            rc = fes_sm4_decoder_feed(&r->rec4, b, n, &used, &p, &why, NULL);
            if (rc == 1) {
                assert_int_equal(fes_sm4_parse(&p, &m), FES_OK);
                s.command = m.command;
                if (m.command == FES_SM4_LL_CHANNEL_CONFIG && m.enable) {
                    s.current_ma = fes_sm4_q_ma(m.point[0].q);
                    s.width_us = m.point[0].time_us;
                    s.has_current = s.current_ma != 0;
                    assert_int_equal(m.npoints, 3);
                    assert_int_equal(m.point[1].time_us, 100);
                    assert_true(fes_sm4_q_ma(m.point[1].q) == 0);
                    assert_true(fes_sm4_q_ma(m.point[2].q) == -s.current_ma);
                    assert_int_equal(m.point[2].time_us, s.width_us);
                }
            }
        }
        if (rc < 0)
            r->garbled_to_device++;
        if (rc == 1) {
            assert_true(r->nlog < sizeof r->log / sizeof r->log[0]);
            r->log[r->nlog++] = s;
        }
        b += used;
        n -= used;
    }
}

static void rig_init(rig *r, fes_stim_proto proto)
{
    memset(r, 0, sizeof *r);
    r->proto = proto;
    r->link_up = 1;
    r->fault_at = FES_NAN;
    assert_int_equal(fes_stim_device_init(&r->dev, proto, 0), FES_OK);
    fes_error err;
    assert_int_equal(fes_stim_driver_init(&r->drv, proto, 1, NULL, 0, &err), FES_OK);
    fes_sm2_decoder_init(&r->rec2);
    fes_sm4_decoder_init(&r->rec4);
}

static void note_fault(rig *r, double t)
{
    if (r->drv.state == FES_STIM_FAULT && isnan(r->fault_at)) {
        r->fault_at = t;
        r->fault_log = r->nlog;
    }
}

/* One millisecond of both machines: timers, then the bytes each way. */
static void rig_tick(rig *r, double t)
{
    note_fault(r, t); /* a fault of the caller's, between ticks */
    fes_stim_device_poll(&r->dev, t);
    if (!r->pc_silent)
        fes_stim_driver_poll(&r->drv, t);
    note_fault(r, t);
    const uint8_t *b;
    size_t n = fes_stim_driver_output(&r->drv, &b);
    if (n && r->link_up) {
        record(r, t, b, n);
        fes_stim_device_rx(&r->dev, t, b, n);
    }
    fes_stim_driver_consume(&r->drv, n);
    n = fes_stim_device_output(&r->dev, &b);
    if (n && r->link_up)
        fes_stim_driver_rx(&r->drv, t + 0.5, b, n);
    fes_stim_device_consume(&r->dev, n);
    r->nfired += fes_stim_device_take_fired(&r->dev, r->fired + r->nfired,
                                            sizeof r->fired / sizeof r->fired[0] - r->nfired);
    note_fault(r, t);
}

/* A session: pulses every period_ms from pulses_from until `until`, the
 * staircase current 10, 20, ... mA stepping every 500 ms; then the stop. */
static void rig_run(rig *r, double until, double period_ms, double pulses_from)
{
    double next = pulses_from;
    double t = 0;
    for (; t <= until; t += 1) {
        if (r->drv.state == FES_STIM_READY && t >= next) {
            double ma = 10 + 10 * floor((t - pulses_from) / 500);
            fes_error err;
            int rc = fes_stim_driver_pulse(&r->drv, t, t, ma, 250, NULL, &err);
            assert_true(rc == FES_OK || r->drv.state == FES_STIM_FAULT);
            next += period_ms;
        }
        rig_tick(r, t);
    }
    fes_stim_driver_finish(&r->drv, t);
    for (double end = t + 300; t < end && !fes_stim_driver_done(&r->drv, t); t += 1)
        rig_tick(r, t);
    assert_true(fes_stim_driver_done(&r->drv, t));
}

/* What an outside recorder checks of every session. */
static void check_recording(const rig *r)
{
    unsigned stop = r->proto == FES_STIM_SM2 ? FES_SM2_STOP_CL : FES_SM4_LL_STOP;
    unsigned first = r->proto == FES_STIM_SM2 ? FES_SM2_INIT_ACK : FES_SM4_LL_INIT;
    assert_int_equal(r->garbled_to_device, 0);
    assert_true(r->nlog >= 2);
    assert_int_equal(r->log[0].command, first);
    assert_int_equal(r->log[r->nlog - 1].command, stop);
    for (size_t i = 1; i < r->nlog; i++)
        assert_true(r->log[i].t_ms - r->log[i - 1].t_ms <= 1200);
    for (size_t i = 0; i < r->nlog; i++) {
        assert_true(r->log[i].current_ma <= 130);
        if (r->log[i].has_current)
            assert_true(r->log[i].width_us >= 20 && r->log[i].width_us <= 500);
    }
    if (!isnan(r->fault_at)) {
        assert_true(r->fault_log < r->nlog);
        for (size_t i = r->fault_log; i < r->nlog; i++)
            assert_false(r->log[i].has_current);
        assert_int_equal(r->log[r->fault_log].command, stop);
    }
}

static void session(fes_stim_proto proto)
{
    static rig r;
    rig_init(&r, proto);
    rig_run(&r, 2000, 25, 600);
    assert_int_equal(r.drv.state, FES_STIM_STOPPING);
    assert_true(r.drv.stop_acked);
    assert_string_equal(r.drv.status, "ok");
    check_recording(&r);
    /* one command per pulse, fired with the current and width sent */
    size_t pulses = 0;
    for (size_t i = 0; i < r.nlog; i++)
        if (r.log[i].width_us) {
            assert_true(pulses < r.nfired);
            assert_true(r.fired[pulses].current_ma == r.log[i].current_ma);
            assert_int_equal(r.fired[pulses].width_us, r.log[i].width_us);
            pulses++;
        }
    assert_int_equal(pulses, 57); /* 600, 625, ..., 2000 */
    assert_int_equal(r.nfired, pulses);
    assert_int_equal(r.drv.pulses_out, pulses);
    assert_true(r.fired[pulses - 1].current_ma == 30);
    assert_int_equal(r.dev.watchdog_expiries, 0);
    assert_false(r.dev.connected && proto == FES_STIM_SM4); /* Ll_Stop: not initialised */
}

static void session_sm2(void **state)
{
    (void)state;
    session(FES_STIM_SM2);
}

static void session_sm4(void **state)
{
    (void)state;
    session(FES_STIM_SM4);
}

/* Idle for 5 s after the handshake: keep-alives hold the device. */
static void keepalive_holds_the_device(void **state)
{
    (void)state;
    for (int k = 0; k < 2; k++) {
        static rig r;
        rig_init(&r, k ? FES_STIM_SM4 : FES_STIM_SM2);
        rig_run(&r, 5000, 25, 1e9);
        check_recording(&r);
        assert_int_equal(r.dev.watchdog_expiries, 0);
        assert_int_equal(r.nfired, 0);
        assert_true(r.nlog >= 12);
        assert_string_equal(r.drv.status, "ok");
    }
}

static void fault_case(fes_stim_proto proto, fes_stim_fault_kind kind, const char *status,
                       const char *reason_part)
{
    static rig r;
    rig_init(&r, proto);
    assert_int_equal(fes_stim_device_inject(&r.dev, kind, 1000), FES_OK);
    rig_run(&r, 2000, 25, 600);
    assert_int_equal(r.drv.state, FES_STIM_FAULT);
    if (strcmp(r.drv.status, status) != 0 || !strstr(r.drv.reason, reason_part))
        fail_msg("%s: status '%s' reason '%s'", fes_stim_fault_name(kind), r.drv.status,
                 r.drv.reason);
    assert_true(r.fault_at >= 1000 && r.fault_at <= 1000 + 25 + FES_STIM_ACK_MS + 2);
    check_recording(&r);
    /* nothing fired after the fault */
    for (size_t i = 0; i < r.nfired; i++)
        assert_true(r.fired[i].t_ms <= r.fault_at);
}

static void faults_sm2(void **state)
{
    (void)state;
    fault_case(FES_STIM_SM2, FES_STIM_FAULT_ELECTRODE, "-2 electrode error", "StimulationError -2");
    fault_case(FES_STIM_SM2, FES_STIM_FAULT_EMERGENCY,
               "-1 emergency switch activated or not connected", "StimulationError -1");
    fault_case(FES_STIM_SM2, FES_STIM_FAULT_MODULE, "-3 stimulation module error",
               "StimulationError -3");
    fault_case(FES_STIM_SM2, FES_STIM_FAULT_GARBLE, "garbled frame", "bad checksum");
    fault_case(FES_STIM_SM2, FES_STIM_FAULT_SILENT, "no ack", "SinglePulseAck");
}

static void faults_sm4(void **state)
{
    (void)state;
    fault_case(FES_STIM_SM4, FES_STIM_FAULT_ELECTRODE, "10 electrode error", "result 10");
    fault_case(FES_STIM_SM4, FES_STIM_FAULT_GARBLE, "garbled frame", "bad checksum");
    fault_case(FES_STIM_SM4, FES_STIM_FAULT_SILENT, "no ack", "Ll_Channel_Config_Ack");
    fes_stim_device v;
    fes_stim_device_init(&v, FES_STIM_SM4, 0);
    assert_int_equal(fes_stim_device_inject(&v, FES_STIM_FAULT_EMERGENCY, 0), FES_EINVAL);
}

/* A device that never acknowledges: SM4's Ll_Init goes unanswered. */
static void never_acknowledged(void **state)
{
    (void)state;
    static rig r;
    rig_init(&r, FES_STIM_SM4);
    fes_stim_device_inject(&r.dev, FES_STIM_FAULT_SILENT, 0);
    rig_run(&r, 500, 25, 0);
    assert_int_equal(r.drv.state, FES_STIM_FAULT);
    assert_string_equal(r.drv.status, "no ack");
    assert_non_null(strstr(r.drv.reason, "Ll_Init_Ack"));
    assert_true(r.fault_at <= FES_STIM_ACK_MS + 1);
    assert_int_equal(r.drv.pulses_out, 0);
    check_recording(&r);
}

/* The link goes at 1000 ms: the next pulse's ack is missed. */
static void lost_link(void **state)
{
    (void)state;
    for (int k = 0; k < 2; k++) {
        static rig r;
        rig_init(&r, k ? FES_STIM_SM4 : FES_STIM_SM2);
        double t = 0;
        for (; t < 1000; t++)
            rig_tick(&r, t);
        assert_int_equal(r.drv.state, FES_STIM_READY);
        r.link_up = 0;
        fes_error err;
        assert_int_equal(fes_stim_driver_pulse(&r.drv, t, t, 20, 300, NULL, &err), FES_OK);
        for (; t < 1300; t++)
            rig_tick(&r, t);
        assert_int_equal(r.drv.state, FES_STIM_FAULT);
        assert_string_equal(r.drv.status, "no ack");
        assert_int_equal(r.nfired, 0);
        assert_true(fes_stim_driver_done(&r.drv, t)); /* the stop's ack never comes */
    }
}

static void caller_fault_and_refused_pulse(void **state)
{
    (void)state;
    static rig r;
    rig_init(&r, FES_STIM_SM2);
    double t = 0;
    for (; t < 700; t++)
        rig_tick(&r, t);
    fes_error err;
    fes_stim_pulse sent;
    assert_int_equal(fes_stim_driver_pulse(&r.drv, t, t, 20, 300, &sent, &err), FES_OK);
    assert_int_equal(sent.width_us, 300);
    rig_tick(&r, t++);
    /* 131 mA: refused, nothing encoded, and a fault */
    size_t before = r.nlog;
    assert_int_equal(fes_stim_driver_pulse(&r.drv, t, t + 30, 131, 300, NULL, &err), FES_ERANGE);
    assert_int_equal(r.drv.state, FES_STIM_FAULT);
    assert_string_equal(r.drv.status, "refused pulse");
    for (; t < 800; t++)
        rig_tick(&r, t);
    assert_int_equal(r.nlog, before + 1); /* the stop only */
    check_recording(&r);
    assert_int_equal(fes_stim_driver_pulse(&r.drv, t, t + 60, 20, 300, NULL, &err), FES_ESTATE);

    rig_init(&r, FES_STIM_SM4);
    for (t = 0; t < 700; t++)
        rig_tick(&r, t);
    /* a pulse queued but not written when the caller's fault comes is dropped */
    assert_int_equal(fes_stim_driver_pulse(&r.drv, t, t, 40, 300, NULL, &err), FES_OK);
    fes_stim_driver_fault(&r.drv, t, "signal", "interrupted by SIGINT");
    for (; t < 900; t++)
        rig_tick(&r, t);
    assert_int_equal(r.nfired, 0);
    assert_true(r.drv.stop_acked);
    assert_string_equal(r.drv.reason, "interrupted by SIGINT");
    check_recording(&r);
}

/* The PC goes quiet: the device's watchdog resets it, and an SM2 device
 * starts sending Init again, which the driver takes for a restart. */
static void device_watchdog(void **state)
{
    (void)state;
    static rig r;
    rig_init(&r, FES_STIM_SM2);
    double t = 0;
    for (; t < 700; t++)
        rig_tick(&r, t);
    fes_error err;
    assert_int_equal(fes_stim_driver_pulse(&r.drv, t, t, 20, 300, NULL, &err), FES_OK);
    r.pc_silent = 1;
    for (; t < 3000; t++)
        rig_tick(&r, t);
    assert_int_equal(r.dev.watchdog_expiries, 1);
    assert_int_equal(r.drv.state, FES_STIM_FAULT);
    assert_string_equal(r.drv.status, "device restarted");
}

/* The device answers a frame with a bad checksum with the ack and -1. */
static void device_answers_bad_checksum(void **state)
{
    (void)state;
    static rig r;
    rig_init(&r, FES_STIM_SM2);
    double t = 0;
    for (; t < 700; t++)
        rig_tick(&r, t);
    fes_error err;
    assert_int_equal(fes_stim_driver_pulse(&r.drv, t, t, 20, 300, NULL, &err), FES_OK);
    r.drv.out.b[r.drv.out.n - 2] ^= 0x01; /* the current byte */
    for (; t < 800; t++)
        rig_tick(&r, t);
    assert_int_equal(r.drv.state, FES_STIM_FAULT);
    assert_string_equal(r.drv.status, "-1 transfer error (bad length or checksum)");
    assert_int_equal(r.nfired, 0);
}

static void no_allocation_in_a_session(void **state)
{
    (void)state;
    static rig r;
    fes_alloc_reset();
    rig_init(&r, FES_STIM_SM4);
    rig_run(&r, 1500, 20, 100);
    assert_int_equal(fes_alloc_count(), 0);
}

static void fault_words(void **state)
{
    (void)state;
    fes_stim_fault_kind k;
    assert_int_equal(fes_stim_fault_parse("module", &k), FES_OK);
    assert_int_equal(k, FES_STIM_FAULT_MODULE);
    assert_string_equal(fes_stim_fault_name(k), "module");
    assert_int_equal(fes_stim_fault_parse("moduleX", &k), FES_EINVAL);
    assert_int_equal(fes_stim_fault_parse("none", &k), FES_EINVAL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(check_property),
        cmocka_unit_test(check_rounding_and_refusals),
        cmocka_unit_test(session_sm2),
        cmocka_unit_test(session_sm4),
        cmocka_unit_test(keepalive_holds_the_device),
        cmocka_unit_test(faults_sm2),
        cmocka_unit_test(faults_sm4),
        cmocka_unit_test(never_acknowledged),
        cmocka_unit_test(lost_link),
        cmocka_unit_test(caller_fault_and_refused_pulse),
        cmocka_unit_test(device_watchdog),
        cmocka_unit_test(device_answers_bad_checksum),
        cmocka_unit_test(no_allocation_in_a_session),
        cmocka_unit_test(fault_words),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
