"""Actuator models of the controlled-mass system: valve command in, force on the mass out.

Sign convention (docs/method.md): the actuator pushes the mass with force ``F``; the floor
receives ``-F``. Everything in sstt_mj reports the *interface force* ``f_m = -F``, the
force on the separation floor, which must equal the computational base shear ``R_{i+1}``.
The load cell is read in that same sense, so the controller's reference is ``R_{i+1}``.
"""

from __future__ import annotations

import numpy as np

from sstt_mj.paper_case import FORCE_CAPACITY_N, plant_tf
from controllers.realization import StateSpaceFilter


class CommandDelay:
    """A pure delay of ``samples`` physics samples on the valve command (ring buffer)."""

    def __init__(self, samples: int):
        if samples < 0:
            raise ValueError(f"delay must be >= 0 samples, got {samples}")
        self.buf = np.zeros(max(int(samples), 1))
        self.samples, self.k = int(samples), 0

    def reset(self) -> None:
        self.buf[:] = 0.0
        self.k = 0

    def __call__(self, command: float) -> float:
        if self.samples == 0:
            return command
        out = self.buf[self.k]
        self.buf[self.k] = command
        self.k = (self.k + 1) % self.samples
        return float(out)


class IdealActuator:
    """A perfect force source: the interface force is the command, at once."""

    name = "ideal"

    def __init__(self, force_capacity: float | None = None, delay_samples: int = 0):
        self.force_capacity = force_capacity
        self.delay = CommandDelay(delay_samples)
        self.force = 0.0
        self.clamped_samples = 0

    def reset(self) -> None:
        self.force = 0.0
        self.delay.reset()
        self.clamped_samples = 0

    def step(self, command: float) -> float:
        raw = self.delay(command)
        self.force = _clamp(raw, self.force_capacity)
        if self.force != raw:
            self.clamped_samples += 1
        return self.force


class IdentifiedActuator:
    """Eqn 3.1 (valve command to measured force) as a balanced ZOH state space.

    The valve command is held over each physics sample (a DAQ's analog output), hence the
    zero-order-hold discretisation. The output is clamped at the dynamic force capacity.

    Parameters
    ----------
    rate_hz : float
        Physics rate (4 kHz in the paper's rig).
    force_capacity : float or None
        Clamp [N] (24.5 kN for the 911D); ``None`` for none.
    plant : python-control LTI, optional
        Another identified plant (e.g. from `sstt identify`).
    delay_samples : int
        Extra pure delay of the command in physics samples (a plant mismatch).
    """

    name = "identified"

    def __init__(self, rate_hz: float, force_capacity: float | None = FORCE_CAPACITY_N,
                 plant=None, delay_samples: int = 0):
        self.filt = StateSpaceFilter.from_lti(plant_tf() if plant is None else plant,
                                              rate_hz, method="zoh")
        if abs(self.filt.D) > 0:
            raise ValueError("the actuator model must be strictly proper")
        self.force_capacity = force_capacity
        self.delay = CommandDelay(delay_samples)
        self.force = 0.0
        self.clamped_samples = 0

    def reset(self) -> None:
        self.filt.reset()
        self.delay.reset()
        self.force = 0.0
        self.clamped_samples = 0

    def step(self, command: float) -> float:
        """Advance one physics sample under ``command``; returns the force at its end."""
        raw = self.filt.advance(self.delay(command))
        self.force = _clamp(raw, self.force_capacity)
        if self.force != raw:
            self.clamped_samples += 1
        return self.force


def _clamp(value: float, limit: float | None) -> float:
    if limit is None:
        return float(value)
    return float(min(max(value, -limit), limit))  # plain floats: np.clip costs ~2.5 us
