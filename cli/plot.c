/*
 * plot.c - see plot.h. gnuplot runs as a child process on a saved script,
 * so a figure can always be remade from its .gp file; several may run at
 * once (plot_start, plot_finish).
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include "plot.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

static int spawn_quiet(const char *dir, const char *script, plot_job *job, char *why, size_t n)
{
    snprintf(job->script, sizeof job->script, "%s", script);
    pid_t pid = fork();
    if (pid < 0) {
        job->pid = -1;
        snprintf(why, n, "cannot start gnuplot");
        return -1;
    }
    if (pid == 0) {
        if (chdir(dir) != 0)
            _exit(126);
        /* keep gnuplot's warnings out of our stderr unless it fails */
        FILE *devnull = freopen("/dev/null", "w", stdout);
        (void)devnull;
        execlp("gnuplot", "gnuplot", script, (char *)NULL);
        _exit(127);
    }
    job->pid = (long)pid;
    return 0;
}

int plot_finish(const char *dir, plot_job *job, char *why, size_t n)
{
    if (job->pid < 0) {
        snprintf(why, n, "gnuplot was not started on %s/%s", dir, job->script);
        return -1;
    }
    int st;
    pid_t pid = (pid_t)job->pid;
    job->pid = -1;
    if (waitpid(pid, &st, 0) < 0 || !WIFEXITED(st) || WEXITSTATUS(st) != 0) {
        snprintf(why, n, "gnuplot failed on %s/%s (exit %d)", dir, job->script,
                 WIFEXITED(st) ? WEXITSTATUS(st) : -1);
        return -1;
    }
    return 0;
}

int plot_available(void)
{
    return system("gnuplot -e 'set terminal svg' >/dev/null 2>&1") == 0;
}

int plot_start(const char *dir, const char *name, int width, int height, const char *body,
               plot_job *job, char *why, size_t n)
{
    char path[4096], script[512];
    job->pid = -1;
    snprintf(script, sizeof script, "%s.gp", name);
    snprintf(path, sizeof path, "%s/%s", dir, script);
    FILE *f = fopen(path, "w");
    if (!f) {
        snprintf(why, n, "cannot write %s", path);
        return -1;
    }
    fprintf(f,
            "# %s: made by fes; edit and run `gnuplot %s` to remake %s.svg and %s.png\n"
            "do for [fmt in \"svg png\"] {\n"
            "  reset\n"
            "  set encoding utf8\n"
            "  set datafile separator ','\n"
            "  if (fmt eq \"svg\") {\n"
            "    set terminal svg size %d,%d dynamic font 'Helvetica,13' background rgb 'white'\n"
            "  } else {\n"
            "    set terminal pngcairo size %d,%d font 'Helvetica,11' background rgb 'white'\n"
            "  }\n"
            "  set output sprintf(\"%s.%%s\", fmt)\n"
            "%s\n"
            "  unset output\n"
            "}\n",
            name, script, name, name, width, height, width, height, name, body);
    if (fclose(f) != 0) {
        snprintf(why, n, "cannot write %s", path);
        return -1;
    }
    return spawn_quiet(dir, script, job, why, n);
}

int plot_figure(const char *dir, const char *name, int width, int height, const char *body,
                char *why, size_t n)
{
    plot_job job;
    if (plot_start(dir, name, width, height, body, &job, why, n) < 0)
        return -1;
    return plot_finish(dir, &job, why, n);
}
