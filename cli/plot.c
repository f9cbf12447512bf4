/*
 * plot.c - see plot.h. gnuplot runs as a child process on a saved script,
 * so a figure can always be remade from its .gp file; several may run at
 * once (plot_start, plot_finish), or a pool of gnuplots draws many
 * (plot_pool_*).
 *
 * SPDX-License-Identifier: MIT
 */
#define _GNU_SOURCE /* SOCK_CLOEXEC */
#include "plot.h"
#include "cli.h"

#include "fes/io.h"
#include "fes/text.h"

#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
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

/* A figure's name is the stem of its files and of a `load` command: letters,
 * digits, '_', '-' and '.', at most 60 (the library's names, never a user's
 * text, which goes through fes_text_gp_write). 0, or -1 with why. */
static int check_name(const char *name, char *why, size_t n)
{
    size_t len = strlen(name);
    int ok = len > 0 && len <= 60;
    for (const char *c = name; ok && *c; c++)
        ok = (*c >= 'a' && *c <= 'z') || (*c >= 'A' && *c <= 'Z') || (*c >= '0' && *c <= '9') ||
             *c == '_' || *c == '-' || *c == '.';
    if (!ok)
        snprintf(why, n, "figure name '%.60s': letters, digits, '_', '-', '.' only", name);
    return ok ? 0 : -1;
}

/* DIR/NAME.gp: the figure's script, drawing NAME.svg then NAME.png. */
static int write_script(const char *dir, const char *name, int width, int height,
                        const char *body, char *why, size_t n)
{
    char out[80];
    if (check_name(name, why, n) < 0)
        return -1;
    snprintf(out, sizeof out, "%s.%%s", name);
    size_t len = strlen(dir) + strlen(name) + 5;
    char *path = malloc(len);
    if (!path) {
        snprintf(why, n, "out of memory");
        return -1;
    }
    snprintf(path, len, "%s/%s.gp", dir, name);
    FILE *f = fopen(path, "w");
    if (!f) {
        snprintf(why, n, "cannot write %s", path);
        free(path);
        return -1;
    }
    fprintf(f,
            "# %s: made by fes; edit and run `gnuplot %s.gp` to remake %s.svg and %s.png\n"
            "do for [fmt in \"svg png\"] {\n"
            "  reset\n"
            "  set encoding utf8\n"
            "  set datafile separator ','\n"
            "  if (fmt eq \"svg\") {\n"
            "    set terminal svg size %d,%d dynamic font 'Helvetica,13' background rgb 'white'\n"
            "  } else {\n"
            "    set terminal pngcairo size %d,%d font 'Helvetica,11' background rgb 'white'\n"
            "  }\n"
            "  set output sprintf(",
            name, name, name, name, width, height, width, height);
    fes_text_gp_write(f, out);
    fprintf(f, ", fmt)\n%s\n  unset output\n}\n", body);
    int rc = 0;
    if (fclose(f) != 0) {
        snprintf(why, n, "cannot write %s", path);
        rc = -1;
    }
    free(path);
    return rc;
}

int plot_start(const char *dir, const char *name, int width, int height, const char *body,
               plot_job *job, char *why, size_t n)
{
    char script[512];
    job->pid = -1;
    snprintf(script, sizeof script, "%s.gp", name);
    if (write_script(dir, name, width, height, body, why, n) < 0)
        return -1;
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

/* plot_file with the script's path (FILE.gp) in script. */
static int plot_file_as(const char *path, const char *script, int width, int height,
                        const char *data, const char *body, char *why, size_t n)
{
    const char *kind = plot_kind(path);
    if (!kind) {
        snprintf(why, n, "%s: a figure must end in .png or .svg", path);
        return -1;
    }
    if (!fes_text_gp_exact(path)) {
        /* gnuplot would draw to a name that differs from it */
        snprintf(why, n, "a figure's path must be UTF-8 without control characters");
        return -1;
    }
    const char *base = strrchr(path, '/');
    base = base ? base + 1 : path;
    fes_ofile gp;
    fes_error err;
    if (fes_ofile_open(&gp, script, &err) < 0) {
        snprintf(why, n, "%s", err.msg);
        return -1;
    }
    const char *sbase = strrchr(script, '/');
    /* the names in the comment quoted too: a new line in a user's file name
     * would otherwise end the comment */
    fputs("# made by fes: `gnuplot ", gp.fp);
    fes_text_gp_write(gp.fp, sbase ? sbase + 1 : script);
    fputs("` in this directory remakes ", gp.fp);
    fes_text_gp_write(gp.fp, base);
    fputs("\nif (!exists('fes_out')) fes_out = ", gp.fp);
    fes_text_gp_write(gp.fp, base);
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
    fes_text_gp_write(m, img.is_stdout ? "/dev/stdout" : (img.tmp[0] ? img.tmp : path));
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

int plot_file(const char *path, int width, int height, const char *data, const char *body,
              char *why, size_t n)
{
    size_t len = strlen(path) + 4; /* FILE.gp is at most 3 bytes longer */
    char *script = malloc(len);
    if (!script) {
        snprintf(why, n, "out of memory");
        return -1;
    }
    plot_script_path(path, script, len);
    int rc = plot_file_as(path, script, width, height, data, body, why, n);
    free(script);
    return rc;
}

int plot_file_report(const char *cmd, const char *opt, const char *path, int width, int height,
                     const char *data, const char *body)
{
    char why[4400];
    int rc = plot_file(path, width, height, data, body, why, sizeof why);
    if (rc < 0) {
        cli_msg(cmd, "%s %s: %s", opt, path, why);
        return FES_EXIT_FAIL;
    }
    if (rc > 0)
        cli_msg(cmd, "warning: %s", why);
    return 0;
}

/* ---- a pool of gnuplot processes ---- */

#define POOL_MAX_WORKERS 8
#define POOL_MAX_FIGURES 64

/* Each figure's ack says whether gnuplot raised an error while loading it;
 * after one, a multiplot left open would break the next figure. */
static const char pool_hello[] = "set print '-'\n"
                                 "set terminal svg\n"
                                 "print sprintf('fes-ready %d', GPVAL_ERRNO)\n"
                                 "reset errors\n";
static const char pool_after[] = "print sprintf('fes-drawn %d', GPVAL_ERRNO)\n"
                                 "if (GPVAL_ERRNO) { unset multiplot; unset output }\n"
                                 "reset errors\n";

enum { W_STARTING, W_READY, W_NO_SVG, W_GONE };

typedef struct pool_worker {
    long pid;        /* the gnuplot child, or -1 once reaped */
    int fd;          /* our end of its standard input and output, or -1 */
    int state;       /* W_*: W_GONE once its output ended */
    int status;      /* exit status once reaped (-1: killed; 127: could not start) */
    size_t acked;    /* figures it answered for */
    double waiting;  /* the cost of those handed to it and not answered for */
    char line[128];  /* a partial line of its output */
    size_t len;
} pool_worker;

typedef struct pool_figure {
    char name[64];
    size_t worker;
    double cost;
    int drawn;       /* -1 waiting, 0 failed, 1 drawn */
} pool_figure;

struct plot_pool {
    char *dir;       /* the figures' directory (a copy) */
    char **env;      /* the workers' environment */
    size_t n;
    pool_worker w[POOL_MAX_WORKERS];
    pool_figure fig[POOL_MAX_FIGURES];
    size_t n_fig;
    int available;   /* -1 not asked yet */
};

static int send_all(pool_worker *w, const char *s, size_t len)
{
    while (len > 0 && w->fd >= 0) {
        ssize_t k = send(w->fd, s, len, MSG_NOSIGNAL);
        if (k < 0 && errno == EINTR)
            continue;
        if (k <= 0)
            return -1; /* it is gone: its figures fail when it is reaped */
        s += k;
        len -= (size_t)k;
    }
    return w->fd >= 0 ? 0 : -1;
}

static void start_worker(plot_pool *pp, pool_worker *w)
{
    int sv[2];
    w->pid = -1;
    w->fd = -1;
    w->status = 127; /* as a gnuplot that cannot be run */
    w->state = W_GONE;
    if (socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) < 0)
        return;
    pid_t pid = fork();
    if (pid == 0) {
        /* commands on stdin, its answers on stdout: one socket, which unlike a
         * pipe lets the parent write to a dead child without SIGPIPE */
        if (chdir(pp->dir) != 0 || dup2(sv[1], 0) < 0 || dup2(sv[1], 1) < 0)
            _exit(126);
        char *argv[] = {"gnuplot", NULL};
        execvpe("gnuplot", argv, pp->env ? pp->env : environ);
        _exit(127);
    }
    close(sv[1]);
    if (pid < 0) {
        close(sv[0]);
        return;
    }
    w->pid = (long)pid;
    w->fd = sv[0];
    w->state = W_STARTING;
    send_all(w, pool_hello, sizeof pool_hello - 1);
}

/* Its next answer: "fes-ready E" or "fes-drawn E" (E is gnuplot's error
 * number, 0 for none). */
static void on_line(plot_pool *pp, size_t wi, const char *line)
{
    pool_worker *w = &pp->w[wi];
    int e;
    if (sscanf(line, "fes-ready %d", &e) == 1) {
        if (w->state == W_STARTING)
            w->state = e == 0 ? W_READY : W_NO_SVG;
    } else if (sscanf(line, "fes-drawn %d", &e) == 1) {
        size_t k = 0;
        for (size_t i = 0; i < pp->n_fig; i++)
            if (pp->fig[i].worker == wi && k++ == w->acked) {
                pp->fig[i].drawn = e == 0;
                w->waiting -= pp->fig[i].cost;
                break;
            }
        w->acked++;
    }
}

/* Read what worker wi has said; block: wait for at least one byte or the
 * end. Its end of output makes it W_GONE and closes our end. */
static void pump(plot_pool *pp, size_t wi, int block)
{
    pool_worker *w = &pp->w[wi];
    char buf[512];
    for (;;) {
        if (w->fd < 0)
            return;
        ssize_t k = recv(w->fd, buf, sizeof buf, block ? 0 : MSG_DONTWAIT);
        if (k < 0 && errno == EINTR)
            continue;
        if (k < 0)
            return; /* nothing more for now */
        if (k == 0) {
            close(w->fd);
            w->fd = -1;
            w->state = W_GONE;
            return;
        }
        for (ssize_t i = 0; i < k; i++) {
            if (buf[i] == '\n') {
                w->line[w->len] = '\0';
                on_line(pp, wi, w->line);
                w->len = 0;
            } else if (w->len + 1 < sizeof w->line) {
                w->line[w->len++] = buf[i];
            }
        }
        block = 0;
    }
}

static void reap(pool_worker *w)
{
    if (w->pid < 0)
        return;
    int st;
    pid_t r;
    while ((r = waitpid((pid_t)w->pid, &st, 0)) < 0 && errno == EINTR)
        ;
    w->status = r > 0 && WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    w->pid = -1;
}

/*
 * Our environment, with glibc's malloc told to keep freed memory: each PNG
 * is drawn on a fresh image of width x height x 4 bytes (6 MB for Fig. 5),
 * which glibc would map and unmap every time, and each of its pages then
 * costs a page fault (about half of a process's faults and a tenth of its
 * time over the eight figures). Kept from the first figure to the next,
 * the pages are faulted once. The drawing does not change. A
 * GLIBC_TUNABLES of the user's own is left as it is.
 */
static char **worker_env(void)
{
    static char tunables[] = "GLIBC_TUNABLES=glibc.malloc.mmap_threshold=268435456:"
                             "glibc.malloc.trim_threshold=1073741824";
    size_t n = 0;
    for (char **e = environ; *e; e++) {
        if (strncmp(*e, "GLIBC_TUNABLES=", 15) == 0)
            return NULL;
        n++;
    }
    char **env = malloc((n + 2) * sizeof *env);
    if (!env)
        return NULL;
    memcpy(env, environ, n * sizeof *env);
    env[n] = tunables;
    env[n + 1] = NULL;
    return env;
}

plot_pool *plot_pool_open(const char *dir, size_t n)
{
    plot_pool *pp = calloc(1, sizeof *pp);
    if (!pp)
        return NULL;
    pp->env = worker_env();
    if (!(pp->dir = malloc(strlen(dir) + 1))) {
        free(pp->env);
        free(pp);
        return NULL;
    }
    memcpy(pp->dir, dir, strlen(dir) + 1);
    pp->n = n < 1 ? 1 : n > POOL_MAX_WORKERS ? POOL_MAX_WORKERS : n;
    pp->available = -1;
    for (size_t i = 0; i < pp->n; i++)
        start_worker(pp, &pp->w[i]);
    return pp;
}

int plot_pool_available(plot_pool *pp)
{
    if (pp->available >= 0)
        return pp->available;
    /* As plot_available: gnuplot is missing if it cannot be run (127) or
     * has no svg terminal. One that runs and then fails is there: its
     * figures fail. */
    int any = 0;
    for (size_t i = 0; i < pp->n; i++) {
        pool_worker *w = &pp->w[i];
        while (w->state == W_STARTING)
            pump(pp, i, 1);
        if (w->state == W_GONE && w->pid >= 0)
            reap(w);
        if (w->state == W_READY || (w->state == W_GONE && w->status != 127))
            any = 1;
    }
    pp->available = any;
    return any;
}

int plot_pool_draw(plot_pool *pp, const char *name, int width, int height, const char *body,
                   double cost, char *why, size_t n)
{
    if (pp->n_fig == POOL_MAX_FIGURES) {
        snprintf(why, n, "more than %d figures", POOL_MAX_FIGURES);
        return -1;
    }
    if (write_script(pp->dir, name, width, height, body, why, n) < 0)
        return -1;
    /* the least work waiting, among the processes that answered */
    size_t best = 0;
    double best_w = (double)INFINITY;
    for (size_t i = 0; i < pp->n; i++) {
        pump(pp, i, 0);
        pool_worker *w = &pp->w[i];
        double load = w->state == W_READY      ? w->waiting
                      : w->state == W_STARTING ? 1e300
                                               : (double)INFINITY;
        if (load < best_w) {
            best_w = load;
            best = i;
        }
    }
    pool_figure *f = &pp->fig[pp->n_fig++];
    snprintf(f->name, sizeof f->name, "%s", name);
    f->worker = best;
    f->cost = cost;
    f->drawn = -1;
    pool_worker *w = &pp->w[best];
    w->waiting += cost;
    char cmd[160], script[80];
    snprintf(script, sizeof script, "%s.gp", name);
    int k = snprintf(cmd, sizeof cmd, "load ");
    k += (int)fes_text_gp_quote(cmd + k, sizeof cmd - (size_t)k, script);
    k += snprintf(cmd + k, sizeof cmd - (size_t)k, "\n");
    if (send_all(w, cmd, (size_t)k) == 0)
        send_all(w, pool_after, sizeof pool_after - 1);
    return 0;
}

void plot_pool_finish(plot_pool *pp)
{
    for (size_t i = 0; i < pp->n; i++)
        if (pp->w[i].fd >= 0)
            shutdown(pp->w[i].fd, SHUT_WR); /* gnuplot ends at the end of its input */
    for (size_t i = 0; i < pp->n; i++) {
        while (pp->w[i].fd >= 0)
            pump(pp, i, 1);
        reap(&pp->w[i]);
    }
}

int plot_pool_figure(const plot_pool *pp, const char *name, char *why, size_t n)
{
    for (size_t i = 0; i < pp->n_fig; i++) {
        const pool_figure *f = &pp->fig[i];
        if (strcmp(f->name, name) != 0)
            continue;
        if (f->drawn == 1)
            return 0;
        snprintf(why, n, "gnuplot failed on %s/%s.gp (exit %d)", pp->dir, name,
                 pp->w[f->worker].status);
        return -1;
    }
    snprintf(why, n, "gnuplot was not started on %s/%s.gp", pp->dir, name);
    return -1;
}

void plot_pool_free(plot_pool *pp)
{
    if (!pp)
        return;
    for (size_t i = 0; i < pp->n; i++) {
        pool_worker *w = &pp->w[i];
        if (w->pid >= 0)
            kill((pid_t)w->pid, SIGTERM);
        if (w->fd >= 0)
            close(w->fd);
        w->fd = -1;
        reap(w);
    }
    free(pp->env);
    free(pp->dir);
    free(pp);
}
