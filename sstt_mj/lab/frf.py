"""Closed-loop frequency response of the force loop, measured on the MuJoCo rig.

Band-limited Gaussian noise is the force reference of the loop ``reference -> controller
(Eqn 3.2, the coupling loop's own object) -> actuator (Eqn 3.1) -> load cell`` at 4 kHz,
with the shake table held at rest (ideal table, zero acceleration) and the floors as
configured. The FRF is the H1 estimate ``P_ry / P_rr`` (``scipy.signal.csd`` /
``welch``, Hann window, 50 % overlap) with its coherence, compared with the analytical
closed loop of :func:`controllers.design.loops`: continuous ``T(s)`` and the 4 kHz loop.

Sample alignment: the reference ``r[k]`` and the load cell ``y[k]`` are taken at the same
instant ``t_k``; the controller's command from them is held over the next sample and the
force at its end is ``y[k+1]``: exactly the discrete loop ``Td(z)``. The continuous ``T``
differs from ``Td`` by the ZOH's half-sample delay seen through the sensitivity
(``docs/controllers.md``: about 0.7 deg at 10 Hz, 1.7 deg at 30 Hz).

The mass drifts under a random force (its velocity is the integral of the force), so the
band starts at ``band_hz[0]`` (4th-order Butterworth band-pass) and the default rig runs
without end stops; the stroke it would need is reported.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.signal

from controllers.design import loops
from controllers.identification import empirical_frf
from sstt_mj.assemble import build_loop, building_from, controller_model, plant_model
from sstt_mj.config import RunConfig
from sstt_mj.coupling.force_loop import ForceLoop
from sstt_mj.outputs import figures

REPORT_FREQUENCIES_HZ = (0.5, 1.0, 2.5, 5.0, 10.0, 20.0, 30.0)


def measure(cfg: RunConfig | None = None, duration_s: float = 60.0, rms_n: float = 200.0,
            band_hz=(0.2, 60.0), seed: int = 0, segment_s: float = 8.0) -> dict:
    """Drive the force loop on the MuJoCo rig with noise; estimate its FRF.

    Parameters
    ----------
    cfg : RunConfig or None
        The rig (``rig.kind`` becomes "mujoco", ``rig.table`` "ideal", ``interface.model``
        "cms"). None: the paper case without end stops.
    duration_s : float
        Length of the test [s].
    rms_n : float
        RMS of the force reference [N].
    band_hz : (float, float)
        Pass band of the reference noise [Hz].
    seed : int
        Noise seed.
    segment_s : float
        Welch segment [s] (resolution ``1 / segment_s``; 8 s puts 4 bins below 0.5 Hz).

    Returns
    -------
    dict
        ``f`` [Hz], ``H`` (H1, complex), ``coherence``, ``T`` and ``Td`` (analytical, at
        ``f``), ``errors`` {f: gain_db, phase_deg against Td and T}, ``peak_stroke_m``,
        ``mujoco_warnings``, ``t``, ``reference``, ``force``.
    """
    cfg = cfg or RunConfig().replace(rig={"end_stops": False})
    cfg = cfg.replace(rig={"kind": "mujoco", "table": "ideal"}, interface={"model": "cms"})
    loop = build_loop(cfg, building_from(cfg))
    rig, ctrl = loop.rig, loop.controller
    rate = rig.physics_rate_hz
    n = int(round(duration_s * rate))
    rng = np.random.default_rng(seed)
    sos = scipy.signal.butter(4, band_hz, btype="bandpass", fs=rate, output="sos")
    r = scipy.signal.sosfilt(sos, rng.standard_normal(n))
    r *= rms_n / np.sqrt(np.mean(r**2))
    y, stroke = np.zeros(n), np.zeros(n)
    force_loop = ForceLoop(rig, ctrl)   # the coupling loop's force loop, table at rest
    force_loop.reset(0.0)
    y[0] = rig.load_cell()
    record, step, table_at_rest = (np.zeros(n), np.zeros(n), y), force_loop.step, (0.0,)
    for k in range(n - 1):
        step(r[k], table_at_rest, record, k)   # the reference moves every sample
        stroke[k + 1] = rig.sample().stroke
    nper = int(segment_s * rate)
    f, H, coh = empirical_frf(r, y, rate, nperseg=nper)
    T, Td, _ = loops(plant_model(cfg), controller_model(cfg), rate,
                     cfg.interface.discretization)
    s = 2j * np.pi * f
    out = {"f": f, "H": H, "coherence": coh, "T": T(s), "Td": Td(s), "rate_hz": rate,
           "duration_s": duration_s, "rms_n": rms_n, "band_hz": tuple(band_hz),
           "segment_s": segment_s, "peak_stroke_m": float(np.max(np.abs(stroke))),
           "mujoco_warnings": rig.warnings(), "t": np.arange(n) / rate, "reference": r,
           "force": y}
    out["errors"] = errors_at(out, REPORT_FREQUENCIES_HZ)
    return out


def errors_at(result: dict, freqs) -> dict:
    """Measured against analytical at ``freqs`` [Hz] (nearest FRF bin): ``gain_db`` and
    ``phase_deg`` of ``H / Td`` and of ``H / T``, and the coherence there."""
    f, H = result["f"], result["H"]
    out = {}
    for fr in freqs:
        k = int(np.argmin(np.abs(f - fr)))
        row = {"f_bin_hz": float(f[k]), "coherence": float(result["coherence"][k])}
        for name in ("Td", "T"):
            q = H[k] / result[name][k]
            row[f"gain_db_vs_{name}"] = float(20 * np.log10(abs(q)))
            row[f"phase_deg_vs_{name}"] = float(np.degrees(np.angle(q)))
        out[fr] = row
    return out


def format_errors(result: dict) -> str:
    lines = [f"rig FRF: {result['duration_s']:g} s of {result['rms_n']:g} N RMS noise "
             f"({result['band_hz'][0]:g}-{result['band_hz'][1]:g} Hz), Welch "
             f"{result['segment_s']:g} s segments; peak stroke "
             f"{1e3 * result['peak_stroke_m']:.1f} mm",
             "  f [Hz]  coherence   vs 4 kHz loop dB / deg    vs continuous dB / deg"]
    for fr, e in result["errors"].items():
        lines.append(f"  {fr:6g}  {e['coherence']:9.6f}   {e['gain_db_vs_Td']:+8.4f} / "
                     f"{e['phase_deg_vs_Td']:+7.3f}       {e['gain_db_vs_T']:+8.4f} / "
                     f"{e['phase_deg_vs_T']:+7.3f}")
    if result["mujoco_warnings"]:
        lines.append(f"  MuJoCo warnings: {result['mujoco_warnings']}")
    return "\n".join(lines)


def figure(result: dict, path) -> Path:
    """Bode plot: measured H1 against the continuous and 4 kHz analytical loops."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = result["f"]
    sel = (f >= 0.3) & (f <= 60.0)
    fig, (ag, ap, ac) = plt.subplots(3, 1, sharex=True, figsize=(7, 7),
                                     gridspec_kw={"height_ratios": [3, 3, 1]})
    for key, label, style in (("H", "measured on the MuJoCo rig (H1)", "."),
                              ("T", "analytical, continuous", "-"),
                              ("Td", "analytical, 4 kHz", "--")):
        h = result[key][sel]
        kw = {"ms": 3} if style == "." else {"lw": 1}
        ag.semilogx(f[sel], 20 * np.log10(np.abs(h)), style, label=label, **kw)
        ap.semilogx(f[sel], np.degrees(np.unwrap(np.angle(h))), style, **kw)
    ac.semilogx(f[sel], result["coherence"][sel], ".", ms=3, color="C0")
    ag.set_ylabel("gain [dB]")
    ap.set_ylabel("phase [deg]")
    ac.set_ylabel("coherence [-]")
    ac.set_xlabel("frequency [Hz]")
    ag.set_title("force loop, reference to load cell: MuJoCo rig vs analytical")
    figures.legend_outside(ag)
    for ax in (ag, ap, ac):
        ax.grid(True, which="both", alpha=0.3)
    return figures.save(fig, path)
