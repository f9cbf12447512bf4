/*
 * population.h - fes.population and fes._population_chunk (population.c),
 * for the module's method table in fesmodule.c.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_PY_POPULATION_H
#define FES_PY_POPULATION_H

#include <Python.h>

PyObject *fes_py_population(PyObject *self, PyObject *args, PyObject *kw);
PyObject *fes_py_population_chunk(PyObject *self, PyObject *args);

#define FES_PY_POPULATION_DOC                                                                \
    "population(model, spread, subjects, seed=1, gains=None, tune=False, nmpc=False,\n"      \
    "           ref='80@1000,130@1000,180@1000', period_ms=20, client=None, fatigue=True,\n" \
    "           chunk=0, threads=0, corr=None, resample=None, joint=None,\n"               \
    "           ref_angle=False, angle_min=0) -> dict\n"                                    \
    "\n"                                                                                     \
    "`fes study population`: N virtual subjects, each parameter of `spread` (a dict of\n"    \
    "name to coefficient of variation) log-normal around the model's value, subject i\n"     \
    "seeded from (seed, i); on each the scenarios pid (`gains`), pid_tuned (`tune`) and\n"   \
    "nmpc (`nmpc`); `corr` ({'A:B': r}) correlates the logarithms; `resample` ({name:\n"    \
    "values}) draws each subject from fitted ones, the spread around them. Returns the command's JSON as a dict (subjects, seed, spread,\n"         \
    "scenarios: per metric median, p5, p95, worst; failed) with `per_subject`, a dict\n"     \
    "of numpy arrays named as the command's CSV columns. With a dask.distributed\n"          \
    "`client` the subjects run as tasks on its workers in chunks of `chunk` (0:\n"           \
    "automatic), merged in subject order: the same bits as without one.\n"                  \
    "With joint='knee' (or a joint file or dict) every subject drives the knee (the\n"      \
    "joint's own parameters not spread); ref_angle=True controls its angle on `ref`\n"     \
    "in degrees (needed then), as `fes study population --joint J --ref-angle REF`:\n"     \
    "gains per degree, tune on `ref` itself in the angle loop's box, the NMPC's angle\n"   \
    "defaults, angle_min [deg] the hard stop; the metrics mse_deg2, rmse_deg,\n"           \
    "iae_deg_ms.\n"
#define FES_PY_POPULATION_CHUNK_DOC                                                          \
    "_population_chunk(config, i0, i1) -> bytes: subjects i0..i1-1 of a population\n"       \
    "(the task fes.population gives a dask worker; not for direct use)\n"

#define FES_PY_POPULATION_METHODS                                                            \
    {"population", (PyCFunction)(void (*)(void))fes_py_population,                          \
     METH_VARARGS | METH_KEYWORDS, FES_PY_POPULATION_DOC},                                   \
    {"_population_chunk", (PyCFunction)fes_py_population_chunk, METH_VARARGS,                \
     FES_PY_POPULATION_CHUNK_DOC},

#endif
