"""The coupling loop one physics sample at a time, for an outside agent to drive.

:meth:`CouplingLoop.run` owns the controller; here the caller provides each valve command
(a controller prototyped elsewhere, a learning agent, or the dm_env environment of
:mod:`sstt_mj.lab.environment`) and each goes to the rig through
:meth:`ForceLoop.apply <sstt_mj.coupling.force_loop.ForceLoop.apply>`. Everything else is
the loop's own machinery (``begin``, ``reference``, ``finish_step``), so a command sequence
that equals the loop's controller output reproduces :meth:`CouplingLoop.run` exactly.
"""

from __future__ import annotations

import numpy as np

from sstt_mj.coupling.loop import CouplingLoop, Histories


class SteppedLoop:
    """Drive a :class:`CouplingLoop` (one-step-lag coupling) sample by sample.

    Parameters
    ----------
    loop : CouplingLoop
        Its controller is not used; its rig, computational substructure and compensator are.
    ground_accel_fast : ndarray
        Ground acceleration at the physics rate (``N * substeps + 1`` samples).
    dt : float
        Structural step [s].
    """

    def __init__(self, loop: CouplingLoop, ground_accel_fast: np.ndarray, dt: float):
        if loop.delay_steps != 1:
            raise ValueError("the stepped loop runs the paper's one-step-lag coupling")
        self.loop, self.dt = loop, float(dt)
        self.ag_fast = np.asarray(ground_accel_fast, dtype=float)
        self.reset()

    def reset(self) -> None:
        self.H: Histories = self.loop.begin(self.ag_fast, self.dt)
        self.n = self.s = 0
        self.reference = self.loop.reference(self.H, 0)

    @property
    def total_samples(self) -> int:
        return (len(self.H.t) - 1) * self.loop.substeps

    @property
    def done(self) -> bool:
        return self.n >= len(self.H.t) - 1

    @property
    def time(self) -> float:
        return (self.n * self.loop.substeps + self.s) * self.dt / self.loop.substeps

    def measured_force(self) -> float:
        return self.loop.rig.load_cell()

    def step(self, command: float) -> None:
        """Apply ``command`` over one physics sample."""
        if self.done:
            raise RuntimeError("the motion is over; reset() first")
        S, H = self.loop.substeps, self.H
        k = self.n * S + self.s
        self.loop.force_loop.apply(command, self.ag_fast[k + 1],
                                   (H.reference_fast, H.command_fast, H.force_fast), k,
                                   self.reference)
        self.s += 1
        if self.s == S:
            self.loop.finish_step(H, self.n, self.reference, command)
            self.n, self.s = self.n + 1, 0
            if not self.done:
                self.reference = self.loop.reference(H, self.n)
