/*
 * bench_design.c - the worked example of docs/design.md: for three
 * subjects (the paper's Table 2, Ding et al. 2003's typical values, a
 * biceps-like one with Km high and tau2 long), the paper's protocol
 * (cft80:1000,rest:500,cft30:1000,rest:500, 2500 ms of train time) against
 * the plan fes design proposes for the same train time no faster than it
 * (--ipi-min 30): the predicted se of A, tau1, tau2 and Km under 2 N of
 * white noise, and their Monte Carlo spread: BENCH_DESIGN_FITS (default
 * 50) fits (fes_fit's default method, R0 held at the subject's value as
 * the design assumes) of simulated noisy recordings of each protocol, with
 * the RMS error of the fits against the truth. And the design's wall time.
 *
 * SPDX-License-Identifier: MIT
 */
#include "bench_util.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fes/design.h"
#include "fes/identify.h"
#include "fes/noise.h"
#include "fes/sim.h"

#define PAPER "cft80:1000,rest:500,cft30:1000,rest:500"
#define P 4

typedef struct mc {
    double sd[P], rms[P];
} mc;

/* The spread of nfit fits of noisy recordings of the trains specs[]. */
static void monte_carlo(const fes_params *truth, const char *const *specs, size_t ns,
                        size_t nfit, unsigned long seed, mc *out)
{
    const int which[P] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM};
    const double tv[P] = {truth->A, truth->tau1_ms, truth->tau2_ms, truth->Km};
    fes_train *tr[FES_DESIGN_MAX_TRAINS + 1];
    double *t[FES_DESIGN_MAX_TRAINS + 1], *f[FES_DESIGN_MAX_TRAINS + 1],
        *y[FES_DESIGN_MAX_TRAINS + 1];
    size_t n[FES_DESIGN_MAX_TRAINS + 1];
    for (size_t r = 0; r < ns; r++) {
        tr[r] = fes_train_alloc();
        fes_train_parse(tr[r], specs[r], NULL, NULL, NULL);
        n[r] = fes_fim_grid_count(tr[r]);
        t[r] = malloc(n[r] * sizeof **t);
        f[r] = malloc(n[r] * sizeof **f);
        y[r] = malloc(n[r] * sizeof **y);
        for (size_t k = 0; k < n[r]; k++)
            t[r][k] = (double)k;
        fes_sim_eval(truth, tr[r], 0.0, t[r], n[r], f[r], NULL, NULL);
    }
    fes_noise *nz = fes_noise_alloc(seed, 2.0);
    double s1[P] = {0}, s2[P] = {0}, se2[P] = {0};
    fes_fit_options o;
    fes_fit_options_init(&o);
    for (size_t m = 0; m < nfit; m++) {
        fes_ident *id = fes_ident_alloc();
        for (size_t r = 0; r < ns; r++) {
            for (size_t k = 0; k < n[r]; k++)
                y[r][k] = f[r][k] + fes_noise_draw(nz);
            fes_ident_add_record(id, specs[r], tr[r], t[r], y[r], n[r], NULL);
        }
        fes_ident_set_model(id, truth, NULL);
        fes_ident_set_r0_tie(id, 0);
        fes_ident_set_free(id, which, P, NULL);
        fes_fit_result res;
        o.seed = 1 + m;
        fes_fit(id, &o, &res, NULL);
        for (size_t k = 0; k < P; k++) {
            s1[k] += res.x[k];
            s2[k] += res.x[k] * res.x[k];
            se2[k] += (res.x[k] - tv[k]) * (res.x[k] - tv[k]);
        }
        fes_fit_result_release(&res);
        fes_ident_free(id);
    }
    for (size_t k = 0; k < P; k++) {
        double mean = s1[k] / (double)nfit;
        out->sd[k] = sqrt((s2[k] - (double)nfit * mean * mean) / (double)(nfit - 1));
        out->rms[k] = sqrt(se2[k] / (double)nfit);
    }
    fes_noise_free(nz);
    for (size_t r = 0; r < ns; r++) {
        fes_train_free(tr[r]);
        free(t[r]);
        free(f[r]);
        free(y[r]);
    }
}

static void subject(const char *name, const fes_params *p, size_t nfit)
{
    const int which[P] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM};
    fes_fim_setup s;
    fes_fim_setup_init(&s, p, which, P, 0, 0.0, NULL);
    double M[P * P];
    const char *paper[1] = {PAPER};
    double ms;
    fes_design_specs_info(&s, paper, 1, NULL, NULL, M, NULL, &ms, NULL, NULL);
    fes_fim_stats cmp;
    fes_fim_stats_compute(&s, M, 2.0, &cmp, NULL);
    fes_design_options o;
    fes_design_options_init(&o);
    o.budget_ms = ms;
    o.ipi_min_ms = 30.0;
    fes_design_result r;
    double times[3];
    for (int b = 0; b < 3; b++) {
        double t0 = bench_now_s();
        fes_design_run(&s, &o, NULL, &r, NULL);
        times[b] = bench_now_s() - t0;
        if (b < 2)
            fes_design_result_release(&r);
    }
    const char *plan[FES_DESIGN_MAX_TRAINS];
    printf("subject %s: plan of %zu trains, %.0f ms (the paper's %.0f ms):", name, r.ntrains,
           r.train_ms, ms);
    for (size_t i = 0; i < r.ntrains; i++) {
        plan[i] = r.train[i].spec;
        printf(" %s", plan[i]);
    }
    printf("\n  design %.3f s (best of 3), D %.4f vs paper %.4f\n", bench_best(times, 3),
           r.stats.d_criterion, cmp.d_criterion);
    char fig[96];
    snprintf(fig, sizeof fig, "design_%s_time", name);
    bench_figure(fig, bench_best(times, 3), "s");
    mc mp, md;
    monte_carlo(p, paper, 1, nfit, 11, &mp);
    monte_carlo(p, plan, r.ntrains, nfit, 12, &md);
    printf("  %-6s %12s %12s %12s | %12s %12s %12s\n", "param", "paper pred", "paper MC",
           "paper RMSE", "plan pred", "plan MC", "plan RMSE");
    for (size_t k = 0; k < P; k++)
        printf("  %-6s %12.4g %12.4g %12.4g | %12.4g %12.4g %12.4g\n", fes_fim_name(&s, k),
               cmp.se[k], mp.sd[k], mp.rms[k], r.stats.se[k], md.sd[k], md.rms[k]);
    fes_design_result_release(&r);
}

int main(void)
{
    const char *env = getenv("BENCH_DESIGN_FITS");
    size_t nfit = env ? (size_t)strtoul(env, NULL, 10) : 50;
    if (nfit < 3)
        nfit = 3;
    fes_params p;
    fes_params_preset("paper", &p);
    subject("paper", &p, nfit);
    fes_params_preset("ding2003", &p);
    subject("ding2003", &p, nfit);
    /* biceps-like: Km far above the published values, tau2 long */
    fes_params_preset("paper", &p);
    p.A = 3.0;
    p.tau1_ms = 40.0;
    p.tau2_ms = 450.0;
    p.Km = 2.5;
    p.R0 = p.Km + FES_R0_KM_OFFSET;
    subject("biceps", &p, nfit);
    return 0;
}
