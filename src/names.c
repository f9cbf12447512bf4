/*
 * names.c - the name tables of the library's choices (see fes/names.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdio.h>
#include <string.h>

#include "fes/names.h"
#include "fes/control.h"
#include "fes/pso.h"
#include "fes_internal.h"

#define COUNT(a) ((int)(sizeof(a) / sizeof((a)[0])))

static const char *lookup(const char *const *names, int n, int v)
{
    return v >= 0 && v < n ? names[v] : NULL;
}

/* The index of name in names, or -1. */
static int find(const char *const *names, int n, const char *name)
{
    if (!name)
        return -1;
    for (int i = 0; i < n; i++)
        if (strcmp(name, names[i]) == 0)
            return i;
    return -1;
}

static const char *const space_names[] = {[FES_FIT_SPACE_LINEAR] = "linear",
                                          [FES_FIT_SPACE_LOG] = "log"};
const char *fes_fit_space_name(int space) { return lookup(space_names, COUNT(space_names), space); }
int fes_fit_space_parse(const char *name, fes_fit_space *space)
{
    int i = find(space_names, COUNT(space_names), name);
    if (i < 0)
        return FES_FAIL(FES_EINVAL);
    *space = (fes_fit_space)i;
    return FES_OK;
}

static const char *const refine_names[] = {"none", "lm"};
const char *fes_fit_refine_name(int refine_lm)
{
    return lookup(refine_names, COUNT(refine_names), refine_lm);
}
int fes_fit_refine_parse(const char *name, int *refine_lm)
{
    int i = find(refine_names, COUNT(refine_names), name);
    if (i < 0)
        return FES_FAIL(FES_EINVAL);
    *refine_lm = i;
    return FES_OK;
}

static const char *const flag_names[] = {"at_bound", "large_se", "correlated", "undetermined"};
const char *fes_fit_flag_name(int k) { return lookup(flag_names, COUNT(flag_names), k); }

char *fes_fit_flags_format(int flags, const char *sep, char *buf, size_t n)
{
    if (!buf || n == 0)
        return buf;
    buf[0] = '\0';
    for (int k = 0; k < COUNT(flag_names); k++)
        if (flags & (1 << k)) {
            size_t used = strlen(buf);
            snprintf(buf + used, n - used, "%s%s", used ? sep : "", flag_names[k]);
        }
    return buf;
}

static const char *const baseline_names[] = {[FES_BASELINE_NONE] = "none",
                                             [FES_BASELINE_PRE] = "pre",
                                             [FES_BASELINE_VALUE] = "value",
                                             [FES_BASELINE_FIT] = "fit"};
const char *fes_baseline_name(int baseline)
{
    return lookup(baseline_names, COUNT(baseline_names), baseline);
}
int fes_baseline_parse(const char *name, fes_baseline *baseline)
{
    int i = find(baseline_names, COUNT(baseline_names), name);
    if (i < 0)
        return FES_FAIL(FES_EINVAL);
    *baseline = (fes_baseline)i;
    return FES_OK;
}

int fes_time_unit_parse(const char *name, double *ms_per_unit)
{
    static const char *const units[] = {"ms", "s"};
    static const double scale[] = {1.0, 1000.0};
    int i = find(units, COUNT(units), name);
    if (i < 0)
        return FES_FAIL(FES_EINVAL);
    *ms_per_unit = scale[i];
    return FES_OK;
}

static const char *const aw_names[] = {[FES_PID_AW_NONE] = "none",
                                       [FES_PID_AW_CLAMP] = "clamp",
                                       [FES_PID_AW_BACKCALC] = "backcalc"};
const char *fes_pid_anti_windup_name(int aw) { return lookup(aw_names, COUNT(aw_names), aw); }
int fes_pid_anti_windup_parse(const char *name, fes_pid_anti_windup *aw)
{
    int i = find(aw_names, COUNT(aw_names), name);
    if (i < 0)
        return FES_FAIL(FES_EINVAL);
    *aw = (fes_pid_anti_windup)i;
    return FES_OK;
}

static const char *const der_names[] = {[FES_PID_D_MEASUREMENT] = "measurement",
                                        [FES_PID_D_ERROR] = "error"};
const char *fes_pid_derivative_name(int der) { return lookup(der_names, COUNT(der_names), der); }
int fes_pid_derivative_parse(const char *name, fes_pid_derivative *der)
{
    int i = find(der_names, COUNT(der_names), name);
    if (i < 0)
        return FES_FAIL(FES_EINVAL);
    *der = (fes_pid_derivative)i;
    return FES_OK;
}

static const char *const int_names[] = {[FES_PID_I_SUM] = "sum",
                                        [FES_PID_I_TRAPEZOID] = "trapezoid"};
const char *fes_pid_integral_name(int in) { return lookup(int_names, COUNT(int_names), in); }
int fes_pid_integral_parse(const char *name, fes_pid_integral *in)
{
    int i = find(int_names, COUNT(int_names), name);
    if (i < 0)
        return FES_FAIL(FES_EINVAL);
    *in = (fes_pid_integral)i;
    return FES_OK;
}

static const char *const actuate_names[] = {[FES_ACTUATE_CURRENT] = "current",
                                            [FES_ACTUATE_WIDTH] = "width"};
const char *fes_actuate_name(int a) { return lookup(actuate_names, COUNT(actuate_names), a); }
/* The index of name in names into *out, or FES_EINVAL. */
static int parse_index(const char *const *names, int n, const char *name, int *out)
{
    int i = find(names, n, name);
    if (i < 0)
        return FES_FAIL(FES_EINVAL);
    *out = i;
    return FES_OK;
}

int fes_actuate_parse(const char *name, int *a)
{
    return parse_index(actuate_names, COUNT(actuate_names), name, a);
}

static const char *const law_names[] = {[FES_CONTROL_LAW_PID] = "pid",
                                        [FES_CONTROL_LAW_NMPC] = "nmpc"};
const char *fes_control_law_name(int law) { return lookup(law_names, COUNT(law_names), law); }
int fes_control_law_parse(const char *name, int *law)
{
    return parse_index(law_names, COUNT(law_names), name, law);
}

static const char *const fault_names[] = {[FES_PID_FAULT_NONE] = "none",
                                          [FES_PID_FAULT_INPUT] = "input",
                                          [FES_PID_FAULT_OVERFLOW] = "overflow",
                                          [FES_PID_FAULT_CONFIG] = "config"};
const char *fes_pid_fault_name(int fault)
{
    return lookup(fault_names, COUNT(fault_names), fault);
}

const char *fes_pso_variant_name_of(int v)
{
    return v >= 0 ? fes_pso_variant_name((fes_pso_variant)v) : NULL;
}

char *fes_names_join(const char *(*name_of)(int), const char *sep, char *buf, size_t n)
{
    if (!buf || n == 0)
        return buf;
    buf[0] = '\0';
    const char *nm;
    for (int v = 0; (nm = name_of(v)) != NULL; v++) {
        size_t used = strlen(buf);
        snprintf(buf + used, n - used, "%s%s", v ? sep : "", nm);
    }
    return buf;
}
