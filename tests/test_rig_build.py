"""Building the rigs: from a RunConfig (assemble.build_rig) or from plain physical arguments.

The two ways give the same rig to the bit; the options' defaults are the configuration's;
the split floor is checked once, by ShearBuilding.split (and by the configuration, which
names the key).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from sstt_mj.assemble import (build_rig, building_from, mujoco_rig_arguments,  # noqa: E402
                              physics_samples)
from sstt_mj.config import ConfigError, RunConfig  # noqa: E402
from sstt_mj.experimental.actuator import IdentifiedActuator  # noqa: E402
from sstt_mj.experimental.mujoco_rig import (MuJoCoRig, MuJoCoRigOptions,  # noqa: E402
                                             build_model)
from sstt_mj.experimental.twin import NumericalTwin  # noqa: E402
from sstt_mj.motion.synthetic import default_motion  # noqa: E402
from sstt_mj.structure.building import ShearBuilding  # noqa: E402

RATE = 4000.0
MISMATCHED = {"kind": "mujoco", "table": "servo", "servo_bandwidth_hz": 12.0,
              "servo_damping_ratio": 0.6, "table_mass_kg": 700.0, "stop_stiffness_n_per_m": 2e7,
              "stop_damping_ratio": 0.3, "mount_stiffness_n_per_m": 3e6,
              "mount_damping_ratio": 0.05, "load_cell": "mount", "piston_friction_n": 5.0,
              "noise_seed": 11, "accel_noise_rms_m_s2": 0.02, "force_noise_rms_n": 1.0,
              "displacement_noise_rms_m": 2e-5}
"""Every MuJoCo-rig option away from its default (the split floor and the masses too)."""


def _config() -> RunConfig:
    return RunConfig().replace(structure={"floors": 5, "floor_mass_kg": 30.0,
                                          "first_frequency_hz": 3.0, "split_floor": 3,
                                          "damping_model": "rayleigh"},
                               cms={"mass_kg": 45.0, "stroke_limit_m": 0.05,
                                    "force_capacity_n": 2.0e4},
                               integration={"substeps": 8, "dt_s": 0.002}, rig=MISMATCHED)


def _physical_rig(actuator) -> MuJoCoRig:
    """The rig of :func:`_config`, written out as physics."""
    building = ShearBuilding(5, 30.0, 3.0, 0.05, "rayleigh")
    options = MuJoCoRigOptions(**{k: v for k, v in MISMATCHED.items() if k != "kind"})
    return MuJoCoRig(building, 3, actuator, cms_mass=45.0, stroke_limit=0.05,
                     force_capacity=2.0e4, timestep=0.002 / 8, options=options)


def _run(rig, seconds: float = 1.0) -> np.ndarray:
    """Drive a rig by hand (a 4 Hz command, the default motion on the table); every sensor
    reading of every sample, side by side."""
    ag = physics_samples(default_motion(), 1.0 / rig.physics_rate_hz, 1)
    n = int(seconds * rig.physics_rate_hz)
    rig.reset(ag[0])
    rows = []
    for k in range(n):
        rig.step(np.sin(2 * np.pi * 4.0 * k / rig.physics_rate_hz), ag[k + 1])
        s = rig.sample()
        rows.append(np.concatenate([s.u, s.v, s.a_abs, [s.table_accel, s.force, s.stroke,
                                                        s.separation_accel_true,
                                                        rig.load_cell()]]))
    return np.array(rows)


def test_mujoco_rig_from_config_and_from_physics_are_bit_identical():
    cfg = _config()
    rate = cfg.integration.substeps / cfg.integration.dt_s
    a = build_rig(cfg, building_from(cfg), IdentifiedActuator(rate, 2.0e4))
    b = _physical_rig(IdentifiedActuator(rate, 2.0e4))
    assert isinstance(a, MuJoCoRig) and a.options == b.options
    ra, rb = _run(a), _run(b)
    np.testing.assert_array_equal(ra, rb)
    assert np.all(np.isfinite(ra)) and np.ptp(ra[:, -1]) > 0
    assert a.report() == b.report()


def test_twin_from_config_and_from_physics_are_bit_identical():
    cfg = _config().replace(rig={"kind": "twin", "table": "ideal",
                                 "mount_stiffness_n_per_m": 0.0, "load_cell": "piston",
                                 "piston_friction_n": 0.0})
    rate = cfg.integration.substeps / cfg.integration.dt_s
    a = build_rig(cfg, building_from(cfg), IdentifiedActuator(rate, 2.0e4))
    sub, _ = ShearBuilding(5, 30.0, 3.0, 0.05, "rayleigh").split(3)
    b = NumericalTwin(sub, IdentifiedActuator(rate, 2.0e4), 0.002, 8, 45.0, 0.5, 1 / 6)
    assert isinstance(a, NumericalTwin)
    np.testing.assert_array_equal(_run(a), _run(b))


def test_options_defaults_are_the_configuration_defaults():
    args = mujoco_rig_arguments(RunConfig())
    assert args.pop("options") == MuJoCoRigOptions()
    assert args == {"split_floor": 2, "cms_mass": 52.7, "stroke_limit": 0.078,
                    "force_capacity": 24.5e3, "timestep": 0.001 / 4}


def test_split_floor_checked_by_the_building_and_named_by_the_configuration():
    paper = {"cms_mass": 52.7, "stroke_limit": 0.078, "force_capacity": 24.5e3,
             "timestep": 2.5e-4}
    for bad in (0, 6, 2.5):
        with pytest.raises(ValueError, match="split floor must be an integer in 1..5"):
            build_model(ShearBuilding(), bad, **paper)
    with pytest.raises(ConfigError, match="structure.split_floor"):
        RunConfig().replace(structure={"split_floor": 6})


@pytest.mark.parametrize("bad, match", [({"table": "Servo"}, "table must be one of"),
                                        ({"load_cell": "rod"}, "load_cell must be one of"),
                                        ({"load_cell": "mount"}, "needs a flexible mount")])
def test_options_refuse_what_they_cannot_build(bad, match):
    with pytest.raises(ValueError, match=match):
        MuJoCoRigOptions(**bad)
