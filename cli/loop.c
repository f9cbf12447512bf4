/*
 * loop.c - the closed-loop options shared by `fes control` and `fes tune`
 * (see loop.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "fes/names.h"
#include "fes/nmpc.h"
#include "fes/options.h"
#include "fes/result_json.h"
#include "fes/stats.h"
#include "fes/limits.h"
#include "fes/train.h"
#include "loop.h"

const char cli_loop_help[] =
    "  --model MODEL     preset (paper, ding2003, ding2003-fatigue, hmed2018,\n"
    "                    ding2007, ding2007-fatigue) or a JSON file\n"
    "                    {\"params\": {A, tau1, tau2, Km, R0, tau_c}}\n"
    "  --period MS       pulse period T: a pulse at every k*T < the reference's end\n"
    "  --i-ident MA      the current alpha = 1 stands for (default 50 mA)\n"
    "  --i-max MA        largest current (default 130 mA); alpha_max defaults to\n"
    "                    i_max / i_ident = 2.6 (with a recruitment curve, to\n"
    "                    lambda(i_max), and the current is limited to [0, i_max])\n"
    "  --alpha-max X     upper limit of alpha instead (1e9: the paper's unbounded PID)\n"
    "  --alpha-min X     lower limit of alpha while controlling (default 0)\n"
    "  --anti-windup M   none (the paper), clamp (default: no integration while the\n"
    "                    output is limited in the error's direction) or backcalc\n"
    "  --kb X            back-calculation gain in (0, 1] (default 1)\n"
    "  --derivative M    measurement (default: no set-point kick) or error (the paper,\n"
    "                    e(-1) = 0)\n"
    "  --integral M      sum (default: Eq. 8 as printed) or trapezoid (the text's\n"
    "                    \"trapezoidal approximation\": Ki (e(k) + e(k-1))/2 a pulse)\n"
    "  --rate-max X      largest change of alpha from one pulse to the next (default\n"
    "                    0: off)\n"
    "  --soft-start N    ramp the upper limit from alpha_min over the first N pulses\n"
    "  --delay N         deliver the alpha computed at pulse k at pulse k + N (the\n"
    "                    first N pulses get 0): a sensing/actuation delay\n"
    "  --noise SIGMA     white Gaussian noise of SIGMA N (sd) on each measurement\n"
    "                    (the metrics use the true force)\n"
    "  --dt MS           largest internal step of the muscle model (default: 1 ms,\n"
    "                    smaller for fast muscles)\n"
    "  --actuate WHAT    current (default) or width: the controller sets each\n"
    "                    pulse's width at a fixed --current, through the inverse of\n"
    "                    the model's width curve (a width model, e.g. ding2007)\n"
    "  --current MA      the fixed current of --actuate width (default: --i-ident's)\n"
    "  --width-min US    smallest width of --actuate width (default 20 us)\n"
    "  --width-max US    largest width of --actuate width (default 500 us)\n";

void cli_loop_init(cli_loop *l)
{
    memset(l, 0, sizeof *l);
    l->period_ms = (double)NAN;
    l->alpha_max = (double)NAN;
    l->alpha_min = 0.0;
    l->kb = FES_PID_KB_DEFAULT;
    l->i_ident_ma = FES_CONTROL_I_IDENT_DEFAULT_MA;
    l->i_max_ma = FES_CONTROL_I_MAX_DEFAULT_MA;
    l->anti_windup = -1;
    l->derivative = -1;
    l->integral = -1;
    l->noise_seed = 1;
    l->current_ma = (double)NAN;
    l->width_min_us = FES_CTL_WIDTH_MIN_DEFAULT_US;
    l->width_max_us = FES_CTL_WIDTH_MAX_DEFAULT_US;
}

const char *cli_anti_windup_name(int aw) { return fes_pid_anti_windup_name(aw); }

const char *cli_derivative_name(int der) { return fes_pid_derivative_name(der); }

const char *cli_integral_name(int in) { return fes_pid_integral_name(in); }

const char *cli_fault_name(int fault) { return fes_pid_fault_name(fault); }

int cli_loop_option(cli_loop *l, const char *cmd, int c, const char *arg)
{
    int ok;
    switch (c) {
    case 'm': l->model = arg; return 1;
    case 'P': ok = cli_double_min(cmd, "--period", arg, 0, 0, "ms", &l->period_ms); break;
    case 'A': ok = cli_double_min(cmd, "--alpha-max", arg, 0, 0, "", &l->alpha_max); break;
    case 'a': ok = cli_double_min(cmd, "--alpha-min", arg, 0, 1, "", &l->alpha_min); break;
    case 'k':
        ok = cli_double_min(cmd, "--kb", arg, 0, 0, "", &l->kb);
        if (ok == 0 && l->kb > 1) {
            cli_msg(cmd, "--kb: %s must be <= 1", arg);
            ok = -1;
        }
        break;
    case 'I': ok = cli_double_min(cmd, "--i-ident", arg, 0, 0, "mA", &l->i_ident_ma); break;
    case CLI_OPT_ACTUATE: {
        int a = FES_ACTUATE_CURRENT;
        ok = 0;
        if (fes_actuate_parse(arg, &a) < 0) {
            cli_msg(cmd, "--actuate: '%s' is not current or width", arg);
            ok = -1;
        }
        l->actuate_width = a == FES_ACTUATE_WIDTH;
        break;
    }
    case CLI_OPT_CURRENT:
        ok = cli_double_min(cmd, "--current", arg, 0, 0, "mA", &l->current_ma);
        break;
    case CLI_OPT_WIDTH_MIN:
        ok = cli_double_min(cmd, "--width-min", arg, 0, 1, "us", &l->width_min_us);
        break;
    case CLI_OPT_WIDTH_MAX:
        ok = cli_double_min(cmd, "--width-max", arg, 0, 0, "us", &l->width_max_us);
        break;
    case 'X': ok = cli_double_min(cmd, "--i-max", arg, 0, 0, "mA", &l->i_max_ma); break;
    case 'W':
        ok = cli_pick(cmd, "--anti-windup", arg, fes_pid_anti_windup_name, &l->anti_windup) == 0 ? 1 : -1;
        break;
    case 'D':
        ok = cli_pick(cmd, "--derivative", arg, fes_pid_derivative_name, &l->derivative) == 0 ? 1 : -1;
        break;
    case CLI_OPT_INTEGRAL:
        ok = cli_pick(cmd, "--integral", arg, fes_pid_integral_name, &l->integral) == 0 ? 1 : -1;
        break;
    case 'R': ok = cli_double_min(cmd, "--rate-max", arg, 0, 1, "", &l->rate_max); break;
    case 'S':
        ok = cli_size(cmd, "--soft-start", arg, 0, FES_LIMIT_PULSES_MAX, &l->soft_start);
        break;
    case 'd': ok = cli_size(cmd, "--delay", arg, 0, FES_LIMIT_PULSES_MAX, &l->delay); break;
    case 'n': ok = cli_double_min(cmd, "--noise", arg, 0, 1, "N", &l->noise_sd); break;
    case 't': ok = cli_double_min(cmd, "--dt", arg, 0, 0, "ms", &l->dt_ms); break;
    default: return 0;
    }
    return ok < 0 ? -1 : 1;
}

int cli_loop_finish(cli_loop *l, const char *cmd)
{
    if (!l->model || isnan(l->period_ms)) {
        cli_msg(cmd, "%s is required; see 'fes %s --help'", !l->model ? "--model" : "--period",
                cmd);
        return FES_EXIT_USAGE;
    }
    int rc = cli_load_model(cmd, l->model, &l->p);
    if (rc != 0)
        return rc;
    fes_loop_spec s;
    fes_loop_spec_init(&s);
    s.period_ms = l->period_ms;
    s.i_ident_ma = l->i_ident_ma;
    s.i_max_ma = l->i_max_ma;
    s.alpha_max = l->alpha_max;
    s.alpha_min = l->alpha_min;
    s.kb = l->kb;
    s.anti_windup = l->anti_windup;
    s.derivative = l->derivative;
    s.integral = l->integral;
    s.rate_max = l->rate_max;
    s.soft_start = l->soft_start;
    s.delay = l->delay;
    s.noise_sd_n = l->noise_sd;
    s.noise_seed = l->noise_seed;
    s.dt_ms = l->dt_ms;
    s.actuate = l->actuate_width ? FES_ACTUATE_WIDTH : FES_ACTUATE_CURRENT;
    s.current_ma = l->current_ma;
    s.width_min_us = l->width_min_us;
    s.width_max_us = l->width_max_us;
    s.pulse_width_us = CLI_PULSE_WIDTH_DEFAULT_US;
    fes_error err;
    if (fes_loop_options(&s, &l->p, fes_option_cli_name, &l->ctl, &err) < 0) {
        cli_msg(cmd, "%s", err.msg);
        return FES_EXIT_USAGE;
    }
    return 0;
}


void *cli_loop_json(const cli_loop *l) { return fes_control_settings_json(&l->p, &l->ctl); }

void *cli_loop_model_json(const cli_loop *l)
{
    return fes_model_json(&l->p);
}

void *cli_loop_provenance(const cli_loop *l, unsigned long long seed)
{
    json_t *p = cli_provenance();
    if (p) {
        json_object_set_new(p, "model", json_string(l->model));
        json_object_set_new(p, "seed", json_integer((json_int_t)seed));
    }
    return p;
}

int cli_json_put(fes_ofile *of, const void *json)
{
    return fes_json_write(json, of->fp, NULL) < 0 ? -1 : 0;
}

void cli_loop_inputs(cli_files *in, const cli_loop *l, const char *gains, const char *ref)
{
    cli_files_init(in);
    cli_files_add_model(in, "--model", l->model);
    cli_files_add(in, "--gains", gains);
    cli_files_add_ref(in, "--ref", ref);
}

const char cli_nmpc_help[] =
    "  --controller C    pid (default) or nmpc: model predictive control, at every\n"
    "                    pulse the next N pulses' amplitudes that minimise the\n"
    "                    tracking error on the 1 ms grid (docs/nmpc.md); no --gains\n"
    "  --horizon N       the NMPC's horizon in pulses, 1 to 200 (default 10; for\n"
    "                    --ref-angle the pulses of 450 ms, 18 at 25 ms)\n"
    "  --w-rate W        the NMPC's rate weight, N^2 per unit step of alpha between\n"
    "                    pulses, >= 0 (default 1; for --ref-angle deg^2, 100)\n"
    "  --w-effort W      its effort weight, N^2 (deg^2) per alpha^2, >= 0 (default 0)\n";

void cli_nmpc_init(cli_nmpc *n)
{
    memset(n, 0, sizeof *n);
    n->horizon = FES_NMPC_HORIZON_DEFAULT;
    n->w_rate = FES_NMPC_W_RATE_DEFAULT;
    n->w_effort = FES_NMPC_W_EFFORT_DEFAULT;
}

int cli_nmpc_option(cli_nmpc *n, const char *cmd, int c, const char *arg)
{
    switch (c) {
    case CLI_OPT_CONTROLLER: {
        int law;
        if (fes_control_law_parse(arg, &law) < 0) {
            cli_msg(cmd, "--controller: '%s' is not pid or nmpc", arg);
            return -1;
        }
        n->nmpc = law == FES_CONTROL_LAW_NMPC;
        return 1;
    }
    case CLI_OPT_HORIZON:
        n->horizon_given = 1;
        return cli_size(cmd, "--horizon", arg, 1, FES_NMPC_HORIZON_MAX, &n->horizon) < 0 ? -1 : 1;
    case CLI_OPT_W_RATE:
    case CLI_OPT_W_EFFORT: {
        const char *opt = c == CLI_OPT_W_RATE ? "--w-rate" : "--w-effort";
        if (!n->weight)
            n->weight = opt;
        if (c == CLI_OPT_W_RATE)
            n->w_rate_given = 1;
        return cli_double_min(cmd, opt, arg, 0, 1, "N^2",
                              c == CLI_OPT_W_RATE ? &n->w_rate : &n->w_effort) < 0
                   ? -1
                   : 1;
    }
    default: return 0;
    }
}

int cli_nmpc_finish(const cli_nmpc *n, const char *cmd, fes_control_options *o)
{
    if (n->weight && !n->nmpc) {
        cli_msg(cmd, "%s is a weight of --controller nmpc", n->weight);
        return FES_EXIT_USAGE;
    }
    o->controller = n->nmpc ? FES_CONTROL_LAW_NMPC : FES_CONTROL_LAW_PID;
    size_t horizon;
    double w_rate;
    fes_control_nmpc_defaults(o, &horizon, &w_rate);
    o->horizon = n->horizon_given ? n->horizon : horizon;
    o->w_rate = n->w_rate_given ? n->w_rate : w_rate;
    o->w_effort = n->w_effort;
    return 0;
}

void cli_nmpc_json(void *settings, const fes_control_options *o)
{
    json_t *s = settings;
    int nmpc = o->controller == FES_CONTROL_LAW_NMPC;
    json_object_set_new(s, "controller", json_string(fes_control_law_name((int)o->controller)));
    json_object_set_new(s, "horizon", nmpc ? json_integer((json_int_t)o->horizon) : json_null());
    json_object_set_new(s, "w_rate", nmpc ? json_real(o->w_rate) : json_null());
    json_object_set_new(s, "w_effort", nmpc ? json_real(o->w_effort) : json_null());
}

void *cli_decision_json(double *v, size_t n)
{
    if (n == 0)
        return json_pack("{s:n,s:n,s:n}", "median", "p99", "max");
    fes_sort(v, n);
    return json_pack("{s:f,s:f,s:f}", "median", fes_median_sorted(v, n), "p99",
                     fes_percentile_sorted(v, n, 99), "max", v[n - 1]);
}
