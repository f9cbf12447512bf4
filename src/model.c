/*
 * model.c - Ding model parameters: names, presets, validation, recruitment
 * inverse. Sources of each preset are in docs/model.md.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/model.h"
#include "fes_internal.h"

const char *const fes_param_names[FES_P_COUNT] = {"A", "tau1", "tau2", "Km", "R0", "tau_c"};
const char *const fes_param_units[FES_P_COUNT] = {"N/ms", "ms", "ms", "", "", "ms"};
const char *const fes_preset_names[] = {"paper", "ding2003", "ding2003-fatigue", "hmed2018",
                                         "ding2007", "ding2007-fatigue", "marion2009",
                                         "marion2009-fatigue", "veltink1992",
                                         "veltink1992-riener", NULL};

int fes_param_index(const char *name)
{
    static const struct {
        const char *alias;
        int index;
    } aliases[] = {{"tau1_ms", FES_P_TAU1}, {"tau2_ms", FES_P_TAU2},
                   {"tau_c_ms", FES_P_TAU_C}, {"tauc", FES_P_TAU_C}};
    if (!name)
        return -1;
    for (int i = 0; i < FES_P_COUNT; i++)
        if (strcmp(name, fes_param_names[i]) == 0)
            return i;
    for (size_t i = 0; i < sizeof aliases / sizeof aliases[0]; i++)
        if (strcmp(name, aliases[i].alias) == 0)
            return aliases[i].index;
    return -1;
}

double fes_params_get(const fes_params *p, int i)
{
    switch (i) {
    case FES_P_A: return p->A;
    case FES_P_TAU1: return p->tau1_ms;
    case FES_P_TAU2: return p->tau2_ms;
    case FES_P_KM: return p->Km;
    case FES_P_R0: return p->R0;
    case FES_P_TAU_C: return p->tau_c_ms;
    default: return FES_NAN;
    }
}

void fes_params_set(fes_params *p, int i, double v)
{
    switch (i) {
    case FES_P_A: p->A = v; break;
    case FES_P_TAU1: p->tau1_ms = v; break;
    case FES_P_TAU2: p->tau2_ms = v; break;
    case FES_P_KM: p->Km = v; break;
    case FES_P_R0: p->R0 = v; break;
    case FES_P_TAU_C: p->tau_c_ms = v; break;
    default: break;
    }
}

void fes_fatigue_default(fes_fatigue *f)
{
    /* Ding et al. 2003, Table 2 (typical values, in ms and N). */
    f->alpha_A = -4.0e-7;
    f->alpha_tau1 = 2.1e-5;
    f->alpha_Km = 1.9e-8;
    f->tau_fat_ms = 127000.0;
    f->r0_follows_km = 1;
}

void fes_recruitment_default(fes_recruitment *r)
{
    /* Ben Hmed et al. 2018, as in cocofest's hmed2018 model. */
    r->ar = 0.586;
    r->bs_per_ma = 0.026;
    r->Is_ma = 63.1;
    r->cr = 0.833;
}

static void ding2003(fes_params *p)
{
    memset(p, 0, sizeof *p);
    p->A = 3.009;
    p->tau1_ms = 50.957;
    p->tau2_ms = 124.4;
    p->Km = 0.103;
    p->R0 = 1.143;
    p->tau_c_ms = 20.0;
}

/* Ding et al. 2007, Muscle Nerve 36:214 (a_scale 4920 N/s, pd0 131.405 us,
 * pdt 194.138 us, the force parameters of its quadriceps model; the same
 * values as cocofest's ding2007 model, docs/model.md). */
static void ding2007(fes_params *p)
{
    memset(p, 0, sizeof *p);
    p->A = 4.920;
    p->tau1_ms = 60.601;
    p->tau2_ms = 1.0;
    p->Km = 0.137;
    p->R0 = 0.137 + FES_R0_KM_OFFSET;
    p->tau_c_ms = 11.0;
    p->has_width = 1;
    p->width.pd0_us = 131.405;
    p->width.pdt_us = 194.138;
}

/* Marion et al. 2009, Muscle Nerve 40:573, as coded in cocofest's
 * marion2009 model (A90 1473 N/s, tau1 42.98 ms, tau2 105.36 ms, Km 0.128,
 * r0 1.168, tau_c 20 ms); the angle coefficients are those given with
 * Marion et al. 2013 (docs/knee.md). */
static void marion2009(fes_params *p)
{
    memset(p, 0, sizeof *p);
    p->A = 1.473;
    p->tau1_ms = 42.98;
    p->tau2_ms = 105.36;
    p->Km = 0.128;
    p->R0 = 0.128 + FES_R0_KM_OFFSET_MARION;
    p->tau_c_ms = 20.0;
    p->has_angle = 1;
    p->angle.a = -0.000449;
    p->angle.b = 0.0344;
    p->angle.theta_ref_deg = 90.0;
}

double fes_params_r0_offset(const fes_params *p)
{
    return p->has_angle ? FES_R0_KM_OFFSET_MARION : FES_R0_KM_OFFSET;
}

int fes_params_preset(const char *name, fes_params *p)
{
    if (!name)
        return FES_FAIL(FES_EINVAL);
    if (strcmp(name, "paper") == 0) {
        memset(p, 0, sizeof *p);
        p->A = 1.755;
        p->tau1_ms = 68.32;
        p->tau2_ms = 102.2;
        p->Km = 0.5631;
        p->R0 = 0.5631 + FES_R0_KM_OFFSET;
        p->tau_c_ms = 20.0;
        return FES_OK;
    }
    if (strcmp(name, "ding2003") == 0) {
        ding2003(p);
        return FES_OK;
    }
    if (strcmp(name, "ding2003-fatigue") == 0) {
        ding2003(p);
        p->has_fatigue = 1;
        fes_fatigue_default(&p->fatigue);
        return FES_OK;
    }
    if (strcmp(name, "hmed2018") == 0) {
        ding2003(p);
        p->has_recruitment = 1;
        fes_recruitment_default(&p->recruitment);
        return FES_OK;
    }
    if (strcmp(name, "ding2007") == 0) {
        ding2007(p);
        return FES_OK;
    }
    if (strcmp(name, "ding2007-fatigue") == 0) {
        ding2007(p);
        p->has_fatigue = 1;
        fes_fatigue_default(&p->fatigue);
        return FES_OK;
    }
    if (strcmp(name, "marion2009") == 0) {
        marion2009(p);
        return FES_OK;
    }
    if (strcmp(name, "marion2009-fatigue") == 0) {
        /* cocofest's rates (ms units), provisional: with them tau1 grows
         * during a train and the force rises (docs/knee.md); R0 stays
         * Km_rest + 1.168, as cocofest has it */
        marion2009(p);
        p->has_fatigue = 1;
        p->fatigue.alpha_A = -2.006e-7;
        p->fatigue.alpha_tau1 = 1.563e-4;
        p->fatigue.alpha_Km = 6.269e-8;
        p->fatigue.tau_fat_ms = 97480.0;
        p->fatigue.r0_follows_km = 0;
        return FES_OK;
    }
    if (strcmp(name, "veltink1992") == 0 || strcmp(name, "veltink1992-riener") == 0) {
        /* cocofest's veltink1992 defaults (Fmax its example's 350 N) and
         * its Riener fitness defaults, in ms (docs/knee.md) */
        memset(p, 0, sizeof *p);
        p->family = FES_FAMILY_VELTINK;
        p->veltink.Ta_ms = 260.0;
        p->veltink.I_th_ma = 20.0;
        p->veltink.I_sat_ma = 60.0;
        p->veltink.Fmax_n = 350.0;
        if (name[11] == '-') {
            p->has_riener = 1;
            p->riener.mu_min = 0.2;
            p->riener.T_fat_ms = 30000.0;
            p->riener.T_rec_ms = 50000.0;
        }
        return FES_OK;
    }
    return FES_FAIL(FES_EINVAL);
}

static int bad(fes_error *err, const char *name, double v, const char *unit, const char *rule)
{
    return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "%s = %.9g%s%s: %s", name, v,
                         unit[0] ? " " : "", unit, rule);
}

/* The Veltink family's parameters and Riener's block. */
static int validate_veltink(const fes_params *p, fes_error *err)
{
    const fes_veltink *v = &p->veltink;
    if (!(isfinite(v->Ta_ms) && v->Ta_ms > 0))
        return bad(err, "Ta_ms", v->Ta_ms, "ms", "must be finite and > 0");
    if (!(isfinite(v->I_th_ma) && v->I_th_ma >= 0))
        return bad(err, "I_th_ma", v->I_th_ma, "mA", "must be finite and >= 0");
    if (!(isfinite(v->I_sat_ma) && v->I_sat_ma > v->I_th_ma))
        return bad(err, "I_sat_ma", v->I_sat_ma, "mA", "must be finite and > I_th_ma");
    if (!(isfinite(v->Fmax_n) && v->Fmax_n > 0))
        return bad(err, "Fmax_n", v->Fmax_n, "N", "must be finite and > 0");
    if (p->has_riener) {
        const fes_riener *r = &p->riener;
        if (!(isfinite(r->mu_min) && r->mu_min >= 0 && r->mu_min <= 1))
            return bad(err, "mu_min", r->mu_min, "", "must be within 0 and 1");
        if (!(isfinite(r->T_fat_ms) && r->T_fat_ms > 0))
            return bad(err, "T_fat_ms", r->T_fat_ms, "ms", "must be finite and > 0");
        if (!(isfinite(r->T_rec_ms) && r->T_rec_ms > 0))
            return bad(err, "T_rec_ms", r->T_rec_ms, "ms", "must be finite and > 0");
    }
    if (p->has_joint)
        return fes_joint_validate(&p->joint, err);
    return FES_OK;
}

int fes_params_validate(const fes_params *p, fes_error *err)
{
    static const int positive[] = {FES_P_A, FES_P_TAU_C, FES_P_TAU1, FES_P_KM};
    if (p->family == FES_FAMILY_VELTINK)
        return validate_veltink(p, err);
    if (p->family != FES_FAMILY_DING)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "unknown model family %d",
                             p->family);
    for (int i = 0; i < FES_P_COUNT; i++) {
        double v = fes_params_get(p, i);
        if (!isfinite(v))
            return bad(err, fes_param_names[i], v, fes_param_units[i], "must be finite");
    }
    for (size_t k = 0; k < sizeof positive / sizeof positive[0]; k++) {
        int i = positive[k];
        double v = fes_params_get(p, i);
        if (!(v > 0))
            return bad(err, i == FES_P_A && p->has_width ? "a_scale" : fes_param_names[i], v, fes_param_units[i], "must be > 0");
    }
    if (!(p->tau2_ms >= 0))
        return bad(err, "tau2", p->tau2_ms, "ms", "must be >= 0");
    if (!(p->R0 >= 1))
        return bad(err, "R0", p->R0, "", "must be >= 1");
    if (p->has_fatigue) {
        const fes_fatigue *f = &p->fatigue;
        if (!isfinite(f->alpha_A))
            return bad(err, "alpha_A", f->alpha_A, "ms^-2", "must be finite");
        if (!isfinite(f->alpha_tau1))
            return bad(err, "alpha_tau1", f->alpha_tau1, "N^-1", "must be finite");
        if (!isfinite(f->alpha_Km))
            return bad(err, "alpha_Km", f->alpha_Km, "ms^-1 N^-1", "must be finite");
        if (!(isfinite(f->tau_fat_ms) && f->tau_fat_ms > 0))
            return bad(err, "tau_fat", f->tau_fat_ms, "ms", "must be finite and > 0");
    }
    if (p->has_recruitment) {
        const fes_recruitment *r = &p->recruitment;
        if (!(isfinite(r->ar) && r->ar > 0))
            return bad(err, "ar", r->ar, "", "must be finite and > 0");
        if (!(isfinite(r->bs_per_ma) && r->bs_per_ma > 0))
            return bad(err, "bs", r->bs_per_ma, "mA^-1", "must be finite and > 0");
        if (!isfinite(r->Is_ma))
            return bad(err, "Is", r->Is_ma, "mA", "must be finite");
        if (!isfinite(r->cr))
            return bad(err, "cr", r->cr, "", "must be finite");
    }
    if (p->has_width) {
        if (!(isfinite(p->width.pd0_us) && p->width.pd0_us >= 0))
            return bad(err, "pd0", p->width.pd0_us, "us", "must be finite and >= 0");
        if (!(isfinite(p->width.pdt_us) && p->width.pdt_us > 0))
            return bad(err, "pdt", p->width.pdt_us, "us", "must be finite and > 0");
    }
    if (p->has_angle) {
        int rc = fes_angle_validate(&p->angle, err);
        if (rc < 0)
            return rc;
    }
    if (p->has_joint) {
        int rc = fes_joint_validate(&p->joint, err);
        if (rc < 0)
            return rc;
    }
    return FES_OK;
}

double fes_recruit_current(const fes_recruitment *r, double lambda)
{
    /* lambda = ar (tanh(z) + cr)  =>  z = atanh(lambda/ar - cr). */
    double lo = r->ar * (r->cr - 1.0); /* infimum of the curve */
    double hi = r->ar * (r->cr + 1.0); /* supremum */
    if (!(lambda > 0.0) || lambda <= lo) {
        if (lo >= 0.0)
            return 0.0; /* positive everywhere: any current, even 0, gives > 0 */
        double z0 = atanh(-r->cr);
        double i0 = r->Is_ma + z0 / r->bs_per_ma;
        return i0 > 0.0 ? i0 : 0.0;
    }
    if (lambda >= hi)
        return FES_INF;
    double z = atanh(lambda / r->ar - r->cr);
    double i = r->Is_ma + z / r->bs_per_ma;
    return i > 0.0 ? i : 0.0;
}
