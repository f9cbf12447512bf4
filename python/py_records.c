/*
 * py_records.c - the recordings of identify and validate: (t_ms, force_n, train[, name]) with
 * their baseline.
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes_py.h"

void records_release(records *r)
{
    for (size_t i = 0; i < r->n; i++) {
        Py_XDECREF(r->t[i]);
        Py_XDECREF(r->f[i]);
        Py_XDECREF(r->label[i]);
        free(r->force[i]);
        fes_train_free(r->train[i]);
    }
    r->n = 0;
}

/* baseline: None/'none', 'pre', 'fit' (allow_fit) or a number [N]. */
int baseline_from(PyObject *o, int allow_fit, int *kind, double *value)
{
    *kind = BASE_NONE;
    *value = 0.0;
    if (!o || o == Py_None)
        return 0;
    const char *s = str_of(o);
    if (s && strcmp(s, "none") == 0)
        return 0;
    if (s && strcmp(s, "pre") == 0) {
        *kind = BASE_PRE;
        return 0;
    }
    if (s && strcmp(s, "fit") == 0) {
        if (!allow_fit) {
            raise_msg("baseline 'fit' is for identify; give 'none', 'pre' or a value in N");
            return -1;
        }
        *kind = BASE_FIT;
        return 0;
    }
    PyErr_Clear();
    if (number_of(o, "baseline", "not none, pre, fit or a value in N", value) < 0)
        return -1;
    *kind = BASE_VALUE;
    return 0;
}

/* data: a list of (t_ms, force_n, train[, name]) as records, with the
 * checks and the baseline of the CLI's --data/--train pairs. */
int records_from(PyObject *data, int base_kind, double base_value, records *r)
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
        r->t[i] = ot ? as_vec(ot, "t_ms") : NULL;
        r->f[i] = r->t[i] && of ? as_vec(of, "force_n") : NULL;
        r->train[i] = r->f[i] && otr ? train_from(otr, "train") : NULL;
        r->label[i] = otr ? train_label(otr) : NULL;
        const char *nm = onm ? str_of(onm) : NULL;
        if (nm)
            snprintf(r->name[i], sizeof r->name[i], "%s", nm);
        else
            snprintf(r->name[i], sizeof r->name[i], "record %zd", i + 1);
        Py_XDECREF(ot);
        Py_XDECREF(of);
        Py_XDECREF(otr);
        Py_XDECREF(onm);
        if (!r->train[i])
            goto fail;
        npy_intp len = PyArray_DIM(r->t[i], 0);
        if (PyArray_DIM(r->f[i], 0) != len) {
            raise_msg("%s: t_ms has %zd samples but force_n %zd", r->name[i], (Py_ssize_t)len,
                      (Py_ssize_t)PyArray_DIM(r->f[i], 0));
            goto fail;
        }
        if (len < 2) {
            raise_msg("%s: a recording needs at least 2 samples", r->name[i]);
            goto fail;
        }
        const double *t = PyArray_DATA(r->t[i]), *f = PyArray_DATA(r->f[i]);
        const fes_train *tr = r->train[i];
        if (tr->n == 0) {
            raise_msg("train of %s has no pulse", r->name[i]);
            goto fail;
        }
        if (tr->t_ms[0] > t[len - 1] || tr->t_ms[tr->n - 1] < t[0] - 1e4) {
            raise_msg("%s: the recording (%.9g..%.9g ms) and its train (pulses %.9g..%.9g ms) "
                      "do not overlap: they must share one clock",
                      r->name[i], t[0], t[len - 1], tr->t_ms[0], tr->t_ms[tr->n - 1]);
            goto fail;
        }
        double b = 0.0;
        if (base_kind == BASE_VALUE) {
            b = base_value;
        } else if (base_kind == BASE_PRE) {
            size_t cnt = 0;
            double sum = 0;
            for (npy_intp k = 0; k < len && t[k] < tr->t_ms[0]; k++, cnt++)
                sum += f[k];
            if (cnt == 0) {
                raise_msg("%s: baseline 'pre' needs samples before the first pulse (%.9g ms); "
                          "the recording starts at %.9g ms",
                          r->name[i], tr->t_ms[0], t[0]);
                goto fail;
            }
            b = sum / (double)cnt;
        }
        r->baseline_n[i] = b;
        if (!(r->force[i] = malloc((size_t)len * sizeof(double)))) {
            PyErr_NoMemory();
            goto fail;
        }
        for (npy_intp k = 0; k < len; k++)
            r->force[i][k] = f[k] - b;
    }
    Py_DECREF(seq);
    return 0;
fail:
    Py_DECREF(seq);
    records_release(r);
    return -1;
}

