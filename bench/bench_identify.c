/*
 * bench_identify.c - identification on the paper's 3 s protocol: a virtual
 * subject made from Table 2 with 2 N of seeded noise. Wall time of the
 * paper's budget (10 runs x 10 particles x 100 iterations = 10,000
 * simulations, the paper's PSO, no LM) and of the default method (the same
 * budget with the constriction PSO, then LM on each run; on one thread
 * also without variable projection), the G reached,
 * and the parameters' errors against the truth. Times are the best of 5
 * (bench_util.h says why).
 *
 * SPDX-License-Identifier: MIT
 */
#include "bench_util.h"
#include "bench_subject.h"

#include <math.h>
#include <stdio.h>

#include "fes/identify.h"
#include "fes/noise.h"
#include "fes/sim.h"

#define N 3001

static double t[N], f[N];

static void run(const char *label, fes_ident *id, const fes_fit_options *o, const fes_params *truth)
{
    double times[5];
    fes_fit_result r;
    for (int b = 0; b < 5; b++) {
        double t0 = bench_now_s();
        fes_fit(id, o, &r, NULL);
        times[b] = bench_now_s() - t0;
        if (b < 4)
            fes_fit_result_release(&r);
    }
    double worst = 0;
    double truev[4] = {truth->A, truth->tau1_ms, truth->tau2_ms, truth->Km};
    for (int i = 0; i < 4; i++) {
        double e = fabs(r.x[i] / truev[i] - 1.0);
        if (e > worst)
            worst = e;
    }
    double best = bench_best(times, 5);
    printf("identify %-8s: %.3f s (best of 5; median %.3f), %zu runs, %zu evaluations, best G "
           "%.6g N^2, runs' G mean %.4g sd %.3g, worst parameter error vs truth %.2f%%\n",
           label, best, bench_median(times, 5), r.nruns, r.evals, r.G, r.G_mean, r.G_sd,
           100 * worst);
    char name[64];
    snprintf(name, sizeof name, "identify_%s_time", label);
    bench_figure(name, best, "s");
    snprintf(name, sizeof name, "identify_%s_G", label);
    bench_figure(name, r.G, "N^2");
    fes_fit_result_release(&r);
}

int main(void)
{
    fes_params truth;
    fes_train *tr;
    fes_ident *id = bench_virtual_subject(&truth, &tr, t, f, N);
    fes_fit_options o;
    fes_fit_options_paper(&o);
    run("paper", id, &o, &truth);
    fes_fit_options_init(&o);
    run("default", id, &o, &truth);
    o.n_threads = 1;
    run("default1", id, &o, &truth);
    /* what variable projection and its stall stop buy (docs/benchmarks.md) */
    o.project = 0;
    run("noproj1", id, &o, &truth);
    fes_ident_free(id);
    fes_train_free(tr);
    return 0;
}
