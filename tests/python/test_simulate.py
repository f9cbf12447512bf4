"""fes.simulate and fes.Sim against the CLI (same digits) and against an
independent rk8pd reference (tests/tools/refsim.c)."""
import numpy as np
import pytest

import fes
from conftest import g10, read_csv, refsim, run_fes

CASES = [
    ("paper", "cft80:1000,rest:500,cft30:1000,rest:500"),
    ("ding2003", "vft50:800,rest:300,dft60:700"),
    ("ding2003-fatigue", "cft30:3000"),
    ("hmed2018", "cft25:600,rest:400"),
]


@pytest.mark.parametrize("model,spec", CASES)
def test_simulate_matches_cli_to_the_last_digit(model, spec):
    r = fes.simulate(model, spec, sample_ms=0.5, until_ms=2500)
    _, out, _ = run_fes("simulate", "--model", model, "--train", spec, "--sample", 0.5,
                        "--until", 2500)
    cli = read_csv(out)
    names = list(cli)
    assert names[:3] == ["t_ms", "cn", "force_n"]
    keys = {"a_n_per_ms": "a_n_per_ms", "tau1_ms": "tau1_ms", "km": "km"}
    for col in names:
        py = [g10(v) for v in r[keys.get(col, col)]]
        assert py == cli[col], col
    assert set(r) == set(names)


def test_simulate_noise_matches_cli():
    r = fes.simulate("paper", "cft30:500", noise=2, seed=7)
    _, out, _ = run_fes("simulate", "--model", "paper", "--train", "cft30:500", "--noise", 2,
                        "--seed", 7)
    assert [g10(v) for v in r["force_n"]] == read_csv(out)["force_n"]


@pytest.mark.parametrize("model,spec", CASES)
def test_force_matches_rk8pd_reference(model, spec):
    r = fes.simulate(model, spec)
    ref = refsim(model, spec)
    assert len(ref["force_n"]) == len(r["force_n"])
    assert np.array_equal(ref["t_ms"], r["t_ms"])
    assert np.max(np.abs(r["force_n"] - ref["force_n"])) < 1e-4


def test_pulse_arrays_equal_a_pulse_file(tmp_path):
    t = np.array([0.0, 25.0, 40.0, 80.0, 95.0, 300.0])
    a = np.array([1.0, 0.5, 2.0, 0.0, 1.2, 0.7])
    f = tmp_path / "p.csv"
    f.write_text("t_ms,alpha\n" + "".join(f"{x!r},{y!r}\n" for x, y in zip(t, a)))
    r = fes.simulate("paper", {"t_ms": t, "alpha": a}, until_ms=600)
    s = fes.simulate("paper", f"file:{f}", until_ms=600)
    assert np.array_equal(r["force_n"], s["force_n"])
    ref = refsim("paper", f"file:{f}", 600)
    assert np.max(np.abs(r["force_n"] - ref["force_n"])) < 1e-4


def test_width_arrays_equal_a_width_spec_and_the_reference(tmp_path):
    """A dict's width_us reaches the model (ding2007's A depends on it)."""
    t = np.arange(0.0, 1000.0, 25.0)
    w = np.where(t < 500.0, 300.0, 180.0)
    r = fes.simulate("ding2007", {"t_ms": t, "width_us": w}, until_ms=1000)
    s = fes.simulate("ding2007", "cft25:500:w300,cft25:500:w180", until_ms=1000)
    assert np.array_equal(r["force_n"], s["force_n"]) and r["force_n"].max() > 10
    f = tmp_path / "p.csv"
    f.write_text("t_ms,width_us\n" + "".join(f"{x!r},{y!r}\n" for x, y in zip(t, w)))
    ref = refsim("ding2007", f"file:{f}", 1000)
    assert np.max(np.abs(r["force_n"] - ref["force_n"])) < 1e-4
    with pytest.raises(ValueError, match="width"):
        fes.simulate("ding2007", {"t_ms": t})


def test_current_arrays_use_the_recruitment_curve():
    t = np.arange(0.0, 500.0, 25.0)
    r = fes.simulate("hmed2018", {"t_ms": t, "current_ma": np.full(t.size, 40.0)})
    low = fes.simulate("hmed2018", {"t_ms": t, "current_ma": np.full(t.size, 20.0)})
    assert r["force_n"].max() > low["force_n"].max() > 0
    with pytest.raises(ValueError, match="recruitment"):
        fes.simulate("paper", {"t_ms": t, "current_ma": np.full(t.size, 40.0)})


def test_sim_steps_like_simulate():
    spec_t = np.arange(0.0, 1000.0, 30.0)
    whole = fes.simulate("paper", "cft30:1000")
    s = fes.Sim("paper")
    forces = []
    k = 0
    for t in range(0, 1001):
        s.advance(float(t))
        while k < spec_t.size and spec_t[k] <= t:
            s.pulse(1.0)
            k += 1
        forces.append(s.force)
    # a pulse at t leaves F(t) unchanged (C_N is continuous): same grid values
    assert np.max(np.abs(np.array(forces) - whole["force_n"])) < 1e-9
    assert s.n_pulses == spec_t.size and s.t_ms == 1000.0
    s.reset()
    assert s.force == 0.0 and s.t_ms == 0.0


def test_sim_drives_a_width_model_like_simulate():
    """Sim.pulse's width_us reaches ding2007's A (it was parsed and dropped,
    and the pulse refused); a width model's pulse needs one."""
    spec = "cft25:500:w300,cft25:500:w180"
    whole = fes.simulate("ding2007", spec, until_ms=1000)
    s = fes.Sim("ding2007")
    forces = []
    for t in range(0, 1001):
        s.advance(float(t))
        if t < 1000 and t % 25 == 0:
            s.pulse(1.0, width_us=300.0 if t < 500 else 180.0)
        forces.append(s.force)
    assert np.max(np.abs(np.array(forces) - whole["force_n"])) < 1e-9
    assert whole["force_n"].max() > 10 and s.n_pulses == 40
    with pytest.raises(fes.Error, match="width_us"):
        s.pulse(1.0)


def test_sim_models_as_dicts():
    m = fes.model("paper")
    m["params"]["A"] = 2 * m["params"]["A"]
    a = fes.simulate("paper", "cft30:300")["force_n"]
    b = fes.simulate(m, "cft30:300")["force_n"]
    assert np.allclose(b, 2 * a, rtol=1e-12, atol=1e-12)
