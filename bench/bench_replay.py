"""Cost of writing the rerun recording against the cost of the run itself.

Usage: python bench/bench_replay.py [MOTION_FILE] [--rig twin|mujoco] [--repeat N]

Runs the paper case (Chi-Chi TCU068-E at 0.5 g from ../shared if present, else the embedded
motion) and times, in this one process:

* the run (reference, substructured test, metrics);
* ``write_run`` without the recording and with it, alternately (the first ``write_run``
  without it pays matplotlib's first figures and is left out of the baseline; of the
  others, the least time of each kind, the least disturbed by other work). The
  recording's cost to the user is the difference: ``write_run`` writes it in a separate
  process while it writes the histories and draws the figures, so what is left is what does
  not overlap (on a busy machine, the child's CPU time competes with the parent's);
* ``write_recording`` in this process (the fallback path: a daemonic worker,
  ``write_run(recording_process=False)``), first (importing rerun) and later.

Prints each against the run's time, with the goal: at most 0.2, the first included.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

from sstt_mj import assemble
from sstt_mj.config import RunConfig
from sstt_mj.outputs.run_folder import write_run

CHICHI = Path(__file__).resolve().parents[2] / "shared" / "ground_motions" / \
    "RSN1505_CHICHI_TCU068-E.AT2"
GOAL = 0.2


def _timed(fn, *args, **kw) -> float:
    t0 = time.perf_counter()
    fn(*args, **kw)
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("motion", nargs="?", default=str(CHICHI) if CHICHI.exists() else "")
    ap.add_argument("--rig", choices=["twin", "mujoco"], default="twin")
    ap.add_argument("--repeat", type=int, default=4,
                    help="write_run pairs (without, with the recording); default 4")
    a = ap.parse_args()
    rig = {"kind": a.rig} if a.rig == "twin" else {"kind": a.rig, "end_stops": False}
    cfg = RunConfig().replace(motion={"file": a.motion}, rig=rig)
    t0 = time.perf_counter()
    result = assemble.run(cfg)
    t_run = time.perf_counter() - t0
    without, with_, child_cpu = [], [], 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(a.repeat):
            without.append(_timed(write_run, result, Path(tmp) / f"without{k}",
                                  recording=False))
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            with_.append(_timed(write_run, result, Path(tmp) / f"with{k}"))
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            child_cpu += (r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime) / a.repeat
        size = (Path(tmp) / "with0" / "recording.rrd").stat().st_size
        from sstt_mj.outputs.replay import write_recording

        arrays = result.histories.as_arrays()
        E = result.entire
        arrays.update(entire_u=E.u, entire_v=E.v, entire_a_abs=E.a_abs)
        inline = [_timed(write_recording, cfg, arrays, result.summary,
                         Path(tmp) / f"inline{k}.rrd") for k in range(3)]
    base = min(without[1:] or without)   # min: the least disturbed by other work
    cost_first = with_[0] - base
    cost_later = min(with_[1:] or with_) - base
    in_first, in_later = inline[0], min(inline[1:])
    T = float(result.histories.t[-1])
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"motion {result.motion.name}, {T:.0f} s simulated, rig {a.rig}; "
          f"{os.cpu_count()} cores, load average {load:.1f}")
    print(f"run (reference + substructured + metrics):       {t_run:7.2f} s")
    print(f"write_run without recording.rrd (least of {max(1, len(without) - 1)}):   "
          f"{base:7.2f} s")
    print(f"write_run with it ({size / 1e6:.1f} MB, separate process), first in the "
          f"process: {with_[0]:.2f} s, later: {min(with_[1:] or with_):.2f} s "
          f"(the child's CPU time: {child_cpu:.2f} s)")
    print(f"recording's cost to the user (with - without): first {cost_first:5.2f} s = "
          f"{cost_first / t_run:.3f} of the run, later {cost_later:5.2f} s = "
          f"{cost_later / t_run:.3f}")
    print(f"recording written in this process (fallback): first {in_first:5.2f} s = "
          f"{in_first / t_run:.3f} of the run, later {in_later:5.2f} s = "
          f"{in_later / t_run:.3f}")
    worst = max(cost_first, cost_later) / t_run
    print(f"goal: at most {GOAL} of the run, the first included: "
          f"{'met' if worst <= GOAL else 'NOT met'} ({worst:.3f})")


if __name__ == "__main__":
    main()
