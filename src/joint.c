/*
 * joint.c - the seated knee's parameters: the preset, validation, the
 * passive rest angle; and the check of Marion's angle factor (see
 * fes/joint.h; the equations and their sources in docs/knee.md).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/joint.h"
#include "fes_internal.h"

const char *const fes_joint_preset_names[] = {"knee", NULL};

/* The flexing torque of gravity and the passive moment [N m] at theta_deg,
 * at rest and without the muscle. */
static double rest_torque(const fes_joint *j, double theta_deg)
{
    return j->mass_kg * FES_GRAVITY * j->com_m * cos(theta_deg * FES_RAD_PER_DEG) +
           j->passive_scale * fes_knee_passive_nm(theta_deg, j->hip_deg, j->ankle_deg);
}

double fes_joint_equilibrium_deg(const fes_joint *j)
{
    /* The hyperextension term makes the torque strongly flexing below 0 and
     * gravity extends beyond 90 deg: the first sign change from above
     * hyperextension is the posture the leg hangs in. 1 deg scan steps,
     * then bisection to the last bit. */
    double lo = -60.0, flo = rest_torque(j, lo);
    for (double hi = lo + 1.0; hi <= 180.0; hi += 1.0) {
        double fhi = rest_torque(j, hi);
        if (flo > 0 && !(fhi > 0)) {
            for (int it = 0; it < 200 && hi - lo > 1e-13; it++) {
                double mid = 0.5 * (lo + hi);
                if (rest_torque(j, mid) > 0)
                    lo = mid;
                else
                    hi = mid;
            }
            return 0.5 * (lo + hi);
        }
        lo = hi;
        flo = fhi;
    }
    return FES_NAN;
}

int fes_joint_preset(const char *name, fes_joint *j)
{
    if (!name || strcmp(name, "knee") != 0)
        return FES_FAIL(FES_EINVAL);
    memset(j, 0, sizeof *j);
    /* de Leva (1996) Table 4, male: shank 3.161 kg, foot 1.000 kg, the
     * foot's mass at the ankle (docs/knee.md gives the sums) */
    j->mass_kg = 4.161;
    j->com_m = 0.2513;
    j->inertia_kgm2 = 0.3481;
    j->damping_nms_per_rad = 0.27;
    j->hip_deg = 90.0;
    j->ankle_deg = 0.0;
    j->passive_scale = 1.0;
    j->moment_arm_m = 0.045;
    j->theta0_deg = fes_joint_equilibrium_deg(j);
    j->omega0_deg_s = 0.0;
    return FES_OK;
}

static int bad(fes_error *err, const char *key, double v, const char *rule)
{
    return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "joint: %s = %.9g: %s", key, v,
                         rule);
}

int fes_joint_validate(const fes_joint *j, fes_error *err)
{
    const struct {
        const char *key;
        double v, lo, hi;
        int open_lo;
    } r[] = {
        {"mass_kg", j->mass_kg, 0, 1e4, 1},
        {"com_m", j->com_m, 0, 10, 0},
        {"inertia_kgm2", j->inertia_kgm2, 0, 1e4, 1},
        {"damping_nms_per_rad", j->damping_nms_per_rad, 0, 1e4, 0},
        {"hip_deg", j->hip_deg, -180, 180, 0},
        {"ankle_deg", j->ankle_deg, -180, 180, 0},
        {"passive_scale", j->passive_scale, 0, 1e3, 0},
        {"theta0_deg", j->theta0_deg, -180, 180, 0},
        {"omega0_deg_s", j->omega0_deg_s, -1e5, 1e5, 0},
    };
    for (size_t i = 0; i < sizeof r / sizeof r[0]; i++) {
        if (!isfinite(r[i].v))
            return bad(err, r[i].key, r[i].v, "must be finite");
        if (r[i].open_lo ? !(r[i].v > r[i].lo) : !(r[i].v >= r[i].lo))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "joint: %s = %.9g: must be %s %g",
                                 r[i].key, r[i].v, r[i].open_lo ? ">" : ">=", r[i].lo);
        if (!(r[i].v <= r[i].hi))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "joint: %s = %.9g: must be <= %g", r[i].key, r[i].v, r[i].hi);
    }
    if (!j->cubic) {
        if (!(isfinite(j->moment_arm_m) && j->moment_arm_m > 0 && j->moment_arm_m <= 10))
            return bad(err, "moment_arm_m", j->moment_arm_m, "must be finite, > 0 and <= 10 m");
        return FES_OK;
    }
    for (int k = 0; k < 4; k++)
        if (!isfinite(j->arm_cubic[k]))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "joint: moment_arm_cubic_m[%d] = %.9g: must be finite", k,
                                 j->arm_cubic[k]);
    /* positive over the fitted range (a cubic has at most two extrema: a
     * fine grid finds a dip below 0 of any width that matters) */
    for (int k = 0; k <= 1200; k++) {
        double q = (double)k * (120.0 / 1200.0) * FES_RAD_PER_DEG;
        double rq = fes_joint_moment_arm_m(j, q);
        if (!(rq > 0 && rq <= 10))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "joint: moment_arm_cubic_m gives r = %.9g m at %.4g deg: the "
                                 "moment arm must be > 0 and <= 10 m over 0-120 deg",
                                 rq, q * FES_DEG_PER_RAD);
    }
    return FES_OK;
}

int fes_angle_validate(const fes_angle *g, fes_error *err)
{
    if (!isfinite(g->a))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "angle: a = %.9g: must be finite",
                             g->a);
    if (!isfinite(g->b))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "angle: b = %.9g: must be finite",
                             g->b);
    if (!(isfinite(g->theta_ref_deg) && fabs(g->theta_ref_deg) <= 180))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "angle: theta_ref_deg = %.9g: must be finite and within +-180 deg",
                             g->theta_ref_deg);
    return FES_OK;
}
