/*
 * run_loop.c - the loop of `fes run`: the session of fes/session.h driven
 * over the link (the plant's lines in, the signals, the pulses and the
 * zero-current command out to the line peer or the stimulator), each
 * command logged as it is sent, and the exit status of the end.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fes/control.h"
#include "fes/nmpc.h"
#include "fes/session.h"
#include "rt.h"
#include "run.h"
#include "run_view.h"
#include "sensor_line.h"
#include "stimlink.h"

static row *new_row(run *x)
{
    /* Sized for every pulse and one zero command: never reached, but a
     * log that cannot grow must not write past its end. */
    if (x->nrows >= x->cap)
        return NULL;
    row *r = &x->rows[x->nrows++];
    memset(r, 0, sizeof *r);
    return r;
}

/* The command's line: with widths over the link, a pulse that fires
 * carries its width (the zero command never has one). */
static fes_proto_msg pulse_msg(const run *x, const fes_session_cmd *c)
{
    fes_proto_msg m;
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_PULSE;
    m.u.pulse.k = c->k;
    m.u.pulse.t_ms = c->t_ms;
    m.u.pulse.current_ma = c->current_ma;
    m.u.pulse.voltage_v = c->voltage_v;
    m.u.pulse.trigger = c->trigger;
    m.u.pulse.width_us = x->line_widths && c->trigger ? c->width_us : 0.0;
    return m;
}

/* The safe stop the session asked for: zero current now, then stop. */
static void zero_stop(run *x, const fes_session_cmd *z)
{
    fes_proto_msg m = pulse_msg(x, z);
    int sent, why = 0;
    if (x->stim) {
        /* No current, then the device's stop; the plant gets the stop only
         * (its pulses come over the stimulator). */
        stim_pc_end(x->stim, 0, fes_session_end_name(z->end), fes_session_message(&x->s));
        sent = x->stim->drv.stop_acked;
    } else {
        sent = rt_conn_send(x->c, &m, 50) == 0;
        why = errno;
    }
    int64_t at = rt_now_ns();
    fes_proto_msg st;
    memset(&st, 0, sizeof st);
    st.kind = FES_PROTO_STOP;
    snprintf(st.u.stop.reason, sizeof st.u.stop.reason, "%s", fes_session_end_name(z->end));
    rt_conn_send(x->c, &st, 50);
    row *r = new_row(x);
    if (r) {
        r->c = *z;
        r->sent_ns = at;
        r->unix_ms = rt_unix_ms();
        r->zero = 1;
        r->width_us = CLI_NAN;
        if (x->stim)
            snprintf(r->status, sizeof r->status, "%s", x->stim->drv.status);
    }
    if (x->stim)
        cli_msg(x->cmd, "stopped after %zu pulses (plant time %.1f ms): %s; stimulator %s", z->k,
                z->t_ms, fes_session_message(&x->s),
                sent ? "stopped (stop acknowledged)" : "stop sent, not acknowledged");
    else
        cli_msg(x->cmd, "stopped after %zu pulses (plant time %.1f ms): %s; zero current %s",
                z->k, z->t_ms, fes_session_message(&x->s),
                sent                                ? "commanded"
                : why == EPIPE || why == ECONNRESET ? "commanded, not delivered: the plant is gone"
                                                    : "commanded, not delivered");
}

/* A reading: during the tare, summed; then a sample stamped at its
 * receipt minus the delay, counted from the session's first. */
static void on_reading(void *ctx, double t_ms, double reading)
{
    run_sensor *sn = ctx;
    if (sn->taring) {
        sn->tare_sum += reading;
        sn->tare_n++;
        return;
    }
    if (!sn->live)
        return; /* before the session's start */
    if (isnan(sn->first_ms))
        sn->first_ms = t_ms;
    fes_session_on_sample(sn->s, sn->t0_ns + (int64_t)llround(t_ms * 1e6), sn->seq++,
                          t_ms - sn->first_ms, (reading - sn->offset) * sn->scale);
}

/* What the sensor sent, fed to the session; 1 if a reading came, 0 if
 * none, -1 (the session stopped) when the line is lost. */
static int read_sensor(run *x)
{
    run_sensor *sn = x->sensor;
    char why[4200];
    uint64_t before = sn->sl.p.readings;
    if (sensor_line_read(&sn->sl, (double)(rt_now_ns() - sn->t0_ns) * 1e-6, on_reading, sn, why,
                         sizeof why) < 0) {
        fes_session_abort(&x->s, FES_SESSION_END_DEVICE, "%s", why);
        return -1;
    }
    return sn->sl.p.readings != before;
}

int run_sensor_start(run *x, int start)
{
    run_sensor *sn = x->sensor;
    sn->s = &x->s;
    sn->first_ms = CLI_NAN;
    sn->t0_ns = rt_now_ns();
    sn->taring = 1; /* until the start: the readings before it are the tare's */
    int64_t until = sn->t0_ns + (int64_t)llround(sn->tare_ms * 1e6);
    char why[4200];
    do {
        int f = rt_wait_lines(-1, -1, x->stim ? x->stim->fd : -1, sn->sl.fd, until);
        if (x->stim)
            stim_pc_service(x->stim);
        if (f & RT_SIGNAL) {
            cli_msg(x->cmd, "signal %d during the tare", rt_signal_caught());
            return 128 + rt_signal_caught();
        }
        if (sensor_line_read(&sn->sl, (double)(rt_now_ns() - sn->t0_ns) * 1e-6, on_reading, sn,
                             why, sizeof why) < 0) {
            cli_msg(x->cmd, "%s", why);
            return FES_EXIT_STOPPED;
        }
    } while (rt_now_ns() < until);
    sn->taring = 0;
    if (sn->tare_ms > 0) {
        if (!sn->tare_n) {
            cli_msg(x->cmd, "tare: no reading from %s in %g ms", sn->sl.path, sn->tare_ms);
            return FES_EXIT_STOPPED;
        }
        sn->offset = sn->tare_sum / (double)sn->tare_n;
        cli_msg(x->cmd, "tare: offset %.6g units, the mean of %zu readings", sn->offset,
                sn->tare_n);
    }
    if (!start)
        return 0; /* the peer's opening starts the session */
    /* No peer gives a sample period: the pulse period's sets the default hold. */
    if (fes_session_start(&x->s, x->l->ctl.period_ms) < 0) {
        cli_msg(x->cmd, "the period %.9g ms gives no usable sample period", x->l->ctl.period_ms);
        return FES_EXIT_STOPPED;
    }
    x->hold_ms = fes_session_hold_ms(&x->s);
    sn->live = 1;
    return 0;
}

static void lost(run *x)
{
    char why[128];
    fes_session_abort(&x->s, FES_SESSION_END_PEER_LOST, "plant lost: %s",
                      rt_conn_lost(x->c, why, sizeof why));
}

/* Hand every message already read to the session, until it ends. */
static void take(run *x)
{
    fes_session *s = &x->s;
    fes_proto_msg m;
    fes_proto_error e;
    int rc;
    while (!fes_session_ended(s) && (rc = rt_conn_next(x->c, &m, &e)) != 0) {
        if (rc < 0) {
            fes_session_abort(s, FES_SESSION_END_PROTOCOL,
                              "malformed line from the plant: %s: '%.60s'", e.msg, x->c->last);
            return;
        }
        switch (m.kind) {
        case FES_PROTO_FORCE:
            if (x->sensor)
                break; /* the force is the sensor's */
            fes_session_on_sample(s, x->c->t_read_ns, m.u.force.seq, m.u.force.t_ms,
                                  m.u.force.force_n);
            break;
        case FES_PROTO_ANGLE:
            /* (a session without the angle refuses it: nothing was negotiated) */
            fes_session_on_angle(s, x->c->t_read_ns, m.u.angle.seq, m.u.angle.t_ms,
                                 m.u.angle.theta_deg);
            break;
        case FES_PROTO_STOP:
            fes_session_abort(s, FES_SESSION_END_PEER_STOP, "the plant stopped the session (%s)",
                              m.u.stop.reason);
            break;
        case FES_PROTO_ERROR:
            fes_session_abort(s, FES_SESSION_END_PEER_ERROR, "the plant reported an error: %s %s",
                              m.u.error.code, m.u.error.text);
            break;
        default:
            fes_session_abort(s, FES_SESSION_END_PROTOCOL, "unexpected '%s' from the plant",
                              fes_proto_kind_name((int)m.kind));
            break;
        }
    }
}

/* Pulse k: send it and log it. */
static void send_pulse_stim(run *x, const fes_session_cmd *p)
{
    stim_pc *st = x->stim;
    fes_stim_pulse sent;
    fes_error err;
    if (fes_stim_driver_pulse(&st->drv, stim_pc_now_ms(st), p->t_ms, p->current_ma,
                              isnan(p->width_us) ? x->width_us : p->width_us,
                              &sent, &err) < 0) {
        fes_session_abort(&x->s, FES_SESSION_END_DEVICE, "stimulator: %s", st->drv.reason);
        return;
    }
    stim_pc_service(st); /* out now: the frame's bytes leave at the deadline */
    /* The device's current step, not the controller's current, reached the
     * muscle: the NMPC's model plays what went out before its next plan. */
    if (x->nmpc_law && (sent.current_ma != p->current_ma || sent.width_us != p->width_us))
        fes_nmpc_delivered_w(x->nmpc_law,
                             fes_ctl_scale_for(&x->l->p, x->l->i_ident_ma, sent.current_ma),
                             sent.width_us);
    int64_t at = fes_session_sent(&x->s);
    row *r = new_row(x);
    if (r) {
        r->c = *p;
        r->c.current_ma = sent.current_ma;
        if (!isnan(x->volts_per_ma))
            r->c.voltage_v = sent.current_ma * x->volts_per_ma;
        r->sent_ns = at;
        r->unix_ms = rt_unix_ms();
        r->width_us = sent.width_us;
        snprintf(r->status, sizeof r->status, "ok");
    }
}

static void send_pulse(run *x, const fes_session_cmd *p)
{
    if (x->stim) {
        send_pulse_stim(x, p);
        return;
    }
    fes_proto_msg m = pulse_msg(x, p);
    const fes_ctl_actuation *a = &x->l->ctl.actuation;
    if (x->line_widths && !(p->width_us >= a->width_min_us && p->width_us <= a->width_max_us &&
                            p->width_us == floor(p->width_us))) {
        /* never reached (the controller rounds and limits it): never sent */
        fes_session_abort(&x->s, FES_SESSION_END_CONTROLLER,
                          "pulse %zu: width %.9g us is not a whole number in %.9g to %.9g us",
                          p->k + 1, p->width_us, a->width_min_us, a->width_max_us);
        return;
    }
    if (rt_conn_send(x->c, &m, 50) < 0) {
        int e = errno;
        fes_session_abort(&x->s, FES_SESSION_END_PEER_LOST,
                          "plant lost: cannot send pulse %zu (%s)", p->k + 1,
                          e == ETIMEDOUT ? "it does not read" : strerror(e));
        return;
    }
    int64_t sent = fes_session_sent(&x->s);
    row *r = new_row(x);
    if (r) {
        r->c = *p;
        r->sent_ns = sent;
        r->unix_ms = rt_unix_ms();
        r->width_us = isnan(p->width_us) ? x->width_us : p->width_us;
    }
}

/* The reference's end: stop, and let the plant close (its last lines are
 * read and dropped). */
static void finish(run *x)
{
    fes_proto_msg m;
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_STOP;
    snprintf(m.u.stop.reason, sizeof m.u.stop.reason, "end");
    if (rt_conn_send(x->c, &m, 100) < 0)
        return; /* every pulse went out: the end message is a courtesy */
    int64_t until = rt_now_ns() + 1000000000LL;
    while (!x->c->eof && rt_now_ns() < until) {
        int f = rt_wait(x->c->rfd, -1, until);
        if (!(f & RT_INPUT) || rt_conn_pump(x->c) < 0)
            break;
        x->c->pos = x->c->len; /* dropped */
    }
}

/* The session, driven over the link (fes/session.h: feed, ask, do). */
void run_drive(run *x, run_view *rv)
{
    fes_session *s = &x->s;
    fes_session_cmd cmd;
    for (;;) {
        take(x);
        if (x->sensor && !fes_session_ended(s))
            read_sensor(x);
        if (x->stim) {
            stim_pc_service(x->stim);
            if (x->stim->drv.state == FES_STIM_FAULT && !fes_session_ended(s))
                fes_session_abort(s, FES_SESSION_END_DEVICE, "stimulator: %s",
                                  x->stim->drv.reason);
        }
        switch (fes_session_poll(s, &cmd)) {
        case FES_SESSION_WAIT: {
            int64_t until = cmd.until_ns;
            int sfd = -1;
            if (x->stim) {
                int64_t next = stim_pc_next_ns(x->stim);
                until = next < until ? next : until;
                sfd = x->stim->fd;
            }
            int f = rt_wait_lines(x->c->rfd, x->link->lfd, sfd,
                                  x->sensor ? x->sensor->sl.fd : -1, until);
            if (f & RT_SIGNAL) {
                fes_session_on_signal(s, rt_signal_caught());
                break;
            }
            if (f & RT_INTRUDER)
                rt_link_refuse(x->link, x->cmd);
            if ((f & RT_INPUT) && rt_conn_pump(x->c) < 0)
                lost(x);
            break;
        }
        case FES_SESSION_CHECK_INPUT: {
            int p = x->peer ? rt_conn_pump(x->c) : 0;
            if (p < 0)
                lost(x);
            else if (x->sensor) {
                /* the watchdog is the sensor's: the peer's lines feed it no sample */
                take(x);
                if (!fes_session_ended(s) && read_sensor(x) == 0)
                    fes_session_no_input(s);
            } else if (p == 0)
                fes_session_no_input(s);
            break;
        }
        case FES_SESSION_SEND_PULSE: send_pulse(x, &cmd); run_view_rows(x, rv); break;
        case FES_SESSION_SEND_ZERO: zero_stop(x, &cmd); run_view_rows(x, rv); break;
        case FES_SESSION_SEND_END:
            if (x->stim)
                stim_pc_end(x->stim, 1, NULL, NULL);
            finish(x);
            return;
        case FES_SESSION_DONE: return;
        }
    }
}

int run_exit_code(const fes_session *s)
{
    fes_session_end end = fes_session_get_end(s);
    return end == FES_SESSION_END_COMPLETE ? FES_EXIT_OK
           : end == FES_SESSION_END_SIGNAL ? 128 + fes_session_signal(s)
                                           : FES_EXIT_STOPPED;
}

