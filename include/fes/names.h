/*
 * fes/names.h - the names users type and read for the library's choices,
 * one table each, so that every command spells them alike and a new value
 * is named in one place. For each choice X:
 *
 *   const char *fes_X_name(int v)   the static name of v, or NULL for a
 *                                   value out of range (so a caller can list
 *                                   them all: v = 0, 1, ... until NULL);
 *   int fes_X_parse(name, *v)       FES_OK and *v, or FES_EINVAL for NULL
 *                                   or an unknown name (*v untouched).
 *
 * Pure functions of static tables: thread-safe, no allocation. The PSO
 * variants keep their own pair in fes/pso.h (fes_pso_variant_name,
 * fes_pso_variant_parse).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_NAMES_H
#define FES_NAMES_H

#include <stddef.h>

#include "fes/base.h"
#include "fes/identify.h"
#include "fes/io.h"
#include "fes/pid.h"

#ifdef __cplusplus
extern "C" {
#endif

/** The search space of a fit: "linear", "log" (fes_fit_space). */
FES_API const char *fes_fit_space_name(int space);
FES_API int fes_fit_space_parse(const char *name, fes_fit_space *space);

/** The refinement after PSO: "none" (0), "lm" (1) (fes_fit_options.refine_lm). */
FES_API const char *fes_fit_refine_name(int refine_lm);
FES_API int fes_fit_refine_parse(const char *name, int *refine_lm);

/** The flags of a fitted parameter, by bit index k (flag 1 << k):
 *  "at_bound", "large_se", "correlated", "undetermined". */
FES_API const char *fes_fit_flag_name(int k);

/** fes_fit_flags_format - the names of the flags set in `flags`, joined by
 *  sep, into buf (n bytes; truncated to fit). Returns buf. */
FES_API char *fes_fit_flags_format(int flags, const char *sep, char *buf, size_t n);

/** The baseline of a recording: "none", "pre", "value", "fit" (fes_baseline;
 *  users give a number of newtons for "value"). */
FES_API const char *fes_baseline_name(int baseline);
FES_API int fes_baseline_parse(const char *name, fes_baseline *baseline);

/** The unit of a time column: "ms" (1 ms per unit), "s" (1000). */
FES_API int fes_time_unit_parse(const char *name, double *ms_per_unit);

/** The PID choices of fes/pid.h: anti-windup "none", "clamp", "backcalc";
 *  derivative "measurement", "error"; integral "sum", "trapezoid"; fault
 *  "none", "input", "overflow", "config". */
FES_API const char *fes_pid_anti_windup_name(int aw);
FES_API int fes_pid_anti_windup_parse(const char *name, fes_pid_anti_windup *aw);
FES_API const char *fes_pid_derivative_name(int der);
FES_API int fes_pid_derivative_parse(const char *name, fes_pid_derivative *der);
FES_API const char *fes_pid_integral_name(int in);
FES_API int fes_pid_integral_parse(const char *name, fes_pid_integral *in);
FES_API const char *fes_pid_fault_name(int fault);

/** The closed loop's choices: actuation "current", "width" (fes_actuate of
 *  fes/ctl.h); controller "pid", "nmpc" (fes_control_law_kind of
 *  fes/control.h). The parsers give the enum's value as an int (fes/ctl.h
 *  includes this header). */
FES_API const char *fes_actuate_name(int a);
FES_API int fes_actuate_parse(const char *name, int *a);
FES_API const char *fes_control_law_name(int law);
FES_API int fes_control_law_parse(const char *name, int *law);

/** fes_names_join - the names name_of(0), name_of(1), ... (until NULL)
 *  joined by sep into buf (n bytes; truncated to fit), e.g. for "one of
 *  none, clamp, backcalc". Returns buf. */
FES_API char *fes_names_join(const char *(*name_of)(int), const char *sep, char *buf,
                             size_t n);

/** fes_pso_variant_name_of - fes_pso_variant_name taking an int, for
 *  fes_names_join. */
FES_API const char *fes_pso_variant_name_of(int v);

#ifdef __cplusplus
}
#endif

#endif /* FES_NAMES_H */
