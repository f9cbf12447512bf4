/*
 * fes/model.h - Ding et al.'s muscle force model: parameters with units,
 * presets, validation, the right-hand side of the force equation, and the
 * two extensions (Ding 2003 fatigue, Ben Hmed 2018 amplitude recruitment).
 *
 * References:
 *   Ding J, Wexler AS, Binder-Macleod SA (2000). J Appl Physiol 88:917-925.
 *   Ding J, Wexler AS, Binder-Macleod SA (2003). J Electromyogr Kinesiol
 *     13:575-588 (fatigue model, R0 = Km + 1.04).
 *   Ben Hmed A et al. (2018). Comput Biol Med 101:218-228 (recruitment).
 *   Ding J, Chou L-W, Kesar TM, et al. (2007). Muscle Nerve 36:214-222
 *     (pulse-width dependence of A).
 *   Ben Hmed A et al. (the paper this project implements), Eqs. 1-3, 11.
 *
 * Units throughout: time ms, force N, A in N/ms, current mA.
 * This module neither allocates nor prints.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_MODEL_H
#define FES_MODEL_H

#include <math.h>

#include "fes/base.h"
#include "fes/joint.h"

#ifdef __cplusplus
extern "C" {
#endif

/** The R0 - Km offset of Ding et al. 2003: R0 = Km + 1.04. */
#define FES_R0_KM_OFFSET 1.04

/** The R0 - Km offset of Marion et al. 2009's models: R0 = Km + 1.168. */
#define FES_R0_KM_OFFSET_MARION 1.168

/**
 * fes_fatigue - Ding 2003 fatigue: A, tau1 and Km become states,
 *   dA/dt    = -(A    - A_rest)   / tau_fat + alpha_A    F
 *   dtau1/dt = -(tau1 - tau1_rest)/ tau_fat + alpha_tau1 F
 *   dKm/dt   = -(Km   - Km_rest)  / tau_fat + alpha_Km   F
 * with the rest values taken from fes_params (A, tau1_ms, Km).
 */
typedef struct fes_fatigue {
    double alpha_A;    /* [ms^-2] rate of A's change per newton */
    double alpha_tau1; /* [N^-1] rate of tau1's change per newton */
    double alpha_Km;   /* [ms^-1 N^-1] rate of Km's change per newton */
    double tau_fat_ms; /* [ms] recovery time constant, > 0 */
    int r0_follows_km; /* 1: R0(t) = R0 + (Km(t) - Km_rest); 0: R0 fixed */
} fes_fatigue;

/**
 * fes_recruitment - Ben Hmed 2018 force-amplitude relation: a pulse of
 * current I [mA] scales its calcium input by
 *   lambda(I) = ar (tanh(bs (I - Is)) + cr),   lambda < 0 counts as 0.
 */
typedef struct fes_recruitment {
    double ar;        /* [-] amplitude of the tanh */
    double bs_per_ma; /* [mA^-1] steepness, > 0 */
    double Is_ma;     /* [mA] inflection current */
    double cr;        /* [-] offset */
} fes_recruitment;

/**
 * fes_width - Ding 2007 pulse-width dependence: a pulse of width pd [us]
 * sets the force scale, until the next pulse, to
 *   A(pd) = a_scale (1 - exp(-(pd - pd0)/pdt)),   0 for pd <= pd0,
 * with a_scale held in fes_params.A (so fatigue acts on a_scale).
 */
typedef struct fes_width {
    double pd0_us; /* [us] width below which a pulse gives no force, >= 0 */
    double pdt_us; /* [us] time constant of the width curve, > 0 */
} fes_width;

/** The model families: Ding's calcium and force (the default), or
 *  Veltink 1992's current-driven activation. */
enum { FES_FAMILY_DING = 0, FES_FAMILY_VELTINK = 1 };

/**
 * fes_veltink - Veltink et al. 1992's activation (IEEE Trans Biomed Eng
 * 39:368): a current I [mA], held over an interval, drives
 *   u = clamp((I - I_th)/(I_sat - I_th), 0, 1),   da/dt = (u - a)/Ta,
 *   F = Fmax a (mu with Riener's fitness).
 */
typedef struct fes_veltink {
    double Ta_ms;    /* [ms] activation time constant, > 0 */
    double I_th_ma;  /* [mA] threshold current, >= 0 */
    double I_sat_ma; /* [mA] saturation current, > I_th */
    double Fmax_n;   /* [N] largest force, > 0 */
} fes_veltink;

/**
 * fes_riener - Riener et al. 1996's fitness mu in [mu_min, 1], from 1:
 *   dmu/dt = (mu_min - mu) a / T_fat + (1 - mu)(1 - a) / T_rec.
 */
typedef struct fes_riener {
    double mu_min;   /* [-] fitness of the exhausted muscle, in [0, 1] */
    double T_fat_ms; /* [ms] fatigue time constant, > 0 */
    double T_rec_ms; /* [ms] recovery time constant, > 0 */
} fes_riener;

/** fes_params - one muscle: Ding's six parameters and the extensions. */
typedef struct fes_params {
    double A;        /* [N/ms] force scaling factor (A_rest with fatigue;
                        a_scale with a width block), > 0 */
    double R0;       /* [-] pulse-pair enhancement at zero interval, >= 1 */
    double tau_c_ms; /* [ms] calcium time constant, > 0 */
    double tau1_ms;  /* [ms] force decay without cross-bridges, > 0 */
    double tau2_ms;  /* [ms] force decay with cross-bridges, >= 0 */
    double Km;       /* [-] calcium sensitivity, > 0 */
    int has_fatigue;
    fes_fatigue fatigue;
    int has_recruitment;
    fes_recruitment recruitment;
    int has_width;
    fes_width width;
    int has_angle;   /* Marion 2009: A scaled by s(theta) (fes/joint.h) */
    fes_angle angle;
    int has_joint;   /* the muscle drives a knee (fes/joint.h) */
    fes_joint joint;
    int family;      /* FES_FAMILY_DING or FES_FAMILY_VELTINK (then the six
                        base parameters and Ding's blocks are unused) */
    fes_veltink veltink;
    int has_riener;  /* Veltink with Riener's fitness */
    fes_riener riener;
} fes_params;

/** Indices of the six base parameters, in the order of fes_param_names. */
enum {
    FES_P_A = 0,
    FES_P_TAU1,
    FES_P_TAU2,
    FES_P_KM,
    FES_P_R0,
    FES_P_TAU_C,
    FES_P_COUNT
};

/** Names of the six base parameters as used in JSON and on the CLI:
 *  "A", "tau1", "tau2", "Km", "R0", "tau_c". */
FES_API extern const char *const fes_param_names[FES_P_COUNT];

/** Units of the six base parameters ("N/ms", "ms", "ms", "", "", "ms"). */
FES_API extern const char *const fes_param_units[FES_P_COUNT];

/**
 * fes_param_index - index (FES_P_...) of a base parameter by name, or -1.
 * Case-sensitive; also accepts "tauc" and "tau_c_ms"-style aliases
 * ("tau1_ms", "tau2_ms", "tau_c_ms").
 */
FES_API int fes_param_index(const char *name);

/** fes_params_get - value of base parameter i (FES_P_...). */
FES_API double fes_params_get(const fes_params *p, int i);

/** fes_params_set - set base parameter i (FES_P_...) to v. */
FES_API void fes_params_set(fes_params *p, int i, double v);

/**
 * fes_params_preset - fill *p with a named preset:
 *   "paper"            Table 2 of the paper (A 1.755 N/ms, tau1 68.32 ms,
 *                      tau2 102.2 ms, Km 0.5631, R0 = Km + 1.04, tau_c 20 ms)
 *   "ding2003"         Ding et al. 2003 typical values (A 3.009 N/ms,
 *                      tau1 50.957 ms, tau2 124.4 ms, Km 0.103, R0 1.143,
 *                      tau_c 20 ms)
 *   "ding2003-fatigue" ding2003 plus the typical fatigue rates
 *   "hmed2018"         ding2003 plus the typical recruitment curve
 *   "ding2007"         Ding et al. 2007 with its width curve (a_scale
 *                      4.920 N/ms, pd0 131.405 us, pdt 194.138 us, tau1
 *                      60.601 ms, tau2 1 ms, Km 0.137, R0 = Km + 1.04,
 *                      tau_c 11 ms)
 *   "ding2007-fatigue" ding2007 plus Ding 2003's fatigue rates acting on
 *                      a_scale, tau1 and Km (R0 follows Km)
 *   "marion2009"       Marion et al. 2009 with its angle factor (A 1.473
 *                      N/ms at 90 deg, tau1 42.98 ms, tau2 105.36 ms, Km
 *                      0.128, R0 = Km + 1.168, tau_c 20 ms, a -0.000449,
 *                      b 0.0344, theta_ref 90 deg)
 *   "marion2009-fatigue" marion2009 plus its fatigue rates (provisional:
 *                      docs/knee.md), R0 fixed
 *   "veltink1992"      Veltink 1992 (Ta 260 ms, I_th 20 mA, I_sat 60 mA,
 *                      Fmax 350 N)
 *   "veltink1992-riener" veltink1992 plus Riener's fitness (mu_min 0.2,
 *                      T_fat 30000 ms, T_rec 50000 ms)
 * Returns FES_OK, or FES_EINVAL for an unknown name (*p untouched).
 */
FES_API int fes_params_preset(const char *name, fes_params *p);

/**
 * fes_params_r0_offset - the R0 - Km offset of p's family, which a fit that
 * frees Km keeps: FES_R0_KM_OFFSET_MARION with an angle block, else
 * FES_R0_KM_OFFSET.
 */
FES_API double fes_params_r0_offset(const fes_params *p);

/** Names of the presets, NULL-terminated (for help texts). */
FES_API extern const char *const fes_preset_names[];

/** fes_fatigue_default - Ding 2003's typical fatigue rates. */
FES_API void fes_fatigue_default(fes_fatigue *f);

/** fes_veltink_input - Veltink's normalised input u [-] of a current
 *  current_ma [mA]: (I - I_th)/(I_sat - I_th) clamped to [0, 1]. */
static inline double fes_veltink_input(const fes_veltink *v, double current_ma)
{
    const double u = (current_ma - v->I_th_ma) / (v->I_sat_ma - v->I_th_ma);
    return u > 1.0 ? 1.0 : u > 0.0 ? u : 0.0;
}

/** fes_recruitment_default - Ben Hmed 2018's typical recruitment curve. */
FES_API void fes_recruitment_default(fes_recruitment *r);

/**
 * fes_params_validate - check that every value is finite and in range:
 * A, tau_c, tau1, Km > 0; tau2 >= 0; R0 >= 1; with fatigue tau_fat > 0;
 * with recruitment bs > 0, ar > 0. On failure returns FES_EINVAL and says in
 * err which parameter and value are wrong (e.g. "tau1 = -5 ms: must be > 0").
 */
FES_API int fes_params_validate(const fes_params *p, fes_error *err);

/**
 * fes_recruit_lambda - the calcium scale of a pulse of current_ma [mA]:
 * ar (tanh(bs (I - Is)) + cr), clamped below at 0. Pure arithmetic.
 */
static inline double fes_recruit_lambda(const fes_recruitment *r, double current_ma)
{
    double l = r->ar * (tanh(r->bs_per_ma * (current_ma - r->Is_ma)) + r->cr);
    return l > 0.0 ? l : 0.0;
}

/**
 * fes_recruit_current - the inverse of fes_recruit_lambda: the current [mA]
 * whose scale is lambda. lambda <= 0 maps to the threshold current (where
 * lambda(I) = 0; or I = 0 if the curve is positive everywhere); a lambda at
 * or above the curve's supremum ar (1 + cr) has no inverse and returns +inf.
 */
FES_API double fes_recruit_current(const fes_recruitment *r, double lambda);

/**
 * fes_width_fraction - the fraction A(pd)/a_scale of a pulse of width_us
 * [us]: 1 - exp(-(pd - pd0)/pdt), 0 at or below pd0. Pure arithmetic.
 */
static inline double fes_width_fraction(const fes_width *w, double width_us)
{
    if (!(width_us > w->pd0_us))
        return 0.0;
    return -expm1(-(width_us - w->pd0_us) / w->pdt_us);
}

/**
 * fes_width_inverse - the inverse of fes_width_fraction: the width [us]
 * whose fraction is q. q <= 0 maps to pd0; q >= 1 has no inverse and
 * returns +inf.
 */
static inline double fes_width_inverse(const fes_width *w, double q)
{
    if (!(q > 0.0))
        return w->pd0_us;
    if (!(q < 1.0))
        return (double)INFINITY;
    return w->pd0_us - w->pdt_us * log1p(-q);
}

/**
 * fes_model_dfdt - Eq. 2: dF/dt [N/ms] for calcium cn [-] and force F [N]
 * with the (possibly fatigued) A [N/ms], tau1 [ms], Km and tau2 [ms].
 */
static inline double fes_model_dfdt(double A, double tau1, double tau2, double Km,
                                    double cn, double F)
{
    double x = cn / (Km + cn);
    return A * x - F / (tau1 + tau2 * x);
}

#ifdef __cplusplus
}
#endif

#endif /* FES_MODEL_H */
