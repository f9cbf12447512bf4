/*
 * bench_population.c - the throughput of `fes study population`
 * (fes/population.h): subjects per second per core for each scenario, on
 * the default staircase (80/130/180 N, 1 s each, 20 ms), the paper's muscle
 * with A, tau1 and Km spread by 30, 20 and 30 %. One thread, timed by the
 * process's CPU clock: the figure is per core (the subjects are independent,
 * so N cores give N times as many) and does not count the time other work
 * on a shared machine takes the core away; each figure the best of three
 * batches (the wall time is printed beside it). docs/population.md sizes a
 * study from these.
 *
 * SPDX-License-Identifier: MIT
 */
#include "bench_util.h"

#include <stdio.h>
#include <stdlib.h>

#include "fes/io.h"
#include "fes/population.h"

static double cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* subjects per second on one thread for scenario sc, n subjects a batch */
static double rate(int sc, size_t n)
{
    fes_params p;
    fes_params_preset("paper", &p);
    fes_pop_options o;
    fes_pop_options_init(&o);
    o.n_subjects = n;
    o.run[sc] = 1;
    fes_error err;
    fes_ref *ref = fes_ref_alloc();
    fes_population *pop = fes_population_alloc();
    fes_pop_subject *s = calloc(n, sizeof *s);
    if (!ref || !pop || !s || fes_pop_spread_parse(&o, &p, "A=0.3,tau1=0.2,Km=0.3", &err) < 0 ||
        fes_ref_parse(ref, FES_POP_REF_DEFAULT, NULL, NULL, &err) < 0 ||
        fes_population_set(pop, &p, ref, &o, &err) < 0) {
        fprintf(stderr, "bench_population: %s\n", err.msg);
        exit(1);
    }
    double t[3], w[3];
    for (int b = 0; b < 3; b++) {
        double t0 = cpu_s(), w0 = bench_now_s();
        if (fes_population_run(pop, 0, n, 1, s, &err) < 0) {
            fprintf(stderr, "bench_population: %s\n", err.msg);
            exit(1);
        }
        t[b] = cpu_s() - t0;
        w[b] = bench_now_s() - w0;
    }
    double best = bench_best(t, 3), med = bench_median(t, 3), wall = bench_best(w, 3);
    printf("population %-9s %zu subjects: CPU best %.4f s, median %.4f s (wall best %.4f s): "
           "%.4g subjects/s on one core (%.3g ms a subject)\n",
           fes_pop_scenario_name(sc), n, best, med, wall, (double)n / best,
           1e3 * best / (double)n);
    free(s);
    fes_population_free(pop);
    fes_ref_free(ref);
    return (double)n / best;
}

int main(void)
{
    static const size_t n[FES_POP_NSCEN] = {400, 6, 40};
    for (int sc = 0; sc < FES_POP_NSCEN; sc++) {
        char name[64];
        snprintf(name, sizeof name, "population_%s_subjects_per_s_core", fes_pop_scenario_name(sc));
        bench_figure(name, rate(sc, n[sc]), "subjects/s");
    }
    return 0;
}
