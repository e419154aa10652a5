"""The rerun recording read back with rerun's own reader equals the run's saved histories."""

import numpy as np
import pytest

from sstt_mj import assemble
from sstt_mj.config import RunConfig
from sstt_mj.outputs.files import load_histories
from sstt_mj.outputs.replay import DEFAULT_MAGNIFICATION
from sstt_mj.outputs.run_folder import write_run

rc = pytest.importorskip("rerun.chunk")


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("replay") / "run"
    result = assemble.run(RunConfig().replace(motion={"duration_s": 3.0}))
    write_run(result, folder)
    return folder


SERIES = {f"/force/{s}" for s in ("desired_base_shear", "sent_reference", "achieved")} | {
    f"/top_floor/{q}/{w}" for q in ("displacement", "velocity", "acceleration")
    for w in ("entire", "substructured")} | {
    f"/stroke/{s}" for s in ("stroke_mm", "limit_plus_mm", "limit_minus_mm")} | {
    "/table/table_accel", "/table/ground_accel"} | {
    f"/compatibility/{s}_error" for s in ("experimental_accel", "computational_accel",
                                          "interface_force")}
"""Every scalar series the recording must hold: the README's list, written out."""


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
    series = {e for e, cols in data.items() if "Scalars:scalars" in cols}
    assert series == SERIES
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


def test_the_folder_holds_no_temporary_file(run_folder):
    """Every file was written to a temporary name and moved into place: none is left over."""
    names = sorted(p.name for p in run_folder.iterdir())
    assert names == sorted(["config.toml", "histories.npz", "summary.json", "recording.rrd",
                            "report.md", "interface_force.png", "top_floor.png",
                            "stroke.png", "ground_motion.png", "sstt-run.json",
                            "table_drive.csv"])


def test_the_table_moves_by_the_double_integral_of_its_acceleration(run_folder):
    """The replay's table path is the recorded table acceleration integrated twice from rest
    (trapezoidal rule, an independent numpy cumsum here). rerun stores translations as
    float32: 1e-7 relative of the metre-scale path, so 1e-6 m covers the 3 s run."""
    h = load_histories(run_folder)
    data = read_back(run_folder / "recording.rrd")
    table = np.array(data["/scene/table"]["Transform3D:translation"])[:, 0, 0]
    every = (len(h["t"]) - 1) // (len(table) - 1)
    dt, a = float(h["t"][1] - h["t"][0]), h["table_accel"]
    v = np.concatenate([[0.0], np.cumsum(0.5 * dt * (a[1:] + a[:-1]))])
    x = np.concatenate([[0.0], np.cumsum(0.5 * dt * (v[1:] + v[:-1]))])
    assert np.max(np.abs(x)) > 1e-3   # the table does move
    np.testing.assert_allclose(table - table[0], x[::every], rtol=0, atol=1e-6)


def test_report_is_readable_without_the_program(run_folder):
    text = (run_folder / "report.md").read_text()
    assert "## Warnings" in text and "Stroke demand" in text
    for png in ("top_floor.png", "interface_force.png", "stroke.png"):
        assert f"]({png})" in text
    assert "split at floor 2" in text
