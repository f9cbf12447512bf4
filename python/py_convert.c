/*
 * py_convert.c - errors, numbers, dicts and numpy vectors, and the keyword-argument readers.
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes_py.h"

#include <errno.h>
#include <pthread.h>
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

/* n bytes of UTF-8 as a str. The library's messages live in fixed buffers
 * that may end inside a multi-byte character: that partial character is
 * dropped (and any other invalid byte replaced), so a message always
 * reaches Python instead of raising UnicodeDecodeError. */
static PyObject *text_py(const char *s, size_t n)
{
    size_t i = n;
    while (i > 0 && n - i < 4 && ((unsigned char)s[i - 1] & 0xC0) == 0x80)
        i--;
    if (i > 0) {
        unsigned char lead = (unsigned char)s[i - 1];
        size_t len = lead >= 0xF0 ? 4 : lead >= 0xE0 ? 3 : lead >= 0xC0 ? 2 : 1;
        if (n - (i - 1) < len)
            n = i - 1;
    }
    return PyUnicode_DecodeUTF8(s, (Py_ssize_t)n, "replace");
}

/* Raise fes.Error(text) with `code` rc, stealing text. Returns NULL. */
static PyObject *raise_text(int rc, PyObject *text)
{
    if (!text)
        return NULL;
    PyObject *exc = PyObject_CallOneArg(fes_exc, text);
    Py_DECREF(text);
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

PyObject *raise_as(int rc, const fes_error *err, const char *source)
{
    if (rc == FES_ENOMEM)
        return PyErr_NoMemory();
    const char *src = source ? source : err ? err->source : "";
    const char *msg = err && err->msg[0] ? err->msg : fes_strerror(rc);
    size_t line = err ? err->line : 0;
    PyObject *m = text_py(msg, strlen(msg));
    if (!m || !src[0])
        return raise_text(rc, m);
    PyObject *s = text_py(src, strlen(src)), *text = NULL;
    if (s)
        text = line ? PyUnicode_FromFormat("%U:%zu: %U", s, line, m)
                    : PyUnicode_FromFormat("%U: %U", s, m);
    Py_XDECREF(s);
    Py_DECREF(m);
    return raise_text(rc, text);
}

PyObject *raise_fes(int rc, const fes_error *err) { return raise_as(rc, err, NULL); }

PyObject *raise_whole(int rc, const fes_error *err, const char *whole)
{
    size_t n = err ? strlen(err->source) : 0;
    int start = n > 0 && whole && strncmp(err->source, whole, n) == 0;
    return raise_as(rc, err, start ? whole : NULL);
}

PyObject *raise_msg(const char *fmt, ...)
{
    va_list ap, aq;
    va_start(ap, fmt);
    va_copy(aq, ap);
    int n = vsnprintf(NULL, 0, fmt, aq);
    va_end(aq);
    char *buf = n >= 0 ? PyMem_Malloc((size_t)n + 1) : NULL;
    if (!buf) {
        va_end(ap);
        return PyErr_NoMemory();
    }
    vsnprintf(buf, (size_t)n + 1, fmt, ap);
    va_end(ap);
    PyObject *text = text_py(buf, (size_t)n);
    PyMem_Free(buf);
    return raise_text(FES_EINVAL, text);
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

const char *utf8_of(PyObject *o, const char *what)
{
    if (!PyUnicode_Check(o)) {
        PyErr_Format(PyExc_TypeError, "%s: expected a str, not %.100s", what,
                     Py_TYPE(o)->tp_name);
        return NULL;
    }
    Py_ssize_t n;
    const char *s = PyUnicode_AsUTF8AndSize(o, &n);
    if (!s) {
        PyErr_Clear();
        raise_msg("%s: not valid text (it holds a lone surrogate, which has no UTF-8)", what);
        return NULL;
    }
    if (strlen(s) != (size_t)n) {
        raise_msg("%s: holds a NUL character (at byte %zu)", what, strlen(s));
        return NULL;
    }
    return s;
}

/* ---- small option helpers ---- */

/* o (may be NULL or None: keep *out) as a finite double >= lo (or > lo). */
int opt_double(PyObject *o, const char *name, double lo, int inclusive, double *out)
{
    if (!o || o == Py_None)
        return 0;
    double v;
    if (number_of(o, name, NULL, &v) < 0)
        return -1;
    if (!isfinite(v) || (inclusive ? v < lo : v <= lo)) {
        raise_msg("%s: %.9g must be finite and %s %g", name, v, inclusive ? ">=" : ">", lo);
        return -1;
    }
    *out = v;
    return 0;
}

/* o as an int (not a bool, not a float), or a TypeError naming `name`. */
static int is_int(PyObject *o, const char *name)
{
    if (PyLong_Check(o) && !PyBool_Check(o))
        return 1;
    PyErr_Format(PyExc_TypeError, "%s: expected an int, not %.100s", name, Py_TYPE(o)->tp_name);
    return 0;
}

int opt_size(PyObject *o, const char *name, size_t lo, size_t hi, size_t *out)
{
    if (!o || o == Py_None)
        return 0;
    if (!is_int(o, name))
        return -1;
    int over;
    long long v = PyLong_AsLongLongAndOverflow(o, &over);
    if (PyErr_Occurred())
        return -1;
    if (over || v < (long long)lo || (unsigned long long)v > hi) {
        PyObject *r = PyObject_Repr(o);
        const char *rs = r ? PyUnicode_AsUTF8(r) : NULL;
        if (rs)
            raise_msg("%s: %.40s%s must be in %zu..%zu", name, rs, strlen(rs) > 40 ? "..." : "",
                      lo, hi);
        Py_XDECREF(r);
        return -1;
    }
    *out = (size_t)v;
    return 0;
}

int opt_u64(PyObject *o, const char *name, unsigned long long *out)
{
    if (!o || o == Py_None)
        return 0;
    if (!is_int(o, name))
        return -1;
    unsigned long long v = PyLong_AsUnsignedLongLong(o);
    if (PyErr_Occurred()) {
        PyErr_Clear();
        raise_msg("%s: must be an integer in 0..%llu", name, (unsigned long long)-1);
        return -1;
    }
    *out = v;
    return 0;
}

int opt_choice(PyObject *o, const char *name, const char *(*name_of)(int), int *out)
{
    if (!o || o == Py_None)
        return 0;
    const char *s = utf8_of(o, name);
    if (!s)
        return -1;
    for (int i = 0; name_of(i); i++)
        if (strcmp(s, name_of(i)) == 0) {
            *out = i;
            return 0;
        }
    char known[256];
    fes_names_join(name_of, ", ", known, sizeof known);
    raise_msg("%s: '%s' is not one of %s", name, s, known);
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

int number_of(PyObject *v, const char *name, const char *what, double *out)
{
    PyObject *f = NULL;
    if (!PyUnicode_Check(v) && !PyBytes_Check(v) && !PyByteArray_Check(v))
        f = PyNumber_Float(v);
    if (!f) {
        PyErr_Clear();
        PyErr_Format(PyExc_TypeError, "%s%s%s: expected a number, not %.100s", name,
                     what ? ": " : "", what ? what : "", Py_TYPE(v)->tp_name);
        return -1;
    }
    *out = PyFloat_AS_DOUBLE(f);
    Py_DECREF(f);
    return 0;
}

/* ---- long calls: the GIL released, Ctrl-C still heard ---- */

void gil_release(nogil *g, unsigned every)
{
    g->count = 0;
    g->every = every ? every : 1;
    g->next_s = now_s() + FES_PY_SIGNAL_S;
    g->ts = PyEval_SaveThread();
}

void gil_retake(nogil *g) { PyEval_RestoreThread(g->ts); }

int gil_interrupted(nogil *g)
{
    if (++g->count % g->every != 0 || now_s() < g->next_s)
        return 0;
    PyEval_RestoreThread(g->ts);
    int rc = PyErr_CheckSignals();
    g->ts = PyEval_SaveThread();
    g->next_s = now_s() + FES_PY_SIGNAL_S;
    return rc < 0;
}

typedef struct worker_call {
    void (*fn)(void *);
    void *arg;
    pthread_mutex_t mu;
    pthread_cond_t cv;
    int done;
} worker_call;

static void *worker_main(void *v)
{
    worker_call *w = v;
    w->fn(w->arg);
    pthread_mutex_lock(&w->mu);
    w->done = 1;
    pthread_cond_signal(&w->cv);
    pthread_mutex_unlock(&w->mu);
    return NULL;
}

/* Wait (the GIL released) until the worker is done or FES_PY_SIGNAL_S
 * have passed; 1 if done. */
static int worker_wait(worker_call *w)
{
    struct timespec until;
    clock_gettime(CLOCK_REALTIME, &until);
    long ns = until.tv_nsec + (long)(FES_PY_SIGNAL_S * 1e9);
    until.tv_sec += ns / 1000000000L;
    until.tv_nsec = ns % 1000000000L;
    int done;
    Py_BEGIN_ALLOW_THREADS
    pthread_mutex_lock(&w->mu);
    while (!w->done && pthread_cond_timedwait(&w->cv, &w->mu, &until) != ETIMEDOUT)
        continue;
    done = w->done;
    pthread_mutex_unlock(&w->mu);
    Py_END_ALLOW_THREADS
    return done;
}

int run_cancelable(void (*fn)(void *), void *arg, fes_cancel *cancel)
{
    worker_call w = {fn, arg, PTHREAD_MUTEX_INITIALIZER, PTHREAD_COND_INITIALIZER, 0};
    pthread_t th;
    atomic_store(cancel, 0);
    if (pthread_create(&th, NULL, worker_main, &w) != 0) {
        /* no thread to spare: the call runs here, deaf to signals */
        Py_BEGIN_ALLOW_THREADS
        fn(arg);
        Py_END_ALLOW_THREADS
        return 0;
    }
    int rc = 0;
    while (!worker_wait(&w))
        if (PyErr_CheckSignals() < 0) {
            atomic_store(cancel, 1);
            rc = -1;
            break;
        }
    Py_BEGIN_ALLOW_THREADS
    pthread_join(th, NULL);
    Py_END_ALLOW_THREADS
    pthread_cond_destroy(&w.cv);
    pthread_mutex_destroy(&w.mu);
    return rc;
}
