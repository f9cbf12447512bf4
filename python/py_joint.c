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

PyObject *joint_take(PyObject *kw)
{
    PyObject *v = kw ? PyDict_GetItemString(kw, "joint") : NULL;
    if (!v)
        return NULL;
    Py_INCREF(v);
    PyDict_DelItemString(kw, "joint");
    return v;
}
