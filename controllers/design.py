"""Closed-loop analysis of a force loop, continuous and as it runs at the control rate.

The loop is reference force to measured force, ``T = P C / (1 + P C)`` with ``P`` the plant
(valve command to force) and ``C`` the controller (force error to valve command), both given
by the caller. It is analysed twice:

* continuous, as given;
* discrete, as it runs: the controller discretised by Tustin (or ZOH) at the control rate,
  the plant by ZOH (a DAQ holds the valve command over each sample), closed around the
  sampled load cell.

The ZOH plant is, in the band of interest, the continuous plant times a half-sample delay
``exp(-s / (2 f_s))`` (0.125 ms at 4 kHz: 0.45 deg at 10 Hz, 1.35 deg at 30 Hz in the open
loop). In the closed loop that phase error is multiplied by the sensitivity ``1/(1 + PC)``
(``dT/T = S dL/L``), so the two loops differ by at most a degree or two below 30 Hz and
agree to a small fraction of that once the continuous loop carries the half-sample delay.
``tests/test_design.py`` checks both statements on the paper's loop.
"""

from __future__ import annotations

from pathlib import Path

import control as ct
import numpy as np

from .analysis import REPORT_FREQUENCIES_HZ, bandwidth_hz, loop_report
from .models import closed_loop_tf
from .realization import discretize

TABLE_FREQUENCIES_HZ = (1.0, 2.5, 5.0, 10.0, 20.0)
"""Frequencies [Hz] of the columns of :func:`format_table`."""


class DiscreteResponse:
    """A discrete LTI system evaluated like a continuous one: ``sys(s) = H(exp(s / f_s))``.

    Lets :func:`~controllers.analysis.bandwidth_hz` and the Bode plot treat both loops alike
    (valid below the Nyquist frequency, ``f_s / 2``).
    """

    def __init__(self, sysd, rate_hz: float):
        self.sysd, self.rate_hz = sysd, float(rate_hz)

    def __call__(self, s):
        return self.sysd(np.exp(np.asarray(s) / self.rate_hz))


def loops(plant, controller, rate_hz: float, discretization: str = "tustin"):
    """The continuous loop ``T(s)`` and the discrete loop as a :class:`DiscreteResponse`.

    Parameters
    ----------
    plant, controller : python-control LTI
        Continuous plant (valve command to force) and controller (error to command).
    rate_hz : float
        Control rate [Hz] of the discrete loop.
    discretization : {"tustin", "zoh"}
        Discretisation of the controller (the plant is always ZOH).

    Returns
    -------
    T : control.TransferFunction
        Continuous reference-to-measured-force loop.
    Td : DiscreteResponse
        Discrete loop: controller by ``discretization``, plant by ZOH, at ``rate_hz``.
    L : control.TransferFunction
        Continuous open loop ``P C``.
    """
    P, C = plant, controller
    Pd, Cd = discretize(P, rate_hz, "zoh"), discretize(C, rate_hz, discretization)
    return closed_loop_tf(P, C), DiscreteResponse(ct.feedback(Pd * Cd, 1), rate_hz), P * C


def equivalent_delay_s(sys, f_hz: float | None = None) -> float:
    """Equivalent time delay [s] of a loop.

    With ``f_hz=None`` the low-frequency phase slope ``-d(phase)/d(omega)`` at 0.01 Hz (the
    group delay at DC); otherwise the phase delay ``-phase / omega`` at ``f_hz``.
    """
    if f_hz is None:
        w = 2 * np.pi * np.array([0.009, 0.011])
        ph = np.unwrap(np.angle(sys(1j * w)))
        return float(-(ph[1] - ph[0]) / (w[1] - w[0]))
    return float(-np.angle(sys(2j * np.pi * f_hz)) / (2 * np.pi * f_hz))


def _at(sys, freqs) -> dict:
    out = {}
    for f in freqs:
        h = complex(sys(2j * np.pi * f))
        out[f] = {"gain_db": float(20 * np.log10(abs(h))),
                  "phase_deg": float(np.degrees(np.angle(h))),
                  "delay_ms": float(-np.angle(h) / (2 * np.pi * f) * 1e3)}
    return out


def design_report(plant, controller, rate_hz: float, discretization: str = "tustin",
                  name: str = "loop") -> dict:
    """:func:`~controllers.analysis.loop_report` plus delays and the discrete loop's numbers.

    Returns
    -------
    dict
        ``loop_report`` keys (``name``, ``bandwidth_3db_hz`` [Hz], ``at`` {f: gain_db,
        phase_deg, delay_ms}, margins) and ``delay_dc_ms`` (low-frequency phase slope),
        ``delay_2p5hz_ms``, ``at`` extended by 20 Hz, and ``discrete`` with the same numbers
        for the loop at ``rate_hz``.
    """
    out = loop_report(plant, controller, name)
    T, Td, _ = loops(plant, controller, rate_hz, discretization)
    freqs = REPORT_FREQUENCIES_HZ + (20.0,)
    out["at"] = _at(T, freqs)
    out["delay_dc_ms"] = equivalent_delay_s(T) * 1e3
    out["delay_2p5hz_ms"] = equivalent_delay_s(T, 2.5) * 1e3
    out["discrete"] = {"rate_hz": rate_hz, "controller": discretization,
                       "bandwidth_3db_hz": bandwidth_hz(Td, f_max=0.49 * rate_hz),
                       "at": _at(Td, freqs),
                       "delay_dc_ms": equivalent_delay_s(Td) * 1e3,
                       "delay_2p5hz_ms": equivalent_delay_s(Td, 2.5) * 1e3}
    return out


def bode_figure(path, cases, rate_hz: float, discretization: str = "tustin",
                marks_hz=(), notes=None, title: str = "force loop, reference to measured force",
                save=None) -> Path:
    """Bode plot PNG of reference-to-measured force, continuous and discrete loops.

    Parameters
    ----------
    path : path-like
        PNG file to write (its folder is created).
    cases : sequence of (name, plant, controller)
        The loops to draw, each continuous (solid) and at ``rate_hz`` (dashed), with its
        -3 dB point marked.
    marks_hz : sequence of float
        Frequencies [Hz] marked by a dotted vertical line.
    notes : dict {float: str} or None
        Text written along the line at a frequency [Hz].
    save : callable(fig, path) -> path, or None
        How to write the figure (``sstt design`` passes its PNG-and-SVG writer); None: a PNG
        at 120 dpi.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = np.logspace(-2, np.log10(0.45 * rate_hz), 900)
    fig, (ax_g, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    for k, (name, plant, controller) in enumerate(cases):
        T, Td, _ = loops(plant, controller, rate_hz, discretization)
        colour = f"C{k}"
        for sys, style, what in ((T, "-", "continuous"),
                                 (Td, "--", f"{rate_hz / 1e3:g} kHz discrete")):
            h = sys(2j * np.pi * f)
            ax_g.semilogx(f, 20 * np.log10(np.abs(h)), style, color=colour,
                          label=f"{name}, {what}")
            ax_p.semilogx(f, np.degrees(np.unwrap(np.angle(h))), style, color=colour)
        fb = bandwidth_hz(T)
        if np.isfinite(fb):
            dc = 20 * np.log10(abs(T(1e-6j)))
            ax_g.plot([fb], [dc - 3], "o", color=colour)
            ax_g.annotate(f"-3 dB: {fb:.2f} Hz", (fb, dc - 3), textcoords="offset points",
                          xytext=(5, -12), color=colour, fontsize=8)
    for ax in (ax_g, ax_p):
        for fm in marks_hz:
            ax.axvline(fm, color="0.5", lw=0.8, ls=":")
        ax.grid(True, which="both", alpha=0.3)
    for fm, text in (notes or {}).items():
        ax_g.text(fm, ax_g.get_ylim()[0], text, rotation=90, va="bottom", fontsize=7,
                  color="0.4")
    ax_g.set_ylabel("gain [dB]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("frequency [Hz]")
    ax_g.set_title(title)
    ax_g.legend(fontsize=7)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if save is not None:
        return save(fig, path)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def format_table(reports: list[dict], first_rows=()) -> str:
    """Design reports (:func:`design_report`) as a plain-text table, one line per loop and
    discretisation, after ``first_rows`` (rows of cells, e.g. a claim to compare with)."""
    freqs = TABLE_FREQUENCIES_HZ
    head = ["loop", "stable", "-3 dB [Hz]"] + [f"{f:g} Hz dB/deg" for f in freqs] + [
        "delay DC/2.5 Hz [ms]", "GM [dB] / PM [deg]"]
    rows = [list(r) for r in first_rows]
    for r in reports:
        for label, d in ((f"{r['name']}, continuous", r),
                         (f"{r['name']}, {r['discrete']['rate_hz'] / 1e3:g} kHz "
                          f"{r['discrete']['controller']}", r["discrete"])):
            rows.append([label, "yes" if r["stable"] else "NO", f"{d['bandwidth_3db_hz']:.2f}"]
                        + [f"{d['at'][f]['gain_db']:.2f}/{d['at'][f]['phase_deg']:.1f}"
                           for f in freqs]
                        + [f"{d['delay_dc_ms']:.1f}/{d['delay_2p5hz_ms']:.1f}",
                           f"{r['gain_margin_db']:.1f} / {r['phase_margin_deg']:.1f}"])
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
    line = lambda cells: "  ".join(str(c).ljust(w) for c, w in zip(cells, widths))  # noqa
    return "\n".join([line(head), line(["-" * w for w in widths])] + [line(r) for r in rows])
