/*
 * subject.c - synthetic subjects and their recordings (fes/subject.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <string.h>

#include "fes/identify.h"
#include "fes/noise.h"
#include "fes/sim.h"
#include "fes/subject.h"
#include "fes_internal.h"

const int fes_subject_free[FES_SUBJECT_NFREE] = {FES_IP_A,        FES_IP_TAU1,
                                                 FES_IP_TAU2,     FES_IP_KM,
                                                 FES_IP_ALPHA_A,  FES_IP_ALPHA_TAU1,
                                                 FES_IP_ALPHA_KM, FES_IP_TAU_FAT};

void fes_subject_study(const fes_params *plant, fes_params *truth)
{
    int follows = plant->has_fatigue ? plant->fatigue.r0_follows_km : 1;
    *truth = *plant;
    truth->has_fatigue = 1;
    fes_fatigue_default(&truth->fatigue);
    truth->fatigue.r0_follows_km = follows;
    truth->fatigue.alpha_A = -6e-7;
    truth->fatigue.alpha_tau1 = 3e-5;
    truth->fatigue.alpha_Km = 3e-8;
    truth->fatigue.tau_fat_ms = 90000.0;
}

void fes_subject_test(fes_params *p)
{
    memset(p, 0, sizeof *p);
    p->A = 2.5;
    p->tau1_ms = 60.0;
    p->tau2_ms = 100.0;
    p->Km = 0.15;
    p->R0 = p->Km + FES_R0_KM_OFFSET;
    p->tau_c_ms = 20.0;
    p->has_fatigue = 1;
    fes_fatigue_default(&p->fatigue);
    p->fatigue.alpha_A = -6e-7;
    p->fatigue.alpha_tau1 = 1.5e-5;
    p->fatigue.alpha_Km = 3e-8;
    p->fatigue.tau_fat_ms = 90000.0;
}

void fes_subject_start(const fes_params *truth, fes_params *start)
{
    fes_params_preset("ding2003-fatigue", start);
    start->fatigue.r0_follows_km = truth->fatigue.r0_follows_km;
}

double fes_subject_value(const fes_params *p, int i)
{
    switch (i) {
    case FES_IP_ALPHA_A: return p->fatigue.alpha_A;
    case FES_IP_ALPHA_TAU1: return p->fatigue.alpha_tau1;
    case FES_IP_ALPHA_KM: return p->fatigue.alpha_Km;
    case FES_IP_TAU_FAT: return p->fatigue.tau_fat_ms;
    default: return fes_params_get(p, i);
    }
}

size_t fes_subject_samples(const fes_train *tr) { return (size_t)tr->end_ms + 1; }

int fes_subject_record(const fes_params *truth, const fes_train *tr, uint64_t seed,
                       double sigma_n, double *t, double *f, size_t n, fes_error *err)
{
    if (n != fes_subject_samples(tr))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%zu samples for a train ending at %.9g ms: want %zu", n,
                             tr->end_ms, fes_subject_samples(tr));
    for (size_t k = 0; k < n; k++)
        t[k] = (double)k;
    int rc = fes_sim_eval(truth, tr, 0, t, n, f, NULL, err);
    if (rc < 0 || sigma_n == 0)
        return rc;
    fes_noise *nz = fes_noise_alloc(seed, sigma_n);
    if (!nz)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    for (size_t k = 0; k < n; k++)
        f[k] += fes_noise_draw(nz);
    fes_noise_free(nz);
    return FES_OK;
}
