"""A ``dm_env`` environment over the rig and the coupling loop (dm_control ``rl.control``).

One environment step is one physics sample (4 kHz in the paper case). The action is the
valve command [V, the units of Eqn 3.1's input], bounded by ``interface.command_limit_v``
(the force loop clamps there too; :data:`COMMAND_BOUND_V` when the configuration sets no
limit); observations are what the force controller of a real rig sees: the reference force
and the measured force [N], the piston stroke [m] and the absolute accelerations of the
experimental floors [m/s^2], all float64. The reward is the negative squared tracking error
in kN^2. A controller with ``step(reference, measurement) -> command`` drives it through
:func:`act`, and the same controller object runs unchanged in
:class:`~sstt_mj.coupling.loop.CouplingLoop`. Each action goes to the rig through the
coupling loop's force loop (:meth:`sstt_mj.coupling.force_loop.ForceLoop.apply`).

The physics follows dm_control's conventions:

* On the MuJoCo rig it is :class:`RigPhysics`, a :class:`dm_control.mujoco.Physics` over the
  rig's own ``MjModel``/``MjData`` (wrapped, not copied): named indexing
  (``physics.named.data.qpos["piston"]``, ``physics.named.model.body_mass["platen"]``) and
  ``physics.render()`` (offscreen: set ``MUJOCO_GL=egl`` before MuJoCo is imported, as
  ``sstt`` does) show the rig as it runs. Its ``step`` advances the coupling loop, which
  steps MuJoCo; MuJoCo's state is never stepped behind the loop's back.
* On the numerical twin, which has no MuJoCo model, it is :class:`TwinPhysics`, a plain
  ``dm_control.rl.control.Physics`` with the same accessors.
* The episode ends when the record ends, a time limit: ``dm_env.truncation`` (discount 1),
  as dm_control's time limits do; a diverging run raises ``PhysicsError``.
"""

from __future__ import annotations

import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.mujoco import wrapper
from dm_control.rl import control
from dm_env import specs

from sstt_mj.coupling.stepped import SteppedLoop

COMMAND_BOUND_V = 1.0e4
"""Action bound when the configuration sets no valve command limit
(``interface.command_limit_v = 0``) [V]."""


class _Substructure:
    """What both physics share: the stepped coupling loop and its named accessors."""

    stepped: SteppedLoop
    _command: float

    def _advance(self, n_sub_steps: int) -> None:
        for _ in range(n_sub_steps):
            if self.stepped.done:
                return
            self.stepped.step(self._command)
        if not np.isfinite(self.stepped.measured_force()):
            raise control.PhysicsError("the measured force is not finite")

    def set_control(self, control_value) -> None:
        self._command = float(np.asarray(control_value).reshape(-1)[0])

    def time(self) -> float:
        return self.stepped.time

    def timestep(self) -> float:
        return self.stepped.dt / self.stepped.loop.substeps

    def check_divergence(self) -> None:
        if not np.isfinite(self.stepped.measured_force()):
            raise control.PhysicsError("the measured force is not finite")

    # named accessors ------------------------------------------------------------------
    def reference_force(self) -> float:
        return self.stepped.reference

    def measured_force(self) -> float:
        return self.stepped.measured_force()

    def stroke(self) -> float:
        return float(self.stepped.loop.rig.sample().stroke)

    def floor_accelerations(self) -> np.ndarray:
        return np.array(self.stepped.loop.rig.sample().a_abs, dtype=float)


class TwinPhysics(_Substructure, control.Physics):
    """dm_control Physics over a :class:`SteppedLoop` on the numerical twin."""

    def __init__(self, stepped: SteppedLoop):
        self.stepped = stepped
        self._command = 0.0

    def step(self, n_sub_steps: int = 1) -> None:
        self._advance(n_sub_steps)

    def reset(self) -> None:
        self.stepped.reset()
        self._command = 0.0

    def after_reset(self) -> None:
        pass


class RigPhysics(_Substructure, dm_mujoco.Physics):
    """A :class:`dm_control.mujoco.Physics` over the MuJoCo rig of a :class:`SteppedLoop`:
    the rig's ``MjData`` itself, so named indexing and ``render()`` show the running rig."""

    def __init__(self, stepped: SteppedLoop):
        self.stepped = stepped
        self._command = 0.0
        super().__init__(wrapper.MjData(stepped.loop.rig.data))

    def step(self, n_sub_steps: int = 1) -> None:
        self._advance(n_sub_steps)

    def reset(self, keyframe_id=None) -> None:
        self.stepped.reset()     # the rig's own reset: keyframe "home", drives at rest
        self._command = 0.0

    def after_reset(self) -> None:
        pass                     # the rig's reset leaves MjData consistent (mj_forward)


class ForceTrackingTask(control.Task):
    """Track the computational base shear with the valve command."""

    def __init__(self, command_bound: float):
        self.command_bound = float(command_bound)

    def initialize_episode(self, physics) -> None:
        pass

    def before_step(self, action, physics) -> None:
        physics.set_control(action)

    def action_spec(self, physics):
        b = self.command_bound
        return specs.BoundedArray((1,), np.float64, -b, b, name="valve_command")

    def get_observation(self, physics) -> dict:
        return {"reference_force": np.array([physics.reference_force()], dtype=np.float64),
                "measured_force": np.array([physics.measured_force()], dtype=np.float64),
                "stroke": np.array([physics.stroke()], dtype=np.float64),
                "floor_accelerations": physics.floor_accelerations()}

    def get_reward(self, physics) -> float:
        e = (physics.reference_force() - physics.measured_force()) / 1e3
        return -float(e * e)

    def get_termination(self, physics):
        """1.0 (a time limit: ``dm_env.truncation``) when the record is over, else None."""
        return 1.0 if physics.stepped.done else None


def make_environment(cfg) -> control.Environment:
    """The environment of a run configuration (its motion, rig, interface, compensator):
    on ``rig.kind = "mujoco"`` its physics is a :class:`dm_control.mujoco.Physics`."""
    from sstt_mj.assemble import build_loop, building_from, physics_samples, prepare_motion

    it = cfg.integration
    motion, _ = prepare_motion(cfg)
    loop = build_loop(cfg, building_from(cfg))
    stepped = SteppedLoop(loop, physics_samples(motion, it.dt_s, it.substeps), it.dt_s)
    physics = RigPhysics(stepped) if cfg.rig.kind == "mujoco" else TwinPhysics(stepped)
    task = ForceTrackingTask(cfg.interface.command_limit_v or COMMAND_BOUND_V)
    return control.Environment(physics, task, n_sub_steps=1)


def act(controller, observation) -> np.ndarray:
    """The action of a ``step(reference, measurement) -> command`` controller for an
    observation."""
    return np.array([controller.step(float(observation["reference_force"][0]),
                                     float(observation["measured_force"][0]))])
