"""Shared fixtures of the Python tests: the fes command, the rk8pd reference
(tests/tools/refsim.c), the source tree and a scratch directory. ctest sets
FES, REFSIM, SRCDIR, BUILDDIR and SCRATCH (CMakeLists.txt); run by hand,
the defaults are the build/ of this checkout."""
import csv
import io
import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

SRC = pathlib.Path(os.environ.get("SRCDIR", pathlib.Path(__file__).resolve().parents[2]))
BUILD = pathlib.Path(os.environ.get("BUILDDIR", SRC / "build"))
FES = os.environ.get("FES", str(BUILD / "fes"))
REFSIM = os.environ.get("REFSIM", str(BUILD / "tests" / "fes_refsim"))
SUBJECT = SRC / "data" / "virtual-subject"


@pytest.fixture
def scratch(tmp_path):
    return tmp_path


def run_fes(*args, check=True):
    """Run the fes command; returns (exit code, stdout, stderr)."""
    p = subprocess.run([FES, *map(str, args)], capture_output=True, text=True)
    if check and p.returncode != 0:
        raise AssertionError(f"fes {' '.join(map(str, args))}: exit {p.returncode}: {p.stderr}")
    return p.returncode, p.stdout, p.stderr


def read_csv(text):
    """A CSV text as {column: list of strings} (the digits as printed)."""
    rows = list(csv.reader(io.StringIO(text)))
    return {h: [r[i] for r in rows[1:]] for i, h in enumerate(rows[0])}


def refsim(*args):
    p = subprocess.run([REFSIM, *map(str, args)], capture_output=True, text=True, check=True)
    return {k: np.array(v, dtype=float) for k, v in read_csv(p.stdout).items()}


def recording(name):
    """A recording of the virtual subject as (t_ms, force_n) arrays."""
    d = np.genfromtxt(SUBJECT / name, delimiter=",", names=True)
    return d["t_ms"], d["force_n"]


def manifest():
    return json.loads((SUBJECT / "manifest.json").read_text())


def g10(v):
    """A number as `fes simulate` prints it (%.10g)."""
    return "%.10g" % v


def g17(v):
    """A number as the CLI's full-precision CSVs print it (%.17g)."""
    return "%.17g" % v
