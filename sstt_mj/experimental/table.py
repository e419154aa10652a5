"""The shake-table drives of the MuJoCo rig: the force on the platen each physics sample.

A drive is a small object the rig calls once per sample, before MuJoCo integrates it::

    F_t = drive.force(table_accel, interface_force, table_lvdt)

``table_accel`` [m/s^2] is the ground acceleration the table is commanded to reach at the
end of the sample, ``interface_force`` [N] the interface force ``f_m`` the actuator applies
in that sample, ``table_lvdt`` [m] the measured table displacement of the start of the
sample. ``reset(a_g0)`` puts the drive at rest and returns the platen force to apply before
the first sample, or ``None`` when the drive applies none. Both drives read MuJoCo's state
through views into ``MjData`` that stay valid for the life of that ``MjData``.

:class:`IdealTable`
    The table force solved from the equations of motion, so that the table's acceleration
    equals the command. The table's acceleration is affine in its own force,
    ``a_t = r . (qfrc_passive - qfrc_bias + qfrc_piston) + r_t F_t`` with
    ``r = M^-1 e_table`` (``M`` is constant for a chain of parallel slides). The piston's
    forces, an end stop's constraint force included, act between the mass and the floor it
    is mounted on and never reach the table (``r_piston = 0``), so the result is exact: the
    table acceleration equals the command to round-off (measured ~1e-13 relative).
:class:`ServoTable`
    A displacement loop tuned for the rigid moving mass ``m_c`` (platen, floors and
    controlled mass)::

        F_t = m_c [omega^2 (x_g - x_t,measured) - 2 zeta omega v_t]

    which on a rigid payload is the closed loop ``x_t / x_g = omega^2 / (s^2 + 2 zeta
    omega s + omega^2)`` (``omega = 2 pi bandwidth_hz``; for ``zeta = 1/sqrt(2)`` the -3 dB
    bandwidth is ``bandwidth_hz``). ``x_g`` is the ground displacement integrated from the
    commanded acceleration by the rig's own semi-implicit Euler rule, so it is the ideal
    table's trajectory. The flexible specimen pushes back on the platen (control-structure
    interaction): the table's acceleration then differs from the ground motion.
"""

from __future__ import annotations

import numpy as np

TABLE_DRIVES = ("ideal", "servo")


class IdealTable:
    """The platen force that gives the table exactly the commanded acceleration.

    Parameters
    ----------
    mass_matrix : ndarray, shape (nv, nv)
        MuJoCo's joint-space mass matrix ``M`` (constant for parallel slides).
    table_dof, piston_dof : int
        Degrees of freedom of the table's and of the piston's slide.
    qfrc_passive, qfrc_bias : ndarray, shape (nv,)
        Views of ``MjData.qfrc_passive`` and ``MjData.qfrc_bias``.
    qfrc_applied : ndarray, shape (nv,), optional
        View of ``MjData.qfrc_applied`` when the rig applies forces there (the yielding
        stories' hysteretic forces); None: no applied forces.
    """

    name = "ideal"

    def __init__(self, mass_matrix: np.ndarray, table_dof: int, piston_dof: int,
                 qfrc_passive: np.ndarray, qfrc_bias: np.ndarray, qfrc_applied=None):
        e = np.zeros(len(mass_matrix))
        e[table_dof] = 1.0
        r = np.linalg.solve(mass_matrix, e)
        self._r_table, self._r_piston = float(r[table_dof]), float(r[piston_dof])
        # r is sparse (the table and the first story only): keep the nonzero entries
        self._r_nz = [(int(k), float(r[k])) for k in np.flatnonzero(r) if k != piston_dof]
        self._passive, self._bias, self._applied = qfrc_passive, qfrc_bias, qfrc_applied

    def reset(self, a_g0: float) -> float:
        """The platen force at rest that gives the table the acceleration ``a_g0``."""
        return self.force(a_g0, 0.0, 0.0)

    def force(self, table_accel: float, interface_force: float, table_lvdt: float) -> float:
        """Platen force [N] that gives the table the acceleration ``table_accel`` this
        sample (``table_lvdt`` is not used)."""
        passive, bias = self._passive, self._bias
        free = -self._r_piston * interface_force
        for k, rk in self._r_nz:
            free += rk * (passive[k] - bias[k])
        if self._applied is not None:
            for k, rk in self._r_nz:
                free += rk * self._applied[k]
        return (table_accel - free) / self._r_table


class ServoTable:
    """A displacement-controlled platen (second-order closed loop on a rigid payload).

    Parameters
    ----------
    moving_mass : float
        Rigid moving mass ``m_c`` [kg] the loop is tuned for (``M[table, table]``).
    bandwidth_hz, damping_ratio : float
        ``omega / 2 pi`` [Hz] and ``zeta`` [-] of the closed loop.
    timestep : float
        The rig's physics sample [s] (the integration of ``x_g``).
    qvel : ndarray
        View of ``MjData.qvel``; ``qvel[table_dof]`` is the platen's velocity.
    table_dof : int
    """

    name = "servo"

    def __init__(self, moving_mass: float, bandwidth_hz: float, damping_ratio: float,
                 timestep: float, qvel: np.ndarray, table_dof: int):
        self.moving_mass = float(moving_mass)
        w = 2 * np.pi * bandwidth_hz
        self._kp = self.moving_mass * w * w
        self._kd = self.moving_mass * 2 * damping_ratio * w
        self._h = float(timestep)
        self._qvel, self._vt = qvel, int(table_dof)
        self._xg = self._vg = 0.0

    def reset(self, a_g0: float) -> None:
        """Ground displacement and velocity back to zero; no platen force before the first
        sample (``a_g0`` is reached through the loop)."""
        self._xg = self._vg = 0.0

    def force(self, table_accel: float, interface_force: float, table_lvdt: float) -> float:
        """Platen force [N] of the displacement loop (``interface_force`` is not used)."""
        h = self._h
        self._vg += h * table_accel
        self._xg += h * self._vg
        return self._kp * (self._xg - table_lvdt) - self._kd * self._qvel[self._vt]
