/*
 * plot.c - see plot.h. gnuplot runs as a child process on a saved script,
 * so a figure can always be remade from its .gp file; several may run at
 * once (plot_start, plot_finish).
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include "plot.h"

#include "fes/io.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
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

const char *plot_kind(const char *path)
{
    const char *dot = strrchr(path, '.');
    if (!dot || strchr(dot, '/'))
        return NULL;
    if (strcasecmp(dot, ".png") == 0)
        return "png";
    if (strcasecmp(dot, ".svg") == 0)
        return "svg";
    return NULL;
}

void plot_script_path(const char *path, char *buf, size_t n)
{
    const char *dot = strrchr(path, '.');
    int stem = dot ? (int)(dot - path) : (int)strlen(path);
    snprintf(buf, n, "%.*s.gp", stem, path);
}

/* Write s as a gnuplot single-quoted string ('' stands for '). */
static void gp_quote(FILE *f, const char *s)
{
    fputc('\'', f);
    for (; *s; s++) {
        if (*s == '\'')
            fputc('\'', f);
        fputc(*s, f);
    }
    fputc('\'', f);
}

int plot_file(const char *path, int width, int height, const char *data, const char *body,
              char *why, size_t n)
{
    const char *kind = plot_kind(path);
    char script[4200];
    if (!kind) {
        snprintf(why, n, "%s: a figure must end in .png or .svg", path);
        return -1;
    }
    plot_script_path(path, script, sizeof script);
    const char *base = strrchr(path, '/');
    base = base ? base + 1 : path;
    fes_ofile gp;
    fes_error err;
    if (fes_ofile_open(&gp, script, &err) < 0) {
        snprintf(why, n, "%s", err.msg);
        return -1;
    }
    const char *sbase = strrchr(script, '/');
    fprintf(gp.fp, "# made by fes: `gnuplot %s` in this directory remakes %s\n",
            sbase ? sbase + 1 : script, base);
    fputs("if (!exists('fes_out')) fes_out = ", gp.fp);
    gp_quote(gp.fp, base);
    fputs("\nset encoding utf8\n", gp.fp);
    if (strcmp(kind, "svg") == 0)
        fprintf(gp.fp, "set terminal svg size %d,%d dynamic font 'Helvetica,13' background "
                       "rgb 'white'\n", width, height);
    else
        fprintf(gp.fp, "set terminal pngcairo size %d,%d font 'Helvetica,11' background "
                       "rgb 'white'\n", width, height);
    fputs("set output fes_out\nset termoption noenhanced\nset grid lc rgb '#e0e0e0'\n"
          "set border lc rgb '#404040'\n", gp.fp);
    fputs(data, gp.fp);
    fputs(body, gp.fp);
    fputs("\nunset output\n", gp.fp);
    if (fes_ofile_commit(&gp, &err) < 0) {
        snprintf(why, n, "%s", err.msg);
        return -1;
    }
    if (!plot_available()) {
        snprintf(why, n, "no gnuplot with the %s terminal: wrote %s; run gnuplot on it to draw %s",
                 kind, script, path);
        return 1;
    }
    /* gnuplot draws into the temporary file of an fes_ofile, which the
     * commit then renames: no half-drawn figure under the user's name */
    fes_ofile img;
    if (fes_ofile_open(&img, path, &err) < 0) {
        snprintf(why, n, "%s", err.msg);
        return -1;
    }
    char *arg = NULL;
    size_t alen = 0;
    FILE *m = open_memstream(&arg, &alen);
    if (!m) {
        fes_ofile_abort(&img);
        snprintf(why, n, "out of memory");
        return -1;
    }
    fputs("fes_out = ", m);
    gp_quote(m, img.is_stdout ? "/dev/stdout" : (img.tmp[0] ? img.tmp : path));
    fclose(m);
    fflush(img.fp);
    pid_t pid = fork();
    if (pid == 0) {
        FILE *devnull = freopen("/dev/null", "w", stdout);
        (void)devnull;
        execlp("gnuplot", "gnuplot", "-e", arg, script, (char *)NULL);
        _exit(127);
    }
    free(arg);
    int st = 0;
    if (pid < 0 || waitpid(pid, &st, 0) < 0 || !WIFEXITED(st) || WEXITSTATUS(st) != 0) {
        fes_ofile_abort(&img);
        snprintf(why, n, "gnuplot failed on %s (exit %d)", script,
                 pid > 0 && WIFEXITED(st) ? WEXITSTATUS(st) : -1);
        return -1;
    }
    if (fes_ofile_commit(&img, &err) < 0) {
        snprintf(why, n, "%s", err.msg);
        return -1;
    }
    return 0;
}
