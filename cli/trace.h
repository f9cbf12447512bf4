/*
 * trace.h - what identify and validate show of a model against recordings:
 * short labels, the --trace CSV (record,t_ms,data_n,model_n) and the
 * --plot figure (each recording against the model, and the residuals).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_TRACE_H
#define FES_CLI_TRACE_H

#include "records.h"

/* The short label of a recording: the base name of its path. */
const char *trace_label(const char *path);

/* Before any work: --plot (may be NULL) ends in .png or .svg, and no
 * output (--json, --plot and its .gp, --trace; each may be NULL) is an
 * input or another output, and each can be created. Prints one line and
 * returns 2, or 0. */
int trace_check(const char *cmd, const cli_records *rec, const char *model, const char *json,
                const char *plot, const char *trace);

/* The --trace CSV into o (opened here on path, not committed): one row per
 * sample, record (1 for the first --data), t_ms, data_n, model_n (pred[i]
 * holds recording i's model force). Returns 0, or the exit code after
 * printing the error. */
int trace_put(const char *cmd, fes_ofile *o, const char *path, const cli_records *rec,
              double *const *pred);

/* Commit the trace o (if opened) and the JSON json (json_t *, written to
 * json_path unless NULL) together: both appear or neither (a write error
 * on one leaves no other). Returns 0, or the exit code after printing the
 * error. */
int trace_commit(const char *cmd, fes_ofile *trace, const char *json_path, const void *json);

/* The --plot figure titled `title`. Returns 0 (drawn, or only its script
 * when gnuplot is missing: a warning is printed), or the exit code after
 * printing the error. */
int trace_plot(const char *cmd, const char *path, const char *title, const cli_records *rec,
               double *const *pred);

#endif
