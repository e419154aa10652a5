"""Real-time factor of the paper case: entire structure vs substructured simulation.

Usage: python bench/bench_backbone.py [MOTION_FILE] [--repeat N]

Prints simulated seconds per wall second (RTF) and the cost per structural step for the
entire-structure Newmark solution and the substructured simulation (numerical twin, ideal
interface and the paper's controlled mass), measured side by side in one process on the
same motion (default: Chi-Chi TCU068-E from ../shared if present, else the embedded motion).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from sstt_mj import assemble
from sstt_mj.config import RunConfig
from sstt_mj.structure.entire import entire_response

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "ground_motions"
CHICHI = SHARED / "RSN1505_CHICHI_TCU068-E.AT2"


def best_of(fn, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("motion", nargs="?", default=str(CHICHI) if CHICHI.exists() else "")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    base = RunConfig().replace(motion={"file": a.motion})
    motion, _ = assemble.prepare_motion(base)
    dt = base.integration.dt_s
    ag = assemble.physics_samples(motion, dt, base.integration.substeps)[:: base.integration.substeps]
    T = (len(ag) - 1) * dt
    building = assemble.building_from(base)
    rows = [("entire structure (Newmark, 6 DOF)",
             best_of(lambda: entire_response(building, ag, dt), a.repeat))]
    for label, itf in (("substructured, ideal interface", {"model": "ideal"}),
                       ("substructured, controlled mass (4 kHz)", {"model": "cms"})):
        cfg = base.replace(interface=itf)
        ag_fast = assemble.physics_samples(motion, dt, cfg.integration.substeps)

        def go(cfg=cfg, ag_fast=ag_fast):
            assemble.build_loop(cfg, building).run(ag_fast, dt)

        rows.append((label, best_of(go, a.repeat)))
    print(f"motion: {motion.name}, {T:.1f} s simulated, dt = {dt * 1e3:g} ms, "
          f"best of {a.repeat}")
    print(f"{'case':<42} {'wall [s]':>9} {'RTF':>8} {'us/step':>9}")
    for label, wall in rows:
        print(f"{label:<42} {wall:9.3f} {T / wall:8.1f} {wall / (T / dt) * 1e6:9.2f}")


if __name__ == "__main__":
    main()
