/*
 * cli.h - what the subcommands of fes share: exit codes, the command table
 * entry, option parsing with messages that name the option and the value.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_H
#define FES_CLI_H

#include <getopt.h>
#include <stddef.h>
#include <stdio.h>

#include "fes/base.h"

/* Exit codes (docs/fes.1, EXIT STATUS). */
enum { FES_EXIT_OK = 0, FES_EXIT_FAIL = 1, FES_EXIT_USAGE = 2 };
/* fes run / fes plant: a session that started was stopped safely by a fault
 * (watchdog, lost peer, malformed line); 128 + N after signal N. */
enum { FES_EXIT_STOPPED = 3 };

struct fes_cmd {
    const char *name;
    int (*run)(int argc, char **argv); /* returns the process exit code */
    const char *summary;               /* one line for `fes help` */
};

/* The subcommands (one file each). */
int cmd_simulate(int argc, char **argv);
int cmd_identify(int argc, char **argv);
int cmd_validate(int argc, char **argv);
int cmd_control(int argc, char **argv);
int cmd_tune(int argc, char **argv);
int cmd_paper(int argc, char **argv);
int cmd_study(int argc, char **argv);
int cmd_run(int argc, char **argv);
int cmd_plant(int argc, char **argv);
int cmd_design(int argc, char **argv);
int cmd_record(int argc, char **argv);

/* Print "fes <cmd>: <message>" ("fes: <message>" for a NULL cmd) to
 * stderr as one line: control bytes in the message are escaped. */
void cli_msg(const char *cmd, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* Print a library error as "fes <cmd>: <source>:<line>: <msg>". */
void cli_error(const char *cmd, const fes_error *err);

/* Exit code for a library status: 2 for bad input (EINVAL, EPARSE, EIO on
 * input, ERANGE), 1 for internal failures (ENOMEM, EBADFUNC, ...). */
int cli_exit_code(int status);

/*
 * Parse helpers: on failure they print a message naming the option and the
 * value and return -1; 0 on success.
 */
int cli_double(const char *cmd, const char *opt, const char *s, double *out);
/* A finite number > lo (strict) or >= lo (inclusive), with unit for the message. */
int cli_double_min(const char *cmd, const char *opt, const char *s, double lo, int inclusive,
                   const char *unit, double *out);
/* A number in (0, 1] (a scale, a fraction). */
int cli_fraction(const char *cmd, const char *opt, const char *s, double *out);
int cli_size(const char *cmd, const char *opt, const char *s, size_t lo, size_t hi,
             size_t *out);
int cli_u64(const char *cmd, const char *opt, const char *s, unsigned long long *out);

/*
 * Split a comma-separated option value (NAME=V,NAME=V) into at most max
 * items, copied into buf (n bytes). An empty value or item (",,", a
 * trailing comma), more than max items, or a value too long for buf is an
 * error: returns the count, or -1 after a message naming the option.
 */
int cli_split(const char *cmd, const char *opt, const char *arg, char *buf, size_t n,
              char **items, size_t max);

/*
 * Option loop support. cli_getopt wraps getopt_long with opterr = 0 and
 * turns unknown options, missing values and stray positional arguments into
 * one clear message: it returns the option's val, -1 at the end, or '?'
 * after printing the error (the caller then exits 2). `seen` (one byte per
 * option, zeroed by the caller) rejects an option given twice unless its
 * val is in `repeatable` (a string of option val characters) or in
 * `repeatable_vals` (for vals beyond a character, 0-terminated).
 */
typedef struct cli_opts {
    const char *cmd;
    const char *shortopts;
    const struct option *longopts;
    const char *repeatable;
    const int *repeatable_vals;
    /* a val below 256 at its own byte (a short option and its long form
     * are one option), a larger one at 256 + its index in longopts */
    unsigned char seen[512];
    int checked; /* the table was checked for duplicate values */
} cli_opts;

int cli_getopt(cli_opts *o, int argc, char **argv);

/* Write a double with 10 significant digits (CSV traces). */
void cli_put_num(FILE *f, double v);
/* Write v exactly (17 significant digits; an empty field for NaN), then
 * sep (CSV traces that read back bit for bit). */
void cli_put_exact(FILE *f, double v, const char *sep);

/* Seconds of a monotonic clock, for the timings a command reports. */
double cli_now_s(void);

/* A JSON number for v, or null when v is not finite (json_t *). */
struct json_t *cli_num(double v);

/* Parse an option's value by a library name table (fes/names.h: name_of(0),
 * name_of(1), ... until NULL): sets *out and returns 0, or prints
 * "OPT: 'ARG' is not one of A, B, C" and returns -1. */
int cli_pick(const char *cmd, const char *opt, const char *arg, const char *(*name_of)(int),
             int *out);

/* Check before the work that `path` can be created (a temporary file is
 * made and removed); prints the error and returns 2, or 0. "-" is fine. */
int cli_probe_output(const char *cmd, const char *path);

/*
 * The files a command reads and writes, named by the option that gave them
 * (paths are borrowed from argv: a SPEC's `file:` part is not
 * NUL-terminated, hence the lengths). "-" (standard input or output) counts.
 */
#define CLI_MAX_FILES 512
typedef struct cli_files {
    size_t n;
    const char *opt[CLI_MAX_FILES];
    const char *path[CLI_MAX_FILES];
    size_t len[CLI_MAX_FILES];
} cli_files;

void cli_files_init(cli_files *f);
/* A path (NULL is skipped). */
void cli_files_add(cli_files *f, const char *opt, const char *path);
/* The `file:` segments of a train SPEC. */
void cli_files_add_spec(cli_files *f, const char *opt, const char *spec);
/* A REF that is `file:PATH`. */
void cli_files_add_ref(cli_files *f, const char *opt, const char *ref);
/* A --model that is not a preset name. */
void cli_files_add_model(cli_files *f, const char *opt, const char *model);

/* Before any work: no output may be an existing input (it would replace the
 * data it came from), and no two outputs may be one file or both standard
 * output (a device such as /dev/null may take several). Prints one line and
 * returns 2, or 0. */
int cli_check_outputs(const char *cmd, const cli_files *out, const cli_files *in);

/* mkdir -p: the directories above path, and path itself if whole. Prints
 * the error and returns -1, or 0. */
int cli_make_dirs(const char *cmd, const char *path, int whole);

struct fes_params;
struct fes_model_file;
/* Resolve --model (preset or model file, fes_model_resolve) into *m; on
 * failure print the error (a bad name as "--model: ...") and return the
 * exit code (2), else 0. */
int cli_resolve_model(const char *cmd, const char *model, struct fes_model_file *m);
/* cli_resolve_model keeping only the parameters. */
int cli_load_model(const char *cmd, const char *model, struct fes_params *p);

/* The command line as given, for provenance (static buffer). */
void cli_set_argv(int argc, char **argv);
const char *cli_command_line(void);

/* A new JSON object with the provenance every JSON
 * output carries: fes version, the command line, the time (UTC). */
struct json_t *cli_provenance(void);

#endif
