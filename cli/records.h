/*
 * records.h - the --data/--train pairs of identify and validate: loading,
 * checks, and the baseline options.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_RECORDS_H
#define FES_CLI_RECORDS_H

#include <stddef.h>

#include "fes/io.h"
#include "fes/train.h"

#define CLI_MAX_RECORDS 64

typedef struct cli_records {
    size_t n;
    const char *data_path[CLI_MAX_RECORDS];
    const char *spec[CLI_MAX_RECORDS];
    size_t ndata, nspec;
    fes_series *data[CLI_MAX_RECORDS];
    fes_train *train[CLI_MAX_RECORDS];
    double baseline_n[CLI_MAX_RECORDS]; /* [N] subtracted from each recording */
    fes_series_options opt;
    fes_baseline baseline;
    double baseline_value;
    const char *time_unit;
    double i_ident_ma; /* [mA] a pulse file's current_ma is alpha x this (--i-ident) */
    int keep_currents; /* the model has a recruitment curve: currents stay currents */
    int angle;         /* identify --joint: each --data holds the knee's angle (opt.force_col
                          its column), a train may have no pulse, no baseline */
} cli_records;

void cli_records_init(cli_records *r);

/* Handle one of the shared options (val 'D' --data, 'T' --train, 'c'
 * --time-col, 'f' --force-col, 'U' --time-unit, 'B' --baseline); returns 1
 * if handled, 0 if not ours, -1 on a bad value (message printed). */
int cli_records_option(cli_records *r, const char *cmd, int c, const char *arg, int allow_fit);

/* Load every pair; prints the error and returns the exit code, or 0. */
int cli_records_load(cli_records *r, const char *cmd);

void cli_records_release(cli_records *r);

/* Before any work: the --json output (may be NULL) must not be an input
 * (--model, a --data, a --train file). Prints one line and returns 2, or 0. */
int cli_records_check_json(const cli_records *r, const char *cmd, const char *model,
                           const char *json_path);

/* The long options shared by identify and validate (to append). */
#define CLI_RECORDS_LONGOPTS                                                           \
    {"data", required_argument, NULL, 'D'}, {"train", required_argument, NULL, 'T'},    \
        {"time-col", required_argument, NULL, 'c'},                                     \
        {"force-col", required_argument, NULL, 'f'},                                    \
        {"time-unit", required_argument, NULL, 'U'},                                    \
        {"baseline", required_argument, NULL, 'B'},                                     \
        {"i-ident", required_argument, NULL, 'A'}

#define CLI_RECORDS_HELP                                                                  \
    "  --data FILE     a force recording: CSV with a header, columns t_ms,force_n\n"      \
    "                  (comma, semicolon or tab; '#' comments; any time origin)\n"        \
    "  --train SPEC    the pulse train of the preceding --data (same clock); give\n"      \
    "                  one --train per --data, e.g. file:pulses.csv for real pulses\n"    \
    "  --time-col NAME, --force-col NAME   other column names\n"                          \
    "  --time-unit s|ms   unit of the time column (default ms)\n"                         \
    "  --baseline none|pre|fit|N   the model starts at rest (0 N): none uses the\n"       \
    "                  data as recorded (default); pre subtracts the mean force\n"        \
    "                  before the first pulse; N subtracts N newtons; fit (identify\n"    \
    "                  only) fits a constant offset with the model\n"                    \
    "  --i-ident MA    a pulse file's current_ma, for a model without recruitment,\n"   \
    "                  plays as alpha = current / MA (default 50; fes record's)\n"

#endif
