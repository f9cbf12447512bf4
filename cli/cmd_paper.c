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
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <jansson.h>

#include "cli.h"
#include "fes/io.h"
#include "fes/ref.h"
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

/* A `file:` segment of a train in the manifest names a pulse file relative
 * to the data directory. */
static int load_rel_pulses(const char *path, fes_train *dst, void *ctx, fes_error *err)
{
    char full[4400];
    if (path[0] == '/')
        snprintf(full, sizeof full, "%s", path);
    else
        snprintf(full, sizeof full, "%s/%s", (const char *)ctx, path);
    return fes_pulses_read(full, dst, NULL, err);
}

static char *dup_str(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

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

/* The first key of object o that is not among keys[n], or NULL. */
static const char *unknown_key(json_t *o, const char *const *keys, size_t n)
{
    const char *key;
    json_t *v;
    json_object_foreach(o, key, v)
    {
        int known = 0;
        for (size_t k = 0; k < n; k++)
            known |= strcmp(key, keys[k]) == 0;
        if (!known)
            return key;
    }
    return NULL;
}

/* Report a manifest problem: one line naming the manifest and the entry. */
static int bad(const paper *P, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static int bad(const paper *P, const char *fmt, ...)
{
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    cli_msg(P->cmd, "%s: %s", P->manifest_path, msg);
    return FES_EXIT_USAGE;
}

/* One entry {"data", "train", ["label"], ["time_col"], ["force_col"],
 * ["time_unit"]}: read the recording and parse its train. */
static int load_entry(paper *P, json_t *e, const char *list, size_t i, paper_rec *r)
{
    static const char *const keys[] = {"data", "train", "label", "time_col", "force_col",
                                       "time_unit"};
    if (!json_is_object(e))
        return bad(P, "%s[%zu] is not an object {\"data\": ..., \"train\": ...}", list, i);
    const char *key = unknown_key(e, keys, sizeof keys / sizeof keys[0]);
    json_t *v;
    if (key)
        return bad(P, "%s[%zu]: unknown key '%s' (data, train, label, time_col, force_col, "
                      "time_unit)",
                   list, i, key);
    json_object_foreach(e, key, v)
    {
        if (!json_is_string(v))
            return bad(P, "%s[%zu].%s must be a string", list, i, key);
    }
    const char *data = json_string_value(json_object_get(e, "data"));
    const char *spec = json_string_value(json_object_get(e, "train"));
    const char *label = json_string_value(json_object_get(e, "label"));
    if (!data || !spec)
        return bad(P, "%s[%zu] needs \"%s\"", list, i, !data ? "data" : "train");
    fes_series_options so;
    fes_series_options_init(&so);
    const char *tc = json_string_value(json_object_get(e, "time_col"));
    const char *fc = json_string_value(json_object_get(e, "force_col"));
    const char *tu = json_string_value(json_object_get(e, "time_unit"));
    if (tc)
        so.time_col = tc;
    if (fc)
        so.force_col = fc;
    if (tu) {
        if (strcmp(tu, "s") == 0)
            so.time_scale = 1000.0;
        else if (strcmp(tu, "ms") != 0)
            return bad(P, "%s[%zu].time_unit '%s' is not s or ms", list, i, tu);
    }
    char path[4400];
    if (data[0] == '/')
        snprintf(path, sizeof path, "%s", data);
    else
        snprintf(path, sizeof path, "%s/%s", P->data_dir, data);
    r->data = dup_str(data);
    r->path = dup_str(path);
    r->train_spec = dup_str(spec);
    r->label = dup_str(label ? label : data);
    r->train = fes_train_alloc();
    if (!r->data || !r->path || !r->train_spec || !r->label || !r->train) {
        cli_msg(P->cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    stem_of(r->stem, sizeof r->stem, list[0] == 'i' ? "ident" : "val", i, data);
    fes_error err;
    fes_error_clear(&err); /* fes_train_parse leaves the source to us */
    int rc = fes_series_read(path, &so, &r->series, &err);
    if (rc < 0) {
        cli_error(P->cmd, &err);
        return cli_exit_code(rc);
    }
    fes_error_clear(&err);
    rc = fes_train_parse(r->train, spec, load_rel_pulses, P->data_dir, &err);
    if (rc < 0) {
        if (!err.source[0] || strcmp(err.source, "--train") == 0)
            return bad(P, "%s[%zu].train '%s': %s", list, i, spec, err.msg);
        cli_error(P->cmd, &err); /* names the pulse file and line */
        return cli_exit_code(rc);
    }
    const fes_series *s = r->series;
    const fes_train *tr = r->train;
    if (tr->n == 0)
        return bad(P, "%s[%zu].train '%s' has no pulse", list, i, spec);
    if (tr->t_ms[0] > s->t_ms[s->n - 1])
        return bad(P, "%s[%zu]: the recording %s ends at %.9g ms, before the train's first "
                      "pulse (%.9g ms): they must share one clock",
                   list, i, data, s->t_ms[s->n - 1], tr->t_ms[0]);
    return 0;
}

static int load_list(paper *P, json_t *root, const char *list, int required, paper_rec *recs,
                     size_t *n)
{
    json_t *a = json_object_get(root, list);
    *n = 0;
    if (!a) {
        if (required)
            return bad(P, "no \"%s\" list of recordings", list);
        return 0;
    }
    if (!json_is_array(a))
        return bad(P, "\"%s\" must be a list of {\"data\": ..., \"train\": ...}", list);
    if (required && json_array_size(a) == 0)
        return bad(P, "\"%s\" is empty: give at least one recording", list);
    if (json_array_size(a) > PAPER_MAX_RECORDS)
        return bad(P, "\"%s\" has %zu recordings; at most %d", list, json_array_size(a),
                   PAPER_MAX_RECORDS);
    for (size_t i = 0; i < json_array_size(a); i++) {
        int rc = load_entry(P, json_array_get(a, i), list, i, &recs[i]);
        *n = i + 1;
        if (rc != 0)
            return rc;
    }
    return 0;
}

/* A positive finite number of the manifest into *out (left alone if absent). */
static int opt_positive(paper *P, json_t *root, const char *key, const char *unit, double *out)
{
    json_t *v = json_object_get(root, key);
    if (!v)
        return 0;
    if (!json_is_number(v) || !(json_number_value(v) > 0) || !isfinite(json_number_value(v)))
        return bad(P, "\"%s\" must be a number > 0 (%s)", key, unit);
    *out = json_number_value(v);
    return 0;
}

/* Check REF string spec of refs[i]; its largest value and duration. */
static int check_ref(paper *P, size_t i, const char *spec, double *max_n, double *dur_ms)
{
    fes_ref *ref = fes_ref_alloc();
    fes_error err;
    if (!ref) {
        cli_msg(P->cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    if (strlen(spec) >= sizeof P->R.setup.staircase) {
        fes_ref_free(ref);
        return bad(P, "refs[%zu] is longer than %zu characters", i,
                   sizeof P->R.setup.staircase - 1);
    }
    if (fes_ref_parse(ref, spec, NULL, NULL, &err) < 0) {
        fes_ref_free(ref);
        return bad(P, "refs[%zu] '%s': %s (V@D pieces; file: is not taken here)", i, spec,
                   err.msg);
    }
    double m = 0;
    for (size_t k = 0; k < ref->n; k++)
        m = fmax(m, ref->v_n[k]);
    *max_n = m;
    *dur_ms = ref->end_ms;
    fes_ref_free(ref);
    return 0;
}

/* The paper's scenarios, or the manifest's refs, into the setup (a user's
 * subject without refs gets references drawn from the fitted muscle after
 * the identification: paper_default_refs). */
static void set_run_names(paper_setup *su, int paper_names)
{
    su->n_runs = su->n_scen + 1;
    for (size_t i = 0; i < su->n_scen; i++) {
        snprintf(su->run_ref[i], sizeof su->run_ref[i], "%s", su->scen_ref[i]);
        if (paper_names)
            snprintf(su->run_name[i], sizeof su->run_name[i], "%s", paper_run_names[i]);
        else
            snprintf(su->run_name[i], sizeof su->run_name[i], "ref%u", (unsigned)(i + 1));
    }
    snprintf(su->run_ref[su->n_scen], sizeof su->run_ref[0], "%s", su->staircase);
    snprintf(su->run_name[su->n_scen], sizeof su->run_name[0], "staircase");
}

static int load_setup(paper *P, json_t *root)
{
    paper_setup *su = &P->R.setup;
    int rc;
    su->user = json_object_get(root, "truth") == NULL;
    su->period_ms = 20;
    su->i_ident_ma = 50;
    su->i_max_ma = 130;
    if ((rc = opt_positive(P, root, "period_ms", "ms", &su->period_ms)) != 0 ||
        (rc = opt_positive(P, root, "i_ident_ma", "mA", &su->i_ident_ma)) != 0 ||
        (rc = opt_positive(P, root, "i_max_ma", "mA", &su->i_max_ma)) != 0)
        return rc;
    if (su->i_ident_ma > su->i_max_ma)
        return bad(P, "\"i_ident_ma\" (%.9g mA) is above \"i_max_ma\" (%.9g mA)",
                   su->i_ident_ma, su->i_max_ma);
    json_t *refs = json_object_get(root, "refs");
    if (refs) {
        if (!json_is_array(refs) || json_array_size(refs) < 2 ||
            json_array_size(refs) > PAPER_MAX_SCENARIOS + 1)
            return bad(P, "\"refs\" must be a list of 2 to %d REF strings (the tuning uses all "
                          "but the last; the last is the staircase of Fig. 6)",
                       PAPER_MAX_SCENARIOS + 1);
        size_t n = json_array_size(refs);
        for (size_t i = 0; i < n; i++) {
            const char *spec = json_string_value(json_array_get(refs, i));
            if (!spec)
                return bad(P, "refs[%zu] is not a string", i);
            double mx = 0, dur = 0;
            if ((rc = check_ref(P, i, spec, &mx, &dur)) != 0)
                return rc;
            if (i + 1 < n) {
                snprintf(su->scen_ref[i], sizeof su->scen_ref[i], "%s", spec);
                su->scen_max_n[i] = mx;
                su->scen_ms[i] = dur;
            } else {
                snprintf(su->staircase, sizeof su->staircase, "%s", spec);
                su->staircase_max_n = mx;
                su->staircase_ms = dur;
            }
        }
        su->n_scen = n - 1;
        su->refs_from = "manifest";
        set_run_names(su, 0);
    } else if (!su->user) {
        su->n_scen = PAPER_N_SCENARIOS;
        for (size_t i = 0; i < PAPER_N_SCENARIOS; i++) {
            snprintf(su->scen_ref[i], sizeof su->scen_ref[i], "%s", paper_scenario_refs[i]);
            su->scen_max_n[i] = paper_scenario_n[i];
            su->scen_ms[i] = PAPER_SCENARIO_MS;
        }
        snprintf(su->staircase, sizeof su->staircase, "%s", PAPER_STAIRCASE);
        su->staircase_max_n = 180;
        su->staircase_ms = 3 * PAPER_SCENARIO_MS;
        su->refs_from = "paper";
        set_run_names(su, 1);
    } else {
        su->refs_from_data = 1; /* after the identification */
        su->refs_from = "fitted muscle";
    }
    return 0;
}

void paper_default_refs(paper_setup *su)
{
    /* a third, a half and two thirds of what the muscle can make at the
     * limit, each held 1 s; the staircase climbs through them: within
     * reach, with room for the controller to correct an overshoot */
    static const double frac[3] = {1.0 / 3, 0.5, 2.0 / 3};
    double v[3];
    for (int i = 0; i < 3; i++) {
        v[i] = su->reach_n * frac[i];
        /* two significant digits: references a person would write */
        double e = pow(10, floor(log10(v[i])) - 1);
        v[i] = round(v[i] / e) * e;
    }
    su->n_scen = 3;
    for (int i = 0; i < 3; i++) {
        snprintf(su->scen_ref[i], sizeof su->scen_ref[i], "%.4g@1000", v[i]);
        su->scen_max_n[i] = v[i];
        su->scen_ms[i] = 1000;
    }
    snprintf(su->staircase, sizeof su->staircase, "%.4g@1000,%.4g@1000,%.4g@1000", v[0], v[1],
             v[2]);
    su->staircase_max_n = v[2];
    su->staircase_ms = 3000;
    set_run_names(su, 0);
}

static int load_manifest(paper *P)
{
    snprintf(P->manifest_path, sizeof P->manifest_path, "%s/manifest.json", P->data_dir);
    if (!is_dir(P->data_dir)) {
        struct stat st;
        cli_msg(P->cmd, "--data '%s': %s", P->data_dir,
                stat(P->data_dir, &st) == 0 ? "not a directory" : strerror(errno));
        return FES_EXIT_USAGE;
    }
    void *rootv = NULL;
    fes_error err;
    int rc;
    rc = fes_json_read_file(P->manifest_path, &rootv, &err);
    if (rc < 0) {
        cli_error(P->cmd, &err);
        return FES_EXIT_USAGE;
    }
    json_t *root = rootv;
    P->manifest = root;
    if (!json_is_object(root))
        return bad(P, "not a JSON object");
    static const char *const keys[] = {"description", "identification", "validation", "truth",
                                       "noise_sd_n",  "i_ident_ma",     "i_max_ma",   "period_ms",
                                       "refs"};
    const char *key = unknown_key(root, keys, sizeof keys / sizeof keys[0]);
    json_t *v;
    if (key)
        return bad(P, "unknown key '%s' (description, identification, validation, truth, "
                      "noise_sd_n, i_ident_ma, i_max_ma, period_ms, refs)",
                   key);
    if ((rc = load_setup(P, root)) != 0)
        return rc;
    json_t *d = json_object_get(root, "description");
    if (d && !json_is_string(d))
        return bad(P, "\"description\" must be a string");
    json_t *noise = json_object_get(root, "noise_sd_n");
    if (noise && !(json_is_number(noise) && json_number_value(noise) >= 0))
        return bad(P, "\"noise_sd_n\" must be a number >= 0 (N)");
    json_t *truth = json_object_get(root, "truth");
    if (truth) {
        if (!json_is_object(truth))
            return bad(P, "\"truth\" must be an object {\"A\": ..., \"tau1\": ...}");
        json_object_foreach(truth, key, v)
        {
            if (fes_param_index(key) < 0)
                return bad(P, "truth: unknown parameter '%s' (A, tau1, tau2, Km, R0, tau_c)",
                           key);
            if (!json_is_number(v) || !isfinite(json_number_value(v)))
                return bad(P, "truth.%s must be a finite number", key);
        }
    }
    if ((rc = load_list(P, root, "identification", 1, P->ident, &P->n_ident)) != 0)
        return rc;
    return load_list(P, root, "validation", 0, P->val, &P->n_val);
}

static void release_recs(paper_rec *r, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        free(r[i].label);
        free(r[i].data);
        free(r[i].path);
        free(r[i].train_spec);
        fes_series_free(r[i].series);
        fes_train_free(r[i].train);
    }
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
        snprintf(P->data_dir, sizeof P->data_dir, "%s", data);
    } else if (find_default_data(P->data_dir, sizeof P->data_dir) < 0) {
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
    if (!mkdtemp(P->stage)) {
        cli_msg(cmd, "cannot write in the directory of '%s': %s", out, strerror(errno));
        goto cleanup;
    }
    staged = 1;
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
    release_recs(P->ident, P->n_ident);
    release_recs(P->val, P->n_val);
    json_decref(P->manifest);
    free(P);
    return rc;
}
