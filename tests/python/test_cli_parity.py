"""fes.identify, fes.validate, fes.tune and fes.control against the CLI on
the same inputs: every number of the CLI's JSON (17 significant digits, so
the same double) and of its CSVs agrees."""
import json

import numpy as np
import pytest

import fes
from conftest import SUBJECT, g17, manifest, read_csv, recording, run_fes

SKIP = {"provenance", "seconds", "time_s", "decision_us"}  # decision_us: wall time


def same(py, cli, path="", skip=SKIP, only=None):
    """Assert that every value of the CLI's JSON `cli` is in `py`, equal."""
    if isinstance(cli, dict):
        assert isinstance(py, dict), path
        for k, v in cli.items():
            if k in skip or (only is not None and not path and k not in only):
                continue
            assert k in py, f"{path}/{k} missing"
            same(py[k], v, f"{path}/{k}", skip)
    elif isinstance(cli, list):
        assert len(py) == len(cli), path
        for i, (a, b) in enumerate(zip(py, cli)):
            same(a, b, f"{path}[{i}]", skip)
    elif isinstance(cli, float):
        assert isinstance(py, float) and py == cli, f"{path}: {py!r} != {cli!r}"
    else:
        assert py == cli, f"{path}: {py!r} != {cli!r}"


def ident_pair():
    rec = manifest()["identification"][0]
    return rec["data"], rec["train"]


@pytest.mark.parametrize("opts", [
    {"runs": 3},
    {"runs": 2, "pso": "paper", "refine": "none", "iters": 50},
    {"runs": 2, "free": 5, "bounds": {"Km": (0.05, 3)}, "seed": 5},
    {"runs": 2, "fix": "tau2=100", "free": "A,tau1,Km", "baseline": "fit"},
])
def test_identify_same_json(tmp_path, opts):
    name, spec = ident_pair()
    t, f = recording(name)
    py = fes.identify([(t, f, spec, str(SUBJECT / name))], threads=1, **opts)
    args = ["identify", "--data", SUBJECT / name, "--train", spec, "--json", tmp_path / "i.json",
            "-q", "--threads", 1]
    for k, v in opts.items():
        if isinstance(v, dict):
            v = ",".join(f"{n}={lo}:{hi}" for n, (lo, hi) in v.items())
        args += ["--" + k.replace("_", "-"), v]
    run_fes(*args)
    cli = json.loads((tmp_path / "i.json").read_text())
    same(py, cli)
    assert py["G"] > 0 and set(py["params"]) == {"A", "tau1", "tau2", "Km", "R0", "tau_c"}


def test_identify_width_model_same_json(tmp_path):
    """A width model's result names a_scale, pd0 and pdt as the CLI does
    (one writer for both: src/result_json.c)."""
    name, spec = ident_pair()
    t, f = recording(name)
    wspec = ",".join(s + ":w300" if s.startswith("cft") else s for s in spec.split(","))
    opts = {"runs": 2, "free": "a_scale,tau1,Km"}
    py = fes.identify([(t, f, wspec, str(SUBJECT / name))], model="ding2007", threads=1, **opts)
    run_fes("identify", "--model", "ding2007", "--data", SUBJECT / name, "--train", wspec,
            "--free", opts["free"], "--runs", 2, "--json", tmp_path / "i.json", "-q",
            "--threads", 1)
    cli = json.loads((tmp_path / "i.json").read_text())
    same(py, cli)
    assert py["free"] == ["a_scale", "tau1", "Km"] and "a_scale" in py["se"]
    assert "width" in py and "A" not in py["params"]


def test_identify_threads_do_not_change_the_result():
    name, spec = ident_pair()
    t, f = recording(name)
    a = fes.identify([(t, f, spec)], runs=3, threads=1)
    b = fes.identify([(t, f, spec)], runs=3, threads=0)
    same(a, b, skip=SKIP | {"method"})


def test_validate_same_json(tmp_path):
    recs = manifest()["validation"]
    data = [(*recording(r["data"]), r["train"], str(SUBJECT / r["data"])) for r in recs]
    py = fes.validate("paper", data)
    args = ["validate", "--model", "paper", "--json", tmp_path / "v.json"]
    for r in recs:
        args += ["--data", SUBJECT / r["data"], "--train", r["train"]]
    run_fes(*args)
    same(py, json.loads((tmp_path / "v.json").read_text()))


def test_validate_reads_an_identify_result(tmp_path):
    name, spec = ident_pair()
    run_fes("identify", "--data", SUBJECT / name, "--train", spec, "--runs", 2, "--baseline",
            "fit", "--json", tmp_path / "m.json", "-q")
    run_fes("validate", "--model", tmp_path / "m.json", "--data", SUBJECT / name, "--train", spec,
            "--json", tmp_path / "v.json")
    cli = json.loads((tmp_path / "v.json").read_text())
    t, f = recording(name)
    by_file = fes.validate(str(tmp_path / "m.json"), [(t, f, spec, str(SUBJECT / name))])
    by_dict = fes.validate(json.loads((tmp_path / "m.json").read_text()),
                           [(t, f, spec, str(SUBJECT / name))])
    same(by_file, cli, skip=SKIP | {"model"})
    same(by_dict, cli, skip=SKIP | {"model"})


@pytest.mark.parametrize("opts", [
    {},
    {"runs": 2, "iters": 30, "pso": "paper", "anti_windup": "none", "derivative": "error",
     "alpha_max": 1e9},
    {"iters": 30, "noise": 1.5, "noise_seed": 3, "delay": 1, "effort": 50,
     "bounds": "Kp=0:0.3,Kd=0:0.2", "threads": 2},
    {"iters": 10, "noise": 1.5, "seed": 7},  # the noise's seed defaults to seed's
])
def test_tune_same_json(tmp_path, opts):
    refs = ["80@1000", "120@1000"]
    py = fes.tune("paper", 20, refs, **opts)
    args = ["tune", "--model", "paper", "--period", 20, "--json", tmp_path / "g.json"]
    for r in refs:
        args += ["--ref", r]
    for k, v in opts.items():
        args += ["--" + k.replace("_", "-"), v]
    run_fes(*args)
    cli = json.loads((tmp_path / "g.json").read_text())
    same(py, cli)


@pytest.mark.parametrize("opts", [
    {},
    {"anti_windup": "none", "derivative": "error", "alpha_max": 1e9},
    {"noise": 2, "seed": 4, "delay": 2, "rate_max": 0.2, "volts_per_ma": 0.1,
     "pulse_width": 300, "integral": "trapezoid", "i_max": 100},
    {"anti_windup": "backcalc", "kb": 0.5, "soft_start": 5, "alpha_min": 0.1},
])
def test_control_same_json_and_csv(tmp_path, opts):
    gains = (0.0935, 0.0012, 0.1511)
    ref = "80@1000,130@1000,180@1000"
    py = fes.control("hmed2018" if "i_max" in opts else "paper", gains, 25, ref, **opts)
    model = "hmed2018" if "i_max" in opts else "paper"
    args = ["control", "--model", model, "--gains", ",".join(map(repr, gains)), "--period", 25,
            "--ref", ref, "-o", tmp_path / "t.csv", "--pulses", tmp_path / "p.csv", "--json",
            tmp_path / "m.json"]
    for k, v in opts.items():
        args += ["--" + k.replace("_", "-"), v]
    run_fes(*args)
    same(py, json.loads((tmp_path / "m.json").read_text()))
    trace = read_csv((tmp_path / "t.csv").read_text())
    for col, vals in trace.items():
        assert [g17(v) for v in py[col]] == vals, col
    pulses = read_csv((tmp_path / "p.csv").read_text())
    for col, vals in pulses.items():
        if col == "k":
            assert [str(int(v)) for v in py["pulses"]["k"]] == vals
        elif col == "voltage_v" and "volts_per_ma" not in opts:
            assert np.isnan(py["pulses"][col]).all() and set(vals) == {""}
        else:
            assert [g17(v) for v in py["pulses"][col]] == vals, col


def test_control_takes_a_tune_result():
    g = fes.tune("paper", 20, "100@1000", iters=20)
    a = fes.control("paper", g, 20, "100@1000")
    b = fes.control("paper", (g["Kp"], g["Ki"], g["Kd"]), 20, "100@1000")
    c = fes.control("paper", f"{g['Kp']!r},{g['Ki']!r},{g['Kd']!r}", 20, "100@1000")
    assert a["mse"] == b["mse"] == c["mse"] == g["mse_per_ref"][0]


def test_control_ref_arrays_equal_a_ref_file(tmp_path):
    t = np.array([0.0, 500.0, 500.0, 1200.0])
    v = np.array([50.0, 50.0, 120.0, 90.0])
    (tmp_path / "r.csv").write_text("t_ms,ref_n\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(t, v)))
    a = fes.control("paper", (0.09, 0.001, 0.15), 20, {"t_ms": t, "ref_n": v})
    b = fes.control("paper", (0.09, 0.001, 0.15), 20, f"file:{tmp_path / 'r.csv'}")
    assert np.array_equal(a["force_n"], b["force_n"]) and a["mse"] == b["mse"]


def test_nmpc_control_same_json_as_the_cli(tmp_path):
    ref = "80@600,130@600"
    py = fes.control("paper", None, 20, ref, controller="nmpc", horizon=8, plant="ding2003")
    run_fes("control", "--model", "paper", "--controller", "nmpc", "--horizon", 8, "--plant",
            "ding2003", "--period", 20, "--ref", ref, "-o", tmp_path / "t.csv", "--json",
            tmp_path / "m.json")
    cli = json.loads((tmp_path / "m.json").read_text())
    same(py, cli)
    assert py["settings"]["controller"] == "nmpc" and py["Kp"] is None
    assert set(py["decision_us"]) == {"median", "p99", "max"}
    with pytest.raises(ValueError, match="controller"):
        fes.control("paper", None, 20, ref, controller="mpc")
    with pytest.raises(ValueError, match="gains"):
        fes.control("paper", None, 20, ref)
