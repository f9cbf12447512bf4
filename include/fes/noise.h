/*
 * fes/noise.h - seeded white Gaussian measurement noise, reproducible bit
 * for bit on every machine (GSL's MT19937 generator and its ziggurat
 * Gaussian sampler).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_NOISE_H
#define FES_NOISE_H

#include "fes/limits.h"
#include <stdint.h>

#include "fes/base.h"

#ifdef __cplusplus
extern "C" {
#endif

/**
 * Largest accepted sigma [N]. A Gaussian draw from 32-bit uniforms stays
 * within a few tens of sd, so below this every sample, and a force plus a
 * sample, stays finite: no "inf" can reach an output file.
 */
#define FES_NOISE_SIGMA_MAX FES_LIMIT_NOISE_SD_MAX

/** fes_noise - a noise source (opaque; one per stream, not shared). */
typedef struct fes_noise fes_noise;

/**
 * fes_noise_alloc - a source of N(0, sigma^2) samples seeded with seed.
 * sigma [N] must be finite, >= 0 and <= FES_NOISE_SIGMA_MAX (0 gives exact
 * zeros). Returns NULL if out of memory or sigma is invalid.
 */
FES_API fes_noise *fes_noise_alloc(uint64_t seed, double sigma);

/** fes_noise_free - release a source. NULL is a no-op. */
FES_API void fes_noise_free(fes_noise *n);

/** fes_noise_draw - the next sample [N]. Does not allocate. */
FES_API double fes_noise_draw(fes_noise *n);

/** fes_noise_uniform - the next uniform sample in [0, 1). Does not allocate. */
FES_API double fes_noise_uniform(fes_noise *n);

#ifdef __cplusplus
}
#endif

#endif /* FES_NOISE_H */
