"""How well this machine holds the bridge's fixed rates (1 kHz and 4 kHz) in CPython.

Four paced loops (absolute schedule, sleep then spin; see hardware_bridge.host.Pacer), each
``--seconds`` long (default 30):

* host work at 1 kHz and at 4 kHz: per cycle the computational substructure's Newmark step,
  the limit check, encoding a STEP and decoding a SAMPLE datagram (no rig, no network);
* the in-process rig loop at 1 kHz: one structural step with its 4 force-loop samples
  (TargetEngine.step: controller + rig physics) plus the host work, as InProcessTarget runs;
* the in-process rig loop at 4 kHz: one physics sample per cycle (controller + rig), the
  real-time target's own loop, paced sample by sample.

Lateness is how late a cycle started after its scheduled time; a deadline is missed when a
cycle ends after the start of the next one. Usage::

    python bench/bench_bridge.py [--seconds 30] [--rig twin|mujoco]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from hardware_bridge.host import Pacer, timing_stats
from hardware_bridge.protocol import MsgType, decode, encode
from hardware_bridge.safety import SafetyLimits
from hardware_bridge.target import build_parts, make_engine
from sstt_mj.config import RunConfig
from sstt_mj.assemble import physics_samples, prepare_motion


def paced(rate_hz: float, seconds: float, work) -> dict:
    """Run ``work(n)`` at ``rate_hz`` for ``seconds``; timing statistics."""
    n_cycles = int(round(rate_hz * seconds))
    pacer = Pacer(1.0 / rate_hz)
    late, busy = np.zeros(n_cycles), np.zeros(n_cycles)
    missed = 0
    pacer.start()
    for n in range(n_cycles):
        late[n] = pacer.wait(n)
        t0 = time.perf_counter()
        work(n)
        t1 = time.perf_counter()
        busy[n] = t1 - t0
        missed += t1 > pacer.deadline(n)
    return timing_stats(late, busy, missed)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--rig", choices=("twin", "mujoco"), default="twin")
    a = p.parse_args(argv)
    cfg = RunConfig()
    _, _, comp, S, dt = build_parts(cfg, "twin")
    ag = physics_samples(prepare_motion(cfg)[0], dt, S)
    N = (len(ag) - 1) // S
    lim = SafetyLimits(stroke_m=1e3, force_n=1e9, force_rate_n_per_s=1e12, command_v=1e9,
                       command_rate_v_per_s=1e15)
    reply = encode(MsgType.SAMPLE, 1, [0.0] * 11, ack=1)

    def host_work(n):
        k = n % N
        comp.step(float(ag[k * S]))
        table = tuple(ag[k * S + 1:(k + 1) * S + 1])
        lim.check_step(0.0, 0.0, table, dt)
        encode(MsgType.STEP, n + 1, (0.0, *table), host_ns=time.monotonic_ns())
        decode(reply)

    eng = make_engine(cfg, a.rig, limits=lim, stroke_limit_m=1e3)

    def rig_step(n):
        k = n % N
        if k == 0:
            eng.reset(float(ag[0]))
        s = eng.step(n + 1, 0.0, ag[k * S + 1:(k + 1) * S + 1])
        comp.step(s.separation_accel)
        lim.check_sample(s)

    rig, ctrl = eng.rig, eng.controller

    def rig_sample(n):
        k = n % (N * S)
        if k == 0:
            rig.reset(float(ag[0]))
            ctrl.reset()
        rig.step(ctrl.step(0.0, rig.load_cell()), ag[k + 1])

    cases = [("host work (no rig)", 1000.0, host_work),
             ("host work (no rig)", 4000.0, host_work),
             (f"in-process rig, step of 4 samples ({a.rig})", 1000.0, rig_step),
             (f"in-process rig, one sample ({a.rig})", 4000.0, rig_sample)]
    print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}, "
          f"{a.seconds:g} s per loop")
    print(f"{'loop':48s} {'rate':>6s} {'cycles':>7s} {'lateness p50/p99/max [ms]':>27s} "
          f"{'missed':>7s} {'work p50/p99 [ms]':>18s}")
    for name, rate, work in cases:
        t = paced(rate, a.seconds, work)
        L, W = t["lateness"], t["work"]
        print(f"{name:48s} {rate / 1e3:4.0f}k {t['cycles']:7d} "
              f"{L['p50_ms']:8.3f}/{L['p99_ms']:7.3f}/{L['max_ms']:8.3f}  "
              f"{t['missed_deadlines']:6d} ({100 * t['missed_deadlines'] / t['cycles']:4.1f}%) "
              f"{W['p50_ms']:7.3f}/{W['p99_ms']:6.3f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
