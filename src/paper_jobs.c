/*
 * paper_jobs.c - the jobs of a `fes paper` run side by side on the cores
 * (fes/paper.h): each thread of an OpenMP team takes the next job whose
 * needs are done, in a fixed order. A job computes what it would alone (a
 * fit on one thread, a tuning one serial swarm, the same seeds), so the
 * results do not depend on the threads or on the order they ran in.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include "fes/paper.h"

#include <time.h>

#ifdef _OPENMP
#define JOBS_OMP(x) _Pragma(x)
#else
#define JOBS_OMP(x)
#endif

enum { N_JOBS = FES_PAPER_N_JOBS };

static const int job_order[N_JOBS] = {
    FES_PAPER_JOB_FIT_DEFAULT4,
    FES_PAPER_JOB_FIT_OUTPUTS,
    FES_PAPER_JOB_FIT_PAPER4,
    FES_PAPER_JOB_FIT_DEFAULT5,
    FES_PAPER_JOB_CASE + FES_PAPER_CASE_PAPER,
    FES_PAPER_JOB_CASE + FES_PAPER_CASE_DEFAULT,
    FES_PAPER_JOB_CASE + FES_PAPER_CASE_PAPER_T30,
    FES_PAPER_JOB_CASE + FES_PAPER_CASE_DEFAULT_T30,
    FES_PAPER_JOB_FIT_PAPER5,
    FES_PAPER_JOB_CASE + FES_PAPER_CASE_PAPER_TRAPEZOID,
    FES_PAPER_JOB_CASE + FES_PAPER_CASE_DEFAULT_TRAPEZOID};

enum { JOB_WAITING, JOB_RUNNING, JOB_DONE };

typedef struct jobs {
    fes_paper_job_fn run;
    void *ctx;
    int state[N_JOBS];
    int *rc;        /* the caller's: 0, or the job's failure */
    int failed;     /* a job failed: start no other */
} jobs;

/* The jobs j needs done first (a bit per job). */
static unsigned job_needs(int j)
{
    if (j == FES_PAPER_JOB_FIT_OUTPUTS)
        return 1u << FES_PAPER_JOB_FIT_DEFAULT4 | 1u << FES_PAPER_JOB_FIT_PAPER4 |
               1u << FES_PAPER_JOB_FIT_DEFAULT5;
    if (j >= FES_PAPER_JOB_CASE)
        return 1u << FES_PAPER_JOB_FIT_DEFAULT4;
    return 0;
}

/* Under the lock: the next job to run, -1 when none is left to start, -2
 * when those left wait for running ones. */
static int take_job(jobs *S)
{
    int waiting = 0;
    for (int k = 0; k < N_JOBS; k++) {
        int j = job_order[k];
        if (S->state[j] != JOB_WAITING)
            continue;
        if (S->failed) {
            S->state[j] = JOB_DONE; /* not started: the run fails anyway */
            continue;
        }
        unsigned need = job_needs(j);
        int ready = 1;
        for (int d = 0; d < N_JOBS; d++)
            if (need & 1u << d)
                ready &= S->state[d] == JOB_DONE;
        if (ready) {
            S->state[j] = JOB_RUNNING;
            return j;
        }
        waiting = 1;
    }
    return waiting ? -2 : -1;
}

/* Each thread takes the next ready job until none is left. */
static void work(jobs *S)
{
    for (;;) {
        int j;
        JOBS_OMP("omp critical(fes_paper_jobs)")
        j = take_job(S);
        if (j == -1)
            return;
        if (j == -2) {
            /* only while the first fit runs, on a machine with more threads
             * than independent jobs */
            struct timespec ts = {0, 500000};
            nanosleep(&ts, NULL);
            continue;
        }
        int rc = S->run(S->ctx, j);
        JOBS_OMP("omp critical(fes_paper_jobs)")
        {
            S->rc[j] = rc;
            S->state[j] = JOB_DONE;
            if (rc != 0)
                S->failed = 1;
        }
    }
}

int fes_paper_jobs_run(fes_paper_job_fn run, void *ctx, int rc[FES_PAPER_N_JOBS])
{
    jobs S = {.run = run, .ctx = ctx, .rc = rc};
    for (int j = 0; j < N_JOBS; j++)
        rc[j] = 0;
    JOBS_OMP("omp parallel")
    work(&S);
    /* the first failure in the order of the steps is the one reported */
    for (int j = 0; j < N_JOBS; j++)
        if (rc[j] != 0)
            return rc[j];
    return 0;
}
