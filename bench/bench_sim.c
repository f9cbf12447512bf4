/*
 * bench_sim.c - speed of the simulator on the paper's 3 s identification
 * protocol (cft80:1000,rest:500,cft30:1000,rest:500) for both presets, beside
 * the accuracy reached against GSL's rk8pd at 1e-12 on the 1 ms grid; and a
 * five-minute fatigue session (1 s on / 1 s off CFT30); and the library's
 * cost of `fes simulate --model paper --train cft30:600000 --sample 1000`
 * (bench_cli.c times the process against it).
 *
 * Timings are the best of several batches (bench_util.h says why).
 *
 * SPDX-License-Identifier: MIT
 */
#include "bench_util.h"

#include <math.h>
#include <stdio.h>

#include "fes/sim.h"
#include "ref_ding.h"

#define N 3001

static double t[N], f[N], fr[N];

static void bench_protocol(const char *preset)
{
    fes_params p;
    fes_params_preset(preset, &p);
    fes_train *tr = fes_train_alloc();
    fes_train_parse(tr, "cft80:1000,rest:500,cft30:1000,rest:500", NULL, NULL, NULL);
    for (size_t k = 0; k < N; k++)
        t[k] = (double)k;
    /* accuracy */
    fes_sim_eval(&p, tr, 0, t, N, f, NULL, NULL);
    ref_ding_eval(&p, tr, t, N, fr, NULL, 1e-12);
    double err = 0;
    for (size_t k = 0; k < N; k++)
        if (fabs(f[k] - fr[k]) > err)
            err = fabs(f[k] - fr[k]);
    /* steps per simulation, through the stepper */
    fes_sim s;
    fes_sim_init(&s, &p, 0, NULL);
    size_t next = 0;
    for (size_t k = 0; k < N; k++) {
        while (next < tr->n && tr->t_ms[next] <= t[k]) {
            fes_sim_advance(&s, tr->t_ms[next]);
            fes_sim_pulse(&s, 1.0);
            next++;
        }
        fes_sim_advance(&s, t[k]);
    }
    size_t steps = s.n_steps;
    /* speed: best of 21 batches of 400 simulations */
    double batch[21], sink = 0;
    for (int b = 0; b < 21; b++) {
        double t0 = bench_now_s();
        for (int r = 0; r < 400; r++) {
            fes_sim_eval(&p, tr, 0, t, N, f, NULL, NULL);
            sink += f[N / 2];
        }
        batch[b] = (bench_now_s() - t0) / 400;
    }
    double sec = bench_best(batch, 21);
    printf("sim %-8s protocol 3000 ms: %.1f us/sim (best of 21 batches; median %.1f), "
           "%.1f ns/step (%zu steps), max |F - rk8pd| %.2e N%s\n",
           preset, sec * 1e6, bench_median(batch, 21) * 1e6, sec * 1e9 / (double)steps, steps,
           err, sink > 0 ? "" : " ");
    char name[64];
    snprintf(name, sizeof name, "sim_%s_protocol_time", preset);
    bench_figure(name, sec * 1e6, "us");
    snprintf(name, sizeof name, "sim_%s_protocol_step", preset);
    bench_figure(name, sec * 1e9 / (double)steps, "ns");
    snprintf(name, sizeof name, "sim_%s_protocol_max_error", preset);
    bench_figure(name, err, "N");
    fes_train_free(tr);
}

static void bench_fatigue_session(void)
{
    fes_params p;
    fes_params_preset("ding2003-fatigue", &p);
    fes_train *tr = fes_train_alloc();
    for (int i = 0; i < 150; i++) {
        fes_train_add_cft(tr, 30.0, 1000.0, NULL);
        fes_train_add_rest(tr, 1000.0, NULL);
    }
    fes_run r;
    fes_sample row;
    double times[7];
    double a_end = 0;
    for (int b = 0; b < 7; b++) {
        double t0 = bench_now_s();
        fes_run_init(&r, &p, tr, 0, 1.0, (double)NAN, NULL);
        while (fes_run_next(&r, &row) == FES_CONTINUE) {
        }
        times[b] = bench_now_s() - t0;
        a_end = row.A;
    }
    double best = bench_best(times, 7);
    printf("sim fatigue 5 min (1 s on/1 s off CFT30, 300001 samples): %.1f ms (best of 7), "
           "A %.4f -> %.4f N/ms\n",
           best * 1e3, p.A, a_end);
    bench_figure("sim_fatigue_5min_time", best * 1e3, "ms");
    fes_train_free(tr);
}

/* The work of `fes simulate --model paper --train cft30:600000 --sample
 * 1000`, in the library: build the train, play it, touch every sample. */
static void bench_long_run(void)
{
    fes_params p;
    fes_params_preset("paper", &p);
    double times[9], sink = 0;
    size_t steps = 0;
    for (int b = 0; b < 9; b++) {
        double t0 = bench_now_s();
        fes_train *tr = fes_train_alloc();
        fes_train_parse(tr, "cft30:600000", NULL, NULL, NULL);
        fes_run r;
        fes_sample row;
        fes_run_init(&r, &p, tr, 0, 1000.0, (double)NAN, NULL);
        while (fes_run_next(&r, &row) == FES_CONTINUE)
            sink += row.force_n;
        steps = r.sim.n_steps;
        fes_train_free(tr);
        times[b] = bench_now_s() - t0;
    }
    double best = bench_best(times, 9);
    printf("sim paper cft30 10 min, a sample every 1000 ms (the library's part of fes simulate): "
           "%.2f ms (best of 9), %.1f ns/step (%zu steps)%s\n",
           best * 1e3, best * 1e9 / (double)steps, steps, sink > 0 ? "" : " ");
    bench_figure("sim_long_run_time", best * 1e3, "ms");
    bench_figure("sim_long_run_step", best * 1e9 / (double)steps, "ns");
    /* the same with the train held as its segments, as fes simulate plays it */
    for (int b = 0; b < 9; b++) {
        double t0 = bench_now_s();
        fes_train_lazy *lz = fes_train_lazy_alloc();
        fes_train_lazy_parse(lz, "cft30:600000", NULL, NULL, NULL);
        fes_run r;
        fes_sample row;
        fes_run_init_lazy(&r, &p, lz, 0, 1000.0, (double)NAN, NULL);
        while (fes_run_next(&r, &row) == FES_CONTINUE)
            sink += row.force_n;
        fes_train_lazy_free(lz);
        times[b] = bench_now_s() - t0;
    }
    best = bench_best(times, 9);
    printf("sim paper cft30 10 min, lazy train (fes simulate's path): %.2f ms (best of 9)%s\n",
           best * 1e3, sink > 0 ? "" : " ");
    bench_figure("sim_long_run_lazy_time", best * 1e3, "ms");
}

int main(void)
{
    bench_protocol("paper");
    bench_protocol("ding2003");
    bench_fatigue_session();
    bench_long_run();
    return 0;
}
