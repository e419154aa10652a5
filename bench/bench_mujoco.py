"""Real-time factor of the paper case on the MuJoCo rig, beside the numerical twin.

    .venv/bin/python bench/bench_mujoco.py [MOTION.AT2] [--duration S] [--no-profile]

The motion defaults to Chi-Chi TCU068-E from ``../shared/ground_motions`` when that folder
exists, else the embedded default motion; it is scaled to PGA 0.5 g (paper case). The rig
runs at 4 kHz (dt = 1 ms, 4 substeps) with the paper's controller and identified actuator.
End stops are off so that every run lasts the whole record (the twin has none; with them on
the default motion hits the 78 mm stops and the loop goes unstable, which is physics, not
a benchmark). Prints simulated seconds per wall second for both rigs, the cost of each
part of one physics sample (manual timers over 1e5 calls) and the top of a cProfile of a
short MuJoCo run. The goal is 40x real time on one core.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time
from pathlib import Path

import mujoco

from sstt_mj.config import RunConfig
from sstt_mj.assemble import build_loop, building_from, physics_samples, prepare_motion

CHI_CHI = (Path(__file__).resolve().parents[2] / "shared" / "ground_motions"
           / "RSN1505_CHICHI_TCU068-E.AT2")


def config(motion: str, duration: float, kind: str) -> RunConfig:
    return RunConfig().replace(motion={"file": motion, "duration_s": duration},
                               rig={"kind": kind, "end_stops": False})


def timed_run(cfg: RunConfig) -> tuple[float, float, object]:
    """(simulated s, wall s, loop) of the coupling loop alone (no reference, no output)."""
    loop = build_loop(cfg, building_from(cfg))
    motion, _ = prepare_motion(cfg)
    it = cfg.integration
    ag = physics_samples(motion, it.dt_s, it.substeps)
    t0 = time.perf_counter()
    H = loop.run(ag, it.dt_s)
    return float(H.t[-1]), time.perf_counter() - t0, loop


def per_call_us(fn, n: int = 100_000) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def parts(loop) -> list[tuple[str, float]]:
    """Microseconds per call of the pieces of one physics sample."""
    rig, ctrl = loop.rig, loop.controller
    m, d = rig.model, rig.data
    rig.reset()

    def mujoco_only():
        mujoco.mj_step2(m, d)
        mujoco.mj_step1(m, d)

    rows = [("mj_step2 + mj_step1 (MuJoCo)", per_call_us(mujoco_only))]
    rig.reset()
    rows += [("actuator.step (Eqn 3.1, clamp)",
              per_call_us(lambda: rig.actuator.step(0.1, 0.0, 0.0))),
             ("controller.step (Eqn 3.2)", per_call_us(lambda: ctrl.step(1.0, 0.5))),
             ("rig table force (ideal)", per_call_us(lambda: rig.table.force(1.0, 0.0, 0.0))),
             ("rig sensors + noise", per_call_us(rig._measure))]
    rig.reset()
    rows.append(("rig.step total (all of the above but the controller)",
                 per_call_us(lambda: rig.step(0.0, 0.0))))
    rows.append(("computational.step (per 1 ms step)",
                 per_call_us(lambda: loop.comp.step(0.0), 20_000)))
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("motion", nargs="?", default=str(CHI_CHI) if CHI_CHI.is_file() else "")
    p.add_argument("--duration", type=float, default=0.0, help="seconds of the record (0: all)")
    p.add_argument("--no-profile", action="store_true")
    a = p.parse_args(argv)
    print(f"motion: {a.motion or 'embedded default motion'}, PGA 0.5 g, 4 kHz physics")
    rtf = {}
    for kind in ("twin", "mujoco"):
        sim, wall, loop = timed_run(config(a.motion, a.duration, kind))
        rtf[kind] = sim / wall
        print(f"  {kind:7s} {sim:7.2f} s simulated in {wall:6.2f} s wall: "
              f"{rtf[kind]:6.1f}x real time")
        if kind == "mujoco":
            mj_loop = loop
    print(f"  MuJoCo rig at {rtf['mujoco']:.1f}x real time (the twin's speed x "
          f"{rtf['mujoco'] / rtf['twin']:.2f}); goal 40x -> "
          f"{'met' if rtf['mujoco'] >= 40 else 'not met'}")
    print("\nper physics sample (250 us of simulated time at 4 kHz), each part called from "
          "Python\n(the Python path's costs; the compiled loop runs them in one call):")
    for name, us in parts(mj_loop):
        print(f"  {us:7.2f} us  {name}")
    if not a.no_profile:
        cfg = config(a.motion, 10.0, "mujoco")
        prof = cProfile.Profile()
        prof.enable()
        timed_run(cfg)
        prof.disable()
        out = io.StringIO()
        pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(12)
        print("\ncProfile, 10 s on the MuJoCo rig, by own time:")
        print("\n".join(out.getvalue().splitlines()[4:]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
