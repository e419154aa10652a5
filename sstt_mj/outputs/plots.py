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


def all_figures(result, folder: Path) -> list[Path]:
    """The four figures of a run folder."""
    folder = Path(folder)
    return [interface_force(result, folder / "interface_force.png"),
            top_floor(result, folder / "top_floor.png"),
            stroke(result, folder / "stroke.png"),
            ground_motion(result, folder / "ground_motion.png")]


__all__ = ["all_figures", "interface_force", "top_floor", "stroke", "ground_motion"]
