"""Closed-loop FRF of the force loop measured on the MuJoCo rig (sstt_mj.lab.frf)."""

import argparse
import json

import numpy as np
import pytest

from sstt_mj.cli.lab import add_rig_frf_parser, cmd_rig_frf
from sstt_mj.lab.frf import REPORT_FREQUENCIES_HZ, measure


@pytest.fixture(scope="module")
def frf():
    return measure(duration_s=60.0)


def test_rig_frf_matches_the_analytical_closed_loop(frf):
    """60 s of 200 N RMS noise, table at rest, Welch 8 s segments (14 averages), 0.5-30 Hz.

    The rig is noise-free and linear, so the coherence is 1 but for leakage (> 0.999) and
    the estimate's error is the leakage of a Hann window on 8 s segments of a random
    record: random, falling with the number of averages (measured max over the band 0.52
    deg with 40 s, 0.33 deg with 60 s, at 0.875 Hz; gain 0.04 dB). Against the 4 kHz loop
    (what the rig runs): 0.1 dB, 0.75 deg. Against the continuous loop the ZOH's
    half-sample delay adds, through the sensitivity, up to 1.7 deg at 30 Hz (docs/
    controllers.md; measured 1.83 deg at 29.4 Hz): 0.2 dB, 2.5 deg.
    """
    assert frf["mujoco_warnings"] == {}
    f, H = frf["f"], frf["H"]
    band = (f >= 0.5) & (f <= 30.0)
    assert np.all(frf["coherence"][band] > 0.999)
    for name, gain, phase in (("Td", 0.1, 0.75), ("T", 0.2, 2.5)):
        q = H[band] / frf[name][band]
        assert np.max(np.abs(20 * np.log10(np.abs(q)))) < gain, name
        assert np.max(np.abs(np.degrees(np.angle(q)))) < phase, name
    assert set(frf["errors"]) == set(REPORT_FREQUENCIES_HZ)


def test_cli_writes_bode_and_errors(tmp_path, capsys):
    p = argparse.ArgumentParser()
    add_rig_frf_parser(p.add_subparsers())
    assert cmd_rig_frf(p.parse_args(["rig-frf", "--duration", "10", "--out", str(tmp_path)])) == 0
    out = capsys.readouterr().out
    assert "vs 4 kHz loop" in out and "    30" in out
    data = json.loads((tmp_path / "rig_frf.json").read_text())
    assert set(data["errors"]) == {str(f) for f in REPORT_FREQUENCIES_HZ}
    assert (tmp_path / "rig_frf.png").stat().st_size > 10000
