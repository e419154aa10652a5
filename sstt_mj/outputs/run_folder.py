"""Writing a run folder: configuration, time histories, summary and figures.

A run folder holds

``config.toml``
    The resolved configuration; ``sstt run --config config.toml`` repeats the run.
``histories.npz``
    Compressed NumPy archive of every time history (``np.load``); entire-structure arrays
    carry the prefix ``entire_``. Units SI; floors bottom first.
``summary.json``
    The metrics (see :mod:`sstt_mj.metrics`) and what the motion demands of the table.
``*.png``
    Interface force, top-floor responses (like the paper's Fig. 6), stroke, ground motion.
``recording.rrd``
    The rerun replay (see :mod:`sstt_mj.outputs.replay`), unless switched off.
``report.md``
    The configuration in words, warnings, the summary and the figures.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from sstt_mj.outputs import plots


def write_run(result, folder, recording: bool = True) -> Path:
    """Write everything of a run into ``folder``; ``recording=False`` skips the .rrd."""
    from sstt_mj.outputs.replay import write_recording
    from sstt_mj.outputs.report import write_report

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    result.config.save(folder / "config.toml")
    arrays = result.histories.as_arrays()
    E = result.entire
    arrays.update(entire_u=E.u, entire_v=E.v, entire_a_abs=E.a_abs,
                  entire_story_shear=E.story_shear)
    np.savez_compressed(folder / "histories.npz", **arrays)
    (folder / "summary.json").write_text(json.dumps(_jsonable(result.summary), indent=2))
    plots.all_figures(result, folder)
    if recording:
        write_recording(result.config, arrays, result.summary, folder / "recording.rrd")
    write_report(result.config, result.summary, folder)
    return folder


def load_histories(folder) -> dict[str, np.ndarray]:
    with np.load(Path(folder) / "histories.npz") as data:
        return {k: data[k] for k in data.files}


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def summary_table(summary: dict) -> str:
    """The short table printed at the end of a run."""
    top = summary["rms_error_percent"]["top"]
    j = summary["interface_force"]
    c = summary["compatibility_percent"]
    st = summary["stroke"]
    m = summary["motion"]
    rows = []
    if summary.get("status") == "unstable":
        rows.append(("STATUS", f"UNSTABLE, stopped at t = {summary['unstable_at_s']:.3f} s"))
    rows += [
        ("motion", f"{m['name']} x {m['scale_factor']:.4f} (PGA {m['pga_g']:.3f} g, "
                   f"{m['duration_s']:.1f} s)"),
        ("top-floor RMS error, displacement", f"{top['displacement']:.3f} %"),
        ("top-floor RMS error, velocity", f"{top['velocity']:.3f} %"),
        ("top-floor RMS error, acceleration", f"{top['acceleration']:.3f} %"),
        ("interface force J1 (delay)", f"{j['J1_ms']:.2f} ms"),
        ("interface force J2 (RMS)", f"{j['J2_percent']:.2f} %"),
        ("interface force J3 (peak)", f"{j['J3_percent']:.2f} %"),
        ("compatibility: experimental accel.", f"{c['experimental_acceleration']:.3g} %"),
        ("compatibility: computational accel.", f"{c['computational_acceleration']:.3g} %"),
        ("compatibility: interface force", f"{c['interface_force']:.3g} %"),
        ("stroke demand (peak)", f"{st['peak_mm']:.1f} mm of +-{st['limit_mm']:.0f} mm"
                                 + ("" if st["within_limit"] else "  << EXCEEDS STROKE")),
        ("table demand (peak displacement)",
         f"{m['table_demand']['peak_displacement_m'] * 1e3:.1f} mm"),
    ]
    w = max(len(a) for a, _ in rows)
    return "\n".join(f"  {a:<{w}}  {b}" for a, b in rows)
