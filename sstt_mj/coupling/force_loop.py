"""The 4 kHz force loop: the one place where a controller drives a rig.

Per physics sample (``1 / rig.physics_rate_hz``, 4 kHz in the paper)::

    y = rig.load_cell()                    measured interface force f_m
    u = controller.step(reference, y)      valve command (Eqn 3.2)
    refuse u if check(u, u_previous)       optional: the real-time target's command limits
    rig.step(u, table_accel)               actuator (Eqn 3.1) and rig advanced one sample

:class:`ForceLoop` is used by every part that runs this loop: the coupling loop
(:mod:`sstt_mj.coupling.loop`), the sample-by-sample loop (:mod:`sstt_mj.coupling.stepped`,
through :meth:`ForceLoop.apply`), the real-time target of the hardware bridge
(:mod:`hardware_bridge.target`) and the experiments on the rig (:mod:`sstt_mj.lab`). So they
run the same arithmetic in the same order and reproduce each other to the bit.

Compiled: :meth:`sstt_mj.coupling.loop.CouplingLoop.run` runs these samples as one
numba-compiled call per structural step where :mod:`sstt_mj.coupling.compiled` covers the
parts (the same operations in the same order: the same numbers to the bit); this class is
the reference it is tested against, and what every other caller runs.

Records: a caller that wants the fast histories passes ``record = (reference, command,
force)``, three arrays; sample ``j`` of a call with ``at = k`` writes index ``k + j + 1``
(the values of the sample that ends at ``t_{k+j+1}``: the reference and command held over
it, the load cell at its end).
"""

from __future__ import annotations


class CommandRefused(RuntimeError):
    """The command check refused a valve command; it was not applied.

    ``reason`` is the check's text, ``command`` the refused value, ``samples`` how many
    samples of the call ran before it.
    """

    def __init__(self, reason: str, command: float, samples: int):
        super().__init__(reason)
        self.reason, self.command, self.samples = reason, command, samples


class ForceLoop:
    """A controller closing the force loop around a rig, one physics sample at a time.

    Parameters
    ----------
    rig : :class:`sstt_mj.experimental.interface.Rig`
        Only ``reset``, ``load_cell`` and ``step`` are used.
    controller : object or None
        ``reset()`` and ``step(reference, measurement) -> command``; ``None`` for a loop
        whose commands all come from outside (:meth:`apply`).
    check : callable(command, previous_command) -> str or None, or None
        Called with every command :meth:`step` computes, before the valve; a non-empty
        string refuses it (:class:`CommandRefused`). ``None``: no check.

    Attributes
    ----------
    command : float
        The last valve command applied [V] (0 after :meth:`reset`).
    table_accel : float
        The table's acceleration target of the last sample applied [m/s^2].
    """

    def __init__(self, rig, controller=None, check=None):
        self.rig, self.controller, self.check = rig, controller, check
        self.command, self.table_accel = 0.0, 0.0

    def reset(self, a_g0: float = 0.0) -> None:
        """Rig at rest with the table accelerating at ``a_g0`` [m/s^2]; controller reset."""
        self.rig.reset(a_g0)
        if self.controller is not None:
            self.controller.reset()
        self.command, self.table_accel = 0.0, float(a_g0)

    def step(self, reference: float, table_accels, record=None, at: int = 0) -> float:
        """Hold ``reference`` [N] over one sample per entry of ``table_accels`` (the table's
        acceleration targets at the ends of the samples [m/s^2]); returns the last command.

        ``record``: see the module docstring. Raises :class:`CommandRefused` (the refused
        command not applied, the samples before it applied) when ``check`` refuses one.
        """
        # bound methods and locals, and one loop per case without tests inside: this runs
        # 360 000 times in a 90 s paper case
        ctrl_step, rig_step, load_cell = self.controller.step, self.rig.step, self.rig.load_cell
        if self.check is not None:
            return self._step_checked(reference, table_accels, record, at)
        if not table_accels:
            return self.command
        if record is None:
            for a_next in table_accels:
                v = ctrl_step(reference, load_cell())
                rig_step(v, a_next)
        else:
            ref_rec, cmd_rec, force_rec = record
            k = at
            for a_next in table_accels:
                v = ctrl_step(reference, load_cell())
                rig_step(v, a_next)
                k += 1
                ref_rec[k] = reference
                cmd_rec[k] = v
                force_rec[k] = load_cell()
        self.command, self.table_accel = v, a_next
        return v

    def _step_checked(self, reference, table_accels, record, at) -> float:
        """:meth:`step` with ``check`` called on every command before the valve."""
        ctrl_step, rig_step, load_cell = self.controller.step, self.rig.step, self.rig.load_cell
        check = self.check
        u, a = self.command, self.table_accel
        k = at
        if record is not None:
            ref_rec, cmd_rec, force_rec = record
        try:
            for a_next in table_accels:
                v = ctrl_step(reference, load_cell())
                why = check(v, u)
                if why:
                    raise CommandRefused(why, v, k - at)
                rig_step(v, a_next)
                u, a = v, a_next
                k += 1
                if record is not None:
                    ref_rec[k] = reference
                    cmd_rec[k] = v
                    force_rec[k] = load_cell()
        finally:
            self.command, self.table_accel = u, a
        return u

    def apply(self, command: float, table_accel: float, record=None, at: int = 0,
              reference: float = 0.0) -> None:
        """One physics sample under an externally given valve ``command`` (no controller,
        no check): an agent's action, a plant identification's input, a target's ramp to
        zero. ``reference`` only goes into ``record`` (written at ``at + 1``)."""
        self.rig.step(command, table_accel)
        self.command, self.table_accel = command, table_accel
        if record is not None:
            record[0][at + 1] = reference
            record[1][at + 1] = command
            record[2][at + 1] = self.rig.load_cell()
