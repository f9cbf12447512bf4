/*
 * noise.c - seeded Gaussian noise on GSL's MT19937 (see fes/noise.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>

#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>

#include "fes/noise.h"
#include "fes_internal.h"

struct fes_noise {
    gsl_rng *rng;
    double sigma;
};

fes_noise *fes_noise_alloc(uint64_t seed, double sigma)
{
    if (!(sigma >= 0 && sigma <= FES_NOISE_SIGMA_MAX))
        return NULL;
    fes_gsl_quiet();
    fes_noise *n = fes_malloc(sizeof *n);
    if (!n)
        return NULL;
    /* GSL allocates the generator with its own malloc: it cannot join the
     * library's allocation hook (fes_internal.h). */
    n->rng = gsl_rng_alloc(gsl_rng_mt19937);
    if (!n->rng) {
        fes_free(n);
        return NULL;
    }
    gsl_rng_set(n->rng, (unsigned long)seed);
    n->sigma = sigma;
    return n;
}

void fes_noise_free(fes_noise *n)
{
    if (!n)
        return;
    gsl_rng_free(n->rng);
    fes_free(n);
}

double fes_noise_draw(fes_noise *n)
{
    if (n->sigma == 0.0)
        return 0.0;
    return gsl_ran_gaussian_ziggurat(n->rng, n->sigma);
}

double fes_noise_uniform(fes_noise *n)
{
    return gsl_rng_uniform(n->rng);
}
