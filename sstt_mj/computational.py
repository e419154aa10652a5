"""The computational substructure: floors ``i+1..n`` integrated by Newmark (Eqn 2.4)."""

from __future__ import annotations

import numpy as np

from sstt_mj.structure.bouc_wen import newmark_for
from sstt_mj.structure.building import LinearSubstructure


class ComputationalSubstructure:
    """Newmark model of the upper floors, driven by the separation floor's acceleration.

    ``step(a_gc)`` takes the absolute acceleration of floor ``i`` at the end of the step
    (compatibility condition 2) and returns the computational base shear
    ``R_{i+1} = k_{i+1} y_{i+1} + c_{i+1} y'_{i+1}`` [N] (story ``i+1``'s own spring and
    dashpot, whatever the building) at the end of the step, the reference of the
    interface force (condition 3). Coordinates ``y`` are relative to floor ``i``.

    With a yielding story among the floors the step is Newmark with Newton iterations on
    the Bouc-Wen stories (:class:`~sstt_mj.structure.bouc_wen.HystereticNewmark`), and the
    base shear is story ``i+1``'s spring force (``alpha k0 y + (1 - alpha) k0 x_y z`` if it
    yields) plus its dashpot.
    """

    def __init__(self, sub: LinearSubstructure, dt: float, gamma: float = 0.5,
                 beta: float = 1 / 6):
        self.sub = sub
        self.nm = newmark_for(sub, sub.influence, dt, gamma, beta)
        self.hysteretic = sub.is_yielding
        nd = sub.ndof
        # base shear as a row acting on the state [u, v, a]
        self.shear_row = np.zeros(3 * nd)
        self.shear_row[0] = sub.base_story_stiffness
        self.shear_row[nd] = sub.base_story_damping
        self._in = np.zeros(1)
        if self.hysteretic:
            self.shear_row[0] = self.nm.k_lin[0]

    def _shear(self, state, z=None) -> float:
        r = float(self.shear_row @ state)
        if self.hysteretic and self.nm.idx and self.nm.idx[0] == 0:
            r += self.nm.fh[0] * float((self.nm.z if z is None else z)[0])
        return r

    def reset(self, a_gc0: float = 0.0) -> float:
        self.nm.reset(inputs0=[a_gc0])
        if self.hysteretic:
            return self._shear(self.nm.state)
        return float(self.shear_row @ self.nm.state)

    def step(self, a_gc: float) -> float:
        self._in[0] = a_gc
        if self.hysteretic:
            return self._shear(self.nm.step(self._in))
        return float(self.shear_row @ self.nm.step(self._in))

    def trial_shear(self, a_gc: float) -> float:
        """The base shear the next step would give under ``a_gc``, the state untouched."""
        if not self.hysteretic:
            R0, g = self.affine_shear()
            return R0 + g * a_gc
        state = self.nm.step(np.array([a_gc]), commit=False)
        return self._shear(state, self.nm.trial_z)

    def affine_shear(self) -> tuple[float, float]:
        """``(R0, g)`` with next step's base shear ``R = R0 + g a_gc`` (for exact coupling;
        linear floors only)."""
        if self.hysteretic:
            raise ValueError("affine_shear: the computational floors yield, the base shear "
                             "is not affine (use trial_shear)")
        nm = self.nm
        return (float(self.shear_row @ (nm.A @ nm.state)),
                float(self.shear_row @ nm.B[:, 0]))

    @property
    def state(self) -> np.ndarray:
        return self.nm.state


def exact_interface_force(rig, comp, table_accel: float, guess: float, step: int = 0,
                          dt: float = 0.0, tol: float = 1e-11, max_iter: int = 50) -> float:
    """The end-of-step interface force of exact (no-lag) coupling with yielding floors.

    Solves ``f = R_{i+1}(a_i(f))`` (the base shear the computational floors give under the
    separation acceleration the rig's floors have under ``f``) by the secant method on trial
    steps of both (each a Newton solve of its own Bouc-Wen stories), from a fixed-point step
    off ``guess`` (the last step's force). Converged when ``|f - R| <= tol (|f| + F_y)``,
    ``F_y`` the largest yield force of the two parts; else a
    :class:`~sstt_mj.structure.bouc_wen.BoucWenConvergenceError`.
    """
    from sstt_mj.structure.bouc_wen import BoucWenConvergenceError

    def G(f):
        return comp.trial_shear(rig.trial_separation_accel(f, table_accel)) - f

    scale = max(getattr(getattr(x, "nm", None), "force_scale", 1.0) for x in (rig, comp))
    f0, g0 = guess, G(guess)
    if abs(g0) <= tol * (abs(f0) + scale):
        return f0
    f1 = f0 + g0
    for _ in range(max_iter):
        g1 = G(f1)
        if abs(g1) <= tol * (abs(f1) + scale):
            return f1
        if g1 == g0:
            break
        f0, g0, f1 = f1, g1, f1 - g1 * (f1 - f0) / (g1 - g0)
    raise BoucWenConvergenceError(
        f"exact coupling: the interface force did not converge at step {step + 1} "
        f"(t = {(step + 1) * dt:.4f} s): |f - R_i+1| = {abs(g1):.3g} N", 0, step + 1,
        (step + 1) * dt)
