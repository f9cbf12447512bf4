/*
 * py_control.c - fes.control: the PID or the NMPC on a simulated muscle.
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes_py.h"

const char control_doc[] = PyDoc_STR(
"control(model, gains, period_ms, ref, *, alpha_max=None, alpha_min=0,\n"
"        anti_windup='clamp', kb=1, derivative='measurement', integral='sum',\n"
"        i_ident=50, i_max=130, rate_max=0, soft_start=0, delay=0, noise=0, dt=0,\n"
"        seed=1, volts_per_ma=None, pulse_width=500, controller='pid', horizon=None,\n"
"        plant=None, w_rate=None, w_effort=0, joint=None, ref_angle=False,\n"
"        angle_min=0) -> dict\n"
"\n"
"A closed-loop session on a muscle model, as `fes control`: the PID, or with\n"
"controller='nmpc' the predictive controller (docs/nmpc.md).\n"
"\n"
"gains      (Kp, Ki, Kd) [alpha per N, per pulse], a dict with Kp, Ki, Kd (a tune\n"
"           result), 'KP,KI,KD' or a gain file; None with controller='nmpc'\n"
"horizon    the NMPC's horizon [pulses], 1 to 200; w_rate, w_effort its weights [N^2]\n"
"           (with ref_angle=True deg^2); unset, the loop's defaults: 10 pulses and\n"
"           1 N^2, with ref_angle=True the pulses of 450 ms and 100 deg^2\n"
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

PyObject *py_control(PyObject *self, PyObject *args, PyObject *kwin)
{
    (void)self;
    static char *kwlist[] = {"model", "gains", "period_ms", "ref", "seed", "volts_per_ma",
                             "pulse_width", "controller", "horizon", "plant", "w_rate",
                             "w_effort", NULL};
    PyObject *loopkw, *kw = split_loop_kw(kwin, &loopkw);
    if (!kw)
        return NULL;
    PyObject *oj = joint_take(kw); /* the muscle's knee, and the plant's */
    PyObject *oangle = kw_take(kw, "ref_angle"), *oamin = kw_take(kw, "angle_min");
    PyObject *res = NULL, *om = NULL, *og = Py_None, *oref = NULL, *os = NULL, *ov = NULL, *ow = NULL;
    PyObject *oplant = NULL, *octl = NULL, *ohor = NULL, *operiod = NULL, *owr = NULL,
             *owe = NULL;
    fes_params p;
    fes_control_options o;
    fes_ref *ref = NULL;
    fes_control *ctl = NULL;
    fes_loop_spec spec;
    fes_loop_spec_init(&spec);
    int law = (int)spec.controller;
    double width = FES_LIMIT_WIDTH_DEFAULT_US, volts = (double)NAN;
    unsigned long long seed = 1;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "OOOO|$OOOOOOOO", kwlist, &om, &og, &operiod,
                                     &oref, &os, &ov, &ow, &octl, &ohor, &oplant, &owr, &owe) ||
        opt_double(operiod, "period_ms", 0, 0, &spec.period_ms) < 0 ||
        opt_choice(octl, "controller", fes_control_law_name, &law) < 0 ||
        opt_size(ohor, "horizon", 1, FES_LIMIT_HORIZON_MAX, &spec.horizon) < 0 ||
        opt_double(owr, "w_rate", 0, 1, &spec.w_rate) < 0 ||
        opt_double(owe, "w_effort", 0, 1, &spec.w_effort) < 0 ||
        opt_u64(os, "seed", &seed) < 0 || opt_double(ov, "volts_per_ma", 0, 0, &volts) < 0 ||
        opt_double(ow, "pulse_width", 0, 0, &width) < 0)
        goto done;
    int nmpc = law == FES_CONTROL_LAW_NMPC;
    if (!nmpc && ((owr && owr != Py_None) || (owe && owe != Py_None))) {
        raise_msg("%s is a weight of controller='nmpc'", owr && owr != Py_None ? "w_rate"
                                                                                : "w_effort");
        goto done;
    }
    if (og == Py_None && !nmpc) {
        raise_msg("gains: needed by the PID (only the NMPC runs without gains)");
        goto done;
    }
    spec.controller = (fes_control_law_kind)law;
    /* as the command: the loop's options with the default width, then the
     * width of --pulse-width */
    spec.pulse_width_us = FES_LIMIT_WIDTH_DEFAULT_US;
    if (model_from(om, &p, NULL) < 0 || joint_from(oj, &p) < 0 ||
        loop_from(loopkw, &p, &spec, &o) < 0 || angle_loop_from(oangle, oamin, &o) < 0 ||
        (og != Py_None && gains_from(og, &o.gains) < 0))
        goto done;
    if (oplant && oplant != Py_None) {
        if (model_from(oplant, &o.plant, NULL) < 0 || joint_from(oj, &o.plant) < 0)
            goto done;
        o.has_plant = 1;
    }
    {
        /* the NMPC's horizon and rate weight not given: the loop's (the angle's) */
        size_t hd;
        double wd;
        fes_control_nmpc_defaults(&o, &hd, &wd);
        if (!ohor || ohor == Py_None)
            o.horizon = hd;
        if (!owr || owr == Py_None)
            o.w_rate = wd;
    }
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
    double *th = NULL;
    PyObject *ath = o.angle ? new_vec(ns, &th) : NULL;
    int ok = !o.angle || ath != NULL;
    for (int i = 0; i < 14; i++)
        ok &= arr[i] != NULL;
    double *dec = PyMem_RawMalloc((np ? np : 1) * sizeof *dec); /* [us] per decision */
    if (!dec && ok) {
        PyErr_NoMemory();
        ok = 0;
    }
    double t_bad = 0;
    int stopped = 0;
    if (ok) {
        size_t js = 0, jp = 0;
        nogil g;
        gil_release(&g, 64);
        fes_control_event ev;
        while (!(stopped = gil_interrupted(&g)) && (rc = fes_control_next(ctl, &ev)) == FES_CONTINUE) {
            if (ev.kind == FES_CONTROL_EVENT_SAMPLE && js < ns) {
                const fes_control_sample *s = &ev.sample;
                t_bad = s->t_ms;
                st[js] = s->t_ms;
                sr[js] = s->ref_n;
                sf[js] = s->force_n;
                if (th)
                    th[js] = s->theta_deg;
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
        gil_retake(&g);
        ok = !stopped;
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
                         put(settings, "controller",
                             PyUnicode_FromString(fes_control_law_name(law))) < 0 ||
                         put(settings, "horizon", nmpc ? PyLong_FromSize_t(o.horizon)
                                                       : Py_NewRef(Py_None)) < 0 ||
                         put(settings, "w_rate", nmpc ? PyFloat_FromDouble(o.w_rate)
                                                      : Py_NewRef(Py_None)) < 0 ||
                         put(settings, "w_effort", nmpc ? PyFloat_FromDouble(o.w_effort)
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
        if (!bad && o.angle)
            bad = PyDict_SetItemString(res, "theta_deg", ath) < 0 || angle_names_py(res) < 0;
        if (bad)
            Py_CLEAR(res);
    }
    Py_XDECREF(ath);
    for (int i = 0; i < 14; i++)
        Py_XDECREF(arr[i]);
    PyMem_RawFree(dec);
done:
    fes_control_free(ctl);
    fes_ref_free(ref);
    Py_XDECREF(oj);
    Py_XDECREF(oangle);
    Py_XDECREF(oamin);
    Py_DECREF(loopkw);
    Py_DECREF(kw);
    return res;
}

