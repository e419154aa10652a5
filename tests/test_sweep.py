"""Parameter sweeps: spec validation, local vs Dask, resume after a kill, unstable points."""

import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from sstt_mj.config import RunConfig
from sstt_mj.cli.sweep import cmd_sweep
from sstt_mj.sweep.runner import load_spec, run_point, run_sweep
from sstt_mj.sweep.maps import make_maps
from sweep_helpers import args, write

STRONG_DEN = [0.1, 34.4, 5.3394e3, 7.956e4, 0.0]
"""Controller denominator with 10x the loop gain: the force loop goes unstable."""




SMALL = """
[base]
motion = { duration_s = 4.0, pga_of = "record" }
[grid]
"cms.mass_kg" = [40.0, 80.0]
interface.added_delay_s = [0.0, 0.005]
"""


def test_spec_expands_grid_then_points_with_stable_ids(tmp_path):
    spec = load_spec(write(tmp_path / "s.toml", SMALL + """
[[points]]
"interface.model" = "ideal"
[[points]]
"cms.mass_kg" = 40      # the same as a grid point: run once
"interface.added_delay_s" = 0.0
"""))
    assert len(spec.points) == 5
    assert spec.swept == ["cms.mass_kg", "interface.added_delay_s", "interface.model"]
    assert spec.points[0].overrides == {"cms.mass_kg": 40.0, "interface.added_delay_s": 0.0}
    assert spec.points[-1].config["interface"]["model"] == "ideal"
    again = load_spec(write(tmp_path / "t.toml", SMALL.replace(
        '"cms.mass_kg" = [40.0, 80.0]', 'cms = { mass_kg = [40, 80] }')))
    assert [p.point_id for p in again.points] == [p.point_id for p in spec.points[:4]]
    assert len({p.point_id for p in spec.points}) == 5
    (tmp_path / "elsewhere").mkdir()
    resolved = write(tmp_path / "elsewhere" / "spec.toml", spec.to_toml())
    assert [p.point_id for p in load_spec(resolved).points] == [p.point_id for p in spec.points]


def test_a_relative_motion_file_is_relative_to_the_spec(tmp_path, ground_motions_dir):
    import shutil

    (tmp_path / "rec").mkdir()
    shutil.copy(ground_motions_dir / "RSN6_IMPVALL.I_I-ELC180-hor1.AT2", tmp_path / "rec")
    spec = load_spec(write(tmp_path / "s.toml", '[grid]\n"motion.file" = '
                                                '["rec/RSN6_IMPVALL.I_I-ELC180-hor1.AT2", ""]\n'))
    files = [p.config["motion"]["file"] for p in spec.points]
    assert files == [str(tmp_path / "rec" / "RSN6_IMPVALL.I_I-ELC180-hor1.AT2"), ""]
    assert spec.grid["motion.file"] == files


@pytest.mark.parametrize("body, needle", [
    ('[grid]\n"cms.mas_kg" = [1.0]\n', "'cms.mas_kg'"),
    ('[grid]\n"cmz.mass_kg" = [1.0]\n', "unknown section 'cmz'"),
    ('[[points]]\n"interface.added_delay_s" = 0.0\n[[points]]\n'
     '"interface.added_delay_s" = 5.0\n', "[[points]] #2"),
    ('[grid]\n"cms.mass_kg" = [50.0, -1.0]\n', "cms.mass_kg"),
    ('[grid]\n"motion.file" = ["no_such_record.AT2"]\n', "file not found"),
    ('gird = 1\n', "'gird'"),
    ('[grid]\n"cms.mass_kg" = [50.0]\n[map]\nx = "cms.mass_kg"\ny = "rig.kind"\n', "[map]"),
])
def test_a_bad_spec_fails_before_any_run_naming_file_and_key(tmp_path, capsys, body, needle):
    spec = write(tmp_path / "bad.toml", body)
    out = tmp_path / "out"
    assert cmd_sweep(args(spec, out)) == 2
    err = capsys.readouterr().err
    assert "sstt: error:" in err and str(spec) in err and needle in err, err
    assert not out.exists()


def test_local_pool_and_dask_cluster_give_the_same_table(tmp_path):
    pytest.importorskip("dask.distributed")
    spec = write(tmp_path / "small.toml", SMALL)
    assert cmd_sweep(args(spec, tmp_path / "local", "--workers", "2")) == 0
    assert cmd_sweep(args(spec, tmp_path / "dask", "--workers", "2", "--dask")) == 0
    a, b = (pd.read_parquet(tmp_path / d / "results.parquet").sort_values("point_id")
            .drop(columns=["wall_time_s", "attempts"]).reset_index(drop=True)
            for d in ("local", "dask"))  # attempts: the local pool's count, not Dask's
    # 40 and 80 kg on the embedded motion at 0.5 g pass the 78 mm stroke: completed,
    # "limits exceeded" (summary["status"] of the run)
    assert len(a) == 4 and (a["status"] == "limits exceeded").all()
    assert a["limits"].str.contains("stroke").all() and a["reason"].str.contains("mm").all()
    assert set(a["cms.mass_kg"]) == {40.0, 80.0}
    pd.testing.assert_frame_equal(a, b)
    for d in ("local", "dask"):
        assert (tmp_path / d / "map_rms.png").stat().st_size > 0
        assert (tmp_path / d / "map_stroke.png").stat().st_size > 0
        assert "[grid]" in (tmp_path / d / "spec.toml").read_text()


def test_killed_sweep_resumes_without_rerunning_finished_points(tmp_path):
    spec = write(tmp_path / "six.toml", """
[base]
motion = { duration_s = 5.0, pga_of = "record" }
[grid]
"cms.mass_kg" = [30.0, 50.0, 70.0, 90.0, 110.0, 130.0]
""")
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "sstt_mj.cli", "sweep", str(spec), "--out",
                             str(out), "--workers", "1", "--quiet"],
                            start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not list((out / "parts").glob("*.parquet")):
            assert proc.poll() is None and time.monotonic() < deadline, "no part file"
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its pool worker
        proc.wait()
    before = {f.name: f.stat().st_mtime_ns for f in (out / "parts").glob("*.parquet")}
    assert 1 <= len(before) < 6

    report = run_sweep(spec, out, workers=1, progress=False, log=lambda *_: None)
    assert report.skipped == len(before) and report.ran == 6 - len(before)
    df = pd.read_parquet(out / "results.parquet")
    assert len(df) == 6 and df["point_id"].is_unique
    assert df["status"].isin(["ok", "limits exceeded"]).all()  # light masses: stroke
    assert sorted(df["cms.mass_kg"]) == [30.0, 50.0, 70.0, 90.0, 110.0, 130.0]
    for name, mtime in before.items():  # finished before the kill: not run again
        assert (out / "parts" / name).stat().st_mtime_ns == mtime
    assert len(list((out / "parts").glob("*.parquet"))) == 6


def test_unstable_points_are_recorded_and_mapped_and_errors_can_be_retried(tmp_path):
    spec = write(tmp_path / "unstable.toml", f"""
[base]
motion = {{ duration_s = 3.0, pga_of = "record" }}
interface = {{ command_limit_v = 0.0 }}   # as measured: no valve clamp (its default 500 V)
[grid]
"cms.mass_kg" = [40.0, 80.0]
"interface.added_delay_s" = [0.0, 0.08]
[[points]]
"interface.controller_den" = {STRONG_DEN}
""")
    out = tmp_path / "out"
    report = run_sweep(spec, out, workers=2, progress=False, log=lambda *_: None)
    # completed, with the stroke beyond 78 mm at 40/80 kg on the embedded motion
    assert report.counts == {"ok": 0, "limits exceeded": 2, "unstable": 3, "error": 0}
    df = pd.read_parquet(out / "results.parquet")
    bad = df[df["status"] == "unstable"]
    assert set(bad["interface.added_delay_s"]) == {0.0, 0.08} and len(bad) == 3
    assert (bad["unstable_time_s"] > 0).all() and bad["error"].str.contains("diverged").all()
    assert bad["top_rms_disp_pct"].isna().all()
    ok = df[df["status"] == "limits exceeded"]
    assert (ok["interface.added_delay_s"] == 0.0).all() and (ok["top_rms_disp_pct"] > 0).all()
    assert (ok["stroke_limit_mm"] == 78.0).all() and ok["motion_name"].notna().all()
    assert [p.name for p in report.maps] == ["map_rms.png", "map_stroke.png"]

    maps = make_maps(out / "results.parquet", tmp_path / "maps", "cms.mass_kg",
                     "interface.added_delay_s", metric="J2_pct")
    assert [p.name for p in maps] == ["map_rms.png", "map_stroke.png", "map_J2_pct.png"]
    assert all(p.stat().st_size > 0 for p in maps)

    # An "error" row is done unless --retry-errors asks for it again.
    part = out / "parts" / f"{ok['point_id'].iloc[0]}.parquet"
    row = pd.read_parquet(part)
    row["status"] = "error"
    row.to_parquet(part, index=False)
    quiet = dict(workers=1, progress=False, log=lambda *_: None)
    assert run_sweep(spec, out, **quiet).ran == 0
    again = run_sweep(spec, out, retry_errors=True, **quiet)
    assert again.ran == 1 and again.counts["error"] == 0


def test_a_point_on_a_real_record(ground_motions_dir):
    record = ground_motions_dir / "RSN1505_CHICHI_TCU068-E.AT2"
    cfg = RunConfig().replace(motion={"file": str(record), "duration_s": 3.0, "pga_of": "record"})
    row = run_point(cfg.to_dict())
    assert row["status"] == "ok", row["error"]
    assert "TCU068" in row["motion_name"] and row["scale_factor"] > 0


def test_old_and_new_names_of_moved_keys_sweep_the_same_points(tmp_path):
    old = load_spec(write(tmp_path / "old.toml", SMALL))
    new = load_spec(write(tmp_path / "new.toml", SMALL.replace(
        "interface.added_delay_s", "actuator.added_delay_s")))
    assert [p.point_id for p in old.points] == [p.point_id for p in new.points]
    assert new.swept == ["cms.mass_kg", "actuator.added_delay_s"]
    assert old.points[1].config["actuator"]["added_delay_s"] == 0.005
    assert "added_delay_s" not in old.points[1].config["interface"]
    friction = load_spec(write(tmp_path / "f.toml", '[base]\nrig = { kind = "mujoco" }\n'
                               '[grid]\n"rig.piston_friction_n" = [0.0, 5.0]\n'
                               '"cms.force_capacity_n" = [2.0e4]\n'))
    assert [p.config["actuator"]["seal_friction_n"] for p in friction.points] == [0.0, 5.0]
    assert friction.points[0].config["actuator"]["force_capacity_n"] == 2.0e4


def test_a_hydraulic_parameter_is_swept_and_checked_against_its_bounds(tmp_path):
    base = '[base]\nrig = { kind = "mujoco" }\nactuator = { model = "hydraulic" }\n'
    spec = load_spec(write(tmp_path / "h.toml", base +
                           '[grid]\n"actuator.hydraulic.bulk_modulus_pa" = [0.5e9, 1.2e9]\n'))
    assert [p.config["actuator"]["hydraulic"] for p in spec.points] == [
        {"bulk_modulus_pa": 0.5e9}, {"bulk_modulus_pa": 1.2e9}]
    assert RunConfig.from_dict(spec.points[0].config).actuator.hydraulic == (
        ("bulk_modulus_pa", 0.5e9),)
    from sstt_mj.sweep.runner import SweepError
    from sstt_mj.config import ConfigError

    with pytest.raises(SweepError, match="unknown hydraulic parameter"):
        load_spec(write(tmp_path / "u.toml", base + '[grid]\n"actuator.hydraulic.oil" = [1.0]\n'))
    with pytest.raises(ConfigError, match=r"actuator\.hydraulic\.bulk_modulus_pa.*1\.7e\+09"):
        load_spec(write(tmp_path / "b.toml", base +
                        '[grid]\n"actuator.hydraulic.bulk_modulus_pa" = [5e9]\n'))
