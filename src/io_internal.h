/*
 * io_internal.h - what the file readers and writers share: whole-file
 * reading, the note of a failed jansson allocation, the message for a
 * missing column and the naming of a grammar error's source (see
 * fes/io.h for the public side).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_IO_INTERNAL_H
#define FES_IO_INTERNAL_H

#include <stdio.h>

#include "fes/io.h"

/* Largest input file read into memory [bytes]. */
#define MAX_FILE_BYTES ((size_t)1 << 30)

/* The 1-based line of the first NUL byte of text, or 0 if there is none:
 * neither a CSV nor a JSON text holds one, so it marks a binary file. */
size_t fes_nul_line(const char *text, size_t len);

/* The whole of PATH ("-": stdin) in a new NUL-terminated buffer (free with
 * fes_free); a directory, a NUL byte or more than MAX_FILE_BYTES is an
 * error. */
int fes_read_all(const char *path, char **buf_out, size_t *len_out, fes_error *err);

/* jansson reports some of its allocation failures as syntax errors (a key
 * that cannot be copied gives "string or '}' expected"), so the allocator
 * notes a failure, per thread, and a load that fails after one reports
 * FES_ENOMEM. Reset before each load or dump; nothing else reads it. */
extern _Thread_local int fes_json_alloc_failed;

/* The error for a column COL that table T (read from PATH) lacks; HINT,
 * if not NULL, says how to choose another ("; choose one with HINT"). */
int fes_table_missing_column(const fes_table *t, const char *path, const char *col,
                             const char *hint, fes_error *err);

/* A grammar error names the source it came from (a file error already
 * names its file). Returns rc. */
static inline int fes_error_name_source(int rc, const char *what, fes_error *err)
{
    if (rc < 0 && err && err->source[0] == '\0')
        snprintf(err->source, sizeof err->source, "%s", what);
    return rc;
}

#endif /* FES_IO_INTERNAL_H */
