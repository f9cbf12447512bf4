/*
 * fes/joint.h - a seated knee driven by the muscle model, and the muscle's
 * angle dependence (Marion et al. 2009).
 *
 * The knee: the shank and foot swing as one rigid body about a fixed knee
 * axis, the thigh horizontal and supported (the structure of Ferrarin &
 * Pedotti 2000, IEEE Trans Rehabil Eng 8:342):
 *
 *     J theta'' = m g l_c cos(theta) + s_p M_pass(theta) - B theta' - r(theta) F
 *
 * theta is knee flexion (0 = full extension, 90 deg = shank vertical,
 * negative = hyperextension); torques are flexing-positive, so the
 * quadriceps' extending torque r(theta) F enters with a minus sign. M_pass
 * is Riener & Edrich's passive elastic moment (J Biomech 32:539, 1999) at the
 * joint's hip and ankle angles, scaled by s_p (1 as published, 0 none).
 * r is a constant moment arm, or a cubic in theta [rad] with theta clamped
 * to [0, 120] deg, the range it was fitted on.
 *
 * Marion's angle factor (Marion et al. 2009, Muscle Nerve 40:573; a and b
 * as given with Marion et al. 2013, J NeuroEng Rehabil 10:13) scales A:
 *     s(theta) = 1 + a (theta_ref - theta)^2 + b (theta_ref - theta),
 * theta in degrees, negative values clamped at 0 (docs/knee.md).
 *
 * Units: theta in degrees at the interface, rad inside the torque balance;
 * omega in deg/s at the interface, rad/s inside; torque N m; time ms.
 * Pure arithmetic: nothing here allocates or prints.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_JOINT_H
#define FES_JOINT_H

#include <math.h>

#include "fes/base.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Standard gravity [m/s^2]. */
#define FES_GRAVITY 9.80665
/** Degrees per radian and radians per degree. */
#define FES_DEG_PER_RAD 57.295779513082320876798
#define FES_RAD_PER_DEG 0.017453292519943295769237

/** fes_joint - a seated knee (the `joint` block of a model file). */
typedef struct fes_joint {
    double mass_kg;      /* [kg] shank + foot, > 0 */
    double com_m;        /* [m] centre of mass from the knee axis, >= 0 */
    double inertia_kgm2; /* [kg m^2] about the knee axis, > 0 */
    double damping_nms_per_rad; /* [N m s/rad] viscous damping B, >= 0 */
    double hip_deg;      /* [deg] hip flexion (90 seated) */
    double ankle_deg;    /* [deg] ankle angle, plantarflexion-positive */
    double passive_scale; /* [-] factor on the passive moment, >= 0 */
    int cubic;           /* 1: r(theta) = c0 + c1 q + c2 q^2 + c3 q^3 */
    double moment_arm_m; /* [m] constant moment arm (cubic == 0), > 0 */
    double arm_cubic[4]; /* [m, m/rad, m/rad^2, m/rad^3] (cubic == 1) */
    double theta0_deg;   /* [deg] starting angle */
    double omega0_deg_s; /* [deg/s] starting angular velocity */
} fes_joint;

/** fes_angle - Marion's angle factor on A. */
typedef struct fes_angle {
    double a;             /* [deg^-2] */
    double b;             /* [deg^-1] */
    double theta_ref_deg; /* [deg] the angle A was identified at */
} fes_angle;

/**
 * fes_joint_preset - fill *j with a named joint: "knee", the de Leva (1996)
 * male shank and foot (4.161 kg, COM 0.2513 m, J 0.3481 kg m^2), B 0.27
 * N m s/rad, hip 90 deg, ankle 0, passive 1, moment arm 0.045 m, at rest at
 * its passive equilibrium (about 77.19 deg). FES_EINVAL for another name.
 */
FES_API int fes_joint_preset(const char *name, fes_joint *j);

/** Names of the joint presets, NULL-terminated. */
FES_API extern const char *const fes_joint_preset_names[];

/**
 * fes_joint_validate - every value finite; mass, inertia > 0; com,
 * damping, passive_scale >= 0; hip and ankle within +-180 deg; the moment
 * arm > 0 (constant) or positive over 0-120 deg (cubic); theta0 within
 * +-180 deg; omega0 within +-1e5 deg/s. FES_EINVAL with err naming the key.
 */
FES_API int fes_joint_validate(const fes_joint *j, fes_error *err);

/**
 * fes_joint_equilibrium_deg - the passive rest angle [deg]: where gravity
 * and the passive moment balance (F = 0, omega = 0), the first sign change
 * from 0 towards 180 deg, to 1e-12 deg. NaN when none lies in [-60, 180].
 */
FES_API double fes_joint_equilibrium_deg(const fes_joint *j);

/**
 * fes_knee_passive_nm - Riener & Edrich's passive knee moment [N m],
 * flexing-positive, at knee flexion theta_deg, hip flexion hip_deg and
 * ankle angle ankle_deg (all degrees), unscaled.
 */
static inline double fes_knee_passive_nm(double theta_deg, double hip_deg, double ankle_deg)
{
    return exp(1.800 - 0.0460 * ankle_deg - 0.0352 * theta_deg + 0.0217 * hip_deg) -
           exp(-3.971 - 0.0004 * ankle_deg + 0.0495 * theta_deg - 0.0128 * hip_deg) - 4.820 +
           exp(2.220 - 0.150 * theta_deg);
}

/** fes_joint_moment_arm_m - r(theta) [m] at theta_rad (the cubic's
 *  argument clamped to [0, 120] deg). */
static inline double fes_joint_moment_arm_m(const fes_joint *j, double theta_rad)
{
    if (!j->cubic)
        return j->moment_arm_m;
    double q = theta_rad;
    const double qmax = 120.0 * FES_RAD_PER_DEG;
    if (q < 0.0)
        q = 0.0;
    else if (q > qmax)
        q = qmax;
    const double *c = j->arm_cubic;
    return c[0] + q * (c[1] + q * (c[2] + q * c[3]));
}

/**
 * fes_angle_factor - Marion's s(theta) [-] at theta_deg: 1 + a d^2 + b d
 * with d = theta_ref - theta, clamped below at 0.
 */
static inline double fes_angle_factor(const fes_angle *g, double theta_deg)
{
    const double d = g->theta_ref_deg - theta_deg;
    const double s = 1.0 + g->a * d * d + g->b * d;
    return s > 0.0 ? s : 0.0;
}

/** fes_angle_validate - a, b and theta_ref finite (|theta_ref| <= 180). */
FES_API int fes_angle_validate(const fes_angle *g, fes_error *err);

#ifdef __cplusplus
}
#endif

#endif /* FES_JOINT_H */
