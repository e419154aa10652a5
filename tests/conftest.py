"""Shared pytest fixtures: where the shared (not redistributed) data folder lives; the
longest tests first; numba's cache filled once before the workers' first test."""

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

# MuJoCo picks its OpenGL backend when it first renders; offscreen here means EGL, and it
# must be set before any test imports mujoco.
os.environ.setdefault("MUJOCO_GL", "egl")

LONG_FIRST = ("test_tutorial.py", "test_readme_commands.py", "test_packaging.py",
              "test_sweep.py", "test_sweep_hardening.py", "test_bridge_e2e.py",
              "test_bridge_faults.py", "test_sweep_sampling.py")
"""The files of the longest tests (tens of seconds of subprocesses each, measured with
``--durations``), run first: spread over the cores by ``make test`` (``-n auto``), a long
test started last would finish alone after the others."""


PRECOMPILE_ENV = "SSTT_TEST_PRECOMPILE_DONE"
"""Set by the xdist controller for its workers: the file that says the kernels are compiled."""
PRECOMPILE_WAIT_S = 300.0
"""The longest a worker waits for the precompiling process (it takes 13 s of CPU on a fresh
clone here; past this the worker goes on and compiles what it needs itself)."""


def pytest_configure(config):
    """On the xdist controller (``make test``: ``-n`` workers), start
    ``python -m sstt_mj.coupling.precompile`` beside the workers while they collect the
    tests. On a fresh clone every worker, and every ``sstt`` process a test starts before
    the cache is written, would otherwise compile the same numba kernels (7 s of CPU each);
    with a filled cache it only loads them (2.5 s of CPU, while the workers collect)."""
    workers = config.getoption("numprocesses", default=None)
    if hasattr(config, "workerinput") or not workers or PRECOMPILE_ENV in os.environ:
        return
    folder = Path(tempfile.mkdtemp(prefix="sstt-precompile-"))
    done, log = folder / "done", folder / "log.txt"
    boot = ("import sys, runpy\n"
            "try:\n"
            "    runpy.run_module('sstt_mj.coupling.precompile', run_name='__main__')\n"
            "finally:\n"
            f"    open({str(done)!r}, 'w').close()\n")
    with open(log, "w") as out:
        config._sstt_precompile = (subprocess.Popen(
            [sys.executable, "-c", boot], cwd=Path(__file__).resolve().parents[1],
            stdout=out, stderr=subprocess.STDOUT), folder)
    os.environ[PRECOMPILE_ENV] = str(done)   # the workers start after this hook


def pytest_unconfigure(config):
    """Stop the precompiling process if the run ended first; say so if it failed."""
    started = getattr(config, "_sstt_precompile", None)
    if started is None:
        return
    proc, folder = started
    if proc.poll() is None:
        proc.kill()
        proc.wait()
    elif proc.returncode != 0:
        text = (folder / "log.txt").read_text(errors="replace").strip().splitlines()
        sys.stderr.write("tests/conftest.py: python -m sstt_mj.coupling.precompile failed "
                         f"(exit {proc.returncode}): {text[-1] if text else ''}\n")
    os.environ.pop(PRECOMPILE_ENV, None)
    for name in ("done", "log.txt"):
        (folder / name).unlink(missing_ok=True)
    folder.rmdir()


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels():
    """In an xdist worker: wait until the controller's precompiling process has ended."""
    done = os.environ.get(PRECOMPILE_ENV)
    if done:
        deadline = time.monotonic() + PRECOMPILE_WAIT_S
        while not os.path.exists(done) and time.monotonic() < deadline:
            time.sleep(0.05)


def pytest_collection_modifyitems(session, config, items):
    rank = {name: k for k, name in enumerate(LONG_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONG_FIRST)))   # stable


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The shared folder: ``$SSTT_SHARED`` if set, else ``../shared`` beside the project."""
    env = os.environ.get("SSTT_SHARED")
    path = Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared"
    if not (path / "ground_motions").is_dir():
        pytest.skip("../shared/ground_motions not present (a user's fresh clone has none; CI has it)")
    return path


@pytest.fixture(scope="session")
def ground_motions_dir(shared_dir: Path) -> Path:
    """The folder of real PEER AT2 records inside the shared folder."""
    return shared_dir / "ground_motions"
