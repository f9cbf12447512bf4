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

/* Help lines of --view, --view-file and --plot. */
extern const char run_view_help[];

/* Start the view of session x (its loop's settings, the reference's end
 * end_ms [ms], planned pulses, the stimulator's argument or NULL, nmpc 1
 * for the NMPC) at a, with view_file or NULL. 0, or the exit code after a
 * message. */
int run_view_open(run_view *rv, const run *x, const view_addr *a, const char *view_file,
                  const char *ref_arg, double end_ms, size_t planned, const char *stim, int nmpc);

/* The final state from the command's exit code rc (0 done, 128+N stopped,
 * else fault), with the session's end and message as the reason. */
void run_view_end(run_view *rv, const fes_session *s, int rc);

/* Add late_pulses (the pulses sent after their hold) to the --json
 * summary (a json_t object). 0, or -1 out of memory. */
int run_late_json(const run *x, const run_view *rv, void *summary);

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
