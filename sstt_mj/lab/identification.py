"""Identification on the rig: the plants that ``sstt identify --virtual`` tests.

The identification itself (white-noise test, H1 frequency response, rational fit) is
:mod:`controllers.identification`; it drives any object with ``reset()`` and
``step(command) -> force``. This module makes those objects from the virtual lab: the
actuator model alone, or the MuJoCo rig with its table at rest (each command applied through
:meth:`ForceLoop.apply <sstt_mj.coupling.force_loop.ForceLoop.apply>`, the open loop).
"""

from __future__ import annotations

from controllers.identification import IdentificationError
from sstt_mj.assemble import build_actuator, build_rig, building_from, physics_rate_hz
from sstt_mj.config import RunConfig
from sstt_mj.coupling.force_loop import ForceLoop
from sstt_mj.experimental.actuator import IdentifiedActuator, PistonAtRest
from sstt_mj.paper_case import CONTROL_RATE_HZ


def virtual_actuator(rate_hz: float) -> PistonAtRest:
    """Eqn 3.1 alone at ``rate_hz``: the fixed-base actuator of the paper's identification."""
    return PistonAtRest(IdentifiedActuator(rate_hz))


class MuJoCoRigPlant:
    """The MuJoCo rig as a fixed-base plant: ``step(valve command [V]) -> load cell [N]``.

    The table is held at rest (ideal table, zero acceleration), the floors are as
    configured (or locked), the actuator is the rig's own (Eqn 3.1 or the hydraulic model,
    as configured, plus ``actuator.added_delay_s``).
    The load cell is read in the ``f_m`` sense, the sense of Eqn 3.1's output.
    """

    def __init__(self, rig):
        self.rig = rig
        self.force_loop = ForceLoop(rig)   # no controller: the identification drives the valve

    def reset(self) -> None:
        self.force_loop.reset(0.0)

    def step(self, command: float) -> float:
        self.force_loop.apply(command, 0.0)
        return self.rig.load_cell()


def mujoco_rig_plant(config=None, rate_hz: float = CONTROL_RATE_HZ,
                     base: str = "free") -> MuJoCoRigPlant:
    """:class:`MuJoCoRigPlant` of a configuration file (None: the paper case).

    ``base``: "free", the cylinder on floor i of the configured building (the table at
    rest), or "fixed", on a locked floor (:func:`sstt_mj.lab.force_test.fixed_base`), the
    base the paper's Eqn 3.1 was identified on.
    """
    from sstt_mj.lab.force_test import fixed_base

    if base not in ("free", "fixed"):
        raise IdentificationError(f"base must be 'free' or 'fixed', got {base!r}")
    cfg = RunConfig.load(config) if config else RunConfig()
    cfg = cfg.replace(rig={"kind": "mujoco", "table": "ideal"}, interface={"model": "cms"})
    if base == "fixed":
        cfg = fixed_base(cfg)
    phys = physics_rate_hz(cfg)
    if abs(phys - rate_hz) > 1e-9 * rate_hz:
        raise IdentificationError(f"the rig runs at {phys:g} Hz, not --rate {rate_hz:g}")
    return MuJoCoRigPlant(build_rig(cfg, building_from(cfg), build_actuator(cfg)))
