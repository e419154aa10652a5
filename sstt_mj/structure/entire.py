"""The entire structure (Eqn 2.1) under the true ground motion: the reference of every run."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sstt_mj.structure.bouc_wen import newmark_for
from sstt_mj.structure.building import ShearBuilding


@dataclass
class EntireResponse:
    """Floor responses of the entire structure, shape (N, n): ``u``, ``v`` relative to the
    ground [m, m/s], ``a_abs`` absolute [m/s^2]; ``story_shear[:, j]`` is ``R_{j+1}`` [N]."""

    t: np.ndarray
    u: np.ndarray
    v: np.ndarray
    a_abs: np.ndarray
    story_shear: np.ndarray


def entire_response(building: ShearBuilding, ground_accel: np.ndarray, dt: float,
                    gamma: float = 0.5, beta: float = 1 / 6) -> EntireResponse:
    """Newmark solution of the whole building (the same integrator as the substructures:
    with yielding stories, Newton iterations on their Bouc-Wen forces within each step)."""
    sub = building.entire()
    ag = np.asarray(ground_accel, dtype=float)
    nm = newmark_for(sub, sub.influence, dt, gamma, beta)
    states = nm.run(ag)
    n = sub.ndof
    u, v, a = states[:, :n], states[:, n:2 * n], states[:, 2 * n:]
    drift = np.diff(u, axis=1, prepend=0.0)
    drift_rate = np.diff(v, axis=1, prepend=0.0)
    if not sub.is_yielding:
        shear = building.stiffnesses * drift + building.dashpots * drift_rate  # R_j per story
    else:  # alpha k0 x + (1 - alpha) k0 x_y z + c x' (z recomputed along the drifts)
        from sstt_mj.structure.bouc_wen import BoucWenStory

        shear = nm.k_lin * drift + building.dashpots * drift_rate
        for j, p in enumerate(building.yielding):
            if p is not None:
                z = BoucWenStory(float(building.stiffnesses[j]), p).response(drift[:, j])[1]
                shear[:, j] += nm.fh[nm.idx.index(j)] * z
    return EntireResponse(np.arange(len(ag)) * dt, u, v, a + ag[:, None], shear)
