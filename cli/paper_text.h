/*
 * paper_text.h - how `fes paper` prints its numbers and strings in
 * report.md and the figures' scripts: %.4g (signed for a difference), a
 * markdown code span (gnuplot strings are fes_text_gp_write's, fes/text.h). A number that is not finite is not
 * printed: the writer records the first one (by the expression that gave
 * it) and fails, so that no table ever shows a placeholder for a number it
 * lacks. The one value that may be absent is a settling time (a step that
 * never settles, printed as the report's legend says) and a standard
 * deviation over a single run.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_PAPER_TEXT_H
#define FES_CLI_PAPER_TEXT_H

#include <stdio.h>

#define PAPER_TEXT_RING 96

typedef struct paper_text {
    char ring[PAPER_TEXT_RING][40]; /* so that one printf may hold many numbers */
    size_t next;
    const char *missing; /* the first number that was not finite, or NULL */
} paper_text;

/* v with %.4g (%+.4g when sign); a non-finite v is recorded in t->missing
 * (named by what) and gives "". */
const char *paper_text_num(paper_text *t, double v, int sign, const char *what);

/* A settling time [ms] with %.4g; "n/a" when NaN (the step never settles
 * within itself: the report's legend says so). Other non-finite values are
 * missing numbers. */
const char *paper_text_settle(paper_text *t, double v, const char *what);

/* A standard deviation over runs: "n/a" when NaN and runs < 2 (one run has
 * none); otherwise as paper_text_num. */
const char *paper_text_sd(paper_text *t, double v, size_t runs, const char *what);

#define TNUM(T, x) paper_text_num((T), (x), 0, #x)
#define TDIF(T, x) paper_text_num((T), (x), 1, #x)
#define TSETTLE(T, x) paper_text_settle((T), (x), #x)
#define TSD(T, x, runs) paper_text_sd((T), (x), (runs), #x)

/* A markdown code span of s (no backticks inside). */
void paper_text_code(FILE *f, const char *s);

#endif
