/*
 * population.c - fes.population: the virtual subjects of fes/population.h
 * from Python, locally on the machine's cores or, given a dask.distributed
 * client, as tasks on its workers in chunks (fes._population_chunk, a
 * module-level function a worker finds by name), the results merged in
 * subject order: bit for bit the same numbers either way, and the same as
 * `fes study population`'s.
 *
 * The options reach the library as the command's do (fes_pop_options,
 * fes_pop_options_spread, fes_ref_from_spec); the result dict is the
 * library's JSON (fes_population_json) read back, plus `per_subject`.
 *
 * SPDX-License-Identifier: MIT
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fes/fes.h"
#include "fes/population.h"
#include "fes_py.h"
#include "population.h"

/* Raise fes.Error (the module's ValueError, with `code` the library's
 * status) from err, as the module's other functions do; MemoryError for
 * FES_ENOMEM. Returns NULL. */
static PyObject *pop_raise(int rc, const fes_error *err)
{
    if (rc == FES_ENOMEM)
        return PyErr_NoMemory();
    fes_error e = *err;
    e.code = rc;
    char buf[1024];
    PyObject *mod = PyImport_ImportModule("fes");
    PyObject *cls = mod ? PyObject_GetAttrString(mod, "Error") : NULL;
    PyObject *exc = cls ? PyObject_CallFunction(cls, "s", fes_error_format(&e, buf, sizeof buf))
                        : NULL;
    PyObject *code = exc ? PyLong_FromLong(rc) : NULL;
    if (code && PyObject_SetAttrString(exc, "code", code) == 0)
        PyErr_SetObject(cls, exc);
    Py_XDECREF(code);
    Py_XDECREF(exc);
    Py_XDECREF(cls);
    Py_XDECREF(mod);
    return NULL;
}

/* A library error whose message needs the keyword in front. */
static PyObject *pop_raise_kw(int rc, const char *kw, fes_error *err)
{
    /* the library's message names the value; the keyword goes in front */
    snprintf(err->source, sizeof err->source, "%s", kw);
    err->line = 0;
    return pop_raise(rc, err);
}

/* json.dumps(o) / json.loads(s) through the standard library. */
static PyObject *json_call(const char *fn, PyObject *arg)
{
    PyObject *json = PyImport_ImportModule("json");
    PyObject *r = json ? PyObject_CallMethod(json, fn, "O", arg) : NULL;
    Py_XDECREF(json);
    return r;
}

/* The model: a preset name, a model file, or a dict shaped like the model
 * JSON. 0, or -1 with an exception. */
static int pop_model(PyObject *m, fes_params *p)
{
    fes_error err;
    fes_error_clear(&err);
    int rc;
    if (PyUnicode_Check(m)) {
        const char *s = PyUnicode_AsUTF8(m);
        if (!s)
            return -1;
        rc = fes_model_load(s, p, &err);
    } else if (PyDict_Check(m)) {
        PyObject *text = json_call("dumps", m);
        const char *t = text ? PyUnicode_AsUTF8(text) : NULL;
        if (!t) {
            Py_XDECREF(text);
            return -1;
        }
        rc = fes_params_from_json_text(t, "model", p, &err);
        Py_DECREF(text);
    } else {
        PyErr_Format(PyExc_TypeError, "model: expected a preset name, a file name or a dict, "
                                      "not %.100s", Py_TYPE(m)->tp_name);
        return -1;
    }
    if (rc < 0) {
        if (strncmp(err.source, "--", 2) == 0)
            snprintf(err.source, sizeof err.source, "model");
        pop_raise(rc, &err);
        return -1;
    }
    return 0;
}

/* gains: None, (Kp, Ki, Kd) or {"Kp":, "Ki":, "Kd":}. 0 (*given 0 for
 * None), or -1 with an exception. */
static int pop_gains(PyObject *o, fes_pid_gains *g, int *given)
{
    *given = o && o != Py_None;
    if (!*given)
        return 0;
    double v[3];
    static const char *const names[3] = {"Kp", "Ki", "Kd"};
    for (int k = 0; k < 3; k++) {
        PyObject *x = PyDict_Check(o) ? PyDict_GetItemString(o, names[k])
                                      : (PySequence_Check(o) && PySequence_Size(o) == 3
                                             ? PySequence_GetItem(o, k)
                                             : NULL);
        if (!x) {
            if (!PyErr_Occurred())
                PyErr_SetString(PyExc_TypeError,
                                "gains: expected (Kp, Ki, Kd) or a dict with Kp, Ki, Kd");
            return -1;
        }
        v[k] = PyFloat_AsDouble(x);
        if (!PyDict_Check(o))
            Py_DECREF(x);
        if (PyErr_Occurred())
            return -1;
    }
    g->Kp = v[0];
    g->Ki = v[1];
    g->Kd = v[2];
    return 0;
}

/* corr: {"A:B": r} or {("A", "B"): r}, through the library's checks. 0, or
 * -1 with an exception. */
static int pop_corr(PyObject *corr, fes_pop_options *o)
{
    if (!PyDict_Check(corr)) {
        PyErr_SetString(PyExc_TypeError, "corr: expected a dict of 'A:B' (or (A, B)) to r");
        return -1;
    }
    PyObject *key, *val;
    Py_ssize_t pos = 0;
    fes_error err;
    fes_error_clear(&err);
    while (PyDict_Next(corr, &pos, &key, &val)) {
        char a[64] = "", b[64] = "";
        const char *ka = NULL, *kb = NULL;
        if (PyTuple_Check(key) && PyTuple_GET_SIZE(key) == 2 &&
            PyUnicode_Check(PyTuple_GET_ITEM(key, 0)) && PyUnicode_Check(PyTuple_GET_ITEM(key, 1))) {
            ka = PyUnicode_AsUTF8(PyTuple_GET_ITEM(key, 0));
            kb = PyUnicode_AsUTF8(PyTuple_GET_ITEM(key, 1));
        } else if (PyUnicode_Check(key)) {
            const char *k = PyUnicode_AsUTF8(key), *c = k ? strchr(k, ':') : NULL;
            if (c && (size_t)(c - k) < sizeof a) {
                memcpy(a, k, (size_t)(c - k));
                ka = a;
                kb = c + 1;
            }
        }
        if (!ka || !kb) {
            if (!PyErr_Occurred())
                PyErr_Format(PyExc_TypeError, "corr: the key %R is not 'A:B' nor (A, B)", key);
            return -1;
        }
        snprintf(b, sizeof b, "%s", kb);
        double r = PyFloat_AsDouble(val);
        if (PyErr_Occurred())
            return -1;
        int rc = fes_pop_options_correlate(o, ka, b, r, &err);
        if (rc < 0) {
            pop_raise_kw(rc, "corr", &err);
            return -1;
        }
    }
    return 0;
}

/* resample: {name: values} (equal lengths) into o; the values row-major in
 * *v (the caller frees it after fes_population_set). 0, or -1 with an
 * exception. */
static int pop_pool(PyObject *d, const fes_params *p, fes_pop_options *o, double **v)
{
    *v = NULL;
    if (!PyDict_Check(d) || PyDict_Size(d) < 1 || PyDict_Size(d) > FES_IP_COUNT) {
        PyErr_Format(PyExc_TypeError, "resample: expected a dict of 1 to %d names to arrays "
                                      "of the fitted subjects' values", FES_IP_COUNT);
        return -1;
    }
    const char *names[FES_IP_COUNT];
    PyObject *key, *val;
    Py_ssize_t pos = 0, n = -1;
    size_t nc = (size_t)PyDict_Size(d), c = 0;
    while (PyDict_Next(d, &pos, &key, &val)) {
        names[c] = PyUnicode_Check(key) ? PyUnicode_AsUTF8(key) : NULL;
        PyObject *seq = names[c] ? PySequence_Fast(val, "resample: values must be a sequence")
                                 : NULL;
        if (!seq) {
            if (!PyErr_Occurred())
                PyErr_SetString(PyExc_TypeError, "resample: the names must be strings");
            return -1;
        }
        Py_ssize_t m = PySequence_Fast_GET_SIZE(seq);
        if (n < 0) {
            n = m;
            if (n < 1 || !(*v = malloc((size_t)n * nc * sizeof **v))) {
                Py_DECREF(seq);
                if (n >= 1)
                    PyErr_NoMemory();
                else
                    PyErr_SetString(PyExc_ValueError, "resample: no fitted subject");
                return -1;
            }
        }
        if (m != n) {
            PyErr_Format(PyExc_ValueError, "resample: '%s' has %zd values, '%s' %zd", names[c],
                         m, names[0], n);
            Py_DECREF(seq);
            return -1;
        }
        for (Py_ssize_t r = 0; r < n; r++)
            (*v)[(size_t)r * nc + c] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(seq, r));
        Py_DECREF(seq);
        if (PyErr_Occurred())
            return -1;
        c++;
    }
    fes_error err;
    fes_error_clear(&err);
    int rc = fes_pop_options_pool(o, p, names, nc, *v, (size_t)n, &err);
    if (rc < 0) {
        pop_raise_kw(rc, "resample", &err);
        return -1;
    }
    return 0;
}

/* The arguments of population() and of a chunk, checked into a population. */
typedef struct pop_args {
    PyObject *model, *spread, *gains, *ref, *corr, *resample;
    PyObject *joint; /* None, "knee", a joint file or dict (joint_from) */
    Py_ssize_t subjects;
    unsigned long long seed;
    int tune, nmpc, fatigue;
    int angle;        /* ref_angle: the knee's angle loop */
    double angle_min; /* [deg] its hard stop */
    double period_ms;
    fes_cancel *cancel; /* NULL on a worker: its chunk is the unit of work */
} pop_args;

/* pop (allocated) from the arguments; *ref_text borrows the REF's text.
 * 0, or -1 with an exception (and *pop freed). */
static int pop_build(const pop_args *a, fes_population **pop, const char **ref_text)
{
    fes_error err;
    fes_error_clear(&err);
    *pop = NULL;
    fes_params p;
    if (pop_model(a->model, &p) < 0)
        return -1;
    fes_pop_options o;
    fes_pop_options_init(&o);
    o.cancel = a->cancel;
    if (a->subjects < 1) {
        snprintf(err.msg, sizeof err.msg, "subjects: %zd must be at least 1", a->subjects);
        pop_raise(FES_EINVAL, &err);
        return -1;
    }
    o.n_subjects = (size_t)a->subjects;
    o.seed = a->seed;
    o.period_ms = a->period_ms;
    o.fatigue = a->fatigue;
    o.run[FES_POP_PID_TUNED] = a->tune;
    o.run[FES_POP_NMPC] = a->nmpc;
    o.angle = a->angle;
    o.angle_min_deg = a->angle_min;
    if (a->joint && a->joint != Py_None) {
        fes_params pj = p; /* the joint read as every function's joint= */
        if (joint_from(a->joint, &pj) < 0)
            return -1;
        o.has_joint = 1;
        o.joint = pj.joint;
    }
    if (pop_gains(a->gains, &o.gains, &o.run[FES_POP_PID]) < 0)
        return -1;
    if (!PyDict_Check(a->spread)) {
        PyErr_SetString(PyExc_TypeError, "spread: expected a dict of name to CV (may be empty "
                                         "with resample)");
        return -1;
    }
    PyObject *key, *val;
    Py_ssize_t pos = 0;
    while (PyDict_Next(a->spread, &pos, &key, &val)) {
        const char *name = PyUnicode_Check(key) ? PyUnicode_AsUTF8(key) : NULL;
        if (!name) {
            if (!PyErr_Occurred())
                PyErr_SetString(PyExc_TypeError, "spread: the names must be strings");
            return -1;
        }
        double cv = PyFloat_AsDouble(val);
        if (PyErr_Occurred())
            return -1;
        int rc = fes_pop_options_spread(&o, &p, name, cv, &err);
        if (rc < 0) {
            pop_raise_kw(rc, "spread", &err);
            return -1;
        }
    }
    double *pool = NULL;
    if (a->resample && a->resample != Py_None && pop_pool(a->resample, &p, &o, &pool) < 0) {
        free(pool);
        return -1;
    }
    if (a->corr && a->corr != Py_None && pop_corr(a->corr, &o) < 0) {
        free(pool);
        return -1;
    }
    *ref_text = PyUnicode_Check(a->ref) ? PyUnicode_AsUTF8(a->ref) : NULL;
    if (!*ref_text) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_TypeError, "ref: expected a REF string");
        free(pool);
        return -1;
    }
    fes_ref *ref = fes_ref_alloc();
    *pop = fes_population_alloc();
    int rc = !ref || !*pop ? FES_ENOMEM : fes_ref_from_spec(ref, *ref_text, "ref", &err);
    if (rc >= 0) {
        rc = fes_population_set(*pop, &p, ref, &o, &err);
        if (rc < 0 && strcmp(err.source, "spread") == 0)
            pop_raise_kw(rc, "spread", &err);
        else if (rc < 0 && strcmp(err.source, "correlation") == 0)
            pop_raise_kw(rc, "corr", &err);
        else if (rc < 0 && strcmp(err.source, "pool") == 0)
            pop_raise_kw(rc, "resample", &err);
        else if (rc < 0)
            pop_raise(rc, &err);
    } else
        pop_raise(rc, &err);
    fes_ref_free(ref);
    free(pool); /* copied by fes_population_set */
    if (rc < 0) {
        fes_population_free(*pop);
        *pop = NULL;
        return -1;
    }
    return 0;
}

/* fes_population_run on run_cancelable's worker thread */
typedef struct pop_call {
    const fes_population *pop;
    size_t i0, i1, n_threads;
    fes_pop_subject *out;
    fes_error err;
    int rc;
} pop_call;

static void pop_in_worker(void *arg)
{
    pop_call *c = arg;
    c->rc = fes_population_run(c->pop, c->i0, c->i1, c->n_threads, c->out, &c->err);
}

/* Subjects [i0, i1) on n_threads, the GIL released; with cancel, on a
 * worker thread that Ctrl-C stops (the subjects started finish). 0, or -1
 * with an exception. */
static int pop_run(const fes_population *pop, size_t i0, size_t i1, size_t n_threads,
                   fes_pop_subject *out, fes_cancel *cancel)
{
    pop_call c = {pop, i0, i1, n_threads, out, {0}, 0};
    fes_error_clear(&c.err);
    if (cancel) {
        if (run_cancelable(pop_in_worker, &c, cancel) < 0)
            return -1; /* the KeyboardInterrupt is set */
    } else {
        Py_BEGIN_ALLOW_THREADS
        pop_in_worker(&c);
        Py_END_ALLOW_THREADS
    }
    if (c.rc < 0) {
        pop_raise(c.rc, &c.err);
        return -1;
    }
    return 0;
}

/* The chunk's configuration: what a worker needs to rebuild the population
 * (the model as its JSON, so a worker needs no model file nor joint file:
 * the population's model carries the subjects' joint block), and the knee's
 * angle loop (ref_angle, angle_min). */
static PyObject *chunk_config(const pop_args *a, const fes_population *pop)
{
    json_t *jm = fes_model_json(fes_population_model(pop));
    char *text = jm ? json_dumps(jm, JSON_COMPACT | JSON_REAL_PRECISION(17)) : NULL;
    json_decref(jm);
    if (!text)
        return PyErr_NoMemory();
    PyObject *model = PyUnicode_FromString(text);
    free(text);
    PyObject *dict = model ? json_call("loads", model) : NULL;
    Py_XDECREF(model);
    if (!dict)
        return NULL;
    PyObject *cfg = Py_BuildValue("(OOnKOiiOdiOOid)", dict, a->spread, a->subjects, a->seed,
                                  a->gains ? a->gains : Py_None, a->tune, a->nmpc, a->ref,
                                  a->period_ms, a->fatigue, a->corr ? a->corr : Py_None,
                                  a->resample ? a->resample : Py_None, a->angle,
                                  a->angle_min);
    Py_DECREF(dict);
    return cfg;
}

static int config_args(PyObject *cfg, pop_args *a)
{
    memset(a, 0, sizeof *a);
    return PyArg_ParseTuple(cfg, "OOnKOppOdpOOpd", &a->model, &a->spread, &a->subjects,
                            &a->seed, &a->gains, &a->tune, &a->nmpc, &a->ref, &a->period_ms,
                            &a->fatigue, &a->corr, &a->resample, &a->angle, &a->angle_min)
               ? 0
               : -1;
}

PyObject *fes_py_population_chunk(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *cfg;
    Py_ssize_t i0, i1;
    if (!PyArg_ParseTuple(args, "O!nn", &PyTuple_Type, &cfg, &i0, &i1))
        return NULL;
    pop_args a;
    if (config_args(cfg, &a) < 0)
        return NULL;
    fes_population *pop;
    const char *ref_text;
    if (pop_build(&a, &pop, &ref_text) < 0)
        return NULL;
    PyObject *res = NULL;
    if (i0 < 0 || i1 < i0 || i1 > a.subjects) {
        PyErr_Format(PyExc_ValueError, "chunk %zd..%zd of %zd subjects", i0, i1, a.subjects);
        goto out;
    }
    /* the subjects as raw bytes: the same build on both ends (the same fes
     * on every worker), so the merge is bit for bit */
    res = PyBytes_FromStringAndSize(NULL, (i1 - i0) * (Py_ssize_t)sizeof(fes_pop_subject));
    if (res && pop_run(pop, (size_t)i0, (size_t)i1, 1,
                       (fes_pop_subject *)(void *)PyBytes_AS_STRING(res), NULL) < 0)
        Py_CLEAR(res);
out:
    fes_population_free(pop);
    return res;
}

/* The subjects of a client's chunks, merged in order into out. */
static int run_on_client(PyObject *client, PyObject *cfg, size_t n, size_t chunk,
                         fes_pop_subject *out)
{
    size_t k = (n + chunk - 1) / chunk;
    PyObject *mod = PyImport_ImportModule("fes");
    PyObject *fn = mod ? PyObject_GetAttrString(mod, "_population_chunk") : NULL;
    PyObject *cfgs = PyList_New((Py_ssize_t)k), *i0s = PyList_New((Py_ssize_t)k),
             *i1s = PyList_New((Py_ssize_t)k);
    PyObject *futures = NULL, *results = NULL;
    int rc = -1;
    Py_XDECREF(mod);
    if (!fn || !cfgs || !i0s || !i1s)
        goto out;
    for (size_t j = 0; j < k; j++) {
        size_t a = j * chunk, b = a + chunk < n ? a + chunk : n;
        PyList_SET_ITEM(cfgs, (Py_ssize_t)j, Py_NewRef(cfg));
        PyList_SET_ITEM(i0s, (Py_ssize_t)j, PyLong_FromSize_t(a));
        PyList_SET_ITEM(i1s, (Py_ssize_t)j, PyLong_FromSize_t(b));
        if (!PyList_GET_ITEM(i0s, (Py_ssize_t)j) || !PyList_GET_ITEM(i1s, (Py_ssize_t)j))
            goto out;
    }
    /* pure=False: every call computes (the same arguments would otherwise
     * fetch an earlier call's results still held by the scheduler) */
    PyObject *margs = PyTuple_Pack(4, fn, cfgs, i0s, i1s);
    PyObject *mkw = margs ? Py_BuildValue("{s:O}", "pure", Py_False) : NULL;
    PyObject *map = mkw ? PyObject_GetAttrString(client, "map") : NULL;
    futures = map ? PyObject_Call(map, margs, mkw) : NULL;
    Py_XDECREF(map);
    Py_XDECREF(mkw);
    Py_XDECREF(margs);
    results = futures ? PyObject_CallMethod(client, "gather", "O", futures) : NULL;
    if (!results)
        goto out;
    if (!PyList_Check(results) || (size_t)PyList_GET_SIZE(results) != k) {
        PyErr_SetString(PyExc_RuntimeError, "client.gather did not return one result a chunk");
        goto out;
    }
    for (size_t j = 0; j < k; j++) {
        PyObject *b = PyList_GET_ITEM(results, (Py_ssize_t)j);
        size_t a = j * chunk, m = (a + chunk < n ? chunk : n - a);
        if (!PyBytes_Check(b) || (size_t)PyBytes_GET_SIZE(b) != m * sizeof *out) {
            PyErr_Format(PyExc_RuntimeError,
                         "chunk %zu: a worker returned %zd bytes for %zu subjects (is it "
                         "running this fes, %s?)",
                         j, PyBytes_Check(b) ? PyBytes_GET_SIZE(b) : (Py_ssize_t)-1, m,
                         FES_VERSION);
            goto out;
        }
        memcpy(out + a, PyBytes_AS_STRING(b), m * sizeof *out);
    }
    rc = 0;
out:
    Py_XDECREF(fn);
    Py_XDECREF(cfgs);
    Py_XDECREF(i0s);
    Py_XDECREF(i1s);
    Py_XDECREF(futures);
    Py_XDECREF(results);
    return rc;
}

/* per_subject: the CSV's columns as numpy arrays (subject as int64). */
static PyObject *per_subject(const fes_population *pop, const fes_pop_subject *s, size_t n)
{
    PyObject *np = PyImport_ImportModule("numpy");
    PyObject *d = np ? PyDict_New() : NULL;
    double *col = malloc((n ? n : 1) * sizeof *col);
    char name[96];
    size_t ncol = fes_population_column_name(pop, SIZE_MAX, name, sizeof name);
    int ok = d && col;
    for (size_t k = 0; ok && k < ncol; k++) {
        fes_population_column_name(pop, k, name, sizeof name);
        for (size_t i = 0; i < n; i++)
            col[i] = fes_population_column_value(pop, &s[i], k);
        PyObject *b = PyBytes_FromStringAndSize((const char *)col,
                                                (Py_ssize_t)(n * sizeof *col));
        PyObject *v = b ? PyObject_CallMethod(np, "frombuffer", "Os", b, "float64") : NULL;
        PyObject *a = v ? PyObject_CallMethod(v, "astype", "s", k ? "float64" : "int64")
                        : NULL;
        Py_XDECREF(b);
        Py_XDECREF(v);
        ok = a && PyDict_SetItemString(d, name, a) == 0;
        Py_XDECREF(a);
    }
    free(col);
    Py_XDECREF(np);
    if (!ok) {
        Py_XDECREF(d);
        if (!PyErr_Occurred())
            PyErr_NoMemory();
        return NULL;
    }
    return d;
}

PyObject *fes_py_population(PyObject *self, PyObject *args, PyObject *kw)
{
    (void)self;
    static char *kwlist[] = {"model", "spread", "subjects", "seed", "gains", "tune",
                             "nmpc",  "ref",    "period_ms", "client", "fatigue", "chunk",
                             "threads", "corr", "resample", "joint", "ref_angle", "angle_min",
                             NULL};
    pop_args a;
    memset(&a, 0, sizeof a);
    a.seed = 1;
    a.period_ms = FES_POP_PERIOD_MS_DEFAULT;
    a.fatigue = 1;
    fes_cancel cancel = 0;
    a.cancel = &cancel; /* Ctrl-C stops a local run (run_cancelable) */
    PyObject *client = Py_None, *ref = NULL, *seed = NULL;
    Py_ssize_t chunk = 0, threads = 0;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "OOn|OOppOdOpnnOOOpd", kwlist, &a.model,
                                     &a.spread, &a.subjects, &seed, &a.gains, &a.tune, &a.nmpc,
                                     &ref, &a.period_ms, &client, &a.fatigue, &chunk, &threads,
                                     &a.corr, &a.resample, &a.joint, &a.angle, &a.angle_min))
        return NULL;
    if (a.angle && !ref) {
        PyErr_SetString(PyExc_TypeError, "ref_angle: give the knee's reference in degrees "
                                         "(ref='60@1000,40@1000')");
        return NULL;
    }
    if (seed) {
        /* a seed is a non-negative integer below 2^64, as --seed's */
        a.seed = PyLong_Check(seed) ? PyLong_AsUnsignedLongLong(seed) : 0;
        if (!PyLong_Check(seed) || PyErr_Occurred()) {
            PyErr_Clear();
            PyErr_Format(PyExc_ValueError, "seed: expected an integer in [0, 2^64), not %R",
                         seed);
            return NULL;
        }
    }
    if (chunk < 0 || threads < 0) {
        PyErr_SetString(PyExc_ValueError, chunk < 0 ? "chunk: must be >= 0 (0: automatic)"
                                                    : "threads: must be >= 0 (0: one per core)");
        return NULL;
    }
    PyObject *dflt = ref ? NULL : PyUnicode_FromString(FES_POP_REF_DEFAULT);
    a.ref = ref ? ref : dflt;
    if (!a.ref)
        return NULL;
    fes_population *pop = NULL;
    fes_pop_subject *s = NULL;
    PyObject *res = NULL, *cfg = NULL;
    const char *ref_text;
    if (pop_build(&a, &pop, &ref_text) < 0)
        goto out;
    size_t n = (size_t)a.subjects;
    if (!(s = calloc(n, sizeof *s))) {
        PyErr_NoMemory();
        goto out;
    }
    if (client == Py_None) {
        if (pop_run(pop, 0, n, (size_t)threads, s, &cancel) < 0)
            goto out;
    } else {
        /* chunks: a few per worker and at most 1000 subjects each, so the
         * scheduler balances them; their size changes no number */
        size_t c = chunk ? (size_t)chunk : (n + 63) / 64;
        if (c > 1000 && !chunk)
            c = 1000;
        if (!(cfg = chunk_config(&a, pop)) || run_on_client(client, cfg, n, c, s) < 0)
            goto out;
    }
    json_t *j = fes_population_json(pop, s, n, ref_text);
    char *text = j ? json_dumps(j, JSON_COMPACT | JSON_REAL_PRECISION(17)) : NULL;
    json_decref(j);
    if (!text) {
        PyErr_NoMemory();
        goto out;
    }
    PyObject *t = PyUnicode_FromString(text);
    free(text);
    res = t ? json_call("loads", t) : NULL;
    Py_XDECREF(t);
    PyObject *ps = res ? per_subject(pop, s, n) : NULL;
    if (!ps || PyDict_SetItemString(res, "per_subject", ps) < 0)
        Py_CLEAR(res);
    Py_XDECREF(ps);
out:
    Py_XDECREF(cfg);
    Py_XDECREF(dflt);
    free(s);
    fes_population_free(pop);
    return res;
}
