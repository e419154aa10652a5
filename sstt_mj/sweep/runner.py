"""Parameter studies: many runs of the substructured test from one TOML spec.

A spec names a base configuration and the points to run::

    base_config = "base.toml"           # optional, relative to this spec file
    [base]                              # optional partial RunConfig, over base_config
    motion = { duration_s = 30.0 }
    [grid]                              # Cartesian product, first key varies slowest
    "cms.mass_kg" = [30.0, 52.7, 80.0]
    "actuator.added_delay_s" = [0.0, 0.01]
    [[points]]                          # extra single points, after the grid
    "interface.model" = "ideal"
    [map]                               # optional: axes and metric of the maps
    x = "cms.mass_kg"
    y = "actuator.added_delay_s"

A key is ``"section.field"`` as in a configuration file; the old spellings of moved keys
(``interface.added_delay_s``, ``rig.piston_friction_n``, ``cms.force_capacity_n``:
:data:`sstt_mj.config.ALIASES`) are accepted and keep their name as the results' column;
a hydraulic parameter is ``"actuator.hydraulic.<parameter>"``.

Every point is validated (it builds a :class:`~sstt_mj.config.RunConfig`) before any run
starts. Each point is an ordinary :func:`sstt_mj.assemble.run`, on a local process pool
or on Dask. A finished run is written at once as ``DIR/parts/<point_id>.parquet``;
``DIR/results.parquet`` is rebuilt from the finished rows every few seconds and at the
end, so a killed sweep loses only the runs in flight, and running it again into the same
folder skips the points already done. See ``docs/sweeps.md``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import pandas as pd
import tomli_w

from sstt_mj.config import ALIASES, ConfigError, RunConfig, canonical_key, read_toml
from sstt_mj.outputs import files as _files

SPEC_KEYS = ("base_config", "base", "grid", "points", "map")
STATUSES = ("ok", "unstable", "error")
BLAS_THREADS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

# Result column -> path into RunResult.summary.
METRICS: dict[str, tuple[str, ...]] = {
    "top_rms_disp_pct": ("rms_error_percent", "top", "displacement"),
    "top_rms_vel_pct": ("rms_error_percent", "top", "velocity"),
    "top_rms_acc_pct": ("rms_error_percent", "top", "acceleration"),
    "J1_ms": ("interface_force", "J1_ms"),
    "J2_pct": ("interface_force", "J2_percent"),
    "J3_pct": ("interface_force", "J3_percent"),
    "compat_exp_acc_pct": ("compatibility_percent", "experimental_acceleration"),
    "compat_comp_acc_pct": ("compatibility_percent", "computational_acceleration"),
    "compat_force_pct": ("compatibility_percent", "interface_force"),
    "stroke_peak_mm": ("stroke", "peak_mm"),
    "stroke_time_beyond_s": ("stroke", "time_beyond_limit_s"),
    "top_peak_disp_mm": ("peaks", "top_displacement_mm"),
    "base_shear_peak_n": ("peaks", "base_shear_n"),
    "scale_factor": ("motion", "scale_factor"),
    "force_clamped_samples": ("controller", "force_clamped_samples"),
}
COLUMNS = (["point_id", "status", "error", "unstable_time_s", "wall_time_s", "motion_name",
            "stroke_limit_mm", "within_limit", "table_peak_disp_mm"] + list(METRICS))
"""Result columns besides the swept fields."""


class SweepError(ConfigError):
    """A sweep spec, output folder or backend that cannot be used."""


@dataclass(frozen=True)
class Point:
    """One run of a sweep.

    Attributes
    ----------
    point_id : str
        First 16 hex digits of the SHA-1 of the resolved configuration's canonical JSON.
    overrides : dict
        The ``"section.field": value`` pairs the spec set for this point.
    config : dict
        The resolved configuration (``RunConfig.to_dict()``).
    """

    point_id: str
    overrides: dict
    config: dict


@dataclass
class Spec:
    """A parsed and validated sweep spec (see the module docstring)."""

    path: Path
    base: dict
    grid: dict[str, list]
    points_table: list[dict]
    map: dict
    points: list[Point] = field(default_factory=list)

    @property
    def swept(self) -> list[str]:
        """Every field some point sets, grid axes first, in spec order."""
        keys = list(self.grid)
        for p in self.points_table:
            keys += [k for k in p if k not in keys]
        return keys

    def to_toml(self) -> str:
        """The resolved spec: full base configuration, grid, points and map."""
        data = {"base": self.base}
        if self.grid:
            data["grid"] = self.grid
        if self.points_table:
            data["points"] = self.points_table
        if self.map:
            data["map"] = self.map
        return (f"# sstt sweep spec, resolved from {self.path}\n"
                f"# re-run with: sstt sweep THIS_FILE --out THIS_FOLDER\n" + tomli_w.dumps(data))


# ---- the spec ---------------------------------------------------------------------------
def point_id(config: dict) -> str:
    """Stable id of a resolved configuration dict: SHA-1 of canonical JSON, 16 hex."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"))
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def _flat(table: dict, where: str) -> dict[str, Any]:
    """``{"cms": {"mass_kg": v}}`` (TOML dotted keys) and ``{"cms.mass_kg": v}`` alike."""
    out = {}

    def walk(prefix, t):
        for key, value in t.items():
            name = f"{prefix}{key}"
            if isinstance(value, dict):
                walk(f"{name}.", value)
            else:
                out[name] = value

    walk("", table)
    for key in out:
        _check_key(key, where)
    return out


def _split(key: str) -> tuple[str, str, str]:
    """``(section, field, parameter)`` of today's spelling: ``parameter`` is the hydraulic
    parameter of ``actuator.hydraulic.<parameter>``, else empty."""
    sec, _, name = key.partition(".")
    name, _, sub = name.partition(".")
    sec, name = canonical_key(sec, name)
    return sec, name, sub


def _check_key(key: str, where: str) -> None:
    sections = {f.name: f.default_factory for f in dataclasses.fields(RunConfig)}
    sec, _, name = key.partition(".")
    if sec == "actuator" and name.startswith("hydraulic."):
        from sstt_mj.experimental.hydraulic import PARAMETER_BOUNDS

        param = name.partition(".")[2]
        if param not in PARAMETER_BOUNDS:
            raise SweepError(f"{where}: key {key!r}: unknown hydraulic parameter "
                             f"(known: {', '.join(PARAMETER_BOUNDS)})")
        return
    if (sec, name) in ALIASES:
        return
    if not name or "." in name:
        raise SweepError(f"{where}: key {key!r} must be 'section.field'")
    if sec not in sections:
        raise SweepError(f"{where}: key {key!r}: unknown section {sec!r} "
                         f"(known: {', '.join(sections)})")
    known = [f.name for f in dataclasses.fields(sections[sec])]
    if name not in known:
        raise SweepError(f"{where}: key {key!r}: unknown field of [{sec}] "
                         f"(known: {', '.join(known)})")


def _resolve_path(value, base_dir: Path):
    """A relative motion file is relative to the file that names it."""
    if not isinstance(value, str) or not value:
        return value
    p = Path(value).expanduser()
    return str(p if p.is_absolute() else (base_dir / p).resolve())


def load_spec(path) -> Spec:
    """Read and validate a sweep spec; every point builds a RunConfig.

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML spec.

    Returns
    -------
    Spec
        With ``points`` expanded (grid first, then ``[[points]]``; duplicates dropped).

    Raises
    ------
    SweepError, ConfigError
        Naming the spec file and the offending key or point.
    """
    path = Path(path)
    data = read_toml(path, SweepError)
    for key in data:
        if key not in SPEC_KEYS:
            raise SweepError(f"{path}: unknown top-level key {key!r} "
                             f"(known: {', '.join(SPEC_KEYS)})")
    here = path.resolve().parent

    base = RunConfig().to_dict()
    if "base_config" in data:
        bc = Path(data["base_config"]).expanduser()
        bc = bc if bc.is_absolute() else here / bc
        try:
            bc_data = read_toml(bc, SweepError)
        except SweepError as exc:
            raise SweepError(f"{path}: base_config: {exc}") from None
        if bc_data.get("motion", {}).get("file"):
            bc_data["motion"]["file"] = _resolve_path(bc_data["motion"]["file"], bc.parent)
        base = RunConfig.from_dict(bc_data, where=str(bc)).to_dict()
    if "base" in data:
        if not isinstance(data["base"], dict):
            raise SweepError(f"{path}: [base] must be a table of sections")
        over = _flat(data["base"], f"{path}: [base]")
        base = _apply(base, over, here)
        base = RunConfig.from_dict(base, where=f"{path}: [base]").to_dict()

    grid = _flat(data.get("grid", {}), f"{path}: [grid]")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise SweepError(f"{path}: [grid] {key!r}: must be a non-empty list of values")
    if "motion.file" in grid:
        grid["motion.file"] = [_resolve_path(v, here) for v in grid["motion.file"]]
    table = data.get("points", [])
    if not isinstance(table, list) or not all(isinstance(p, dict) for p in table):
        raise SweepError(f"{path}: points must be an array of tables ([[points]])")
    points_table = [_flat(p, f"{path}: [[points]] #{i + 1}") for i, p in enumerate(table)]
    for p in points_table:
        if "motion.file" in p:
            p["motion.file"] = _resolve_path(p["motion.file"], here)
    if not grid and not points_table:
        raise SweepError(f"{path}: nothing to run: give a [grid] or [[points]]")

    spec = Spec(path, base, grid, points_table, dict(data.get("map", {})))
    combos = [(f"[grid] point {i + 1}", dict(zip(grid, vals)))
              for i, vals in enumerate(itertools.product(*grid.values()))] if grid else []
    combos += [(f"[[points]] #{i + 1}", p) for i, p in enumerate(points_table)]
    seen = set()
    for where, over in combos:
        desc = ", ".join(f"{k} = {v!r}" for k, v in over.items())
        cfg = RunConfig.from_dict(_apply(base, over, here), where=f"{path}: {where} ({desc})")
        cfg_dict = cfg.to_dict()
        if cfg.motion.file and not Path(cfg.motion.file).exists():
            raise SweepError(f"{path}: {where} ({desc}): motion.file "
                             f"{cfg.motion.file!r}: file not found")
        pid = point_id(cfg_dict)
        if pid not in seen:
            seen.add(pid)
            spec.points.append(Point(pid, over, cfg_dict))
    _check_map(spec)
    return spec


def _apply(base: dict, overrides: dict, here: Path) -> dict:
    out = {sec: dict(vals) for sec, vals in base.items()}
    for key, value in overrides.items():
        sec, name, sub = _split(key)
        if sub:
            out[sec][name] = {**out[sec].get(name, {}), sub: value}
        else:
            out[sec][name] = _resolve_path(value, here) if key == "motion.file" else value
    return out


def _check_map(spec: Spec) -> None:
    for key in spec.map:
        if key not in ("x", "y", "metric"):
            raise SweepError(f"{spec.path}: [map] unknown key {key!r} (known: x, y, metric)")
    for axis in ("x", "y"):
        if axis in spec.map and spec.map[axis] not in spec.swept:
            raise SweepError(f"{spec.path}: [map] {axis} = {spec.map[axis]!r} is not a "
                             f"swept field (swept: {', '.join(spec.swept)})")
    metric = spec.map.get("metric")
    if metric is not None and metric not in METRICS:
        raise SweepError(f"{spec.path}: [map] metric = {metric!r}: unknown "
                         f"(known: {', '.join(METRICS)})")


def map_axes(spec: Spec) -> tuple[str, str] | None:
    """The two fields to map: ``[map] x, y`` or the first two numeric multi-valued axes."""
    if "x" in spec.map and "y" in spec.map:
        return spec.map["x"], spec.map["y"]

    def numeric(key):
        vals = {_cell(p.config, key) for p in spec.points}
        return len(vals) > 1 and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                     for v in vals)

    axes = [k for k in spec.grid if numeric(k)] + [k for k in spec.swept
                                                    if k not in spec.grid and numeric(k)]
    return (axes[0], axes[1]) if len(axes) >= 2 else None


def _cell(config: dict, key: str):
    sec, name, sub = _split(key)
    value = config[sec][name]
    if sub:
        value = value.get(sub, None) if isinstance(value, dict) else None
    return json.dumps(value) if isinstance(value, list) else value


# ---- one run ----------------------------------------------------------------------------
def run_point(config: dict) -> dict:
    """Run one resolved configuration; never raises for a failed or unstable run.

    Parameters
    ----------
    config : dict
        ``RunConfig.to_dict()`` of the point.

    Returns
    -------
    dict
        ``status`` ("ok", "unstable", "error"), ``error``, ``unstable_time_s``,
        ``wall_time_s`` and the flattened summary metrics (see :data:`METRICS`).
    """
    from sstt_mj import assemble
    from sstt_mj.coupling.loop import UnstableRunError

    t0 = time.perf_counter()
    row = {"status": "ok", "error": "", "unstable_time_s": math.nan}
    try:
        cfg = RunConfig.from_dict(config)
        row["stroke_limit_mm"] = cfg.cms.stroke_limit_m * 1e3
        summary = assemble.run(cfg).summary
    except UnstableRunError as exc:
        row.update(status="unstable", error=str(exc), unstable_time_s=float(exc.time_s))
    except Exception as exc:  # a failed run is a result, not the end of the sweep
        row.update(status="error", error=f"{type(exc).__name__}: {exc}")
    else:
        for col, keys in METRICS.items():
            row[col] = _dig(summary, keys)
        row["within_limit"] = _dig(summary, ("stroke", "within_limit"))
        row["motion_name"] = _dig(summary, ("motion", "name"))
        peak = _dig(summary, ("motion", "table_demand", "peak_displacement_m"))
        row["table_peak_disp_mm"] = None if peak is None else peak * 1e3
    row["wall_time_s"] = time.perf_counter() - t0
    return row


def _dig(d, keys):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def _frame(rows: list[dict], swept: list[str]) -> pd.DataFrame:
    """Rows as a table with fixed column order and dtypes."""
    df = pd.DataFrame(rows)
    for col in COLUMNS + swept:
        if col not in df:
            df[col] = None
    for col in ["unstable_time_s", "wall_time_s", "stroke_limit_mm",
                "table_peak_disp_mm"] + list(METRICS):
        df[col] = pd.to_numeric(df[col], errors="coerce").astype("float64")
    df["within_limit"] = df["within_limit"].astype("boolean")
    for col in ("status", "error", "motion_name"):
        df[col] = df[col].astype("string")
    order = ["point_id"] + swept + [c for c in COLUMNS if c != "point_id"]
    return df[order + [c for c in df.columns if c not in order]]


def _atomic_parquet(df: pd.DataFrame, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    df.to_parquet(tmp, index=False)
    os.replace(tmp, path)


# ---- backends ---------------------------------------------------------------------------
def _run_local(todo: list[Point], workers: int) -> Iterator[tuple[Point, dict]]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # One BLAS thread per worker (as Dask's nannies do): the workers are the parallelism.
    saved = {k: os.environ.get(k) for k in BLAS_THREADS}
    os.environ.update({k: v or "1" for k, v in saved.items()})
    try:
        ex = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
        futures = {ex.submit(run_point, p.config): p for p in todo}
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k)
    try:
        for fut in as_completed(futures):
            try:
                row = fut.result()
            except Exception as exc:  # a worker process died (BrokenProcessPool)
                row = {"status": "error", "error": f"{type(exc).__name__}: {exc}"}
            yield futures[fut], row
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


def _run_dask(todo: list[Point], workers: int, scheduler: str | None
              ) -> Iterator[tuple[Point, dict]]:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise SweepError("--dask/--scheduler need dask.distributed: "
                         "pip install sstt-mj[cluster]") from None
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        futures = {client.submit(run_point, p.config, pure=False): p for p in todo}
        for fut in as_completed(futures):
            try:
                row = fut.result()
            except Exception as exc:  # e.g. KilledWorker
                row = {"status": "error", "error": f"{type(exc).__name__}: {exc}"}
            yield futures[fut], row
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ---- the sweep --------------------------------------------------------------------------
@dataclass
class SweepReport:
    """What a sweep did: folder, counts, result table and maps."""

    out: Path
    total: int
    skipped: int
    ran: int
    counts: dict[str, int]
    results: Path
    maps: list[Path]


def read_parts(parts_dir: Path) -> dict[str, dict]:
    """The finished rows under ``parts_dir``, by point id."""
    rows = {}
    for f in sorted(Path(parts_dir).glob("*.parquet")):
        for row in pd.read_parquet(f).to_dict("records"):
            rows[row["point_id"]] = row
    return rows


def run_sweep(spec_path, out=None, workers: int | None = None, backend: str = "local",
              scheduler: str | None = None, retry_errors: bool = False,
              map_fields: tuple[str, str] | None = None, progress: bool = True,
              flush_every_s: float = 10.0, log=print) -> SweepReport:
    """Validate a spec, run its missing points and write results and maps.

    Parameters
    ----------
    spec_path : str or pathlib.Path
        The sweep spec (TOML).
    out : str or pathlib.Path, optional
        Output folder (default ``runs/sweep_<spec stem>``).
    workers : int, optional
        Worker processes (default ``os.cpu_count()``).
    backend : {"local", "dask"}
        Local process pool or Dask (a LocalCluster unless `scheduler` is given).
    scheduler : str, optional
        Address of an existing Dask scheduler (implies ``backend="dask"``).
    retry_errors : bool
        Run again the points whose recorded status is "error".
    map_fields : (str, str), optional
        Axes of the maps; default ``[map] x, y`` of the spec or the first two numeric axes.
    progress : bool
        Show a tqdm progress bar on stderr.
    flush_every_s : float
        Rebuild ``results.parquet`` at most this often while running.
    log : callable
        Receives the one-line messages (``print`` by default).

    Returns
    -------
    SweepReport
    """
    from tqdm import tqdm

    spec = load_spec(spec_path)
    if map_fields:
        for f in map_fields:
            if f not in spec.swept:
                raise SweepError(f"--map: {f!r} is not a swept field "
                                 f"(swept: {', '.join(spec.swept)})")
    out = Path(out) if out else Path("runs") / f"sweep_{spec.path.stem}"
    parts = out / "parts"
    parts.mkdir(parents=True, exist_ok=True)
    _files.write_text(out / "spec.toml", spec.to_toml())
    workers = workers or os.cpu_count() or 1
    if scheduler:
        backend = "dask"

    ids = {p.point_id for p in spec.points}
    done = {k: v for k, v in read_parts(parts).items() if k in ids}
    redo = {k for k, v in done.items() if retry_errors and v["status"] == "error"}
    todo = [p for p in spec.points if p.point_id not in done or p.point_id in redo]
    skipped = len(spec.points) - len(todo)
    results = out / "results.parquet"
    swept = spec.swept

    def flush():
        rows = []
        for p in spec.points:
            if p.point_id in done:
                row = dict(done[p.point_id])
                row.update({k: _cell(p.config, k) for k in swept})
                rows.append(row)
        if rows:
            _atomic_parquet(_frame(rows, swept), results)

    log(f"sstt sweep: {len(spec.points)} points, {skipped} already done, {len(todo)} to run "
        f"on {backend} ({'scheduler ' + scheduler if scheduler else f'{workers} workers'})"
        f" -> {out}")
    bar = tqdm(total=len(spec.points), initial=skipped, unit="run", desc="sstt sweep",
               disable=not progress, file=sys.stderr, mininterval=0.5)
    bar.set_postfix(skipped=skipped)
    ran, last = 0, time.monotonic()
    if todo:
        runner = (_run_dask(todo, workers, scheduler) if backend == "dask"
                  else _run_local(todo, workers))
        try:
            for p, row in runner:
                row = {"point_id": p.point_id, **{k: _cell(p.config, k) for k in swept}, **row}
                _atomic_parquet(_frame([row], swept), parts / f"{p.point_id}.parquet")
                done[p.point_id] = row
                ran += 1
                bar.update(1)
                bad = [r["status"] for r in done.values()]
                bar.set_postfix(skipped=skipped, unstable=bad.count("unstable"),
                                error=bad.count("error"))
                if time.monotonic() - last > flush_every_s:
                    flush()
                    last = time.monotonic()
        finally:
            bar.close()
            flush()
    else:
        bar.close()
        flush()

    statuses = [done[p.point_id]["status"] for p in spec.points]
    counts = {s: statuses.count(s) for s in STATUSES}
    maps = []
    axes = map_fields or map_axes(spec)
    if axes and results.exists():
        from sstt_mj.sweep.maps import make_maps

        maps = make_maps(results, out, *axes, metric=spec.map.get("metric"))
    elif not axes:
        log("sstt sweep: no maps (need two swept numeric fields; see --map)")
    log(f"sstt sweep: ok {counts['ok']}, unstable {counts['unstable']}, error "
        f"{counts['error']} ({ran} run now, {skipped} skipped) -> {results}")
    for m in maps:
        log(f"  map: {m}")
    return SweepReport(out, len(spec.points), skipped, ran, counts, results, maps)
