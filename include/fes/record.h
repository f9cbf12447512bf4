/*
 * fes/record.h - the identification trains of a lab session (`fes
 * record`): what each pulse asks of the stimulator, the whole plan checked
 * against the device before the first pulse, and where each recording's
 * pulses fall on its own clock. Pure: no I/O.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_RECORD_H
#define FES_RECORD_H

#include <stddef.h>

#include "fes/base.h"
#include "fes/stim.h"
#include "fes/train.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Most trains of one session: the manifest's two lists together. */
#define FES_RECORD_MAX_TRAINS 32

/** fes_record_opts - a session's settings (fes_record_opts_default). */
typedef struct fes_record_opts {
    double i_ident_ma;     /* [mA] the current of alpha = 1 (default 50) */
    double pulse_width_us; /* [us] a pulse's width when its train gives none (default 500) */
    double pre_ms;         /* [ms] recorded before the first pulse (default 500) */
    double post_ms;        /* [ms] recorded after the train's end (default 1000) */
    double rest_ms;        /* [ms] between one recording's end and the next one's start
                              (default 2000) */
} fes_record_opts;

/** fes_record_opts_default - the defaults above. */
FES_API void fes_record_opts_default(fes_record_opts *o);

/**
 * fes_record_opts_check - every field finite and >= 0, i_ident_ma and
 * pulse_width_us > 0. FES_OK, or FES_EINVAL with err naming the field.
 */
FES_API int fes_record_opts_check(const fes_record_opts *o, fes_error *err);

/**
 * fes_record_ask - what pulse i of tr asks for: *current_ma [mA] its
 * train's current_ma when given (a `file:` train's column as it stands),
 * else alpha x i_ident_ma; *width_us [us] its width, else pulse_width_us.
 */
FES_API void fes_record_ask(const fes_train *tr, size_t i, const fes_record_opts *o,
                            double *current_ma, double *width_us);

/**
 * fes_record_check - every pulse of the n trains through fes_stim_check
 * on proto under lim (current, width, charge, the least interval on one
 * channel), before anything is stimulated. FES_OK, or FES_ERANGE /
 * FES_EINVAL with err naming the train (1-based), the pulse and its time.
 */
FES_API int fes_record_check(const fes_train *const *trains, size_t n, const fes_record_opts *o,
                             const fes_stim_limits *lim, fes_stim_proto proto, unsigned channel,
                             fes_error *err);

/** fes_record_length_ms - a recording of tr: pre + its end + post [ms]. */
FES_API double fes_record_length_ms(const fes_train *tr, const fes_record_opts *o);

/**
 * fes_record_split - the first fit recordings identify, the rest validate:
 * fit 0 means the default (all but the last; all of one). FES_OK with
 * *n_ident set, or FES_EINVAL when fit > n.
 */
FES_API int fes_record_split(size_t n, size_t fit, size_t *n_ident, fes_error *err);

/**
 * fes_record_alpha_of_currents - a recording's pulse currents read back
 * for a model without a recruitment curve: each pulse with a current
 * gets alpha = current_ma / i_ident_ma (> 0, finite) and no current, so
 * the pulses play as they were played. Pulses without a current keep their
 * alpha.
 */
FES_API void fes_record_alpha_of_currents(fes_train *tr, double i_ident_ma);

#ifdef __cplusplus
}
#endif

#endif /* FES_RECORD_H */
