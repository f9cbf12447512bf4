/*
 * fes/train.h - a stimulation pulse train: pulse times [ms], a per-pulse
 * amplitude scale alpha_i (Eq. 11) and optionally a per-pulse current [mA]
 * for models with a recruitment curve; builders for constant-frequency
 * (CFT), variable-frequency (VFT) and doublet-frequency (DFT) trains and
 * rests; the SPEC grammar of docs/fes.1 (text only: `file:` segments are
 * loaded by a callback the caller supplies, normally fes_io's).
 *
 * Segments run one after another: each builder appends pulses at offsets
 * from the current end of the train, then moves the end by the segment's
 * duration. Offsets of a segment are computed as k*N (not accumulated), and
 * a pulse is kept only if its offset is < D.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_TRAIN_H
#define FES_TRAIN_H

#include "fes/limits.h"
#include <math.h>
#include <stddef.h>

#include "fes/base.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Longest train accepted [ms] (about 28 hours). */
#define FES_TRAIN_MAX_MS FES_LIMIT_TIME_MAX_MS
/** Most pulses a train may hold (28 hours at 100 Hz). */
#define FES_TRAIN_MAX_PULSES FES_LIMIT_PULSES_MAX
/** Interval of Ding's doublets [ms]. */
#define FES_DOUBLET_MS 5.0

/**
 * fes_train - pulses in strictly increasing time order.
 * Fields are read-only outside fes_train_* (use the builders).
 */
typedef struct fes_train {
    size_t n;           /* number of pulses */
    size_t cap;         /* allocated capacity */
    double *t_ms;       /* [ms] pulse times, strictly increasing */
    double *alpha;      /* [-] amplitude scale of each pulse (>= 0) */
    double *current_ma; /* [mA] current of each pulse, NaN when not given;
                           NULL until some pulse has one */
    double *width_us;   /* [us] phase width of each pulse, NaN when not
                           given; NULL until some pulse has one */
    double end_ms;      /* [ms] end of the last segment (>= last pulse) */
} fes_train;

/* ---- Life cycle ---- */

/** fes_train_alloc - an empty train ending at 0 ms; NULL if out of memory. */
FES_API fes_train *fes_train_alloc(void);

/** fes_train_free - release a train. NULL is a no-op. */
FES_API void fes_train_free(fes_train *tr);

/** fes_train_clear - remove every pulse and set the end to 0 ms. */
FES_API void fes_train_clear(fes_train *tr);

/* ---- Builders (each returns FES_OK, FES_EINVAL with err set, or FES_ENOMEM) ---- */

/** fes_train_add_pulse - append one pulse at absolute t_ms with scale alpha
 *  and current_ma (NaN for none). t_ms must exceed the last pulse's time;
 *  the end moves to t_ms if it was earlier. */
FES_API int fes_train_add_pulse(fes_train *tr, double t_ms, double alpha, double current_ma,
                                fes_error *err);

/** fes_train_add_pulse_w - fes_train_add_pulse with a phase width
 *  width_us [us] (NaN for none; else finite and >= 0). */
FES_API int fes_train_add_pulse_w(fes_train *tr, double t_ms, double alpha, double current_ma,
                                  double width_us, fes_error *err);

/** fes_train_set_width - give pulses from index `from` to the last the
 *  width width_us [us] (finite, >= 0). */
FES_API int fes_train_set_width(fes_train *tr, size_t from, double width_us, fes_error *err);

/** fes_train_pulse_width - [us] the width of pulse i, NaN if none given. */
static inline double fes_train_pulse_width(const fes_train *tr, size_t i)
{
    return tr->width_us ? tr->width_us[i] : (double)NAN;
}

/** fes_train_add_cft - CFT: pulses at end + k*period_ms for k*period < dur. */
FES_API int fes_train_add_cft(fes_train *tr, double period_ms, double dur_ms, fes_error *err);

/** fes_train_add_vft - VFT: a doublet (0 and 5 ms) then every period_ms
 *  from 5 ms on, offsets < dur_ms. */
FES_API int fes_train_add_vft(fes_train *tr, double period_ms, double dur_ms, fes_error *err);

/** fes_train_add_dft - DFT: a doublet (two pulses 5 ms apart) every
 *  period_ms (> 5 ms), offsets < dur_ms. */
FES_API int fes_train_add_dft(fes_train *tr, double period_ms, double dur_ms, fes_error *err);

/** fes_train_add_rest - no pulse for dur_ms (> 0). */
FES_API int fes_train_add_rest(fes_train *tr, double dur_ms, fes_error *err);

/** fes_train_append - append the pulses of src, at their own absolute
 *  times (never shifted), to tr; the end becomes max(end, src's end). Every
 *  pulse of src must come after tr's last pulse and not before tr's end. */
FES_API int fes_train_append(fes_train *tr, const fes_train *src, fes_error *err);

/* ---- SPEC ---- */

/**
 * fes_train_loader_fn - loads the pulses of a `file:PATH` segment into dst
 * (an empty train), at their absolute times. Returns FES_OK or a negative
 * code with err set (naming the file, line and value).
 */
typedef int (*fes_train_loader_fn)(const char *path, fes_train *dst, void *ctx, fes_error *err);

/**
 * fes_train_parse - append the segments of a SPEC to tr:
 *   cftN:D   a pulse every N ms, offsets k*N < D
 *   vftN:D   Ding's VFT: doublet then every N ms
 *   dftN:D   Ding's DFT: a doublet every N ms
 *   rest:D   no pulse for D ms
 *   file:P   pulses from P via load (absolute times)
 * joined by commas (no empty segment). A cft, vft or dft segment may end in
 * a width suffix `:wUS` giving each of its pulses the phase width US [us]
 * (finite, >= 0), e.g. cft30:1000:w300. N and D are finite and > 0; the
 * train may not exceed FES_TRAIN_MAX_MS nor FES_TRAIN_MAX_PULSES. On error
 * returns FES_EPARSE or FES_EINVAL with err naming the segment and its
 * position (err->source is left to the caller); tr is then cleared.
 * load may be NULL, in which case `file:` is an error.
 */
FES_API int fes_train_parse(fes_train *tr, const char *spec, fes_train_loader_fn load,
                            void *ctx, fes_error *err);

/** fes_train_set_end - move the end of the train to end_ms (>= the last
 *  pulse time and <= FES_TRAIN_MAX_MS). */
FES_API int fes_train_set_end(fes_train *tr, double end_ms, fes_error *err);

/* ---- Lazy trains ---- */

/**
 * fes_train_part - a run of consecutive pulses of a fes_train_lazy: either
 * a periodic segment, generated on demand (pulses at t0 + off_k with off_k
 * = first + k period below lim, each with a partner doublet ms later when
 * doublet > 0 and its offset is also below lim, and, with lead, one at t0
 * first), or pulses i0 .. i0 + n - 1 of the lazy train's explicit pulses.
 * Read-only outside fes_train_lazy_*.
 */
typedef struct fes_train_part {
    int periodic;        /* 1: generated; 0: explicit pulses */
    int lead;            /* periodic: a pulse at t0 before the series */
    double t0_ms;        /* [ms] start of the segment */
    double first_ms;     /* [ms] offset of the series' first pulse */
    double period_ms;    /* [ms] */
    double lim_ms;       /* [ms] offsets are kept below this */
    double doublet_ms;   /* [ms] partner delay, 0 for none */
    double width_us;     /* [us] width of every pulse, NaN for none */
    double last_ms;      /* [ms] time of the part's last pulse */
    size_t i0;           /* explicit: index of the first pulse */
    size_t n;            /* pulses in the part */
} fes_train_part;

/**
 * fes_train_lazy - a train held as its segments: the pulses of periodic
 * segments (cft, vft, dft) are generated when played, so a long train
 * costs no memory per pulse; pulse files are held as explicit pulses.
 * It plays exactly the pulses (times, scales, widths) that fes_train_parse
 * builds from the same SPEC. Fields are read-only.
 */
typedef struct fes_train_lazy {
    fes_train *pulses;     /* explicit pulses; its end_ms is the train's end */
    fes_train_part *part;  /* the parts, in time order */
    size_t nparts, cap;
    size_t n;              /* pulses in all */
    double last_ms;        /* [ms] last pulse's time (-inf with no pulse) */
} fes_train_lazy;

/** fes_train_lazy_alloc - an empty lazy train; NULL if out of memory. */
FES_API fes_train_lazy *fes_train_lazy_alloc(void);

/** fes_train_lazy_free - release a lazy train. NULL is a no-op. */
FES_API void fes_train_lazy_free(fes_train_lazy *lz);

/**
 * fes_train_lazy_parse - fes_train_parse into a lazy train (which must be
 * empty): the same SPEC, the same pulses, the same errors. One exception:
 * a periodic segment whose pulses would come closer than a few units of
 * rounding of their times (a period near 1e-14 of the train's length)
 * gives FES_ERANGE with err set, where fes_train_parse may accept it; a
 * caller then builds the train with fes_train_parse. On error lz is
 * cleared.
 */
FES_API int fes_train_lazy_parse(fes_train_lazy *lz, const char *spec, fes_train_loader_fn load,
                                 void *ctx, fes_error *err);

/** fes_train_lazy_end - [ms] end of the lazy train's last segment. */
static inline double fes_train_lazy_end(const fes_train_lazy *lz) { return lz->pulses->end_ms; }

/**
 * fes_train_cursor - walks the pulses of a fes_train_lazy in time order:
 * t_ms is the next pulse's time (+inf after the last), alpha, current_ma
 * and width_us its values (NaN for none).
 */
typedef struct fes_train_cursor {
    const fes_train_lazy *lz;
    size_t part;      /* current part */
    size_t k;         /* periodic: series index; explicit: pulse index */
    int phase;        /* periodic: 0 lead, 1 series pulse, 2 its partner */
    double t_ms;      /* [ms] next pulse, +inf when none is left */
    double alpha;     /* [-] */
    double current_ma; /* [mA] */
    double width_us;  /* [us] */
} fes_train_cursor;

/** fes_train_cursor_init - a cursor on the first pulse of lz. */
FES_API void fes_train_cursor_init(fes_train_cursor *c, const fes_train_lazy *lz);

/** fes_train_cursor_next - move the cursor to the next pulse. */
FES_API void fes_train_cursor_next(fes_train_cursor *c);

#ifdef __cplusplus
}
#endif

#endif /* FES_TRAIN_H */
