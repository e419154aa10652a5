"""Shared pytest fixtures: where the shared (not redistributed) data folder lives."""

import os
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
