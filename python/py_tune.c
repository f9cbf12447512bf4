/*
 * py_tune.c - fes.tune: PSO on the PID gains.
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes_py.h"

const char tune_doc[] = PyDoc_STR(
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

PyObject *py_tune(PyObject *self, PyObject *args, PyObject *kwin)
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

