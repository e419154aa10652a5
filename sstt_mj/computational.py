"""The computational substructure: floors ``i+1..n`` integrated by Newmark (Eqn 2.4)."""

from __future__ import annotations

import numpy as np

from sstt_mj.structure.newmark import Newmark
from sstt_mj.structure.building import LinearSubstructure


class ComputationalSubstructure:
    """Newmark model of the upper floors, driven by the separation floor's acceleration.

    ``step(a_gc)`` takes the absolute acceleration of floor ``i`` at the end of the step
    (compatibility condition 2) and returns the computational base shear
    ``R_{i+1} = k_{i+1} y_{i+1} + c_{i+1} y'_{i+1}`` [N] (story ``i+1``'s own spring and
    dashpot, whatever the building) at the end of the step, the reference of the
    interface force (condition 3). Coordinates ``y`` are relative to floor ``i``.
    """

    def __init__(self, sub: LinearSubstructure, dt: float, gamma: float = 0.5,
                 beta: float = 1 / 6):
        self.sub = sub
        self.nm = Newmark(sub.M, sub.C, sub.K, sub.influence, dt, gamma, beta)
        nd = sub.ndof
        # base shear as a row acting on the state [u, v, a]
        self.shear_row = np.zeros(3 * nd)
        self.shear_row[0] = sub.base_story_stiffness
        self.shear_row[nd] = sub.base_story_damping
        self._in = np.zeros(1)

    def reset(self, a_gc0: float = 0.0) -> float:
        self.nm.reset(inputs0=[a_gc0])
        return float(self.shear_row @ self.nm.state)

    def step(self, a_gc: float) -> float:
        self._in[0] = a_gc
        return float(self.shear_row @ self.nm.step(self._in))

    def affine_shear(self) -> tuple[float, float]:
        """``(R0, g)`` with next step's base shear ``R = R0 + g a_gc`` (for exact coupling)."""
        nm = self.nm
        return (float(self.shear_row @ (nm.A @ nm.state)),
                float(self.shear_row @ nm.B[:, 0]))

    @property
    def state(self) -> np.ndarray:
        return self.nm.state
