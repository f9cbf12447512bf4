"""Reference counts and memory stay flat over 10,000 calls, successful and
failing (CPython 3.11's None, True and False are counted objects, so a
missing or extra reference to them shows too)."""
import gc
import sys

import numpy as np
import pytest

import fes

N = 10_000


def rss_kb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4  # resident pages of 4 KiB


def counts(objs):
    return [sys.getrefcount(o) for o in objs]


def flat(fn, objs, n=N):
    # warm up: caches, allocator arenas (a session's JSON results grow
    # malloc's arena by about 0.9 MB over its first few thousand calls,
    # once, then not at all)
    for _ in range(2000):
        fn()
    gc.collect()
    before, rss0 = counts(objs), rss_kb()
    for _ in range(n):
        fn()
    gc.collect()
    after, rss1 = counts(objs), rss_kb()
    # a leak of one reference per call would show as 10,000 (n)
    assert all(abs(a - b) <= 2 for a, b in zip(after, before)), (before, after)
    # A leak of one 8-byte pointer per call would be 80 kB; a leaked
    # result array of these calls at least 800 kB.
    assert rss1 - rss0 < 1024, f"resident memory grew by {rss1 - rss0} kB"


T = np.arange(0.0, 200.0, 25.0)
A = np.linspace(0.5, 1.5, T.size)
MODEL = {"params": {"A": 1.755, "tau1": 68.32, "tau2": 102.2, "Km": 0.5631}}
TRAIN = {"t_ms": T, "alpha": A}
SPEC = "cft30:200"


def simulate():
    r = fes.simulate(MODEL, TRAIN, sample_ms=2.0, until_ms=200)
    assert r["force_n"].size == 101


def simulate_spec():
    fes.simulate("ding2003-fatigue", SPEC, until_ms=100)


def control():
    r = fes.control("paper", (0.09, 0.001, 0.15), 25, "60@100,80@100")
    assert r["fault"] is None


def sim_steps():
    s = fes.Sim(MODEL)
    s.pulse(1.0)
    s.advance(10.0)
    s.pulse(scale=0.5, width_us=300)
    s.advance(30.0)
    return s.force


def bad_calls():
    for call in (lambda: fes.simulate(MODEL, {"t_ms": T, "alpha": -A}),
                 lambda: fes.simulate("paper", "cft30:,"),
                 lambda: fes.simulate({"params": {"A": 1}}, SPEC),
                 lambda: fes.control("paper", (0.1, 0, 0), 25, "60@100", anti_windup="x"),
                 lambda: fes.control("paper", {"Kp": 1}, 25, "60@100"),
                 lambda: fes.identify([(T, T, SPEC)], free="A,nope")):
        with pytest.raises((ValueError, TypeError)):
            call()


@pytest.mark.parametrize("fn", [simulate, simulate_spec, control, sim_steps, bad_calls])
def test_flat_over_10000_calls(fn):
    flat(fn, [None, True, False, MODEL, MODEL["params"], TRAIN, T, A, SPEC])


def test_flat_over_fits_and_tunings():
    t = np.arange(0.0, 301.0)
    f = fes.simulate("paper", "cft30:300")["force_n"]
    objs = [None, True, False, t, f, SPEC]
    # 10,000 short PSO fits; Levenberg-Marquardt and tuning (with its
    # classical baseline, a 20 s open-loop step) cost more: fewer calls
    flat(lambda: fes.identify([(t, f, SPEC)], runs=1, swarm=4, iters=3, threads=1,
                              refine="none"), objs)
    flat(lambda: fes.identify([(t, f, SPEC)], runs=1, swarm=4, iters=3, threads=1), objs, n=300)
    flat(lambda: fes.tune("paper", 25, "60@100", swarm=3, iters=2), objs, n=300)
    flat(lambda: fes.validate("paper", [(t, f, SPEC)]), objs)
