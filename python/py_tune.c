/*
 * py_tune.c - fes.tune: PSO on the PID gains.
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes_py.h"

const char tune_doc[] = PyDoc_STR(
"tune(model, period_ms, refs, *, runs=1, swarm=10, iters=100, seed=1, pso='ldiw',\n"
"     bounds=None, effort=0, threads=1, noise_seed=seed, refine=None, refine_evals=300,\n"
"     joint=None, ref_angle=False, angle_min=0, <the loop options of control>)\n"
"     -> dict\n"
"\n"
"Tune the PID gains with PSO on closed-loop scenarios, as `fes tune`.\n"
"\n"
"refs      a REF string or a list of them (or dicts t_ms, ref_n): the mean of\n"
"          their tracking MSEs (Eq. 10, 1 ms grid) is minimised\n"
"bounds    {'Kp': (lo, hi), ...} or 'Kp=LO:HI,...' [alpha per N, per pulse]\n"
"effort    W [N^2]: adds W * mean(alpha^2) to each reference's MSE\n"
"threads   threads evaluating the swarm (0: all cores; same result)\n"
"ref_angle True: tune the knee's angle loop (needs joint='knee' or a model with a\n"
"          joint): refs in degrees, bounds by default the angle loop's box (Kp\n"
"          0-0.02, Ki 0-0.01, Kd 0-0.3 per deg), the result's mse_deg2 [deg^2]\n"
"          (every mse, rmse, iae as fes tune --ref-angle names them)\n"
"angle_min [deg] the angle loop's hard stop (fes control's angle_min)\n"
"refine    'nm' (Nelder-Mead polish of the best of the PSO, SIMC and ZN gains;\n"
"          the default) or 'none' (the PSO alone; the default with pso='paper')\n"
"\n"
"Returns the dict of `fes tune --json`: Kp, Ki, Kd, mse [N^2], cost, effort,\n"
"mse_per_ref, on_bound, runs, mean, sd, table1, baseline, refs, bounds, pso,\n"
"settings, model. It reads back as gains in fes.control. Releases the GIL;\n"
"Ctrl-C stops it within one iteration (KeyboardInterrupt).\n");

/* bounds: "Kp=LO:HI,..." or {"Kp": (LO, HI), ...}, read by the library's
 * parser (a dict written out as its text), so the command's rules and
 * messages hold. */
static int bounds_from(PyObject *o, double *lb, double *ub)
{
    if (!o || o == Py_None)
        return 0;
    PyObject *text = NULL;
    if (PyDict_Check(o)) {
        PyObject *k, *v, *parts = PyList_New(0);
        Py_ssize_t pos = 0;
        while (parts && PyDict_Next(o, &pos, &k, &v)) {
            int d = -1;
            for (int i = 0; PyUnicode_Check(k) && i < FES_TUNE_DIM; i++)
                if (PyUnicode_CompareWithASCIIString(k, fes_tune_gain_name(i)) == 0)
                    d = i;
            PyObject *lh = d >= 0 && (PyList_Check(v) || PyTuple_Check(v)) ? PySequence_List(v)
                                                                             : NULL;
            double x[2];
            const char *ks = d < 0 ? utf8_of(k, "bounds") : NULL;
            if (d < 0) {
                if (ks)
                    raise_msg("bounds: '%s' is not Kp, Ki or Kd", ks);
            } else if (!lh || PyList_GET_SIZE(lh) != 2) {
                if (!PyErr_Occurred())
                    PyErr_Format(PyExc_TypeError, "bounds: %s: expected (LO, HI), not %.100s",
                                 fes_tune_gain_name(d), Py_TYPE(v)->tp_name);
            } else if (number_of(PyList_GET_ITEM(lh, 0), "bounds", fes_tune_gain_name(d),
                                 &x[0]) == 0 &&
                       number_of(PyList_GET_ITEM(lh, 1), "bounds", fes_tune_gain_name(d),
                                 &x[1]) == 0) {
                char *lo = PyOS_double_to_string(x[0], 'r', 0, 0, NULL),
                     *hi = lo ? PyOS_double_to_string(x[1], 'r', 0, 0, NULL) : NULL;
                PyObject *piece = hi ? PyUnicode_FromFormat("%s=%s:%s", fes_tune_gain_name(d),
                                                            lo, hi)
                                     : PyErr_NoMemory();
                PyMem_Free(lo);
                PyMem_Free(hi);
                if (piece && PyList_Append(parts, piece) == 0) {
                    Py_DECREF(piece);
                    Py_DECREF(lh);
                    continue;
                }
                Py_XDECREF(piece);
            }
            Py_XDECREF(lh);
            Py_CLEAR(parts);
        }
        PyObject *comma = parts ? PyUnicode_FromString(",") : NULL;
        text = comma ? PyUnicode_Join(comma, parts) : NULL;
        Py_XDECREF(comma);
        Py_XDECREF(parts);
        if (!text)
            return -1;
        if (PyUnicode_GetLength(text) == 0) {
            Py_DECREF(text);
            return 0; /* an empty dict: the default bounds */
        }
    } else if (PyUnicode_Check(o)) {
        text = Py_NewRef(o);
    } else {
        PyErr_Format(PyExc_TypeError, "bounds: expected a dict or a 'Kp=LO:HI,...' string, not "
                     "%.100s", Py_TYPE(o)->tp_name);
        return -1;
    }
    const char *s = utf8_of(text, "bounds");
    fes_error err;
    fes_error_clear(&err);
    int rc = s ? fes_tune_bounds_parse(s, lb, ub, &err) : FES_EINVAL;
    if (s && rc < 0)
        raise_msg("bounds: %s", err.msg);
    Py_DECREF(text);
    return rc < 0 ? -1 : 0;
}

/* fes_tune_run and its JSON on run_cancelable's worker thread */
typedef struct tune_call {
    fes_tune *t;
    const fes_params *p;
    const fes_control_options *ctl;
    const fes_tune_options *o;
    fes_pso_variant v;
    unsigned long long seed;
    const char *const *names;
    int rc;
    json_t *json;
} tune_call;

static void tune_in_worker(void *v)
{
    tune_call *c = v;
    fes_tune_result tr;
    double t0 = now_s();
    c->rc = fes_tune_run(c->t, &tr);
    double elapsed = now_s() - t0;
    /* fes tune --json's, from the one place that writes it */
    c->json = c->rc < 0 ? NULL
                        : fes_tune_result_json(c->t, &tr, c->p, c->ctl, c->o, c->v, c->seed,
                                               elapsed, c->names, NULL);
}

PyObject *py_tune(PyObject *self, PyObject *args, PyObject *kwin)
{
    (void)self;
    static char *kwlist[] = {"model", "period_ms", "refs", "runs", "swarm", "iters", "seed", "pso",
                             "bounds", "effort", "threads", "noise_seed", "refine",
                             "refine_evals", NULL};
    PyObject *loopkw, *kw = split_loop_kw(kwin, &loopkw), *res = NULL;
    if (!kw)
        return NULL;
    PyObject *oj = joint_take(kw);
    PyObject *oangle = kw_take(kw, "ref_angle"), *oamin = kw_take(kw, "angle_min");
    PyObject *om, *orefs, *oruns = NULL, *oswarm = NULL, *oiters = NULL, *oseed = NULL,
                          *opso = NULL, *obounds = NULL, *oeffort = NULL, *othreads = NULL,
                          *onseed = NULL, *orefine = NULL, *orevals = NULL, *reflist = NULL,
                          *operiod = NULL;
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
    if (!PyArg_ParseTupleAndKeywords(args, kw, "OOO|$OOOOOOOOOOO", kwlist, &om, &operiod,
                                                &orefs, &oruns, &oswarm, &oiters, &oseed, &opso,
                                                &obounds, &oeffort, &othreads, &onseed,
                                                &orefine, &orevals))
        goto done;
    if (opt_double(operiod, "period_ms", 0, 0, &period) < 0 ||
        opt_size(orevals, "refine_evals", 1, FES_LIMIT_ITERS_MAX, &to.refine_evals) < 0)
        goto done;
    if (opt_size(oruns, "runs", 1, FES_LIMIT_RUNS_MAX, &to.runs) < 0 ||
        opt_size(oswarm, "swarm", 1, FES_LIMIT_SWARM_MAX, &to.swarm) < 0 ||
        opt_size(oiters, "iters", 1, FES_LIMIT_ITERS_MAX, &to.pso.max_iter) < 0 ||
        opt_u64(oseed, "seed", &seed) < 0 || opt_double(oeffort, "effort", 0, 1, &to.effort_weight) < 0 ||
        opt_size(othreads, "threads", 0, FES_LIMIT_THREADS_MAX, &threads) < 0)
        goto done;
    nseed = seed; /* as fes tune: the noise's seed is seed's unless given */
    if (opt_u64(onseed, "noise_seed", &nseed) < 0)
        goto done;
    int variant = FES_PSO_LDIW;
    if (opt_choice(opso, "pso", fes_pso_variant_name_of, &variant) < 0)
        goto done;
    fes_pso_variant v = (fes_pso_variant)variant;
    to.pso.seed = (unsigned long)seed;
    to.pso.n_threads = threads;
    fes_tune_options_set_variant(&to, v); /* the variant's defaults, refine's among them */
    /* the angle loop's keywords, then its own search box under what bounds
     * names, as fes tune --ref-angle */
    fes_control_options angle;
    memset(&angle, 0, sizeof angle);
    if (angle_loop_from(oangle, oamin, &angle) < 0)
        goto done;
    if (angle.angle)
        fes_tune_options_angle(&to);
    if (opt_choice(orefine, "refine", fes_tune_refine_name, &to.refine) < 0 ||
        bounds_from(obounds, to.lb, to.ub) < 0)
        goto done;
    fes_loop_spec spec;
    fes_loop_spec_init(&spec);
    spec.period_ms = period;
    spec.pulse_width_us = FES_LIMIT_WIDTH_DEFAULT_US;
    if (model_from(om, &p, NULL) < 0 || joint_from(oj, &p) < 0 ||
        loop_from(loopkw, &p, &spec, &ctl) < 0)
        goto done;
    ctl.noise_seed = nseed;
    ctl.angle = angle.angle;
    ctl.angle_min_deg = angle.angle_min_deg;
    if (PyUnicode_Check(orefs) || PyDict_Check(orefs))
        reflist = Py_BuildValue("[O]", orefs);
    else if (PyList_Check(orefs) || PyTuple_Check(orefs))
        reflist = PySequence_List(orefs);
    else
        PyErr_Format(PyExc_TypeError, "refs: expected a REF string, a dict of arrays or a list "
                     "of them, not %.100s", Py_TYPE(orefs)->tp_name);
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
    fes_cancel cancel = 0;
    to.pso.cancel = &cancel; /* Ctrl-C stops the tuning (run_cancelable) */
    int rc = fes_tune_set(tune, &p, (const fes_ref *const *)refs, n_refs, &ctl, &to, &err);
    if (rc < 0) {
        raise_fes(rc, &err);
        goto done;
    }
    /* the references' SPEC strings (None for arrays), for the result */
    const char *names[MAX_REFS];
    for (size_t r = 0; r < n_refs; r++) {
        PyObject *o = PyList_GET_ITEM(reflist, (Py_ssize_t)r);
        names[r] = PyUnicode_Check(o) ? utf8_of(o, "refs") : NULL;
        if (PyUnicode_Check(o) && !names[r])
            goto done;
    }
    tune_call call = {tune, &p, &ctl, &to, v, seed, names, 0, NULL};
    if (run_cancelable(tune_in_worker, &call, &cancel) < 0)
        goto done;
    if (call.rc < 0)
        raise_fes(call.rc, NULL);
    else
        res = call.json ? json_to_py(call.json) : PyErr_NoMemory();
    if (res && ctl.angle && angle_names_deep(res) < 0)
        Py_CLEAR(res);
    json_decref(call.json);
done:
    Py_XDECREF(oj);
    Py_XDECREF(oangle);
    Py_XDECREF(oamin);
    Py_XDECREF(reflist);
    fes_tune_free(tune);
    for (size_t r = 0; r < MAX_REFS; r++)
        fes_ref_free(refs[r]);
    Py_DECREF(loopkw);
    Py_DECREF(kw);
    return res;
}

