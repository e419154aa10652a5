"""Identification on the MuJoCo rig with the hydraulic actuator: on a locked floor the
white-noise test finds Eqn 3.1 again (the model was fitted to it), on the free floor it
finds a different plant."""

from __future__ import annotations

import pytest

from controllers.identification import identify, white_noise_test
from sstt_mj.lab.identification import mujoco_rig_plant
from sstt_mj.paper_case import plant_tf

CONFIG = """[rig]
kind = "mujoco"
[actuator]
model = "hydraulic"
"""


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    path = tmp_path_factory.mktemp("hyd") / "hydraulic.toml"
    path.write_text(CONFIG)
    return path


def frf_errors(config, base, duration=8.0):
    plant = mujoco_rig_plant(config, 4000.0, base)
    x, y = white_noise_test(plant, duration, 4000.0, rms_v=1.0, seed=0)
    r = identify(x, y, 4000.0, orders=(2, 6), lead_samples=0.5, reference=plant_tf())
    return r["frf_vs_reference"]


def test_on_a_locked_floor_the_identification_finds_eqn_3_1(config):
    e = frf_errors(config, "fixed")
    for f in (5.0, 10.0, 20.0, 40.0):
        # tolerances: the fit's residual against Eqn 3.1 over 2-50 Hz (0.47 dB, 4.4 deg,
        # docs/hydraulics.md) plus the H1 estimate's scatter from 8 s of noise (about
        # 0.1 dB, 1 deg at these bins)
        assert abs(e[f]["gain_error_db"]) < 0.6, f
        assert abs(e[f]["phase_error_deg"]) < 5.5, f


def test_on_the_free_floor_the_identified_plant_is_another(config):
    e = frf_errors(config, "free")
    # the floor's motion enters the force (the natural velocity feedback): far beyond the
    # locked floor's 0.6 dB / 5.5 deg near the floors' and the interaction's modes
    assert abs(e[5.0]["phase_error_deg"]) > 45.0
    assert max(abs(e[f]["gain_error_db"]) for f in (10.0, 20.0, 40.0)) > 3.0


def test_a_bad_base_is_refused(config):
    from controllers.identification import IdentificationError

    with pytest.raises(IdentificationError, match="base"):
        mujoco_rig_plant(config, 4000.0, "moving")
