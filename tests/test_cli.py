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
    # the first 2 s of the record are cut, then scaled so that they reach 0.3 g
    from sstt_mj.motion.synthetic import default_motion
    first = default_motion().trimmed(2.0)
    assert s["motion"]["scale_factor"] == pytest.approx(0.3 / first.pga_g, rel=1e-12)
    assert s["motion"]["pga_g"] == pytest.approx(0.3, rel=1e-12)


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


# ---- one command line ---------------------------------------------------------------------------
COMMANDS = {"run", "replay", "render", "sweep", "design", "identify", "rig-emulator", "host",
            "export-c", "force-test", "rig-frf", "fit-actuator", "plan"}


def _subcommands():
    import argparse

    from sstt_mj.cli import parser

    action = next(a for a in parser()._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def test_every_command_is_registered_with_its_handler():
    subs = _subcommands()
    assert set(subs) == COMMANDS
    for name, sub in subs.items():
        assert callable(sub.get_default("func")), name


def _parse(argv, capsys):
    from sstt_mj.cli import parser

    a = parser().parse_args(argv)
    return a, capsys.readouterr().err


def test_identify_plant_and_its_deprecated_spelling(capsys):
    a, err = _parse(["identify", "--virtual", "--plant", "mujoco"], capsys)
    assert a.plant == "mujoco" and err == ""
    a, err = _parse(["identify", "--virtual"], capsys)
    assert a.plant == "actuator" and err == ""
    a, err = _parse(["identify", "--virtual", "--rig", "mujoco"], capsys)
    assert a.plant == "mujoco"
    assert err == "sstt: note: --rig is deprecated; use --plant\n"


@pytest.mark.parametrize("argv, rig, link, note", [
    ([], None, "inprocess", ""),                     # None: the configuration's rig.kind
    (["--rig", "mujoco"], "mujoco", "inprocess", ""),
    (["--link", "udp"], None, "udp", ""),
    (["--rig", "udp"], None, "udp", "sstt: note: --rig udp is deprecated; use --link udp\n"),
    (["--rig", "inprocess", "--rig-kind", "mujoco"], "mujoco", "inprocess",
     "sstt: note: --rig inprocess is deprecated; use --link inprocess\n"
     "sstt: note: --rig-kind is deprecated; use --rig\n"),
])
def test_host_rig_link_and_their_deprecated_spellings(capsys, argv, rig, link, note):
    a, err = _parse(["host", *argv], capsys)
    assert (a.rig, a.link, err) == (rig, link, note)


def test_render_table_view_and_its_deprecated_spelling(capsys):
    a, err = _parse(["render", "x", "--table-view", "integrated"], capsys)
    assert a.table_view == "integrated" and err == ""
    a, err = _parse(["render", "x", "--table", "integrated"], capsys)
    assert a.table_view == "integrated"
    assert err == "sstt: note: --table is deprecated; use --table-view\n"


def test_a_deprecated_spelling_still_refuses_a_bad_value(capsys):
    with pytest.raises(SystemExit) as exc:
        _parse(["identify", "--virtual", "--rig", "twin"], capsys)
    assert exc.value.code == 2


@pytest.mark.parametrize("argv, message", [
    (["replay", "/nonexistent_run"], "no recording"),
    (["render", "/nonexistent_run"], "not a run folder"),
    (["render", "/nonexistent_run", "--size", "big"], "--size"),
    (["export-c", "--controller", "/nonexistent.json", "--out", "x"], "--controller"),
    (["host", "--link", "udp"], "--link udp needs --peer"),
    (["design", "--out", "{tmp}", "--den", "1,2"], "--den 1,2: transfer function is non-proper"),
    (["identify", "--file", "/nonexistent.csv"], "no such file"),
    (["sweep", "/nonexistent.toml"], "file not found"),
])
def test_user_errors_of_every_command_say_sstt_error(tmp_path, capsys, argv, message):
    code = main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("sstt: error:") and message in err, err
    assert "Traceback" not in err


# ---- sstt fit-actuator ----------------------------------------------------------------------
def test_fit_actuator_writes_a_parameter_file_that_a_run_reads(tmp_path, capsys):
    from sstt_mj.experimental.hydraulic import FITTED, HydraulicParameters

    fit = tmp_path / "fit" / "actuator.json"
    assert main(["fit-actuator", "--out", str(fit)]) == 0        # from the stored default
    printed = capsys.readouterr().out
    assert "residual over 2-50 Hz" in printed and "residual over 1-80 Hz" in printed
    assert "the zero at 1.61 Hz" in printed and "finite DC gain" in printed
    data = json.loads(fit.read_text())
    assert data["meets_goal"] and data["target"] == "Eqn 3.1"
    assert data["max_error_db_fit_band"] <= 1.0 and data["max_error_deg_fit_band"] <= 5.0
    params = HydraulicParameters.load(fit)
    for name in data["fitted"]:                                 # it finds the stored set
        assert getattr(params, name) == pytest.approx(getattr(FITTED, name), rel=1e-3)
    cfg = tmp_path / "hydraulic.toml"
    cfg.write_text('[rig]\nkind = "mujoco"\n[cms]\nmass_kg = 140.0\n[motion]\nhighpass_hz = 0.5\n'
                   f'[actuator]\nmodel = "hydraulic"\nparameters_file = "{fit}"\n')
    out = tmp_path / "run"
    assert main(["run", "--config", str(cfg), "--duration", "1", "--out", str(out),
                 "--quiet", "--no-recording"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["actuator"]["model"] == "HydraulicActuator"
    assert f'parameters_file = "{fit}"' in (out / "config.toml").read_text()


def test_fit_actuator_to_a_plant_fit_json_of_sstt_identify(tmp_path, capsys):
    from sstt_mj import paper_case as paper

    P = paper.plant_tf()
    plant = tmp_path / "plant_fit.json"       # the two keys fit-actuator reads
    plant.write_text(json.dumps({"num": [float(c) for c in P.num[0][0]],
                                 "den": [float(c) for c in P.den[0][0]]}))
    out = tmp_path / "a.json"
    assert main(["fit-actuator", "--plant", str(plant), "--max-iterations", "20",
                 "--out", str(out)]) == 0
    assert f"fit to {plant}" in capsys.readouterr().out
    assert json.loads(out.read_text())["meets_goal"]


@pytest.mark.parametrize("text, message", [
    (None, "file not found"),
    ('{"num": [1, 2', "not valid JSON"),
    ('{"orders": [2, 4]}', "no transfer function"),
    ('{"num": [1.0], "den": []}', "'den' must be a non-empty list"),
    ('{"num": [1.0, 2.0, 3.0], "den": [1.0, 2.0]}', "improper"),
])
def test_fit_actuator_refuses_a_bad_plant_file(tmp_path, capsys, text, message):
    plant = tmp_path / "plant_fit.json"
    if text is not None:
        plant.write_text(text)
    assert main(["fit-actuator", "--plant", str(plant), "--out", str(tmp_path / "o.json")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sstt: error: --plant") and message in err and str(plant) in err
    assert not (tmp_path / "o.json").exists()
