"""The paper's force-tracking test (Section 5, Fig. 7) on the MuJoCo rig (sstt_mj.lab.force_test).

Every test steps MuJoCo with autoreset off (rig.xml) and fails on any MuJoCo warning.
"""

import argparse
import json

import numpy as np
import pytest

from sstt_mj.config import RunConfig
from sstt_mj.cli.lab import add_force_test_parser, cmd_force_test
from sstt_mj.lab.force_test import run_force_test
from sstt_mj.experimental.mujoco_rig import mount_effective_mass

F, FREQ = 89.0, 6.0


def _run(**rig_or_itf):
    rig = {k: v for k, v in rig_or_itf.items() if k != "added_delay_s"}
    itf = {k: v for k, v in rig_or_itf.items() if k == "added_delay_s"}
    res = run_force_test(RunConfig().replace(rig=dict(rig, kind="mujoco"), interface=itf))
    s = res["summary"]
    assert s["mujoco_warnings"] == {} and s["end_stop_hits"] == 0
    assert s["force_clamped_samples"] == 0
    return res


@pytest.fixture(scope="module")
def clean():
    return _run()


def test_tracking_equals_the_analytical_closed_loop(clean):
    """No mismatch: the load cell's 6 Hz amplitude ratio and phase lag are the 4 kHz
    closed loop's (the rig samples exactly that loop: 1e-4 and 0.01 deg, the leftover of
    the slowest closed-loop pole's transient, exp(-8.4 * 1 s), in the fit), and the
    continuous loop's within the ZOH's half-sample delay (0.125 ms = 0.27 deg at 6 Hz in
    the open loop, times |S| < 1 here; measured 0.13 deg, 0.002): 0.3 deg, 0.005."""
    s = clean["summary"]
    m, d, c = s["measured"], s["analytical"]["discrete"], s["analytical"]["continuous"]
    assert m["amplitude_ratio"] == pytest.approx(d["amplitude_ratio"], rel=1e-4)
    assert m["phase_lag_deg"] == pytest.approx(d["phase_lag_deg"], abs=0.01)
    assert m["amplitude_ratio"] == pytest.approx(c["amplitude_ratio"], abs=0.005)
    assert m["phase_lag_deg"] == pytest.approx(c["phase_lag_deg"], abs=0.3)
    assert m["residual_rms_n"] < 1e-3 * F
    # rigid mount: the slab receives the load cell's force
    np.testing.assert_array_equal(clean["floor_force"][1:], clean["force"][1:])


def test_mass_displacement_is_the_free_mass_closed_form(clean):
    """A sine force B sin(w t) on the free mass moves it by B / (m_a w^2) (relative to the
    table, which is at rest; Euler at 0.25 ms changes it by (w h)^2 / 12 = 7e-6). The drift
    is removed by the initial velocity (mean velocity zero over the fitted part) and a linear
    trend in the fit; the residual trend is below 0.1 mm/s. The piston stroke is larger: the
    floors move too (their fixed-table mode is at 6.4 Hz)."""
    d = clean["summary"]["displacement"]
    assert d["mass_amplitude_m"] == pytest.approx(d["free_mass_closed_form_m"], rel=2e-3)
    assert abs(d["mass_trend_m_per_s"]) < 1e-4
    assert d["stroke_amplitude_m"] > d["mass_amplitude_m"]
    assert d["peak_stroke_m"] < d["stroke_limit_m"]


def test_flexible_mount_rings_at_its_natural_frequency(clean):
    """Mount 2e6 N/m: the load cell does not see it (the actuator is a force source and the
    load cell is in line with the piston: bit-identical force), but the slab does. With seal
    friction (10 N) to excite it every half cycle, the residual of the slab's force peaks at
    the odd harmonic of 6 Hz nearest sqrt(k / m_eff) / (2 pi) = 108.7 Hz (m_eff = 5 * 30 /
    35 kg; the stories shift it by 0.08 %): within one harmonic spacing, 6 Hz."""
    k = 2.0e6
    mount = _run(mount_stiffness_n_per_m=k)
    np.testing.assert_array_equal(mount["force"], clean["force"])
    both = _run(mount_stiffness_n_per_m=k, piston_friction_n=10.0)
    fn = np.sqrt(k / mount_effective_mass(35.0)) / (2 * np.pi)
    fl = both["summary"]["floor_force"]
    assert abs(fl["residual_dominant_hz"] - fn) < FREQ
    assert fl["residual_rms_n"] > 1.0


def test_friction_adds_odd_harmonics_and_lowers_the_amplitude(clean):
    """10 N of Coulomb friction: the force reaching the mass flips by 20 N at each velocity
    reversal, a square wave at 6 Hz: the residual is dominated by the 3rd harmonic (18 Hz),
    the even harmonic between (12 Hz) stays 100 times weaker, and the 6 Hz amplitude drops."""
    fr = _run(piston_friction_n=10.0)
    m = fr["summary"]["measured"]
    assert m["residual_dominant_hz"] == pytest.approx(3 * FREQ, abs=0.5)
    f, p = fr["residual_spectrum"]
    at = lambda x: p[np.argmin(np.abs(f - x))]  # noqa: E731
    assert at(18.0) > 100 * at(12.0)
    assert m["amplitude_ratio"] < clean["summary"]["measured"]["amplitude_ratio"] - 0.02


def test_added_delay_shifts_the_phase_as_the_delayed_loop_predicts(clean):
    """1 ms of command delay sits inside the loop, so the closed-loop phase does not grow by
    360 f tau = 2.16 deg: it grows by arg(T_tau / T) of the 4 kHz loop with the delay in it
    (1.02 deg), which the rig reproduces to 0.01 deg."""
    tau = 0.001
    dl = _run(added_delay_s=tau)["summary"]
    m, a = dl["measured"], dl["analytical"]["discrete_with_delay"]
    assert m["phase_lag_deg"] == pytest.approx(a["phase_lag_deg"], abs=0.01)
    assert m["amplitude_ratio"] == pytest.approx(a["amplitude_ratio"], rel=1e-4)
    shift = m["phase_lag_deg"] - clean["summary"]["measured"]["phase_lag_deg"]
    assert 0.3 < shift < 360 * FREQ * tau - 0.5


def test_cli_writes_figure_and_summary(tmp_path, capsys):
    p = argparse.ArgumentParser()
    add_force_test_parser(p.add_subparsers())
    args = p.parse_args(["force-test", "--duration", "2", "--friction", "5",
                         "--force-noise", "0.5", "--out", str(tmp_path)])
    assert cmd_force_test(args) == 0
    out = capsys.readouterr().out
    assert "amplitude ratio" in out and "residual" in out
    s = json.loads((tmp_path / "force_test.json").read_text())
    assert s["mismatch"]["piston_friction_n"] == 5.0 and s["mujoco_warnings"] == {}
    assert (tmp_path / "force_test.png").stat().st_size > 10000


def test_a_load_cell_at_a_flexible_mount_makes_the_loop_ring():
    """The controller was designed on Eqn 3.1 (fixed base, rigid mount). Read at a flexible
    mount (2e5 N/m on the 5 kg cylinder: ~34 Hz), the feedback carries the mount's
    resonance; excited by 5 N of seal friction the measured force rings at the odd
    harmonic of 6 Hz nearest the mount (30 Hz), with about 2.7 times the residual of the
    same rig read at the piston (where friction's 18 Hz third harmonic dominates); 2x and
    24 Hz leave margin and still separate the two."""
    rig = {"kind": "mujoco", "mount_stiffness_n_per_m": 2e5, "piston_friction_n": 5.0}
    at_piston = run_force_test(RunConfig().replace(rig=rig))["summary"]["measured"]
    at_mount = run_force_test(RunConfig().replace(rig={**rig, "load_cell": "mount"})
                              )["summary"]["measured"]
    assert at_mount["residual_rms_n"] > 2 * at_piston["residual_rms_n"]
    assert at_mount["residual_dominant_hz"] >= 24.0


def test_load_cell_at_the_mount_needs_a_flexible_mount():
    with pytest.raises(ValueError, match="load_cell"):
        RunConfig().replace(rig={"kind": "mujoco", "load_cell": "mount"})
