#!/usr/bin/env python3
"""lab_identify.py - what a lab writes instead of `fes identify`, to time fes against it.

Ding's model (docs/model.md) written as a lab would: Eq. 1 with its explicit sum over past
pulses, integrated by scipy's solve_ivp (RK45, rtol = atol = 1e-8) restarted at every pulse,
and fitted by scipy's bounded least_squares (trust region reflective, 2-point Jacobian) from
one start at Ding 2003's typical values (the ding2003 preset), with R0 = Km + 1.04, tau_c = 20
ms and fes identify's default bounds: the same data, the same G (Eq. 6).

usage: bench/lab_identify.py [DATA.csv [SPEC]] [--repeat N] [--simulate]
  DATA.csv  t_ms,force_n (default data/virtual-subject/ident_cft80_cft30.csv)
  SPEC      its pulse train (default cft80:1000,rest:500,cft30:1000,rest:500)
  --repeat N   fit N times and report the best time (default 1)
  --simulate   also time solve_ivp on 6 s of CFT30 (the fes simulate comparison)

Prints `lab_identify_time: S s`, `lab_identify_G: G N^2` (and `lab_simulate_time: S s`), the
figure lines scripts/bench.sh reads. Needs numpy and scipy (Debian: python3-scipy); nothing in
the tests needs it.
"""
import math
import os
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

TAU_C = 20.0
DING2003 = [3.009, 50.957, 124.4, 0.103]  # A [N/ms], tau1 [ms], tau2 [ms], Km
LB = [0.05, 1.0, 0.0, 0.005]
UB = [20.0, 500.0, 1000.0, 5.0]


def pulses_of(spec):
    """Pulse times [ms] of a cftN:D / rest:D spec, as fes_train_parse builds them."""
    t0, out = 0.0, []
    for seg in spec.split(","):
        kind, dur = seg.split(":")
        dur = float(dur)
        if kind.startswith("cft"):
            period = float(kind[3:])
            k = 0
            while k * period < dur:
                out.append(t0 + k * period)
                k += 1
        elif kind != "rest":
            raise SystemExit("lab_identify: only cftN:D and rest:D segments")
        t0 += dur
    return np.array(out)


def simulate(theta, pulses, t_eval):
    """Force [N] at t_eval (sorted) for theta = (A, tau1, tau2, Km), from rest."""
    A, tau1, tau2, Km = theta
    R0 = Km + 1.04
    R = np.ones(len(pulses))
    R[1:] = 1.0 + (R0 - 1.0) * np.exp(-np.diff(pulses) / TAU_C)
    force = np.zeros(len(t_eval))
    y = np.zeros(2)  # C_N, F
    edges = list(pulses) + [max(t_eval[-1], pulses[-1]) + 1e-9]
    for i in range(len(pulses)):
        a, b = edges[i], edges[i + 1]
        ti, Ri = pulses[: i + 1], R[: i + 1]

        def rhs(t, s):
            drive = np.sum(Ri * np.exp(-(t - ti) / TAU_C))
            cn, f = s
            x = cn / (Km + cn)
            return [(drive - cn) / TAU_C, A * x - f / (tau1 + tau2 * x)]

        lo, hi = np.searchsorted(t_eval, a), np.searchsorted(t_eval, b)
        te = np.concatenate([t_eval[lo:hi], [b]])
        sol = solve_ivp(rhs, (a, b), y, method="RK45", rtol=1e-8, atol=1e-8, t_eval=te)
        force[lo:hi] = sol.y[1, :-1]
        y = sol.y[:, -1]
    return force


def fit(t, f, pulses):
    def resid(theta):
        return (simulate(theta, pulses, t) - f) / math.sqrt(len(t))

    r = least_squares(resid, DING2003, bounds=(LB, UB), method="trf", jac="2-point")
    return r.x, float(np.dot(r.fun, r.fun)), r.nfev


def main(argv):
    here = os.path.dirname(os.path.abspath(__file__))
    args = [a for a in argv if not a.startswith("--")]
    repeat = 1
    if "--repeat" in argv:
        repeat = int(argv[argv.index("--repeat") + 1])
        args.remove(str(repeat))
    data = args[0] if args else os.path.join(here, "..", "data", "virtual-subject",
                                             "ident_cft80_cft30.csv")
    spec = args[1] if len(args) > 1 else "cft80:1000,rest:500,cft30:1000,rest:500"
    rows = np.loadtxt(data, delimiter=",", skiprows=1)
    t, f = rows[:, 0], rows[:, 1]
    pulses = pulses_of(spec)
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        x, G, nfev = fit(t, f, pulses)
        best = min(best, time.perf_counter() - t0)
    print(f"lab identify (least_squares over solve_ivp RK45 1e-8): {best:.2f} s (best of {repeat}),"
          f" {nfev} evaluations, G {G:.6g} N^2, A {x[0]:.5g} tau1 {x[1]:.5g} tau2 {x[2]:.5g}"
          f" Km {x[3]:.5g}")
    print(f"lab_identify_time: {best:.6g} s")
    print(f"lab_identify_G: {G:.6g} N^2")
    if "--simulate" in argv:
        p6 = pulses_of("cft30:6000")
        t6 = np.arange(0.0, 6001.0)
        t0 = time.perf_counter()
        simulate([1.755, 68.32, 102.2, 0.5631], p6, t6)
        s = time.perf_counter() - t0
        print(f"lab simulate (solve_ivp RK45 1e-8, 6 s of CFT30, paper preset): {s:.3f} s")
        print(f"lab_simulate_time: {s:.6g} s")


if __name__ == "__main__":
    main(sys.argv[1:])
