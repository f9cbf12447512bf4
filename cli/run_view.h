/*
 * run_view.h - what `fes run` adds around its session for the live view
 * (cli/view.h) and the figure at its end (--plot, cli/plot.h): the rows of
 * its log handed to the view as they are logged, the late pulses, the
 * figure. A `fes record` would do the same with its own rows.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_RUN_VIEW_H
#define FES_CLI_RUN_VIEW_H

#include "run.h"
#include "view.h"

/* The live view of one session (v NULL without --view). */
typedef struct run_view {
    view *v;
    size_t shown;   /* rows handed to the view so far */
    double late_ms; /* [clock ms] a pulse sent later than its deadline
                       (t_k + guard) + this, i.e. after t_k + hold, is late */
} run_view;

/* 1 if row r is a pulse sent after its hold. */
int run_row_late(const row *r, double late_ms);

/* The rows logged since the last call, to the view: the first pulse makes
 * the state `running`. Never blocks, allocates nothing. */
void run_view_rows(const run *x, run_view *rv);

/* Draw the session at its end into path (.png or .svg; path.gp beside it):
 * force and reference against time, the current of each pulse. 0, or 1
 * after a message (no gnuplot, or gnuplot failed). */
int run_plot(const run *x, const char *path);

#endif
