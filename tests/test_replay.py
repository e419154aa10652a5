"""The rerun recording read back with rerun's own reader equals the run's saved histories."""

import numpy as np
import pytest

from sstt_mj import assemble as simulation
from sstt_mj.config import RunConfig
from sstt_mj.outputs.run_folder import load_histories, write_run
from sstt_mj.outputs.replay import DEFAULT_MAGNIFICATION, SERIES_COUNT

rc = pytest.importorskip("rerun.chunk")


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("replay") / "run"
    result = simulation.run(RunConfig().replace(motion={"duration_s": 3.0}))
    write_run(result, folder)
    return folder


def read_back(path):
    """entity path -> {column: list of values}, and the time column, from every chunk."""
    out = {}
    for chunk in rc.RrdReader(str(path)).store().stream():
        rb = chunk.to_record_batch()
        ent = out.setdefault(chunk.entity_path, {})
        for name in rb.schema.names:
            if name.startswith("rerun.controls"):
                continue
            ent.setdefault(name, []).extend(rb.column(name).to_pylist())
    return out


def test_series_equal_the_saved_histories(run_folder):
    h = load_histories(run_folder)
    data = read_back(run_folder / "recording.rrd")
    expected = {"/force/desired_base_shear": h["base_shear"],
                "/force/achieved": h["achieved_force"],
                "/force/sent_reference": h["reference_force"],
                "/top_floor/displacement/entire": h["entire_u"][:, -1] * 1e3,
                "/top_floor/displacement/substructured": h["u"][:, -1] * 1e3,
                "/top_floor/acceleration/substructured": h["a_abs"][:, -1],
                "/stroke/stroke_mm": h["stroke"] * 1e3,
                "/table/ground_accel": h["ground_accel"],
                "/compatibility/interface_force_error": h["achieved_force"] - h["base_shear"]}
    series = [e for e, cols in data.items() if "Scalars:scalars" in cols]
    assert len(series) == SERIES_COUNT
    for ent, values in expected.items():
        got = np.array([v[0] for v in data[ent]["Scalars:scalars"]])
        assert len(got) == len(h["t"]), ent
        np.testing.assert_array_equal(got, values)   # float64 all the way: exact
        times = np.array([t.total_seconds() if hasattr(t, "total_seconds") else t / 1e9
                          for t in data[ent]["sim_time"]])
        np.testing.assert_allclose(times, h["t"], atol=1e-9)


def test_scene_holds_the_rig_and_the_computational_floors(run_folder):
    h = load_histories(run_folder)
    data = read_back(run_folder / "recording.rrd")
    for body in ("table", "floor1", "floor2", "cylinder", "cms_mass"):
        assert f"/scene/{body}" in data, body
    for j in (3, 4, 5, 6):
        assert f"/scene/computational/floor{j}" in data
    # floor 2 moves with the table plus its magnified drift
    floor2 = np.array(data["/scene/floor2"]["Transform3D:translation"])
    table = np.array(data["/scene/table"]["Transform3D:translation"])
    every = (len(h["t"]) - 1) // (len(floor2) - 1)
    np.testing.assert_allclose(floor2[:, 0, 0] - table[:, 0, 0],
                               DEFAULT_MAGNIFICATION * h["u"][::every, 1], atol=1e-5)
    info = data["/info"]
    assert any("magnified x10" in str(v) for v in info.get("TextDocument:text", []))


def test_report_is_readable_without_the_program(run_folder):
    text = (run_folder / "report.md").read_text()
    assert "## Warnings" in text and "Stroke demand" in text
    for png in ("top_floor.png", "interface_force.png", "stroke.png"):
        assert f"]({png})" in text
    assert "split at floor 2" in text
