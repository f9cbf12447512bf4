/*
 * cmd_paper.c - `fes paper`: reproduce Ben Hmed et al. end to end on the
 * embedded virtual subject (or a user's recordings, --data DIR) and lay
 * our results beside the paper's: report.md, summary.json, the CSV traces
 * and the figures. This file holds the options, the data directory and its
 * manifest, and the staging directory that makes the outputs appear only
 * when the whole run succeeded. It runs the steps (paper_run.c), which fill
 * the typed results (paper_results.h) and start the figures
 * (paper_figures.c) as their data are ready, then the writers of
 * report.md (paper_report.c) and summary.json (paper_summary.c).
 *
 * SPDX-License-Identifier: MIT
 */
#define _XOPEN_SOURCE 700 /* realpath, mkdtemp */
#include <dirent.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "cli.h"
#include "fes/io.h"
#include "fes/manifest.h"
#include "fes/paper.h"
#include "paper.h"

#ifndef FES_DATA_DIR
#define FES_DATA_DIR "data"
#endif
#ifndef FES_INSTALLED_DATA_DIR
#define FES_INSTALLED_DATA_DIR "/usr/local/share/fes/data"
#endif

/* The embedded data set, inside a data directory. */
#define DEFAULT_SUBJECT "virtual-subject"

static const char usage[] =
    "usage: fes paper [--out DIR] [--seed N] [--data DIR] [--runs N] [--iters N] [-q|--quiet]\n"
    "\n"
    "Reproduce the paper end to end: identification of the muscle model (Table 2:\n"
    "the paper's method, 10 PSO runs, mean and sd, beside the default PSO + LM, for\n"
    "both readings of the paper: 4 free parameters (section 3.2, our default) and 5\n"
    "(section 4.2)); validation on the other trains (Fig. 4; MSE, RMSE, R^2); PSO\n"
    "tuning of the PID gains on the identified model over 80, 120 and 150 N (Table 1),\n"
    "in the paper's literal loop and under the default safety limits; the closed\n"
    "loop (Fig. 5 A/B/C, Fig. 6's staircase) in both; and the paper's other\n"
    "readings (pulse period 20 vs 30 ms, Eq. 8's sum vs a trapezoid). Progress goes\n"
    "to stderr; the outputs appear in DIR only when the whole run succeeded.\n"
    "\n"
    "  --out DIR    where to write (default out/paper): report.md, summary.json,\n"
    "               the CSV traces, and each figure as .svg, .png and its gnuplot\n"
    "               script .gp\n"
    "  --seed N     seed of the PSO runs (identification runs N, N+1, ...; tuning N;\n"
    "               default 1)\n"
    "  --data DIR   recordings to use instead of the embedded virtual subject:\n"
    "               DIR/manifest.json lists them (see docs/paper.md), paths relative\n"
    "               to DIR; it may give i_ident_ma, i_max_ma, period_ms and refs\n"
    "               (REF strings: the tuning uses all but the last, the last is\n"
    "               Fig. 6's staircase). Without a truth block it is a user's\n"
    "               subject: no comparison with Table 1 or 2, and without refs\n"
    "               references within the fitted muscle's reach at i_max_ma\n"
    "  --runs N     identification runs per method (default 10, the paper's)\n"
    "  --iters N    PSO iterations per run, identification and tuning (default\n"
    "               100, the paper's); fewer make a quicker, rougher pass\n"
    "  -q, --quiet  no progress on stderr\n"
    "\n"
    "example: fes paper --out out/paper && less out/paper/report.md\n";

/* ---- the data directory ---- */

static int is_dir(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

/* dir/name into out (n bytes); -1 if it does not fit. */
static int path_join(char *out, size_t n, const char *dir, const char *name)
{
    int k = snprintf(out, n, "%s/%s", dir, name);
    return k < 0 || (size_t)k >= n ? -1 : 0;
}

static int has_manifest(const char *dir)
{
    char m[PATH_MAX];
    return path_join(m, sizeof m, dir, "manifest.json") == 0 && access(m, R_OK) == 0;
}

/* The embedded data: beside the executable (a build tree, build/fes next to
 * data/; or an installed prefix, bin/fes next to share/fes/data), then the
 * installed and the source-tree locations compiled in. */
static int find_default_data(char *out, size_t n)
{
    char exe[PATH_MAX];
    char cand[4][PATH_MAX];
    int ok[4] = {0};
    ssize_t k = readlink("/proc/self/exe", exe, sizeof exe - 1);
    if (k > 0) {
        exe[k] = '\0';
        char *slash = strrchr(exe, '/');
        if (slash) {
            *slash = '\0';
            ok[0] = path_join(cand[0], sizeof cand[0], exe, "../data/" DEFAULT_SUBJECT) == 0;
            ok[1] = path_join(cand[1], sizeof cand[1], exe,
                              "../share/fes/data/" DEFAULT_SUBJECT) == 0;
        }
    }
    ok[2] = path_join(cand[2], sizeof cand[2], FES_INSTALLED_DATA_DIR, DEFAULT_SUBJECT) == 0;
    ok[3] = path_join(cand[3], sizeof cand[3], FES_DATA_DIR, DEFAULT_SUBJECT) == 0;
    for (size_t i = 0; i < 4; i++)
        if (ok[i] && has_manifest(cand[i])) {
            char real[PATH_MAX];
            const char *use = realpath(cand[i], real) ? real : cand[i];
            int w = snprintf(out, n, "%s", use);
            return w < 0 || (size_t)w >= n ? -1 : 0;
        }
    return -1;
}

/* ---- the manifest ---- */

/* A file-name-safe short name of a recording's outputs ("val1_val_cft100"). */
static void stem_of(char *out, size_t n, const char *prefix, size_t i, const char *path)
{
    const char *base = strrchr(path, '/');
    base = base ? base + 1 : path;
    size_t used = (size_t)snprintf(out, n, "%s%zu_", prefix, i + 1);
    for (const char *c = base; *c && *c != '.' && used + 1 < n && used < 40; c++)
        out[used++] = (char)((*c >= 'a' && *c <= 'z') || (*c >= 'A' && *c <= 'Z') ||
                                     (*c >= '0' && *c <= '9') || *c == '-'
                                 ? *c
                                 : '_');
    out[used] = '\0';
}

/* The recordings of the manifest as the steps see them. */
static void take_recs(paper_rec *dst, const fes_manifest_record *src, size_t n,
                      const char *prefix)
{
    for (size_t i = 0; i < n; i++) {
        dst[i] = (paper_rec){src[i].label, src[i].data, src[i].path, src[i].train_spec,
                             "",           src[i].series, src[i].train};
        stem_of(dst[i].stem, sizeof dst[i].stem, prefix, i, src[i].data);
    }
}

/* Read and check DIR/manifest.json and every file it names (the schema is
 * the library's, fes/manifest.h), then the run's setup from it. */
static int load_manifest(paper *P)
{
    if (!is_dir(P->data_dir)) {
        struct stat st;
        cli_msg(P->cmd, "--data '%s': %s", P->data_dir,
                stat(P->data_dir, &st) == 0 ? "not a directory" : strerror(errno));
        return FES_EXIT_USAGE;
    }
    fes_error err;
    int rc = fes_manifest_read(P->data_dir, &P->manifest, &err);
    if (rc < 0) {
        cli_error(P->cmd, &err);
        return cli_exit_code(rc);
    }
    const fes_manifest *m = P->manifest;
    P->n_ident = m->n_ident;
    P->n_val = m->n_val;
    take_recs(P->ident, m->ident, m->n_ident, "ident");
    take_recs(P->val, m->val, m->n_val, "val");
    fes_paper_setup_init(&P->R.setup, m);
    return 0;
}

/* ---- staging: outputs appear only when everything succeeded ---- */

/* Remove the stage and what we wrote into it (it holds only our files). */
static void remove_stage(const char *stage)
{
    DIR *d = opendir(stage);
    if (d) {
        struct dirent *e;
        char p[4500];
        while ((e = readdir(d)))
            if (strcmp(e->d_name, ".") != 0 && strcmp(e->d_name, "..") != 0) {
                snprintf(p, sizeof p, "%s/%s", stage, e->d_name);
                unlink(p);
            }
        closedir(d);
    }
    rmdir(stage);
}

/* Move the finished outputs into out: the stage itself when out does not
 * exist yet, else file by file (each rename atomic; other files in out are
 * left alone). */
static int publish(const char *cmd, const char *stage, const char *out)
{
    if (!is_dir(out)) {
        if (rename(stage, out) == 0)
            return 0;
        cli_msg(cmd, "cannot create '%s': %s", out, strerror(errno));
        return -1;
    }
    DIR *d = opendir(stage);
    if (!d) {
        cli_msg(cmd, "cannot read '%s': %s", stage, strerror(errno));
        return -1;
    }
    struct dirent *e;
    int rc = 0;
    char from[4500], to[4500];
    while (rc == 0 && (e = readdir(d)))
        if (strcmp(e->d_name, ".") != 0 && strcmp(e->d_name, "..") != 0) {
            snprintf(from, sizeof from, "%s/%s", stage, e->d_name);
            snprintf(to, sizeof to, "%s/%s", out, e->d_name);
            if (rename(from, to) != 0) {
                cli_msg(cmd, "cannot write '%s': %s", to, strerror(errno));
                rc = -1;
            }
        }
    closedir(d);
    return rc;
}

/* ---- a signal during the run: no staging directory left ---- */

/*
 * The run goes on in a child process of its own process group (its gnuplots
 * join it); this process only waits. A SIGINT, SIGTERM or SIGHUP here kills
 * the whole group at once from the handler (kill is async-signal-safe), so
 * that no thread or gnuplot writes into the stage any more; then the stage
 * is removed outside the handler and the signal raised again, so the exit
 * status is 128 + N as for a plain kill. The child handles every other end
 * itself (a failure removes the stage, success publishes it).
 */
static volatile sig_atomic_t stop_signal;
static volatile sig_atomic_t worker_pid;

static void on_stop(int sig)
{
    stop_signal = sig;
    if (worker_pid > 0)
        kill(-(pid_t)worker_pid, SIGKILL);
}

static const int stop_signals[] = {SIGINT, SIGTERM, SIGHUP};

static void catch_stop(void (*handler)(int))
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = handler;
    sigemptyset(&sa.sa_mask);
    for (size_t i = 0; i < sizeof stop_signals / sizeof stop_signals[0]; i++)
        sigaction(stop_signals[i], &sa, NULL);
}

/* The stage, removed even while the last killed writers finish a call. */
static void remove_stage_killed(const char *stage)
{
    for (int tries = 0; tries < 50; tries++) {
        remove_stage(stage);
        if (!is_dir(stage))
            return;
        struct timespec ts = {0, 10000000};
        nanosleep(&ts, NULL);
    }
}

/* The parent's part: wait for the run in worker; the exit code. */
static int supervise(const paper *P, pid_t worker)
{
    int st = 0;
    pid_t r;
    while ((r = waitpid(worker, &st, 0)) < 0 && errno == EINTR)
        ;
    worker_pid = 0;
    if (r < 0) {
        cli_msg(P->cmd, "cannot wait for the run: %s", strerror(errno));
        return FES_EXIT_FAIL;
    }
    if (stop_signal || WIFSIGNALED(st)) {
        kill(-worker, SIGKILL); /* its gnuplots */
        remove_stage_killed(P->stage);
    }
    if (stop_signal) {
        int sig = stop_signal;
        signal(sig, SIG_DFL);
        raise(sig);
        return 128 + sig; /* if it was blocked */
    }
    if (WIFSIGNALED(st))
        return 128 + WTERMSIG(st);
    return WIFEXITED(st) ? WEXITSTATUS(st) : FES_EXIT_FAIL;
}

int cmd_paper(int argc, char **argv)
{
    const char *cmd = "paper";
    static const struct option longopts[] = {{"out", required_argument, NULL, 'o'},
                                             {"seed", required_argument, NULL, 's'},
                                             {"data", required_argument, NULL, 'd'},
                                             {"runs", required_argument, NULL, 'r'},
                                             {"iters", required_argument, NULL, 'i'},
                                             {"quiet", no_argument, NULL, 'q'},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    cli_opts o = {.cmd = cmd, .shortopts = ":qh", .longopts = longopts};
    paper *P = calloc(1, sizeof *P);
    if (!P) {
        cli_msg(cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    P->cmd = cmd;
    P->seed = 1;
    P->runs = 10;
    P->iters = 100;
    P->verbose = 1;
    P->plots = -1;
    P->t_start = cli_now_s();
    fes_params_preset("paper", &P->table2);
    char out[4096] = "out/paper";
    const char *data = NULL;
    int c, rc = FES_EXIT_USAGE, staged = 0;
    optind = 1;
    while ((c = cli_getopt(&o, argc, argv)) != -1) {
        switch (c) {
        case 'o':
            if (!optarg[0]) {
                cli_msg(cmd, "--out: empty directory name");
                goto cleanup;
            }
            if (strlen(optarg) >= sizeof out) {
                cli_msg(cmd, "--out: a path of %zu bytes: at most %zu", strlen(optarg),
                        sizeof out - 1);
                goto cleanup;
            }
            snprintf(out, sizeof out, "%s", optarg);
            break;
        case 's':
            if (cli_u64(cmd, "--seed", optarg, &P->seed) < 0)
                goto cleanup;
            break;
        case 'd': data = optarg; break;
        case 'r':
            if (cli_size(cmd, "--runs", optarg, 1, 1000, &P->runs) < 0)
                goto cleanup;
            break;
        case 'i':
            if (cli_size(cmd, "--iters", optarg, 1, 100000, &P->iters) < 0)
                goto cleanup;
            break;
        case 'q': P->verbose = 0; break;
        case 'h':
            fputs(usage, stdout);
            rc = FES_EXIT_OK;
            goto cleanup;
        default: goto cleanup;
        }
    }
    /* "out/paper/" and "out/paper" are one directory */
    for (size_t n = strlen(out); n > 1 && out[n - 1] == '/'; n--)
        out[n - 1] = '\0';
    struct stat st;
    if (stat(out, &st) == 0 && !S_ISDIR(st.st_mode)) {
        cli_msg(cmd, "--out '%s' exists and is not a directory", out);
        goto cleanup;
    }
    if (data) {
        P->data_dir = data;
    } else if (find_default_data(P->default_dir, sizeof P->default_dir) == 0) {
        P->data_dir = P->default_dir;
    } else {
        cli_msg(cmd, "the embedded data (%s) is not beside the executable nor in %s or %s: "
                     "give --data DIR",
                DEFAULT_SUBJECT, FES_INSTALLED_DATA_DIR, FES_DATA_DIR);
        goto cleanup;
    }
    /* Every input is read and checked before anything is written. */
    if ((rc = load_manifest(P)) != 0)
        goto cleanup;
    rc = FES_EXIT_USAGE;
    paper_progress(P, "data: %s (%zu identification, %zu validation recordings)", P->data_dir,
                   P->n_ident, P->n_val);

    if (cli_make_dirs(cmd, out, 0) < 0)
        goto cleanup;
    snprintf(P->stage, sizeof P->stage, "%s.tmp.XXXXXX", out);
    catch_stop(on_stop); /* before the stage exists: a signal from now on removes it */
    if (!mkdtemp(P->stage)) {
        cli_msg(cmd, "cannot write in the directory of '%s': %s", out, strerror(errno));
        goto cleanup;
    }
    staged = 1;
    fflush(NULL);
    pid_t worker = fork();
    if (worker < 0) {
        cli_msg(cmd, "cannot start the run: %s", strerror(errno));
        goto cleanup;
    }
    if (worker > 0) {
        setpgid(worker, worker); /* also here: the handler may kill the group at once */
        worker_pid = worker;
        if (stop_signal)
            kill(-worker, SIGKILL);
        rc = supervise(P, worker);
        staged = 0; /* the run's, or removed by supervise */
        goto cleanup;
    }
    setpgid(0, 0);
    catch_stop(SIG_DFL);
    /* gnuplot starts now and draws each figure as soon as its data are
     * written, beside the steps that follow */
    if ((rc = paper_figures_open(P)) != 0 || (rc = paper_steps(P)) != 0 ||
        (rc = paper_figures_wait(P)) != 0)
        goto cleanup;
    paper_finish_results(P);
    paper_warnings(P);
    if ((rc = paper_report(P)) != 0 || (rc = paper_summary(P)) != 0)
        goto cleanup;
    rc = FES_EXIT_FAIL;
    if (publish(cmd, P->stage, out) < 0)
        goto cleanup;
    if (is_dir(P->stage))
        rmdir(P->stage);
    staged = 0;
    paper_progress(P, "done: %s/report.md", out);
    rc = FES_EXIT_OK;
cleanup:
    paper_figures_reap(P); /* no child may still write into the stage */
    if (staged)
        remove_stage(P->stage);
    fes_manifest_free(P->manifest);
    free(P);
    return rc;
}
