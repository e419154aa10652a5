"""The `sstt` command line: a run folder holds everything, and its config repeats the run."""

import json
import subprocess
import sys

import numpy as np
import pytest

from sstt_mj.cli import main

KEYS = [("rms_error_percent", "top", "displacement"), ("rms_error_percent", "top", "velocity"),
        ("rms_error_percent", "top", "acceleration"), ("interface_force", "J1_ms"),
        ("interface_force", "J2_percent"), ("interface_force", "J3_percent"),
        ("stroke", "peak_mm"), ("stroke", "limit_mm"), ("motion", "name"),
        ("motion", "scale_factor")]


def dig(d, keys):
    for k in keys:
        d = d[k]
    return d


def test_run_writes_a_complete_folder_and_rerun_from_config_repeats_it(tmp_path, capsys):
    out = tmp_path / "run1"
    assert main(["run", "--duration", "3", "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "top-floor RMS error, displacement" in printed and "stroke demand" in printed
    for name in ("config.toml", "histories.npz", "summary.json", "interface_force.png",
                 "top_floor.png", "stroke.png", "ground_motion.png"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    for keys in KEYS:
        dig(summary, keys)
    assert summary["stroke"]["limit_mm"] == 78.0
    with np.load(out / "histories.npz") as h:
        assert h["t"][-1] == pytest.approx(3.0) and h["u"].shape == (3001, 6)
        assert h["entire_u"].shape == (3001, 6)

    out2 = tmp_path / "run2"
    assert main(["run", "--config", str(out / "config.toml"), "--out", str(out2), "--quiet"]) == 0
    assert json.loads((out2 / "summary.json").read_text()) == summary


def test_options_reach_the_configuration(tmp_path):
    out = tmp_path / "r"
    assert main(["run", "--duration", "2", "--floors", "4", "--split", "1", "--interface",
                 "ideal", "--pga", "0.3", "--out", str(out), "--quiet"]) == 0
    text = (out / "config.toml").read_text()
    assert "floors = 4" in text and "split_floor = 1" in text and 'model = "ideal"' in text
    s = json.loads((out / "summary.json").read_text())
    # the whole record is scaled to 0.3 g, then its first 2 s are run
    from sstt_mj.motion.synthetic import default_motion
    assert s["motion"]["scale_factor"] == pytest.approx(0.3 / default_motion().pga_g, rel=1e-12)


@pytest.mark.parametrize("args, message", [
    (["--motion", "/nonexistent.AT2"], "not found"),
    (["--split", "6"], "split_floor"),
    (["--pga", "-1"], "target_pga_g"),
])
def test_bad_input_gives_a_clear_error_and_exit_code_2(tmp_path, capsys, args, message):
    assert main(["run", *args, "--out", str(tmp_path / "x"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sstt: error:") and message in err and "Traceback" not in err


def test_console_script_is_installed():
    r = subprocess.run([sys.executable, "-m", "sstt_mj.cli", "--help"], capture_output=True,
                       text=True)
    assert r.returncode == 0 and "run" in r.stdout


def test_an_unstable_run_keeps_what_it_recorded(tmp_path, capsys):
    """Ten times the paper's controller gain destabilises the force loop; the run stops
    with exit code 3, says why, and its folder holds everything up to the detection."""
    cfg = tmp_path / "unstable.toml"
    cfg.write_text("[motion]\nduration_s = 20.0\n[interface]\n"
                   "controller_den = [0.1, 34.4, 5339.4, 79560.0, 0.0]\n")
    out = tmp_path / "run"
    assert main(["run", "--config", str(cfg), "--out", str(out), "--quiet",
                 "--no-recording"]) == 3
    assert "unstable: stopped at t =" in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "unstable" and 0 < summary["unstable_at_s"] < 20
    with np.load(out / "histories.npz") as h:
        assert h["t"][-1] == pytest.approx(summary["unstable_at_s"])
        assert np.all(np.isfinite(h["u"]))
    assert "went unstable" in (out / "report.md").read_text()
