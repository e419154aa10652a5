"""Closed-loop analysis of the controlled-mass force loop (the paper's Fig. 4).

The loop is reference force to measured force, ``T = P C / (1 + P C)`` with ``P`` Eqn 3.1
and ``C`` Eqn 3.2. It is analysed twice:

* continuous, as printed;
* discrete, as it runs: the controller discretised by Tustin (or ZOH) at 4 kHz, the plant by
  ZOH (a DAQ holds the valve command over each sample), closed around the sampled load cell.

The ZOH plant is, in the band of interest, the continuous plant times a half-sample delay
``exp(-s / (2 f_s))`` (0.125 ms at 4 kHz: 0.45 deg at 10 Hz, 1.35 deg at 30 Hz in the open
loop). In the closed loop that phase error is multiplied by the sensitivity ``1/(1 + PC)``
(``dT/T = S dL/L``), so the two loops differ by at most a degree or two below 30 Hz and
agree to a small fraction of that once the continuous loop carries the half-sample delay.
``tests/test_design.py`` checks both statements.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import control as ct
import numpy as np

from .analysis import REPORT_FREQUENCIES_HZ, bandwidth_hz, loop_report
from .paper import CONTROL_RATE_HZ, closed_loop_tf, controller_tf, plant_tf
from .realization import discretize

PAPER_CLAIM = "effective bandwidth of 20 Hz and minimal phase lag up to 10 Hz (Fig. 4)"
MARK_FREQUENCIES_HZ = (10.0, 20.0)


class DiscreteResponse:
    """A discrete LTI system evaluated like a continuous one: ``sys(s) = H(exp(s / f_s))``.

    Lets :func:`~controllers.analysis.bandwidth_hz` and the Bode plot treat both loops alike
    (valid below the Nyquist frequency, ``f_s / 2``).
    """

    def __init__(self, sysd, rate_hz: float):
        self.sysd, self.rate_hz = sysd, float(rate_hz)

    def __call__(self, s):
        return self.sysd(np.exp(np.asarray(s) / self.rate_hz))


def loops(reading: str = "corrected", den=None, rate_hz: float = CONTROL_RATE_HZ,
          discretization: str = "tustin"):
    """The continuous loop ``T(s)`` and the discrete loop as a :class:`DiscreteResponse`.

    Returns
    -------
    T : control.TransferFunction
        Continuous reference-to-measured-force loop.
    Td : DiscreteResponse
        Discrete loop: controller by ``discretization``, plant by ZOH, at ``rate_hz``.
    L : control.TransferFunction
        Continuous open loop ``P C``.
    """
    P, C = plant_tf(), controller_tf(reading, den=den)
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


def design_report(reading: str = "corrected", den=None, rate_hz: float = CONTROL_RATE_HZ,
                  discretization: str = "tustin") -> dict:
    """:func:`~controllers.analysis.loop_report` plus delays and the discrete loop's numbers.

    Returns
    -------
    dict
        ``loop_report`` keys (``bandwidth_3db_hz`` [Hz], ``at`` {f: gain_db, phase_deg,
        delay_ms}, margins) and ``delay_dc_ms`` (low-frequency phase slope),
        ``delay_2p5hz_ms``, ``at`` extended by 20 Hz, and ``discrete`` with the same numbers
        for the 4 kHz loop.
    """
    out = loop_report(reading, den=den)
    T, Td, _ = loops(reading, den, rate_hz, discretization)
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


def bode_figure(path, readings=("corrected", "literal"), den=None,
                rate_hz: float = CONTROL_RATE_HZ, discretization: str = "tustin") -> Path:
    """Bode plot PNG of reference-to-measured force, continuous and discrete loops.

    Marks 10 Hz and 20 Hz (the paper's claims) and each loop's -3 dB point.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = np.logspace(-2, np.log10(0.45 * rate_hz), 900)
    fig, (ax_g, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    cases = [("user", den)] if den is not None else [(r, None) for r in readings]
    for k, (reading, d) in enumerate(cases):
        T, Td, _ = loops(reading if d is None else "corrected", d, rate_hz, discretization)
        colour = f"C{k}"
        for sys, style, what in ((T, "-", "continuous"),
                                 (Td, "--", f"{rate_hz / 1e3:g} kHz discrete")):
            h = sys(2j * np.pi * f)
            ax_g.semilogx(f, 20 * np.log10(np.abs(h)), style, color=colour,
                          label=f"{reading}, {what}")
            ax_p.semilogx(f, np.degrees(np.unwrap(np.angle(h))), style, color=colour)
        fb = bandwidth_hz(T)
        if np.isfinite(fb):
            dc = 20 * np.log10(abs(T(1e-6j)))
            ax_g.plot([fb], [dc - 3], "o", color=colour)
            ax_g.annotate(f"-3 dB: {fb:.2f} Hz", (fb, dc - 3), textcoords="offset points",
                          xytext=(5, -12), color=colour, fontsize=8)
    for ax in (ax_g, ax_p):
        for fm in MARK_FREQUENCIES_HZ:
            ax.axvline(fm, color="0.5", lw=0.8, ls=":")
        ax.grid(True, which="both", alpha=0.3)
    ax_g.text(20, ax_g.get_ylim()[0], " 20 Hz: paper's 'bandwidth'", rotation=90,
              va="bottom", fontsize=7, color="0.4")
    ax_g.set_ylabel("gain [dB]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("frequency [Hz]")
    ax_g.set_title("CMS force loop, reference to measured force (cf. paper Fig. 4)")
    ax_g.legend(fontsize=7)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def format_table(reports: list[dict]) -> str:
    """The design numbers as a plain-text table, the paper's claim first."""
    freqs = (1.0, 2.5, 5.0, 10.0, 20.0)
    head = ["loop", "stable", "-3 dB [Hz]"] + [f"{f:g} Hz dB/deg" for f in freqs] + [
        "delay DC/2.5 Hz [ms]", "GM [dB] / PM [deg]"]
    rows = [["paper's claim", "-", "20"] + ["'minimal lag'" if f <= 10 else "-3 dB?"
                                             for f in freqs] + ["-", "-"]]
    for r in reports:
        for label, d in ((f"{r['reading']}, continuous", r),
                         (f"{r['reading']}, {r['discrete']['rate_hz'] / 1e3:g} kHz "
                          f"{r['discrete']['controller']}", r["discrete"])):
            rows.append([label, "yes" if r["stable"] else "NO", f"{d['bandwidth_3db_hz']:.2f}"]
                        + [f"{d['at'][f]['gain_db']:.2f}/{d['at'][f]['phase_deg']:.1f}"
                           for f in freqs]
                        + [f"{d['delay_dc_ms']:.1f}/{d['delay_2p5hz_ms']:.1f}",
                           f"{r['gain_margin_db']:.1f} / {r['phase_margin_deg']:.1f}"])
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
    line = lambda cells: "  ".join(str(c).ljust(w) for c, w in zip(cells, widths))  # noqa
    return "\n".join([line(head), line(["-" * w for w in widths])] + [line(r) for r in rows])


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}")


def add_design_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``sstt design`` to an argparse ``subparsers`` object."""
    p = subparsers.add_parser("design", help="closed-loop analysis of the CMS force loop "
                                             "(paper Fig. 4) beside the paper's claim")
    p.add_argument("--reading", choices=["corrected", "literal", "both"], default="both",
                   help="reading of Eqn 3.2's garbled coefficient (default: both)")
    p.add_argument("--den", type=_floats, help="controller denominator, comma-separated, "
                                               "highest power first (overrides --reading)")
    p.add_argument("--discretization", choices=["tustin", "zoh"], default="tustin",
                   help="discretisation of the controller (plant is always ZOH)")
    p.add_argument("--out", type=Path, default=Path("design"), help="output folder")
    p.set_defaults(func=cmd_design)
    return p


def cmd_design(args) -> int:
    """Print the design table beside the paper's claim; write ``bode.png`` to ``--out``."""
    den = getattr(args, "den", None)
    reading = getattr(args, "reading", "both")
    disc = getattr(args, "discretization", "tustin")
    readings = ("corrected", "literal") if reading == "both" else (reading,)
    if den is not None:
        reports = [design_report("corrected", den=list(den), discretization=disc)]
    else:
        reports = [design_report(r, discretization=disc) for r in readings]
    print(f"paper's claim: {PAPER_CLAIM}")
    print(format_table(reports))
    png = bode_figure(Path(args.out) / "bode.png", readings,
                      den=list(den) if den is not None else None, discretization=disc)
    print(f"wrote {png}")
    return 0
