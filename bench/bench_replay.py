"""Cost of writing the rerun recording against the cost of the run itself.

Usage: python bench/bench_replay.py [MOTION_FILE] [--rig twin|mujoco]

Runs the paper case (Chi-Chi TCU068-E at 0.5 g from ../shared if present, else the embedded
motion), then writes its ``recording.rrd``, timing both in the same process, and prints the
ratio (the goal: below 1/5).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from sstt_mj import assemble
from sstt_mj.config import RunConfig
from sstt_mj.outputs.replay import write_recording

CHICHI = Path(__file__).resolve().parents[2] / "shared" / "ground_motions" / \
    "RSN1505_CHICHI_TCU068-E.AT2"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("motion", nargs="?", default=str(CHICHI) if CHICHI.exists() else "")
    ap.add_argument("--rig", choices=["twin", "mujoco"], default="twin")
    a = ap.parse_args()
    rig = {"kind": a.rig} if a.rig == "twin" else {"kind": a.rig, "end_stops": False}
    cfg = RunConfig().replace(motion={"file": a.motion}, rig=rig)
    t0 = time.perf_counter()
    result = assemble.run(cfg)
    t_run = time.perf_counter() - t0
    arrays = result.histories.as_arrays()
    E = result.entire
    arrays.update(entire_u=E.u, entire_v=E.v, entire_a_abs=E.a_abs)
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(3):  # the first pays the one-time imports of rerun and its blueprint
            path = Path(tmp) / f"recording{k}.rrd"
            t0 = time.perf_counter()
            write_recording(cfg, arrays, result.summary, path)
            times.append(time.perf_counter() - t0)
        size = path.stat().st_size
    t_cold, t_rec = times[0], min(times[1:])
    T = float(result.histories.t[-1])
    print(f"motion {result.motion.name}, {T:.0f} s simulated, rig {a.rig}")
    print(f"run (reference + substructured + metrics): {t_run:7.2f} s")
    print(f"writing recording.rrd ({size / 1e6:.1f} MB), first in the process "
          f"(imports rerun): {t_cold:7.2f} s")
    print(f"writing recording.rrd, later ones: {t_rec:7.2f} s")
    print(f"recording / run: {t_rec / t_run:.3f} (first: {t_cold / t_run:.3f}; goal < 0.2)")


if __name__ == "__main__":
    main()
