/*
 * py_inputs.c - a model, a pulse train or a reference from Python (a name, a file, text or a dict
 * of arrays).
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes_py.h"

/* ---- models ---- */

/* A model: a preset name, a JSON file's path, or a dict shaped like the
 * model JSON ({"params": {...}}, what identify returns). *offset_n gets a
 * result's top-level offset_n (0 if none; may be NULL). */
int model_from(PyObject *m, fes_params *p, double *offset_n)
{
    fes_error err;
    fes_error_clear(&err);
    if (offset_n)
        *offset_n = 0.0;
    if (PyUnicode_Check(m)) {
        const char *s = utf8_of(m, "model");
        if (!s)
            return -1;
        int rc = fes_model_load(s, p, &err);
        if (rc < 0 && strncmp(err.source, "--", 2) == 0)
            snprintf(err.source, sizeof err.source, "model"); /* the library's CLI wording */
        if (rc < 0) {
            raise_whole(rc, &err, s);
            return -1;
        }
        fes_params scratch;
        if (offset_n && fes_params_preset(s, &scratch) != FES_OK) {
            void *root = NULL;
            if (fes_json_read_file(s, &root, NULL) == FES_OK) {
                json_t *o = json_object_get(root, "offset_n");
                if (json_is_number(o))
                    *offset_n = json_number_value(o);
                json_decref(root);
            }
        }
        return 0;
    }
    if (!PyDict_Check(m)) {
        PyErr_Format(PyExc_TypeError, "model: expected a preset name, a file name or a dict, "
                                      "not %.100s", Py_TYPE(m)->tp_name);
        return -1;
    }
    static PyObject *dumps, *fl;
    if (!dumps) {
        PyObject *json = PyImport_ImportModule("json");
        if (!json)
            return -1;
        dumps = PyObject_GetAttrString(json, "dumps");
        Py_DECREF(json);
        fl = (PyObject *)&PyFloat_Type;
        if (!dumps)
            return -1;
    }
    PyObject *kw = Py_BuildValue("{s:O}", "default", fl);
    PyObject *args = kw ? PyTuple_Pack(1, m) : NULL;
    PyObject *text = args ? PyObject_Call(dumps, args, kw) : NULL;
    Py_XDECREF(args);
    Py_XDECREF(kw);
    if (!text)
        return -1;
    const char *t = PyUnicode_AsUTF8(text);
    int rc = t ? fes_params_from_json_text(t, "model", p, &err) : FES_EINVAL;
    Py_DECREF(text);
    if (!t)
        return -1;
    if (rc < 0) {
        raise_fes(rc, &err);
        return -1;
    }
    PyObject *off = PyDict_GetItemString(m, "offset_n");
    if (offset_n && off && off != Py_None && number_of(off, "model", "offset_n", offset_n) < 0)
        return -1;
    return 0;
}

/* ---- trains and references ---- */

/* A SPEC or REF text parsed into obj by fn; 0, or -1 with fes.Error set. */
typedef int (*text_fn)(void *obj, const char *text, const char *what, fes_error *err);

static int parse_text(PyObject *o, const char *what, void *obj, text_fn fn)
{
    const char *s = utf8_of(o, what);
    if (!s)
        return -1;
    fes_error err;
    fes_error_clear(&err);
    int rc = fn(obj, s, what, &err);
    if (rc < 0) {
        /* a file's errors name it: give its path whole */
        const char *file = strstr(s, "file:");
        raise_whole(rc, &err, file ? file + 5 : s);
        return -1;
    }
    return 0;
}

static int train_text(void *tr, const char *s, const char *what, fes_error *err)
{
    return fes_train_from_spec(tr, s, what, err);
}

static int ref_text(void *ref, const char *s, const char *what, fes_error *err)
{
    return fes_ref_from_spec(ref, s, what, err);
}

/* The entries keys[0..narrays-1] of dict d as 1-D float64 arrays of one
 * length *len into out[] (NULL where absent or None); keys[0] is required
 * and d may hold no key outside keys[0..nkeys-1]. Returns 0, or -1 with an
 * exception set and out[] released. */
static int dict_vecs(PyObject *d, const char *what, const char *const *keys, int nkeys,
                     int narrays, PyArrayObject **out, npy_intp *len)
{
    PyObject *k, *v;
    Py_ssize_t pos = 0;
    for (int i = 0; i < narrays; i++)
        out[i] = NULL;
    while (PyDict_Next(d, &pos, &k, &v)) {
        int ok = 0;
        for (int i = 0; PyUnicode_Check(k) && i < nkeys; i++)
            ok |= PyUnicode_CompareWithASCIIString(k, keys[i]) == 0;
        if (!ok) {
            char known[256] = "";
            for (int i = 0; i < nkeys; i++)
                snprintf(known + strlen(known), sizeof known - strlen(known), "%s%s",
                         i ? ", " : "", keys[i]);
            PyErr_Format(PyExc_ValueError, "%s: unknown key %R (%s)", what, k, known);
            return -1;
        }
    }
    for (int i = 0; i < narrays; i++) {
        PyObject *o = PyDict_GetItemString(d, keys[i]);
        if (!o || o == Py_None) {
            if (i == 0) {
                PyErr_Format(PyExc_ValueError, "%s: the dict needs %s", what, keys[0]);
                return -1;
            }
            continue;
        }
        if (!(out[i] = as_vec(o, keys[i])))
            goto fail;
        if (i == 0)
            *len = PyArray_DIM(out[0], 0);
        else if (PyArray_DIM(out[i], 0) != *len) {
            raise_msg("%s: %s has %zd entries but %s has %zd", what, keys[0], (Py_ssize_t)*len,
                      keys[i], (Py_ssize_t)PyArray_DIM(out[i], 0));
            goto fail;
        }
    }
    return 0;
fail:
    for (int i = 0; i < narrays; i++)
        Py_CLEAR(out[i]);
    return -1;
}

/* o as text parsed into obj by fn (returns 1), or as a dict of arrays
 * (dict_vecs; returns 0); anything else is a TypeError naming `expected`.
 * -1 with an exception set. */
static int text_or_vecs(PyObject *o, const char *what, const char *expected, void *obj,
                        text_fn fn, const char *const *keys, int nkeys, int narrays,
                        PyArrayObject **out, npy_intp *len)
{
    if (PyUnicode_Check(o))
        return parse_text(o, what, obj, fn) < 0 ? -1 : 1;
    if (!PyDict_Check(o)) {
        PyErr_Format(PyExc_TypeError, "%s: expected %s, not %.100s", what, expected,
                     Py_TYPE(o)->tp_name);
        return -1;
    }
    return dict_vecs(o, what, keys, nkeys, narrays, out, len);
}

/* A train: a SPEC string, or a dict of arrays t_ms and optionally alpha,
 * current_ma, width_us (for a model with a width block; others ignore
 * widths, as the command does), and end_ms. A new train, or NULL with an
 * exception set. */
fes_train *train_from(PyObject *o, const char *what)
{
    static const char *const keys[] = {"t_ms", "alpha", "current_ma", "width_us", "end_ms"};
    fes_error err;
    fes_error_clear(&err);
    fes_train *tr = fes_train_alloc();
    PyArrayObject *a[4] = {NULL, NULL, NULL, NULL};
    npy_intp n = 0;
    if (!tr)
        return (fes_train *)PyErr_NoMemory();
    int kind = text_or_vecs(o, what, "a SPEC string or a dict of arrays (t_ms, alpha, "
                            "current_ma, width_us)", tr, train_text, keys, 5, 4, a, &n);
    if (kind != 0) {
        if (kind > 0)
            return tr;
        goto fail;
    }
    if (a[1] && a[2]) {
        raise_msg("%s: give alpha or current_ma, not both", what);
        goto fail;
    }
    const double *t = PyArray_DATA(a[0]), *al = a[1] ? PyArray_DATA(a[1]) : NULL,
                 *c = a[2] ? PyArray_DATA(a[2]) : NULL, *w = a[3] ? PyArray_DATA(a[3]) : NULL;
    for (npy_intp i = 0; i < n; i++) {
        int rc = fes_train_add_pulse_w(tr, t[i], al ? al[i] : 1.0, c ? c[i] : (double)NAN,
                                       w ? w[i] : (double)NAN, &err);
        if (rc < 0) {
            if (rc == FES_ENOMEM)
                PyErr_NoMemory();
            else
                raise_msg("%s: pulse %zd: %s", what, (Py_ssize_t)i, err.msg);
            goto fail;
        }
    }
    PyObject *oe = PyDict_GetItemString(o, "end_ms");
    if (oe && oe != Py_None) {
        double e;
        if (number_of(oe, what, "end_ms", &e) < 0)
            goto fail;
        int rc = fes_train_set_end(tr, e, &err);
        if (rc < 0) {
            raise_as(rc, &err, what);
            goto fail;
        }
    }
    for (int i = 0; i < 4; i++)
        Py_XDECREF(a[i]);
    return tr;
fail:
    for (int i = 0; i < 4; i++)
        Py_XDECREF(a[i]);
    fes_train_free(tr);
    return NULL;
}

/* The SPEC of a train for the result dicts, or None for arrays. */
PyObject *train_label(PyObject *o)
{
    return PyUnicode_Check(o) ? Py_NewRef(o) : Py_NewRef(Py_None);
}

/* A reference: a REF string or a dict of arrays t_ms, ref_n (knots). */
fes_ref *ref_from(PyObject *o, const char *what)
{
    static const char *const keys[] = {"t_ms", "ref_n"};
    fes_error err;
    fes_error_clear(&err);
    fes_ref *ref = fes_ref_alloc();
    PyArrayObject *a[2] = {NULL, NULL};
    npy_intp n = 0;
    if (!ref)
        return (fes_ref *)PyErr_NoMemory();
    int kind = text_or_vecs(o, what, "a REF string (V@D,...) or a dict of arrays t_ms, ref_n",
                            ref, ref_text, keys, 2, 2, a, &n);
    if (kind != 0) {
        if (kind > 0)
            return ref;
        goto fail;
    }
    if (!a[1]) {
        raise_msg("%s: the dict needs ref_n", what);
        goto fail;
    }
    const double *t = PyArray_DATA(a[0]), *v = PyArray_DATA(a[1]);
    for (npy_intp i = 0; i < n; i++) {
        int rc = fes_ref_add_knot(ref, t[i], v[i], &err);
        if (rc < 0) {
            raise_as(rc, &err, what);
            goto fail;
        }
    }
    if (ref->end_ms <= 0) {
        raise_msg("%s: the reference needs a knot after 0 ms", what);
        goto fail;
    }
    Py_DECREF(a[0]);
    Py_DECREF(a[1]);
    return ref;
fail:
    Py_XDECREF(a[0]);
    Py_XDECREF(a[1]);
    fes_ref_free(ref);
    return NULL;
}

