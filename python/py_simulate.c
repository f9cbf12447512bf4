/*
 * py_simulate.c - fes.simulate.
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes_py.h"

const char simulate_doc[] = PyDoc_STR(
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

PyObject *py_simulate(PyObject *self, PyObject *args, PyObject *kw)
{
    (void)self;
    static char *kwlist[] = {"model", "train", "sample_ms", "until_ms", "dt", "noise", "seed",
                             NULL};
    PyObject *om, *ot, *osample = NULL, *ou = Py_None, *odt = NULL, *on = NULL, *os = NULL;
    double sample = 1.0, until = (double)NAN, dt = 0.0, sigma = 0.0;
    unsigned long long seed = 1;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "OO|OO$OOO", kwlist, &om, &ot, &osample, &ou, &odt,
                                     &on, &os))
        return NULL;
    if (opt_double(osample, "sample_ms", 0, 0, &sample) < 0 ||
        opt_double(ou, "until_ms", 0, 1, &until) < 0 || opt_double(odt, "dt", 0, 1, &dt) < 0 ||
        opt_double(on, "noise", 0, 1, &sigma) < 0 || opt_u64(os, "seed", &seed) < 0)
        return NULL;
    if (sigma > FES_NOISE_SIGMA_MAX)
        return raise_msg("noise: %.9g must be <= %g N", sigma, FES_NOISE_SIGMA_MAX);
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
    int stopped = 0;
    nogil g;
    gil_release(&g);
    fes_sample row;
    while (!(stopped = gil_interrupted(&g)) && (rc = fes_run_next(&run, &row)) == FES_CONTINUE &&
           k < n) {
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
    gil_retake(&g);
    if (stopped)
        goto done;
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

