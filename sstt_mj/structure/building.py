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

Your building
-------------
The uniform paper building is the shorthand: ``floors``, ``floor_mass`` and
``first_frequency_hz`` (the equal story stiffness is chosen to give it). Per-floor masses
``floor_masses`` [kg] and per-story stiffnesses ``story_stiffnesses`` [N/m] (story ``j``
between floor ``j-1`` and floor ``j``, bottom first) replace ``floor_mass`` and
``first_frequency_hz``; the frequencies then follow from the matrices.
:meth:`ShearBuilding.from_lists` builds one from the lists alone.

Damping models
--------------
``story_dampings`` given (per-story dashpots ``c_j`` [N s/m])
    The dashpots as given, ``C`` their tridiagonal matrix; ``damping_ratio`` and
    ``damping_model`` are not used (the model must be ``"story"``). Every damping force acts
    inside a story, so the split stays exact.
``"story"`` (default)
    A dashpot in every story, proportional to its stiffness: ``c_j = a1 k_j`` with
    ``a1 = 2 zeta / omega_1``, so mode 1 has the configured damping ratio and mode r has
    ``zeta omega_r / omega_1``. Because every damping force acts inside a story, the two
    substructures together are exactly the entire structure under perfect compatibility.
    This holds for a non-uniform building too: ``C = a1 K`` is a sum of story dashpots.
``"rayleigh"``
    ``C = a0 M + a1 K`` with the configured ratio in modes 1 and 2. The mass term ties each
    floor to its base; in a substructure the base of the upper part is floor ``i`` and not
    the ground, so the split is no longer exactly the entire structure (docs/method.md). Offered
    because it is common in practice; the error it brings is part of what a run reports.

Newmark's stability
-------------------
:func:`check_newmark_stability` refuses a building whose shortest period is too short for
the structural step: with gamma = 1/2 the limit is ``omega_max dt <= 1 / sqrt(gamma/2 - beta)``
(``2 sqrt(3)`` for beta = 1/6, independent of damping); beta = 1/4 has no limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from sstt_mj import paper_case as paper
from sstt_mj.structure.bouc_wen import BoucWen

DAMPING_MODELS = ("story", "rayleigh")


class NewmarkStabilityError(ValueError):
    """A mode of the building is too fast for the structural step of conditionally stable
    Newmark."""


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
    story_stiffnesses : tuple of float
        Initial stiffness of each story of the part [N/m], its base story first.
    yielding : tuple of BoucWen or None
        Per story of the part, its Bouc-Wen parameters (:mod:`sstt_mj.structure.bouc_wen`)
        or None (elastic); empty: every story elastic.
    """

    name: str
    floors: tuple[int, ...]
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    base_story_stiffness: float
    base_story_damping: float
    story_stiffnesses: tuple[float, ...] = ()
    yielding: tuple = ()

    @property
    def is_yielding(self) -> bool:
        """A story of the part is a Bouc-Wen story (the nonlinear Newmark path)."""
        return any(p is not None for p in self.yielding)

    @property
    def ndof(self) -> int:
        return len(self.floors)

    @property
    def influence(self) -> np.ndarray:
        """Base-acceleration load vector ``-M 1`` per unit base acceleration [kg]."""
        return -self.M @ np.ones(self.ndof)

    def frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies with the base fixed [Hz], ascending."""
        lam = scipy.linalg.eigh(self.K, self.M, eigvals_only=True)
        return np.sqrt(np.maximum(lam, 0.0)) / (2 * np.pi)


def _as_list(name: str, values, n: int, positive: bool = True) -> tuple[float, ...]:
    values = tuple(float(v) for v in values)
    if len(values) != n:
        raise ValueError(f"{name}: needs one value per {'floor' if 'mass' in name else 'story'}"
                         f" ({n}), got {len(values)}")
    for j, v in enumerate(values):
        if not np.isfinite(v) or (v <= 0 if positive else v < 0):
            raise ValueError(f"{name}[{j}]: must be finite and {'> 0' if positive else '>= 0'}"
                             f", got {v!r}")
    return values


@dataclass(frozen=True)
class ShearBuilding:
    """A shear building: uniform (the paper's, the shorthand) or floor by floor.

    Parameters
    ----------
    floors : int
        Number of floors ``n`` (paper: 6).
    floor_mass : float
        Mass of each floor [kg] (paper: 35); replaced by ``floor_masses``.
    first_frequency_hz : float
        First natural frequency with a fixed base [Hz] (paper: 2.5); the uniform story
        stiffness is chosen to give it. Replaced by ``story_stiffnesses``.
    damping_ratio : float
        Damping ratio [-] (paper: 0.05), in mode 1 ("story") or modes 1 and 2 ("rayleigh");
        not used with ``story_dampings``.
    damping_model : {"story", "rayleigh"}
    floor_masses : tuple of float, optional
        Mass of floor ``j`` [kg], ``n`` values bottom first.
    story_stiffnesses : tuple of float, optional
        Stiffness of story ``j`` [N/m] (between floors ``j-1`` and ``j``), ``n`` values.
    story_dampings : tuple of float, optional
        Dashpot of story ``j`` [N s/m], ``n`` values (>= 0); needs ``damping_model="story"``.
    yielding : tuple of BoucWen or None, optional
        Per story, its Bouc-Wen parameters (:class:`~sstt_mj.structure.bouc_wen.BoucWen`:
        yield drift, post-yield ratio, exponent, beta; its initial stiffness is the story's
        stiffness) or None for an elastic story; ``n`` values, or empty (all elastic).
    """

    floors: int = paper.FLOORS
    floor_mass: float = paper.FLOOR_MASS_KG
    first_frequency_hz: float = paper.FIRST_FREQUENCY_HZ
    damping_ratio: float = paper.DAMPING_RATIO
    damping_model: str = "story"
    floor_masses: tuple[float, ...] = ()
    story_stiffnesses: tuple[float, ...] = ()
    story_dampings: tuple[float, ...] = ()
    yielding: tuple = ()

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
        n = int(self.floors)
        for name, positive in (("floor_masses", True), ("story_stiffnesses", True),
                               ("story_dampings", False)):
            values = getattr(self, name)
            if len(values):
                object.__setattr__(self, name, _as_list(name, values, n, positive))
        if self.story_dampings and self.damping_model != "story":
            raise ValueError("story_dampings are story dashpots: they need "
                             f"damping_model='story', got {self.damping_model!r}")
        if len(self.yielding):
            yielding = tuple(self.yielding)
            if len(yielding) != n:
                raise ValueError(f"yielding: needs one entry per story ({n}), "
                                 f"got {len(yielding)}")
            for j, p in enumerate(yielding):
                if p is not None and not isinstance(p, BoucWen):
                    raise ValueError(f"yielding[{j}]: must be a BoucWen or None, got {p!r}")
            object.__setattr__(self, "yielding",
                               yielding if any(p is not None for p in yielding) else ())

    @classmethod
    def from_lists(cls, floor_masses, story_stiffnesses, story_dampings=(),
                   damping_ratio: float = paper.DAMPING_RATIO,
                   damping_model: str = "story", yielding=()) -> "ShearBuilding":
        """A building floor by floor: masses [kg], story stiffnesses [N/m] and, optionally,
        story dashpots [N s/m] (else ``damping_ratio`` in the ``damping_model``) and
        yielding stories (``BoucWen`` or None per story)."""
        return cls(floors=len(floor_masses), damping_ratio=damping_ratio,
                   damping_model=damping_model, floor_masses=tuple(floor_masses),
                   story_stiffnesses=tuple(story_stiffnesses),
                   story_dampings=tuple(story_dampings), yielding=tuple(yielding))

    def story_yielding(self, j: int):
        """Story ``j``'s (1-based) Bouc-Wen parameters, or None (elastic)."""
        return self.yielding[j - 1] if self.yielding else None

    # ---- properties of the whole building -------------------------------------------
    @property
    def masses(self) -> np.ndarray:
        """Floor masses [kg], bottom first."""
        if self.floor_masses:
            return np.array(self.floor_masses)
        return np.full(self.floors, float(self.floor_mass))

    @property
    def uniform(self) -> bool:
        """Equal floor masses and equal story stiffnesses and dashpots."""
        return all(len(set(np.asarray(x).tolist())) == 1
                   for x in (self.masses, self.stiffnesses, self.dashpots))

    @property
    def stiffnesses(self) -> np.ndarray:
        """Story stiffnesses [N/m], story 1 (to the base) first."""
        if self.story_stiffnesses:
            return np.array(self.story_stiffnesses)
        unit = scipy.linalg.eigh(_chain_stiffness(np.ones(self.floors)),
                                 np.diag(self.masses), eigvals_only=True)
        return np.full(self.floors, (2 * np.pi * self.first_frequency_hz) ** 2 / unit[0])

    @property
    def dashpots(self) -> np.ndarray:
        """Story dashpots [N s/m]: as given, or the stiffness-proportional part ``a1 k_j``."""
        if self.story_dampings:
            return np.array(self.story_dampings)
        return self.stiffness_proportional_coefficient * self.stiffnesses

    @property
    def story_stiffness(self) -> float:
        """The story stiffness [N/m] of a building with equal stories (the shorthand's:
        the one that gives ``first_frequency_hz``)."""
        return self._uniform_value("story_stiffness", self.stiffnesses)

    @property
    def story_damping(self) -> float:
        """Dashpot of each story [N s/m] of a building with equal stories."""
        return self._uniform_value("story_damping", self.dashpots)

    @staticmethod
    def _uniform_value(name: str, values: np.ndarray) -> float:
        if np.any(values != values[0]):
            raise ValueError(f"{name}: the stories differ; use the per-story arrays "
                             "(stiffnesses, dashpots)")
        return float(values[0])

    @property
    def stiffness_proportional_coefficient(self) -> float:
        """``a1`` [s] of the damping model (``c = a1 k`` for story dashpots; 0 when the
        dashpots are given)."""
        if self.story_dampings:
            return 0.0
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

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``M, C, K`` of the entire structure in base-relative coordinates."""
        return self._matrices(np.arange(1, self.floors + 1))

    def _matrices(self, floors: np.ndarray):
        """``M, C, K`` of floors ``floors`` (consecutive) on a base below the first."""
        m = self.masses[floors - 1]
        K = _chain_stiffness(self.stiffnesses[floors - 1])
        M = np.diag(m)
        if self.story_dampings:
            return M, _chain_stiffness(self.dashpots[floors - 1]), K
        C = self.stiffness_proportional_coefficient * K + self.mass_proportional_coefficient * M
        return M, C, K

    @property
    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies with a fixed base [Hz], ascending.

        The eigenproblem is solved on the stiffnesses over story 1's, ``K / k_1`` (for the
        uniform building: the unit chain, as the shorthand's stiffness is found)."""
        k = self.stiffnesses
        lam = scipy.linalg.eigh(_chain_stiffness(k / k[0]), np.diag(self.masses),
                                eigvals_only=True)
        return np.sqrt(lam * k[0]) / (2 * np.pi)

    def modes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Modal frequencies [Hz], damping ratios [-] and mass-normalised mode shapes.

        Returns
        -------
        freqs : ndarray, shape (n,)
        zetas : ndarray, shape (n,)
            ``phi_r^T C phi_r / (2 omega_r)`` for each mode (``(a0 / omega + a1 omega) / 2``
            for the proportional models; the diagonal of the modal damping otherwise).
        phi : ndarray, shape (n, n)
            Columns are modes with ``phi.T M phi = I``.
        """
        M, C, K = self.matrices()
        lam, phi = scipy.linalg.eigh(K, M)
        w = np.sqrt(lam)
        if self.story_dampings:
            zetas = np.einsum("ir,ij,jr->r", phi, C, phi) / (2 * w)
        else:
            zetas = 0.5 * (self.mass_proportional_coefficient / w
                           + self.stiffness_proportional_coefficient * w)
        return w / (2 * np.pi), zetas, phi

    def describe(self) -> str:
        """A phrase for the report: "6-floor shear building (35 kg floors, ...)"."""
        m, k, f = self.masses, self.stiffnesses, self.natural_frequencies_hz
        if self.story_dampings:
            damp = ("story dashpots " + ", ".join(f"{c:.4g}" for c in self.dashpots)
                    + " N s/m")
        else:
            damp = f"{self.damping_ratio * 100:g} % {self.damping_model} damping"
        if self.yielding:
            damp += "; Bouc-Wen stories " + ", ".join(
                f"{j + 1} (yield drift {p.yield_drift * 1e3:.4g} mm, alpha "
                f"{p.post_yield_ratio:g}, n {p.n:g}"
                + (f", degrading delta_nu {p.delta_nu:g} delta_eta {p.delta_eta:g}"
                   if p.degrading else "") + ")"
                for j, p in enumerate(self.yielding) if p is not None)
        if self.uniform or (np.all(m == m[0]) and np.all(k == k[0])):
            return (f"{self.floors}-floor shear building ({m[0]:g} kg floors, stories "
                    f"{k[0]:.4g} N/m, first mode {f[0]:.4g} Hz, {damp})")
        return (f"{self.floors}-floor shear building (floor masses "
                + ", ".join(f"{x:g}" for x in m) + " kg; story stiffnesses "
                + ", ".join(f"{x:.4g}" for x in k) + f" N/m; first mode {f[0]:.4g} Hz; "
                + f"{damp})")

    # ---- the split ---------------------------------------------------------------------
    def entire(self) -> LinearSubstructure:
        M, C, K = self.matrices()
        return LinearSubstructure("entire", tuple(range(1, self.floors + 1)), M, C, K,
                                  float(self.stiffnesses[0]), float(self.dashpots[0]),
                                  tuple(self.stiffnesses.tolist()), tuple(self.yielding))

    def split(self, at_floor: int) -> tuple[LinearSubstructure, LinearSubstructure]:
        """Experimental floors ``1..i`` and computational floors ``i+1..n``.

        The experimental part is relative to the table; the computational part is relative
        to floor ``i`` (its base), so its ground acceleration is floor ``i``'s absolute
        acceleration (compatibility condition 2). Each part's base story is its own: story
        1 for the experimental part, story ``i+1`` (the cut one) for the computational.
        """
        i = int(at_floor)
        if i != at_floor or not 1 <= i < self.floors:
            raise ValueError(f"split floor must be an integer in 1..{self.floors - 1}, "
                             f"got {at_floor!r}")
        k, c = self.stiffnesses, self.dashpots
        exp_floors = np.arange(1, i + 1)
        comp_floors = np.arange(i + 1, self.floors + 1)
        parts = []
        for name, fl in (("experimental", exp_floors), ("computational", comp_floors)):
            M, C, K = self._matrices(fl)
            base = fl[0] - 1
            yielding = tuple(self.yielding[f - 1] for f in fl) if self.yielding else ()
            parts.append(LinearSubstructure(name, tuple(int(f) for f in fl), M, C, K,
                                            float(k[base]), float(c[base]),
                                            tuple(k[fl - 1].tolist()), yielding))
        return parts[0], parts[1]


def check_newmark_stability(building: ShearBuilding, split_floor: int, dt: float,
                            gamma: float = 0.5, beta: float = 1 / 6) -> None:
    """Refuse a building with a mode Newmark cannot integrate stably at ``dt``.

    Checks the entire structure and both substructures (each on its fixed base) against
    the undamped limit ``omega dt <= 1 / sqrt(gamma/2 - beta)`` (``2 sqrt(3)``, i.e.
    ``dt <= 0.551 T``, for the paper's gamma = 1/2, beta = 1/6). With gamma = 1/2 damping
    does not move the limit; with gamma > 1/2 it raises it, so the undamped limit is safe.
    Raises :class:`NewmarkStabilityError` naming every part that fails, its highest mode
    (number and frequency), the limit and the two ways out (a shorter ``dt``, or
    ``beta = 0.25``, average acceleration, unconditionally stable).
    """
    from sstt_mj.structure.newmark import stability_limit

    limit = stability_limit(gamma, beta)
    if not np.isfinite(limit):
        return
    exp_sub, comp_sub = building.split(split_floor)
    bad, w_max = [], 0.0
    for sub in (building.entire(), exp_sub, comp_sub):
        f = sub.frequencies_hz()
        w = 2 * np.pi * f
        if w[-1] * dt > limit:
            w_max = max(w_max, w[-1])
            first = int(np.argmax(w * dt > limit)) + 1
            part = "structure" if sub.name == "entire" else "substructure"
            also = f"; modes {first}-{len(f)} exceed the limit" if first < len(f) else ""
            bad.append(f"the {sub.name} {part}'s mode {len(f)} ({f[-1]:.4g} Hz, period "
                       f"{1e3 / f[-1]:.4g} ms) has omega dt = {w[-1] * dt:.4g}{also}")
    if bad:
        raise NewmarkStabilityError(
            f"Newmark with gamma {gamma:g}, beta {beta:.4g} is stable only for omega dt <= "
            f"{limit:.4g} (dt <= {limit / (2 * np.pi):.3f} of the shortest period); at "
            f"dt = {dt * 1e3:g} ms " + "; ".join(bad) + ". Shorten integration.dt_s to "
            f"<= {limit / w_max * 1e3:.4g} ms or set integration.beta = 0.25 (average "
            "acceleration, unconditionally stable).")
