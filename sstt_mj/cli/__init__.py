"""The ``sstt`` command line."""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import re
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; before mujoco is imported

from sstt_mj.config import ConfigError, RunConfig
from sstt_mj.coupling.loop import UnstableRunError
from sstt_mj.motion.records import GroundMotionError


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sstt", description=(
        "Virtual lab for substructure shake table tests with inertial force control."))
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a substructured test (default: the paper case "
                                   "on the embedded motion)")
    r.add_argument("--config", type=Path, help="TOML configuration (e.g. a run's config.toml)")
    r.add_argument("--motion", help="ground motion file: PEER .AT2, two-column or .csv")
    r.add_argument("--units", help="units of a two-column/CSV motion (g, m/s2, cm/s2, mm/s2)")
    r.add_argument("--pga", type=float, help="target PGA [g]; 0 keeps the record's scale")
    r.add_argument("--duration", type=float, help="use only the first seconds of the record")
    r.add_argument("--highpass", type=float, help="high-pass corner of the record [Hz]")
    r.add_argument("--baseline", type=int, help="baseline-correction polynomial order")
    r.add_argument("--floors", type=int, help="number of floors n")
    r.add_argument("--split", type=int, help="split floor i (top experimental floor)")
    r.add_argument("--damping-model", choices=["story", "rayleigh"])
    r.add_argument("--interface", choices=["cms", "ideal"],
                   help="cms: the paper's controlled mass; ideal: force = reference")
    r.add_argument("--delay-steps", type=int, choices=[0, 1],
                   help="lag of the base shear in structural steps (paper: 1)")
    r.add_argument("--reading", choices=["corrected", "literal"],
                   help="reading of Eqn 3.2's garbled coefficient")
    r.add_argument("--rig", choices=["twin", "mujoco"],
                   help="experimental substructure: the numerical twin (default) or the "
                        "MuJoCo rig")
    r.add_argument("--table", choices=["ideal", "servo"], help="MuJoCo rig's table drive")
    r.add_argument("--no-end-stops", action="store_true",
                   help="MuJoCo rig without end stops (the stroke demand is still reported)")
    r.add_argument("--compensator", choices=["none", "polynomial", "feedforward", "adaptive"],
                   help="delay/lag compensation of the interface force")
    r.add_argument("--added-delay", type=float, help="extra command delay [s] (plant mismatch)")
    r.add_argument("--out", type=Path, help="output folder (default: runs/<time>_<motion>)")
    r.add_argument("--no-recording", action="store_true",
                   help="do not write the rerun recording (recording.rrd)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")

    rp = sub.add_parser("replay", help="open a run's recording.rrd in the rerun viewer")
    rp.add_argument("folder", type=Path)
    rp.add_argument("--print", dest="print_only", action="store_true",
                    help="print what the recording holds instead of opening it")
    rp.add_argument("--port", type=int, default=9090, help="web viewer port (headless)")

    from controllers.design import add_design_parser
    from controllers.identification import add_identify_parser

    from sstt_mj.sweep.runner import add_parser as add_sweep_parser

    from hardware_bridge.cli import add_host_parser, add_parser as add_emulator_parser

    add_sweep_parser(sub)
    add_design_parser(sub)
    add_identify_parser(sub)
    add_emulator_parser(sub)
    add_host_parser(sub)
    from sstt_mj.lab.force_test import add_force_test_parser
    from sstt_mj.lab.frf import add_rig_frf_parser

    add_force_test_parser(sub)
    add_rig_frf_parser(sub)

    rd = sub.add_parser("render", help="offscreen video (MP4) of a run on the MuJoCo rig")
    rd.add_argument("folder", type=Path)
    rd.add_argument("--out", type=Path, help="video file (default FOLDER/render.mp4)")
    rd.add_argument("--fps", type=int, default=30)
    rd.add_argument("--magnification", type=float, default=20.0,
                    help="factor on the story drifts (stroke drawn to scale)")
    rd.add_argument("--size", default="640x480", help="WIDTHxHEIGHT in pixels")
    rd.add_argument("--table", choices=["fixed", "integrated"], default="fixed",
                    help="draw the table fixed or at its integrated displacement")
    return p


def _config_from_args(a) -> RunConfig:
    cfg = RunConfig.load(a.config) if a.config else RunConfig()
    over: dict[str, dict] = {}

    def put(section, key, value):
        if value is not None:
            over.setdefault(section, {})[key] = value

    put("motion", "file", a.motion and str(Path(a.motion).expanduser().resolve()))
    put("motion", "units", a.units)
    put("motion", "target_pga_g", a.pga)
    put("motion", "duration_s", a.duration)
    put("motion", "highpass_hz", a.highpass)
    put("motion", "baseline_order", a.baseline)
    put("structure", "floors", a.floors)
    put("structure", "split_floor", a.split)
    put("structure", "damping_model", a.damping_model)
    put("interface", "model", a.interface)
    put("interface", "delay_steps", a.delay_steps)
    put("interface", "controller_reading", a.reading)
    put("rig", "kind", a.rig)
    put("rig", "table", a.table)
    put("rig", "end_stops", False if a.no_end_stops else None)
    put("compensator", "kind", a.compensator)
    put("interface", "added_delay_s", a.added_delay)
    return cfg.replace(**over) if over else cfg


def _default_out(cfg: RunConfig) -> Path:
    name = Path(cfg.motion.file).stem if cfg.motion.file else "default"
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", name)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{stamp}_{name}_{cfg.interface.model}"


def cmd_run(a) -> int:
    from tqdm import tqdm

    from sstt_mj import assemble as simulation
    from sstt_mj.outputs.run_folder import write_run
    from sstt_mj.outputs.summary import summary_table

    cfg = _config_from_args(a)
    out = a.out or _default_out(cfg)
    motion, _ = simulation.prepare_motion(cfg)
    steps = int(motion.duration / cfg.integration.dt_s)
    bar = tqdm(total=steps, unit="step", desc="sstt run", disable=a.quiet,
               file=sys.stderr, mininterval=0.5)

    def progress(done):
        bar.update(done - bar.n)

    result = simulation.run(cfg, progress=progress, keep_unstable=True)
    bar.close()
    write_run(result, out, recording=not a.no_recording)
    print(f"sstt run: {cfg.structure.floors} floors split at {cfg.structure.split_floor}, "
          f"interface {cfg.interface.model}, rig {cfg.rig.kind}")
    print(summary_table(result.summary))
    print(f"  written to {out}")
    if result.summary["status"] == "unstable":
        s = result.summary
        hits = s.get("rig", {}).get("end_stop_hits", 0)
        hint = (f"; the mass hit the end stops {hits} times first (stroke demand beyond "
                f"+-{s['stroke']['limit_mm']:.0f} mm: see --no-end-stops, cms.mass_kg or "
                "--highpass)" if hits else "")
        print(f"sstt: unstable: stopped at t = {s['unstable_at_s']:.3f} s ({s['reason']})"
              f"{hint}; what was recorded up to then is in {out}", file=sys.stderr)
        return 3
    return 0


def cmd_replay(a) -> int:
    import os

    from sstt_mj.outputs.replay import describe

    path = a.folder / "recording.rrd" if a.folder.is_dir() else a.folder
    if not path.exists():
        raise ConfigError(f"{path}: no recording (run without --no-recording, or "
                          "rebuild it with sstt_mj.outputs.replay.write_run_recording)")
    if a.print_only:
        print(describe(path))
        return 0
    import rerun as rr

    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        import subprocess

        return subprocess.call([sys.executable, "-m", "rerun", str(path)])
    rec = rr.RecordingStream("sstt_mj_replay")
    uri = rec.serve_grpc()
    rr.serve_web_viewer(web_port=a.port, open_browser=False, connect_to=uri)
    rec.log_file_from_path(str(path))
    print(f"sstt replay: no display; web viewer on http://127.0.0.1:{a.port} "
          f"(data {uri}); Ctrl-C to stop")
    try:
        import time

        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        return 0


def cmd_render(a) -> int:
    from sstt_mj.outputs.render import render_run

    try:
        width, height = (int(v) for v in a.size.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--size must be WIDTHxHEIGHT, got {a.size!r}") from None
    if not (a.folder / "histories.npz").exists():
        raise ConfigError(f"{a.folder}: not a run folder (no histories.npz)")
    out = render_run(a.folder, a.out, fps=a.fps, magnification=a.magnification,
                     width=width, height=height, table=a.table)
    print(f"sstt render: wrote {out}")
    return 0


def main(argv=None) -> int:
    a = _parser().parse_args(argv)
    try:
        from controllers.design import cmd_design
        from controllers.identification import cmd_identify

        from sstt_mj.sweep.runner import cmd_sweep

        commands = {"run": cmd_run, "replay": cmd_replay, "render": cmd_render,
                    "sweep": cmd_sweep, "design": cmd_design, "identify": cmd_identify}
        if a.command in commands:
            return commands[a.command](a)
        return a.func(a)  # the hardware bridge's commands carry their own handler
    except (ConfigError, GroundMotionError) as exc:
        print(f"sstt: error: {exc}", file=sys.stderr)
        return 2
    except UnstableRunError as exc:
        print(f"sstt: {exc}", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
