"""Shared fixtures of the Python tests: the fes command, the rk8pd reference
(tests/tools/refsim.c), the source tree and a scratch directory. ctest sets
FES, REFSIM, SRCDIR, BUILDDIR and SCRATCH (CMakeLists.txt); run by hand,
the defaults are the build/ of this checkout.

The tests run as in a clone at a deep path: the virtual subject's
recordings are read from a copy over 200 characters deep, and every test's
tmp_path is that deep too, so a name or a path cut anywhere shows."""
import atexit
import csv
import io
import json
import os
import pathlib
import shutil
import subprocess
import tempfile

import numpy as np
import pytest

SRC = pathlib.Path(os.environ.get("SRCDIR", pathlib.Path(__file__).resolve().parents[2]))
BUILD = pathlib.Path(os.environ.get("BUILDDIR", SRC / "build"))
FES = os.environ.get("FES", str(BUILD / "fes"))
REFSIM = os.environ.get("REFSIM", str(BUILD / "tests" / "fes_refsim"))
# four of these make a path of over 200 characters
DEEP = ["a-folder-with-a-name-long-enough-that-four-pass-200-chars"] * 4


def _deep_copy_of_the_subject():
    root = pathlib.Path(tempfile.mkdtemp(prefix="fes-py-"))
    atexit.register(shutil.rmtree, root, ignore_errors=True)
    dest = root.joinpath(*DEEP, "virtual-subject")
    shutil.copytree(SRC / "data" / "virtual-subject", dest)
    return dest


SUBJECT = _deep_copy_of_the_subject()


@pytest.fixture
def tmp_path(tmp_path):
    """pytest's tmp_path, over 200 characters deeper."""
    deep = tmp_path.joinpath(*DEEP)
    deep.mkdir(parents=True)
    return deep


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
