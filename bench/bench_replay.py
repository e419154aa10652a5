"""Cost of writing the rerun recording against the cost of the run itself.

Usage: python bench/bench_replay.py [MOTION_FILE] [--rig twin|mujoco] [--repeat N]

Runs the paper case (Chi-Chi TCU068-E at 0.5 g from ../shared if present, else the embedded
motion) and times:

* the run in this process (reference, substructured test, metrics): the run's time;
* ``sstt run`` of the same configuration as a new process each time, without the recording
  (``--no-recording``) and with it, alternately, ``--repeat`` pairs. Each process writes the
  first recording of its process, as a user's ``sstt run`` does: ``write_run`` starts the
  recording's process first, which writes the file while ``write_run`` writes the
  histories and draws the figures. The recording's cost
  to the user is the difference of the two, the least of each kind (the least disturbed by
  other work; on a busy machine the child's CPU time competes with the parent's);
* ``write_recording`` in this process (the fallback path: a daemonic worker,
  ``write_run(recording_process=False)``), first (importing rerun) and later.

Prints each against the run's time, with the goal: at most 0.2, the first included.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from sstt_mj import assemble
from sstt_mj.config import RunConfig

CHICHI = Path(__file__).resolve().parents[2] / "shared" / "ground_motions" / \
    "RSN1505_CHICHI_TCU068-E.AT2"
GOAL = 0.2


def _timed(fn, *args, **kw) -> float:
    t0 = time.perf_counter()
    fn(*args, **kw)
    return time.perf_counter() - t0


def _sstt_run(config: Path, out: Path, recording: bool) -> tuple[float, float]:
    """Wall time of ``sstt run`` as a new process, and its children's CPU time."""
    cmd = [sys.executable, "-m", "sstt_mj.cli", "run", "--config", str(config), "--out",
           str(out), "--quiet"] + ([] if recording else ["--no-recording"])
    r0 = os.times()
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    r1 = os.times()
    if p.returncode != 0 or not (out / "summary.json").exists():
        raise SystemExit(f"bench_replay: sstt run failed ({p.returncode}): {p.stderr[-2000:]}")
    if recording != (out / "recording.rrd").exists():
        raise SystemExit(f"bench_replay: {out}: recording.rrd {'missing' if recording else 'written'}")
    return wall, (r1.children_user + r1.children_system - r0.children_user - r0.children_system)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("motion", nargs="?", default=str(CHICHI) if CHICHI.exists() else "")
    ap.add_argument("--rig", choices=["twin", "mujoco"], default="twin")
    ap.add_argument("--repeat", type=int, default=4,
                    help="sstt run pairs (without, with the recording); default 4")
    a = ap.parse_args()
    rig = {"kind": a.rig} if a.rig == "twin" else {"kind": a.rig, "end_stops": False}
    cfg = RunConfig().replace(motion={"file": a.motion}, rig=rig)
    t0 = time.perf_counter()
    result = assemble.run(cfg)
    t_run = time.perf_counter() - t0
    without, with_, cpu_without, cpu_with = [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        config = Path(tmp) / "bench.toml"
        config.write_text(cfg.to_toml())
        for k in range(a.repeat):
            w, c = _sstt_run(config, Path(tmp) / f"without{k}", recording=False)
            without.append(w)
            cpu_without.append(c)
            w, c = _sstt_run(config, Path(tmp) / f"with{k}", recording=True)
            with_.append(w)
            cpu_with.append(c)
        size = (Path(tmp) / "with0" / "recording.rrd").stat().st_size
        from sstt_mj.outputs.replay import write_recording

        arrays = result.histories.as_arrays()
        E = result.entire
        arrays.update(entire_u=E.u, entire_v=E.v, entire_a_abs=E.a_abs)
        inline = [_timed(write_recording, cfg, arrays, result.summary,
                         Path(tmp) / f"inline{k}.rrd") for k in range(3)]
    cost = min(with_) - min(without)
    in_first, in_later = inline[0], min(inline[1:])
    T = float(result.histories.t[-1])
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"motion {result.motion.name}, {T:.0f} s simulated, rig {a.rig}; "
          f"{os.cpu_count()} cores, load average {load:.1f}")
    print(f"run (reference + substructured + metrics):       {t_run:7.2f} s")
    print(f"new processes of sstt run, least of {a.repeat}: without recording.rrd "
          f"{min(without):.2f} s, with it ({size / 1e6:.1f} MB) {min(with_):.2f} s (CPU of "
          f"the processes: {min(cpu_without):.2f} s, {min(cpu_with):.2f} s)")
    print(f"recording's cost to the user (with - without), the first in its process: "
          f"{cost:5.2f} s = {cost / t_run:.3f} of the run (the runs without it spread over "
          f"{max(without) - min(without):.2f} s: a smaller difference is noise)")
    print(f"recording written in this process (fallback): first {in_first:5.2f} s = "
          f"{in_first / t_run:.3f} of the run, later {in_later:5.2f} s = "
          f"{in_later / t_run:.3f}")
    worst = cost / t_run
    print(f"goal: at most {GOAL} of the run, the first included: "
          f"{'met' if worst <= GOAL else 'NOT met'} ({worst:.3f})")


if __name__ == "__main__":
    main()
