/*
 * bench_calls.c - the C library's side of the Python module's overhead
 * figures (bench/bench_python.py, docs/python.md): the time of one call
 * of each workload the module times, made the way the module makes it
 * (preset, SPEC or REF parsed, the result stored in arrays), so that the
 * difference is what Python adds. Prints "c WORKLOAD MICROSECONDS" lines.
 *
 * SPDX-License-Identifier: MIT
 */
#include "bench_util.h"

#include <math.h>
#include <stdio.h>

#include "fes/fes.h"

static double out_t[20001], out_cn[20001], out_f[20001];

static void simulate(const char *spec)
{
    fes_params p;
    fes_train *tr = fes_train_alloc();
    fes_run run;
    fes_sample s;
    size_t k = 0;
    fes_model_load("paper", &p, NULL);
    fes_train_from_spec(tr, spec, "train", NULL);
    fes_run_init(&run, &p, tr, 0, 1.0, (double)NAN, NULL);
    while (fes_run_next(&run, &s) == FES_CONTINUE && k < 20001) {
        out_t[k] = s.t_ms;
        out_cn[k] = s.cn;
        out_f[k++] = s.force_n;
    }
    fes_train_free(tr);
}

static void control(void)
{
    fes_params p;
    fes_ref *ref = fes_ref_alloc();
    fes_control *c = fes_control_alloc();
    fes_control_options o;
    fes_control_event ev;
    size_t k = 0;
    fes_model_load("paper", &p, NULL);
    fes_ref_from_spec(ref, "80@1000", "ref", NULL);
    fes_control_options_init(&o);
    o.gains = (fes_pid_gains){0.0935, 0.0012, 0.1511};
    fes_control_set(c, &p, ref, &o, NULL);
    while (fes_control_next(c, &ev) == FES_CONTINUE)
        if (ev.kind == FES_CONTROL_EVENT_SAMPLE && k < 20001)
            out_f[k++] = ev.sample.force_n;
    fes_control_free(c);
    fes_ref_free(ref);
}

static void sim_step(void)
{
    static fes_sim s;
    static int ready;
    fes_params p;
    if (!ready) {
        fes_model_load("paper", &p, NULL);
        fes_sim_init(&s, &p, 0, NULL);
        ready = 1;
    }
    fes_sim_advance(&s, s.t_ms + 25.0);
    fes_sim_pulse(&s, 1.0);
}

static void simulate_tiny(void) { simulate("cft30:1"); }
static void simulate_short(void) { simulate("cft30:100"); }
static void simulate_long(void) { simulate("cft30:20000"); }

/* The best of 9 batches of the time per call [us]: on a shared machine
 * the fastest batch is the one least disturbed, and bench_python.py takes
 * the same statistic of the module's calls. */
static double time_us(void (*fn)(void), size_t n)
{
    double best = HUGE_VAL;
    for (int b = 0; b < 9; b++) {
        double t0 = bench_now_s();
        for (size_t i = 0; i < n; i++)
            fn();
        double us = (bench_now_s() - t0) / (double)n * 1e6;
        best = us < best ? us : best;
    }
    return best;
}

int main(void)
{
    printf("c simulate_tiny %.4g\n", time_us(simulate_tiny, 20000));
    printf("c simulate_short %.4g\n", time_us(simulate_short, 2000));
    printf("c simulate_long %.4g\n", time_us(simulate_long, 20));
    printf("c control %.4g\n", time_us(control, 20));
    printf("c sim_step %.4g\n", time_us(sim_step, 100000));
    return 0;
}
