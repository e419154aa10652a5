"""Issue 14's bad inputs, one regression test each: a clear ``sstt: error`` (or a
ConfigError / GroundMotionError naming the whole path and key), never a traceback, a hang
or a silent acceptance; the resource guards and their override keys."""

from pathlib import Path

import numpy as np
import pytest

from sstt_mj import assemble
from sstt_mj.cli import main
from sstt_mj.config import ConfigError, RunConfig, check_run_length
from sstt_mj.motion.records import (GroundMotion, GroundMotionError, load_motion, read_at2,
                                    read_csv, read_two_column)
from sstt_mj.units import G


def at2(path: Path, values, npts=None, dt="0.0100", line4=None) -> Path:
    """A small AT2 file (values in g, 5 a line)."""
    npts = len(values) if npts is None else npts
    lines = ["PEER", "Test, 1/1/2000, STA, 90", "ACCELERATION TIME SERIES IN UNITS OF G",
             line4 or f"NPTS={npts:>7}, DT={dt} SEC,"]
    lines += ["  ".join(str(v) for v in values[i:i + 5]) for i in range(0, len(values), 5)]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


VALUES = [round(0.01 * ((k * 7) % 11 - 5), 4) for k in range(60)]


def cli_error(capsys, argv) -> str:
    """Run ``sstt argv``: it must exit 2 with one ``sstt: error:`` and no traceback."""
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sstt: error: ") and "Traceback" not in err, err
    return err


# ---- configuration files -------------------------------------------------------------
def test_config_that_is_a_directory(tmp_path, capsys):
    err = cli_error(capsys, ["run", "--config", tmp_path, "--quiet"])
    assert f"{tmp_path}: not a file" in err


def test_config_not_utf8(tmp_path, capsys):
    path = tmp_path / "sub" / "latin1.toml"
    path.parent.mkdir()
    path.write_bytes("[motion]\n# caf\xe9\ntarget_pga_g = 0.3\n".encode("latin-1"))
    err = cli_error(capsys, ["run", "--config", path, "--quiet"])
    assert f"{path}, line 2: not UTF-8" in err  # the whole path and the line of the byte


@pytest.mark.parametrize("den", [[0.0, 0.0, 0.0, 0.0, 0.0], [1.0], [1.0, 2.0, 3.0],
                                 [0.0, 1.0, 344.0, 5.3394e4, 7.956e5],
                                 [1e-20, 1.0, 1.0, 1.0]])
def test_degenerate_controller_den(den):
    """Each used to end in a ValueError traceback from python-control (zero or improper
    denominator) or to run silently on a lower-degree polynomial."""
    with pytest.raises(ConfigError, match=r"interface\.controller_den"):
        RunConfig().replace(interface={"controller_den": den})
    RunConfig().replace(interface={"controller_den": [1.0, 344.0, 5.3394e4, 7.956e5, 0.0]})


def test_negative_noise_seed():
    """numpy's generator used to raise "expected non-negative integer" mid-build."""
    with pytest.raises(ConfigError, match=r"rig\.noise_seed: must be an integer >= 0"):
        RunConfig().replace(rig={"noise_seed": -1})
    assert RunConfig().replace(rig={"noise_seed": 2**40}).rig.noise_seed == 2**40


@pytest.mark.parametrize("section, key", [("cms", "stroke_limit_m")])
def test_zero_stroke_limit_refused(section, key):
    with pytest.raises(ConfigError, match=r"cms\.stroke_limit_m: must be > 0"):
        RunConfig().replace(**{section: {key: 0.0}})


def test_host_stroke_limit_zero_refused(capsys):
    """``--stroke-limit 0`` used to be read as "not given" and replaced by 78 mm."""
    err = cli_error(capsys, ["host", "--stroke-limit", "0", "--duration", "0.01"])
    assert "--stroke-limit" in err and "> 0" in err


# ---- resource guards -----------------------------------------------------------------
def test_floors_guard_and_its_override(capsys):
    """``floors = 3000`` used to hang for hours (dense 3000 x 3000 matrices); 10**9 ended
    in a MemoryError traceback."""
    for floors in (3000, 10**9):
        with pytest.raises(ConfigError, match=r"structure\.floors: .* structure\.max_floors"):
            RunConfig().replace(structure={"floors": floors})
    cli_error(capsys, ["run", "--floors", "3000", "--quiet"])
    cfg = RunConfig().replace(structure={"floors": 150, "max_floors": 150})
    assert cfg.structure.floors == 150


def test_steps_guard_dt(tmp_path):
    """``dt_s = 1e-9`` used to hang (2e8 steps resampled at 4 substeps)."""
    cfg = RunConfig().replace(integration={"dt_s": 1e-9}, motion={"duration_s": 0.5, "pga_of": "record"})
    with pytest.raises(ConfigError, match=r"integration\.max_steps: .* 5e\+08 steps"):
        assemble.prepare_motion(cfg)
    # The override: the guard moves with integration.max_steps (checked without running).
    steps = check_run_length(cfg.replace(integration={"max_steps": 10**9}), 0.5)
    assert abs(steps - 500_000_000) <= 1  # floor of 0.5 / 1e-9 = 499999999.99999994


def test_steps_guard_huge_record_dt(tmp_path, capsys):
    """A record with DT = 1e6 s lasts 5.9e7 s: it used to be accepted and resampled at
    4 kHz into an array of 2.4e11 samples (MemoryError)."""
    path = at2(tmp_path / "big dt" / "rec.AT2", VALUES, dt="1e6")
    cfg = RunConfig().replace(motion={"file": str(path)})
    with pytest.raises(ConfigError, match="integration.max_steps") as exc:
        assemble.prepare_motion(cfg)
    assert str(path) in str(exc.value)
    cli_error(capsys, ["run", "--motion", path, "--quiet"])


def test_resample_backstop():
    motion = GroundMotion("x", 1e6, [0.0, 1.0, 0.0], "test")
    with pytest.raises(GroundMotionError, match="more than 100,000,000"):
        motion.resampled(1e-3)


def test_record_length_guard(tmp_path):
    """An NPTS beyond the guard is refused before the values are read; a column file is
    refused at the first row beyond it; motion.max_samples is the override."""
    path = at2(tmp_path / "rec.AT2", VALUES, npts=10**12)
    with pytest.raises(GroundMotionError, match="NPTS = 1,000,000,000,000 is more than"):
        read_at2(path)
    short = at2(tmp_path / "short.AT2", VALUES)
    with pytest.raises(GroundMotionError, match="more than the record-length guard of 50"):
        read_at2(short, max_samples=50)
    assert read_at2(short, max_samples=60).npts == 60
    txt = tmp_path / "rec.txt"
    txt.write_text("".join(f"{0.01 * k:.2f} {v}\n" for k, v in enumerate(VALUES)))
    with pytest.raises(GroundMotionError, match=r"line 51: more than 50 samples"):
        read_two_column(txt, max_samples=50)
    cfg = RunConfig().replace(motion={"file": str(short), "max_samples": 50})
    with pytest.raises(GroundMotionError, match="motion.max_samples"):
        assemble.prepare_motion(cfg)
    big = tmp_path / "huge.txt"
    big.write_bytes(b"#" * 2_000_000)  # 2 MB: beyond 100 samples at 200 bytes + 1 MB
    with pytest.raises(GroundMotionError, match="too large for a record of at most 100"):
        load_motion(big, max_samples=100)


# ---- numbers and CSV columns -----------------------------------------------------------
@pytest.mark.parametrize("token", ["1_000", "1e300", "1.0e3", "-60"])
def test_at2_sample_count_in_digits(tmp_path, token):
    path = at2(tmp_path / "rec.AT2", VALUES, line4=f"NPTS= {token}, DT= 0.0100 SEC,")
    with pytest.raises(GroundMotionError, match=rf"line 4: NPTS = '{token}' is not a whole"):
        read_at2(path)


def test_digit_separators_are_not_numbers(tmp_path):
    """float() reads "1_000" as 1000.0: it used to be accepted as a sample of 1000 g."""
    path = at2(tmp_path / "rec.AT2", ["1_000"] + VALUES[1:])
    with pytest.raises(GroundMotionError, match=r"line 5: non-numeric value '1_000'"):
        read_at2(path)
    txt = tmp_path / "rec.txt"
    txt.write_text("0 0\n0.01 1_0\n0.02 0\n")
    with pytest.raises(GroundMotionError, match=r"line 2: non-numeric value '1_0'"):
        read_two_column(txt)


def csv(path: Path, header: str) -> Path:
    path.write_text(header + "\n" + "".join(f"{0.01 * k:.2f},{v}\n"
                                            for k, v in enumerate(VALUES)))
    return path


@pytest.mark.parametrize("header, message", [
    ("time,velocity", "not an acceleration (it says 'velocity')"),
    ("time,vel_m/s2", "not an acceleration (it says 'vel')"),
    ("time,accel_in", "units 'in' cannot be acceleration"),
    ("time,disp [cm]", "units 'cm' cannot be acceleration"),
    ("time,acceleration", "names no units"),
    ("time [ms],acc [g]", "the time must be in s"),
    ("x,acc [g]", "column 1 is named 'x'"),
])
def test_csv_columns_that_are_not_acceleration_in_known_units(tmp_path, header, message):
    """Each used to be read as acceleration in g."""
    path = csv(tmp_path / "rec.csv", header)
    with pytest.raises(GroundMotionError, match=r"line 1: .*") as exc:
        read_csv(path)
    assert message in str(exc.value) and str(path) in str(exc.value)


def test_csv_units_as_the_last_word(tmp_path):
    """``acc m/s2`` used to be read as g (9.81 times too large)."""
    motion = read_csv(csv(tmp_path / "rec.csv", "time,acc m/s2"))
    np.testing.assert_array_equal(motion.accel, np.array(VALUES))
    motion = read_csv(csv(tmp_path / "g.csv", "time,accel_g"))
    np.testing.assert_array_equal(motion.accel, np.array(VALUES) * G)


# ---- paths -------------------------------------------------------------------------------
def test_relative_paths_resolve_against_the_config_folder(tmp_path, monkeypatch):
    """A relative motion.file used to resolve against the current directory."""
    proj = tmp_path / "proj"
    rec = at2(proj / "motions" / "rec.AT2", VALUES)
    (proj / "hyd.json").write_text("{}")
    cfg_path = proj / "config.toml"
    cfg_path.write_text("[motion]\nfile = 'motions/rec.AT2'\n[rig]\nkind = 'mujoco'\n"
                        "[actuator]\nmodel = 'hydraulic'\nparameters_file = 'hyd.json'\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    cfg = RunConfig.load(Path("..") / "proj" / "config.toml")
    assert cfg.motion.file == str(rec.resolve())
    assert cfg.actuator.parameters_file == str((proj / "hyd.json").resolve())
    motion, _ = assemble.prepare_motion(cfg)
    assert motion.npts == 60
    # Saved and loaded again from anywhere, the run folder's config.toml names the same file.
    assert RunConfig.load(cfg.save(elsewhere / "again.toml")).motion.file == cfg.motion.file


def test_error_messages_name_the_whole_path(tmp_path, capsys):
    """They used to name the base name only (``x.AT2: file not found``)."""
    missing = tmp_path / "nowhere" / "x.AT2"
    assert f"sstt: error: {missing}: file not found" in cli_error(
        capsys, ["run", "--motion", missing, "--quiet"])
    bad = at2(tmp_path / "deep" / "er" / "trunc.AT2", VALUES, npts=70)
    with pytest.raises(GroundMotionError) as exc:
        load_motion(bad)
    assert str(exc.value).startswith(f"{bad}, line 16: truncated file")


def test_memory_error_is_a_clear_error(monkeypatch, capsys):
    """The last line behind the guards: a MemoryError is ``sstt: error``, exit 2."""
    from sstt_mj.cli import run as run_cli

    def exhausted(a):
        raise MemoryError
    monkeypatch.setattr(run_cli, "cmd_run", exhausted)
    assert "not enough memory" in cli_error(capsys, ["run"])
