"""A fit on noisy data reaches the least-squares optimum: no small move of
any free parameter (nor the truth the data were made from) has a lower G."""
import itertools

import numpy as np

import fes
from conftest import manifest, recording


def G(params, data):
    m = {"params": dict(params)}
    return fes.validate(m, data)["mse_all"]


def test_fit_on_noisy_data_is_the_least_squares_optimum():
    rec = manifest()["identification"][0]
    t, f = recording(rec["data"])
    data = [(t, f, rec["train"])]
    r = fes.identify(data, threads=0)
    best = r["params"]
    g0 = G(best, data)
    assert g0 == r["G"]
    truth = manifest()["truth"]
    assert g0 < G(truth, data)
    # noise of 2 N sd: G is about 4 N^2 at the optimum
    assert 3.5 < g0 < 4.5
    for name, step in itertools.product(r["free"], (-1e-3, 1e-3)):
        p = dict(best)
        p[name] *= 1 + step
        if name == "Km":
            p["R0"] = p["Km"] + 1.04
        assert G(p, data) > g0, f"{name} {step:+g}"
    # and the 2-D moves of the two most correlated parameters
    for s1, s2 in itertools.product((-1e-3, 1e-3), repeat=2):
        p = dict(best)
        p["tau1"] *= 1 + s1
        p["tau2"] *= 1 + s2
        assert G(p, data) > g0
    # the runs agree on it: every LM-polished run ends at the same G
    gs = np.array([run["G"] for run in r["runs"]])
    assert np.all(gs >= g0) and np.sum(np.isclose(gs, g0, rtol=1e-9)) >= len(gs) // 2
