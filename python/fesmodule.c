/*
 * fesmodule.c - the Python module `fes`: libfes from Python, with numpy
 * arrays in and out and plain dicts shaped like the CLI's JSON.
 *
 * Every call into libfes goes through this file and only through the
 * public headers (fes/fes.h). The option handling mirrors the commands of
 * cli/ (simulate, identify, validate, tune, control), so the same inputs
 * give the same numbers; see docs/python.md.
 *
 * Long calls (simulate, identify, validate, tune, control) copy their
 * inputs into C structures first, then release the GIL for the numerics:
 * nothing in the released section touches a Python object.
 *
 * SPDX-License-Identifier: MIT
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fes/fes.h"
#include "fes/result_json.h"
#include "fes/nmpc.h"
#include "population.h"

#define MAX_RECORDS 64
#define MAX_REFS 64

static PyObject *fes_exc; /* fes.Error, a ValueError */

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* ====================================================================== */
/* Errors                                                                 */
/* ====================================================================== */

/* Raise fes.Error with the library's message ("source:line: msg"), or
 * MemoryError. Returns NULL. */
static PyObject *raise_fes(int rc, const fes_error *err)
{
    if (rc == FES_ENOMEM)
        return PyErr_NoMemory();
    char buf[1024];
    if (err && err->msg[0])
        fes_error_format(err, buf, sizeof buf);
    else
        snprintf(buf, sizeof buf, "%s", fes_strerror(rc));
    PyObject *exc = PyObject_CallFunction(fes_exc, "s", buf);
    if (exc) {
        PyObject *code = PyLong_FromLong(rc);
        if (code) {
            PyObject_SetAttrString(exc, "code", code);
            Py_DECREF(code);
        }
        PyErr_SetObject(fes_exc, exc);
        Py_DECREF(exc);
    }
    return NULL;
}

/* Raise fes.Error with a message of this module. Returns NULL. */
static PyObject *raise_msg(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static PyObject *raise_msg(const char *fmt, ...)
{
    fes_error e;
    fes_error_clear(&e);
    e.code = FES_EINVAL;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(e.msg, sizeof e.msg, fmt, ap);
    va_end(ap);
    return raise_fes(FES_EINVAL, &e);
}

/* ====================================================================== */
/* Conversions                                                            */
/* ====================================================================== */

static PyObject *num(double v) { return isfinite(v) ? PyFloat_FromDouble(v) : Py_NewRef(Py_None); }

/* A jansson value as Python (for the library's own JSON builders). */
static PyObject *json_to_py(const json_t *j)
{
    switch (json_typeof(j)) {
    case JSON_OBJECT: {
        PyObject *d = PyDict_New();
        const char *k;
        json_t *v;
        if (!d)
            return NULL;
        json_object_foreach((json_t *)j, k, v)
        {
            PyObject *pv = json_to_py(v);
            if (!pv || PyDict_SetItemString(d, k, pv) < 0) {
                Py_XDECREF(pv);
                Py_DECREF(d);
                return NULL;
            }
            Py_DECREF(pv);
        }
        return d;
    }
    case JSON_ARRAY: {
        PyObject *l = PyList_New((Py_ssize_t)json_array_size(j));
        if (!l)
            return NULL;
        for (size_t i = 0; i < json_array_size(j); i++) {
            PyObject *pv = json_to_py(json_array_get(j, i));
            if (!pv) {
                Py_DECREF(l);
                return NULL;
            }
            PyList_SET_ITEM(l, (Py_ssize_t)i, pv);
        }
        return l;
    }
    case JSON_STRING: return PyUnicode_FromStringAndSize(json_string_value(j), (Py_ssize_t)json_string_length(j));
    case JSON_INTEGER: return PyLong_FromLongLong(json_integer_value(j));
    case JSON_REAL: return PyFloat_FromDouble(json_real_value(j));
    case JSON_TRUE: Py_RETURN_TRUE;
    case JSON_FALSE: Py_RETURN_FALSE;
    default: Py_RETURN_NONE;
    }
}

/* The base parameters {A, tau1, ...} as fes_params_to_json writes them;
 * with `nest`, the fatigue and recruitment blocks inside. */
static PyObject *params_py(const fes_params *p, int nest)
{
    json_t *o = fes_params_to_json(p);
    if (!o)
        return PyErr_NoMemory();
    if (nest)
        fes_params_extensions_to_json(p, o);
    PyObject *r = json_to_py(o);
    json_decref(o);
    return r;
}

/* Add p's fatigue and recruitment blocks (if any) to dict d. */
static int extensions_py(const fes_params *p, PyObject *d)
{
    json_t *o = json_object();
    if (!o) {
        PyErr_NoMemory();
        return -1;
    }
    fes_params_extensions_to_json(p, o);
    PyObject *e = json_to_py(o);
    json_decref(o);
    if (!e)
        return -1;
    int rc = PyDict_Update(d, e);
    Py_DECREF(e);
    return rc;
}

/* {"params": {...}, [fatigue], [recruitment]}: a model that reads back. */
static PyObject *model_py(const fes_params *p)
{
    PyObject *d = PyDict_New(), *q = d ? params_py(p, 0) : NULL;
    if (!q || PyDict_SetItemString(d, "params", q) < 0 || extensions_py(p, d) < 0) {
        Py_XDECREF(q);
        Py_XDECREF(d);
        return NULL;
    }
    Py_DECREF(q);
    return d;
}

/* Set d[key] = v, stealing v. Returns -1 (with v released) on failure. */
static int put(PyObject *d, const char *key, PyObject *v)
{
    if (!v)
        return -1;
    int rc = PyDict_SetItemString(d, key, v);
    Py_DECREF(v);
    return rc;
}

/* A 1-D C-contiguous float64 view or copy of o (new reference). */
static PyArrayObject *as_vec(PyObject *o, const char *what)
{
    PyArrayObject *a = (PyArrayObject *)PyArray_FROMANY(o, NPY_DOUBLE, 0, 0,
                                                        NPY_ARRAY_IN_ARRAY | NPY_ARRAY_FORCECAST);
    if (!a) {
        PyObject *t, *v, *tb;
        PyErr_Fetch(&t, &v, &tb);
        Py_XDECREF(t);
        Py_XDECREF(v);
        Py_XDECREF(tb);
        PyErr_Format(PyExc_TypeError, "%s: expected an array of numbers", what);
        return NULL;
    }
    if (PyArray_NDIM(a) != 1) {
        PyErr_Format(PyExc_ValueError, "%s: expected a 1-D array, got %d dimensions", what,
                     PyArray_NDIM(a));
        Py_DECREF(a);
        return NULL;
    }
    return a;
}

static PyObject *new_vec(size_t n, double **data)
{
    npy_intp dims[1] = {(npy_intp)n};
    PyObject *a = PyArray_SimpleNew(1, dims, NPY_DOUBLE);
    if (a)
        *data = (double *)PyArray_DATA((PyArrayObject *)a);
    return a;
}

static const char *str_of(PyObject *o)
{
    return PyUnicode_Check(o) ? PyUnicode_AsUTF8(o) : NULL;
}

/* ---- models ---- */

/* A model: a preset name, a JSON file's path, or a dict shaped like the
 * model JSON ({"params": {...}}, what identify returns). *offset_n gets a
 * result's top-level offset_n (0 if none; may be NULL). */
static int model_from(PyObject *m, fes_params *p, double *offset_n)
{
    fes_error err;
    fes_error_clear(&err);
    if (offset_n)
        *offset_n = 0.0;
    if (PyUnicode_Check(m)) {
        const char *s = PyUnicode_AsUTF8(m);
        if (!s)
            return -1;
        int rc = fes_model_load(s, p, &err);
        if (rc < 0 && strncmp(err.source, "--", 2) == 0)
            snprintf(err.source, sizeof err.source, "model"); /* the library's CLI wording */
        if (rc < 0) {
            raise_fes(rc, &err);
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
    if (offset_n && off && PyNumber_Check(off)) {
        *offset_n = PyFloat_AsDouble(off);
        if (PyErr_Occurred())
            return -1;
    }
    return 0;
}

/* ---- trains and references ---- */

/* A SPEC or REF text parsed into obj by fn; 0, or -1 with fes.Error set. */
typedef int (*text_fn)(void *obj, const char *text, const char *what, fes_error *err);

static int parse_text(PyObject *o, const char *what, void *obj, text_fn fn)
{
    const char *s = PyUnicode_AsUTF8(o);
    if (!s)
        return -1;
    fes_error err;
    fes_error_clear(&err);
    int rc = fn(obj, s, what, &err);
    if (rc < 0) {
        raise_fes(rc, &err);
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
        const char *ks = str_of(k);
        int ok = 0;
        for (int i = 0; ks && i < nkeys; i++)
            ok |= strcmp(ks, keys[i]) == 0;
        if (!ok) {
            PyErr_Clear();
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
 * current_ma, width_us (widths are accepted and ignored: no model of this
 * library has a width block), and end_ms. A new train, or NULL with an
 * exception set. */
static fes_train *train_from(PyObject *o, const char *what)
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
            char msg[sizeof err.msg];
            memcpy(msg, err.msg, sizeof msg);
            snprintf(err.msg, sizeof err.msg, "pulse %zd: %.480s", (Py_ssize_t)i, msg);
            snprintf(err.source, sizeof err.source, "%s", what);
            raise_fes(rc, &err);
            goto fail;
        }
    }
    PyObject *oe = PyDict_GetItemString(o, "end_ms");
    if (oe && oe != Py_None) {
        double e = PyFloat_AsDouble(oe);
        if (PyErr_Occurred())
            goto fail;
        int rc = fes_train_set_end(tr, e, &err);
        if (rc < 0) {
            snprintf(err.source, sizeof err.source, "%s", what);
            raise_fes(rc, &err);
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
static PyObject *train_label(PyObject *o)
{
    return PyUnicode_Check(o) ? Py_NewRef(o) : Py_NewRef(Py_None);
}

/* A reference: a REF string or a dict of arrays t_ms, ref_n (knots). */
static fes_ref *ref_from(PyObject *o, const char *what)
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
            snprintf(err.source, sizeof err.source, "%s", what);
            raise_fes(rc, &err);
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

/* ---- small option helpers ---- */

/* o (may be NULL or None: keep *out) as a finite double >= lo (or > lo). */
static int opt_double(PyObject *o, const char *name, double lo, int inclusive, double *out)
{
    if (!o || o == Py_None)
        return 0;
    double v = PyFloat_AsDouble(o);
    if (v == -1.0 && PyErr_Occurred()) {
        PyErr_Clear();
        PyErr_Format(PyExc_TypeError, "%s: expected a number, not %.100s", name,
                     Py_TYPE(o)->tp_name);
        return -1;
    }
    if (!isfinite(v) || (inclusive ? v < lo : v <= lo)) {
        raise_msg("%s: %.17g must be finite and %s %g", name, v, inclusive ? ">=" : ">", lo);
        return -1;
    }
    *out = v;
    return 0;
}

static int opt_size(PyObject *o, const char *name, size_t lo, size_t hi, size_t *out)
{
    if (!o || o == Py_None)
        return 0;
    if (!PyLong_Check(o)) {
        PyErr_Format(PyExc_TypeError, "%s: expected an int, not %.100s", name,
                     Py_TYPE(o)->tp_name);
        return -1;
    }
    long long v = PyLong_AsLongLong(o);
    if (PyErr_Occurred() || v < (long long)lo || (unsigned long long)v > hi) {
        PyErr_Clear();
        raise_msg("%s: %lld must be in %zu..%zu", name, v, lo, hi);
        return -1;
    }
    *out = (size_t)v;
    return 0;
}

static int opt_u64(PyObject *o, const char *name, unsigned long long *out)
{
    if (!o || o == Py_None)
        return 0;
    if (!PyLong_Check(o)) {
        PyErr_Format(PyExc_TypeError, "%s: expected an int, not %.100s", name,
                     Py_TYPE(o)->tp_name);
        return -1;
    }
    unsigned long long v = PyLong_AsUnsignedLongLong(o);
    if (PyErr_Occurred()) {
        PyErr_Clear();
        raise_msg("%s: must be an integer in 0..%llu", name, (unsigned long long)-1);
        return -1;
    }
    *out = v;
    return 0;
}

/* o (NULL/None: keep *out) as the index of one of names[0..n-1]. */
static int opt_pick(PyObject *o, const char *name, const char *const *names, int n, int *out)
{
    if (!o || o == Py_None)
        return 0;
    const char *s = str_of(o);
    for (int i = 0; s && i < n; i++)
        if (strcmp(s, names[i]) == 0) {
            *out = i;
            return 0;
        }
    PyErr_Clear();
    if (n == 3)
        raise_msg("%s: %s is not one of %s, %s, %s", name, s ? s : "?", names[0], names[1],
                  names[2]);
    else
        raise_msg("%s: %s is not one of %s, %s", name, s ? s : "?", names[0], names[1]);
    return -1;
}

/* Remove and return (new reference) kw[key], or NULL if absent. */
static PyObject *take(PyObject *kw, const char *key)
{
    if (!kw)
        return NULL;
    PyObject *v = PyDict_GetItemString(kw, key);
    if (!v)
        return NULL;
    Py_INCREF(v);
    PyDict_DelItemString(kw, key);
    return v;
}

/* str o split at sep (at most max splits; -1: all), as a new list. */
static PyObject *split(PyObject *o, const char *sep, Py_ssize_t max)
{
    PyObject *d = PyUnicode_FromString(sep);
    PyObject *l = d ? PyUnicode_Split(o, d, max) : NULL;
    Py_XDECREF(d);
    return l;
}

/* "A=1,B=2" or {A: 1, B: 2} as a list of (name, value-object) pairs. */
static PyObject *pairs_from(PyObject *o, const char *name, const char *sep)
{
    if (PyDict_Check(o))
        return PyDict_Items(o);
    if (!PyUnicode_Check(o)) {
        PyErr_Format(PyExc_TypeError, "%s: expected a dict or a 'NAME%sVALUE,...' string", name,
                     sep);
        return NULL;
    }
    PyObject *items = split(o, ",", -1);
    if (!items)
        return NULL;
    PyObject *out = PyList_New(0), *eq = PyUnicode_FromString(sep);
    for (Py_ssize_t i = 0; out && eq && i < PyList_GET_SIZE(items); i++) {
        PyObject *it = PyList_GET_ITEM(items, i);
        PyObject *kv = PyUnicode_Split(it, eq, 1);
        if (!kv || PyList_GET_SIZE(kv) != 2 || PyUnicode_GetLength(PyList_GET_ITEM(kv, 0)) == 0) {
            Py_XDECREF(kv);
            Py_CLEAR(out);
            raise_msg("%s: '%s' is not NAME%sVALUE", name, PyUnicode_AsUTF8(it), sep);
            break;
        }
        PyObject *t = PyList_AsTuple(kv);
        Py_DECREF(kv);
        if (!t || PyList_Append(out, t) < 0)
            Py_CLEAR(out);
        Py_XDECREF(t);
    }
    Py_XDECREF(eq);
    Py_DECREF(items);
    return out;
}

/* A number given as a number or as text (from a "NAME=V" string). */
static int number_of(PyObject *v, const char *name, const char *what, double *out)
{
    PyObject *f = PyUnicode_Check(v) ? PyFloat_FromString(v) : PyNumber_Float(v);
    if (!f) {
        PyErr_Clear();
        PyObject *r = PyObject_Repr(v);
        raise_msg("%s: %s: %s is not a number", name, what, r ? PyUnicode_AsUTF8(r) : "?");
        Py_XDECREF(r);
        return -1;
    }
    *out = PyFloat_AS_DOUBLE(f);
    Py_DECREF(f);
    return 0;
}

/* ====================================================================== */
/* simulate                                                               */
/* ====================================================================== */

PyDoc_STRVAR(simulate_doc,
"simulate(model, train, sample_ms=1, until_ms=None, *, dt=0, noise=0, seed=1) -> dict\n"
"\n"
"The force of a muscle model driven by a pulse train, as `fes simulate`.\n"
"\n"
"model     preset name ('paper', 'ding2003', 'ding2003-fatigue', 'hmed2018'), a\n"
"          model JSON file, or a dict {'params': {A [N/ms], tau1 [ms], tau2 [ms],\n"
"          Km, R0, tau_c [ms]}, ...} (what fes.identify returns)\n"
"train     SPEC string ('cft30:1000,rest:500') or a dict of arrays t_ms [ms] and\n"
"          optionally alpha [-] or current_ma [mA], width_us [us], end_ms [ms]\n"
"sample_ms output interval [ms]; rows at k*sample_ms from 0 to the end\n"
"until_ms  end [ms] instead of the train's end\n"
"dt        largest internal step [ms] (0: the default, error below 1e-4 N)\n"
"noise     sd [N] of white Gaussian noise added to force_n; seed its seed\n"
"\n"
"Returns {'t_ms', 'cn', 'force_n'} float64 arrays (force in N), plus\n"
"'a_n_per_ms', 'tau1_ms', 'km' for a fatigue model. Releases the GIL.\n");

static PyObject *py_simulate(PyObject *self, PyObject *args, PyObject *kw)
{
    (void)self;
    static char *kwlist[] = {"model", "train", "sample_ms", "until_ms", "dt", "noise", "seed",
                             NULL};
    PyObject *om, *ot, *ou = Py_None, *odt = NULL, *on = NULL, *os = NULL;
    double sample = 1.0, until = (double)NAN, dt = 0.0, sigma = 0.0;
    unsigned long long seed = 1;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "OO|dO$OOO", kwlist, &om, &ot, &sample, &ou, &odt,
                                     &on, &os))
        return NULL;
    if (opt_double(ou, "until_ms", 0, 1, &until) < 0 || opt_double(odt, "dt", 0, 1, &dt) < 0 ||
        opt_double(on, "noise", 0, 1, &sigma) < 0 || opt_u64(os, "seed", &seed) < 0)
        return NULL;
    if (!(sample > 0) || !isfinite(sample))
        return raise_msg("sample_ms: %.17g must be finite and > 0 ms", sample);
    if (sigma > FES_NOISE_SIGMA_MAX)
        return raise_msg("noise: %.17g must be <= %g N", sigma, FES_NOISE_SIGMA_MAX);
    fes_params p;
    if (model_from(om, &p, NULL) < 0)
        return NULL;
    fes_train *tr = train_from(ot, "train");
    if (!tr)
        return NULL;
    fes_error err;
    fes_error_clear(&err);
    fes_run run;
    int rc = fes_run_init(&run, &p, tr, dt, sample, until, &err);
    if (rc < 0) {
        fes_train_free(tr);
        return raise_fes(rc, &err);
    }
    fes_noise *noise = NULL;
    if (sigma > 0 && !(noise = fes_noise_alloc(seed, sigma))) {
        fes_train_free(tr);
        return PyErr_NoMemory();
    }
    size_t n = fes_run_count(&run);
    int fat = p.has_fatigue;
    double *t = NULL, *cn = NULL, *f = NULL, *a = NULL, *tau1 = NULL, *km = NULL;
    PyObject *at = new_vec(n, &t), *acn = new_vec(n, &cn), *af = new_vec(n, &f);
    PyObject *aa = fat ? new_vec(n, &a) : NULL, *atau = fat ? new_vec(n, &tau1) : NULL,
             *akm = fat ? new_vec(n, &km) : NULL;
    PyObject *res = NULL;
    if (!at || !acn || !af || (fat && (!aa || !atau || !akm)))
        goto done;
    size_t k = 0;
    Py_BEGIN_ALLOW_THREADS
    fes_sample row;
    while ((rc = fes_run_next(&run, &row)) == FES_CONTINUE && k < n) {
        t[k] = row.t_ms;
        cn[k] = row.cn;
        f[k] = row.force_n + (noise ? fes_noise_draw(noise) : 0.0);
        if (fat) {
            a[k] = row.A;
            tau1[k] = row.tau1_ms;
            km[k] = row.Km;
        }
        k++;
    }
    Py_END_ALLOW_THREADS
    if (rc < 0) {
        raise_msg("the simulation became non-finite at %.9g ms: the parameters are too "
                  "extreme (the force or the calcium overflows)",
                  (double)run.k * sample);
        goto done;
    }
    res = Py_BuildValue("{s:O,s:O,s:O}", "t_ms", at, "cn", acn, "force_n", af);
    if (res && fat &&
        (PyDict_SetItemString(res, "a_n_per_ms", aa) < 0 ||
         PyDict_SetItemString(res, "tau1_ms", atau) < 0 || PyDict_SetItemString(res, "km", akm) < 0))
        Py_CLEAR(res);
done:
    Py_XDECREF(at);
    Py_XDECREF(acn);
    Py_XDECREF(af);
    Py_XDECREF(aa);
    Py_XDECREF(atau);
    Py_XDECREF(akm);
    fes_noise_free(noise);
    fes_train_free(tr);
    return res;
}

/* ====================================================================== */
/* Recordings (identify, validate)                                        */
/* ====================================================================== */

enum { BASE_NONE = 0, BASE_PRE, BASE_VALUE, BASE_FIT };

typedef struct records {
    size_t n;
    PyArrayObject *t[MAX_RECORDS], *f[MAX_RECORDS];
    double *force[MAX_RECORDS]; /* owned copy with the baseline subtracted */
    fes_train *train[MAX_RECORDS];
    PyObject *label[MAX_RECORDS]; /* the SPEC, or None */
    char name[MAX_RECORDS][64];
    double baseline_n[MAX_RECORDS];
} records;

static void records_release(records *r)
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
static int baseline_from(PyObject *o, int allow_fit, int *kind, double *value)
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
static int records_from(PyObject *data, int base_kind, double base_value, records *r)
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

/* ====================================================================== */
/* identify                                                               */
/* ====================================================================== */

/* fix: {name: value} or "NAME=V,..." into base and fixed[]. */
static int fix_from(PyObject *o, fes_params *base, int *fixed, double *offset)
{
    if (!o || o == Py_None)
        return 0;
    PyObject *pairs = pairs_from(o, "fix", "=");
    if (!pairs)
        return -1;
    int rc = 0;
    for (Py_ssize_t k = 0; rc == 0 && k < PyList_GET_SIZE(pairs); k++) {
        PyObject *kv = PyList_GET_ITEM(pairs, k);
        const char *nm = str_of(PyTuple_GET_ITEM(kv, 0));
        int i = nm ? fes_iparam_index(nm) : -1;
        double v;
        if (i < 0) {
            PyErr_Clear();
            raise_msg("fix: unknown parameter %s", nm ? nm : "?");
            rc = -1;
        } else if (fixed[i]) {
            raise_msg("fix: '%s' given twice", nm);
            rc = -1;
        } else if (number_of(PyTuple_GET_ITEM(kv, 1), "fix", nm, &v) < 0) {
            rc = -1;
        } else {
            fixed[i] = 1;
            fes_iparam_set(base, i, v, offset);
        }
    }
    Py_DECREF(pairs);
    return rc;
}

/* free: 4, 5, 6 (or "4"...), "A,tau1,..." or a list of names. */
static int free_from(PyObject *o, const int *fixed, int *which, size_t *n)
{
    static const int order[] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM, FES_IP_R0,
                                FES_IP_TAU_C};
    *n = 0;
    long k = 4;
    PyObject *names = NULL;
    if (o && o != Py_None) {
        if (PyLong_Check(o)) {
            k = PyLong_AsLong(o);
        } else if (PyUnicode_Check(o)) {
            const char *s = PyUnicode_AsUTF8(o);
            if (s && (strcmp(s, "4") == 0 || strcmp(s, "5") == 0 || strcmp(s, "6") == 0)) {
                k = s[0] - '0';
            } else {
                names = split(o, ",", -1);
                if (!names)
                    return -1;
            }
        } else {
            names = PySequence_List(o);
            if (!names) {
                PyErr_Clear();
                PyErr_SetString(PyExc_TypeError, "free: expected 4, 5, 6 or parameter names");
                return -1;
            }
        }
    }
    if (!names) {
        if (k < 4 || k > 6) {
            raise_msg("free: %ld is not 4, 5, 6 or parameter names", k);
            return -1;
        }
        for (long j = 0; j < k; j++)
            if (!fixed[order[j]])
                which[(*n)++] = order[j];
        return 0;
    }
    int rc = 0;
    for (Py_ssize_t j = 0; rc == 0 && j < PyList_GET_SIZE(names); j++) {
        const char *tok = str_of(PyList_GET_ITEM(names, j));
        int i = tok ? fes_iparam_index(tok) : -1;
        if (i < 0) {
            PyErr_Clear();
            raise_msg("free: unknown parameter '%s' (4, 5, 6 or names such as A,tau1)",
                      tok ? tok : "?");
            rc = -1;
        } else if (fixed[i]) {
            raise_msg("free: '%s' is also held by fix", tok);
            rc = -1;
        } else if (*n == FES_IP_COUNT) {
            raise_msg("free: too many parameters");
            rc = -1;
        } else {
            which[(*n)++] = i;
        }
    }
    Py_DECREF(names);
    return rc;
}

/* bounds: {name: (lo, hi)} or "NAME=LO:HI,...". */
static int bounds_from(PyObject *o, fes_ident *id)
{
    if (!o || o == Py_None)
        return 0;
    PyObject *pairs = pairs_from(o, "bounds", "=");
    if (!pairs)
        return -1;
    int rc = 0;
    fes_error err;
    fes_error_clear(&err);
    for (Py_ssize_t k = 0; rc == 0 && k < PyList_GET_SIZE(pairs); k++) {
        PyObject *kv = PyList_GET_ITEM(pairs, k), *v = PyTuple_GET_ITEM(kv, 1);
        const char *nm = str_of(PyTuple_GET_ITEM(kv, 0));
        int i = nm ? fes_iparam_index(nm) : -1;
        double lo, hi;
        PyObject *lh = NULL;
        if (i < 0) {
            PyErr_Clear();
            raise_msg("bounds: unknown parameter %s", nm ? nm : "?");
            rc = -1;
            break;
        }
        if (PyUnicode_Check(v)) {
            lh = split(v, ":", 1);
        } else {
            lh = PySequence_List(v);
        }
        if (!lh || PyList_GET_SIZE(lh) != 2) {
            PyErr_Clear();
            raise_msg("bounds: %s: expected (LO, HI) or 'LO:HI'", nm);
            rc = -1;
        } else if (number_of(PyList_GET_ITEM(lh, 0), "bounds", nm, &lo) < 0 ||
                   number_of(PyList_GET_ITEM(lh, 1), "bounds", nm, &hi) < 0) {
            rc = -1;
        } else if (fes_ident_set_bounds(id, i, lo, hi, &err) < 0) {
            raise_msg("bounds: %s", err.msg);
            rc = -1;
        }
        Py_XDECREF(lh);
    }
    Py_DECREF(pairs);
    return rc;
}

PyDoc_STRVAR(identify_doc,
"identify(data, *, model=None, free=4, fix=None, bounds=None, pso='constriction',\n"
"         runs=10, swarm=10, iters=100, seed=1, refine='lm', space=None, threads=0,\n"
"         fresh_ms=2000, dt=0, baseline=None) -> dict\n"
"\n"
"Fit the model's parameters to recorded force (Eq. 6), as `fes identify`.\n"
"\n"
"data      list of (t_ms [ms], force_n [N], train[, name]) recordings fitted jointly;\n"
"          train as in simulate, on the recording's clock\n"
"model     structure and held values (default the 'paper' preset, tau_c 20 ms)\n"
"free      4 (A, tau1, tau2, Km; R0 = Km + 1.04), 5 (and R0), 6 (and tau_c) or\n"
"          names ('A,tau1,...' or a list)\n"
"fix       {name: value} or 'NAME=V,...': held parameters\n"
"bounds    {name: (lo, hi)} or 'NAME=LO:HI,...': search bounds (parameter units)\n"
"pso       'constriction', 'paper' or 'ldiw'; refine 'lm' or 'none';\n"
"          space 'log' or 'linear' (default log, linear with pso='paper')\n"
"runs, swarm, iters, seed   independent runs, particles, iterations, first seed\n"
"threads   threads for the runs (0: all cores; the result does not depend on it)\n"
"fresh_ms  [ms] first window of a staged fatigue fit (0: one stage)\n"
"dt        [ms] largest simulation step (0: default)\n"
"baseline  None/'none', 'pre' (mean before the first pulse), 'fit' or N newtons\n"
"\n"
"Returns the dict of `fes identify --json`: params, G [N^2], rmse [N], se, flags,\n"
"runs, mean, sd, ... (it reads back as a model). Releases the GIL.\n");

static PyObject *py_identify(PyObject *self, PyObject *args, PyObject *kw)
{
    (void)self;
    static char *kwlist[] = {"data", "model", "free", "fix", "bounds", "pso", "runs", "swarm",
                             "iters", "seed", "refine", "space", "threads", "fresh_ms", "dt",
                             "baseline", NULL};
    PyObject *odata, *om = Py_None, *ofree = NULL, *ofix = NULL, *obounds = NULL, *opso = NULL,
             *oruns = NULL, *oswarm = NULL, *oiters = NULL, *oseed = NULL, *orefine = NULL,
             *ospace = NULL, *othreads = NULL, *ofresh = NULL, *odt = NULL, *obase = NULL;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "O|$OOOOOOOOOOOOOOO", kwlist, &odata, &om, &ofree,
                                     &ofix, &obounds, &opso, &oruns, &oswarm, &oiters, &oseed,
                                     &orefine, &ospace, &othreads, &ofresh, &odt, &obase))
        return NULL;
    fes_fit_options fo;
    fes_fit_options_init(&fo);
    double dt = 0.0;
    unsigned long long seed = fo.seed;
    if (opt_size(oruns, "runs", 1, 100000, &fo.runs) < 0 ||
        opt_size(oswarm, "swarm", 1, 100000, &fo.swarm) < 0 ||
        opt_size(oiters, "iters", 1, 10000000, &fo.iters) < 0 || opt_u64(oseed, "seed", &seed) < 0 ||
        opt_size(othreads, "threads", 0, 1024, &fo.n_threads) < 0 ||
        opt_double(ofresh, "fresh_ms", 0, 1, &fo.fresh_ms) < 0 || opt_double(odt, "dt", 0, 1, &dt) < 0)
        return NULL;
    fo.seed = (unsigned long)seed;
    if (opso && opso != Py_None) {
        const char *s = str_of(opso);
        fes_pso_variant v;
        if (!s || fes_pso_variant_parse(s, &v) < 0) {
            PyErr_Clear();
            return raise_msg("pso: unknown variant '%s' (constriction, paper, ldiw)", s ? s : "?");
        }
        fo.variant = v;
        if (v == FES_PSO_PAPER)
            fo.space = FES_FIT_SPACE_LINEAR;
    }
    static const char *const spaces[] = {"linear", "log"}, *const refines[] = {"none", "lm"};
    int space = (int)fo.space, refine = fo.refine_lm;
    if (opt_pick(ospace, "space", spaces, 2, &space) < 0 ||
        opt_pick(orefine, "refine", refines, 2, &refine) < 0)
        return NULL;
    fo.space = (fes_fit_space)space;
    fo.refine_lm = refine;
    int base_kind;
    double base_value;
    if (baseline_from(obase, 1, &base_kind, &base_value) < 0)
        return NULL;

    fes_params base;
    if (om != Py_None) {
        if (model_from(om, &base, NULL) < 0)
            return NULL;
    } else {
        fes_params_preset("paper", &base);
    }
    int fixed[FES_IP_COUNT] = {0};
    double fixed_offset = 0.0;
    if (fix_from(ofix, &base, fixed, &fixed_offset) < 0)
        return NULL;
    for (int i = FES_IP_ALPHA_A; i <= FES_IP_CR; i++)
        if (fixed[i] && !(i <= FES_IP_TAU_FAT ? base.has_fatigue : base.has_recruitment))
            return raise_msg("fix %s: the model has no %s block (give a model with one)",
                             fes_iparam_names[i], i <= FES_IP_TAU_FAT ? "fatigue" : "recruitment");
    if (fixed[FES_IP_OFFSET])
        return raise_msg("fix offset: use baseline=N to subtract a known offset");
    int which[FES_IP_COUNT];
    size_t nfree;
    if (free_from(ofree, fixed, which, &nfree) < 0)
        return NULL;
    if (base_kind == BASE_FIT) {
        int have = 0;
        for (size_t k = 0; k < nfree; k++)
            have |= which[k] == FES_IP_OFFSET;
        if (!have)
            which[nfree++] = FES_IP_OFFSET;
    }
    if (nfree == 0)
        return raise_msg("no free parameter left (every one is held by fix)");
    records rec;
    if (records_from(odata, base_kind, base_value, &rec) < 0)
        return NULL;

    PyObject *root = NULL;
    fes_fit_result res;
    memset(&res, 0, sizeof res);
    fes_error err;
    fes_error_clear(&err);
    fes_ident *id = fes_ident_alloc();
    if (!id) {
        PyErr_NoMemory();
        goto done;
    }
    fes_ident_set_r0_tie(id, !fixed[FES_IP_R0]);
    if (fes_ident_set_model(id, &base, &err) < 0 || fes_ident_set_free(id, which, nfree, &err) < 0 ||
        fes_ident_set_dt(id, dt, &err) < 0) {
        raise_fes(FES_EINVAL, &err);
        goto done;
    }
    if (bounds_from(obounds, id) < 0)
        goto done;
    for (size_t i = 0; i < rec.n; i++) {
        int rc = fes_ident_add_record(id, rec.name[i], rec.train[i], PyArray_DATA(rec.t[i]),
                                      rec.force[i], (size_t)PyArray_DIM(rec.t[i], 0), &err);
        if (rc < 0) {
            raise_fes(rc, &err);
            goto done;
        }
    }
    int frc;
    double seconds;
    Py_BEGIN_ALLOW_THREADS
    double t0 = now_s();
    frc = fes_fit(id, &fo, &res, &err);
    seconds = now_s() - t0;
    Py_END_ALLOW_THREADS
    if (frc < 0) {
        raise_fes(frc, &err);
        goto done;
    }
    if (!(root = PyDict_New()))
        goto done;
    PyObject *data = PyList_New(0);
    for (size_t i = 0; data && i < rec.n; i++) {
        PyObject *e = Py_BuildValue("{s:s,s:O,s:n,s:N}", "file", rec.name[i], "train",
                                    rec.label[i], "n", (Py_ssize_t)PyArray_DIM(rec.t[i], 0),
                                    "baseline_n", num(rec.baseline_n[i]));
        if (!e || PyList_Append(data, e) < 0)
            Py_CLEAR(data);
        Py_XDECREF(e);
    }
    if (put(root, "data", data) < 0)
        goto fail;
    /* the rest is fes identify --json's, from the one place that writes it */
    json_t *jres = json_object();
    int jrc = fes_fit_result_json(id, &fo, &res, seconds, jres);
    if (jrc == FES_OK && fo.refine_lm)
        jrc = fes_identifiability_json(id, &res, jres);
    PyObject *pres = jrc == FES_OK ? json_to_py(jres) : NULL;
    json_decref(jres);
    if (!pres) {
        if (!PyErr_Occurred())
            PyErr_NoMemory();
        goto fail;
    }
    int bad = PyDict_Update(root, pres) < 0;
    Py_DECREF(pres);
    if (!bad)
        goto done;
fail:
    Py_CLEAR(root);
done:
    fes_fit_result_release(&res);
    fes_ident_free(id);
    records_release(&rec);
    return root;
}

/* ====================================================================== */
/* validate                                                               */
/* ====================================================================== */

PyDoc_STRVAR(validate_doc,
"validate(model, data, *, baseline=None) -> dict\n"
"\n"
"Score a model on recordings, as `fes validate --json`.\n"
"\n"
"model     as in simulate (an identify result's offset_n is added to the model)\n"
"data      list of (t_ms [ms], force_n [N], train[, name])\n"
"baseline  None/'none', 'pre' or N newtons subtracted from the data\n"
"\n"
"Returns {'params', 'recordings': [{mse [N^2], rmse [N], r2, peak_data_n,\n"
"peak_model_n, peak_err_n [N], peak_err_pct [%], ...}], 'mse_all' [N^2]}.\n"
"Releases the GIL.\n");

static PyObject *py_validate(PyObject *self, PyObject *args, PyObject *kw)
{
    (void)self;
    static char *kwlist[] = {"model", "data", "baseline", NULL};
    PyObject *om, *odata, *obase = NULL;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "OO|$O", kwlist, &om, &odata, &obase))
        return NULL;
    int base_kind;
    double base_value, offset;
    if (baseline_from(obase, 0, &base_kind, &base_value) < 0)
        return NULL;
    fes_params p;
    if (model_from(om, &p, &offset) < 0)
        return NULL;
    records rec;
    if (records_from(odata, base_kind, base_value, &rec) < 0)
        return NULL;
    size_t nmax = 0;
    for (size_t i = 0; i < rec.n; i++)
        if ((size_t)PyArray_DIM(rec.t[i], 0) > nmax)
            nmax = (size_t)PyArray_DIM(rec.t[i], 0);
    double *pred = malloc(nmax * sizeof *pred);
    PyObject *root = NULL;
    fes_fit_score sc[MAX_RECORDS];
    fes_error err;
    fes_error_clear(&err);
    size_t bad_i = 0;
    int src = FES_OK;
    if (!pred) {
        PyErr_NoMemory();
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS
    for (size_t i = 0; i < rec.n; i++) {
        size_t n = (size_t)PyArray_DIM(rec.t[i], 0);
        src = fes_sim_eval(&p, rec.train[i], 0, PyArray_DATA(rec.t[i]), n, pred, NULL, &err);
        if (src < 0) {
            bad_i = i;
            break;
        }
        for (size_t k = 0; k < n; k++)
            pred[k] += offset;
        fes_fit_score_compute(rec.force[i], pred, n, &sc[i]);
    }
    Py_END_ALLOW_THREADS
    if (src < 0) {
        snprintf(err.source, sizeof err.source, "%s", rec.name[bad_i]);
        raise_fes(src, &err);
        goto done;
    }
    double sse_all = 0;
    size_t n_all = 0;
    PyObject *arr = PyList_New(0);
    for (size_t i = 0; arr && i < rec.n; i++) {
        const fes_fit_score *q = &sc[i];
        sse_all += q->mse * (double)q->n;
        n_all += q->n;
        PyObject *e = Py_BuildValue("{s:s,s:O,s:n,s:N,s:N,s:N,s:N,s:N,s:N,s:N,s:N}", "data",
                                    rec.name[i], "train", rec.label[i], "n", (Py_ssize_t)q->n,
                                    "mse", num(q->mse), "rmse", num(q->rmse), "r2", num(q->r2),
                                    "peak_data_n", num(q->peak_data), "peak_model_n",
                                    num(q->peak_model), "peak_err_n", num(q->peak_err),
                                    "peak_err_pct", num(q->peak_err_pct), "baseline_n",
                                    num(rec.baseline_n[i]));
        if (!e || PyList_Append(arr, e) < 0)
            Py_CLEAR(arr);
        Py_XDECREF(e);
    }
    root = PyDict_New();
    if (!root || put(root, "model", PyUnicode_Check(om) ? Py_NewRef(om) : Py_NewRef(Py_None)) < 0 ||
        put(root, "params", params_py(&p, 0)) < 0 || put(root, "recordings", arr) < 0 ||
        put(root, "mse_all", num(sse_all / (double)n_all)) < 0)
        Py_CLEAR(root);
    else
        arr = NULL;
    Py_XDECREF(arr);
done:
    free(pred);
    records_release(&rec);
    return root;
}

/* ====================================================================== */
/* The closed loop's options (control, tune)                              */
/* ====================================================================== */

static const char *const aw_names[] = {"none", "clamp", "backcalc"};
static const char *const der_names[] = {"measurement", "error"};
static const char *const int_names[] = {"sum", "trapezoid"};

/* The keyword arguments of the loop options (the CLI's shared ones). */
#define N_LOOP_KEYS 17
static const char *const loop_keys[N_LOOP_KEYS] = {
    "alpha_max", "alpha_min", "anti_windup", "kb",      "derivative", "integral",
    "i_ident",   "i_max",     "rate_max",    "soft_start", "delay",   "noise",
    "dt",        "actuate",   "current",     "width_min",  "width_max"};
static const char *const actuate_names[2] = {"current", "width"};

/* A copy of kwin without the loop options, which go to *loopkw. */
static PyObject *split_loop_kw(PyObject *kwin, PyObject **loopkw)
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
static int loop_from(PyObject *kw, const fes_params *p, double period_ms, fes_control_options *o)
{
    PyObject *v[N_LOOP_KEYS];
    for (int i = 0; i < N_LOOP_KEYS; i++)
        v[i] = take(kw, loop_keys[i]);
    double alpha_max = (double)NAN, alpha_min = 0, kb = FES_PID_KB_DEFAULT;
    double i_ident = FES_CONTROL_I_IDENT_DEFAULT_MA, i_max = FES_CONTROL_I_MAX_DEFAULT_MA;
    double rate_max = 0, noise = 0, dt = 0;
    int aw = -1, der = -1, integ = -1, rc = -1, act = 0;
    double current = (double)NAN, wmin = FES_CTL_WIDTH_MIN_DEFAULT_US,
           wmax = FES_CTL_WIDTH_MAX_DEFAULT_US;
    size_t soft = 0, delay = 0;
    if (opt_double(v[0], "alpha_max", 0, 0, &alpha_max) < 0 ||
        opt_double(v[1], "alpha_min", 0, 1, &alpha_min) < 0 ||
        opt_pick(v[2], "anti_windup", aw_names, 3, &aw) < 0 || opt_double(v[3], "kb", 0, 0, &kb) < 0 ||
        opt_pick(v[4], "derivative", der_names, 2, &der) < 0 ||
        opt_pick(v[5], "integral", int_names, 2, &integ) < 0 ||
        opt_double(v[6], "i_ident", 0, 0, &i_ident) < 0 || opt_double(v[7], "i_max", 0, 0, &i_max) < 0 ||
        opt_double(v[8], "rate_max", 0, 1, &rate_max) < 0 ||
        opt_size(v[9], "soft_start", 0, FES_TRAIN_MAX_PULSES, &soft) < 0 ||
        opt_size(v[10], "delay", 0, FES_TRAIN_MAX_PULSES, &delay) < 0 ||
        opt_double(v[11], "noise", 0, 1, &noise) < 0 || opt_double(v[12], "dt", 0, 1, &dt) < 0 ||
        opt_pick(v[13], "actuate", actuate_names, 2, &act) < 0 ||
        opt_double(v[14], "current", 0, 0, &current) < 0 ||
        opt_double(v[15], "width_min", 0, 1, &wmin) < 0 ||
        opt_double(v[16], "width_max", 0, 0, &wmax) < 0)
        goto done;
    if (kb > 1) {
        raise_msg("kb: %.17g must be <= 1", kb);
        goto done;
    }
    if (!isfinite(period_ms) || !(period_ms > 0)) {
        raise_msg("period_ms: %.17g must be finite and > 0 ms", period_ms);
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
    if (act) {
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
static PyObject *decision_py(double *v, size_t n)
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
static PyObject *loop_py(const fes_params *p, const fes_control_options *o)
{
    json_t *j = fes_control_settings_json(p, o);
    PyObject *d = j ? json_to_py(j) : PyErr_NoMemory();
    json_decref(j);
    return d;
}

/* gains: (Kp, Ki, Kd), a dict with Kp, Ki, Kd (a tune result), a "KP,KI,KD"
 * string or a gain file's path. */
static int gains_from(PyObject *o, fes_pid_gains *g)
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
        const char *s = PyUnicode_AsUTF8(o);
        if (!s)
            return -1;
        if (!strchr(s, ',')) {
            void *rootv = NULL;
            fes_error err;
            int rc = fes_json_read_file(s, &rootv, &err);
            json_t *root = rootv;
            if (rc < 0) {
                raise_fes(rc, &err);
                return -1;
            }
            for (int i = 0; i < 3; i++) {
                json_t *v = json_is_object(root) ? json_object_get(root, names[i]) : NULL;
                if (!json_is_number(v)) {
                    json_decref(root);
                    raise_msg("%s: '%s' %s: a gain file needs numbers Kp, Ki and Kd", s, names[i],
                              v ? "is not a number" : "is missing");
                    return -1;
                }
                x[i] = json_number_value(v);
            }
            json_decref(root);
        } else {
            PyObject *parts = split(o, ",", -1);
            if (!parts)
                return -1;
            int ok = PyList_GET_SIZE(parts) == 3;
            for (int i = 0; ok && i < 3; i++)
                ok = number_of(PyList_GET_ITEM(parts, i), "gains", names[i], &x[i]) == 0;
            Py_DECREF(parts);
            if (!ok) {
                PyErr_Clear();
                raise_msg("gains: '%s' is not KP,KI,KD (three numbers) nor a gain file", s);
                return -1;
            }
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
            raise_msg("gains: %s = %g must be finite and >= 0", names[i], x[i]);
            return -1;
        }
    g->Kp = x[0];
    g->Ki = x[1];
    g->Kd = x[2];
    return 0;
}

/* ====================================================================== */
/* control                                                                */
/* ====================================================================== */

PyDoc_STRVAR(control_doc,
"control(model, gains, period_ms, ref, *, alpha_max=None, alpha_min=0,\n"
"        anti_windup='clamp', kb=1, derivative='measurement', integral='sum',\n"
"        i_ident=50, i_max=130, rate_max=0, soft_start=0, delay=0, noise=0, dt=0,\n"
"        seed=1, volts_per_ma=None, pulse_width=500, controller='pid', horizon=10,\n"
"        plant=None, w_rate=1, w_effort=0) -> dict\n"
"\n"
"A closed-loop session on a muscle model, as `fes control`: the PID, or with\n"
"controller='nmpc' the predictive controller (docs/nmpc.md).\n"
"\n"
"gains      (Kp, Ki, Kd) [alpha per N, per pulse], a dict with Kp, Ki, Kd (a tune\n"
"           result), 'KP,KI,KD' or a gain file; None with controller='nmpc'\n"
"horizon    the NMPC's horizon [pulses], 1 to 200; w_rate, w_effort its weights [N^2]\n"
"plant      a model simulated instead of `model` (the controller keeps `model`)\n"
"period_ms  pulse period T [ms]: a pulse at every k*T < the reference's end\n"
"ref        REF string ('80@1000,130@1000') or a dict of arrays t_ms [ms], ref_n [N]\n"
"alpha_max  upper limit of alpha (default i_max / i_ident; 1e9: the paper's)\n"
"i_ident, i_max  [mA] the current alpha = 1 stands for, the largest current\n"
"noise      sd [N] of measurement noise, seed its seed; delay in pulses\n"
"volts_per_ma [V/mA] control voltage; pulse_width [us] for the charge figures\n"
"\n"
"Returns the metrics of `fes control --json` at the top level (mse [N^2], rmse\n"
"[N], iae [N ms], alpha_min, alpha_max, steps, fault, Kp, Ki, Kd, settings,\n"
"decision_us {median, p99, max} [us], ...)\n"
"beside the 1 ms trace arrays t_ms, ref_n, force_n [N], alpha, current_ma [mA],\n"
"stim [1/ms] and 'pulses', a dict of per-pulse arrays k, t_ms, force_n (the\n"
"measured force), error_n, alpha, current_ma, voltage_v. Releases the GIL.\n");

static PyObject *py_control(PyObject *self, PyObject *args, PyObject *kwin)
{
    (void)self;
    static char *kwlist[] = {"model", "gains", "period_ms", "ref", "seed", "volts_per_ma",
                             "pulse_width", "controller", "horizon", "plant", "w_rate",
                             "w_effort", NULL};
    PyObject *loopkw, *kw = split_loop_kw(kwin, &loopkw);
    if (!kw)
        return NULL;
    PyObject *res = NULL, *om = NULL, *og = Py_None, *oref = NULL, *os = NULL, *ov = NULL, *ow = NULL;
    PyObject *oplant = NULL;
    const char *controller = "pid";
    Py_ssize_t horizon = FES_NMPC_HORIZON_DEFAULT;
    double w_rate = FES_NMPC_W_RATE_DEFAULT, w_effort = FES_NMPC_W_EFFORT_DEFAULT;
    double period = 0;
    fes_params p;
    fes_control_options o;
    fes_ref *ref = NULL;
    fes_control *ctl = NULL;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "OOdO|$OOOsnOdd", kwlist, &om, &og, &period,
                                     &oref, &os, &ov, &ow, &controller, &horizon, &oplant,
                                     &w_rate, &w_effort))
        goto done;
    int nmpc = !strcmp(controller, "nmpc");
    if (!nmpc && strcmp(controller, "pid")) {
        raise_msg("controller: '%s' is not pid or nmpc", controller);
        goto done;
    }
    if (horizon < 1 || horizon > FES_NMPC_HORIZON_MAX) {
        raise_msg("horizon: %zd is not in 1 .. %d", horizon, (int)FES_NMPC_HORIZON_MAX);
        goto done;
    }
    if (og == Py_None && !nmpc) {
        raise_msg("gains: needed by the PID (only the NMPC runs without gains)");
        goto done;
    }
    unsigned long long seed = 1;
    double volts = (double)NAN, width = 500.0;
    if (opt_u64(os, "seed", &seed) < 0 || opt_double(ov, "volts_per_ma", 0, 0, &volts) < 0 ||
        opt_double(ow, "pulse_width", 0, 0, &width) < 0)
        goto done;
    if (model_from(om, &p, NULL) < 0 || loop_from(loopkw, &p, period, &o) < 0 ||
        (og != Py_None && gains_from(og, &o.gains) < 0))
        goto done;
    if (oplant && oplant != Py_None) {
        if (model_from(oplant, &o.plant, NULL) < 0)
            goto done;
        o.has_plant = 1;
    }
    o.controller = nmpc ? FES_CONTROL_LAW_NMPC : FES_CONTROL_LAW_PID;
    o.horizon = (size_t)horizon;
    o.w_rate = w_rate;
    o.w_effort = w_effort;
    o.noise_seed = seed;
    o.volts_per_ma = volts;
    o.pulse_width_us = width;
    if (!(ref = ref_from(oref, "ref")))
        goto done;
    fes_error err;
    fes_error_clear(&err);
    if (!(ctl = fes_control_alloc())) {
        PyErr_NoMemory();
        goto done;
    }
    int rc = fes_control_set(ctl, &p, ref, &o, &err);
    if (rc < 0) {
        raise_fes(rc, &err);
        goto done;
    }
    size_t ns = fes_control_n_samples(ctl), np = fes_control_n_pulses(ctl);
    double *st, *sr, *sf, *sa, *sc, *ss, *pk, *pt, *pf, *pe, *pa, *pc, *pv, *pw;
    PyObject *arr[14] = {new_vec(ns, &st), new_vec(ns, &sr), new_vec(ns, &sf), new_vec(ns, &sa),
                         new_vec(ns, &sc), new_vec(ns, &ss), new_vec(np, &pk), new_vec(np, &pt),
                         new_vec(np, &pf), new_vec(np, &pe), new_vec(np, &pa), new_vec(np, &pc),
                         new_vec(np, &pv), new_vec(np, &pw)};
    int ok = 1;
    for (int i = 0; i < 14; i++)
        ok &= arr[i] != NULL;
    double *dec = PyMem_RawMalloc((np ? np : 1) * sizeof *dec); /* [us] per decision */
    if (!dec && ok) {
        PyErr_NoMemory();
        ok = 0;
    }
    double t_bad = 0;
    if (ok) {
        size_t js = 0, jp = 0;
        Py_BEGIN_ALLOW_THREADS
        fes_control_event ev;
        while ((rc = fes_control_next(ctl, &ev)) == FES_CONTINUE) {
            if (ev.kind == FES_CONTROL_EVENT_SAMPLE && js < ns) {
                const fes_control_sample *s = &ev.sample;
                t_bad = s->t_ms;
                st[js] = s->t_ms;
                sr[js] = s->ref_n;
                sf[js] = s->force_n;
                sa[js] = s->alpha;
                sc[js] = s->current_ma;
                ss[js] = s->stim;
                js++;
            } else if (ev.kind == FES_CONTROL_EVENT_PULSE && jp < np) {
                const fes_control_pulse *q = &ev.pulse;
                pk[jp] = (double)q->k;
                pt[jp] = q->t_ms;
                pf[jp] = q->measured_n;
                pe[jp] = q->error_n;
                pa[jp] = q->alpha;
                pc[jp] = q->current_ma;
                pv[jp] = q->voltage_v;
                pw[jp] = q->width_us;
                dec[jp] = q->decision_us;
                jp++;
            }
        }
        Py_END_ALLOW_THREADS
    }
    if (ok && rc < 0)
        raise_msg("the simulation became non-finite after %.9g ms: the parameters are too "
                  "extreme (the force or the calcium overflows)",
                  t_bad);
    if (ok && rc >= 0) {
        /* fes control --json's metrics, from the one place that writes them */
        json_t *jm = fes_control_metrics_json(ctl, &o);
        res = jm ? json_to_py(jm) : PyErr_NoMemory();
        json_decref(jm);
        PyObject *settings = res ? loop_py(&p, &o) : NULL;
        if (settings && (put(settings, "ref", train_label(oref)) < 0 ||
                         put(settings, "volts_per_ma", num(volts)) < 0 ||
                         put(settings, "settle_band_pct", num(o.settle_band_pct)) < 0 ||
                         put(settings, "controller", PyUnicode_FromString(controller)) < 0 ||
                         put(settings, "horizon", nmpc ? PyLong_FromSsize_t(horizon)
                                                       : Py_NewRef(Py_None)) < 0 ||
                         put(settings, "w_rate", nmpc ? PyFloat_FromDouble(w_rate)
                                                      : Py_NewRef(Py_None)) < 0 ||
                         put(settings, "w_effort", nmpc ? PyFloat_FromDouble(w_effort)
                                                        : Py_NewRef(Py_None)) < 0 ||
                         (o.has_plant && put(settings, "plant", train_label(oplant)) < 0)))
            Py_CLEAR(settings);
        if (res && put(res, "decision_us", decision_py(dec, np)) < 0)
            Py_CLEAR(res);
        PyObject *pulses = Py_BuildValue("{s:O,s:O,s:O,s:O,s:O,s:O,s:O,s:O}", "k", arr[6], "t_ms",
                                         arr[7], "force_n", arr[8], "error_n", arr[9], "alpha",
                                         arr[10], "current_ma", arr[11], "voltage_v", arr[12],
                                         "width_us", arr[13]);
        static const char *const tn[6] = {"t_ms", "ref_n", "force_n", "alpha", "current_ma",
                                          "stim"};
        int bad = !res || put(res, "settings", settings) < 0 || put(res, "model", model_py(&p)) < 0 ||
                  put(res, "pulses", pulses) < 0;
        for (int i = 0; !bad && i < 6; i++)
            bad = PyDict_SetItemString(res, tn[i], arr[i]) < 0;
        if (bad)
            Py_CLEAR(res);
    }
    for (int i = 0; i < 14; i++)
        Py_XDECREF(arr[i]);
    PyMem_RawFree(dec);
done:
    fes_control_free(ctl);
    fes_ref_free(ref);
    Py_DECREF(loopkw);
    Py_DECREF(kw);
    return res;
}

/* ====================================================================== */
/* tune                                                                   */
/* ====================================================================== */

PyDoc_STRVAR(tune_doc,
"tune(model, period_ms, refs, *, runs=1, swarm=10, iters=100, seed=1, pso='ldiw',\n"
"     bounds=None, effort=0, threads=1, noise_seed=1, refine=None, refine_evals=300,\n"
"     <the loop options of control>)\n"
"     -> dict\n"
"\n"
"Tune the PID gains with PSO on closed-loop scenarios, as `fes tune`.\n"
"\n"
"refs      a REF string or a list of them (or dicts t_ms, ref_n): the mean of\n"
"          their tracking MSEs (Eq. 10, 1 ms grid) is minimised\n"
"bounds    {'Kp': (lo, hi), ...} or 'Kp=LO:HI,...' [alpha per N, per pulse]\n"
"effort    W [N^2]: adds W * mean(alpha^2) to each reference's MSE\n"
"threads   threads evaluating the swarm (0: all cores; same result)\n"
"refine    'nm' (Nelder-Mead polish of the best of the PSO, SIMC and ZN gains;\n"
"          the default) or 'none' (the PSO alone; the default with pso='paper')\n"
"\n"
"Returns the dict of `fes tune --json`: Kp, Ki, Kd, mse [N^2], cost, effort,\n"
"mse_per_ref, on_bound, runs, mean, sd, table1, baseline, refs, bounds, pso,\n"
"settings, model. It reads back as gains in fes.control. Releases the GIL.\n");

static PyObject *py_tune(PyObject *self, PyObject *args, PyObject *kwin)
{
    (void)self;
    static char *kwlist[] = {"model", "period_ms", "refs", "runs", "swarm", "iters", "seed", "pso",
                             "bounds", "effort", "threads", "noise_seed", "refine",
                             "refine_evals", NULL};
    static const char *const gain_names[FES_TUNE_DIM] = {"Kp", "Ki", "Kd"};
    PyObject *loopkw, *kw = split_loop_kw(kwin, &loopkw), *res = NULL;
    if (!kw)
        return NULL;
    PyObject *om, *orefs, *oruns = NULL, *oswarm = NULL, *oiters = NULL, *oseed = NULL,
                          *opso = NULL, *obounds = NULL, *oeffort = NULL, *othreads = NULL,
                          *onseed = NULL, *orefine = NULL, *orevals = NULL, *reflist = NULL;
    double period = 0;
    fes_ref *refs[MAX_REFS] = {0};
    size_t n_refs = 0;
    fes_tune *tune = NULL;
    fes_params p;
    fes_control_options ctl;
    fes_tune_options to;
    fes_tune_options_init(&to);
    size_t threads = 1;
    unsigned long long seed = 1, nseed = 1;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "OdO|$OOOOOOOOOOO", kwlist, &om, &period,
                                                &orefs, &oruns, &oswarm, &oiters, &oseed, &opso,
                                                &obounds, &oeffort, &othreads, &onseed,
                                                &orefine, &orevals))
        goto done;
    if (opt_size(orevals, "refine_evals", 1, 10000000, &to.refine_evals) < 0)
        goto done;
    if (opt_size(oruns, "runs", 1, 100000, &to.runs) < 0 ||
        opt_size(oswarm, "swarm", 1, 100000, &to.swarm) < 0 ||
        opt_size(oiters, "iters", 1, 10000000, &to.pso.max_iter) < 0 ||
        opt_u64(oseed, "seed", &seed) < 0 || opt_double(oeffort, "effort", 0, 1, &to.effort_weight) < 0 ||
        opt_size(othreads, "threads", 0, 1024, &threads) < 0 || opt_u64(onseed, "noise_seed", &nseed) < 0)
        goto done;
    fes_pso_variant v = FES_PSO_LDIW;
    if (opso && opso != Py_None) {
        const char *s = str_of(opso);
        if (!s || fes_pso_variant_parse(s, &v) < 0) {
            PyErr_Clear();
            raise_msg("pso: '%s' is not one of ldiw, paper, constriction", s ? s : "?");
            goto done;
        }
    }
    /* as fes tune: the paper's method is its PSO alone unless refine is given */
    to.refine = v == FES_PSO_PAPER ? FES_TUNE_REFINE_NONE : FES_TUNE_REFINE_NM;
    if (orefine && orefine != Py_None) {
        static const char *const refine_names[] = {"none", "nm"};
        if (opt_pick(orefine, "refine", refine_names, 2, &to.refine) < 0)
            goto done;
    }
    if (obounds && obounds != Py_None) {
        PyObject *pairs = pairs_from(obounds, "bounds", "=");
        if (!pairs)
            goto done;
        int seen[FES_TUNE_DIM] = {0}, bad = 0;
        for (Py_ssize_t k = 0; !bad && k < PyList_GET_SIZE(pairs); k++) {
            PyObject *kvp = PyList_GET_ITEM(pairs, k), *val = PyTuple_GET_ITEM(kvp, 1);
            const char *nm = str_of(PyTuple_GET_ITEM(kvp, 0));
            int d = -1;
            for (int i = 0; nm && i < FES_TUNE_DIM; i++)
                if (strcmp(nm, gain_names[i]) == 0)
                    d = i;
            PyObject *lh = NULL;
            if (PyUnicode_Check(val)) {
                lh = split(val, ":", 1);
            } else {
                lh = PySequence_List(val);
            }
            double lo, hi;
            PyErr_Clear();
            if (d < 0 || !lh || PyList_GET_SIZE(lh) != 2) {
                raise_msg("bounds: '%s' is not Kp=LO:HI, Ki=LO:HI or Kd=LO:HI", nm ? nm : "?");
                bad = 1;
            } else if (number_of(PyList_GET_ITEM(lh, 0), "bounds", nm, &lo) < 0 ||
                       number_of(PyList_GET_ITEM(lh, 1), "bounds", nm, &hi) < 0) {
                bad = 1;
            } else if (seen[d]++) {
                raise_msg("bounds: %s given twice", nm);
                bad = 1;
            } else if (!(lo >= 0 && hi > lo && isfinite(hi))) {
                raise_msg("bounds: %s=%g:%g needs 0 <= LO < HI", nm, lo, hi);
                bad = 1;
            } else {
                to.lb[d] = lo;
                to.ub[d] = hi;
            }
            Py_XDECREF(lh);
        }
        Py_DECREF(pairs);
        if (bad)
            goto done;
    }
    if (model_from(om, &p, NULL) < 0 || loop_from(loopkw, &p, period, &ctl) < 0)
        goto done;
    ctl.noise_seed = nseed;
    {
        size_t iters = to.pso.max_iter;
        fes_pso_options_init_variant(&to.pso, v);
        to.pso.max_iter = iters;
        to.pso.seed = (unsigned long)seed;
        to.pso.n_threads = threads;
    }
    if (PyUnicode_Check(orefs) || PyDict_Check(orefs))
        reflist = Py_BuildValue("[O]", orefs);
    else
        reflist = PySequence_List(orefs);
    if (!reflist)
        goto done;
    if (PyList_GET_SIZE(reflist) == 0 || PyList_GET_SIZE(reflist) > MAX_REFS) {
        raise_msg("refs: give 1 to %d references", MAX_REFS);
        goto done;
    }
    for (Py_ssize_t r = 0; r < PyList_GET_SIZE(reflist); r++) {
        char what[32];
        snprintf(what, sizeof what, "refs[%zd]", r);
        if (!(refs[r] = ref_from(PyList_GET_ITEM(reflist, r), what)))
            goto done;
        n_refs++;
    }
    fes_error err;
    fes_error_clear(&err);
    if (!(tune = fes_tune_alloc())) {
        PyErr_NoMemory();
        goto done;
    }
    int rc = fes_tune_set(tune, &p, (const fes_ref *const *)refs, n_refs, &ctl, &to, &err);
    if (rc < 0) {
        raise_fes(rc, &err);
        goto done;
    }
    /* the references' SPEC strings (None for arrays), for the result */
    const char *names[MAX_REFS];
    for (size_t r = 0; r < n_refs; r++) {
        PyObject *o = PyList_GET_ITEM(reflist, (Py_ssize_t)r);
        names[r] = PyUnicode_Check(o) ? PyUnicode_AsUTF8(o) : NULL;
        if (PyUnicode_Check(o) && !names[r])
            goto done;
    }
    fes_tune_result tr;
    json_t *jres;
    Py_BEGIN_ALLOW_THREADS
    double t0 = now_s();
    fes_tune_run(tune, &tr);
    double elapsed = now_s() - t0;
    /* fes tune --json's, from the one place that writes it */
    jres = fes_tune_result_json(tune, &tr, &p, &ctl, &to, v, seed, elapsed, names, NULL);
    Py_END_ALLOW_THREADS
    res = jres ? json_to_py(jres) : PyErr_NoMemory();
    json_decref(jres);
done:
    Py_XDECREF(reflist);
    fes_tune_free(tune);
    for (size_t r = 0; r < MAX_REFS; r++)
        fes_ref_free(refs[r]);
    Py_DECREF(loopkw);
    Py_DECREF(kw);
    return res;
}

/* ====================================================================== */
/* Sim: a stepping muscle                                                 */
/* ====================================================================== */

typedef struct {
    PyObject_HEAD
    fes_sim sim;
} SimObject;

PyDoc_STRVAR(sim_doc,
"Sim(model, dt=0)\n"
"\n"
"One simulated muscle for custom loops: advance(t_ms) integrates to an absolute\n"
"time [ms], pulse(scale) delivers a pulse of calcium scale alpha (or\n"
"pulse(current_ma=I) through the model's recruitment curve), and force [N], cn,\n"
"t_ms [ms] and stim [1/ms] read the state. dt is the largest internal step\n"
"[ms] (0: the default). reset() goes back to rest at 0 ms.\n");

static int Sim_init(SimObject *self, PyObject *args, PyObject *kw)
{
    static char *kwlist[] = {"model", "dt", NULL};
    PyObject *om;
    double dt = 0;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "O|d", kwlist, &om, &dt))
        return -1;
    fes_params p;
    if (model_from(om, &p, NULL) < 0)
        return -1;
    fes_error err;
    fes_error_clear(&err);
    int rc = fes_sim_init(&self->sim, &p, dt, &err);
    if (rc < 0) {
        raise_fes(rc, &err);
        return -1;
    }
    return 0;
}

static PyObject *Sim_advance(SimObject *self, PyObject *arg)
{
    double t = PyFloat_AsDouble(arg);
    if (t == -1.0 && PyErr_Occurred())
        return NULL;
    if (!isfinite(t) || t < fes_sim_time(&self->sim))
        return raise_msg("advance: t_ms = %.17g is before the current time %.17g ms or not "
                         "finite (t_ms is absolute)",
                         t, fes_sim_time(&self->sim));
    int rc = fes_sim_advance(&self->sim, t);
    if (rc < 0)
        return raise_msg("advance: the state became non-finite at %.17g ms (parameters too "
                         "extreme)", fes_sim_time(&self->sim));
    return PyFloat_FromDouble(fes_sim_force(&self->sim));
}

static PyObject *Sim_pulse(SimObject *self, PyObject *args, PyObject *kw)
{
    static char *kwlist[] = {"scale", "width_us", "current_ma", NULL};
    PyObject *os = Py_None, *ow = Py_None, *oc = Py_None;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "|OOO", kwlist, &os, &ow, &oc))
        return NULL;
    double w = 0;
    if (ow != Py_None && opt_double(ow, "width_us", 0, 1, &w) < 0)
        return NULL;
    int rc;
    if (oc != Py_None) {
        if (os != Py_None)
            return raise_msg("pulse: give scale or current_ma, not both");
        double c = PyFloat_AsDouble(oc);
        if (c == -1.0 && PyErr_Occurred())
            return NULL;
        if (!self->sim.p.has_recruitment)
            return raise_msg("pulse: current_ma needs a model with a recruitment curve");
        if (!isfinite(c) || c < 0)
            return raise_msg("pulse: current_ma = %.17g must be finite and >= 0 mA", c);
        rc = fes_sim_pulse_current(&self->sim, c);
    } else {
        double s = os == Py_None ? 1.0 : PyFloat_AsDouble(os);
        if (s == -1.0 && PyErr_Occurred())
            return NULL;
        rc = fes_sim_pulse(&self->sim, s);
        if (rc < 0)
            return raise_msg("pulse: scale = %.17g must be finite and >= 0, and one pulse at a "
                             "time (%.17g ms)", s, fes_sim_time(&self->sim));
    }
    if (rc < 0)
        return raise_msg("pulse: refused at %.17g ms (a second pulse at the same time?)",
                         fes_sim_time(&self->sim));
    Py_RETURN_NONE;
}

static PyObject *Sim_reset(SimObject *self, PyObject *unused)
{
    (void)unused;
    fes_sim_reset(&self->sim);
    Py_RETURN_NONE;
}

static PyObject *Sim_force(SimObject *self, void *c) { (void)c; return PyFloat_FromDouble(fes_sim_force(&self->sim)); }
static PyObject *Sim_cn(SimObject *self, void *c) { (void)c; return PyFloat_FromDouble(fes_sim_cn(&self->sim)); }
static PyObject *Sim_t(SimObject *self, void *c) { (void)c; return PyFloat_FromDouble(fes_sim_time(&self->sim)); }
static PyObject *Sim_stim(SimObject *self, void *c) { (void)c; return PyFloat_FromDouble(fes_sim_stim(&self->sim)); }
static PyObject *Sim_pulses(SimObject *self, void *c) { (void)c; return PyLong_FromSize_t(self->sim.n_pulses); }

static PyMethodDef Sim_methods[] = {
    {"advance", (PyCFunction)Sim_advance, METH_O,
     "advance(t_ms) -> float: integrate to the absolute time t_ms [ms]; returns the force [N]"},
    {"pulse", (PyCFunction)(void (*)(void))Sim_pulse, METH_VARARGS | METH_KEYWORDS,
     "pulse(scale=1, width_us=None, current_ma=None): a pulse now, of calcium scale alpha "
     "[-] (or of current_ma [mA] through the recruitment curve); width_us [us] is ignored by "
     "a model without a width block"},
    {"reset", (PyCFunction)Sim_reset, METH_NOARGS, "reset(): back to rest at 0 ms"},
    {NULL, NULL, 0, NULL}};

static PyGetSetDef Sim_getset[] = {
    {"force", (getter)Sim_force, NULL, "force [N] now", NULL},
    {"cn", (getter)Sim_cn, NULL, "C_N [-] now", NULL},
    {"t_ms", (getter)Sim_t, NULL, "current time [ms]", NULL},
    {"stim", (getter)Sim_stim, NULL, "stimulus u*(t) of Eq. 11 [1/ms]", NULL},
    {"n_pulses", (getter)Sim_pulses, NULL, "pulses delivered so far", NULL},
    {NULL, NULL, NULL, NULL, NULL}};

static PyTypeObject SimType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "fes.Sim",
    .tp_basicsize = sizeof(SimObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = sim_doc,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Sim_init,
    .tp_methods = Sim_methods,
    .tp_getset = Sim_getset,
};

/* ====================================================================== */
/* The module                                                             */
/* ====================================================================== */

static PyObject *py_presets(PyObject *self, PyObject *unused)
{
    (void)self;
    (void)unused;
    PyObject *l = PyList_New(0);
    for (size_t i = 0; l && fes_preset_names[i]; i++) {
        PyObject *s = PyUnicode_FromString(fes_preset_names[i]);
        if (!s || PyList_Append(l, s) < 0)
            Py_CLEAR(l);
        Py_XDECREF(s);
    }
    return l;
}

PyDoc_STRVAR(model_doc,
"model(model) -> dict\n"
"\n"
"A model (preset name, JSON file or dict) as the validated dict {'params':\n"
"{A [N/ms], tau1 [ms], tau2 [ms], Km, R0, tau_c [ms]}, [fatigue], [recruitment]}.\n");

static PyObject *py_model(PyObject *self, PyObject *arg)
{
    (void)self;
    fes_params p;
    if (model_from(arg, &p, NULL) < 0)
        return NULL;
    return model_py(&p);
}

static PyMethodDef methods[] = {
    {"simulate", (PyCFunction)(void (*)(void))py_simulate, METH_VARARGS | METH_KEYWORDS, simulate_doc},
    {"identify", (PyCFunction)(void (*)(void))py_identify, METH_VARARGS | METH_KEYWORDS, identify_doc},
    {"validate", (PyCFunction)(void (*)(void))py_validate, METH_VARARGS | METH_KEYWORDS, validate_doc},
    {"tune", (PyCFunction)(void (*)(void))py_tune, METH_VARARGS | METH_KEYWORDS, tune_doc},
    {"control", (PyCFunction)(void (*)(void))py_control, METH_VARARGS | METH_KEYWORDS, control_doc},
    {"model", (PyCFunction)py_model, METH_O, model_doc},
    {"presets", (PyCFunction)py_presets, METH_NOARGS, "presets() -> list: the preset model names"},
    FES_PY_POPULATION_METHODS
    {NULL, NULL, 0, NULL}};

PyDoc_STRVAR(module_doc,
"fes: functional electrical stimulation from Python (Ding's muscle model, PSO\n"
"identification, PID control), over the C library libfes.\n"
"\n"
"Units: time ms, force N, current mA, width us. Functions take numpy arrays and\n"
"return numpy arrays and plain dicts shaped like the fes command's JSON;\n"
"keyword arguments are its long options with dashes turned into underscores.\n"
"Bad input raises fes.Error (a ValueError) with the library's message.\n");

static struct PyModuleDef moduledef = {PyModuleDef_HEAD_INIT, "fes", module_doc, -1, methods,
                                       NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_fes(void);
PyMODINIT_FUNC PyInit_fes(void)
{
    import_array();
    fes_io_init();
    if (PyType_Ready(&SimType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&moduledef);
    if (!m)
        return NULL;
    fes_exc = PyErr_NewExceptionWithDoc("fes.Error",
                                        "Bad input: the library's message (source:line: what).",
                                        PyExc_ValueError, NULL);
    if (!fes_exc || PyModule_AddObjectRef(m, "Error", fes_exc) < 0 ||
        PyModule_AddObjectRef(m, "Sim", (PyObject *)&SimType) < 0 ||
        PyModule_AddStringConstant(m, "__version__", FES_VERSION) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
