/*
 * bench_knee.c - the cost of the knee: one closed-loop step (fes_sim_advance
 * by 1 ms, a pulse every 25 ms, as `fes control` drives the muscle) and the
 * 3 s identification protocol through fes_sim_eval, isometric against the
 * same muscle driving the knee preset (Ding 2003, and Marion 2009 whose
 * force depends on the angle).
 *
 * Timings are the best of several batches (bench_util.h says why).
 *
 * SPDX-License-Identifier: MIT
 */
#include "bench_util.h"

#include <math.h>
#include <stdio.h>

#include "fes/joint.h"
#include "fes/sim.h"

#define N 3001

static double t[N], f[N];

/* [ns] per 1 ms closed-loop step and per internal step. */
static double loop_ns(const fes_params *p, double *per_step, double *sink)
{
    double batch[15];
    size_t steps = 0;
    for (int b = 0; b < 15; b++) {
        fes_sim s;
        fes_sim_init(&s, p, 0, NULL);
        double t0 = bench_now_s();
        for (int k = 1; k <= 20000; k++) {
            fes_sim_advance(&s, (double)k);
            if (k % 25 == 0)
                fes_sim_pulse(&s, 1.0);
            *sink += fes_sim_force(&s);
        }
        batch[b] = (bench_now_s() - t0) / 20000;
        steps = s.n_steps;
    }
    double sec = bench_best(batch, 15);
    *per_step = sec * 20000 / (double)steps * 1e9;
    return sec * 1e9;
}

static double eval_us(const fes_params *p, const fes_train *tr, double *sink)
{
    double batch[15];
    for (int b = 0; b < 15; b++) {
        double t0 = bench_now_s();
        for (int r = 0; r < 20; r++) {
            fes_sim_eval(p, tr, 0, t, N, f, NULL, NULL);
            *sink += f[N / 2];
        }
        batch[b] = (bench_now_s() - t0) / 20;
    }
    return bench_best(batch, 15) * 1e6;
}

int main(void)
{
    static const char *const models[2] = {"ding2003", "marion2009"};
    fes_train *tr = fes_train_alloc();
    fes_train_parse(tr, "cft80:1000,rest:500,cft30:1000,rest:500", NULL, NULL, NULL);
    for (size_t k = 0; k < N; k++)
        t[k] = (double)k;
    double sink = 0;
    for (int m = 0; m < 2; m++) {
        fes_params p;
        fes_params_preset(models[m], &p);
        double s_iso, s_knee;
        double iso = loop_ns(&p, &s_iso, &sink), eiso = eval_us(&p, tr, &sink);
        fes_joint_preset("knee", &p.joint);
        p.has_joint = 1;
        double knee = loop_ns(&p, &s_knee, &sink), eknee = eval_us(&p, tr, &sink);
        printf("knee %-10s closed-loop 1 ms step: isometric %.1f ns (%.1f ns/internal step), "
               "knee %.1f ns (%.1f ns/internal step), ratio %.2f; protocol 3000 ms eval: "
               "isometric %.1f us, knee %.1f us, ratio %.2f%s\n",
               models[m], iso, s_iso, knee, s_knee, knee / iso, eiso, eknee, eknee / eiso,
               sink > 0 ? "" : " ");
        char name[64];
        snprintf(name, sizeof name, "knee_%s_loop_step_ratio", models[m]);
        bench_figure(name, knee / iso, "x");
        snprintf(name, sizeof name, "knee_%s_loop_step", models[m]);
        bench_figure(name, knee, "ns");
    }
    fes_train_free(tr);
    return 0;
}
