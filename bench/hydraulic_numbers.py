"""The README's numbers on the hydraulic actuator, measured (used by readme_numbers.py).

    .venv/bin/python bench/hydraulic_numbers.py [--only in_stroke,interaction,...]

Blocks:

``interaction``
    The linear analysis (:mod:`sstt_mj.lab.interaction`): the least-damped pole of the force
    loop on the free floor and of the whole substructured test, by actuator, controlled
    mass and compensation of the natural velocity feedback.
``in_stroke``
    The in-stroke case on the MuJoCo rig with its end stops in place (Chi-Chi TCU068-E at
    0.5 g, high-passed at 0.5 Hz, 140 kg): transfer function, hydraulic, and hydraulic with
    the floor-velocity compensation at its full and at 0.6 of its gain, each with every
    compensator of the interface force.
``force_bases``
    The paper's force test (89 N at 6 Hz) with the cylinder on a locked floor, on the free
    floor and on the building shaken by the embedded motion (0.1 g, high-passed at 0.5 Hz),
    for the three actuators; the Fig. 7-like figure docs/images/force_test_bases.png.
``identify_bases``
    ``sstt identify --virtual --plant mujoco`` on the hydraulic rig, locked and free floor:
    the white-noise FRF against Eqn 3.1.
``perturbed``
    The perturbed-plant study: ``examples/sweep_perturbed_hydraulic.toml``.
``hydraulic_bench``
    ``bench/bench_hydraulic.py``: cost per physics sample of each part with each actuator,
    and the coupling loop's wall time with each (measure on a quiet machine).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sstt_mj import assemble
from sstt_mj.config import RunConfig

ROOT = Path(__file__).resolve().parents[1]
B_GUIDES = 531.7359189263747
"""The fitted set's guide friction [N s/m] (``FITTED.viscous_friction_n_s_m``)."""
ACTUATORS = (
    ("transfer function (Eqn 3.1)", "transfer-function", {}),
    ("hydraulic", "hydraulic", {}),
    ("hydraulic + floor-velocity comp.", "hydraulic", {"interaction": "floor-velocity"}),
    ("hydraulic + 0.6 x floor-velocity comp.", "hydraulic",
     {"interaction": "floor-velocity", "interaction_fraction": 0.6}),
    ("hydraulic + 0.6 x floor-velocity + guide friction fed forward, compensators "
     "designed in situ", "hydraulic",
     {"interaction": "floor-velocity", "interaction_fraction": 0.6,
      "guide_friction_n_s_m": B_GUIDES, "design_loop": "in-situ"}))
"""(label, ``actuator.model``, ``[compensator]`` settings)."""
IN_STROKE = {"highpass_hz": 0.5}
IN_STROKE_MASS_KG = 140.0


def _fmt(x, nd=2):
    return "n/a" if x is None or x != x else f"{x:.{nd}f}"


def interaction_block() -> str:
    from sstt_mj.lab.interaction import analyse

    lines = ["| actuator | controlled mass [kg] | force loop on the free floor: least-damped "
             "pole | substructured test: least-damped pole |", "|---|---|---|---|"]
    for label, model, comp in ACTUATORS:
        for mass in (52.7, 140.0):
            cfg = RunConfig().replace(rig={"kind": "mujoco"}, cms={"mass_kg": mass},
                                      actuator={"model": model}, compensator=comp)
            a = analyse(cfg)
            cells = []
            for key in ("force_loop_on_free_floor", "substructured_test"):
                p = a[key]
                word = "stable" if p["stable"] else "**unstable**"
                cells.append(f"{p['frequency_hz']:.2f} Hz, {p['growth_per_s']:+.2f} /s "
                             f"(damping {100 * p['damping_ratio']:+.2f} %): {word}")
            lines.append(f"| {label} | {mass:g} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


def in_stroke_block(chichi) -> str:
    if chichi is None:
        return "(needs ../shared/ground_motions/RSN1505_CHICHI_TCU068-E.AT2)"
    lines = ["| actuator | compensator | status | top RMS err. disp / vel / acc [%] | J1 [ms] | "
             "J2 [%] | J3 [%] | peak stroke [mm] (limit +-78) | chamber pressures [MPa] "
             "(0 to 20.7) | spool saturated [samples] |", "|" + "---|" * 10]
    for label, model, comp in ACTUATORS:
        for kind in ("none", "polynomial", "feedforward", "adaptive"):
            cfg = RunConfig().replace(rig={"kind": "mujoco"}, cms={"mass_kg": IN_STROKE_MASS_KG},
                                      motion={"file": str(chichi), **IN_STROKE},
                                      actuator={"model": model},
                                      compensator={**comp, "kind": kind})
            s = assemble.run(cfg, keep_unstable=True).summary
            top, j, st, act = (s["rms_error_percent"]["top"], s["interface_force"],
                               s["stroke"], s["actuator"])
            status = s["status"]
            if status == "unstable":
                status = f"unstable at {s['unstable_at_s']:.1f} s"
            elif status == "limits exceeded":
                status += ": " + ", ".join(e["name"] for e in s["limits_exceeded"])
            pressures = (f"{act['lowest_pressure_pa'] / 1e6:.1f} - "
                         f"{act['peak_pressure_pa'] / 1e6:.1f}"
                         if "peak_pressure_pa" in act else "-")
            lines.append(
                f"| {label} | {kind} | {status} | {_fmt(top['displacement'])} / "
                f"{_fmt(top['velocity'])} / {_fmt(top['acceleration'])} | "
                f"{_fmt(j['J1_ms'], 1)} | {_fmt(j['J2_percent'])} | {_fmt(j['J3_percent'])} | "
                f"{st['peak_mm']:.1f} | {pressures} | "
                f"{act.get('spool_saturated_samples', '-')} |")
    return ("\n".join(lines) + f"\n\n(Chi-Chi TCU068-E at 0.5 g, high-passed at 0.5 Hz, "
            f"{IN_STROKE_MASS_KG:g} kg, MuJoCo rig with its end stops in place; `make "
            "readme-numbers`)")


def force_bases_block() -> str:
    from sstt_mj.lab.force_test import interaction_figure, interaction_study

    shake = RunConfig().replace(motion={"target_pga_g": 0.1, "highpass_hz": 0.5})
    results = interaction_study(shaken_by=shake)
    images = ROOT / "docs" / "images"
    images.mkdir(parents=True, exist_ok=True)
    interaction_figure(results, images / "force_test_bases.png")
    lines = ["| actuator | cylinder on | amplitude ratio | phase lag [deg] | residual "
             "vibration [N RMS] at [Hz] | peak stroke [mm] |", "|---|---|---|---|---|---|"]
    where = {"fixed": "a locked floor", "free": "floor 2, table at rest",
             "shaken": "floor 2, table shaken"}
    for (label, base), res in results.items():
        s = res["summary"]
        m = s["measured"]
        lines.append(f"| {label} | {where[base]} | {m['amplitude_ratio']:.3f} | "
                     f"{m['phase_lag_deg']:.1f} | {m['residual_rms_n']:.2f} at "
                     f"{m['residual_dominant_hz']:.1f} | "
                     f"{1e3 * s['displacement']['peak_stroke_m']:.1f} |")
    return ("\n".join(lines) + "\n\n(89 N at 6 Hz for 5 s, fits from 1 s; shaken: the "
            "embedded motion at 0.1 g, high-passed at 0.5 Hz)\n\n"
            "![force test on three bases](docs/images/force_test_bases.png)")


def identify_bases_block(duration_s: float = 20.0) -> str:
    import tempfile

    from controllers.identification import identify, white_noise_test
    from sstt_mj.lab.identification import mujoco_rig_plant
    from sstt_mj.paper_case import plant_tf

    freqs = (1.0, 5.0, 10.0, 20.0, 40.0)
    lines = ["| floor under the cylinder | " + " | ".join(
        f"{f:g} Hz: FRF - Eqn 3.1 [dB / deg]" for f in freqs) + " |",
        "|---|" + "---|" * len(freqs)]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "hydraulic.toml"
        path.write_text('[rig]\nkind = "mujoco"\n[actuator]\nmodel = "hydraulic"\n')
        for base, label in (("fixed", "locked"), ("free", "free (the paper's floor 2)")):
            plant = mujoco_rig_plant(path, 4000.0, base)
            x, y = white_noise_test(plant, duration_s, 4000.0, rms_v=1.0, seed=0)
            r = identify(x, y, 4000.0, orders=(2, 6), lead_samples=0.5, reference=plant_tf())
            e = r["frf_vs_reference"]
            lines.append(f"| {label} | " + " | ".join(
                f"{e[f]['gain_error_db']:+.2f} / {e[f]['phase_error_deg']:+.1f}"
                for f in freqs) + " |")
    return ("\n".join(lines) + f"\n\n(`sstt identify --virtual --plant mujoco --base fixed|"
            f"free --duration {duration_s:g}` with `[actuator] model = \"hydraulic\"`)")


def hydraulic_bench_block() -> str:
    """``bench/bench_hydraulic.py``: the hydraulic actuator's cost beside Eqn 3.1's."""
    import subprocess
    import sys

    cmd = [sys.executable, str(ROOT / "bench" / "bench_hydraulic.py")]
    text = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return "```\n$ python bench/bench_hydraulic.py\n" + text.rstrip() + "\n```"


def perturbed_block(chichi) -> str:
    """``sstt sweep examples/sweep_perturbed_hydraulic.toml`` (20 perturbed hydraulic
    plants x 4 compensators, the in-stroke case; reuses a finished
    ``runs/readme_perturbed``): the
    distribution of the top-floor error and J1-J3 per compensator, the driver of the
    worst outcomes, the box plot."""
    import json
    import shutil

    from sstt_mj.sweep.runner import run_sweep

    if chichi is None:
        return "(needs ../shared/ground_motions/RSN1505_CHICHI_TCU068-E.AT2)"
    out = ROOT / "runs" / "readme_perturbed"
    spec = ROOT / "examples" / "sweep_perturbed_hydraulic.toml"
    # a finished study is reused (it takes about half an hour on two cores): delete
    # runs/readme_perturbed to measure it again
    if not (out / "distribution.json").exists():
        run_sweep(spec, out, progress=False, log=lambda *a, **k: None)
    else:   # the statistics and the figure again, from the finished study's table
        from sstt_mj.sweep.distribution import write_distribution

        old = json.loads((out / "distribution.json").read_text())
        write_distribution(out / "results.parquet", out, old["groups_by"], old["parameters"])
    data = json.loads((out / "distribution.json").read_text())
    images = ROOT / "docs" / "images"
    images.mkdir(parents=True, exist_ok=True)
    shutil.copy(out / "box_metrics.png", images / "perturbed_box_metrics.png")
    names = {"top_rms_disp_pct": "top-floor disp. RMS err. [%]", "J1_ms": "J1 [ms]",
             "J2_pct": "J2 [%]", "J3_pct": "J3 [%]"}
    lines = ["| compensator | completed / unstable / error | "
             + " | ".join(f"{v}: median (5-95 %) worst" for v in names.values())
             + " | driver of the worst top-floor errors (Spearman rho) |",
             "|---|---|" + "---|" * len(names) + "---|"]
    drivers = {d["label"]: d for d in data["drivers"]["top_rms_disp_pct"]}
    for g in data["summary"]:
        c = g["counts"]
        cells = []
        for m in names:
            x = g["metrics"][m]
            cells.append("-" if not x["n"] else
                         f"{x['median']:.2f} ({x['p5']:.2f}-{x['p95']:.2f}) {x['worst']:.2f}")
        d = drivers.get(g["label"], {"ranking": []})
        top = next((r for r in d["ranking"] if r["rho"] is not None), None)
        drive = "-" if top is None else f"{top['parameter']} ({top['rho']:+.2f})"
        kind = g["label"].split("=")[-1].strip()
        lines.append(f"| {kind} | {c['ok'] + c['limits exceeded']} / {c['unstable']} / "
                     f"{c['error']} | " + " | ".join(cells) + f" | {drive} |")
    lines.append("")
    lines.append(_goal_line(out, data))
    return ("\n".join(lines) + "\n\n(`sstt sweep examples/sweep_perturbed_hydraulic.toml`: "
            "20 draws of the hydraulic plant around the fitted set, each with each "
            "compensator; TCU068-E at 0.5 g high-passed at 0.5 Hz, 140 kg on average, the "
            "MuJoCo rig with its end stops; completed = ok or limits exceeded)\n\n"
            "![perturbed plants](docs/images/perturbed_box_metrics.png)")


GOAL_PERCENT = 2.0
"""The issue's goal: a compensator whose worst top-floor error over the draws stays under
this [%]."""


def _goal_line(out: Path, data: dict) -> str:
    """Whether a compensator meets :data:`GOAL_PERCENT` in its worst draw; if none does,
    the best one's driver and the range of it inside which the goal holds."""
    import pandas as pd

    df = pd.read_parquet(out / "results.parquet")
    metric = "top_rms_disp_pct"
    worst = {g["label"]: g["metrics"][metric]["worst"] for g in data["summary"]}
    met = [k for k, w in worst.items() if w is not None and w < GOAL_PERCENT]
    if met:
        return ("Goal (worst draw under {:g} %): met by {}.".format(
            GOAL_PERCENT, ", ".join(k.split("=")[-1].strip() for k in met)))
    best = min((k for k in worst if worst[k] is not None), key=lambda k: worst[k])
    kind = best.split("=")[-1].strip()
    rank = next(d for d in data["drivers"][metric] if d["label"] == best)["ranking"]
    top = next(r for r in rank if r["rho"] is not None)
    g = df[df["compensator.kind"] == kind].sort_values(top["parameter"],
                                                       ascending=top["rho"] > 0)
    inside, limit = [], None
    for _, row in g.iterrows():
        if row[metric] >= GOAL_PERCENT:
            break
        inside.append(row[metric])
        limit = row[top["parameter"]]
    side = "up to" if top["rho"] > 0 else "from"
    text = (f"Goal (worst draw under {GOAL_PERCENT:g} %): met by no compensator; the best, "
            f"{kind}, reaches {worst[best]:.2f} % in its worst draw. Its errors are ordered "
            f"by `{top['parameter']}` (Spearman rho {top['rho']:+.2f})")
    if inside:
        text += (f": over the {len(inside)} draws with it {side} {limit:.4g} its worst is "
                 f"{max(inside):.2f} %, inside the goal")
    return text + "."


def blocks(chichi) -> dict:
    """The blocks' makers, by README block name."""
    return {"interaction": interaction_block, "in_stroke": lambda: in_stroke_block(chichi),
            "force_bases": force_bases_block, "identify_bases": identify_bases_block,
            "hydraulic_bench": hydraulic_bench_block,
            "perturbed": lambda: perturbed_block(chichi)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--shared", type=Path, default=ROOT.parent / "shared")
    ap.add_argument("--only")
    a = ap.parse_args()
    chichi = a.shared / "ground_motions" / "RSN1505_CHICHI_TCU068-E.AT2"
    makers = blocks(chichi if chichi.exists() else None)
    for name in (a.only.split(",") if a.only else makers):
        print(f"## {name}\n{makers[name]()}\n", flush=True)


if __name__ == "__main__":
    main()
