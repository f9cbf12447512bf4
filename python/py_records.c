/*
 * py_records.c - the recordings of identify and validate: (t_ms, force_n, train[, name]) with
 * their baseline.
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes_py.h"
#include "fes/motion.h"

#include <stdint.h>

void records_release(records *r)
{
    for (size_t i = 0; i < r->n; i++) {
        Py_XDECREF(r->t[i]);
        Py_XDECREF(r->f[i]);
        Py_XDECREF(r->label[i]);
        Py_XDECREF(r->name[i]);
        free(r->force[i]);
        fes_train_free(r->train[i]);
    }
    r->n = 0;
}

int baseline_from(PyObject *o, int allow_fit, fes_baseline *kind, double *value)
{
    *kind = FES_BASELINE_NONE;
    *value = 0.0;
    if (!o || o == Py_None)
        return 0;
    if (PyUnicode_Check(o)) {
        const char *s = utf8_of(o, "baseline");
        if (!s)
            return -1;
        fes_baseline b;
        if (fes_baseline_parse(s, &b) == FES_OK && b != FES_BASELINE_VALUE) {
            if (b == FES_BASELINE_FIT && !allow_fit) {
                raise_msg("baseline 'fit' is for identify; give 'none', 'pre' or a value in N");
                return -1;
            }
            *kind = b;
            return 0;
        }
        if (fes_parse_number(s, s + strlen(s), value) < 0) {
            raise_msg("baseline: '%s' is not none, pre%s or a value in N", s,
                      allow_fit ? ", fit" : "");
            return -1;
        }
    } else if (number_of(o, "baseline", NULL, value) < 0) {
        return -1;
    } else if (!isfinite(*value)) {
        raise_msg("baseline: %.9g N is not finite", *value);
        return -1;
    }
    *kind = FES_BASELINE_VALUE;
    return 0;
}

/* The name of recording i: the caller's str, whole, or "record N". */
static int record_name(records *r, Py_ssize_t i, PyObject *onm)
{
    if (onm) {
        if (!PyUnicode_Check(onm)) {
            PyErr_Format(PyExc_TypeError, "data[%zd]: the name must be a str, not %.100s", i,
                         Py_TYPE(onm)->tp_name);
            return -1;
        }
        r->name[i] = Py_NewRef(onm);
    } else {
        r->name[i] = PyUnicode_FromFormat("record %zd", i + 1);
    }
    char what[48];
    snprintf(what, sizeof what, "data[%zd]: the name", i);
    return r->name[i] && (r->name_s[i] = utf8_of(r->name[i], what)) ? 0 : -1;
}

int records_from(PyObject *data, fes_baseline base_kind, double base_value, int check_times,
                 records *r)
{
    memset(r, 0, sizeof *r);
    PyObject *seq = PySequence_Fast(data, "data: expected a list of (t_ms, force_n, train)");
    if (!seq)
        return -1;
    Py_ssize_t n = PySequence_Fast_GET_SIZE(seq);
    if (n == 0 || n > MAX_RECORDS) {
        Py_DECREF(seq);
        raise_msg("data: give 1 to %d recordings (t_ms, force_n, train), not %zd", MAX_RECORDS, n);
        return -1;
    }
    const int angle = (check_times & RECORDS_ANGLE) != 0;
    const char *yname = angle ? "theta_deg" : "force_n";
    check_times &= ~RECORDS_ANGLE;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *it = PySequence_Fast_GET_ITEM(seq, i);
        if (!PyTuple_Check(it) && !PyList_Check(it)) {
            PyErr_Format(PyExc_TypeError, "data[%zd]: expected a tuple (t_ms, force_n, train)", i);
            goto fail;
        }
        Py_ssize_t m = PySequence_Size(it);
        if (m != 3 && m != 4) {
            PyErr_Format(PyExc_TypeError, "data[%zd]: expected (t_ms, force_n, train[, name])", i);
            goto fail;
        }
        PyObject *ot = PySequence_GetItem(it, 0), *of = PySequence_GetItem(it, 1),
                 *otr = PySequence_GetItem(it, 2), *onm = m == 4 ? PySequence_GetItem(it, 3) : NULL;
        r->n = (size_t)i + 1;
        int ok = ot && of && otr && (m == 3 || onm) && record_name(r, i, onm) == 0 &&
                 (r->t[i] = as_vec(ot, "t_ms")) && (r->f[i] = as_vec(of, yname)) &&
                 (r->train[i] = train_from(otr, "train"));
        r->label[i] = otr ? train_label(otr) : NULL;
        Py_XDECREF(ot);
        Py_XDECREF(of);
        Py_XDECREF(otr);
        Py_XDECREF(onm);
        if (!ok)
            goto fail;
        const char *name = r->name_s[i];
        npy_intp len = PyArray_DIM(r->t[i], 0);
        if (PyArray_DIM(r->f[i], 0) != len) {
            raise_msg("%s: t_ms has %zd samples but %s %zd", name, (Py_ssize_t)len, yname,
                      (Py_ssize_t)PyArray_DIM(r->f[i], 0));
            goto fail;
        }
        if (len < 2) {
            raise_msg("%s: a recording needs at least 2 samples", name);
            goto fail;
        }
        const double *t = PyArray_DATA(r->t[i]), *f = PyArray_DATA(r->f[i]);
        /* validate: the times a recording file may hold (fes_series_read's
         * bound; identify's recordings are checked by fes_ident_add_record) */
        for (npy_intp k = 0; check_times && k < len; k++)
            if (!isfinite(t[k]) || fabs(t[k]) > FES_LIMIT_RECORD_TIME_MAX_MS) {
                raise_msg("%s: sample %zd: time %.9g ms is out of range", name,
                          (Py_ssize_t)k + 1, t[k]);
                goto fail;
            }
        /* the overlap rule and the baseline are the library's (the force
         * copied first: the caller's array is not modified) */
        if (!(r->force[i] = malloc((size_t)len * sizeof(double)))) {
            PyErr_NoMemory();
            goto fail;
        }
        memcpy(r->force[i], f, (size_t)len * sizeof(double));
        fes_series s = {(size_t)len, (double *)(uintptr_t)t, r->force[i], (char *)(uintptr_t)name};
        fes_error err;
        fes_error_clear(&err);
        int rc = angle ? fes_angle_record_check(name, r->train[i], t, r->force[i],
                                                (size_t)len, &err)
                       : fes_record_prepare(&s, r->train[i], base_kind, base_value,
                                            py_option_name, &r->baseline_n[i], &err);
        if (rc < 0) {
            raise_whole(rc, &err, name);
            goto fail;
        }
    }
    Py_DECREF(seq);
    return 0;
fail:
    Py_DECREF(seq);
    records_release(r);
    return -1;
}
