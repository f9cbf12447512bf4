/*
 * fes/io.h - files in and out: CSV tables (force recordings, pulse files,
 * references) and output files that appear only when complete (written to
 * a temporary name, renamed on success). JSON documents are fes/json.h's,
 * the model and gain files fes/model_json.h's (both included here).
 *
 * Every reader reports errors in an fes_error naming the file, the line
 * (1-based) and the offending value. The numeric modules never call io.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_IO_H
#define FES_IO_H

#include <stddef.h>
#include <stdio.h>

#include "fes/base.h"
#include "fes/json.h"
#include "fes/model.h"
#include "fes/model_json.h"
#include "fes/train.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Longest CSV line accepted [bytes]. */
#define FES_CSV_MAX_LINE (1u << 20)
/** Most columns a CSV may have. */
#define FES_CSV_MAX_COLS 256u

/* ---- CSV tables ---- */

/**
 * fes_table - a numeric CSV table stored by column. Read-only for users;
 * free with fes_table_free.
 */
typedef struct fes_table {
    size_t nrows, ncols;
    char **names;    /* ncols column names (header), or "1", "2", ... */
    double **cols;   /* ncols arrays of nrows values */
    size_t *lines;   /* nrows source line numbers (1-based), for messages */
    int has_header;  /* 1 if the first non-comment line was a header */
    size_t header_line; /* its source line (1-based), for messages; 0 if none */
    char delim;      /* the separator detected: ',', ';' or '\t' */
} fes_table;

/** Header handling for fes_csv_read. */
typedef enum fes_csv_header {
    FES_CSV_HEADER_REQUIRED = 0, /* first line must be a header */
    FES_CSV_HEADER_AUTO = 1      /* a header if any field of line 1 is not a number */
} fes_csv_header;

/**
 * fes_csv_read - read a numeric CSV file (path "-" reads stdin).
 *
 * Accepts comma, semicolon or tab separators (detected on the first line),
 * CRLF or LF line ends, a UTF-8 byte-order mark, lines starting with '#'
 * (comments, skipped anywhere), blank lines, spaces around fields and
 * double quotes around header names. With ';' or tab separators a decimal
 * comma ("1,5") is read as 1.5. Every data field must be a finite number:
 * text, an empty field, NaN, Inf, a row with too few or too many fields, a
 * NUL byte or a line over FES_CSV_MAX_LINE bytes is an error naming the
 * line and the value. A file with no data row is an error.
 * On success *out owns a new table (free with fes_table_free).
 * Returns FES_OK, FES_EIO (cannot open/read; errno text in err), FES_EPARSE
 * or FES_ENOMEM.
 */
FES_API int fes_csv_read(const char *path, fes_csv_header header, fes_table **out,
                         fes_error *err);

/** fes_csv_parse - as fes_csv_read on an in-memory text of len bytes;
 *  `name` is used in messages. */
FES_API int fes_csv_parse(const char *text, size_t len, const char *name, fes_csv_header header,
                          fes_table **out, fes_error *err);

/** fes_table_free - release a table. NULL is a no-op. */
FES_API void fes_table_free(fes_table *t);

/** fes_table_column - index of the column named `name` (exact match after
 *  trimming), or -1. */
FES_API int fes_table_column(const fes_table *t, const char *name);

/* ---- force recordings ---- */

/** fes_series - a recording: time [ms] and force [N], n samples. */
typedef struct fes_series {
    size_t n;
    double *t_ms;    /* [ms] strictly increasing */
    double *force_n; /* [N] */
    char *name;      /* the file it came from */
} fes_series;

/** Options for fes_series_read (fes_series_options_init sets the defaults). */
typedef struct fes_series_options {
    const char *time_col;  /* default "t_ms" */
    const char *force_col; /* default "force_n" */
    double time_scale;     /* ms per time unit: 1 (ms, default) or 1000 (s) */
    /* How the caller lets a user choose another time (force) column, added
     * to the message for a missing column ("; choose one with HINT");
     * default NULL: no hint. */
    const char *time_col_hint, *force_col_hint;
} fes_series_options;

/** fes_baseline - what is subtracted from a recording's force before a fit
 *  or a validation, so that the model (at rest: 0 N) can follow it. */
typedef enum fes_baseline {
    FES_BASELINE_NONE = 0, /* the data as recorded */
    FES_BASELINE_PRE = 1,  /* the mean force before the first pulse */
    FES_BASELINE_VALUE = 2, /* a given constant [N] */
    FES_BASELINE_FIT = 3   /* identification only: a constant offset fitted with the model */
} fes_baseline;

/**
 * fes_series_mean_before - the mean force [N] of the samples of s before
 * t_ms [ms] (the pre-stimulus baseline). FES_EINVAL (err names the series,
 * the time and the first sample's) if no sample is that early.
 */
FES_API int fes_series_mean_before(const fes_series *s, double t_ms, double *mean_n,
                                   fes_error *err);

/** How far before a recording's first sample its train may start [ms]: a
 *  train whose last pulse is earlier than that does not belong to it. */
#define FES_RECORD_LEAD_MAX_MS 1e4

/** fes_series_options_init - defaults: columns t_ms and force_n, time in ms,
 *  no hints. */
FES_API void fes_series_options_init(fes_series_options *o);

/**
 * fes_series_read - read a force recording from a CSV with a header. The
 * time column must be strictly increasing (a duplicate or decreasing time
 * is an error naming the line); at least 2 samples. The time axis may start
 * anywhere and need not be uniform. On success *out is a new series (free
 * with fes_series_free).
 */
FES_API int fes_series_read(const char *path, const fes_series_options *o, fes_series **out,
                            fes_error *err);

/** fes_series_free - release a series. NULL is a no-op. */
FES_API void fes_series_free(fes_series *s);

/* ---- pulse files ---- */

/**
 * fes_pulses_read - load a pulse file into tr (empty) at absolute times:
 * CSV `t_ms[,alpha]` or `t_ms,current_ma`, header optional (without one the
 * columns are t_ms and alpha). Times must increase strictly; alpha and
 * current must be finite and >= 0; giving both alpha and current_ma is an
 * error. Matches fes_train_loader_fn (ctx unused).
 */
FES_API int fes_pulses_read(const char *path, fes_train *tr, void *ctx, fes_error *err);

/**
 * fes_train_from_spec - parse a SPEC into tr, loading `file:` segments with
 * fes_pulses_read; err->source becomes `what` (where the caller got the
 * SPEC) for spec errors and the file name for file errors.
 */
FES_API int fes_train_from_spec(fes_train *tr, const char *spec, const char *what,
                                fes_error *err);

/* ---- reference force files ---- */

struct fes_ref;

/**
 * fes_ref_read - load a reference file into ref (empty): CSV `t_ms,ref_n`
 * (header optional; without one the two columns are t_ms and ref_n), times
 * non-decreasing (two equal times make a step, the second row holding from
 * that instant), values finite and >= 0; the first value holds from 0.
 * Errors name the file and line. Matches fes_ref_loader_fn (ctx unused).
 */
FES_API int fes_ref_read(const char *path, struct fes_ref *ref, void *ctx, fes_error *err);

/**
 * fes_ref_from_spec - parse a REF into ref, loading `file:` with
 * fes_ref_read; err->source becomes `what` (where the caller got the REF)
 * for REF errors and the file name for file errors.
 */
FES_API int fes_ref_from_spec(struct fes_ref *ref, const char *spec, const char *what,
                              fes_error *err);

/* ---- output files that appear only when complete ---- */

/**
 * fes_ofile - an output being written. For a path other than "-" the data
 * go to a temporary file in the same directory, renamed over the path by
 * fes_ofile_commit; fes_ofile_abort (or a failed commit) removes it, so a
 * rejected or failed run never leaves a partial or truncated file. A path
 * that exists and is not a regular file (/dev/null, a FIFO) is written in
 * place: renaming over it would replace the device.
 */
typedef struct fes_ofile {
    FILE *fp;
    char path[4096];
    char tmp[4200];
    int is_stdout;
} fes_ofile;

/** fes_ofile_open - start writing `path` ("-" for stdout). FES_EIO with err
 *  set if the directory is not writable. */
FES_API int fes_ofile_open(fes_ofile *o, const char *path, fes_error *err);

/** fes_ofile_commit - flush, close and rename into place. FES_EIO if any
 *  write failed (the temporary file is then removed). */
FES_API int fes_ofile_commit(fes_ofile *o, fes_error *err);

/** fes_ofile_commit_all - commit the n outputs of files (NULL entries and
 *  outputs never opened are skipped) together: all are flushed and closed
 *  first, and only when every one succeeded are they renamed into place;
 *  otherwise none appears (each is discarded) and err names the first that
 *  failed. What a command with several outputs calls, so that a write error
 *  on one (-o A --json /dev/full) leaves no other. */
FES_API int fes_ofile_commit_all(fes_ofile *const *files, size_t n, fes_error *err);

/** fes_ofile_abort - discard what was written. Safe on an unopened or
 *  committed fes_ofile. */
FES_API void fes_ofile_abort(fes_ofile *o);

#ifdef __cplusplus
}
#endif

#endif /* FES_IO_H */
