"""Command line of the hardware bridge: ``sstt rig-emulator``, ``sstt host``, ``export-c``.

``sstt_mj/cli.py`` wires :func:`add_parser` / :func:`cmd_rig_emulator` and
:func:`add_host_parser` / :func:`cmd_host` into ``sstt``; ``python -m hardware_bridge.cli``
runs the same commands on their own.
"""

from __future__ import annotations

import argparse
import json
import sys

from .protocol import parse_address


def _common(p) -> None:
    p.add_argument("--config", help="run configuration TOML (default: the paper case)")
    p.add_argument("--duration", type=float, default=None,
                   help="first seconds of the motion only [s]")


def _config(a):
    from sstt_mj.config import RunConfig

    cfg = RunConfig.load(a.config) if a.config else RunConfig()
    if a.duration is not None:
        cfg = cfg.replace(motion={"duration_s": a.duration})
    return cfg


def _default_kind() -> str:
    from .target import mujoco_available

    return "mujoco" if mujoco_available()[0] else "twin"


# ---- sstt rig-emulator ----------------------------------------------------------------------
def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``rig-emulator`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "rig-emulator", help="a real-time target (MuJoCo rig or twin + the 4 kHz force "
        "loop) behind the UDP protocol, serving one peer")
    _common(p)
    p.add_argument("--rig", choices=("twin", "mujoco"), default=None,
                   help="experimental substructure (default: mujoco if it imports, else twin)")
    p.add_argument("--controller", help="plain controller file (ForceController.save JSON); "
                   "default: the configured controller")
    p.add_argument("--bind", default="127.0.0.1", help="address to listen on (loopback)")
    p.add_argument("--port", type=int, default=0, help="UDP port (0: a free one, printed)")
    p.add_argument("--peer", required=True, help="HOST:PORT, the only sender accepted")
    p.add_argument("--watchdog-ms", type=float, default=100.0,
                   help="no packet for this long -> ramp to zero and stop [ms]")
    p.add_argument("--ramp-ms", type=float, default=100.0,
                   help="ramp of the valve command to zero on a target stop [ms]")
    p.add_argument("--idle-timeout", type=float, default=30.0,
                   help="exit if no RESET arrives within this [s]")
    p.add_argument("--max-seconds", type=float, default=600.0, help="longest session [s]")
    p.add_argument("--linger", type=float, default=1.0,
                   help="after a stop, answer the peer with the final status this long [s]")
    p.add_argument("--stroke-limit", type=float, default=None,
                   help="stroke at which END_STOP is reported [m] (default: cms.stroke_limit_m)")
    p.add_argument("--no-pace", action="store_true", help="allow running ahead of real time")
    p.set_defaults(func=cmd_rig_emulator)
    return p


def cmd_rig_emulator(a) -> int:
    from controllers.force_controller import ForceController

    from .emulator import RigEmulator
    from .target import make_engine, mujoco_available

    err = lambda m: print(f"rig-emulator: {m}", file=sys.stderr, flush=True)  # noqa: E731
    try:
        peer = parse_address(a.peer)
        cfg = _config(a)
        kind = a.rig or _default_kind()
        if kind == "mujoco" and not mujoco_available()[0]:
            err(f"the MuJoCo rig is not available ({mujoco_available()[1]})")
            return 2
        ctrl = ForceController.load(a.controller) if a.controller else None
        engine = make_engine(cfg, kind, ctrl, ramp_s=a.ramp_ms / 1e3,
                             stroke_limit_m=a.stroke_limit)
    except (ValueError, OSError) as exc:
        err(f"error: {exc}")
        return 2
    emu = RigEmulator(engine, peer, (a.bind, a.port), cfg.integration.dt_s,
                      a.watchdog_ms / 1e3, a.linger, a.idle_timeout, a.max_seconds,
                      pace=not a.no_pace, log=err)
    host, port = emu.address
    print(f"rig-emulator: listening on {host}:{port} (rig {kind}, controller "
          f"{getattr(engine.controller, 'name', '?')}, peer {peer[0]}:{peer[1]})", flush=True)
    try:
        code = emu.serve()
    finally:
        emu.close()
    print(json.dumps(emu.report()), flush=True)
    return code


# ---- sstt host --------------------------------------------------------------------------------
def add_host_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``host`` to an argparse subparsers object."""
    p = subparsers.add_parser("host", help="run the test's host loop (1 kHz) against a rig")
    _common(p)
    p.add_argument("--rig", choices=("inprocess", "udp"), default="inprocess")
    p.add_argument("--rig-kind", choices=("twin", "mujoco"), default="twin",
                   help="in-process rig: the experimental substructure")
    p.add_argument("--peer", help="udp rig: the target's HOST:PORT")
    p.add_argument("--bind", default="127.0.0.1:0", help="udp rig: this end's HOST:PORT")
    p.add_argument("--log", help="cycle log file (blocks of --block cycles)")
    p.add_argument("--block", type=int, default=100, help="cycles per log block")
    p.add_argument("--stroke-limit", type=float, default=None, help="stroke limit [m]")
    p.add_argument("--no-pace", action="store_true", help="run as fast as the rig answers")
    p.set_defaults(func=cmd_host)
    return p


def cmd_host(a) -> int:
    from .host import run_config
    from .rigs import InProcessRig, RigError, UdpRig
    from .safety import SafetyLimits
    from .target import make_engine

    try:
        cfg = _config(a)
        limits = SafetyLimits(**({"stroke_m": a.stroke_limit} if a.stroke_limit else {}))
        if a.rig == "udp":
            if not a.peer:
                raise ValueError("--rig udp needs --peer HOST:PORT")
            rig = UdpRig(parse_address(a.peer), parse_address(a.bind))
        else:
            rig = InProcessRig(make_engine(cfg, a.rig_kind, limits=limits,
                                           stroke_limit_m=a.stroke_limit))
        res = run_config(cfg, rig, limits=limits, log_path=a.log, block_cycles=a.block,
                         paced=not a.no_pace)
    except (ValueError, OSError, RigError) as exc:
        print(f"sstt host: error: {exc}", file=sys.stderr)
        return 2
    t = res.timing
    print(f"host: {res.message}")
    print(f"host: {t['cycles']} cycles, missed deadlines {t['missed_deadlines']}, lateness "
          f"p50/p99/max {t['lateness']['p50_ms']:.3f}/{t['lateness']['p99_ms']:.3f}/"
          f"{t['lateness']['max_ms']:.3f} ms")
    print(json.dumps({"rig": res.rig, "timing": t}))
    return 0 if res.completed else 1


# ---- export-c ---------------------------------------------------------------------------------
def _add_export(subparsers) -> None:
    p = subparsers.add_parser("export-c", help="export the configured controller as C99 "
                              "and as the plain controller file")
    _common(p)
    p.add_argument("--controller", help="plain controller file to export instead")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--prefix", default="sstt_ctrl", help="C identifier prefix")
    p.set_defaults(func=_cmd_export)


def _cmd_export(a) -> int:
    from controllers.force_controller import ForceController

    from .export_c import export
    from .target import build_parts

    ctrl = (ForceController.load(a.controller) if a.controller
            else build_parts(_config(a), "twin")[1])
    for path in export(ctrl, a.out, a.prefix).values():
        print(path)
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m hardware_bridge.cli")
    sub = p.add_subparsers(dest="command", required=True)
    add_parser(sub)
    add_host_parser(sub)
    _add_export(sub)
    a = p.parse_args(argv)
    return a.func(a)


if __name__ == "__main__":
    sys.exit(main())
