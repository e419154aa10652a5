"""Error measures of a substructured run.

* Eqn 4.1 of the paper, for every floor and for displacement, velocity and absolute
  acceleration: ``E_RMS = sqrt(mean((phi_E - phi_S)^2)) / max|phi_E|``, in percent.
* Interface-force tracking, after the RTHS benchmark (Silva et al. 2020), of the achieved
  force ``f`` against the desired one ``r``, the computational base shear at the same
  instant (so the method's one-step lag counts, and a compensator's lead shows):

  - ``J1``: time delay [ms] of the achieved force behind the reference, the lag that
    maximises their cross-correlation within +-200 ms (refined by a parabola through the
    peak; NaN when the maximum sits on the edge of that window, i.e. no real delay);
  - ``J2``: normalised RMS tracking error ``sqrt(sum (f - r)^2 / sum r^2)`` [%];
  - ``J3``: peak tracking error ``max|f - r| / max|r|`` [%].

* The three compatibility conditions of ``docs/method.md`` ("Compatibility conditions"),
  each as an Eqn 4.1-style error [%] (RMS of the difference over the peak of the target):

  1. experimental acceleration: table acceleration vs ground acceleration;
  2. computational acceleration: the acceleration that drove the computational floors
     (``Histories.computational_base_accel``, floor i's accelerometer as the loop fed it)
     vs the true absolute acceleration of floor i (``Histories.separation_accel``, without
     sensor noise): non-zero with a noisy, filtered or delayed measurement;
  3. interface force: the achieved force on floor i vs the computational base shear, both
     at the same instant (this includes the one-step lag of the method).

* Stroke demand: the controlled mass relative to floor i, against the actuator stroke.

Units. Every number of a run's summary carries its unit in its key (``peak_mm``,
``J1_ms``, ``base_shear_n``, ``command_v``: :data:`UNIT_SUFFIXES`) or in a parent's
(``rms_error_percent.top.displacement``), or is named in :data:`UNITS_BY_KEY`;
:func:`summary_units` lists the unit of each (the ``units`` table of ``summary.json``,
written with the schema version :data:`SUMMARY_SCHEMA` by
:func:`sstt_mj.outputs.files.write_summary`). The valve command is in the units Eqn 3.1
was identified in: the paper names none, sstt_mj calls them V.
"""

from __future__ import annotations

import numpy as np
import scipy.signal


def rms_error_percent(entire: np.ndarray, sub: np.ndarray) -> np.ndarray:
    """Eqn 4.1 column by column, in percent."""
    entire, sub = np.asarray(entire, float), np.asarray(sub, float)
    peak = np.max(np.abs(entire), axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return 100 * np.sqrt(np.mean((entire - sub) ** 2, axis=0)) / peak


def delay_ms(reference: np.ndarray, achieved: np.ndarray, dt: float,
             max_lag_s: float = 0.2) -> float:
    """J1: delay of ``achieved`` behind ``reference`` by cross-correlation [ms].

    The achieved signal without ``max_lag_s`` at either end is correlated with the
    reference shifted by every lag within +-``max_lag_s``, each lag over the same samples and
    normalised by the energy of the shifted reference (so that a record cut off mid-motion
    biases nothing), and the peak is refined by a parabola through its neighbours. NaN when
    the peak sits on the edge of the window (no real delay) or a signal is all zero.
    """
    r = np.asarray(reference, float)
    a = np.asarray(achieved, float)
    m = min(int(round(max_lag_s / dt)), (len(a) - 3) // 3)
    if m < 1 or not np.any(r) or not np.any(a):
        return float("nan")
    core = a[m: len(a) - m]
    # c[j] = sum_i r[i + j] core[i]: reference shifted by lag k = m - j
    c = scipy.signal.correlate(r, core, mode="valid", method="fft")
    energy = np.cumsum(np.concatenate([[0.0], r**2]))
    L = len(core)
    norm = np.sqrt(energy[L:L + len(c)] - energy[:len(c)])
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = np.where(norm > 0, c / norm, -np.inf)[::-1]    # index = lag + m
    k = int(np.argmax(xc))
    if k in (0, len(xc) - 1) or not np.isfinite(xc[k - 1]) or not np.isfinite(xc[k + 1]):
        return float("nan")
    y0, y1, y2 = xc[k - 1], xc[k], xc[k + 1]
    den = y0 - 2 * y1 + y2
    shift = 0.5 * (y0 - y2) / den if den != 0 else 0.0
    return float((k - m + shift) * dt * 1e3)


def tracking(reference: np.ndarray, achieved: np.ndarray, dt: float) -> dict[str, float]:
    """J1 [ms], J2 [%], J3 [%] of ``achieved`` against ``reference``."""
    r, f = np.asarray(reference, float), np.asarray(achieved, float)
    e = f - r
    return {"J1_ms": delay_ms(r, f, dt),
            "J2_percent": float(100 * np.sqrt(np.sum(e**2) / np.sum(r**2))),
            "J3_percent": float(100 * np.max(np.abs(e)) / np.max(np.abs(r)))}


def compatibility_percent(target: np.ndarray, achieved: np.ndarray) -> float:
    """RMS of ``achieved - target`` over the peak of ``target``, in percent."""
    target = np.asarray(target, float)
    peak = np.max(np.abs(target))
    if peak == 0:
        return 0.0 if not np.any(achieved) else float("inf")
    return float(100 * np.sqrt(np.mean((np.asarray(achieved) - target) ** 2)) / peak)


def summarize(entire, H, dt: float, stroke_limit_m: float) -> dict:
    """The summary of a run: ``entire`` an EntireResponse, ``H`` the loop's Histories."""
    quantities = {"displacement": (entire.u, H.u), "velocity": (entire.v, H.v),
                  "acceleration": (entire.a_abs, H.a_abs)}
    per_floor = {q: rms_error_percent(e, s) for q, (e, s) in quantities.items()}
    nfl = entire.u.shape[1]
    rms = {"top": {q: float(per_floor[q][-1]) for q in quantities},
           "floors_top_first": [
               {"floor": int(j + 1), **{q: float(per_floor[q][j]) for q in quantities}}
               for j in range(nfl - 1, -1, -1)]}
    peak_stroke = float(np.max(np.abs(H.stroke)))
    k_peak = int(np.argmax(np.abs(H.stroke)))
    beyond = np.abs(H.stroke) >= stroke_limit_m
    return {
        "rms_error_percent": rms,
        "interface_force": tracking(H.base_shear[1:], H.achieved_force[1:], dt),
        "controller_tracking": tracking(H.reference_force[1:], H.achieved_force[1:], dt),
        "compatibility_percent": {
            "experimental_acceleration": compatibility_percent(H.ground_accel, H.table_accel),
            "computational_acceleration": compatibility_percent(
                H.separation_accel, H.computational_base_accel),
            "interface_force": compatibility_percent(H.base_shear, H.achieved_force),
        },
        "stroke": {"peak_mm": peak_stroke * 1e3, "limit_mm": stroke_limit_m * 1e3,
                   "time_of_peak_s": float(H.t[k_peak]),
                   "within_limit": bool(peak_stroke < stroke_limit_m),
                   "time_beyond_limit_s": float(np.count_nonzero(beyond) * dt)},
        "peaks": {"base_shear_n": float(np.max(np.abs(H.base_shear))),
                  "achieved_force_n": float(np.max(np.abs(H.achieved_force))),
                  "command_v": float(np.max(np.abs(H.command_fast))),
                  "top_displacement_mm": float(np.max(np.abs(entire.u[:, -1])) * 1e3)},
    }


SUMMARY_SCHEMA = "sstt_mj.summary/2"
"""Version of ``summary.json``'s layout. ``/2``: every number has a unit (the ``units``
table), ``peaks.command`` became ``peaks.command_v``. A summary without it (``/1``, before
this layout) is refused by :func:`sstt_mj.outputs.run_folder.check_complete`."""

UNIT_SUFFIXES = (("_n_s_per_m", "N s/m"), ("_v_s_per_m", "V s/m"), ("_n_per_m", "N/m"),
                 ("_m_s2", "m/s^2"), ("_m_s", "m/s"), ("_percent", "%"), ("_ms", "ms"),
                 ("_mm", "mm"), ("_hz", "Hz"), ("_kg", "kg"), ("_pa", "Pa"), ("_j", "J"),
                 ("_samples", "physics samples"), ("_m", "m"), ("_s", "s"), ("_n", "N"),
                 ("_v", "V (valve command, the units of Eqn 3.1's input)"), ("_g", "g"))
"""Key endings and the unit they say (longest first: ``_m_s2`` before ``_m_s``, ``_ms``
before ``_s``)."""

UNITS_BY_KEY = {"floor": "floor number (1 = bottom)", "scale_factor": "1 (ratio)",
                "modal_damping_ratios": "1 (ratio of critical)", "peak_ductility": "1 (ratio)",
                "entire_peak_ductility": "1 (ratio)", "stories": "story number (1 = bottom)",
                "end_stop_hits": "count", "mujoco_warnings": "count",
                "number": "the unit named beside it ('unit')"}
"""Units of the summary's keys that carry none in their name (counts, ratios, labels)."""


def unit_of_key(key: str) -> str | None:
    """The unit a summary key says by its ending (:data:`UNIT_SUFFIXES`) or by
    :data:`UNITS_BY_KEY`; None when it says none."""
    if key in UNITS_BY_KEY:
        return UNITS_BY_KEY[key]
    for suffix, unit in UNIT_SUFFIXES:
        if key.endswith(suffix):
            return unit
    return None


def summary_units(summary: dict) -> dict[str, str | None]:
    """``{path: unit}`` for every number of ``summary`` (paths dotted, ``[]`` for the
    items of a list): the unit of the nearest key on the path that says one, None for a
    number whose path says none (tests/test_units.py makes sure there is none)."""
    out: dict[str, str | None] = {}

    def walk(value, path: str, unit):
        if isinstance(value, dict):
            for k, v in value.items():
                if k in ("units", "schema"):
                    continue
                walk(v, f"{path}.{k}" if path else k, unit_of_key(k) or unit)
        elif isinstance(value, (list, tuple)):
            for v in value:
                walk(v, path + "[]", unit)
        elif isinstance(value, (int, float, np.integer, np.floating)) \
                and not isinstance(value, (bool, np.bool_)):
            out.setdefault(path, unit)

    walk(summary, "", None)
    return out
