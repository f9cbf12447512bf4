/*
 * study_knee.c - part 6 of `fes study`, and `fes study knee` alone: the
 * tuned PID and the NMPC holding knee extension steps while the muscle
 * tires (fes/study_knee.h). knee.csv (each controller's steps),
 * knee_trace.csv and the knee figure (the angle and the current of each),
 * study.json's "knee", a table.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "fes/joint.h"
#include "fes/study_knee.h"
#include "plot.h"
#include "study.h"
#include "fes/joint_json.h"

/* The trace: every TRACE_MS of each session. */
#define TRACE_MS 10.0

typedef struct trace {
    size_t n, cap;
    double *t, *ref;                          /* [n] */
    double *theta[FES_KNEE_STUDY_NCTL];       /* [n] */
    double *current[FES_KNEE_STUDY_NCTL];     /* [n] the current held */
    double held_ma[FES_KNEE_STUDY_NCTL];
} trace;

static int on_event(int k, const fes_control_event *ev, void *ctx)
{
    trace *tr = ctx;
    if (ev->kind == FES_CONTROL_EVENT_PULSE) {
        tr->held_ma[k] = ev->pulse.current_ma;
        return 0;
    }
    double t = ev->sample.t_ms;
    double q = t / TRACE_MS;
    if (fabs(q - round(q)) > 1e-9)
        return 0;
    size_t i = (size_t)llround(q);
    if (i >= tr->cap)
        return 0;
    tr->t[i] = t;
    tr->ref[i] = ev->sample.ref_n;
    tr->theta[k][i] = ev->sample.theta_deg;
    tr->current[k][i] = tr->held_ma[k];
    if (i + 1 > tr->n)
        tr->n = i + 1;
    return 0;
}

static void trace_free(trace *tr)
{
    free(tr->t);
    free(tr->ref);
    for (int k = 0; k < FES_KNEE_STUDY_NCTL; k++) {
        free(tr->theta[k]);
        free(tr->current[k]);
    }
}

static int trace_alloc(trace *tr, double duration_ms)
{
    memset(tr, 0, sizeof *tr);
    tr->cap = (size_t)(duration_ms / TRACE_MS) + 1;
    int ok = (tr->t = calloc(tr->cap, sizeof(double))) && (tr->ref = calloc(tr->cap, sizeof(double)));
    for (int k = 0; ok && k < FES_KNEE_STUDY_NCTL; k++)
        ok = (tr->theta[k] = calloc(tr->cap, sizeof(double))) &&
             (tr->current[k] = calloc(tr->cap, sizeof(double)));
    return ok ? 0 : -1;
}

/* The options of the part from the study's. */
static void part_options(const study *s, fes_knee_study_options *ko)
{
    fes_knee_study_options_init(ko);
    ko->seed = (unsigned long)s->o.seed;
    ko->scale = s->o.scale;
    ko->n_threads = s->o.threads;
    ko->pulse_width_us = s->o.width_us;
    if (s->knee_period_ms > 0)
        ko->period_ms = s->knee_period_ms;
    if (s->knee_step_ms > 0)
        ko->step_ms = s->knee_step_ms;
    if (s->knee_cycles > 0)
        ko->cycles = s->knee_cycles;
    if (s->knee_reach > 0)
        ko->reach = s->knee_reach;
}

static json_t *session_json(const fes_knee_study_session *x, int k)
{
    json_t *tails = json_array();
    for (size_t i = 0; i < x->n_steps; i++)
        json_array_append_new(tails, cli_num(x->tail_err_deg[i]));
    const fes_control_metrics *m = &x->metrics;
    return json_pack("{s:s,s:o,s:o,s:o,s:I,s:I,s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:s,s:o,s:f}",
                     "controller", fes_knee_study_ctl_name(k), "mse_deg2", cli_num(m->mse),
                     "rmse_deg", cli_num(m->rmse), "iae_deg_ms", cli_num(m->iae), "steps",
                     (json_int_t)x->n_steps, "steps_held", (json_int_t)x->n_held,
                     "tail_max_err_deg", tails, "mse_first_cycle_deg2",
                     cli_num(x->mse_first_deg2), "mse_last_cycle_deg2",
                     cli_num(x->mse_last_deg2), "current_first_cycle_ma",
                     cli_num(x->current_first_ma), "current_last_cycle_ma",
                     cli_num(x->current_last_ma), "current_max_ma", cli_num(m->current_max_ma),
                     "current_mean_ma", cli_num(m->current_mean_ma), "fault",
                     fes_pid_fault_name(m->fault), "charge_total_uc",
                     cli_num(m->charge_total_uc), "run_s", x->decide_s);
}

int study_knee(study *s)
{
    const char *cmd = s->cmd;
    fes_error err;
    fes_error_clear(&err); /* a message without a source leaves it unset */
    fes_knee_study_options ko;
    part_options(s, &ko);
    fes_params plant = s->plant;
    if (!plant.has_joint) {
        fes_joint_preset("knee", &plant.joint);
        plant.has_joint = 1;
    }
    /* the trace needs the length before the run: the same scaling */
    size_t cycles = fes_study_scaled(ko.cycles, ko.scale, 1);
    trace tr;
    fes_ofile of = {0}, ot = {0};
    int rc = FES_EXIT_FAIL;
    if (trace_alloc(&tr, (double)cycles * FES_KNEE_STUDY_NSTEP * ko.step_ms) < 0) {
        cli_msg(cmd, "out of memory");
        goto out;
    }
    fes_knee_study_result *r = calloc(1, sizeof *r);
    if (!r) {
        cli_msg(cmd, "out of memory");
        goto out;
    }
    double t0 = cli_now_s();
    int lrc = fes_knee_study_run(&plant, &ko, r, on_event, &tr, &err);
    double run_s = cli_now_s() - t0;
    if (lrc < 0) {
        cli_error(cmd, &err);
        rc = cli_exit_code(lrc);
        goto out_r;
    }
    FILE *f = study_open(s, &of, "knee.csv");
    FILE *g = f ? study_open(s, &ot, "knee_trace.csv") : NULL;
    if (!f || !g)
        goto out_r;
    fputs("controller,step,t_end_ms,ref_deg,tail_max_err_deg,held\n", f);
    for (int k = 0; k < FES_KNEE_STUDY_NCTL; k++)
        for (size_t i = 0; i < r->s[k].n_steps; i++)
            fprintf(f, "%s,%zu,%.10g,%.10g,%.6g,%d\n", fes_knee_study_ctl_name(k), i + 1,
                    (double)(i + 1) * ko.step_ms, r->levels_deg[i % FES_KNEE_STUDY_NSTEP],
                    r->s[k].tail_err_deg[i], r->s[k].tail_err_deg[i] <= ko.tol_deg);
    fputs("t_ms,ref_deg", g);
    for (int k = 0; k < FES_KNEE_STUDY_NCTL; k++)
        fprintf(g, ",theta_%s_deg", fes_knee_study_ctl_name(k));
    for (int k = 0; k < FES_KNEE_STUDY_NCTL; k++)
        fprintf(g, ",current_%s_ma", fes_knee_study_ctl_name(k));
    fputc('\n', g);
    for (size_t i = 0; i < tr.n; i++) {
        fprintf(g, "%.10g,%.10g", tr.t[i], tr.ref[i]);
        for (int k = 0; k < FES_KNEE_STUDY_NCTL; k++)
            fprintf(g, ",%.10g", tr.theta[k][i]);
        for (int k = 0; k < FES_KNEE_STUDY_NCTL; k++)
            fprintf(g, ",%.6g", tr.current[k][i]);
        fputc('\n', g);
    }
    if (study_close(s, &of) < 0 || study_close(s, &ot) < 0)
        goto out_r;

    json_t *jl = json_array(), *js = json_array();
    for (int i = 0; i < FES_KNEE_STUDY_NSTEP; i++)
        json_array_append_new(jl, json_real(r->levels_deg[i]));
    for (int k = 0; k < FES_KNEE_STUDY_NCTL; k++)
        json_array_append_new(js, session_json(&r->s[k], k));
    json_object_set_new(
        s->root, "knee",
        json_pack("{s:o,s:f,s:f,s:f,s:o,s:I,s:f,s:f,s:f,s:f,s:o,s:o,s:I,s:o,s:f}", "plant",
                  fes_model_json(&plant),
                  "theta_rest_deg", r->theta_rest_deg, "theta_reach_deg", r->theta_reach_deg,
                  "reach", ko.reach, "levels_deg", jl, "cycles", (json_int_t)r->cycles,
                  "step_ms", ko.step_ms, "period_ms", ko.period_ms, "tail_ms", ko.tail_ms,
                  "tol_deg", ko.tol_deg, "pid_gains", fes_gains_json(&r->pid.gains),
                  "pid_tuning_mse_deg2", cli_num(r->pid.mse), "pid_tuning_evals",
                  (json_int_t)r->pid.evals, "sessions", js, "run_s", run_s));

    study_md(s, "## 6. The knee: the tuned PID and the NMPC holding extension steps under "
                "fatigue\n\n");
    study_md(s,
             "The plant's muscle drives the seated knee (docs/knee.md: gravity, Riener & "
             "Edrich's passive moment, damping, the moment arm) and the controllers hold the "
             "knee's angle. At rest the knee sits at %.2f deg; %.2f x the current limit "
             "(alpha %.3g) held for 4 s extends it to %.2f deg on the fresh muscle. The steps, "
             "%.0f ms each, at %.2f, %.2f and %.2f deg (%.2f, %.2f and %.2f of the way from "
             "rest to there), are repeated %zu times (%.0f s) while the muscle tires; a pulse "
             "every %.0f ms, at most 130 mA, the hard stop at 0 deg. The PID was tuned "
             "(PSO + Nelder-Mead, %zu evaluations, Kp %.4g, Ki %.4g, Kd %.4g per deg) on one "
             "staircase of the fresh muscle (%.4g deg^2 there); the NMPC runs with the fresh "
             "muscle as its model (the fatigue unknown to it) and with the plant's own fatigue "
             "model. A step is held when |error| stays within %.0f deg over its last %.0f ms. "
             "%.3f s in all.\n\n",
             r->theta_rest_deg, ko.reach, r->alpha_max * ko.reach, r->theta_reach_deg,
             ko.step_ms, r->levels_deg[0], r->levels_deg[1], r->levels_deg[2],
             fes_knee_study_depth[0], fes_knee_study_depth[1], fes_knee_study_depth[2],
             r->cycles, 1e-3 * r->duration_ms, ko.period_ms, r->pid.evals, r->pid.gains.Kp,
             r->pid.gains.Ki, r->pid.gains.Kd, r->pid.mse, ko.tol_deg, ko.tail_ms, run_s);
    study_md(s, "| controller | MSE (deg^2) | steps held | first cycle MSE | last cycle MSE "
                "| mean current first / last cycle (mA) | max current (mA) | run (s) |\n"
                "| --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for (int k = 0; k < FES_KNEE_STUDY_NCTL; k++) {
        const fes_knee_study_session *x = &r->s[k];
        study_md(s, "| %s | %.4g | %zu / %zu | %.4g | %.4g | %.1f / %.1f | %.1f | %.2f |\n",
                 fes_knee_study_ctl_name(k), x->metrics.mse, x->n_held, x->n_steps,
                 x->mse_first_deg2, x->mse_last_deg2, x->current_first_ma, x->current_last_ma,
                 x->metrics.current_max_ma, x->decide_s);
    }
    study_md(s, "\n![knee](knee.png)\n\n");

    char body[2048];
    snprintf(body, sizeof body,
             "  set datafile separator ','\n"
             "  set multiplot layout 2,1 title 'Knee extension steps under fatigue'\n"
             "  set grid\n  set key outside right\n  set xrange [0:%.6g]\n"
             "  set ylabel 'knee flexion (deg)'\n  set yrange [*:*] reverse\n"
             "  plot 'knee_trace.csv' every ::1 using ($1/1000):2 with lines lw 2 lc rgb "
             "'#000000' title 'reference', \\\n"
             "       '' every ::1 using ($1/1000):3 with lines lw 1.5 lc rgb '#c0392b' title "
             "'PID', \\\n"
             "       '' every ::1 using ($1/1000):4 with lines lw 1.5 lc rgb '#2471a3' title "
             "'NMPC (fresh model)', \\\n"
             "       '' every ::1 using ($1/1000):5 with lines lw 1.5 lc rgb '#229954' title "
             "'NMPC (fatigue model)'\n"
             "  set xlabel 'time (s)'\n  set ylabel 'current (mA)'\n"
             "  set yrange [0:*] noreverse\n"
             "  plot 'knee_trace.csv' every ::1 using ($1/1000):6 with steps lc rgb '#c0392b' "
             "title 'PID', \\\n"
             "       '' every ::1 using ($1/1000):7 with steps lc rgb '#2471a3' title 'NMPC "
             "(fresh model)', \\\n"
             "       '' every ::1 using ($1/1000):8 with steps lc rgb '#229954' title 'NMPC "
             "(fatigue model)'\n"
             "  unset multiplot",
             1e-3 * r->duration_ms);
    study_figure(s, "knee", 1100, 760, body);
    rc = 0;
out_r:
    free(r);
out:
    fes_ofile_abort(&of);
    fes_ofile_abort(&ot);
    trace_free(&tr);
    return rc;
}

static const char knee_usage[] =
    "usage: fes study knee [--model MODEL] [--joint knee|FILE] [--out DIR] [--seed N]\n"
    "                      [--period MS] [--step MS] [--cycles N] [--reach X]\n"
    "                      [--scale X] [--threads N]\n"
    "\n"
    "Part 6 of 'fes study' alone: the PSO-tuned PID and the NMPC (with the fresh\n"
    "muscle as its model, and with the plant's fatigue model) holding knee\n"
    "extension steps while the muscle tires. The steps are ones the muscle can\n"
    "hold: from the knee's rest posture towards the angle that --reach x the\n"
    "current limit holds on the fresh muscle (0.30, 0.70 and 0.50 of the way),\n"
    "--step ms each, the staircase repeated --cycles times. A step is held when\n"
    "its last 500 ms stay within 3 deg. Writes DIR/study.md, DIR/study.json\n"
    "(\"knee\"), knee.csv, knee_trace.csv and the knee figure (docs/knee.md).\n"
    "\n"
    "  --model MODEL  the plant (default ding2003-fatigue); a preset or a JSON file\n"
    "  --joint J      knee (default, unless the model has a joint block) or a file\n"
    "  --out DIR      output directory (default study-knee; created if missing)\n"
    "  --seed N       seed of the tuning (default 1)\n"
    "  --period MS    pulse period (default 25 ms)\n"
    "  --step MS      length of each step (default 3000 ms, at least 1000)\n"
    "  --cycles N     staircases in a row, 1 to 100 (default 4)\n"
    "  --reach X      in (0, 1]: the fraction of the current limit whose steady\n"
    "                 angle bounds the steps (default 0.5)\n"
    "  --scale X      in (0, 1]: fewer cycles and a smaller tuning budget\n"
    "                 (default 1, or FES_TEST_SCALE)\n"
    "  --threads N    threads of the tuning (default 1; results do not depend on it)\n"
    "\n"
    "example: fes study knee --model ding2003-fatigue --out knee\n";

int cmd_study_knee(int argc, char **argv)
{
    const char *cmd = "study knee";
    static const struct option longopts[] = {
        {"model", required_argument, NULL, 'm'},  {"joint", required_argument, NULL, 'J'},
        {"out", required_argument, NULL, 'o'},    {"seed", required_argument, NULL, 's'},
        {"period", required_argument, NULL, 'P'}, {"step", required_argument, NULL, 'S'},
        {"cycles", required_argument, NULL, 'c'}, {"reach", required_argument, NULL, 'r'},
        {"scale", required_argument, NULL, 'x'},  {"threads", required_argument, NULL, 'j'},
        {"help", no_argument, NULL, 'h'},         {NULL, 0, NULL, 0}};
    cli_opts opts = {.cmd = cmd, .shortopts = ":h", .longopts = longopts};
    study s;
    memset(&s, 0, sizeof s);
    s.cmd = cmd;
    study_opts *o = &s.o;
    o->out = "study-knee";
    o->seed = 1;
    o->scale = 1.0;
    o->threads = 1;
    o->width_us = 500.0;
    const char *env = getenv("FES_TEST_SCALE");
    if (env && atof(env) > 0 && atof(env) <= 1)
        o->scale = atof(env);
    const char *joint = NULL;
    int c;
    optind = 1;
    while ((c = cli_getopt(&opts, argc, argv)) != -1) {
        int bad = 0;
        switch (c) {
        case 'm': o->model = optarg; break;
        case 'J': joint = optarg; break;
        case 'o': o->out = optarg; break;
        case 's': bad = cli_u64(cmd, "--seed", optarg, &o->seed); break;
        case 'P':
            bad = cli_double_min(cmd, "--period", optarg, 0, 0, "ms", &s.knee_period_ms);
            if (!bad && s.knee_period_ms > 1000) {
                cli_msg(cmd, "--period: %s ms is above 1000 ms", optarg);
                bad = -1;
            }
            break;
        case 'S':
            bad = cli_double_min(cmd, "--step", optarg, 1000, 1, "ms", &s.knee_step_ms);
            if (!bad && s.knee_step_ms > 600000) {
                cli_msg(cmd, "--step: %s ms is above 600000 ms", optarg);
                bad = -1;
            }
            break;
        case 'c':
            bad = cli_size(cmd, "--cycles", optarg, 1, FES_KNEE_STUDY_MAX_CYCLES, &s.knee_cycles);
            break;
        case 'r': bad = cli_fraction(cmd, "--reach", optarg, &s.knee_reach); break;
        case 'x': bad = cli_fraction(cmd, "--scale", optarg, &o->scale); break;
        case 'j': bad = cli_size(cmd, "--threads", optarg, 0, 1024, &o->threads); break;
        case 'h': fputs(knee_usage, stdout); return FES_EXIT_OK;
        default: return FES_EXIT_USAGE;
        }
        if (bad)
            return FES_EXIT_USAGE;
    }
    if (optind < argc) {
        cli_msg(cmd, "unexpected argument '%s'", argv[optind]);
        return FES_EXIT_USAGE;
    }
    int rc = cli_load_model(cmd, o->model ? o->model : "ding2003-fatigue", &s.plant);
    if (rc != 0)
        return rc;
    if (joint || !s.plant.has_joint) {
        fes_error err;
        fes_error_clear(&err);
        if ((rc = fes_joint_resolve(joint ? joint : "knee", &s.plant.joint, &err)) < 0) {
            cli_error(cmd, &err);
            return cli_exit_code(rc);
        }
        s.plant.has_joint = 1;
    }
    s.fresh = s.plant;
    s.fresh.has_fatigue = 0;
    if (cli_make_dirs(cmd, o->out, 1) < 0 || cli_probe_output(cmd, study_path(&s, "study.json")))
        return FES_EXIT_USAGE;
    study_begin(&s);
    double t_start = cli_now_s();
    study_md(&s, "# fes study knee: holding the knee's angle under fatigue\n\n");
    study_md(&s, "Made by `%s` (fes %s, seed %llu%s); the plant is `%s`. Every number below is "
                 "in `study.json`.\n\n",
             cli_command_line(), FES_VERSION, o->seed,
             o->scale < 1 ? ", scaled down: not the full study" : "",
             o->model ? o->model : "ding2003-fatigue");
    rc = study_knee(&s);
    if (rc == 0) {
        json_object_set_new(s.root, "total_s", json_real(cli_now_s() - t_start));
        rc = study_write(&s);
    }
    json_decref(s.root);
    free(s.md);
    return rc;
}
