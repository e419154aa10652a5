"""The compiled force loop's speed as ratios measured in one process (issue 16's goals).

    .venv/bin/python bench/bench_compiled.py [MOTION.AT2] [--duration S] [--repeat N]
                                             [--no-cli]

The motion defaults to Chi-Chi TCU068-E from ``../shared/ground_motions`` when that folder
exists, else the embedded default motion, scaled to PGA 0.5 g (the paper case), 4 kHz
physics (1 ms, 4 substeps), end stops off (every run lasts the whole record). Each time is
the best of ``--repeat``; every ratio is of two times measured here, so the machine's load
cancels as far as it can.

Printed:

* bare MuJoCo: ``mj_step(m, d, nstep=4)`` once per structural step on the rig's own model;
* the force loop alone (:class:`sstt_mj.coupling.compiled.CompiledSteps`: controller,
  actuator, table drive, sensors, records; the computational side idle) and the whole
  coupling run (``CouplingLoop.run``, the computational floors and the record of every
  step included), transfer-function and hydraulic actuator, compiled and in Python
  (``SSTT_PYTHON_LOOP=1``), each against bare MuJoCo: ``ratio = t_bare / t``;
* the numerical twin's coupling run against the entire structure's Newmark solution;
* ``sstt run`` on the embedded default motion, and a 0.1 s run, each in a fresh process,
  first with an empty numba cache (it compiles), then again (it loads the compiled code
  from the cache).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from sstt_mj import assemble
from sstt_mj.config import RunConfig
from sstt_mj.coupling import compiled
from sstt_mj.structure.entire import entire_response

ROOT = Path(__file__).resolve().parents[1]
CHI_CHI = ROOT.parent / "shared" / "ground_motions" / "RSN1505_CHICHI_TCU068-E.AT2"


def best_of(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _python(on: bool) -> None:
    if on:
        os.environ[compiled.ENV_PYTHON_LOOP] = "1"
    else:
        os.environ.pop(compiled.ENV_PYTHON_LOOP, None)


IN_STROKE = {"cms": {"mass_kg": 140.0}, "motion": {"highpass_hz": 0.5},
             "compensator": {"interaction": "floor-velocity", "interaction_fraction": 0.6}}
"""The hydraulic actuator's in-stroke case (examples/hydraulic_in_stroke.toml): with 52.7 kg
the paper case's stroke leaves the hydraulic cylinder (a run stopped as unstable)."""


def rig_times(base: RunConfig, actuator: str, repeat: int) -> dict[str, float]:
    """Wall times [s] of bare MuJoCo, the force loop alone and the whole run, compiled and
    in Python, on the MuJoCo rig with ``actuator`` (the hydraulic one in its in-stroke
    case, :data:`IN_STROKE`)."""
    cfg = base.replace(rig={"kind": "mujoco", "end_stops": False},
                       actuator={"model": actuator})
    if actuator == "hydraulic":
        data = cfg.to_dict()
        for section, values in IN_STROKE.items():
            data[section] = {**data[section], **values}
        cfg = RunConfig.from_dict(data)
    building = assemble.building_from(cfg)
    loop = assemble.build_loop(cfg, building)
    motion, _ = assemble.prepare_motion(cfg)
    it = cfg.integration
    S = it.substeps
    ag = assemble.physics_samples(motion, it.dt_s, S)
    N = (len(ag) - 1) // S
    m = loop.rig.model

    def bare():
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        mujoco.mj_forward(m, d)
        for _ in range(N):
            mujoco.mj_step(m, d, nstep=S)

    record = tuple(np.zeros(len(ag)) for _ in range(3))

    def force_loop_compiled():
        loop.force_loop.reset(float(ag[0]))
        fast = compiled.compiled_steps(loop.force_loop)
        fast.bind(ag, record, S)
        step = fast.step
        for n in range(N):
            step(0.0, n * S, S)
        fast.sync()

    ag_list = ag.tolist()

    def force_loop_python():
        loop.force_loop.reset(float(ag[0]))
        step = loop.force_loop.step
        for n in range(N):
            step(0.0, ag_list[n * S + 1: n * S + S + 1], record, n * S)

    def run():
        loop.run(ag, it.dt_s)

    _python(False)
    force_loop_compiled()   # compiled or loaded from the cache before timing
    out = {"simulated_s": N * it.dt_s, "bare": best_of(bare, repeat),
           "force_loop": best_of(force_loop_compiled, repeat), "run": best_of(run, repeat)}
    _python(True)
    out["force_loop_python"] = best_of(force_loop_python, 1)
    out["run_python"] = best_of(run, 1)
    _python(False)
    return out


def twin_times(base: RunConfig, repeat: int) -> dict[str, float]:
    """Wall times [s] of the entire structure's Newmark solution and of the twin's coupling
    run (compiled and in Python)."""
    cfg = base.replace(rig={"kind": "twin"})
    building = assemble.building_from(cfg)
    motion, _ = assemble.prepare_motion(cfg)
    it = cfg.integration
    ag = assemble.physics_samples(motion, it.dt_s, it.substeps)
    loop = assemble.build_loop(cfg, building)
    _python(False)
    out = {"entire": best_of(lambda: entire_response(building, ag[::it.substeps], it.dt_s),
                             repeat),
           "twin": best_of(lambda: loop.run(ag, it.dt_s), repeat)}
    _python(True)
    out["twin_python"] = best_of(lambda: loop.run(ag, it.dt_s), 1)
    _python(False)
    return out


SHORT_RUN = ("from sstt_mj.config import RunConfig; from sstt_mj import assemble as a; "
             "c = RunConfig().replace(motion={'duration_s': 0.1}); "
             "m, _ = a.prepare_motion(c); "
             "a.build_loop(c, a.building_from(c)).run(a.physics_samples(m, 1e-3, 4), 1e-3)")


def cli_times() -> dict[str, float]:
    """Wall times [s] in fresh processes, each with an empty numba cache first and then
    with the cache the first left: ``sstt run`` on the embedded default motion (twin), and
    a 0.1 s coupling run (the process's start, imports and compile or cache load)."""
    sstt = Path(sys.executable).with_name("sstt")
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for what, cmd in (("cli", [str(sstt), "run", "--quiet", "--no-recording", "--out"]),
                          ("short", [sys.executable, "-c", SHORT_RUN])):
            env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / f"numba_{what}"))
            env.pop(compiled.ENV_PYTHON_LOOP, None)
            for i, name in enumerate(("first", "later")):
                args = cmd + [str(Path(tmp) / f"run{i}")] if what == "cli" else cmd
                t0 = time.perf_counter()
                subprocess.run(args, env=env, check=True, capture_output=True, cwd=ROOT)
                out[f"{what}_{name}"] = time.perf_counter() - t0
    return out


def measure(motion: str = "", duration: float = 0.0, repeat: int = 3,
            cli: bool = True) -> dict:
    """Every time and ratio of the module docstring, as a dict."""
    base = RunConfig().replace(motion={"file": motion, "duration_s": duration})
    out = {"motion": motion or "embedded default motion",
           "transfer-function": rig_times(base, "transfer-function", repeat),
           "hydraulic": rig_times(base, "hydraulic", repeat),
           "twin": twin_times(base, repeat)}
    if cli:
        out["cli"] = cli_times()
    return out


def report(r: dict) -> str:
    lines = [f"motion: {r['motion']}, PGA 0.5 g, 4 kHz physics, end stops off"]
    for act in ("transfer-function", "hydraulic"):
        t = r[act]
        T, bare = t["simulated_s"], t["bare"]
        case = " (in-stroke case: 140 kg, 0.5 Hz high-pass, floor-velocity compensation)" \
            if act == "hydraulic" else ""
        lines.append(f"MuJoCo rig, {act} actuator{case}, {T:.1f} s simulated "
                     f"(bare mj_step(nstep=4): {bare:.3f} s, {T / bare:.0f}x real time)")
        for key, label in (("force_loop", "force loop, compiled"),
                           ("force_loop_python", "force loop, Python"),
                           ("run", "whole run, compiled"), ("run_python", "whole run, Python")):
            lines.append(f"  {label:<22} {t[key]:7.3f} s  {T / t[key]:6.0f}x real time  "
                         f"ratio to bare {bare / t[key]:.2f}")
    t = r["twin"]
    lines.append(f"twin: entire structure {t['entire']:.3f} s; twin run compiled "
                 f"{t['twin']:.3f} s (ratio {t['entire'] / t['twin']:.2f}), Python "
                 f"{t['twin_python']:.3f} s (ratio {t['entire'] / t['twin_python']:.2f})")
    tf, hy = r["transfer-function"], r["hydraulic"]
    for label, ratio, goal in (
            ("MuJoCo rig, transfer-function actuator, whole run / bare mj_step",
             tf["bare"] / tf["run"], 0.8),
            ("MuJoCo rig, hydraulic actuator, whole run / bare mj_step",
             hy["bare"] / hy["run"], 0.7),
            ("twin run / entire structure", t["entire"] / t["twin"], 0.5)):
        lines.append(f"goal: {label} at least {goal}: {ratio:.2f} "
                     f"({'met' if ratio >= goal else 'NOT MET'})")
    if "cli" in r:
        c = r["cli"]
        lines.append(f"a fresh process's `sstt run` (embedded default): first "
                     f"{c['cli_first']:.2f} s (empty numba cache), later {c['cli_later']:.2f} s "
                     f"(ratio later / first {c['cli_later'] / c['cli_first']:.2f})")
        lines.append(f"a 0.1 s run in a fresh process: first {c['short_first']:.2f} s (compile),"
                     f" later {c['short_later']:.2f} s (cache): the compile costs "
                     f"{c['short_first'] - c['short_later']:.1f} s once")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("motion", nargs="?", default=str(CHI_CHI) if CHI_CHI.is_file() else "")
    p.add_argument("--duration", type=float, default=0.0, help="seconds of the record (0: all)")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--no-cli", action="store_true", help="skip the two `sstt run` processes")
    a = p.parse_args(argv)
    print(report(measure(a.motion, a.duration, a.repeat, not a.no_cli)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
