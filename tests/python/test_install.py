"""make install-python puts the module where Debian's python3 finds it:
PREFIX/lib/python3.X/dist-packages (/usr/lib/python3/dist-packages for the
/usr prefix). Installed here into a staging directory (DESTDIR)."""
import os
import pathlib
import subprocess
import sys
import sysconfig

import pytest

from conftest import BUILD


def test_install_component_python(tmp_path):
    cache = (BUILD / "CMakeCache.txt").read_text()
    prefix = next(l.split("=", 1)[1] for l in cache.splitlines()
                  if l.startswith("CMAKE_INSTALL_PREFIX:"))
    env = dict(os.environ, DESTDIR=str(tmp_path))
    subprocess.run(["cmake", "--install", str(BUILD), "--component", "python"], check=True,
                   env=env, capture_output=True)
    v = sys.version_info
    site = "lib/python3/dist-packages" if prefix == "/usr" else f"lib/python{v.major}.{v.minor}/dist-packages"
    target = pathlib.Path(prefix) / site
    staged = tmp_path / target.relative_to("/")
    so = list(staged.glob("fes.*.so"))
    assert so and (staged / "fes.pyi").exists(), list(tmp_path.rglob("*"))
    assert so[0].name.endswith(sysconfig.get_config_var("EXT_SUFFIX"))
    # Debian's python3 searches that directory (without PYTHONPATH) ...
    clean = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    path = subprocess.run(["/usr/bin/python3", "-c", "import sys; print('\\n'.join(sys.path))"],
                          capture_output=True, text=True, env=clean, check=True).stdout.split()
    assert str(target) in path
    # ... and the staged copy imports and works
    p = subprocess.run(["/usr/bin/python3", "-c",
                        "import fes; print(fes.__file__, fes.simulate('paper', 'cft30:100')"
                        "['force_n'][-1])"],
                       capture_output=True, text=True, env=dict(clean, PYTHONPATH=str(staged)))
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith(str(staged))
