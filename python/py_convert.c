/*
 * py_convert.c - errors, numbers, dicts and numpy vectors, and the keyword-argument readers.
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes_py.h"

#include <time.h>

double now_s(void)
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
PyObject *raise_fes(int rc, const fes_error *err)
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
PyObject *raise_msg(const char *fmt, ...)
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

PyObject *num(double v) { return isfinite(v) ? PyFloat_FromDouble(v) : Py_NewRef(Py_None); }

/* A jansson value as Python (for the library's own JSON builders). */
PyObject *json_to_py(const json_t *j)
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
PyObject *params_py(const fes_params *p, int nest)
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
PyObject *model_py(const fes_params *p)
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
int put(PyObject *d, const char *key, PyObject *v)
{
    if (!v)
        return -1;
    int rc = PyDict_SetItemString(d, key, v);
    Py_DECREF(v);
    return rc;
}

/* A 1-D C-contiguous float64 view or copy of o (new reference). */
PyArrayObject *as_vec(PyObject *o, const char *what)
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

PyObject *new_vec(size_t n, double **data)
{
    npy_intp dims[1] = {(npy_intp)n};
    PyObject *a = PyArray_SimpleNew(1, dims, NPY_DOUBLE);
    if (a)
        *data = (double *)PyArray_DATA((PyArrayObject *)a);
    return a;
}

const char *str_of(PyObject *o)
{
    return PyUnicode_Check(o) ? PyUnicode_AsUTF8(o) : NULL;
}

/* ---- small option helpers ---- */

/* o (may be NULL or None: keep *out) as a finite double >= lo (or > lo). */
int opt_double(PyObject *o, const char *name, double lo, int inclusive, double *out)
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

int opt_size(PyObject *o, const char *name, size_t lo, size_t hi, size_t *out)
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

int opt_u64(PyObject *o, const char *name, unsigned long long *out)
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
int opt_pick(PyObject *o, const char *name, const char *const *names, int n, int *out)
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
PyObject *take(PyObject *kw, const char *key)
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
PyObject *split(PyObject *o, const char *sep, Py_ssize_t max)
{
    PyObject *d = PyUnicode_FromString(sep);
    PyObject *l = d ? PyUnicode_Split(o, d, max) : NULL;
    Py_XDECREF(d);
    return l;
}

/* "A=1,B=2" or {A: 1, B: 2} as a list of (name, value-object) pairs. */
PyObject *pairs_from(PyObject *o, const char *name, const char *sep)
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
int number_of(PyObject *v, const char *name, const char *what, double *out)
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

