"""The files of a run folder: their names, atomic writing, and reading them back.

Every file of a run folder is written through :func:`atomic_path`: the writer fills a
temporary file beside the target and it replaces the target (``os.replace``) only once
complete, so a reader (``sstt replay``, a sweep resuming, a person) never sees half a file,
and an interrupted run leaves the previous file, if any, intact.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

CONFIG = "config.toml"
"""The resolved configuration; ``sstt run --config config.toml`` repeats the run."""
HISTORIES = "histories.npz"
"""Every time history, compressed (``numpy.load``); entire-structure arrays carry ``entire_``."""
SUMMARY = "summary.json"
"""The metrics of :mod:`sstt_mj.metrics` and what the motion demands of the table."""
RECORDING = "recording.rrd"
"""The rerun replay (:mod:`sstt_mj.outputs.replay`)."""
REPORT = "report.md"
"""The run in words (:mod:`sstt_mj.outputs.report`)."""
MARKER = "sstt-run.json"
"""Says the folder is a run folder made by ``sstt run``: only such a folder may be cleared
by ``--overwrite`` (:mod:`sstt_mj.outputs.run_folder`)."""
INCOMPLETE = "INCOMPLETE"
"""Present while a run is running, and left behind by a run that was killed or failed: says
how far it got; removed as the last step of writing a complete run folder."""


@contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path`` (same suffix); on success it replaces ``path``.

    The suffix is kept because writers choose the format from it (matplotlib, PyAV) or
    append it when it is missing (``numpy.savez``). On an exception the temporary file is
    removed and ``path`` is left as it was.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_text(path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return path


def jsonable(obj):
    """``obj`` with NumPy scalars as Python numbers and non-finite floats as ``None``."""
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def write_summary(folder, summary: dict) -> Path:
    """``summary.json`` of a run (strict JSON: NaN and infinities become ``null``)."""
    return write_text(Path(folder) / SUMMARY, json.dumps(jsonable(summary), indent=2))


def write_histories(folder, arrays: dict[str, np.ndarray], compressed: bool = True) -> Path:
    """``histories.npz`` of a run, compressed unless ``compressed=False`` (the cheap
    checkpoints of a running run)."""
    path = Path(folder) / HISTORIES
    with atomic_path(path) as tmp:
        (np.savez_compressed if compressed else np.savez)(tmp, **arrays)
    return path


def load_histories(folder) -> dict[str, np.ndarray]:
    """Every array of a run folder's ``histories.npz``."""
    with np.load(Path(folder) / HISTORIES) as data:
        return {k: data[k] for k in data.files}


def load_summary(folder) -> dict:
    """A run folder's ``summary.json``."""
    return json.loads((Path(folder) / SUMMARY).read_text())
