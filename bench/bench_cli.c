/*
 * bench_cli.c - the fes command as a process, beside the library's cost of
 * the same work: start-up against an empty process (/bin/true), the long
 * sparsely sampled simulation of docs/benchmarks.md against the library's
 * per-step cost, 6 s of CFT30 (the solve_ivp comparison of
 * bench/lab_identify.py), and `fes identify` with its default method on the
 * embedded virtual subject, and `fes paper` (make run's main job, with
 * its figures).
 *
 * The fes binary is ../fes from this executable (the build tree's layout);
 * the data are under $FES_SRCDIR (scripts/bench.sh sets it). Each figure is
 * the best of several runs (bench_util.h says why).
 *
 * SPDX-License-Identifier: MIT
 */
#include "bench_util.h"

#include <math.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include "fes/sim.h"

/* Wall and CPU (user + system) time [s] of one run of argv, its output
 * thrown away; < 0 if it could not run or failed. The CPU time stands for
 * the wall time of a free machine when other work holds the cores. */
static double children_cpu_s(void)
{
    struct rusage ru;
    getrusage(RUSAGE_CHILDREN, &ru);
    return (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec +
           (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec;
}

static double run_once(char *const argv[], double *cpu)
{
    double c0 = children_cpu_s();
    double t0 = bench_now_s();
    fflush(stdout);
    pid_t pid = fork();
    if (pid < 0)
        return -1;
    if (pid == 0) {
        if (!freopen("/dev/null", "w", stdout) || !freopen("/dev/null", "w", stderr))
            _exit(126);
        execv(argv[0], argv);
        _exit(127);
    }
    int st;
    if (waitpid(pid, &st, 0) < 0 || !WIFEXITED(st) || WEXITSTATUS(st) != 0)
        return -1;
    double t = bench_now_s() - t0;
    *cpu = children_cpu_s() - c0;
    return t;
}

/* Best wall time [s] of n runs, and the best CPU time in *cpu; < 0 if any
 * failed. */
static double run_best(int n, char *const argv[], double *cpu)
{
    double best = INFINITY;
    *cpu = INFINITY;
    for (int i = 0; i < n; i++) {
        double c, t = run_once(argv, &c);
        if (t < 0) {
            fprintf(stderr, "bench_cli: %s failed\n", argv[0]);
            return -1;
        }
        if (t < best)
            best = t;
        if (c < *cpu)
            *cpu = c;
    }
    return best;
}

static double cpu_now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The library's time [s] for the long run: train, play, every sample. */
static double library_long_run(size_t *steps, double *cpu)
{
    fes_params p;
    fes_params_preset("paper", &p);
    double best = INFINITY, sink = 0;
    *cpu = INFINITY;
    for (int b = 0; b < 9; b++) {
        double t0 = bench_now_s(), c0 = cpu_now_s();
        fes_train *tr = fes_train_alloc();
        fes_train_parse(tr, "cft30:600000", NULL, NULL, NULL);
        fes_run r;
        fes_sample row;
        fes_run_init(&r, &p, tr, 0, 1000.0, (double)NAN, NULL);
        while (fes_run_next(&r, &row) == FES_CONTINUE)
            sink += row.force_n;
        *steps = r.sim.n_steps;
        fes_train_free(tr);
        double t = bench_now_s() - t0, c = cpu_now_s() - c0;
        if (t < best)
            best = t;
        if (c < *cpu)
            *cpu = c;
    }
    return sink > 0 ? best : best + 0.0;
}

int main(int argc, char **argv)
{
    (void)argc;
    char fes[4096], out[4096], data[4096];
    const char *slash = strrchr(argv[0], '/');
    int dlen = slash ? (int)(slash - argv[0]) : 1;
    const char *dir = slash ? argv[0] : ".";
    const char *src = getenv("FES_SRCDIR") ? getenv("FES_SRCDIR") : ".";
    snprintf(fes, sizeof fes, "%.*s/../fes", dlen, dir);
    snprintf(out, sizeof out, "%.*s/bench_cli.csv", dlen, dir);
    snprintf(data, sizeof data, "%s/data/virtual-subject/ident_cft80_cft30.csv", src);
    if (access(fes, X_OK) != 0) {
        fprintf(stderr, "bench_cli: no fes at %s\n", fes);
        return 1;
    }

    char *empty[] = {"/bin/true", NULL};
    char *start[] = {fes, "simulate", "--model", "paper", "--train", "cft30:30", "-o",
                     "/dev/null", NULL};
    double c_true, c_start;
    double t_true = run_best(200, empty, &c_true), t_start = run_best(200, start, &c_start);
    printf("cli start-up (fes simulate --model paper --train cft30:30 -o /dev/null): %.2f ms, "
           "/bin/true %.2f ms (best of 200): %+.2f ms (CPU %.2f ms against %.2f ms)\n",
           t_start * 1e3, t_true * 1e3, (t_start - t_true) * 1e3, c_start * 1e3, c_true * 1e3);
    bench_figure("cli_startup_time", t_start * 1e3, "ms");
    bench_figure("cli_startup_over_true", (t_start - t_true) * 1e3, "ms");

    char *longrun[] = {fes, "simulate", "--model", "paper", "--train", "cft30:600000", "--sample",
                       "1000", "-o", out, NULL};
    size_t steps = 0;
    double c_lib, c_long;
    double t_lib = library_long_run(&steps, &c_lib), t_long = run_best(15, longrun, &c_long);
    printf("cli fes simulate --model paper --train cft30:600000 --sample 1000: %.2f ms (best of "
           "15); the library %.2f ms (%zu steps, %.1f ns/step): %.2fx (CPU %.2f ms against "
           "%.2f ms: %.2fx)\n",
           t_long * 1e3, t_lib * 1e3, steps, t_lib * 1e9 / (double)steps, t_long / t_lib,
           c_long * 1e3, c_lib * 1e3, c_long / c_lib);
    bench_figure("cli_long_run_time", t_long * 1e3, "ms");
    bench_figure("cli_long_run_over_library", t_long / t_lib, "x");
    bench_figure("cli_long_run_over_library_cpu", c_long / c_lib, "x");
    /* The process's per-step cost: its CPU time less that of the start-up
     * run (an empty process's exec and exit, which no command avoids, plus
     * fes's own start-up), against the library's. */
    printf("cli long run net of start-up: CPU %.2f ms against the library's %.2f ms: %.2fx\n",
           (c_long - c_start) * 1e3, c_lib * 1e3, (c_long - c_start) / c_lib);
    bench_figure("cli_long_run_net_over_library_cpu", (c_long - c_start) / c_lib, "x");

    char *six[] = {fes, "simulate", "--model", "paper", "--train", "cft30:6000", "-o", out, NULL};
    double c_six, t_six = run_best(50, six, &c_six);
    printf("cli fes simulate --model paper --train cft30:6000 (6001 rows): %.2f ms (best of 50; "
           "CPU %.2f ms)\n",
           t_six * 1e3, c_six * 1e3);
    bench_figure("cli_simulate_6s_time", t_six * 1e3, "ms");

    char *ident[] = {fes, "identify", "--data", data, "--train",
                     "cft80:1000,rest:500,cft30:1000,rest:500", NULL};
    if (access(data, R_OK) == 0) {
        double c_id, t_id = run_best(7, ident, &c_id);
        printf("cli fes identify (default method, virtual subject): %.3f s (best of 7; CPU of "
               "its threads %.3f s)\n",
               t_id, c_id);
        bench_figure("cli_identify_default_time", t_id, "s");
        bench_figure("cli_identify_default_cpu", c_id, "s");
    }

    /* make run's main job, figures included (gnuplot's processes count in
     * the CPU time); skipped without gnuplot, whose figures it waits for */
    char paper_dir[] = "/tmp/fes_bench_paper_XXXXXX";
    if (mkdtemp(paper_dir)) {
        char outdir[sizeof paper_dir + 8];
        snprintf(outdir, sizeof outdir, "%s/out", paper_dir);
        char *paper[] = {fes, "paper", "-q", "--out", outdir, NULL};
        double c_p, t_p = run_best(5, paper, &c_p);
        if (t_p > 0) {
            printf("cli fes paper (make run's job, figures included): %.3f s (best of 5; CPU of "
                   "fes and gnuplot %.3f s)\n",
                   t_p, c_p);
            bench_figure("cli_paper_time", t_p, "s");
            bench_figure("cli_paper_cpu", c_p, "s");
        }
        char rm[sizeof paper_dir + 16];
        snprintf(rm, sizeof rm, "rm -rf '%s'", paper_dir);
        if (system(rm) != 0)
            fprintf(stderr, "bench_cli: could not remove %s\n", paper_dir);
    }
    remove(out);
    return 0;
}
