/*
 * record.h - the state `fes record` keeps of its session (cli/cmd_record.c
 * drives it; cli/record_out.c writes its recordings and its manifest).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_RECORD_H
#define FES_CLI_RECORD_H

#include <stddef.h>
#include <stdint.h>

#include "fes/base.h"
#include "fes/record.h"
#include "fes/sensor.h"
#include "fes/train.h"
#include "record_view.h"
#include "sensor_line.h"
#include "stimlink.h"

#define MAX_REFS 7

/* One recording's data as it comes in. */
typedef struct rec_data {
    double *t_ms, *reading;
    size_t n, cap;
    double *p_t, *p_ma, *p_us, *p_sent; /* the pulses delivered */
    size_t np;
} rec_data;

typedef struct recorder {
    const char *cmd;
    const char *out;
    size_t n;
    const char *spec[FES_RECORD_MAX_TRAINS];
    const char *label[FES_RECORD_MAX_TRAINS];
    fes_train *tr[FES_RECORD_MAX_TRAINS];
    size_t n_labels, fit;
    fes_record_opts o;
    double i_max_ma, period_ms;
    const char *refs[MAX_REFS];
    size_t n_refs;
    const char *description;
    /* the devices */
    const char *stim_arg, *sensor_arg;
    stim_pc stim;
    unsigned channel;
    sensor_line sl; /* --sensor */
    double scale, offset, tare_ms, sdelay_ms, watchdog_ms;
    int tared;
    double tare_sum;
    size_t tare_n;
    /* the session */
    int64_t sess_t0_ns; /* the sensor's stamps count from here */
    int64_t rec_t0_ns;  /* the running recording's t = 0 */
    rec_data d;
    int recording;
    double last_sample_ms; /* [ms, recording clock] */
    size_t done[FES_RECORD_MAX_TRAINS], n_done;
    int have_incomplete;
    size_t incomplete;
    char reason[4800]; /* holds the sensor's path whole */
    uint64_t late; /* pulses sent more than 1 ms after their deadline */
    int made_out;  /* --out was made here: removed if the session never began */
    record_view rv; /* --view, --plot */
} recorder;

/* dir/name into buf[n]; -1 if it does not fit. */
int record_join(char *buf, size_t n, const char *dir, const char *name);

/* The running recording's force (pulses 0) or its delivered pulses
 * (pulses 1) as r->out/name, written whole (fes_ofile). */
int record_put_file(recorder *r, const char *name, int pulses, fes_error *err);

/* r->out/manifest.json rewritten atomically: the recordings finished so
 * far (identification, validation), the interrupted one under incomplete,
 * the currents, period and references, the provenance. */
int record_put_manifest(recorder *r, fes_error *err);

#endif /* FES_CLI_RECORD_H */
