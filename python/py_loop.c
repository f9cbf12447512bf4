/*
 * py_loop.c - the closed loop's options, gains and settings (shared by control and tune).
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes_py.h"

#include <sys/stat.h>

/* The keyword arguments of the loop options (the CLI's shared ones). */
#define N_LOOP_KEYS 17
static const char *const loop_keys[N_LOOP_KEYS] = {
    "alpha_max", "alpha_min", "anti_windup", "kb",      "derivative", "integral",
    "i_ident",   "i_max",     "rate_max",    "soft_start", "delay",   "noise",
    "dt",        "actuate",   "current",     "width_min",  "width_max"};

/* What the loop actuates, FES_ACTUATE_CURRENT or _WIDTH (fes/ctl.h), by the
 * command's --actuate names (the library has no table for them). */
static const char *actuate_name(int v)
{
    return v == FES_ACTUATE_CURRENT ? "current" : v == FES_ACTUATE_WIDTH ? "width" : NULL;
}

static int parse_actuate(const char *s, int *v)
{
    for (int i = 0; actuate_name(i); i++)
        if (strcmp(s, actuate_name(i)) == 0) {
            *v = i;
            return FES_OK;
        }
    return FES_EINVAL;
}

/* A copy of kwin without the loop options, which go to *loopkw. */
PyObject *split_loop_kw(PyObject *kwin, PyObject **loopkw)
{
    PyObject *kw = kwin ? PyDict_Copy(kwin) : PyDict_New();
    *loopkw = kw ? PyDict_New() : NULL;
    for (int i = 0; *loopkw && i < N_LOOP_KEYS; i++) {
        PyObject *v = take(kw, loop_keys[i]);
        if (v && PyDict_SetItemString(*loopkw, loop_keys[i], v) < 0)
            Py_CLEAR(*loopkw);
        Py_XDECREF(v);
    }
    if (!*loopkw)
        Py_CLEAR(kw);
    return kw;
}

/* The loop options, taken out of kw (a dict the caller owns), on top of
 * muscle p and period; as the CLI's shared loop options. */
int loop_from(PyObject *kw, const fes_params *p, double period_ms, fes_control_options *o)
{
    PyObject *v[N_LOOP_KEYS];
    for (int i = 0; i < N_LOOP_KEYS; i++)
        v[i] = take(kw, loop_keys[i]);
    double alpha_max = (double)NAN, alpha_min = 0, kb = FES_PID_KB_DEFAULT;
    double i_ident = FES_CONTROL_I_IDENT_DEFAULT_MA, i_max = FES_CONTROL_I_MAX_DEFAULT_MA;
    double rate_max = 0, noise = 0, dt = 0;
    int aw = -1, der = -1, integ = -1, rc = -1, act = FES_ACTUATE_CURRENT;
    double current = (double)NAN, wmin = FES_CTL_WIDTH_MIN_DEFAULT_US,
           wmax = FES_CTL_WIDTH_MAX_DEFAULT_US;
    size_t soft = 0, delay = 0;
    if (opt_double(v[0], "alpha_max", 0, 0, &alpha_max) < 0 ||
        opt_double(v[1], "alpha_min", 0, 1, &alpha_min) < 0 ||
        opt_choice(v[2], "anti_windup", parse_anti_windup, fes_pid_anti_windup_name, &aw) < 0 || opt_double(v[3], "kb", 0, 0, &kb) < 0 ||
        opt_choice(v[4], "derivative", parse_derivative, fes_pid_derivative_name, &der) < 0 ||
        opt_choice(v[5], "integral", parse_integral, fes_pid_integral_name, &integ) < 0 ||
        opt_double(v[6], "i_ident", 0, 0, &i_ident) < 0 || opt_double(v[7], "i_max", 0, 0, &i_max) < 0 ||
        opt_double(v[8], "rate_max", 0, 1, &rate_max) < 0 ||
        opt_size(v[9], "soft_start", 0, FES_TRAIN_MAX_PULSES, &soft) < 0 ||
        opt_size(v[10], "delay", 0, FES_TRAIN_MAX_PULSES, &delay) < 0 ||
        opt_double(v[11], "noise", 0, 1, &noise) < 0 || opt_double(v[12], "dt", 0, 1, &dt) < 0 ||
        opt_choice(v[13], "actuate", parse_actuate, actuate_name, &act) < 0 ||
        opt_double(v[14], "current", 0, 0, &current) < 0 ||
        opt_double(v[15], "width_min", 0, 1, &wmin) < 0 ||
        opt_double(v[16], "width_max", 0, 0, &wmax) < 0)
        goto done;
    if (kb > 1) {
        raise_msg("kb: %.9g must be <= 1", kb);
        goto done;
    }
    if (!isfinite(period_ms) || !(period_ms > 0)) {
        raise_msg("period_ms: %.9g must be finite and > 0 ms", period_ms);
        goto done;
    }
    /* a longer period is not a pulse train (and tune's baselines would
     * simulate it for hours) */
    if (period_ms > FES_PROTO_PERIOD_MAX_MS) {
        raise_msg("period_ms: %.9g must be <= %.9g ms", period_ms, FES_PROTO_PERIOD_MAX_MS);
        goto done;
    }
    fes_control_options_init(o);
    o->period_ms = period_ms;
    o->i_ident_ma = i_ident;
    o->i_max_ma = i_max;
    o->noise_sd_n = noise;
    o->delay_pulses = delay;
    o->dt_max_ms = dt;
    fes_pid_options *po = &o->pid;
    po->alpha_min = alpha_min;
    po->alpha_max = isnan(alpha_max) ? fes_control_alpha_max_for(p, i_ident, i_max) : alpha_max;
    if (aw >= 0)
        po->anti_windup = (fes_pid_anti_windup)aw;
    if (der >= 0)
        po->derivative = (fes_pid_derivative)der;
    if (integ >= 0)
        po->integral = (fes_pid_integral)integ;
    po->kb = kb;
    po->rate_max = rate_max;
    po->soft_start_pulses = soft;
    o->pulse_width_us = 500.0; /* the CLI's --pulse-width default */
    if (act == FES_ACTUATE_WIDTH) {
        /* as the CLI's --actuate width (fes/ctl.h) */
        if (!p->has_width) {
            raise_msg("actuate: width needs a model with a width block (e.g. ding2007)");
            goto done;
        }
        if (!(wmin < wmax)) {
            raise_msg("width_min %.9g us must be below width_max %.9g us", wmin, wmax);
            goto done;
        }
        o->actuation.actuate = FES_ACTUATE_WIDTH;
        o->actuation.current_ma = isnan(current) ? i_ident : current;
        o->actuation.width_min_us = wmin;
        o->actuation.width_max_us = wmax;
        if (isnan(alpha_max))
            po->alpha_max = fes_width_fraction(&p->width, wmax);
    }
    if (!(po->alpha_max > po->alpha_min)) {
        if (isnan(alpha_max))
            raise_msg("alpha_max = %.9g (from i_max %.9g mA) must be above alpha_min %.9g",
                      po->alpha_max, i_max, po->alpha_min);
        else
            raise_msg("alpha_max %.9g must be above alpha_min %.9g", po->alpha_max, po->alpha_min);
        goto done;
    }
    rc = 0;
done:
    for (int i = 0; i < N_LOOP_KEYS; i++)
        Py_XDECREF(v[i]);
    return rc;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* The controller's time per pulse [us] as `fes control --json`'s
 * decision_us: median, p99 (the ceil(0.99 n)-th smallest), max; None when
 * there was no pulse. Sorts v. */
PyObject *decision_py(double *v, size_t n)
{
    if (n == 0)
        return Py_BuildValue("{s:O,s:O,s:O}", "median", Py_None, "p99", Py_None, "max", Py_None);
    qsort(v, n, sizeof *v, cmp_double);
    double med = n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
    size_t i99 = (size_t)ceil(0.99 * (double)n);
    return Py_BuildValue("{s:d,s:d,s:d}", "median", med, "p99", v[i99 ? i99 - 1 : 0], "max",
                         v[n - 1]);
}

/* The loop settings as the CLI's JSON "settings". */
/* the command's "settings", from the one place that writes them */
PyObject *loop_py(const fes_params *p, const fes_control_options *o)
{
    json_t *j = fes_control_settings_json(p, o);
    PyObject *d = j ? json_to_py(j) : PyErr_NoMemory();
    json_decref(j);
    return d;
}

/* gains: (Kp, Ki, Kd), a dict with Kp, Ki, Kd (a tune result), a "KP,KI,KD"
 * string or a gain file's path. */
int gains_from(PyObject *o, fes_pid_gains *g)
{
    static const char *const names[3] = {"Kp", "Ki", "Kd"};
    double x[3];
    if (PyDict_Check(o)) {
        for (int i = 0; i < 3; i++) {
            PyObject *v = PyDict_GetItemString(o, names[i]);
            if (!v) {
                raise_msg("gains: '%s' is missing: a gain dict needs Kp, Ki and Kd", names[i]);
                return -1;
            }
            if (number_of(v, "gains", names[i], &x[i]) < 0)
                return -1;
        }
    } else if (PyUnicode_Check(o)) {
        /* as the command's --gains: a text with commas that is not an
         * existing file is a triple, anything else a gain file */
        const char *s = utf8_of(o, "gains");
        if (!s)
            return -1;
        struct stat st;
        fes_error err;
        fes_error_clear(&err);
        if (strchr(s, ',') && stat(s, &st) != 0) {
            if (fes_pid_gains_parse(s, g) < 0) {
                raise_msg("gains: '%s' is not KP,KI,KD (three numbers) nor a gain file", s);
                return -1;
            }
            x[0] = g->Kp;
            x[1] = g->Ki;
            x[2] = g->Kd;
        } else {
            int rc = fes_gains_read_file(s, g, &err);
            if (rc < 0)
                raise_whole(rc, &err, s);
            return rc < 0 ? -1 : 0;
        }
    } else {
        PyObject *seq = PySequence_Fast(o, "gains: expected (Kp, Ki, Kd) or a dict");
        if (!seq)
            return -1;
        if (PySequence_Fast_GET_SIZE(seq) != 3) {
            Py_DECREF(seq);
            raise_msg("gains: expected three numbers (Kp, Ki, Kd)");
            return -1;
        }
        for (int i = 0; i < 3; i++)
            if (number_of(PySequence_Fast_GET_ITEM(seq, i), "gains", names[i], &x[i]) < 0) {
                Py_DECREF(seq);
                return -1;
            }
        Py_DECREF(seq);
    }
    for (int i = 0; i < 3; i++)
        if (!(isfinite(x[i]) && x[i] >= 0)) {
            raise_msg("gains: %s = %.9g must be finite and >= 0", names[i], x[i]);
            return -1;
        }
    g->Kp = x[0];
    g->Ki = x[1];
    g->Kd = x[2];
    return 0;
}

