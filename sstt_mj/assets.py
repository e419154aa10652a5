"""Where the shipped MJCF assets are, in a source checkout or an installed wheel."""

from __future__ import annotations

from pathlib import Path

_HERE = Path(__file__).resolve().parent


def mjcf_dir() -> Path:
    """The folder of MJCF files (``assets/mjcf`` of the repository, shipped in the wheel
    as ``sstt_mj/_assets/mjcf``)."""
    for cand in (_HERE / "_assets" / "mjcf", _HERE.parent / "assets" / "mjcf"):
        if cand.is_dir():
            return cand
    raise FileNotFoundError("sstt_mj's MJCF assets are missing from this installation "
                            f"(looked in {_HERE / '_assets' / 'mjcf'} and "
                            f"{_HERE.parent / 'assets' / 'mjcf'})")
