/*
 * fes/ref.h - a reference force profile F_ref(t): the staircase or the
 * interpolated knots a closed loop tracks (fes/control.h, fes/session.h),
 * its grammar (REF), evaluation and mean.
 *
 * Everything piecewise is right-continuous (docs/control.md): at a step
 * instant the new value holds.
 *
 * Units: time ms, force N.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_REF_H
#define FES_REF_H

#include <stddef.h>

#include "fes/base.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ====================================================================== */
/* Reference force profiles                                               */
/* ====================================================================== */

/**
 * fes_ref - a reference force F_ref(t) [N] for 0 <= t <= end_ms: knots
 * (t_i, v_i) with t_0 = 0 and non-decreasing times, linearly interpolated
 * between knots of different times. Two knots may share a time (never
 * three): that is a step, and at the step instant the second one holds
 * (right-continuous). After end_ms the last value holds.
 * Fields are read-only outside fes_ref_* (use the builders).
 */
typedef struct fes_ref {
    size_t n;      /* number of knots */
    size_t cap;    /* allocated capacity */
    double *t_ms;  /* [ms] knot times, t_ms[0] = 0, non-decreasing */
    double *v_n;   /* [N] knot values, finite and >= 0 */
    double end_ms; /* [ms] duration D: the last knot's time (0 while empty) */
} fes_ref;

/** fes_ref_alloc - an empty reference; NULL if out of memory. */
FES_API fes_ref *fes_ref_alloc(void);

/** fes_ref_free - release a reference. NULL is a no-op. */
FES_API void fes_ref_free(fes_ref *ref);

/** fes_ref_clear - remove every knot (end 0). Does not allocate. */
FES_API void fes_ref_clear(fes_ref *ref);

/**
 * fes_ref_add_hold - append a constant piece: v_n newtons for dur_ms from
 * the current end (a step to v_n there, if the value changes). v_n finite
 * and >= 0, dur_ms finite and > 0, the end at most FES_TRAIN_MAX_MS.
 * Returns FES_OK, FES_EINVAL (err says which value) or FES_ENOMEM.
 */
FES_API int fes_ref_add_hold(fes_ref *ref, double v_n, double dur_ms, fes_error *err);

/**
 * fes_ref_add_knot - append the knot (t_ms, v_n) for a linearly
 * interpolated profile (what a file loader calls). The first knot of an
 * empty reference at t > 0 is preceded by (0, v_n): the first value holds
 * from 0. t_ms must not be before the last knot, and at most two knots may
 * share a time. v_n finite and >= 0; t_ms finite, <= FES_TRAIN_MAX_MS.
 * Returns FES_OK, FES_EINVAL (err says which value) or FES_ENOMEM.
 */
FES_API int fes_ref_add_knot(fes_ref *ref, double t_ms, double v_n, fes_error *err);

/**
 * fes_ref_loader_fn - loads the knots of a `file:PATH` reference into dst
 * (an empty reference) with fes_ref_add_knot. Returns FES_OK or a negative
 * code with err set (naming the file, line and value).
 */
typedef int (*fes_ref_loader_fn)(const char *path, fes_ref *dst, void *ctx, fes_error *err);

/**
 * fes_ref_parse - append a REF (docs/control.md) to ref:
 *   V@D[,V@D...]  a staircase: V newtons for D ms, each piece starting
 *                 where the last ended (`80@1000,130@1000,180@1000`)
 *   file:PATH     knots t_ms,ref_n read by load, linearly interpolated;
 *                 it must be the whole REF
 * V finite and >= 0 (a muscle only pulls), D finite and > 0, no empty
 * piece, the whole at most FES_TRAIN_MAX_MS and with at least one knot after
 * 0. Does not open files: load does (NULL makes `file:` an error). On error
 * returns FES_EPARSE or FES_EINVAL with err naming the piece and its
 * position (err->source is left to the caller); ref is then cleared.
 */
FES_API int fes_ref_parse(fes_ref *ref, const char *spec, fes_ref_loader_fn load, void *ctx,
                          fes_error *err);

/**
 * fes_ref_eval - F_ref(t_ms) [N]: right-continuous at steps, linear between
 * knots, the first value before 0 and the last after the end. An empty
 * reference gives 0. O(log n); does not allocate.
 */
FES_API double fes_ref_eval(const fes_ref *ref, double t_ms);

/**
 * fes_ref_eval_at - fes_ref_eval(ref, t_ms), bit for bit, found from the
 * knot index *cursor (set it to 0 before the first call) and leaving there
 * the index for the next call: amortised O(1) when the times of successive
 * calls do not decrease (a loop's pulses and samples). Does not allocate.
 */
FES_API double fes_ref_eval_at(const fes_ref *ref, size_t *cursor, double t_ms);

/**
 * fes_ref_mean - the time average of F_ref over [0, end_ms] [N] (exact for
 * the piecewise-linear profile); 0 for an empty reference. Does not
 * allocate.
 */
FES_API double fes_ref_mean(const fes_ref *ref);

#ifdef __cplusplus
}
#endif

#endif /* FES_REF_H */
