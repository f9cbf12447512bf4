/*
 * fes_py.h - what the files of the Python module `fes` share (private: not
 * installed). The module is libfes from Python, with numpy arrays in and out
 * and plain dicts shaped like the command's JSON (docs/python.md).
 *
 * Every call into libfes goes through these files and only through the
 * public headers. The option handling follows the commands of cli/
 * (simulate, identify, validate, tune, control), so the same inputs give the
 * same numbers.
 *
 * Long calls (simulate, identify, validate, tune, control) copy their
 * inputs into C structures first, then release the GIL for the numerics:
 * nothing in a released section touches a Python object.
 *
 * Conventions: a function returning int gives 0 or -1 with a Python
 * exception set; one returning a pointer gives a new reference (or a new
 * library object), or NULL with an exception set.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_PY_H
#define FES_PY_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>
/* numpy's C API table is one symbol shared by the module's files;
 * py_module.c fills it (import_array), the others only use it. */
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#define PY_ARRAY_UNIQUE_SYMBOL fes_py_numpy_api
#ifndef FES_PY_IMPORT_ARRAY
#define NO_IMPORT_ARRAY
#endif
#include <numpy/arrayobject.h>

#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fes/fes.h"
#include "fes/nmpc.h"
#include "fes/options.h"
#include "fes/result_json.h"

#define MAX_RECORDS 64 /* recordings per identify or validate call */
#define MAX_REFS 64    /* references per tune call */

/* ---- py_module.c ---- */

extern PyObject *fes_exc; /* fes.Error, a ValueError */

/* ---- py_convert.c: errors, values, keyword arguments ---- */

/* A monotonic clock [s], for the results' wall times. */
double now_s(void);
/* Raise fes.Error with the library's message ("source:line: msg") and rc
 * as its `code`, or MemoryError for FES_ENOMEM. Returns NULL. */
PyObject *raise_fes(int rc, const fes_error *err);
/* raise_fes with `source` (the caller's whole name: a record's, an
 * argument's) in place of err->source. */
PyObject *raise_as(int rc, const fes_error *err, const char *source);
/* raise_fes with `whole` in place of err->source where that is `whole` or
 * the start of it (the library keeps a bounded copy of a long path). */
PyObject *raise_whole(int rc, const fes_error *err, const char *whole);
/* Raise fes.Error (code FES_EINVAL) with a message of this module, whole
 * whatever its length. */
PyObject *raise_msg(const char *fmt, ...) __attribute__((format(printf, 1, 2)));

/* v as a float, or None where JSON would write null (NaN, infinite). */
PyObject *num(double v);
/* A jansson value as Python (for the library's own JSON builders). */
PyObject *json_to_py(const json_t *j);
/* The base parameters {A, tau1, ...}; with `nest`, the fatigue and
 * recruitment blocks inside. */
PyObject *params_py(const fes_params *p, int nest);
/* {"params": {...}, [fatigue], [recruitment]}: a model that reads back. */
PyObject *model_py(const fes_params *p);
/* d[key] = v, stealing v (NULL: fails). */
int put(PyObject *d, const char *key, PyObject *v);
/* A 1-D C-contiguous float64 view or copy of o; `what` names it. */
PyArrayObject *as_vec(PyObject *o, const char *what);
/* A new float64 array of n entries; *data its storage. */
PyObject *new_vec(size_t n, double **data);
/* The UTF-8 text of str o (borrowed from o): TypeError if o is not a str,
 * fes.Error if it holds a lone surrogate or a NUL (which would cut it). */
const char *utf8_of(PyObject *o, const char *what);

/* Keyword readers: o may be NULL or None (keep *out). A number is a finite
 * float or int >= lo (> lo unless inclusive); a size an int in lo..hi. */
int opt_double(PyObject *o, const char *name, double lo, int inclusive, double *out);
int opt_size(PyObject *o, const char *name, size_t lo, size_t hi, size_t *out);
int opt_u64(PyObject *o, const char *name, unsigned long long *out);
/* o as one of the names of a library table (fes/names.h, fes/pso.h,
 * fes/tune.h): *out the i with name_of(i) equal to it. */
int opt_choice(PyObject *o, const char *name, const char *(*name_of)(int), int *out);
/* Remove and return kw[key] (new reference), or NULL if absent. */
PyObject *take(PyObject *kw, const char *key);
/* A number given as a number (float, int, numpy scalar; text is a
 * TypeError); `what` (may be NULL) follows `name` in the message. */
int number_of(PyObject *v, const char *name, const char *what, double *out);

/* A long loop with the GIL released (gil_release, gil_retake around it)
 * calls gil_interrupted once per step: every `every` steps it reads the
 * clock (a step may be cheaper than that), and every FES_PY_SIGNAL_S
 * seconds it takes the GIL back for a moment and runs Python's signal
 * handlers, so that Ctrl-C stops the call; nonzero then (KeyboardInterrupt
 * is set once the GIL is retaken). Nothing else in the loop may touch a
 * Python object. */
#define FES_PY_SIGNAL_S 0.05
typedef struct nogil {
    PyThreadState *ts;
    double next_s;
    unsigned count, every;
} nogil;
void gil_release(nogil *g, unsigned every);
void gil_retake(nogil *g);
int gil_interrupted(nogil *g);

/* A long library call with a cancel flag (fes_fit, fes_tune_run), called
 * with the GIL held: fn(arg) runs on a worker thread while this one waits
 * with the GIL released and every FES_PY_SIGNAL_S seconds takes it back to
 * run Python's signal handlers. When one raises (KeyboardInterrupt on
 * Ctrl-C), *cancel is set, the worker is joined (the call returns within
 * one iteration, everything freed) and -1 returned with the exception
 * set; 0 once fn has returned by itself. fn must not touch a Python
 * object. */
int run_cancelable(void (*fn)(void *), void *arg, fes_cancel *cancel);

/* ---- py_inputs.c: models, trains, references ---- */

/* A preset name, a model JSON file or a dict shaped like the model JSON;
 * *offset_n gets a result's top-level offset_n (0 if none; may be NULL). */
int model_from(PyObject *m, fes_params *p, double *offset_n);
/* The joint= argument (py_joint.c): None, 'knee', a file or a dict, into
 * p's joint block; 0, or -1 with an exception set. */
int joint_from(PyObject *oj, fes_params *p);
/* The joint= keyword taken out of the dict kw (a copy the caller owns): a
 * new reference, or NULL when absent. */
PyObject *joint_take(PyObject *kw);
/* The key taken out of the dict kw (a new reference, or NULL). */
PyObject *kw_take(PyObject *kw, const char *key);
/* The angle loop's keywords (taken out of the keywords before parsing):
 * ref_angle (true: the ref is the knee's angle in degrees) and angle_min
 * [deg], either NULL when absent, into o. 0, or -1 with an exception set. */
int angle_loop_from(PyObject *oangle, PyObject *oamin, fes_control_options *o);
/* A control result's names in degrees (mse_deg2, rmse_deg, iae_deg_ms,
 * ref_deg; the pulses' theta_deg and error_deg). */
int angle_names_py(PyObject *res);
/* Every mse, rmse, iae, ref_n and max_abs_err_last500_n at any depth of
 * res (dicts and lists, not "settings" nor "model") in degrees, as `fes
 * tune --ref-angle`'s JSON names them (mse_deg2, ...). */
int angle_names_deep(PyObject *res);
/* A SPEC string or a dict of arrays t_ms[, alpha | current_ma, width_us,
 * end_ms]. */
fes_train *train_from(PyObject *o, const char *what);
/* The SPEC of a train (or REF of a reference) for the results, or None. */
PyObject *train_label(PyObject *o);
/* A REF string or a dict of knot arrays t_ms, ref_n. */
fes_ref *ref_from(PyObject *o, const char *what);

/* ---- py_records.c: the recordings of identify and validate ---- */

typedef struct records {
    size_t n;
    PyArrayObject *t[MAX_RECORDS], *f[MAX_RECORDS];
    double *force[MAX_RECORDS]; /* owned copy with the baseline subtracted */
    fes_train *train[MAX_RECORDS];
    PyObject *label[MAX_RECORDS]; /* the SPEC, or None */
    PyObject *name[MAX_RECORDS];  /* str: the caller's name (whole), or "record N" */
    const char *name_s[MAX_RECORDS]; /* its UTF-8, owned by name[i] */
    double baseline_n[MAX_RECORDS];
} records;

void records_release(records *r);
/* baseline: None/'none', 'pre', 'fit' (allow_fit) or a number [N] (or its
 * text). */
int baseline_from(PyObject *o, int allow_fit, fes_baseline *kind, double *value);
/* data: a list of (t_ms, force_n, train[, name]) as records, with the
 * command's checks and baseline; check_times: the times' bound of a
 * recording file (for validate: identify's library calls check them). */
int records_from(PyObject *data, fes_baseline base_kind, double base_value, int check_times,
                 records *r);
/* check_times may also carry RECORDS_ANGLE: the second array is the knee's
 * angle [deg] (identify with a joint): a train may have no pulse, no
 * baseline is taken, fes_angle_record_check's rules. */
#define RECORDS_ANGLE 2

/* ---- py_loop.c: the closed loop's options (control, tune) ---- */

/* The module's spelling of option `key` in the library's messages
 * (fes_option_namer): the keyword, "period_ms" for "period". */
const char *py_option_name(const char *key);
/* A copy of kwin without the loop options, which go to *loopkw. */
PyObject *split_loop_kw(PyObject *kwin, PyObject **loopkw);
/* The loop options, taken out of kw (a dict the caller owns), on top of
 * muscle p and what the caller put in spec (the period, the controller):
 * each read as the command reads its flag, then built and checked by the
 * library (fes_loop_options) as the command's. */
int loop_from(PyObject *kw, const fes_params *p, fes_loop_spec *spec, fes_control_options *o);
/* decision_us {median, p99, max} of v[0..n-1] [us] (sorts v). */
PyObject *decision_py(double *v, size_t n);
/* The loop settings as the command's JSON "settings". */
PyObject *loop_py(const fes_params *p, const fes_control_options *o);
/* (Kp, Ki, Kd), a dict, "KP,KI,KD" or a gain file. */
int gains_from(PyObject *o, fes_pid_gains *g);

/* ---- the functions of the module (one file per family) ---- */

PyObject *py_simulate(PyObject *self, PyObject *args, PyObject *kw);
PyObject *py_identify(PyObject *self, PyObject *args, PyObject *kw);
PyObject *py_validate(PyObject *self, PyObject *args, PyObject *kw);
PyObject *py_control(PyObject *self, PyObject *args, PyObject *kw);
PyObject *py_tune(PyObject *self, PyObject *args, PyObject *kw);
extern const char simulate_doc[], identify_doc[], validate_doc[], control_doc[], tune_doc[];

/* ---- py_sim.c ---- */

extern PyTypeObject SimType; /* fes.Sim */

#endif /* FES_PY_H */
