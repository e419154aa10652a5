"""The shake table's drive: the displacement, velocity and acceleration it is commanded to,
and ``table_drive.csv``, the file a table controller imports.

The drive is what the rig drives its table to (:mod:`sstt_mj.experimental.table`): the
ground acceleration at every physics sample ``a_k`` (the prepared motion, scaled and
filtered), integrated from rest by the rig's own semi-implicit Euler rule at the physics
step ``h``::

    v_k+1 = v_k + h a_k+1          x_k+1 = x_k + h v_k+1          (v_0 = x_0 = 0)

which is the trajectory of the MuJoCo rig's ideal table (its acceleration equals the
command, so its position is this sum; tests/test_table_drive.py compares it with the rig's
table LVDT) and the ground displacement ``x_g`` the servo table tracks. The twin's table is
ideal: the same drive.

``table_drive.csv`` holds it at a chosen rate (default :data:`DEFAULT_RATE_HZ`): the
physics-rate drive every ``physics rate / rate`` samples when that is a whole number, else
linearly interpolated at ``j / rate``. The format is a plain comma-separated ASCII table:
one header line naming each column with its unit (``time_s, displacement_m,
velocity_m_s, acceleration_m_s2``), then one row per sample at a constant rate, time first
in seconds from 0, SI units, ``.`` as the decimal point, 17 significant digits (every float64
exactly). That is the time-value table that table controllers' import of a user waveform
reads; no vendor's own drive format is claimed, so check whether yours wants the header
line, the time column or millimetres.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sstt_mj.config import ConfigError
from sstt_mj.outputs.files import atomic_path

FILE = "table_drive.csv"
"""The drive file of a run folder."""
DEFAULT_RATE_HZ = 1000.0
"""Rate of ``table_drive.csv`` unless ``sstt run --drive-rate`` says otherwise [Hz]."""
HEADER = ("time_s", "displacement_m", "velocity_m_s", "acceleration_m_s2")
"""The CSV's columns: their names carry their units."""


def physics_rate_drive(accel_fast, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(displacement [m], velocity [m/s], acceleration [m/s^2])`` at every physics sample
    of the commanded table acceleration ``accel_fast`` (step ``h`` [s]), by the rig's rule
    (module docstring)."""
    a = np.asarray(accel_fast, dtype=float)
    v = np.zeros_like(a)
    x = np.zeros_like(a)
    v[1:] = np.cumsum(h * a[1:])
    x[1:] = np.cumsum(h * v[1:])
    return x, v, a


def check_rate(rate_hz: float, h: float) -> float:
    """``rate_hz`` if the drive can be written at it (positive, at most the physics rate
    ``1 / h``), else ConfigError naming ``--drive-rate``."""
    physics_rate = 1.0 / h
    if not (np.isfinite(rate_hz) and 0 < rate_hz <= physics_rate * (1 + 1e-12)):
        raise ConfigError(f"--drive-rate {rate_hz:g}: the table drive's rate must be > 0 "
                          f"and at most the physics rate, {physics_rate:g} Hz")
    return float(rate_hz)


def resample(drive, h: float, rate_hz: float) -> np.ndarray:
    """The physics-rate ``drive`` (three arrays at step ``h``) at ``rate_hz``: an array of
    rows ``(time_s, displacement_m, velocity_m_s, acceleration_m_s2)``. ConfigError for a
    rate that is not positive or above the physics rate (:func:`check_rate`)."""
    check_rate(rate_hz, h)
    physics_rate = 1.0 / h
    x, v, a = (np.asarray(c, float) for c in drive)
    n = len(a)
    every = physics_rate / rate_hz
    if abs(every - round(every)) < 1e-9:        # a whole number of physics samples
        k = np.arange(0, n, int(round(every)))
        return np.column_stack([k * h, x[k], v[k], a[k]])
    t_fast = np.arange(n) * h
    t = np.arange(0, int(np.floor(t_fast[-1] * rate_hz + 1e-9)) + 1) / rate_hz
    return np.column_stack([t] + [np.interp(t, t_fast, c) for c in (x, v, a)])


def write_csv(path, rows: np.ndarray) -> Path:
    """``rows`` (:func:`resample`) as ``table_drive.csv`` at ``path``, atomically."""
    path = Path(path)
    with atomic_path(path) as tmp:
        np.savetxt(tmp, rows, fmt="%.17g", delimiter=",", header=",".join(HEADER),
                   comments="")
    return path


def read_csv(path) -> dict[str, np.ndarray]:
    """A ``table_drive.csv`` back as ``{column name: array}``."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    names = Path(path).read_text().splitlines()[0].split(",")
    return {name: data[:, j] for j, name in enumerate(names)}
