"""Delay and lag compensation of the interface force (the reference sent to the CMS loop).

The coupling loop calls ``step(base_shear, achieved_force) -> reference`` once per structural
step ``dt`` with ``R_{i+1}(t_n)`` and ``f_m(t_n)``; the reference is held over the next step
while the 4 kHz force loop tracks it. The path from that reference to the force the
structure sees at ``t_{n+1}`` is the closed loop ``T(s)`` behind a zero-order hold at ``dt``:
its discrete model ``G(z) = ZOH(T)`` lags by the closed loop's delay plus half a step
(26.0 + 0.5 ms at 2.5 Hz for the corrected Eqn 3.2) and loses 1.3 dB there. Every
compensator below tries to make ``f_m(t_n) = R_{i+1}(t_n)``:

* :class:`PolynomialExtrapolation` (Horiuchi et al. 1999): predicts the base shear ``delay``
  ahead with a polynomial through its last samples (and optionally corrects a gain);
* :class:`ModelFeedforward`: the exact inverse of the minimum-phase part of ``T`` times a
  Butterworth roll-off, run on a base shear predicted over the delay that remains;
* :class:`AdaptiveCompensator` (adaptive time series, Chae, Kazemibidokhti & Ricles 2013):
  ``reference = a0 R + a1 R' + a2 R''``, coefficients by recursive least squares on-line;
* :func:`build_compensator` makes one of them from its kind and physical arguments.

All run in float64 with their buffers allocated once.
"""

from __future__ import annotations

import control as ct
import numpy as np
import scipy.signal

from .realization import StateSpaceFilter, balanced_ss


def lagrange_extrapolation_weights(order: int, ahead: float) -> np.ndarray:
    """Weights ``w`` with ``p(ahead) = sum_j w[j] y[-j]`` for the polynomial ``p`` of degree
    ``order`` through ``y[0], y[-1], ..., y[-order]`` (unit spacing; ``ahead`` in samples)."""
    nodes = -np.arange(order + 1, dtype=float)
    w = np.ones(order + 1)
    for j in range(order + 1):
        for m in range(order + 1):
            if m != j:
                w[j] *= (ahead - nodes[m]) / (nodes[j] - nodes[m])
    return w


def path_model(closed_loop, dt: float) -> ct.StateSpace:
    """Discrete model at ``dt`` of reference (held over a step) to achieved force:
    the ZOH equivalent of the continuous closed loop (balanced)."""
    return ct.c2d(balanced_ss(closed_loop), dt, method="zoh")


def path_delay_s(closed_loop, dt: float, f_hz: float) -> float:
    """Phase delay [s] of :func:`path_model` at ``f_hz``: the closed loop's own delay plus
    half a step for the hold. (With an ideal interface, ``closed_loop = 1``, the path is a
    whole step.)"""
    G = path_model(closed_loop, dt)
    w = 2 * np.pi * f_hz
    phase = np.angle(G(np.exp(1j * w * dt)))
    if G.nstates == 0:           # static closed loop: the force follows at the step's end
        return dt
    return float(-phase / w)


class PolynomialExtrapolation:
    """Polynomial extrapolation of the base shear (Horiuchi et al. 1999).

    ``reference = gain * p(t_n + delay_s)`` with ``p`` the polynomial of degree ``order``
    through the last ``order + 1`` base-shear samples (spacing ``dt``); the Lagrange weights
    are precomputed. Exact for a polynomial of that degree; for a sine of frequency ``f`` the
    error grows like ``(2 pi f (delay + order dt))^(order+1)``, and the weights grow fast
    with ``delay / dt`` (noise is amplified by ``sum |w|``).

    Parameters
    ----------
    delay_s : float
        How far ahead to predict [s].
    dt : float
        Structural step [s].
    order : int
        Polynomial degree (0 holds the last sample).
    gain : float
        Amplitude correction applied to the prediction (1: none).
    """

    def __init__(self, delay_s: float, dt: float, order: int = 2, gain: float = 1.0):
        if order < 0 or dt <= 0 or delay_s < 0:
            raise ValueError("need order >= 0, dt > 0, delay_s >= 0")
        self.delay_s, self.dt, self.order, self.gain = float(delay_s), float(dt), order, gain
        self.weights = gain * lagrange_extrapolation_weights(order, delay_s / dt)
        self.buf = np.zeros(order + 1)
        self._n = 0

    def reset(self) -> None:
        self.buf[:] = 0.0
        self._n = 0

    def step(self, base_shear: float, achieved_force: float = 0.0) -> float:
        buf = self.buf
        buf[1:] = buf[:-1]
        buf[0] = base_shear
        if self._n < self.order:          # start-up: no history yet, hold the sample
            self._n += 1
            return float(self.gain * base_shear)
        return float(self.weights @ buf)


def minimum_phase_inverse(closed_loop, rolloff_hz: float):
    """``L(s) / T_mp(s)``: the inverse of the minimum-phase part of ``T`` times a Butterworth
    low-pass ``L`` of order equal to the relative degree of ``T`` at ``rolloff_hz``.

    Zeros of ``T`` in the right half-plane (non-minimum-phase) are reflected into the left
    (``z -> -conj(z)``): the inverse then leaves ``T``'s all-pass factor, a pure phase lag,
    to the predictor. Returns ``(F, reflected)`` with ``F`` a biproper zpk transfer function
    of unit DC gain times ``1/T(0)`` and ``reflected`` the number of reflected zeros.
    """
    T = ct.tf(closed_loop)
    z, p = ct.zeros(T), ct.poles(T)
    reflected = int(np.count_nonzero(z.real > 0))
    zmp = np.where(z.real > 0, -z.real + 1j * z.imag, z)
    r = len(p) - len(zmp)
    _, lp, _ = scipy.signal.butter(r, 2 * np.pi * rolloff_hz, analog=True, output="zpk") \
        if r > 0 else (None, np.array([]), None)
    zeros, poles = p, np.concatenate([zmp, lp])
    F0 = np.real(np.prod(-zeros) / np.prod(-poles))
    k = (1.0 / np.real(T(0j))) / F0
    num = np.real(k * np.poly(zeros))
    den = np.real(np.poly(poles))
    return ct.tf(num.tolist(), den.tolist()), reflected


class ModelFeedforward:
    """Approximate inverse of the reference-to-force path, run on a predicted base shear.

    How the inverse is made: ``F(s) = L(s) / T_mp(s)``, the exact inverse of the
    minimum-phase part of the closed loop ``T`` (all of it for Eqn 3.1/3.2, whose zeros are
    all in the left half-plane; right-half-plane zeros would be reflected, see
    :func:`minimum_phase_inverse`) times a Butterworth roll-off ``L`` of order equal to the
    relative degree of ``T`` (5 here) at ``rolloff_hz``, which makes it proper. ``F`` is
    discretised at the structural rate by Tustin. ``F G`` (``G`` the path model, ZOH of
    ``T``) is then unit gain and a near-pure delay in the band: the roll-off's group delay
    plus half a step. That remaining delay ``predict_s`` (its phase delay at ``f_ref_hz``) is
    taken out by :class:`PolynomialExtrapolation` of the base shear ahead of ``F``.

    Parameters
    ----------
    closed_loop : python-control LTI
        Continuous reference-to-measured-force loop ``T(s)``.
    dt : float
        Structural step [s].
    rolloff_hz : float
        Corner of the roll-off [Hz] (higher: less delay to predict, more high-frequency gain).
    f_ref_hz : float
        Frequency at which the remaining delay is measured (the building's first mode) [Hz].
    order : int
        Order of the base-shear predictor.
    predict_s : float or None
        Override the prediction horizon [s].
    """

    def __init__(self, closed_loop, dt: float, rolloff_hz: float, f_ref_hz: float,
                 order: int = 2, predict_s: float | None = None):
        if not 0 < rolloff_hz < 0.5 / dt:
            raise ValueError(f"rolloff_hz must be in (0, {0.5 / dt:g}) Hz, got {rolloff_hz}")
        self.inverse, self.reflected_zeros = minimum_phase_inverse(closed_loop, rolloff_hz)
        Fd = ct.c2d(balanced_ss(self.inverse), dt, method="tustin")
        if np.any(np.abs(ct.poles(Fd)) >= 1):
            raise ValueError("the discretised inverse is unstable")
        G = path_model(closed_loop, dt)
        w = 2 * np.pi * f_ref_hz
        fg = complex(Fd(np.exp(1j * w * dt))) * complex(G(np.exp(1j * w * dt)))
        self.residual_delay_s = float(-np.angle(fg) / w)
        self.predict_s = self.residual_delay_s if predict_s is None else float(predict_s)
        self.predictor = PolynomialExtrapolation(max(self.predict_s, 0.0), dt, order)
        self.filter = StateSpaceFilter(Fd.A, Fd.B, Fd.C, Fd.D, 1.0 / dt)

    def reset(self) -> None:
        self.predictor.reset()
        self.filter.reset()

    def step(self, base_shear: float, achieved_force: float = 0.0) -> float:
        return self.filter.step(self.predictor.step(base_shear))


class AdaptiveCompensator:
    """Adaptive time series compensator (Chae, Kazemibidokhti & Ricles 2013).

    ``reference = a0 R + a1 R' + a2 R''`` with ``R'``, ``R''`` backward differences of the
    base shear at ``dt``. The coefficients are a least-squares inverse model of the path:
    each step, recursive least squares (RLS) with forgetting factor ``forgetting`` fits
    ``r_{n-1} = a . [f, f', f'']_{n-1}`` (``r`` the reference sent, ``f`` the achieved force,
    the same difference operators), so that sending ``a . [R, R', R'']_n`` makes
    ``f_n = R_n``. Initialised from the path's delay ``tau`` and gain ``g`` at the building's
    first frequency: ``a = (1, tau, tau^2 / 2) / g`` (the Taylor series of ``exp(s tau)/g``).

    Robustness (an RLS that adapts while the structure is nearly at rest drifts and can
    destabilise the test): the regression is normalised by the peak force seen so far, so
    the covariance is dimensionless; its trace is capped at ``trace_cap`` (no forgetting
    beyond, no wind-up); the coefficients are clipped to ``a0 in [0.67, 1.5] / g``,
    ``a1 in [0.5, 1.5] tau``, ``|a2| <= tau^2``.

    Parameters
    ----------
    delay_s : float
        Initial delay estimate ``tau`` [s] (path delay incl. the hold).
    dt : float
        Structural step [s].
    gain : float
        Initial path gain estimate ``g`` at the first frequency.
    forgetting : float
        RLS forgetting factor (0.999 remembers ~1 s at 1 kHz).
    adapt : bool
        False freezes the initial coefficients (a fixed compensator).
    p0, trace_cap : float
        Initial covariance (identity times ``p0``) and cap of its trace (dimensionless).
    """

    def __init__(self, delay_s: float, dt: float, gain: float = 1.0, forgetting: float = 0.999,
                 adapt: bool = True, p0: float = 1e-2, trace_cap: float = 1e-1):
        if delay_s <= 0 or dt <= 0 or gain <= 0 or not 0 < forgetting <= 1:
            raise ValueError("need delay_s > 0, dt > 0, gain > 0, 0 < forgetting <= 1")
        self.tau, self.dt, self.g = float(delay_s), float(dt), float(gain)
        self.forgetting, self.adapt = float(forgetting), adapt
        self.p0, self.trace_cap = float(p0), float(trace_cap)
        # scaled regressor [f, tau f', tau^2 f''] -> coefficients theta = (a0, a1/tau, a2/tau^2)
        self.theta0 = np.array([1.0, 1.0, 0.5]) / self.g
        self.lo = np.array([0.67, 0.5, -1.0]) / self.g
        self.hi = np.array([1.5, 1.5, 1.0]) / self.g
        self.theta, self.P = np.zeros(3), np.zeros((3, 3))
        self.R, self.f = np.zeros(3), np.zeros(4)
        self.phi, self.Pphi, self._k = np.zeros(3), np.zeros(3), np.zeros(3)
        self._outer = np.zeros((3, 3))
        self.reset()

    @property
    def coefficients(self) -> np.ndarray:
        """``(a0, a1 [s], a2 [s^2])`` now."""
        return self.theta * np.array([1.0, self.tau, self.tau**2])

    def reset(self) -> None:
        self.theta[:] = self.theta0
        self.P[:] = np.eye(3) * self.p0
        self.R[:] = 0.0
        self.f[:] = 0.0
        self.r_prev, self.peak, self._n = 0.0, 0.0, 0

    def _regressor(self, x, k: int, out, scale: float = 1.0) -> None:
        c1, c2 = self.tau / self.dt, (self.tau / self.dt) ** 2
        out[0] = x[k] * scale
        out[1] = c1 * (x[k] - x[k + 1]) * scale
        out[2] = c2 * (x[k] - 2 * x[k + 1] + x[k + 2]) * scale

    def step(self, base_shear: float, achieved_force: float) -> float:
        R, f = self.R, self.f
        R[1:] = R[:-1]
        R[0] = base_shear
        f[1:] = f[:-1]
        f[0] = achieved_force
        self._n += 1
        self.peak = max(self.peak, abs(achieved_force))
        if self.adapt and self._n > 4 and self.peak > 0:
            phi, Pphi, K = self.phi, self.Pphi, self._k
            inv = 1.0 / self.peak
            self._regressor(f, 1, phi, inv)            # [f, f', f'']_{n-1} / peak
            np.dot(self.P, phi, out=Pphi)
            denom = 1.0 + float(phi @ Pphi)
            err = self.r_prev * inv - float(phi @ self.theta)
            np.multiply(Pphi, 1.0 / denom, out=K)
            self.theta += K * err
            np.clip(self.theta, self.lo, self.hi, out=self.theta)
            np.outer(K, Pphi, out=self._outer)
            self.P -= self._outer
            if np.trace(self.P) < self.trace_cap:
                self.P /= self.forgetting
        if self._n < 3:
            r = self.theta[0] * base_shear
        else:
            self._regressor(R, 0, self.phi)
            r = float(self.theta @ self.phi)
        self.r_prev = r
        return r


KINDS = ("none", "polynomial", "feedforward", "adaptive")
"""The compensators :func:`build_compensator` makes ("none": no compensation)."""


def build_compensator(kind: str, dt: float, closed_loop, f_ref_hz: float, order: int = 2,
                      delay_s: float = 0.0, rolloff_hz: float = 100.0,
                      forgetting: float = 0.999):
    """A compensator of the interface force, or None for ``kind = "none"``.

    Parameters
    ----------
    kind : {"none", "polynomial", "feedforward", "adaptive"}
        :class:`PolynomialExtrapolation` (with a gain correction), :class:`ModelFeedforward`
        or :class:`AdaptiveCompensator`.
    dt : float
        Structural step [s].
    closed_loop : python-control LTI or float
        Reference-to-achieved-force loop ``T(s)``; a number is a static loop (``1.0`` for
        an ideal interface).
    f_ref_hz : float
        Frequency at which the path's delay and gain are measured (the building's first
        natural frequency) [Hz].
    order : int
        Order of the polynomial predictor (polynomial and feedforward).
    delay_s : float
        Delay to compensate [s]; 0 estimates the total lag: the path delay (the closed
        loop's phase delay at ``f_ref_hz`` plus half a step for the held reference, or one
        whole step for the ideal interface).
    rolloff_hz : float
        Corner of the feedforward's roll-off [Hz].
    forgetting : float
        Forgetting factor of the adaptive compensator's recursive least squares.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown compensator kind {kind!r} (known: {', '.join(KINDS)})")
    if kind == "none":
        return None
    T = (ct.tf([float(closed_loop)], [1.0]) if isinstance(closed_loop, (int, float))
         else ct.tf(closed_loop))
    delay = delay_s or path_delay_s(T, dt, f_ref_hz)
    G = path_model(T, dt)
    gain = abs(complex(G(np.exp(2j * np.pi * f_ref_hz * dt)))) if G.nstates else 1.0
    if kind == "polynomial":
        return PolynomialExtrapolation(delay, dt, order, gain=1.0 / gain)
    if kind == "feedforward":
        if ct.ss(T).nstates == 0:
            return PolynomialExtrapolation(delay, dt, order)
        return ModelFeedforward(T, dt, rolloff_hz, f_ref_hz, order,
                                predict_s=delay_s or None)
    return AdaptiveCompensator(delay, dt, gain, forgetting)


__all__ = ["PolynomialExtrapolation", "ModelFeedforward", "AdaptiveCompensator",
           "build_compensator", "KINDS", "lagrange_extrapolation_weights", "path_model",
           "path_delay_s", "minimum_phase_inverse"]
