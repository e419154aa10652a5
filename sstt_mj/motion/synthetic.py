"""The embedded default record: a deterministic synthetic Clough-Penzien accelerogram.

It lets every run work without any file outside the installed package (the real
PEER records are not shipped with it).  The stochastic model is the classic
non-stationary filtered white noise:

1. Gaussian white noise ``w[k]`` from ``numpy.random.default_rng(SEED)``, one sample
   per time step ``DT`` over ``DURATION``.
2. Multiplied by a Jennings-type envelope ``e(t)``: quadratic rise ``(t / T_RISE)^2``
   up to ``T_RISE``, plateau of 1 up to ``T_PLATEAU_END``, then
   ``exp(-DECAY_RATE (t - T_PLATEAU_END))``.
3. Shaped in the frequency domain (``rfft``, multiply, ``irfft``, zero-padded to twice
   the length so that the product is a linear, not circular, convolution) by the
   Clough-Penzien filter ``H(w) = H_KT(w) * H_CP(w)`` with ``s = i w``:

   - Kanai-Tajimi soil filter ``H_KT(s) = (2 zeta_g omega_g s + omega_g^2) /
     (s^2 + 2 zeta_g omega_g s + omega_g^2)``: bedrock white noise seen through a
     single soil layer of natural frequency ``OMEGA_G`` (15.6 rad/s, about 2.5 Hz,
     firm soil) and damping ``ZETA_G``;
   - Clough-Penzien high-pass ``H_CP(s) = -s^2 / (s^2 + 2 zeta_f omega_f s +
     omega_f^2)`` with ``OMEGA_F``, ``ZETA_F``.  Kanai-Tajimi alone passes w = 0, so
     the velocity and displacement would drift; the double zero of ``H_CP`` at
     w = 0 removes that.

   The envelope is applied to the noise *before* the filter on purpose.  For a
   record of finite length the final velocity is the spectrum at w = 0 and the
   final displacement is (minus) its first derivative there, and ``H(0) = H'(0) = 0``
   makes both vanish (up to the small filter tail cut off at ``DURATION``), so the
   displacement stays bounded and returns to rest.  The other order (envelope times a filtered stationary process) freezes whatever
   low-frequency velocity the process has when the envelope decays: with this seed
   it ends at -0.11 m/s and -4.3 m even after the baseline correction.
4. Baseline corrected (order ``BASELINE_ORDER``, :meth:`GroundMotion.baseline_corrected`)
   and scaled to ``PGA_G``.

The seed is the date of the 1999 Chi-Chi earthquake, the record of the paper case.
"""

from __future__ import annotations

import functools

import numpy as np

from sstt_mj.motion.records import GroundMotion

__all__ = ["DEFAULT_MOTION_NAME", "default_motion"]

SEED = 19990920
"""Seed of ``numpy.random.default_rng`` (the Chi-Chi date, 1999-09-20)."""
DT = 0.005
"""Time step in s (the sampling of the NGA-West2 Chi-Chi records)."""
DURATION = 30.0
"""Duration in s (time of the last sample)."""
OMEGA_G = 15.6
"""Kanai-Tajimi soil frequency in rad/s (firm soil, about 2.48 Hz)."""
ZETA_G = 0.6
"""Kanai-Tajimi soil damping ratio (dimensionless)."""
OMEGA_F = 1.5
"""Clough-Penzien high-pass frequency in rad/s (about 0.24 Hz)."""
ZETA_F = 0.6
"""Clough-Penzien high-pass damping ratio (dimensionless)."""
T_RISE = 2.0
"""End of the quadratic rise of the envelope in s."""
T_PLATEAU_END = 12.0
"""End of the strong-motion plateau of the envelope in s."""
DECAY_RATE = 0.3
"""Exponential decay rate of the envelope after the plateau in 1/s."""
BASELINE_ORDER = 1
"""Order of the polynomial baseline correction (see GroundMotion.baseline_corrected)."""
PGA_G = 0.5
"""Target peak ground acceleration in g (the paper's Chi-Chi scaling)."""

DEFAULT_MOTION_NAME = "synthetic_cp_19990920"
"""Name of the embedded default record."""
_SOURCE = f"embedded:clough-penzien seed={SEED}"


def _envelope(t: np.ndarray) -> np.ndarray:
    """Jennings-type amplitude envelope (dimensionless) at times ``t`` in s."""
    rise = (t / T_RISE) ** 2
    decay = np.exp(-DECAY_RATE * np.maximum(t - T_PLATEAU_END, 0.0))
    return np.where(t < T_RISE, rise, decay)


def _clough_penzien(omega: np.ndarray) -> np.ndarray:
    """Complex Clough-Penzien filter H_KT * H_CP (dimensionless) at ``omega`` in rad/s."""
    s = 1j * omega
    kanai_tajimi = (2 * ZETA_G * OMEGA_G * s + OMEGA_G**2) / (s**2 + 2 * ZETA_G * OMEGA_G * s + OMEGA_G**2)
    high_pass = -(s**2) / (s**2 + 2 * ZETA_F * OMEGA_F * s + OMEGA_F**2)
    return kanai_tajimi * high_pass


@functools.lru_cache(maxsize=1)
def default_motion() -> GroundMotion:
    """Return the embedded synthetic accelerogram (cached; the result is immutable).

    Returns
    -------
    GroundMotion
        ``DEFAULT_MOTION_NAME``, dt = ``DT`` s, ``DURATION`` s long, PGA ``PGA_G`` g,
        acceleration in m/s^2.
    """
    npts = int(round(DURATION / DT)) + 1
    t = np.arange(npts) * DT
    modulated = np.random.default_rng(SEED).standard_normal(npts) * _envelope(t)
    n_fft = 2 * npts  # 30 s of zeros: far longer than the filter memory, 1/(ZETA_F OMEGA_F) ~ 1 s
    omega = 2 * np.pi * np.fft.rfftfreq(n_fft, d=DT)
    shaped = np.fft.irfft(np.fft.rfft(modulated, n=n_fft) * _clough_penzien(omega), n=n_fft)
    raw = GroundMotion(
        DEFAULT_MOTION_NAME, DT, shaped[:npts], _SOURCE,
        "synthetic Clough-Penzien filtered, Jennings-modulated white noise",
    )
    motion, _ = raw.baseline_corrected(BASELINE_ORDER).scaled_to_pga(PGA_G)
    return motion
