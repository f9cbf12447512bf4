/*
 * fes/json.h - JSON documents in and out: loading a file or a text (errors
 * name the file and line) and dumping at 17 significant digits, to a stream
 * or atomically to a file. The documents are jansson values; this header
 * declares the type so that users need not include jansson's header unless
 * they build or read documents themselves.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_JSON_H
#define FES_JSON_H

#include <stdio.h>

#include "fes/base.h"

#ifdef __cplusplus
extern "C" {
#endif

/* jansson's value type: struct json_t is <jansson.h>'s json_t, declared
 * here without the typedef so that both headers may be included in any
 * order under any C standard. */
struct json_t;

/**
 * fes_io_init - route jansson's allocations through the library's
 * allocator. Call once at start-up, before creating any JSON value; the io
 * functions call it too. Idempotent.
 */
FES_API void fes_io_init(void);

/** fes_json_load_file - load a JSON file (path "-" reads stdin) as a new
 *  value *out (free with json_decref); parse errors name the file, line
 *  and column. Duplicate keys and NUL bytes are errors. */
FES_API int fes_json_load_file(const char *path, struct json_t **out, fes_error *err);

/** fes_json_parse - as fes_json_load_file on a NUL-terminated text; `name`
 *  is used in messages. */
FES_API int fes_json_parse(const char *text, const char *name, struct json_t **out,
                           fes_error *err);

/** fes_json_read_file - fes_json_load_file with the value returned as
 *  void * (kept for existing callers). */
FES_API int fes_json_read_file(const char *path, void **out, fes_error *err);

/**
 * fes_json_write_file - dump a value to path atomically (see fes_ofile in
 * fes/io.h), indented, with reals at 17 significant digits.
 */
FES_API int fes_json_write_file(const struct json_t *json, const char *path,
                                fes_error *err);

/**
 * fes_json_write - write a value to the open stream f as
 * fes_json_write_file formats it, with a final newline. FES_ENOMEM (err
 * set, nothing written) if the text could not be built.
 */
FES_API int fes_json_write(const struct json_t *json, FILE *f, fes_error *err);

#ifdef __cplusplus
}
#endif

#endif /* FES_JSON_H */
