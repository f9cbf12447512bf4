"""Long calls release the GIL: another Python thread makes progress while
one runs. No timing threshold: the other thread's work is a fixed amount
that takes a few ms; it must finish while the long call (seconds) is still
inside the library, which cannot happen if the call holds the GIL (the
other thread would then only run after the call returned)."""
import threading

import numpy as np
import pytest

import fes
from conftest import recording

SPEC = "cft80:1000,rest:500,cft30:1000,rest:500"


def long_fit():
    t, f = recording("ident_cft80_cft30.csv")
    return lambda: fes.identify([(t, f, SPEC)], runs=6, threads=1)


CALLS = {
    "identify": long_fit,
    "simulate": lambda: (lambda: fes.simulate("paper", "cft30:6000000", sample_ms=100)),
    "validate": lambda: (lambda: fes.validate(
        "ding2003-fatigue", [(np.arange(0.0, 4e6, 10.0), np.zeros(400000), "cft30:4000000")])),
    "control": lambda: (lambda: fes.control("paper", (0.09, 0.001, 0.15), 20, "100@3000000")),
    "tune": lambda: (lambda: fes.tune("paper", 20, ["80@5000", "120@5000"], iters=100)),
}


@pytest.mark.parametrize("name", sorted(CALLS))
def test_another_thread_runs_during_a_long_call(name):
    call = CALLS[name]()
    inside = threading.Event()
    finished = threading.Event()
    errors = []

    def worker():
        try:
            inside.set()
            call()
        except Exception as e:  # pragma: no cover - reported below
            errors.append(e)
        finished.set()

    th = threading.Thread(target=worker)
    th.start()
    inside.wait()
    # A fixed amount of bytecode (tens of ms, several GIL switch intervals):
    # if the worker held the GIL, this loop would start only when the call
    # returned, and the worker would set `finished` at its first turn of
    # the GIL, before the loop ends.
    done = 0
    for i in range(400000):
        done += i
    raced = finished.is_set()
    th.join()
    assert not errors, errors
    assert done == sum(range(400000))
    assert not raced, f"{name}: the other thread only ran after the call returned"


def test_two_threads_of_fits_give_the_results_of_one():
    t, f = recording("ident_cft80_cft30.csv")
    seeds = [1, 2, 3, 4]
    alone = [fes.identify([(t, f, SPEC)], runs=1, seed=s, threads=1)["params"] for s in seeds]
    out = {}

    def fit(s):
        out[s] = fes.identify([(t, f, SPEC)], runs=1, seed=s, threads=1)["params"]

    ths = [threading.Thread(target=fit, args=(s,)) for s in seeds]
    for th in ths:
        th.start()
    for th in ths:
        th.join()
    assert [out[s] for s in seeds] == alone
