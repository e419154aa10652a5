"""Fit the hydraulic actuator's physical parameters to an identified transfer function.

The fixed-base linearisation of :class:`~sstt_mj.experimental.hydraulic.HydraulicActuator`
(:func:`~sstt_mj.experimental.hydraulic.linearized`, output "pressure") is fitted to a
target frequency response, Eqn 3.1 by default, with ``scipy.optimize.least_squares`` on
the log-magnitude [dB] and the phase [deg / 5] over 2-50 Hz (so 1 dB weighs as 5 deg, the
goal's two halves), every parameter inside the physical bounds of :data:`BOUNDS`.

Only products are identifiable from a force response (docs/hydraulics.md): the fit moves
the spool's frequency, damping and gain, the dead volume (the oil-column stiffness, with
the assumed bulk modulus and area), the cross-port leakage (the oil column's damping) and
the viscous friction (the zero near 1.6 Hz); area, pressures, bulk modulus, stroke and the
valve's rated flow stay at their documented assumptions.

The user's command is ``sstt fit-actuator`` (:mod:`sstt_mj.cli.actuator`): Eqn 3.1 or
the ``plant_fit.json`` of ``sstt identify`` (:func:`controllers.plant_file.load_plant`), the report
(:func:`report_lines`) and the parameter file (:func:`write_parameters`) that
``[actuator] parameters_file`` reads. This module's own command line regenerates the
stored default set of ``hydraulic.py``::

    python -m sstt_mj.experimental.hydraulic_fit            # fit and report
    python -m sstt_mj.experimental.hydraulic_fit --write    # ... and store it in hydraulic.py
    python -m sstt_mj.experimental.hydraulic_fit --json out.json
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from sstt_mj.experimental.hydraulic import (FITTED, PARAMETER_BOUNDS, HydraulicParameters,
                                           linearized)
from sstt_mj.paper_case import CMS_MASS_KG, plant_tf
from sstt_mj.outputs import files as _files

BOUNDS = {name: PARAMETER_BOUNDS[name][:2] for name in (
    "valve_frequency_hz", "valve_damping_ratio", "valve_gain_per_command", "dead_volume_m3",
    "leakage_m3_s_pa", "viscous_friction_n_s_m")}
"""The fitted parameters and their physical bounds (docs/hydraulics.md, "Bounds"):
spool bandwidth of two-stage servo-valves 10-300 Hz, damping 0.05-1.5; 1e-4..1 opening per
command unit; 20 mL (a short manifold) to 3 L (long hoses) of dead volume per chamber;
leakage up to 0.5e-9 m^3/(s Pa) (30 L/min per MPa, a bypass orifice); viscous friction
1-5000 N s/m."""
BULK_MODULUS_RANGE_PA = PARAMETER_BOUNDS["bulk_modulus_pa"][:2]
"""The effective bulk modulus's plausible range (air-laden to clean oil). It is not fitted
(only ``beta / V_d`` is identifiable), but the stiffest oil column of the bounds takes its
top."""

FIT_BAND_HZ = (2.0, 50.0)
REPORT_BAND_HZ = (1.0, 80.0)
GOAL_DB, GOAL_DEG = 1.0, 5.0
PHASE_WEIGHT_DEG = 5.0
NAMES = tuple(BOUNDS)


@dataclass
class FitResult:
    params: HydraulicParameters
    mass_kg: float
    max_db_fit: float
    max_deg_fit: float
    max_db_report: float
    max_deg_report: float
    meets_goal: bool
    cost: float

    def to_dict(self) -> dict:
        return {"parameters": self.params.to_dict(), "fitted": list(NAMES),
                "mass_kg": self.mass_kg,
                "fit_band_hz": list(FIT_BAND_HZ), "report_band_hz": list(REPORT_BAND_HZ),
                "max_error_db_fit_band": self.max_db_fit,
                "max_error_deg_fit_band": self.max_deg_fit,
                "max_error_db_report_band": self.max_db_report,
                "max_error_deg_report_band": self.max_deg_report,
                "goal_db": GOAL_DB, "goal_deg": GOAL_DEG, "meets_goal": self.meets_goal}


def _response(sys, f_hz: np.ndarray) -> np.ndarray:
    return np.array([complex(sys(2j * math.pi * f)) for f in np.atleast_1d(f_hz)])


def errors(params: HydraulicParameters, target=None, mass: float = CMS_MASS_KG,
           f_hz=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(f, dB, deg)``: the linearisation's error against ``target`` (Eqn 3.1 by
    default) at ``f_hz`` (200 log-spaced points over 1-80 Hz by default)."""
    target = plant_tf() if target is None else target
    f = np.geomspace(*REPORT_BAND_HZ, 200) if f_hz is None else np.asarray(f_hz, float)
    ratio = _response(linearized(params, mass), f) / _response(target, f)
    return f, 20.0 * np.log10(np.abs(ratio)), np.degrees(np.angle(ratio))


def _with(base: HydraulicParameters, theta: np.ndarray) -> HydraulicParameters:
    return dataclasses.replace(base, **{n: float(math.exp(t)) for n, t in zip(NAMES, theta)})


def fit(target=None, mass: float = CMS_MASS_KG, base: HydraulicParameters = FITTED,
        n_points: int = 120, max_nfev: int = 2000) -> FitResult:
    """Fit :data:`NAMES` of ``base`` (inside :data:`BOUNDS`) so that the fixed-base
    linearisation under ``mass`` matches ``target``'s frequency response over
    :data:`FIT_BAND_HZ`; the starting point is ``base`` (clipped into the bounds), at most
    ``max_nfev`` evaluations of the residual."""
    target = plant_tf() if target is None else target
    f = np.geomspace(*FIT_BAND_HZ, n_points)
    H = _response(target, f)
    lo = np.log([BOUNDS[n][0] for n in NAMES])
    hi = np.log([BOUNDS[n][1] for n in NAMES])
    x0 = np.clip(np.log([getattr(base, n) for n in NAMES]), lo + 1e-9, hi - 1e-9)

    def residual(theta):
        ratio = _response(linearized(_with(base, theta), mass), f) / H
        return np.concatenate([20.0 * np.log10(np.abs(ratio)),
                               np.degrees(np.angle(ratio)) / PHASE_WEIGHT_DEG])

    sol = least_squares(residual, x0, bounds=(lo, hi), x_scale=1.0, xtol=1e-12,
                        ftol=1e-12, gtol=1e-12, max_nfev=max_nfev)
    params = _with(base, sol.x)
    return evaluate(params, target, mass, cost=float(sol.cost))


def evaluate(params: HydraulicParameters, target=None, mass: float = CMS_MASS_KG,
             cost: float = float("nan")) -> FitResult:
    """The largest errors of ``params``' fixed-base linearisation against ``target`` in
    the fit band and the report band."""
    _, db_f, deg_f = errors(params, target, mass, np.geomspace(*FIT_BAND_HZ, 300))
    _, db_r, deg_r = errors(params, target, mass, np.geomspace(*REPORT_BAND_HZ, 300))
    mdb, mdeg = float(np.max(np.abs(db_f))), float(np.max(np.abs(deg_f)))
    return FitResult(params, mass, mdb, mdeg, float(np.max(np.abs(db_r))),
                     float(np.max(np.abs(deg_r))), mdb <= GOAL_DB and mdeg <= GOAL_DEG, cost)


def meaning(params: HydraulicParameters, mass: float = CMS_MASS_KG) -> list[str]:
    """What each fitted parameter means physically, as lines of text."""
    p = params
    A = p.piston_area_m2
    V1, V2 = p.chamber_volumes(0.0)
    kh = p.hydraulic_stiffness(0.0)
    wh = math.sqrt(kh / mass)
    C = (V1 + V2) / (4.0 * p.bulk_modulus_pa)
    zeta_leak = p.leakage_m3_s_pa * math.sqrt(mass / C) / (2.0 * A)
    zeta_b = p.viscous_friction_n_s_m / (2.0 * math.sqrt(kh * mass))
    dc = (A * p.no_load_flow_m3_s * p.valve_gain_per_command * p.viscous_friction_n_s_m
          / (p.leakage_m3_s_pa * p.viscous_friction_n_s_m + A * A))
    return [
        f"valve: {p.valve_frequency_hz:.1f} Hz, damping {p.valve_damping_ratio:.3f} "
        "(the spool's second-order lag; Eqn 3.1's lightly damped pole pair near 36 Hz)",
        f"valve gain: {p.valve_gain_per_command:.4g} opening per command unit, i.e. "
        f"{1.0 / p.valve_gain_per_command:.1f} units open the valve fully "
        f"(with the assumed rated flow {p.rated_flow_m3_s * 6e4:.1f} L/min: no-load "
        f"velocity {p.max_velocity_m_s:.2f} m/s)",
        f"dead volume: {p.dead_volume_m3 * 1e3:.3f} L per chamber (+ {A * p.half_stroke_m * 1e3:.3f}"
        f" L swept at mid-stroke): oil-column stiffness {kh:.3g} N/m, "
        f"{wh / (2 * math.pi):.1f} Hz under {mass} kg at the assumed "
        f"{p.bulk_modulus_pa / 1e9:.2f} GPa",
        f"leakage: {p.leakage_m3_s_pa:.3g} m^3/(s Pa) ({p.leakage_m3_s_pa * 6e4 * 1e6:.2f} "
        f"L/min per MPa): oil-column damping ratio {zeta_leak:.3f} from it",
        f"viscous friction: {p.viscous_friction_n_s_m:.1f} N s/m: the zero at "
        f"{p.viscous_friction_n_s_m / mass / (2 * math.pi):.2f} Hz (b/m) and the finite DC "
        f"gain {-dc:.3f} N per command unit; damping ratio {zeta_b:.4f} of the oil column "
        "from it",
    ]


def report_lines(res: FitResult, target_name: str = "Eqn 3.1") -> list[str]:
    """The fit's residuals over both bands, the fitted values and what each means."""
    lines = [
        f"fit to {target_name} under {res.mass_kg:g} kg",
        f"residual over {FIT_BAND_HZ[0]:g}-{FIT_BAND_HZ[1]:g} Hz: max {res.max_db_fit:.3f} dB,"
        f" {res.max_deg_fit:.2f} deg (goal {GOAL_DB:g} dB / {GOAL_DEG:g} deg: "
        f"{'met' if res.meets_goal else 'NOT met'})",
        f"residual over {REPORT_BAND_HZ[0]:g}-{REPORT_BAND_HZ[1]:g} Hz: max "
        f"{res.max_db_report:.3f} dB, {res.max_deg_report:.2f} deg",
        "fitted parameters (inside the bounds of docs/hydraulics.md):"]
    for n in NAMES:
        lo, hi = BOUNDS[n]
        lines.append(f"  {n} = {getattr(res.params, n):.6g}   [{lo:g}, {hi:g}]")
    lines.append("what they mean:")
    lines += ["  " + line for line in meaning(res.params, res.mass_kg)]
    if not res.meets_goal:
        lines.append("the goal is not met: the best set inside the bounds is reported; "
                     "a parameter at a bound above is what limits it")
    return lines


def write_parameters(res: FitResult, path, target_name: str = "Eqn 3.1") -> Path:
    """Write the fit report with its ``parameters`` (what ``[actuator] parameters_file``
    and :meth:`HydraulicParameters.load` read)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"target": target_name, **res.to_dict(),
            "meaning": meaning(res.params, res.mass_kg)}
    _files.write_text(path, json.dumps(data, indent=2) + "\n")
    return path


def write_fitted(params: HydraulicParameters, path=None) -> Path:
    """Replace the ``FITTED_VALUES`` block of hydraulic.py with ``params``' fitted
    fields."""
    path = Path(__file__).with_name("hydraulic.py") if path is None else Path(path)
    text = path.read_text()
    body = "".join(f'    "{n}": {getattr(params, n)!r},\n' for n in NAMES)
    block = f"# <fitted>\nFITTED_VALUES = {{\n{body}}}\n# </fitted>"
    new, count = re.subn(r"# <fitted>.*?# </fitted>", block, text, flags=re.S)
    if count != 1:
        raise RuntimeError(f"{path}: no single <fitted> block")
    _files.write_text(path, new)
    return path


USAGE = ("usage: python -m sstt_mj.experimental.hydraulic_fit [--mass KG] [--from-defaults] "
         "[--write] [--json PATH]")


def _arguments(argv) -> dict:
    """The few flags of :func:`main` (argparse lives only in ``sstt_mj/cli``)."""
    args = {"mass": CMS_MASS_KG, "from_defaults": False, "write": False, "json": None}
    argv = list(argv)
    while argv:
        a = argv.pop(0)
        if a in ("--from-defaults", "--write"):
            args[a[2:].replace("-", "_")] = True
        elif a in ("--mass", "--json") and argv:
            value = argv.pop(0)
            args[a[2:]] = float(value) if a == "--mass" else value
        else:
            raise SystemExit(f"{USAGE}\n  --mass KG        controlled mass (default 52.7)\n"
                             "  --from-defaults  start from HydraulicParameters(), not the "
                             "stored set\n  --write          store the fitted set in "
                             "hydraulic.py (FITTED_VALUES)\n  --json PATH      write the fit "
                             f"report there\nunknown or incomplete argument: {a}")
    return args


def main(argv=None) -> int:
    args = _arguments(sys.argv[1:] if argv is None else argv)
    base = HydraulicParameters() if args["from_defaults"] else FITTED
    res = fit(mass=args["mass"], base=base)
    print("\n".join(report_lines(res)))
    for n in NAMES:
        print(f"  {n} = {getattr(res.params, n)!r}")
    if args["json"]:
        write_parameters(res, args["json"])
    if args["write"]:
        print(f"stored in {write_fitted(res.params)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
