"""Sweep throughput: runs per minute with 1 and 2 local workers, side by side.

Usage: python bench/bench_sweep.py [--points N] [--duration S] [--dask]

Runs the same small sweep (N points of the paper case on the embedded motion, the first
S seconds, a grid over ``cms.mass_kg``) into fresh folders with 1 and 2 workers and prints
the throughput of each (wall time includes starting the worker processes) and the ratio.
"""

from __future__ import annotations

import argparse
import os
import tempfile

import pandas as pd
import time
from pathlib import Path

from sstt_mj.sweep.runner import run_sweep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=12)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--dask", action="store_true", help="also measure a Dask LocalCluster")
    a = ap.parse_args()
    masses = ", ".join(f"{30.0 + 10.0 * k:.1f}" for k in range(a.points))
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "bench.toml"
        spec.write_text(f'[base]\nmotion = {{ duration_s = {a.duration} }}\n'
                        f'[grid]\n"cms.mass_kg" = [{masses}]\n')
        cases = [("local", 1), ("local", 2)] + ([("dask", 1), ("dask", 2)] if a.dask else [])
        rate = {}
        for backend, workers in cases:
            t0 = time.perf_counter()
            rep = run_sweep(spec, Path(tmp) / f"{backend}{workers}", workers=workers,
                            backend=backend, progress=False, log=lambda *_: None)
            wall = time.perf_counter() - t0
            # every point completed (some honestly beyond the stroke: "limits exceeded")
            assert rep.ran == a.points, rep.counts
            assert rep.counts.get("error", 0) == 0 and rep.counts.get("unstable", 0) == 0, \
                rep.counts
            rate[backend, workers] = 60.0 * a.points / wall
            busy = pd.read_parquet(rep.results)["wall_time_s"].sum()
            print(f"{backend:5s} {workers} worker(s): {a.points} runs of {a.duration:g} s in "
                  f"{wall:6.1f} s wall = {rate[backend, workers]:6.1f} runs/min "
                  f"(mean run {busy / a.points:.2f} s, runs in flight {busy / wall:.2f})")
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")
    for backend in dict.fromkeys(b for b, _ in cases):
        print(f"{backend} scaling 2 vs 1 workers: x{rate[backend, 2] / rate[backend, 1]:.2f} "
              f"(machine has {os.cpu_count()} CPUs)")


if __name__ == "__main__":
    main()
