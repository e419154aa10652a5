"""Where the shipped MJCF assets are, in a source checkout or an installed wheel."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parents[1]
"""The ``sstt_mj`` package folder."""


def mjcf_dir() -> Path:
    """The folder of MJCF files (``assets/mjcf`` of the repository, shipped in the wheel
    as ``sstt_mj/_assets/mjcf``)."""
    for cand in (_PACKAGE / "_assets" / "mjcf", _PACKAGE.parent / "assets" / "mjcf"):
        if cand.is_dir():
            return cand
    raise FileNotFoundError("sstt_mj's MJCF assets are missing from this installation "
                            f"(looked in {_PACKAGE / '_assets' / 'mjcf'} and "
                            f"{_PACKAGE.parent / 'assets' / 'mjcf'})")
