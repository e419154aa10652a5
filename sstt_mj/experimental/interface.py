"""The rig interface: what every experimental substructure offers to the force loop.

A *rig* is whatever stands on the shake table, seen through its sensors: the numerical twin
(:mod:`sstt_mj.experimental.twin`), the MuJoCo rig (:mod:`sstt_mj.experimental.mujoco_rig`)
or a physical specimen read through a DAQ (:mod:`hardware_bridge.links`). The force loop
(:mod:`sstt_mj.coupling.force_loop`) and the coupling loop use nothing else.

Vocabulary used throughout sstt_mj: floors are numbered bottom first, ``1..i`` on the table;
floor ``i`` is the *separation floor*; its absolute acceleration is the *separation
acceleration* (``separation_accel``), the acceleration that drives the computational floors
(compatibility condition 2 of ``docs/method.md``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(slots=True)
class RigSample:
    """What a rig's sensors show now (read it, do not change it: not frozen only because a
    frozen dataclass costs 0.7 us more to make, once per structural step).

    Attributes
    ----------
    u, v : ndarray, shape (i,)
        Floors' displacement and velocity relative to the table [m, m/s].
    a_abs : ndarray, shape (i,)
        Floors' absolute accelerations as measured [m/s^2] (accelerometers, with their
        noise where a rig has it).
    table_accel : float
        The table's acceleration as measured [m/s^2].
    force : float
        The load cell: interface force on the separation floor ``f_m`` [N].
    stroke : float
        The piston stroke, controlled mass relative to the separation floor [m].
    separation_accel_true : float
        The separation floor's absolute acceleration without sensor noise [m/s^2]: what
        compatibility condition 2 compares the computational floors' drive with. A physical
        rig has no better value than its accelerometer and reports that.
    """

    u: np.ndarray
    v: np.ndarray
    a_abs: np.ndarray
    table_accel: float
    force: float
    stroke: float
    separation_accel_true: float

    @property
    def separation_accel(self) -> float:
        """The separation floor's measured absolute acceleration [m/s^2] (``a_abs[-1]``)."""
        return float(self.a_abs[-1])


@runtime_checkable
class Rig(Protocol):
    """The experimental substructure behind the force loop.

    ``physics_rate_hz`` is the rate of :meth:`step`; ``n_floors`` the floors on the table;
    ``cms_mass`` the controlled mass [kg]; ``actuator`` the part that turns the valve command
    into force (:mod:`sstt_mj.experimental.actuator`), with its ``clamped_samples`` count.
    """

    name: str
    physics_rate_hz: float
    n_floors: int
    cms_mass: float
    actuator: object

    def reset(self, a_g0: float = 0.0) -> None:
        """At rest, the table accelerating at ``a_g0`` [m/s^2]."""

    def load_cell(self) -> float:
        """Measured interface force on the separation floor [N] (the controller's feedback)."""

    def step(self, command: float, table_accel: float) -> None:
        """Advance one physics sample under valve ``command`` while the table is driven
        towards the acceleration ``table_accel`` [m/s^2] of the end of the sample."""

    def sample(self) -> RigSample:
        """The sensors now (see :class:`RigSample`)."""
