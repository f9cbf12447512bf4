/*
 * cmd_study.c - `fes study`: beyond the paper, reproducible from one seeded
 * command. A five-minute fatiguing session burst by burst; how long each
 * stimulation strategy holds a target force under fatigue; the tuned
 * controller on plants with parameter errors, sensor noise and a delay; and
 * the fatigue model identified from a synthetic fatiguing recording. Writes
 * DIR/study.md, DIR/study.json (every number), CSVs and figures (.gp, .svg,
 * .png). This file holds the options and the order of the parts; the parts
 * (study.h) show what the library's experiments return (fes/study.h,
 * fes/study_protocol.h, fes/subject.h, fes/stats.h).
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "cli.h"
#include "fes/io.h"
#include "fes/study.h"
#include "plot.h"
#include "study.h"

static const char usage[] =
    "usage: fes study [--out DIR] [--seed N] [--model MODEL] [--target N]\n"
    "                 [--duration S] [--scale X] [more options below]\n"
    "       fes study width [--model MODEL] [--seed N] [--json FILE] [...]\n"
    "       fes study knee [--model MODEL] [--joint J] [--out DIR] [...]\n"
    "       fes study population --model MODEL --spread SPEC --subjects N [...]\n"
    "\n"
    "Beyond the paper: fatigue, amplitude and how the controller holds up, in one\n"
    "seeded run. Six parts, each a table (all but the fifth a figure too) in\n"
    "DIR/study.md:\n"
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
    "  nmpc         the NMPC (fes control --controller nmpc) against the safe tuned\n"
    "               PID on the staircase, a sine and a ramp, with the model right,\n"
    "               off by --error, with noise and a delay; and the time each holds\n"
    "               --target under fatigue (nmpc.csv, nmpc_fatigue.csv)\n"
    "  knee         the plant's muscle on the seated knee: the tuned PID and the NMPC\n"
    "               holding knee extension steps the muscle can hold while it tires\n"
    "               (knee.csv, knee_trace.csv; alone: 'fes study knee --help')\n"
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
    "  --pulse-width US the width of each phase of every pulse whose current the\n"
    "                   controller sets, for the charge (default 500 us)\n"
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
    "fes study width [options] compares control by pulse width with control by\n"
    "current on a width model under fatigue (Ding 2007): tracking, charge and\n"
    "time held; see 'fes study width --help'.\n"
    "\n"
    "example: fes study --out study --seed 1\n";

/* ---- options ---- */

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
        if (o->n_noise == STUDY_MAX_NOISE) {
            cli_msg(cmd, "--noise: at most %d levels", STUDY_MAX_NOISE);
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
    if (argc > 1 && strcmp(argv[1], "width") == 0)
        return cmd_study_width(argc - 1, argv + 1);
    if (argc > 1 && strcmp(argv[1], "population") == 0)
        return cmd_study_population(argc - 1, argv + 1);
    if (argc > 1 && strcmp(argv[1], "knee") == 0)
        return cmd_study_knee(argc - 1, argv + 1);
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
        case 'x': bad = cli_fraction(cmd, "--scale", optarg, &o->scale); break;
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
        study_loop_safe(&s, &safe);
        fes_error err;
        if (fes_strategy_constant(&s.plant, &safe, o->target_n, &cst, NULL, &err) < 0) {
            cli_msg(cmd, "--target: %s", err.msg);
            return FES_EXIT_USAGE;
        }
    }
    if (cli_make_dirs(cmd, o->out, 1) < 0)
        return FES_EXIT_USAGE;
    if (cli_probe_output(cmd, study_path(&s, "study.json")) != 0)
        return FES_EXIT_USAGE;

    rc = FES_EXIT_FAIL;
    study_begin(&s);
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
    json_object_set_new(s.root, "plant", fes_model_json(&s.plant));

    double t_start = cli_now_s();
    study_md(&s, "# fes study: fatigue, robustness and fatigue identification\n\n");
    study_md(&s,
       "Made by `%s` (fes %s, seed %llu%s). Every number below is in `study.json`; the same "
       "command and seed give the same numbers (timings aside).\n\n",
       cli_command_line(), FES_VERSION, o->seed,
       o->scale < 1 ? ", scaled down: not the full study" : "");
    if (o->model)
        study_md(&s, "The plant is `%s`.\n\n", o->model);
    else
        study_md(&s,
           "The plant is the paper's identified muscle (Table 2: A %.4g N/ms, tau1 %.4g ms, "
           "tau2 %.4g ms, Km %.4g, R0 = Km + 1.04, tau_c 20 ms) with Ding et al. 2003's typical "
           "fatigue rates (alpha_A %.3g ms^-2, alpha_tau1 %.3g N^-1, alpha_Km %.3g ms^-1 N^-1, "
           "tau_fat %.0f ms, R0 following the fatigued Km): the muscle the paper's PID was "
           "tuned for, now tiring. alpha = 1 is 50 mA; the safe loop's limit is 130 mA.\n\n",
           s.plant.A, s.plant.tau1_ms, s.plant.tau2_ms, s.plant.Km, s.plant.fatigue.alpha_A,
           s.plant.fatigue.alpha_tau1, s.plant.fatigue.alpha_Km, s.plant.fatigue.tau_fat_ms);

    fprintf(stderr, "fes study: session...\n");
    if ((rc = study_session(&s)) != 0)
        goto cleanup;
    fprintf(stderr, "fes study: tuning on the fresh model...\n");
    fes_study_tuned tp, ts;
    if ((rc = study_tune(&s, &tp, &ts)) != 0)
        goto cleanup;
    fprintf(stderr, "fes study: endurance...\n");
    if ((rc = study_endurance(&s, &tp, &ts)) != 0)
        goto cleanup;
    fprintf(stderr, "fes study: robustness...\n");
    if ((rc = study_robust(&s, &ts)) != 0)
        goto cleanup;
    fprintf(stderr, "fes study: identification...\n");
    if ((rc = study_identify(&s)) != 0)
        goto cleanup;
    if ((rc = study_nmpc(&s, &ts)) != 0)
        goto cleanup;
    fprintf(stderr, "fes study: knee...\n");
    if ((rc = study_knee(&s)) != 0)
        goto cleanup;
    double total_s = cli_now_s() - t_start;
    json_object_set_new(s.root, "total_s", json_real(total_s));

    study_md(&s, "## README paragraph\n\n");
    study_md(&s, "### Beyond the paper: fatigue and robustness\n\n");
    study_md(&s,
       "`fes study` (docs/study.md) runs the paper's controllers against a muscle that tires "
       "(Ding 2003's fatigue model on the paper's identified muscle), in one seeded "
       "command.\n");
    for (int i = 0; i < 4; i++)
        study_md(&s, "%s%s", s.readme[i], i < 3 ? "\n" : "\n\n");
    study_md(&s, "The whole study took %.1f s.\n", total_s);
    json_t *jr = json_array();
    for (int i = 0; i < 4; i++)
        json_array_append_new(jr, json_string(s.readme[i]));
    json_object_set_new(s.root, "readme", jr);

    if (study_write(&s) != 0)
        goto cleanup;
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
