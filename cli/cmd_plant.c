/*
 * cmd_plant.c - `fes plant`: the muscle model as a device. Once a
 * controller has opened a session (docs/protocol.md), it paces itself on
 * the monotonic clock (in real time or --speed N times faster), applies
 * each pulse command at its stated time, and streams force samples, with
 * optional noise, sensor delay and sample loss; fatigue and recruitment
 * come with the model. docs/realtime.md has the timing rules.
 *
 * The model is fes_sim, advanced on the 1 ms grid of fes control and
 * stopped at every pulse and sample time, so that with every command on
 * time (and a sample period dividing 1 ms grid points) the plant computes
 * exactly what the offline closed loop computes.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "fes/control.h"
#include "fes/io.h"
#include "fes/noise.h"
#include "fes/sim.h"
#include "loop.h"
#include "rt.h"
#include "stimlink.h"

enum { OPT_STIM_DEVICE = 0x501, OPT_STIM_LINK = 0x502, OPT_STIM_FAULT = 0x503 };
enum { OPT_WIDTH_MIN = 0x504, OPT_WIDTH_MAX = 0x505 };

/* (apart: a C11 string literal may be no longer than 4095 characters) */
static const char stim_help[] =
    "  --stim-device P   be a simulated stimulator too: sm2 (ScienceMode 2, RehaStim 2)\n"
    "                    or sm4 (ScienceMode 4 low level, RehaMove 3) on a pseudo-\n"
    "                    terminal linked at --stim-link; the pulses it fires go into\n"
    "                    the model (pulse commands over the link are then refused).\n"
    "                    It speaks the device's side byte for byte: Init until\n"
    "                    acknowledged, result codes, 0-130 mA and 20-500 us, its\n"
    "                    watchdog of 1200 ms. Real time only (no --speed)\n"
    "  --stim-link PATH  where the pseudo-terminal is linked (a symbolic link)\n"
    "  --stim-fault K@MS at plant time MS: electrode, emergency, module (sm2: the\n"
    "                    StimulationError -2, -1, -3, then no pulse; sm4 electrode:\n"
    "                    the next Ll_Channel_Config answered 10), garble (a byte of\n"
    "                    its next frame flipped), silent (no more answers), unplug\n"
    "                    (the line goes away)\n";

static const char usage[] =
    "usage: fes plant --model MODEL (--listen ADDR:PORT|unix:PATH | --connect ADDR:PORT |\n"
    "                 --stdio) [--token-file F | --token T] [--rate HZ] [--speed N]\n"
    "                 [--noise SD] [--seed S] [--delay MS] [--loss P] [-o TRACE.csv]\n"
    "                 [--pulses PULSES.csv] [--json OUT.json] [more options below]\n"
    "                 [--stim-device sm2|sm4 --stim-link PATH [--stim-fault KIND@MS]]\n"
    "\n"
    "The muscle model as a device for 'fes run' (or any controller speaking\n"
    "docs/protocol.md): after the controller's hello, config and start, it streams\n"
    "force samples at --rate on its own clock and applies each pulse command at\n"
    "the time the command states. A command that arrives after the plant has sent\n"
    "a later sample is late: applied at once if at most --late-max ms late, else\n"
    "dropped. One session, then it exits: 0 after the controller's stop, 3 if the\n"
    "controller is lost or breaks the protocol, 128+N on signal N.\n"
    "\n"
    "  --model MODEL     preset (paper, ding2003, ding2003-fatigue, hmed2018,\n"
    "                    ding2007, ding2007-fatigue) or a JSON file; fatigue,\n"
    "                    recruitment and the width curve come with it\n"
    "  --dt MS           largest internal step of the model (default: fes simulate's)\n"
    "  --rate HZ         force samples per second of plant time (default 1000)\n"
    "  --i-ident MA      the current of alpha = 1 for a model without recruitment\n"
    "                    (default 50 mA): a pulse of I mA has scale I / i_ident\n"
    "  --pulse-width US  the width of each phase of every pulse that comes without\n"
    "                    its own (default 500 us), which a width model plays; a\n"
    "                    controller that sets widths (fes run --actuate width)\n"
    "                    sends each pulse's, as --stim-device receives it\n"
    "  --width-min US, --width-max US  the device's own width limits, whole us\n"
    "                    (default 20 and 500): a controller's widths beyond them\n"
    "                    are refused at the configuration, a pulse's stops the\n"
    "                    session\n"
    "  --i-max MA        the device's own limit (default 130 mA): a configuration\n"
    "                    asking for more is refused, a pulse above it stops the session\n"
    "  --noise SD        white Gaussian noise of SD newtons on each sample sent\n"
    "  --seed S          seed of the noise and of the losses (default 1)\n"
    "  --delay MS        sensor delay: a sample acquired at t is sent at t + MS\n"
    "                    (rounded up to the sample period)\n"
    "  --loss P          each sample is lost with probability P in [0, 1)\n"
    "  --late-max MS     how late a command may be and still fire (default: one\n"
    "                    pulse period)\n"
    "  -o FILE           trace: t_ms,force_n,measured_n,seq,sent, one row per sample\n"
    "  --pulses FILE     k,t_ms,applied_ms,current_ma,voltage_v,trigger,scale,late_ms,\n"
    "                    status (on_time, late, dropped, zero, cancelled, duplicate,\n"
    "                    old),width_us (the width played): every command received\n"
    "  --json FILE       summary: counts, settings, how the session ended\n"
    "%s"
    "%s"
    "\n"
    "example: fes plant --model paper --listen 127.0.0.1:5000 --token-file tok &\n"
    "         fes run --model paper --gains 0.0935,0.0012,0.1511 --period 20 \\\n"
    "             --ref 80@1000,130@1000,180@1000 --connect 127.0.0.1:5000 \\\n"
    "             --token-file tok -o run.csv\n";

/* Pulse commands waiting for their time. */
#define PENDING_MAX 16

typedef struct plant {
    const char *cmd;
    fes_params p;
    fes_sim sim;
    double dt_ms, rate_hz, ts_ms, speed;
    double i_ident_ma, i_max_ma, noise_sd, delay_ms, loss, late_max_ms;
    double width_us; /* [us] the width of pulses without their own (--pulse-width) */
    double w_min_us, w_max_us; /* [us] the device's width limits (--width-min/max) */
    unsigned long long seed;
    fes_noise *noise, *drops;
    /* the session's configuration (from the controller) */
    double period_ms, ctl_i_max_ma, volts_per_ma;
    int widths;                    /* the config named widths: every pulse has one */
    double ctl_w_min_us, ctl_w_max_us; /* [us] the controller's width limits */
    /* model time */
    size_t grid; /* next 1 ms grid point to stop at */
    /* commands */
    fes_proto_msg pending[PENDING_MAX];
    size_t np;
    fes_proto_order order;
    double last_fire_t; /* [ms] stated time of the last trigger-1 command */
    int any_fire;
    /* samples waiting for the sensor delay */
    double *q_t, *q_v;
    uint64_t *q_seq;
    size_t q_cap, q_head, q_n;
    /* the simulated stimulator (NULL: pulses come over the link) */
    stim_dev *stim;
    size_t stim_k;
    /* outputs */
    FILE *trace, *plog;
    /* counts */
    size_t sent, lost, applied, late, dropped, cancelled, dups, olds, zeros;
    /* how it ended */
    int code;     /* exit code */
    char end[32]; /* "stop", "fault", "signal" */
    char reason[200];
} plant;

/* [us] the width pulse m plays: its own, else --pulse-width (NaN for the
 * zero command). */
static double pulse_width(const plant *pl, const fes_proto_msg *m)
{
    if (!m->u.pulse.trigger)
        return CLI_NAN;
    return m->u.pulse.width_us > 0 ? m->u.pulse.width_us : pl->width_us;
}

static void log_pulse(plant *pl, const fes_proto_msg *m, double applied, double scale, double late,
                      const char *status)
{
    if (!pl->plog)
        return;
    FILE *f = pl->plog;
    fprintf(f, "%llu,", (unsigned long long)m->u.pulse.k);
    rt_put_num(f, m->u.pulse.t_ms, ",");
    rt_put_num(f, applied, ",");
    rt_put_num(f, m->u.pulse.current_ma, ",");
    rt_put_num(f, m->u.pulse.voltage_v, ",");
    fprintf(f, "%d,", m->u.pulse.trigger);
    rt_put_num(f, scale, ",");
    rt_put_num(f, late, ",");
    fprintf(f, "%s,", status);
    rt_put_num(f, pulse_width(pl, m), "\n");
}

static int end_with(plant *pl, int code, const char *end, const char *fmt, ...) FES_PRINTF(4, 5);

static int end_with(plant *pl, int code, const char *end, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(pl->reason, sizeof pl->reason, fmt, ap);
    va_end(ap);
    snprintf(pl->end, sizeof pl->end, "%s", end);
    pl->code = code;
    return -1;
}

/* Stop at every grid point up to t, then at t: the steps of fes control. */
static int advance_to(plant *pl, double t)
{
    for (;;) {
        double g = (double)pl->grid * FES_CONTROL_GRID_MS;
        if (g > t)
            break;
        if (fes_sim_advance(&pl->sim, g) < 0)
            return -1;
        pl->grid++;
    }
    return fes_sim_advance(&pl->sim, t);
}

static void cancel_pending(plant *pl)
{
    for (size_t i = 0; i < pl->np; i++)
        log_pulse(pl, &pl->pending[i], CLI_NAN, CLI_NAN, CLI_NAN, "cancelled");
    pl->cancelled += pl->np;
    pl->np = 0;
}

/* A protocol error by the controller: say so to it, and end. */
static int proto_fault(plant *pl, rt_conn *c, const char *what)
{
    rt_conn_error(c, "proto", what);
    cancel_pending(pl);
    return end_with(pl, FES_EXIT_STOPPED, "fault", "protocol error from the controller: %s", what);
}

/* Fire the pending pulses whose time has come (<= t_ms). */
static int fire_due(plant *pl, double t_ms)
{
    size_t i = 0;
    for (; i < pl->np && pl->pending[i].u.pulse.t_ms <= t_ms; i++) {
        const fes_proto_msg *m = &pl->pending[i];
        double t = m->u.pulse.t_ms, now = fes_sim_time(&pl->sim);
        double late = t >= now ? 0.0 : now - t;
        if (late == 0 && advance_to(pl, t) < 0)
            return -1;
        /* A late one (the plant already sent a sample after t) fires now or
         * not at all; and two pulses cannot share an instant. */
        if (late > pl->late_max_ms ||
            (fes_sim_pulses(&pl->sim) > 0 &&
             fes_sim_last_pulse_ms(&pl->sim) == fes_sim_time(&pl->sim))) {
            log_pulse(pl, m, CLI_NAN, CLI_NAN, late, "dropped");
            pl->dropped++;
            continue;
        }
        double i_ma = m->u.pulse.current_ma;
        double scale = fes_control_scale_for(&pl->p, pl->i_ident_ma, i_ma);
        if (fes_sim_pulse_w(&pl->sim, scale, pulse_width(pl, m)) < 0)
            return -1;
        log_pulse(pl, m, fes_sim_time(&pl->sim), scale, late, late > 0 ? "late" : "on_time");
        pl->applied++;
        pl->late += late > 0;
    }
    memmove(pl->pending, pl->pending + i, (pl->np - i) * sizeof pl->pending[0]);
    pl->np -= i;
    return 0;
}

/* One command from the controller during the session; now_ms is the
 * plant's present (the tick being served). Commands take effect in the
 * order they came: a pulse already due fires before the next line is read,
 * so a later zero command or stop cancels only pulses still to come. */
static int handle(plant *pl, rt_conn *c, const fes_proto_msg *m, double now_ms)
{
    char why[FES_PROTO_LINE_MAX + 64];
    switch (m->kind) {
    case FES_PROTO_PULSE: {
        if (pl->stim)
            return proto_fault(pl, c, "pulse commands go to the simulated stimulator, not over "
                                      "this link");
        fes_proto_error e;
        int o = fes_proto_order_check(&pl->order, m->u.pulse.k, m->u.pulse.t_ms, 0, &e);
        if (o < 0) {
            snprintf(why, sizeof why, "pulse %s", e.msg);
            return proto_fault(pl, c, why);
        }
        if (o != FES_PROTO_FRESH) {
            /* Never fire twice, never go back: ignored, counted. */
            log_pulse(pl, m, CLI_NAN, CLI_NAN, CLI_NAN,
                      o == FES_PROTO_DUPLICATE ? "duplicate" : "old");
            pl->dups += o == FES_PROTO_DUPLICATE;
            pl->olds += o == FES_PROTO_OLD;
            return 0;
        }
        double i = m->u.pulse.current_ma, v = m->u.pulse.voltage_v;
        if (i > pl->i_max_ma || i > pl->ctl_i_max_ma) {
            snprintf(why, sizeof why, "pulse %llu: %.9g mA is above the limit (%.9g mA)",
                     (unsigned long long)m->u.pulse.k, i, fmin(pl->i_max_ma, pl->ctl_i_max_ma));
            return proto_fault(pl, c, why);
        }
        /* The voltage must say what the current says: a mismatch is a
         * broken controller or a damaged line. */
        int vbad = isnan(pl->volts_per_ma)
                       ? !isnan(v)
                       : !(fabs(v - i * pl->volts_per_ma) <= 1e-9 * fmax(1.0, fabs(v)));
        if (vbad && m->u.pulse.trigger) {
            snprintf(why, sizeof why, "pulse %llu: voltage %s does not match %.9g mA x %s V/mA",
                     (unsigned long long)m->u.pulse.k, isnan(v) ? "-" : "given", i,
                     isnan(pl->volts_per_ma) ? "none" : "the configured factor");
            return proto_fault(pl, c, why);
        }
        /* With widths named in the config, every pulse that fires has its
         * own, within both sides' limits; without, none has one. */
        double w = m->u.pulse.width_us, wlo = fmax(pl->w_min_us, pl->ctl_w_min_us),
               whi = fmin(pl->w_max_us, pl->ctl_w_max_us);
        if (m->u.pulse.trigger && (pl->widths ? !(w >= wlo && w <= whi) : w != 0)) {
            if (!pl->widths)
                snprintf(why, sizeof why,
                         "pulse %llu has a width (%.0f us) but the configuration named none",
                         (unsigned long long)m->u.pulse.k, w);
            else if (w == 0)
                snprintf(why, sizeof why,
                         "pulse %llu has no width but the configuration named widths",
                         (unsigned long long)m->u.pulse.k);
            else
                snprintf(why, sizeof why, "pulse %llu: width %.0f us is outside %.0f to %.0f us",
                         (unsigned long long)m->u.pulse.k, w, wlo, whi);
            return proto_fault(pl, c, why);
        }
        if (!m->u.pulse.trigger) {
            /* Zero current: whatever was queued would now fire at 0 mA. */
            cancel_pending(pl);
            log_pulse(pl, m, CLI_NAN, 0.0, CLI_NAN, "zero");
            pl->zeros++;
            return 0;
        }
        if (pl->any_fire && m->u.pulse.t_ms == pl->last_fire_t) {
            snprintf(why, sizeof why, "pulse %llu: a second pulse at %.17g ms",
                     (unsigned long long)m->u.pulse.k, m->u.pulse.t_ms);
            return proto_fault(pl, c, why);
        }
        if (pl->np == PENDING_MAX) {
            snprintf(why, sizeof why, "more than %d pulses waiting for their time", PENDING_MAX);
            return proto_fault(pl, c, why);
        }
        pl->any_fire = 1;
        pl->last_fire_t = m->u.pulse.t_ms;
        pl->pending[pl->np++] = *m;
        return fire_due(pl, now_ms) < 0 ? end_with(pl, FES_EXIT_STOPPED, "fault",
                                                   "the model became non-finite at %.9g ms", now_ms)
                                        : 0;
    }
    case FES_PROTO_STOP:
        cancel_pending(pl);
        return end_with(pl, FES_EXIT_OK, "stop", "stopped by the controller (%s)",
                        m->u.stop.reason);
    case FES_PROTO_ERROR:
        cancel_pending(pl);
        return end_with(pl, FES_EXIT_STOPPED, "fault", "the controller reported an error: %s %s",
                        m->u.error.code, m->u.error.text);
    default:
        snprintf(why, sizeof why, "unexpected '%s' during the session",
                 fes_proto_kind_name((int)m->kind));
        return proto_fault(pl, c, why);
    }
}

/* The pulses the simulated stimulator fired up to plant time t_ms, into
 * the model at their own times (late ones now). */
static int fire_stim(plant *pl, double t_ms)
{
    fes_stim_fired f[32];
    size_t n;
    while ((n = stim_dev_take(pl->stim, f, 32)) > 0)
        for (size_t i = 0; i < n; i++) {
            fes_proto_msg m;
            memset(&m, 0, sizeof m);
            m.kind = FES_PROTO_PULSE;
            m.u.pulse.k = pl->stim_k++;
            m.u.pulse.t_ms = f[i].t_ms;
            m.u.pulse.current_ma = f[i].current_ma;
            m.u.pulse.voltage_v = CLI_NAN;
            m.u.pulse.trigger = 1;
            m.u.pulse.width_us = (double)f[i].width_us; /* as the device fired it */
            double now = fes_sim_time(&pl->sim);
            double at = f[i].t_ms > now ? fmin(f[i].t_ms, t_ms) : now;
            if (advance_to(pl, at) < 0)
                return -1;
            if (fes_sim_pulses(&pl->sim) > 0 &&
                fes_sim_last_pulse_ms(&pl->sim) == fes_sim_time(&pl->sim)) {
                log_pulse(pl, &m, CLI_NAN, CLI_NAN, at - f[i].t_ms, "dropped");
                pl->dropped++;
                continue;
            }
            double scale = fes_control_scale_for(&pl->p, pl->i_ident_ma, f[i].current_ma);
            /* the width the device fired it with (a width model plays it) */
            if (fes_sim_pulse_w(&pl->sim, scale, pulse_width(pl, &m)) < 0)
                return -1;
            double late = at - f[i].t_ms;
            log_pulse(pl, &m, at, scale, late, late > 0 ? "late" : "on_time");
            pl->applied++;
            pl->late += late > 0;
        }
    return 0;
}

/* Read and handle everything the controller sent so far. */
static int drain(plant *pl, rt_conn *c, double now_ms)
{
    for (;;) {
        fes_proto_msg m;
        fes_proto_error e;
        int rc;
        while ((rc = rt_conn_next(c, &m, &e)) != 0) {
            if (rc < 0) {
                char why[FES_PROTO_LINE_MAX + 200];
                snprintf(why, sizeof why, "%s: '%.60s'", e.msg, c->last);
                return proto_fault(pl, c, why);
            }
            if (handle(pl, c, &m, now_ms) < 0)
                return -1;
        }
        rc = rt_conn_pump(c);
        if (rc == 0)
            return 0;
        if (rc < 0) {
            char lost[128];
            cancel_pending(pl);
            return end_with(pl, FES_EXIT_STOPPED, "fault", "controller lost: %s",
                            rt_conn_lost(c, lost, sizeof lost));
        }
    }
}

/* Acquire the sample at t_ms (index j), queue it behind the sensor delay,
 * send those whose time came. */
static int sample(plant *pl, rt_conn *c, uint64_t j, double t_ms)
{
    double f = fes_sim_force(&pl->sim);
    double y = f + (pl->noise ? fes_noise_draw(pl->noise) : 0.0);
    int lost = pl->drops && fes_noise_uniform(pl->drops) < pl->loss;
    /* The sample stamped 0 goes at once, never lost: the controller sets
     * its clock by it (docs/protocol.md). It is the muscle at rest, before
     * any pulse, so sending it early tells the controller nothing a sensor
     * delay would have hidden. */
    double delay = j == 0 ? 0.0 : pl->delay_ms;
    lost = lost && j > 0;
    if (pl->trace) {
        rt_put_num(pl->trace, t_ms, ",");
        rt_put_num(pl->trace, f, ",");
        rt_put_num(pl->trace, y, ",");
        fprintf(pl->trace, "%llu,%d\n", (unsigned long long)j, !lost);
    }
    if (lost) {
        pl->lost++;
    } else {
        size_t at = (pl->q_head + pl->q_n) % pl->q_cap;
        pl->q_t[at] = t_ms;
        pl->q_v[at] = y;
        pl->q_seq[at] = j;
        pl->q_n++;
    }
    while (pl->q_n > 0 && pl->q_t[pl->q_head] + delay <= t_ms * (1 + 1e-12)) {
        fes_proto_msg m;
        memset(&m, 0, sizeof m);
        m.kind = FES_PROTO_FORCE;
        m.u.force.t_ms = pl->q_t[pl->q_head];
        /* A model driven wild is out of the protocol's range: clamp to it,
         * and let the controller's limits deal with the huge error. */
        m.u.force.force_n =
            fmax(-FES_PROTO_FORCE_MAX_N, fmin(FES_PROTO_FORCE_MAX_N, pl->q_v[pl->q_head]));
        m.u.force.seq = pl->q_seq[pl->q_head];
        pl->q_head = (pl->q_head + 1) % pl->q_cap;
        pl->q_n--;
        if (rt_conn_send(c, &m, 100) < 0) {
            cancel_pending(pl);
            return end_with(pl, FES_EXIT_STOPPED, "fault",
                            "controller lost: cannot send a sample (%s)", strerror(errno));
        }
        pl->sent++;
    }
    return 0;
}

/* The controller's config: check it against the device, answer ready. */
static int configure(plant *pl, rt_conn *c, int64_t *t0)
{
    fes_proto_msg m;
    fes_proto_error e;
    char why[256];
    int rc = rt_conn_recv(c, &m, rt_now_ns() + 5000000000LL, &e);
    if (rc != 1 || m.kind != FES_PROTO_CONFIG) {
        snprintf(why, sizeof why, "%s",
                 rc == FES_EPARSE ? e.msg
                 : rc == 1        ? "expected config after hello"
                                  : "no config within 5 s");
        rt_conn_error(c, "config", why);
        cli_msg(pl->cmd, "the controller's configuration: %s", why);
        return FES_EXIT_USAGE;
    }
    why[0] = '\0';
    if (m.u.config.speed != pl->speed)
        snprintf(why, sizeof why, "speed %.9g differs from this plant's %.9g", m.u.config.speed,
                 pl->speed);
    else if (m.u.config.i_max_ma > pl->i_max_ma)
        snprintf(why, sizeof why, "current limit %.9g mA is above this device's %.9g mA",
                 m.u.config.i_max_ma, pl->i_max_ma);
    else if (m.u.config.width_max_us > 0 && pl->stim)
        snprintf(why, sizeof why, "widths over this link: its pulses go to the simulated "
                                  "stimulator");
    else if (m.u.config.width_max_us > 0 && !pl->p.has_width)
        snprintf(why, sizeof why, "widths for a model whose force does not depend on the width "
                                  "(no width block)");
    else if (m.u.config.width_max_us > 0 && (m.u.config.width_min_us < pl->w_min_us ||
                                             m.u.config.width_max_us > pl->w_max_us))
        snprintf(why, sizeof why, "widths %.0f to %.0f us are outside this device's %.0f to %.0f us",
                 m.u.config.width_min_us, m.u.config.width_max_us, pl->w_min_us, pl->w_max_us);
    if (why[0]) {
        rt_conn_error(c, "config", why);
        cli_msg(pl->cmd, "refused the controller's configuration: %s", why);
        return FES_EXIT_USAGE;
    }
    pl->period_ms = m.u.config.period_ms;
    pl->ctl_i_max_ma = m.u.config.i_max_ma;
    pl->volts_per_ma = m.u.config.volts_per_ma;
    pl->widths = m.u.config.width_max_us > 0;
    pl->ctl_w_min_us = m.u.config.width_min_us;
    pl->ctl_w_max_us = m.u.config.width_max_us;
    if (isnan(pl->late_max_ms))
        pl->late_max_ms = pl->period_ms;
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_READY;
    m.u.ready.rate_hz = pl->rate_hz;
    m.u.ready.i_max_ma = pl->i_max_ma;
    if (pl->widths) {
        /* the answer that says this side plays the widths */
        m.u.ready.width_min_us = pl->w_min_us;
        m.u.ready.width_max_us = pl->w_max_us;
    }
    if (rt_conn_send(c, &m, 1000) < 0) {
        cli_msg(pl->cmd, "cannot answer the controller: %s", strerror(errno));
        return FES_EXIT_STOPPED;
    }
    rc = rt_conn_recv(c, &m, rt_now_ns() + 5000000000LL, &e);
    if (rc == 1 && m.kind == FES_PROTO_STOP) {
        cli_msg(pl->cmd, "the controller stopped before the start (%s)", m.u.stop.reason);
        return FES_EXIT_OK;
    }
    /* Plant time 0: when start was read (the bytes' arrival). */
    *t0 = c->t_read_ns;
    if (rc != 1 || m.kind != FES_PROTO_START) {
        const char *w = rc == FES_EPARSE ? e.msg
                        : rc == 1        ? "expected start after ready"
                                         : "no start within 5 s";
        rt_conn_error(c, "proto", w);
        cli_msg(pl->cmd, "the session did not start: %s", w);
        return FES_EXIT_STOPPED;
    }
    return 0;
}

static int run_session(plant *pl, rt_link *l, rt_conn *c, int64_t t0)
{
    for (uint64_t j = 0;; j++) {
        double t = (double)j * pl->ts_ms;
        if (t > FES_PROTO_T_MAX_MS)
            return end_with(pl, FES_EXIT_STOPPED, "fault", "the plant's clock reached %.0f ms",
                            FES_PROTO_T_MAX_MS);
        int64_t tick = t0 + (int64_t)llround(t * 1e6 / pl->speed);
        rt_sleep_until(tick);
        if (rt_signal_caught()) {
            fes_proto_msg m;
            memset(&m, 0, sizeof m);
            m.kind = FES_PROTO_STOP;
            snprintf(m.u.stop.reason, sizeof m.u.stop.reason, "signal");
            rt_conn_send(c, &m, 100);
            cancel_pending(pl);
            return end_with(pl, 128 + rt_signal_caught(), "signal", "stopped by signal %d",
                            rt_signal_caught());
        }
        if (drain(pl, c, t) < 0)
            return -1;
        rt_link_refuse(l, pl->cmd);
        if ((pl->stim && fire_stim(pl, t) < 0) || fire_due(pl, t) < 0 || advance_to(pl, t) < 0)
            return end_with(pl, FES_EXIT_STOPPED, "fault", "the model became non-finite at %.9g ms",
                            t);
        if (sample(pl, c, j, t) < 0)
            return -1;
    }
}

static void *summary_json(const plant *pl, const rt_link *l, const char *model)
{
    json_t *s = json_pack(
        "{s:s,s:o,s:f,s:f,s:f,s:f,s:o,s:I,s:f,s:f,s:o,s:f,s:s}", "model", model, "dt_ms",
        cli_num(pl->dt_ms), "rate_hz", pl->rate_hz, "speed", pl->speed, "i_ident_ma",
        pl->i_ident_ma, "i_max_ma", pl->i_max_ma, "noise_sd_n", cli_num(pl->noise_sd), "seed",
        (json_int_t)pl->seed, "delay_ms", pl->delay_ms, "loss", pl->loss, "late_max_ms",
        cli_num(pl->late_max_ms), "period_ms", pl->period_ms, "link", l->where);
    if (s) {
        json_object_set_new(s, "pulse_width_us", json_real(pl->width_us));
        json_object_set_new(s, "width_min_us", json_real(pl->w_min_us));
        json_object_set_new(s, "width_max_us", json_real(pl->w_max_us));
        /* did the controller send each pulse's width? */
        json_object_set_new(s, "widths", json_boolean(pl->widths));
    }
    json_t *r = json_pack(
        "{s:s,s:s,s:I,s:I,s:I,s:I,s:I,s:I,s:I,s:I,s:I,s:I,s:o,s:o}", "end", pl->end, "reason",
        pl->reason, "samples_sent", (json_int_t)pl->sent, "samples_lost", (json_int_t)pl->lost,
        "pulses_applied", (json_int_t)pl->applied, "pulses_late", (json_int_t)pl->late,
        "pulses_dropped", (json_int_t)pl->dropped, "pulses_cancelled", (json_int_t)pl->cancelled,
        "zero_commands", (json_int_t)pl->zeros, "duplicates", (json_int_t)pl->dups, "out_of_order",
        (json_int_t)pl->olds, "refused", (json_int_t)l->refused, "settings", s, "provenance",
        cli_provenance());
    return r;
}

int cmd_plant(int argc, char **argv)
{
    const char *cmd = "plant";
    static const struct option longopts[] = {RT_LINK_LONGOPTS,
                                             {"model", required_argument, NULL, 'm'},
                                             {"dt", required_argument, NULL, 't'},
                                             {"rate", required_argument, NULL, 'r'},
                                             {"i-ident", required_argument, NULL, 'I'},
                                             {"i-max", required_argument, NULL, 'X'},
                                             {"pulse-width", required_argument, NULL,
                                              'W' + 256},
                                             {"width-min", required_argument, NULL, OPT_WIDTH_MIN},
                                             {"width-max", required_argument, NULL, OPT_WIDTH_MAX},
                                             {"noise", required_argument, NULL, 'n'},
                                             {"seed", required_argument, NULL, 's'},
                                             {"delay", required_argument, NULL, 'd'},
                                             {"loss", required_argument, NULL, 'l'},
                                             {"late-max", required_argument, NULL, 'M'},
                                             {"output", required_argument, NULL, 'o'},
                                             {"pulses", required_argument, NULL, 'p'},
                                             {"json", required_argument, NULL, 'j'},
                                             {"stim-device", required_argument, NULL,
                                              OPT_STIM_DEVICE},
                                             {"stim-link", required_argument, NULL, OPT_STIM_LINK},
                                             {"stim-fault", required_argument, NULL,
                                              OPT_STIM_FAULT},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    cli_opts opts = {.cmd = cmd, .shortopts = ":o:h", .longopts = longopts};
    plant pl;
    memset(&pl, 0, sizeof pl);
    pl.cmd = cmd;
    pl.rate_hz = 1000;
    pl.i_ident_ma = FES_CONTROL_I_IDENT_DEFAULT_MA;
    pl.width_us = 500.0;
    pl.w_min_us = FES_CTL_WIDTH_MIN_DEFAULT_US;
    pl.w_max_us = FES_CTL_WIDTH_MAX_DEFAULT_US;
    pl.i_max_ma = FES_CONTROL_I_MAX_DEFAULT_MA;
    pl.seed = 1;
    pl.late_max_ms = CLI_NAN;
    pl.code = FES_EXIT_USAGE;
    rt_link l;
    rt_link_init(&l);
    rt_conn c;
    rt_conn_init(&c, -1, -1, 0);
    const char *model = NULL, *out = NULL, *pulses = NULL, *json = NULL;
    fes_ofile of_out = {0}, of_pulses = {0}, of_json = {0};
    fes_error err;
    json_t *summary = NULL;
    int ch, rc = FES_EXIT_USAGE, taken;
    int64_t t0 = 0;
    const char *stim_device = NULL, *stim_link = NULL, *stim_fault = NULL;
    fes_stim_proto stim_proto = FES_STIM_SM2;
    fes_stim_fault_kind fault = FES_STIM_FAULT_NONE;
    double fault_ms = 0;
    int speed_given = 0;
    static stim_dev sdev;
    memset(&sdev, 0, sizeof sdev);
    optind = 1;
    while ((ch = cli_getopt(&opts, argc, argv)) != -1) {
        speed_given |= ch == 'x';
        if ((taken = rt_link_option(&l, cmd, ch, optarg)) != 0) {
            if (taken < 0)
                goto cleanup;
            continue;
        }
        int ok = 0;
        switch (ch) {
        case 'm': model = optarg; break;
        case 't': ok = cli_double_min(cmd, "--dt", optarg, 0, 0, "ms", &pl.dt_ms); break;
        case 'r': ok = cli_double_min(cmd, "--rate", optarg, 0, 0, "Hz", &pl.rate_hz); break;
        case 'I': ok = cli_double_min(cmd, "--i-ident", optarg, 0, 0, "mA", &pl.i_ident_ma); break;
        case 'X': ok = cli_double_min(cmd, "--i-max", optarg, 0, 0, "mA", &pl.i_max_ma); break;
        case 'W' + 256:
            ok = cli_double_min(cmd, "--pulse-width", optarg, 0, 0, "us", &pl.width_us);
            break;
        case OPT_WIDTH_MIN:
        case OPT_WIDTH_MAX: {
            const char *name = ch == OPT_WIDTH_MIN ? "--width-min" : "--width-max";
            double *w = ch == OPT_WIDTH_MIN ? &pl.w_min_us : &pl.w_max_us;
            ok = cli_double_min(cmd, name, optarg, 1, 1, "us", w);
            if (ok >= 0 && (*w != floor(*w) || *w > FES_PROTO_WIDTH_MAX_US)) {
                cli_msg(cmd, "%s: %s is not a whole number of us in 1-%u", name, optarg,
                        FES_PROTO_WIDTH_MAX_US);
                ok = -1;
            }
            break;
        }
        case 'n': ok = cli_double_min(cmd, "--noise", optarg, 0, 1, "N", &pl.noise_sd); break;
        case 's': ok = cli_u64(cmd, "--seed", optarg, &pl.seed); break;
        case 'd': ok = cli_double_min(cmd, "--delay", optarg, 0, 1, "ms", &pl.delay_ms); break;
        case 'l': ok = cli_double_min(cmd, "--loss", optarg, 0, 1, "", &pl.loss); break;
        case 'M':
            ok = cli_double_min(cmd, "--late-max", optarg, 0, 1, "ms", &pl.late_max_ms);
            break;
        case 'o': out = optarg; break;
        case 'p': pulses = optarg; break;
        case 'j': json = optarg; break;
        case OPT_STIM_DEVICE:
            stim_device = optarg;
            ok = stim_proto_parse(cmd, "--stim-device", optarg, &stim_proto);
            break;
        case OPT_STIM_LINK: stim_link = optarg; break;
        case OPT_STIM_FAULT: stim_fault = optarg; break;
        case 'h': printf(usage, stim_help, rt_link_help); return FES_EXIT_OK;
        default: goto cleanup;
        }
        if (ok < 0)
            goto cleanup;
    }
    if (!model) {
        cli_msg(cmd, "--model is required; see 'fes plant --help'");
        goto cleanup;
    }
    if ((stim_link || stim_fault) && !stim_device) {
        cli_msg(cmd, "%s needs --stim-device", stim_link ? "--stim-link" : "--stim-fault");
        goto cleanup;
    }
    if (stim_device && !stim_link) {
        cli_msg(cmd, "--stim-device needs --stim-link PATH");
        goto cleanup;
    }
    if (stim_device && speed_given) {
        cli_msg(cmd, "--speed is refused with --stim-device: a stimulator's timings are wall time");
        goto cleanup;
    }
    if (stim_fault) {
        char word[32];
        const char *at = strchr(stim_fault, '@');
        size_t n = at ? (size_t)(at - stim_fault) : 0;
        if (!at || n >= sizeof word) {
            cli_msg(cmd, "--stim-fault: '%s' is not KIND@MS", stim_fault);
            goto cleanup;
        }
        memcpy(word, stim_fault, n);
        word[n] = '\0';
        if (fes_stim_fault_parse(word, &fault) < 0 ||
            (stim_proto == FES_STIM_SM4 &&
             (fault == FES_STIM_FAULT_EMERGENCY || fault == FES_STIM_FAULT_MODULE))) {
            cli_msg(cmd,
                    "--stim-fault: '%s' is not a fault of %s (electrode%s, garble, silent, "
                    "unplug)",
                    word, stim_device, stim_proto == FES_STIM_SM2 ? ", emergency, module" : "");
            goto cleanup;
        }
        if (cli_double_min(cmd, "--stim-fault", at + 1, 0, 1, "ms", &fault_ms) < 0)
            goto cleanup;
    }
    if (pl.w_min_us > pl.w_max_us) {
        cli_msg(cmd, "--width-min %.0f us is above --width-max %.0f us", pl.w_min_us, pl.w_max_us);
        goto cleanup;
    }
    if (pl.loss >= 1) {
        cli_msg(cmd, "--loss: %g must be below 1", pl.loss);
        goto cleanup;
    }
    if (pl.rate_hz > FES_PROTO_RATE_MAX_HZ || pl.i_max_ma > FES_PROTO_CURRENT_MAX_MA) {
        cli_msg(cmd, "%s is above the protocol's %g",
                pl.rate_hz > FES_PROTO_RATE_MAX_HZ ? "--rate" : "--i-max",
                pl.rate_hz > FES_PROTO_RATE_MAX_HZ ? FES_PROTO_RATE_MAX_HZ
                                                   : FES_PROTO_CURRENT_MAX_MA);
        goto cleanup;
    }
    pl.ts_ms = 1000.0 / pl.rate_hz;
    if (pl.delay_ms / pl.ts_ms > 1e6) {
        cli_msg(cmd, "--delay: %g ms is more than a million samples", pl.delay_ms);
        goto cleanup;
    }
    if ((rc = cli_load_model(cmd, model, &pl.p)) != 0)
        goto cleanup;
    rc = FES_EXIT_USAGE;
    if (fes_sim_init(&pl.sim, &pl.p, pl.dt_ms, &err) < 0) {
        cli_error(cmd, &err);
        goto cleanup;
    }
    if ((rc = rt_link_finish(&l, cmd)) != 0)
        goto cleanup;
    rc = FES_EXIT_USAGE;
    pl.speed = l.speed;
    if (l.kind == RT_STDIO &&
        ((out && strcmp(out, "-") == 0) || (pulses && strcmp(pulses, "-") == 0) ||
         (json && strcmp(json, "-") == 0))) {
        cli_msg(cmd, "with --stdio, standard output is the protocol: write -o, --pulses and "
                     "--json to files");
        goto cleanup;
    }
    if ((out && cli_probe_output(cmd, out)) || (pulses && cli_probe_output(cmd, pulses)) ||
        (json && cli_probe_output(cmd, json)))
        goto cleanup;
    /* Everything the session needs is allocated before it starts. */
    pl.q_cap = (size_t)ceil(pl.delay_ms / pl.ts_ms) + 2;
    pl.q_t = malloc(pl.q_cap * sizeof(double));
    pl.q_v = malloc(pl.q_cap * sizeof(double));
    pl.q_seq = malloc(pl.q_cap * sizeof(uint64_t));
    if (pl.noise_sd > 0)
        pl.noise = fes_noise_alloc(pl.seed, pl.noise_sd);
    if (pl.loss > 0)
        pl.drops = fes_noise_alloc(pl.seed ^ 0x9e3779b97f4a7c15ull, 0.0);
    if (!pl.q_t || !pl.q_v || !pl.q_seq || (pl.noise_sd > 0 && !pl.noise) ||
        (pl.loss > 0 && !pl.drops)) {
        cli_msg(cmd, "out of memory");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    if (rt_signals_install() < 0) {
        cli_msg(cmd, "cannot install the signal handlers");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    rt_tune(cmd, l.realtime);
    fes_proto_order_init(&pl.order);

    /* Opened now (a temporary name, renamed at the end): nothing to do
     * between the start and the first sample. */
    if ((out && fes_ofile_open(&of_out, out, &err) < 0) ||
        (pulses && fes_ofile_open(&of_pulses, pulses, &err) < 0)) {
        cli_error(cmd, &err);
        goto cleanup;
    }
    pl.trace = out ? of_out.fp : NULL;
    pl.plog = pulses ? of_pulses.fp : NULL;
    if (pl.trace)
        fputs("t_ms,force_n,measured_n,seq,sent\n", pl.trace);
    if (pl.plog)
        fputs("k,t_ms,applied_ms,current_ma,voltage_v,trigger,scale,late_ms,status,width_us\n",
              pl.plog);

    /* The simulated stimulator runs from now on: it repeats Init while
     * nobody is connected. */
    if (stim_device) {
        if ((rc = stim_dev_start(&sdev, cmd, stim_proto, stim_link, fault, fault_ms)) != 0)
            goto cleanup;
        pl.stim = &sdev;
        if (sdev.warn[0])
            cli_msg(cmd, "warning: %s: %s (a pseudo-terminal has no parity)", stim_link,
                    sdev.warn);
    }
    /* Wait for a controller; a refused one changes nothing here. */
    if ((rc = rt_link_open(&l, cmd, FES_PROTO_PLANT, &c)) != 0 ||
        (rc = configure(&pl, &c, &t0)) != 0)
        goto cleanup;
    if (pl.stim)
        stim_dev_session_start(pl.stim, t0);
    run_session(&pl, &l, &c, t0);
    if (pl.stim) {
        /* The last pulses the device fired before the stop go in too. */
        fire_stim(&pl, fes_sim_time(&pl.sim));
        stim_dev_stop(pl.stim);
    }
    rc = pl.code;
    if (rc == FES_EXIT_OK)
        cli_msg(cmd, "%s", pl.reason);
    else
        cli_msg(cmd, "session ended: %s", pl.reason);
    cli_msg(cmd,
            "%zu samples sent, %zu lost; %zu pulses applied (%zu late), %zu dropped, %zu "
            "cancelled, %zu duplicate, %zu out of order; %zu connections refused",
            pl.sent, pl.lost, pl.applied, pl.late, pl.dropped, pl.cancelled, pl.dups, pl.olds,
            l.refused);
    if (pl.stim)
        cli_msg(cmd, "simulated stimulator: %llu pulses fired, %llu frames refused, %llu watchdog "
                     "expiries",
                (unsigned long long)sdev.fired, (unsigned long long)sdev.dev.refused,
                (unsigned long long)sdev.dev.watchdog_expiries);
    if (json) {
        summary = summary_json(&pl, &l, model);
        if (summary && pl.stim)
            json_object_set_new(
                summary, "stimulator",
                json_pack("{s:s,s:s,s:s,s:f,s:I,s:I,s:I}", "protocol", stim_device, "link",
                          stim_link, "fault", fes_stim_fault_name(fault), "fault_ms", fault_ms,
                          "fired", (json_int_t)sdev.fired, "refused",
                          (json_int_t)sdev.dev.refused, "watchdog_expiries",
                          (json_int_t)sdev.dev.watchdog_expiries));
        if (!summary || fes_ofile_open(&of_json, json, &err) < 0 ||
            cli_json_put(&of_json, summary) < 0) {
            cli_msg(cmd, "cannot write the summary to '%s'", json);
            rc = FES_EXIT_FAIL;
            goto cleanup;
        }
    }
    if ((out && fes_ofile_commit(&of_out, &err) < 0) ||
        (pulses && fes_ofile_commit(&of_pulses, &err) < 0) ||
        (json && fes_ofile_commit(&of_json, &err) < 0)) {
        cli_error(cmd, &err);
        rc = FES_EXIT_FAIL;
    }
cleanup:
    stim_dev_stop(&sdev);
    rt_conn_close(&c);
    rt_link_close(&l);
    fes_ofile_abort(&of_out);
    fes_ofile_abort(&of_pulses);
    fes_ofile_abort(&of_json);
    json_decref(summary);
    fes_noise_free(pl.noise);
    fes_noise_free(pl.drops);
    free(pl.q_t);
    free(pl.q_v);
    free(pl.q_seq);
    return rc;
}
