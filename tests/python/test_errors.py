"""Bad input raises ValueError (fes.Error) or TypeError with the library's
message, and leaves nothing half done."""
import numpy as np
import pytest

import fes
from conftest import recording

T = np.arange(0.0, 100.0)
F = np.zeros(100)


@pytest.mark.parametrize("call,exc,msg", [
    (lambda: fes.simulate("nosuch", "cft30:100"), ValueError, "nosuch"),
    (lambda: fes.simulate("paper", "cft30:100,,rest:5"), ValueError, "empty"),
    (lambda: fes.simulate("paper", "cft-3:100"), ValueError, "cft-3"),
    (lambda: fes.simulate("paper", "cft30:2e8"), ValueError, "1e\\+08|100000000"),
    (lambda: fes.simulate({"params": {"A": 1, "tau1": 50, "tau2": 100, "Km": 0.3, "tauX": 1}},
                          "cft30:100"), ValueError, "tauX"),
    (lambda: fes.simulate({"params": {"A": 1, "tau1": -50, "tau2": 100, "Km": 0.3}},
                          "cft30:100"), ValueError, "tau1 = -50"),
    (lambda: fes.simulate("paper", {"t_ms": [0, 10, 5]}), ValueError, "pulse 2"),
    (lambda: fes.simulate("paper", {"t_ms": [0, 10], "alpha": [1, -1]}), ValueError, "pulse 1"),
    (lambda: fes.simulate("paper", {"t_ms": [0, 10], "alpha": [1]}), ValueError, "alpha has 1"),
    (lambda: fes.simulate("paper", {"t_ms": [0, 10], "amp": [1, 1]}), ValueError, "amp"),
    (lambda: fes.simulate("paper", {"t_ms": [[0, 10]]}), ValueError, "1-D"),
    (lambda: fes.simulate("paper", {"t_ms": ["a", "b"]}), TypeError, "t_ms"),
    (lambda: fes.simulate("paper", 42), TypeError, "SPEC"),
    (lambda: fes.simulate(3.0, "cft30:100"), TypeError, "model"),
    (lambda: fes.simulate("paper", "cft30:100", sample_ms=0), ValueError, "sample_ms"),
    (lambda: fes.simulate("paper", "cft30:100", until_ms=-1), ValueError, "until_ms"),
    (lambda: fes.simulate("paper", "cft30:100", dt=1e-9), ValueError, "step|dt"),
    (lambda: fes.simulate("paper", "cft30:100", bogus=1), TypeError, "bogus"),
    (lambda: fes.simulate("paper", "file:/nonexistent/p.csv"), ValueError, "nonexistent"),
    (lambda: fes.identify([]), ValueError, "data"),
    (lambda: fes.identify([(T, F[:50], "cft30:100")]), ValueError, "50"),
    (lambda: fes.identify([(T[::-1], F, "cft30:100")]), ValueError, "increas"),
    (lambda: fes.identify([(T, F, "cft30:100")], free="A,bogus"), ValueError, "bogus"),
    (lambda: fes.identify([(T, F, "cft30:100")], fix="tau2"), ValueError, "NAME=VALUE"),
    (lambda: fes.identify([(T, F, "cft30:100")], fix={"alpha_A": 0}), ValueError, "fatigue"),
    (lambda: fes.identify([(T, F, "cft30:100")], bounds={"A": (5, 1)}), ValueError, "bounds"),
    (lambda: fes.identify([(T, F, "cft30:100")], pso="bogus"), ValueError, "bogus"),
    (lambda: fes.identify([(T, F, "cft30:100")], runs=0), ValueError, "runs"),
    (lambda: fes.identify([(T, F, "rest:100")]), ValueError, "no pulse"),
    (lambda: fes.identify([(T + 1e6, F, "cft30:100")]), ValueError, "overlap"),
    (lambda: fes.identify([(T, F, "cft30:100")], baseline="pre"), ValueError, "before the first"),
    (lambda: fes.validate("paper", [(T, F, "cft30:100")], baseline="fit"), ValueError, "fit"),
    (lambda: fes.control("paper", (1, 2), 20, "80@100"), ValueError, "three"),
    (lambda: fes.control("paper", (-1, 0, 0), 20, "80@100"), ValueError, "Kp = -1"),
    (lambda: fes.control("paper", {"Kp": 1, "Ki": 0}, 20, "80@100"), ValueError, "Kd"),
    (lambda: fes.control("paper", (0.1, 0, 0), 0, "80@100"), ValueError, "period_ms"),
    (lambda: fes.control("paper", (0.1, 0, 0), 20, "80@"), ValueError, "80@"),
    (lambda: fes.control("paper", (0.1, 0, 0), 20, "-5@100"), ValueError, "-5"),
    (lambda: fes.control("paper", (0.1, 0, 0), 20, "80@100", anti_windup="x"), ValueError,
     "anti_windup"),
    (lambda: fes.control("paper", (0.1, 0, 0), 20, "80@100", alpha_max=0.5, alpha_min=0.5),
     ValueError, "alpha_max"),
    (lambda: fes.control("paper", (0.1, 0, 0), 20, "80@100", kb=2), ValueError, "kb"),
    (lambda: fes.control("paper", (0.1, 0, 0), 20, "80@100", runs=3), TypeError, "runs"),
    (lambda: fes.tune("paper", 20, []), ValueError, "refs"),
    (lambda: fes.tune("paper", 20, "80@100", bounds="Kq=0:1"), ValueError, "Kq"),
    (lambda: fes.tune("paper", 20, ["80@100", "x"]), ValueError, "refs\\[1\\]"),
    (lambda: fes.Sim("paper").advance(float("nan")), ValueError, "advance"),
    (lambda: fes.Sim("paper").pulse(-1), ValueError, "scale"),
    (lambda: fes.Sim("paper").pulse(current_ma=40), ValueError, "recruitment"),
])
def test_bad_input_raises_with_the_message(call, exc, msg):
    with pytest.raises(exc, match=msg):
        call()


def test_errors_are_value_errors_with_a_code():
    with pytest.raises(fes.Error) as e:
        fes.simulate("paper", "cft30:0")
    assert isinstance(e.value, ValueError) and e.value.code < 0
    assert str(e.value).startswith("train: ")


def test_a_failed_call_leaves_the_sim_as_it_was():
    s = fes.Sim("paper")
    s.pulse(1.0)
    s.advance(40.0)
    before = (s.t_ms, s.force, s.cn, s.n_pulses)
    with pytest.raises(ValueError):
        s.advance(10.0)
    with pytest.raises(ValueError):
        s.pulse(float("inf"))
    assert (s.t_ms, s.force, s.cn, s.n_pulses) == before
    s.pulse(1.0)
    with pytest.raises(ValueError):
        s.pulse(1.0)  # two pulses at one instant
    assert s.n_pulses == 2


def test_inputs_are_not_modified():
    t, f = recording("val_cft50.csv")
    t0, f0 = t.copy(), f.copy()
    fes.identify([(t, f, "cft50:1000,rest:500")], runs=1, iters=5, baseline=3.0)
    assert np.array_equal(t, t0) and np.array_equal(f, f0)
    m = fes.model("paper")
    m0 = repr(m)
    fes.validate(m, [(t, f, "cft50:1000,rest:500")])
    assert repr(m) == m0
