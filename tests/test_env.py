"""The dm_env environment: driven by the paper's controller it reproduces the coupling loop
bit for bit (twin and MuJoCo rig), its physics follows dm_control's conventions (a
``dm_control.mujoco.Physics`` with named indexing and ``render()`` on the MuJoCo rig,
discount 1 at the record's end), and it passes dm_env's own conformance tests."""

import os
import unittest

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: offscreen rendering

import dm_env  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from dm_control import mujoco as dm_mujoco  # noqa: E402
from dm_env import test_utils  # noqa: E402

from sstt_mj import assemble  # noqa: E402
from sstt_mj.config import RunConfig  # noqa: E402
from sstt_mj.lab.environment import act, make_environment  # noqa: E402


def _episode(cfg):
    """Run the environment through one episode with the configured controller."""
    env = make_environment(cfg)
    controller = assemble.build_loop(cfg, assemble.building_from(cfg)).controller
    controller.reset()
    ts = env.reset()
    steps, rewards = 0, []
    while not ts.last():
        ts = env.step(act(controller, ts.observation))
        rewards.append(ts.reward)
        steps += 1
    return env, ts, steps, rewards


@pytest.mark.parametrize("rig", ["twin", "mujoco"])
def test_env_with_the_papers_controller_reproduces_the_coupling_loop(rig):
    """Same controller object type, same commands, same arithmetic: the histories must be
    identical to the last bit, and the episode ends with the motion as a time limit
    (dm_env's truncation: discount 1)."""
    cfg = RunConfig().replace(motion={"duration_s": 2.0 if rig == "twin" else 0.5, "pga_of": "record"},
                              rig={"kind": rig})
    reference = assemble.run(cfg).histories
    env, ts, steps, rewards = _episode(cfg)
    H = env.physics.stepped.H
    assert steps == len(reference.t_fast) - 1
    for name in ("u", "a_abs", "achieved_force", "base_shear", "stroke", "force_fast",
                 "command_fast"):
        np.testing.assert_array_equal(getattr(H, name), getattr(reference, name), err_msg=name)
    assert ts.step_type == dm_env.StepType.LAST and ts.discount == 1.0
    assert env.action_spec().shape == (1,)
    assert set(ts.observation) == {"reference_force", "measured_force", "stroke",
                                   "floor_accelerations"}
    assert ts.observation["floor_accelerations"].shape == (2,)
    # reward is the negative squared tracking error in kN^2
    np.testing.assert_allclose(-rewards[-1], ((H.reference_fast[-1] - H.force_fast[-1]) / 1e3) ** 2)


def test_the_action_bound_is_the_configured_valve_command_limit():
    """The action spec follows interface.command_limit_v (default 500 V), the force loop's
    own clamp."""
    cfg = RunConfig().replace(motion={"duration_s": 0.05, "pga_of": "record"})
    assert make_environment(cfg).action_spec().maximum == cfg.interface.command_limit_v
    low = make_environment(cfg.replace(interface={"command_limit_v": 7.5})).action_spec()
    assert (low.minimum, low.maximum) == (-7.5, 7.5)


def test_the_mujoco_physics_is_dm_controls_with_named_indexing_and_render():
    """On the MuJoCo rig the physics is a dm_control.mujoco.Physics over the rig's own
    MjData: named indexing reads the state the loop advanced (the piston joint equals the
    stroke the observation reports, noise-free rig: exactly), the physics' clock is
    MuJoCo's, and render() draws the rig offscreen."""
    cfg = RunConfig().replace(motion={"duration_s": 0.2, "pga_of": "record"}, rig={"kind": "mujoco"})
    env, ts, steps, _ = _episode(cfg)
    physics = env.physics
    assert isinstance(physics, dm_mujoco.Physics)
    rig = physics.stepped.loop.rig
    assert physics.data.ptr is rig.data and physics.model.ptr is rig.model
    assert physics.named.data.qpos["piston"][0] == ts.observation["stroke"][0] != 0.0
    assert physics.named.data.qpos["table_x"][0] == rig.data.joint("table_x").qpos[0]
    # MuJoCo's clock advanced once per physics sample (sums of h: round-off only)
    assert physics.data.time == pytest.approx(steps * physics.timestep(), rel=1e-12)
    image = physics.render(height=96, width=128)
    assert image.shape == (96, 128, 3) and image.dtype == np.uint8 and image.std() > 1


def _conformance_case(rig):
    class Case(test_utils.EnvironmentTestMixin, unittest.TestCase):
        """dm_env's own checks (specs, FIRST/MID/LAST, rewards, discounts, observations
        against their specs) over a 0.05 s episode, run to its end and past it."""

        def make_object_under_test(self):
            return make_environment(RunConfig().replace(motion={"duration_s": 0.05, "pga_of": "record"},
                                                        rig={"kind": rig}))

        def make_action_sequence(self):
            for _ in range(self.environment.physics.stepped.total_samples + 5):
                yield np.zeros(1)

    Case.__name__ = Case.__qualname__ = f"TestDmEnvConformance_{rig}"
    return Case


TestDmEnvConformanceTwin = _conformance_case("twin")
TestDmEnvConformanceMuJoCo = _conformance_case("mujoco")
