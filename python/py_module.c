/*
 * py_module.c - the module table and its initialisation.
 *
 * SPDX-License-Identifier: MIT
 */
#define FES_PY_IMPORT_ARRAY /* this file calls import_array() */
#include "fes_py.h"

PyObject *fes_exc;

static PyObject *py_presets(PyObject *self, PyObject *unused)
{
    (void)self;
    (void)unused;
    PyObject *l = PyList_New(0);
    for (size_t i = 0; l && fes_preset_names[i]; i++) {
        PyObject *s = PyUnicode_FromString(fes_preset_names[i]);
        if (!s || PyList_Append(l, s) < 0)
            Py_CLEAR(l);
        Py_XDECREF(s);
    }
    return l;
}

const char model_doc[] = PyDoc_STR(
"model(model) -> dict\n"
"\n"
"A model (preset name, JSON file or dict) as the validated dict {'params':\n"
"{A [N/ms], tau1 [ms], tau2 [ms], Km, R0, tau_c [ms]}, [fatigue], [recruitment]}.\n");

static PyObject *py_model(PyObject *self, PyObject *arg)
{
    (void)self;
    fes_params p;
    if (model_from(arg, &p, NULL) < 0)
        return NULL;
    return model_py(&p);
}

static PyMethodDef methods[] = {
    {"simulate", (PyCFunction)(void (*)(void))py_simulate, METH_VARARGS | METH_KEYWORDS, simulate_doc},
    {"identify", (PyCFunction)(void (*)(void))py_identify, METH_VARARGS | METH_KEYWORDS, identify_doc},
    {"validate", (PyCFunction)(void (*)(void))py_validate, METH_VARARGS | METH_KEYWORDS, validate_doc},
    {"tune", (PyCFunction)(void (*)(void))py_tune, METH_VARARGS | METH_KEYWORDS, tune_doc},
    {"control", (PyCFunction)(void (*)(void))py_control, METH_VARARGS | METH_KEYWORDS, control_doc},
    {"model", (PyCFunction)py_model, METH_O, model_doc},
    {"presets", (PyCFunction)py_presets, METH_NOARGS, "presets() -> list: the preset model names"},
    {NULL, NULL, 0, NULL}};

const char module_doc[] = PyDoc_STR(
"fes: functional electrical stimulation from Python (Ding's muscle model, PSO\n"
"identification, PID control), over the C library libfes.\n"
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
