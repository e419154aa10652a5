"""Shared pytest fixtures: where the shared (not redistributed) data folder lives."""

import os
from pathlib import Path

import pytest

# MuJoCo picks its OpenGL backend when it first renders; offscreen here means EGL, and it
# must be set before any test imports mujoco.
os.environ.setdefault("MUJOCO_GL", "egl")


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
