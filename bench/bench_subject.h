/*
 * bench_subject.h - the virtual subject of the identification benchmarks:
 * the paper's Table 2 muscle on cft80:1000,rest:500,cft30:1000,rest:500,
 * sampled every 1 ms (n samples), with 2 N of seeded Gaussian noise.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_BENCH_SUBJECT_H
#define FES_BENCH_SUBJECT_H

#include "fes/identify.h"
#include "fes/noise.h"
#include "fes/sim.h"

/* The recording into t[n], f[n] (kept: the problem borrows them), its train
 * into *tr and Table 2 into *truth; the problem holding it. */
static inline fes_ident *bench_virtual_subject(fes_params *truth, fes_train **tr, double *t,
                                               double *f, size_t n)
{
    fes_params_preset("paper", truth);
    *tr = fes_train_alloc();
    fes_train_parse(*tr, "cft80:1000,rest:500,cft30:1000,rest:500", NULL, NULL, NULL);
    for (size_t k = 0; k < n; k++)
        t[k] = (double)k;
    fes_sim_eval(truth, *tr, 0, t, n, f, NULL, NULL);
    fes_noise *nz = fes_noise_alloc(1, 2.0);
    for (size_t k = 0; k < n; k++)
        f[k] += fes_noise_draw(nz);
    fes_noise_free(nz);
    fes_ident *id = fes_ident_alloc();
    fes_ident_add_record(id, "virtual subject", *tr, t, f, n, NULL);
    return id;
}

#endif
