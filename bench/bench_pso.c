/*
 * bench_pso.c - figures (not thresholds) for the PSO minimizer: the cost of
 * its own machinery per particle update, the paper's budget on Rosenbrock
 * 4-D for each variant, the stability margin of each variant's
 * coefficients, the success rates of the test battery over 100 seeds, and
 * the gain of parallel evaluation on an expensive cost.
 *
 * Output: one `name: value unit` line per figure.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fes/pso.h"

#define PI 3.14159265358979323846
#define MAX_DIM 10

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* ---- cost functions; ctx points to the dimension ---- */

static int linear(const double *x, void *ctx, double *f)
{
    (void)ctx;
    *f = x[0];
    return 0;
}

static int sphere(const double *x, void *ctx, double *f)
{
    size_t dim = *(const size_t *)ctx;
    double s = 0;
    for (size_t d = 0; d < dim; d++)
        s += x[d] * x[d];
    *f = s;
    return 0;
}

static int rosenbrock(const double *x, void *ctx, double *f)
{
    size_t dim = *(const size_t *)ctx;
    double s = 0;
    for (size_t d = 0; d + 1 < dim; d++) {
        double a = x[d + 1] - x[d] * x[d], b = 1.0 - x[d];
        s += 100.0 * a * a + b * b;
    }
    *f = s;
    return 0;
}

static int rastrigin(const double *x, void *ctx, double *f)
{
    size_t dim = *(const size_t *)ctx;
    double s = 10.0 * (double)dim;
    for (size_t d = 0; d < dim; d++)
        s += x[d] * x[d] - 10.0 * cos(2.0 * PI * x[d]);
    *f = s;
    return 0;
}

static int ackley(const double *x, void *ctx, double *f)
{
    size_t dim = *(const size_t *)ctx;
    double s1 = 0, s2 = 0, n = (double)dim;
    for (size_t d = 0; d < dim; d++) {
        s1 += x[d] * x[d];
        s2 += cos(2.0 * PI * x[d]);
    }
    *f = -20.0 * exp(-0.2 * sqrt(s1 / n)) - exp(s2 / n) + 20.0 + exp(1.0);
    return 0;
}

/* An expensive cost (a few tens of microseconds), to show parallel gain. */
static int slow_sphere(const double *x, void *ctx, double *f)
{
    double acc = 0;
    for (int k = 0; k < 20000; k++)
        acc += sin(1e-3 * (double)k + x[0]) * 1e-12;
    sphere(x, ctx, f);
    *f += acc * 0.0;
    return 0;
}

typedef struct setup {
    const char *name;
    fes_cost_fn cost;
    size_t dim, n_particles, max_iter;
    double lo, hi, xstar;
} setup;

static fes_pso *make(const setup *s, fes_pso_variant v, size_t *dim_ctx, fes_pso_options *o)
{
    double lb[MAX_DIM], ub[MAX_DIM];
    for (size_t d = 0; d < s->dim; d++) {
        lb[d] = s->lo;
        ub[d] = s->hi;
    }
    fes_pso_options_init_variant(o, v);
    o->max_iter = s->max_iter;
    *dim_ctx = s->dim;
    fes_pso *p = fes_pso_alloc(s->n_particles, s->dim);
    if (!p || fes_pso_set(p, s->cost, dim_ctx, lb, ub, o) != FES_OK) {
        fprintf(stderr, "bench_pso: cannot set up %s\n", s->name);
        exit(1);
    }
    return p;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* The machinery alone: a cost that reads one number. */
static void bench_overhead(void)
{
    setup s = {"linear10d", linear, 10, 20, 5000, -1.0, 1.0, 0.0};
    size_t dim;
    fes_pso_options o;
    fes_pso *p = make(&s, FES_PSO_CONSTRICTION, &dim, &o);
    double t0 = now_s();
    fes_pso_run(p);
    double t = now_s() - t0;
    double evals = (double)fes_pso_get_evals(p);
    printf("overhead_evals_per_s: %.4g evals/s\n", evals / t);
    printf("overhead_per_particle_update: %.1f ns\n", 1e9 * t / evals);
    printf("overhead_per_coordinate_update: %.2f ns\n", 1e9 * t / (evals * (double)s.dim));
    fes_pso_free(p);
}

/* The paper's budget: 10 runs x 10 particles x 100 iterations. */
static void bench_paper_budget(void)
{
    enum { RUNS = 10 };
    setup s = {"rosenbrock4d", rosenbrock, 4, 10, 100, -2.048, 2.048, 1.0};
    for (int v = 0; v < FES_PSO_VARIANT_COUNT; v++) {
        size_t dim;
        fes_pso_options o;
        fes_pso *p = make(&s, (fes_pso_variant)v, &dim, &o);
        double xr[RUNS * 4], fr[RUNS], mean[4], sd[4];
        double t0 = now_s();
        fes_pso_multi(p, RUNS, 1, xr, fr, mean, sd);
        double t = now_s() - t0;
        double fmean = 0;
        for (int k = 0; k < RUNS; k++)
            fmean += fr[k] / RUNS;
        qsort(fr, RUNS, sizeof fr[0], cmp_double);
        const char *name = fes_pso_variant_name((fes_pso_variant)v);
        printf("rosenbrock4d_10x10x100_%s_time: %.3f ms\n", name, 1e3 * t);
        printf("rosenbrock4d_10x10x100_%s_f_mean: %.4g\n", name, fmean);
        printf("rosenbrock4d_10x10x100_%s_f_median: %.4g\n", name,
               0.5 * (fr[RUNS / 2 - 1] + fr[RUNS / 2]));
        printf("rosenbrock4d_10x10x100_%s_f_best: %.4g\n", name, fr[0]);
        fes_pso_free(p);
    }
}

/* Poli (2009): order-2 stable iff c1 + c2 < 24 (1 - w^2) / (7 - 5 w). */
static void bench_stability(void)
{
    for (int v = 0; v < FES_PSO_VARIANT_COUNT; v++) {
        fes_pso_options o;
        fes_pso_options_init_variant(&o, (fes_pso_variant)v);
        const char *name = fes_pso_variant_name((fes_pso_variant)v);
        const double ws[2] = {o.w, o.w_end};
        for (int k = 0; k < (o.w == o.w_end ? 1 : 2); k++) {
            double bound = 24.0 * (1.0 - ws[k] * ws[k]) / (7.0 - 5.0 * ws[k]);
            printf("stability_%s_w%.4g_c1+c2: %.5g (bound %.5g, %s)\n", name, ws[k],
                   o.c1 + o.c2, bound, o.c1 + o.c2 < bound ? "inside" : "outside");
        }
    }
}

/* The test battery's problems over seeds 1..100: how many reach f <= ftol,
 * and the worst value and distance to x* among them all. */
static void bench_battery(void)
{
    const setup battery[] = {
        {"sphere5d_20x200", sphere, 5, 20, 200, -5.12, 5.12, 0.0},
        {"rosenbrock2d_20x300", rosenbrock, 2, 20, 300, -5.0, 10.0, 1.0},
        {"rosenbrock3d_30x1000", rosenbrock, 3, 30, 1000, -2.048, 2.048, 1.0},
        {"rosenbrock4d_40x1000", rosenbrock, 4, 40, 1000, -2.048, 2.048, 1.0},
        {"rastrigin2d_20x200", rastrigin, 2, 20, 200, -5.12, 5.12, 0.0},
        {"ackley3d_20x300", ackley, 3, 20, 300, -32.768, 32.768, 0.0},
        {"ackley5d_20x300", ackley, 5, 20, 300, -32.768, 32.768, 0.0},
    };
    const double ftol[] = {1e-8, 1e-3, 1e-3, 1e-2, 1e-6, 1e-6, 1e-6};
    enum { SEEDS = 100 };
    for (int v = 0; v < FES_PSO_VARIANT_COUNT; v++) {
        const char *vname = fes_pso_variant_name((fes_pso_variant)v);
        for (size_t b = 0; b < sizeof battery / sizeof battery[0]; b++) {
            const setup *s = &battery[b];
            size_t dim;
            fes_pso_options o;
            fes_pso *p = make(s, (fes_pso_variant)v, &dim, &o);
            static double xr[SEEDS * MAX_DIM], fr[SEEDS];
            fes_pso_multi(p, SEEDS, 1, xr, fr, NULL, NULL);
            size_t ok = 0;
            double fworst = 0, xerr = 0;
            for (size_t k = 0; k < SEEDS; k++) {
                ok += fr[k] <= ftol[b];
                fworst = fworst > fr[k] ? fworst : fr[k];
                for (size_t d = 0; d < s->dim; d++)
                    xerr = fmax(xerr, fabs(xr[k * s->dim + d] - s->xstar));
            }
            printf("battery_%s_%s_success_f<=%.0e: %zu/%d seeds\n", vname, s->name, ftol[b],
                   ok, SEEDS);
            printf("battery_%s_%s_f_worst: %.3g\n", vname, s->name, fworst);
            printf("battery_%s_%s_x_err_worst: %.3g\n", vname, s->name, xerr);
            fes_pso_free(p);
        }
    }
}

static void bench_threads(void)
{
    setup s = {"slow_sphere", slow_sphere, 4, 16, 20, -5.0, 5.0, 0.0};
    double best[2], t[2];
    const size_t threads[2] = {1, 2};
    for (int k = 0; k < 2; k++) {
        size_t dim;
        fes_pso_options o;
        fes_pso *p = make(&s, FES_PSO_CONSTRICTION, &dim, &o);
        o.n_threads = threads[k];
        double lb[4] = {-5, -5, -5, -5}, ub[4] = {5, 5, 5, 5};
        fes_pso_set(p, s.cost, &dim, lb, ub, &o);
        double t0 = now_s();
        fes_pso_run(p);
        t[k] = now_s() - t0;
        fes_pso_get_best(p, NULL, &best[k]);
        printf("slow_cost_16x20_threads%zu_time: %.1f ms\n", threads[k], 1e3 * t[k]);
        fes_pso_free(p);
    }
    printf("slow_cost_speedup_2_threads: %.2f x\n", t[0] / t[1]);
    printf("slow_cost_same_result_1_vs_2_threads: %s\n",
           memcmp(&best[0], &best[1], sizeof best[0]) == 0 ? "yes" : "no");
}

int main(void)
{
    bench_overhead();
    bench_paper_budget();
    bench_stability();
    bench_battery();
    bench_threads();
    return 0;
}
