"""Windows of a record (issue 15, item 2) and where records are found (item 1).

A window (``motion.start_s``/``duration_s`` or ``motion.window = "arias-5-95"``) is cut before
the scaling, so the window itself reaches the target PGA; the full record with no window
takes exactly the path of before (bit for bit); a window with less than half of the
record's Arias intensity is warned about; a configuration file written before
``sstt_mj.config/2`` is migrated to the same run; a bare record name is found in
``motion.records_dir`` or ``$SSTT_RECORDS``, and the error names every place looked in.
"""

import json
import math

import numpy as np
import pytest

from sstt_mj import assemble
from sstt_mj.cli import main
from sstt_mj.config import CONFIG_SCHEMA, ConfigError, RunConfig
from sstt_mj.motion.records import GroundMotion, GroundMotionError, find_record, load_motion
from sstt_mj.motion.synthetic import default_motion
from sstt_mj.units import G

TCU068 = "RSN1505_CHICHI_TCU068-E.AT2"


def at2_text(values_g, dt=0.01) -> str:
    """A small PEER AT2 file (NGA-West2 header) of ``values_g``."""
    rows = "\n".join("  ".join(f"{v:.7E}" for v in values_g[i:i + 5])
                     for i in range(0, len(values_g), 5))
    return ("PEER NGA STRONG MOTION DATABASE RECORD\nTEST, 1/1/2000, STATION, 0\n"
            "ACCELERATION TIME SERIES IN UNITS OF G\n"
            f"NPTS=  {len(values_g)}, DT=   {dt:.4f} SEC\n{rows}\n")


# --- the window reaches the target PGA -----------------------------------------------------
def test_a_window_is_cut_then_scaled_to_the_target_pga():
    cfg = RunConfig().replace(motion={"start_s": 1.0, "duration_s": 2.0, "target_pga_g": 0.3})
    p = assemble.prepared_motion(cfg)
    record = default_motion()
    k0, k1 = 200, 600                       # 1 s and 3 s at the record's 5 ms
    window = record.accel[k0:k1 + 1]
    # closed form: the factor is target / the window's own peak, and the window's samples
    # are the record's times it; one rounding of a quotient and of a product: 2 ulp
    assert p.scale_factor == 0.3 * G / np.max(np.abs(window))
    np.testing.assert_array_equal(p.motion.accel, window * p.scale_factor)
    assert p.motion.pga / G == pytest.approx(0.3, rel=4.5e-16)
    assert (p.window["start_s"], p.window["end_s"]) == (k0 * record.dt, k1 * record.dt)
    assert p.window["pga_of"] == "window" and p.window["target_pga_g"] == 0.3


def test_the_whole_record_takes_the_path_of_before_bit_for_bit():
    """No window: scaled as a whole, as before windows existed (the paper case's path)."""
    p = assemble.prepared_motion(RunConfig())
    before, factor = default_motion().scaled_to_pga(0.5)
    np.testing.assert_array_equal(p.motion.accel, before.accel)
    assert p.scale_factor == factor and p.window["kind"] == "whole record"
    assert p.window["arias_percent"] == 100.0 and "warning" not in p.window


def test_pga_of_record_is_the_first_seconds_of_the_record_scaled_as_a_whole():
    cfg = RunConfig().replace(motion={"duration_s": 2.0, "pga_of": "record",
                                      "target_pga_g": 0.3})
    p = assemble.prepared_motion(cfg)
    before, factor = default_motion().scaled_to_pga(0.3)   # the old order: scale, trim
    np.testing.assert_array_equal(p.motion.accel, before.trimmed(2.0).accel)
    assert p.scale_factor == factor


def test_the_real_record_window_reaches_the_pga_and_is_warned_about(ground_motions_dir):
    """TCU068-E's first 10 s at 0.5 g used to run at 0.001 g (trimmed after scaling)."""
    cfg = RunConfig().replace(motion={"file": str(ground_motions_dir / TCU068),
                                      "target_pga_g": 0.5, "duration_s": 10.0})
    p = assemble.prepared_motion(cfg)
    assert p.motion.pga / G == pytest.approx(0.5, rel=4.5e-16)
    assert p.window["arias_percent"] < 0.01 and "misses most" in p.window["warning"]
    full = assemble.prepared_motion(cfg.replace(motion={"duration_s": 0.0}))
    record, factor = load_motion(ground_motions_dir / TCU068).scaled_to_pga(0.5)
    np.testing.assert_array_equal(full.motion.accel, record.accel)   # the paper case's path
    assert full.scale_factor == factor


def test_the_arias_window_holds_its_share_of_the_intensity(ground_motions_dir):
    cfg = RunConfig().replace(motion={"file": str(ground_motions_dir / TCU068),
                                      "window": "arias-5-95"})
    p = assemble.prepared_motion(cfg)
    ia = load_motion(ground_motions_dir / TCU068).arias_intensity()
    step = 100.0 * np.max(np.diff(ia)) / ia[-1]   # the most one sample adds
    # both ends are the first samples at or past 5 % and 95 %: each is at most one sample's
    # increment past its mark, so the share is 90 % within one increment
    assert abs(p.window["arias_percent"] - 90.0) <= step
    assert p.motion.pga / G == pytest.approx(0.5, rel=4.5e-16)
    assert 30.0 < p.window["start_s"] < p.window["end_s"] < 60.0 and "warning" not in p.window


def test_arias_intensity_of_a_sine_is_its_closed_form():
    """``pi / (2 g) * A^2 T / 2`` over whole periods (the trapezoidal rule of sin^2 over
    whole periods at 100 samples a period is exact to round-off)."""
    dt, f, amp = 0.01, 1.0, 2.0
    t = np.arange(1001) * dt
    m = GroundMotion("sine", dt, amp * np.sin(2 * np.pi * f * t), "test")
    expected = math.pi / (2 * G) * amp ** 2 * t[-1] / 2
    assert m.arias_intensity()[-1] == pytest.approx(expected, rel=1e-12)
    low, high = m.arias_window(25.0, 75.0)      # a uniform build-up: 2.5 s and 7.5 s
    assert low == pytest.approx(2.5, abs=dt) and high == pytest.approx(7.5, abs=dt)


def test_windowed_is_trimmed_from_zero_and_refuses_an_empty_window():
    m = default_motion()
    for t in (0.013, 2.0, 7.77, 29.999):
        np.testing.assert_array_equal(m.windowed(0.0, t).accel, m.trimmed(t).accel)
    assert m.windowed(0.0, 1e9) is m
    with pytest.raises(GroundMotionError, match="fewer than 2"):
        m.windowed(29.999, 40.0)
    with pytest.raises(ConfigError, match="motion.start_s: 31 s is not inside"):
        assemble.prepared_motion(RunConfig().replace(motion={"start_s": 31.0}))


@pytest.mark.parametrize("motion, message", [
    ({"window": "arias-95-5"}, "motion.window"),
    ({"window": "5-95"}, "motion.window"),
    ({"window": "arias-5-95", "duration_s": 3.0}, "not both"),
    ({"pga_of": "table"}, "motion.pga_of"),
    ({"start_s": -1.0}, "motion.start_s"),
])
def test_a_bad_window_is_a_clear_error(motion, message):
    with pytest.raises(ConfigError, match=message):
        RunConfig().replace(motion=motion)


def test_sstt_run_warns_on_a_pre_event_window(tmp_path, capsys):
    """The first second of the embedded record holds 0.2 % of its energy: stderr, the
    report and the summary say so, and the summary gives the window and the PGA reached."""
    out = tmp_path / "w"
    assert main(["run", "--duration", "1", "--pga", "0.2", "--out", str(out), "--quiet",
                 "--no-recording"]) == 0
    err = capsys.readouterr().err
    assert "sstt run: warning: the window 0-1 s" in err and "Arias intensity" in err
    s = json.loads((out / "summary.json").read_text())
    w = s["motion"]["window"]
    assert w["arias_percent"] < 50 and w["end_s"] == 1.0 and "warning" in w
    assert s["motion"]["pga_g"] == pytest.approx(0.2, rel=4.5e-16)
    report = (out / "report.md").read_text()
    assert "The motion's window: the window 0-1 s" in report
    assert "PGA reached 0.2 g" in report and "target PGA of 0.2 g (of the window)" in report


# --- the configuration's schema --------------------------------------------------------------
def test_a_saved_configuration_carries_its_schema(tmp_path):
    cfg = RunConfig().replace(motion={"duration_s": 2.0})
    path = cfg.save(tmp_path / "config.toml")
    assert f'schema = "{CONFIG_SCHEMA}"' in path.read_text()
    assert RunConfig.load(path) == cfg          # read back as the same window-scaled run


def test_a_configuration_of_before_the_schema_is_migrated_to_the_same_run(tmp_path):
    old = tmp_path / "old.toml"
    old.write_text("[motion]\nduration_s = 2.0\ntarget_pga_g = 0.3\n")
    cfg = RunConfig.load(old)
    assert cfg.motion.pga_of == "record"
    p = assemble.prepared_motion(cfg)
    before, factor = default_motion().scaled_to_pga(0.3)    # what it meant: scale, then trim
    np.testing.assert_array_equal(p.motion.accel, before.trimmed(2.0).accel)
    assert p.scale_factor == factor
    resaved = RunConfig.load(cfg.save(tmp_path / "again.toml"))
    assert resaved == cfg and resaved.motion.pga_of == "record"   # stays the same run
    full = tmp_path / "full.toml"           # no duration: nothing changed meaning
    full.write_text("[motion]\ntarget_pga_g = 0.3\n")
    assert RunConfig.load(full).motion.pga_of == "window"


def test_a_configuration_of_another_schema_is_refused(tmp_path):
    path = tmp_path / "later.toml"
    path.write_text('schema = "sstt_mj.config/3"\n[motion]\nduration_s = 2.0\n')
    with pytest.raises(ConfigError, match=r"later.toml: schema: 'sstt_mj.config/3' is not"):
        RunConfig.load(path)


# --- where records are found ------------------------------------------------------------
def test_a_bare_record_name_is_found_in_records_dir_and_sstt_records(tmp_path, monkeypatch):
    lib, env_dir, proj = tmp_path / "lib", tmp_path / "env", tmp_path / "proj"
    for d in (lib, env_dir, proj):
        d.mkdir()
    (lib / "REC.AT2").write_text(at2_text([0.0, 0.1, -0.2, 0.05, 0.0] * 4))
    (env_dir / "ENV.AT2").write_text(at2_text([0.0, 0.3, -0.1, 0.0] * 4))
    monkeypatch.setenv("SSTT_RECORDS", str(env_dir))
    monkeypatch.chdir(proj)
    (proj / "c.toml").write_text('[motion]\nfile = "REC.AT2"\nrecords_dir = "../lib"\n')
    assert RunConfig.load(proj / "c.toml").motion.file == str(lib / "REC.AT2")
    (proj / "e.toml").write_text('[motion]\nfile = "ENV.AT2"\n')
    assert RunConfig.load(proj / "e.toml").motion.file == str(env_dir / "ENV.AT2")
    cfg = RunConfig().replace(motion={"file": "ENV.AT2", "target_pga_g": 0.0})  # in code
    assert assemble.prepared_motion(cfg).motion.pga_g == pytest.approx(0.3, rel=1e-7)
    out = proj / "runs" / "r"
    assert main(["run", "--motion", "ENV.AT2", "--out", str(out), "--quiet",
                 "--no-recording"]) == 0
    assert RunConfig.load(out / "config.toml").motion.file == str(env_dir / "ENV.AT2")


def test_a_record_found_nowhere_names_every_place_looked_in(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("SSTT_RECORDS", str(tmp_path / "a") + ":" + str(tmp_path / "b"))
    monkeypatch.chdir(tmp_path)
    with pytest.raises(GroundMotionError) as exc:
        find_record(TCU068, ("the current folder", tmp_path), str(tmp_path / "lib"))
    text = str(exc.value)
    for place in (f"the current folder {tmp_path / TCU068}",
                  f"motion.records_dir {tmp_path / 'lib' / TCU068}",
                  f"$SSTT_RECORDS {tmp_path / 'a' / TCU068}",
                  f"$SSTT_RECORDS {tmp_path / 'b' / TCU068}", "https://ngawest2.berkeley.edu"):
        assert place in text, place
    monkeypatch.delenv("SSTT_RECORDS")
    assert main(["run", "--motion", TCU068, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"sstt: error: {TCU068}: record not found") and "not set" in err
    (tmp_path / "c.toml").write_text(f'[motion]\nfile = "{TCU068}"\n')
    assert main(["run", "--config", str(tmp_path / "c.toml"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"the configuration's folder {tmp_path / TCU068}" in err and "Traceback" not in err
