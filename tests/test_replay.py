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
def written(tmp_path_factory):
    """The 3 s paper case and its run folder, written by ``write_run`` as ``sstt run`` does
    (the recording by a separate process)."""
    folder = tmp_path_factory.mktemp("replay") / "run"
    result = assemble.run(RunConfig().replace(motion={"duration_s": 3.0, "pga_of": "record"}))
    write_run(result, folder)
    return result, folder


@pytest.fixture(scope="module")
def run_folder(written):
    return written[1]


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
    """Every file was written to a temporary name and moved into place: none is left over
    (a temporary name starts with a dot), and every figure has its SVG beside it."""
    names = sorted(p.name for p in run_folder.iterdir())
    figures = ["interface_force", "top_floor", "stroke", "ground_motion", "strong_motion"]
    assert names == sorted(["config.toml", "histories.npz", "summary.json", "recording.rrd",
                            "report.md", "sstt-run.json", "table_drive.csv"]
                           + [f"{f}.{ext}" for f in figures for ext in ("png", "svg")])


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


def test_print_is_a_table_of_the_recording(run_folder):
    """``sstt replay --print``: every series of the recording with its unit, its rows (the
    structural samples), its time range (the run's) and its value range (the histories'
    own extremes); the moving bodies; the blueprint's views."""
    from sstt_mj.outputs.replay import contents, describe, unit_of

    h = load_histories(run_folder)
    path = run_folder / "recording.rrd"
    c = contents(path)
    rows = {r["entity"]: r for r in c["series"]}
    assert set(rows) == SERIES
    for ent, r in rows.items():
        assert r["unit"] and r["rows"] == len(h["t"]), ent
        assert r["t0"] == 0.0 and abs(r["t1"] - h["t"][-1]) < 1e-9
    assert rows["/stroke/stroke_mm"]["max"] == pytest.approx(1e3 * h["stroke"].max(), rel=1e-12)
    assert rows["/force/achieved"]["min"] == pytest.approx(h["achieved_force"].min(), rel=1e-12)
    assert {unit_of(e) for e in ("/top_floor/velocity/entire", "/stroke/stroke_mm",
                                 "/hysteresis/story1/force_kn/entire")} == {"m/s", "mm", "kN"}
    assert {r["entity"] for r in c["poses"]} >= {"/scene/table", "/scene/cms_mass"}
    assert "stroke [mm]" in c["views"] and any(v.startswith("rig") for v in c["views"])
    text = describe(path)
    assert len(text.splitlines()) < 50
    line = next(ln for ln in text.splitlines() if ln.startswith("/top_floor/velocity/entire"))
    assert line.split()[1:3] == ["m/s", str(len(h["t"]))]


def test_the_printed_address_opens_the_recording():
    """The address names the viewer's gRPC server as the data source (``?url=``), the form
    rerun's own web viewer loads (a bare address shows rerun's empty welcome page)."""
    from urllib.parse import parse_qs, urlparse

    from sstt_mj.outputs.replay import ssh_forward, viewer_url

    url = urlparse(viewer_url("127.0.0.1", 9090, 9876))
    assert (url.scheme, url.netloc) == ("http", "127.0.0.1:9090")
    assert parse_qs(url.query)["url"] == ["rerun+http://127.0.0.1:9876/proxy"]
    assert urlparse(viewer_url("0.0.0.0", 1, 2)).netloc == "127.0.0.1:1"
    assert ssh_forward(9090, 9876) == ("ssh -L 9090:127.0.0.1:9090 -L 9876:127.0.0.1:9876 "
                                       "LAB-SERVER")


def test_the_viewer_serves_both_ports_on_loopback(run_folder):
    """Start-probe-stop: ``sstt replay``'s viewer command (headless) answers HTTP on the
    web port and accepts gRPC connections on the other, both on 127.0.0.1."""
    import socket
    import subprocess
    import time
    import urllib.request

    from sstt_mj.outputs.replay import stop_group, viewer_command

    ports = []
    for _ in range(2):   # two free ports, released just before rerun takes them
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            ports.append(s.getsockname()[1])
    web, grpc = ports
    proc = subprocess.Popen(viewer_command(run_folder / "recording.rrd", display=False,
                                           web_port=web, grpc_port=grpc),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)   # rerun's binary is its child
    try:
        deadline, page = time.monotonic() + 30.0, None
        while time.monotonic() < deadline and page is None:
            try:
                page = urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=2).read()
            except OSError:
                time.sleep(0.3)
        assert page is not None and b"rerun" in page.lower()
        with socket.create_connection(("127.0.0.1", grpc), timeout=5):
            pass
    finally:
        stop_group(proc)   # the wrapper and rerun's binary: no server left behind


# ---- the recording written by a separate process (sstt_mj.outputs.recording_process) -----

def _arrays(result):
    """The arrays write_run hands the recording (the histories and the entire structure)."""
    h = result.histories.as_arrays()
    h.update(entire_u=result.entire.u, entire_v=result.entire.v,
             entire_a_abs=result.entire.a_abs)
    return h


def _entities(path):
    """read_back without rerun's own recording properties (their start time differs)."""
    return {e: cols for e, cols in read_back(path).items() if not e.startswith("/__")}


def test_the_childs_recording_equals_the_in_process_one(written, tmp_path):
    """Every entity, column and value (to the bit: float64 scalars, float32 poses, colours,
    texts) of the recording the child wrote equals the one written in this process from the
    same run."""
    from sstt_mj.outputs.replay import write_recording

    result, folder = written
    inline = write_recording(result.config, _arrays(result), result.summary,
                             tmp_path / "inline.rrd")
    child, here = _entities(folder / "recording.rrd"), _entities(inline)
    assert set(child) == set(here) and len(child) > 30
    for ent in here:
        assert child[ent] == here[ent], ent
    layout = _blueprint(inline)
    assert _blueprint(folder / "recording.rrd") == layout
    assert "TimeAxis:view_range" in layout and "VisibleTimeRanges:ranges" in layout


def _blueprint(path):
    """The blueprint's components: column -> sorted values, the views' random ids and the
    log times left out (they differ between any two recordings). A child that lost the
    time axes (pyarrow failing on a pandas it could not import) fails here."""
    import re

    ids = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")
    reader = rc.RrdReader(str(path))
    out = {}
    for entry in reader.blueprints():
        for chunk in reader.store(store=entry).stream():
            rb = chunk.to_record_batch()
            for name in rb.schema.names:
                if (name in ("blueprint", "log_time", "ViewportBlueprint:root_container")
                        or name.startswith("rerun.controls")):   # the last: an id's bytes
                    continue
                out.setdefault(name, []).extend(ids.sub("ID", repr(v))
                                                for v in rb.column(name).to_pylist())
    return {k: sorted(v) for k, v in out.items()}


def _fake_rerun(tmp_path, monkeypatch):
    """A ``rerun`` that cannot be imported, first on the child's path (the parent has the
    real one imported already)."""
    fake = tmp_path / "fake" / "rerun"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text('raise ImportError("rerun is broken here (test)")\n')
    monkeypatch.setenv("PYTHONPATH", str(fake.parent))


def _no_figures(monkeypatch):
    """write_run without its figures (a second of matplotlib that these tests do not
    look at)."""
    from sstt_mj.outputs import plots

    monkeypatch.setattr(plots, "all_figures", lambda result, folder: None)


def test_a_failing_child_is_a_clear_error_and_the_folder_stays_incomplete(tmp_path,
                                                                          monkeypatch, capsys):
    """``sstt run`` whose recording cannot be written: ``sstt: error:`` naming the file and
    the child's own error, no traceback, exit 2; the folder keeps ``INCOMPLETE`` saying
    why, has no summary, and no temporary file is left."""
    from sstt_mj.cli import main

    _fake_rerun(tmp_path, monkeypatch)
    _no_figures(monkeypatch)
    out = tmp_path / "run"
    code = main(["run", "--duration", "1", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    error = [line for line in err.splitlines() if line.startswith("sstt: error:")]
    assert len(error) == 1 and error[0].startswith(
        f"sstt: error: {out / 'recording.rrd'}: the recording could not be written")
    assert "rerun is broken here (test)" in error[0]
    assert "Traceback" not in err
    said = (out / "INCOMPLETE").read_text()
    assert "failed" in said and "rerun is broken here (test)" in said
    names = {p.name for p in out.iterdir()}
    assert "summary.json" not in names and "recording.rrd" not in names
    assert "histories.npz" in names and not [n for n in names if n.startswith(".")]


@pytest.mark.parametrize("option, start_raises", [(False, AssertionError), (None, OSError)])
def test_the_in_process_fallback(written, tmp_path, monkeypatch, option, start_raises):
    """``recording_process=False`` never starts a child, and a child that cannot be started
    (OSError) falls back: both write the recording here, equal to the child's. (A broken
    rerun on the child's path proves no child wrote it.)"""
    from sstt_mj.outputs import recording_process

    def start(path):
        raise start_raises("no child here")

    monkeypatch.setattr(recording_process, "start", start)
    _fake_rerun(tmp_path, monkeypatch)
    _no_figures(monkeypatch)
    result, folder = written
    write_run(result, tmp_path / "run", recording_process=option)
    assert not (tmp_path / "run" / "INCOMPLETE").exists()
    assert _entities(tmp_path / "run" / "recording.rrd") == _entities(folder / "recording.rrd")


def _can_start(queue):
    from sstt_mj.outputs.recording_process import can_start

    queue.put(can_start())


def test_a_daemonic_worker_writes_in_process():
    import multiprocessing

    from sstt_mj.outputs.recording_process import can_start

    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    worker = ctx.Process(target=_can_start, args=(queue,), daemon=True)
    worker.start()
    assert queue.get(timeout=30) is False
    worker.join(30)
    assert can_start() is True   # this process (not daemonic) starts children


def test_a_killed_parent_leaves_no_child_behind(tmp_path):
    """A parent killed (SIGKILL) after starting the child: the child sees its stdin close
    and exits at once, and writes nothing."""
    import os
    import signal
    import subprocess
    import sys
    import time

    parent = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, time; from sstt_mj.outputs.recording_process import start; "
         f"c = start({str(tmp_path / 'recording.rrd')!r}); print(c._proc.pid, flush=True); "
         "time.sleep(60)"], stdout=subprocess.PIPE, text=True)
    try:
        child = int(parent.stdout.readline())
    finally:
        parent.kill()
        parent.wait()

    def alive(pid):   # a zombie (not reaped by a container's init) has exited
        try:
            with open(f"/proc/{pid}/stat") as f:
                return f.read().split(")")[-1].split()[0] != "Z"
        except FileNotFoundError:
            return False

    deadline = time.monotonic() + 20
    while alive(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    if alive(child):
        os.kill(child, signal.SIGKILL)
        pytest.fail("the child outlived its killed parent by 20 s")
    assert not list(tmp_path.iterdir())
