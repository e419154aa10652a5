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
from sstt_mj import simulation
from sstt_mj.config import RunConfig

ROOT = Path(__file__).resolve().parents[1]
PAPER = {"displacement": 9.59, "velocity": 10.08, "acceleration": 9.64}


def cases(chichi: Path | None):
    motions = []
    if chichi is not None:
        motions.append(("TCU068-E, 0.5 g", {"file": str(chichi)}))
    motions.append(("embedded default, 0.5 g", {}))
    out = []
    for mlabel, motion in motions:
        for ilabel, itf, extra in (
                ("paper CMS (Eqns 3.1/3.2)", {"model": "cms"}, {}),
                ("ideal, 1-step lag", {"model": "ideal"}, {}),
                ("ideal, no lag", {"model": "ideal", "delay_steps": 0}, {}),
                ("paper CMS, record high-passed at 0.5 Hz", {"model": "cms"},
                 {"highpass_hz": 0.5})):
            cfg = RunConfig().replace(motion={**motion, **extra}, interface=itf)
            out.append((mlabel, ilabel, cfg))
    return out


def fmt(x, nd=2):
    if x != x:  # NaN
        return "n/a"
    return f"{x:.{nd}f}" if abs(x) >= 10 ** -nd or x == 0 else f"{x:.1e}"


def fmt1(x):
    return "n/a" if x != x else f"{x + 0.0:.1f}".replace("-0.0", "0.0")


def results_table(chichi):
    head = ("| motion | interface | top RMS err. disp / vel / acc [%] | J1 [ms] | J2 [%] | "
            "J3 [%] | compat. force [%] | peak stroke [mm] (limit +-78) | table peak disp. [mm] |")
    lines = [head, "|" + "---|" * 9]
    if chichi is not None:
        lines.append("| Chi-Chi (paper, station not stated) | paper's simulation | "
                     f"{PAPER['displacement']} / {PAPER['velocity']} / {PAPER['acceleration']} "
                     "| - | - | - | - | \"within its capabilities\" | - |")
    for mlabel, ilabel, cfg in cases(chichi):
        s = simulation.run(cfg).summary
        top = s["rms_error_percent"]["top"]
        j, st = s["interface_force"], s["stroke"]
        lines.append(
            f"| {mlabel} | {ilabel} | {fmt(top['displacement'])} / {fmt(top['velocity'])} / "
            f"{fmt(top['acceleration'])} | {fmt1(j['J1_ms'])} | {fmt(j['J2_percent'], 1)} | "
            f"{fmt(j['J3_percent'], 1)} | {fmt(s['compatibility_percent']['interface_force'])} | "
            f"{st['peak_mm']:.0f}{'' if st['within_limit'] else ' (exceeds)'} | "
            f"{s['motion']['table_demand']['peak_displacement_m'] * 1e3:.0f} |")
    return "\n".join(lines)


def loop_table():
    lines = ["| reading of Eqn 3.2 | stable | -3 dB bandwidth [Hz] | "
             + " | ".join(f"{f:g} Hz gain [dB] / phase [deg]" for f in REPORT_FREQUENCIES_HZ)
             + " | gain / phase margin |", "|" + "---|" * (4 + len(REPORT_FREQUENCIES_HZ))]
    lines.append("| paper's claim (Fig. 4) | - | \"effective bandwidth of 20 Hz\" | "
                 + " | ".join("\"minimal phase lag\"" for _ in REPORT_FREQUENCIES_HZ) + " | - |")
    for reading in ("corrected", "literal"):
        r = loop_report(reading)
        cells = " | ".join(f"{r['at'][f]['gain_db']:.2f} / {r['at'][f]['phase_deg']:.1f}"
                           for f in REPORT_FREQUENCIES_HZ)
        lines.append(f"| {reading} | {'yes' if r['stable'] else 'no'} | "
                     f"{r['bandwidth_3db_hz']:.2f} | {cells} | "
                     f"{r['gain_margin_db']:.1f} dB / {r['phase_margin_deg']:.1f} deg |")
    return "\n".join(lines)


def bench_block(chichi):
    cmd = [sys.executable, str(ROOT / "bench" / "bench_backbone.py")]
    if chichi is not None:
        cmd.append(str(chichi))
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return "```\n$ python bench/bench_backbone.py\n" + out.rstrip() + "\n```"


def replace_block(text: str, name: str, body: str) -> str:
    pat = re.compile(rf"(<!-- numbers:{name} -->\n).*?(<!-- /numbers:{name} -->)", re.S)
    if not pat.search(text):
        raise SystemExit(f"README has no <!-- numbers:{name} --> block")
    return pat.sub(lambda m: m.group(1) + body + "\n" + m.group(2), text)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--write", type=Path)
    ap.add_argument("--shared", type=Path, default=ROOT.parent / "shared")
    a = ap.parse_args()
    chichi = a.shared / "ground_motions" / "RSN1505_CHICHI_TCU068-E.AT2"
    chichi = chichi if chichi.exists() else None
    blocks = {"results": results_table(chichi), "loop": loop_table(),
              "bench": bench_block(chichi)}
    for name, body in blocks.items():
        print(f"## {name}\n{body}\n")
    if a.write:
        text = a.write.read_text()
        for name, body in blocks.items():
            text = replace_block(text, name, body)
        a.write.write_text(text)
        print(f"updated {a.write}")


if __name__ == "__main__":
    main()
