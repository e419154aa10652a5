"""Newmark integration against closed-form SDOF solutions and its known numerical properties."""

import numpy as np
import pytest

from sstt_mj.structure.newmark import Newmark, stability_limit

LINEAR_ACCELERATION = (0.5, 1.0 / 6.0)
AVERAGE_ACCELERATION = (0.5, 0.25)


def numerical_frequency_ratio(omega_dt: float, beta: float) -> float:
    """``omega_numerical / omega`` of undamped Newmark with gamma = 1/2 (closed form): the
    amplification matrix has eigenvalues ``exp(+-i wbar dt)`` with
    ``cos(wbar dt) = 1 - omega_dt^2 / (2 (1 + beta omega_dt^2))``."""
    c = 1 - omega_dt**2 / (2 * (1 + beta * omega_dt**2))
    assert abs(c) <= 1, "omega_dt beyond the stability limit"
    return float(np.arccos(c) / omega_dt)

W = 2 * np.pi * 2.5  # the paper building's first mode [rad/s]


def sdof(w, zeta, dt, gb=LINEAR_ACCELERATION):
    return Newmark([[1.0]], [[2 * zeta * w]], [[w * w]], [[1.0]], dt, *gb)


def free_vibration(nm, u0, steps):
    nm.reset(u0=[u0])
    out = np.empty(steps + 1)
    out[0] = u0
    for k in range(steps):
        out[k + 1] = nm.step(np.zeros(1))[0]
    return out


def zero_crossing_period(t, u):
    """Mean period from linearly interpolated upward zero crossings."""
    idx = np.nonzero((u[:-1] < 0) & (u[1:] >= 0))[0]
    tc = t[idx] - u[idx] * (t[idx + 1] - t[idx]) / (u[idx + 1] - u[idx])
    return np.mean(np.diff(tc))


@pytest.mark.parametrize("omega_dt", [0.05, 0.5, 1.5, 3.0])
def test_period_elongation_of_linear_acceleration_method(omega_dt):
    """Measured period of undamped free vibration equals the closed-form numerical period
    T / ratio, ratio = arccos(1 - W^2 / (2 (1 + beta W^2))) / W. Zero-crossing timing by
    linear interpolation is exact to O(dt^2 / T^2) per crossing and averages over ~200
    periods, so 1e-4 relative separates the closed form from e.g. the average-acceleration
    elongation (2.3e-2 at omega_dt = 0.5)."""
    dt = omega_dt / W
    ratio = numerical_frequency_ratio(omega_dt, beta=1 / 6)
    steps = int(200 * 2 * np.pi / omega_dt)
    u = free_vibration(sdof(W, 0.0, dt), 1.0, steps)
    T_meas = zero_crossing_period(np.arange(steps + 1) * dt, u)
    assert T_meas == pytest.approx(2 * np.pi / (W * ratio), rel=1e-4 + omega_dt**2 * 1e-4)
    # linear acceleration method shortens neither amplitude: no numerical damping
    assert np.max(np.abs(u[-200:])) == pytest.approx(1.0, abs=5e-3)


def test_free_vibration_matches_exact_at_paper_step():
    """Damped free vibration at dt = 1 ms against u0 e^{-zeta w t}(cos wd t + ...); the
    phase error after 10 s is (w dt)^2/24 * w t ~ 2e-3 rad, so 3e-3 of the amplitude."""
    zeta, dt, T = 0.05, 1e-3, 10.0
    u = free_vibration(sdof(W, zeta, dt), 1.0, int(T / dt))
    t = np.arange(len(u)) * dt
    wd = W * np.sqrt(1 - zeta**2)
    exact = np.exp(-zeta * W * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t))
    assert np.max(np.abs(u - exact)) < 3e-3


def test_stability_limit_of_linear_acceleration_method():
    """omega dt <= 2 sqrt(3) = 3.464 (dt/T <= 0.551) is stable; just above it diverges."""
    assert stability_limit(*LINEAR_ACCELERATION) == pytest.approx(2 * np.sqrt(3), rel=1e-12)
    assert stability_limit(*AVERAGE_ACCELERATION) == np.inf
    lim = 2 * np.sqrt(3)
    stable = free_vibration(sdof(W, 0.0, 0.98 * lim / W), 1.0, 3000)
    unstable = free_vibration(sdof(W, 0.0, 1.02 * lim / W), 1.0, 3000)
    assert np.max(np.abs(stable)) < 1.5  # bounded (a stretched ellipse, not growth)
    assert np.max(np.abs(unstable)) > 1e6
    # the spectral radius of the amplification matrix tells the same
    rho = lambda f: np.max(np.abs(np.linalg.eigvals(sdof(W, 0, f * lim / W).A)))  # noqa: E731
    assert rho(0.98) <= 1 + 1e-9 and rho(1.02) > 1.01


def harmonic_exact(w, zeta, wf, t):
    """u'' + 2 zeta w u' + w^2 u = sin(wf t) from rest: steady state plus transient."""
    r = wf / w
    D = (1 - r**2) ** 2 + (2 * zeta * r) ** 2
    C = (1 - r**2) / (w**2 * D)
    Dc = -2 * zeta * r / (w**2 * D)
    wd = w * np.sqrt(1 - zeta**2)
    # u(0) = 0 and u'(0) = 0 fix the transient constants
    A = -Dc
    B = (zeta * w * A - C * wf) / wd
    return (np.exp(-zeta * w * t) * (A * np.cos(wd * t) + B * np.sin(wd * t))
            + C * np.sin(wf * t) + Dc * np.cos(wf * t))


def test_harmonic_response_converges_at_second_order():
    """Forced response against the closed form; halving dt divides the error by ~4."""
    zeta, wf, T = 0.05, 2 * np.pi * 3.1, 5.0
    errors = []
    for dt in (4e-3, 2e-3, 1e-3):
        t = np.arange(int(round(T / dt)) + 1) * dt
        u = sdof(W, zeta, dt).run(np.sin(wf * t)[:, None])[:, 0]
        errors.append(np.max(np.abs(u - harmonic_exact(W, zeta, wf, t))))
    peak = np.max(np.abs(harmonic_exact(W, zeta, wf, np.linspace(0, T, 5001))))
    assert errors[-1] < 1e-3 * peak
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(orders, 2.0, atol=0.15)


def test_step_and_run_agree():
    nm = sdof(W, 0.05, 1e-3)
    p = np.sin(np.arange(500) * 0.01)[:, None]
    whole = nm.run(p)
    nm.reset(inputs0=p[0])
    for k in range(1, 500):
        z = nm.step(p[k])
    np.testing.assert_array_equal(z, whole[-1])


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError):
        Newmark([[1.0]], [[0.0]], [[1.0]], [[1.0]], dt=0.0)
    with pytest.raises(ValueError):
        Newmark([[1.0]], [[0.0]], [[1.0]], [[1.0]], dt=1e-3, gamma=0.4)
