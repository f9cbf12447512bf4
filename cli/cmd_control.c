/*
 * cmd_control.c - `fes control`: a closed-loop PID session on a muscle
 * model; the 1 ms trace, the per-pulse program a stimulator would play, and
 * the tracking metrics.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include <jansson.h>

#include "fes/control.h"
#include "fes/result_json.h"
#include "knee.h"
#include "fes/io.h"
#include "fes/model_json.h"
#include "fes/nmpc.h"
#include "loop.h"
#include "plot.h"

static const char usage[] =
    "usage: fes control --model MODEL --gains KP,KI,KD|GAINS.json --period MS --ref REF\n"
    "       fes control --controller nmpc [--horizon N] [--w-rate W] [--w-effort W]\n"
    "                   --model MODEL --period MS --ref REF\n"
    "                   [--alpha-max X] [--anti-windup none|clamp|backcalc]\n"
    "                   [--derivative error|measurement] [-o OUT.csv] [--pulses OUT.csv]\n"
    "                   [--json OUT.json] [--plot FILE.png|FILE.svg] [more options below]\n"
    "\n"
    "Simulate the closed loop: at every pulse (k*T < the reference's end) the PID\n"
    "(Eq. 8) sets that pulse's amplitude alpha from e = F_ref - F at the pulse time.\n"
    "Writes t_ms,ref_n,force_n,alpha,current_ma,stim on the 1 ms grid (alpha and\n"
    "current held from the last pulse, stim = u*(t) of Eq. 11) to -o (default:\n"
    "standard output).\n"
    "\n"
    "  --gains G         KP,KI,KD (per pulse, alpha per N; >= 0) or a JSON file with\n"
    "                    top-level Kp, Ki, Kd (what 'fes tune --json' writes)\n"
    "%s"
    "  --plant MODEL     simulate this muscle instead of --model's, for either\n"
    "                    controller (the NMPC keeps --model as its own model)\n"
    "  --ref REF         reference force: V@D pieces joined by commas, a staircase\n"
    "                    (80@1000,130@1000,180@1000: V newtons for D ms each), or\n"
    "                    file:PATH, a CSV t_ms,ref_n linearly interpolated\n"
    "  --joint J         the muscle drives a knee: knee or a joint file (docs/knee.md)\n"
    "  --ref-angle REF   control the knee's angle (degrees) instead, by the PID on\n"
    "                    -theta or the NMPC on the knee's model; columns and\n"
    "                    metrics in degrees, each step's max_abs_err_last500_deg\n"
    "                    (docs/knee.md)\n"
    "  --angle-min DEG   its hard stop: no current below DEG (default 0)\n"
    "%s"
    "  --seed S          seed of the measurement noise (default 1; --noise-seed is\n"
    "                    the same option, as in fes tune)\n"
    "  --settle-band PCT the band of settle_ms, in %% of the step size (default 2;\n"
    "                    widen it when the pulse ripple exceeds 2%%)\n"
    "  --volts-per-ma V  analogue control voltage = current x V (DS8R-style input);\n"
    "                    no default: without it the voltage_v column is empty\n"
    "  --pulse-width US  the width of each phase of every pulse whose current the\n"
    "                    controller sets (default 500 us): a width model plays\n"
    "                    it, the charge per pulse and in total (uC) use it\n"
    "  -o FILE           the 1 ms trace (default: standard output)\n"
    "  --pulses FILE     one row per pulse, k,t_ms,force_n,error_n,alpha,current_ma,\n"
    "                    voltage_v,width_us: the measured force the PID saw, its\n"
    "                    error, the delivered amplitude (with --actuate width the\n"
    "                    fraction A/a_scale), the pulse's width; full precision\n"
    "  --plot FILE       a figure (.png or .svg, by gnuplot): force and reference,\n"
    "                    and the current of every pulse; FILE.gp beside it redraws\n"
    "                    it (without gnuplot only the script is written, with a\n"
    "                    warning)\n"
    "  --json FILE       metrics: mse, rmse, iae (N ms), alpha_min/max/mean, current,\n"
    "                    charge, steps (overshoot_pct of the step size, settle_ms in a\n"
    "                    band of --settle-band %% of the step size, null if it\n"
    "                    never settles),\n"
    "                    the fault if any, the gains, settings and provenance,\n"
    "                    decision_us (median, p99, max: the controller's time per\n"
    "                    pulse)\n"
    "\n"
    "The defaults are the safe controller (alpha in [0, i_max/i_ident], clamping\n"
    "anti-windup, derivative on the measurement). The paper's literal controller is\n"
    "--anti-windup none --derivative error --alpha-max 1e9.\n"
    "\n"
    "example: fes control --model paper --gains 0.0935,0.0012,0.1511 --period 20 \\\n"
    "             --ref 120@1000 -o trace.csv --pulses pulses.csv --json m.json\n";

int cli_parse_gains(const char *cmd, const char *arg, fes_pid_gains *out)
{
    struct stat st;
    fes_error err;
    fes_error_clear(&err);
    /* A text with commas that is not an existing file is a triple. */
    if (strchr(arg, ',') && stat(arg, &st) != 0) {
        fes_pid_gains t;
        if (fes_pid_gains_parse(arg, &t) < 0) {
            cli_msg(cmd, "--gains: '%s' is not KP,KI,KD (three numbers) nor a gain file", arg);
            return -1;
        }
        if (fes_gains_check(&t, "--gains", &err) < 0) {
            cli_error(cmd, &err);
            return -1;
        }
        *out = t;
        return 0;
    }
    int rc = fes_gains_read_file(arg, out, &err);
    if (rc == FES_EINVAL) { /* a value: the file names itself */
        cli_error(cmd, &err);
        return -1;
    }
    if (rc < 0) { /* the file could not be read as JSON */
        char buf[1024];
        cli_msg(cmd, "--gains: %s", fes_error_format(&err, buf, sizeof buf));
        return -1;
    }
    return 0;
}

static void put_g(FILE *f, double v, const char *sep)
{
    fprintf(f, "%.17g%s", v, sep);
}

/* fes control --json: the session's metrics (the library's writer, as
 * fes.control's), the loop's settings, the model, the provenance. */
static void *result_json(const cli_loop *l, const fes_control *c, const char *ref,
                         unsigned long long seed, double volts)
{
    json_t *r = fes_control_metrics_json(c, &l->ctl);
    if (!r)
        return NULL;
    json_t *s = cli_loop_json(l);
    json_object_set_new(s, "ref", json_string(ref));
    json_object_set_new(s, "volts_per_ma", cli_num(volts));
    json_object_set_new(s, "settle_band_pct", cli_num(l->ctl.settle_band_pct));
    cli_nmpc_json(s, &l->ctl);
    json_object_set_new(r, "settings", s);
    json_object_set_new(r, "model", cli_loop_model_json(l));
    json_object_set_new(r, "provenance", cli_loop_provenance(l, seed));
    return r;
}

/* The figure's data, gathered while the loop runs (datablocks in memory):
 * the 1 ms samples thinned to FIG_POINTS, every pulse. */
#define FIG_POINTS 20000
typedef struct fig_data {
    FILE *loop, *pulses;
    char *loop_buf, *pulse_buf;
    size_t loop_len, pulse_len, every, n;
    double lo, hi, i_max;
    int open;
    int angle; /* the angle loop: the knee's angle in the upper panel */
} fig_data;

static int fig_open(fig_data *f, size_t n_pulses)
{
    f->loop = open_memstream(&f->loop_buf, &f->loop_len);
    f->pulses = f->loop ? open_memstream(&f->pulse_buf, &f->pulse_len) : NULL;
    if (!f->loop || !f->pulses)
        return -1;
    f->open = 1;
    fputs("$loop << EOD\n", f->loop);
    fputs("$pulses << EOD\n", f->pulses);
    /* samples on the 1 ms grid: about n_pulses x period of them, unknown
     * here in ms, so thin by the pulse count (20 samples a pulse or fewer) */
    f->every = n_pulses * 20 > FIG_POINTS ? (n_pulses * 20 + FIG_POINTS - 1) / FIG_POINTS : 1;
    f->lo = 0;
    f->hi = -INFINITY;
    f->i_max = 0;
    return 0;
}

static void fig_sample(fig_data *f, const fes_control_sample *s)
{
    const double y = f->angle ? s->theta_deg : s->force_n;
    if (f->n++ % f->every == 0)
        fprintf(f->loop, "%.9g,%.9g,%.9g\n", s->t_ms, s->ref_n, y);
    f->lo = fmin(f->lo, fmin(s->ref_n, y));
    f->hi = fmax(f->hi, fmax(s->ref_n, y));
}

static void fig_pulse(fig_data *f, const fes_control_pulse *q)
{
    fprintf(f->pulses, "%.9g,%.9g\n", q->t_ms, q->current_ma);
    f->i_max = fmax(f->i_max, q->current_ma);
}

static void fig_close(fig_data *f)
{
    if (f->loop)
        fclose(f->loop);
    if (f->pulses)
        fclose(f->pulses);
    f->loop = f->pulses = NULL;
    free(f->loop_buf);
    free(f->pulse_buf);
    f->loop_buf = f->pulse_buf = NULL;
}

/* Two panels: force and reference; the current of every pulse (a linear
 * axis a little below 0, and a dot per pulse, so pulses at 0 mA show). 0, or the exit code. */
static int fig_draw(fig_data *f, const char *cmd, const char *path)
{
    fputs("EOD\n", f->loop);
    fputs("EOD\n", f->pulses);
    fclose(f->loop);
    fclose(f->pulses);
    f->loop = f->pulses = NULL;
    char *data = malloc(f->loop_len + f->pulse_len + 1);
    char *body = NULL;
    size_t blen = 0;
    FILE *b = data ? open_memstream(&body, &blen) : NULL;
    if (!b) {
        free(data);
        cli_msg(cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    memcpy(data, f->loop_buf, f->loop_len);
    memcpy(data + f->loop_len, f->pulse_buf, f->pulse_len + 1);
    double span = f->hi > f->lo ? f->hi - f->lo : 1.0;
    fprintf(b,
            "set datafile separator ','\n"
            "set multiplot layout 2,1 title 'fes control: the closed loop'\n"
            "set xlabel 'time (ms)'\nset key top right horizontal\n"
            "set ylabel '%s'\nset yrange [%.9g:%.9g]\n"
            "plot $loop using 1:2 with lines lw 2 lc rgb '#000000' dt 2 title 'reference', "
            "$loop using 1:3 with lines lw 2 lc rgb '#1f77b4' title '%s'\n"
            "set ylabel 'current (mA)'\nset yrange [%.9g:%.9g]\n"
            "plot $pulses using 1:2 with impulses lc rgb '#d62728' notitle, "
            "$pulses using 1:2 with points pt 7 ps 0.5 lc rgb '#d62728' "
            "title 'current per pulse (a dot on 0: no current)'\n"
            "unset multiplot\n",
            f->angle ? "knee flexion (deg)" : "force (N)", f->lo - 0.05 * span,
            f->hi + 0.25 * span, f->angle ? "angle" : "force", f->i_max > 0 ? -0.04 * f->i_max : -0.04,
            f->i_max > 0 ? 1.2 * f->i_max : 1.0);
    fclose(b);
    char why[4400];
    int prc = plot_file(path, 1000, 720, data, body, why, sizeof why);
    free(data);
    free(body);
    if (prc < 0) {
        cli_msg(cmd, "--plot: %s", why);
        return FES_EXIT_FAIL;
    }
    if (prc > 0)
        cli_msg(cmd, "warning: %s", why);
    return 0;
}

int cmd_control(int argc, char **argv)
{
    const char *cmd = "control";
    static const struct option longopts[] = {
        CLI_LOOP_LONGOPTS,
        {"gains", required_argument, NULL, 'g'},
        {"ref", required_argument, NULL, 'r'},
        {"seed", required_argument, NULL, 's'},
        {"noise-seed", required_argument, NULL, 'Z'},
        {"settle-band", required_argument, NULL, 'B'},
        {"volts-per-ma", required_argument, NULL, 'v'},
        {"pulse-width", required_argument, NULL, 'w'},
        {"output", required_argument, NULL, 'o'},
        {"pulses", required_argument, NULL, 'p'},
        {"json", required_argument, NULL, 'j'},
        CLI_NMPC_LONGOPTS,
        {"plant", required_argument, NULL, 'L'},
        {"plot", required_argument, NULL, 'G'},
        {"joint", required_argument, NULL, OPT_JOINT},
        {"ref-angle", required_argument, NULL, OPT_REF_ANGLE},
        {"angle-min", required_argument, NULL, OPT_ANGLE_MIN},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0}};
    cli_opts opts = {.cmd = cmd, .shortopts = ":o:h", .longopts = longopts};
    cli_loop l;
    cli_loop_init(&l);
    const char *gains_arg = NULL, *ref_arg = NULL, *joint = NULL;
    int angle = 0;
    double angle_min = 0.0;
    const char *out = NULL, *pulses = NULL, *json = NULL, *plant = NULL, *plot = NULL;
    char plot_gp[4200];
    fig_data fig = {0};
    cli_nmpc nm;
    cli_nmpc_init(&nm);
    double *dec_us = NULL;
    size_t n_dec = 0;
    double volts = (double)NAN, width = FES_LIMIT_WIDTH_DEFAULT_US;
    double settle_band = FES_CONTROL_SETTLE_BAND_DEFAULT_PCT;
    int c, rc = FES_EXIT_USAGE, taken;
    fes_ref *ref = NULL;
    fes_control *ctl = NULL;
    json_t *result = NULL;
    fes_ofile of_out = {0}, of_pulses = {0}, of_json = {0};
    fes_error err;
    fes_error_clear(&err);
    optind = 1;
    while ((c = cli_getopt(&opts, argc, argv)) != -1) {
        if ((taken = cli_loop_option(&l, cmd, c, optarg)) != 0 ||
            (taken = cli_nmpc_option(&nm, cmd, c, optarg)) != 0) {
            if (taken < 0)
                goto cleanup;
            continue;
        }
        if ((taken = cli_knee_ref_option(cmd, c, optarg, &ref_arg, &angle, &joint, &angle_min,
                                         NULL)) != 0) {
            if (taken < 0)
                goto cleanup;
            continue;
        }
        switch (c) {
        case 'g': gains_arg = optarg; break;
        case 's':
        case 'Z':
            if (cli_u64(cmd, c == 's' ? "--seed" : "--noise-seed", optarg, &l.noise_seed) < 0)
                goto cleanup;
            break;
        case 'B':
            if (cli_double_min(cmd, "--settle-band", optarg, 0, 0, "%", &settle_band) < 0)
                goto cleanup;
            if (settle_band > 100) {
                cli_msg(cmd, "--settle-band: %s %% is above 100", optarg);
                goto cleanup;
            }
            break;
        case 'v':
            if (cli_double_min(cmd, "--volts-per-ma", optarg, 0, 0, "V/mA", &volts) < 0)
                goto cleanup;
            break;
        case 'w':
            if (cli_double_min(cmd, "--pulse-width", optarg, 0, 0, "us", &width) < 0)
                goto cleanup;
            break;
        case 'o': out = optarg; break;
        case 'p': pulses = optarg; break;
        case 'j': json = optarg; break;
        case 'L': plant = optarg; break;
        case 'G': plot = optarg; break;
        case 'h':
            printf(usage, cli_nmpc_help, cli_loop_help);
            return FES_EXIT_OK;
        default: goto cleanup;
        }
    }
    if ((!gains_arg && !nm.nmpc) || !ref_arg) {
        cli_msg(cmd, "%s is required; see 'fes control --help'",
                !ref_arg ? "--ref" : "--gains");
        goto cleanup;
    }
    if (!out)
        out = "-";
    {
        cli_files in, outs;
        cli_loop_inputs(&in, &l, gains_arg, ref_arg);
        cli_files_add_model(&in, "--plant", plant);
        cli_files_init(&outs);
        cli_files_add(&outs, "-o", out);
        cli_files_add(&outs, "--pulses", pulses);
        cli_files_add(&outs, "--json", json);
        if (plot) {
            if (!plot_kind(plot)) {
                cli_msg(cmd, "--plot: '%s' must end in .png or .svg", plot);
                goto cleanup;
            }
            if (strlen(plot) + 4 > sizeof plot_gp) { /* its script's name would not fit */
                cli_msg(cmd, "--plot: the path is longer than %zu bytes", sizeof plot_gp - 4);
                goto cleanup;
            }
            plot_script_path(plot, plot_gp, sizeof plot_gp);
            cli_files_add(&outs, "--plot", plot);
            cli_files_add(&outs, "--plot's script", plot_gp);
        }
        if (cli_check_outputs(cmd, &outs, &in) != 0)
            goto cleanup;
        if (plot && (cli_probe_output(cmd, plot) != 0 || cli_probe_output(cmd, plot_gp) != 0))
            goto cleanup;
    }
    if ((rc = cli_loop_finish(&l, cmd)) != 0)
        goto cleanup;
    if (plant && (rc = fes_model_load(plant, &l.ctl.plant, &err)) < 0) {
        if (err.source[0] == '\0') /* a bad name, not a bad file */
            snprintf(err.source, sizeof err.source, "--plant");
        cli_error(cmd, &err);
        rc = cli_exit_code(rc);
        goto cleanup;
    }
    /* the knee: on the model and the plant; the angle loop on it */
    if (joint && (rc = cli_knee_joint(cmd, joint, &l)) != 0)
        goto cleanup;
    l.ctl.angle = angle;
    l.ctl.angle_min_deg = angle_min;
    rc = FES_EXIT_USAGE;
    if (gains_arg && cli_parse_gains(cmd, gains_arg, &l.ctl.gains) < 0)
        goto cleanup;
    if ((rc = cli_nmpc_finish(&nm, cmd, &l.ctl)) != 0)
        goto cleanup;
    rc = FES_EXIT_USAGE;
    l.ctl.has_plant = plant != NULL;
    l.ctl.volts_per_ma = volts;
    l.ctl.settle_band_pct = settle_band;
    l.ctl.pulse_width_us = width;
    if (!(ref = fes_ref_alloc()) || !(ctl = fes_control_alloc())) {
        cli_msg(cmd, "out of memory");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    if ((rc = fes_ref_from_spec(ref, ref_arg, "--ref", &err)) < 0 ||
        (rc = fes_control_set(ctl, &l.p, ref, &l.ctl, &err)) < 0) {
        cli_error(cmd, &err);
        rc = cli_exit_code(rc);
        goto cleanup;
    }
    if (!(dec_us = malloc((fes_control_n_pulses(ctl) + 1) * sizeof *dec_us))) {
        cli_msg(cmd, "out of memory");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    /* Everything is valid: only now create the outputs. */
    if ((rc = fes_ofile_open(&of_out, out, &err)) < 0 ||
        (pulses && (rc = fes_ofile_open(&of_pulses, pulses, &err)) < 0) ||
        (json && (rc = fes_ofile_open(&of_json, json, &err)) < 0)) {
        cli_error(cmd, &err);
        rc = cli_exit_code(rc);
        goto cleanup;
    }
    fig.angle = angle;
    if (plot && fig_open(&fig, fes_control_n_pulses(ctl)) < 0) {
        cli_msg(cmd, "out of memory");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    FILE *fo = of_out.fp, *fp = pulses ? of_pulses.fp : NULL;
    fputs(angle ? "t_ms,ref_deg,theta_deg,omega_deg_s,force_n,alpha,current_ma,stim\n"
                : "t_ms,ref_n,force_n,alpha,current_ma,stim\n",
          fo);
    if (fp)
        fputs(angle ? "k,t_ms,theta_deg,error_deg,alpha,current_ma,voltage_v\n"
                    : "k,t_ms,force_n,error_n,alpha,current_ma,voltage_v,width_us\n",
              fp);
    fes_control_event ev;
    double t_bad = 0;
    while ((rc = fes_control_next(ctl, &ev)) == FES_CONTINUE) {
        if (ev.kind == FES_CONTROL_EVENT_SAMPLE) {
            const fes_control_sample *s = &ev.sample;
            t_bad = s->t_ms;
            put_g(fo, s->t_ms, ",");
            put_g(fo, s->ref_n, ",");
            if (angle) {
                put_g(fo, s->theta_deg, ",");
                put_g(fo, s->omega_deg_s, ",");
            }
            put_g(fo, s->force_n, ",");
            put_g(fo, s->alpha, ",");
            put_g(fo, s->current_ma, ",");
            put_g(fo, s->stim, "\n");
            if (plot)
                fig_sample(&fig, s);
        } else {
            if (plot)
                fig_pulse(&fig, &ev.pulse);
            if (n_dec <= fes_control_n_pulses(ctl))
                dec_us[n_dec++] = ev.pulse.decision_us;
            if (!fp)
                continue;
            const fes_control_pulse *q = &ev.pulse;
            fprintf(fp, "%zu,", q->k);
            put_g(fp, q->t_ms, ",");
            put_g(fp, q->measured_n, ",");
            put_g(fp, q->error_n, ",");
            put_g(fp, q->alpha, ",");
            put_g(fp, q->current_ma, ",");
            if (!isnan(q->voltage_v))
                put_g(fp, q->voltage_v, "");
            if (angle) {
                fputc('\n', fp);
                continue;
            }
            fputc(',', fp);
            if (isnan(q->width_us))
                fputc('\n', fp);
            else
                put_g(fp, q->width_us, "\n");
        }
    }
    if (rc < 0) {
        cli_msg(cmd, "the simulation became non-finite after %.9g ms: the parameters are too "
                     "extreme (the force or the calcium overflows)",
                t_bad);
        rc = FES_EXIT_USAGE;
        goto cleanup;
    }
    fes_control_metrics m;
    fes_control_get_metrics(ctl, &m);
    if (json) {
        result = result_json(&l, ctl, ref_arg, l.noise_seed, volts);
        if (result && angle)
            fes_angle_result_json(result);
        if (result) {
            json_object_set_new(result, "decision_us", cli_decision_json(dec_us, n_dec));
            if (plant)
                json_object_set_new(json_object_get(result, "settings"), "plant",
                                    json_string(plant));
        }
        if (!result || cli_json_put(&of_json, result) < 0) {
            cli_msg(cmd, "out of memory");
            rc = FES_EXIT_FAIL;
            goto cleanup;
        }
    }
    fes_ofile *const outs[] = {&of_out, &of_pulses, &of_json};
    if ((rc = fes_ofile_commit_all(outs, 3, &err)) < 0) {
        cli_error(cmd, &err);
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    if (plot && (rc = fig_draw(&fig, cmd, plot)) != 0)
        goto cleanup;
    if (m.fault != FES_PID_FAULT_NONE)
        cli_msg(cmd, "warning: controller fault (%s) at pulse %zu (%.9g ms): stimulation "
                     "stopped there",
                fes_pid_fault_name((int)m.fault), m.fault_pulse, m.fault_t_ms);
    if (angle)
        fprintf(stderr,
                "fes control: mse %.6g deg^2, rmse %.6g deg, iae %.6g deg ms, alpha "
                "%.6g..%.6g, current up to %.6g mA, %zu pulses\n",
                m.mse, m.rmse, m.iae, m.alpha_min, m.alpha_max, m.current_max_ma, m.n_pulses);
    else
        fprintf(stderr,
                "fes control: mse %.6g N^2, rmse %.6g N, iae %.6g N ms, alpha %.6g..%.6g, "
                "current up to %.6g mA, %zu pulses\n",
                m.mse, m.rmse, m.iae, m.alpha_min, m.alpha_max, m.current_max_ma, m.n_pulses);
    rc = FES_EXIT_OK;
cleanup:
    fes_ofile_abort(&of_out);
    fes_ofile_abort(&of_pulses);
    fes_ofile_abort(&of_json);
    fig_close(&fig);
    json_decref(result);
    free(dec_us);
    fes_control_free(ctl);
    fes_ref_free(ref);
    return rc;
}
