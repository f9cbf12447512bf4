/*
 * py_identify.c - fes.identify and fes.validate, with the fit options (free, fix, bounds).
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes_py.h"
#include "fes/motion.h"

/* Raise the library's message about a fit option as it stands (it names
 * the option through py_option_name). Returns -1. */
static int spec_error(const fes_error *err)
{
    raise_as(err->code ? err->code : FES_EINVAL, err, "");
    return -1;
}

/* fix: {name: number} or the command's "NAME=V,..." into s. */
static int fix_from(PyObject *o, fes_fit_spec *s)
{
    fes_error err;
    fes_error_clear(&err);
    if (!o || o == Py_None)
        return 0;
    if (PyUnicode_Check(o)) {
        const char *t = utf8_of(o, "fix");
        return !t ? -1 : fes_fit_spec_parse_fix(s, t, &err) < 0 ? spec_error(&err) : 0;
    }
    if (!PyDict_Check(o)) {
        PyErr_Format(PyExc_TypeError, "fix: expected a dict or a 'NAME=VALUE,...' string, not "
                     "%.100s", Py_TYPE(o)->tp_name);
        return -1;
    }
    PyObject *k, *v;
    Py_ssize_t pos = 0;
    while (PyDict_Next(o, &pos, &k, &v)) {
        const char *nm = utf8_of(k, "fix");
        double x;
        if (!nm || number_of(v, "fix", nm, &x) < 0)
            return -1;
        if (fes_fit_spec_fix(s, nm, x, &err) < 0)
            return spec_error(&err);
    }
    return 0;
}

/* free: 4, 5, 6, the command's "4" or "A,tau1,...", or a list of names. */
static int free_from(PyObject *o, fes_fit_spec *s)
{
    fes_error err;
    fes_error_clear(&err);
    if (!o || o == Py_None)
        return fes_fit_spec_free_count(s, 4, &err) < 0 ? spec_error(&err) : 0;
    if (PyLong_Check(o) && !PyBool_Check(o)) {
        int over;
        long k = PyLong_AsLongAndOverflow(o, &over);
        return fes_fit_spec_free_count(s, over ? -1 : k, &err) < 0 ? spec_error(&err) : 0;
    }
    if (PyUnicode_Check(o)) {
        const char *t = utf8_of(o, "free");
        return !t ? -1 : fes_fit_spec_parse_free(s, t, &err) < 0 ? spec_error(&err) : 0;
    }
    if (!PyList_Check(o) && !PyTuple_Check(o)) {
        PyErr_Format(PyExc_TypeError, "free: expected 4, 5, 6 or parameter names, not %.100s",
                     Py_TYPE(o)->tp_name);
        return -1;
    }
    for (Py_ssize_t j = 0; j < PySequence_Fast_GET_SIZE(o); j++) {
        const char *nm = utf8_of(PySequence_Fast_GET_ITEM(o, j), "free");
        if (!nm)
            return -1;
        if (fes_fit_spec_free_name(s, nm, &err) < 0)
            return spec_error(&err);
    }
    return 0;
}

/* bounds: {name: (lo, hi)} or the command's "NAME=LO:HI,...". */
static int bounds_from(PyObject *o, fes_fit_spec *s)
{
    fes_error err;
    fes_error_clear(&err);
    if (!o || o == Py_None)
        return 0;
    if (PyUnicode_Check(o)) {
        const char *t = utf8_of(o, "bounds");
        return !t ? -1 : fes_fit_spec_parse_bounds(s, t, &err) < 0 ? spec_error(&err) : 0;
    }
    if (!PyDict_Check(o)) {
        PyErr_Format(PyExc_TypeError, "bounds: expected a dict or a 'NAME=LO:HI,...' string, "
                     "not %.100s", Py_TYPE(o)->tp_name);
        return -1;
    }
    PyObject *k, *v;
    Py_ssize_t pos = 0;
    while (PyDict_Next(o, &pos, &k, &v)) {
        const char *nm = utf8_of(k, "bounds");
        if (!nm)
            return -1;
        if ((!PyList_Check(v) && !PyTuple_Check(v)) || PySequence_Fast_GET_SIZE(v) != 2) {
            PyErr_Format(PyExc_TypeError, "bounds: %s: expected (LO, HI), not %.100s", nm,
                         Py_TYPE(v)->tp_name);
            return -1;
        }
        double lo, hi;
        if (number_of(PySequence_Fast_GET_ITEM(v, 0), "bounds", nm, &lo) < 0 ||
            number_of(PySequence_Fast_GET_ITEM(v, 1), "bounds", nm, &hi) < 0)
            return -1;
        if (fes_fit_spec_bound(s, nm, lo, hi, &err) < 0)
            return spec_error(&err);
    }
    return 0;
}

const char identify_doc[] = PyDoc_STR(
"identify(data, *, model=None, free=4, fix=None, bounds=None, pso='constriction',\n"
"         runs=10, swarm=10, iters=100, seed=1, refine='lm', space=None, threads=0,\n"
"         fresh_ms=2000, dt=0, baseline=None, joint=None) -> dict\n"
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
"joint     'knee', a joint JSON file or a dict: identification from motion, as\n"
"          `fes identify --joint` (also for a model with a joint block): each\n"
"          recording is (t_ms, theta_deg [deg], train[, name]), the fit minimises\n"
"          the angle's MSE [deg^2] with the knee released at rest at its first\n"
"          sample: the muscle's parameters from a stimulated swing, or with\n"
"          free='damping,passive_scale' and a train without pulses ('rest:D')\n"
"          the joint's from a pendulum test; no baseline\n"
"\n"
"Returns the dict of `fes identify --json`: params, G [N^2], rmse [N], se, flags,\n"
"runs, mean, sd, ... (it reads back as a model); with a joint mse_deg2 [deg^2]\n"
"and rmse_deg [deg] instead of G and rmse. Releases the GIL; Ctrl-C stops it\n"
"within one iteration (KeyboardInterrupt).\n");

/* fes_fit on run_cancelable's worker thread */
typedef struct fit_call {
    fes_ident *id;
    const fes_fit_options *o;
    fes_fit_result *res;
    fes_error *err;
    int rc;
} fit_call;

static void fit_in_worker(void *v)
{
    fit_call *c = v;
    c->rc = fes_fit(c->id, c->o, c->res, c->err);
}

PyObject *py_identify(PyObject *self, PyObject *args, PyObject *kw)
{
    (void)self;
    static char *kwlist[] = {"data", "model", "free", "fix", "bounds", "pso", "runs", "swarm",
                             "iters", "seed", "refine", "space", "threads", "fresh_ms", "dt",
                             "baseline", "joint", NULL};
    PyObject *odata, *om = Py_None, *ofree = NULL, *ofix = NULL, *obounds = NULL, *opso = NULL,
             *oruns = NULL, *oswarm = NULL, *oiters = NULL, *oseed = NULL, *orefine = NULL,
             *ospace = NULL, *othreads = NULL, *ofresh = NULL, *odt = NULL, *obase = NULL;
    PyObject *oj = Py_None;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "O|$OOOOOOOOOOOOOOOO", kwlist, &odata, &om, &ofree,
                                     &ofix, &obounds, &opso, &oruns, &oswarm, &oiters, &oseed,
                                     &orefine, &ospace, &othreads, &ofresh, &odt, &obase, &oj))
        return NULL;
    fes_fit_options fo;
    fes_fit_options_init(&fo);
    double dt = 0.0;
    unsigned long long seed = fo.seed;
    if (opt_size(oruns, "runs", 1, FES_LIMIT_RUNS_MAX, &fo.runs) < 0 ||
        opt_size(oswarm, "swarm", 1, FES_LIMIT_SWARM_MAX, &fo.swarm) < 0 ||
        opt_size(oiters, "iters", 1, FES_LIMIT_ITERS_MAX, &fo.iters) < 0 || opt_u64(oseed, "seed", &seed) < 0 ||
        opt_size(othreads, "threads", 0, FES_LIMIT_THREADS_MAX, &fo.n_threads) < 0 ||
        opt_double(ofresh, "fresh_ms", 0, 1, &fo.fresh_ms) < 0 || opt_double(odt, "dt", 0, 1, &dt) < 0)
        return NULL;
    fo.seed = (unsigned long)seed;
    int variant = (int)fo.variant;
    if (opt_choice(opso, "pso", fes_pso_variant_name_of, &variant) < 0)
        return NULL;
    if (opso && opso != Py_None)
        fes_fit_options_set_variant(&fo, (fes_pso_variant)variant);
    int space = (int)fo.space, refine = fo.refine_lm;
    if (opt_choice(ospace, "space", fes_fit_space_name, &space) < 0 ||
        opt_choice(orefine, "refine", fes_fit_refine_name, &refine) < 0)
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
    if (joint_from(oj, &base) < 0)
        return NULL;
    /* the free set, fixes and bounds by the library's rules, in the
     * command's order */
    fes_fit_spec spec;
    fes_fit_spec_init(&spec, &base, py_option_name);
    if (fix_from(ofix, &spec) < 0 || free_from(ofree, &spec) < 0)
        return NULL;
    if (spec.n_free == 0 && base_kind != FES_BASELINE_FIT)
        return raise_msg("no free parameter left (every one is held by fix)");
    /* a model with a joint moves the knee: the recordings hold its angle */
    const int motion = base.has_joint;
    if (motion && base_kind != FES_BASELINE_NONE)
        return raise_msg("baseline is for force recordings; with a joint the recordings hold "
                         "the knee's angle");
    records rec;
    if (records_from(odata, base_kind, base_value, motion ? RECORDS_ANGLE : 0, &rec) < 0)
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
    if (bounds_from(obounds, &spec) < 0)
        goto done;
    if ((motion && fes_ident_set_observable(id, FES_IDENT_ANGLE, &err) < 0) ||
        fes_fit_spec_apply(&spec, base_kind == FES_BASELINE_FIT, id, &err) < 0 ||
        fes_ident_set_dt(id, dt, &err) < 0) {
        spec_error(&err);
        goto done;
    }
    for (size_t i = 0; i < rec.n; i++) {
        int rc = fes_ident_add_record(id, rec.name_s[i], rec.train[i], PyArray_DATA(rec.t[i]),
                                      rec.force[i], (size_t)PyArray_DIM(rec.t[i], 0), &err);
        if (rc < 0) {
            raise_as(rc, &err, rec.name_s[i]);
            goto done;
        }
    }
    fes_cancel cancel = 0;
    fo.cancel = &cancel; /* Ctrl-C stops the fit (run_cancelable) */
    fit_call call = {id, &fo, &res, &err, 0};
    double t0 = now_s();
    if (run_cancelable(fit_in_worker, &call, &cancel) < 0)
        goto done;
    double seconds = now_s() - t0;
    int frc = call.rc;
    if (frc < 0) {
        raise_fes(frc, &err);
        goto done;
    }
    if (!(root = PyDict_New()))
        goto done;
    int th_free = 0; /* a fitted release angle is every recording's */
    for (size_t k = 0; k < res.nfree; k++)
        th_free |= res.which[k] == FES_IP_THETA0;
    PyObject *data = PyList_New(0);
    for (size_t i = 0; data && i < rec.n; i++) {
        PyObject *e = Py_BuildValue("{s:O,s:O,s:n,s:N}", "file", rec.name[i], "train",
                                    rec.label[i], "n", (Py_ssize_t)PyArray_DIM(rec.t[i], 0),
                                    motion ? "theta0_deg" : "baseline_n",
                                    num(!motion ? rec.baseline_n[i]
                                        : th_free ? res.params.joint.theta0_deg
                                                  : fes_ident_theta0_deg(id, i)));
        if (!e || PyList_Append(data, e) < 0)
            Py_CLEAR(data);
        Py_XDECREF(e);
    }
    if (put(root, "data", data) < 0)
        goto fail;
    /* the rest is fes identify --json's, from the one place that writes it */
    json_t *jres = json_object();
    int jrc = motion ? fes_fit_motion_json(id, &fo, &res, seconds, jres)
                     : fes_fit_result_json(id, &fo, &res, seconds, jres);
    if (!motion && jrc == FES_OK && fo.refine_lm)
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
    static char *kwlist[] = {"model", "data", "baseline", "joint", NULL};
    PyObject *om, *odata, *obase = NULL, *oj = Py_None;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "OO|$OO", kwlist, &om, &odata, &obase, &oj))
        return NULL;
    fes_baseline base_kind;
    double base_value, offset;
    if (baseline_from(obase, 0, &base_kind, &base_value) < 0)
        return NULL;
    fes_params p;
    if (model_from(om, &p, &offset) < 0 || joint_from(oj, &p) < 0)
        return NULL;
    records rec;
    if (records_from(odata, base_kind, base_value, 1, &rec) < 0)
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
    gil_release(&g, 1);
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

