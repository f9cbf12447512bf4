/*
 * bench_util.h - timing helpers for the benchmarks: a monotonic clock, the
 * best (smallest) and the median of repeated batches, and figure lines.
 *
 * The machines are shared and noisy: other work only ever adds time, so the
 * best of several batches is the figure that estimates the code's own cost
 * (the median is printed beside it in the human lines).
 *
 * Every figure is also printed as one `name: value unit` line; scripts/bench.sh
 * compares those with bench/baseline.tsv and prints the ratio.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_BENCH_UTIL_H
#define FES_BENCH_UTIL_H

#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static inline double bench_now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int bench_cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Median of n values (sorts v in place). */
static inline double bench_median(double *v, size_t n)
{
    qsort(v, n, sizeof *v, bench_cmp);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/* Smallest of n values. */
static inline double bench_best(const double *v, size_t n)
{
    double b = v[0];
    for (size_t i = 1; i < n; i++)
        if (v[i] < b)
            b = v[i];
    return b;
}

/* One figure for scripts/bench.sh: `name: value unit`. */
static inline void bench_figure(const char *name, double value, const char *unit)
{
    printf("%s: %.6g %s\n", name, value, unit);
}

#endif
