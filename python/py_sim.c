/*
 * py_sim.c - fes.Sim, a muscle stepped by hand.
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes_py.h"

typedef struct {
    PyObject_HEAD
    fes_sim sim;
} SimObject;

const char sim_doc[] = PyDoc_STR(
"Sim(model, dt=0)\n"
"\n"
"One simulated muscle for custom loops: advance(t_ms) integrates to an absolute\n"
"time [ms], pulse(scale) delivers a pulse of calcium scale alpha (or\n"
"pulse(current_ma=I) through the model's recruitment curve), and force [N], cn,\n"
"t_ms [ms] and stim [1/ms] read the state. dt is the largest internal step\n"
"[ms] (0: the default). reset() goes back to rest at 0 ms.\n");

static int Sim_init(SimObject *self, PyObject *args, PyObject *kw)
{
    static char *kwlist[] = {"model", "dt", NULL};
    PyObject *om;
    double dt = 0;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "O|d", kwlist, &om, &dt))
        return -1;
    fes_params p;
    if (model_from(om, &p, NULL) < 0)
        return -1;
    fes_error err;
    fes_error_clear(&err);
    int rc = fes_sim_init(&self->sim, &p, dt, &err);
    if (rc < 0) {
        raise_fes(rc, &err);
        return -1;
    }
    return 0;
}

static PyObject *Sim_advance(SimObject *self, PyObject *arg)
{
    double t = PyFloat_AsDouble(arg);
    if (t == -1.0 && PyErr_Occurred())
        return NULL;
    if (!isfinite(t) || t < fes_sim_time(&self->sim))
        return raise_msg("advance: t_ms = %.17g is before the current time %.17g ms or not "
                         "finite (t_ms is absolute)",
                         t, fes_sim_time(&self->sim));
    int rc = fes_sim_advance(&self->sim, t);
    if (rc < 0)
        return raise_msg("advance: the state became non-finite at %.17g ms (parameters too "
                         "extreme)", fes_sim_time(&self->sim));
    return PyFloat_FromDouble(fes_sim_force(&self->sim));
}

static PyObject *Sim_pulse(SimObject *self, PyObject *args, PyObject *kw)
{
    static char *kwlist[] = {"scale", "width_us", "current_ma", NULL};
    PyObject *os = Py_None, *ow = Py_None, *oc = Py_None;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "|OOO", kwlist, &os, &ow, &oc))
        return NULL;
    double w = 0;
    if (ow != Py_None && opt_double(ow, "width_us", 0, 1, &w) < 0)
        return NULL;
    int rc;
    if (oc != Py_None) {
        if (os != Py_None)
            return raise_msg("pulse: give scale or current_ma, not both");
        double c = PyFloat_AsDouble(oc);
        if (c == -1.0 && PyErr_Occurred())
            return NULL;
        if (!self->sim.p.has_recruitment)
            return raise_msg("pulse: current_ma needs a model with a recruitment curve");
        if (!isfinite(c) || c < 0)
            return raise_msg("pulse: current_ma = %.17g must be finite and >= 0 mA", c);
        rc = fes_sim_pulse_current(&self->sim, c);
    } else {
        double s = os == Py_None ? 1.0 : PyFloat_AsDouble(os);
        if (s == -1.0 && PyErr_Occurred())
            return NULL;
        rc = fes_sim_pulse(&self->sim, s);
        if (rc < 0)
            return raise_msg("pulse: scale = %.17g must be finite and >= 0, and one pulse at a "
                             "time (%.17g ms)", s, fes_sim_time(&self->sim));
    }
    if (rc < 0)
        return raise_msg("pulse: refused at %.17g ms (a second pulse at the same time?)",
                         fes_sim_time(&self->sim));
    Py_RETURN_NONE;
}

static PyObject *Sim_reset(SimObject *self, PyObject *unused)
{
    (void)unused;
    fes_sim_reset(&self->sim);
    Py_RETURN_NONE;
}

static PyObject *Sim_force(SimObject *self, void *c) { (void)c; return PyFloat_FromDouble(fes_sim_force(&self->sim)); }
static PyObject *Sim_cn(SimObject *self, void *c) { (void)c; return PyFloat_FromDouble(fes_sim_cn(&self->sim)); }
static PyObject *Sim_t(SimObject *self, void *c) { (void)c; return PyFloat_FromDouble(fes_sim_time(&self->sim)); }
static PyObject *Sim_stim(SimObject *self, void *c) { (void)c; return PyFloat_FromDouble(fes_sim_stim(&self->sim)); }
static PyObject *Sim_pulses(SimObject *self, void *c) { (void)c; return PyLong_FromSize_t(self->sim.n_pulses); }

static PyMethodDef Sim_methods[] = {
    {"advance", (PyCFunction)Sim_advance, METH_O,
     "advance(t_ms) -> float: integrate to the absolute time t_ms [ms]; returns the force [N]"},
    {"pulse", (PyCFunction)(void (*)(void))Sim_pulse, METH_VARARGS | METH_KEYWORDS,
     "pulse(scale=1, width_us=None, current_ma=None): a pulse now, of calcium scale alpha "
     "[-] (or of current_ma [mA] through the recruitment curve); width_us [us] is ignored by "
     "a model without a width block"},
    {"reset", (PyCFunction)Sim_reset, METH_NOARGS, "reset(): back to rest at 0 ms"},
    {NULL, NULL, 0, NULL}};

static PyGetSetDef Sim_getset[] = {
    {"force", (getter)Sim_force, NULL, "force [N] now", NULL},
    {"cn", (getter)Sim_cn, NULL, "C_N [-] now", NULL},
    {"t_ms", (getter)Sim_t, NULL, "current time [ms]", NULL},
    {"stim", (getter)Sim_stim, NULL, "stimulus u*(t) of Eq. 11 [1/ms]", NULL},
    {"n_pulses", (getter)Sim_pulses, NULL, "pulses delivered so far", NULL},
    {NULL, NULL, NULL, NULL, NULL}};

PyTypeObject SimType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "fes.Sim",
    .tp_basicsize = sizeof(SimObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = sim_doc,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Sim_init,
    .tp_methods = Sim_methods,
    .tp_getset = Sim_getset,
};

