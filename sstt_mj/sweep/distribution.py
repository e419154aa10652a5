"""The outcome of a random sweep (``[sample]``): the distribution of its metrics per grid
group, and which sampled parameter drives the worst outcomes.

:func:`summarize` gives, per group of the grid's keys (e.g. per ``compensator.kind``) and per
metric, the median, the 5 and 95 % percentiles and the worst draw over the draws that
completed (status "ok" or "limits exceeded"), with the count of each status. The worst is
the largest value, or for ``J1_ms`` (a signed delay) the largest magnitude.

:func:`drivers` ranks the sampled parameters of each group by the Spearman rank correlation
(:func:`scipy.stats.spearmanr`) between the parameter and a metric over the group's draws.
A draw that went unstable counts as worse than every completed one (its metric is ranked
above all of them); an "error" draw (a software or input fault) is left out. A large
``|rho|`` says the parameter orders the outcomes; its sign says whether raising it makes
them worse.

:func:`write_distribution` writes both as ``distribution.json`` and the box plot
(:func:`sstt_mj.sweep.maps.make_boxplots`) into the sweep folder.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from sstt_mj.outputs import files as _files
from sstt_mj.outputs.status import ERROR, LIMITS_EXCEEDED, OK, STATUSES, UNSTABLE

METRICS = ("top_rms_disp_pct", "J1_ms", "J2_pct", "J3_pct")
"""The metrics summarised by default: top-floor displacement RMS error, J1-J3."""
SIGNED = ("J1_ms",)
"""Metrics whose worst value is the largest magnitude, not the largest value."""
COMPLETED = (OK, LIMITS_EXCEEDED)
DISTRIBUTION = "distribution.json"


def group_label(keys: dict) -> str:
    """``"compensator.kind = adaptive"`` (``"all draws"`` without a grid)."""
    return ", ".join(f"{k} = {v}" for k, v in keys.items()) or "all draws"


def _groups(df: pd.DataFrame, by: list[str]):
    if not by:
        yield {}, df
        return
    for values, g in df.groupby(by, sort=False, dropna=False):
        values = values if isinstance(values, tuple) else (values,)
        yield {k: (v.item() if hasattr(v, "item") else v) for k, v in zip(by, values)}, g


def _worst_index(values: pd.Series, metric: str):
    if values.empty:
        return None
    return (values.abs() if metric in SIGNED else values).idxmax()


def summarize(df: pd.DataFrame, by: list[str], metrics=METRICS) -> list[dict]:
    """The distribution of each metric per group.

    Parameters
    ----------
    df : pandas.DataFrame
        A random sweep's ``results.parquet`` (rows of ``[[points]]``, without a draw, are
        left out).
    by : list of str
        The grid keys that make the groups (empty: one group).
    metrics : sequence of str
        Result columns.

    Returns
    -------
    list of dict
        Per group: ``group`` (the keys' values), ``label``, ``draws``, ``counts`` (per
        status) and ``metrics``: per metric ``n``, ``median``, ``p5``, ``p95``, ``worst``
        and ``worst_draw`` (None when no draw completed).
    """
    if "draw" in df:
        df = df[df["draw"].notna()]
    out = []
    for keys, g in _groups(df, by):
        done = g[g["status"].isin(COMPLETED)]
        entry = {"group": keys, "label": group_label(keys), "draws": int(len(g)),
                 "counts": {s: int((g["status"] == s).sum()) for s in STATUSES},
                 "metrics": {}}
        for m in metrics:
            v = pd.to_numeric(done[m], errors="coerce").dropna()
            i = _worst_index(v, m)
            entry["metrics"][m] = {
                "n": int(len(v)),
                "median": float(v.median()) if len(v) else None,
                "p5": float(np.percentile(v, 5)) if len(v) else None,
                "p95": float(np.percentile(v, 95)) if len(v) else None,
                "worst": None if i is None else float(v[i]),
                "worst_draw": None if i is None or "draw" not in g else int(g.loc[i, "draw"])}
        out.append(entry)
    return out


def drivers(df: pd.DataFrame, by: list[str], parameters: list[str],
            metric: str = "top_rms_disp_pct") -> list[dict]:
    """Rank the sampled parameters by how they order a metric, per group.

    Parameters
    ----------
    df : pandas.DataFrame
        A random sweep's ``results.parquet``.
    by : list of str
        The grid keys that make the groups.
    parameters : list of str
        The sampled columns.
    metric : str
        The outcome (larger is worse; an unstable draw is the worst, see the module).

    Returns
    -------
    list of dict
        Per group: ``group``, ``label``, ``metric``, ``n`` (draws ranked), ``worst_draw``
        and ``ranking``: per parameter (largest ``|rho|`` first) ``parameter``, ``rho``,
        ``p_value`` (None when it cannot be computed: fewer than 3 draws, or a constant
        column) and ``worst_value`` (the parameter in the worst draw).
    """
    from scipy.stats import spearmanr

    if "draw" in df:
        df = df[df["draw"].notna()]
    out = []
    for keys, g in _groups(df, by):
        g = g[g["status"] != ERROR]
        y = pd.to_numeric(g[metric], errors="coerce").to_numpy(float)
        y = np.where(g["status"].to_numpy() == UNSTABLE, np.inf, y)
        keep = ~np.isnan(y)
        g, y = g[keep], y[keep]
        if metric in SIGNED:
            y = np.abs(y)
        worst = int(np.argmax(y)) if len(y) else None
        ranking = []
        for p in parameters:
            x = pd.to_numeric(g[p], errors="coerce").to_numpy(float)
            rho = pval = None
            if len(y) >= 3 and np.ptp(x) > 0 and len(set(y)) > 1:
                # rank-based: an infinite (unstable) outcome is simply the highest rank
                r = spearmanr(x, np.where(np.isinf(y), np.nanmax(y[np.isfinite(y)],
                                                                 initial=0.0) + 1.0, y))
                rho, pval = float(r.statistic), float(r.pvalue)
                if not math.isfinite(rho):
                    rho = pval = None
            ranking.append({"parameter": p, "rho": rho, "p_value": pval,
                            "worst_value": None if worst is None else float(x[worst])})
        ranking.sort(key=lambda r: -abs(r["rho"]) if r["rho"] is not None else 1.0)
        out.append({"group": keys, "label": group_label(keys), "metric": metric,
                    "n": int(len(y)),
                    "worst_draw": (None if worst is None or "draw" not in g
                                   else int(g["draw"].iloc[worst])),
                    "ranking": ranking})
    return out


def report_lines(summary: list[dict], ranks: list[dict],
                 metric: str = "top_rms_disp_pct") -> list[str]:
    """One line per group: the metric's median, 5-95 % and worst, the statuses and the
    parameter that orders it most."""
    lines = []
    for s, d in zip(summary, ranks):
        m = s["metrics"][metric]
        bad = ", ".join(f"{k} {v}" for k, v in s["counts"].items() if v and k != OK)
        head = f"  {s['label']}: {metric}"
        if m["n"]:
            head += (f" median {m['median']:.3g}, 5-95 % {m['p5']:.3g}-{m['p95']:.3g}, "
                     f"worst {m['worst']:.3g} (draw {m['worst_draw']})")
        else:
            head += " no completed draw"
        if bad:
            head += f"; {bad}"
        top = d["ranking"][0] if d["ranking"] else None
        if top and top["rho"] is not None:
            head += f"; driver {top['parameter']} (Spearman rho {top['rho']:+.2f})"
        lines.append(head)
    return lines


def write_distribution(results_parquet, out_dir, by: list[str], parameters: list[str]
                       ) -> tuple[Path, Path, list[str]]:
    """Write ``distribution.json`` (summary and drivers of every metric) and the box plot.

    Returns
    -------
    (pathlib.Path, pathlib.Path, list of str)
        The JSON, the figure and :func:`report_lines` for the log.
    """
    from sstt_mj.sweep.maps import make_boxplots

    df = pd.read_parquet(results_parquet)
    out_dir = Path(out_dir)
    summary = summarize(df, by)
    ranks = {m: drivers(df, by, parameters, m) for m in METRICS}
    data = {"groups_by": by, "parameters": parameters, "summary": summary,
            "drivers": ranks}
    path = _files.write_text(out_dir / DISTRIBUTION,
                             json.dumps(_files.jsonable(data), indent=2) + "\n")
    figure = make_boxplots(results_parquet, out_dir, by)
    header = [f"sstt sweep: distribution over the draws (median, 5-95 %, worst) -> {path}"]
    return path, figure, header + report_lines(summary, ranks["top_rms_disp_pct"])
