/*
 * bench_tune.c - the cost of PID tuning at the paper's budget: one PSO run
 * of 10 particles x 100 iterations (1000 evaluations) over the three 1 s
 * scenarios 80, 120 and 150 N at T = 20 ms, for the paper's literal loop
 * (--alpha-max 1e9 --anti-windup none --derivative error) and for the
 * default limits; wall time (best of 5), the MSE reached beside Table 1's
 * and the classical baseline's; and the time of one closed-loop 1 s
 * simulation.
 *
 * SPDX-License-Identifier: MIT
 */
#include "bench_util.h"

#include <stdio.h>

#include "fes/tune.h"

#define REPEAT 5

static const char *const scenarios[3] = {"80@1000", "120@1000", "150@1000"};

static void bench_closed_loop(const fes_params *p)
{
    fes_ref *ref = fes_ref_alloc();
    fes_ref_parse(ref, "120@1000", NULL, NULL, NULL);
    fes_control_options o;
    fes_control_options_init(&o);
    fes_control *c = fes_control_alloc();
    fes_control_set(c, p, ref, &o, NULL);
    double batch[15];
    for (int b = 0; b < 15; b++) {
        double t0 = bench_now_s();
        for (int r = 0; r < 200; r++)
            fes_control_run(c);
        batch[b] = (bench_now_s() - t0) / 200;
    }
    fes_control_metrics m;
    fes_control_get_metrics(c, &m);
    double best = bench_best(batch, 15);
    printf("control 1 s closed loop (120 N, T 20 ms, 50 pulses, 1001 samples): %.1f us (best "
           "of 15; median %.1f) (mse %.3f N^2)\n",
           best * 1e6, bench_median(batch, 15) * 1e6, m.mse);
    bench_figure("control_1s_loop_time", best * 1e6, "us");
    fes_control_free(c);
    fes_ref_free(ref);
}

static void bench_budget(const fes_params *p, fes_ref *const *refs, int paper, size_t threads)
{
    fes_control_options ctl;
    fes_control_options_init(&ctl);
    if (paper)
        fes_pid_options_paper(&ctl.pid);
    fes_tune_options o;
    fes_tune_options_init(&o); /* 10 x 100, seed 1, LDIW */
    o.pso.n_threads = threads;
    fes_tune *t = fes_tune_alloc();
    fes_error err;
    if (fes_tune_set(t, p, (const fes_ref *const *)refs, 3, &ctl, &o, &err) < 0) {
        printf("tune: %s\n", err.msg);
        fes_tune_free(t);
        return;
    }
    double times[REPEAT];
    fes_tune_result r;
    for (int i = 0; i < REPEAT; i++) {
        double t0 = bench_now_s();
        fes_tune_run(t, &r);
        times[i] = bench_now_s() - t0;
    }
    fes_pid_gains g1, simc, zn;
    fes_pid_gains_table1(&g1);
    fes_tune_score s1, ss = {0, 0, 0}, sz = {0, 0, 0};
    fes_tune_eval(t, &g1, &s1, NULL);
    fes_tune_fopdt fit;
    if (fes_tune_baseline(p, &ctl, 350.0 / 3, &fit, &simc, &zn, NULL) == FES_OK) {
        fes_tune_eval(t, &simc, &ss, NULL);
        fes_tune_eval(t, &zn, &sz, NULL);
    }
    double best = bench_best(times, REPEAT);
    printf("tune %-7s loop, %zu thread%s: 10 x 100 on 80/120/150 N: %.3f s (best of %d), "
           "%zu evaluations; mean MSE %.3f N^2 (Kp %.5f Ki %.6f Kd %.5f) vs Table 1 %.3f, "
           "SIMC %.3f, Ziegler-Nichols %.3f\n",
           paper ? "paper" : "default", threads, threads == 1 ? "" : "s",
           best, REPEAT, r.evals, r.score.mse, r.best.Kp, r.best.Ki, r.best.Kd, s1.mse, ss.mse,
           sz.mse);
    char name[64];
    snprintf(name, sizeof name, "tune_%s_threads%zu_time", paper ? "paper" : "default", threads);
    bench_figure(name, best, "s");
    fes_tune_free(t);
}

int main(void)
{
    fes_params p;
    fes_params_preset("paper", &p);
    fes_ref *refs[3];
    for (int i = 0; i < 3; i++) {
        refs[i] = fes_ref_alloc();
        fes_ref_parse(refs[i], scenarios[i], NULL, NULL, NULL);
    }
    bench_closed_loop(&p);
    for (int paper = 1; paper >= 0; paper--)
        for (size_t threads = 1; threads <= 2; threads++)
            bench_budget(&p, refs, paper, threads);
    for (int i = 0; i < 3; i++)
        fes_ref_free(refs[i]);
    return 0;
}
