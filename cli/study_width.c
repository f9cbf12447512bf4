/*
 * study_width.c - `fes study width`: control by pulse width against control
 * by current on a width model under fatigue (fes_width_study_run,
 * fes/study.h). This file holds the options and shows what the library
 * returns: a table on standard output and, with --json, every number.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "cli.h"
#include "fes/io.h"
#include "fes/json.h"
#include "fes/model_json.h"
#include "fes/study.h"
#include "study.h"

#define WIDTH_MODEL_DEFAULT "ding2007-fatigue"

static const char usage[] =
    "usage: fes study width [--model MODEL] [--seed N] [--json FILE] [--ref REF]\n"
    "                       [--target N] [--duration S] [more options below]\n"
    "\n"
    "Control by pulse width against control by current on a width model under\n"
    "fatigue. The same PID loop (safe defaults: clamping anti-windup, derivative\n"
    "on the measurement) is run twice: (a) setting each pulse's current at a\n"
    "fixed --pulse-width, up to --i-max; (b) setting each pulse's width within\n"
    "[--width-min, --width-max] at a fixed --current. Each is tuned by the same\n"
    "rule on the model without its fatigue (PSO on 80, 120 and 150 N held 1 s,\n"
    "in a box of 10 times the loop's SIMC PI gains at --target), then run on the\n"
    "tracking reference --ref and on the fatiguing hold (--target for\n"
    "--duration). For each session: MSE and RMSE on the 1 ms grid, the charge\n"
    "the pulses delivered (commanded current x commanded width, summed), the\n"
    "time held (from the first sample within --band of the reference to the\n"
    "start of the first stretch of --fail-after ms entirely outside it) and\n"
    "where the actuator saturates. Prints a table; --json writes every number.\n"
    "\n"
    "  --model MODEL     a width model (default ding2007-fatigue): a preset or a\n"
    "                    JSON file with a width block; any other is refused\n"
    "  --seed N          seed of the tunings (default 1)\n"
    "  --json FILE       write the results as JSON ('-': standard output)\n"
    "  --ref REF         the tracking reference (default 100@10000: 100 N, 10 s)\n"
    "  --target N        force of the fatiguing hold (default 100 N)\n"
    "  --duration S      length of the fatiguing hold (default 300 s)\n"
    "  --band PCT        half-width of the hold band (default 10 %%)\n"
    "  --fail-after MS   time entirely out of the band that ends the hold\n"
    "                    (default 1000 ms)\n"
    "  --period MS       pulse period (default 25 ms)\n"
    "  --pulse-width US  (a): the width of each phase of every pulse whose current\n"
    "                    the controller sets (default 500 us)\n"
    "  --current MA      (b): the fixed current (default: --i-ident's)\n"
    "  --width-min US    (b): smallest width (default 20 us)\n"
    "  --width-max US    (b): largest width (default 500 us)\n"
    "  --i-ident MA      the current alpha = 1 stands for (default 50 mA)\n"
    "  --i-max MA        largest current (default 130 mA)\n"
    "  --scale X         in (0, 1]: shorten the default sessions and the tuning\n"
    "                    budget by X (default 1, or FES_TEST_SCALE)\n"
    "  --threads N       threads of the tunings (default 1; results do not\n"
    "                    depend on it)\n"
    "\n"
    "example: fes study width --seed 1 --json width.json\n";

static const char *act_name(int a) { return a == FES_ACTUATE_WIDTH ? "width" : "current"; }
static const char *ref_key(int k) { return k ? "fatigue" : "tracking"; }

static json_t *session_json(const fes_width_session *s)
{
    const fes_hold_result *h = &s->hold;
    return json_pack(
        "{s:o,s:o,s:I,s:I,s:o,s:o,s:o,s:o,s:o,s:b,s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:I,s:o}",
        "mse", cli_num(s->metrics.mse), "rmse", cli_num(s->metrics.rmse), "n_samples",
        (json_int_t)s->metrics.n_samples, "n_pulses", (json_int_t)s->n_pulses, "duration_ms",
        cli_num(s->metrics.duration_ms), "t_enter_ms", cli_num(h->t_enter_ms), "t_fail_ms",
        cli_num(h->t_fail_ms), "held_ms", cli_num(h->held_ms), "in_band_ms",
        cli_num(h->in_band_ms), "held_to_end", h->held_to_end, "charge_uc",
        cli_num(s->charge_uc), "charge_uc_per_s", cli_num(s->charge_uc_per_s),
        "charge_held_uc", cli_num(s->charge_held_uc), "current_min_ma",
        cli_num(s->current_min_ma), "current_max_ma", cli_num(s->current_max_ma),
        "width_min_us", cli_num(s->width_min_us), "width_max_us", cli_num(s->width_max_us),
        "width_mean_us", cli_num(s->width_mean_us), "t_sat_first_ms",
        cli_num(s->t_sat_first_ms), "n_sat", (json_int_t)s->n_sat, "t_sat_from_ms",
        cli_num(s->t_sat_from_ms));
}

/* A table cell of seconds: " | 12.3", or " | never" for NaN [ms]. */
static void cell_s(FILE *f, double ms)
{
    if (isnan(ms))
        fputs(" | never", f);
    else
        fprintf(f, " | %.1f", 1e-3 * ms);
}

int cmd_study_width(int argc, char **argv)
{
    const char *cmd = "study width";
    static const struct option longopts[] = {
        {"model", required_argument, NULL, 'm'},      {"seed", required_argument, NULL, 's'},
        {"json", required_argument, NULL, 'J'},       {"ref", required_argument, NULL, 'r'},
        {"target", required_argument, NULL, 'T'},     {"duration", required_argument, NULL, 'D'},
        {"band", required_argument, NULL, 'b'},       {"fail-after", required_argument, NULL, 'f'},
        {"period", required_argument, NULL, 'P'},     {"pulse-width", required_argument, NULL, 'W'},
        {"current", required_argument, NULL, 'c'},    {"width-min", required_argument, NULL, 'l'},
        {"width-max", required_argument, NULL, 'u'},  {"i-ident", required_argument, NULL, 'i'},
        {"i-max", required_argument, NULL, 'I'},      {"scale", required_argument, NULL, 'x'},
        {"threads", required_argument, NULL, 'j'},    {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0}};
    cli_opts opts = {.cmd = cmd, .shortopts = ":h", .longopts = longopts};
    fes_width_study_options o;
    fes_width_study_options_init(&o);
    const char *model = WIDTH_MODEL_DEFAULT, *json_path = NULL, *ref_spec = NULL;
    unsigned long long seed = 1;
    double band_pct = 100.0 * o.band, duration_s = 1e-3 * o.hold_ms;
    const char *env = getenv("FES_TEST_SCALE");
    if (env && atof(env) > 0 && atof(env) <= 1)
        o.scale = atof(env);
    int c;
    optind = 1;
    while ((c = cli_getopt(&opts, argc, argv)) != -1) {
        int bad = 0;
        switch (c) {
        case 'm': model = optarg; break;
        case 's': bad = cli_u64(cmd, "--seed", optarg, &seed); break;
        case 'J': json_path = optarg; break;
        case 'r': ref_spec = optarg; break;
        case 'T': bad = cli_double_min(cmd, "--target", optarg, 0, 0, "N", &o.hold_n); break;
        case 'D':
            bad = cli_double_min(cmd, "--duration", optarg, 0, 0, "s", &duration_s);
            if (!bad && duration_s > 1e4) {
                cli_msg(cmd, "--duration: %s s is more than the 10000 s this study allows", optarg);
                bad = -1;
            }
            break;
        case 'b':
            bad = cli_double_min(cmd, "--band", optarg, 0, 0, "%", &band_pct);
            if (!bad && !(band_pct < 100)) {
                cli_msg(cmd, "--band: %s %% must be below 100", optarg);
                bad = -1;
            }
            break;
        case 'f': bad = cli_double_min(cmd, "--fail-after", optarg, 0, 1, "ms", &o.out_ms); break;
        case 'P': bad = cli_double_min(cmd, "--period", optarg, 0, 0, "ms", &o.period_ms); break;
        case 'W':
            bad = cli_double_min(cmd, "--pulse-width", optarg, 0, 0, "us", &o.pulse_width_us);
            break;
        case 'c': bad = cli_double_min(cmd, "--current", optarg, 0, 0, "mA", &o.current_ma); break;
        case 'l': bad = cli_double_min(cmd, "--width-min", optarg, 0, 1, "us", &o.width_min_us); break;
        case 'u': bad = cli_double_min(cmd, "--width-max", optarg, 0, 0, "us", &o.width_max_us); break;
        case 'i': bad = cli_double_min(cmd, "--i-ident", optarg, 0, 0, "mA", &o.i_ident_ma); break;
        case 'I': bad = cli_double_min(cmd, "--i-max", optarg, 0, 0, "mA", &o.i_max_ma); break;
        case 'x': bad = cli_fraction(cmd, "--scale", optarg, &o.scale); break;
        case 'j': bad = cli_size(cmd, "--threads", optarg, 0, 1024, &o.n_threads); break;
        case 'h': fputs(usage, stdout); return FES_EXIT_OK;
        default: return FES_EXIT_USAGE;
        }
        if (bad)
            return FES_EXIT_USAGE;
    }
    o.seed = (unsigned long)seed;
    o.band = 1e-2 * band_pct;
    o.hold_ms = 1e3 * duration_s;
    double cur = isnan(o.current_ma) ? o.i_ident_ma : o.current_ma;
    if (cur > o.i_max_ma) {
        cli_msg(cmd, "--current %.9g mA is above --i-max %.9g mA", cur, o.i_max_ma);
        return FES_EXIT_USAGE;
    }
    if (!(o.width_min_us < o.width_max_us)) {
        cli_msg(cmd, "--width-min %.9g us must be below --width-max %.9g us", o.width_min_us,
                o.width_max_us);
        return FES_EXIT_USAGE;
    }
    if (2.0 * o.out_ms > o.hold_ms) {
        cli_msg(cmd, "--fail-after %.9g ms is more than half the --duration %.9g s", o.out_ms,
                duration_s);
        return FES_EXIT_USAGE;
    }
    fes_params plant;
    int rc;
    if ((rc = cli_load_model(cmd, model, &plant)) != 0)
        return rc;
    if (!plant.has_width) {
        cli_msg(cmd, "--model %s has no width block (its force does not depend on the pulse "
                "width; use e.g. ding2007-fatigue)", model);
        return FES_EXIT_USAGE;
    }
    fes_error err;
    fes_ref *track = NULL;
    if (ref_spec) {
        if (!(track = fes_ref_alloc())) {
            cli_msg(cmd, "out of memory");
            return FES_EXIT_FAIL;
        }
        if (fes_ref_from_spec(track, ref_spec, "--ref", &err) < 0) {
            cli_error(cmd, &err);
            fes_ref_free(track);
            return FES_EXIT_USAGE;
        }
    }
    rc = FES_EXIT_USAGE;
    json_t *root = NULL;
    if (json_path) {
        cli_files in, out;
        cli_files_init(&in);
        cli_files_init(&out);
        cli_files_add_model(&in, "--model", model);
        if (ref_spec)
            cli_files_add_ref(&in, "--ref", ref_spec);
        cli_files_add(&out, "--json", json_path);
        if (cli_check_outputs(cmd, &out, &in) != 0 || cli_probe_output(cmd, json_path) != 0)
            goto done;
    }
    /* every check of the options before the work */
    for (int a = 0; a < FES_WIDTH_STUDY_NACT; a++) {
        fes_control_options l;
        if (fes_width_study_loop(&plant, &o, (fes_actuate)a, &l, &err) < 0) {
            cli_error(cmd, &err);
            goto done;
        }
    }
    fprintf(stderr, "fes study width: tuning and running both loops...\n");
    double t0 = cli_now_s();
    static fes_width_study_result r;
    int lrc = fes_width_study_run(&plant, &o, track, &r, &err);
    if (lrc < 0) {
        cli_error(cmd, &err);
        rc = cli_exit_code(lrc);
        goto done;
    }
    double run_s = cli_now_s() - t0;
    /* the table goes where the JSON does not */
    FILE *tab = json_path && strcmp(json_path, "-") == 0 ? stderr : stdout;

    fprintf(tab, "Control by width against control by current: %s, a pulse every %.9g ms; (a) "
           "current up to %.9g mA at %.9g us, (b) width %.9g-%.9g us at %.9g mA; held = from "
           "the first sample within %.9g %% of the reference to the start of the first %.9g "
           "ms entirely outside it; seed %llu%s.\n\n",
           model, o.period_ms, o.i_max_ma, o.pulse_width_us, o.width_min_us, o.width_max_us,
           cur, band_pct, o.out_ms, seed, o.scale < 1 ? ", scaled down" : "");
    fprintf(tab, "| actuation | reference | MSE (N^2) | RMSE (N) | samples | charge (uC) | charge "
           "(uC/s) | held from (s) | held (s) | saturated pulses | saturates at (s) | "
           "saturated from (s) |\n");
    fprintf(tab, "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for (int k = 0; k < FES_WIDTH_STUDY_NREF; k++)
        for (int a = 0; a < FES_WIDTH_STUDY_NACT; a++) {
            const fes_width_session *s = &r.s[a][k];
            char rname[64];
            if (k == 1)
                snprintf(rname, sizeof rname, "hold %.9g N, %.9g s", o.hold_n,
                         1e-3 * r.duration_ms[1]);
            else if (ref_spec)
                snprintf(rname, sizeof rname, "tracking %s", ref_spec);
            else
                snprintf(rname, sizeof rname, "tracking %.9g N, %.9g s", o.track_n,
                         1e-3 * r.duration_ms[0]);
            fprintf(tab, "| %s | %s | %.4g | %.4g | %zu | %.1f | %.2f", act_name(a), rname,
                   s->metrics.mse, s->metrics.rmse, s->metrics.n_samples, s->charge_uc,
                   s->charge_uc_per_s);
            cell_s(tab, s->hold.t_enter_ms);
            fprintf(tab, " | %.1f%s | %zu / %zu", 1e-3 * s->hold.held_ms,
                   s->hold.held_to_end ? " (to the end)" : "", s->n_sat, s->n_pulses);
            cell_s(tab, s->t_sat_first_ms);
            cell_s(tab, s->t_sat_from_ms);
            fputs(" |\n", tab);
        }
    fprintf(tab, "\nGains (tuned on the fresh model, seed %llu): current Kp %.6g Ki %.6g Kd %.6g "
           "(MSE %.4g N^2); width Kp %.6g Ki %.6g Kd %.6g (MSE %.4g N^2). %.2f s.\n",
           seed, r.tuned[0].gains.Kp, r.tuned[0].gains.Ki, r.tuned[0].gains.Kd, r.tuned[0].mse,
           r.tuned[1].gains.Kp, r.tuned[1].gains.Ki, r.tuned[1].gains.Kd, r.tuned[1].mse,
           run_s);

    if (json_path) {
        root = json_object();
        json_t *prov = cli_provenance();
        if (prov)
            json_object_set_new(prov, "seed", json_integer((json_int_t)seed));
        json_object_set_new(root, "provenance", prov ? prov : json_null());
        json_object_set_new(
            root, "settings",
            json_pack("{s:s,s:I,s:o,s:o,s:f,s:f,s:f,s:f,s:f,s:f,s:f,s:f,s:f,s:f,s:f}", "model",
                      model, "seed", (json_int_t)seed, "ref",
                      ref_spec ? json_string(ref_spec) : json_null(), "track_n",
                      cli_num(ref_spec ? (double)NAN : o.track_n), "target_n", o.hold_n, "duration_s",
                      duration_s, "band_pct", band_pct, "fail_after_ms", o.out_ms, "period_ms",
                      o.period_ms, "pulse_width_us", o.pulse_width_us, "current_ma", cur,
                      "width_min_us", o.width_min_us, "width_max_us", o.width_max_us,
                      "i_max_ma", o.i_max_ma, "scale", o.scale));
        json_object_set_new(root, "plant", fes_model_json(&plant));
        json_t *ja = json_array();
        for (int a = 0; a < FES_WIDTH_STUDY_NACT; a++) {
            const fes_control_options *l = &r.loop[a];
            json_t *jl = study_loop_json(l);
            json_object_set_new(jl, "actuate", json_string(act_name(a)));
            /* by width every pulse has its own width */
            if (a)
                json_object_set_new(jl, "pulse_width_us", json_null());
            /* what saturates: the actuator's upper limit */
            json_object_set_new(jl, "saturates_at",
                                json_pack("{s:s,s:f}", "what", a ? "width_us" : "current_ma",
                                          "limit", a ? l->actuation.width_max_us : l->i_max_ma));
            json_object_set_new(jl, "current_ma",
                                a ? json_real(l->actuation.current_ma) : json_null());
            json_object_set_new(jl, "width_min_us",
                                a ? json_real(l->actuation.width_min_us) : json_null());
            json_object_set_new(jl, "width_max_us",
                                a ? json_real(l->actuation.width_max_us) : json_null());
            json_t *jb = json_pack("{s:[f,f,f],s:[f,f,f]}", "lb", r.box_lb[a][0],
                                   r.box_lb[a][1], r.box_lb[a][2], "ub", r.box_ub[a][0],
                                   r.box_ub[a][1], r.box_ub[a][2]);
            json_t *js = json_object();
            for (int k = 0; k < FES_WIDTH_STUDY_NREF; k++)
                json_object_set_new(js, ref_key(k), session_json(&r.s[a][k]));
            json_array_append_new(
                ja, json_pack("{s:s,s:o,s:o,s:{s:o,s:o,s:I,s:o},s:o}", "actuate", act_name(a),
                              "gains", fes_gains_json(&r.tuned[a].gains), "loop", jl, "tuning",
                              "mse", cli_num(r.tuned[a].mse), "mse_table1",
                              cli_num(r.tuned[a].mse_table1), "evals",
                              (json_int_t)r.tuned[a].evals, "box", jb, "sessions", js));
        }
        json_object_set_new(root, "actuations", ja);
        json_object_set_new(root, "run_s", json_real(run_s));
        fes_error jerr;
        if (fes_json_write_file(root, json_path, &jerr) < 0) {
            cli_error(cmd, &jerr);
            rc = FES_EXIT_FAIL;
            goto done;
        }
    }
    rc = FES_EXIT_OK;
done:
    json_decref(root);
    fes_ref_free(track);
    return rc;
}
