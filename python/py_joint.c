/*
 * py_joint.c - the `joint=` argument of every function that takes a model:
 * None (the model's own, if any), "knee" or a joint JSON file, or a dict
 * (the block alone or {"joint": {...}}); it replaces the model's joint
 * block, as --joint does (docs/knee.md).
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes_py.h"

#include "fes/joint_json.h"

int joint_from(PyObject *oj, fes_params *p)
{
    if (!oj || oj == Py_None)
        return 0;
    fes_error err;
    fes_error_clear(&err);
    if (PyUnicode_Check(oj)) {
        const char *s = utf8_of(oj, "joint");
        if (!s)
            return -1;
        int rc = fes_joint_resolve(s, &p->joint, &err);
        if (rc < 0) {
            raise_whole(rc, &err, s);
            return -1;
        }
    } else if (PyDict_Check(oj)) {
        PyObject *json = PyImport_ImportModule("json");
        PyObject *text = json ? PyObject_CallMethod(json, "dumps", "O", oj) : NULL;
        Py_XDECREF(json);
        const char *t = text ? PyUnicode_AsUTF8(text) : NULL;
        if (!t) {
            Py_XDECREF(text);
            return -1;
        }
        json_t *root = NULL;
        int rc = fes_json_parse(t, "joint", &root, &err);
        Py_DECREF(text);
        if (rc >= 0) {
            json_t *blk = json_object_get(root, "joint");
            rc = fes_joint_from_json(blk ? blk : root, &p->joint, &err);
            json_decref(root);
        }
        if (rc < 0) {
            raise_fes(rc, &err);
            return -1;
        }
    } else {
        PyErr_Format(PyExc_TypeError, "joint: expected 'knee', a file name or a dict, not %.100s",
                     Py_TYPE(oj)->tp_name);
        return -1;
    }
    p->has_joint = 1;
    return 0;
}

PyObject *kw_take(PyObject *kw, const char *key)
{
    PyObject *v = kw ? PyDict_GetItemString(kw, key) : NULL;
    if (!v)
        return NULL;
    Py_INCREF(v);
    PyDict_DelItemString(kw, key);
    return v;
}

PyObject *joint_take(PyObject *kw) { return kw_take(kw, "joint"); }

int angle_loop_from(PyObject *oangle, PyObject *on, fes_control_options *o)
{
    int rc = 0;
    if (oangle && oangle != Py_None) {
        int t = PyObject_IsTrue(oangle);
        if (t < 0)
            rc = -1;
        o->angle = t > 0;
    }
    double v = 0.0;
    if (rc == 0 && on && on != Py_None) {
        if (number_of(on, "angle_min", NULL, &v) < 0)
            rc = -1;
        else if (!isfinite(v)) {
            raise_msg("angle_min: %.9g must be finite", v);
            rc = -1;
        }
        o->angle_min_deg = v;
    }
    return rc;
}

/* Rename key `from` of the dict d to `to`, if there. */
static int py_rename(PyObject *d, const char *from, const char *to)
{
    PyObject *v = PyDict_GetItemString(d, from);
    if (!v)
        return 0;
    Py_INCREF(v);
    int rc = PyDict_SetItemString(d, to, v);
    Py_DECREF(v);
    return rc < 0 ? -1 : PyDict_DelItemString(d, from);
}

/* Every key of d that fes_angle_result_keys names, renamed. */
static int rename_keys(PyObject *d)
{
    for (size_t k = 0; fes_angle_result_keys[k][0]; k++)
        if (py_rename(d, fes_angle_result_keys[k][0], fes_angle_result_keys[k][1]) < 0)
            return -1;
    return 0;
}

int angle_names_py(PyObject *res)
{
    if (rename_keys(res) < 0)
        return -1;
    PyObject *steps = PyDict_GetItemString(res, "steps");
    for (Py_ssize_t i = 0; steps && PyList_Check(steps) && i < PyList_Size(steps); i++) {
        PyObject *st = PyList_GetItem(steps, i);
        if (PyDict_Check(st) && rename_keys(st) < 0)
            return -1;
    }
    /* the pulses' arrays: the columns of fes control's --pulses in the angle loop */
    PyObject *pulses = PyDict_GetItemString(res, "pulses");
    if (pulses && PyDict_Check(pulses) &&
        (py_rename(pulses, "force_n", "theta_deg") < 0 || py_rename(pulses, "error_n", "error_deg") < 0))
        return -1;
    return 0;
}

int angle_names_deep(PyObject *o)
{
    if (PyList_Check(o)) {
        for (Py_ssize_t i = 0; i < PyList_GET_SIZE(o); i++)
            if (angle_names_deep(PyList_GET_ITEM(o, i)) < 0)
                return -1;
        return 0;
    }
    if (!PyDict_Check(o))
        return 0;
    if (rename_keys(o) < 0)
        return -1;
    /* the values, not the settings and the model (their names are the inputs') */
    PyObject *k, *v;
    Py_ssize_t pos = 0;
    while (PyDict_Next(o, &pos, &k, &v))
        if (!(PyUnicode_Check(k) && (PyUnicode_CompareWithASCIIString(k, "settings") == 0 ||
                                     PyUnicode_CompareWithASCIIString(k, "model") == 0)) &&
            angle_names_deep(v) < 0)
            return -1;
    return 0;
}
