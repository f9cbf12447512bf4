/*
 * fes/options.h - the one option layer of every front end: the closed
 * loop's options (fes control, fes tune, fes run, Python's control and
 * tune), the fit's free set, fixes, bounds and method variant (fes
 * identify, Python's identify), each checked, defaulted and named here,
 * once. A front end converts its text or objects to typed values, calls
 * these functions and prints their message as it stands: the message
 * names the value, and every option it names goes through the front end's
 * namer (the command's `--i-max`, Python's `i_max=`), so both front ends
 * accept and refuse the same values with the same words.
 *
 * Keys: the options' names in snake case, as Python's keywords spell
 * them: period, i_ident, i_max, alpha_max, alpha_min, kb, rate_max,
 * soft_start, delay, noise, dt, actuate, current, width_min, width_max,
 * pulse_width, controller, horizon, w_rate, w_effort; free, fix, bounds,
 * pso, space, refine.
 *
 * Units: ms, mA, us, N, uC. Limits: fes/limits.h.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_OPTIONS_H
#define FES_OPTIONS_H

#include <stddef.h>
#include <stdint.h>

#include "fes/base.h"
#include "fes/control.h"
#include "fes/identify.h"
#include "fes/io.h"
#include "fes/limits.h"
#include "fes/model.h"
#include "fes/pso.h"
#include "fes/train.h"

#ifdef __cplusplus
extern "C" {
#endif

/**
 * fes_option_namer - how a front end spells option `key` in a message
 * (e.g. "i_max" -> "--i-max"). NULL namer: the key itself. The returned
 * string must live until the message is written (a static table).
 */
typedef const char *(*fes_option_namer)(const char *key);

/** fes_option_cli_name - the command's spelling: "--" and the key with
 *  '_' as '-' ("i_max" -> "--i-max"), from a static table; unknown keys
 *  come back as they are. */
FES_API const char *fes_option_cli_name(const char *key);

/* ====================================================================== */
/* The closed loop                                                        */
/* ====================================================================== */

/**
 * fes_loop_spec - what a front end was given for a closed loop, before the
 * defaults that depend on other values (alpha_max, current) are taken.
 * Fill with fes_loop_spec_init, set what the user gave, then call
 * fes_loop_options.
 */
typedef struct fes_loop_spec {
    double period_ms;        /* [ms] required: NaN until given; 0 < T <= 1e6 */
    double i_ident_ma;       /* [mA] alpha = 1; default 50 */
    double i_max_ma;         /* [mA] no current in use above it; default 130 */
    double alpha_max;        /* NaN (default): i_max / i_ident (lambda(i_max)
                                with a recruitment curve; by width the width
                                fraction of width_max) */
    double alpha_min;        /* >= 0, default 0 */
    double kb;               /* back-calculation gain in (0, 1], default 1 */
    int anti_windup;         /* fes_pid_anti_windup, or -1 for the default */
    int derivative;          /* fes_pid_derivative, or -1 for the default */
    int integral;            /* fes_pid_integral, or -1 for the default */
    double rate_max;         /* >= 0, 0 (default) for none */
    size_t soft_start;       /* [pulses] */
    size_t delay;            /* [pulses] */
    double noise_sd_n;       /* [N] >= 0 */
    uint64_t noise_seed;     /* default 1 */
    double dt_ms;            /* [ms] largest model step, 0 (default): automatic */
    fes_actuate actuate;     /* current (default) or width */
    double current_ma;       /* [mA] by width: NaN (default) for i_ident */
    double width_min_us;     /* [us] by width, default 20 */
    double width_max_us;     /* [us] by width, default 500; >= width_min */
    double pulse_width_us;   /* [us] by current, every pulse's width, default 500 */
    fes_control_law_kind controller; /* pid (default) or nmpc */
    size_t horizon;          /* [pulses] the NMPC's, 1..200, default 10 */
    double w_rate, w_effort; /* [N^2] the NMPC's weights, >= 0 */
} fes_loop_spec;

/** fes_loop_spec_init - nothing given: the defaults above. */
FES_API void fes_loop_spec_init(fes_loop_spec *s);

/**
 * fes_loop_options - check spec s against muscle model p and build the
 * session's options o (fes_control_options_init then every field of s;
 * gains left at Table 1). FES_OK, or FES_EINVAL with err->msg naming the
 * value and, through namer, the option (err->source is the key of the
 * value at fault, for a front end that wants it). Refused: a missing or
 * non-finite period, one above FES_LIMIT_PERIOD_MAX_MS; currents that are
 * not finite and > 0; by width a model without a width block, widths that
 * are negative, non-finite or inverted (min = max is one width), a current
 * in use (given, or defaulted to i_ident) above i_max or whose charge at
 * width_max is above FES_LIMIT_CHARGE_MAX_UC; an alpha_max (given or
 * derived, the message says which) not above alpha_min; the variants'
 * ranges; the NMPC's horizon and weights.
 */
FES_API int fes_loop_options(const fes_loop_spec *s, const fes_params *p, fes_option_namer namer,
                             fes_control_options *o, fes_error *err);

/* ====================================================================== */
/* The fit                                                                */
/* ====================================================================== */

/**
 * fes_option_number - option `key`'s text as a finite number (the
 * command's grammar: digits, '.', 'e', signs; no spaces, hex, inf or
 * nan). Refused: "KEY: 'TEXT' is not a number" or "... is out of range".
 */
FES_API int fes_option_number(const char *key, const char *text, fes_option_namer namer,
                              double *out, fes_error *err);

/**
 * fes_fit_spec - the fit's free set, held values and bounds as a front end
 * gives them. Fill with fes_fit_spec_init (nothing fixed or free, default
 * bounds), then fes_fit_spec_fix / fes_fit_spec_free_* / fes_fit_spec_bound
 * or their string forms, then fes_fit_spec_apply. Every message names the
 * option through the namer (keys fix, free, bounds, baseline, model).
 */
typedef struct fes_fit_spec {
    fes_params base;              /* the model, with the fixed values set in it */
    int fixed[FES_IP_COUNT];      /* 1 where fix gave the value */
    int which[FES_IP_COUNT];      /* the free quantities, in order */
    size_t n_free;
    int has_bounds[FES_IP_COUNT]; /* 1 where bounds gave lb/ub */
    double lb[FES_IP_COUNT], ub[FES_IP_COUNT];
    fes_option_namer namer;       /* the front end's spelling of the keys */
} fes_fit_spec;

/** fes_fit_spec_init - base model p (copied), nothing fixed or free yet. */
FES_API void fes_fit_spec_init(fes_fit_spec *s, const fes_params *p, fes_option_namer namer);

/**
 * fes_fit_spec_fix - hold quantity `name` at v. Refused: an unknown name,
 * one given twice, a non-finite v, a quantity of a block the model lacks,
 * the offset (a known offset is a baseline). The value's own range is
 * checked by fes_fit_spec_apply (fes_ident_set_model).
 */
FES_API int fes_fit_spec_fix(fes_fit_spec *s, const char *name, double v, fes_error *err);

/**
 * fes_fit_spec_free_count - free the first k (4, 5 or 6) of
 * fes_iparam_free_order that are not fixed. Anything else is refused.
 */
FES_API int fes_fit_spec_free_count(fes_fit_spec *s, long k, fes_error *err);

/**
 * fes_fit_spec_free_name - free quantity `name` (after those already
 * free). Refused: unknown, fixed, given twice.
 */
FES_API int fes_fit_spec_free_name(fes_fit_spec *s, const char *name, fes_error *err);

/**
 * fes_fit_spec_bound - search quantity `name` in [lo, hi]. Refused here:
 * unknown, given twice; by fes_fit_spec_apply: what fes_ident_set_bounds
 * refuses (not free, lo >= hi, outside the quantity's domain).
 */
FES_API int fes_fit_spec_bound(fes_fit_spec *s, const char *name, double lo, double hi,
                               fes_error *err);

/**
 * String forms, the command's grammar: fix "NAME=V,NAME=V", free "4", "5",
 * "6" or "NAME,NAME", bounds "NAME=LO:HI,...": at most
 * FES_LIMIT_LIST_TEXT_MAX bytes and FES_LIMIT_LIST_ITEMS_MAX items, no
 * empty item; numbers as fes_option_number reads them.
 */
FES_API int fes_fit_spec_parse_fix(fes_fit_spec *s, const char *text, fes_error *err);
FES_API int fes_fit_spec_parse_free(fes_fit_spec *s, const char *text, fes_error *err);
FES_API int fes_fit_spec_parse_bounds(fes_fit_spec *s, const char *text, fes_error *err);

/**
 * fes_fit_spec_apply - set the model, the free set (the offset added when
 * fit_offset), R0's tie (unless R0 is fixed) and the bounds on id.
 * Refused: no free parameter left, and whatever fes_ident_set_* refuses.
 */
FES_API int fes_fit_spec_apply(const fes_fit_spec *s, int fit_offset, fes_ident *id,
                               fes_error *err);

/**
 * fes_fit_options_set_variant - the PSO variant v and the defaults it
 * brings (FES_PSO_PAPER: the paper's linear search space). The one place
 * of the `pso=paper` defaults of a fit; an explicit space set afterwards
 * wins.
 */
FES_API void fes_fit_options_set_variant(fes_fit_options *o, fes_pso_variant v);

/**
 * fes_record_prepare - the rules of a recording and its pulse train, for
 * every front end: the two must overlap on one clock (the first pulse not
 * after the last sample, the last pulse not more than
 * FES_RECORD_LEAD_MAX_MS before the first sample), and the baseline is
 * subtracted from s's force: `value` [N] for FES_BASELINE_VALUE, the mean
 * before the first pulse (fes_series_mean_before) for FES_BASELINE_PRE,
 * nothing for NONE and FIT. The baseline taken goes to *baseline_n (may be
 * NULL). FES_EINVAL (err names the recording, its times and the train's)
 * on a train without pulses, no overlap, or no sample before the first
 * pulse for PRE (naming the option `baseline` through namer); s is then
 * unchanged.
 */
FES_API int fes_record_prepare(fes_series *s, const fes_train *tr, fes_baseline mode,
                               double value, fes_option_namer namer, double *baseline_n,
                               fes_error *err);

#ifdef __cplusplus
}
#endif

#endif
