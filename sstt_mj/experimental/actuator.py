"""Actuator models of the controlled-mass system, and the interface every actuator offers.

The actuator interface
----------------------
An actuator is advanced by its rig once per physics sample ``k -> k+1``::

    force = actuator.step(command, stroke, stroke_rate)

``command`` [V]
    The valve command, held over the sample (a DAQ's analog output).
``stroke`` [m], ``stroke_rate`` [m/s]
    The piston's relative motion at the *start* of the sample: the controlled mass's
    displacement and velocity relative to the cylinder, i.e. to the separation floor ``i``
    the cylinder is mounted on (relative to the cylinder on its own slide when the MuJoCo
    rig has a flexible mount). Positive along the floors' ``+x``. The numerical twin passes
    its integrated stroke and stroke rate (updated once per structural step, so held over
    the samples of a step), the MuJoCo rig the piston joint's ``qpos`` and ``qvel``.
``force`` [N], returned
    The interface force ``f_m`` at the *end* of the sample, clamped at the force capacity:
    the force on the separation floor. The actuator pushes the controlled mass with
    ``F = -f_m`` and the floor with ``f_m`` (docs/method.md). The load cell is read in the
    same sense, so the controller's reference is the computational base shear ``R_{i+1}``.

and keeps

``force``
    The force of the last :meth:`step` (0 after :meth:`reset`) [N].
``clamped_samples``
    How many samples the force sat at the capacity.
``reset()``
    At rest: no force, no stored dynamics, ``clamped_samples = 0``.

The two models here are transfer functions and ignore the motion arguments (so the force
does not depend on how the mass moves); a physical model (oil column, valve flow,
velocity feedback) takes the same arguments and uses them.

Where there is no rig (an identification of the actuator alone, the force loop closed on
the actuator's own output), :class:`PistonAtRest` holds the piston at mid-stroke.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from sstt_mj.paper_case import FORCE_CAPACITY_N, plant_tf
from controllers.realization import StateSpaceFilter


@runtime_checkable
class Actuator(Protocol):
    """What a rig needs of its actuator (module docstring: units, senses, timing)."""

    name: str
    force: float
    clamped_samples: int

    def reset(self) -> None:
        """At rest: no force, no stored dynamics, no clamped samples."""

    def step(self, command: float, stroke: float, stroke_rate: float) -> float:
        """One physics sample: valve ``command`` [V] held over it, the piston's ``stroke``
        [m] and ``stroke_rate`` [m/s] of its start; returns ``f_m`` [N] of its end."""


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

    def step(self, command: float, stroke: float, stroke_rate: float) -> float:
        """Advance one physics sample; the force is the (delayed) command [N]."""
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

    def step(self, command: float, stroke: float, stroke_rate: float) -> float:
        """Advance one physics sample under ``command``; returns the force at its end.

        ``stroke`` and ``stroke_rate`` are not used: the transfer function has no input for
        the motion."""
        raw = self.filt.advance(self.delay(command))
        self.force = _clamp(raw, self.force_capacity)
        if self.force != raw:
            self.clamped_samples += 1
        return self.force


class PistonAtRest:
    """An actuator alone, its piston held at mid-stroke: ``step(command) -> force``.

    The plant of an identification of the actuator model by itself (no rig): every sample
    is stepped with ``stroke = stroke_rate = 0``.
    """

    def __init__(self, actuator):
        self.actuator = actuator

    @property
    def force(self) -> float:
        return self.actuator.force

    def reset(self) -> None:
        self.actuator.reset()

    def step(self, command: float) -> float:
        return self.actuator.step(command, 0.0, 0.0)


def _clamp(value: float, limit: float | None) -> float:
    if limit is None:
        return float(value)
    return float(min(max(value, -limit), limit))  # plain floats: np.clip costs ~2.5 us
