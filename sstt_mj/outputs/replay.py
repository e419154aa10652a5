"""Visual replay of a run with rerun: ``recording.rrd`` beside the run's other files.

What the recording holds (entity paths):

``/scene/<body>/<geom>``
    The rig as the MuJoCo model draws it (table, experimental floors, actuator cylinder,
    controlled mass), every geom with its model size, pose and colour. Bodies translate
    along x on the ``sim_time`` timeline at ``SCENE_RATE_HZ``: the table by its own
    displacement (true scale), every floor by the table plus its drifts times the stated
    magnification, the mass by floor i plus the stroke (true scale).
``/scene/computational/floor<j>``
    The computational floors, from the Newmark solution, stacked above floor i with the
    experimental story height and the same magnification.
``/force/*``, ``/top_floor/<quantity>/*``, ``/stroke/*``, ``/table/*``, ``/compatibility/*``
    Time series at the structural rate: desired (base shear), sent and achieved interface
    force; top-floor displacement, velocity and absolute acceleration of the entire and the
    substructured structure; the stroke with its +-limits; table and ground acceleration;
    the three compatibility errors (difference time histories).
``/hysteresis/story<j>/drift_mm/*``, ``/hysteresis/story<j>/force_kn/*``
    Only for a yielding story ``j``: its drift [mm] and its spring force [kN] over time,
    ``entire`` and ``substructured`` (the force recomputed along the drift with the story's
    Bouc-Wen law: :mod:`sstt_mj.outputs.hysteresis`).
``/hysteresis_loop/story<j>/{entire,substructured}``
    The same loops as static 2-D line strips (a Spatial2DView), in yield units: x the
    ductility ``drift / x_y``, y the force ``-R / F_y`` (negated: the 2-D view's y axis
    points down, so positive force is drawn up).
``/info``
    A text document with the configuration, the magnification and the summary.

Everything time-varying is logged in bulk with ``send_columns``. :func:`recording_payload`
gathers all of it as plain data (with the run's modules: MuJoCo for the geometry, the
building for the loops) and :func:`write_payload` logs it (NumPy and rerun only), so
:mod:`sstt_mj.outputs.recording_process` can write it in a separate process;
:func:`write_recording` does both here.

:func:`viewer_command` is how ``sstt replay`` opens a recording: rerun's own viewer
(``python -m rerun``), bound to 127.0.0.1 unless told otherwise (rerun's Python
``serve_grpc``/``serve_web_viewer`` take no bind address and listen on every interface;
its command-line viewer has ``--bind``). Without a display it serves the web viewer and
its gRPC server; with one it opens the native viewer, whose own server binds there too.
"""

from __future__ import annotations

import json
import subprocess
import sys
import urllib.parse
from pathlib import Path

import numpy as np

from sstt_mj.outputs import files

SCENE_RATE_HZ = 50.0
"""Rate of the 3D poses in the recording (the scalar series keep the structural rate)."""
DEFAULT_MAGNIFICATION = 10.0
"""Factor on the story drifts in the 3D scene (stroke and table are drawn to scale)."""
TIMELINE = "sim_time"

BODIES = ("table", "cylinder", "cms_mass")
LOOPBACK = "127.0.0.1"
WEB_PORT = 9090
"""Default port of the web viewer (HTTP) without a display."""
GRPC_PORT = 9876
"""Default port of the viewer's gRPC server (rerun's own default)."""


def _geometry(model):
    """Per body: world position at rest and its geoms (name, type, size, pos, quat, rgba)."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    out = {}
    for b in range(1, model.nbody):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)
        geoms = []
        for g in np.nonzero(model.geom_bodyid == b)[0]:
            gname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
            geoms.append((gname, int(model.geom_type[g]), model.geom_size[g].copy(),
                          model.geom_pos[g].copy(), model.geom_quat[g].copy(),
                          model.geom_rgba[g].copy()))
        out[name] = (data.xpos[b].copy(), geoms)
    return out


_KINDS = {6: "box", 3: "capsule", 5: "cylinder", 2: "sphere", 4: "ellipsoid"}
"""MuJoCo's geom types (``mujoco.mjtGeom``: mjGEOM_BOX = 6, ...) the scene draws."""


def _primitive(rr, kind: str, size, color):
    """The rerun archetype of a geom (``kind`` from :data:`_KINDS`)."""
    if kind == "box":
        return rr.Boxes3D(half_sizes=[size[:3]], colors=color, fill_mode="solid")
    if kind == "capsule":
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]],
                             translations=[[0, 0, -size[1]]], colors=color)
    if kind == "cylinder":
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=color,
                              fill_mode="solid")
    r = size[:3] if kind == "ellipsoid" else [size[0]] * 3
    return rr.Ellipsoids3D(half_sizes=[r], colors=color, fill_mode="solid")


def write_recording(cfg, h: dict, summary: dict, path, magnification: float =
                    DEFAULT_MAGNIFICATION, scene_rate_hz: float = SCENE_RATE_HZ) -> Path:
    """Write ``path`` (an .rrd) for a run, atomically, in this process.

    Parameters
    ----------
    cfg : RunConfig
    h : dict of ndarray
        The run's time histories (``Histories.as_arrays()`` plus ``entire_*``, as saved in
        ``histories.npz``).
    summary : dict
        The run's summary (shown in ``/info``).

    The same as :func:`write_payload` of :func:`recording_payload` (what
    :mod:`sstt_mj.outputs.recording_process` does in a separate process).
    """
    path = Path(path)
    payload = recording_payload(cfg, h, summary, magnification, scene_rate_hz)
    with files.atomic_path(path) as tmp:
        write_payload(payload, tmp)
    return path


def recording_payload(cfg, h: dict, summary: dict, magnification: float =
                      DEFAULT_MAGNIFICATION, scene_rate_hz: float = SCENE_RATE_HZ) -> dict:
    """Everything the recording of a run holds, as plain data (NumPy arrays, numbers,
    strings and lists of them): the rig's geometry from its MuJoCo model, the bodies' poses
    at the scene rate, every series at the structural rate, the hysteresis loops, the
    ``/info`` text. Built with the run's modules (MuJoCo, the building); writing it
    (:func:`write_payload`) needs only NumPy and rerun. Parameters as
    :func:`write_recording`."""
    from sstt_mj.assemble import building_from, mujoco_rig_arguments
    from sstt_mj.experimental.mujoco_rig import build_model
    from sstt_mj.motion.records import integrate_from_rest
    from sstt_mj.outputs.hysteresis import story_loops

    geo = _geometry(build_model(building_from(cfg), **mujoco_rig_arguments(cfg)))
    t = h["t"]
    dt = float(t[1] - t[0])
    every = max(1, int(round(1.0 / (scene_rate_hz * dt))))
    i = cfg.structure.split_floor
    table_x = integrate_from_rest(h["table_accel"], cfg.integration.dt_s)[1]
    u = h["u"]
    loops = story_loops(cfg, u, h["entire_u"])
    out = {"magnification": magnification, "duration_s": float(t[-1]), "t": t,
           "scene_t": t[::every], "yielding_stories": [loop["story"] for loop in loops],
           "info": _info(cfg, summary, magnification, every * dt),
           "bodies": [], "computational": [], "loops": [], "series": []}
    # ---- the rig's bodies (MuJoCo geometry) ----------------------------------------
    body_x = {"table": table_x, "cylinder": table_x + magnification * u[:, i - 1],
              "cms_mass": table_x + magnification * u[:, i - 1] + h["stroke"]}
    for j in range(1, i + 1):
        body_x[f"floor{j}"] = table_x + magnification * u[:, j - 1]
    for body, x in body_x.items():
        if body not in geo:
            continue
        rest, geoms = geo[body]
        shapes = [(gname, _KINDS[gtype], size, pos, [*quat[1:], quat[0]],
                   [(np.asarray(rgba) * 255).astype(np.uint8)])
                  for gname, gtype, size, pos, quat, rgba in geoms if gtype in _KINDS]
        xs = x[::every]
        trans = np.column_stack([rest[0] + xs, np.full_like(xs, rest[1]),
                                 np.full_like(xs, rest[2])])
        out["bodies"].append((f"/scene/{body}", shapes, trans))
    # ---- computational floors (Newmark), stacked above floor i ---------------------------
    top = geo.get(f"floor{i}")
    if top is not None:
        below = geo.get(f"floor{i - 1}", geo.get("table"))
        height = float(top[0][2] - below[0][2]) if i > 1 else 0.5
        slab = next((g for g in top[1] if g[1] == 6), None)  # mjGEOM_BOX
        half = slab[2][:3] if slab is not None else np.array([0.3, 0.2, 0.02])
        for j in range(i + 1, cfg.structure.floors + 1):
            xs = (table_x + magnification * u[:, j - 1])[::every]
            z = top[0][2] + (j - i) * height
            trans = np.column_stack([top[0][0] + xs, np.full_like(xs, top[0][1]),
                                     np.full_like(xs, z)])
            out["computational"].append((f"/scene/computational/floor{j}", half,
                                         f"floor {j} (computed)", trans))
    # ---- time series ------------------------------------------------------------------
    lim = cfg.cms.stroke_limit_m * 1e3
    series = {
        "/force/desired_base_shear": h["base_shear"],
        "/force/sent_reference": h["reference_force"],
        "/force/achieved": h["achieved_force"],
        "/top_floor/displacement/entire": h["entire_u"][:, -1] * 1e3,
        "/top_floor/displacement/substructured": u[:, -1] * 1e3,
        "/top_floor/velocity/entire": h["entire_v"][:, -1],
        "/top_floor/velocity/substructured": h["v"][:, -1],
        "/top_floor/acceleration/entire": h["entire_a_abs"][:, -1],
        "/top_floor/acceleration/substructured": h["a_abs"][:, -1],
        "/stroke/stroke_mm": h["stroke"] * 1e3,
        "/stroke/limit_plus_mm": np.full_like(t, lim),
        "/stroke/limit_minus_mm": np.full_like(t, -lim),
        "/table/table_accel": h["table_accel"],
        "/table/ground_accel": h["ground_accel"],
        "/compatibility/experimental_accel_error": h["table_accel"] - h["ground_accel"],
        "/compatibility/computational_accel_error":
            h["computational_base_accel"] - h["separation_accel"],
        "/compatibility/interface_force_error": h["achieved_force"] - h["base_shear"],
    }
    for loop in loops:
        j = loop["story"]
        for key, name in (("entire", "entire"), ("test", "substructured")):
            series[f"/hysteresis/story{j}/drift_mm/{name}"] = loop[key]["drift"] * 1e3
            series[f"/hysteresis/story{j}/force_kn/{name}"] = loop[key]["force"] / 1e3
            strip = np.column_stack([loop[key]["drift"] / loop["yield_drift_m"],
                                     -loop[key]["force"] / loop["yield_force_n"]])
            color, width = _STYLE[name]
            out["loops"].append((f"/hysteresis_loop/story{j}/{name}", strip, color, width,
                                 f"story {j} {name}"))
    for ent, values in series.items():
        out["series"].append((ent, np.asarray(values, float),
                              _STYLE.get(ent.rsplit("/", 1)[-1])))
    return out


def write_payload(payload: dict, path) -> None:
    """Log a :func:`recording_payload` into a new recording saved at ``path`` (written in
    place: :func:`write_recording` gives it a temporary name)."""
    import rerun as rr
    import rerun.blueprint as rrb

    rec = rr.RecordingStream("sstt_mj")
    blueprint = _blueprint(rrb, payload["magnification"], payload["duration_s"],
                           payload["yielding_stories"])
    rec.save(str(path), default_blueprint=blueprint)
    idx = [rr.TimeColumn(TIMELINE, duration=payload["scene_t"])]
    rec.log("/info", rr.TextDocument(payload["info"], media_type="text/markdown"),
            static=True)
    for ent, shapes, trans in payload["bodies"]:
        for gname, kind, size, pos, xyzw, color in shapes:
            rec.log(f"{ent}/{gname}", rr.Transform3D(
                translation=pos, quaternion=rr.Quaternion(xyzw=xyzw)), static=True)
            rec.log(f"{ent}/{gname}", _primitive(rr, kind, size, color), static=True)
        rec.send_columns(ent, indexes=idx, columns=rr.Transform3D.columns(translation=trans))
    for ent, half, label, trans in payload["computational"]:
        rec.log(ent, rr.Boxes3D(half_sizes=[half], colors=[[90, 160, 230, 200]],
                                fill_mode="solid", labels=[label]), static=True)
        rec.send_columns(ent, indexes=idx, columns=rr.Transform3D.columns(translation=trans))
    for ent, strip, color, width, label in payload["loops"]:
        rec.log(ent, rr.LineStrips2D([strip], colors=[color], radii=[-width],
                                     labels=[label]), static=True)
    full = [rr.TimeColumn(TIMELINE, duration=payload["t"])]
    for ent, values, style in payload["series"]:
        if style is not None:
            rec.log(ent, rr.SeriesLines(colors=[style[0]], widths=[style[1]],
                                        names=[ent.rsplit("/", 1)[-1]]), static=True)
        rec.send_columns(ent, indexes=full, columns=rr.Scalars.columns(scalars=values))
    rec.flush()
    rec.disconnect()


_STYLE = {  # series name -> (colour, line width)
    "entire": ([40, 40, 40], 1.5), "substructured": ([230, 120, 20], 1.2),
    "desired_base_shear": ([40, 40, 40], 1.5), "achieved": ([230, 120, 20], 1.2),
    "sent_reference": ([60, 140, 220], 1.0), "stroke_mm": ([60, 140, 220], 1.5),
    "limit_plus_mm": ([220, 30, 30], 1.0), "limit_minus_mm": ([220, 30, 30], 1.0),
    "ground_accel": ([40, 40, 40], 1.5), "table_accel": ([230, 120, 20], 1.2),
}

def _blueprint(rrb, magnification, duration_s, yielding_stories=()):
    everything = rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
                                      end=rrb.TimeRangeBoundary.infinite())
    whole_run = rrb.TimeRange(start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
                              end=rrb.TimeRangeBoundary.absolute(seconds=duration_s))

    def series(origin, name):
        return rrb.TimeSeriesView(origin=origin, name=name, time_ranges=[everything],
                                  axis_x=rrb.archetypes.TimeAxis(view_range=whole_run))

    columns = []
    if yielding_stories:
        views = []
        for j in yielding_stories:
            views += [series(f"/hysteresis/story{j}/drift_mm", f"story {j} drift [mm]"),
                      series(f"/hysteresis/story{j}/force_kn", f"story {j} force [kN]"),
                      rrb.Spatial2DView(origin=f"/hysteresis_loop/story{j}",
                                        name=f"story {j} loop (force/F_y up vs drift/x_y)")]
        columns = [rrb.Vertical(*views)]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin="/scene", name=f"rig (drifts x{magnification:g})"),
                rrb.TextDocumentView(origin="/info", name="run"),
                row_shares=[3, 1]),
            rrb.Vertical(
                series("/force", "interface force [N]"),
                series("/top_floor/displacement", "top floor displacement [mm]"),
                series("/top_floor/velocity", "top floor velocity [m/s]"),
                series("/top_floor/acceleration", "top floor abs. acceleration [m/s2]")),
            rrb.Vertical(
                series("/stroke", "stroke [mm]"),
                series("/table", "table vs ground [m/s2]"),
                series("/compatibility", "compatibility errors")),
            *columns,
            column_shares=[3, 2, 2] + [2] * len(columns)),
        collapse_panels=True)


def _info(cfg, summary, magnification, scene_dt):
    top = summary["rms_error_percent"]["top"]
    st = summary["stroke"]
    b = summary.get("structure", {})
    building = (["* floor masses " + ", ".join(f"{m:g}" for m in b["floor_masses_kg"])
                 + " kg; story stiffnesses " + ", ".join(f"{k / 1e3:.4g}"
                                                         for k in b["story_stiffness_n_per_m"])
                 + f" kN/m; first mode {b['natural_frequencies_hz'][0]:.3g} Hz"]
                if "floor_masses_kg" in b else [])
    return "\n".join([
        "# sstt_mj run",
        f"* motion: {summary['motion']['name']} x {summary['motion']['scale_factor']:.4f}",
        f"* {cfg.structure.floors} floors split at {cfg.structure.split_floor}, interface "
        f"{cfg.interface.model}, rig {cfg.rig.kind}", *building,
        f"* **3D scene: story drifts magnified x{magnification:g}; table and stroke to "
        f"scale; poses every {scene_dt * 1e3:g} ms**",
        f"* top-floor RMS error (Eqn 4.1): {top['displacement']:.2f} / {top['velocity']:.2f}"
        f" / {top['acceleration']:.2f} % (disp / vel / acc)",
        f"* peak stroke {st['peak_mm']:.1f} mm of +-{st['limit_mm']:.0f} mm",
        "", "```json", json.dumps(summary.get("interface_force", {}), indent=1), "```"])


def write_run_recording(folder, magnification: float = DEFAULT_MAGNIFICATION) -> Path:
    """(Re)write ``recording.rrd`` of an existing run folder from its saved files."""
    from sstt_mj.config import RunConfig

    folder = Path(folder)
    cfg = RunConfig.load(folder / files.CONFIG)
    return write_recording(cfg, files.load_histories(folder), files.load_summary(folder),
                           folder / files.RECORDING, magnification)


def viewer_url(bind: str = LOOPBACK, web_port: int = WEB_PORT,
               grpc_port: int | None = None) -> str:
    """The address that opens the web viewer on the recording (and its blueprint).

    rerun's web viewer shows its empty welcome page unless ``?url=`` names where the data
    is: the viewer's own gRPC server, ``rerun+http://HOST:GRPC_PORT/proxy``. A wildcard
    ``bind`` (``0.0.0.0``, ``::``) is reached locally at 127.0.0.1."""
    host = LOOPBACK if bind in ("0.0.0.0", "::", "") else bind
    host = f"[{host}]" if ":" in host else host
    grpc = GRPC_PORT if grpc_port is None else int(grpc_port)
    data = urllib.parse.quote(f"rerun+http://{host}:{grpc}/proxy", safe="")
    return f"http://{host}:{int(web_port)}/?url={data}"


def ssh_forward(web_port: int = WEB_PORT, grpc_port: int | None = None) -> str:
    """The ``ssh`` command that brings both ports of a lab server's viewer to this machine."""
    grpc = GRPC_PORT if grpc_port is None else int(grpc_port)
    return (f"ssh -L {web_port}:127.0.0.1:{web_port} -L {grpc}:127.0.0.1:{grpc} "
            "LAB-SERVER")


def viewer_command(path, display: bool, bind: str = LOOPBACK, web_port: int = WEB_PORT,
                   grpc_port: int | None = None) -> list[str]:
    """The command line of rerun's viewer for the recording ``path``.

    ``display``: the native viewer (its server on ``bind``, port ``grpc_port`` or
    rerun's default); otherwise the web viewer on ``bind:web_port`` (HTTP) and its gRPC
    server on ``bind:grpc_port`` (default :data:`GRPC_PORT`). Port 0 picks a free one
    (rerun prints it)."""
    cmd = [sys.executable, "-m", "rerun", "--bind", str(bind)]
    if display:
        if grpc_port is not None:
            cmd += ["--port", str(int(grpc_port))]
    else:
        cmd += ["--serve-web", "--web-viewer-port", str(int(web_port)),
                "--port", str(int(GRPC_PORT if grpc_port is None else grpc_port))]
    return cmd + [str(path)]


def open_viewer(path, display: bool, bind: str = LOOPBACK, web_port: int = WEB_PORT,
                grpc_port: int | None = None, log=print) -> int:
    """Run :func:`viewer_command` until it ends or Ctrl-C; its exit code (0 on Ctrl-C)."""
    cmd = viewer_command(path, display, bind, web_port, grpc_port)
    if not display:
        grpc = GRPC_PORT if grpc_port is None else grpc_port
        if 0 in (web_port, grpc):
            log(f"sstt replay: no display; web viewer and its gRPC server on {bind}, "
                "free ports picked by rerun: open the 'connect at' address of its lines "
                "below; Ctrl-C to stop")
        else:
            log(f"sstt replay: no display; open {viewer_url(bind, web_port, grpc)}\n"
                f"  (web viewer on {bind}:{web_port}, the recording over gRPC on "
                f"{bind}:{grpc}; from another machine forward both ports first: "
                f"{ssh_forward(web_port, grpc)}); Ctrl-C to stop")
    # the viewer in a process group of its own (``python -m rerun`` starts rerun's binary
    # as a child): stopping it stops the whole group, never leaves a server behind, also
    # when this process is told to stop (SIGTERM, SIGHUP) rather than interrupted
    proc = subprocess.Popen(cmd, start_new_session=True)

    def _stop(signum, frame):
        raise KeyboardInterrupt

    import signal

    handlers = {}
    for sig in (signal.SIGTERM, signal.SIGHUP):
        try:
            handlers[sig] = signal.signal(sig, _stop)
        except ValueError:   # not the main thread: the caller owns the signals
            pass
    try:
        return proc.wait()
    except KeyboardInterrupt:
        stop_group(proc)
        return 0
    finally:
        for sig, old in handlers.items():
            signal.signal(sig, old)
        if proc.poll() is None:
            stop_group(proc)


def stop_group(proc, timeout_s: float = 10.0) -> None:
    """Stop ``proc`` and every process of its group (SIGTERM, then SIGKILL after
    ``timeout_s``); ``proc`` must have been started with ``start_new_session=True``."""
    import os
    import signal

    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(timeout_s)
            break
        except subprocess.TimeoutExpired:
            continue
    try:   # the group may outlive its leader a moment (rerun's binary after its wrapper)
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


UNITS = (  # entity path prefix -> unit of its values (the first match wins)
    ("/force/", "N"),
    ("/top_floor/displacement/", "mm"),
    ("/top_floor/velocity/", "m/s"),
    ("/top_floor/acceleration/", "m/s2"),
    ("/stroke/", "mm"),
    ("/table/", "m/s2"),
    ("/compatibility/interface_force_error", "N"),
    ("/compatibility/", "m/s2"),
    ("/hysteresis/", None),      # drift_mm / force_kn: the unit is in the name
    ("/scene/", "m"),
    ("/hysteresis_loop/", "1"),  # ductility and force over yield force
)
"""The unit of every logged quantity: :func:`describe` prints it, ``tests/test_replay``
checks that every entity has one."""


def unit_of(entity: str) -> str | None:
    """The unit of an entity's values (None for an entity that holds none: text, meta)."""
    for prefix, unit in UNITS:
        if entity.startswith(prefix):
            if unit is None:
                return {"drift_mm": "mm", "force_kn": "kN"}.get(entity.split("/")[3])
            return unit
    return None


def contents(path) -> dict:
    """What a recording holds, read back with ``rerun.chunk.RrdReader``.

    Returns ``{"series": [...], "poses": [...], "static": {...}, "views": [...],
    "time_range_s": (t0, t1)}``: one row per time-varying entity (``entity``, ``unit``,
    ``rows``, ``t0``/``t1`` [s], ``min``/``max`` of its values; for poses, of the x
    translation), the number of static entities per archetype, and the display names of
    the blueprint's views."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import rerun.chunk as rc

    reader = rc.RrdReader(str(path))
    rows: dict = {}
    static: dict = {}
    for chunk in reader.store().stream():
        if chunk.entity_path.startswith("/__"):
            continue
        rb = chunk.to_record_batch()
        names = rb.schema.names
        if chunk.is_static:
            for name in names:
                if ":" in name and not name.startswith("rerun."):
                    static.setdefault(name.split(":")[0], set()).add(chunk.entity_path)
            continue
        kind = "series" if "Scalars:scalars" in names else "poses"
        col = "Scalars:scalars" if kind == "series" else "Transform3D:translation"
        if col not in names or TIMELINE not in names:
            continue
        values = rb.column(col).flatten()
        if kind == "poses":   # the x translation: every third of the flattened xyz
            values = pc.list_element(rb.column(col), 0).flatten()[0::3]
        ns = rb.column(TIMELINE).cast(pa.int64())
        entry = rows.setdefault(chunk.entity_path, {
            "entity": chunk.entity_path, "kind": kind, "unit": unit_of(chunk.entity_path),
            "rows": 0, "t0": np.inf, "t1": -np.inf, "min": np.inf, "max": -np.inf})
        entry["rows"] += rb.num_rows
        entry["t0"] = min(entry["t0"], pc.min(ns).as_py() / 1e9)
        entry["t1"] = max(entry["t1"], pc.max(ns).as_py() / 1e9)
        entry["min"] = min(entry["min"], pc.min(values).as_py())
        entry["max"] = max(entry["max"], pc.max(values).as_py())
    views = []
    for entry in reader.blueprints():
        for chunk in reader.store(store=entry).stream():
            rb = chunk.to_record_batch()
            if "ViewBlueprint:display_name" in rb.schema.names:
                views += [v[0] if isinstance(v, list) else v
                          for v in rb.column("ViewBlueprint:display_name").to_pylist() if v]
    series = [r for r in rows.values() if r["kind"] == "series"]
    poses = [r for r in rows.values() if r["kind"] == "poses"]
    t = [r["t0"] for r in rows.values()] + [r["t1"] for r in rows.values()]
    return {"series": series, "poses": poses, "views": views,
            "static": {k: len(v) for k, v in sorted(static.items())},
            "time_range_s": (min(t), max(t)) if t else (0.0, 0.0)}


def describe(path) -> str:
    """What a recording holds, as a table: every time series and every moving body with its
    unit, rows, time range and value range; the static parts; the blueprint's views."""
    c = contents(path)
    t0, t1 = c["time_range_s"]
    width = max([len(r["entity"]) for r in c["series"] + c["poses"]] + [20])
    head = (f"{'entity':<{width}}  {'unit':<5} {'rows':>7}  {'time [s]':>15}  "
            f"{'min':>10} {'max':>10}")

    def table(rows):
        out = [head, "-" * len(head)]
        for r in rows:
            out.append(f"{r['entity']:<{width}}  {r['unit'] or '-':<5} {r['rows']:>7}  "
                       f"{r['t0']:>7.3f}-{r['t1']:<7.3f}  {r['min']:>10.4g} {r['max']:>10.4g}")
        return out

    lines = [f"{Path(path)}: timeline {TIMELINE} from {t0:g} to {t1:g} s",
             "", f"time series ({len(c['series'])}, at the structural rate):",
             *table(c["series"]),
             "", f"3D scene: moving bodies ({len(c['poses'])}, x translation, drifts "
             "magnified as /info states):", *table(c["poses"]),
             "", "static: " + ", ".join(f"{n} {k}" for k, n in c["static"].items()),
             "", f"blueprint: {len(c['views'])} views: " + "; ".join(c["views"])]
    return "\n".join(lines)
