/*
 * options_loop.c - the closed loop's options, checked and defaulted once
 * for every front end (fes/options.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fes/nmpc.h"
#include "fes/options.h"
#include "fes_internal.h"

/* The command's spellings of the keys of fes/options.h. */
static const char *const cli_names[][2] = {
    {"period", "--period"},         {"i_ident", "--i-ident"},     {"i_max", "--i-max"},
    {"alpha_max", "--alpha-max"},   {"alpha_min", "--alpha-min"}, {"kb", "--kb"},
    {"rate_max", "--rate-max"},     {"soft_start", "--soft-start"}, {"delay", "--delay"},
    {"noise", "--noise"},           {"dt", "--dt"},               {"actuate", "--actuate"},
    {"current", "--current"},       {"width_min", "--width-min"}, {"width_max", "--width-max"},
    {"pulse_width", "--pulse-width"}, {"controller", "--controller"}, {"horizon", "--horizon"},
    {"w_rate", "--w-rate"},         {"w_effort", "--w-effort"},   {"anti_windup", "--anti-windup"},
    {"derivative", "--derivative"}, {"integral", "--integral"},   {"free", "--free"},
    {"fix", "--fix"},               {"bounds", "--bounds"},       {"pso", "--pso"},
    {"space", "--space"},           {"refine", "--refine"},       {"model", "--model"},
    {"baseline", "--baseline"},
};

const char *fes_option_cli_name(const char *key)
{
    for (size_t i = 0; i < sizeof cli_names / sizeof cli_names[0]; i++)
        if (strcmp(cli_names[i][0], key) == 0)
            return cli_names[i][1];
    return key;
}

void fes_loop_spec_init(fes_loop_spec *s)
{
    memset(s, 0, sizeof *s);
    s->period_ms = FES_NAN;
    s->i_ident_ma = FES_LIMIT_I_IDENT_DEFAULT_MA;
    s->i_max_ma = FES_LIMIT_I_MAX_DEFAULT_MA;
    s->alpha_max = FES_NAN;
    s->alpha_min = 0.0;
    s->kb = FES_PID_KB_DEFAULT;
    s->anti_windup = -1;
    s->derivative = -1;
    s->integral = -1;
    s->noise_seed = 1;
    s->actuate = FES_ACTUATE_CURRENT;
    s->current_ma = FES_NAN;
    s->width_min_us = FES_LIMIT_WIDTH_MIN_DEFAULT_US;
    s->width_max_us = FES_LIMIT_WIDTH_MAX_DEFAULT_US;
    s->pulse_width_us = FES_LIMIT_WIDTH_DEFAULT_US;
    s->controller = FES_CONTROL_LAW_PID;
    s->horizon = FES_NMPC_HORIZON_DEFAULT;
    s->w_rate = FES_NMPC_W_RATE_DEFAULT;
    s->w_effort = FES_NMPC_W_EFFORT_DEFAULT;
}

typedef struct namer_ctx {
    fes_option_namer fn;
    fes_error *err;
} namer_ctx;

static const char *nm(const namer_ctx *n, const char *key)
{
    const char *s = n->fn ? n->fn(key) : NULL;
    return s ? s : key;
}

/* "OPT: V must be REL LO UNIT", the command's own words for a number out of
 * its range, with err->source the key. */
static int bad(const namer_ctx *n, const char *key, double v, const char *rule, const char *unit)
{
    int rc = fes_error_set(n->err, FES_FAIL(FES_EINVAL), NULL, 0, "%s: %.9g %s%s%s", nm(n, key),
                           v, rule, unit[0] ? " " : "", unit);
    if (n->err)
        snprintf(n->err->source, sizeof n->err->source, "%s", key);
    return rc;
}

/* An error of a rule between values, with err->source the key at fault. */
static int refuse(const namer_ctx *n, const char *key, const char *fmt, ...) FES_PRINTF(3, 4);
static int refuse(const namer_ctx *n, const char *key, const char *fmt, ...)
{
    if (n->err) {
        va_list ap;
        va_start(ap, fmt);
        char msg[sizeof n->err->msg];
        vsnprintf(msg, sizeof msg, fmt, ap);
        va_end(ap);
        fes_error_set(n->err, FES_EINVAL, NULL, 0, "%s", msg);
        snprintf(n->err->source, sizeof n->err->source, "%s", key);
    }
    return FES_FAIL(FES_EINVAL);
}

static int positive(const namer_ctx *n, const char *key, double v, const char *unit)
{
    return isfinite(v) && v > 0 ? FES_OK : bad(n, key, v, "must be > 0", unit);
}

static int nonneg(const namer_ctx *n, const char *key, double v, const char *unit)
{
    return isfinite(v) && v >= 0 ? FES_OK : bad(n, key, v, "must be >= 0", unit);
}

/* The values each on its own. */
static int check_values(const namer_ctx *n, const fes_loop_spec *s)
{
    int rc;
    if (isnan(s->period_ms))
        return refuse(n, "period", "%s is required", nm(n, "period"));
    if ((rc = positive(n, "period", s->period_ms, "ms")) < 0)
        return rc;
    if (s->period_ms > FES_LIMIT_PERIOD_MAX_MS)
        return bad(n, "period", s->period_ms, "is above the limit of 1e+06", "ms");
    if ((rc = positive(n, "i_ident", s->i_ident_ma, "mA")) < 0 ||
        (rc = positive(n, "i_max", s->i_max_ma, "mA")) < 0 ||
        (!isnan(s->alpha_max) && (rc = positive(n, "alpha_max", s->alpha_max, "")) < 0) ||
        (rc = nonneg(n, "alpha_min", s->alpha_min, "")) < 0 ||
        (rc = positive(n, "kb", s->kb, "")) < 0 || (rc = nonneg(n, "rate_max", s->rate_max, "")) < 0 ||
        (rc = nonneg(n, "noise", s->noise_sd_n, "N")) < 0 || (rc = nonneg(n, "dt", s->dt_ms, "ms")) < 0 ||
        (rc = positive(n, "pulse_width", s->pulse_width_us, "us")) < 0)
        return rc;
    if (s->kb > 1)
        return bad(n, "kb", s->kb, "must be <= 1", "");
    if (s->soft_start > FES_LIMIT_PULSES_MAX)
        return refuse(n, "soft_start", "%s: %zu is out of range [0, %u]", nm(n, "soft_start"),
                      s->soft_start, FES_LIMIT_PULSES_MAX);
    if (s->delay > FES_LIMIT_PULSES_MAX)
        return refuse(n, "delay", "%s: %zu is out of range [0, %u]", nm(n, "delay"), s->delay,
                      FES_LIMIT_PULSES_MAX);
    if (s->anti_windup > FES_PID_AW_BACKCALC || s->derivative > FES_PID_D_ERROR ||
        s->integral > FES_PID_I_TRAPEZOID)
        return refuse(n, "anti_windup", "unknown controller variant");
    if (s->actuate != FES_ACTUATE_CURRENT && s->actuate != FES_ACTUATE_WIDTH)
        return refuse(n, "actuate", "%s: %d is not current or width", nm(n, "actuate"),
                      (int)s->actuate);
    if (s->controller != FES_CONTROL_LAW_PID && s->controller != FES_CONTROL_LAW_NMPC)
        return refuse(n, "controller", "%s: %d is not pid or nmpc", nm(n, "controller"),
                      (int)s->controller);
    if (s->controller == FES_CONTROL_LAW_NMPC) {
        if (s->horizon < 1 || s->horizon > FES_LIMIT_HORIZON_MAX)
            return refuse(n, "horizon", "%s: %zu is out of range [1, %u]", nm(n, "horizon"),
                          s->horizon, FES_LIMIT_HORIZON_MAX);
        if ((rc = nonneg(n, "w_rate", s->w_rate, "N^2")) < 0 ||
            (rc = nonneg(n, "w_effort", s->w_effort, "N^2")) < 0)
            return rc;
    }
    return FES_OK;
}

/* Actuation by width: the model, the widths, the current in use. */
static int check_width(const namer_ctx *n, const fes_loop_spec *s, const fes_params *p,
                       double *current)
{
    if (!p->has_width)
        return refuse(n, "actuate", "%s width: the model has no width block (its force does not "
                      "depend on the width; use e.g. ding2007)", nm(n, "actuate"));
    int rc;
    if ((rc = nonneg(n, "width_min", s->width_min_us, "us")) < 0 ||
        (rc = positive(n, "width_max", s->width_max_us, "us")) < 0)
        return rc;
    if (s->width_min_us > s->width_max_us)
        return refuse(n, "width_min", "%s %.9g us must be below %s %.9g us (or equal: one width)",
                      nm(n, "width_min"), s->width_min_us, nm(n, "width_max"), s->width_max_us);
    int given = !isnan(s->current_ma);
    *current = given ? s->current_ma : s->i_ident_ma;
    const char *from = given ? "" : " (the default: ";
    const char *from_opt = given ? "" : nm(n, "i_ident");
    const char *to = given ? "" : ")";
    if (given && (rc = positive(n, "current", *current, "mA")) < 0)
        return rc;
    if (*current > s->i_max_ma)
        return refuse(n, given ? "current" : "i_ident", "%s %.9g mA%s%s%s is above %s %.9g mA",
                      nm(n, "current"), *current, from, from_opt, to, nm(n, "i_max"),
                      s->i_max_ma);
    double q_uc = *current * s->width_max_us * 1e-3;
    if (q_uc > FES_LIMIT_CHARGE_MAX_UC)
        return refuse(n, given ? "current" : "i_ident",
                      "%s %.9g mA%s%s%s for %s %.9g us is %.9g uC a phase: above the limit of "
                      "%.9g uC",
                      nm(n, "current"), *current, from, from_opt, to, nm(n, "width_max"),
                      s->width_max_us, q_uc, FES_LIMIT_CHARGE_MAX_UC);
    return FES_OK;
}

int fes_loop_options(const fes_loop_spec *s, const fes_params *p, fes_option_namer namer,
                     fes_control_options *o, fes_error *err)
{
    namer_ctx n = {namer, err};
    fes_error_clear(err);
    int rc = check_values(&n, s);
    if (rc < 0)
        return rc;
    fes_control_options_init(o);
    o->period_ms = s->period_ms;
    o->i_ident_ma = s->i_ident_ma;
    o->i_max_ma = s->i_max_ma;
    o->noise_sd_n = s->noise_sd_n;
    o->noise_seed = s->noise_seed;
    o->delay_pulses = s->delay;
    o->dt_max_ms = s->dt_ms;
    o->pulse_width_us = s->pulse_width_us;
    o->controller = s->controller;
    o->horizon = s->horizon;
    o->w_rate = s->w_rate;
    o->w_effort = s->w_effort;
    fes_pid_options *po = &o->pid;
    po->alpha_min = s->alpha_min;
    int derived = isnan(s->alpha_max);
    po->alpha_max = derived ? fes_ctl_alpha_max_for(p, s->i_ident_ma, s->i_max_ma)
                            : s->alpha_max;
    if (s->actuate == FES_ACTUATE_WIDTH) {
        double current = FES_NAN;
        if ((rc = check_width(&n, s, p, &current)) < 0)
            return rc;
        fes_ctl_actuation *a = &o->actuation;
        a->actuate = FES_ACTUATE_WIDTH;
        a->current_ma = current;
        a->width_min_us = s->width_min_us;
        a->width_max_us = s->width_max_us;
        /* the law's output is the fraction A/a_scale: its limit is the
         * fraction of the largest width (the anti-windup sees the limit) */
        if (derived)
            po->alpha_max = fes_width_fraction(&p->width, s->width_max_us);
    }
    if (s->anti_windup >= 0)
        po->anti_windup = (fes_pid_anti_windup)s->anti_windup;
    if (s->derivative >= 0)
        po->derivative = (fes_pid_derivative)s->derivative;
    if (s->integral >= 0)
        po->integral = (fes_pid_integral)s->integral;
    po->kb = s->kb;
    po->rate_max = s->rate_max;
    po->soft_start_pulses = s->soft_start;
    if (!(po->alpha_max > po->alpha_min)) {
        /* name what the user gave, never a value derived from it */
        if (!derived)
            return refuse(&n, "alpha_max", "%s %.9g must be above %s %.9g", nm(&n, "alpha_max"),
                          po->alpha_max, nm(&n, "alpha_min"), po->alpha_min);
        if (s->actuate == FES_ACTUATE_WIDTH)
            return refuse(&n, "alpha_min",
                          "alpha_max = %.9g (the width fraction at %s %.9g us) must be above %s "
                          "%.9g",
                          po->alpha_max, nm(&n, "width_max"), s->width_max_us, nm(&n, "alpha_min"),
                          po->alpha_min);
        return refuse(&n, "alpha_min", "alpha_max = %.9g (from %s %.9g mA) must be above %s %.9g",
                      po->alpha_max, nm(&n, "i_max"), s->i_max_ma, nm(&n, "alpha_min"),
                      po->alpha_min);
    }
    return FES_OK;
}
