"""Identification from motion in Python: fes.identify(..., joint=...) on
angle records (t_ms, theta_deg, train) fits the muscle from a swing and
the joint's damping and passive scale from a pendulum test, as `fes
identify --joint` does; its refusals. Noise-free data: within 1e-6
relative (fes.simulate's arrays are exact, so the fits are closer still)."""
import pytest

import fes

FIT = dict(runs=2, swarm=10, iters=20, threads=1)


def test_the_muscle_from_a_swing():
    spec = "cft25:500,rest:700"
    sim = fes.simulate("ding2003", spec, joint="knee")
    r = fes.identify([(sim["t_ms"], sim["theta_deg"], spec)], model="paper", joint="knee",
                     **FIT)
    want = {"A": 3.009, "tau1": 50.957, "tau2": 124.4, "Km": 0.103}
    for k, v in want.items():
        assert r["params"][k] == pytest.approx(v, rel=1e-6)
    assert r["mse_deg2"] < 1e-12 and "G" not in r
    assert r["observable"] == "theta_deg"
    assert r["data"][0]["theta0_deg"] == pytest.approx(77.19, abs=0.005)
    assert set(r["identifiability"]["predicted_se"]) == set(want)


def test_the_joint_from_a_leg_drop():
    joint = {"type": "knee", "damping_nms_per_rad": 0.6, "passive_scale": 0.7,
             "theta0_deg": 20, "omega0_deg_s": 0}
    sim = fes.simulate("ding2003", "rest:3000", joint=joint)
    r = fes.identify([(sim["t_ms"], sim["theta_deg"], "rest:3000")], model="ding2003",
                     joint="knee", free="damping,passive_scale", **FIT)
    assert r["joint"]["damping_nms_per_rad"] == pytest.approx(0.6, rel=1e-6)
    assert r["joint"]["passive_scale"] == pytest.approx(0.7, rel=1e-6)
    assert r["mean"]["damping_nms_per_rad"] == pytest.approx(0.6, rel=1e-6)


def test_a_fitted_release_angle_frees_the_drop_from_its_first_sample():
    joint = {"type": "knee", "damping_nms_per_rad": 0.6, "passive_scale": 0.7,
             "theta0_deg": 20, "omega0_deg_s": 0}
    sim = fes.simulate("ding2003", "rest:3000", joint=joint)
    th = sim["theta_deg"].copy()
    th[0] += 0.5
    r = fes.identify([(sim["t_ms"], th, "rest:3000")], model="ding2003", joint="knee",
                     free="damping,passive_scale,theta0", **FIT)
    assert r["joint"]["damping_nms_per_rad"] == pytest.approx(0.6, abs=3e-4)
    assert r["joint"]["theta0_deg"] == pytest.approx(20, abs=0.01)
    assert r["data"][0]["theta0_deg"] == r["joint"]["theta0_deg"]


@pytest.mark.parametrize("kw, msg", [
    (dict(joint=None, free="damping"), "no pulse"),
    (dict(joint="knee", free="A,damping"), "cannot be fitted together"),
    (dict(joint="knee"), "muscle's parameters are fitted from a stimulated swing"),
    (dict(joint="knee", free="damping", baseline="pre"), "baseline is for force"),
])
def test_refusals(kw, msg):
    sim = fes.simulate("ding2003", "rest:200", joint="knee")
    with pytest.raises(fes.Error, match=msg):
        fes.identify([(sim["t_ms"], sim["theta_deg"], "rest:200")], model="ding2003",
                     runs=1, iters=2, threads=1, **kw)


def test_an_angle_out_of_range_names_the_sample():
    t = [0.0, 1.0, 2.0]
    with pytest.raises(fes.Error, match="sample 3: angle 400 deg"):
        fes.identify([(t, [77.0, 77.0, 400.0], "rest:2")], model="ding2003", joint="knee",
                     free="damping", runs=1, iters=2, threads=1)
