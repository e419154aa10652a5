"""The numerical twin: the experimental floors integrated by Newmark, behind the rig
interface of :mod:`sstt_mj.experimental.interface`.

It is the paper's own experimental substructure (its numerical study): an ideal table,
the floors at the structural step, the actuator at the physics rate. It cross-checks the
MuJoCo rig and is the fast rig of sweeps.
"""

from __future__ import annotations

import numpy as np

from sstt_mj.experimental.interface import RigSample
from sstt_mj.structure.bouc_wen import newmark_for
from sstt_mj.structure.building import LinearSubstructure


class NumericalTwin:
    """The paper's own experimental substructure: floors ``1..i`` integrated by Newmark.

    The table is ideal (its acceleration is the ground motion). The floors are integrated
    at the structural step ``dt`` (the paper's method); the actuator runs at the physics
    rate, ``substeps`` samples per structural step, and the floors take the force of the
    end of the step. The controlled mass is not a degree of freedom of the floors' model:
    its stroke is integrated from its absolute acceleration ``-f_m / m_a`` minus floor i's
    absolute acceleration (trapezoidal rule, exact for the piecewise-linear samples) once
    per structural step; the actuator is stepped with the stroke and stroke rate of the
    start of the structural step.

    Parameters
    ----------
    sub : LinearSubstructure
        The experimental floors (from :meth:`ShearBuilding.split`): their own masses,
        story stiffnesses and dashpots, uniform or floor by floor.
    actuator : Actuator
        Turns the valve command and the piston's motion into the interface force ``f_m``
        [N] (:mod:`sstt_mj.experimental.actuator`).
    dt : float
        Structural step [s].
    substeps : int
        Physics samples per structural step (4 for 4 kHz at 1 ms).
    cms_mass : float
        Controlled mass [kg].
    gamma, beta : float
        Newmark's parameters (the paper's: 1/2, 1/6, linear acceleration).
    """

    name = "twin"

    def __init__(self, sub: LinearSubstructure, actuator, dt: float, substeps: int,
                 cms_mass: float, gamma: float = 0.5, beta: float = 1 / 6):
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        if not cms_mass > 0:
            raise ValueError(f"cms_mass must be > 0, got {cms_mass!r}")
        self.sub, self.actuator = sub, actuator
        self.dt, self.substeps, self.cms_mass = float(dt), int(substeps), float(cms_mass)
        self.physics_rate_hz = substeps / dt
        self.n_floors = sub.ndof
        nd = sub.ndof
        e_top = np.zeros(nd)
        e_top[-1] = 1.0
        # the linear Newmark (one matrix product a step) unless a story yields: then
        # Newton iterations on the Bouc-Wen stories within the step
        self.nm = newmark_for(sub, np.column_stack([sub.influence, e_top]), dt, gamma, beta)
        self.hysteretic = sub.is_yielding
        self._in = np.zeros(2)
        self.reset()

    def reset(self, a_g0: float = 0.0) -> None:
        self.actuator.reset()
        self._count = 0
        self.table_accel = float(a_g0)
        self.nm.reset(inputs0=[a_g0, 0.0])
        self.stroke = self.stroke_rate = 0.0
        self._mass_rel_accel = -self._sep_abs()

    def _sep_abs(self) -> float:
        return self.table_accel + float(self.nm.state[3 * self.n_floors - 1])

    def load_cell(self) -> float:
        return self.actuator.force

    def step(self, command: float, table_accel: float) -> None:
        force = self.actuator.step(command, self.stroke, self.stroke_rate)
        self._count += 1
        if self._count == self.substeps:
            self._structural_step(force, table_accel)

    def _structural_step(self, force: float, table_accel: float) -> None:
        self._count = 0
        self.table_accel = table_accel
        self._in[0], self._in[1] = table_accel, force
        self.nm.step(self._in)
        # stroke: s'' = -f/m_a - a_i,abs, trapezoidal rule over the step
        acc = -force / self.cms_mass - self._sep_abs()
        h, acc_sum = self.dt, self._mass_rel_accel + acc
        self.stroke += h * self.stroke_rate + h * h / 4 * acc_sum
        self.stroke_rate += h / 2 * acc_sum
        self._mass_rel_accel = acc

    def sample(self):
        nd, z = self.n_floors, self.nm.state
        a = z[2 * nd:] + self.table_accel
        return RigSample(z[:nd], z[nd:2 * nd], a, self.table_accel, self.actuator.force,
                         self.stroke, float(a[-1]))

    def affine_separation_accel(self, table_accel: float) -> tuple[float, float]:
        """``(a0, h)`` with next step's floor-i absolute acceleration ``a0 + h f`` (exact
        coupling with an ideal actuator, no lag; linear floors only)."""
        if self.hysteretic:
            raise ValueError("affine_separation_accel: the floors yield, the separation "
                             "acceleration is not affine in the force "
                             "(use trial_separation_accel)")
        nm, nd = self.nm, self.n_floors
        row = 3 * nd - 1
        a0 = float(nm.A[row] @ nm.state) + nm.B[row, 0] * table_accel + table_accel
        return a0, float(nm.B[row, 1])

    def trial_separation_accel(self, force: float, table_accel: float) -> float:
        """Floor i's absolute acceleration at the end of the next step under an
        end-of-step ``force``, the state left untouched (exact coupling with yielding
        floors: the interface force is iterated on it)."""
        state = self.nm.step(np.array([table_accel, force]), commit=False)
        return float(state[3 * self.n_floors - 1]) + table_accel

    def step_exact(self, force: float, table_accel: float) -> None:
        """One whole structural step with a known end-of-step force (ideal, no lag)."""
        self.actuator.force = force
        self._structural_step(force, table_accel)
