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
#include <unistd.h>

#include <jansson.h>

#include "fes/control.h"
#include "fes/io.h"
#include "fes/joint_json.h"
#include "fes/manifest.h"
#include "fes/serial.h"
#include "fes/plant.h"
#include "fes/sim.h"
#include "loop.h"
#include "rt.h"
#include "stimlink.h"

enum { OPT_STIM_DEVICE = 0x501, OPT_STIM_LINK = 0x502, OPT_STIM_FAULT = 0x503 };
enum { OPT_WIDTH_MIN = 0x504, OPT_WIDTH_MAX = 0x505 };
enum { OPT_SENSOR_LINK = 0x506, OPT_SENSOR_RATE, OPT_SENSOR_GAIN, OPT_SENSOR_ZERO };
enum { OPT_JOINT = 0x50a };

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
    "                    (the line goes away)\n"
    "  --sensor-link PATH  be a load cell too: a pseudo-terminal linked at PATH\n"
    "                    writing one reading a line, gain x force + zero (with\n"
    "                    --noise, gain x the noisy force) as %%.6g; raw, never\n"
    "                    blocking (lines nobody reads are dropped). With\n"
    "                    --stim-device and no --listen/--connect/--stdio the\n"
    "                    plant is the whole rig: its clock starts when it starts\n"
    "                    and it exits after the stimulator's stop (or a signal)\n"
    "  --sensor-rate HZ  readings per second of wall time (default 1000; at most\n"
    "                    --rate: one per model sample at most)\n"
    "  --sensor-gain G   sensor units per newton (default 1)\n"
    "  --sensor-zero U   the reading at no force (default 0)\n";

static const char usage[] =
    "usage: fes plant --model MODEL (--listen ADDR:PORT|unix:PATH | --connect ADDR:PORT |\n"
    "                 --stdio) [--token-file F | --token T] [--rate HZ] [--speed N]\n"
    "                 [--noise SD] [--seed S] [--delay MS] [--loss P] [-o TRACE.csv]\n"
    "                 [--pulses PULSES.csv] [--json OUT.json] [more options below]\n"
    "                 [--stim-device sm2|sm4 --stim-link PATH [--stim-fault KIND@MS]\n"
    "                  [--sensor-link PATH [--sensor-rate HZ] [--sensor-gain G]\n"
    "                  [--sensor-zero U]]]\n"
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
    "  --joint J         the muscle drives a knee: knee or a joint file (docs/knee.md);\n"
    "                    a controller that asks for the angle (fes run --ref-angle)\n"
    "                    gets an angle line after every force sample (docs/protocol.md\n"
    "                    section 3b); one that does not sees the force alone\n"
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
    "                    (with a joint, then theta_deg)\n"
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

/* What the command keeps around the library's plant (fes/plant.h). */
typedef struct plant {
    const char *cmd;
    fes_params p;
    fes_plant_options o;
    fes_plant *pl;
    /* the simulated stimulator (NULL: pulses come over the link) */
    stim_dev *stim;
    /* the load cell (fd -1: none) */
    int sensor_fd;
    double sensor_rate_hz, sensor_gain, sensor_zero;
    uint64_t sensor_lines, sensor_dropped;
    double sensor_next_ms; /* [plant ms] the next reading is due */
    /* outputs */
    FILE *trace, *plog;
    /* how it ended */
    int code; /* exit code */
} plant;

/* The pulse log's row (fes_plant_set_log). */
static void log_pulse(void *ctx, const fes_plant_pulse_log *e)
{
    FILE *f = ctx;
    fprintf(f, "%llu,", (unsigned long long)e->k);
    rt_put_num(f, e->t_ms, ",");
    rt_put_num(f, e->applied_ms, ",");
    rt_put_num(f, e->current_ma, ",");
    rt_put_num(f, e->voltage_v, ",");
    fprintf(f, "%d,", e->trigger);
    rt_put_num(f, e->scale, ",");
    rt_put_num(f, e->late_ms, ",");
    fprintf(f, "%s,", fes_plant_status_name(e->status));
    rt_put_num(f, e->width_us, "\n");
}

/* The pulses the simulated stimulator fired so far, into the model at
 * their own times (late ones at the latest at t_ms). */
static void fire_stim(plant *x, double t_ms)
{
    fes_stim_fired f[32];
    size_t n;
    while ((n = stim_dev_take(x->stim, f, 32)) > 0)
        for (size_t i = 0; i < n; i++)
            fes_plant_on_fired(x->pl, f[i].t_ms, f[i].current_ma, (double)f[i].width_us, t_ms);
}

/* Read and hand the library everything the controller sent so far; a
 * protocol error is answered. */
static void drain(plant *x, rt_conn *c, double now_ms)
{
    for (;;) {
        fes_proto_msg m;
        fes_proto_error e;
        int rc;
        while ((rc = rt_conn_next(c, &m, &e)) != 0) {
            if (rc < 0)
                fes_plant_abort(x->pl, FES_PLANT_END_PROTOCOL, "%s: '%.60s'", e.msg, c->last);
            else
                fes_plant_on_msg(x->pl, &m, now_ms);
            const char *reply = fes_plant_reply(x->pl);
            if (reply)
                rt_conn_error(c, "proto", reply);
            if (fes_plant_get_end(x->pl) != FES_PLANT_RUNNING)
                return;
        }
        rc = rt_conn_pump(c);
        if (rc == 0)
            return;
        if (rc < 0) {
            char lost[128];
            fes_plant_abort(x->pl, FES_PLANT_END_PEER_LOST, "%s",
                            rt_conn_lost(c, lost, sizeof lost));
            return;
        }
    }
}

/* The acquired sample's trace row (with a joint, its angle too). */
static void trace_row(plant *x, const fes_plant_sample *acq)
{
    if (!x->trace)
        return;
    rt_put_num(x->trace, acq->t_ms, ",");
    rt_put_num(x->trace, acq->force_n, ",");
    rt_put_num(x->trace, acq->measured_n, ",");
    fprintf(x->trace, "%llu,%d%s", (unsigned long long)acq->seq, acq->sent,
            x->p.has_joint ? "," : "\n");
    if (x->p.has_joint)
        rt_put_num(x->trace, acq->theta_deg, "\n");
}

/* The acquired sample's trace row, and the lines whose delay is over
 * sent (force, and the angle where the controller asked for it). */
static void send_samples(plant *x, rt_conn *c, const fes_plant_sample *acq)
{
    trace_row(x, acq);
    fes_proto_msg m;
    while (fes_plant_next_force(x->pl, &m) == 1) {
        if (rt_conn_send(c, &m, 100) < 0) {
            fes_plant_abort(x->pl, FES_PLANT_END_PEER_LOST, "cannot send a sample (%s)",
                            strerror(errno));
            return;
        }
        fes_plant_force_sent(x->pl);
    }
}

/* The controller's config: checked by the library against the device,
 * answered ready. */
static int configure(plant *x, rt_conn *c, int64_t *t0)
{
    fes_proto_msg m, ready;
    fes_proto_error e;
    fes_error err;
    char why[256];
    int rc = rt_conn_recv(c, &m, rt_now_ns() + 5000000000LL, &e);
    if (rc != 1 || m.kind != FES_PROTO_CONFIG) {
        snprintf(why, sizeof why, "%s",
                 rc == FES_EPARSE ? e.msg
                 : rc == 1        ? "expected config after hello"
                                  : "no config within 5 s");
        rt_conn_error(c, "config", why);
        cli_msg(x->cmd, "the controller's configuration: %s", why);
        return FES_EXIT_USAGE;
    }
    if (fes_plant_configure(x->pl, &m, &ready, &err) < 0) {
        rt_conn_error(c, "config", err.msg);
        cli_msg(x->cmd, "refused the controller's configuration: %s", err.msg);
        return FES_EXIT_USAGE;
    }
    if (rt_conn_send(c, &ready, 1000) < 0) {
        cli_msg(x->cmd, "cannot answer the controller: %s", strerror(errno));
        return FES_EXIT_STOPPED;
    }
    rc = rt_conn_recv(c, &m, rt_now_ns() + 5000000000LL, &e);
    if (rc == 1 && m.kind == FES_PROTO_STOP) {
        cli_msg(x->cmd, "the controller stopped before the start (%s)", m.u.stop.reason);
        return FES_EXIT_OK;
    }
    /* Plant time 0: when start was read (the bytes' arrival). */
    *t0 = c->t_read_ns;
    if (rc != 1 || m.kind != FES_PROTO_START) {
        const char *w = rc == FES_EPARSE ? e.msg
                        : rc == 1        ? "expected start after ready"
                                         : "no start within 5 s";
        rt_conn_error(c, "proto", w);
        cli_msg(x->cmd, "the session did not start: %s", w);
        return FES_EXIT_STOPPED;
    }
    return 0;
}

static void sensor_line(plant *x, const fes_plant_sample *acq, double *next_ms);

/* The ticks on the monotonic clock, until the session ends. */
static void run_session(plant *x, rt_link *l, rt_conn *c, int64_t t0)
{
    for (uint64_t j = 0;; j++) {
        double t;
        if (fes_plant_begin_tick(x->pl, j, &t) < 0)
            return;
        int64_t tick = t0 + (int64_t)llround(t * 1e6 / x->o.speed);
        rt_sleep_until(tick);
        if (rt_signal_caught()) {
            fes_proto_msg m;
            memset(&m, 0, sizeof m);
            m.kind = FES_PROTO_STOP;
            snprintf(m.u.stop.reason, sizeof m.u.stop.reason, "signal");
            rt_conn_send(c, &m, 100);
            fes_plant_on_signal(x->pl, rt_signal_caught());
            return;
        }
        drain(x, c, t);
        if (fes_plant_get_end(x->pl) != FES_PLANT_RUNNING)
            return;
        rt_link_refuse(l, x->cmd);
        if (x->stim)
            fire_stim(x, t);
        fes_plant_sample acq;
        if (fes_plant_end_tick(x->pl, &acq) < 0)
            return;
        send_samples(x, c, &acq);
        sensor_line(x, &acq, &x->sensor_next_ms);
    }
}

/* The load cell's reading of sample acq, if one is due at its time: a
 * line nobody reads is dropped, never queued. */
static void sensor_line(plant *x, const fes_plant_sample *acq, double *next_ms)
{
    if (x->sensor_fd < 0 || acq->t_ms < *next_ms)
        return;
    *next_ms += 1000.0 / x->sensor_rate_hz;
    if (*next_ms <= acq->t_ms)
        *next_ms = acq->t_ms + 1000.0 / x->sensor_rate_hz;
    char line[48];
    int n = snprintf(line, sizeof line, "%.6g\n",
                     x->sensor_gain * acq->measured_n + x->sensor_zero);
    if (write(x->sensor_fd, line, (size_t)n) == n)
        x->sensor_lines++;
    else
        x->sensor_dropped++;
}

/* The simulated rig: no controller on a link, the stimulator's pulses
 * into the model and the force out on the load cell, from t0 until the
 * stimulator's stop or a signal. Returns the exit code. */
static int run_rig(plant *x, stim_dev *sd, int64_t t0)
{
    double *next_ms = &x->sensor_next_ms;
    uint64_t stops0;
    pthread_mutex_lock(&sd->mu);
    stops0 = sd->dev.stops;
    pthread_mutex_unlock(&sd->mu);
    for (uint64_t j = 0;; j++) {
        double t;
        if (fes_plant_begin_tick(x->pl, j, &t) < 0)
            return FES_EXIT_STOPPED;
        rt_sleep_until(t0 + (int64_t)llround(t * 1e6));
        if (rt_signal_caught()) {
            fes_plant_on_signal(x->pl, rt_signal_caught());
            return 128 + rt_signal_caught();
        }
        fire_stim(x, t);
        fes_plant_sample acq;
        if (fes_plant_end_tick(x->pl, &acq) < 0)
            return FES_EXIT_STOPPED;
        trace_row(x, &acq);
        sensor_line(x, &acq, next_ms);
        pthread_mutex_lock(&sd->mu);
        int stopped = sd->dev.stops != stops0 || sd->gone;
        pthread_mutex_unlock(&sd->mu);
        if (stopped)
            return FES_EXIT_OK;
    }
}

/* The exit code and the summary's word for how the session ended. */
static int end_code(const fes_plant *pl, const char **word)
{
    switch (fes_plant_get_end(pl)) {
    case FES_PLANT_END_STOP: *word = "stop"; return FES_EXIT_OK;
    case FES_PLANT_END_SIGNAL: *word = "signal"; return 128 + fes_plant_signal(pl);
    default: *word = "fault"; return FES_EXIT_STOPPED;
    }
}

static void *summary_json(const plant *x, const rt_link *l, const char *model)
{
    const fes_plant_options *o = &x->o;
    fes_plant_stats st;
    fes_plant_get_stats(x->pl, &st);
    const char *end;
    end_code(x->pl, &end);
    json_t *s = json_pack(
        "{s:s,s:o,s:f,s:f,s:f,s:f,s:o,s:I,s:f,s:f,s:o,s:f,s:s}", "model", model, "dt_ms",
        cli_num(o->dt_ms), "rate_hz", o->rate_hz, "speed", o->speed, "i_ident_ma",
        o->i_ident_ma, "i_max_ma", o->i_max_ma, "noise_sd_n", cli_num(o->noise_sd_n), "seed",
        (json_int_t)o->seed, "delay_ms", o->delay_ms, "loss", o->loss, "late_max_ms",
        cli_num(fes_plant_late_max_ms(x->pl)), "period_ms", fes_plant_period_ms(x->pl), "link",
        l->where);
    if (s) {
        json_object_set_new(s, "pulse_width_us", json_real(o->pulse_width_us));
        json_object_set_new(s, "width_min_us", json_real(o->width_min_us));
        json_object_set_new(s, "width_max_us", json_real(o->width_max_us));
        /* did the controller send each pulse's width? */
        json_object_set_new(s, "widths", json_boolean(fes_plant_widths(x->pl)));
        /* did it ask for the angle (docs/protocol.md section 3b)? */
        json_object_set_new(s, "joint", json_boolean(x->p.has_joint));
        json_object_set_new(s, "angle", json_boolean(fes_plant_angle(x->pl)));
    }
    json_t *r = json_pack(
        "{s:s,s:s,s:I,s:I,s:I,s:I,s:I,s:I,s:I,s:I,s:I,s:I,s:o,s:o}", "end", end, "reason",
        fes_plant_message(x->pl), "samples_sent", (json_int_t)st.sent, "samples_lost",
        (json_int_t)st.lost, "pulses_applied", (json_int_t)st.applied, "pulses_late",
        (json_int_t)st.late, "pulses_dropped", (json_int_t)st.dropped, "pulses_cancelled",
        (json_int_t)st.cancelled, "zero_commands", (json_int_t)st.zeros, "duplicates",
        (json_int_t)st.duplicates, "out_of_order", (json_int_t)st.olds, "refused",
        (json_int_t)l->refused, "settings", s, "provenance", cli_provenance());
    if (r)
        json_object_set_new(r, "angles_sent", json_integer((json_int_t)st.angles_sent));
    return r;
}

int cmd_plant(int argc, char **argv)
{
    const char *cmd = "plant";
    static const struct option longopts[] = {RT_LINK_LONGOPTS,
                                             {"model", required_argument, NULL, 'm'},
                                             {"joint", required_argument, NULL, OPT_JOINT},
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
                                             {"sensor-link", required_argument, NULL,
                                              OPT_SENSOR_LINK},
                                             {"sensor-rate", required_argument, NULL,
                                              OPT_SENSOR_RATE},
                                             {"sensor-gain", required_argument, NULL,
                                              OPT_SENSOR_GAIN},
                                             {"sensor-zero", required_argument, NULL,
                                              OPT_SENSOR_ZERO},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    cli_opts opts = {.cmd = cmd, .shortopts = ":o:h", .longopts = longopts};
    plant pl;
    memset(&pl, 0, sizeof pl);
    pl.cmd = cmd;
    fes_plant_options_init(&pl.o);
    pl.code = FES_EXIT_USAGE;
    pl.sensor_fd = -1;
    pl.sensor_rate_hz = 1000;
    pl.sensor_gain = 1;
    const char *sensor_link = NULL;
    int sensor_keep = -1, rig = 0;
    unsigned long long seed = pl.o.seed;
    rt_link l;
    rt_link_init(&l);
    rt_conn c;
    rt_conn_init(&c, -1, -1, 0);
    const char *model = NULL, *out = NULL, *pulses = NULL, *json = NULL, *joint = NULL;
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
        case OPT_JOINT: joint = optarg; break;
        case 't': ok = cli_double_min(cmd, "--dt", optarg, 0, 0, "ms", &pl.o.dt_ms); break;
        case 'r': ok = cli_double_min(cmd, "--rate", optarg, 0, 0, "Hz", &pl.o.rate_hz); break;
        case 'I':
            ok = cli_double_min(cmd, "--i-ident", optarg, 0, 0, "mA", &pl.o.i_ident_ma);
            break;
        case 'X': ok = cli_double_min(cmd, "--i-max", optarg, 0, 0, "mA", &pl.o.i_max_ma); break;
        case 'W' + 256:
            ok = cli_double_min(cmd, "--pulse-width", optarg, 0, 0, "us", &pl.o.pulse_width_us);
            break;
        case OPT_WIDTH_MIN:
        case OPT_WIDTH_MAX: {
            const char *name = ch == OPT_WIDTH_MIN ? "--width-min" : "--width-max";
            double *w = ch == OPT_WIDTH_MIN ? &pl.o.width_min_us : &pl.o.width_max_us;
            ok = cli_double_min(cmd, name, optarg, 1, 1, "us", w);
            break;
        }
        case 'n': ok = cli_double_min(cmd, "--noise", optarg, 0, 1, "N", &pl.o.noise_sd_n); break;
        case 's': ok = cli_u64(cmd, "--seed", optarg, &seed); break;
        case 'd': ok = cli_double_min(cmd, "--delay", optarg, 0, 1, "ms", &pl.o.delay_ms); break;
        case 'l': ok = cli_double_min(cmd, "--loss", optarg, 0, 1, "", &pl.o.loss); break;
        case 'M':
            ok = cli_double_min(cmd, "--late-max", optarg, 0, 1, "ms", &pl.o.late_max_ms);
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
        case OPT_SENSOR_LINK: sensor_link = optarg; break;
        case OPT_SENSOR_RATE:
            ok = cli_double_min(cmd, "--sensor-rate", optarg, 0, 0, "Hz", &pl.sensor_rate_hz);
            break;
        case OPT_SENSOR_GAIN: ok = cli_double(cmd, "--sensor-gain", optarg, &pl.sensor_gain); break;
        case OPT_SENSOR_ZERO: ok = cli_double(cmd, "--sensor-zero", optarg, &pl.sensor_zero); break;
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
    pl.o.seed = seed;
    pl.o.external_pulses = stim_device != NULL;
    static const char *const names[FES_PLANT_OPT_COUNT] = {"--rate",      "--i-max",
                                                           "--width-min", "--width-max",
                                                           "--loss",      "--delay"};
    if (fes_plant_options_check(&pl.o, names, &err) < 0) {
        cli_error(cmd, &err);
        goto cleanup;
    }
    if ((rc = cli_load_model(cmd, model, &pl.p)) != 0)
        goto cleanup;
    rc = FES_EXIT_USAGE;
    /* the knee, replacing a joint block the model may have */
    if (joint) {
        if ((rc = fes_joint_resolve(joint, &pl.p.joint, &err)) < 0) {
            cli_error(cmd, &err);
            rc = cli_exit_code(rc);
            goto cleanup;
        }
        pl.p.has_joint = 1;
        rc = FES_EXIT_USAGE;
    }
    {
        /* the model's checks before the link's, as the simulator's */
        fes_sim s;
        if (fes_sim_init(&s, &pl.p, pl.o.dt_ms, &err) < 0) {
            cli_error(cmd, &err);
            goto cleanup;
        }
    }
    /* a stimulator without a link: the plant is the whole rig */
    rig = stim_device && !l.listen && !l.connect && !l.stdio;
    if (rig && !sensor_link) {
        cli_msg(cmd, "--stim-device without --listen, --connect or --stdio needs --sensor-link "
                     "(the force must go somewhere)");
        goto cleanup;
    }
    if (sensor_link && !stim_device) {
        cli_msg(cmd, "--sensor-link needs --stim-device (the rig's load cell)");
        goto cleanup;
    }
    if (rig && json) {
        cli_msg(cmd, "--json is the summary of a link session: not with the rig alone");
        goto cleanup;
    }
    if (rig)
        snprintf(l.where, sizeof l.where, "%s", "rig");
    else if ((rc = rt_link_finish(&l, cmd)) != 0)
        goto cleanup;
    rc = FES_EXIT_USAGE;
    pl.o.speed = l.speed;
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
    if (!(pl.pl = fes_plant_alloc())) {
        cli_msg(cmd, "out of memory");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    if ((rc = fes_plant_set(pl.pl, &pl.p, &pl.o, &err)) < 0) {
        cli_error(cmd, &err);
        rc = rc == FES_ENOMEM ? FES_EXIT_FAIL : FES_EXIT_USAGE;
        goto cleanup;
    }
    rc = FES_EXIT_USAGE;
    if (rt_signals_install() < 0) {
        cli_msg(cmd, "cannot install the signal handlers");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    rt_tune(cmd, l.realtime);

    /* Opened now (a temporary name, renamed at the end): nothing to do
     * between the start and the first sample. */
    if ((out && fes_ofile_open(&of_out, out, &err) < 0) ||
        (pulses && fes_ofile_open(&of_pulses, pulses, &err) < 0)) {
        cli_error(cmd, &err);
        goto cleanup;
    }
    pl.trace = out ? of_out.fp : NULL;
    pl.plog = pulses ? of_pulses.fp : NULL;
    if (pl.plog)
        fes_plant_set_log(pl.pl, log_pulse, pl.plog);
    if (pl.trace)
        fputs(pl.p.has_joint ? "t_ms,force_n,measured_n,seq,sent,theta_deg\n"
                             : "t_ms,force_n,measured_n,seq,sent\n",
              pl.trace);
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
    if (sensor_link) {
        fes_serial_settings ss = {115200u, 'N', 1u, 0};
        char warn[256];
        if (fes_serial_pty_open_line(sensor_link, &ss, &pl.sensor_fd, &sensor_keep, warn,
                                     sizeof warn, &err) < 0) {
            cli_error(cmd, &err);
            rc = FES_EXIT_USAGE;
            goto cleanup;
        }
    }
    if (rig) {
        fes_proto_msg cfg, ready;
        memset(&cfg, 0, sizeof cfg);
        cfg.kind = FES_PROTO_CONFIG;
        cfg.u.config.period_ms = FES_MANIFEST_PERIOD_DEFAULT_MS;
        cfg.u.config.i_max_ma = pl.o.i_max_ma;
        cfg.u.config.volts_per_ma = (double)NAN;
        cfg.u.config.speed = 1;
        if (fes_plant_configure(pl.pl, &cfg, &ready, &err) < 0) {
            cli_error(cmd, &err);
            goto cleanup;
        }
        t0 = rt_now_ns();
        stim_dev_session_start(pl.stim, t0);
        rc = run_rig(&pl, &sdev, t0);
        fire_stim(&pl, fes_plant_time_ms(pl.pl));
        stim_dev_stop(pl.stim);
        cli_msg(cmd, "rig: %llu pulses fired, %llu readings written, %llu dropped (nobody read)",
                (unsigned long long)sdev.fired, (unsigned long long)pl.sensor_lines,
                (unsigned long long)pl.sensor_dropped);
        if ((out && fes_ofile_commit(&of_out, &err) < 0) ||
            (pulses && fes_ofile_commit(&of_pulses, &err) < 0)) {
            cli_error(cmd, &err);
            rc = FES_EXIT_FAIL;
        }
        goto cleanup;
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
        fire_stim(&pl, fes_plant_time_ms(pl.pl));
        stim_dev_stop(pl.stim);
    }
    const char *end_word;
    rc = pl.code = end_code(pl.pl, &end_word);
    if (rc == FES_EXIT_OK)
        cli_msg(cmd, "%s", fes_plant_message(pl.pl));
    else
        cli_msg(cmd, "session ended: %s", fes_plant_message(pl.pl));
    fes_plant_stats st;
    fes_plant_get_stats(pl.pl, &st);
    cli_msg(cmd,
            "%zu samples sent, %zu lost; %zu pulses applied (%zu late), %zu dropped, %zu "
            "cancelled, %zu duplicate, %zu out of order; %zu connections refused",
            st.sent, st.lost, st.applied, st.late, st.dropped, st.cancelled, st.duplicates,
            st.olds, l.refused);
    if (fes_plant_angle(pl.pl))
        cli_msg(cmd, "%zu angle lines sent", st.angles_sent);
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
    fes_ofile *const all[] = {out ? &of_out : NULL, pulses ? &of_pulses : NULL,
                              json ? &of_json : NULL};
    if (fes_ofile_commit_all(all, 3, &err) < 0) {
        cli_error(cmd, &err);
        rc = FES_EXIT_FAIL;
    }
cleanup:
    stim_dev_stop(&sdev);
    if (pl.sensor_fd >= 0)
        fes_serial_pty_close(sensor_link, pl.sensor_fd, sensor_keep);
    rt_conn_close(&c);
    rt_link_close(&l);
    fes_ofile_abort(&of_out);
    fes_ofile_abort(&of_pulses);
    fes_ofile_abort(&of_json);
    json_decref(summary);
    fes_plant_free(pl.pl);
    return rc;
}
