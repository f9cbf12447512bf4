/*
 * run.h - the state of one `fes run` session as the command keeps it
 * (cli/cmd_run.c drives it; cli/run_report.c writes its log and summary).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_RUN_H
#define FES_CLI_RUN_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "fes/session.h"
#include "loop.h"
#include "rt.h"
#include "sensor_line.h"
#include "stimlink.h"

/* One command, as logged. */
typedef struct row {
    fes_session_cmd c;   /* what the session decided (c.sample: the sample used) */
    int64_t sent_ns;
    double unix_ms;
    int zero;
    double width_us;     /* [us] NaN for the zero command */
    char status[96];     /* with --stim: the device's status */
} row;

/* --sensor: the force samples come from a load cell on a serial line. */
typedef struct run_sensor {
    sensor_line sl;
    double scale, offset, tare_ms; /* [N/unit], [unit], [ms] */
    int64_t t0_ns;   /* [clock ns] the stamps count from here */
    double first_ms; /* [ms] the session's first stamp (NaN: none yet) */
    uint64_t seq;
    int taring;      /* readings go to the tare */
    int live;        /* readings go to the session (it has started) */
    double tare_sum;
    size_t tare_n;
    fes_session *s;
} run_sensor;

typedef struct run {
    const char *cmd;
    const cli_loop *l;
    rt_link *link;
    rt_conn *c;
    fes_session s;
    double speed, watchdog_ms, guard_ms, hold_ms, volts_per_ma;
    double width_us;
    int line_widths; /* --actuate width over the link: each pulse's width goes out */
    int angle;       /* --ref-angle: the session on the plant's angle lines */
    stim_pc *stim;   /* NULL without --stim */
    run_sensor *sensor; /* NULL without --sensor: the force lines of the peer */
    int peer;        /* a line-protocol peer (not with --stim and --sensor alone) */
    int nmpc;      /* --controller nmpc: the log's decision_us and fallback */
    struct fes_nmpc *nmpc_law; /* its controller, told what a stimulator delivered */
    int has_gains; /* --gains given */
    double budget_us;
    row *rows;
    size_t nrows, cap;
} run;

/* The run log (-o): one row per command, the columns of docs/realtime.md. */
void run_write_rows(const run *x, FILE *f);

/* Latency (sample received to command sent) and jitter (sent minus the
 * deadline) percentiles [us] over the pulses sent. */
void run_timing(const run *x, rt_pct *lat, rt_pct *jit);

/* The --json summary (json_t *): the session's end, counts, timing,
 * settings, model and provenance. NULL on OOM. */
void *run_summary_json(const run *x, const rt_pct *lat, const rt_pct *jit, double rate,
                       double plant_i_max, const char *ref_arg, size_t planned);

struct run_view;

/* The session driven to its end over x's link (cli/run_loop.c): every
 * command the session returns is sent (line peer or stimulator) and
 * logged; rv (NULL: no view) hears each logged row. */
void run_drive(run *x, struct run_view *rv);

/* With --sensor: the tare (--sensor-tare MS of readings, their mean the
 * offset), then, if start (no peer, whose opening would), the session's
 * start. 0, or the exit code after one message. */
int run_sensor_start(run *x, int start);

/* The exit status of a session's end: 0 complete, 128+N on signal N, 3
 * otherwise. */
int run_exit_code(const fes_session *s);

#endif /* FES_CLI_RUN_H */
