"""fes.population: the same per-subject numbers as `fes study population`
(its CSV has 17 significant digits: the same doubles), the same dict as the
command's JSON, and with a dask.distributed client (a LocalCluster of two
worker processes) the same bits as without one."""
import json

import numpy as np
import pytest

import fes
from conftest import read_csv, run_fes

SPREAD = {"A": 0.3, "tau1": 0.2, "Km": 0.3}
KW = dict(seed=11, gains=(0.0935, 0.0012, 0.1511), nmpc=True, ref="80@300,130@300")


def same_bits(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype and a[k].tobytes() == b[k].tobytes(), k


def test_same_numbers_as_the_command(scratch):
    r = fes.population("paper", SPREAD, 30, **KW)
    csv, js = scratch / "pop.csv", scratch / "pop.json"
    run_fes("study", "population", "--model", "paper", "--spread", "A=0.3,tau1=0.2,Km=0.3",
            "--subjects", 30, "--seed", 11, "--gains", "0.0935,0.0012,0.1511", "--nmpc",
            "--ref", "80@300,130@300", "--subjects-csv", csv, "--json", js)
    cols = read_csv(csv.read_text())
    ps = r["per_subject"]
    assert list(ps) == list(cols)
    assert list(ps["subject"]) == list(range(30))
    for k, v in cols.items():
        assert np.array_equal(ps[k], np.array(v, dtype=float)), k
    cli = json.loads(js.read_text())
    del cli["provenance"]
    del r["per_subject"]
    assert r == cli


def test_correlations_as_the_command(scratch):
    r = fes.population("paper", SPREAD, 20, corr={"A:Km": 0.5, ("tau1", "Km"): -0.3}, **KW)
    csv = scratch / "corr.csv"
    run_fes("study", "population", "--model", "paper", "--spread", "A=0.3,tau1=0.2,Km=0.3",
            "--corr", "A:Km=0.5,tau1:Km=-0.3", "--subjects", 20, "--seed", 11, "--gains",
            "0.0935,0.0012,0.1511", "--nmpc", "--ref", "80@300,130@300", "--subjects-csv", csv)
    for k, v in read_csv(csv.read_text()).items():
        assert np.array_equal(r["per_subject"][k], np.array(v, dtype=float)), k
    assert r["correlation"] == {"A:Km": 0.5, "tau1:Km": -0.3}
    with pytest.raises(fes.Error, match="corr: .*positive definite"):
        fes.population("paper", SPREAD, 3, corr={"A:Km": 0.9, "A:tau1": 0.9, "tau1:Km": -0.9},
                       **KW)
    with pytest.raises(fes.Error, match="corr: A:tau2: 'tau2' is not a spread parameter"):
        fes.population("paper", SPREAD, 3, corr={"A:tau2": 0.2}, **KW)


def test_resample_as_the_command(scratch):
    fits = scratch / "fits.csv"
    fits.write_text("subject,A,tau1\n0,1.2,60\n1,2.4,80\n2,1.9,71.5\n")
    r = fes.population("paper", {"Km": 0.2}, 25, resample={"A": np.array([1.2, 2.4, 1.9]),
                                                             "tau1": [60, 80, 71.5]}, **KW)
    csv = scratch / "r.csv"
    run_fes("study", "population", "--model", "paper", "--spread", "Km=0.2", "--resample", fits,
            "--subjects", 25, "--seed", 11, "--gains", "0.0935,0.0012,0.1511", "--nmpc",
            "--ref", "80@300,130@300", "--subjects-csv", csv)
    cols = read_csv(csv.read_text())
    assert list(r["per_subject"]) == list(cols)
    for k, v in cols.items():
        assert np.array_equal(r["per_subject"][k], np.array(v, dtype=float)), k
    assert r["pool"] == {"subjects": 3, "columns": ["A", "tau1"]}
    with pytest.raises(fes.Error, match="resample: 'foo' is not a parameter"):
        fes.population("paper", {}, 3, resample={"foo": [1.0]}, **KW)


def test_percentiles_are_numpys():
    r = fes.population("paper", SPREAD, 41, **KW)
    for s in ("pid", "nmpc"):
        for m in ("mse", "rmse", "iae"):
            v = r["per_subject"][f"{s}_{m}"]
            st = r["scenarios"][s][m]
            assert np.percentile(v, [50, 5, 95]).tolist() == [st["median"], st["p5"], st["p95"]]
            assert st["worst"]["subject"] == int(np.argmax(v))
        assert r["scenarios"][s]["failed"] == []


def test_subject_i_whatever_n():
    a = fes.population("paper", SPREAD, 50, **KW)["per_subject"]
    b = fes.population("paper", SPREAD, 120, threads=1, **KW)["per_subject"]
    same_bits(a, {k: v[:50] for k, v in b.items()})


def test_bad_input_names_the_value():
    with pytest.raises(fes.Error, match="spread: alpha_A = -4e-07 in the model: only positive"):
        fes.population("ding2003-fatigue", {"alpha_A": 0.2}, 3, nmpc=True)
    with pytest.raises(fes.Error, match="no scenario"):
        fes.population("paper", {"A": 0.2}, 3)
    with pytest.raises(fes.Error, match="subjects: 0"):
        fes.population("paper", {"A": 0.2}, 0, nmpc=True)
    with pytest.raises(fes.Error, match="ref"):
        fes.population("paper", {"A": 0.2}, 3, nmpc=True, ref="banana")


def test_dask_local_cluster_same_bits():
    try:
        from distributed import Client, LocalCluster
    except ImportError as e:  # Debian's python3-distributed (scripts/deps.sh)
        pytest.skip(f"dask.distributed cannot be imported: {e}")
    extra = dict(corr={"A:Km": 0.4}, resample={"tau2": [90.0, 110.0]})
    local = fes.population("paper", SPREAD, 12, tune=True, ref="100@200", **extra, **{
        k: v for k, v in KW.items() if k != "ref"})
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        dist = fes.population("paper", SPREAD, 12, tune=True, ref="100@200", client=client,
                              **extra,
                              chunk=5, **{k: v for k, v in KW.items() if k != "ref"})
        # the knee's angle loop: the workers rebuild the joint and the angle
        # from the chunk's configuration (a joint dict, angle_min not 0)
        knee = dict(gains=(0.0126, 0.0011, 0.24), nmpc=True, ref="60@300,45@300",
                    joint={"joint": {"theta0_deg": 70}}, ref_angle=True, angle_min=-5,
                    seed=3)
        kdist = fes.population("ding2003", {"A": 0.2}, 3, client=client, chunk=2, **knee)
        # the tasks ran on the workers, not here
        assert len(client.scheduler_info()["workers"]) == 2
    same_bits(local.pop("per_subject"), dist.pop("per_subject"))
    assert local == dist
    klocal = fes.population("ding2003", {"A": 0.2}, 3, **knee)
    same_bits(klocal.pop("per_subject"), kdist.pop("per_subject"))
    assert klocal == kdist and klocal["angle_min_deg"] == -5
    assert klocal["model"]["joint"]["theta0_deg"] == 70
