/*
 * sensor_line.h - a force sensor's serial line as the commands take it
 * (--sensor serial:PATH[@BAUD]): the spec parsed, the line opened 8N1 and
 * what it sent handed to the library's parser (fes/sensor.h). Used by
 * `fes record` and `fes run`.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_SENSOR_LINE_H
#define FES_CLI_SENSOR_LINE_H

#include <stddef.h>

#include "fes/base.h"
#include "fes/sensor.h"

/* The default baud rate of --sensor serial:PATH. */
#define SENSOR_LINE_BAUD 115200u

typedef struct sensor_line {
    char path[4096];
    unsigned baud;
    int fd; /* -1: not open */
    fes_sensor_parser p;
} sensor_line;

/* arg ("serial:PATH[@BAUD]") into s (fd -1); 0, or -1 after one message
 * naming the option. */
int sensor_line_parse(sensor_line *s, const char *cmd, const char *arg);

/* The line opened (8N1 at s->baud, non-blocking); 0, or -1 with err. A
 * warning of the line's settings goes to stderr. */
int sensor_line_open(sensor_line *s, const char *cmd, fes_error *err);

/* Everything the sensor sent so far, stamped now_ms [ms] (monotonic, the
 * caller's origin), fed to fn; 0, or -1 when the line is lost (why[n]
 * says how: "force sensor lost on PATH: ..."). */
int sensor_line_read(sensor_line *s, double now_ms, fes_sensor_fn fn, void *ctx, char *why,
                     size_t n);

/* Close the line (if open). */
void sensor_line_close(sensor_line *s);

#endif /* FES_CLI_SENSOR_LINE_H */
