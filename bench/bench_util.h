/*
 * bench_util.h - timing helpers for the benchmarks: a monotonic clock and
 * the median of repeated batches (the machines are shared and noisy, so a
 * median of several batches is what is reported).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_BENCH_UTIL_H
#define FES_BENCH_UTIL_H

#define _POSIX_C_SOURCE 200809L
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

#endif
