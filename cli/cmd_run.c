/*
 * cmd_run.c - `fes run`: the closed loop of `fes control` in real time,
 * against a muscle or device in another process (fes plant, a DAQ bridge)
 * that speaks docs/protocol.md.
 *
 * The session itself (the schedule of the pulses on the monotonic clock,
 * the watchdog, the controller step of fes control, the safe stop) is the
 * library's, fes/session.h; this file parses the options, opens the link,
 * feeds the session the plant's lines and the signals, sends the commands
 * it returns, and writes the log and the summary. docs/realtime.md has the
 * state machine, the timing design and the measured figures.
 *
 * Exit 0 after the whole reference, 3 after a fault or a lost plant,
 * 128+N on signal N, 2 on bad usage or a refused session.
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
#include "fes/nmpc.h"
#include "fes/plant.h"
#include "fes/serial.h"
#include "fes/sensor.h"
#include "fes/session.h"
#include "knee.h"
#include "loop.h"
#include "rt.h"
#include "run.h"
#include "sensor_line.h"
#include "stimlink.h"
#include "plot.h"
#include "run_view.h"

/* Option codes of the stimulator (beyond the short options and the loop's). */
enum { OPT_STIM = 0x401, OPT_CHANNEL = 0x402, OPT_PULSE_WIDTH = 0x403 };
enum { OPT_SENSOR = 0x410, OPT_SCALE, OPT_OFFSET, OPT_TARE, OPT_SDELAY };
enum { OPT_BUDGET = 0x480 };
enum { OPT_VIEW = 0x4a0, OPT_VIEW_FILE = 0x4a1, OPT_PLOT = 0x4a2 };

/* (apart: a C11 string literal may be no longer than 4095 characters) */
static const char budget_help[] =
    "  --decision-budget US  with --controller nmpc: a decision that takes longer\n"
    "                    (wall us) is not used: its pulse carries the fallback PID's\n"
    "                    current (with --gains) or zero current, logged (default:\n"
    "                    the period minus --guard, in wall time at --speed)\n";

/* (apart: a C11 string literal may be no longer than 4095 characters) */
static const char sensor_help[] =
    "  --sensor serial:PATH[@BAUD]  force from a load cell on the serial line PATH\n"
    "                    (one reading a line, 8N1, default 115200 baud), not from\n"
    "                    the link (its force lines are ignored); the watchdog is the\n"
    "                    sensor's. With --stim, no link is needed: the two serial\n"
    "                    lines are the whole rig. Not with --speed\n"
    "  --sensor-scale K  newtons per sensor unit (default 1)\n"
    "  --sensor-offset U the reading of no force (default 0)\n"
    "  --sensor-tare MS  wait MS before the first pulse: the offset is the mean\n"
    "                    reading over it\n"
    "  --sensor-delay MS each sample is stamped at its receipt minus MS (default 0)\n";

/* (apart: a C11 string literal may be no longer than 4095 characters) */
static const char knee_help[] =
    "  --joint J         the muscle drives a knee: knee or a joint file (docs/knee.md)\n"
    "  --ref-angle REF   control the knee's angle (degrees, the REF grammar) in place\n"
    "                    of --ref: the config asks the plant for its angle lines\n"
    "                    (fes plant --joint, docs/protocol.md section 3b), the PID\n"
    "                    runs on -theta as in fes control --ref-angle (or the NMPC,\n"
    "                    with its angle defaults: docs/nmpc.md), the watchdog\n"
    "                    covers the angle; -o's third and fourth columns are\n"
    "                    theta_deg,error_deg, --json's metrics in degrees. Not with\n"
    "                    --sensor\n"
    "  --angle-min DEG   hard stop: a fresh angle below DEG gives the zero command,\n"
    "                    the stop and exit 3 (default 0)\n";

/* (apart: a C11 string literal may be no longer than 4095 characters) */
static const char width_help[] =
    "  --pulse-width US  width of each phase of every pulse whose current the\n"
    "                    controller sets (default 500 us). One rule for every width\n"
    "                    (and --width-min, --width-max): whole us in the range the\n"
    "                    session's device plays, 1-10000 over the line protocol,\n"
    "                    20-500 with --stim; and at most 65 uC per phase (--i-max, or\n"
    "                    --current by width, times the largest width)\n";

static const char synopsis[] =
    "usage: fes run --model MODEL --gains KP,KI,KD|GAINS.json --period MS --ref REF\n"
    "               (--connect ADDR:PORT|unix:PATH | --listen ADDR:PORT | --stdio)\n"
    "               [--token-file F | --token T] [-o RUN.csv] [--json OUT.json]\n"
    "               [--watchdog MS] [--hold MS] [--speed N] [more options below]\n"
    "               [--stim sm2:PATH|sm4:PATH [--channel N]] [--pulse-width US]\n"
    "       fes run --controller nmpc [--horizon N] [--gains G] [--decision-budget US]\n"
    "               --model MODEL --period MS --ref REF (the link options as above)\n"
    "       fes run ... --stim sm2:PATH|sm4:PATH --sensor serial:PATH[@BAUD]\n"
    "               (a stimulator and a load cell: no link)\n"
    "       fes run ... --joint knee|FILE --ref-angle REF [--angle-min DEG]\n"
    "               (the knee's angle from the link's angle lines)\n"
    "\n";

static const char usage[] =
    "The closed loop of 'fes control' in real time: force samples come from a\n"
    "plant (fes plant, or a device bridge speaking docs/protocol.md); at every\n"
    "pulse (k*T < the reference's end) the PID sets the pulse's current from the\n"
    "newest sample, and the command goes out at an absolute deadline on the\n"
    "monotonic clock. The controller options are those of 'fes control' but\n"
    "--delay, --noise and --dt (they are fes plant's); a current above --i-max\n"
    "is never commanded. Stimulation goes to zero at once (a zero-current\n"
    "command, then stop) on any doubt: no fresh sample within --watchdog ms, a\n"
    "malformed or non-finite line, a lost peer, SIGINT or SIGTERM. Exit 0 after\n"
    "the whole reference, 3 after a fault, 128+N on signal N, 2 on bad usage or a\n"
    "refused session.\n"
    "\n"
    "  --gains G         KP,KI,KD or a JSON file with Kp, Ki, Kd (with nmpc: the\n"
    "                    fallback PID)\n"
    "%s"
    "%s"
    "  --ref REF         reference force (V@D,... or file:PATH), as fes control\n"
    "%s"
    "%s"
    "  --stim P:PATH     send every pulse to a stimulator on the serial line PATH:\n"
    "                    sm2 (ScienceMode 2, RehaStim 2) or sm4 (ScienceMode 4 low\n"
    "                    level, RehaMove 3, RehaStim P24); force still comes from the\n"
    "                    link below. Handshake first, one command per pulse, every\n"
    "                    acknowledgement checked, keep-alive, the stop at the end;\n"
    "                    a device error, a missing acknowledgement, a garbled frame\n"
    "                    or a lost line stops stimulation (exit 3). Not with --speed.\n"
    "                    See docs/devices.md before a session with a person\n"
    "  --channel N       the stimulator's channel, 1-8 (default 1)\n"
    "%s"
    "%s"

    "  --volts-per-ma V  analogue control voltage = current x V in each command\n"
    "                    (DS8R-style); no default: without it the field is '-'\n"
    "  --watchdog MS     longest time without a fresh force sample, and largest age\n"
    "                    of the sample a pulse uses (plant ms; default 50)\n"
    "  --hold MS         pulse k waits for the sample taken at t_k until t_k + MS at\n"
    "                    most, then goes with the newest (plant ms; default 3/4 of the\n"
    "                    plant's sample period, at most half the pulse period)\n"
    "  --guard MS        and never leaves before t_k + MS (default 0): the deadline\n"
    "                    the jitter is measured from\n"
    "  -o FILE           one row per command: k,t_ms,force_n,error_n,alpha,current_ma,\n"
    "                    voltage_v (as fes control --pulses), then sample_seq,\n"
    "                    sample_t_ms,age_ms,deadline_ms,sent_ms,jitter_us,latency_us,\n"
    "                    unix_ms,event (pulse or zero),width_us, and with --stim\n"
    "                    device_status (ok, or the device's code and name); with\n"
    "                    --stim current_ma is the current sent, on the device's step;\n"
    "                    with nmpc decision_us, fallback (none, pid, zero);\n"
    "                    default standard output\n"
    "  --json FILE       summary: timing percentiles (latency from the sample's\n"
    "                    receipt to the command, jitter of the send time against the\n"
    "                    deadline), counts, how it ended, settings, provenance,\n"
    "                    decision_us (median, p99, max) and fallbacks; with --sensor\n"
    "                    the load cell's path, scale, offset, tare, readings and bad\n"
    "                    lines\n"
    "%s"
    "%s"
    "\n"
    "example: fes run --model paper --gains 0.0935,0.0012,0.1511 --period 20 \\\n"
    "             --ref 80@1000,130@1000,180@1000 --connect 127.0.0.1:5000 \\\n"
    "             --token-file tok -o run.csv --json run.json\n";

/* The usage, with the loop options but the three that are the plant's (an
 * option's help is its line and the deeper-indented lines after it). */
static void print_usage(void)
{
    static const char *const plants[] = {"  --delay ", "  --noise ", "  --dt "};
    char loop[4096];
    size_t n = 0;
    int skip = 0;
    if (strlen(cli_loop_help) >= sizeof loop) {
        fputs(synopsis, stdout);
        printf(usage, cli_nmpc_help, budget_help, knee_help, cli_loop_help, sensor_help,
               width_help, rt_link_help, run_view_help);
        return;
    }
    for (const char *p = cli_loop_help; *p;) {
        const char *e = strchr(p, '\n');
        size_t len = e ? (size_t)(e - p) + 1 : strlen(p);
        if (strncmp(p, "  --", 4) == 0) {
            skip = 0;
            for (size_t i = 0; i < sizeof plants / sizeof plants[0]; i++)
                skip |= strncmp(p, plants[i], strlen(plants[i])) == 0;
        }
        if (!skip) {
            memcpy(loop + n, p, len);
            n += len;
        }
        p += len;
    }
    loop[n] = '\0';
    fputs(synopsis, stdout);
    printf(usage, cli_nmpc_help, budget_help, knee_help, loop, sensor_help, width_help,
           rt_link_help, run_view_help);
}


/* The opening after hello: config, ready, start. */
static int open_session(run *x, double *rate_hz, double *plant_i_max)
{
    const cli_loop *l = x->l;
    fes_proto_msg m;
    fes_proto_error e;
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_CONFIG;
    m.u.config.period_ms = l->ctl.period_ms;
    m.u.config.i_max_ma = l->i_max_ma;
    m.u.config.volts_per_ma = x->volts_per_ma;
    m.u.config.speed = x->speed;
    if (x->line_widths) {
        m.u.config.width_min_us = l->ctl.actuation.width_min_us;
        m.u.config.width_max_us = l->ctl.actuation.width_max_us;
    }
    m.u.config.angle = x->angle; /* the angle extension: only when asked */
    const fes_proto_msg cfg = m;
    if (rt_conn_send(x->c, &m, 1000) < 0) {
        cli_msg(x->cmd, "cannot send the configuration: %s", strerror(errno));
        return FES_EXIT_STOPPED;
    }
    int rc = rt_conn_recv(x->c, &m, rt_now_ns() + 5000000000LL, &e);
    if (rc == 1 && m.kind == FES_PROTO_ERROR) {
        cli_msg(x->cmd, "the plant refused the configuration: %s %s", m.u.error.code,
                m.u.error.text);
        return FES_EXIT_USAGE;
    }
    if (rc != 1 || m.kind != FES_PROTO_READY) {
        char why[128];
        cli_msg(x->cmd, "no ready from the plant: %s",
                rc == FES_EPARSE ? e.msg
                : rc == 1        ? "another message came"
                : rc == 0        ? "nothing within 5 s"
                                 : rt_conn_lost(x->c, why, sizeof why));
        return FES_EXIT_STOPPED;
    }
    *rate_hz = m.u.ready.rate_hz;
    *plant_i_max = m.u.ready.i_max_ma;
    fes_error err;
    if (fes_plant_check_ready(&cfg, &m, "--width-min", "--width-max", &err) < 0) {
        if (x->angle && !m.u.ready.angle)
            snprintf(err.msg + strlen(err.msg), sizeof err.msg - strlen(err.msg),
                     " (fes plant needs --joint)");
        rt_conn_error(x->c, "config", err.msg);
        cli_msg(x->cmd, "the plant's ready: %s", err.msg);
        return FES_EXIT_USAGE;
    }
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_START;
    /* The start is taken before the write: the plant cannot start its clock
     * sooner, even if this process is preempted right after the write. */
    if (fes_session_start(&x->s, 1000.0 / *rate_hz) < 0) {
        cli_msg(x->cmd, "the plant's rate %.9g Hz gives no usable sample period", *rate_hz);
        return FES_EXIT_STOPPED;
    }
    x->hold_ms = fes_session_hold_ms(&x->s);
    if (rt_conn_send(x->c, &m, 1000) < 0) {
        cli_msg(x->cmd, "cannot start the session: %s", strerror(errno));
        return FES_EXIT_STOPPED;
    }
    return 0;
}

/* the whole pulse, so that by width a fallback's width reaches the NMPC's model */
static void nmpc_delivered(void *ctx, double scale, double width_us)
{
    fes_nmpc_delivered_w(ctx, scale, width_us);
}

/* The session around fes control's NMPC (fes_control_nmpc_options: the same
 * controller), with its decision budget and, unless fb is NULL, the PID of
 * --gains as the fallback. *m is the caller's to free. */
static int run_nmpc(run *x, const cli_loop *l, const fes_ref *ref, const fes_session_options *so,
                    const fes_clock *clock, fes_ctl *fb, fes_nmpc **m, fes_ctl *step,
                    const fes_ctl_actuation *act, double budget_us, fes_error *err)
{
    fes_nmpc_options no;
    fes_control_nmpc_options(&l->ctl, &no);
    no.act = *act; /* the run's actuation: its --pulse-width, or its widths */
    if (!(*m = fes_nmpc_alloc()))
        return fes_error_set(err, FES_ENOMEM, NULL, 0, "out of memory");
    int rc;
    if ((rc = fes_nmpc_set(*m, &l->p, ref, &no, err)) < 0 ||
        (rc = fes_ctl_init(step, &fes_ctl_nmpc_law, *m, &l->p, l->i_ident_ma, l->i_max_ma, 0,
                           NULL, err)) < 0 ||
        (rc = fes_ctl_set_actuation(step, act, err)) < 0 ||
        (fb && ((rc = fes_ctl_init_pid(fb, &l->ctl.gains, &l->ctl.pid, &l->p, l->i_ident_ma,
                                       l->i_max_ma, 0, NULL, err)) < 0 ||
                (rc = fes_ctl_set_actuation(fb, act, err)) < 0)) ||
        (rc = fes_session_init(&x->s, so, ref, step, clock, err)) < 0 ||
        (rc = fes_session_set_fallback(&x->s, budget_us, fb, nmpc_delivered, *m, err)) < 0)
        return rc;
    x->nmpc = 1;
    x->nmpc_law = *m;
    x->has_gains = fb != NULL;
    x->budget_us = isnan(budget_us) ? (so->period_ms - so->guard_ms) * 1e3 / so->speed : budget_us;
    return FES_OK;
}

int cmd_run(int argc, char **argv)
{
    const char *cmd = "run";
    static const struct option longopts[] = {CLI_LOOP_LONGOPTS,
                                             RT_LINK_LONGOPTS,
                                             {"gains", required_argument, NULL, 'g'},
                                             {"ref", required_argument, NULL, 'r'},
                                             {"volts-per-ma", required_argument, NULL, 'v'},
                                             {"watchdog", required_argument, NULL, 'w'},
                                             {"guard", required_argument, NULL, 'G'},
                                             {"hold", required_argument, NULL, 'H'},
                                             {"output", required_argument, NULL, 'o'},
                                             {"json", required_argument, NULL, 'j'},
                                             {"stim", required_argument, NULL, OPT_STIM},
                                             {"channel", required_argument, NULL, OPT_CHANNEL},
                                             {"pulse-width", required_argument, NULL,
                                              OPT_PULSE_WIDTH},
                                             {"sensor", required_argument, NULL, OPT_SENSOR},
                                             {"sensor-scale", required_argument, NULL, OPT_SCALE},
                                             {"sensor-offset", required_argument, NULL,
                                              OPT_OFFSET},
                                             {"sensor-tare", required_argument, NULL, OPT_TARE},
                                             {"sensor-delay", required_argument, NULL,
                                              OPT_SDELAY},
                                             CLI_NMPC_LONGOPTS,
                                             {"decision-budget", required_argument, NULL,
                                              OPT_BUDGET},
                                             {"view", required_argument, NULL, OPT_VIEW},
                                             {"view-file", required_argument, NULL,
                                              OPT_VIEW_FILE},
                                             {"plot", required_argument, NULL, OPT_PLOT},
                                             {"joint", required_argument, NULL, OPT_JOINT},
                                             {"ref-angle", required_argument, NULL,
                                              OPT_REF_ANGLE},
                                             {"angle-min", required_argument, NULL,
                                              OPT_ANGLE_MIN},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    cli_opts opts = {.cmd = cmd, .shortopts = ":o:h", .longopts = longopts};
    cli_loop l;
    cli_loop_init(&l);
    rt_link link;
    rt_link_init(&link);
    rt_conn c;
    rt_conn_init(&c, -1, -1, 0);
    run x;
    memset(&x, 0, sizeof x);
    x.cmd = cmd;
    x.volts_per_ma = CLI_NAN;
    x.watchdog_ms = FES_SESSION_WATCHDOG_DEFAULT_MS;
    x.guard_ms = 0.0;
    x.hold_ms = CLI_NAN;
    x.width_us = 500;
    stim_pc stim;
    memset(&stim, 0, sizeof stim);
    stim.fd = -1;
    const char *stim_arg = NULL;
    double channel = 1;
    run_sensor sensor;
    memset(&sensor, 0, sizeof sensor);
    sensor.sl.fd = -1;
    sensor.scale = 1.0;
    const char *sensor_arg = NULL, *sensor_opt = NULL;
    double sdelay_ms = 0.0;
    int speed_given = 0;
    fes_ctl step, fallback;
    fes_nmpc *nmpc = NULL;
    cli_nmpc nm;
    cli_nmpc_init(&nm);
    double budget_us = CLI_NAN;
    const char *view_arg = NULL, *view_file = NULL, *plot = NULL;
    view_addr vaddr;
    run_view rv = {NULL, 0, 0.0};
    const char *gains_arg = NULL, *ref_arg = NULL, *out = NULL, *json = NULL, *joint = NULL;
    int angle = 0, angle_min_given = 0;
    double angle_min = 0.0;
    fes_ref *ref = NULL;
    fes_control *check = NULL;
    json_t *summary = NULL;
    fes_ofile of_out = {0}, of_json = {0};
    fes_error err;
    fes_error_clear(&err);
    int ch, rc = FES_EXIT_USAGE, taken;
    double rate = CLI_NAN, plant_i_max = CLI_NAN;
    size_t planned = 0;
    optind = 1;
    while ((ch = cli_getopt(&opts, argc, argv)) != -1) {
        if (ch == 'n' || ch == 'd' || ch == 't') {
            cli_msg(cmd, "--%s belongs to the plant (fes plant --%s): a real loop has its own",
                    ch == 'n'   ? "noise"
                    : ch == 'd' ? "delay"
                                : "dt",
                    ch == 'n'   ? "noise"
                    : ch == 'd' ? "delay"
                                : "dt");
            goto cleanup;
        }
        speed_given |= ch == 'x';
        if ((taken = cli_loop_option(&l, cmd, ch, optarg)) != 0 ||
            (taken = rt_link_option(&link, cmd, ch, optarg)) != 0 ||
            (taken = cli_nmpc_option(&nm, cmd, ch, optarg)) != 0) {
            if (taken < 0)
                goto cleanup;
            continue;
        }
        if ((taken = cli_knee_ref_option(cmd, ch, optarg, &ref_arg, &angle, &joint, &angle_min,
                                         &angle_min_given)) != 0) {
            if (taken < 0)
                goto cleanup;
            continue;
        }
        switch (ch) {
        case 'g': gains_arg = optarg; break;
        case 'v':
            if (cli_double_min(cmd, "--volts-per-ma", optarg, 0, 0, "V/mA", &x.volts_per_ma) < 0)
                goto cleanup;
            break;
        case 'w':
            if (cli_double_min(cmd, "--watchdog", optarg, 0, 0, "ms", &x.watchdog_ms) < 0)
                goto cleanup;
            break;
        case 'G':
            if (cli_double_min(cmd, "--guard", optarg, 0, 1, "ms", &x.guard_ms) < 0)
                goto cleanup;
            break;
        case 'H':
            if (cli_double_min(cmd, "--hold", optarg, 0, 1, "ms", &x.hold_ms) < 0)
                goto cleanup;
            break;
        case 'o': out = optarg; break;
        case 'j': json = optarg; break;
        case OPT_STIM: stim_arg = optarg; break;
        case OPT_CHANNEL:
            if (cli_double_min(cmd, "--channel", optarg, 1, 1, "", &channel) < 0)
                goto cleanup;
            if (channel > 8 || channel != floor(channel)) {
                cli_msg(cmd, "--channel: %s is not a channel 1-8", optarg);
                goto cleanup;
            }
            break;
        case OPT_PULSE_WIDTH:
            /* its range is the device's: checked once the device is known */
            if (cli_double_min(cmd, "--pulse-width", optarg, 0, 0, "us", &x.width_us) < 0)
                goto cleanup;
            break;
        case OPT_BUDGET:
            if (cli_double_min(cmd, "--decision-budget", optarg, 0, 0, "us", &budget_us) < 0)
                goto cleanup;
            break;
        case OPT_VIEW: {
            char why[256];
            view_arg = optarg;
            if (view_parse_addr(optarg, &vaddr, why, sizeof why) < 0) {
                cli_msg(cmd, "--view: %s", why);
                goto cleanup;
            }
            break;
        }
        case OPT_SENSOR:
            sensor_arg = optarg;
            if (sensor_line_parse(&sensor.sl, cmd, optarg) < 0)
                goto cleanup;
            break;
        case OPT_SCALE:
            sensor_opt = "--sensor-scale";
            if (cli_double(cmd, "--sensor-scale", optarg, &sensor.scale) < 0)
                goto cleanup;
            break;
        case OPT_OFFSET:
            sensor_opt = "--sensor-offset";
            if (cli_double(cmd, "--sensor-offset", optarg, &sensor.offset) < 0)
                goto cleanup;
            break;
        case OPT_TARE:
            sensor_opt = "--sensor-tare";
            if (cli_double_min(cmd, "--sensor-tare", optarg, 0, 0, "ms", &sensor.tare_ms) < 0)
                goto cleanup;
            break;
        case OPT_SDELAY:
            sensor_opt = "--sensor-delay";
            if (cli_double_min(cmd, "--sensor-delay", optarg, 0, 1, "ms", &sdelay_ms) < 0)
                goto cleanup;
            break;
        case OPT_VIEW_FILE: view_file = optarg; break;
        case OPT_PLOT:
            if (!plot_kind(optarg)) {
                cli_msg(cmd, "--plot %s: the name must end in .png or .svg", optarg);
                goto cleanup;
            }
            plot = optarg;
            break;
        case 'h': print_usage(); return FES_EXIT_OK;
        default: goto cleanup;
        }
    }
    if ((!gains_arg && !nm.nmpc) || !ref_arg) {
        cli_msg(cmd, "%s is required; see 'fes run --help'", !gains_arg ? "--gains" : "--ref");
        goto cleanup;
    }
    if (!isnan(budget_us) && !nm.nmpc) {
        cli_msg(cmd, "--decision-budget is for --controller nmpc");
        goto cleanup;
    }
    if (angle && sensor_arg) {
        cli_msg(cmd, "--sensor with --ref-angle: a load cell measures force, and fes run has no "
                     "angle sensor yet (the angle comes from the line peer's angle lines)");
        goto cleanup;
    }
    if (angle && view_arg) {
        cli_msg(cmd, "--view with --ref-angle: the live view draws force only (use --plot)");
        goto cleanup;
    }
    if (angle_min_given && !angle) {
        cli_msg(cmd, "--angle-min needs --ref-angle");
        goto cleanup;
    }
    if (view_file && !view_arg) {
        cli_msg(cmd, "--view-file needs --view");
        goto cleanup;
    }
    if (!out)
        out = "-";
    if (stim_arg && stim_pc_parse(&stim, cmd, stim_arg) < 0)
        goto cleanup;
    /* The line is checked now, before any connection: a session with the
     * plant would open only to stop at the handshake. */
    if (stim_arg && fes_serial_check(stim.path, &err) < 0) {
        char why[1024];
        cli_msg(cmd, "--stim: %s", fes_error_format(&err, why, sizeof why));
        goto cleanup;
    }
    if (stim_arg && speed_given) {
        cli_msg(cmd, "--speed is refused with --stim: a stimulator's timings are wall time");
        goto cleanup;
    }
    if (sensor_opt && !sensor_arg) {
        cli_msg(cmd, "%s needs --sensor", sensor_opt);
        goto cleanup;
    }
    if (sensor_arg) {
        if (speed_given) {
            cli_msg(cmd, "--speed is refused with --sensor: a sensor's samples come in wall time");
            goto cleanup;
        }
        if (!(isfinite(sensor.scale) && sensor.scale != 0)) {
            cli_msg(cmd, "--sensor-scale %g: must be finite and not 0", sensor.scale);
            goto cleanup;
        }
        if (fes_sensor_init(&sensor.sl.p, sdelay_ms, &err) < 0) {
            cli_error(cmd, &err);
            goto cleanup;
        }
        /* before any connection, as the stimulator's */
        if (fes_serial_check(sensor.sl.path, &err) < 0) {
            char why[1024];
            cli_msg(cmd, "--sensor: %s", fes_error_format(&err, why, sizeof why));
            goto cleanup;
        }
    }
    /* --stim and --sensor without a link: the two serial lines are the rig */
    const int peer = !(stim_arg && sensor_arg && !link.listen && !link.connect && !link.stdio);
    {
        cli_files in, outs;
        cli_loop_inputs(&in, &l, gains_arg, ref_arg);
        cli_files_init(&outs);
        cli_files_add(&in, "--token-file", link.token_file);
        cli_files_add(&outs, "-o", out);
        cli_files_add(&outs, "--json", json);
        cli_files_add(&outs, "--view-file", view_file);
        cli_files_add(&outs, "--plot", plot);
        if (cli_check_outputs(cmd, &outs, &in) != 0)
            goto cleanup;
    }
    if ((rc = cli_loop_finish(&l, cmd)) != 0)
        goto cleanup;
    rc = FES_EXIT_USAGE;
    /* the knee: on the model (the plant simulates its own); the angle loop
     * on it, before the NMPC's defaults, which are the angle's there */
    if (joint && (rc = cli_knee_joint(cmd, joint, &l)) != 0)
        goto cleanup;
    l.ctl.angle = angle;
    l.ctl.angle_min_deg = angle_min;
    if ((rc = cli_nmpc_finish(&nm, cmd, &l.ctl)) != 0)
        goto cleanup;
    x.angle = angle;
    rc = FES_EXIT_USAGE;
    if (gains_arg && cli_parse_gains(cmd, gains_arg, &l.ctl.gains) < 0)
        goto cleanup;
    l.ctl.volts_per_ma = x.volts_per_ma;
    /* The current limit is absolute here: an alpha limit above it would
     * hide the saturation from the PID's anti-windup. */
    double amax = fes_ctl_alpha_max_for(&l.p, l.i_ident_ma, l.i_max_ma);
    if (l.ctl.pid.alpha_max > amax * (1 + 1e-12)) {
        cli_msg(cmd,
                "--alpha-max %.9g is above %.9g, the alpha of --i-max %.9g mA: fes run "
                "never commands more than --i-max",
                l.ctl.pid.alpha_max, amax, l.i_max_ma);
        goto cleanup;
    }
    if (stim_arg && l.i_max_ma > FES_SM_CURRENT_MAX_MA) {
        cli_msg(cmd, "--i-max %.9g mA is above the stimulator's %g mA", l.i_max_ma,
                FES_SM_CURRENT_MAX_MA);
        goto cleanup;
    }
    if (l.i_max_ma > FES_PROTO_CURRENT_MAX_MA) {
        cli_msg(cmd, "--i-max %.9g mA is above the protocol's %g mA", l.i_max_ma,
                FES_PROTO_CURRENT_MAX_MA);
        goto cleanup;
    }
    /* --actuate width over the link: each pulse's width goes out (the
     * protocol's width extension), in whole us, 0 being the zero command's. */
    x.line_widths = l.ctl.actuation.actuate == FES_ACTUATE_WIDTH && !stim_arg;
    /* One rule for every width: the range of the session's device, and the
     * charge per phase of the largest pulse. */
    fes_session_device device;
    if (stim_arg)
        fes_session_device_stim(&device);
    else
        fes_session_device_line(&device);
    {
        fes_ctl_actuation act = l.ctl.actuation;
        act.pulse_width_us = x.width_us;
        fes_session_device_fault why;
        if (fes_session_check_device(&device, l.i_max_ma, &act, &why, &err) < 0) {
            if (why == FES_SESSION_DEVICE_WIDTH_MIN || why == FES_SESSION_DEVICE_WIDTH_MAX)
                cli_msg(cmd, "--%s %.9g us: widths go %s in whole us, %.0f to %.0f",
                        why == FES_SESSION_DEVICE_WIDTH_MAX ? "width-max" : "width-min",
                        why == FES_SESSION_DEVICE_WIDTH_MAX ? act.width_max_us : act.width_min_us,
                        stim_arg ? "to the stimulator" : "over the link", device.width_min_us,
                        device.width_max_us);
            else
                cli_msg(cmd, "%s%s", why == FES_SESSION_DEVICE_PULSE_WIDTH ? "--pulse-width: " : "",
                        err.msg);
            goto cleanup;
        }
    }
    if (!(x.guard_ms < l.ctl.period_ms) || !(isnan(x.hold_ms) || x.hold_ms < l.ctl.period_ms)) {
        cli_msg(cmd, "%s %.9g ms must be below the period (%.9g ms)",
                x.guard_ms < l.ctl.period_ms ? "--hold" : "--guard",
                x.guard_ms < l.ctl.period_ms ? x.hold_ms : x.guard_ms, l.ctl.period_ms);
        goto cleanup;
    }
    if (!isnan(x.hold_ms) && x.hold_ms < x.guard_ms) {
        cli_msg(cmd, "--hold %.9g ms is below --guard %.9g ms", x.hold_ms, x.guard_ms);
        goto cleanup;
    }
    if (!(ref = fes_ref_alloc()) || !(check = fes_control_alloc())) {
        cli_msg(cmd, "out of memory");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    /* fes control's own validation and pulse count: the same session. */
    if ((rc = fes_ref_from_spec(ref, ref_arg, "--ref", &err)) < 0 ||
        (rc = fes_control_set(check, &l.p, ref, &l.ctl, &err)) < 0) {
        cli_error(cmd, &err);
        rc = cli_exit_code(rc);
        goto cleanup;
    }
    rc = FES_EXIT_USAGE;
    planned = fes_control_n_pulses(check);
    if (ref->end_ms > FES_PROTO_T_MAX_MS) {
        cli_msg(cmd, "--ref lasts %.9g ms: the protocol's clock ends at %g ms", ref->end_ms,
                FES_PROTO_T_MAX_MS);
        goto cleanup;
    }
    if (peer && (rc = rt_link_finish(&link, cmd)) != 0)
        goto cleanup;
    rc = FES_EXIT_USAGE;
    if (link.kind == RT_STDIO && (strcmp(out, "-") == 0 || (json && strcmp(json, "-") == 0))) {
        cli_msg(cmd, "with --stdio, standard output is the protocol: write -o and --json to "
                     "files");
        goto cleanup;
    }
    if (cli_probe_output(cmd, out) || (json && cli_probe_output(cmd, json)) ||
        (view_file && cli_probe_output(cmd, view_file)) || (plot && cli_probe_output(cmd, plot)))
        goto cleanup;
    x.speed = link.speed;
    x.l = &l;
    x.link = &link;
    x.c = &c;
    x.peer = peer;
    x.sensor = sensor_arg ? &sensor : NULL;
    x.cap = planned + 1;
    x.rows = malloc(x.cap * sizeof(row));
    if (!x.rows) {
        cli_msg(cmd, "out of memory");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    {
        /* The step of fes control (checked by fes_control_set), timed by
         * the monotonic clock. */
        fes_session_options so;
        fes_session_options_init(&so);
        so.period_ms = l.ctl.period_ms;
        so.n_pulses = planned;
        so.end_ms = ref->end_ms;
        so.speed = x.speed;
        so.watchdog_ms = x.watchdog_ms;
        so.guard_ms = x.guard_ms;
        so.hold_ms = x.hold_ms;
        so.volts_per_ma = x.volts_per_ma;
        so.i_max_ma = l.i_max_ma;
        so.device = device;
        fes_clock clock = {rt_clock_ns, NULL};
        fes_ctl_actuation act = l.ctl.actuation;
        act.pulse_width_us = x.width_us;
        if (nm.nmpc)
            rc = run_nmpc(&x, &l, ref, &so, &clock, gains_arg ? &fallback : NULL, &nmpc, &step,
                          &act, budget_us, &err);
        else if ((rc = fes_ctl_init_pid(&step, &l.ctl.gains, &l.ctl.pid, &l.p, l.i_ident_ma,
                                        l.i_max_ma, 0, NULL, &err)) >= 0 &&
                 (rc = fes_ctl_set_actuation(&step, &act, &err)) >= 0)
            rc = fes_session_init(&x.s, &so, ref, &step, &clock, &err);
        if (rc >= 0 && angle)
            rc = fes_session_set_angle(&x.s, angle_min, &err);
        if (rc < 0) {
            cli_error(cmd, &err);
            rc = cli_exit_code(rc);
            goto cleanup;
        }
    }
    if (rt_signals_install() < 0) {
        cli_msg(cmd, "cannot install the signal handlers");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    rt_tune(cmd, link.realtime);
    if (view_arg && (rc = run_view_open(&rv, &x, &vaddr, view_file, ref_arg, ref->end_ms, planned,
                                        stim_arg, nm.nmpc)) != 0)
        goto cleanup;
    rc = FES_EXIT_USAGE;

    if (peer && (rc = rt_link_open(&link, cmd, FES_PROTO_CONTROLLER, &c)) != 0)
        goto cleanup;
    if (x.sensor && sensor_line_open(&sensor.sl, cmd, &err) < 0) {
        cli_error(cmd, &err);
        rc = FES_EXIT_STOPPED;
        rt_conn_error(&c, "device", "the force sensor did not open");
        goto cleanup;
    }
    if (stim_arg) {
        /* The handshake before the session: no pulse can be due yet. */
        if ((rc = stim_pc_open(&stim, cmd, (unsigned)channel, l.i_max_ma, 3.0)) != 0) {
            rt_conn_error(&c, "device", "the stimulator did not connect");
            goto cleanup;
        }
        x.stim = &stim;
    }
    if ((x.sensor && (rc = run_sensor_start(&x, !peer)) != 0) ||
        (peer && (rc = open_session(&x, &rate, &plant_i_max)) != 0)) {
        view_push_state(rv.v, VIEW_FAULT, "the session did not open");
        if (x.stim)
            stim_pc_end(x.stim, 0, "no session", "the session did not open");
        goto cleanup;
    }
    sensor.live = 1; /* started: the readings are the session's */
    rv.late_ms = (x.hold_ms - x.guard_ms) / x.speed;
    run_drive(&x, &rv);
    rc = run_exit_code(&x.s);
    if (x.stim && rc == FES_EXIT_OK && x.stim->drv.state == FES_STIM_FAULT) {
        cli_msg(cmd, "the stimulator failed at the end: %s", x.stim->drv.reason);
        rc = FES_EXIT_STOPPED;
    }
    run_view_end(&rv, &x.s, rc);
    fes_session_stats st;
    fes_session_get_stats(&x.s, &st);

    rt_pct lat, jit;
    run_timing(&x, &lat, &jit);
    if (lat.n > 0)
        cli_msg(cmd,
                "%zu pulses; latency p50 %.0f us, p90 %.0f us, p99 %.0f us, max %.0f us; "
                "jitter p50 %.0f us, p90 %.0f us, p99 %.0f us, max %.0f us",
                lat.n, lat.p50, lat.p90, lat.p99, lat.max, jit.p50, jit.p90, jit.p99, jit.max);
    cli_msg(cmd,
            "%zu samples, %zu duplicate, %zu out of order; %zu pulses on an older sample "
            "(largest age %.3g ms); %zu connections refused",
            st.received, st.duplicates, st.out_of_order, st.stale_pulses,
            st.pulses_sent ? st.max_age_ms : 0.0, link.refused);
    if (x.sensor)
        cli_msg(cmd, "%llu sensor readings, %llu bad sensor lines",
                (unsigned long long)sensor.sl.p.readings,
                (unsigned long long)sensor.sl.p.bad_lines);
    /* The log is written whatever the end, a fault's above all. */
    if (fes_ofile_open(&of_out, out, &err) < 0 ||
        (json && fes_ofile_open(&of_json, json, &err) < 0)) {
        cli_error(cmd, &err);
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    run_write_rows(&x, of_out.fp);
    if (json) {
        summary = run_summary_json(&x, &lat, &jit, rate, plant_i_max, ref_arg, planned);
        if (!summary || run_late_json(&x, &rv, summary) < 0 || cli_json_put(&of_json, summary) < 0) {
            cli_msg(cmd, "out of memory");
            rc = FES_EXIT_FAIL;
            goto cleanup;
        }
    }
    fes_ofile *const all[] = {&of_out, json ? &of_json : NULL};
    if (fes_ofile_commit_all(all, 2, &err) < 0) {
        cli_error(cmd, &err);
        rc = FES_EXIT_FAIL;
    }
    if (plot && run_plot(&x, plot) != 0 && rc == FES_EXIT_OK)
        rc = FES_EXIT_FAIL;
cleanup:
    view_close(rv.v);
    stim_pc_close(&stim);
    sensor_line_close(&sensor.sl);
    rt_conn_close(&c);
    rt_link_close(&link);
    fes_ofile_abort(&of_out);
    fes_ofile_abort(&of_json);
    json_decref(summary);
    free(x.rows);
    fes_control_free(check);
    fes_nmpc_free(nmpc);
    fes_ref_free(ref);
    return rc;
}
