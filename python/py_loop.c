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

/* The module's spelling of an option in the library's messages: its
 * keyword, but for the positional period_ms. */
const char *py_option_name(const char *key)
{
    return strcmp(key, "period") == 0 ? "period_ms" : key;
}

int loop_from(PyObject *kw, const fes_params *p, fes_loop_spec *spec, fes_control_options *o)
{
    PyObject *v[N_LOOP_KEYS];
    for (int i = 0; i < N_LOOP_KEYS; i++)
        v[i] = take(kw, loop_keys[i]);
    fes_loop_spec s = *spec;
    int act = (int)s.actuate, rc = -1;
    if (opt_double(v[0], "alpha_max", 0, 0, &s.alpha_max) < 0 ||
        opt_double(v[1], "alpha_min", 0, 1, &s.alpha_min) < 0 ||
        opt_choice(v[2], "anti_windup", fes_pid_anti_windup_name,
                   &s.anti_windup) < 0 ||
        opt_double(v[3], "kb", 0, 0, &s.kb) < 0 ||
        opt_choice(v[4], "derivative", fes_pid_derivative_name,
                   &s.derivative) < 0 ||
        opt_choice(v[5], "integral", fes_pid_integral_name, &s.integral) < 0 ||
        opt_double(v[6], "i_ident", 0, 0, &s.i_ident_ma) < 0 ||
        opt_double(v[7], "i_max", 0, 0, &s.i_max_ma) < 0 ||
        opt_double(v[8], "rate_max", 0, 1, &s.rate_max) < 0 ||
        opt_size(v[9], "soft_start", 0, FES_LIMIT_PULSES_MAX, &s.soft_start) < 0 ||
        opt_size(v[10], "delay", 0, FES_LIMIT_PULSES_MAX, &s.delay) < 0 ||
        opt_double(v[11], "noise", 0, 1, &s.noise_sd_n) < 0 ||
        opt_double(v[12], "dt", 0, 1, &s.dt_ms) < 0 ||
        opt_choice(v[13], "actuate", fes_actuate_name, &act) < 0 ||
        opt_double(v[14], "current", 0, 0, &s.current_ma) < 0 ||
        opt_double(v[15], "width_min", 0, 1, &s.width_min_us) < 0 ||
        opt_double(v[16], "width_max", 0, 0, &s.width_max_us) < 0)
        goto done;
    if (s.kb > 1) { /* as the command's --kb */
        raise_msg("kb: %.9g must be <= 1", s.kb);
        goto done;
    }
    s.actuate = (fes_actuate)act;
    fes_error err;
    fes_error_clear(&err);
    if (fes_loop_options(&s, p, py_option_name, o, &err) < 0) {
        raise_as(FES_EINVAL, &err, "");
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
 * decision_us: the library's median and 99th percentile, and the max; None
 * when there was no pulse. Sorts v. */
PyObject *decision_py(double *v, size_t n)
{
    if (n == 0)
        return Py_BuildValue("{s:O,s:O,s:O}", "median", Py_None, "p99", Py_None, "max", Py_None);
    qsort(v, n, sizeof *v, cmp_double);
    return Py_BuildValue("{s:d,s:d,s:d}", "median", fes_median_sorted(v, n), "p99",
                         fes_percentile_sorted(v, n, 99), "max", v[n - 1]);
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
    fes_pid_gains t = {x[0], x[1], x[2]};
    fes_error err;
    fes_error_clear(&err);
    if (fes_gains_check(&t, "gains", &err) < 0) {
        raise_fes(FES_EINVAL, &err);
        return -1;
    }
    *g = t;
    return 0;
}

