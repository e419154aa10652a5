"""Re-measure every number the README states and (with --write) put them in it.

Usage: python bench/readme_numbers.py [--write README.md] [--shared ../shared]

Runs the paper case (Chi-Chi TCU068-E scaled to 0.5 g, from ../shared/ground_motions) and
the embedded default motion through the substructured simulation, the closed-loop analysis
of the controlled-mass system, and the backbone benchmark. The tables it prints replace the
text between the ``<!-- numbers:NAME -->`` and ``<!-- /numbers:NAME -->`` markers.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

from controllers.analysis import REPORT_FREQUENCIES_HZ, loop_report
from sstt_mj import paper_case as paper
from sstt_mj import assemble
from sstt_mj.config import RunConfig
from sstt_mj.coupling.loop import UnstableRunError

ROOT = Path(__file__).resolve().parents[1]
PAPER = {"displacement": 9.59, "velocity": 10.08, "acceleration": 9.64}


def cases(chichi: Path | None):
    """(motion label, rig label, interface label, config) of every row of the table."""
    motions = []
    if chichi is not None:
        motions.append(("TCU068-E, 0.5 g", {"file": str(chichi)}))
    motions.append(("embedded default, 0.5 g", {}))
    cms, ideal = {"model": "cms"}, {"model": "ideal"}
    out = []
    for mlabel, motion in motions:
        for rlabel, ilabel, itf, rig, extra in (
                ("twin", "paper CMS (Eqns 3.1/3.2)", cms, {}, {}),
                ("twin", "ideal, 1-step lag", ideal, {}, {}),
                ("twin", "ideal, no lag", {**ideal, "delay_steps": 0}, {}, {}),
                ("twin", "paper CMS, record high-passed at 0.5 Hz", cms, {},
                 {"highpass_hz": 0.5}),
                ("MuJoCo, end stops removed", "paper CMS", cms,
                 {"kind": "mujoco", "end_stops": False}, {}),
                ("MuJoCo, end stops in place", "paper CMS", cms, {"kind": "mujoco"}, {}),
                ("MuJoCo, servo table, no stops", "paper CMS", cms,
                 {"kind": "mujoco", "table": "servo", "end_stops": False}, {})):
            cfg = RunConfig().replace(motion={**motion, **extra}, interface=itf, rig=rig)
            out.append((mlabel, rlabel, ilabel, cfg))
    return out


def fmt(x, nd=2):
    if x is None or x != x:  # NaN
        return "n/a"
    return f"{x:.{nd}f}" if abs(x) >= 10 ** -nd or x == 0 else f"{x:.1e}"


def fmt1(x):
    return "n/a" if x is None or x != x else f"{x + 0.0:.1f}".replace("-0.0", "0.0")


def results_table(chichi):
    head = ("| motion | rig | interface | status | top RMS err. disp / vel / acc [%] | J1 [ms] | "
            "J2 [%] | "
            "J3 [%] | compat. table accel. [%] | compat. force [%] | peak stroke [mm] "
            "(limit +-78) | end-stop hits | table peak disp. [mm] |")
    lines = [head, "|" + "---|" * 13]
    if chichi is not None:
        lines.append("| Chi-Chi (paper, station not stated) | paper's simulation | paper CMS | - | "
                     f"{PAPER['displacement']} / {PAPER['velocity']} / {PAPER['acceleration']} "
                     "| - | - | - | - | - | \"within its capabilities\" | - | - |")
    for mlabel, rlabel, ilabel, cfg in cases(chichi):
        try:
            s = assemble.run(cfg).summary
        except UnstableRunError as exc:
            lines.append(f"| {mlabel} | {rlabel} | {ilabel} | unstable: stopped at "
                         f"t = {exc.time_s:.2f} s ({exc.detail}) | | | | | | | | | |")
            continue
        top = s["rms_error_percent"]["top"]
        j, st, c = s["interface_force"], s["stroke"], s["compatibility_percent"]
        hits = s.get("rig", {}).get("end_stop_hits")
        status = s["status"] if s["status"] != "limits exceeded" else \
            "limits exceeded: " + ", ".join(e["name"] for e in s["limits_exceeded"])
        lines.append(
            f"| {mlabel} | {rlabel} | {ilabel} | {status} | {fmt(top['displacement'])} / "
            f"{fmt(top['velocity'])} / {fmt(top['acceleration'])} | {fmt1(j['J1_ms'])} | "
            f"{fmt(j['J2_percent'], 1)} | {fmt(j['J3_percent'], 1)} | "
            f"{fmt(c['experimental_acceleration'])} | {fmt(c['interface_force'])} | "
            f"{st['peak_mm']:.0f}{'' if st['within_limit'] else ' (exceeds)'} | "
            f"{'-' if hits is None else hits} | "
            f"{s['motion']['table_demand']['peak_displacement_m'] * 1e3:.0f} |")
    return "\n".join(lines)


def loop_table():
    lines = ["| reading of Eqn 3.2 | stable | -3 dB bandwidth [Hz] | "
             + " | ".join(f"{f:g} Hz gain [dB] / phase [deg]" for f in REPORT_FREQUENCIES_HZ)
             + " | gain / phase margin |", "|" + "---|" * (4 + len(REPORT_FREQUENCIES_HZ))]
    lines.append("| paper's claim (Fig. 4) | - | \"effective bandwidth of 20 Hz\" | "
                 + " | ".join("\"minimal phase lag\"" for _ in REPORT_FREQUENCIES_HZ) + " | - |")
    for reading in ("corrected", "literal"):
        r = loop_report(paper.plant_tf(), paper.controller_tf(reading), reading)
        cells = " | ".join(f"{r['at'][f]['gain_db']:.2f} / {r['at'][f]['phase_deg']:.1f}"
                           for f in REPORT_FREQUENCIES_HZ)
        lines.append(f"| {reading} | {'yes' if r['stable'] else 'no'} | "
                     f"{r['bandwidth_3db_hz']:.2f} | {cells} | "
                     f"{r['gain_margin_db']:.1f} dB / {r['phase_margin_deg']:.1f} deg |")
    return "\n".join(lines)


def _no_local_paths(text: str, chichi) -> str:
    """``text`` with this machine's path of the record replaced by its file name (a user's
    clone has the record wherever SSTT_RECORDS points)."""
    return text if chichi is None else text.replace(str(chichi), chichi.name)


def bench_block(chichi):
    out = []
    for script, extra in (("bench_backbone.py", []), ("bench_mujoco.py", ["--no-profile"])):
        cmd = [sys.executable, str(ROOT / "bench" / script), *extra]
        if chichi is not None:
            cmd.append(str(chichi))
        text = _no_local_paths(subprocess.run(cmd, capture_output=True, text=True,
                                              check=True).stdout, chichi)
        out.append(f"$ python bench/{script} {' '.join(extra)}".rstrip() + "\n" + text.rstrip())
    return "```\n" + "\n\n".join(out) + "\n```"


def compensator_block(chichi):
    """One row per compensator: the paper case on the MuJoCo rig without end stops, and a
    case whose stroke stays inside +-78 mm with the stops in place."""
    if chichi is None:
        return "(needs ../shared/ground_motions/RSN1505_CHICHI_TCU068-E.AT2)"
    cases = (("TCU068-E, 0.5 g; MuJoCo rig, end stops removed", {"file": str(chichi)},
              {"kind": "mujoco", "end_stops": False}, {}),
             ("TCU068-E, 0.5 g, high-passed at 0.5 Hz; CMS 140 kg; MuJoCo rig, end stops in place",
              {"file": str(chichi), "highpass_hz": 0.5}, {"kind": "mujoco"}, {"mass_kg": 140.0}))
    lines = ["| case | compensator | top RMS err. disp / vel / acc [%] | J1 [ms] | J2 [%] | "
             "J3 [%] | peak stroke [mm] (limit +-78) | end-stop hits |", "|" + "---|" * 8]
    for label, motion, rig, cms in cases:
        for kind in ("none", "polynomial", "feedforward", "adaptive"):
            cfg = RunConfig().replace(motion=motion, rig=rig, cms=cms, compensator={"kind": kind})
            try:
                s = assemble.run(cfg).summary
            except UnstableRunError as exc:
                lines.append(f"| {label} | {kind} | unstable at t = {exc.time_s:.2f} s | | | | | |")
                continue
            top, j, st = s["rms_error_percent"]["top"], s["interface_force"], s["stroke"]
            lines.append(f"| {label} | {kind} | {fmt(top['displacement'], 3)} / "
                         f"{fmt(top['velocity'], 3)} / {fmt(top['acceleration'], 3)} | "
                         f"{fmt1(j['J1_ms'])} | {fmt(j['J2_percent'], 2)} | "
                         f"{fmt(j['J3_percent'], 2)} | {st['peak_mm']:.1f}"
                         f"{'' if st['within_limit'] else ' (exceeds)'} | "
                         f"{s.get('rig', {}).get('end_stop_hits', '-')} |")
    return "\n".join(lines)


def bridge_block():
    cmd = [sys.executable, str(ROOT / "bench" / "bench_bridge.py")]
    text = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return "```\n$ python bench/bench_bridge.py\n" + text.rstrip() + "\n```"


def replay_block(chichi):
    out = []
    for rig in ("twin", "mujoco"):
        cmd = [sys.executable, str(ROOT / "bench" / "bench_replay.py"), "--rig", rig]
        if chichi is not None:
            cmd.append(str(chichi))
        text = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
        out.append(f"$ python bench/bench_replay.py --rig {rig}\n" + text.rstrip())
    return "```\n" + "\n\n".join(out) + "\n```"


def force_block():
    """The paper's Section 5 force test (89 N, 6 Hz) on the MuJoCo rig, with mismatches."""
    from sstt_mj.lab.force_test import figure, run_force_test

    cases = (("none (the identified model)", {}, {}),
             ("flexible mount, 2e6 N/m", {"mount_stiffness_n_per_m": 2e6}, {}),
             ("piston friction, 10 N", {"piston_friction_n": 10.0}, {}),
             ("mount 2e6 N/m + friction 10 N",
              {"mount_stiffness_n_per_m": 2e6, "piston_friction_n": 10.0}, {}),
             ("mount 2e5 N/m + friction 5 N, load cell at the piston",
              {"mount_stiffness_n_per_m": 2e5, "piston_friction_n": 5.0}, {}),
             ("mount 2e5 N/m + friction 5 N, load cell at the mount",
              {"mount_stiffness_n_per_m": 2e5, "piston_friction_n": 5.0, "load_cell": "mount"},
              {}),
             ("mount 5e4 N/m, load cell at the mount",
              {"mount_stiffness_n_per_m": 5e4, "load_cell": "mount"}, {}),
             ("load-cell noise, 1 N RMS", {"force_noise_rms_n": 1.0}, {}),
             ("command delay, 1 ms", {}, {"added_delay_s": 0.001}))
    lines = ["| plant mismatch | amplitude ratio | phase lag [deg] | load-cell residual "
             "[N RMS] at [Hz] | floor-slab residual [N RMS] at [Hz] | piston stroke "
             "amplitude [mm] |", "|" + "---|" * 6]
    a = None
    images = ROOT / "docs" / "images"
    images.mkdir(parents=True, exist_ok=True)
    for k, (label, rig, itf) in enumerate(cases):
        res = run_force_test(RunConfig().replace(rig={"kind": "mujoco", **rig},
                                                 interface=itf))
        s = res["summary"]
        a = a or s["analytical"]
        m, fl = s["measured"], s["floor_force"]
        lines.append(f"| {label} | {m['amplitude_ratio']:.4f} | {m['phase_lag_deg']:.2f} | "
                     f"{m['residual_rms_n']:.2f} at {m['residual_dominant_hz']:.1f} | "
                     f"{fl['residual_rms_n']:.2f} at {fl['residual_dominant_hz']:.1f} | "
                     f"{s['displacement']['stroke_amplitude_m'] * 1e3:.2f} |")
        if k == 3:
            figure(res, images / "force_test_mount_friction.png")
    lines.append(f"| analytical closed loop, continuous / 4 kHz | "
                 f"{a['continuous']['amplitude_ratio']:.4f} / "
                 f"{a['discrete']['amplitude_ratio']:.4f} | "
                 f"{a['continuous']['phase_lag_deg']:.2f} / {a['discrete']['phase_lag_deg']:.2f}"
                 " | | | |")
    return ("\n".join(lines) + "\n\n![force test with mount and friction]"
            "(docs/images/force_test_mount_friction.png)")


def sweep_bench_block():
    cmd = [sys.executable, str(ROOT / "bench" / "bench_sweep.py")]
    text = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return "```\n$ python bench/bench_sweep.py\n" + text.rstrip() + "\n```"


def sweep_block():
    """The example study: peak stroke and the delay margin of the paper building by CMS mass."""
    import shutil

    import pandas as pd

    from sstt_mj.sweep.runner import run_sweep

    out = ROOT / "runs" / "readme_sweep"
    run_sweep(ROOT / "examples" / "sweep_mass_delay.toml", out, progress=False,
              log=lambda *a, **k: None)
    images = ROOT / "docs" / "images"
    images.mkdir(parents=True, exist_ok=True)
    for name in ("map_stroke.png", "map_rms.png"):
        shutil.copy(out / name, images / f"sweep_{name}")
    df = pd.read_parquet(out / "results.parquet")
    masses = sorted(df["cms.mass_kg"].unique())
    lines = ["| CMS mass [kg] | " + " | ".join(f"{m:g}" for m in masses) + " |",
             "|---|" + "---|" * len(masses)]
    d0 = df[df["actuator.added_delay_s"] == 0].set_index("cms.mass_kg")
    lines.append("| mass / upper-floor mass | " + " | ".join(
        f"{m / 140:.2f}" for m in masses) + " |")
    lines.append("| peak stroke, no added delay [mm] | " + " | ".join(
        f"**{d0.loc[m, 'stroke_peak_mm']:.0f}**" if d0.loc[m, "within_limit"]
        else f"{d0.loc[m, 'stroke_peak_mm']:.0f}" for m in masses) + " |")
    bad = df[df["status"].isin(["unstable", "error"]) | (df["force_clamped_samples"] > 0)]
    lines.append("| smallest added delay that fails (unstable or force-saturated) [ms] | "
                 + " | ".join(
                     f"{bad[bad['cms.mass_kg'] == m]['actuator.added_delay_s'].min() * 1e3:g}"
                     if (bad["cms.mass_kg"] == m).any() else "none" for m in masses) + " |")
    return ("\n".join(lines) + "\n\n(bold: inside +-78 mm; from `sstt sweep "
            "examples/sweep_mass_delay.toml`, embedded motion at 0.5 g, twin, paper CMS)\n\n"
            "![peak stroke map](docs/images/sweep_map_stroke.png)")


def plan_block(chichi):
    """sstt plan on the paper case: the embedded motion (and TCU068-E when present)."""
    from sstt_mj.plan import make_plan, plan_text

    out = []
    motions = [("embedded default motion, 0.5 g", {})]
    if chichi is not None:
        motions.append(("TCU068-E, 0.5 g", {"file": str(chichi)}))
    for label, motion in motions:
        cmd = "sstt plan" + (f" --motion {Path(motion['file']).name}" if motion else "")
        text = plan_text(make_plan(RunConfig().replace(motion=motion)))
        out.append(f"**{label}** (`{cmd}`):\n\n{text}")
    return "\n\n".join(out)


def _top(s, nd=2):
    top = s["rms_error_percent"]["top"]
    return " / ".join(fmt(top[q], nd) for q in ("displacement", "velocity", "acceleration"))


def yielding_block(chichi):
    """examples/building_yielding.toml (stories 1 and 3 yield) on the twin and the MuJoCo
    rig: top-floor errors, each yielding story's peak ductility and dissipated energy
    (summary.json's yielding block), peak stroke, status; the MuJoCo run's hysteresis
    figure copied to docs/images/."""
    from sstt_mj.outputs.plots import hysteresis

    example = ROOT / "examples" / "building_yielding.toml"
    base = RunConfig.load(example)
    rows = (("twin", {}), ("MuJoCo, end stops removed", {"kind": "mujoco", "end_stops": False}),
            ("MuJoCo, end stops in place", {"kind": "mujoco"}))
    lines = ["| rig | top RMS err. disp / vel / acc [%] | peak ductility, story 1 / 3 | "
             "dissipated energy, story 1 / 3 [J] | peak stroke [mm] (limit +-78) | "
             "end-stop hits | status |", "|" + "---|" * 7]
    results = {}
    for label, rig in rows:
        r = assemble.run(base.replace(rig=rig), keep_unstable=True)
        results[label] = r
        s, y = r.summary, r.summary["yielding"]
        hits = s.get("rig", {}).get("end_stop_hits")
        extra = (f" (at t = {s['unstable_at_s']:.2f} s: {s['reason']})"
                 if s["status"] == "unstable" else "")
        lines.append(f"| {label} | {_top(s)} | "
                     + " / ".join(f"{d:.1f}" for d in y["peak_ductility"]) + " | "
                     + " / ".join(f"{e:.1f}" for e in y["hysteretic_energy_j"]) + " | "
                     f"{s['stroke']['peak_mm']:.0f} | {'-' if hits is None else hits} | "
                     f"{s['status']}{extra} |")
    y = results["twin"].summary["yielding"]
    lines.append("| entire structure (the reference) | - | "
                 + " / ".join(f"{d:.1f}" for d in y["entire_peak_ductility"]) + " | "
                 + " / ".join(f"{e:.1f}" for e in y["entire_hysteretic_energy_j"])
                 + " | - | - | - |")
    twin = results["twin"].summary["rms_error_percent"]["top"]
    rig = results["MuJoCo, end stops removed"].summary["rms_error_percent"]["top"]
    apart = " / ".join(f"{abs(rig[q] - twin[q]) / twin[q] * 100:.2f}"
                       for q in ("displacement", "velocity", "acceleration"))
    images = ROOT / "docs" / "images"
    images.mkdir(parents=True, exist_ok=True)
    hysteresis(results["MuJoCo, end stops removed"], images / "hysteresis_yielding.png")
    d = results["twin"].summary["motion"]["duration_s"]
    return ("\n".join(lines) + f"\n\n(the first {d:.0f} s of the embedded motion at 0.5 g, "
            "paper CMS; `sstt run --config examples/building_yielding.toml`, with "
            "`--rig mujoco --no-end-stops` or `--rig mujoco`. The MuJoCo rig's top-floor "
            f"errors are {apart} % relative from the twin's.)\n\n"
            "![force-drift loops of the yielding stories, MuJoCo rig]"
            "(docs/images/hysteresis_yielding.png)")


def opensees_block(chichi):
    """The paper case and examples/opensees_yielding.toml with [computational] engine =
    "opensees" beside the built-in Newmark: top-floor errors and the largest difference of
    the two runs' histories over their peak."""
    import numpy as np

    motion = {"file": str(chichi)} if chichi is not None else {}
    mlabel = "TCU068-E, 0.5 g" if chichi is not None else "embedded motion, 0.5 g"
    yielding = RunConfig.load(ROOT / "examples" / "opensees_yielding.toml")
    cases = ((f"paper case, {mlabel}", RunConfig().replace(motion=motion),
              "examples/opensees_paper.toml"),
             ("yielding stories 1 and 3, embedded motion (20 s), 0.5 g",
              yielding.replace(computational={"engine": "newmark"}),
              "examples/opensees_yielding.toml"))
    lines = ["| case | engine | top RMS err. disp / vel / acc [%] | peak ductility, "
             "story 1 / 3 | max diff. of u, v, a, base shear [of peak] |",
             "|" + "---|" * 5]
    for label, cfg, example in cases:
        runs = {e: assemble.run(cfg.replace(computational={"engine": e}))
                for e in ("newmark", "opensees")}
        diff = max(float(np.max(np.abs(getattr(runs["newmark"].histories, k)
                                       - getattr(runs["opensees"].histories, k)))
                         / np.max(np.abs(getattr(runs["newmark"].histories, k))))
                   for k in ("u", "v", "a_abs", "base_shear"))
        for e, r in runs.items():
            s = r.summary
            duct = (" / ".join(f"{d:.1f}" for d in s["yielding"]["peak_ductility"])
                    if "yielding" in s else "-")
            name = "built-in" if e == "newmark" else f"OpenSeesPy, `{example}`"
            lines.append(f"| {label} | `{s['computational']['engine']}` ({name}) | "
                         f"{_top(s, 4)} | {duct} | "
                         f"{'' if e == 'newmark' else f'{diff:.1e}'} |")
    return "\n".join(lines)


def speed_block(chichi):
    """bench/bench_compiled.py: the compiled force loop's ratios to bare MuJoCo, the twin's
    to the entire structure, and the compile paid once (issue 16), measured in one process."""
    cmd = [sys.executable, str(ROOT / "bench" / "bench_compiled.py")]
    if chichi is not None:
        cmd.append(str(chichi))
    text = _no_local_paths(subprocess.run(cmd, capture_output=True, text=True,
                                          check=True).stdout, chichi)
    return "```\n$ python bench/bench_compiled.py\n" + text.rstrip() + "\n```"


def sweep_speed_block(chichi):
    """bench/bench_sweep_compiled.py: the 20-plant perturbed hydraulic sweep (80 runs) with
    the force loop in Python and compiled, side by side (issue 16)."""
    if chichi is None:
        return "(not measured: the sweep's record, Chi-Chi TCU068-E, is not beside the checkout)"
    cmd = [sys.executable, str(ROOT / "bench" / "bench_sweep_compiled.py")]
    text = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return "```\n$ python bench/bench_sweep_compiled.py\n" + text.rstrip() + "\n```"


def replace_block(text: str, name: str, body: str) -> str:
    pat = re.compile(rf"(<!-- numbers:{name} -->\n).*?(<!-- /numbers:{name} -->)", re.S)
    if not pat.search(text):
        raise SystemExit(f"README has no <!-- numbers:{name} --> block")
    return pat.sub(lambda m: m.group(1) + body + "\n" + m.group(2), text)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--write", type=Path)
    ap.add_argument("--shared", type=Path, default=ROOT.parent / "shared")
    ap.add_argument("--only", help="comma-separated blocks to re-measure "
                                   "(results, loop, bench, sweep, compensators, bridge, replay, force, sweep_bench, plan, interaction, in_stroke, force_bases, identify_bases, hydraulic_bench, perturbed, yielding, opensees, speed, sweep_speed); default all")
    a = ap.parse_args()
    chichi = a.shared / "ground_motions" / "RSN1505_CHICHI_TCU068-E.AT2"
    chichi = chichi if chichi.exists() else None
    makers = {"results": lambda: results_table(chichi), "loop": loop_table,
              "bench": lambda: bench_block(chichi), "sweep": sweep_block,
              "compensators": lambda: compensator_block(chichi), "bridge": bridge_block,
              "replay": lambda: replay_block(chichi), "force": force_block,
              "sweep_bench": sweep_bench_block, "plan": lambda: plan_block(chichi),
              "yielding": lambda: yielding_block(chichi),
              "opensees": lambda: opensees_block(chichi)}
    sys.path.insert(0, str(ROOT / "bench"))
    from hydraulic_numbers import blocks as hydraulic_blocks

    makers.update(hydraulic_blocks(chichi))
    makers["speed"] = lambda: speed_block(chichi)   # bench/bench_compiled.py
    makers["sweep_speed"] = lambda: sweep_speed_block(chichi)   # bench_sweep_compiled.py
    names = a.only.split(",") if a.only else list(makers)
    for name in names:  # each block is written as soon as it is measured
        body = makers[name]()
        print(f"## {name}\n{body}\n", flush=True)
        if a.write:
            a.write.write_text(replace_block(a.write.read_text(), name, body))
            print(f"updated {a.write} ({name})", flush=True)


if __name__ == "__main__":
    main()
