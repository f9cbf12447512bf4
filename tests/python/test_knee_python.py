"""The knee from Python beyond simulate: fes.Sim's knee and Veltink states and
hold_angle, fes.tune(ref_angle=True) and fes.population(joint=, ref_angle=True)
with the same numbers as `fes tune --ref-angle` and `fes study population
--ref-angle`, fes.model(joint=), fes.joint_presets(), and the stubs of
fes.pyi naming every function of the module."""
import ast
import inspect
import json
import pathlib

import numpy as np
import pytest

import fes
from conftest import SRC, read_csv, run_fes


def test_sim_reads_the_knee_as_simulate():
    pulses = np.arange(0, 600, 25.0)
    s = fes.Sim("ding2003", joint="knee")
    assert s.theta_deg == pytest.approx(77.19, abs=0.005)
    assert s.omega_deg_s == 0 and s.torque_nm == 0
    assert s.activation == 0 and s.fitness == 1  # Ding's family
    theta, omega, torque = [], [], []
    for t in np.arange(0, 800, 50.0):
        for tp in pulses[(pulses >= t - 50) & (pulses < t)]:
            s.advance(tp)
            s.pulse(1.0)
        s.advance(t)
        theta.append(s.theta_deg)
        omega.append(s.omega_deg_s)
        torque.append(s.torque_nm)
    r = fes.simulate("ding2003", {"t_ms": pulses, "alpha": np.ones_like(pulses),
                                  "end_ms": 750}, sample_ms=50, joint="knee")
    n = len(r["t_ms"])
    np.testing.assert_allclose(theta[:n], r["theta_deg"], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(omega[:n], r["omega_deg_s"], rtol=1e-9, atol=1e-7)
    np.testing.assert_allclose(torque[:n], r["torque_nm"], rtol=1e-9, atol=1e-9)
    assert min(theta) < 50 and max(torque) > 1  # the stimulated knee extends
    with pytest.raises(fes.Error, match="state"):
        s.hold_angle(40)


def test_sim_without_a_joint_veltink_and_hold_angle():
    s = fes.Sim("ding2003")
    assert (s.theta_deg, s.omega_deg_s, s.torque_nm) == (0, 0, 0)
    with pytest.raises(fes.Error, match="angle factor"):
        s.hold_angle(40)
    v = fes.Sim("veltink1992-riener")
    for k in range(40):
        v.advance(25.0 * k)
        v.pulse(current_ma=40)
    v.advance(1000)
    assert 0 < v.activation < 1 and 0.2 <= v.fitness < 1
    ref = fes.simulate("veltink1992-riener", {"t_ms": [25.0 * k for k in range(40)],
                                              "current_ma": [40.0] * 40, "end_ms": 1000})
    assert v.activation == pytest.approx(ref["a"][-1], rel=1e-8)
    assert v.fitness == pytest.approx(ref["mu"][-1], rel=1e-8)
    with pytest.raises(fes.Error, match=">= 0 mA"):
        v.pulse(current_ma=-1)
    # marion2009 held at 40 deg: the force of simulate(angle=40)
    m = fes.Sim("marion2009")
    m.hold_angle(40)
    assert m.theta_deg == 40
    for k in range(30):
        m.advance(1000 / 30 * k)
        m.pulse()
    f = m.advance(1000)
    held = fes.simulate("marion2009", {"t_ms": [1000 / 30 * k for k in range(30)],
                                       "alpha": [1.0] * 30, "end_ms": 1000}, angle=40)
    assert f == pytest.approx(held["force_n"][-1], rel=1e-8)  # the same ODE, other steps
    m.hold_angle(float("nan"))  # back to the factor's theta_ref
    assert m.theta_deg == fes.model("marion2009")["angle"]["theta_ref_deg"]
    with pytest.raises(fes.Error, match="180"):
        m.hold_angle(200)


def test_tune_the_angle_as_the_command(tmp_path):
    out = tmp_path / "t.json"
    run_fes("tune", "--model", "ding2003", "--joint", "knee", "--ref-angle", "60@600,45@600",
            "--period", 25, "--iters", 4, "--swarm", 4, "--seed", 3,
            "--json", out)
    cli = json.loads(out.read_text())
    r = fes.tune("ding2003", 25, "60@600,45@600", joint="knee", ref_angle=True, iters=4,
                 swarm=4, seed=3)
    for k in ("Kp", "Ki", "Kd", "mse_deg2", "mse_deg2_per_ref", "bounds", "table1", "baseline"):
        assert r[k] == cli[k], k
    assert "mse" not in r and "mse_per_ref" not in r and r["bounds"]["Kp"] == [0, 0.02]  # the angle box
    # bounds names part of the box, the rest stays the angle's
    b = fes.tune("ding2003", 25, "60@600", joint="knee", ref_angle=True, iters=2, swarm=3,
                 bounds={"Kd": (0, 0.1)})
    assert b["bounds"] == {"Kp": [0, 0.02], "Ki": [0, 0.01], "Kd": [0, 0.1]}
    with pytest.raises(fes.Error, match="joint"):
        fes.tune("ding2003", 25, "60@600", ref_angle=True, iters=2, swarm=3)


def test_population_of_knees_as_the_command(tmp_path):
    csv, js = tmp_path / "p.csv", tmp_path / "p.json"
    run_fes("study", "population", "--model", "ding2003", "--joint", "knee", "--ref-angle",
            "60@500,45@500", "--spread", "A=0.2,tau1=0.2", "--subjects", 3, "--seed", 4,
            "--gains", "0.0126,0.0011,0.24", "--tune", "--nmpc", "--subjects-csv", csv,
            "--json", js)
    r = fes.population("ding2003", {"A": 0.2, "tau1": 0.2}, 3, seed=4,
                       gains=(0.0126, 0.0011, 0.24), tune=True, nmpc=True,
                       ref="60@500,45@500", joint="knee", ref_angle=True)
    ps = r.pop("per_subject")
    cli = json.loads(js.read_text())
    cli.pop("provenance")
    assert r == cli
    assert r["ref_angle"] is True and "joint" in r["model"]
    assert set(r["scenarios"]["nmpc"]) >= {"mse_deg2", "rmse_deg", "iae_deg_ms"}
    cols = read_csv(csv.read_text())
    assert list(ps) == list(cols) and "pid_tuned_mse_deg2" in ps
    for k, v in cols.items():
        assert [float(x) for x in v] == list(ps[k]), k
    # degrees: a knee's tracking, far from a force loop's N^2
    assert 1 < r["scenarios"]["pid"]["mse_deg2"]["median"] < 1e4
    with pytest.raises(TypeError, match="degrees"):
        fes.population("ding2003", {"A": 0.2}, 2, nmpc=True, joint="knee", ref_angle=True)
    with pytest.raises(fes.Error, match="knee"):
        fes.population("ding2003", {"A": 0.2}, 2, nmpc=True, ref="60@300", ref_angle=True)


def test_model_with_a_joint_and_the_joint_presets():
    assert fes.joint_presets() == ["knee"]
    m = fes.model("ding2003", joint="knee")
    assert m["joint"]["mass_kg"] == pytest.approx(4.161)
    assert "joint" not in fes.model("ding2003")
    assert fes.model(m) == m


def test_the_stubs_name_every_function():
    tree = ast.parse((pathlib.Path(SRC) / "python" / "fes.pyi").read_text())
    stubbed = {n.name: n for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    public = {k for k, v in vars(fes).items() if not k.startswith("_") and
              (inspect.isbuiltin(v) or inspect.isclass(v))}
    assert public <= set(stubbed), public - set(stubbed)
    sim = {n.name for n in stubbed["Sim"].body if isinstance(n, ast.FunctionDef)}
    assert {k for k in dir(fes.Sim) if not k.startswith("_")} <= sim
    # the keywords of the knee on every function that takes a model
    for name in ("simulate", "identify", "validate", "tune", "control", "population",
                 "model"):
        args = stubbed[name].args
        assert "joint" in [a.arg for a in args.args + args.kwonlyargs], name
    for name in ("tune", "control", "population"):
        args = stubbed[name].args
        assert {"ref_angle", "angle_min"} <= {a.arg for a in args.args + args.kwonlyargs}
