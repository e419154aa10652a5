"""``report.md``: a run folder a person can read without the program."""

from __future__ import annotations

from pathlib import Path

from sstt_mj.outputs import files, status
from sstt_mj.outputs.summary import summary_table

COMPATIBILITY_WARN_PERCENT = 5.0
"""A compatibility error above this (Eqn 4.1-style, %) is flagged in the report."""

FIGURES = (("top_floor.png", "Top floor: entire vs substructured (like the paper's Fig. 6)"),
           ("interface_force.png", "Interface force: desired base shear vs achieved"),
           ("stroke.png", "Controlled-mass stroke against the actuator's limits"),
           ("ground_motion.png", "Ground motion and what it demands of the table"),
           ("hysteresis.png", ("Force-drift loops of the yielding stories (spring force "
                               "recomputed with each story's Bouc-Wen law)")))


def warnings(cfg, summary: dict) -> list[str]:
    """Everything a test engineer must not miss, in words."""
    out = []
    limits = summary.get("limits_exceeded") or []
    if summary.get("status") == status.LIMITS_EXCEEDED:
        out.append("**Status: limits exceeded.** The run completed, but the test as "
                   "configured does not fit the rig: "
                   + "; ".join(f"{e['name']} ({e['detail']})" for e in limits) + ".")
    if summary.get("status") == status.UNSTABLE:
        out.append(f"**The run went unstable and was stopped at t = "
                   f"{summary['unstable_at_s']:.3f} s** ({summary['reason']}); everything "
                   "here covers the run up to then.")
    st = summary["stroke"]
    if not st["within_limit"]:
        out.append(f"Stroke demand {st['peak_mm']:.1f} mm exceeds the actuator's "
                   f"+-{st['limit_mm']:.0f} mm (beyond it for {st['time_beyond_limit_s']:.2f} s"
                   f"; first peak at {st['time_of_peak_s']:.2f} s).")
    rig = summary.get("rig", {})
    hits = rig.get("end_stop_hits", 0)
    if hits:
        out.append(f"The mass hit the end stops {hits} times (first at "
                   f"{rig.get('first_hit_time_s') or float('nan'):.3f} s, peak stop force "
                   f"{rig.get('peak_stop_force_n', float('nan')):.0f} N).")
    for name, n in (rig.get("mujoco_warnings") or {}).items():
        if n:
            out.append(f"MuJoCo warning {name}: {n} times.")
    ctrl = summary.get("controller", {})
    act = summary.get("actuator", {})
    if act.get("model") != "HydraulicActuator" and act.get("clamped_samples"):
        out.append(f"The actuator force reached its capacity of {cfg.actuator.force_capacity_n:.0f} N "
                   f"on {act['clamped_samples']} samples.")
    if ctrl.get("saturated_samples"):
        own = cfg.controller.file or cfg.controller.class_name   # it carries its own limit
        limit = 0.0 if own else cfg.interface.command_limit_v
        out.append(f"The valve command saturated on {ctrl['saturated_samples']} samples"
                   + (f" (at +-{limit:g} V, interface.command_limit_v)." if limit else "."))
    for key, what in (("spool_saturated_samples", "the servo-valve spool sat at its travel"),
                      ("out_of_stroke_samples", "the piston was outside the cylinder")):
        if act.get(key):
            out.append(f"The hydraulic actuator: {what} on {act[key]} samples.")
    if act.get("model") == "HydraulicActuator" and act.get("clamped_samples"):
        out.append(f"The hydraulic actuator: a chamber pressure was clipped to its physical "
                   f"range on {act['clamped_samples']} samples.")
    for name, value in summary["compatibility_percent"].items():
        if value is not None and value > COMPATIBILITY_WARN_PERCENT:
            out.append(f"Compatibility error '{name.replace('_', ' ')}' is {value:.2f} % "
                       f"(above {COMPATIBILITY_WARN_PERCENT:g} %).")
    window = summary["motion"].get("window") or {}
    if window.get("warning"):
        out.append(f"The motion's window: {window['warning']}.")
    demand = summary["motion"]["table_demand"]["peak_displacement_m"]
    if demand > 0.25:
        out.append(f"The motion asks the table for {demand * 1e3:.0f} mm of displacement; "
                   "most shake tables need the record high-passed (motion.highpass_hz).")
    return out


def describe_config(cfg) -> str:
    s, m, itf, c = cfg.structure, cfg.motion, cfg.interface, cfg.cms
    motion = m.file or "the embedded synthetic default motion"
    scale = f"scaled to PGA {m.target_pga_g:g} g" if m.target_pga_g else "at its own scale"
    proc = []
    if m.baseline_order >= 0:
        proc.append(f"baseline-corrected (order {m.baseline_order})")
    if m.highpass_hz:
        proc.append(f"high-passed at {m.highpass_hz:g} Hz")
    interface = ("an ideal interface (the force equals its reference)" if itf.model == "ideal"
                 else "the paper's controlled mass system (Eqns 3.1/3.2, controller reading "
                      f"'{itf.controller_reading}', {itf.discretization})")
    lag = ("solved together each step (no lag)" if itf.delay_steps == 0
           else "fed to the experimental substructure one step after it is computed")
    from sstt_mj.assemble import building_from

    return (
        f"A {building_from(cfg).describe()} "
        f"split at floor {s.split_floor}: floors 1-{s.split_floor} on the "
        f"{'MuJoCo rig' if cfg.rig.kind == 'mujoco' else 'numerical twin'} "
        f"({cfg.rig.table} table), floors {s.split_floor + 1}-{s.floors} integrated by Newmark "
        f"(gamma {cfg.integration.gamma:g}, beta {cfg.integration.beta:.4g}, dt "
        f"{cfg.integration.dt_s * 1e3:g} ms). The base shear is {lag}, through {interface}; "
        f"controlled mass {c.mass_kg:g} kg, stroke +-{c.stroke_limit_m * 1e3:g} mm, force "
        f"capacity {cfg.actuator.force_capacity_n / 1e3:g} kN, controller at "
        f"{cfg.integration.substeps / cfg.integration.dt_s:g} Hz; compensation "
        f"'{cfg.compensator.kind}'"
        + (f", command delay {cfg.actuator.added_delay_s * 1e3:g} ms"
           if cfg.actuator.added_delay_s else "")
        + f". Motion: {motion}, {scale}" + (", " + ", ".join(proc) if proc else "") + ".")


def write_report(cfg, summary: dict, folder) -> Path:
    """Write ``report.md`` into ``folder``; it links the figures that are there."""
    folder = Path(folder)
    from sstt_mj.assemble import window_words

    lines = ["# sstt_mj run report", "", describe_config(cfg), "",
             window_words(summary["motion"]), ""]
    warn = warnings(cfg, summary)
    lines += ["## Warnings", ""] + ([f"- {w}" for w in warn] if warn else ["None."]) + [""]
    lines += ["## Summary", "", "```", summary_table(summary), "```", ""]
    floors = summary["rms_error_percent"]["floors_top_first"]
    lines += ["## Eqn 4.1 RMS error at every floor (top first)", "",
              "| floor | displacement [%] | velocity [%] | acceleration [%] |",
              "|---|---|---|---|"]
    lines += [f"| {f['floor']} | {f['displacement']:.3f} | {f['velocity']:.3f} | "
              f"{f['acceleration']:.3f} |" for f in floors]
    from sstt_mj.plan import report_section   # the plan's section: demands against limits

    lines += [""] + report_section(cfg, summary, folder)
    lines += ["## Figures", ""]
    for name, caption in FIGURES:
        if (folder / name).exists():
            lines += [f"### {caption}", "", f"![{caption}]({name})", ""]
    if (folder / files.RECORDING).exists():
        lines += ["Replay in 3D: `sstt replay " + str(folder) + "`.", ""]
    lines += ["Files: `config.toml` (re-run with `sstt run --config`), `histories.npz` "
              "(every time history, SI units), `summary.json`.", ""]
    return files.write_text(folder / files.REPORT, "\n".join(lines))
