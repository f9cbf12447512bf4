"""examples/quickstart.py runs as a notebook user would, with a
non-interactive matplotlib backend, and writes its figure."""
import os
import subprocess
import sys

from conftest import SRC


def test_quickstart_runs_and_plots(tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg", MPLCONFIGDIR=str(tmp_path / "mpl"))
    p = subprocess.run([sys.executable, str(SRC / "examples" / "quickstart.py"), str(tmp_path)],
                       capture_output=True, text=True, env=env)
    assert p.returncode == 0, p.stderr
    for word in ("identified:", "R^2", "gains:", "closed loop:"):
        assert word in p.stdout
    png = tmp_path / "quickstart.png"
    assert png.stat().st_size > 10000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
