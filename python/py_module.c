/*
 * py_module.c - the module table and its initialisation.
 *
 * SPDX-License-Identifier: MIT
 */
#define FES_PY_IMPORT_ARRAY /* this file calls import_array() */
#include "fes_py.h"
#include "population.h"

PyObject *fes_exc;

/* A NULL-terminated list of names as a Python list. */
static PyObject *names_py(const char *const *names)
{
    PyObject *l = PyList_New(0);
    for (size_t i = 0; l && names[i]; i++) {
        PyObject *s = PyUnicode_FromString(names[i]);
        if (!s || PyList_Append(l, s) < 0)
            Py_CLEAR(l);
        Py_XDECREF(s);
    }
    return l;
}

static PyObject *py_presets(PyObject *self, PyObject *unused)
{
    (void)self;
    (void)unused;
    return names_py(fes_preset_names);
}

static PyObject *py_joint_presets(PyObject *self, PyObject *unused)
{
    (void)self;
    (void)unused;
    return names_py(fes_joint_preset_names);
}

const char model_doc[] = PyDoc_STR(
"model(model, *, joint=None) -> dict\n"
"\n"
"A model (preset name, JSON file or dict) as the validated dict {'params':\n"
"{A [N/ms], tau1 [ms], tau2 [ms], Km, R0, tau_c [ms]}, [fatigue], [recruitment],\n"
"[angle], [joint], ...}. joint ('knee', a joint file or dict) replaces the\n"
"model's joint block, as every function's joint= does (joint_presets()).\n");

static PyObject *py_model(PyObject *self, PyObject *args, PyObject *kw)
{
    (void)self;
    static char *kwlist[] = {"model", "joint", NULL};
    PyObject *om, *oj = Py_None;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "O|$O", kwlist, &om, &oj))
        return NULL;
    fes_params p;
    if (model_from(om, &p, NULL) < 0 || joint_from(oj, &p) < 0)
        return NULL;
    return model_py(&p);
}

static PyMethodDef methods[] = {
    {"simulate", (PyCFunction)(void (*)(void))py_simulate, METH_VARARGS | METH_KEYWORDS, simulate_doc},
    {"identify", (PyCFunction)(void (*)(void))py_identify, METH_VARARGS | METH_KEYWORDS, identify_doc},
    {"validate", (PyCFunction)(void (*)(void))py_validate, METH_VARARGS | METH_KEYWORDS, validate_doc},
    {"tune", (PyCFunction)(void (*)(void))py_tune, METH_VARARGS | METH_KEYWORDS, tune_doc},
    {"control", (PyCFunction)(void (*)(void))py_control, METH_VARARGS | METH_KEYWORDS, control_doc},
    {"model", (PyCFunction)(void (*)(void))py_model, METH_VARARGS | METH_KEYWORDS, model_doc},
    {"presets", (PyCFunction)py_presets, METH_NOARGS, "presets() -> list: the preset model names"},
    {"joint_presets", (PyCFunction)py_joint_presets, METH_NOARGS,
     "joint_presets() -> list: the preset joint names (joint='knee')"},
    FES_PY_POPULATION_METHODS
    {NULL, NULL, 0, NULL}};

const char module_doc[] = PyDoc_STR(
"fes: functional electrical stimulation from Python (Ding's muscle model, PSO\n"
"identification, PID and NMPC control, the knee: joint='knee'), over the C\n"
"library libfes.\n"
"\n"
"Units: time ms, force N, current mA, width us. Functions take numpy arrays and\n"
"return numpy arrays and plain dicts shaped like the fes command's JSON;\n"
"keyword arguments are its long options with dashes turned into underscores.\n"
"Bad input raises fes.Error (a ValueError) with the library's message.\n");

static struct PyModuleDef moduledef = {PyModuleDef_HEAD_INIT, "fes", module_doc, -1, methods,
                                       NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_fes(void);
PyMODINIT_FUNC PyInit_fes(void)
{
    import_array();
    fes_io_init();
    if (PyType_Ready(&SimType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&moduledef);
    if (!m)
        return NULL;
    fes_exc = PyErr_NewExceptionWithDoc("fes.Error",
                                        "Bad input: the library's message (source:line: what).",
                                        PyExc_ValueError, NULL);
    if (!fes_exc || PyModule_AddObjectRef(m, "Error", fes_exc) < 0 ||
        PyModule_AddObjectRef(m, "Sim", (PyObject *)&SimType) < 0 ||
        PyModule_AddStringConstant(m, "__version__", FES_VERSION) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
