/*
 * py_simulate.c - fes.simulate.
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes_py.h"

const char simulate_doc[] = PyDoc_STR(
"simulate(model, train, sample_ms=1, until_ms=None, *, dt=0, noise=0, seed=1,\n"
"         joint=None, angle=None, i_ident=50) -> dict\n"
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
"joint     'knee', a joint JSON file or a dict (the joint block): the muscle\n"
"          drives a seated knee (docs/knee.md)\n"
"angle     [deg] the knee held at this angle (a model with an angle block,\n"
"          no joint); i_ident [mA] the current of alpha = 1 (veltink1992)\n"
"\n"
"Returns {'t_ms', 'cn', 'force_n'} float64 arrays (force in N), plus\n"
"'a_n_per_ms', 'tau1_ms', 'km' for a fatigue model, 'theta_deg', 'omega_deg_s',\n"
"'torque_nm' with a joint, 'a' (and 'mu') for veltink1992 (its 'cn' is 0).\n"
"Releases the GIL.\n");

PyObject *py_simulate(PyObject *self, PyObject *args, PyObject *kw)
{
    (void)self;
    static char *kwlist[] = {"model", "train", "sample_ms", "until_ms", "dt", "noise", "seed",
                             "joint", "angle", "i_ident", NULL};
    PyObject *om, *ot, *osample = NULL, *ou = Py_None, *odt = NULL, *on = NULL, *os = NULL;
    PyObject *oj = Py_None, *oa = Py_None, *oi = NULL;
    double sample = 1.0, until = (double)NAN, dt = 0.0, sigma = 0.0, angle = (double)NAN,
           i_ident = 50.0;
    unsigned long long seed = 1;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "OO|OO$OOOOOO", kwlist, &om, &ot, &osample, &ou,
                                     &odt, &on, &os, &oj, &oa, &oi))
        return NULL;
    if (opt_double(oa, "angle", -180, 1, &angle) < 0 || opt_double(oi, "i_ident", 0, 1, &i_ident) < 0)
        return NULL;
    if (opt_double(osample, "sample_ms", 0, 0, &sample) < 0 ||
        opt_double(ou, "until_ms", 0, 1, &until) < 0 || opt_double(odt, "dt", 0, 1, &dt) < 0 ||
        opt_double(on, "noise", 0, 1, &sigma) < 0 || opt_u64(os, "seed", &seed) < 0)
        return NULL;
    if (sigma > FES_LIMIT_NOISE_SD_MAX)
        return raise_msg("noise: %.9g must be <= %g N", sigma, FES_LIMIT_NOISE_SD_MAX);
    fes_params p;
    if (model_from(om, &p, NULL) < 0 || joint_from(oj, &p) < 0)
        return NULL;
    if (!isnan(angle) && (!p.has_angle || p.has_joint || !(angle <= 180)))
        return raise_msg("angle: %s", p.has_joint    ? "the knee's angle is a state of the joint"
                                      : !p.has_angle ? "the model does not depend on the angle"
                                                     : "must be within -180 and 180 deg");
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
    if (!isnan(angle))
        fes_sim_hold_angle(&run.sim, angle);
    fes_sim_set_i_ident(&run.sim, i_ident);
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
    const int jt = p.has_joint, velt = p.family == FES_FAMILY_VELTINK;
    double *th = NULL, *om_ = NULL, *tq = NULL, *va = NULL, *vmu = NULL;
    PyObject *ath = jt ? new_vec(n, &th) : NULL, *aom = jt ? new_vec(n, &om_) : NULL,
             *atq = jt ? new_vec(n, &tq) : NULL, *ava = velt ? new_vec(n, &va) : NULL,
             *amu = velt ? new_vec(n, &vmu) : NULL;
    PyObject *res = NULL;
    if (!at || !acn || !af || (fat && (!aa || !atau || !akm)) ||
        (jt && (!ath || !aom || !atq)) || (velt && (!ava || !amu)))
        goto done;
    size_t k = 0;
    int stopped = 0;
    nogil g;
    gil_release(&g, 64);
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
        if (jt) {
            th[k] = row.theta_deg;
            om_[k] = row.omega_deg_s;
            tq[k] = row.torque_nm;
        }
        if (velt) {
            va[k] = row.act;
            vmu[k] = row.mu;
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
    if (res && jt &&
        (PyDict_SetItemString(res, "theta_deg", ath) < 0 ||
         PyDict_SetItemString(res, "omega_deg_s", aom) < 0 ||
         PyDict_SetItemString(res, "torque_nm", atq) < 0))
        Py_CLEAR(res);
    if (res && velt &&
        (PyDict_SetItemString(res, "a", ava) < 0 ||
         (p.has_riener && PyDict_SetItemString(res, "mu", amu) < 0)))
        Py_CLEAR(res);
done:
    Py_XDECREF(ath);
    Py_XDECREF(aom);
    Py_XDECREF(atq);
    Py_XDECREF(ava);
    Py_XDECREF(amu);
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

