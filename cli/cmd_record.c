/*
 * cmd_record.c - `fes record`: the identification trains of a lab session
 * played open loop through a stimulator (--stim), the force read from a
 * sensor on a serial line (--sensor), each recording written whole when
 * its train is over, with a manifest `fes paper --data DIR` reads.
 * docs/rig.md is the user's guide.
 *
 * The plan (fes/record.h) and the sensor's lines (fes/sensor.h) are the
 * library's; this file is the I/O: the lines, the clock, the files.
 * Every pulse goes out at its absolute deadline on the monotonic clock;
 * between two deadlines the loop serves the stimulator (acknowledgements,
 * keep-alive) and reads the sensor.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <jansson.h>

#include "cli.h"
#include "fes/control.h"
#include "fes/io.h"
#include "fes/record.h"
#include "fes/ref.h"
#include "fes/sensor.h"
#include "fes/serial.h"
#include "fes/session.h"
#include "loop.h"
#include "plot.h"
#include "record.h"
#include "record_view.h"
#include "rt.h"
#include "sensor_line.h"
#include "stimlink.h"

/* option values are characters: cli_getopt keeps one flag per byte */
enum {
    OPT_TRAIN = 't', OPT_FIT = 'f', OPT_LABEL = 'l', OPT_I_IDENT = 'I', OPT_I_MAX = 'X',
    OPT_WIDTH = 'W', OPT_REST = 'r', OPT_PRE = 'b', OPT_POST = 'a', OPT_PERIOD = 'p',
    OPT_REF = 'R', OPT_PLAN = 'P', OPT_STIM = 's', OPT_CHANNEL = 'c', OPT_SENSOR = 'S',
    OPT_SCALE = 'k', OPT_OFFSET = 'z', OPT_TARE = 'T', OPT_SDELAY = 'd', OPT_WATCHDOG = 'w',
    OPT_OUT = 'o', OPT_DESC = 'D', OPT_VIEW = 'v', OPT_VIEW_FILE = 'V', OPT_PLOT = 'g'
};

static const char usage[] =
    "usage: fes record --train SPEC [--train SPEC ...] --out DIR --stim sm2:PATH|sm4:PATH\n"
    "                  --sensor serial:PATH[@BAUD] [--fit N] [--label NAME ...]\n"
    "                  [--i-ident MA] [--i-max MA] [--pulse-width US] [--rest MS]\n"
    "                  [--pre MS] [--post MS] [--period MS] [--ref REF ...]\n"
    "                  [--plan PLAN.json] [--channel N] [sensor options] [--watchdog MS]\n"
    "                  [--view ADDR:PORT [--view-file FILE]] [--plot FILE.png|FILE.svg]\n"
    "\n"
    "Records identification trains on a person or a muscle: each train is played\n"
    "open loop through the stimulator, every pulse at its SPEC time on absolute\n"
    "deadlines, its current alpha x --i-ident (a file: train's current_ma as it\n"
    "stands) and its width from the SPEC or --pulse-width, through the hard limits;\n"
    "every pulse of every train is checked against them and the device's least\n"
    "interval (8 ms on one channel) before the first one (refused: exit 2, nothing\n"
    "stimulated). Each recording runs from --pre before its first pulse to --post\n"
    "after its train's end, t = 0 at its start, and is written whole when it is\n"
    "over: DIR/recNN_force.csv (t_ms,force_n) and DIR/recNN_pulses.csv\n"
    "(t_ms,current_ma,width_us as delivered, sent_ms); DIR/manifest.json is\n"
    "rewritten after every train, for fes paper --data DIR. On a fault (the device,\n"
    "the force watchdog, a write that fails) or a signal: no further current, the\n"
    "stop, exit 3 (128+N on signal N); the interrupted recording is kept as\n"
    "recNN_*.partial.csv and listed under \"incomplete\" with its reason.\n"
    "\n"
    "  --train SPEC      a train (docs/fes.1 SPEC); one recording each\n"
    "  --plan FILE       the trains from a plan: {\"trains\": [SPEC, ...], \"labels\":\n"
    "                    [...], \"fit\": N, \"rest_ms\", \"pre_ms\", \"post_ms\"} (not\n"
    "                    with --train, --label or --fit; the options win for the rest)\n"
    "  --out DIR         the folder (new, or empty)\n"
    "  --fit N           the first N recordings identify (default: all but the last)\n"
    "  --label NAME      one per train (default: the train's SPEC)\n"
    "  --i-ident MA      the current of alpha = 1 (default 50 mA)\n"
    "  --i-max MA        the current limit (default 130 mA)\n"
    "  --pulse-width US  the width of a pulse whose train gives none (default 500)\n"
    "  --rest MS         no stimulation and no recording between recordings (2000)\n"
    "  --pre MS, --post MS  recorded before the first pulse (500), after the end (1000)\n"
    "  --period MS, --ref REF  the closed loop's pulse period and references, into\n"
    "                    the manifest (2 to 7 --ref)\n"
    "  --description T   the manifest's description\n"
    "  --stim P:PATH     the stimulator: sm2 (RehaStim 2) or sm4 (RehaMove 3) on PATH\n"
    "  --channel N       its channel (default 1)\n"
    "  --sensor serial:PATH[@BAUD]  the force sensor: one reading a line, 8N1,\n"
    "                    default 115200 baud\n"
    "  --sensor-scale K  newtons per sensor unit (default 1)\n"
    "  --sensor-offset U the reading of no force (default 0)\n"
    "  --sensor-tare MS  the offset is the mean reading over the MS before the\n"
    "                    first pulse (at most --pre)\n"
    "  --sensor-delay MS each sample is stamped at its receipt minus MS (default 0)\n"
    "  --watchdog MS     longest time without a force sample while recording\n"
    "                    (default 50)\n";

static void on_reading(void *ctx, double t_sess_ms, double reading)
{
    recorder *r = ctx;
    double t_ms = t_sess_ms - (double)(r->rec_t0_ns - r->sess_t0_ns) * 1e-6;
    if (!r->recording || t_ms < 0)
        return;
    rec_data *d = &r->d;
    if (d->n == d->cap) {
        size_t cap = d->cap ? 2 * d->cap : 4096;
        double *t = realloc(d->t_ms, cap * sizeof *t);
        if (t)
            d->t_ms = t;
        double *v = t ? realloc(d->reading, cap * sizeof *v) : NULL;
        if (!t || !v) {
            if (v)
                d->reading = v;
            return; /* counted below as a watchdog gap if it lasts */
        }
        d->reading = v;
        d->cap = cap;
    }
    d->t_ms[d->n] = t_ms;
    d->reading[d->n] = reading;
    d->n++;
    r->last_sample_ms = t_ms;
}

static double rec_now_ms(const recorder *r)
{
    return (double)(rt_now_ns() - r->rec_t0_ns) * 1e-6;
}

/* Read what the sensor sent; -1 when the line is lost. */
static int read_sensor(recorder *r)
{
    return sensor_line_read(&r->sl, (double)(rt_now_ns() - r->sess_t0_ns) * 1e-6, on_reading, r,
                            r->reason, sizeof r->reason);
}

/* ---- the session ---- */

/* A fault or a signal: the stop, then what was recorded kept. */
static int stop_session(recorder *r, size_t k, int code, const char *status)
{
    stim_pc_end(&r->stim, 0, status, r->reason);
    cli_msg(r->cmd, "stopped during recording %zu: %s", k + 1, r->reason);
    fes_error err;
    char a[64], b[64];
    snprintf(a, sizeof a, "rec%02zu_force.partial.csv", k + 1);
    snprintf(b, sizeof b, "rec%02zu_pulses.partial.csv", k + 1);
    r->have_incomplete = 1;
    r->incomplete = k;
    if (record_put_file(r, a, 0, &err) < 0 || record_put_file(r, b, 1, &err) < 0 || record_put_manifest(r, &err) < 0)
        cli_error(r->cmd, &err);
    return code;
}

/* Wait until until_ns serving the stimulator and the sensor; 0, or the
 * exit code of a fault or signal (r->reason says why). */
static int serve_until(recorder *r, int64_t until_ns, int watch, const char **status)
{
    for (;;) {
        stim_pc_service(&r->stim);
        if (r->stim.drv.state == FES_STIM_FAULT) {
            snprintf(r->reason, sizeof r->reason, "stimulator: %s", r->stim.drv.reason);
            *status = "device";
            return FES_EXIT_STOPPED;
        }
        if (read_sensor(r) < 0) {
            *status = "sensor lost";
            return FES_EXIT_STOPPED;
        }
        int64_t now = rt_now_ns();
        if (watch && rec_now_ms(r) - r->last_sample_ms > r->watchdog_ms) {
            snprintf(r->reason, sizeof r->reason,
                     "force watchdog: no sample from %s for %.0f ms", r->sl.path,
                     rec_now_ms(r) - r->last_sample_ms);
            *status = "watchdog";
            return FES_EXIT_STOPPED;
        }
        if (now >= until_ns)
            return 0;
        int64_t next = stim_pc_next_ns(&r->stim), until = until_ns;
        if (next < until)
            until = next;
        if (watch) {
            int64_t w = r->rec_t0_ns +
                        (int64_t)((r->last_sample_ms + r->watchdog_ms + 0.5) * 1e6);
            if (w < until)
                until = w;
        }
        int f = rt_wait_serial(r->sl.fd, -1, r->stim.fd, until);
        if (f & RT_SIGNAL) {
            snprintf(r->reason, sizeof r->reason, "signal %d", rt_signal_caught());
            *status = "signal";
            return 128 + rt_signal_caught();
        }
    }
}

static void tare(recorder *r)
{
    if (r->tared || r->tare_ms <= 0)
        return;
    r->tared = 1;
    double from = r->o.pre_ms - r->tare_ms, sum = 0;
    size_t n = 0;
    for (size_t i = 0; i < r->d.n; i++)
        if (r->d.t_ms[i] >= from) {
            sum += r->d.reading[i];
            n++;
        }
    if (n)
        r->offset = sum / (double)n;
    cli_msg(r->cmd, "tare: offset %.6g units, the mean of %zu readings", r->offset, n);
}

/* Recording k; 0, or the exit code. */
static int record_one(recorder *r, size_t k)
{
    const fes_train *tr = r->tr[k];
    rec_data *d = &r->d;
    d->n = d->np = 0;
    if (tr->n) {
        double *p[4];
        for (int j = 0; j < 4; j++)
            if (!(p[j] = malloc(tr->n * sizeof(double)))) {
                snprintf(r->reason, sizeof r->reason, "out of memory");
                for (int q = 0; q < j; q++)
                    free(p[q]);
                return stop_session(r, k, FES_EXIT_FAIL, "memory");
            }
        free(d->p_t), free(d->p_ma), free(d->p_us), free(d->p_sent);
        d->p_t = p[0], d->p_ma = p[1], d->p_us = p[2], d->p_sent = p[3];
    }
    const char *status = "";
    /* the line's input from the rest is not this recording's */
    read_sensor(r);
    r->rec_t0_ns = rt_now_ns();
    r->last_sample_ms = 0;
    r->recording = 1;
    view_push_state(r->rv.v, VIEW_RUNNING, "recording %zu of %zu: %s", k + 1, r->n, r->spec[k]);
    int rc;
    /* the driver checks the least interval on planned times: a pulse sent
     * a little late does not make the next one look early */
    double base = stim_pc_now_ms(&r->stim);
    for (size_t i = 0; i < tr->n; i++) {
        double t = r->o.pre_ms + tr->t_ms[i];
        int64_t due = r->rec_t0_ns + (int64_t)llround(t * 1e6);
        if ((rc = serve_until(r, due, 1, &status)) != 0)
            return r->recording = 0, stop_session(r, k, rc, status);
        if (k == 0 && i == 0)
            tare(r);
        double c, w, sent_ms = rec_now_ms(r);
        fes_record_ask(tr, i, &r->o, &c, &w);
        fes_stim_pulse out;
        fes_error err;
        double now = stim_pc_now_ms(&r->stim);
        if (fes_stim_driver_pulse(&r->stim.drv, now, base + t, c, w, &out, &err) < 0) {
            snprintf(r->reason, sizeof r->reason, "stimulator: %s", r->stim.drv.reason);
            return r->recording = 0, stop_session(r, k, FES_EXIT_STOPPED, "device");
        }
        stim_pc_service(&r->stim);
        if (sent_ms - t > 1.0)
            r->late++;
        d->p_t[d->np] = t;
        d->p_ma[d->np] = out.current_ma;
        d->p_us[d->np] = out.width_us;
        d->p_sent[d->np] = sent_ms;
        d->np++;
        record_view_pulse(&r->rv, (double)(r->rec_t0_ns - r->sess_t0_ns) * 1e-6 + t,
                          d->n ? (d->reading[d->n - 1] - r->offset) * r->scale : (double)NAN,
                          out.current_ma, out.width_us);
    }
    double len = fes_record_length_ms(tr, &r->o);
    if ((rc = serve_until(r, r->rec_t0_ns + (int64_t)llround(len * 1e6), 1, &status)) != 0)
        return r->recording = 0, stop_session(r, k, rc, status);
    if (k == 0 && tr->n == 0)
        tare(r);
    r->recording = 0;
    /* samples stamped past the end belong to no recording */
    while (d->n && d->t_ms[d->n - 1] > len)
        d->n--;
    char a[64], b[64];
    snprintf(a, sizeof a, "rec%02zu_force.csv", k + 1);
    snprintf(b, sizeof b, "rec%02zu_pulses.csv", k + 1);
    fes_error err;
    if (record_put_file(r, a, 0, &err) < 0 || record_put_file(r, b, 1, &err) < 0) {
        snprintf(r->reason, sizeof r->reason, "cannot write the recording: %s", err.msg);
        return stop_session(r, k, FES_EXIT_STOPPED, "write");
    }
    r->done[r->n_done++] = k;
    if (record_put_manifest(r, &err) < 0) {
        r->n_done--;
        snprintf(r->reason, sizeof r->reason, "cannot write the manifest: %s", err.msg);
        return stop_session(r, k, FES_EXIT_STOPPED, "write");
    }
    cli_msg(r->cmd, "recording %zu of %zu: %zu pulses, %zu force samples", k + 1, r->n, d->np,
            d->n);
    return 0;
}

/* The view (a NULL: none) and the figure of the session, before its first
 * train; 0, or the exit code after a message. */
static int open_view(recorder *r, const view_addr *a, const char *view_file, const char *plot)
{
    size_t pulses = 0;
    double end_ms = r->o.rest_ms * (double)(r->n - 1), least = INFINITY;
    for (size_t k = 0; k < r->n; k++) {
        pulses += r->tr[k]->n;
        end_ms += fes_record_length_ms(r->tr[k], &r->o);
        for (size_t i = 1; i < r->tr[k]->n; i++)
            if (r->tr[k]->t_ms[i] - r->tr[k]->t_ms[i - 1] < least)
                least = r->tr[k]->t_ms[i] - r->tr[k]->t_ms[i - 1];
    }
    if (!isfinite(least) || least <= 0)
        least = 10;
    json_t *set = a ? json_pack("{s:s,s:I,s:I,s:f,s:f,s:f,s:s,s:s,s:s,s:f}", "command",
                                "record", "trains", (json_int_t)r->n, "pulses_planned",
                                (json_int_t)pulses, "end_ms", end_ms, "i_ident_ma",
                                r->o.i_ident_ma, "i_max_ma", r->i_max_ma, "stimulator",
                                r->stim_arg, "sensor", r->sensor_arg, "out", r->out,
                                "watchdog_ms", r->watchdog_ms)
                    : NULL;
    if (a && !set) {
        cli_msg(r->cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    return record_view_open(&r->rv, r->cmd, a, view_file, pulses, least, set, plot);
}

/* ---- options ---- */

/* The plan file's trains, labels, fit and times (the options win). */
static int read_plan(recorder *r, const char *path, json_t **keep, int given[3])
{
    json_error_t je;
    json_t *p = json_load_file(path, 0, &je);
    if (!p) {
        cli_msg(r->cmd, "%s:%d: %s", path, je.line, je.text);
        return -1;
    }
    *keep = p;
    json_t *tr = json_object_get(p, "trains"), *lb = json_object_get(p, "labels");
    if (!json_is_array(tr) || json_array_size(tr) == 0 ||
        json_array_size(tr) > FES_RECORD_MAX_TRAINS) {
        cli_msg(r->cmd, "%s: \"trains\" must be an array of 1 to %d SPEC strings", path,
                FES_RECORD_MAX_TRAINS);
        return -1;
    }
    const char *key;
    json_t *v;
    json_object_foreach(p, key, v)
    {
        if (strcmp(key, "trains") && strcmp(key, "labels") && strcmp(key, "fit") &&
            strcmp(key, "rest_ms") && strcmp(key, "pre_ms") && strcmp(key, "post_ms")) {
            cli_msg(r->cmd, "%s: unknown key '%s' (trains, labels, fit, rest_ms, pre_ms, "
                            "post_ms)",
                    path, key);
            return -1;
        }
    }
    for (size_t i = 0; i < json_array_size(tr); i++) {
        if (!json_is_string(json_array_get(tr, i))) {
            cli_msg(r->cmd, "%s: trains[%zu] is not a string", path, i);
            return -1;
        }
        r->spec[r->n++] = json_string_value(json_array_get(tr, i));
    }
    if (lb) {
        if (!json_is_array(lb) || json_array_size(lb) != r->n) {
            cli_msg(r->cmd, "%s: \"labels\" must be an array of one string per train", path);
            return -1;
        }
        for (size_t i = 0; i < r->n; i++) {
            if (!json_is_string(json_array_get(lb, i))) {
                cli_msg(r->cmd, "%s: labels[%zu] is not a string", path, i);
                return -1;
            }
            r->label[i] = json_string_value(json_array_get(lb, i));
        }
        r->n_labels = r->n;
    }
    json_t *fit = json_object_get(p, "fit");
    if (fit) {
        if (!json_is_integer(fit) || json_integer_value(fit) < 1) {
            cli_msg(r->cmd, "%s: \"fit\" must be an integer >= 1", path);
            return -1;
        }
        r->fit = (size_t)json_integer_value(fit);
    }
    const char *names[3] = {"rest_ms", "pre_ms", "post_ms"};
    double *dst[3] = {&r->o.rest_ms, &r->o.pre_ms, &r->o.post_ms};
    for (int i = 0; i < 3; i++) {
        json_t *x = json_object_get(p, names[i]);
        if (!x)
            continue;
        if (!json_is_number(x) || !(json_number_value(x) >= 0)) {
            cli_msg(r->cmd, "%s: \"%s\" must be a number >= 0", path, names[i]);
            return -1;
        }
        if (!given[i])
            *dst[i] = json_number_value(x);
    }
    return 0;
}

/* An --out that exists must be an empty folder; it is made if missing,
 * and a file is created and removed in it. 0, or 2 after a message. */
static int check_out(recorder *r)
{
    struct stat st;
    if (stat(r->out, &st) == 0) {
        if (!S_ISDIR(st.st_mode)) {
            cli_msg(r->cmd, "--out '%s' exists and is not a folder", r->out);
            return FES_EXIT_USAGE;
        }
        DIR *dir = opendir(r->out);
        struct dirent *e;
        int empty = 1;
        while (dir && (e = readdir(dir)))
            if (strcmp(e->d_name, ".") && strcmp(e->d_name, ".."))
                empty = 0;
        if (dir)
            closedir(dir);
        if (!empty) {
            cli_msg(r->cmd, "--out '%s' exists and is not empty: recordings are never mixed "
                            "or replaced",
                    r->out);
            return FES_EXIT_USAGE;
        }
    } else if (cli_make_dirs(r->cmd, r->out, 1) < 0)
        return FES_EXIT_USAGE;
    else
        r->made_out = 1;
    char probe[4200];
    if (record_join(probe, sizeof probe, r->out, "manifest.json") < 0)
        return cli_msg(r->cmd, "--out: path too long"), FES_EXIT_USAGE;
    return cli_probe_output(r->cmd, probe);
}

int cmd_record(int argc, char **argv)
{
    const char *cmd = "record";
    static const struct option longopts[] = {
        {"train", required_argument, NULL, OPT_TRAIN},
        {"out", required_argument, NULL, OPT_OUT},
        {"fit", required_argument, NULL, OPT_FIT},
        {"label", required_argument, NULL, OPT_LABEL},
        {"i-ident", required_argument, NULL, OPT_I_IDENT},
        {"i-max", required_argument, NULL, OPT_I_MAX},
        {"pulse-width", required_argument, NULL, OPT_WIDTH},
        {"rest", required_argument, NULL, OPT_REST},
        {"pre", required_argument, NULL, OPT_PRE},
        {"post", required_argument, NULL, OPT_POST},
        {"period", required_argument, NULL, OPT_PERIOD},
        {"ref", required_argument, NULL, OPT_REF},
        {"plan", required_argument, NULL, OPT_PLAN},
        {"description", required_argument, NULL, OPT_DESC},
        {"stim", required_argument, NULL, OPT_STIM},
        {"channel", required_argument, NULL, OPT_CHANNEL},
        {"sensor", required_argument, NULL, OPT_SENSOR},
        {"sensor-scale", required_argument, NULL, OPT_SCALE},
        {"sensor-offset", required_argument, NULL, OPT_OFFSET},
        {"sensor-tare", required_argument, NULL, OPT_TARE},
        {"sensor-delay", required_argument, NULL, OPT_SDELAY},
        {"watchdog", required_argument, NULL, OPT_WATCHDOG},
        {"view", required_argument, NULL, OPT_VIEW},
        {"view-file", required_argument, NULL, OPT_VIEW_FILE},
        {"plot", required_argument, NULL, OPT_PLOT},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0}};
    cli_opts opts = {.cmd = cmd, .shortopts = ":h", .longopts = longopts, .repeatable = "tlR"};
    static recorder r;
    memset(&r, 0, sizeof r);
    r.cmd = cmd;
    r.sl.fd = -1;
    r.stim.fd = -1;
    r.channel = 1;
    r.scale = 1;
    r.i_max_ma = FES_CONTROL_I_MAX_DEFAULT_MA;
    r.watchdog_ms = FES_SESSION_WATCHDOG_DEFAULT_MS;
    fes_record_opts_default(&r.o);
    const char *plan = NULL, *view_arg = NULL, *view_file = NULL, *plot = NULL;
    view_addr vaddr;
    char why[256];
    json_t *plan_json = NULL;
    int given[3] = {0, 0, 0}, fit_given = 0, rc = FES_EXIT_USAGE, ch;
    size_t nt = 0;
    optind = 1;
    while ((ch = cli_getopt(&opts, argc, argv)) != -1) {
        int ok = 0;
        size_t sz;
        switch (ch) {
        case OPT_TRAIN:
            if (nt == FES_RECORD_MAX_TRAINS) {
                cli_msg(cmd, "at most %d --train", FES_RECORD_MAX_TRAINS);
                goto out;
            }
            r.spec[nt++] = optarg;
            break;
        case OPT_LABEL:
            if (r.n_labels == FES_RECORD_MAX_TRAINS) {
                cli_msg(cmd, "at most %d --label", FES_RECORD_MAX_TRAINS);
                goto out;
            }
            r.label[r.n_labels++] = optarg;
            break;
        case OPT_FIT:
            ok = cli_size(cmd, "--fit", optarg, 1, FES_RECORD_MAX_TRAINS, &sz);
            r.fit = sz;
            fit_given = 1;
            break;
        case OPT_OUT: r.out = optarg; break;
        case OPT_PLAN: plan = optarg; break;
        case OPT_DESC: r.description = optarg; break;
        case OPT_I_IDENT:
            ok = cli_double_min(cmd, "--i-ident", optarg, 0, 0, "mA", &r.o.i_ident_ma);
            break;
        case OPT_I_MAX: ok = cli_double_min(cmd, "--i-max", optarg, 0, 0, "mA", &r.i_max_ma); break;
        case OPT_WIDTH:
            ok = cli_double_min(cmd, "--pulse-width", optarg, 0, 0, "us", &r.o.pulse_width_us);
            break;
        case OPT_REST:
            ok = cli_double_min(cmd, "--rest", optarg, 0, 1, "ms", &r.o.rest_ms);
            given[0] = 1;
            break;
        case OPT_PRE:
            ok = cli_double_min(cmd, "--pre", optarg, 0, 1, "ms", &r.o.pre_ms);
            given[1] = 1;
            break;
        case OPT_POST:
            ok = cli_double_min(cmd, "--post", optarg, 0, 1, "ms", &r.o.post_ms);
            given[2] = 1;
            break;
        case OPT_PERIOD: ok = cli_double_min(cmd, "--period", optarg, 0, 0, "ms", &r.period_ms); break;
        case OPT_REF:
            if (r.n_refs == MAX_REFS) {
                cli_msg(cmd, "at most %d --ref", MAX_REFS);
                goto out;
            }
            r.refs[r.n_refs++] = optarg;
            break;
        case OPT_STIM: r.stim_arg = optarg; break;
        case OPT_CHANNEL:
            ok = cli_size(cmd, "--channel", optarg, 1, 8, &sz);
            r.channel = (unsigned)sz;
            break;
        case OPT_SENSOR:
            r.sensor_arg = optarg;
            ok = sensor_line_parse(&r.sl, cmd, optarg);
            break;
        case OPT_SCALE: ok = cli_double(cmd, "--sensor-scale", optarg, &r.scale); break;
        case OPT_OFFSET: ok = cli_double(cmd, "--sensor-offset", optarg, &r.offset); break;
        case OPT_TARE:
            ok = cli_double_min(cmd, "--sensor-tare", optarg, 0, 0, "ms", &r.tare_ms);
            break;
        case OPT_SDELAY:
            ok = cli_double_min(cmd, "--sensor-delay", optarg, 0, 1, "ms", &r.sdelay_ms);
            break;
        case OPT_WATCHDOG:
            ok = cli_double_min(cmd, "--watchdog", optarg, 0, 0, "ms", &r.watchdog_ms);
            break;
        case OPT_VIEW:
            view_arg = optarg;
            if (view_parse_addr(optarg, &vaddr, why, sizeof why) < 0) {
                cli_msg(cmd, "--view: %s", why);
                goto out;
            }
            break;
        case OPT_VIEW_FILE: view_file = optarg; break;
        case OPT_PLOT:
            if (!plot_kind(optarg)) {
                cli_msg(cmd, "--plot %s: the name must end in .png or .svg", optarg);
                goto out;
            }
            plot = optarg;
            break;
        case 'h': fputs(usage, stdout), fputs(record_view_help, stdout); return FES_EXIT_OK;
        default: goto out;
        }
        if (ok < 0)
            goto out;
    }
    if (optind < argc) {
        cli_msg(cmd, "unexpected argument '%s'; see 'fes record --help'", argv[optind]);
        goto out;
    }
    if (plan && (nt || r.n_labels || fit_given)) {
        cli_msg(cmd, "--plan gives the trains, labels and fit: not with %s",
                nt ? "--train" : r.n_labels ? "--label" : "--fit");
        goto out;
    }
    if (plan) {
        if (read_plan(&r, plan, &plan_json, given) < 0)
            goto out;
    } else
        r.n = nt;
    if (!r.n || !r.out || !r.stim_arg || !r.sensor_arg) {
        cli_msg(cmd, "%s is required; see 'fes record --help'",
                !r.n ? "--train (or --plan)" : !r.out ? "--out" : !r.stim_arg ? "--stim" : "--sensor");
        goto out;
    }
    if (view_file && !view_arg) {
        cli_msg(cmd, "--view-file needs --view");
        goto out;
    }
    if (r.n_labels && r.n_labels != r.n) {
        cli_msg(cmd, "%zu --label for %zu trains: give one per train", r.n_labels, r.n);
        goto out;
    }
    if (r.n_refs == 1) {
        cli_msg(cmd, "--ref: give 2 to %d (the tuning's, then the staircase)", MAX_REFS);
        goto out;
    }
    for (size_t i = 0; i < r.n_refs; i++) {
        /* the manifest's rule: REF strings it can hold, no file of their own */
        fes_ref *ref = fes_ref_alloc();
        fes_error rerr;
        int bad = !ref || strncmp(r.refs[i], "file:", 5) == 0 ||
                  fes_ref_parse(ref, r.refs[i], NULL, NULL, &rerr) < 0;
        fes_ref_free(ref);
        if (bad) {
            cli_msg(cmd, "--ref '%s': not a REF the manifest can hold (%s)", r.refs[i],
                    strncmp(r.refs[i], "file:", 5) == 0 ? "no file: references" : "see docs/fes.1");
            goto out;
        }
    }
    if (!isfinite(r.scale) || r.scale == 0) {
        cli_msg(cmd, "--sensor-scale %g: must be finite and not 0", r.scale);
        goto out;
    }
    if (r.tare_ms > r.o.pre_ms) {
        cli_msg(cmd, "--sensor-tare %g ms is longer than --pre %g ms: the tare is taken "
                     "before the first pulse",
                r.tare_ms, r.o.pre_ms);
        goto out;
    }
    if (r.o.i_ident_ma > r.i_max_ma) {
        cli_msg(cmd, "--i-ident %g mA is above --i-max %g mA", r.o.i_ident_ma, r.i_max_ma);
        goto out;
    }
    size_t n_ident = 0;
    fes_error err;
    if (fes_record_split(r.n, r.fit, &n_ident, &err) < 0) {
        cli_error(cmd, &err);
        goto out;
    }
    if (n_ident > FES_RECORD_MAX_TRAINS / 2 || r.n - n_ident > FES_RECORD_MAX_TRAINS / 2) {
        cli_msg(cmd, "at most %d recordings in each list of the manifest",
                FES_RECORD_MAX_TRAINS / 2);
        goto out;
    }
    if (stim_pc_parse(&r.stim, cmd, r.stim_arg) < 0)
        goto out;
    r.stim.fd = -1;
    for (size_t k = 0; k < r.n; k++) {
        if (!(r.tr[k] = fes_train_alloc())) {
            cli_msg(cmd, "out of memory");
            rc = FES_EXIT_FAIL;
            goto out;
        }
        char what[32];
        snprintf(what, sizeof what, "train %zu", k + 1);
        if (fes_train_from_spec(r.tr[k], r.spec[k], what, &err) < 0) {
            cli_error(cmd, &err);
            goto out;
        }
    }
    /* Everything the stimulator will be asked, before anything is. */
    fes_stim_limits lim;
    fes_stim_limits_default(&lim);
    if (r.i_max_ma < lim.current_max_ma)
        lim.current_max_ma = r.i_max_ma;
    if (fes_record_check((const fes_train *const *)r.tr, r.n, &r.o, &lim, r.stim.proto,
                         r.channel, &err) < 0) {
        cli_error(cmd, &err);
        goto out;
    }
    if (fes_sensor_init(&r.sl.p, r.sdelay_ms, &err) < 0) {
        cli_error(cmd, &err);
        goto out;
    }
    /* the lines before the folder: a refusal leaves nothing behind */
    if (fes_serial_check(r.stim.path, &err) < 0 || fes_serial_check(r.sl.path, &err) < 0) {
        cli_error(cmd, &err);
        goto out;
    }
    if ((view_file && cli_probe_output(cmd, view_file)) || (plot && cli_probe_output(cmd, plot)))
        goto out;
    if ((rc = check_out(&r)) != 0)
        goto out;
    rc = FES_EXIT_USAGE;
    /* before the view: its Stop raises SIGINT, which must end the session */
    if (rt_signals_install() < 0) {
        cli_msg(cmd, "cannot install the signal handlers");
        rc = FES_EXIT_FAIL;
        goto out;
    }
    if ((rc = open_view(&r, view_arg ? &vaddr : NULL, view_file, plot)) != 0)
        goto out;
    r.sess_t0_ns = r.rec_t0_ns = rt_now_ns();
    if (sensor_line_open(&r.sl, cmd, &err) < 0) {
        cli_error(cmd, &err);
        rc = FES_EXIT_STOPPED;
        goto out;
    }
    if ((rc = stim_pc_open(&r.stim, cmd, r.channel, r.i_max_ma, 3.0)) != 0)
        goto out;
    for (size_t k = 0; k < r.n; k++) {
        if (k > 0) {
            const char *status;
            r.rec_t0_ns = rt_now_ns();
            view_push_state(r.rv.v, VIEW_RESTING, "rest before recording %zu of %zu", k + 1, r.n);
            if ((rc = serve_until(&r, rt_now_ns() + (int64_t)llround(r.o.rest_ms * 1e6), 0,
                                  &status)) != 0) {
                stim_pc_end(&r.stim, 0, status, r.reason);
                cli_msg(cmd, "stopped in the rest before recording %zu: %s", k + 1, r.reason);
                goto out;
            }
        }
        if ((rc = record_one(&r, k)) != 0)
            goto out;
    }
    stim_pc_end(&r.stim, 1, NULL, NULL);
    cli_msg(cmd, "%zu recordings in %s; %llu pulses late by over 1 ms, %llu bad sensor lines",
            r.n, r.out, (unsigned long long)r.late, (unsigned long long)r.sl.p.bad_lines);
    rc = FES_EXIT_OK;
out:
    rc = record_view_end(&r.rv, cmd, rc,
                         rc == FES_EXIT_OK       ? NULL
                         : rc > 128 && view_stop_requested(r.rv.v) ? "Stop from the view"
                                                 : r.reason);
    if (r.made_out && r.n_done == 0 && !r.have_incomplete)
        (void)rmdir(r.out); /* nothing was recorded (the devices never answered) */
    sensor_line_close(&r.sl);
    stim_pc_close(&r.stim);
    for (size_t k = 0; k < r.n; k++)
        fes_train_free(r.tr[k]);
    free(r.d.t_ms), free(r.d.reading), free(r.d.p_t), free(r.d.p_ma), free(r.d.p_us),
        free(r.d.p_sent);
    json_decref(plan_json);
    return rc;
}
