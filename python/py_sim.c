/*
 * py_sim.c - fes.Sim, a muscle stepped by hand.
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes_py.h"

typedef struct {
    PyObject_HEAD
    int ready; /* 0 until __init__ succeeds (Sim.__new__(Sim) alone gives 0) */
    int busy;  /* 1 while a long advance runs with the GIL released */
    fes_sim sim;
} SimObject;

/* The longest span advance integrates between two looks for Ctrl-C [ms]:
 * well under a millisecond of work. Shorter spans take one library call
 * with the GIL held (about a microsecond); longer ones go in pieces of it
 * with the GIL released, so other threads run meanwhile. */
#define SIM_CHUNK_MS 1e4

static const char sim_doc[] = PyDoc_STR(
"Sim(model, dt=0, *, joint=None)\n"
"\n"
"One simulated muscle for custom loops: advance(t_ms) integrates to an absolute\n"
"time [ms], pulse(scale) delivers a pulse of calcium scale alpha (or\n"
"pulse(current_ma=I) through the model's recruitment curve, or Veltink's input;\n"
"with a width block,\n"
"as ding2007, pulse(scale, width_us=W) of phase width W [us]), and force [N], cn,\n"
"t_ms [ms] and stim [1/ms] read the state. dt is the largest internal step\n"
"[ms] (0: the default). reset() goes back to rest at 0 ms.\n"
"With joint='knee' (or a model with a joint block) the muscle drives the knee:\n"
"theta_deg [deg], omega_deg_s [deg/s] and torque_nm [N m] read it. activation\n"
"and fitness read Veltink's family's states; hold_angle(theta_deg) holds a\n"
"model with an angle factor (marion2009) at an angle.\n");

/* 0, or -1 with fes.Error for a Sim whose __init__ never ran or that a
 * long advance in another thread is using. */
static int ready(const SimObject *self)
{
    if (self->busy) {
        raise_msg("Sim: in use by a long advance in another thread");
        return -1;
    }
    if (self->ready)
        return 0;
    raise_msg("Sim: not set up (made without __init__): make one with fes.Sim(model)");
    return -1;
}

static int Sim_init(SimObject *self, PyObject *args, PyObject *kw)
{
    static char *kwlist[] = {"model", "dt", "joint", NULL};
    PyObject *om, *odt = NULL, *oj = Py_None;
    double dt = 0;
    if (self->busy) {
        raise_msg("Sim: in use by a long advance in another thread");
        return -1;
    }
    if (!PyArg_ParseTupleAndKeywords(args, kw, "O|O$O", kwlist, &om, &odt, &oj) ||
        opt_double(odt, "dt", 0, 1, &dt) < 0)
        return -1;
    fes_params p;
    if (model_from(om, &p, NULL) < 0 || joint_from(oj, &p) < 0)
        return -1;
    fes_error err;
    fes_error_clear(&err);
    fes_sim sim; /* a failed __init__ leaves a set-up Sim as it was */
    int rc = fes_sim_init(&sim, &p, dt, &err);
    if (rc < 0) {
        raise_fes(rc, &err);
        return -1;
    }
    self->sim = sim;
    self->ready = 1;
    return 0;
}

static PyObject *Sim_advance(SimObject *self, PyObject *arg)
{
    double t;
    if (ready(self) < 0 || number_of(arg, "advance", "t_ms", &t) < 0)
        return NULL;
    double now = fes_sim_time(&self->sim);
    if (!isfinite(t) || t < now)
        return raise_msg("advance: t_ms = %.9g is before the current time %.9g ms or not "
                         "finite (t_ms is absolute)", t, now);
    if (t > FES_LIMIT_TIME_MAX_MS)
        return raise_msg("advance: t_ms = %.9g is beyond %.9g ms, the longest simulation", t,
                         FES_LIMIT_TIME_MAX_MS);
    /* a long span in pieces, Ctrl-C heard between them; a call that
     * raises leaves the muscle where it was */
    fes_sim before = self->sim;
    int rc = FES_OK, stopped = 0;
    if (t - now <= SIM_CHUNK_MS) {
        rc = fes_sim_advance(&self->sim, t);
    } else {
        self->busy = 1;
        while (rc == FES_OK && !stopped && fes_sim_time(&self->sim) < t) {
            double next = fmin(t, fes_sim_time(&self->sim) + SIM_CHUNK_MS);
            Py_BEGIN_ALLOW_THREADS
            rc = fes_sim_advance(&self->sim, next);
            Py_END_ALLOW_THREADS
            stopped = PyErr_CheckSignals() < 0;
        }
        self->busy = 0;
    }
    if (stopped) {
        self->sim = before;
        return NULL;
    }
    if (rc < 0) {
        double bad = fes_sim_time(&self->sim);
        self->sim = before;
        return raise_msg("advance: the state became non-finite at %.9g ms (parameters too "
                         "extreme)", bad);
    }
    return PyFloat_FromDouble(fes_sim_force(&self->sim));
}

static PyObject *Sim_pulse(SimObject *self, PyObject *args, PyObject *kw)
{
    static char *kwlist[] = {"scale", "width_us", "current_ma", NULL};
    PyObject *os = Py_None, *ow = Py_None, *oc = Py_None;
    if (ready(self) < 0 || !PyArg_ParseTupleAndKeywords(args, kw, "|OOO", kwlist, &os, &ow, &oc))
        return NULL;
    const fes_params *p = &self->sim.p;
    double w = (double)NAN, scale = 1.0, c = 0;
    if (ow != Py_None && opt_double(ow, "width_us", 0, 1, &w) < 0)
        return NULL;
    if (p->has_width && isnan(w))
        return raise_msg("pulse: width_us is needed: the model's A depends on the pulse width");
    if (oc != Py_None) {
        if (os != Py_None)
            return raise_msg("pulse: give scale or current_ma, not both");
        if (number_of(oc, "pulse", "current_ma", &c) < 0)
            return NULL;
        if (!isfinite(c) || c < 0)
            return raise_msg("pulse: current_ma = %.9g must be finite and >= 0 mA", c);
        if (p->family == FES_FAMILY_VELTINK) {
            /* Veltink's activation is driven by the current itself */
            if (fes_sim_pulse_current(&self->sim, c) < 0)
                return raise_msg("pulse: refused at %.9g ms (a second pulse at the same "
                                 "time?)", fes_sim_time(&self->sim));
            Py_RETURN_NONE;
        }
        if (!p->has_recruitment)
            return raise_msg("pulse: current_ma needs a model with a recruitment curve (or "
                             "Veltink's family)");
        scale = fes_recruit_lambda(&p->recruitment, c);
    } else if (os != Py_None && number_of(os, "pulse", "scale", &scale) < 0) {
        return NULL;
    }
    if (!(isfinite(scale) && scale >= 0))
        return raise_msg("pulse: scale = %.9g must be finite and >= 0", scale);
    if (fes_sim_pulse_w(&self->sim, scale, w) < 0)
        return raise_msg("pulse: refused at %.9g ms (a second pulse at the same time?)",
                         fes_sim_time(&self->sim));
    Py_RETURN_NONE;
}

static PyObject *Sim_reset(SimObject *self, PyObject *unused)
{
    (void)unused;
    if (ready(self) < 0)
        return NULL;
    fes_sim_reset(&self->sim);
    Py_RETURN_NONE;
}

static PyObject *Sim_force(SimObject *self, void *c)
{
    (void)c;
    return ready(self) < 0 ? NULL : PyFloat_FromDouble(fes_sim_force(&self->sim));
}

static PyObject *Sim_cn(SimObject *self, void *c)
{
    (void)c;
    return ready(self) < 0 ? NULL : PyFloat_FromDouble(fes_sim_cn(&self->sim));
}

static PyObject *Sim_t(SimObject *self, void *c)
{
    (void)c;
    return ready(self) < 0 ? NULL : PyFloat_FromDouble(fes_sim_time(&self->sim));
}

static PyObject *Sim_stim(SimObject *self, void *c)
{
    (void)c;
    return ready(self) < 0 ? NULL : PyFloat_FromDouble(fes_sim_stim(&self->sim));
}

static PyObject *Sim_pulses(SimObject *self, void *c)
{
    (void)c;
    return ready(self) < 0 ? NULL : PyLong_FromSize_t(self->sim.n_pulses);
}

/* The knee's state (fes_sim_theta_deg and its kin): with a joint its
 * state; without one the held angle (or 0), 0 deg/s and 0 N m. */
static PyObject *Sim_theta(SimObject *self, void *c)
{
    (void)c;
    return ready(self) < 0 ? NULL : PyFloat_FromDouble(fes_sim_theta_deg(&self->sim));
}

static PyObject *Sim_omega(SimObject *self, void *c)
{
    (void)c;
    return ready(self) < 0 ? NULL : PyFloat_FromDouble(fes_sim_omega_deg_s(&self->sim));
}

static PyObject *Sim_torque(SimObject *self, void *c)
{
    (void)c;
    return ready(self) < 0 ? NULL : PyFloat_FromDouble(fes_sim_torque_nm(&self->sim));
}

static PyObject *Sim_activation(SimObject *self, void *c)
{
    (void)c;
    return ready(self) < 0 ? NULL : PyFloat_FromDouble(fes_sim_activation(&self->sim));
}

static PyObject *Sim_fitness(SimObject *self, void *c)
{
    (void)c;
    return ready(self) < 0 ? NULL : PyFloat_FromDouble(fes_sim_fitness(&self->sim));
}

static PyObject *Sim_hold_angle(SimObject *self, PyObject *arg)
{
    double th;
    if (ready(self) < 0 || number_of(arg, "hold_angle", "theta_deg", &th) < 0)
        return NULL;
    if (self->sim.p.has_joint)
        return raise_msg("hold_angle: the model drives a knee, whose angle is a state (make "
                         "the Sim without joint= to hold it)");
    if (!self->sim.p.has_angle)
        return raise_msg("hold_angle: the model has no angle factor (an angle block, as "
                         "marion2009's): its force does not depend on the angle");
    if (fes_sim_hold_angle(&self->sim, th) < 0)
        return raise_msg("hold_angle: theta_deg = %.9g must be within +-180 deg (NaN: the "
                         "factor's theta_ref)", th);
    Py_RETURN_NONE;
}

static PyMethodDef Sim_methods[] = {
    {"advance", (PyCFunction)Sim_advance, METH_O,
     "advance(t_ms) -> float: integrate to the absolute time t_ms [ms]; returns the force [N]"},
    {"pulse", (PyCFunction)(void (*)(void))Sim_pulse, METH_VARARGS | METH_KEYWORDS,
     "pulse(scale=1, width_us=None, current_ma=None): a pulse now, of calcium scale alpha "
     "[-] (or of current_ma [mA] through the recruitment curve) and phase width width_us "
     "[us] (needed by a model with a width block, ignored by the others)"},
    {"reset", (PyCFunction)Sim_reset, METH_NOARGS, "reset(): back to rest at 0 ms"},
    {"hold_angle", (PyCFunction)Sim_hold_angle, METH_O,
     "hold_angle(theta_deg): hold the knee at theta_deg [deg] from now on, for a model with "
     "an angle factor and no joint (isometric at that angle); NaN: the factor's theta_ref"},
    {NULL, NULL, 0, NULL}};

static PyGetSetDef Sim_getset[] = {
    {"force", (getter)Sim_force, NULL, "force [N] now", NULL},
    {"cn", (getter)Sim_cn, NULL, "C_N [-] now", NULL},
    {"t_ms", (getter)Sim_t, NULL, "current time [ms]", NULL},
    {"stim", (getter)Sim_stim, NULL, "stimulus u*(t) of Eq. 11 [1/ms]", NULL},
    {"n_pulses", (getter)Sim_pulses, NULL, "pulses delivered so far", NULL},
    {"theta_deg", (getter)Sim_theta, NULL,
     "knee flexion [deg]: the joint's state; without a joint the held angle (0 without an "
     "angle factor)", NULL},
    {"omega_deg_s", (getter)Sim_omega, NULL, "knee angular velocity [deg/s] (0 without a joint)",
     NULL},
    {"torque_nm", (getter)Sim_torque, NULL,
     "the quadriceps' extending torque r(theta) F [N m] (0 without a joint)", NULL},
    {"activation", (getter)Sim_activation, NULL,
     "Veltink's activation a [-] (0 for Ding's family)", NULL},
    {"fitness", (getter)Sim_fitness, NULL, "Riener's fitness mu [-] (1 without)", NULL},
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

