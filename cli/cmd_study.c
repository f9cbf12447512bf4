/*
 * cmd_study.c - `fes study`: beyond the paper, reproducible from one seeded
 * command. A five-minute fatiguing session burst by burst; how long each
 * stimulation strategy holds a target force under fatigue; the tuned
 * controller on plants with parameter errors, sensor noise and a delay; and
 * the fatigue model identified from a synthetic fatiguing recording. Writes
 * DIR/study.md, DIR/study.json (every number), CSVs and figures (.gp, .svg,
 * .png). The numerics are the library's (fes/study.h, fes/tune.h,
 * fes/identify.h); this file sequences them and writes what they return.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#include <jansson.h>

#include "cli.h"
#include "fes/identify.h"
#include "fes/io.h"
#include "fes/noise.h"
#include "fes/study.h"
#include "fes/tune.h"
#include "loop.h"
#include "plot.h"

static const char usage[] =
    "usage: fes study [--out DIR] [--seed N] [--model MODEL] [--target N]\n"
    "                 [--duration S] [--scale X] [more options below]\n"
    "\n"
    "Beyond the paper: fatigue, amplitude and how the controller holds up, in one\n"
    "seeded run. Four parts, each a table and a figure in DIR/study.md:\n"
    "  session      1 s on / 1 s off CFT30 at 50 mA for 5 minutes: the peak force\n"
    "               of each train and the fatigue states A, tau1, Km over time\n"
    "  endurance    how long each strategy holds --target under fatigue (the 1 s\n"
    "               moving mean within --band of it): a constant amplitude (the one\n"
    "               that reaches the target on the fresh muscle), the paper's PID\n"
    "               (Table 1, literal loop), the PSO-tuned PID (paper loop), Table 1\n"
    "               and a PSO tuning under the safe defaults (130 mA, anti-windup);\n"
    "               tuning is on the fresh model, on 80, 120 and 150 N for 1 s each\n"
    "  robustness   the safe tuned PID on the 80/130/180 N staircase with A, tau1,\n"
    "               tau2, Km off by --error (one at a time and all 16 corners),\n"
    "               sensor noise (--noise levels) and a delay (--delay pulses)\n"
    "  identify     the staged fatigue fit of 'fes identify' on a synthetic\n"
    "               3-minute fatiguing recording with 2 N noise (a subject whose\n"
    "               fatigue rates are not Ding's typical ones, from which the fit\n"
    "               starts): the recovered parameters, their errors and flags\n"
    "\n"
    "  --out DIR        output directory (default study; created if missing)\n"
    "  --seed N         seed of the tunings, the noise and the fit (default 1)\n"
    "  --model MODEL    the plant (default: the paper's Table 2 muscle with Ding\n"
    "                   2003's typical fatigue rates); a preset or a JSON file\n"
    "  --target N       force to hold in the endurance part (default 100 N)\n"
    "  --duration S     length of each endurance session (default 120 s)\n"
    "  --band PCT       half-width of the hold band (default 5 %%)\n"
    "  --window MS      moving-mean window of the hold test (default 1000 ms)\n"
    "  --period MS      pulse period of the closed loop (default 20 ms)\n"
    "  --pulse-width US pulse width for the charge (default 500 us, the paper's)\n"
    "  --error PCT      parameter error of the robustness part (default 30 %%)\n"
    "  --noise LIST     sensor noise levels, N (default 1,2,5)\n"
    "  --delay N        largest delay in pulses (default 1)\n"
    "  --scale X        in (0, 1]: shorten every session and budget by X, for a\n"
    "                   quick look or a test (default 1, or FES_TEST_SCALE)\n"
    "  --threads N      threads of the tunings and the fit (default 1; results do\n"
    "                   not depend on it)\n"
    "\n"
    "Same seed, same numbers (study.json's timings and provenance aside). Figures\n"
    "need gnuplot; without it the .gp scripts are written and a warning given.\n"
    "\n"
    "example: fes study --out study --seed 1\n";

/* ---- options ---- */

#define MAX_NOISE 8

typedef struct study_opts {
    const char *out;
    unsigned long long seed;
    const char *model;
    double target_n, duration_s, band_pct, window_ms, period_ms, width_us, error_pct;
    double noise[MAX_NOISE];
    size_t n_noise, delay, threads;
    double scale;
} study_opts;

/* ---- what the parts share ---- */

typedef struct study {
    const char *cmd;
    study_opts o;
    fes_params plant; /* with fatigue (unless --model has none) */
    fes_params fresh; /* the plant without its fatigue block */
    json_t *root;     /* study.json */
    char *md;         /* study.md, grown with md() */
    size_t md_len, md_cap;
    int md_oom;       /* the report could not grow */
    int plots;        /* gnuplot found */
    int plot_failed;
    char readme[4][1024]; /* one sentence per table */
} study;

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Append printf-style text to the report. */
static void md(study *s, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void md(study *s, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(NULL, 0, fmt, ap);
    va_end(ap);
    if (n < 0)
        return;
    size_t need = s->md_len + (size_t)n + 1;
    if (need > s->md_cap) {
        size_t cap = need * 2;
        char *b = realloc(s->md, cap);
        if (!b) {
            s->md_oom = 1;
            return;
        }
        s->md = b;
        s->md_cap = cap;
    }
    va_start(ap, fmt);
    vsnprintf(s->md + s->md_len, (size_t)n + 1, fmt, ap);
    va_end(ap);
    s->md_len += (size_t)n;
}

static json_t *num(double x) { return (json_t *)cli_json_num(x); }

/* DIR/name */
static const char *path_of(const study *s, const char *name)
{
    static char buf[4][4096];
    static int slot;
    slot = (slot + 1) % 4;
    snprintf(buf[slot], sizeof buf[slot], "%s/%s", s->o.out, name);
    return buf[slot];
}

/* An output file of DIR that appears only when complete. */
static FILE *open_out(study *s, fes_ofile *of, const char *name)
{
    fes_error err;
    if (fes_ofile_open(of, path_of(s, name), &err) < 0) {
        cli_error(s->cmd, &err);
        return NULL;
    }
    return of->fp;
}

static int close_out(study *s, fes_ofile *of)
{
    fes_error err;
    if (fes_ofile_commit(of, &err) < 0) {
        cli_error(s->cmd, &err);
        return -1;
    }
    return 0;
}

static void figure(study *s, const char *name, int w, int h, const char *body)
{
    if (!s->plots) {
        /* still leave the script, so the figure can be made later */
        char why[256];
        if (plot_figure(s->o.out, name, w, h, body, why, sizeof why) < 0)
            s->plot_failed = 1;
        return;
    }
    char why[512];
    if (plot_figure(s->o.out, name, w, h, body, why, sizeof why) < 0) {
        cli_msg(s->cmd, "warning: figure %s: %s", name, why);
        s->plot_failed = 1;
    }
}

static size_t scaled(const study *s, size_t n, size_t least)
{
    double v = floor((double)n * s->o.scale + 0.5);
    return v < (double)least ? least : (size_t)v;
}

/* A train of n bursts of 1 s CFT30 at alpha, each followed by 1 s of rest. */
static int on_off(fes_train *tr, size_t n, double alpha, fes_error *err)
{
    fes_train_clear(tr);
    for (size_t i = 0; i < n; i++) {
        for (int k = 0; k < 34; k++) {
            int rc = fes_train_add_pulse(tr, 2000.0 * (double)i + 30.0 * k, alpha, (double)NAN, err);
            if (rc < 0)
                return rc;
        }
    }
    return fes_train_set_end(tr, 2000.0 * (double)n, err);
}

/* The loops: the safe defaults and the paper's literal one, T and pulse
 * width from the options. */
static void loop_safe(const study *s, fes_control_options *o)
{
    fes_control_options_init(o);
    o->period_ms = s->o.period_ms;
    o->pulse_width_us = s->o.width_us;
    o->pid.alpha_max = fes_control_alpha_max_for(&s->plant, o->i_ident_ma, o->i_max_ma);
}

static void loop_paper(const study *s, fes_control_options *o)
{
    loop_safe(s, o);
    fes_pid_options_paper(&o->pid);
}

static json_t *gains_json(const fes_pid_gains *g)
{
    return json_pack("{s:f,s:f,s:f}", "Kp", g->Kp, "Ki", g->Ki, "Kd", g->Kd);
}

static json_t *loop_json(const fes_control_options *o)
{
    const fes_pid_options *p = &o->pid;
    return json_pack("{s:f,s:f,s:f,s:s,s:s,s:f,s:f,s:f}", "period_ms", o->period_ms,
                     "alpha_min", p->alpha_min, "alpha_max", p->alpha_max, "anti_windup",
                     cli_anti_windup_name((int)p->anti_windup), "derivative",
                     cli_derivative_name((int)p->derivative), "i_ident_ma", o->i_ident_ma,
                     "i_max_ma", o->i_max_ma, "pulse_width_us", o->pulse_width_us);
}

static json_t *model_json(const fes_params *p)
{
    json_t *m = json_object();
    json_object_set_new(m, "params", fes_params_to_json(p));
    fes_params_extensions_to_json(p, m);
    return m;
}

/* ====================================================================== */
/* 1. The session                                                         */
/* ====================================================================== */

typedef struct every_ctx {
    FILE *f;
    double every_ms;
} every_ctx;

static int session_row(const fes_sample *x, void *vctx)
{
    every_ctx *c = vctx;
    if (fmod(x->t_ms, c->every_ms) != 0.0)
        return 0;
    fprintf(c->f, "%.10g,%.10g,%.10g,%.10g,%.10g\n", 1e-3 * x->t_ms, x->force_n, x->A,
            x->tau1_ms, x->Km);
    return 0;
}

static int part_session(study *s)
{
    const char *cmd = s->cmd;
    size_t nb = scaled(s, 150, 3);
    fes_train *tr = fes_train_alloc();
    fes_burst *b = calloc(nb, sizeof *b);
    fes_ofile of = {0}, ob = {0};
    fes_error err;
    int rc = FES_EXIT_FAIL;
    if (!tr || !b) {
        cli_msg(cmd, "out of memory");
        goto out;
    }
    if (on_off(tr, nb, 1.0, &err) < 0) {
        cli_error(cmd, &err);
        goto out;
    }
    size_t n;
    /* the time of the simulation alone, then again writing the trace */
    double t0 = now_s();
    if (fes_session_run(&s->plant, tr, 100.0, 0, 1.0, b, nb, &n, NULL, NULL, &err) < 0) {
        cli_error(cmd, &err);
        rc = FES_EXIT_USAGE;
        goto out;
    }
    double sim_s = now_s() - t0;
    FILE *f = open_out(s, &of, "session.csv");
    if (!f)
        goto out;
    fputs("t_s,force_n,a_n_per_ms,tau1_ms,km\n", f);
    every_ctx ec = {f, 10.0};
    if (fes_session_run(&s->plant, tr, 100.0, 0, 1.0, b, nb, &n, session_row, &ec, &err) < 0) {
        cli_error(cmd, &err);
        goto out;
    }
    FILE *g = open_out(s, &ob, "session_bursts.csv");
    if (!g)
        goto out;
    fputs("train,t_s,peak_n,mean_n,a_n_per_ms,tau1_ms,km\n", g);
    json_t *jb = json_array();
    for (size_t i = 0; i < n; i++) {
        fprintf(g, "%zu,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g\n", i + 1, 1e-3 * b[i].t_start_ms,
                b[i].peak_n, b[i].mean_n, b[i].A, b[i].tau1_ms, b[i].Km);
        json_array_append_new(jb, json_pack("{s:I,s:f,s:o,s:o,s:o,s:o,s:o}", "train",
                                            (json_int_t)(i + 1), "t_ms", b[i].t_start_ms,
                                            "peak_n", num(b[i].peak_n), "mean_n",
                                            num(b[i].mean_n), "A", num(b[i].A), "tau1_ms",
                                            num(b[i].tau1_ms), "Km", num(b[i].Km)));
    }
    if (close_out(s, &of) < 0 || close_out(s, &ob) < 0)
        goto out;
    const fes_params *p = &s->plant;
    json_object_set_new(
        s->root, "session",
        json_pack("{s:s,s:f,s:f,s:f,s:I,s:I,s:f,s:o}", "protocol",
                  "1 s on / 1 s off CFT30 (34 pulses per train), alpha 1", "current_ma",
                  FES_CONTROL_I_IDENT_DEFAULT_MA, "duration_ms", tr->end_ms, "simulate_s", sim_s,
                  "n_pulses", (json_int_t)tr->n, "n_trains", (json_int_t)n, "samples_per_s",
                  1000.0, "trains", jb));

    /* the report: a row every minute or so */
    md(s, "## 1. A long session: force capacity under fatigue\n\n");
    md(s,
       "1 s on / 1 s off CFT30 (34 pulses a train) at alpha 1 (%.0f mA) for %.0f s on the "
       "plant: %zu pulses, %.0f samples at 1 ms, simulated in %.1f ms (the fatigue states "
       "integrated with the force by RK4 on the exact calcium). `session.csv` holds the "
       "trace every 10 ms with A, tau1 and Km; `session_bursts.csv` the peak and mean force "
       "of each train and the states at its start.\n\n",
       FES_CONTROL_I_IDENT_DEFAULT_MA, 1e-3 * tr->end_ms, tr->n, tr->end_ms + 1, 1e3 * sim_s);
    md(s, "| train | t (s) | peak force (N) | mean force (N) | A (N/ms) | tau1 (ms) | Km |\n");
    md(s, "| --- | --- | --- | --- | --- | --- | --- |\n");
    md(s, "| rest | | | | %.4f | %.3f | %.4f |\n", p->A, p->tau1_ms, p->Km);
    size_t step = n > 10 ? n / 10 : 1;
    for (size_t i = 0; i < n; i++) {
        if (i % step != 0 && i + 1 != n)
            continue;
        md(s, "| %zu | %.0f | %.2f | %.2f | %.4f | %.3f | %.4f |\n", i + 1,
           1e-3 * b[i].t_start_ms, b[i].peak_n, b[i].mean_n, b[i].A, b[i].tau1_ms, b[i].Km);
    }
    md(s, "\n![session](session.png)\n\n");
    snprintf(s->readme[0], sizeof s->readme[0],
             "Over %.3g minutes of 1 s on / 1 s off CFT30 at 50 mA, the peak force of each "
             "train falls from %.1f N to %.1f N (A from %.3f to %.3f N/ms, tau1 from %.1f to "
             "%.1f ms, Km from %.3f to %.3f), and the %.3g-minute session simulates in %.0f ms.",
             tr->end_ms / 60000.0, b[0].peak_n, b[n - 1].peak_n, p->A, b[n - 1].A, p->tau1_ms,
             b[n - 1].tau1_ms, p->Km, b[n - 1].Km, tr->end_ms / 60000.0, 1e3 * sim_s);

    char body[2048];
    snprintf(body, sizeof body,
             "  set multiplot layout 2,1 title 'Force capacity over %.0f s of 1 s on / 1 s off "
             "CFT30 at 50 mA'\n"
             "  set grid\n  set key top right\n  set xrange [0:%.0f]\n"
             "  set ylabel 'force (N)'\n  set yrange [0:*]\n"
             "  plot 'session.csv' every ::1 using 1:2 with lines lc rgb '#b0b0b0' title "
             "'force', \\\n"
             "       'session_bursts.csv' every ::1 using 2:3 with linespoints pt 7 ps 0.4 lw 2 "
             "lc rgb '#c0392b' title 'peak force of each train'\n"
             "  set xlabel 'time (s)'\n  set ylabel 'state / rest value'\n"
             "  set yrange [0:*]\n  set key bottom left\n"
             "  plot 'session.csv' every ::1 using 1:($3/%.10g) with lines lw 2 title 'A / "
             "A_{rest}', \\\n"
             "       '' every ::1 using 1:($4/%.10g) with lines lw 2 title 'tau1 / "
             "tau1_{rest}', \\\n"
             "       '' every ::1 using 1:($5/%.10g) with lines lw 2 title 'Km / Km_{rest}'\n"
             "  unset multiplot",
             1e-3 * tr->end_ms, 1e-3 * tr->end_ms, p->A, p->tau1_ms, p->Km);
    figure(s, "session", 1000, 760, body);
    rc = 0;
out:
    fes_ofile_abort(&of);
    fes_ofile_abort(&ob);
    free(b);
    fes_train_free(tr);
    return rc;
}

/* ====================================================================== */
/* 2. Tuning on the fresh model                                           */
/* ====================================================================== */

typedef struct tuned {
    fes_pid_gains g;
    double mse, mse_table1;
    size_t evals;
} tuned;

static int tune_loop(study *s, const fes_control_options *loop, tuned *out, fes_error *err)
{
    static const double levels[3] = {80.0, 120.0, 150.0};
    fes_ref *refs[3] = {NULL, NULL, NULL};
    fes_tune *t = fes_tune_alloc();
    int rc = FES_ENOMEM;
    if (!t)
        goto out;
    for (int i = 0; i < 3; i++) {
        if (!(refs[i] = fes_ref_alloc()))
            goto out;
        if ((rc = fes_ref_add_hold(refs[i], levels[i], 1000.0, err)) < 0)
            goto out;
    }
    fes_tune_options o;
    fes_tune_options_init(&o);
    o.pso.seed = (unsigned long)s->o.seed;
    o.pso.max_iter = scaled(s, o.pso.max_iter, 5);
    o.pso.n_threads = s->o.threads;
    const fes_ref *const cr[3] = {refs[0], refs[1], refs[2]};
    if ((rc = fes_tune_set(t, &s->fresh, cr, 3, loop, &o, err)) < 0)
        goto out;
    fes_tune_result r;
    if ((rc = fes_tune_run(t, &r)) < 0) {
        fes_error_set(err, rc, NULL, 0, "tuning failed");
        goto out;
    }
    out->g = r.best;
    out->mse = r.score.mse;
    out->evals = r.evals;
    fes_pid_gains t1;
    fes_pid_gains_table1(&t1);
    fes_tune_score sc;
    if ((rc = fes_tune_eval(t, &t1, &sc, NULL)) < 0)
        goto out;
    out->mse_table1 = sc.mse;
    rc = FES_OK;
out:
    if (rc == FES_ENOMEM)
        fes_error_set(err, rc, NULL, 0, "out of memory");
    for (int i = 0; i < 3; i++)
        fes_ref_free(refs[i]);
    fes_tune_free(t);
    return rc;
}

/* ====================================================================== */
/* 3. Endurance                                                           */
/* ====================================================================== */

#define N_STRATEGIES 5

typedef struct strategy {
    const char *key, *label;
    fes_control_options ctl;
    double alpha; /* the constant amplitude, NaN for the PIDs */
    fes_endurance_result r;
} strategy;

typedef struct trace_ctx {
    FILE *f;
    double last_alpha, last_current;
} trace_ctx;

static void set_strategy(strategy *st, const char *key, const char *label,
                         const fes_control_options *ctl)
{
    memset(st, 0, sizeof *st);
    st->key = key;
    st->label = label;
    st->ctl = *ctl;
    st->alpha = (double)NAN;
}

static int endurance_row(const fes_control_event *ev, double mean, void *vctx)
{
    trace_ctx *c = vctx;
    if (ev->kind != FES_CONTROL_EVENT_SAMPLE)
        return 0;
    const fes_control_sample *x = &ev->sample;
    if (fmod(x->t_ms, 10.0) != 0.0)
        return 0;
    fprintf(c->f, "%.10g,%.10g,%.10g,", 1e-3 * x->t_ms, x->ref_n, x->force_n);
    if (isnan(mean))
        fputc(',', c->f);
    else
        fprintf(c->f, "%.10g,", mean);
    fprintf(c->f, "%.10g,%.10g\n", x->alpha, x->current_ma);
    return 0;
}

static const char *fmt_s(double ms, char *buf, size_t n)
{
    if (isnan(ms))
        snprintf(buf, n, "never");
    else
        snprintf(buf, n, "%.1f", 1e-3 * ms);
    return buf;
}

static int part_endurance(study *s, const tuned *tp, const tuned *ts)
{
    const char *cmd = s->cmd;
    strategy st[N_STRATEGIES];
    memset(st, 0, sizeof st);
    fes_error err;
    fes_control_options safe, paper;
    loop_safe(s, &safe);
    loop_paper(s, &paper);
    set_strategy(&st[0], "constant", "constant amplitude (open loop)", &safe);
    if (fes_strategy_constant(&s->plant, &safe, s->o.target_n, &st[0].ctl, &st[0].alpha, &err) <
        0) {
        cli_error(cmd, &err);
        return FES_EXIT_USAGE;
    }
    set_strategy(&st[1], "paper_table1", "paper's PID (Table 1, literal loop)", &paper);
    fes_pid_gains_table1(&st[1].ctl.gains);
    set_strategy(&st[2], "pso_paper", "PSO-tuned PID (paper loop)", &paper);
    st[2].ctl.gains = tp->g;
    set_strategy(&st[3], "table1_safe", "Table 1 gains, safe loop (130 mA, clamp)", &safe);
    fes_pid_gains_table1(&st[3].ctl.gains);
    set_strategy(&st[4], "pso_safe", "PSO-tuned PID, safe loop (knows the limits)", &safe);
    st[4].ctl.gains = ts->g;

    fes_hold_options ho;
    fes_hold_options_init(&ho);
    ho.target_n = s->o.target_n;
    ho.band = 1e-2 * s->o.band_pct;
    ho.window_ms = s->o.window_ms;
    double dur = 1e3 * s->o.duration_s * s->o.scale;
    if (dur < 2.0 * ho.window_ms)
        dur = 2.0 * ho.window_ms;
    double t0 = now_s();
    for (int i = 0; i < N_STRATEGIES; i++) {
        char name[64];
        snprintf(name, sizeof name, "endurance_%s.csv", st[i].key);
        fes_ofile of = {0};
        FILE *f = open_out(s, &of, name);
        if (!f)
            return FES_EXIT_FAIL;
        fputs("t_s,ref_n,force_n,mean_n,alpha,current_ma\n", f);
        trace_ctx tc = {f, 0, 0};
        int rc = fes_endurance_run(&s->plant, dur, &st[i].ctl, &ho, &st[i].r, endurance_row, &tc,
                                   &err);
        if (rc < 0) {
            fes_ofile_abort(&of);
            cli_error(cmd, &err);
            return cli_exit_code(rc);
        }
        if (close_out(s, &of) < 0)
            return FES_EXIT_FAIL;
    }
    double run_s = now_s() - t0;

    json_t *ja = json_array();
    for (int i = 0; i < N_STRATEGIES; i++) {
        const fes_endurance_result *r = &st[i].r;
        const fes_control_metrics *m = &r->session;
        json_t *j = json_pack(
            "{s:s,s:s,s:o,s:o,s:o,s:o,s:o,s:o,s:b,s:o,s:I,s:o,s:o,s:o,s:o,s:I,s:I,s:o}", "key",
            st[i].key, "label", st[i].label, "gains", gains_json(&st[i].ctl.gains), "loop",
            loop_json(&st[i].ctl), "alpha_constant", num(st[i].alpha), "t_enter_ms",
            num(r->hold.t_enter_ms), "t_fail_ms", num(r->hold.t_fail_ms), "held_ms",
            num(r->hold.held_ms), "held_to_end", r->hold.held_to_end, "in_band_ms",
            num(r->hold.in_band_ms), "n_pulses_held", (json_int_t)r->n_pulses,
            "current_mean_ma", num(r->current_mean_ma), "current_max_ma",
            num(r->current_max_ma), "charge_uc", num(r->charge_uc), "t_over_i_max_ms",
            num(r->t_over_ms), "n_pulses_over_i_max_held", (json_int_t)r->n_over_held,
            "n_pulses_over_i_max", (json_int_t)r->n_over, "session",
            json_pack("{s:o,s:o,s:o,s:o,s:o,s:o,s:I}", "mse", num(m->mse), "current_mean_ma",
                      num(m->current_mean_ma), "current_max_ma", num(m->current_max_ma),
                      "charge_total_uc", num(m->charge_total_uc), "alpha_max",
                      num(m->alpha_max), "duration_ms", num(m->duration_ms), "n_pulses",
                      (json_int_t)m->n_pulses));
        json_array_append_new(ja, j);
    }
    json_object_set_new(
        s->root, "endurance",
        json_pack("{s:f,s:f,s:f,s:f,s:f,s:s,s:f,s:o}", "target_n", ho.target_n, "band",
                  ho.band, "window_ms", ho.window_ms, "duration_ms", dur, "period_ms",
                  s->o.period_ms, "plant", "the study plant (with fatigue)", "run_s", run_s,
                  "strategies", ja));

    md(s, "## 2. Holding %.0f N under fatigue\n\n", ho.target_n);
    md(s,
       "A %.0f s session per strategy on a constant reference of %.0f N (a pulse every %.0f "
       "ms). The target **holds** while the %.0f ms moving mean of the force (1 ms grid, the "
       "true force) is within %.0f %% of it: the time held runs from the first time the mean "
       "enters that band to the first time it leaves. Current and charge are over the pulses "
       "up to that failure (%.0f us pulses). The fresh muscle reaches %.0f N with a constant "
       "%.4f (%.2f mA). The tunings ran on the fresh model (no fatigue), on 80, 120 and 150 N "
       "for 1 s each, seed %llu: paper loop Kp %.5f, Ki %.6f, Kd %.5f (mean MSE %.2f N^2, "
       "Table 1 %.2f); safe loop Kp %.5f, Ki %.6f, Kd %.5f (%.2f N^2, Table 1 %.2f). All five "
       "sessions ran in %.2f s.\n\n",
       1e-3 * dur, ho.target_n, s->o.period_ms, ho.window_ms, 100.0 * ho.band,
       s->o.width_us, ho.target_n, st[0].alpha, st[0].alpha * safe.i_ident_ma, s->o.seed,
       tp->g.Kp, tp->g.Ki, tp->g.Kd, tp->mse, tp->mse_table1, ts->g.Kp, ts->g.Ki, ts->g.Kd,
       ts->mse, ts->mse_table1, run_s);
    md(s, "| strategy | in band from (s) | fails at (s) | time held (s) | mean current (mA) | "
          "max current (mA) | total charge (mC) | pulses above %.0f mA: while holding / in "
          "all |\n",
       safe.i_max_ma);
    md(s, "| --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for (int i = 0; i < N_STRATEGIES; i++) {
        const fes_endurance_result *r = &st[i].r;
        char a[32], b[32];
        md(s, "| %s | %s | %s | %.1f%s | %.2f | %.1f | %.2f | %zu / %zu |\n", st[i].label,
           fmt_s(r->hold.t_enter_ms, a, sizeof a), fmt_s(r->hold.t_fail_ms, b, sizeof b),
           1e-3 * r->hold.held_ms, r->hold.held_to_end ? " (to the end)" : "",
           r->current_mean_ma, r->current_max_ma, 1e-3 * r->charge_uc, r->n_over_held,
           r->n_over);
    }
    md(s, "\n![endurance](endurance.png)\n\n");
    const fes_endurance_result *c = &st[0].r, *pa = &st[1].r, *pp = &st[2].r, *sf = &st[4].r;
    snprintf(s->readme[1], sizeof s->readme[1],
             "Holding %.0f N under fatigue (the %.0f s mean within %.0f %%), a constant %.1f mA "
             "holds %.1f s, the paper's PID %.1f s, the PSO-tuned PID %.1f s and the tuning "
             "that knows the 130 mA limit %.1f s (mean %.1f mA, %.1f mC): in Ding's model "
             "fatigue follows the force produced, not the current, so control spends the "
             "muscle's capacity to hold the target longer but cannot save it, and the paper's "
             "unbounded loop, %zu pulses above 130 mA while holding, gains %.1f s on the same "
             "gains under the limit.",
             ho.target_n, 1e-3 * ho.window_ms, 100.0 * ho.band, st[0].alpha * safe.i_ident_ma,
             1e-3 * c->hold.held_ms, 1e-3 * pa->hold.held_ms, 1e-3 * pp->hold.held_ms,
             1e-3 * sf->hold.held_ms, sf->current_mean_ma, 1e-3 * sf->charge_uc,
             pa->n_over_held, 1e-3 * (pa->hold.held_ms - st[3].r.hold.held_ms));

    fes_ofile osum = {0};
    FILE *fsum = open_out(s, &osum, "endurance.csv");
    if (!fsum)
        return FES_EXIT_FAIL;
    fputs("strategy,t_enter_s,t_fail_s,held_s,held_to_end,current_mean_ma,current_max_ma,"
          "charge_mc,pulses_over_i_max_held,pulses_over_i_max\n",
          fsum);
    for (int i = 0; i < N_STRATEGIES; i++) {
        const fes_endurance_result *r = &st[i].r;
        fprintf(fsum, "%s,%.10g,%.10g,%.10g,%d,%.10g,%.10g,%.10g,%zu,%zu\n", st[i].key,
                1e-3 * r->hold.t_enter_ms, 1e-3 * r->hold.t_fail_ms, 1e-3 * r->hold.held_ms,
                r->hold.held_to_end, r->current_mean_ma, r->current_max_ma, 1e-3 * r->charge_uc,
                r->n_over_held, r->n_over);
    }
    if (close_out(s, &osum) < 0)
        return FES_EXIT_FAIL;

    /* the figure: the moving mean of each strategy, the target and its band;
     * the current on a log scale with the limit */
    char body[4096];
    int len = snprintf(
        body, sizeof body,
        "  set multiplot layout 2,1 title 'Holding %.0f N under fatigue (%.0f ms moving mean, "
        "band %.0f %%)'\n"
        "  set grid\n  set key top right opaque box\n  set xrange [0:%.0f]\n"
        "  set xlabel 'time (s)'\n"
        "  set ylabel '%.0f ms mean force (N)'\n  set yrange [0:%.0f]\n"
        "  set object 1 rect from graph 0, first %.10g to graph 1, first %.10g fc rgb "
        "'#dff0d8' fs solid 0.6 noborder behind\n"
        "  plot %.10g with lines dt 2 lw 2 lc rgb 'black' title 'target', \\\n"
        "       'endurance.csv' every ::1 using 4:(%.10g) with points pt 9 ps 1.6 lc rgb "
        "'black' title 'the hold fails', \\\n",
        ho.target_n, ho.window_ms, 100.0 * ho.band, 1e-3 * dur, ho.window_ms,
        1.9 * ho.target_n, ho.target_n * (1 - ho.band), ho.target_n * (1 + ho.band),
        ho.target_n, ho.target_n * (1 - ho.band));
    static const char *colors[N_STRATEGIES] = {"#7f7f7f", "#1f77b4", "#ff7f0e", "#9467bd",
                                               "#2ca02c"};
    for (int i = 0; i < N_STRATEGIES; i++)
        len += snprintf(body + len, sizeof body - (size_t)len,
                        "       'endurance_%s.csv' every ::1 using 1:4 with lines lw 2 lc rgb "
                        "'%s' title \"%s\"%s\n",
                        st[i].key, colors[i], st[i].label, i + 1 < N_STRATEGIES ? ", \\" : "");
    len += snprintf(body + len, sizeof body - (size_t)len,
                    "  unset object 1\n  set ylabel 'current (mA)'\n"
                    "  set logscale y\n  set yrange [5:*]\n  set key top left\n"
                    "  plot %.10g with lines dt 2 lw 2 lc rgb 'red' title '%.0f mA limit', \\\n",
                    safe.i_max_ma, safe.i_max_ma);
    for (int i = 0; i < N_STRATEGIES; i++)
        len += snprintf(body + len, sizeof body - (size_t)len,
                        "       'endurance_%s.csv' every ::1 using 1:6 with lines lw 1.5 lc "
                        "rgb '%s' notitle%s\n",
                        st[i].key, colors[i], i + 1 < N_STRATEGIES ? ", \\" : "");
    snprintf(body + len, sizeof body - (size_t)len, "  unset multiplot");
    figure(s, "endurance", 1000, 800, body);
    return 0;
}

/* ====================================================================== */
/* 4. Robustness                                                          */
/* ====================================================================== */

#define ROBUST_REF "80@1000,130@1000,180@1000"
#define ROBUST_MAX 64

typedef struct robust_trace {
    double *force; /* n samples */
    size_t n;
} robust_trace;

static int robust_row(const fes_control_event *ev, double mean, void *vctx)
{
    (void)mean;
    robust_trace *c = vctx;
    if (ev->kind == FES_CONTROL_EVENT_SAMPLE && c->force) {
        size_t j = (size_t)ev->sample.t_ms;
        if (j < c->n)
            c->force[j] = ev->sample.force_n;
    }
    return 0;
}

static int part_robust(study *s, const tuned *ts)
{
    const char *cmd = s->cmd;
    fes_robust_case *cs = calloc(ROBUST_MAX, sizeof *cs);
    fes_robust_result *rr = calloc(ROBUST_MAX, sizeof *rr);
    fes_ref *ref = fes_ref_alloc();
    double *traces = NULL;
    fes_ofile of = {0}, ot = {0};
    fes_error err;
    int rc = FES_EXIT_FAIL;
    if (!cs || !rr || !ref) {
        cli_msg(cmd, "out of memory");
        goto out;
    }
    if (fes_ref_parse(ref, ROBUST_REF, NULL, NULL, &err) < 0) {
        cli_error(cmd, &err);
        goto out;
    }
    size_t n = fes_robust_cases(&s->fresh, 1e-2 * s->o.error_pct, s->o.noise, s->o.n_noise,
                                s->o.delay, cs, ROBUST_MAX);
    if (n > ROBUST_MAX) {
        cli_msg(cmd, "too many robustness cases (%zu)", n);
        goto out;
    }
    const size_t ns = (size_t)ref->end_ms + 1, nt = 9; /* nominal and one at a time */
    if (!(traces = calloc(nt * ns, sizeof *traces))) {
        cli_msg(cmd, "out of memory");
        goto out;
    }
    fes_control_options o;
    loop_safe(s, &o);
    o.gains = ts->g;
    o.noise_seed = s->o.seed;
    double t0 = now_s();
    for (size_t i = 0; i < n; i++) {
        robust_trace tr = {i < nt ? traces + i * ns : NULL, ns};
        if ((rc = fes_robust_run(&cs[i], ref, &o, &rr[i], robust_row, &tr, &err)) < 0) {
            cli_error(cmd, &err);
            rc = cli_exit_code(rc);
            goto out;
        }
    }
    double run_s = now_s() - t0;
    rc = FES_EXIT_FAIL;
    FILE *f = open_out(s, &of, "robust.csv");
    FILE *g = f ? open_out(s, &ot, "robust_traces.csv") : NULL;
    if (!f || !g)
        goto out;
    fputs("case,kind,f_A,f_tau1,f_tau2,f_Km,noise_n,delay_pulses,mse,overshoot_pct,settle_ms,"
          "n_unsettled,current_max_ma\n",
          f);
    static const char *kinds[] = {"nominal", "param", "corner", "noise", "delay"};
    json_t *ja = json_array();
    double mse_lo = INFINITY, mse_hi = 0, os_hi = 0, imax = 0;
    size_t i_hi = 0, n_unsettled_cases = 0;
    for (size_t i = 0; i < n; i++) {
        const fes_robust_case *c = &cs[i];
        const fes_robust_result *r = &rr[i];
        fprintf(f, "\"%s\",%s,%.6g,%.6g,%.6g,%.6g,%.6g,%zu,%.10g,%.10g,", c->name,
                kinds[c->kind], c->factor[0], c->factor[1], c->factor[2], c->factor[3],
                c->noise_sd_n, c->delay_pulses, r->mse, r->overshoot_pct);
        if (isnan(r->settle_ms))
            fputc(',', f);
        else
            fprintf(f, "%.10g,", r->settle_ms);
        fprintf(f, "%zu,%.10g\n", r->n_unsettled, r->current_max_ma);
        json_array_append_new(
            ja, json_pack("{s:s,s:s,s:[f,f,f,f],s:f,s:I,s:o,s:o,s:o,s:I,s:o,s:o,s:o}", "case",
                          c->name, "kind", kinds[c->kind], "factors_A_tau1_tau2_Km",
                          c->factor[0], c->factor[1], c->factor[2], c->factor[3], "noise_sd_n",
                          c->noise_sd_n, "delay_pulses", (json_int_t)c->delay_pulses, "mse",
                          num(r->mse), "overshoot_pct", num(r->overshoot_pct), "settle_ms",
                          num(r->settle_ms), "n_unsettled", (json_int_t)r->n_unsettled,
                          "current_max_ma", num(r->current_max_ma), "rmse",
                          num(r->metrics.rmse), "iae", num(r->metrics.iae)));
        if (r->mse < mse_lo)
            mse_lo = r->mse;
        if (r->mse > mse_hi) {
            mse_hi = r->mse;
            i_hi = i;
        }
        os_hi = fmax(os_hi, r->overshoot_pct);
        imax = fmax(imax, r->current_max_ma);
        n_unsettled_cases += r->n_unsettled > 0;
    }
    fputs("t_s,ref_n", g);
    for (size_t k = 0; k < nt; k++)
        fprintf(g, ",\"%s\"", cs[k].name);
    fputc('\n', g);
    for (size_t j = 0; j < ns; j += 5) {
        fprintf(g, "%.10g,%.10g", 1e-3 * (double)j, fes_ref_eval(ref, (double)j));
        for (size_t k = 0; k < nt; k++)
            fprintf(g, ",%.10g", traces[k * ns + j]);
        fputc('\n', g);
    }
    if (close_out(s, &of) < 0 || close_out(s, &ot) < 0)
        goto out;
    json_object_set_new(
        s->root, "robustness",
        json_pack("{s:s,s:o,s:o,s:f,s:I,s:f,s:o}", "ref", ROBUST_REF, "gains", gains_json(&ts->g),
                  "loop", loop_json(&o), "error", 1e-2 * s->o.error_pct, "noise_seed",
                  (json_int_t)s->o.seed, "run_s", run_s, "cases", ja));

    md(s, "## 3. The tuned controller on plants that are not its model\n\n");
    md(s,
       "The PSO-tuned PID of the safe loop (Kp %.5f, Ki %.6f, Kd %.5f; 130 mA, clamping "
       "anti-windup, derivative on the measurement), tuned on the fresh nominal model, tracks "
       "the paper's staircase %s on plants without fatigue whose A, tau1, tau2 and Km are off "
       "by %.0f %% (alone, then all 16 corners; R0 keeps R0 = Km + 1.04), with white sensor "
       "noise (seed %llu) and with a delay. MSE on the true force (Eq. 10); overshoot the "
       "largest of the three steps (%% of the step); settling the longest (2 %% band of the "
       "step), `never` when a step does not settle. %zu sessions in %.3f s.\n\n",
       ts->g.Kp, ts->g.Ki, ts->g.Kd, ROBUST_REF, s->o.error_pct, s->o.seed, n, run_s);
    md(s, "| case | MSE (N^2) | overshoot (%%) | settling (ms) | max current (mA) |\n");
    md(s, "| --- | --- | --- | --- | --- |\n");
    for (size_t i = 0; i < n; i++) {
        char st[48];
        if (isnan(rr[i].settle_ms))
            snprintf(st, sizeof st, "never (%zu of 3)", rr[i].n_unsettled);
        else
            snprintf(st, sizeof st, "%.0f", rr[i].settle_ms);
        md(s, "| %s | %.2f | %.1f | %s | %.1f |\n", cs[i].name, rr[i].mse, rr[i].overshoot_pct,
           st, rr[i].current_max_ma);
    }
    md(s, "\n![robustness](robust.png)\n\n");
    snprintf(s->readme[2], sizeof s->readme[2],
             "With A, tau1, tau2 and Km off by %.0f %% (alone and at all 16 corners), %.3g-%.3g "
             "N of sensor noise or a %zu-pulse delay, the PSO-tuned safe PID tracks the "
             "80/130/180 N staircase with an MSE of %.1f to %.1f N^2 (nominal %.1f N^2; worst: "
             "%s), overshoots at most %.1f %%, never exceeds %.0f mA, and leaves a step "
             "unsettled in %zu of the %zu cases (a force out of reach at 130 mA, a response "
             "still ringing after the second, or noise wider than the 2 %% band).",
             s->o.error_pct, s->o.n_noise ? s->o.noise[0] : 0.0,
             s->o.n_noise ? s->o.noise[s->o.n_noise - 1] : 0.0, s->o.delay, mse_lo, mse_hi,
             rr[0].mse, cs[i_hi].name, os_hi, imax, n_unsettled_cases, n);

    char body[4096];
    int len = snprintf(
        body, sizeof body,
        "  set multiplot layout 2,1 title 'The tuned safe PID on plants with %.0f %% parameter "
        "errors, noise and delay'\n"
        "  set grid\n  set key outside right top\n  set xrange [0:%.0f]\n"
        "  set xlabel 'time (s)'\n  set ylabel 'force (N)'\n  set yrange [0:220]\n"
        "  plot 'robust_traces.csv' every ::1 using 1:2 with lines dt 2 lw 2 lc rgb 'black' "
        "title 'reference', \\\n"
        "       '' every ::1 using 1:3 with lines lw 3 lc rgb '#2ca02c' title 'nominal'",
        s->o.error_pct, 1e-3 * ref->end_ms);
    /* one colour per parameter: dashed below the model, solid above */
    static const char *pc[4] = {"#1f77b4", "#ff7f0e", "#d62728", "#9467bd"};
    for (size_t k = 1; k < nt; k++)
        len += snprintf(body + len, sizeof body - (size_t)len,
                        ", \\\n       '' every ::1 using 1:%zu with lines lw 1.5 dt %d lc rgb "
                        "'%s' title \"%s\"",
                        k + 3, k % 2 ? 2 : 1, pc[(k - 1) / 2], cs[k].name);
    snprintf(body + len, sizeof body - (size_t)len,
             "\n  unset xlabel\n  set ylabel 'MSE (N^2)'\n  set logscale y\n  set yrange [*:*]\n"
             "  set xrange [-0.7:%zu.7]\n  set style fill solid 0.8 noborder\n  set boxwidth 0.7\n"
             "  set xtics rotate by -60 left font ',9'\n  set key inside top left\n"
             "  set linetype 101 lc rgb '#1f77b4'\n  set linetype 102 lc rgb '#ff7f0e'\n"
             "  plot 'robust.csv' every ::1 using 0:9:($12 > 0 ? 102 : 101):xtic(1) with boxes "
             "lc variable notitle, \\\n"
             "       NaN with boxes lc rgb '#1f77b4' title 'every step settles (2 %% band)', "
             "\\\n"
             "       NaN with boxes lc rgb '#ff7f0e' title 'a step never settles'\n"
             "  unset multiplot",
             n - 1);
    figure(s, "robust", 1100, 900, body);
    rc = 0;
out:
    fes_ofile_abort(&of);
    fes_ofile_abort(&ot);
    free(traces);
    fes_ref_free(ref);
    free(cs);
    free(rr);
    return rc;
}

/* ====================================================================== */
/* 5. Fatigue identification                                              */
/* ====================================================================== */

static const int ident_free[8] = {FES_IP_A,        FES_IP_TAU1,       FES_IP_TAU2,
                                  FES_IP_KM,       FES_IP_ALPHA_A,    FES_IP_ALPHA_TAU1,
                                  FES_IP_ALPHA_KM, FES_IP_TAU_FAT};

/* A parameter whose standard error is at least this share of its value [%]
 * is reported as poorly determined, flagged or not. */
#define POORLY_DETERMINED_PCT 10.0

static double iparam_get(const fes_params *p, int i)
{
    switch (i) {
    case FES_IP_ALPHA_A: return p->fatigue.alpha_A;
    case FES_IP_ALPHA_TAU1: return p->fatigue.alpha_tau1;
    case FES_IP_ALPHA_KM: return p->fatigue.alpha_Km;
    case FES_IP_TAU_FAT: return p->fatigue.tau_fat_ms;
    default: return fes_params_get(p, i);
    }
}

static int part_identify(study *s)
{
    const char *cmd = s->cmd;
    /* The subject: the plant's force parameters, fatigue rates unlike Ding's
     * typical ones (the fit starts from those). */
    fes_params truth = s->fresh, start;
    truth.has_fatigue = 1;
    fes_fatigue_default(&truth.fatigue);
    truth.fatigue.r0_follows_km = s->plant.has_fatigue ? s->plant.fatigue.r0_follows_km : 1;
    truth.fatigue.alpha_A = -6e-7;
    truth.fatigue.alpha_tau1 = 3e-5;
    truth.fatigue.alpha_Km = 3e-8;
    truth.fatigue.tau_fat_ms = 90000.0;
    fes_params_preset("ding2003-fatigue", &start);
    start.fatigue.r0_follows_km = truth.fatigue.r0_follows_km;
    const double sigma = 2.0;
    size_t nb = scaled(s, 90, 3);
    fes_train *tr = fes_train_alloc();
    fes_ident *id = fes_ident_alloc();
    fes_noise *nz = fes_noise_alloc(s->o.seed, sigma);
    double *t = NULL, *f = NULL;
    fes_burst *bt = calloc(nb, sizeof *bt), *bf = calloc(nb, sizeof *bf);
    fes_fit_result res;
    memset(&res, 0, sizeof res);
    fes_ofile od = {0}, op = {0}, ob = {0};
    fes_error err;
    int rc = FES_EXIT_FAIL;
    if (!tr || !id || !nz || !bt || !bf) {
        cli_msg(cmd, "out of memory");
        goto out;
    }
    if (on_off(tr, nb, 1.0, &err) < 0) {
        cli_error(cmd, &err);
        goto out;
    }
    size_t n = (size_t)tr->end_ms + 1;
    if (!(t = malloc(n * sizeof *t)) || !(f = malloc(n * sizeof *f))) {
        cli_msg(cmd, "out of memory");
        goto out;
    }
    for (size_t k = 0; k < n; k++)
        t[k] = (double)k;
    if (fes_sim_eval(&truth, tr, 0, t, n, f, NULL, &err) < 0) {
        cli_error(cmd, &err);
        rc = FES_EXIT_USAGE;
        goto out;
    }
    for (size_t k = 0; k < n; k++)
        f[k] += fes_noise_draw(nz);
    /* the recording and its pulses, so `fes identify` can redo the fit */
    FILE *fd = open_out(s, &od, "ident_data.csv");
    FILE *fp = fd ? open_out(s, &op, "ident_pulses.csv") : NULL;
    if (!fd || !fp)
        goto out;
    fputs("t_ms,force_n\n", fd);
    for (size_t k = 0; k < n; k++)
        fprintf(fd, "%.0f,%.17g\n", t[k], f[k]); /* all of it: the file is the data */
    fputs("t_ms,alpha\n", fp);
    for (size_t k = 0; k < tr->n; k++)
        fprintf(fp, "%.0f,1\n", tr->t_ms[k]);
    if (close_out(s, &od) < 0 || close_out(s, &op) < 0)
        goto out;

    fes_fit_options fo;
    fes_fit_options_init(&fo);
    fo.seed = (unsigned long)s->o.seed;
    fo.n_threads = s->o.threads;
    fo.runs = scaled(s, fo.runs, 2);
    if (fes_ident_set_model(id, &start, &err) < 0 || fes_ident_set_free(id, ident_free, 8, &err) < 0 ||
        fes_ident_add_record(id, "ident_data.csv", tr, t, f, n, &err) < 0) {
        cli_error(cmd, &err);
        goto out;
    }
    fprintf(stderr, "fes study: identifying 8 parameters from %zu samples...\n", n);
    double t0 = now_s();
    if (fes_fit(id, &fo, &res, &err) < 0) {
        cli_msg(cmd, "identification: %s", err.msg);
        goto out;
    }
    double fit_s = now_s() - t0;
    char runs_opt[32] = "";
    if (fo.runs != 10)
        snprintf(runs_opt, sizeof runs_opt, " --runs %zu", fo.runs);
    /* the truth's and the fit's trains, burst by burst */
    size_t nt, nf;
    if (fes_session_run(&truth, tr, 100.0, 0, 1.0, bt, nb, &nt, NULL, NULL, &err) < 0 ||
        fes_session_run(&res.params, tr, 100.0, 0, 1.0, bf, nb, &nf, NULL, NULL, &err) < 0) {
        cli_error(cmd, &err);
        goto out;
    }
    FILE *fb = open_out(s, &ob, "ident_bursts.csv");
    if (!fb)
        goto out;
    fputs("train,t_s,peak_truth_n,peak_fit_n,a_truth,a_fit,tau1_truth,tau1_fit,km_truth,km_fit\n",
          fb);
    for (size_t i = 0; i < nt && i < nf; i++)
        fprintf(fb, "%zu,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g\n", i + 1,
                1e-3 * bt[i].t_start_ms, bt[i].peak_n, bf[i].peak_n, bt[i].A, bf[i].A,
                bt[i].tau1_ms, bf[i].tau1_ms, bt[i].Km, bf[i].Km);
    if (close_out(s, &ob) < 0)
        goto out;

    static const char *flag_names[4] = {"at_bound", "large_se", "correlated", "undetermined"};
    json_t *jp = json_array();
    md(s, "## 4. Identifying the fatigue model from a fatiguing session\n\n");
    md(s,
       "A synthetic recording: the plant's force parameters with fatigue rates unlike Ding "
       "2003's typical ones, 1 s on / 1 s off CFT30 at 50 mA for %.0f s, 1 kHz, white noise of "
       "%.0f N (seed %llu): `ident_data.csv`, pulses `ident_pulses.csv`. The fit is `fes "
       "identify`'s default method, a staged fatigue fit (docs/identify.md): %zu runs of PSO + "
       "LM on the force parameters over the first 2 s with the fatigue rates held at the start "
       "values (the ding2003-fatigue preset), then LM on all eight over every sample. It took "
       "%.2f s (%zu evaluations); G = %.4f N^2 against a noise floor of %.0f N^2; the condition "
       "number of the (column-scaled) Jacobian is %.3g. The same fit on the command line:\n\n"
       "    fes identify --data %s --train file:%s --model ding2003-fatigue%s \\\n"
       "        --free A,tau1,tau2,Km,alpha_A,alpha_tau1,alpha_Km,tau_fat --seed %llu%s\n\n",
       1e-3 * tr->end_ms, sigma, s->o.seed, fo.runs, fit_s, res.evals, res.G, sigma * sigma,
       res.cond,
       path_of(s, "ident_data.csv"), path_of(s, "ident_pulses.csv"),
       truth.fatigue.r0_follows_km ? "" : " (with r0_follows_km false)", s->o.seed, runs_opt);
    md(s, "| parameter | unit | truth | start | estimate | std error | se (%% of value) | "
          "error / se | error (%%) | flags |\n");
    md(s, "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    double worst_det = 0, worst_z = 0;
    char undetermined[256] = "", determined[256] = "";
    for (size_t k = 0; k < res.nfree; k++) {
        int i = res.which[k];
        double tv = iparam_get(&truth, i), sv = iparam_get(&start, i), ev = res.x[k];
        double rel = 100.0 * (ev - tv) / fabs(tv), z = (ev - tv) / res.se[k];
        char fl[96] = "";
        json_t *jf = json_array();
        for (int b = 0; b < 4; b++)
            if (res.flags[k] & (1 << b)) {
                size_t u = strlen(fl);
                snprintf(fl + u, sizeof fl - u, "%s%s", u ? ", " : "", flag_names[b]);
                json_array_append_new(jf, json_string(flag_names[b]));
            }
        /* well determined: unflagged with a standard error under 10 % of the value */
        double rse = 100.0 * res.se[k] / fabs(ev);
        int good = !res.flags[k] && rse < POORLY_DETERMINED_PCT;
        char *list = good ? determined : undetermined;
        size_t u = strlen(list);
        snprintf(list + u, sizeof undetermined - u, "%s%s", u ? ", " : "", fes_iparam_names[i]);
        if (good && fabs(rel) > worst_det)
            worst_det = fabs(rel);
        if (fabs(z) > worst_z)
            worst_z = fabs(z);
        md(s, "| %s | %s | %.6g | %.6g | %.6g | %.3g | %.2f | %+.2f | %+.3f | %s |\n",
           fes_iparam_names[i], fes_iparam_units[i], tv, sv, ev, res.se[k], rse, z, rel, fl);
        json_array_append_new(
            jp, json_pack("{s:s,s:s,s:f,s:f,s:f,s:o,s:o,s:o,s:o,s:b,s:o}", "name",
                          fes_iparam_names[i], "unit", fes_iparam_units[i], "truth", tv, "start",
                          sv, "estimate", ev, "se", num(res.se[k]), "se_pct", num(rse),
                          "error_se", num(z), "error_pct", num(rel), "well_determined", good,
                          "flags", jf));
    }
    md(s,
       "\nFlags as in `fes identify`: `large_se` (standard error above half the value), "
       "`correlated` (|r| > 0.99 with another), `undetermined` (a singular direction), "
       "`at_bound`. Poorly determined here: %s (a flag, or a standard error of %.0f %% of the "
       "value or more).\n\n![identification](ident.png)\n\n",
       undetermined[0] ? undetermined : "none", POORLY_DETERMINED_PCT);
    json_object_set_new(
        s->root, "identification",
        json_pack("{s:o,s:o,s:s,s:f,s:f,s:I,s:I,s:o,s:o,s:f,s:I,s:f,s:o}", "truth",
                  model_json(&truth), "start", model_json(&start), "protocol",
                  "1 s on / 1 s off CFT30, alpha 1", "duration_ms", tr->end_ms, "noise_sd_n",
                  sigma, "seed", (json_int_t)s->o.seed, "n_samples", (json_int_t)n, "G",
                  num(res.G), "condition_number", num(res.cond), "fit_s", fit_s, "evaluations",
                  (json_int_t)res.evals, "fresh_ms", fo.fresh_ms, "parameters", jp));
    json_object_set_new(json_object_get(s->root, "identification"), "fit",
                        model_json(&res.params));
    snprintf(s->readme[3], sizeof s->readme[3],
             "From a %.3g-minute synthetic fatiguing recording with 2 N of noise, the staged "
             "fatigue fit recovers %s within %.2f %% of the truth in %.1f s, every estimate "
             "within %.1f standard errors of it%s%s%s.",
             tr->end_ms / 60000.0, determined[0] ? determined : "no parameter", worst_det,
             fit_s, worst_z, undetermined[0] ? "; these data leave " : "", undetermined,
             undetermined[0] ? " poorly determined (a standard error of 10 % of the value or "
                               "more), and the fit says so"
                             : "");

    char body[2048];
    snprintf(body, sizeof body,
             "  set multiplot layout 2,1 title 'Fatigue identified from a %.0f s synthetic "
             "recording (2 N noise)'\n"
             "  set grid\n  set lmargin at screen 0.09\n  set rmargin at screen 0.80\n  set key outside right top\n  set xrange [0:%.0f]\n"
             "  set ylabel 'peak force of each train (N)'\n  set yrange [0:*]\n"
             "  plot 'ident_bursts.csv' every ::1 using 2:3 with lines lw 4 lc rgb '#b0b0b0' "
             "title 'truth', \\\n"
             "       '' every ::1 using 2:4 with lines lw 1.5 dt 2 lc rgb '#c0392b' title "
             "'identified model'\n"
             "  set xlabel 'time (s)'\n  set ylabel 'state / rest value (truth)'\n"
             "  set key outside right center\n"
             "  plot 'ident_bursts.csv' every ::1 using 2:($5/%.10g) with lines lw 4 lc rgb "
             "'#aec7e8' title 'A truth', \\\n"
             "       '' every ::1 using 2:($6/%.10g) with lines lw 1.5 dt 2 lc rgb '#1f77b4' "
             "title 'A fit', \\\n"
             "       '' every ::1 using 2:($7/%.10g) with lines lw 4 lc rgb '#ffbb78' title "
             "'tau1 truth', \\\n"
             "       '' every ::1 using 2:($8/%.10g) with lines lw 1.5 dt 2 lc rgb '#ff7f0e' "
             "title 'tau1 fit', \\\n"
             "       '' every ::1 using 2:($9/%.10g) with lines lw 4 lc rgb '#98df8a' title "
             "'Km truth', \\\n"
             "       '' every ::1 using 2:($10/%.10g) with lines lw 1.5 dt 2 lc rgb '#2ca02c' "
             "title 'Km fit'\n"
             "  unset multiplot",
             1e-3 * tr->end_ms, 1e-3 * tr->end_ms, truth.A, truth.A, truth.tau1_ms, truth.tau1_ms,
             truth.Km, truth.Km);
    figure(s, "ident", 1000, 760, body);
    rc = 0;
out:
    fes_ofile_abort(&od);
    fes_ofile_abort(&op);
    fes_ofile_abort(&ob);
    fes_fit_result_release(&res);
    free(bt);
    free(bf);
    free(t);
    free(f);
    fes_noise_free(nz);
    fes_ident_free(id);
    fes_train_free(tr);
    return rc;
}

/* ====================================================================== */
/* The command                                                            */
/* ====================================================================== */

static int parse_noise(const char *cmd, const char *arg, study_opts *o)
{
    char buf[512];
    snprintf(buf, sizeof buf, "%s", arg);
    o->n_noise = 0;
    /* comma-separated, no empty field */
    for (char *tok = buf, *next; tok; tok = next) {
        next = strchr(tok, ',');
        if (next)
            *next++ = '\0';
        double v;
        if (o->n_noise == MAX_NOISE) {
            cli_msg(cmd, "--noise: at most %d levels", MAX_NOISE);
            return -1;
        }
        if (!*tok) {
            cli_msg(cmd, "--noise: '%s' has an empty level", arg);
            return -1;
        }
        if (cli_double_min(cmd, "--noise", tok, 0, 0, "N", &v) < 0)
            return -1;
        o->noise[o->n_noise++] = v;
    }
    return 0;
}

int cmd_study(int argc, char **argv)
{
    const char *cmd = "study";
    static const struct option longopts[] = {
        {"out", required_argument, NULL, 'o'},      {"seed", required_argument, NULL, 's'},
        {"model", required_argument, NULL, 'm'},    {"target", required_argument, NULL, 'T'},
        {"duration", required_argument, NULL, 'D'}, {"band", required_argument, NULL, 'b'},
        {"window", required_argument, NULL, 'w'},   {"period", required_argument, NULL, 'P'},
        {"pulse-width", required_argument, NULL, 'W'},
        {"error", required_argument, NULL, 'e'},    {"noise", required_argument, NULL, 'n'},
        {"delay", required_argument, NULL, 'd'},    {"scale", required_argument, NULL, 'x'},
        {"threads", required_argument, NULL, 'j'},  {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0}};
    cli_opts opts = {.cmd = cmd, .shortopts = ":o:h", .longopts = longopts};
    study s;
    memset(&s, 0, sizeof s);
    s.cmd = cmd;
    study_opts *o = &s.o;
    *o = (study_opts){.out = "study",
                      .seed = 1,
                      .target_n = 100.0,
                      .duration_s = 120.0,
                      .band_pct = 5.0,
                      .window_ms = FES_HOLD_WINDOW_MS_DEFAULT,
                      .period_ms = 20.0,
                      .width_us = 500.0,
                      .error_pct = 30.0,
                      .noise = {1.0, 2.0, 5.0},
                      .n_noise = 3,
                      .delay = 1,
                      .threads = 1,
                      .scale = 1.0};
    const char *env = getenv("FES_TEST_SCALE");
    if (env && atof(env) > 0 && atof(env) <= 1)
        o->scale = atof(env);
    int c, rc = FES_EXIT_USAGE;
    optind = 1;
    while ((c = cli_getopt(&opts, argc, argv)) != -1) {
        int bad = 0;
        switch (c) {
        case 'o': o->out = optarg; break;
        case 's': bad = cli_u64(cmd, "--seed", optarg, &o->seed); break;
        case 'm': o->model = optarg; break;
        case 'T': bad = cli_double_min(cmd, "--target", optarg, 0, 0, "N", &o->target_n); break;
        case 'D':
            bad = cli_double_min(cmd, "--duration", optarg, 0, 0, "s", &o->duration_s);
            if (!bad && o->duration_s > 1e4) {
                cli_msg(cmd, "--duration: %s s is more than the 10000 s this study allows", optarg);
                bad = -1;
            }
            break;
        case 'b':
            bad = cli_double_min(cmd, "--band", optarg, 0, 0, "%", &o->band_pct);
            if (!bad && !(o->band_pct < 100)) {
                cli_msg(cmd, "--band: %s %% must be below 100", optarg);
                bad = -1;
            }
            break;
        case 'w': bad = cli_double_min(cmd, "--window", optarg, 1, 1, "ms", &o->window_ms); break;
        case 'P': bad = cli_double_min(cmd, "--period", optarg, 0, 0, "ms", &o->period_ms); break;
        case 'W':
            bad = cli_double_min(cmd, "--pulse-width", optarg, 0, 0, "us", &o->width_us);
            break;
        case 'e':
            bad = cli_double_min(cmd, "--error", optarg, 0, 0, "%", &o->error_pct);
            if (!bad && !(o->error_pct < 100)) {
                cli_msg(cmd, "--error: %s %% must be below 100", optarg);
                bad = -1;
            }
            break;
        case 'n': bad = parse_noise(cmd, optarg, o); break;
        case 'd': bad = cli_size(cmd, "--delay", optarg, 0, 50, &o->delay); break;
        case 'x':
            bad = cli_double_min(cmd, "--scale", optarg, 0, 0, "", &o->scale);
            if (!bad && o->scale > 1) {
                cli_msg(cmd, "--scale: %s must be in (0, 1]", optarg);
                bad = -1;
            }
            break;
        case 'j': bad = cli_size(cmd, "--threads", optarg, 0, 1024, &o->threads); break;
        case 'h': fputs(usage, stdout); return FES_EXIT_OK;
        default: return FES_EXIT_USAGE;
        }
        if (bad)
            return FES_EXIT_USAGE;
    }
    if (o->window_ms > 1e3 * o->duration_s) {
        cli_msg(cmd, "--window %.9g ms is longer than the --duration %.9g s", o->window_ms,
                o->duration_s);
        return FES_EXIT_USAGE;
    }
    /* the plant */
    if (o->model) {
        if ((rc = cli_load_model(cmd, o->model, &s.plant)) != 0)
            return rc;
    } else {
        fes_params_preset("paper", &s.plant);
        s.plant.has_fatigue = 1;
        fes_fatigue_default(&s.plant.fatigue);
    }
    s.fresh = s.plant;
    s.fresh.has_fatigue = 0;
    /* everything that can be rejected before writing: the target on the
     * fresh muscle */
    {
        fes_control_options safe, cst;
        loop_safe(&s, &safe);
        fes_error err;
        if (fes_strategy_constant(&s.plant, &safe, o->target_n, &cst, NULL, &err) < 0) {
            cli_msg(cmd, "--target: %s", err.msg);
            return FES_EXIT_USAGE;
        }
    }
    if (cli_make_dirs(cmd, o->out, 1) < 0)
        return FES_EXIT_USAGE;
    if (cli_probe_output(cmd, path_of(&s, "study.json")) != 0)
        return FES_EXIT_USAGE;

    rc = FES_EXIT_FAIL;
    s.plots = plot_available();
    if (!s.plots)
        cli_msg(cmd, "warning: gnuplot (svg, pngcairo) not found: writing the .gp scripts only");
    s.root = json_object();
    json_t *prov = cli_provenance();
    if (prov)
        json_object_set_new(prov, "seed", json_integer((json_int_t)o->seed));
    json_object_set_new(s.root, "provenance", prov ? prov : json_null());
    json_t *jn = json_array();
    for (size_t i = 0; i < o->n_noise; i++)
        json_array_append_new(jn, json_real(o->noise[i]));
    json_object_set_new(
        s.root, "settings",
        json_pack("{s:s,s:I,s:s,s:f,s:f,s:f,s:f,s:f,s:f,s:f,s:o,s:I,s:f,s:I}", "out", o->out,
                  "seed", (json_int_t)o->seed, "model",
                  o->model ? o->model : "paper + ding2003 fatigue", "target_n", o->target_n,
                  "duration_s", o->duration_s, "band_pct", o->band_pct, "window_ms",
                  o->window_ms, "period_ms", o->period_ms, "pulse_width_us", o->width_us,
                  "error_pct", o->error_pct, "noise_n", jn, "delay_pulses",
                  (json_int_t)o->delay, "scale", o->scale, "threads", (json_int_t)o->threads));
    json_object_set_new(s.root, "plant", model_json(&s.plant));

    double t_start = now_s();
    md(&s, "# fes study: fatigue, robustness and fatigue identification\n\n");
    md(&s,
       "Made by `%s` (fes %s, seed %llu%s). Every number below is in `study.json`; the same "
       "command and seed give the same numbers (timings aside).\n\n",
       cli_command_line(), FES_VERSION, o->seed,
       o->scale < 1 ? ", scaled down: not the full study" : "");
    if (o->model)
        md(&s, "The plant is `%s`.\n\n", o->model);
    else
        md(&s,
           "The plant is the paper's identified muscle (Table 2: A %.4g N/ms, tau1 %.4g ms, "
           "tau2 %.4g ms, Km %.4g, R0 = Km + 1.04, tau_c 20 ms) with Ding et al. 2003's typical "
           "fatigue rates (alpha_A %.3g ms^-2, alpha_tau1 %.3g N^-1, alpha_Km %.3g ms^-1 N^-1, "
           "tau_fat %.0f ms, R0 following the fatigued Km): the muscle the paper's PID was "
           "tuned for, now tiring. alpha = 1 is 50 mA; the safe loop's limit is 130 mA.\n\n",
           s.plant.A, s.plant.tau1_ms, s.plant.tau2_ms, s.plant.Km, s.plant.fatigue.alpha_A,
           s.plant.fatigue.alpha_tau1, s.plant.fatigue.alpha_Km, s.plant.fatigue.tau_fat_ms);

    fprintf(stderr, "fes study: session...\n");
    if ((rc = part_session(&s)) != 0)
        goto cleanup;
    fprintf(stderr, "fes study: tuning on the fresh model...\n");
    tuned tp, ts;
    fes_control_options lp, ls;
    loop_paper(&s, &lp);
    loop_safe(&s, &ls);
    fes_error err;
    if ((rc = tune_loop(&s, &lp, &tp, &err)) < 0 || (rc = tune_loop(&s, &ls, &ts, &err)) < 0) {
        cli_msg(cmd, "tuning: %s", err.msg);
        rc = cli_exit_code(rc);
        goto cleanup;
    }
    json_object_set_new(
        s.root, "tuning",
        json_pack("{s:s,s:I,s:{s:o,s:o,s:o,s:I},s:{s:o,s:o,s:o,s:I}}", "refs",
                  "80@1000, 120@1000, 150@1000 on the fresh plant", "seed",
                  (json_int_t)o->seed, "paper_loop", "gains", gains_json(&tp.g), "mse",
                  num(tp.mse), "mse_table1", num(tp.mse_table1), "evals", (json_int_t)tp.evals,
                  "safe_loop", "gains", gains_json(&ts.g), "mse", num(ts.mse), "mse_table1",
                  num(ts.mse_table1), "evals", (json_int_t)ts.evals));
    fprintf(stderr, "fes study: endurance...\n");
    if ((rc = part_endurance(&s, &tp, &ts)) != 0)
        goto cleanup;
    fprintf(stderr, "fes study: robustness...\n");
    if ((rc = part_robust(&s, &ts)) != 0)
        goto cleanup;
    fprintf(stderr, "fes study: identification...\n");
    if ((rc = part_identify(&s)) != 0)
        goto cleanup;
    double total_s = now_s() - t_start;
    json_object_set_new(s.root, "total_s", json_real(total_s));

    md(&s, "## README paragraph\n\n");
    md(&s, "### Beyond the paper: fatigue and robustness\n\n");
    md(&s,
       "`fes study` (docs/study.md) runs the paper's controllers against a muscle that tires "
       "(Ding 2003's fatigue model on the paper's identified muscle), in one seeded "
       "command.\n");
    for (int i = 0; i < 4; i++)
        md(&s, "%s%s", s.readme[i], i < 3 ? "\n" : "\n\n");
    md(&s, "The whole study took %.1f s.\n", total_s);
    json_t *jr = json_array();
    for (int i = 0; i < 4; i++)
        json_array_append_new(jr, json_string(s.readme[i]));
    json_object_set_new(s.root, "readme", jr);

    if (s.md_oom) {
        cli_msg(cmd, "out of memory");
        goto cleanup;
    }
    fes_ofile om = {0};
    FILE *fm = open_out(&s, &om, "study.md");
    if (!fm)
        goto cleanup;
    fwrite(s.md, 1, s.md_len, fm);
    if (close_out(&s, &om) < 0)
        goto cleanup;
    fes_error jerr;
    if (fes_json_write_file(s.root, path_of(&s, "study.json"), &jerr) < 0) {
        cli_error(cmd, &jerr);
        goto cleanup;
    }
    fprintf(stderr, "fes study: wrote %s/study.md, study.json, CSVs and figures in %.1f s\n",
            o->out, total_s);
    for (int i = 0; i < 4; i++)
        printf("%s\n", s.readme[i]);
    rc = FES_EXIT_OK;
cleanup:
    json_decref(s.root);
    free(s.md);
    return rc;
}
