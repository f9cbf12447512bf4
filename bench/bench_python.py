#!/usr/bin/env python3
"""The Python module's overhead against the C library and the fes command,
and how a thread-parallel batch of fits scales (docs/python.md).

Run by `make bench` (PYTHONPATH=build/python /usr/bin/python3
bench/bench_python.py build). Each figure is the best of several batches;
the C library's figures come from build/bench/bench_calls (the same
workloads, made the way the module makes them).
"""
import concurrent.futures as cf
import os
import pathlib
import statistics
import subprocess
import sys
import time

import numpy as np

import fes

build = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "build").resolve()
src = pathlib.Path(__file__).resolve().parents[1]
FES = build / "fes"
GAINS = (0.0935, 0.0012, 0.1511)


def per_call_us(fn, n, batches=9):
    """The best batch's time per call: the least disturbed on a shared
    machine (bench_calls takes the same statistic)."""
    v = []
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        v.append((time.perf_counter() - t0) / n * 1e6)
    return min(v)


def cli_us(args, n=15):
    v = []
    for _ in range(n):
        t0 = time.perf_counter()
        subprocess.run([str(FES), *args], check=True, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        v.append((time.perf_counter() - t0) * 1e6)
    return statistics.median(v)


def c_figures():
    exe = build / "bench" / "bench_calls"
    if not exe.exists():
        return {}
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    return {w: float(us) for _, w, us in (line.split() for line in out.splitlines())}


def sim_steps():
    s = fes.Sim("paper")
    t = [0.0]

    def step():
        t[0] += 25.0
        s.advance(t[0])
        s.pulse(1.0)
    return step


c = c_figures()
rows = [
    ("simulate_tiny", "simulate paper cft30:1 (2 rows)",
     lambda: fes.simulate("paper", "cft30:1"), 20000,
     ["simulate", "--model", "paper", "--train", "cft30:1", "-o", "/dev/null"]),
    ("simulate_short", "simulate paper cft30:100 (101 rows)",
     lambda: fes.simulate("paper", "cft30:100"), 2000,
     ["simulate", "--model", "paper", "--train", "cft30:100", "-o", "/dev/null"]),
    ("simulate_long", "simulate paper cft30:20000 (20001 rows)",
     lambda: fes.simulate("paper", "cft30:20000"), 20,
     ["simulate", "--model", "paper", "--train", "cft30:20000", "-o", "/dev/null"]),
    ("control", "control paper, Table 1 gains, 80@1000",
     lambda: fes.control("paper", GAINS, 20, "80@1000"), 20,
     ["control", "--model", "paper", "--gains", "0.0935,0.0012,0.1511", "--period", "20",
      "--ref", "80@1000", "-o", "/dev/null"]),
    ("sim_step", "Sim: advance 25 ms + pulse", sim_steps(), 100000, None),
]
print(f"per call [us] (best of 9 batches; CLI: median of 15 runs; {os.cpu_count()} cores, load "
      f"{os.getloadavg()[0]:.1f})")
print(f"{'workload':<42} {'C library':>10} {'Python':>10} {'overhead':>10} {'fes CLI':>10}")
for key, label, fn, n, args in rows:
    py = per_call_us(fn, n)
    cc = c.get(key, float("nan"))
    cli = cli_us(args) if args else float("nan")
    print(f"{label:<42} {cc:10.1f} {py:10.1f} {py - cc:10.1f} {cli:10.0f}")

# one fit: the paper's budget, one run (PSO only), on the 3 s recording
d = np.genfromtxt(src / "data/virtual-subject/ident_cft80_cft30.csv", delimiter=",", names=True)
spec = "cft80:1000,rest:500,cft30:1000,rest:500"
data = [(d["t_ms"], d["force_n"], spec)]


def fit(seed=1):
    return fes.identify(data, runs=1, seed=seed, refine="none", threads=1)


py_fit = per_call_us(fit, 3, batches=5)  # best of 5
cli_fit = cli_us(["identify", "--data", str(src / "data/virtual-subject/ident_cft80_cft30.csv"),
                  "--train", spec, "--runs", "1", "--refine", "none", "--threads", "1", "-q"],
                 n=5)
print(f"{'identify 1 run x 10 x 100 (3001 samples)':<42} {'':>10} {py_fit / 1e3:9.1f}m "
      f"{'':>10} {cli_fit / 1e3:9.1f}m  (ms)")

# a batch of independent fits on Python threads (the GIL is released)
batch = 8
print(f"\nbatch of {batch} fits (1 run each, threads=1 inside), Python threads:")
base = None
for workers in (1, 2, 4):
    v, u = [], []
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.process_time()
        with cf.ThreadPoolExecutor(workers) as ex:
            list(ex.map(fit, range(1, batch + 1)))
        v.append(time.perf_counter() - t0)
        u.append((time.process_time() - c0) / v[-1])
    wall = statistics.median(v)
    base = base or wall
    # CPU seconds per wall second: above 1 only if the fits ran in parallel
    print(f"  {workers} thread{'s' if workers > 1 else ' '}: {wall:6.3f} s, "
          f"speed-up {base / wall:4.2f}, cores busy {statistics.median(u):4.2f}")
