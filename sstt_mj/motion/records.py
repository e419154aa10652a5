"""Ground-motion records: readers, validation and the processing a shake table needs.

A :class:`GroundMotion` is an immutable, uniformly sampled acceleration history in
m/s^2 starting at t = 0.  Records come from PEER AT2 files (:func:`read_at2`), from
whitespace-separated time/acceleration columns (:func:`read_two_column`), from CSV
files (:func:`read_csv`), or from :func:`load_motion`, which picks the reader from
the file extension.  Every malformed input raises :class:`GroundMotionError`, whose
message names the file (its whole path, as given) and, where it applies, the 1-based line
number.

Guards: a file holding more than ``max_samples`` samples (default
:data:`MAX_RECORD_SAMPLES`) is refused while it is read, before its values are held in
memory; a CSV file's acceleration column must say what it is and its units, or the caller
must give the units (nothing is assumed); numbers are plain decimal or exponent notation
(Python's ``1_000`` is refused).

Where records are found: a bare file name (``RSN1505_CHICHI_TCU068-E.AT2``, no folder in it)
that is not in the folder it is relative to is looked for in ``motion.records_dir`` and then
in each folder of the environment variable ``SSTT_RECORDS`` (:func:`find_record`; the
records are PEER NGA-West2's, which sstt_mj does not ship: docs/records.md).

Windows of a record: :meth:`GroundMotion.windowed` cuts ``[start, end]`` and moves its time
origin to 0; :meth:`GroundMotion.arias_intensity` and :meth:`GroundMotion.arias_window` give
the energy of a record and its strong-motion window (e.g. 5-95 % of the Arias intensity).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy import integrate, signal

from sstt_mj.units import G

__all__ = [
    "GroundMotion",
    "GroundMotionError",
    "RECORDS_ENV",
    "find_record",
    "integrate_from_rest",
    "is_bare_name",
    "load_motion",
    "read_at2",
    "read_csv",
    "read_two_column",
]

# Line 4 of a PEER AT2 file, NGA-West2 style ("NPTS=  18000, DT=   .0050 SEC,", with or
# without spaces, a trailing comma or filter information) and the older NGA-West1 style
# ("4096    0.0100    NPTS, DT").
_AT2_NPTS_DT = re.compile(r"NPTS\s*=\s*([^\s,]+)\s*,\s*DT\s*=\s*([^\s,]+)", re.IGNORECASE)
_AT2_OLD_NPTS_DT = re.compile(r"^\s*(\S+)\s+(\S+)\s+NPTS\s*,\s*DT", re.IGNORECASE)

MAX_RECORD_SAMPLES = 1_000_000
"""Default record-length guard of the readers (``motion.max_samples`` in a configuration):
the longest PEER records hold fewer than 100,000 samples."""
BYTES_PER_SAMPLE = 200
"""A file larger than ``max_samples`` times this (plus 1 MB) is refused before it is read:
no record file of that many samples needs more than 200 bytes a sample."""
RESAMPLE_LIMIT = 100_000_000
"""The most samples :meth:`GroundMotion.resampled` makes (800 MB): a backstop below the
run's own step guard (``integration.max_steps``)."""

_ACCEL_UNITS = {"g": G, "m/s2": 1.0, "cm/s2": 1e-2, "mm/s2": 1e-3}
"""Factor from each accepted acceleration unit to m/s^2."""


class GroundMotionError(ValueError):
    """A ground-motion file or record is malformed or unusable."""


def integrate_from_rest(accel, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and displacement of an acceleration sampled every ``dt`` [s], from rest.

    The trapezoidal rule, twice (``scipy.integrate.cumulative_trapezoid`` with ``dx=dt``);
    both arrays have the length of ``accel`` and start at 0. The one double integration of
    sstt_mj: the ground motion's table demand, the table's path in the replay and the video.
    """
    vel = integrate.cumulative_trapezoid(accel, dx=dt, initial=0.0)
    return vel, integrate.cumulative_trapezoid(vel, dx=dt, initial=0.0)


def _err(path: str | Path, message: str, line: int | None = None) -> GroundMotionError:
    """Build an error whose message starts with the file name and the line number."""
    where = str(path)
    return GroundMotionError(f"{where}, line {line}: {message}" if line else f"{where}: {message}")


def _unit_factor(units: str, path: str | Path) -> float:
    """Return the factor from ``units`` to m/s^2, or raise for anything not acceleration."""
    key = units.strip().lower().replace(" ", "").replace("^", "").replace("/s/s", "/s2")
    key = {"gal": "cm/s2", "m/sec2": "m/s2", "cm/sec2": "cm/s2"}.get(key, key)
    if key not in _ACCEL_UNITS:
        raise _err(path, f"units {units!r} cannot be acceleration "
                         f"(use one of {', '.join(_ACCEL_UNITS)})")
    return _ACCEL_UNITS[key]


@dataclass(frozen=True, eq=False)
class GroundMotion:
    """A uniformly sampled ground acceleration history, starting at t = 0.

    Parameters
    ----------
    name : str
        Short identifier (for files, the file stem).
    dt : float
        Time step in s; finite and > 0.
    accel : numpy.ndarray
        Ground acceleration in m/s^2, shape (npts,), npts >= 2, all finite.  Stored as a
        read-only float64 copy.
    source : str
        File path the record was read from, or ``"embedded:..."``.
    description : str, optional
        Free text: event, station, component and any processing applied.
    """

    name: str
    dt: float
    accel: np.ndarray
    source: str
    description: str = ""

    def __post_init__(self) -> None:
        try:
            accel = np.array(self.accel, dtype=np.float64, copy=True)
            dt = float(self.dt)
        except (TypeError, ValueError) as exc:
            raise _err(self.source, f"record {self.name!r}: {exc}") from None
        if not (math.isfinite(dt) and dt > 0.0):
            raise _err(self.source, f"record {self.name!r}: dt = {dt!r} s must be finite and > 0")
        if accel.ndim != 1 or accel.size < 2:
            raise _err(self.source, f"record {self.name!r}: acceleration must be 1-D with at "
                                    f"least 2 samples, got shape {accel.shape}")
        if not np.all(np.isfinite(accel)):
            bad = int(np.flatnonzero(~np.isfinite(accel))[0])
            raise _err(self.source, f"record {self.name!r}: non-finite acceleration at sample {bad}")
        accel.flags.writeable = False
        object.__setattr__(self, "accel", accel)
        object.__setattr__(self, "dt", dt)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GroundMotion):
            return NotImplemented
        return (self.name, self.dt, self.source, self.description) == (
            other.name, other.dt, other.source, other.description
        ) and np.array_equal(self.accel, other.accel)

    def __hash__(self) -> int:
        return hash((self.name, self.dt, self.source, self.accel.tobytes()))

    # --- accessors -------------------------------------------------------------------
    @property
    def npts(self) -> int:
        """Number of samples."""
        return int(self.accel.size)

    @property
    def duration(self) -> float:
        """Time of the last sample, ``(npts - 1) * dt``, in s."""
        return (self.npts - 1) * self.dt

    @property
    def time(self) -> np.ndarray:
        """Sample times ``k * dt`` in s, shape (npts,)."""
        return np.arange(self.npts) * self.dt

    @property
    def pga(self) -> float:
        """Peak ground acceleration ``max |a|`` in m/s^2."""
        return float(np.max(np.abs(self.accel)))

    @property
    def pga_g(self) -> float:
        """Peak ground acceleration in g (``pga / G``)."""
        return self.pga / G

    # --- derived motions -------------------------------------------------------------
    def _derived(self, note: str, **changes) -> GroundMotion:
        desc = f"{self.description}; {note}" if self.description else note
        return replace(self, description=desc, **changes)

    def scaled(self, factor: float) -> GroundMotion:
        """Return the record with every acceleration multiplied by ``factor`` (dimensionless)."""
        factor = float(factor)
        if not math.isfinite(factor):
            raise _err(self.source, f"scale factor {factor!r} is not finite")
        return self._derived(f"scaled x{factor:.6g}", accel=self.accel * factor)

    def scaled_to_pga(self, pga_g: float) -> tuple[GroundMotion, float]:
        """Scale the record so that its PGA equals ``pga_g``.

        Parameters
        ----------
        pga_g : float
            Target peak ground acceleration in g, > 0.

        Returns
        -------
        motion : GroundMotion
            The scaled record.
        factor : float
            The scale factor applied (dimensionless).
        """
        pga_g = float(pga_g)
        if not (math.isfinite(pga_g) and pga_g > 0.0):
            raise _err(self.source, f"target PGA {pga_g!r} g must be finite and > 0")
        if self.pga == 0.0:
            raise _err(self.source, f"record {self.name!r} is all zeros; it cannot be scaled to a PGA")
        factor = pga_g * G / self.pga
        return self.scaled(factor), factor

    def resampled(self, dt: float) -> GroundMotion:
        """Resample onto ``t = k * dt`` for ``k * dt <= duration`` by linear interpolation.

        Linear interpolation is used on purpose: Newmark's method with a linear
        acceleration assumption and :func:`scipy.signal.lsim` (first-order hold) both
        treat the ground acceleration as piecewise linear between samples, so the
        interpolated record is exactly the excitation they would integrate anyway.

        Parameters
        ----------
        dt : float
            New time step in s, finite and > 0.  If equal to ``self.dt``, ``self`` is
            returned.
        """
        dt = float(dt)
        if dt == self.dt:
            return self
        if not (math.isfinite(dt) and dt > 0.0):
            raise _err(self.source, f"resampling dt = {dt!r} s must be finite and > 0")
        # The 1e-9 slack keeps the last sample when dt divides the duration up to rounding.
        ratio = self.duration / dt
        if not ratio < RESAMPLE_LIMIT:
            raise _err(self.source, f"resampling {self.duration:g} s at dt = {dt:g} s makes "
                                    f"{ratio:.3g} samples, more than {RESAMPLE_LIMIT:,}")
        n = int(math.floor(ratio + 1e-9)) + 1
        if n < 2:
            raise _err(self.source, f"resampling dt = {dt} s exceeds the duration {self.duration} s")
        t_new = np.minimum(np.arange(n) * dt, self.duration)
        accel = np.interp(t_new, self.time, self.accel)
        return self._derived(f"resampled to dt={dt:g} s", dt=dt, accel=accel)

    def trimmed(self, t_end: float) -> GroundMotion:
        """Keep the samples with ``k * dt <= t_end`` (s); at least two must remain."""
        t_end = float(t_end)
        if not math.isfinite(t_end):
            raise _err(self.source, f"trim time {t_end!r} s is not finite")
        n = min(self.npts, int(math.floor(t_end / self.dt + 1e-9)) + 1) if t_end >= 0 else 0
        if n < 2:
            raise _err(self.source, f"trimming at {t_end} s leaves fewer than 2 samples")
        if n == self.npts:
            return self
        return self._derived(f"trimmed to {t_end:g} s", accel=self.accel[:n])

    def windowed(self, start_s: float, end_s: float) -> GroundMotion:
        """The samples with ``start_s <= k * dt <= end_s`` (s, 1e-9 of a step of slack),
        time origin moved to the first of them; at least two must remain. ``(0, t)`` is
        :meth:`trimmed` ``(t)``; a window covering the record returns ``self``."""
        start_s, end_s = float(start_s), float(end_s)
        if not (math.isfinite(start_s) and math.isfinite(end_s) and 0.0 <= start_s < end_s):
            raise _err(self.source, f"window [{start_s!r}, {end_s!r}] s must be finite with "
                                    "0 <= start < end")
        first = int(math.ceil(start_s / self.dt - 1e-9))
        last = min(self.npts - 1, int(math.floor(end_s / self.dt + 1e-9)))
        if last - first < 1:
            raise _err(self.source, f"record {self.name!r} lasts {self.duration:g} s: the "
                                    f"window {start_s:g}-{end_s:g} s holds fewer than 2 of "
                                    "its samples")
        if first == 0 and last == self.npts - 1:
            return self
        return self._derived(f"window {first * self.dt:g}-{last * self.dt:g} s",
                             accel=self.accel[first:last + 1])

    def arias_intensity(self) -> np.ndarray:
        """Cumulative Arias intensity ``pi / (2 g) * integral_0^t a^2 dt`` in m/s, by the
        trapezoidal rule, shape (npts,), from 0."""
        return (math.pi / (2.0 * G)) * integrate.cumulative_trapezoid(
            self.accel ** 2, dx=self.dt, initial=0.0)

    def arias_window(self, low_percent: float = 5.0, high_percent: float = 95.0
                     ) -> tuple[float, float]:
        """The strong-motion window ``(t_low, t_high)`` [s]: the first sample times at which
        the cumulative Arias intensity reaches ``low_percent`` and ``high_percent`` of its
        total (Trifunac and Brady's significant duration for 5-95)."""
        if not 0.0 <= low_percent < high_percent <= 100.0:
            raise _err(self.source, f"Arias window {low_percent!r}-{high_percent!r} % must "
                                    "have 0 <= low < high <= 100")
        ia = self.arias_intensity()
        if ia[-1] == 0.0:
            raise _err(self.source, f"record {self.name!r} is all zeros: it has no Arias window")
        frac = ia / ia[-1]
        k0 = int(np.searchsorted(frac, low_percent / 100.0 * (1.0 - 1e-12)))
        k1 = int(np.searchsorted(frac, high_percent / 100.0 * (1.0 - 1e-12)))
        return k0 * self.dt, min(k1, self.npts - 1) * self.dt

    def baseline_corrected(self, order: int = 1) -> GroundMotion:
        """Polynomial baseline correction of the velocity.

        The velocity ``v`` is obtained by trapezoidal integration from rest; a polynomial
        ``p(t)`` of degree ``order`` is fitted to ``v`` by least squares, and its time
        derivative ``p'(t)`` is subtracted from the acceleration.  The corrected velocity
        is then ``v - p(t) + p(0)``: it has no polynomial trend of degree 1 to ``order``
        left (only the constant ``p(0)``, which no acceleration correction can remove
        without an impulse at t = 0).  ``order = 0`` fits a constant, whose derivative is
        zero, and so leaves the acceleration unchanged; ``order = 1`` removes a constant
        acceleration offset (a linear velocity drift).

        Parameters
        ----------
        order : int, optional
            Degree of the velocity polynomial, 0 to 3.
        """
        if order not in (0, 1, 2, 3):
            raise _err(self.source, f"baseline correction order {order!r} must be 0, 1, 2 or 3")
        tau = self.time / self.duration  # dimensionless time in [0, 1], for conditioning
        coef = np.polynomial.polynomial.polyfit(tau, self.velocity(), order)
        trend = np.polynomial.polynomial.polyval(tau, np.polynomial.polynomial.polyder(coef))
        accel = self.accel - trend / self.duration  # d/dt = (1/duration) d/dtau
        return self._derived(f"baseline corrected (order {order})", accel=accel)

    def highpassed(self, corner_hz: float, order: int = 4) -> GroundMotion:
        """Zero-phase Butterworth high-pass filter (forward-backward, so the order doubles).

        Parameters
        ----------
        corner_hz : float
            Corner frequency in Hz, 0 < corner_hz < Nyquist (``0.5 / dt``).
        order : int, optional
            Butterworth order of one pass, >= 1.
        """
        nyquist = 0.5 / self.dt
        corner_hz = float(corner_hz)
        if not (math.isfinite(corner_hz) and 0.0 < corner_hz < nyquist):
            raise _err(self.source, f"high-pass corner {corner_hz!r} Hz must be in (0, {nyquist:g}) Hz")
        if not (isinstance(order, (int, np.integer)) and order >= 1):
            raise _err(self.source, f"filter order {order!r} must be an integer >= 1")
        sos = signal.butter(int(order), corner_hz, btype="highpass", fs=1.0 / self.dt, output="sos")
        try:
            accel = signal.sosfiltfilt(sos, self.accel)
        except ValueError as exc:  # record shorter than the filter's padding
            raise _err(self.source, f"cannot high-pass filter {self.name!r}: {exc}") from None
        return self._derived(f"high-passed {corner_hz:g} Hz order {order}", accel=accel)

    # --- integrals and table demand --------------------------------------------------
    def velocity(self) -> np.ndarray:
        """Ground velocity in m/s by trapezoidal integration from rest, shape (npts,)."""
        return integrate_from_rest(self.accel, self.dt)[0]

    def displacement(self) -> np.ndarray:
        """Ground displacement in m by trapezoidal integration of :meth:`velocity` from rest."""
        return integrate_from_rest(self.accel, self.dt)[1]

    def table_demand(self) -> dict[str, float]:
        """What a shake table must reproduce to play this record.

        Returns
        -------
        dict
            ``peak_accel_m_s2`` (m/s^2), ``peak_velocity_m_s`` (m/s),
            ``peak_displacement_m`` (m) and ``displacement_range_m`` (max - min, m).
        """
        vel, disp = integrate_from_rest(self.accel, self.dt)
        return {
            "peak_accel_m_s2": self.pga,
            "peak_velocity_m_s": float(np.max(np.abs(vel))),
            "peak_displacement_m": float(np.max(np.abs(disp))),
            "displacement_range_m": float(np.max(disp) - np.min(disp)),
        }


# --- where records are ---------------------------------------------------------------------
RECORDS_ENV = "SSTT_RECORDS"
"""Environment variable: folders (``os.pathsep``-separated) searched for a record given by
its bare file name, after ``motion.records_dir``."""
PEER_URL = "https://ngawest2.berkeley.edu"


def is_bare_name(value: str | Path) -> bool:
    """A file name with no folder in it (``X.AT2``, not ``./X.AT2``, ``~/X.AT2`` or ``a/X.AT2``)."""
    text = str(value)
    return bool(text) and Path(text).name == text and not text.startswith("~") \
        and text not in (".", "..") and "/" not in text and os.sep not in text


def find_record(name: str, here: tuple[str, Path], records_dir: str = "",
                environ=None) -> Path:
    """Where the record ``name`` (a bare file name) is: in ``here`` (``(label, folder)``:
    the configuration's folder or the current one), else in ``records_dir``
    (``motion.records_dir``), else in each folder of ``$SSTT_RECORDS`` (``environ``, default
    ``os.environ``); the first that holds it, as an absolute path. Found nowhere: a
    GroundMotionError naming every place looked in and where the records come from."""
    environ = os.environ if environ is None else environ
    places = [here]
    if records_dir:
        places.append(("motion.records_dir", Path(records_dir).expanduser()))
    env = environ.get(RECORDS_ENV, "")
    places += [(f"${RECORDS_ENV}", Path(p).expanduser()) for p in env.split(os.pathsep) if p]
    for _, folder in places:
        path = Path(folder) / name
        if path.is_file():
            return path.resolve()
    looked = "; ".join(f"{label} {Path(folder) / name}" for label, folder in places)
    unset = "" if env else f"; ${RECORDS_ENV} is not set"
    raise GroundMotionError(
        f"{name}: record not found (looked in: {looked}{unset}). PEER NGA-West2 records "
        f"come from {PEER_URL} (free account; docs/records.md): put the .AT2 files in a "
        f"folder and set {RECORDS_ENV}=FOLDER or motion.records_dir, or give the file's path")


# --- readers -----------------------------------------------------------------------------
def _read_lines(path: str | Path, max_samples: int = MAX_RECORD_SAMPLES) -> list[str]:
    """Return the lines of a text file (any line ending), or raise GroundMotionError; a
    file too large for ``max_samples`` samples is refused unread."""
    path = Path(path)
    if not path.is_file():
        raise _err(path, "file not found" if not path.exists() else "not a regular file")
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise _err(path, f"cannot read file: {exc.strerror or exc}") from None
    if size > max_samples * BYTES_PER_SAMPLE + 1_000_000:
        raise _err(path, f"{size / 1e6:.0f} MB is too large for a record of at most "
                         f"{max_samples:,} samples (the record-length guard: raise "
                         f"motion.max_samples)")
    try:
        # Latin-1 maps every byte, so a stray non-ASCII byte is reported by the parser
        # as a bad token on its line rather than as an opaque decode error.
        return path.read_text(encoding="latin-1").splitlines()
    except OSError as exc:
        raise _err(path, f"cannot read file: {exc.strerror or exc}") from None


def _to_float(token: str, path: Path, line: int) -> float:
    """Parse one token; non-numeric and non-finite values are errors naming the line.
    Python's digit separators (``1_000``) are not a number in a record file."""
    try:
        if "_" in token:
            raise ValueError(token)
        value = float(token)
    except ValueError:
        raise _err(path, f"non-numeric value {token!r}", line) from None
    if not math.isfinite(value):
        raise _err(path, f"non-finite value {token!r}", line)
    return value


def _sample_count(token: str, path: Path, line: int, max_samples: int) -> int:
    """NPTS: digits only (not ``1_000``, ``1e3`` or ``1.0``), at most ``max_samples``."""
    if not re.fullmatch(r"[0-9]+", token):
        raise _err(path, f"NPTS = {token!r} is not a whole number of samples written in "
                         "digits", line)
    npts = int(token)
    if npts > max_samples:
        raise _err(path, f"NPTS = {npts:,} is more than the record-length guard of "
                         f"{max_samples:,} samples (raise motion.max_samples to read it)", line)
    return npts


def read_at2(path: str | Path, max_samples: int = MAX_RECORD_SAMPLES) -> GroundMotion:
    """Read a PEER NGA AT2 acceleration file (values in g) into m/s^2.

    Line 1 is a title, line 2 event/date/station/component, line 3 must read
    ``ACCELERATION ... UNITS OF G`` and line 4 gives NPTS and DT in either the
    NGA-West2 style (``NPTS=  18000, DT=   .0050 SEC,``, with or without spaces,
    trailing comma or filter information) or the NGA-West1 style
    (``4096    0.0100    NPTS, DT``).  All tokens after line 4 are the samples.

    Parameters
    ----------
    path : str or pathlib.Path
        The AT2 file.
    max_samples : int, optional
        The record-length guard: a larger NPTS (or file) is refused before it is read.

    Returns
    -------
    GroundMotion
        Named after the file stem, with ``description`` from header line 2.
    """
    path = Path(path)
    lines = _read_lines(path, max_samples)
    if len(lines) < 4:
        raise _err(path, f"missing header line (an AT2 file has 4 header lines, this one has "
                         f"{len(lines)} lines)", len(lines) + 1)
    quantity = lines[2].upper()
    if "VELOCITY" in quantity or "DISPLACEMENT" in quantity:
        raise _err(path, f"header says {lines[2].strip()!r}: units that cannot be acceleration", 3)
    if "ACCELERATION" not in quantity or not re.search(r"UNITS\s+OF\s+G\b", quantity):
        raise _err(path, f"expected 'ACCELERATION ... IN UNITS OF G', found {lines[2].strip()!r}", 3)
    match = _AT2_NPTS_DT.search(lines[3]) or _AT2_OLD_NPTS_DT.search(lines[3])
    if match is None:
        raise _err(path, f"NPTS and DT not found in {lines[3].strip()!r}", 4)
    npts = _sample_count(match.group(1), path, 4, max_samples)
    try:
        if "_" in match.group(2):
            raise ValueError(match.group(2))
        dt = float(match.group(2))
    except ValueError:
        raise _err(path, f"DT value {match.group(2)!r} is not a number", 4) from None
    if not (math.isfinite(dt) and dt > 0.0):
        raise _err(path, f"DT = {dt!r} s must be finite and > 0", 4)

    values: list[float] = []
    last_line = 4
    for lineno, text in enumerate(lines[4:], start=5):
        tokens = text.split()
        if not tokens:
            continue
        if len(values) + len(tokens) > npts:
            raise _err(path, f"more values than NPTS = {npts} in the header (value "
                             f"{npts + 1} is on this line)", lineno)
        values.extend(_to_float(tok, path, lineno) for tok in tokens)
        last_line = lineno
    if len(values) < npts:
        raise _err(path, f"truncated file: the header says NPTS = {npts} but only "
                         f"{len(values)} values were read", last_line)
    description = ", ".join(part.strip() for part in lines[1].split(",") if part.strip())
    motion_g = np.asarray(values)
    if motion_g.size < 2:
        raise _err(path, f"NPTS = {npts}: a record needs at least 2 samples", 4)
    return GroundMotion(path.stem, dt, motion_g * G, str(path), description)


def _parse_columns(path: Path, sep: str | None, max_samples: int = MAX_RECORD_SAMPLES
                   ) -> tuple[list[str] | None, np.ndarray, list[int]]:
    """Parse a two-column numeric table; return (header names, rows (n, 2), line numbers).

    ``sep=None`` splits on whitespace; otherwise on ``sep``.  ``#`` starts a comment.
    Only with a separator may the first data row be a header of column names.  More than
    ``max_samples`` rows are refused.
    """
    header, header_line, rows, linenos = None, 0, [], []
    for lineno, raw in enumerate(_read_lines(path, max_samples), start=1):
        text = raw.split("#", 1)[0].strip()
        if not text:
            continue
        fields = text.split() if sep is None else [f.strip() for f in text.split(sep)]
        if len(fields) != 2:
            raise _err(path, f"expected 2 columns (time, acceleration), found {len(fields)}", lineno)
        if sep is not None and header is None and not rows:
            try:
                float(fields[0]), float(fields[1])
            except ValueError:
                header, header_line = fields, lineno
                continue
        if len(rows) >= max_samples:
            raise _err(path, f"more than {max_samples:,} samples, the record-length guard "
                             "(raise motion.max_samples to read it)", lineno)
        rows.append([_to_float(f, path, lineno) for f in fields])
        linenos.append(lineno)
    return header, header_line, np.array(rows, dtype=np.float64).reshape(-1, 2), linenos


def _motion_from_columns(path: Path, rows: np.ndarray, linenos: list[int],
                         units: str, kind: str) -> GroundMotion:
    """Check the time column (strictly increasing, uniform) and build the motion."""
    factor = _unit_factor(units, path)
    if rows.shape[0] < 2:
        raise _err(path, f"found {rows.shape[0]} data rows; a record needs at least 2")
    t, steps = rows[:, 0], np.diff(rows[:, 0])
    if np.any(steps <= 0.0):
        k = int(np.flatnonzero(steps <= 0.0)[0])
        raise _err(path, f"time {t[k + 1]!r} s is not greater than the previous {t[k]!r} s "
                         f"(time must be strictly increasing)", linenos[k + 1])
    dt = (t[-1] - t[0]) / (t.size - 1)
    off = np.abs(steps - dt) > 1e-6 * dt
    if np.any(off):
        k = int(np.flatnonzero(off)[0])
        raise _err(path, f"non-uniform time step {steps[k]!r} s (mean step {dt!r} s)", linenos[k + 1])
    description = f"{kind} file, acceleration in {units}"
    if t[0] != 0.0:
        description += f", time origin moved from {t[0]:g} s to 0"
    return GroundMotion(path.stem, float(dt), rows[:, 1] * factor, str(path), description)


def read_two_column(path: str | Path, units: str = "g",
                    max_samples: int = MAX_RECORD_SAMPLES) -> GroundMotion:
    """Read whitespace-separated time (s) and acceleration columns; ``#`` starts a comment.

    Parameters
    ----------
    path : str or pathlib.Path
        The text file.
    units : str, optional
        Acceleration units: ``"g"``, ``"m/s2"``, ``"cm/s2"`` or ``"mm/s2"``.
    max_samples : int, optional
        The record-length guard: more rows (or a larger file) are refused.

    Returns
    -------
    GroundMotion
        Acceleration in m/s^2.  Time must be strictly increasing and uniform to a
        relative tolerance of 1e-6 of dt; the first sample becomes t = 0.
    """
    path = Path(path)
    _unit_factor(units, path)  # reject bad units before reading the file
    _, _, rows, linenos = _parse_columns(path, None, max_samples)
    return _motion_from_columns(path, rows, linenos, units, "two-column")


_TIME_WORDS = {"t", "time"}
_TIME_UNITS = {"s", "sec", "secs", "second", "seconds"}
_ACCEL_WORDS = {"a", "ag", "acc", "accel", "acceleration", "accn"}
_NOT_ACCEL_WORDS = {"v", "vel", "velocity", "d", "disp", "displacement", "u", "jerk",
                    "force", "f", "strain", "stroke"}
CSV_HEADER_FORMS = ("time,accel_g", "t,acc [m/s2]", "time_s,acceleration (cm/s2)",
                    "time [s],acc mm/s2", "time,ground_accel (with units given)")
"""Examples of the CSV header rows :func:`read_csv` accepts: a time column (``t`` or
``time``, in s if it names units) and an acceleration column (a word ``a``, ``ag``, ``acc``,
``accel``, ``acceleration``; no velocity, displacement or force word) whose units are
written ``[U]``, ``(U)``, ``_U`` or `` U`` (U one of g, m/s2, cm/s2, mm/s2, gal), unless the
caller gives them."""


def _split_name(name: str) -> tuple[list[str], str | None]:
    """The lower-case words of a column name and the units it names (or None): units are
    in brackets (``acc [m/s2]``, ``acc (g)``) or the last word after ``_`` or a space
    (``accel_g``, ``acc m/s2``) when that word is not itself a quantity or time word."""
    text = name.strip()
    bracket = re.fullmatch(r"(.*?)\s*[\[(]\s*([^\])]*?)\s*[\])]\s*", text)
    if bracket:
        return [w for w in re.split(r"[\s_]+", bracket.group(1).lower()) if w], bracket.group(2)
    words = [w for w in re.split(r"[\s_]+", text) if w]
    known = _TIME_WORDS | _ACCEL_WORDS | _NOT_ACCEL_WORDS | {"ground", "acc.", "accel."}
    if len(words) >= 2 and words[-1].lower() not in known:
        return [w.lower() for w in words[:-1]], words[-1]
    return [w.lower() for w in words], None


def _csv_units(path: Path, header: list[str] | None, line: int, units: str | None) -> str:
    """The acceleration units of a CSV file: ``units`` when given, else those its header
    names; the header's columns must be time and acceleration. Nothing is assumed."""
    forms = "; ".join(CSV_HEADER_FORMS[:4])
    if header is None:
        if units is None:
            raise _err(path, "no header row and no units: the units of the acceleration are "
                             f"not assumed; add a header ({forms}) or give the units "
                             "(--units, motion.units)")
        return units
    time_words, time_units = _split_name(header[0])
    if not _TIME_WORDS & set(time_words):
        raise _err(path, f"column 1 is named {header[0]!r}: expected the time (t or time, "
                         "in s)", line)
    if time_units is not None and time_units.strip().lower() not in _TIME_UNITS:
        raise _err(path, f"column 1 {header[0]!r}: the time must be in s, not "
                         f"{time_units!r}", line)
    words, named = _split_name(header[1])
    if named is not None:
        try:
            _unit_factor(named, path)
        except GroundMotionError:
            raise _err(path, f"column 2 {header[1]!r}: units {named!r} cannot be "
                             f"acceleration (use one of {', '.join(_ACCEL_UNITS)})",
                       line) from None
    other = sorted(_NOT_ACCEL_WORDS & set(words))
    if other or not _ACCEL_WORDS & set(words):
        said = f" (it says {other[0]!r})" if other else ""
        raise _err(path, f"column 2 is named {header[1]!r}: not an acceleration{said}; name "
                         "it a, acc, accel or acceleration with its units, e.g. "
                         f"{forms}", line)
    if units is not None:
        return units
    if named is None:
        raise _err(path, f"column 2 {header[1]!r} names no units and none were given: the "
                         f"units are not assumed; write them in the header ({forms}) or "
                         "give them (--units, motion.units)", line)
    return named


def read_csv(path: str | Path, units: str | None = None,
             max_samples: int = MAX_RECORD_SAMPLES) -> GroundMotion:
    """Read a comma-separated time (s), acceleration file with an optional header row.

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.  ``#`` starts a comment.
    units : str or None, optional
        Acceleration units (as in :func:`read_two_column`).  If None, the units named
        in the acceleration column's header (:data:`CSV_HEADER_FORMS`: ``accel_g``,
        ``acc [m/s2]``, ``acc (cm/s2)``, ``acc m/s2``); a file naming none is refused, never
        read as g.  A header is checked either way: its second column must be an
        acceleration (a velocity, displacement or force column is refused).
    max_samples : int, optional
        The record-length guard: more rows (or a larger file) are refused.

    Returns
    -------
    GroundMotion
        Acceleration in m/s^2.
    """
    path = Path(path)
    if units is not None:
        _unit_factor(units, path)
    header, header_line, rows, linenos = _parse_columns(path, ",", max_samples)
    units = _csv_units(path, header, header_line, units)
    return _motion_from_columns(path, rows, linenos, units, "CSV")


def load_motion(path: str | Path, units: str | None = None,
                max_samples: int = MAX_RECORD_SAMPLES) -> GroundMotion:
    """Read a ground-motion file, choosing the reader from its extension.

    ``.AT2`` (any case) goes to :func:`read_at2` (as do its velocity/displacement
    sisters ``.VT2``/``.DT2``, which it rejects with a clear message), ``.csv`` to
    :func:`read_csv`, anything else to :func:`read_two_column`.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    units : str or None, optional
        Acceleration units for column files: a two-column file is in g unless given, a
        CSV file's come from its header unless given (:func:`read_csv`); AT2 files are
        always in g.
    max_samples : int, optional
        The record-length guard (:data:`MAX_RECORD_SAMPLES`).
    """
    path = Path(path)
    if not path.exists():
        raise _err(path, "file not found")
    suffix = path.suffix.lower()
    if suffix in (".at2", ".vt2", ".dt2"):
        if units is not None and _unit_factor(units, path) != G:
            raise _err(path, f"AT2 files are in g; units={units!r} does not apply")
        return read_at2(path, max_samples)
    if suffix == ".csv":
        return read_csv(path, units, max_samples)
    return read_two_column(path, "g" if units is None else units, max_samples)
