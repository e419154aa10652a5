"""Shear-building model: matrices, modal properties and the split at floor ``i``.

Coordinates
-----------
The building has ``n`` floors on a moving base. ``u_j`` is the displacement of floor ``j``
relative to the base (the ground, or the shake table); the drift of story ``j`` is
``x_j = u_j - u_{j-1}`` (``u_0 = 0``), as in docs/method.md. The equations of motion of the
entire structure in ``u`` coordinates are Eqn 2.1 of the paper::

    M u'' + C u' + K u = -M 1 a_g

with ``M = diag(m)``, ``K`` the tridiagonal matrix of story stiffnesses and ``C`` the
damping matrix. The story restoring force is ``R_j = k_j x_j + c_j x_j'``.

Damping models
--------------
``"story"`` (default)
    A dashpot in every story, proportional to its stiffness: ``c_j = a1 k_j`` with
    ``a1 = 2 zeta / omega_1``, so mode 1 has the configured damping ratio and mode r has
    ``zeta omega_r / omega_1``. Because every damping force acts inside a story, the two
    substructures together are exactly the entire structure under perfect compatibility.
``"rayleigh"``
    ``C = a0 M + a1 K`` with the configured ratio in modes 1 and 2. The mass term ties each
    floor to its base; in a substructure the base of the upper part is floor ``i`` and not
    the ground, so the split is no longer exactly the entire structure (docs/method.md). Offered
    because it is common in practice; the error it brings is part of what a run reports.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from sstt_mj import paper_case as paper

DAMPING_MODELS = ("story", "rayleigh")


def _chain_stiffness(k: np.ndarray) -> np.ndarray:
    """Tridiagonal stiffness of a chain of springs ``k[0]`` (to the base) ... ``k[-1]``."""
    n = len(k)
    K = np.zeros((n, n))
    for j in range(n):
        K[j, j] += k[j]
        if j + 1 < n:
            K[j, j] += k[j + 1]
            K[j, j + 1] = K[j + 1, j] = -k[j + 1]
    return K


@dataclass(frozen=True)
class LinearSubstructure:
    """A linear MDOF system on a moving base, ready for time integration.

    Parameters
    ----------
    name : str
        "entire", "experimental" or "computational".
    floors : tuple of int
        1-based floor numbers of the DOFs (bottom first).
    M, C, K : ndarray, shape (nd, nd)
        Mass [kg], damping [N s/m] and stiffness [N/m] in base-relative coordinates.
    base_story_stiffness, base_story_damping : float
        ``k`` [N/m] and ``c`` [N s/m] of the story between the base and the first DOF; the
        base shear is ``k u_1 + c u_1'``.
    """

    name: str
    floors: tuple[int, ...]
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    base_story_stiffness: float
    base_story_damping: float

    @property
    def ndof(self) -> int:
        return len(self.floors)

    @property
    def influence(self) -> np.ndarray:
        """Base-acceleration load vector ``-M 1`` per unit base acceleration [kg]."""
        return -self.M @ np.ones(self.ndof)


@dataclass(frozen=True)
class ShearBuilding:
    """A shear building with equal floor masses and equal story stiffnesses.

    Parameters
    ----------
    floors : int
        Number of floors ``n`` (paper: 6).
    floor_mass : float
        Mass of each floor [kg] (paper: 35).
    first_frequency_hz : float
        First natural frequency with a fixed base [Hz] (paper: 2.5); the uniform story
        stiffness is chosen to give it.
    damping_ratio : float
        Damping ratio [-] (paper: 0.05), in mode 1 ("story") or modes 1 and 2 ("rayleigh").
    damping_model : {"story", "rayleigh"}
    """

    floors: int = paper.FLOORS
    floor_mass: float = paper.FLOOR_MASS_KG
    first_frequency_hz: float = paper.FIRST_FREQUENCY_HZ
    damping_ratio: float = paper.DAMPING_RATIO
    damping_model: str = "story"

    def __post_init__(self) -> None:
        if int(self.floors) != self.floors or self.floors < 2:
            raise ValueError(f"floors must be an integer >= 2, got {self.floors!r}")
        for field, value in (("floor_mass", self.floor_mass),
                             ("first_frequency_hz", self.first_frequency_hz)):
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{field} must be finite and > 0, got {value!r}")
        if not 0 <= self.damping_ratio < 1:
            raise ValueError(f"damping_ratio must be in [0, 1), got {self.damping_ratio!r}")
        if self.damping_model not in DAMPING_MODELS:
            raise ValueError(f"damping_model must be one of {DAMPING_MODELS}, "
                             f"got {self.damping_model!r}")

    # ---- properties of the whole building -------------------------------------------
    @property
    def masses(self) -> np.ndarray:
        return np.full(self.floors, float(self.floor_mass))

    @property
    def story_stiffness(self) -> float:
        """Uniform story stiffness [N/m] that gives ``first_frequency_hz``."""
        unit = scipy.linalg.eigh(_chain_stiffness(np.ones(self.floors)),
                                 np.diag(self.masses), eigvals_only=True)
        return (2 * np.pi * self.first_frequency_hz) ** 2 / unit[0]

    @property
    def stiffness_proportional_coefficient(self) -> float:
        """``a1`` [s] of the damping model (``c = a1 k`` for story dashpots)."""
        w = self.natural_frequencies_hz * 2 * np.pi
        if self.damping_model == "story":
            return 2 * self.damping_ratio / w[0]
        return 2 * self.damping_ratio / (w[0] + w[1])

    @property
    def mass_proportional_coefficient(self) -> float:
        """``a0`` [1/s] of the Rayleigh model (0 for story dashpots)."""
        if self.damping_model == "story":
            return 0.0
        w = self.natural_frequencies_hz * 2 * np.pi
        return 2 * self.damping_ratio * w[0] * w[1] / (w[0] + w[1])

    @property
    def story_damping(self) -> float:
        """Dashpot of each story [N s/m] (the stiffness-proportional part)."""
        return self.stiffness_proportional_coefficient * self.story_stiffness

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``M, C, K`` of the entire structure in base-relative coordinates."""
        return self._matrices(np.arange(1, self.floors + 1))

    def _matrices(self, floors: np.ndarray):
        m = self.masses[floors - 1]
        K = _chain_stiffness(np.full(len(floors), self.story_stiffness))
        M = np.diag(m)
        C = self.stiffness_proportional_coefficient * K + self.mass_proportional_coefficient * M
        return M, C, K

    @property
    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies with a fixed base [Hz], ascending."""
        M = np.diag(self.masses)
        K = _chain_stiffness(np.full(self.floors, 1.0))
        lam = scipy.linalg.eigh(K, M, eigvals_only=True)
        scale = (2 * np.pi * self.first_frequency_hz) ** 2 / lam[0]
        return np.sqrt(lam * scale) / (2 * np.pi)

    def modes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Modal frequencies [Hz], damping ratios [-] and mass-normalised mode shapes.

        Returns
        -------
        freqs : ndarray, shape (n,)
        zetas : ndarray, shape (n,)
            ``(a0 / omega + a1 omega) / 2`` for each mode.
        phi : ndarray, shape (n, n)
            Columns are modes with ``phi.T M phi = I``.
        """
        M, _, K = self.matrices()
        lam, phi = scipy.linalg.eigh(K, M)
        w = np.sqrt(lam)
        zetas = 0.5 * (self.mass_proportional_coefficient / w
                       + self.stiffness_proportional_coefficient * w)
        return w / (2 * np.pi), zetas, phi

    # ---- the split ---------------------------------------------------------------------
    def entire(self) -> LinearSubstructure:
        M, C, K = self.matrices()
        return LinearSubstructure("entire", tuple(range(1, self.floors + 1)), M, C, K,
                                  self.story_stiffness, self.story_damping)

    def split(self, at_floor: int) -> tuple[LinearSubstructure, LinearSubstructure]:
        """Experimental floors ``1..i`` and computational floors ``i+1..n``.

        The experimental part is relative to the table; the computational part is relative
        to floor ``i`` (its base), so its ground acceleration is floor ``i``'s absolute
        acceleration (compatibility condition 2).
        """
        i = int(at_floor)
        if i != at_floor or not 1 <= i < self.floors:
            raise ValueError(f"split floor must be an integer in 1..{self.floors - 1}, "
                             f"got {at_floor!r}")
        exp_floors = np.arange(1, i + 1)
        comp_floors = np.arange(i + 1, self.floors + 1)
        parts = []
        for name, fl in (("experimental", exp_floors), ("computational", comp_floors)):
            M, C, K = self._matrices(fl)
            parts.append(LinearSubstructure(name, tuple(int(f) for f in fl), M, C, K,
                                            self.story_stiffness, self.story_damping))
        return parts[0], parts[1]
