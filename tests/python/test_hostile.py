"""The module's hostile catalogue, like the command's (tests/cli/hostile_*.sh):
wrong types raise TypeError, bad values fes.Error (a ValueError) naming the
value, and nothing hangs, crashes, cuts a name or leaves an exception set.
Long calls hear Ctrl-C within a second."""
import subprocess
import sys

import numpy as np
import pytest

import fes
from conftest import SUBJECT, recording

T = np.arange(0.0, 100.0)
F = np.zeros(100)
INF, NAN = float("inf"), float("nan")
IDENT_SPEC = "cft80:1000,rest:500,cft30:1000,rest:500"


def rec(*extra, t=T, f=F, spec="cft30:100"):
    return [(t, f, spec, *extra)]


WRONG_TYPES = [
    (lambda: fes.simulate("paper", "cft30:100", sample_ms="1"), "sample_ms|float"),
    (lambda: fes.simulate("paper", "cft30:100", dt="0"), "dt"),
    (lambda: fes.simulate("paper", "cft30:100", seed=1.0), "seed"),
    (lambda: fes.simulate("paper", b"cft30:100"), "SPEC"),
    (lambda: fes.simulate("paper", {"t_ms": [0.0], "end_ms": "100"}), "end_ms"),
    (lambda: fes.validate({"params": {"A": 1, "tau1": 50, "tau2": 100, "Km": 0.3},
                           "offset_n": "1"}, rec()), "offset_n"),
    (lambda: fes.identify(5), "data"),
    (lambda: fes.identify([5]), "data\\[0\\]"),
    (lambda: fes.identify(rec(5)), "name must be a str"),
    (lambda: fes.identify(rec(None)), "name must be a str"),
    (lambda: fes.identify(rec(), fix={"tau_c": "25"}), "tau_c: expected a number"),
    (lambda: fes.identify(rec(), bounds={"Km": ("0.05", 3)}), "Km: expected a number"),
    (lambda: fes.identify(rec(), bounds={"Km": "0.05:3"}), "bounds"),
    (lambda: fes.identify(rec(), free=4.0), "free"),
    (lambda: fes.identify(rec(), free=[4]), "free"),
    (lambda: fes.identify(rec(), runs=2.0), "runs"),
    (lambda: fes.identify(rec(), runs=True), "runs"),
    (lambda: fes.identify(rec(), seed="1"), "seed"),
    (lambda: fes.identify(rec(), pso=1), "pso"),
    (lambda: fes.identify(rec(), baseline=[1.0]), "baseline"),
    (lambda: fes.control("paper", {"Kp": "1", "Ki": 0, "Kd": 0}, 20, "80@100"), "Kp"),
    (lambda: fes.control("paper", (0.1, "0", 0), 20, "80@100"), "Ki"),
    (lambda: fes.control("paper", 5, 20, "80@100"), "gains"),
    (lambda: fes.control("paper", (0.1, 0, 0), "20", "80@100"), "float|period"),
    (lambda: fes.control("paper", (0.1, 0, 0), 20, "80@100", anti_windup=1), "anti_windup"),
    (lambda: fes.control("paper", (0.1, 0, 0), 20, "80@100", alpha_max="2"), "alpha_max"),
    (lambda: fes.control("ding2003", None, 20, "80@100", controller="nmpc", horizon=2.0),
     "horizon"),
    (lambda: fes.control("paper", (0.1, 0, 0), 20, "80@100", controller=1), "controller"),
    (lambda: fes.tune("paper", 20, "80@100", bounds={"Kp": "0:1"}), "Kp"),
    (lambda: fes.tune("paper", 20, "80@100", bounds=5), "bounds"),
    (lambda: fes.tune("paper", 20, 80), "refs|REF"),
    (lambda: fes.Sim("paper", dt="0"), "dt"),
    (lambda: fes.Sim("paper").advance("5"), "t_ms"),
    (lambda: fes.Sim("paper").pulse("1"), "scale"),
    (lambda: fes.Sim("ding2007").pulse(1, width_us="300"), "width_us"),
    (lambda: fes.Sim("hmed2018").pulse(current_ma="40"), "current_ma"),
]


@pytest.mark.parametrize("call,msg", WRONG_TYPES)
def test_a_wrong_type_raises_type_error(call, msg):
    with pytest.raises(TypeError, match=msg):
        call()


BAD_VALUES = [
    # huge, tiny and non-finite numbers
    (lambda: fes.simulate("paper", "cft30:100", sample_ms=INF), "sample_ms"),
    (lambda: fes.simulate("paper", "cft30:100", sample_ms=NAN), "sample_ms"),
    (lambda: fes.simulate("paper", "cft30:100", until_ms=1e300), "1e\\+300"),
    (lambda: fes.simulate("paper", "cft30:100", noise=INF), "noise"),
    (lambda: fes.simulate("paper", "cft30:100", noise=1e301), "noise"),
    (lambda: fes.simulate("paper", "cft30:1e300"), "train"),
    (lambda: fes.simulate("paper", {"t_ms": [0.0, INF]}), "inf"),
    (lambda: fes.simulate("paper", {"t_ms": [0.0, NAN]}), "nan"),
    (lambda: fes.simulate("paper", {"t_ms": [0.0], "end_ms": INF}), "end"),
    (lambda: fes.identify(rec(t=np.array([0.0, 2e9]), f=np.zeros(2))),
     "sample 2: time 2e\\+09 ms is beyond"),
    (lambda: fes.identify(rec(t=np.array([0.0, NAN, 2.0]), f=np.zeros(3))), "sample 2"),
    (lambda: fes.identify(rec(t=np.array([0.0, 5e8]), f=np.zeros(2))), "spans 500000000 ms"),
    (lambda: fes.validate("paper", rec(t=np.array([-2e9, 0.0]), f=np.zeros(2))),
     "out of range"),
    (lambda: fes.identify(rec(), runs=10**30), "runs"),
    (lambda: fes.identify(rec(), seed=-1), "seed"),
    (lambda: fes.identify(rec(), seed=2**64), "seed"),
    (lambda: fes.identify(rec(), fix={"tau_c": INF}), "tau_c"),
    (lambda: fes.identify(rec(), fix="tau_c=inf"), "inf"),
    (lambda: fes.identify(rec(), bounds={"Km": (NAN, 3)}), "bounds"),
    (lambda: fes.identify(rec(), baseline=INF), "baseline"),
    (lambda: fes.identify(rec(), baseline="lots"), "lots"),
    (lambda: fes.control("paper", (INF, 0, 0), 20, "80@100"), "Kp"),
    (lambda: fes.control("paper", (0.1, NAN, 0), 20, "80@100"), "Ki"),
    (lambda: fes.control("paper", "inf,0,0", 20, "80@100"), "KP,KI,KD"),
    (lambda: fes.control("paper", (0.1, 0, 0), 1e300, "80@100"), "period_ms"),
    (lambda: fes.control("paper", (0.1, 0, 0), NAN, "80@100"), "period_ms"),
    (lambda: fes.control("paper", (0.1, 0, 0), 20, "80@100", kb=INF), "kb"),
    (lambda: fes.control("ding2003", None, 20, "80@100", controller="nmpc", horizon=10**30),
     "horizon"),
    (lambda: fes.control("paper", (0.1, 0, 0), 20, "80@100", controller="fuzzy"), "fuzzy"),
    (lambda: fes.tune("paper", 1e300, "80@1000", iters=2), "period_ms"),
    (lambda: fes.tune("paper", 20, "80@100", bounds={"Kp": (INF, 1)}), "Kp"),
    (lambda: fes.tune("paper", 20, "80@100", bounds={"Kp": (1, 0)}), "LO < HI"),
    (lambda: fes.tune("paper", 20, "80@100", bounds={"Kq": (0, 1)}), "Kq"),
    (lambda: fes.tune("paper", 20, "80@100", refine="lm"), "refine"),
    (lambda: fes.Sim("paper", dt=-1), "dt: -1"),
    (lambda: fes.Sim("paper", dt=NAN), "dt: nan"),
    (lambda: fes.Sim("paper", dt=INF), "dt: inf"),
    (lambda: fes.Sim("paper").advance(1e12), "1e\\+12"),
    (lambda: fes.Sim("paper").advance(INF), "inf"),
    (lambda: fes.Sim("paper").pulse(INF), "scale"),
    (lambda: fes.Sim("paper").pulse(NAN), "scale"),
    (lambda: fes.Sim("paper").pulse(1, width_us=-300), "width_us"),
    (lambda: fes.Sim("hmed2018").pulse(current_ma=INF), "current_ma"),
    (lambda: fes.Sim("ding2007").pulse(1), "width_us is needed"),
    # NUL inside a string would cut it: refused, never shortened
    (lambda: fes.simulate("paper\0x", "cft30:100"), "model: holds a NUL"),
    (lambda: fes.simulate("paper", "cft30:100\0,rest:5"), "train: holds a NUL"),
    (lambda: fes.control("paper", (0.1, 0, 0), 20, "80@100\0"), "ref: holds a NUL"),
    (lambda: fes.control("paper", "0.1,0,0\0", 20, "80@100"), "gains: holds a NUL"),
    (lambda: fes.control("ding2003", None, 20, "80@100", controller="nmpc\0"), "NUL"),
    (lambda: fes.identify(rec("a\0b")), "name: holds a NUL"),
    (lambda: fes.identify(rec(), fix="tau_c=25\0"), "fix: holds a NUL"),
    (lambda: fes.identify(rec(), pso="paper\0"), "pso: holds a NUL"),
    (lambda: fes.tune("paper", 20, "80@100", bounds="Kp=0:1\0"), "bounds: holds a NUL"),
    # lone surrogates have no UTF-8: refused with the module's error
    (lambda: fes.simulate("\udcff", "cft30:100"), "model: not valid text"),
    (lambda: fes.simulate("paper", "cft30:\udcff"), "train: not valid text"),
    (lambda: fes.identify(rec("\udcff")), "name: not valid text"),
    (lambda: fes.identify(rec(), free="A,\udcff"), "free: not valid text"),
    (lambda: fes.control("paper", (0.1, 0, 0), 20, "80@\ud800"), "ref: not valid text"),
]


@pytest.mark.parametrize("call,msg", BAD_VALUES)
def test_a_bad_value_raises_the_modules_error(call, msg):
    with pytest.raises(fes.Error, match=msg) as e:
        call()
    assert e.value.code < 0


def test_a_long_record_name_comes_back_whole():
    """A name of 300+ characters (a path in a deep clone) reaches the result
    and the messages whole; it was cut at 63 bytes."""
    name = "/" + "/".join(["a-deep-folder-of-a-long-clone-path"] * 9) + "/rec.csv"
    assert len(name) > 300
    t, f = recording("val_cft50.csv")
    r = fes.identify([(t, f, "cft50:1000,rest:500", name)], runs=1, iters=5, threads=1)
    assert r["data"][0]["file"] == name
    v = fes.validate(r, [(t, f, "cft50:1000,rest:500", name)])
    assert v["recordings"][0]["data"] == name
    for call in (lambda: fes.identify(rec(name, t=T[::-1])),
                 lambda: fes.identify(rec(name, f=F[:50])),
                 lambda: fes.validate("paper", rec(name, t=T + 1e6))):
        with pytest.raises(fes.Error) as e:
            call()
        assert str(e.value).startswith(name + ": "), str(e.value)[:80]


def test_a_long_non_ascii_name_or_text_gives_a_whole_message():
    """A message holding a long non-ASCII name or SPEC used to be cut inside
    a character (UnicodeDecodeError)."""
    name = "é" * 400
    with pytest.raises(fes.Error) as e:
        fes.identify(rec(name, t=T[::-1]))
    assert str(e.value).startswith(name + ": sample 2")
    with pytest.raises(fes.Error, match="train segment 1 'é"):
        fes.simulate("paper", "é" * 400 + ":5")


def test_a_long_path_is_named_whole(tmp_path):
    """The library keeps a bounded copy of a path for its messages; the
    module names the path it was given."""
    deep = tmp_path.joinpath(*["folder-" + "x" * 60] * 5)
    deep.mkdir(parents=True)
    bad = deep / "model.json"
    bad.write_text("{")
    assert len(str(bad)) > 256
    for call in (lambda: fes.simulate(str(bad), "cft30:100"),
                 lambda: fes.control("paper", str(bad), 20, "80@100"),
                 lambda: fes.simulate("paper", f"file:{deep / 'none.csv'}")):
        with pytest.raises(fes.Error) as e:
            call()
        assert str(deep) in str(e.value), str(e.value)[:80]


def test_a_tiny_sample_interval_is_refused_with_a_short_number():
    with pytest.raises(fes.Error) as e:
        fes.simulate("paper", "cft30:100", 1e-300)
    assert max(len(w) for w in str(e.value).split()) < 40, str(e.value)[:80]


def test_a_sim_made_without_init_raises_and_never_hangs():
    """Sim.__new__(Sim) alone used to loop forever on pulse and advance:
    run in a child so that a regression fails instead of hanging."""
    code = """if True:
        import fes
        s = fes.Sim.__new__(fes.Sim)
        calls = [lambda: s.advance(10.0), lambda: s.pulse(), lambda: s.reset(),
                 lambda: s.force, lambda: s.cn, lambda: s.t_ms, lambda: s.stim,
                 lambda: s.n_pulses]
        for call in calls:
            try:
                call()
            except fes.Error as e:
                assert "not set up" in str(e), e
            else:
                raise SystemExit("no error")
        s.__init__("paper")
        s.pulse()
        assert s.advance(10.0) > 0
        print("ok")
    """
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    assert p.returncode == 0 and p.stdout.strip() == "ok", p.stderr


def test_a_failed_init_leaves_a_sim_as_it_was():
    s = fes.Sim("paper")
    s.pulse()
    s.advance(30.0)
    before = (s.t_ms, s.force, s.n_pulses)
    with pytest.raises(fes.Error):
        s.__init__("paper", dt=-1)
    with pytest.raises(fes.Error):
        s.__init__("nosuch")
    assert (s.t_ms, s.force, s.n_pulses) == before


INTERRUPT = """if True:
    import os, signal, threading, time
    import numpy as np
    import fes
    sent = []

    def kill():
        sent.append(time.monotonic())
        os.kill(os.getpid(), signal.SIGINT)

    {setup}
    threading.Timer(0.3, kill).start()
    try:
        {call}
    except KeyboardInterrupt:
        print(time.monotonic() - sent[0])
        {after}
    else:
        print("returned")
"""


def seconds_to_interrupt(call, setup="pass", after="pass"):
    """Run `call` (Python text) in a child, which sends itself SIGINT 0.3 s
    in: the seconds from the signal to the KeyboardInterrupt out of the call.
    A child: a regression hangs no test, and the calls' large arrays stay
    out of this process (test_leaks.py measures its memory)."""
    code = INTERRUPT.format(setup=setup, call=call, after=after)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    out = p.stdout.split()
    assert out and out[0] != "returned", "the call ran to its end"
    return float(out[0])


def test_ctrl_c_interrupts_a_long_sim_advance():
    """advance(1e8) takes seconds (1e12 took hours, holding the GIL): Ctrl-C
    interrupts it, and the Sim stays where it was."""
    assert seconds_to_interrupt(
        "s.advance(1e8)",
        setup="s = fes.Sim('paper'); s.pulse(); s.advance(5.0); before = (s.t_ms, s.force)",
        after="assert (s.t_ms, s.force) == before") < 1.0


def test_ctrl_c_interrupts_a_long_simulate():
    assert seconds_to_interrupt("fes.simulate('paper', 'cft100:1e8', sample_ms=100)") < 1.0


def test_ctrl_c_interrupts_a_long_control():
    assert seconds_to_interrupt(
        "fes.control('ding2003', None, 20, '80@1000000', controller='nmpc')") < 1.0


def test_ctrl_c_interrupts_a_long_identify():
    path = SUBJECT / "ident_cft80_cft30.csv"
    assert seconds_to_interrupt(
        f"fes.identify([(d['t_ms'], d['force_n'], {IDENT_SPEC!r})], runs=30, refine='none', "
        "threads=1)",
        setup=f"d = np.genfromtxt({str(path)!r}, delimiter=',', names=True)") < 1.0


def test_ctrl_c_interrupts_a_long_tune():
    """1000 runs of 1000 closed-loop evaluations: minutes without the signal."""
    assert seconds_to_interrupt("fes.tune('paper', 25, '80@1000', runs=1000, refine='none')") < 1.0


def test_ctrl_c_interrupts_a_long_population():
    """2000 subjects each tuned: minutes without the signal. The subjects
    already started finish (one tuning each, a fraction of a second), the
    rest are skipped."""
    assert seconds_to_interrupt(
        "fes.population('paper', {'A': 0.2}, 2000, tune=True, threads=1)") < 3.0
