"""Figures of a run (matplotlib, Agg backend: no display needed), each as PNG with an SVG
copy beside it (:func:`sstt_mj.outputs.figures.save`). Lengths are in mm, velocities in
mm/s and accelerations in g throughout (one length unit), legends sit beside the axes, and
``strong_motion.png`` zooms on the 5-95 % Arias-intensity window of the ground motion."""

from __future__ import annotations

from pathlib import Path

import matplotlib

from sstt_mj.outputs import figures
from sstt_mj.units import G

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def _save(fig, path: Path) -> Path:
    return figures.save(fig, path)


def interface_force(result, path: Path) -> Path:
    """Reference (computational base shear) and achieved interface force, like Fig. 5a."""
    H = result.histories
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1]})
    ax.plot(H.t, H.base_shear, lw=0.9, label="desired: computational base shear $R_{i+1}$")
    ax.plot(H.t, H.achieved_force, lw=0.9, ls="--", label="achieved $f_m$ (load cell)")
    ax.set_ylabel("interface force [N]")
    j = result.summary["interface_force"]
    ax.set_title(f"Interface force: J1 = {j['J1_ms']:.1f} ms, J2 = {j['J2_percent']:.1f} %, "
                 f"J3 = {j['J3_percent']:.1f} %")
    figures.legend_outside(ax)
    ax2.plot(H.t, H.achieved_force - H.base_shear, lw=0.7, color="C3")
    ax2.set_ylabel("achieved - desired [N]")
    ax2.set_xlabel("time [s]")
    return _save(fig, path)


def top_floor(result, path: Path) -> Path:
    """Top-floor response of the entire and the substructured structure, like Fig. 6."""
    H, E, s = result.histories, result.entire, result.summary["rms_error_percent"]["top"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    rows = (("acceleration", E.a_abs, H.a_abs, "abs. acceleration [g]", 1.0 / G),
            ("velocity", E.v, H.v, "velocity [mm/s]", 1e3),
            ("displacement", E.u, H.u, "displacement [mm]", 1e3))
    for ax, (q, e, sub, label, k) in zip(axes, rows):
        ax.plot(E.t, k * e[:, -1], lw=0.9, label="entire")
        ax.plot(H.t, k * sub[:, -1], lw=0.9, ls="--", label="substructured")
        ax.set_ylabel(label)
        ax.set_title(f"top floor {q}: RMS error {s[q]:.2f} % (Eqn 4.1)", fontsize=10)
    figures.legend_outside(axes[0])
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def stroke(result, path: Path) -> Path:
    """Piston stroke (mass relative to floor i) against the actuator's limits, like Fig. 5b."""
    H, st = result.histories, result.summary["stroke"]
    lim = st["limit_mm"]
    fig, ax = plt.subplots(figsize=(9, 3.5))
    ax.plot(H.t, H.stroke * 1e3, lw=0.9, label="stroke demand")
    for sign in (1, -1):
        ax.axhline(sign * lim, color="C3", ls="--", lw=1,
                   label=f"+-{lim:.0f} mm stroke" if sign > 0 else None)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("stroke [mm]")
    verdict = "inside" if st["within_limit"] else "EXCEEDS"
    ax.set_title(f"Controlled-mass stroke: peak {st['peak_mm']:.1f} mm, {verdict} "
                 f"+-{lim:.0f} mm")
    figures.legend_outside(ax)
    return _save(fig, path)


def ground_motion(result, path: Path) -> Path:
    """The input record: acceleration, and the velocity and displacement a table needs."""
    m = result.motion
    fig, axes = plt.subplots(3, 1, figsize=(9, 6), sharex=True)
    t5, t95 = figures.arias_window(m.time, m.accel)
    for ax, y, label in zip(axes, (m.accel / G, 1e3 * m.velocity(), 1e3 * m.displacement()),
                            ("acceleration [g]", "velocity [mm/s]", "displacement [mm]")):
        ax.plot(m.time, y, lw=0.8)
        ax.axvspan(t5, t95, color="C2", alpha=0.08, lw=0)
        ax.set_ylabel(label)
    axes[0].set_title(f"{m.name} (scale factor {result.scale_factor:.3f}, "
                      f"PGA {m.pga_g:.3f} g); shaded: 5-95 % Arias intensity, "
                      f"{t5:.2f}-{t95:.2f} s", fontsize=10)
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def hysteresis(result, path: Path, loops=None) -> Path | None:
    """Force-drift loop of every yielding story (one panel each): the substructured test
    and the entire structure, spring force [kN] against drift [mm], with the peak
    ductility and the hysteretic energy of ``summary["yielding"]`` in the title. The loops
    are recomputed from the histories (:func:`sstt_mj.outputs.hysteresis.story_loops`).
    Returns None (and writes nothing) when no story yields."""
    from sstt_mj.outputs.hysteresis import story_loops

    H, E = result.histories, result.entire
    loops = story_loops(result.config, H.u, E.u) if loops is None else loops
    y = result.summary.get("yielding")
    if not loops or not y:
        return None
    fig, axes = plt.subplots(1, len(loops), figsize=(5.5 * len(loops), 4.5), squeeze=False)
    for ax, loop in zip(axes[0], loops):
        k = y["stories"].index(loop["story"])
        for label, key, style in (("entire structure", "entire", {"lw": 1.3, "color": "0.2"}),
                                  ("substructured test", "test",
                                   {"lw": 1.0, "ls": "--", "color": "C1"})):
            ax.plot(loop[key]["drift"] * 1e3, loop[key]["force"] / 1e3, label=label, **style)
        ax.set_xlabel(f"story {loop['story']} drift [mm]")
        ax.set_ylabel(f"story {loop['story']} restoring force [kN]")
        ax.set_title(f"story {loop['story']}: peak ductility {y['peak_ductility'][k]:.2f} "
                     f"(entire {y['entire_peak_ductility'][k]:.2f})\ndissipated energy "
                     f"{y['hysteretic_energy_j'][k]:.4g} J (entire "
                     f"{y['entire_hysteretic_energy_j'][k]:.4g} J)", fontsize=10)
        ax.axhline(0, color="0.7", lw=0.5)
        ax.axvline(0, color="0.7", lw=0.5)
    figures.legend_outside(axes[0][-1])
    return _save(fig, path)


def strong_motion(result, path: Path) -> Path:
    """The strong motion zoomed: the 5-95 % Arias-intensity window of the ground motion,
    with the ground and table acceleration, the top-floor displacement (entire and
    substructured), the desired and achieved interface force and the stroke."""
    H, E, m = result.histories, result.entire, result.motion
    t5, t95 = figures.arias_window(m.time, m.accel)
    pad = 0.02 * (t95 - t5)
    show = (H.t >= t5 - pad) & (H.t <= t95 + pad)
    showe = (E.t >= t5 - pad) & (E.t <= t95 + pad)
    fig, axes = plt.subplots(4, 1, figsize=(9, 8.5), sharex=True)
    a, d, f, s = axes
    a.plot(H.t[show], H.ground_accel[show] / G, lw=0.9, color="0.2", label="ground")
    a.plot(H.t[show], H.table_accel[show] / G, lw=0.8, ls="--", color="C1", label="table")
    a.set_ylabel("acceleration [g]")
    a.set_title(f"Strong motion: 5-95 % Arias intensity of {m.name}, {t5:.2f}-{t95:.2f} s",
                fontsize=10)
    d.plot(E.t[showe], 1e3 * E.u[showe, -1], lw=0.9, label="entire")
    d.plot(H.t[show], 1e3 * H.u[show, -1], lw=0.9, ls="--", label="substructured")
    d.set_ylabel("top-floor displ. [mm]")
    f.plot(H.t[show], H.base_shear[show], lw=0.9, label="desired $R_{i+1}$")
    f.plot(H.t[show], H.achieved_force[show], lw=0.9, ls="--", label="achieved $f_m$")
    f.set_ylabel("interface force [N]")
    lim = result.config.cms.stroke_limit_m * 1e3
    s.plot(H.t[show], 1e3 * H.stroke[show], lw=0.9, label="stroke")
    for sign in (1, -1):
        s.axhline(sign * lim, color="C3", ls="--", lw=1,
                  label=f"+-{lim:.0f} mm limit" if sign > 0 else None)
    s.set_ylabel("stroke [mm]")
    s.set_xlabel("time [s]")
    for ax in axes:
        figures.legend_outside(ax)
        ax.grid(alpha=0.3)
    return _save(fig, path)


def all_figures(result, folder: Path) -> list[Path]:
    """The figures of a run folder: five (each with its SVG), and ``hysteresis.png`` when a
    story yields."""
    folder = Path(folder)
    out = [interface_force(result, folder / "interface_force.png"),
           top_floor(result, folder / "top_floor.png"),
           stroke(result, folder / "stroke.png"),
           ground_motion(result, folder / "ground_motion.png"),
           strong_motion(result, folder / "strong_motion.png")]
    loop = hysteresis(result, folder / "hysteresis.png")
    return out + ([loop] if loop is not None else [])


__all__ = ["all_figures", "ground_motion", "hysteresis", "interface_force", "stroke",
           "strong_motion", "top_floor"]
