"""``[actuator] plant_file``: the loader of controllers.plant_file, its refusals, and the
plant reaching the run and ``sstt design``."""

import json

import numpy as np
import pytest

from controllers.plant_file import PlantFileError, load_plant
from sstt_mj import paper_case as paper
from sstt_mj.assemble import plant_model, run
from sstt_mj.cli import main
from sstt_mj.config import ConfigError, RunConfig

HISTORIES = ("u", "v", "a_abs", "base_shear", "reference_force", "achieved_force", "stroke",
             "command", "force_fast", "command_fast")
EQN31 = {"num": list(paper.PLANT_NUM), "den": list(paper.PLANT_DEN)}
FREQS_HZ = np.array([1.0, 2.5, 5.0, 10.0, 20.0, 40.0, 80.0])


def _write(tmp_path, data, name="plant.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    """The folder written by ``sstt identify --virtual --duration 20``."""
    out = tmp_path_factory.mktemp("identify")
    assert main(["identify", "--virtual", "--duration", "20", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def default_run():
    cfg = RunConfig().replace(motion={"duration_s": 2.0, "pga_of": "record"})
    return cfg, run(cfg).histories


def test_eqn31_as_a_plain_file_is_bit_identical_to_the_default(tmp_path, default_run):
    cfg, ref = default_run
    path = _write(tmp_path, EQN31)
    got = run(cfg.replace(actuator={"plant_file": str(path)})).histories
    assert len(ref.t) == 2001
    for key in HISTORIES:
        assert np.array_equal(getattr(got, key), getattr(ref, key)), key


def test_the_mujoco_rig_takes_the_plant_file(tmp_path):
    cfg = RunConfig().replace(motion={"duration_s": 0.5, "pga_of": "record"}, rig={"kind": "mujoco"})
    ref = run(cfg).histories
    got = run(cfg.replace(actuator={"plant_file": str(_write(tmp_path, EQN31))})).histories
    for key in HISTORIES:
        assert np.array_equal(getattr(got, key), getattr(ref, key)), key
    slow = _write(tmp_path, {"num": list(np.multiply(paper.PLANT_NUM, 0.5)),
                             "den": list(paper.PLANT_DEN)}, "half.json")
    half = run(cfg.replace(actuator={"plant_file": str(slow)})).histories
    assert not np.array_equal(half.achieved_force, ref.achieved_force)


def test_plant_fit_json_of_sstt_identify_stays_close_to_the_default(identified, default_run):
    """The virtual identification's fit is within 0.05 dB / 0.5 deg of Eqn 3.1 over 1-80 Hz
    (measured: 0.019 dB, 0.14 deg): a relative plant error of at most ~0.6 %
    (10^(0.05/20) - 1 plus 0.5 deg in rad). In the closed loop the force changes by the
    sensitivity times that, |S| <= 1.3 for the corrected loop's 12.5 dB gain margin, so
    under ~0.8 %; the histories are asked to stay within 1 % of their peak (measured:
    0.05 % for the top floor, 0.10 % for the force)."""
    errors = json.loads((identified / "plant_fit.json").read_text())["errors_vs_eqn31"]
    for e in errors.values():
        assert abs(e["gain_error_db"]) < 0.05 and abs(e["phase_error_deg"]) < 0.5
    cfg, ref = default_run
    for name in ("plant_fit.json", "plant_ss.json"):
        got = run(cfg.replace(actuator={"plant_file": str(identified / name)})).histories
        for key in ("u", "achieved_force", "stroke", "command"):
            a, b = getattr(ref, key), getattr(got, key)
            assert np.max(np.abs(a - b)) < 0.01 * np.max(np.abs(a)), (name, key)
            assert not np.array_equal(a, b)


def test_plant_ss_json_is_converted_back_to_the_fitted_continuous_plant(identified):
    """plant_ss.json (ZOH at 4 kHz) is converted by the exact inverse of the ZOH: its
    frequency response is the plant_fit.json one's to rounding, so it can run at another
    physics rate."""
    fit, ss = load_plant(identified / "plant_fit.json"), load_plant(identified / "plant_ss.json")
    assert ss.dt == 0 and fit.dt == 0
    s = 2j * np.pi * FREQS_HZ
    np.testing.assert_allclose(ss(s), fit(s), rtol=1e-9)
    cfg = RunConfig().replace(motion={"duration_s": 0.5, "pga_of": "record"}, integration={"substeps": 2},
                              actuator={"plant_file": str(identified / "plant_ss.json")})
    assert np.all(np.isfinite(run(cfg).histories.u))


def test_plant_model_default_and_configured(tmp_path):
    s = 2j * np.pi * FREQS_HZ
    np.testing.assert_array_equal(plant_model(RunConfig())(s), paper.plant_tf()(s))
    path = _write(tmp_path, {"num": [-1e10], "den": [1.0, 300.0, 2e5]})
    cfg = RunConfig().replace(actuator={"plant_file": str(path)})
    np.testing.assert_allclose(plant_model(cfg)(0.0), -1e10 / 2e5)


BAD_TF = [
    ({"den": [1.0, 2.0]}, "missing key 'num'"),
    ({"num": [1.0]}, "missing key 'den'"),
    ({"num": [1.0], "den": "1, 2"}, "'den' must be a non-empty list"),
    ({"num": [1.0], "den": [1.0, float("nan")]}, r"'den'\[1\] must be finite"),
    ({"num": [float("inf")], "den": [1.0, 1.0]}, r"'num'\[0\] must be finite"),
    ({"num": [1.0], "den": [1.0, "x"]}, r"'den'\[1\] must be a number"),
    ({"num": [1.0, 2.0, 3.0], "den": [1.0, 1.0]}, "'num': improper transfer function"),
    ({"num": [1.0, 2.0], "den": [1.0, 1.0]}, "'num': the plant must be strictly proper"),
    ({"num": [0.0, 0.0], "den": [1.0, 1.0]}, "'num': all coefficients are 0"),
    ({"num": [1.0], "den": [0.0, 1.0]}, "'den': the leading coefficient"),
    ({"num": [1.0], "den": [1.0, -1.0]}, "'den': unstable plant"),
    ({"num": [1.0], "den": [1.0, 0.0, 4.0]}, "'den': unstable plant"),   # on the jw axis
    ({"num": [1.0], "den": [1.0, 1.0, 0.0]}, "'den': a pole at the origin"),
    ([1, 2], "expected a JSON object"),
]


@pytest.mark.parametrize("data, message", BAD_TF)
def test_bad_transfer_function_files_are_refused(tmp_path, data, message):
    path = _write(tmp_path, data)
    with pytest.raises(PlantFileError, match=message) as info:
        load_plant(path)
    assert str(path) in str(info.value)


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(PlantFileError, match="nope.json: file not found"):
        load_plant(tmp_path / "nope.json")
    with pytest.raises(PlantFileError, match="bad.json: not valid JSON"):
        load_plant(_write(tmp_path, "{num: [1]", "bad.json"))


def _ss(identified):
    return json.loads((identified / "plant_ss.json").read_text())


def test_bad_state_space_files_are_refused(tmp_path, identified):
    data = _ss(identified)
    del data["rate_hz"]
    with pytest.raises(PlantFileError, match="missing key 'rate_hz'"):
        load_plant(_write(tmp_path, data))
    data = _ss(identified)
    data["A"][0][0] = float("nan")
    with pytest.raises(PlantFileError, match="'A' must be finite"):
        load_plant(_write(tmp_path, data))
    data = _ss(identified)
    data["D"] = 1.0
    with pytest.raises(PlantFileError, match="'D': the plant must be strictly proper"):
        load_plant(_write(tmp_path, data))
    data = _ss(identified)
    data["A"] = (1.01 * np.eye(len(data["A"]))).tolist()
    with pytest.raises(PlantFileError, match="'A': unstable plant"):
        load_plant(_write(tmp_path, data))
    data = _ss(identified)
    data["rate_hz"] = 0
    with pytest.raises(PlantFileError, match="'rate_hz' must be a finite number > 0"):
        load_plant(_write(tmp_path, data))
    data = _ss(identified)
    data["B"] = data["B"][:-1]
    with pytest.raises(PlantFileError, match="'B' must have shape"):
        load_plant(_write(tmp_path, data))


def test_a_bad_plant_file_is_a_config_error_and_a_cli_error(tmp_path, capsys):
    path = _write(tmp_path, {"num": [1.0], "den": [1.0, -1.0]})
    with pytest.raises(ConfigError, match="actuator.plant_file: .*unstable plant"):
        RunConfig().replace(actuator={"plant_file": str(path)})
    toml = tmp_path / "c.toml"
    toml.write_text(f'[actuator]\nplant_file = "{tmp_path / "missing.json"}"\n')
    assert main(["run", "--config", str(toml), "--duration", "0.1",
                 "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sstt: error: ") and "actuator.plant_file: " in err
    assert "missing.json: file not found" in err


def test_sstt_design_with_a_plant_file(tmp_path, identified, capsys):
    assert main(["design", "--reading", "corrected", "--out", str(tmp_path / "a")]) == 0
    plain = capsys.readouterr().out
    assert main(["design", "--reading", "corrected", "--plant",
                 str(identified / "plant_fit.json"), "--out", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    cells = [" ".join(line.split()) for line in out.splitlines()]
    assert any(c.startswith("corrected, plant plant_fit.json, 4 kHz tustin yes")
               for c in cells)
    for line in plain.splitlines()[:-1]:     # today's rows are all still there (wider)
        if not line.startswith("---"):
            assert " ".join(line.split()) in cells
    assert (tmp_path / "b" / "bode.png").is_file()
    toml = tmp_path / "c.toml"
    toml.write_text(f'[actuator]\nplant_file = "{identified / "plant_ss.json"}"\n')
    assert main(["design", "--reading", "corrected", "--config", str(toml),
                 "--out", str(tmp_path / "c")]) == 0
    assert "corrected, plant plant_ss.json, continuous" in capsys.readouterr().out
    assert main(["design", "--plant", str(tmp_path / "nope.json"),
                 "--out", str(tmp_path / "d")]) == 2
    assert "sstt: error: --plant: " in capsys.readouterr().err
