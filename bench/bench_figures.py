"""Cost of a run folder's figures: ``plots.all_figures`` of a short run and of the paper case.

Usage: python bench/bench_figures.py [MOTION_FILE] [--repeat N]

Runs a 2 s default run and the paper case (Chi-Chi TCU068-E at 0.5 g from ../shared if
present, else the embedded motion's full duration), then draws and saves every figure of
each ``--repeat`` times (3 by default) in this one process, after one unmeasured round (the
first figures of a process pay matplotlib's font cache and imports). Prints per figure the
CPU time of its ``figures.save`` (layout, tight box, PNG, SVG), of the whole figure (making
it included), and their totals; each the least of the repeats (the least disturbed by other
work), CPU time of this process (``time.process_time``), so that other work on the machine
counts less.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from sstt_mj import assemble
from sstt_mj.config import RunConfig
from sstt_mj.outputs import figures, plots  # plots selects matplotlib's Agg backend

CHICHI = Path(__file__).resolve().parents[2] / "shared" / "ground_motions" / \
    "RSN1505_CHICHI_TCU068-E.AT2"
FIGURES = ("interface_force", "top_floor", "stroke", "ground_motion", "strong_motion")


def figure_times(result, folder: Path, repeat: int) -> dict[str, tuple[float, float]]:
    """Per figure: (least CPU seconds in ``figures.save``, least CPU seconds of the whole
    figure) over ``repeat`` rounds of ``plots.all_figures``."""
    save, best = figures.save, {}
    in_save = {}

    def timed(fig, path):
        t0 = time.process_time()
        try:
            return save(fig, path)
        finally:
            in_save[Path(path).stem] = time.process_time() - t0

    figures.save = timed   # looked up on the module at each call (see figures.save)
    try:
        for k in range(repeat + 1):
            for name in FIGURES:
                t0 = time.process_time()
                getattr(plots, name)(result, folder / f"{name}.png")
                whole = time.process_time() - t0
                if k:   # round 0: matplotlib's first figures of the process
                    s, w = best.get(name, (float("inf"), float("inf")))
                    best[name] = (min(s, in_save[name]), min(w, whole))
    finally:
        figures.save = save
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("motion", nargs="?", default=str(CHICHI) if CHICHI.exists() else "")
    ap.add_argument("--repeat", type=int, default=3, help="measured rounds; default 3")
    a = ap.parse_args()
    cases = {"short run (2 s)": RunConfig().replace(motion={"duration_s": 2.0}),
             "paper case": RunConfig().replace(motion={"file": a.motion})}
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"figures.save: PNG {figures.PNG_DPI} dpi (zlib level {figures.PNG_COMPRESS_LEVEL}) "
          f"and SVG; least CPU time of {a.repeat} rounds; load average {load:.1f}")
    with tempfile.TemporaryDirectory() as tmp:
        for label, cfg in cases.items():
            result = assemble.run(cfg)
            T = float(result.histories.t[-1])
            times = figure_times(result, Path(tmp), a.repeat)
            print(f"\n{label}: {result.motion.name}, {T:.0f} s simulated")
            print(f"  {'figure':18s} {'save [s]':>9s} {'whole [s]':>10s}")
            for name, (s, w) in times.items():
                print(f"  {name:18s} {s:9.3f} {w:10.3f}")
            print(f"  {'total':18s} {sum(s for s, _ in times.values()):9.3f} "
                  f"{sum(w for _, w in times.values()):10.3f}")


if __name__ == "__main__":
    main()
