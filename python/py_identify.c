/*
 * py_identify.c - fes.identify and fes.validate, with the fit options (free, fix, bounds).
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes_py.h"

/* A model parameter's name (a str) as its index, or -1 with fes.Error. */
static int param_of(PyObject *o, const char *what, const char **name)
{
    const char *s = *name = utf8_of(o, what);
    if (!s)
        return -1;
    int i = fes_iparam_index(s);
    if (i < 0)
        raise_msg("%s: unknown parameter '%s'", what, s);
    return i;
}

/* fix: {name: number} or "NAME=V,..." into base and fixed[]. */
static int fix_from(PyObject *o, fes_params *base, int *fixed, double *offset)
{
    if (!o || o == Py_None)
        return 0;
    int text = PyUnicode_Check(o);
    PyObject *pairs = pairs_from(o, "fix", "=");
    if (!pairs)
        return -1;
    int rc = 0;
    for (Py_ssize_t k = 0; rc == 0 && k < PyList_GET_SIZE(pairs); k++) {
        PyObject *kv = PyList_GET_ITEM(pairs, k), *ov = PyTuple_GET_ITEM(kv, 1);
        const char *nm;
        int i = param_of(PyTuple_GET_ITEM(kv, 0), "fix", &nm);
        double v;
        if (i < 0) {
            rc = -1;
        } else if (fixed[i]) {
            raise_msg("fix: '%s' given twice", nm);
            rc = -1;
        } else if ((text ? number_text(ov, "fix", nm, &v) : number_of(ov, "fix", nm, &v)) < 0) {
            rc = -1;
        } else if (!isfinite(v)) {
            raise_msg("fix: %s = %.9g is not finite", nm, v);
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
        if (PyLong_Check(o) && !PyBool_Check(o)) {
            int over;
            k = PyLong_AsLongAndOverflow(o, &over);
            if (over)
                k = -1;
        } else if (PyUnicode_Check(o)) {
            const char *s = utf8_of(o, "free");
            if (!s)
                return -1;
            if (strcmp(s, "4") == 0 || strcmp(s, "5") == 0 || strcmp(s, "6") == 0) {
                k = s[0] - '0';
            } else {
                names = split(o, ",", -1);
                if (!names)
                    return -1;
            }
        } else if (PyList_Check(o) || PyTuple_Check(o)) {
            names = PySequence_List(o);
            if (!names)
                return -1;
        } else {
            PyErr_Format(PyExc_TypeError, "free: expected 4, 5, 6 or parameter names, not %.100s",
                         Py_TYPE(o)->tp_name);
            return -1;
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
        const char *tok;
        int i = param_of(PyList_GET_ITEM(names, j), "free", &tok);
        if (i < 0) {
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
    int text = PyUnicode_Check(o);
    PyObject *pairs = pairs_from(o, "bounds", "=");
    if (!pairs)
        return -1;
    int rc = 0;
    fes_error err;
    fes_error_clear(&err);
    for (Py_ssize_t k = 0; rc == 0 && k < PyList_GET_SIZE(pairs); k++) {
        PyObject *kv = PyList_GET_ITEM(pairs, k), *v = PyTuple_GET_ITEM(kv, 1);
        const char *nm;
        int i = param_of(PyTuple_GET_ITEM(kv, 0), "bounds", &nm);
        if (i < 0) {
            rc = -1;
            break;
        }
        PyObject *lh = NULL;
        if (text)
            lh = split(v, ":", 1);
        else if (PyList_Check(v) || PyTuple_Check(v))
            lh = PySequence_List(v);
        double lo, hi;
        if (!lh && !PyErr_Occurred()) {
            PyErr_Format(PyExc_TypeError, "bounds: %s: expected (LO, HI), not %.100s", nm,
                         Py_TYPE(v)->tp_name);
            rc = -1;
        } else if (!lh || PyList_GET_SIZE(lh) != 2) {
            if (!PyErr_Occurred())
                raise_msg("bounds: %s: expected (LO, HI) or 'LO:HI'", nm);
            rc = -1;
        } else if (text ? number_text(PyList_GET_ITEM(lh, 0), "bounds", nm, &lo) < 0 ||
                              number_text(PyList_GET_ITEM(lh, 1), "bounds", nm, &hi) < 0
                        : number_of(PyList_GET_ITEM(lh, 0), "bounds", nm, &lo) < 0 ||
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

const char identify_doc[] = PyDoc_STR(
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

PyObject *py_identify(PyObject *self, PyObject *args, PyObject *kw)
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
    int variant = (int)fo.variant;
    if (opt_choice(opso, "pso", parse_pso_variant, fes_pso_variant_name_of, &variant) < 0)
        return NULL;
    fo.variant = (fes_pso_variant)variant;
    if (fo.variant == FES_PSO_PAPER)
        fo.space = FES_FIT_SPACE_LINEAR;
    int space = (int)fo.space, refine = fo.refine_lm;
    if (opt_choice(ospace, "space", parse_fit_space, fes_fit_space_name, &space) < 0 ||
        opt_choice(orefine, "refine", fes_fit_refine_parse, fes_fit_refine_name, &refine) < 0)
        return NULL;
    fo.space = (fes_fit_space)space;
    fo.refine_lm = refine;
    fes_baseline base_kind;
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
    if (base_kind == FES_BASELINE_FIT) {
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
        int rc = fes_ident_add_record(id, rec.name_s[i], rec.train[i], PyArray_DATA(rec.t[i]),
                                      rec.force[i], (size_t)PyArray_DIM(rec.t[i], 0), &err);
        if (rc < 0) {
            raise_as(rc, &err, rec.name_s[i]);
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
        PyObject *e = Py_BuildValue("{s:O,s:O,s:n,s:N}", "file", rec.name[i], "train",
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

const char validate_doc[] = PyDoc_STR(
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

PyObject *py_validate(PyObject *self, PyObject *args, PyObject *kw)
{
    (void)self;
    static char *kwlist[] = {"model", "data", "baseline", NULL};
    PyObject *om, *odata, *obase = NULL;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "OO|$O", kwlist, &om, &odata, &obase))
        return NULL;
    fes_baseline base_kind;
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
    int src = FES_OK, stopped = 0;
    if (!pred) {
        PyErr_NoMemory();
        goto done;
    }
    nogil g;
    gil_release(&g);
    for (size_t i = 0; i < rec.n && !(stopped = gil_interrupted(&g)); i++) {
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
    gil_retake(&g);
    if (stopped)
        goto done;
    if (src < 0) {
        raise_as(src, &err, rec.name_s[bad_i]);
        goto done;
    }
    double sse_all = 0;
    size_t n_all = 0;
    PyObject *arr = PyList_New(0);
    for (size_t i = 0; arr && i < rec.n; i++) {
        const fes_fit_score *q = &sc[i];
        sse_all += q->mse * (double)q->n;
        n_all += q->n;
        PyObject *e = Py_BuildValue("{s:O,s:O,s:n,s:N,s:N,s:N,s:N,s:N,s:N,s:N,s:N}", "data",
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

