"""The dm_env environment driven by the paper's controller reproduces the coupling loop."""

import numpy as np

from sstt_mj import assemble
from sstt_mj.config import RunConfig
from sstt_mj.lab.environment import act, make_environment


def test_env_with_the_papers_controller_reproduces_the_coupling_loop():
    """Same controller object type, same commands, same arithmetic: the histories must be
    identical to the last bit, and the episode ends with the motion."""
    cfg = RunConfig().replace(motion={"duration_s": 2.0})
    reference = assemble.run(cfg).histories

    env = make_environment(cfg)
    physics = env.physics
    controller = assemble.build_loop(cfg, assemble.building_from(cfg)).controller
    controller.reset()
    ts = env.reset()
    rewards, steps = [], 0
    while not ts.last():
        ts = env.step(act(controller, ts.observation))
        rewards.append(ts.reward)
        steps += 1
    H = physics.stepped.H
    assert steps == len(reference.t_fast) - 1
    for name in ("u", "a_abs", "achieved_force", "base_shear", "stroke", "force_fast",
                 "command_fast"):
        np.testing.assert_array_equal(getattr(H, name), getattr(reference, name), err_msg=name)
    assert env.action_spec().shape == (1,)
    assert set(ts.observation) == {"reference_force", "measured_force", "stroke",
                                   "floor_accelerations"}
    assert ts.observation["floor_accelerations"].shape == (2,)
    # reward is the negative squared tracking error in kN^2
    np.testing.assert_allclose(-rewards[-1], ((H.reference_fast[-1] - H.force_fast[-1]) / 1e3) ** 2)
