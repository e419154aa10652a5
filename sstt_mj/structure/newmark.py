"""Newmark time integration of linear MDOF systems, precomputed as one matrix product a step.

For ``M a + C v + K u = p(t)`` Newmark's method with parameters ``(gamma, beta)`` is::

    (M + gamma dt C + beta dt^2 K) a1 = p1 - C (v0 + (1-gamma) dt a0)
                                           - K (u0 + dt v0 + (1/2-beta) dt^2 a0)
    v1 = v0 + dt ((1-gamma) a0 + gamma a1)
    u1 = u0 + dt v0 + dt^2 ((1/2-beta) a0 + beta a1)

Everything is linear, so with the state ``z = [u, v, a]`` one step is
``z1 = A z0 + B p1``: ``A`` (3nd x 3nd) and ``B`` are built once and a step is a single
matrix-vector product. The paper uses the linear-acceleration method (gamma = 1/2,
beta = 1/6) at dt = 1 ms; it is second-order accurate and stable for
``omega dt <= 2 sqrt(3)`` (``dt / T <= 0.551``).
"""

from __future__ import annotations

import numpy as np


def stability_limit(gamma: float, beta: float) -> float:
    """Largest stable ``omega dt`` of undamped Newmark (``inf`` if unconditionally stable)."""
    if gamma < 0.5:
        return 0.0
    d = gamma / 2 - beta
    if d <= 0:
        return np.inf
    return 1.0 / np.sqrt(d)


def checked_arguments(loads, dt: float, gamma: float, beta: float,
                      beta_positive: bool = False) -> np.ndarray:
    """The load matrix as a 2-D float array, after checking the step and the parameters
    (``beta_positive``: an iterated, implicit step needs ``beta > 0``)."""
    loads = np.asarray(loads, dtype=float)
    if loads.ndim == 1:
        loads = loads[:, None]
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and > 0, got {dt!r}")
    if gamma < 0.5 or beta < 0 or (beta_positive and beta == 0):
        raise ValueError(f"need gamma >= 1/2 and beta {'>' if beta_positive else '>='} 0, "
                         f"got {gamma}, {beta}")
    return loads


class Newmark:
    """Step-by-step Newmark integrator for a linear system with a few scalar inputs.

    Parameters
    ----------
    M, C, K : ndarray, shape (nd, nd)
        Mass, damping and stiffness matrices.
    loads : ndarray, shape (nd, ni)
        Load vectors: the force at step ``k`` is ``loads @ inputs[k]``. Typically the
        base-acceleration influence ``-M 1`` and a unit force on one floor.
    dt : float
        Time step [s].
    gamma, beta : float
        Newmark parameters (default: linear acceleration, the paper's choice).
    """

    def __init__(self, M, C, K, loads, dt: float, gamma: float = 0.5, beta: float = 1 / 6):
        M, C, K = (np.asarray(X, dtype=float) for X in (M, C, K))
        loads = checked_arguments(loads, dt, gamma, beta)
        nd = M.shape[0]
        self.dt, self.gamma, self.beta, self.ndof = float(dt), float(gamma), float(beta), nd
        self.M, self.C, self.K, self.loads = M, C, K, loads
        Meff_inv = np.linalg.inv(M + gamma * dt * C + beta * dt**2 * K)
        I, Z = np.eye(nd), np.zeros((nd, nd))
        # a1 = Ga @ z0 + Gp @ p1
        Ga = -Meff_inv @ np.hstack([K, C + dt * K,
                                    (1 - gamma) * dt * C + (0.5 - beta) * dt**2 * K])
        Gp = Meff_inv @ loads
        Au = np.hstack([I, dt * I, (0.5 - beta) * dt**2 * I]) + beta * dt**2 * Ga
        Av = np.hstack([Z, I, (1 - gamma) * dt * I]) + gamma * dt * Ga
        self.A = np.vstack([Au, Av, Ga])
        self.B = np.vstack([beta * dt**2 * Gp, gamma * dt * Gp, Gp])
        self.state = np.zeros(3 * nd)

    def reset(self, u0=None, v0=None, inputs0=None) -> None:
        """Set the initial state; the initial acceleration satisfies the equation of motion."""
        nd = self.ndof
        u0 = np.zeros(nd) if u0 is None else np.asarray(u0, dtype=float)
        v0 = np.zeros(nd) if v0 is None else np.asarray(v0, dtype=float)
        p0 = np.zeros(nd) if inputs0 is None else self.loads @ np.asarray(inputs0, dtype=float)
        a0 = np.linalg.solve(self.M, p0 - self.C @ v0 - self.K @ u0)
        self.state = np.concatenate([u0, v0, a0])

    def step(self, inputs) -> np.ndarray:
        """Advance one step with the inputs at the end of the step; returns ``[u, v, a]``."""
        self.state = self.A @ self.state + self.B @ inputs
        return self.state

    def run(self, inputs: np.ndarray) -> np.ndarray:
        """Integrate a whole input history from rest; returns states, shape (N, 3 nd).

        ``inputs`` has shape (N, ni); row 0 sets the initial acceleration.
        """
        inputs = np.asarray(inputs, dtype=float)
        if inputs.ndim == 1:
            inputs = inputs[:, None]
        self.reset(inputs0=inputs[0])
        out = np.empty((len(inputs), 3 * self.ndof))
        out[0] = self.state
        A, B, z = self.A, self.B, self.state
        forcing = inputs @ B.T
        for k in range(1, len(inputs)):
            z = A @ z + forcing[k]
            out[k] = z
        self.state = z
        return out
