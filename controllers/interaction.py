"""Compensation of the natural velocity feedback of a hydraulic actuator on a moving floor.

A hydraulic cylinder bolted to floor i makes force from oil pressure, and the pressure
follows the balance of the valve's flow and the flow the piston's motion *relative to the
cylinder* takes. When the floor moves at ``v_i`` the piston's relative velocity changes by
``-v_i`` with the mass's motion unchanged, so the chambers see an extra flow ``A v_i``
that the fixed-base identification never saw: the natural velocity feedback (Dyke et al.
1995). :class:`FloorVelocityCompensation` adds to the force controller's valve command the
command that makes the valve deliver that flow back::

    u = C(reference - force) + g v_i,      g = -1 / v_nl

``v_nl`` is the no-load piston velocity per unit command (flow gain times valve gain over
the piston area: ``K_q k_v / A``), which a lab measures directly (the free piston's steady
velocity per volt of a small open-loop step) or takes from the valve's rating. With ``g``
exact and the valve fast against the floor's motion, the force loop on the moving floor
behaves as it did on the fixed base.

``floor_velocity`` is a callable returning floor i's absolute velocity [m/s] as measured
(on a real rig: the table's velocity plus the floor's velocity relative to it from a
velocity transducer or a differentiated LVDT). No imports from ``sstt_mj``: the class is a
controller like the others and runs unchanged wherever ``step(reference, measurement)``
is called.
"""

from __future__ import annotations

import math


class FloorVelocityCompensation:
    """A force controller plus the floor-velocity term ``gain * floor_velocity()``, and
    optionally the guides' friction fed forward into its reference.

    The guides' friction (``friction_n_s_m``, ``b``): a mass on guides fixed to floor i
    loses ``b v_rel`` to them, outside the rod's load cell, so floor i takes the rod force
    plus ``b v_rel`` while the controller sees only the rod. Tracking ``reference - b
    v_rel`` (``v_rel`` the measured stroke rate, ``f_m`` sense) puts the reference itself
    on the floor.

    Parameters
    ----------
    controller : object
        ``reset()`` and ``step(reference, measurement) -> command`` (e.g.
        :class:`~controllers.force_controller.ForceController`).
    gain : float
        ``g`` [command unit per m/s]; ``-1 / v_nl`` compensates the natural velocity
        feedback exactly (module docstring).
    floor_velocity : callable() -> float
        The measured absolute velocity of the floor that carries the cylinder [m/s].
    command_limit : float or None
        Symmetric clamp on the summed command [command unit]; None for none. Samples
        clamped here add to ``saturated_samples``.
    friction_n_s_m : float
        ``b`` of the guides [N s/m]; 0 for none.
    stroke_rate : callable() -> float or None
        The measured piston velocity relative to the cylinder [m/s] (needed when
        ``friction_n_s_m`` is not 0).
    """

    def __init__(self, controller, gain: float, floor_velocity, command_limit=None,
                 friction_n_s_m: float = 0.0, stroke_rate=None):
        if not math.isfinite(gain):
            raise ValueError(f"gain must be finite, got {gain!r}")
        if not (math.isfinite(friction_n_s_m) and friction_n_s_m >= 0):
            raise ValueError(f"friction_n_s_m must be finite and >= 0, got {friction_n_s_m!r}")
        if friction_n_s_m and stroke_rate is None:
            raise ValueError("friction_n_s_m needs stroke_rate")
        self.friction, self.stroke_rate = float(friction_n_s_m), stroke_rate
        if command_limit is not None and not command_limit > 0:
            raise ValueError(f"command_limit must be > 0 or None, got {command_limit!r}")
        self.controller, self.gain = controller, float(gain)
        self.floor_velocity, self.command_limit = floor_velocity, command_limit
        self.name = f"{getattr(controller, 'name', 'controller')} + floor-velocity " \
                    f"compensation ({self.gain:.4g} per m/s)"
        if self.friction:
            self.name += f" + guide friction fed forward ({self.friction:.4g} N s/m)"
        self._clamped = 0

    @property
    def saturated_samples(self) -> int:
        return int(getattr(self.controller, "saturated_samples", 0)) + self._clamped

    @property
    def rate_hz(self):
        return getattr(self.controller, "rate_hz", None)

    def reset(self) -> None:
        self.controller.reset()
        self._clamped = 0

    def step(self, reference: float, measurement: float) -> float:
        if self.friction:
            reference -= self.friction * self.stroke_rate()
        u = self.controller.step(reference, measurement) + self.gain * self.floor_velocity()
        lim = self.command_limit
        if lim is not None and (u > lim or u < -lim):
            self._clamped += 1
            u = lim if u > 0 else -lim
        return u


def no_load_velocity_gain(flow_gain_m3_s: float, valve_gain_per_command: float,
                          piston_area_m2: float) -> float:
    """``v_nl = K_q k_v / A`` [m/s per command unit]: the free piston's steady velocity per
    unit command (valve fully open at ``1 / k_v``, no load, no friction)."""
    for name, value in (("flow_gain_m3_s", flow_gain_m3_s),
                        ("valve_gain_per_command", valve_gain_per_command),
                        ("piston_area_m2", piston_area_m2)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return flow_gain_m3_s * valve_gain_per_command / piston_area_m2
