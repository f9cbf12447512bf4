#!/usr/bin/env python3
"""fes quickstart: what a notebook user does with a subject's recordings.

  1. load the recordings of data/virtual-subject (CSV t_ms,force_n and a
     manifest.json naming each one's pulse train),
  2. identify the muscle model on the identification recording,
  3. validate it on the other recordings,
  4. tune the PID gains on closed-loop scenarios,
  5. run the closed loop on a staircase,
  6. plot all of it with matplotlib.

Run: PYTHONPATH=build/python /usr/bin/python3 examples/quickstart.py [OUT_DIR]
(a non-interactive backend such as MPLBACKEND=Agg writes the figure only).
"""
import json
import pathlib
import sys

import matplotlib.pyplot as plt
import numpy as np

import fes

HERE = pathlib.Path(__file__).resolve().parent
SUBJECT = HERE.parent / "data" / "virtual-subject"
out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else ".")
out.mkdir(parents=True, exist_ok=True)

# 1. the recordings: numpy arrays and the train that produced each
manifest = json.loads((SUBJECT / "manifest.json").read_text())


def load(entry):
    d = np.genfromtxt(SUBJECT / entry["data"], delimiter=",", names=True)
    return d["t_ms"], d["force_n"], entry["train"], entry["label"]


ident = [load(e) for e in manifest["identification"]]
valid = [load(e) for e in manifest["validation"]]

# 2. identification: PSO then Levenberg-Marquardt (the CLI's defaults)
model = fes.identify(ident, seed=1)
p = model["params"]
print("identified: " + ", ".join(f"{k} {p[k]:.4g}" for k in ("A", "tau1", "tau2", "Km", "R0")),
      f"(G {model['G']:.3g} N^2)")

# 3. validation on the other recordings
scores = fes.validate(model, valid)
for r in scores["recordings"]:
    print(f"  {r['data']:<18} RMSE {r['rmse']:.3g} N, R^2 {r['r2']:.4f}")

# 4. tuning the PID on three plateaus, a pulse every 20 ms (CFT20)
gains = fes.tune(model, 20, ["80@1000", "120@1000", "150@1000"], seed=1)
print(f"gains: Kp {gains['Kp']:.4g}, Ki {gains['Ki']:.4g}, Kd {gains['Kd']:.4g}"
      f" (mean MSE {gains['mse']:.3g} N^2; Table 1's {gains['table1']['mse']:.3g})")

# 5. the closed loop on a staircase
loop = fes.control(model, gains, 20, "80@1000,130@1000,180@1000")
print(f"closed loop: RMSE {loop['rmse']:.3g} N, alpha up to {loop['alpha_max']:.3g}, "
      f"current up to {loop['current_max_ma']:.3g} mA")

# 6. the figure
fig, ax = plt.subplots(3, 1, figsize=(8, 9), constrained_layout=True)
t, f, train, label = ident[0]
sim = fes.simulate(model, train, until_ms=t[-1])
ax[0].plot(t, f, ".", ms=1, color="0.6", label="recording")
ax[0].plot(sim["t_ms"], sim["force_n"], label="identified model")
ax[0].set(title=f"identification: {label}", xlabel="t [ms]", ylabel="force [N]")
ax[0].legend()
for (t, f, train, label), r in zip(valid, scores["recordings"]):
    sim = fes.simulate(model, train, until_ms=t[-1])
    ax[1].plot(sim["t_ms"], sim["force_n"], label=f"{label}: R$^2$ {r['r2']:.3f}")
    ax[1].plot(t, f, ".", ms=0.5, color="0.7")
ax[1].set(title="validation", xlabel="t [ms]", ylabel="force [N]")
ax[1].legend(fontsize="small")
ax[2].plot(loop["t_ms"], loop["ref_n"], "k--", label="reference")
ax[2].plot(loop["t_ms"], loop["force_n"], label="force")
ax2 = ax[2].twinx()
ax2.step(loop["pulses"]["t_ms"], loop["pulses"]["current_ma"], where="post", color="C3",
         lw=0.8, label="current")
ax2.set_ylabel("current [mA]")
ax[2].set(title="closed loop (PSO-tuned PID)", xlabel="t [ms]", ylabel="force [N]")
ax[2].legend(loc="upper left")
fig.savefig(out / "quickstart.png", dpi=100)
print(f"figure: {out / 'quickstart.png'}")
