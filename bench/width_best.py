#!/usr/bin/env python3
"""width_best.py - a width loop tuned by `fes tune --actuate width` against the best width
sequence on the same reference (docs/control.md, section 6: the table of the refinement).

For each case: tune (one run, seed 1), play the tuned loop with fes.control, then optimise
every pulse's width within 20-500 us (L-BFGS-B, continuous widths, from the loop's own widths
and from 300 us everywhere) on the MSE of the 1 ms grid, scoring by fes.simulate; the loop's
widths replayed the same way must give the loop's MSE.

usage: PYTHONPATH=build/python /usr/bin/python3 bench/width_best.py [BUILD]
Needs numpy and scipy (Debian: python3-scipy); nothing in the tests needs it.
"""
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
from scipy.optimize import minimize

import fes

BUILD = sys.argv[1] if len(sys.argv) > 1 else "build"
CASES = [("ding2007", "100@1000", 25), ("ding2007-fatigue", "100@3000", 25),
         ("ding2007", "120@800,60@800", 40), ("ding2007", "30@500,90@500,150@500", 20),
         ("ding2007", "60@600,120@600,40@600", 25), ("ding2007", "50@1000,150@1000", 30)]


def case(model, ref, period, tmp):
    out = os.path.join(tmp, "t.json")
    subprocess.run([os.path.join(BUILD, "fes"), "tune", "--model", model, "--period",
                    str(period), "--ref", ref, "--actuate", "width", "--json", out],
                   check=True, capture_output=True)
    t = json.load(open(out))
    r = fes.control(model, (t["Kp"], t["Ki"], t["Kd"]), period, ref, actuate="width")
    tp = np.array(r["pulses"]["t_ms"])
    w0 = np.array(r["pulses"]["width_us"])
    refn = np.array(r["ref_n"])
    end = float(r["t_ms"][-1])

    def mse(w):
        s = fes.simulate(model, {"t_ms": tp, "width_us": np.clip(w, 20, 500), "end_ms": end})
        return float(np.mean((s["force_n"][:len(refn)] - refn) ** 2))

    replay = mse(w0)
    assert abs(replay - r["mse"]) <= 1e-9 * r["mse"], (replay, r["mse"])
    best = replay
    for start in (w0, np.full_like(w0, 300.0)):
        o = minimize(mse, start, method="L-BFGS-B", bounds=[(20, 500)] * len(w0),
                     options={"maxiter": 2000, "maxfun": 10 ** 7, "eps": 1e-4})
        best = min(best, o.fun)
    rf = t.get("refine", {})
    print(f"{model:17s} {ref:24s} T {period:2d} ms: PSO alone {rf.get('pso_mse', t['mse']):.4g}, "
          f"tuned {t['mse']:.4g} (from {rf.get('from', '-')}), SIMC "
          f"{t['baseline']['simc']['mse']:.4g}, best widths {best:.4g} N^2: "
          f"ratio {t['mse'] / best:.3g}", flush=True)


with tempfile.TemporaryDirectory() as tmp:
    for c in CASES:
        case(*c, tmp)
