"""White-noise system identification of a fixed-base actuator (valve command to force).

The procedure of the paper's Section 3.3 (``docs/method.md``), for any plant:

1. :func:`white_noise_test` drives seeded Gaussian noise, band-passed by a Butterworth
   filter, into any ``step(command) -> force`` (a model, the MuJoCo rig with its table at
   rest, or a real actuator);
2. :func:`empirical_frf` estimates the frequency response ``H1 = Pxy / Pxx`` (Welch
   averaging, Hann window) and the coherence;
3. :func:`fit_rational` fits a rational transfer function by iterated
   Sanathanan-Koerner (SK) linear least squares;
4. :func:`identify` does the last two and compares the fit with a reference plant given
   as an argument (e.g. the model the rig was identified with before).

Timing of the samples
---------------------
The command sample ``u[k]`` is held over ``[t_k, t_k+1)``, so on average it acts half a
sample late; a force sampled at the end of that interval (as a simulated actuator
stepped once per sample returns it) is seen half a sample *early* against the continuous plant. ``lead_samples`` says
by how much the recorded force leads the continuous relation (0.5 for the virtual rig, 0 to
take a recording at face value, -0.5 if the DAQ reads the force at the instant it writes the
command); the FRF is multiplied by ``exp(-j w lead_samples / rate)`` before fitting. At 80 Hz
and 4 kHz half a sample is 3.6 deg, most of the 5 deg budget, so this matters.
"""

from __future__ import annotations

import csv
from pathlib import Path

import control as ct
import numpy as np
import scipy.signal


REPORT_FREQUENCIES_HZ = (1.0, 5.0, 10.0, 20.0, 40.0, 80.0)
MIN_SAMPLES = 4096


class IdentificationError(ValueError):
    """Data that cannot be identified from (malformed file, NaN, too short)."""


# ---- 1. the test ------------------------------------------------------------------------
def white_noise_test(actuator_or_rig_step, duration_s: float, rate_hz: float,
                     band_hz=(0.5, 100.0), rms_v: float = 1.0, seed: int = 0,
                     force_noise_n: float = 0.0):
    """Drive band-limited Gaussian white noise into the valve; record the force.

    Parameters
    ----------
    actuator_or_rig_step : object with ``step(command) -> force`` or such a callable
        The fixed-base plant, stepped once per sample; ``reset()`` is called if it has one.
    duration_s : float
        Length of the test [s].
    rate_hz : float
        Sample rate [Hz].
    band_hz : (float, float)
        Pass band of the 4th-order Butterworth band-pass applied to the noise [Hz].
    rms_v : float
        RMS of the valve command [V].
    seed : int
        Seed of the noise (``numpy.random.default_rng``).
    force_noise_n : float
        RMS of Gaussian load-cell noise added to the force [N] (0: none).

    Returns
    -------
    command, force : ndarray, shape (N,)
        Valve command [V] and measured force [N], ``N = round(duration_s * rate_hz)``.
    """
    step = getattr(actuator_or_rig_step, "step", actuator_or_rig_step)
    if hasattr(actuator_or_rig_step, "reset"):
        actuator_or_rig_step.reset()
    n = int(round(duration_s * rate_hz))
    lo, hi = band_hz
    if not 0 < lo < hi < rate_hz / 2:
        raise ValueError(f"band_hz must satisfy 0 < low < high < rate/2, got {band_hz}")
    rng = np.random.default_rng(seed)
    sos = scipy.signal.butter(4, [lo, hi], btype="bandpass", fs=rate_hz, output="sos")
    command = scipy.signal.sosfilt(sos, rng.standard_normal(n))
    command *= rms_v / np.sqrt(np.mean(command**2))
    force = np.empty(n)
    for k in range(n):
        force[k] = step(float(command[k]))
    if force_noise_n:
        force += force_noise_n * rng.standard_normal(n)
    return command, force


# ---- 2. the frequency response ----------------------------------------------------------
def empirical_frf(command, force, rate_hz: float, nperseg: int = 16384):
    """H1 estimate of the frequency response, output ``force`` over input ``command``.

    ``H1 = Pxy / Pxx`` with ``Pxy`` the cross spectral density (``scipy.signal.csd``) and
    ``Pxx`` the input's power spectral density (``scipy.signal.welch``), Hann window, 50 %
    overlap; unbiased by noise on the output. The one H1 estimate of sstt_mj: the actuator's
    identification (valve command to force) and the closed loop's FRF measured on the rig
    (reference to measured force, :mod:`sstt_mj.lab.frf`) both use it.

    Returns
    -------
    f : ndarray
        Frequencies [Hz], 0 to Nyquist.
    H : ndarray, complex
        Frequency response [N/V].
    coherence : ndarray
        Magnitude-squared coherence (0..1).
    """
    x, y = np.asarray(command, float), np.asarray(force, float)
    f, pxy = scipy.signal.csd(x, y, fs=rate_hz, nperseg=nperseg)
    _, pxx = scipy.signal.welch(x, fs=rate_hz, nperseg=nperseg)
    _, coh = scipy.signal.coherence(x, y, fs=rate_hz, nperseg=nperseg)
    with np.errstate(divide="ignore", invalid="ignore"):
        H = np.where(pxx > 0, pxy / pxx, np.nan)
    return f, H, coh


# ---- 3. the fit ---------------------------------------------------------------------------
def _vander(s, order):
    return s[:, None] ** np.arange(order + 1)          # columns s^0 .. s^order


def _lstsq(M, rhs):
    """Least squares on real stacked rows, columns scaled to unit norm (conditioning)."""
    scale = np.linalg.norm(M, axis=0)
    scale[scale == 0] = 1.0
    sol = np.linalg.lstsq(M / scale, rhs, rcond=None)[0]
    return sol / scale


def _stack(A):
    return np.vstack([A.real, A.imag])


def fit_rational(f, H, num_order: int, den_order: int, weights=None, iterations: int = 20,
                 w0: float | None = None) -> ct.TransferFunction:
    """Fit ``N(s)/D(s)`` to a frequency response by iterated Sanathanan-Koerner least squares.

    The Sanathanan-Koerner (SK) iteration minimises
    ``sum |w_i (N(s_i) - H_i D(s_i)) / D_prev(s_i)|^2``, linear in the coefficients, with
    ``D_prev`` the denominator of the previous iteration (1 at the first, which is Levy's
    method); at convergence this is the output-error fit ``sum |w_i (N/D - H_i)|^2``.
    Conditioning: the fit is made in the normalised variable ``s' = s / w0`` (``w0`` the
    geometric mean of the fitted band by default), with ``D`` monic in ``s'``, unit-norm
    columns, and real coefficients by stacking real and imaginary parts of the equations;
    the result is unscaled to ``s`` at the end. Stability: poles in the right half-plane are
    reflected (``p -> -conj(p)``) after the iterations and the numerator is refitted with
    the denominator fixed.

    Parameters
    ----------
    f : array_like
        Frequencies [Hz] (> 0).
    H : array_like, complex
        Frequency response at ``f``.
    num_order, den_order : int
        Polynomial orders of numerator and denominator.
    weights : array_like or None
        Weights ``w_i`` (e.g. ``1/|H|`` for a relative fit, times coherence); None: ones.
    iterations : int
        SK iterations (stops early when the denominator stops changing, 1e-12 relative).
    w0 : float or None
        Frequency scale [rad/s].

    Returns
    -------
    control.TransferFunction
        The fit in ``s`` [rad/s], coefficients highest power first.
    """
    f, H = np.asarray(f, float), np.asarray(H, complex)
    if f.shape != H.shape or f.ndim != 1 or len(f) < num_order + den_order + 1:
        raise ValueError("need matching 1-D f and H with more points than coefficients")
    if np.any(f <= 0) or not np.all(np.isfinite(H)):
        raise ValueError("frequencies must be > 0 and H finite")
    w = np.ones_like(f) if weights is None else np.asarray(weights, float)
    w0 = float(2 * np.pi * np.sqrt(f.min() * f.max()) if w0 is None else w0)
    s = 2j * np.pi * f / w0
    Vn, Vd = _vander(s, num_order), _vander(s, den_order)
    a = np.zeros(den_order + 1, complex)
    a[-1] = 1.0                                          # monic in s'
    d_prev = np.ones_like(s)
    for _ in range(iterations):
        g = (w / d_prev)[:, None]
        M = np.hstack([g * Vn, -(g * H[:, None]) * Vd[:, :-1]])
        rhs = (g[:, 0] * H) * Vd[:, -1]
        sol = _lstsq(_stack(M), np.concatenate([rhs.real, rhs.imag]))
        b, a_new = sol[: num_order + 1], np.append(sol[num_order + 1:], 1.0)
        change = np.linalg.norm(a_new - a) / np.linalg.norm(a_new)
        a, d_prev = a_new, Vd @ a_new
        if change < 1e-12:
            break
    a = a.real
    poles = np.roots(a[::-1])
    if np.any(poles.real > 0):
        poles = np.where(poles.real > 0, -poles.real + 1j * poles.imag, poles)
        a = np.real(np.poly(poles))[::-1]
        d = Vd @ a
        M = (w / d)[:, None] * Vn
        rhs = w * H
        b = _lstsq(_stack(M), np.concatenate([rhs.real, rhs.imag]))
    # unscale: s' = s / w0, so coefficient of s^k is c_k / w0^k; make D monic in s
    num = np.real(b) / w0 ** np.arange(num_order + 1)
    den = a / w0 ** np.arange(den_order + 1)
    num, den = num / den[-1], den / den[-1]
    return ct.tf(num[::-1].tolist(), den[::-1].tolist())


# ---- 4. the whole procedure -----------------------------------------------------------------
def compare(sys, ref, freqs=REPORT_FREQUENCIES_HZ) -> dict:
    """Gain [dB] and phase [deg] errors of ``sys`` against ``ref`` at ``freqs`` [Hz]."""
    out = {}
    for fr in freqs:
        r = complex(sys(2j * np.pi * fr)) / complex(ref(2j * np.pi * fr))
        out[fr] = {"gain_error_db": float(20 * np.log10(abs(r))),
                   "phase_error_deg": float(np.degrees(np.angle(r)))}
    return out


def identify(command, force, rate_hz: float, orders=(2, 6), band_hz=(0.5, 100.0),
             nperseg: int | None = None, lead_samples: float = 0.0, iterations: int = 20,
             min_coherence: float = 0.9, reference=None) -> dict:
    """Identify a rational plant from a valve command and a measured force.

    Parameters
    ----------
    command, force : array_like
        Valve command [V] and force [N] at ``rate_hz``.
    orders : (int, int)
        Numerator and denominator orders (the paper's Eqn 3.1 is 2/6).
    band_hz : (float, float)
        Band fitted [Hz] (the excited band).
    nperseg : int or None
        Welch segment length (default: 4 s of data, at most a quarter of the record).
    lead_samples : float
        Lead of the recorded force against the continuous plant (module docstring).
    min_coherence : float
        FRF points below this coherence are not fitted.
    reference : python-control LTI or None
        A plant to compare the fit and the FRF with (None: no comparison).

    Returns
    -------
    dict
        ``fit`` (TransferFunction), ``f``, ``H`` (timing-corrected), ``coherence``, ``band``
        mask, ``fit_vs_frf`` (max gain [dB] and phase [deg] error over the fitted band) and,
        with a ``reference``, ``errors_vs_reference`` and ``frf_vs_reference`` ({f [Hz]:
        gain_error_db, phase_error_deg} at :data:`REPORT_FREQUENCIES_HZ`).
    """
    x, y = _check_record(command, force, rate_hz)
    if nperseg is None:
        nperseg = int(min(4 * rate_hz, len(x) // 4))
    f, H, coh = empirical_frf(x, y, rate_hz, nperseg)
    H = H * np.exp(-2j * np.pi * f * lead_samples / rate_hz)
    band = (f >= band_hz[0]) & (f <= band_hz[1]) & (coh >= min_coherence)
    if np.count_nonzero(band) < sum(orders) + 2:
        raise IdentificationError(f"only {np.count_nonzero(band)} FRF points in the band "
                                  f"{band_hz} Hz with coherence >= {min_coherence}")
    weights = np.sqrt(coh[band]) / np.abs(H[band])       # relative error, coherence-weighted
    fit = fit_rational(f[band], H[band], orders[0], orders[1], weights, iterations)
    r = fit(2j * np.pi * f[band]) / H[band]
    out = {"fit": fit, "f": f, "H": H, "coherence": coh, "band": band,
           "rate_hz": float(rate_hz), "orders": tuple(orders), "lead_samples": lead_samples,
           "stable": bool(np.all(np.real(ct.poles(fit)) < 0)),
           "fit_vs_frf": {"max_gain_error_db": float(np.max(np.abs(20 * np.log10(np.abs(r))))),
                          "max_phase_error_deg": float(np.max(np.abs(np.degrees(np.angle(r)))))}}
    if reference is not None:
        out["errors_vs_reference"] = compare(fit, reference)
        out["frf_vs_reference"] = compare(_Interp(f, H), reference)
    return out


class _Interp:
    """An FRF sampled on a grid, evaluated at ``s = j w`` by linear interpolation."""

    def __init__(self, f, H):
        self.f, self.H = f, H

    def __call__(self, s):
        fr = np.imag(s) / (2 * np.pi)
        return np.interp(fr, self.f, self.H.real) + 1j * np.interp(fr, self.f, self.H.imag)


# ---- files ------------------------------------------------------------------------------------
def _check_record(command, force, rate_hz, where: str = "record"):
    x, y = np.asarray(command, float).ravel(), np.asarray(force, float).ravel()
    if not rate_hz > 0:
        raise IdentificationError(f"{where}: rate must be > 0 Hz, got {rate_hz}")
    if len(x) != len(y):
        raise IdentificationError(f"{where}: command has {len(x)} samples, force {len(y)}")
    for name, v in (("command", x), ("force", y)):
        bad = np.nonzero(~np.isfinite(v))[0]
        if len(bad):
            raise IdentificationError(f"{where}: {name} is not finite at sample {bad[0]} "
                                      f"({len(bad)} such samples)")
    if len(x) < MIN_SAMPLES:
        raise IdentificationError(f"{where}: {len(x)} samples is too short to identify from "
                                  f"(need >= {MIN_SAMPLES}, i.e. {MIN_SAMPLES / rate_hz:.2f} s)")
    if not np.any(x):
        raise IdentificationError(f"{where}: the command is all zero")
    return x, y


def save_record(path, command, force) -> Path:
    """Write ``command,force`` as CSV (header line) or NPZ (keys ``command``, ``force``)."""
    path = Path(path)
    if path.suffix == ".npz":
        np.savez(path, command=np.asarray(command, float), force=np.asarray(force, float))
    else:
        np.savetxt(path, np.column_stack([command, force]), delimiter=",",
                   header="command,force", comments="", fmt="%.17g")
    return path


def load_record(path, rate_hz: float):
    """Read a recorded test: CSV with columns ``command`` and ``force`` (any others are
    ignored) or NPZ with those keys. Raises :class:`IdentificationError` naming the problem."""
    path = Path(path)
    if not path.is_file():
        raise IdentificationError(f"{path}: no such file")
    if path.suffix == ".npz":
        with np.load(path) as data:
            missing = [k for k in ("command", "force") if k not in data.files]
            if missing:
                raise IdentificationError(f"{path}: missing arrays {missing} "
                                          f"(has {data.files})")
            x, y = data["command"], data["force"]
    else:
        with path.open(newline="") as fh:
            header = next(csv.reader(fh), [])
        cols = [h.strip().lower() for h in header]
        missing = [k for k in ("command", "force") if k not in cols]
        if missing:
            raise IdentificationError(f"{path}: line 1: missing columns {missing} "
                                      f"(header is {header})")
        try:
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2,
                              usecols=(cols.index("command"), cols.index("force")))
        except ValueError as exc:
            raise IdentificationError(f"{path}: {exc}") from None
        x, y = data[:, 0], data[:, 1]
    return _check_record(x, y, rate_hz, where=str(path))
