"""The knee from Python: joint= on the functions that take a model, the
angle's arrays of simulate, the same numbers as `fes simulate --joint`, and
the reference (tests/ref_knee.c through fes_refsim) within 1e-4 deg."""
import csv
import io
import json
import subprocess

import numpy as np
import pytest

import fes
from conftest import FES, REFSIM


def _csv(text):
    rows = list(csv.DictReader(io.StringIO(text)))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def test_simulate_knee_matches_the_command_and_the_reference(tmp_path):
    r = fes.simulate("ding2003-fatigue", "cft25:800,rest:400", joint="knee")
    for key in ("theta_deg", "omega_deg_s", "torque_nm", "a_n_per_ms"):
        assert r[key].shape == r["t_ms"].shape
    assert r["theta_deg"][0] == pytest.approx(77.19, abs=0.005)
    assert r["theta_deg"].min() < 30
    cli = _csv(subprocess.run([FES, "simulate", "--model", "ding2003-fatigue", "--train",
                               "cft25:800,rest:400", "--joint", "knee"], check=True,
                              capture_output=True, text=True).stdout)
    for key in ("force_n", "theta_deg", "omega_deg_s", "torque_nm"):
        np.testing.assert_allclose(r[key], cli[key], rtol=2e-9, atol=1e-9)
    ref = _csv(subprocess.run([REFSIM, "knee", "ding2003-fatigue", "cft25:800,rest:400", "knee",
                               "-"], check=True, capture_output=True, text=True).stdout)
    assert np.abs(r["theta_deg"] - ref["theta_deg"]).max() < 1e-4
    assert np.abs(r["force_n"] - ref["force_n"]).max() < 3e-4


def test_joint_as_a_dict_a_file_or_in_the_model(tmp_path):
    block = {"moment_arm_cubic_m": [0.052116, 0.0050376, -0.018346, 0.0046758],
             "theta0_deg": 90}
    a = fes.simulate("marion2009", "cft30:600", joint=block)
    path = tmp_path / "j.json"
    path.write_text(json.dumps({"joint": block}))
    b = fes.simulate("marion2009", "cft30:600", joint=str(path))
    model = fes.model("marion2009")
    model["joint"] = block
    c = fes.simulate(model, "cft30:600")
    np.testing.assert_array_equal(a["theta_deg"], b["theta_deg"])
    np.testing.assert_array_equal(a["theta_deg"], c["theta_deg"])
    assert a["theta_deg"][0] == 90


def test_angle_and_veltink():
    held = fes.simulate("marion2009", "cft30:1000", angle=40)
    free = fes.simulate("marion2009", "cft30:1000")
    assert "theta_deg" not in held
    assert held["force_n"].max() > 1.3 * free["force_n"].max()
    v = fes.simulate("veltink1992-riener", "cft30:1000", joint="knee", i_ident=40)
    assert v["a"][-1] == pytest.approx(0.5 * (1 - np.exp(-1000 / 260)), rel=1e-3)
    assert (v["mu"] <= 1).all() and (v["mu"] >= 0.2).all()
    assert v["torque_nm"].max() > 0


def test_joint_elsewhere():
    s = fes.Sim("ding2003", joint="knee")
    for k in range(1, 200):
        s.advance(k)
        if k % 25 == 0:
            s.pulse()
    out = fes.control("ding2003", {"Kp": 0.01, "Ki": 0.001, "Kd": 0}, 25, "100@500",
                      joint="knee")
    plain = fes.control("ding2003", {"Kp": 0.01, "Ki": 0.001, "Kd": 0}, 25, "100@500")
    # Ding's force does not depend on the knee: the same loop (to rounding:
    # the knee's stepper is RK4 in another arrangement), and the
    # controller's model carries the joint
    np.testing.assert_allclose(out["force_n"], plain["force_n"], rtol=1e-12, atol=1e-12)
    assert out["mse"] == pytest.approx(plain["mse"], rel=1e-10)
    assert "joint" in out["model"] and "joint" not in plain["model"]


@pytest.mark.parametrize("joint, message", [
    ({"mass": 3}, "unknown key 'mass'"),
    ({"mass_kg": -1}, "mass_kg = -1"),
    ("elbow", "neither a joint preset"),
])
def test_bad_joints(joint, message):
    with pytest.raises(fes.Error, match=message):
        fes.simulate("ding2003", "cft30:100", joint=joint)
    with pytest.raises(TypeError):
        fes.simulate("ding2003", "cft30:100", joint=3)
    with pytest.raises(fes.Error, match="does not depend on the angle"):
        fes.simulate("ding2003", "cft30:100", angle=40)


def test_angle_loop(tmp_path):
    gains = {"Kp": 0.0005, "Ki": 0.0002, "Kd": 0}
    r = fes.control("ding2003", gains, 25, "60@3000,40@3000", joint="knee", ref_angle=True,
                    angle_min=45)
    for key in ("mse_deg2", "rmse_deg", "iae_deg_ms", "theta_deg", "ref_deg"):
        assert key in r
    assert "mse" not in r and r["steps"][1]["ref_deg"] == 40
    p = r["pulses"]
    below = p["theta_deg"] < 45
    assert below.any() and (p["current_ma"][below] == 0).all()
    np.testing.assert_allclose(p["error_deg"], np.interp(p["t_ms"], r["t_ms"], r["ref_deg"])
                               - p["theta_deg"], atol=1e-9)
    # the command's loop: the same metrics
    out = tmp_path / "m.json"
    subprocess.run([FES, "control", "--model", "ding2003", "--joint", "knee", "--gains",
                    "0.0005,0.0002,0", "--period", "25", "--ref-angle", "60@3000,40@3000",
                    "--angle-min", "45", "--json", str(out), "-o", str(tmp_path / "t.csv")],
                   check=True, capture_output=True)
    assert json.loads(out.read_text())["mse_deg2"] == pytest.approx(r["mse_deg2"], rel=1e-12)
    with pytest.raises(fes.Error, match="needs a joint"):
        fes.control("ding2003", gains, 25, "60@3000", ref_angle=True)


def test_angle_nmpc(tmp_path):
    """The NMPC on the knee angle: the angle's defaults, every step held over
    its last 500 ms, the command's numbers."""
    ref = "60@1500,45@1500"
    r = fes.control("ding2003", None, 25, ref, joint="knee", ref_angle=True, controller="nmpc")
    assert r["settings"]["horizon"] == 18 and r["settings"]["w_rate"] == 100
    assert all(s["max_abs_err_last500_deg"] < 3 for s in r["steps"])
    assert r["current_max_ma"] <= 130 + 1e-9
    out = tmp_path / "m.json"
    subprocess.run([FES, "control", "--model", "ding2003", "--joint", "knee", "--controller",
                    "nmpc", "--period", "25", "--ref-angle", ref, "--json", str(out), "-o",
                    str(tmp_path / "t.csv")], check=True, capture_output=True)
    assert json.loads(out.read_text())["mse_deg2"] == pytest.approx(r["mse_deg2"], rel=1e-12)
    h = fes.control("ding2003", None, 25, "60@500", joint="knee", ref_angle=True,
                    controller="nmpc", horizon=8, w_rate=3)
    assert h["settings"]["horizon"] == 8 and h["settings"]["w_rate"] == 3
    with pytest.raises(fes.Error, match="needs a joint"):
        fes.control("ding2003", None, 25, "60@500", ref_angle=True, controller="nmpc")
