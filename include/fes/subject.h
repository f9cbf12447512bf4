/*
 * fes/subject.h - synthetic subjects with known answers: muscles whose
 * fatigue is not the one the fits start from, and their noisy 1 kHz
 * recordings, so that an identification can be scored against the truth.
 * `fes study` identifies the study subject; the tests and the benchmarks
 * the test subject.
 *
 * Units: time ms, force N.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_SUBJECT_H
#define FES_SUBJECT_H

#include <stddef.h>
#include <stdint.h>

#include "fes/base.h"
#include "fes/model.h"
#include "fes/train.h"

#ifdef __cplusplus
extern "C" {
#endif

/** The quantities a fatigue fit frees: A, tau1, tau2, Km and the four
 *  fatigue rates (FES_IP_* of fes/identify.h, in this order). */
#define FES_SUBJECT_NFREE 8
FES_API extern const int fes_subject_free[FES_SUBJECT_NFREE];

/**
 * fes_subject_study - the subject of `fes study`: plant's force parameters
 * (its fatigue block dropped) with fatigue rates unlike Ding 2003's typical
 * ones (alpha_A -6e-7 ms^-2, alpha_tau1 3e-5 N^-1, alpha_Km 3e-8 ms^-1 N^-1,
 * tau_fat 90 s: 1.5, 1.43, 1.58 and 0.71 times them). R0 follows Km as in
 * plant's fatigue block, or does when plant has none. Does not allocate.
 */
FES_API void fes_subject_study(const fes_params *plant, fes_params *truth);

/**
 * fes_subject_test - the subject of the fatigue tests and benchmarks: A 2.5
 * N/ms, tau1 60 ms, tau2 100 ms, Km 0.15 (R0 = Km + 1.04, tau_c 20 ms), every
 * base value 15-45 % from the ding2003-fatigue preset, every fatigue rate
 * 25-60 % from it. Does not allocate.
 */
FES_API void fes_subject_test(fes_params *p);

/**
 * fes_subject_start - where a fatigue fit of truth starts: the
 * ding2003-fatigue preset, with truth's rule for R0. Does not allocate.
 */
FES_API void fes_subject_start(const fes_params *truth, fes_params *start);

/**
 * fes_subject_value - quantity i (FES_IP_*) of p: a base parameter or a
 * fatigue rate. Does not allocate.
 */
FES_API double fes_subject_value(const fes_params *p, int i);

/**
 * fes_subject_samples - the samples of a 1 kHz recording of tr: one per ms
 * from 0 to the train's end, floor(end_ms) + 1.
 */
FES_API size_t fes_subject_samples(const fes_train *tr);

/**
 * fes_subject_record - a 1 kHz recording of truth on tr: t[k] = k ms and
 * f[k] the force there plus white noise of sd sigma_n [N] seeded with seed
 * (none for sigma_n 0), k < n = fes_subject_samples(tr). Does not allocate
 * beyond the noise source. Returns FES_OK, FES_EINVAL (err set: a bad
 * model, train or n), FES_ENOMEM or FES_ERANGE.
 */
FES_API int fes_subject_record(const fes_params *truth, const fes_train *tr, uint64_t seed,
                               double sigma_n, double *t, double *f, size_t n, fes_error *err);

#ifdef __cplusplus
}
#endif

#endif /* FES_SUBJECT_H */
