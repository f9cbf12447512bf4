/*
 * fes/manifest.h - the manifest of a data folder (DIR/manifest.json): the
 * recordings a study is fitted and validated on, with their trains, and
 * what a closed loop on that subject uses (its references, pulse period
 * and currents). `fes paper --data DIR` reads it; docs/paper.md is the
 * schema for users.
 *
 * The schema lives here alone: every key, type and range, the recordings
 * read and checked against their trains, every path confined to the folder.
 * A problem is reported in an fes_error naming the manifest and the field
 * ("DIR/manifest.json: refs[1] is not a string"); a problem in a recording
 * or a pulse file names that file and its line.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_MANIFEST_H
#define FES_MANIFEST_H

#include <stddef.h>

#include "fes/base.h"
#include "fes/control.h"
#include "fes/io.h"
#include "fes/proto.h"
#include "fes/train.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Most recordings of each list (identification, validation). */
#define FES_MANIFEST_MAX_RECORDS 16
/** References of "refs": at least 2 (the tuning's, then the staircase). */
#define FES_MANIFEST_MAX_REFS 7
/** Longest REF string of "refs" [bytes]. */
#define FES_MANIFEST_REF_MAX_LEN 159
/** Longest reference of "refs" [ms]: the tuning simulates each some
 *  thousand times (a minute of closed loop a thousand times is minutes). */
#define FES_MANIFEST_REF_MAX_MS 60000.0
/** Largest force of a reference, and the largest noise sd [N]. */
#define FES_MANIFEST_FORCE_MAX_N 1e6
/** The pulse period of a closed loop [ms]: from the loop's 1 ms grid to
 *  one pulse a second (and never longer than the shortest reference). */
#define FES_MANIFEST_PERIOD_MIN_MS 1.0
#define FES_MANIFEST_PERIOD_MAX_MS 1000.0
/** Largest current of "i_ident_ma" and "i_max_ma" [mA]: the line
 *  protocol's (FES_PROTO_CURRENT_MAX_MA). */
#define FES_MANIFEST_CURRENT_MAX_MA FES_PROTO_CURRENT_MAX_MA
/** The defaults of "period_ms", "i_ident_ma", "i_max_ma": the paper's
 *  CFT20, 50 mA and the default limit of 130 mA. */
#define FES_MANIFEST_PERIOD_DEFAULT_MS 20.0
#define FES_MANIFEST_I_IDENT_DEFAULT_MA FES_CONTROL_I_IDENT_DEFAULT_MA
#define FES_MANIFEST_I_MAX_DEFAULT_MA FES_CONTROL_I_MAX_DEFAULT_MA

/** One recording: its data and its train. Read-only for users. */
typedef struct fes_manifest_record {
    char *label;        /* "label", or the data path if none */
    char *data;         /* the path as the manifest gives it */
    char *path;         /* DIR/data: what was read (messages name it) */
    char *train_spec;   /* its SPEC ("file:" paths relative to DIR) */
    fes_series *series; /* the recording */
    fes_train *train;   /* its train, on the recording's clock */
} fes_manifest_record;

/** A manifest as read and checked. Read-only for users; fes_manifest_free. */
typedef struct fes_manifest {
    char *dir;                /* the folder as given */
    char *path;               /* DIR/manifest.json */
    char *description;        /* NULL if none */
    int has_noise;
    double noise_sd_n;        /* [N] the recordings' noise, if given */
    int has_truth;            /* a "truth" block: a known subject */
    size_t n_truth;
    char truth_key[FES_P_COUNT][16];    /* base parameter names, in the file's order */
    double truth_value[FES_P_COUNT];
    int truth_is_int[FES_P_COUNT];      /* written as an integer */
    int has_period, has_i_ident, has_i_max; /* given (else the defaults) */
    double period_ms;         /* [ms] */
    double i_ident_ma;        /* [mA] the current alpha = 1 stands for */
    double i_max_ma;          /* [mA] the current limit, >= i_ident_ma */
    size_t n_refs;            /* 0 (none given) or 2..FES_MANIFEST_MAX_REFS */
    char *refs[FES_MANIFEST_MAX_REFS];  /* REF strings */
    double ref_max_n[FES_MANIFEST_MAX_REFS]; /* [N] each one's largest force, > 0 */
    double ref_ms[FES_MANIFEST_MAX_REFS];    /* [ms] each one's duration */
    size_t n_ident, n_val;    /* n_ident >= 1 */
    fes_manifest_record ident[FES_MANIFEST_MAX_RECORDS], val[FES_MANIFEST_MAX_RECORDS];
} fes_manifest;

/**
 * fes_manifest_read - read DIR/manifest.json and everything it names.
 *
 * Checks every key (an unknown one is an error), type and range above,
 * reads each recording (fes_series_read, with the entry's time_col,
 * force_col and time_unit) and parses its train (pulse files of `file:`
 * segments relative to DIR; a pulse file's current_ma reads as alpha =
 * current / i_ident_ma, for the models without recruitment it is fitted to), and checks that they share one clock. Every
 * data and pulse-file path must resolve (symbolic links followed) inside
 * DIR, to a regular file: an absolute path, `..` or a link that leads out
 * is refused before the file is opened, so no message quotes a foreign
 * file.
 *
 * On success *out is the manifest (free with fes_manifest_free). On
 * failure *out is NULL and err says why: FES_EINVAL or FES_EPARSE for a
 * bad manifest (source: the manifest, the message naming the field), the
 * reader's status and message for a bad recording or pulse file, FES_EIO
 * when DIR or the manifest cannot be read, FES_ENOMEM.
 */
FES_API fes_status fes_manifest_read(const char *dir, fes_manifest **out, fes_error *err);

/** fes_manifest_free - free a manifest and its recordings; NULL is a no-op. */
FES_API void fes_manifest_free(fes_manifest *m);

#ifdef __cplusplus
}
#endif

#endif
