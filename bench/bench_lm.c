/*
 * bench_lm.c - the Levenberg-Marquardt polish of an identification, where
 * its Jacobian's cost shows: the paper's 3 s protocol on a virtual subject
 * (Table 2, 2 N of seeded noise), fits whose swarm has one iteration so
 * that LM does nearly all the work from a rough start, for the 4 free
 * parameters (A, tau1, tau2, Km), the 6 and, without variable projection,
 * the 4 again (the swarm then searches A too). Times are the best of 5.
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

static void run(const char *label, fes_ident *id, const fes_fit_options *o)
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
    size_t lm = 0;
    for (size_t k = 0; k < r.nruns; k++)
        lm += r.runs[k].lm_iters;
    double best = bench_best(times, 5);
    printf("lm %-6s: %.4f s (best of 5; median %.4f), %zu runs, %zu LM iterations, %zu "
           "evaluations, G %.8g N^2, A %.6g tau1 %.6g tau2 %.6g Km %.6g\n",
           label, best, bench_median(times, 5), r.nruns, lm, r.evals, r.G, r.params.A,
           r.params.tau1_ms, r.params.tau2_ms, r.params.Km);
    char name[64];
    snprintf(name, sizeof name, "lm_%s_time", label);
    bench_figure(name, best, "s");
    fes_fit_result_release(&r);
}

int main(void)
{
    fes_params truth;
    fes_train *tr;
    fes_ident *id = bench_virtual_subject(&truth, &tr, t, f, N);
    fes_fit_options o;
    fes_fit_options_init(&o);
    o.iters = 1;
    o.n_threads = 1;
    o.runs = 4;
    o.agree = 0;
    run("free4", id, &o);
    o.project = 0;
    run("noproj", id, &o);
    o.project = 1;
    const int six[] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM, FES_IP_R0, FES_IP_TAU_C};
    fes_ident_set_free(id, six, 6, NULL);
    run("free6", id, &o);
    fes_ident_free(id);
    fes_train_free(tr);
    return 0;
}
