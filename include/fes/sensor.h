/*
 * fes/sensor.h - a force sensor on a serial line: a load-cell amplifier
 * or a microcontroller writing one ASCII reading per line. The parser is
 * pure (no I/O, no allocation): the caller hands in the bytes it read and
 * the time they arrived, and gets each reading with its stamp.
 *
 * A reading is a number in the line protocol's grammar
 * (-?D+(.D+)?([eE][+-]?D+)?), optionally after leading spaces and one '+';
 * a line ends in "\n" or "\r\n". Any other line (text, an empty line, a
 * line longer than FES_SENSOR_LINE_MAX) is counted as bad and never used.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_SENSOR_H
#define FES_SENSOR_H

#include <stddef.h>
#include <stdint.h>

#include "fes/base.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Longest line a reading may take [bytes, without the line end]. */
#define FES_SENSOR_LINE_MAX 63u
/** The least spacing of two stamps [ms]: lines of one read get 1 us each. */
#define FES_SENSOR_STAMP_STEP_MS 1e-3

/** fes_sensor_parser - the line being read and the counts (fes_sensor_init). */
typedef struct fes_sensor_parser {
    char line[FES_SENSOR_LINE_MAX + 1];
    size_t len;
    int overlong;      /* the line being read is already too long */
    double delay_ms;   /* [ms] subtracted from each receipt time */
    double last_ms;    /* [ms] the last stamp given (-inf: none) */
    uint64_t readings; /* good lines */
    uint64_t bad_lines;
} fes_sensor_parser;

/** fes_sensor_init - a parser whose stamps are receipt - delay_ms [ms]
 *  (finite, >= 0; else FES_EINVAL with err). */
FES_API int fes_sensor_init(fes_sensor_parser *p, double delay_ms, fes_error *err);

/**
 * fes_sensor_line - is s (n bytes, without its line end; a trailing '\r'
 * is taken off) a reading? 1 and *value set, else 0.
 */
FES_API int fes_sensor_line(const char *s, size_t n, double *value);

/** fes_sensor_fn - one reading (in sensor units) stamped t_ms [ms]. */
typedef void (*fes_sensor_fn)(void *ctx, double t_ms, double reading);

/**
 * fes_sensor_feed - n bytes that arrived at now_ms [ms, monotonic]: every
 * complete line goes to fn (readings) or to the bad count. Stamps are
 * now_ms - delay_ms, raised where needed so that each is at least
 * FES_SENSOR_STAMP_STEP_MS after the one before. Returns the readings given.
 */
FES_API size_t fes_sensor_feed(fes_sensor_parser *p, const char *data, size_t n, double now_ms,
                               fes_sensor_fn fn, void *ctx);

#ifdef __cplusplus
}
#endif

#endif /* FES_SENSOR_H */
