"""Units everywhere: every number of summary.json has a unit (in its key, a parent's, or the
units table), the summary carries its schema and an older one is migrated or refused, the
arrays of histories.npz are labelled, and the valve command's default limit is out of the
paper case's reach."""

import json

import numpy as np
import pytest

from sstt_mj import metrics
from sstt_mj.assemble import run
from sstt_mj.cli import main
from sstt_mj.config import RunConfig
from sstt_mj.outputs import files, run_folder

CASES = {
    "twin": {},
    "mujoco, yielding": {"rig": {"kind": "mujoco"},
                         "structure": {"yield_drift_m": [0.0005, 0.0003, 0, 0, 0, 0]}},
    "mujoco, hydraulic, interaction": {"rig": {"kind": "mujoco"}, "cms": {"mass_kg": 140.0},
                                       "actuator": {"model": "hydraulic"},
                                       "compensator": {"interaction": "floor-velocity"}},
    "unstable": {"integration": {"divergence_limit_m": 1e-5}},
}
"""Short runs whose summaries hold every key there is (rig, yielding, hydraulic, unstable)."""


@pytest.fixture(scope="module", params=list(CASES))
def written(request, tmp_path_factory):
    cfg = RunConfig().replace(motion={"duration_s": 0.3, "pga_of": "record"}, **CASES[request.param])
    summary = run(cfg, keep_unstable=True).summary
    folder = tmp_path_factory.mktemp("units")
    files.write_summary(folder, summary)
    return summary, json.loads((folder / files.SUMMARY).read_text())


def _numbers(value, path=""):
    """Every number of a JSON value with its path (lists as [])."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _numbers(v, f"{path}.{k}" if path else k)
    elif isinstance(value, list):
        for v in value:
            yield from _numbers(v, path + "[]")
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        yield path, value


def test_every_number_of_the_summary_has_a_unit(written):
    summary, data = written
    assert data["schema"] == metrics.SUMMARY_SCHEMA == "sstt_mj.summary/2"
    units = data["units"]
    paths = {p for p, _ in _numbers({k: v for k, v in data.items() if k != "units"})}
    assert paths and paths == set(units), paths ^ set(units)
    assert not [p for p, u in units.items() if not u], "numbers without a unit"
    # the units said are the keys' own: spot checks of each kind of key
    assert units["stroke.peak_mm"] == "mm" and units["interface_force.J1_ms"] == "ms"
    assert units["rms_error_percent.top.displacement"] == "%"
    assert units["peaks.command_v"].startswith("V") and "command" not in data["peaks"]
    assert units["motion.table_demand.peak_accel_m_s2"] == "m/s^2"
    assert units["motion.scale_factor"].startswith("1")
    if summary.get("status") == "unstable":
        assert units["unstable_at_s"] == "s"


def test_unit_suffixes_are_read_longest_first():
    assert metrics.unit_of_key("peak_velocity_m_s") == "m/s"
    assert metrics.unit_of_key("peak_accel_m_s2") == "m/s^2"
    assert metrics.unit_of_key("J1_ms") == "ms" and metrics.unit_of_key("time_s") == "s"
    assert metrics.unit_of_key("story_damping_n_s_per_m") == "N s/m"
    assert metrics.unit_of_key("end_stops") is None       # a flag, not seconds


def test_an_old_summary_is_migrated_in_memory_and_a_later_one_refused(tmp_path, capsys):
    old = {"peaks": {"command": 112.9, "base_shear_n": 10.0}, "status": "ok",
           "stroke": {"peak_mm": 1.0}}
    (tmp_path / files.SUMMARY).write_text(json.dumps(old))
    s = files.load_summary(tmp_path)
    assert s["schema"] == metrics.SUMMARY_SCHEMA and s["migrated_from"] == "sstt_mj.summary/1"
    assert s["peaks"] == {"command_v": 112.9, "base_shear_n": 10.0}   # numbers unchanged
    assert s["units"]["peaks.command_v"].startswith("V")
    assert json.loads((tmp_path / files.SUMMARY).read_text()) == old  # the file is untouched
    run_folder.check_complete(tmp_path)
    (tmp_path / files.SUMMARY).write_text(json.dumps({"schema": "sstt_mj.summary/3"}))
    with pytest.raises(run_folder.RunFolderError, match="schema 'sstt_mj.summary/3'"):
        run_folder.check_complete(tmp_path)
    assert main(["replay", str(tmp_path), "--print"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sstt: error:") and "sstt_mj.summary/3" in err


def test_the_default_valve_limit_is_out_of_the_paper_cases_reach():
    """The default interface.command_limit_v (500 V) against the embedded default motion
    over its strong part (its peak command, 112.9 V, is at 8.13 s of 30 s): never reached,
    so the run is the unlimited one bit for bit (the pinned TCU068-E numbers of
    test_paper_case_numbers.py, peak 200.6 V, are the same guard on the paper's record).
    An explicit limit below the peak clamps, and the status says so."""
    cfg = RunConfig().replace(motion={"duration_s": 10.0, "pga_of": "record"})
    assert cfg.interface.command_limit_v == 500.0
    limited = run(cfg)
    unlimited = run(cfg.replace(interface={"command_limit_v": 0.0}))
    peak = limited.summary["peaks"]["command_v"]
    assert 100 < peak < cfg.interface.command_limit_v / 2
    assert limited.summary["controller"]["saturated_samples"] == 0
    np.testing.assert_array_equal(limited.histories.command_fast,
                                  unlimited.histories.command_fast)
    clamped = run(cfg.replace(interface={"command_limit_v": 20.0}))
    assert clamped.summary["controller"]["saturated_samples"] > 0
    assert np.max(np.abs(clamped.histories.command_fast)) <= 20.0
    assert any(e["name"] == "valve command" for e in clamped.summary["limits_exceeded"])
