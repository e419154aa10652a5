"""Yielding stories: the Bouc-Wen story and Newmark with Newton iterations on it.

The Bouc-Wen story
------------------
A story of initial stiffness ``k0`` [N/m], post-yield stiffness ratio ``alpha`` [-], yield
drift ``x_y`` [m] and exponent ``n`` (>= 1; large ``n`` gives a sharp, bilinear-like
knee) has the restoring force (its dashpot ``c x'`` comes on top, unchanged)::

    R = alpha k0 x + (1 - alpha) k0 x_y z

with the dimensionless hysteretic variable ``z`` (``|z| <= 1``) of Wen's law, normalised
with ``A = 1`` and ``beta + gamma = 1``::

    dz/dx = (1 / x_y) (1 - |z|^n (gamma + beta sign(x' z)))

so ``z -> sign(x')`` on a long monotonic excursion, ``R -> alpha k0 x + (1 - alpha) F_y``
with ``F_y = k0 x_y`` the yield force, and the initial tangent is ``k0``. Only ``beta`` is
given (``0 <= beta <= 1``, ``gamma = 1 - beta``): ``beta = 1/2`` (the default) unloads with
the initial stiffness. In OpenSees' ``BoucWen`` material (its ``z`` a displacement):
``ko = k0``, ``alpha``, ``n``, ``A0 = 1``, ``deltaA = deltaNu = deltaEta = 0``,
``gamma_OS = gamma / x_y^n``, ``beta_OS = beta / x_y^n``.

Strength and stiffness degradation (Baber-Noori)
------------------------------------------------
Optional, off by default (``delta_nu = delta_eta = 0``; then every update is bit for bit the
plain law's)::

    dz/dx = (1 / (x_y eta)) (1 - nu |z|^n (gamma + beta sign(x' z)))
    nu = 1 + delta_nu e,   eta = 1 + delta_eta e,   e = E_h / (k0 x_y^2)

with ``E_h = (1 - alpha) k0 x_y * integral z dx`` the story's hysteretic energy [J] (the
area of its hysteretic force against the drift): ``nu`` shrinks the loop's envelope to
``|z| <= nu^(-1/n)`` (strength), ``eta`` lowers the slope of ``z`` (stiffness). In
OpenSees' ``BoucWen``: ``deltaNu = delta_nu / (k0 x_y^2)``, ``deltaEta = delta_eta /
(k0 x_y^2)`` [1/J] (its ``e`` is ``E_h`` in J). Over a drift increment ``nu`` and ``eta``
are held at the energy of its start (backward Euler; OpenSees takes the end's, a
difference of first order, as the update's own error) or of its predicted middle
(trapezoidal rule), and the energy is advanced by the trapezoid of ``z``; so ``E_h`` is
exactly the trapezoid of the hysteretic force over the drift samples that the summary
reports.

Integration of z
----------------
The law is rate-independent: ``z`` depends on the drift path only. Over one structural step
(the MuJoCo rig: one physics sample) the drift goes from ``x0`` to ``x1`` (``dx = x1 - x0``)
and ``z`` is updated by ``BoucWen.integration``. The default is backward Euler in ``x`` (as
OpenSees' ``BoucWen`` does; with degradation ``h`` is ``dx / (x_y eta)`` and ``psi``
carries ``nu`` below)::

    g(z1) = z1 - z0 - (dx / x_y) (1 - |z1|^n (gamma + beta sign(dx z1))) = 0

For ``|z0| <= 1`` and ``dx > 0``, ``g(z0) <= 0 <= g(1)``: the root lies in ``[z0, 1]``
(``[-1, z0]`` for ``dx < 0``), so a Newton iteration safeguarded by bisection in that
bracket always converges, ``|z1| <= 1`` is kept, and the update is unconditionally stable
(L-stable) for any step, any ``n``. It is first-order accurate in ``dx / x_y``: the error
against an accurate integration of the same drift path is measured in
tests/test_bouc_wen.py (at a drift increment of ``x_y / 1000`` a step, z is within 2e-4 of
the closed-form loading branch for n = 1). Differentiating ``g`` gives the consistent
tangent ``dz1/dx1 = (1 - |z1|^n psi) / (x_y g'(z1))`` and
``dR/dx = alpha k0 + (1 - alpha) k0 x_y dz1/dx1``.

``integration = "trapezoidal"``: the trapezoidal rule in ``x``,
``z1 = z0 + (h / 2) (f(z0) + f(z1))``, second order (on the cyclic history of the tests
the error is 0.02 to 0.07 (dx/x_y)^2, against ~0.12 dx/x_y for backward Euler). It is A-stable but
not L-stable, so the increment is cut into ``m`` sub-increments of at most
``eta z_env / (n nu)`` yield drifts (``z_env = nu^(-1/n)``, 1 without degradation): then
the update is monotone in ``z0`` and its root provably lies in ``[z0, z_env]`` (``[-z_env,
z0]`` unloading), solved by the same safeguarded Newton, so ``|z| <= 1`` holds for any
increment. On the paper building at 1 ms (drift increments up to 5.5 % of ``x_y``)
``m = 1`` for ``n`` up to 18, at 4 kHz up to 70. A sub-increment
whose bracket fails (possible only after degradation moved the envelope inside ``z0``)
takes backward Euler. The tangent is carried through the sub-increments by the chain rule.

The MuJoCo rig's stories
------------------------
:class:`SampledStories` holds the rig's yielding stories: at every physics sample it moves
``z`` along the straight drift increment since the last sample (the semi-implicit Euler
path: ``dx = h x'``) by the story's update and returns the hysteretic forces, which the rig
applies on the story joints (whose springs keep ``alpha k0``). No tangent is needed there:
MuJoCo's step is explicit in the forces, and the hysteretic spring's tangent never exceeds
``(1 - alpha) k0``, so the rig is stable wherever its linear building is.

Newmark with yielding stories
-----------------------------
:class:`HystereticNewmark` advances ``M a + C v + K_lin u + T^T h(z) = p``, where
``K_lin`` has ``alpha k0`` for a yielding story (``k0`` for an elastic one), ``h_j =
(1 - alpha) k0 x_y z_j`` and ``T`` maps floor displacements to drifts. Unknown: the floor
displacements ``u1`` at the end of the step (``a1 = (u1 - u_hat) / (beta dt^2)``,
``v1 = v_hat + gamma dt a1``), solved by Newton with the consistent tangent
``M / (beta dt^2) + gamma C / (beta dt) + K_lin + T^T diag(dh/dx) T`` from the elastic
predictor (``z`` held at its start-of-step value). Converged when both the relative residual
``|r|_inf <= tol |q|_inf`` (``q`` the step's effective load, ``S u1 + T^T h = q``) and the
relative last increment ``|du|_inf <= tol |u1|_inf`` are met (``tol = 1e-10``, at most 30
iterations); otherwise :class:`BoucWenConvergenceError` names the story, the step and the
time. The damping matrix stays the one of the initial stiffnesses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sstt_mj.structure.newmark import checked_arguments


class BoucWenConvergenceError(ValueError):
    """Newton's iterations on the yielding stories did not converge within a step.

    ``story`` (1-based story number of the building), ``step`` and ``time_s`` say where.
    """

    def __init__(self, message: str, story: int, step: int, time_s: float):
        super().__init__(message)
        self.story, self.step, self.time_s = story, step, time_s


@dataclass(frozen=True)
class BoucWen:
    """Bouc-Wen parameters of one story (its initial stiffness is the story's stiffness).

    Parameters
    ----------
    yield_drift : float
        ``x_y`` [m], > 0; the yield force is ``k0 x_y``.
    post_yield_ratio : float
        ``alpha`` [-], ``0 <= alpha < 1``.
    n : float
        Exponent (>= 1): the sharpness of the transition.
    beta : float
        Shape parameter, ``0 <= beta <= 1``; ``gamma = 1 - beta``.
    delta_nu, delta_eta : float
        Baber-Noori strength and stiffness degradation [-], >= 0: ``nu = 1 + delta_nu e``,
        ``eta = 1 + delta_eta e`` with ``e`` the story's hysteretic energy over
        ``k0 x_y^2`` (module docstring). 0 (the default): no degradation.
    integration : {"backward_euler", "trapezoidal"}
        The update of ``z`` over a drift increment (module docstring, "Integration of z"):
        backward Euler (the default; first order, OpenSees' ``BoucWen``) or the trapezoidal
        rule (second order).
    """

    yield_drift: float
    post_yield_ratio: float = 0.1
    n: float = 1.0
    beta: float = 0.5
    delta_nu: float = 0.0
    delta_eta: float = 0.0
    integration: str = "backward_euler"

    def __post_init__(self) -> None:
        if self.integration not in INTEGRATIONS:
            raise ValueError(f"BoucWen.integration must be one of {tuple(INTEGRATIONS)}, "
                             f"got {self.integration!r}")
        for name, ok, what in (
                ("yield_drift", self.yield_drift > 0, "> 0"),
                ("post_yield_ratio", 0 <= self.post_yield_ratio < 1, "in [0, 1)"),
                ("n", self.n >= 1, ">= 1"),
                ("beta", 0 <= self.beta <= 1, "in [0, 1]"),
                ("delta_nu", self.delta_nu >= 0, ">= 0"),
                ("delta_eta", self.delta_eta >= 0, ">= 0")):
            value = getattr(self, name)
            if not (math.isfinite(value) and ok):
                raise ValueError(f"BoucWen.{name} must be finite and {what}, got {value!r}")

    @property
    def gamma(self) -> float:
        return 1.0 - self.beta

    @property
    def update(self):
        """The update of ``z``: ``update(z0, dx, x_y, n, beta, gamma, nu, eta) -> (z1,
        dz1/dx1)``."""
        return INTEGRATIONS[self.integration]

    @property
    def degrading(self) -> bool:
        """Strength or stiffness degrades with the hysteretic energy."""
        return self.delta_nu > 0 or self.delta_eta > 0

    def nu_eta(self, energy: float) -> tuple[float, float]:
        """``(nu, eta)`` at the normalised hysteretic energy ``energy`` (``E_h / (k0
        x_y^2)``); exactly ``(1.0, 1.0)`` without degradation."""
        if not self.degrading:
            return 1.0, 1.0
        return 1.0 + self.delta_nu * energy, 1.0 + self.delta_eta * energy

    def nu_eta_over(self, energy: float, z0: float, dx: float) -> tuple[float, float]:
        """``(nu, eta)`` held over a drift increment ``dx`` from ``(z0, energy)``: of the
        energy at its start for backward Euler (first order like the update), of the
        energy predicted at its middle, ``energy + (1 - alpha) z0 dx / (2 x_y)``, for the
        trapezoidal rule (second order); exactly ``(1.0, 1.0)`` without degradation."""
        if not self.degrading:
            return 1.0, 1.0
        if self.integration == "trapezoidal":
            energy = energy + 0.5 * self.energy_increment(z0, z0, dx)
        return self.nu_eta(energy)

    def energy_increment(self, z0: float, z1: float, dx: float) -> float:
        """The normalised hysteretic energy of a drift increment ``dx`` over which ``z``
        went from ``z0`` to ``z1``: ``(1 - alpha) (z0 + z1) / 2 dx / x_y`` (trapezoid)."""
        return (1 - self.post_yield_ratio) * 0.5 * (z0 + z1) * dx / self.yield_drift


def update_z(z0: float, dx: float, x_y: float, n: float, beta: float,
             gamma: float, nu: float = 1.0, eta: float = 1.0) -> tuple[float, float]:
    """Backward-Euler update of ``z`` over a drift increment ``dx`` (module docstring),
    with the degradation factors ``nu``, ``eta`` held over the increment (1: none; the
    arithmetic is then exactly that of the law without them).

    Returns ``(z1, dz1/dx1)`` [-, 1/m]."""
    h = dx / x_y / eta
    z_env = nu ** (-1.0 / n)   # where the loading branch levels off (1 without degradation)
    if h > 0:
        lo, hi = min(z0, z_env), max(z0, z_env)
    elif h < 0:
        lo, hi = min(z0, -z_env), max(z0, -z_env)
    else:
        return z0, (1.0 - abs(z0) ** n * (gamma + beta) * nu) / (x_y * eta)
    z, tol = z0, 1e-15 * (abs(z0) + abs(h))
    for _ in range(100):
        az = abs(z)
        psi = (gamma + beta if h * z >= 0 else gamma - beta) * nu
        azn = az ** n
        g = z - z0 - h * (1.0 - azn * psi)
        dg = 1.0 + h * n * az ** (n - 1) * math.copysign(psi, z)
        if g > 0:
            hi = z
        else:
            lo = z
        if abs(g) <= tol or hi - lo <= tol:
            break
        zn = z - g / dg if dg > 0 else 0.5 * (lo + hi)
        z = zn if lo < zn < hi else 0.5 * (lo + hi)
    az = abs(z)
    psi = (gamma + beta if h * z >= 0 else gamma - beta) * nu
    dg = 1.0 + h * n * az ** (n - 1) * math.copysign(psi, z)
    return z, (1.0 - az ** n * psi) / (x_y * eta * dg)


def _trapezoid_z(z0: float, h: float, n: float, beta: float, gamma: float, nu: float,
                 z_env: float):
    """One trapezoidal sub-increment ``h = dx / (x_y eta)``: ``(z1, dz1/dz0, dz1/dh)``, or
    None when the root is not in the bracket ``[z0, +-z_env]`` (the caller then takes
    backward Euler)."""
    def f(z):
        return 1.0 - abs(z) ** n * (gamma + beta if h * z >= 0 else gamma - beta) * nu

    half, f0 = 0.5 * h, f(z0)
    target = z_env if h > 0 else -z_env
    lo, hi = min(z0, target), max(z0, target)
    if not (lo - z0 - half * (f0 + f(lo)) <= 0 <= hi - z0 - half * (f0 + f(hi))):
        return None
    z, tol = z0, 1e-15 * (abs(z0) + abs(h))
    for _ in range(100):
        az = abs(z)
        psi = (gamma + beta if h * z >= 0 else gamma - beta) * nu
        g = z - z0 - half * (f0 + 1.0 - az ** n * psi)
        dg = 1.0 + half * n * az ** (n - 1) * math.copysign(psi, z)
        if g > 0:
            hi = z
        else:
            lo = z
        if abs(g) <= tol or hi - lo <= tol:
            break
        zn = z - g / dg if dg > 0 else 0.5 * (lo + hi)
        z = zn if lo < zn < hi else 0.5 * (lo + hi)
    psi = (gamma + beta if h * z >= 0 else gamma - beta) * nu
    dg = 1.0 + half * n * abs(z) ** (n - 1) * math.copysign(psi, z)
    psi0 = (gamma + beta if h * z0 >= 0 else gamma - beta) * nu
    d0 = 1.0 - half * n * abs(z0) ** (n - 1) * math.copysign(psi0, z0)
    return z, d0 / dg, 0.5 * (f0 + f(z)) / dg


def update_z_trapezoidal(z0: float, dx: float, x_y: float, n: float, beta: float,
                         gamma: float, nu: float = 1.0,
                         eta: float = 1.0) -> tuple[float, float]:
    """Trapezoidal-rule update of ``z`` over a drift increment ``dx`` (second order), in
    sub-increments of at most ``eta z_env / (n nu)`` yield drifts (``z_env = nu^(-1/n)``)
    so that the root stays in the bracket ``[z0, +-z_env]`` and ``|z| <= 1`` (module
    docstring, "Integration of z"). A sub-increment whose bracket fails (only possible
    after degradation moved the envelope inside ``z0``) takes backward Euler.

    Returns ``(z1, dz1/dx1)`` [-, 1/m] (the tangent through the sub-increments)."""
    h = dx / x_y / eta
    z_env = nu ** (-1.0 / n)
    if h == 0:
        return z0, (1.0 - abs(z0) ** n * (gamma + beta) * nu) / (x_y * eta)
    m = max(1, math.ceil(abs(h) * n * nu / z_env))
    hs, z, dz_dx = h / m, z0, 0.0
    for _ in range(m):
        step = _trapezoid_z(z, hs, n, beta, gamma, nu, z_env)
        if step is None:   # backward Euler: dz1/dz0 = 1/g', dz1/dh from its tangent
            z1, t = update_z(z, hs * x_y * eta, x_y, n, beta, gamma, nu, eta)
            psi = (gamma + beta if hs * z1 >= 0 else gamma - beta) * nu
            dz0 = 1.0 / (1.0 + hs * n * abs(z1) ** (n - 1) * math.copysign(psi, z1))
            step = (z1, dz0, t * x_y * eta)
        z, dz0, dz_dh = step
        dz_dx = dz_dx * dz0 + dz_dh / (m * x_y * eta)
    return z, dz_dx


INTEGRATIONS = {"backward_euler": update_z, "trapezoidal": update_z_trapezoidal}
"""The updates of ``z`` over a drift increment, by the name ``BoucWen.integration`` takes."""


@dataclass(frozen=True)
class BoucWenStory:
    """One Bouc-Wen story: its initial stiffness ``k0`` [N/m] and parameters."""

    k0: float
    params: BoucWen

    @property
    def yield_force(self) -> float:
        return self.k0 * self.params.yield_drift

    def response(self, drift) -> tuple[np.ndarray, np.ndarray]:
        """Restoring force ``R`` [N] and ``z`` along a drift history from a virgin state
        (one backward-Euler update per sample, as in the Newmark step, with the
        degradation of the energy at the start of each increment)."""
        p = self.params
        x = np.asarray(drift, dtype=float)
        z = np.zeros(len(x))
        fast = _compiled_response()   # the same loop compiled (SSTT_PYTHON_LOOP=1: Python)
        if fast is not None and len(x):
            from sstt_mj.structure.bouc_wen_compiled import story_rows

            fast(story_rows([p])[0], np.ascontiguousarray(x), z)
        zk = ek = 0.0
        for k in range(1, len(x) if fast is None else 0):
            dx = x[k] - x[k - 1]
            nu, eta = p.nu_eta_over(ek, zk, dx)
            z0, zk = zk, p.update(zk, dx, p.yield_drift, p.n, p.beta, p.gamma, nu, eta)[0]
            if p.degrading:
                ek += p.energy_increment(z0, zk, dx)
            z[k] = zk
        R = p.post_yield_ratio * self.k0 * x + (1 - p.post_yield_ratio) * self.yield_force * z
        return R, z


def story_hysteresis(k0, yielding, drifts) -> list[dict | None]:
    """Per story, from drift histories ``drifts`` (N, n_stories) [m]: ``None`` for an
    elastic story, else peak ductility ``max |x| / x_y``, the hysteretic energy
    ``(1 - alpha) k0 x_y * integral z dx`` [J] (trapezoid) and the force-drift history.

    ``z`` is recomputed from the drifts with the integrator's own update, so it is the
    ``z`` the Newmark step had (the law is rate-independent)."""
    out = []
    for j, p in enumerate(yielding):
        if p is None:
            out.append(None)
            continue
        story = BoucWenStory(float(k0[j]), p)
        x = drifts[:, j]
        R, z = story.response(x)
        h = (1 - p.post_yield_ratio) * story.yield_force * z
        energy = float(np.sum(0.5 * (h[1:] + h[:-1]) * np.diff(x)))
        out.append({"story": j + 1, "peak_ductility": float(np.max(np.abs(x)) / p.yield_drift),
                    "hysteretic_energy_j": energy, "drift": x, "force": R, "z": z})
    return out


class SampledStories:
    """The hysteretic forces of yielding stories sampled along their drifts, one update
    per sample: the MuJoCo rig's Bouc-Wen stories (module docstring, "The MuJoCo rig's
    stories").

    Parameters
    ----------
    k0 : sequence of float
        Initial stiffness of each story [N/m].
    params : sequence of BoucWen
        Their Bouc-Wen parameters (one per story, all yielding).

    Attributes
    ----------
    z, energy : ndarray
        ``z`` and the normalised hysteretic energy ``E_h / (k0 x_y^2)`` of each story.
    peak_drift : ndarray
        ``max |x|`` so far [m].
    """

    def __init__(self, k0, params):
        self.params = tuple(params)
        self.k0 = np.asarray(k0, dtype=float)
        self.fh = np.array([(1 - p.post_yield_ratio) * k * p.yield_drift
                            for k, p in zip(self.k0, self.params)])
        self._args = [(p.yield_drift, p.n, p.beta, p.gamma) for p in self.params]
        self._updates = [p.update for p in self.params]
        m = len(self.params)
        self.forces = np.zeros(m)
        self.z, self.energy = np.zeros(m), np.zeros(m)
        self.x, self.peak_drift = np.zeros(m), np.zeros(m)

    def reset(self) -> None:
        """A virgin story at zero drift (the arrays zeroed in place: the compiled force
        loop, :mod:`sstt_mj.coupling.compiled`, holds their addresses)."""
        for a in (self.z, self.energy, self.x, self.peak_drift, self.forces):
            a[:] = 0.0

    def update(self, drifts) -> np.ndarray:
        """Move every story to its drift ``drifts[m]`` [m] (its own update of ``z``,
        ``BoucWen.integration``, along the straight drift increment since the last sample,
        the degradation of the energy at the increment's start); returns the hysteretic
        forces ``(1 - alpha) k0 x_y z`` [N] (a view, overwritten at the next update)."""
        z, x, e = self.z, self.x, self.energy
        for m, (p, args, update) in enumerate(zip(self.params, self._args, self._updates)):
            x1 = float(drifts[m])
            dx = x1 - x[m]
            if dx == 0.0:
                continue
            z0 = z[m]
            nu, eta = p.nu_eta_over(e[m], z0, dx)
            z[m] = update(z0, dx, *args, nu, eta)[0]
            e[m] += p.energy_increment(z0, z[m], dx)
            x[m] = x1
            if abs(x1) > self.peak_drift[m]:
                self.peak_drift[m] = abs(x1)
        np.multiply(self.fh, z, out=self.forces)
        return self.forces

    def report(self) -> list[dict]:
        """Per story: ``peak_ductility`` and ``hysteretic_energy_j`` as integrated."""
        return [{"peak_ductility": float(d / p.yield_drift),
                 "hysteretic_energy_j": float(e * k * p.yield_drift ** 2)}
                for d, e, k, p in zip(self.peak_drift, self.energy, self.k0, self.params)]


def _chain(k: np.ndarray) -> np.ndarray:
    """Tridiagonal stiffness of a chain of springs ``k[0]`` (to the base) ... ``k[-1]``."""
    K = np.diag(k + np.append(k[1:], 0.0))
    K -= np.diag(k[1:], 1) + np.diag(k[1:], -1)
    return K


class HystereticNewmark:
    """Newmark for a shear chain with Bouc-Wen stories (module docstring), the interface of
    :class:`~sstt_mj.structure.newmark.Newmark`: ``reset``, ``step(inputs)``, ``state``.

    Parameters
    ----------
    M, C : ndarray, shape (nd, nd)
    k0 : sequence of float
        Story stiffnesses of the chain [N/m], story 0 to the base.
    yielding : sequence of BoucWen or None
        One entry per story (None: elastic).
    loads : ndarray, shape (nd, ni)
    dt, gamma, beta : Newmark's step and parameters
    story_numbers : sequence of int
        The building's story number of each story (for the error messages).
    """

    TOL = 1e-10
    MAX_ITER = 30

    def __init__(self, M, C, k0, yielding, loads, dt: float, gamma: float = 0.5,
                 beta: float = 1 / 6, story_numbers=None):
        M, C = np.asarray(M, dtype=float), np.asarray(C, dtype=float)
        loads = checked_arguments(loads, dt, gamma, beta, beta_positive=True)
        nd = M.shape[0]
        k0 = np.asarray(k0, dtype=float)
        self.dt, self.gamma, self.beta, self.ndof = float(dt), float(gamma), float(beta), nd
        self.story_numbers = (tuple(story_numbers) if story_numbers is not None
                              else tuple(range(1, nd + 1)))
        self.idx = [j for j, p in enumerate(yielding) if p is not None]
        self.params = [yielding[j] for j in self.idx]
        k_lin = k0.copy()
        for j, p in zip(self.idx, self.params):
            k_lin[j] = p.post_yield_ratio * k0[j]
        self.k_lin = k_lin
        self.fh = [(1 - p.post_yield_ratio) * k0[j] * p.yield_drift
                   for j, p in zip(self.idx, self.params)]
        self.M, self.C, self.K, self.loads = M, C, _chain(k_lin), loads
        self.c1, self.c2 = 1 / (beta * dt**2), gamma / (beta * dt)
        self.S = self.c1 * M + self.c2 * C + self.K
        self.S_inv = np.linalg.inv(self.S)
        # T: drifts x = T u (x_j = u_j - u_{j-1}); rows of the yielding stories
        T = np.eye(nd) - np.eye(nd, k=-1)
        self.T = T[self.idx]
        self.force_scale = max((k0[j] * p.yield_drift for j, p in zip(self.idx, self.params)),
                               default=1.0)
        self.drift_scale = min(p.yield_drift for p in self.params) if self.params else 1.0
        self.steps = 0
        self.last_iterations = 0
        self.state = np.zeros(3 * nd)
        self.z = np.zeros(len(self.idx))
        self.x = np.zeros(len(self.idx))
        self.energy = np.zeros(len(self.idx))
        self.degrading = any(p.degrading for p in self.params)
        self._compiled = _compiled_step(self)

    def hysteretic_forces(self, z=None) -> np.ndarray:
        """``h_j = (1 - alpha) k0 x_y z_j`` of the yielding stories [N]."""
        z = self.z if z is None else z
        return np.array([f * zj for f, zj in zip(self.fh, z)])

    def spring_force(self, j: int, u=None, z=None) -> float:
        """Story ``j``'s spring force ``k_lin x_j + h_j`` [N] (no dashpot)."""
        u = self.state[: self.ndof] if u is None else u
        z = self.z if z is None else z
        x = u[j] - (u[j - 1] if j else 0.0)
        r = self.k_lin[j] * x
        if j in self.idx:
            m = self.idx.index(j)
            r += self.fh[m] * z[m]
        return float(r)

    def reset(self, u0=None, v0=None, inputs0=None) -> None:
        """Initial state (``z = 0``, a virgin story); the initial acceleration satisfies the
        equation of motion."""
        nd = self.ndof
        u0 = np.zeros(nd) if u0 is None else np.asarray(u0, dtype=float)
        v0 = np.zeros(nd) if v0 is None else np.asarray(v0, dtype=float)
        p0 = np.zeros(nd) if inputs0 is None else self.loads @ np.asarray(inputs0, dtype=float)
        self.z = np.zeros(len(self.idx))
        self.energy = np.zeros(len(self.idx))
        self.x = self.T @ u0
        a0 = np.linalg.solve(self.M, p0 - self.C @ v0 - self.K @ u0)
        self.state = np.concatenate([u0, v0, a0])
        self.steps = 0

    def step(self, inputs, commit: bool = True) -> np.ndarray:
        """Advance one step with the inputs at its end; returns ``[u, v, a]``. With
        ``commit=False`` the state is left as it was (a trial step). Compiled where
        :func:`sstt_mj.structure.bouc_wen_compiled.compiled_newmark` can (the same numbers;
        ``SSTT_PYTHON_LOOP=1`` keeps this Python step)."""
        if self._compiled is not None:
            return self._compiled.step(inputs, commit)
        nd, dt, beta, gamma = self.ndof, self.dt, self.beta, self.gamma
        z0 = self.state
        u0, v0, a0 = z0[:nd], z0[nd:2 * nd], z0[2 * nd:]
        p = self.loads @ np.asarray(inputs, dtype=float)
        uh = u0 + dt * v0 + (0.5 - beta) * dt**2 * a0
        vh = v0 + (1 - gamma) * dt * a0
        q = p + self.c1 * (self.M @ uh) + self.c2 * (self.C @ uh) - self.C @ vh
        T, fh, idx, params = self.T, self.fh, self.idx, self.params
        zs, xs = self.z, self.x
        u = self.S_inv @ (q - T.T @ self.hysteretic_forces(zs))
        r_tol = self.TOL * np.max(np.abs(q))
        du_norm = np.inf
        for it in range(self.MAX_ITER + 1):
            x = T @ u
            z1, kt = np.empty(len(idx)), np.empty(len(idx))
            for m, prm in enumerate(params):
                dx = x[m] - xs[m]
                # degradation: nu, eta held over the increment (1.0 without)
                nu_eta = prm.nu_eta_over(self.energy[m], zs[m], dx)
                z1[m], dz = prm.update(zs[m], dx, prm.yield_drift, prm.n, prm.beta,
                                       prm.gamma, *nu_eta)
                kt[m] = fh[m] * dz
            r = self.S @ u + T.T @ (np.asarray(fh) * z1) - q
            u_tol = self.TOL * np.max(np.abs(u))
            if np.max(np.abs(r)) <= r_tol and du_norm <= u_tol:
                break
            if it == self.MAX_ITER:
                self._fail(x, xs, r, r_tol, du_norm, u_tol)
            du = np.linalg.solve(self.S + T.T @ (kt[:, None] * T), -r)
            u = u + du
            du_norm = float(np.max(np.abs(du)))
        self.last_iterations = it
        a1 = self.c1 * (u - uh)
        v1 = vh + gamma * dt * a1
        state = np.concatenate([u, v1, a1])
        energy = np.array([e + p.energy_increment(z0m, z1m, x1m - x0m) for
                           p, e, z0m, z1m, x0m, x1m in zip(params, self.energy, zs, z1, xs, x)])
        if commit:
            self.state, self.z, self.x, self.energy = state, z1, x, energy
            self.steps += 1
            return self.state
        self.trial_z = z1
        return state

    def _fail(self, x, xs, r, r_tol, du_norm, u_tol):
        m = int(np.argmax(np.abs(x - xs)))
        story = self.story_numbers[self.idx[m]]
        step = self.steps + 1
        raise BoucWenConvergenceError(
            f"Bouc-Wen Newton iterations did not converge in {self.MAX_ITER} iterations at "
            f"step {step} (t = {step * self.dt:.4f} s) in story {story} (the yielding story "
            f"with the largest drift increment, {x[m] - xs[m]:.3g} m): residual "
            f"{np.max(np.abs(r)):.3g} N (tolerance {r_tol:.3g} N), last increment "
            f"{du_norm:.3g} m (tolerance {u_tol:.3g} m). Shorten integration.dt_s, or "
            "soften the knee (smaller bouc_wen_n).", story, step, step * self.dt)

    def run(self, inputs: np.ndarray) -> np.ndarray:
        """Integrate an input history from rest; returns states, shape (N, 3 nd)."""
        inputs = np.asarray(inputs, dtype=float)
        if inputs.ndim == 1:
            inputs = inputs[:, None]
        self.reset(inputs0=inputs[0])
        out = np.empty((len(inputs), 3 * self.ndof))
        out[0] = self.state
        for k in range(1, len(inputs)):
            out[k] = self.step(inputs[k])
        return out


def _compiled_step(nm):
    """The compiled step of ``nm`` (:func:`sstt_mj.structure.bouc_wen_compiled.compiled_newmark`), or
    None (numba absent, ``SSTT_PYTHON_LOOP=1``, or what that function says)."""
    try:
        from sstt_mj.structure.bouc_wen_compiled import compiled_newmark
    except ImportError:
        return None
    return compiled_newmark(nm)


def _compiled_response():
    """The compiled loop of :meth:`BoucWenStory.response`, or None."""
    try:
        from sstt_mj.structure.bouc_wen_compiled import compiled_response
    except ImportError:
        return None
    return compiled_response()


def newmark_for(sub, loads, dt: float, gamma: float = 0.5, beta: float = 1 / 6):
    """The integrator of a substructure: the linear :class:`Newmark` (one matrix product a
    step) unless a story of ``sub`` yields, then :class:`HystereticNewmark`."""
    from sstt_mj.structure.newmark import Newmark

    if not sub.is_yielding:
        return Newmark(sub.M, sub.C, sub.K, loads, dt, gamma, beta)
    return HystereticNewmark(sub.M, sub.C, sub.story_stiffnesses, sub.yielding, loads, dt,
                             gamma, beta, story_numbers=sub.floors)
