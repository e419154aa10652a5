"""Stability and feasibility maps of a sweep: heatmaps over two swept fields.

``map_rms.png`` shows the top-floor displacement RMS error (paper Eqn 4.1) and
``map_stroke.png`` the peak stroke demand of the controlled mass. In both, a hatched grey
cell is a point where the run went unstable, a cell marked "error" failed, and a red
outline marks a point whose stroke exceeds the actuator's limit (infeasible on the rig)
and "F sat." a point where the actuator reached its force capacity without diverging.
When the sweep has other axes too, a cell shows the worst case over them. A run whose
status is "limits exceeded" completed: its value is shown, with its marks.

``box_metrics.png`` (:func:`make_boxplots`) shows a random sweep's ``[sample]`` draws: the
top-floor RMS error and J1-J3, one box per grid group (e.g. per compensator), every draw as
a dot, the worst one ringed, and the count of unstable and failed draws under each box.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from sstt_mj.outputs import figures
from sstt_mj.outputs.status import ERROR, LIMITS_EXCEEDED, OK, UNSTABLE

LABELS = {
    "top_rms_disp_pct": "top-floor displacement RMS error [%]",
    "top_rms_vel_pct": "top-floor velocity RMS error [%]",
    "top_rms_acc_pct": "top-floor acceleration RMS error [%]",
    "stroke_peak_mm": "peak stroke [mm]",
    "J1_ms": "J1 interface force delay [ms]",
    "J2_pct": "J2 interface force RMS error [%]",
    "J3_pct": "J3 interface force peak error [%]",
    "compat_force_pct": "interface force compatibility error [%]",
}


def cell_table(df: pd.DataFrame, x: str, y: str, metric: str) -> dict:
    """Reduce a result table to cells over ``x`` and ``y``.

    Parameters
    ----------
    df : pandas.DataFrame
        The sweep's ``results.parquet``.
    x, y : str
        Swept numeric columns.
    metric : str
        Result column to show.

    Returns
    -------
    dict
        ``xs``, ``ys`` (sorted values), ``value`` (worst ``metric`` of the cell's completed
        runs, status "ok" or "limits exceeded";
        NaN if none), ``unstable``, ``error``, ``beyond`` (stroke > limit) and
        ``saturated`` (force capacity reached) boolean arrays
        of shape (len(ys), len(xs)), ``per_cell`` (most runs in one cell) and ``limit``.
    """
    for col in (x, y):
        if col not in df:
            raise ValueError(f"{col!r} is not a column of the results")
        if not pd.api.types.is_numeric_dtype(df[col]) or pd.api.types.is_bool_dtype(df[col]):
            raise ValueError(f"{col!r} is not numeric; a map needs two numeric fields")
    xs, ys = np.sort(df[x].unique()), np.sort(df[y].unique())
    shape = (len(ys), len(xs))
    value = np.full(shape, np.nan)
    unstable, error, beyond, saturated = (np.zeros(shape, bool) for _ in range(4))
    per_cell = 1
    for (xv, yv), g in df.groupby([x, y]):
        j, i = np.searchsorted(xs, xv), np.searchsorted(ys, yv)
        per_cell = max(per_cell, len(g))
        ok = g[g["status"].isin([OK, LIMITS_EXCEEDED])]
        unstable[i, j] = (g["status"] == UNSTABLE).any()
        error[i, j] = ok.empty and not unstable[i, j]
        if not ok.empty:
            value[i, j] = ok[metric].max()
            beyond[i, j] = (ok["stroke_peak_mm"] > ok["stroke_limit_mm"]).any()
            saturated[i, j] = (ok["force_clamped_samples"] > 0).any()
    limit = df["stroke_limit_mm"].dropna()
    return dict(xs=xs, ys=ys, value=value, unstable=unstable, error=error, beyond=beyond,
                saturated=saturated, per_cell=per_cell, limit=float(limit.iloc[0]) if len(limit) else np.nan)


def _draw(cells: dict, x: str, y: str, label: str, title: str, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.patches import Patch, Rectangle

    v = cells["value"]
    finite = v[np.isfinite(v)]
    norm = Normalize()
    if finite.size and finite.min() > 0 and finite.max() / finite.min() > 30:
        norm = LogNorm(finite.min(), finite.max())
    nx, ny = len(cells["xs"]), len(cells["ys"])
    fig, ax = plt.subplots(figsize=(1.1 * nx + 3.2, 0.7 * ny + 2.8), layout="constrained")
    cmap = plt.get_cmap("viridis").with_extremes(bad="white")
    im = ax.imshow(np.ma.masked_invalid(v), origin="lower", aspect="auto", cmap=cmap,
                   norm=norm)
    fig.colorbar(im, ax=ax, label=label)
    for i in range(ny):
        for j in range(nx):
            if cells["unstable"][i, j]:
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, facecolor="0.8",
                                       edgecolor="0.35", hatch="xx", lw=0))
                ax.text(j, i, "unstable", ha="center", va="center", fontsize=7)
            elif cells["error"][i, j]:
                ax.text(j, i, "error", ha="center", va="center", fontsize=7, color="red")
            elif np.isfinite(v[i, j]):
                dark = norm(v[i, j]) < 0.5
                sat = "\nF sat." if cells["saturated"][i, j] else ""
                ax.text(j, i, f"{v[i, j]:.3g}{sat}", ha="center", va="center", fontsize=7,
                        color="white" if dark else "black")
            if cells["beyond"][i, j]:
                ax.add_patch(Rectangle((j - 0.46, i - 0.46), 0.92, 0.92, fill=False,
                                       edgecolor="red", lw=2))
    ax.set_xticks(range(nx), [f"{a * figures.axis_scale(x):g}" for a in cells["xs"]])
    ax.set_yticks(range(ny), [f"{a * figures.axis_scale(y):g}" for a in cells["ys"]])
    ax.set_xlabel(figures.axis_label(x))
    ax.set_ylabel(figures.axis_label(y))
    if cells["per_cell"] > 1:
        title += f"\n(worst of {cells['per_cell']} runs per cell over the other axes)"
    ax.set_title(title, fontsize=10)
    limit = cells["limit"]
    ax.legend(handles=[
        Patch(facecolor="0.8", edgecolor="0.35", hatch="xx", label="unstable"),
        Patch(fill=False, edgecolor="red", lw=2, label=f"stroke > ±{limit:g} mm"),
        Patch(fill=False, edgecolor="none", label="F sat.: force capacity reached")],
        loc="upper center", bbox_to_anchor=(0.5, -0.12 - 0.5 / (ny + 2)), ncol=3, fontsize=8,
        frameon=False)
    return figures.save(fig, path)


def make_maps(results_parquet, out_dir, x: str, y: str, metric: str | None = None
              ) -> list[Path]:
    """Write the stability and feasibility maps of a sweep.

    Parameters
    ----------
    results_parquet : str or pathlib.Path
        A sweep's ``results.parquet``.
    out_dir : str or pathlib.Path
        Folder of the PNGs.
    x, y : str
        Swept numeric fields (columns), e.g. ``"cms.mass_kg"``.
    metric : str, optional
        Another result column to map as well, to ``map_<metric>.png``.

    Returns
    -------
    list of pathlib.Path
        ``map_rms.png``, ``map_stroke.png`` (and the extra metric's map).
    """
    df = pd.read_parquet(results_parquet)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    jobs = [("top_rms_disp_pct", "map_rms.png", "Stability: top-floor displacement error"),
            ("stroke_peak_mm", "map_stroke.png", "Feasibility: peak stroke of the CMS")]
    if metric and metric not in ("top_rms_disp_pct", "stroke_peak_mm"):
        jobs.append((metric, f"map_{metric}.png", LABELS.get(metric, metric)))
    paths = []
    for col, name, title in jobs:
        cells = cell_table(df, x, y, col)
        paths.append(_draw(cells, x, y, LABELS.get(col, col), title, out_dir / name))
    return paths


BOX_METRICS = ("top_rms_disp_pct", "J1_ms", "J2_pct", "J3_pct")


def make_boxplots(results_parquet, out_dir, by: list[str], metrics=BOX_METRICS,
                  name: str = "box_metrics.png") -> Path:
    """Box plots of a random sweep's metrics, one box per group of the grid keys ``by``.

    Parameters
    ----------
    results_parquet : str or pathlib.Path
        A sweep's ``results.parquet`` with a ``draw`` column (rows without a draw, the
        ``[[points]]``, are left out).
    out_dir : str or pathlib.Path
        Folder of the PNG.
    by : list of str
        The grid keys whose values make the groups (empty: one box of all draws).
    metrics : sequence of str
        One panel per result column.

    Returns
    -------
    pathlib.Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    df = pd.read_parquet(results_parquet)
    if "draw" in df:
        df = df[df["draw"].notna()]
    groups = ([("all draws", df)] if not by else
              [(", ".join(str(v) for v in (k if isinstance(k, tuple) else (k,))), g)
               for k, g in df.groupby(by, sort=False, dropna=False)])
    ncol = 2 if len(metrics) > 1 else 1
    nrow = -(-len(metrics) // ncol)
    fig, axes = plt.subplots(nrow, ncol, squeeze=False, layout="constrained",
                             figsize=(max(6.0, 1.3 * len(groups) * ncol + 2.0), 3.4 * nrow))
    rng = np.random.default_rng(0)  # jitter of the dots only
    for ax, metric in zip(axes.flat, metrics):
        data, labels = [], []
        for label, g in groups:
            done = g[g["status"].isin([OK, LIMITS_EXCEEDED])]
            v = pd.to_numeric(done[metric], errors="coerce").dropna().to_numpy()
            data.append(v)
            bad = [f"{(g['status'] == s).sum()} {s}" for s in (UNSTABLE, ERROR)
                   if (g["status"] == s).any()]
            labels.append(label + (f"\n({', '.join(bad)})" if bad else ""))
        pos = np.arange(1, len(data) + 1)
        filled = [i for i, v in enumerate(data) if len(v)]
        if filled:
            ax.boxplot([data[i] for i in filled], positions=pos[filled], widths=0.55,
                       whis=(5, 95), showfliers=False, medianprops={"color": "C1"})
        for i, v in enumerate(data):
            if not len(v):
                ax.text(pos[i], 0.5, "no completed\ndraw", transform=ax.get_xaxis_transform(),
                        ha="center", va="center", fontsize=8, color="red")
                continue
            xs = pos[i] + rng.uniform(-0.12, 0.12, len(v))
            ax.plot(xs, v, ".", color="C0", alpha=0.6, ms=4)
            w = int(np.argmax(np.abs(v) if metric == "J1_ms" else v))
            ax.plot(xs[w], v[w], "o", mfc="none", mec="red", ms=9)
        ax.set_xticks(pos, labels, fontsize=8)
        ax.set_xlim(0.4, len(data) + 0.6)
        ax.set_ylabel(LABELS.get(metric, metric), fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    for ax in list(axes.flat)[len(metrics):]:
        ax.set_visible(False)
    n = int(df["draw"].nunique()) if "draw" in df else len(df)
    fig.suptitle(f"{n} random draws per group (box: quartiles, whiskers: 5-95 %, "
                 f"red ring: worst)"
                 f"{' by ' + ', '.join(figures.words(k) for k in by) if by else ''}",
                 fontsize=9)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return figures.save(fig, out_dir / name)
