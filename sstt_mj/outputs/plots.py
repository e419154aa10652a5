"""PNG figures of a run (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

from sstt_mj.outputs.files import atomic_path
from sstt_mj.units import G

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return Path(path)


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
    ax.legend(loc="upper right")
    ax2.plot(H.t, H.achieved_force - H.base_shear, lw=0.7, color="C3")
    ax2.set_ylabel("error [N]")
    ax2.set_xlabel("time [s]")
    return _save(fig, path)


def top_floor(result, path: Path) -> Path:
    """Top-floor response of the entire and the substructured structure, like Fig. 6."""
    H, E, s = result.histories, result.entire, result.summary["rms_error_percent"]["top"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    rows = (("acceleration", E.a_abs, H.a_abs, "abs. acceleration [m/s$^2$]", 1.0),
            ("velocity", E.v, H.v, "velocity [m/s]", 1.0),
            ("displacement", E.u, H.u, "displacement [mm]", 1e3))
    for ax, (q, e, sub, label, k) in zip(axes, rows):
        ax.plot(E.t, k * e[:, -1], lw=0.9, label="entire")
        ax.plot(H.t, k * sub[:, -1], lw=0.9, ls="--", label="substructured")
        ax.set_ylabel(label)
        ax.set_title(f"top floor {q}: RMS error {s[q]:.2f} % (Eqn 4.1)", fontsize=10)
    axes[0].legend(loc="upper right")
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
    ax.legend(loc="upper right")
    return _save(fig, path)


def ground_motion(result, path: Path) -> Path:
    """The input record: acceleration, and the velocity and displacement a table needs."""
    m = result.motion
    fig, axes = plt.subplots(3, 1, figsize=(9, 6), sharex=True)
    for ax, y, label in zip(axes, (m.accel / G, m.velocity(), m.displacement()),
                            ("accel. [g]", "velocity [m/s]", "displacement [m]")):
        ax.plot(m.time, y, lw=0.8)
        ax.set_ylabel(label)
    axes[0].set_title(f"{m.name} (scale factor {result.scale_factor:.3f}, "
                      f"PGA {m.pga_g:.3f} g)")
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
        ax.legend(loc="upper left", fontsize=9)
    return _save(fig, path)


def all_figures(result, folder: Path) -> list[Path]:
    """The figures of a run folder: four, and ``hysteresis.png`` when a story yields."""
    folder = Path(folder)
    out = [interface_force(result, folder / "interface_force.png"),
           top_floor(result, folder / "top_floor.png"),
           stroke(result, folder / "stroke.png"),
           ground_motion(result, folder / "ground_motion.png")]
    loop = hysteresis(result, folder / "hysteresis.png")
    return out + ([loop] if loop is not None else [])


__all__ = ["all_figures", "ground_motion", "hysteresis", "interface_force", "stroke",
           "top_floor"]
