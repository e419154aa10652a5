"""Closed-loop design numbers of the CMS force loop (controllers.design)."""

import numpy as np
import pytest

from controllers import design
from controllers.analysis import bandwidth_hz
from sstt_mj.cli import main
from sstt_mj.paper_case import CONTROL_RATE_HZ, controller_tf, plant_tf

HALF_SAMPLE_S = 0.5 / CONTROL_RATE_HZ


def _responses(f):
    T, Td, L = design.loops(plant_tf(), controller_tf("corrected"), CONTROL_RATE_HZ)
    s = 2j * np.pi * f
    return T(s), Td(s), L(s)


def test_discrete_loop_matches_continuous_up_to_30hz():
    """The 4 kHz loop (Tustin controller, ZOH plant) against the continuous loop.

    The ZOH plant is the continuous plant times a half-sample delay (0.125 ms); in the closed
    loop that open-loop phase error is multiplied by the sensitivity S = 1/(1+L). So:
    the gain agrees to 0.1 dB; the phase differs by the half-sample delay times |S| (1.35 deg
    x 1.26 = 1.7 deg at 30 Hz, where |S| > 1), i.e. within 1 deg only up to 10 Hz raw, and
    within 1 deg up to 30 Hz once the continuous loop carries the half-sample delay.
    """
    f = np.linspace(0.1, 30.0, 300)
    h, hd, L = _responses(f)
    ratio = hd / h
    assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 0.1
    dphi = np.degrees(np.angle(ratio))
    assert np.max(np.abs(dphi[f <= 10])) < 1.0
    # predicted by the half-sample delay through the sensitivity
    predicted = np.degrees(np.angle(1 + (np.exp(-2j * np.pi * f * HALF_SAMPLE_S) - 1)
                                    / (1 + L)))
    assert np.max(np.abs(dphi - predicted)) < 0.5
    # continuous loop with the ZOH half-sample delay in the plant: within 1 deg to 30 Hz
    Lh = L * np.exp(-2j * np.pi * f * HALF_SAMPLE_S)
    assert np.max(np.abs(np.degrees(np.angle(hd / (Lh / (1 + Lh)))))) < 1.0


@pytest.mark.parametrize("reading", ["corrected", "literal"])
def test_bandwidth_equals_dense_grid_search(reading):
    T, Td, _ = design.loops(plant_tf(), controller_tf(reading), CONTROL_RATE_HZ)
    for sys in (T, Td):
        f = np.linspace(1e-3, 10.0, 100_001)             # 0.1 mHz grid
        g = np.abs(sys(2j * np.pi * f))
        target = abs(sys(1e-9j)) * 10 ** (-3 / 20)
        brute = f[np.nonzero(g < target)[0][0]]
        assert bandwidth_hz(sys) == pytest.approx(brute, abs=2e-4)


def test_design_report_numbers():
    r = design.design_report(plant_tf(), controller_tf("corrected"), CONTROL_RATE_HZ)
    assert r["stable"]
    assert 7 < r["bandwidth_3db_hz"] < 9               # not the paper's 20 Hz
    assert r["delay_2p5hz_ms"] == pytest.approx(26.0, abs=0.5)
    assert r["delay_dc_ms"] > r["delay_2p5hz_ms"]
    assert abs(r["discrete"]["bandwidth_3db_hz"] - r["bandwidth_3db_hz"]) < 0.2


def test_cmd_design_writes_png(tmp_path, capsys):
    assert main(["design", "--out", str(tmp_path), "--den", "1,344,53394,795600,0"]) == 0
    png = tmp_path / "bode.png"
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    out = capsys.readouterr().out
    assert "20 Hz" in out and "user" in out
