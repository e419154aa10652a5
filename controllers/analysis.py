"""Frequency-domain facts of the controlled-mass force loop (reference to measured force)."""

from __future__ import annotations

import control as ct
import numpy as np
import scipy.optimize

from .models import closed_loop_tf

REPORT_FREQUENCIES_HZ = (1.0, 2.5, 5.0, 10.0)


def bandwidth_hz(sys, level_db: float = -3.0, f_max: float = 2000.0) -> float:
    """First frequency [Hz] where the gain falls ``level_db`` below its DC gain."""
    dc = abs(sys(0j)) if np.isfinite(abs(sys(0j))) else abs(sys(1e-6j))
    target = dc * 10 ** (level_db / 20)
    f = np.logspace(-2, np.log10(f_max), 4000)
    g = np.abs(sys(2j * np.pi * f))
    below = np.nonzero(g < target)[0]
    if len(below) == 0:
        return float("inf")
    k = below[0]
    if k == 0:
        return float(f[0])
    return float(scipy.optimize.brentq(
        lambda x: abs(sys(2j * np.pi * x)) - target, f[k - 1], f[k]))


def loop_report(plant, controller, name: str = "loop") -> dict:
    """Bandwidth, gain/phase at the report frequencies, equivalent delay and margins of the
    loop ``plant`` (valve command to force) closed by ``controller`` (error to command).

    Returns
    -------
    dict
        ``name``, ``stable``, ``bandwidth_3db_hz`` [Hz], ``at`` {f [Hz]: gain_db, phase_deg,
        delay_ms}, ``gain_margin_db``, ``phase_margin_deg``, ``gain_crossover_hz``.
    """
    P, C = plant, controller
    T = closed_loop_tf(P, C)
    poles = ct.poles(T)
    out = {"name": name,
           "stable": bool(np.all(np.real(poles) < 0)),
           "bandwidth_3db_hz": bandwidth_hz(T), "at": {}}
    for f in REPORT_FREQUENCIES_HZ:
        h = T(2j * np.pi * f)
        phase = float(np.degrees(np.angle(h)))
        out["at"][f] = {"gain_db": float(20 * np.log10(abs(h))), "phase_deg": phase,
                        "delay_ms": float(-phase / 360 / f * 1e3)}
    gm, pm, wcg, wcp = ct.margin(P * C)
    out["gain_margin_db"] = float(20 * np.log10(gm)) if np.isfinite(gm) else float("inf")
    out["phase_margin_deg"] = float(pm)
    out["gain_crossover_hz"] = float(wcp / (2 * np.pi))
    return out
