"""Cost of the hydraulic actuator beside the identified transfer function, in one run.

    .venv/bin/python bench/bench_hydraulic.py [--calls N] [--duration S] [--repeat R]

Prints, for ``IdentifiedActuator`` (Eqn 3.1, balanced ZOH state space) and
``HydraulicActuator`` (the fitted set, 2 sub-steps), the microseconds per ``step`` call
(best of ``--repeat`` runs of ``--calls`` calls with a moving command and piston), the
microseconds per physics sample of the controller's and the rig's step with each, and the
wall time of the coupling loop on the MuJoCo rig (the embedded default motion at PGA 0.5 g,
end stops off, ``--duration`` s) with each, and the ratios.
"""

from __future__ import annotations

import argparse
import math
import time

from sstt_mj.assemble import build_actuator, build_loop, building_from, physics_samples, \
    prepare_motion
from sstt_mj.config import RunConfig


def configs(duration: float) -> dict[str, RunConfig]:
    base = {"rig": {"kind": "mujoco", "end_stops": False}, "motion": {"duration_s": duration}}
    return {model: RunConfig().replace(**base, actuator={"model": model})
            for model in ("transfer-function", "hydraulic")}


def step_us(actuator, calls: int, repeat: int) -> float:
    """Best microseconds per ``actuator.step`` over ``repeat`` runs of ``calls`` calls."""
    u = [5.0 * math.sin(0.01 * k) for k in range(1000)]
    s = [0.01 * math.sin(0.003 * k) for k in range(1000)]
    v = [0.1 * math.cos(0.003 * k) for k in range(1000)]
    best = math.inf
    for _ in range(repeat):
        actuator.reset()
        step = actuator.step
        t0 = time.perf_counter()
        for k in range(calls):
            j = k % 1000
            step(u[j], s[j], v[j])
        best = min(best, time.perf_counter() - t0)
    return best / calls * 1e6


def parts_us(cfg: RunConfig, calls: int, repeat: int) -> dict[str, float]:
    """Best microseconds per physics sample of the controller's step and of the rig's step
    (MuJoCo, the table drive, the sensors and the actuator inside it), on the rig at rest
    with a moving command."""
    loop = build_loop(cfg, building_from(cfg))
    rig, ctrl = loop.rig, loop.controller
    u = [0.05 * math.sin(0.01 * k) for k in range(1000)]
    out = {}
    for name, call in (("controller.step", lambda j: ctrl.step(u[j], 0.0)),
                       ("rig.step (MuJoCo, table, sensors, actuator)",
                        lambda j: rig.step(u[j], 0.0))):
        best = math.inf
        for _ in range(repeat):
            rig.reset(0.0)
            ctrl.reset()
            t0 = time.perf_counter()
            for k in range(calls):
                call(k % 1000)
            best = min(best, time.perf_counter() - t0)
        out[name] = best / calls * 1e6
    return out


def loop_wall_s(cfg: RunConfig, repeat: int) -> tuple[float, float]:
    """(simulated s, best wall s) of the coupling loop alone."""
    motion, _ = prepare_motion(cfg)
    it = cfg.integration
    ag = physics_samples(motion, it.dt_s, it.substeps)
    best, sim = math.inf, 0.0
    for _ in range(repeat):
        loop = build_loop(cfg, building_from(cfg))
        t0 = time.perf_counter()
        H = loop.run(ag, it.dt_s)
        best = min(best, time.perf_counter() - t0)
        sim = float(H.t[-1])
    return sim, best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--calls", type=int, default=100_000)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    cfgs = configs(args.duration)
    us = {m: step_us(build_actuator(c), args.calls, args.repeat) for m, c in cfgs.items()}
    print(f"actuator.step, best of {args.repeat} x {args.calls} calls [us/sample]")
    for m, t in us.items():
        print(f"  {m:18s} {t:7.2f}")
    print(f"  hydraulic / transfer-function: {us['hydraulic'] / us['transfer-function']:.2f}")
    calls = max(args.calls // 5, 1000)
    print(f"per physics sample, best of {args.repeat} x {calls} calls [us]")
    for m, c in cfgs.items():
        for part, t in parts_us(c, calls, args.repeat).items():
            print(f"  {m:18s} {part:45s} {t:7.2f}")
    walls = {m: loop_wall_s(c, args.repeat) for m, c in cfgs.items()}
    print(f"coupling loop on the MuJoCo rig, embedded motion, best of {args.repeat} [s wall]")
    for m, (sim, wall) in walls.items():
        n = sim * cfgs[m].integration.substeps / cfgs[m].integration.dt_s
        print(f"  {m:18s} {wall:7.3f} s for {sim:.1f} s simulated "
              f"({wall / n * 1e6:.2f} us per physics sample, {sim / wall:.1f}x real time)")
    ratio = walls["hydraulic"][1] / walls["transfer-function"][1]
    print(f"  hydraulic / transfer-function: {ratio:.2f} (goal: within 2x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
