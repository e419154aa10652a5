"""A non-editable install: the built wheel in a fresh virtual environment works on its own.

The wheel is built without build isolation (hatchling comes with the test extra), installed
with --no-deps into a new venv, and the dependencies are borrowed from the running
environment through a .pth file, so the test needs no network. Everything then runs from a
folder outside the checkout, so nothing can be imported from the source tree.
"""

import os
import site
import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def fresh_env(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    dist = tmp / "dist"
    r = subprocess.run([sys.executable, "-m", "build", "--wheel", "--no-isolation",
                        "--outdir", str(dist), str(ROOT)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    wheel = next(dist.glob("sstt_mj-*.whl"))
    env = tmp / "venv"
    venv.EnvBuilder(with_pip=True).create(env)
    py = env / "bin" / "python"
    out = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                         capture_output=True, text=True, check=True).stdout.strip()
    (Path(out) / "borrowed_deps.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    r = subprocess.run([str(py), "-m", "pip", "install", "--no-deps", "--no-index", "-q",
                        str(wheel)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return env, tmp


def test_wheel_ships_packages_and_mjcf(fresh_env):
    env, tmp = fresh_env
    code = ("import sstt_mj, controllers, hardware_bridge; from sstt_mj.experimental.assets import mjcf_dir; "
            "p = mjcf_dir(); print(sstt_mj.__file__); print(p); print(sorted(x.name for x in p.iterdir()))")
    r = subprocess.run([str(env / "bin" / "python"), "-c", code], capture_output=True, text=True,
                       cwd=tmp, env={**os.environ, "PYTHONPATH": ""})
    assert r.returncode == 0, r.stderr
    module, mjcf, files = r.stdout.splitlines()
    assert str(env) in module and str(env) in mjcf, "imported from the checkout, not the wheel"
    assert all(name in files for name in ("README.md", "rig.xml", "scene.xml")), files


def test_installed_console_script_runs_the_default_case(fresh_env):
    env, tmp = fresh_env
    r = subprocess.run([str(env / "bin" / "sstt"), "run", "--duration", "1", "--quiet",
                        "--out", str(tmp / "run")], capture_output=True, text=True, cwd=tmp,
                       env={**os.environ, "PYTHONPATH": ""})
    assert r.returncode == 0, r.stderr
    assert "top-floor RMS error" in r.stdout and (tmp / "run" / "summary.json").exists()
