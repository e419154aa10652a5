"""The force test with the cylinder on a fixed base, on the free floor and on a shaken
building: the transfer function cannot tell them apart, the hydraulic actuator can."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from sstt_mj import assemble
from sstt_mj.config import RunConfig
from sstt_mj.experimental.hydraulic import linearized
from sstt_mj.lab.force_test import fixed_base, run_force_test, shaking
from sstt_mj.lab.interaction import analyse

HYDRAULIC = RunConfig().replace(rig={"kind": "mujoco"}, actuator={"model": "hydraulic"})
SHORT = {"duration_s": 3.0, "steady_from_s": 1.0}


def test_the_transfer_function_is_deaf_to_the_base():
    cfg = RunConfig().replace(rig={"kind": "mujoco"})
    shake = shaking(cfg.replace(motion={"target_pga_g": 0.1, "highpass_hz": 0.5}), 3.0)
    forces = [run_force_test(cfg, base=b, table_accel=shake if b == "shaken" else None,
                             **SHORT)["force"] for b in ("fixed", "free", "shaken")]
    assert np.array_equal(forces[0], forces[1]) and np.array_equal(forces[0], forces[2])


def test_the_fixed_base_locks_the_floor():
    b = assemble.building_from(fixed_base(RunConfig()))
    ref = assemble.building_from(RunConfig())
    assert np.allclose(b.natural_frequencies_hz, ref.natural_frequencies_hz, rtol=1e-12)
    assert np.allclose(b.masses, 1e6 * ref.masses)


def test_hydraulic_on_a_fixed_base_tracks_as_its_linearised_closed_loop():
    res = run_force_test(HYDRAULIC, base="fixed", **SHORT)
    m = res["summary"]["measured"]
    p = assemble.hydraulic_parameters(HYDRAULIC)
    # the load cell in the rod: the pressure force less the seals (none in the fitted set)
    T = ct.feedback(ct.ss2tf(linearized(p, HYDRAULIC.cms.mass_kg, output="cell"))
                    * assemble.controller_model(HYDRAULIC), 1)
    w = 2 * np.pi * 6.0
    g = complex(T(1j * w))
    # tolerances: the 4 kHz loop lags the continuous one by about half a sample (0.27 deg at
    # 6 Hz) and the locked floor still moves by 1e-6 of the free one; amplitude within 1 %
    assert m["amplitude_ratio"] == pytest.approx(abs(g), rel=0.01)
    assert m["phase_lag_deg"] == pytest.approx(-np.degrees(np.angle(g)), abs=0.6)
    assert m["residual_rms_n"] < 0.5


def test_hydraulic_on_the_free_floor_vibrates_at_the_interaction_pole():
    res = run_force_test(HYDRAULIC, base="free", **SHORT)
    m = res["summary"]["measured"]
    pole = analyse(HYDRAULIC)["force_loop_on_free_floor"]
    assert pole["damping_ratio"] < 0.01     # on the edge: 0.15 % damped at 5.37 Hz
    # Welch segments of 2 s: 0.5 Hz bins around the pole's frequency
    assert m["residual_dominant_hz"] == pytest.approx(pole["frequency_hz"], abs=0.5)
    assert m["residual_rms_n"] > 10.0     # far above the fixed base's < 0.5 N


def test_the_floor_velocity_compensation_removes_the_vibration():
    cfg = HYDRAULIC.replace(compensator={"interaction": "floor-velocity"})
    fixed = run_force_test(cfg, base="fixed", **SHORT)["summary"]["measured"]
    free = run_force_test(cfg, base="free", **SHORT)["summary"]["measured"]
    assert free["residual_rms_n"] < 1.0
    # on the locked floor the compensation has next to no velocity to feed back (the floor
    # moves 1e-6 of the free one): the same test to 1e-4
    plain = run_force_test(HYDRAULIC, base="fixed", **SHORT)["summary"]["measured"]
    assert fixed["amplitude_ratio"] == pytest.approx(plain["amplitude_ratio"], rel=1e-4)
    assert fixed["phase_lag_deg"] == pytest.approx(plain["phase_lag_deg"], rel=1e-4)


def test_bad_bases_are_refused():
    with pytest.raises(ValueError, match="base"):
        run_force_test(HYDRAULIC, base="moving", **SHORT)
    with pytest.raises(ValueError, match="table_accel"):
        run_force_test(HYDRAULIC, base="shaken", **SHORT)


def test_the_command_line_runs_the_force_test_on_a_shaken_base(tmp_path, capsys):
    import json
    from pathlib import Path

    from sstt_mj.cli import main

    example = Path(__file__).resolve().parents[1] / "examples" / "force_test_shaken.toml"
    out = tmp_path / "ft"
    assert main(["force-test", "--config", str(example), "--base", "shaken", "--duration",
                 "2", "--interaction", "floor-velocity", "--out", str(out)]) == 0
    s = json.loads((out / "force_test.json").read_text())
    assert s["base"] == "shaken" and s["actuator"] == "hydraulic"
    assert s["interaction"] == "floor-velocity"
    assert "shaken base" in capsys.readouterr().out
    assert main(["force-test", "--base", "free", "--duration", "1", "--steady-from", "2",
                 "--out", str(out)]) == 2
