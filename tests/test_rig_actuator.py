"""The actuator interface: ``step(command, stroke, stroke_rate) -> f_m``.

The transfer-function actuators ignore the piston's motion; the identified one is the ZOH
discretisation of Eqn 3.1 (checked against python-control); both rigs hand the actuator
the piston's motion of the start of each sample.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported

import control as ct  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from sstt_mj.experimental.actuator import (Actuator, IdealActuator,  # noqa: E402
                                           IdentifiedActuator, PistonAtRest)
from sstt_mj.experimental.mujoco_rig import MuJoCoRig  # noqa: E402
from sstt_mj.experimental.twin import NumericalTwin  # noqa: E402
from sstt_mj.paper_case import (CMS_MASS_KG, CONTROL_RATE_HZ, DT_S,  # noqa: E402
                                FORCE_CAPACITY_N, STROKE_LIMIT_M, SUBSTEPS, plant_tf)
from sstt_mj.structure.building import ShearBuilding  # noqa: E402

RATE = CONTROL_RATE_HZ


def _commands(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).standard_normal(n)


def _forces(actuator, commands, strokes, rates) -> np.ndarray:
    actuator.reset()
    return np.array([actuator.step(u, s, v) for u, s, v in zip(commands, strokes, rates)])


@pytest.mark.parametrize("make", [lambda: IdentifiedActuator(RATE),
                                  lambda: IdentifiedActuator(RATE, 100.0, delay_samples=3),
                                  lambda: IdealActuator(100.0, delay_samples=2)])
def test_force_does_not_depend_on_the_motion(make):
    """Same command sequence, random stroke and stroke rate (or none): the same forces to
    the bit, and the same clamp count (a 100 N clamp, which 50 V RMS reaches)."""
    u = 50.0 * _commands(4000)
    zero = np.zeros_like(u)
    rng = np.random.default_rng(1)
    a, b = make(), make()
    f0 = _forces(a, u, zero, zero)
    f1 = _forces(b, u, rng.uniform(-0.1, 0.1, len(u)), rng.normal(0.0, 2.0, len(u)))
    np.testing.assert_array_equal(f0, f1)
    assert a.clamped_samples == b.clamped_samples
    assert (a.clamped_samples > 0) == (a.force_capacity is not None and a.force_capacity < 1e3)
    assert isinstance(a, Actuator)


def test_identified_actuator_is_the_zoh_discretised_plant():
    """``step(u_k)`` returns the force of the end of sample k, ``y[k+1]`` of the ZOH
    discretisation of Eqn 3.1 under the input sequence ``u`` (python-control's
    forced_response). The actuator's balanced realisation and python-control's state space
    of the transfer function differ only by round-off, measured 5e-11 of the peak force:
    tolerance 1e-9 of it. 1 V RMS stays far below the 24.5 kN clamp (none clamped)."""
    u = _commands(8000)
    act = IdentifiedActuator(RATE)
    f = _forces(act, u, np.zeros_like(u), np.zeros_like(u))
    Pd = ct.sample_system(ct.ss(plant_tf()), 1.0 / RATE, "zoh")
    y = np.asarray(ct.forced_response(Pd, U=u).outputs).ravel()
    assert act.clamped_samples == 0
    np.testing.assert_allclose(f[:-1], y[1:], rtol=0, atol=1e-9 * np.max(np.abs(y)))
    assert act.force == f[-1]
    act.reset()
    assert act.force == 0.0 and act.clamped_samples == 0


def test_piston_at_rest_is_the_actuator_with_zero_motion():
    u = _commands(1000, seed=3)
    held = PistonAtRest(IdentifiedActuator(RATE))
    held.reset()
    got = np.array([held.step(x) for x in u])
    ref = _forces(IdentifiedActuator(RATE), u, np.zeros_like(u), np.zeros_like(u))
    np.testing.assert_array_equal(got, ref)
    assert held.force == ref[-1]


class _Recording:
    """An IdentifiedActuator that records the motion each rig hands it."""

    name = "recording"

    def __init__(self):
        self.inner, self.motion = IdentifiedActuator(RATE), []

    @property
    def force(self):
        return self.inner.force

    @force.setter
    def force(self, value):
        self.inner.force = value

    @property
    def clamped_samples(self):
        return self.inner.clamped_samples

    def reset(self):
        self.inner.reset()
        self.motion.clear()

    def step(self, command, stroke, stroke_rate):
        self.motion.append((stroke, stroke_rate))
        return self.inner.step(command, stroke, stroke_rate)


def test_mujoco_rig_hands_the_actuator_the_piston_joint_of_the_sample_start():
    """MuJoCo: the piston joint's qpos and qvel just before each sample, to the bit; the
    sense is the stroke's (the piston LVDT reads the same joint)."""
    act = _Recording()
    rig = MuJoCoRig(ShearBuilding(), 2, act, cms_mass=CMS_MASS_KG, stroke_limit=STROKE_LIMIT_M,
                    force_capacity=FORCE_CAPACITY_N, timestep=DT_S / SUBSTEPS)
    jp = rig.model.joint("piston")
    q, v = int(jp.qposadr[0]), int(jp.dofadr[0])
    rig.reset(0.0)
    expect = []
    for k in range(2000):
        expect.append((rig.data.qpos[q], rig.data.qvel[v]))
        assert rig.sample().stroke == rig.data.qpos[q]   # noise-free LVDT: the same number
        rig.step(2.0 * np.sin(2 * np.pi * 6.0 * k / RATE), 0.0)
    assert act.motion == expect
    assert np.ptp([s for s, _ in expect]) > 1e-4   # the piston did move


def test_twin_hands_the_actuator_its_stroke_of_the_step_start():
    """Twin: its integrated stroke and stroke rate of the start of the structural step,
    held over the step's samples."""
    act = _Recording()
    sub, _ = ShearBuilding().split(2)
    twin = NumericalTwin(sub, act, DT_S, SUBSTEPS, CMS_MASS_KG)
    twin.reset(0.0)
    expect = []
    for k in range(2000):
        expect.append((twin.stroke, twin.stroke_rate))
        twin.step(2.0 * np.sin(2 * np.pi * 6.0 * k / RATE), 0.0)
    assert act.motion == expect
    strokes = [s for s, _ in expect]
    assert np.ptp(strokes) > 1e-4
    assert all(strokes[j] == strokes[j - j % SUBSTEPS] for j in range(len(strokes)))
