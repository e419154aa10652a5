"""The servo-hydraulic actuator (sstt_mj/experimental/hydraulic.py) against independent
references: closed forms, its own linearisation through python-control, an energy
balance, Eqn 3.1 and the stability limit of the rig's coupling; and its configuration.

"Fixed base" is the cylinder held still: either a mass integrated here by the MuJoCo rig's
own scheme (semi-implicit Euler: the force of the end of the sample, then velocity, then
position) on an immobile cylinder, or the MuJoCo rig with floors so heavy (1e6 kg) that
floor i does not move at the scale of the checks.
"""

import dataclasses
import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import control as ct  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from sstt_mj import paper_case as paper  # noqa: E402
from sstt_mj.assemble import build_actuator, hydraulic_parameters, run  # noqa: E402
from sstt_mj.config import ConfigError, RunConfig  # noqa: E402
from sstt_mj.coupling.loop import UnstableRunError  # noqa: E402
from sstt_mj.experimental.actuator import IdentifiedActuator  # noqa: E402
from sstt_mj.experimental.hydraulic import (CYLINDER_TOLERANCE_M, FITTED,  # noqa: E402
                                            HydraulicActuator,
                                            HydraulicParameters, linearized,
                                            stability_margin, valve_flows)
from sstt_mj.experimental import hydraulic_fit  # noqa: E402

RATE = paper.CONTROL_RATE_HZ
H = 1.0 / RATE
M = paper.CMS_MASS_KG
UNDAMPED = dataclasses.replace(FITTED, leakage_m3_s_pa=0.0, viscous_friction_n_s_m=0.0,
                               coulomb_friction_n=0.0)
"""The fitted actuator with every loss removed: its oil column rings undamped."""


def fixed_base(act, commands, mass=M, stroke0=0.0, v0=0.0):
    """Drive ``mass`` on a cylinder held still with ``act`` under ``commands`` (one per
    physics sample), integrated as the MuJoCo rig does; returns (stroke, rate, f_m)."""
    n = len(commands)
    xs, vs, fs = np.empty(n + 1), np.empty(n + 1), np.empty(n)
    x, v = stroke0, v0
    xs[0], vs[0] = x, v
    for k in range(n):
        f = act.step(float(commands[k]), x, v)
        v += H * (-f) / mass          # the mass is pushed with -f_m
        x += H * v
        xs[k + 1], vs[k + 1], fs[k] = x, v, f
    return xs, vs, fs


def ring_frequency_hz(signal, rate=RATE):
    """Frequency of a ringing signal from its upward zero crossings (interpolated)."""
    s = signal - np.mean(signal)
    i = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    t = i + s[i] / (s[i] - s[i + 1])
    return (len(t) - 1) / ((t[-1] - t[0]) / rate)


def closed_form_hz(beta, A, V1, V2, mass):
    """The oil column's frequency: each chamber a spring beta A^2 / V_i, in parallel
    (``sqrt(4 beta A^2 / (V_t m))`` at mid-stroke, ``V_t = V_1 + V_2``)."""
    return math.sqrt(beta * A * A * (1.0 / V1 + 1.0 / V2) / mass) / (2.0 * math.pi)


# ---- the oil column ------------------------------------------------------------------------
@pytest.mark.parametrize("stroke0", [0.0, 0.05])
def test_fixed_base_oil_column_matches_its_closed_form(stroke0):
    p = UNDAMPED
    act = HydraulicActuator(p, RATE)
    xs, _, fs = fixed_base(act, np.zeros(2000), stroke0=stroke0, v0=1e-3)
    A, Vd, L = p.piston_area_m2, p.dead_volume_m3, p.half_stroke_m
    V1, V2 = Vd + A * (L + stroke0), Vd + A * (L - stroke0)
    ref = closed_form_hz(p.bulk_modulus_pa, A, V1, V2, M)
    if stroke0 == 0.0:   # the textbook form at mid-stroke
        ref_t = math.sqrt(4 * p.bulk_modulus_pa * A ** 2 / ((V1 + V2) * M)) / (2 * math.pi)
        assert ref == pytest.approx(ref_t, rel=1e-12)
    # symplectic Euler rings at (2/h) asin(w h / 2): (w h)^2 / 24 = 3e-4 high at 53 Hz;
    # the crossings over 26 cycles resolve the period to ~1e-4: 0.2 % covers both
    assert ring_frequency_hz(fs) == pytest.approx(ref, rel=2e-3)
    assert np.ptp(xs) < 1e-4          # the mass only rings about its start
    assert act.clamped_samples == 0


def test_oil_column_on_the_fixed_base_mujoco_rig():
    """The same ring on the MuJoCo rig, floor i held by 1e6 kg floors (the floor then moves
    5e-5 of the mass's motion: invisible at the tolerance)."""
    from sstt_mj.experimental.mujoco_rig import MuJoCoRig, MuJoCoRigOptions
    from sstt_mj.structure.building import ShearBuilding

    p = UNDAMPED
    act = HydraulicActuator(p, RATE)
    rig = MuJoCoRig(ShearBuilding(floor_mass=1e6), paper.SPLIT_FLOOR, act, cms_mass=M,
                    stroke_limit=paper.STROKE_LIMIT_M, force_capacity=paper.FORCE_CAPACITY_N,
                    timestep=H, options=MuJoCoRigOptions(end_stops=False))
    rig.reset()
    rig.set_piston_velocity(1e-3)
    f = np.empty(2000)
    for k in range(len(f)):
        rig.step(0.0, 0.0)
        f[k] = rig.load_cell()
    A, V = p.piston_area_m2, p.chamber_volumes(0.0)
    assert ring_frequency_hz(f) == pytest.approx(closed_form_hz(p.bulk_modulus_pa, A, *V, M),
                                                 rel=2e-3)
    assert rig.warnings() == {}


# ---- the linearisation ---------------------------------------------------------------------
def test_linearisation_is_the_textbook_transfer_function():
    """linearized() against the closed form written out here (Merritt's cylinder with the
    viscous friction on the mass, the valve a second-order lag)."""
    p = FITTED
    s = ct.tf("s")
    wv, zv = 2 * math.pi * p.valve_frequency_hz, p.valve_damping_ratio
    A, b, cl = p.piston_area_m2, p.viscous_friction_n_s_m, p.leakage_m3_s_pa
    C = sum(p.chamber_volumes(0.0)) / (4 * p.bulk_modulus_pa)
    valve = p.valve_gain_per_command * wv ** 2 / (s ** 2 + 2 * zv * wv * s + wv ** 2)
    pl = p.no_load_flow_m3_s * (M * s + b) / ((C * s + cl) * (M * s + b) + A ** 2)
    ref_pressure = -A * pl * valve
    ref_floor = ref_pressure * M * s / (M * s + b)      # minus the mass's inertial force
    w = 2 * np.pi * np.geomspace(0.5, 200, 40)
    for out, ref in (("pressure", ref_pressure), ("floor", ref_floor)):
        got = ct.frequency_response(linearized(p, M, out), w).complex.ravel()
        want = ct.frequency_response(ref, w).complex.ravel()
        np.testing.assert_allclose(got, want, rtol=1e-9)


def _sine_response(signal, t, f):
    X = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)])
    a, c = np.linalg.lstsq(X, signal, rcond=None)[0]
    return complex(a, c)


def test_small_amplitude_response_on_the_fixed_base_rig_matches_the_linearisation():
    """The nonlinear model on the MuJoCo rig (1e6 kg floors), a sine command of 0.5 %
    spool opening, against python-control's frequency response of linearized(), for the
    load cell in the rod, the force on floor i (f_m, the guides' friction too) and the
    pressure force."""
    from sstt_mj.experimental.mujoco_rig import MuJoCoRig, MuJoCoRigOptions
    from sstt_mj.structure.building import ShearBuilding

    act = HydraulicActuator(FITTED, RATE)
    rig = MuJoCoRig(ShearBuilding(floor_mass=1e6), paper.SPLIT_FLOOR, act, cms_mass=M,
                    stroke_limit=paper.STROKE_LIMIT_M, force_capacity=paper.FORCE_CAPACITY_N,
                    timestep=H, options=MuJoCoRigOptions(end_stops=False))
    amp, n = 0.5, 6000
    for f in (3.0, 12.0, 36.0, 50.0):
        rig.reset()
        k = np.arange(n)
        u = amp * np.sin(2 * np.pi * f * k * H)
        cell, floor, pres = np.empty(n), np.empty(n), np.empty(n)
        for j in range(n):
            rig.step(float(u[j]), 0.0)
            cell[j], floor[j], pres[j] = rig.load_cell(), rig.floor_force(), act.pressure_force
        tail = slice(n // 2, n)            # transients (b/m = 10/s, oil column) gone
        t_end = (k[tail] + 1) * H          # each output is the end of its sample
        for out, sig in (("cell", cell), ("floor", floor), ("pressure", pres)):
            got = _sine_response(sig[tail], t_end, f) / amp
            # the command is held over a sample: the zero-order hold's half-sample delay
            want = complex(linearized(FITTED, M, out)(2j * np.pi * f)) \
                * np.exp(-1j * np.pi * f * H)
            ratio = got / want
            # tolerances: the partitioned coupling (pressure from the start-of-sample
            # velocity) leads by about a quarter sample (1.1 deg at 50 Hz, measured):
            # half a sample of phase allowed; the gain within 0.1 dB (0.02 dB measured)
            assert abs(20 * np.log10(abs(ratio))) < 0.1, (f, out)
            assert abs(np.degrees(np.angle(ratio))) < 180 * f * H + 0.05, (f, out)
    assert act.clamped_samples == 0 and act.spool_saturated_samples == 0
    assert rig.warnings() == {}


def test_floor_velocity_to_force_matches_the_linearisation():
    """The natural velocity feedback: the valve at rest, the cylinder shaken at a
    prescribed velocity (1 mm/s), the mass integrated here in absolute coordinates; the
    interface force against the linearisation's floor-velocity column (python-control)."""
    for f in (2.0, 5.0, 20.0, 50.0):
        act = HydraulicActuator(FITTED, RATE)
        n, w = 8000, 2 * np.pi * f
        x = v = 0.0
        force = np.empty(n)
        for k in range(n):
            t0 = k * H
            xc, vc = -1e-3 / w * math.cos(w * t0), 1e-3 * math.sin(w * t0)
            fm = act.step(0.0, x - xc, v - vc)
            v += H * (-fm) / M
            x += H * v
            force[k] = fm
        tail = slice(n // 2, n)
        got = _sine_response(force[tail], (np.arange(n)[tail] + 1) * H, f) / 1e-3
        # the floor's velocity of the start of a sample is held over it: half a sample
        want = complex(linearized(FITTED, M, "floor", floor_input=True)[0, 1](1j * w)) \
            * np.exp(-1j * np.pi * f * H)
        ratio = got / want
        # the rest is the pressures' first-order sub-steps: 0.03 dB and 0.007 deg at 50 Hz
        # (measured); 0.1 dB and a tenth of a sample of phase allowed
        assert abs(20 * np.log10(abs(ratio))) < 0.1, f
        assert abs(np.degrees(np.angle(ratio))) < 36 * f * H, f


# ---- energy ----------------------------------------------------------------------------------
def _energy_terms(substeps):
    """Hydraulic power into the cylinder (the valve's flows times the chamber pressures)
    = power into the oil column's motion (pressure force times the stroke rate it is
    driven with) + leakage + the work of compressing the oil; the mass's side (pressure
    work at its mean velocity of each sample = kinetic energy + friction) closes it. A
    large command (20 % spool, the stroke swept over about +-10 mm, Coulomb friction) so
    that the nonlinear flows, the changing volumes and every loss take part."""
    p = dataclasses.replace(FITTED, coulomb_friction_n=30.0)
    act = HydraulicActuator(p, RATE, substeps=substeps)
    n = 4000
    u = 20.0 * np.sin(2 * np.pi * 8.0 * np.arange(n) * H)
    x = v = 0.0
    A, beta, cl = p.piston_area_m2, p.bulk_modulus_pa, p.leakage_m3_s_pa
    e = dict.fromkeys(("in", "oil", "mass", "leak", "comp", "fric", "gross_h", "gross_m"),
                      0.0)
    prev = (act.spool, act.p1, act.p2)
    peak = 0.0
    for k in range(n):
        f = act.step(float(u[k]), x, v)
        x0, v0 = x, v
        v += H * (-f) / M
        x += H * v
        peak = max(peak, abs(x))
        spool, p1, p2 = act.spool, act.p1, act.p2
        qa, qb = valve_flows(p, *prev), valve_flows(p, spool, p1, p2)
        pin = 0.5 * ((qa[0] * prev[1] + qa[1] * prev[2]) + (qb[0] * p1 + qb[1] * p2))
        e["in"] += H * pin
        # the part of the port power that is not the mean pressure times net flow
        e["gross_h"] += H * abs(pin - 0.25 * (sum(qa) + sum(qb)) * p.mid_pressure_pa)
        fp = A * 0.5 * ((prev[1] - prev[2]) + (p1 - p2))   # pressure force over the sample
        e["oil"] += H * fp * v0                             # the chambers see v0
        vm = 0.5 * (v0 + v)
        e["mass"] += H * A * (p1 - p2) * vm                 # the mass is pushed with F_end
        e["fric"] += H * (A * (p1 - p2) + f) * vm           # F = A dP - friction = -f
        e["gross_m"] += H * abs(A * (p1 - p2) * vm)
        e["leak"] += H * cl * 0.5 * ((prev[1] - prev[2]) ** 2 + (p1 - p2) ** 2)
        V1, V2 = p.chamber_volumes(x0)
        e["comp"] += (V1 * 0.5 * (p1 + prev[1]) * (p1 - prev[1])
                      + V2 * 0.5 * (p2 + prev[2]) * (p2 - prev[2])) / beta
        prev = (spool, p1, p2)
    assert peak > 5e-3 and act.clamped_samples == 0
    return e, 0.5 * M * v * v


def test_energy_balance_over_a_run():
    e, kinetic = _energy_terms(substeps=2)
    # the mass: the semi-implicit step's own work-energy identity, to rounding
    assert e["mass"] == pytest.approx(kinetic + e["fric"], abs=1e-9 * e["gross_m"])
    assert e["fric"] > 0 and e["leak"] > 0 and e["leak"] < e["in"]
    # the oil: first-order pressure updates against trapezoid sums of end-of-sample
    # states; measured 0.42 % of the gross hydraulic power flow, 1 % allowed
    balance = e["in"] - (e["oil"] + e["leak"] + e["comp"])
    assert abs(balance) < 1e-2 * e["gross_h"], e
    # ... and it is integration error: it falls with the sub-steps, first order
    # (0.82 % with 1, 0.11 % with 8, measured)
    e8, _ = _energy_terms(substeps=8)
    assert abs(e8["in"] - (e8["oil"] + e8["leak"] + e8["comp"])) < 0.4 * abs(balance)
    # the coupling: the chambers see the velocity of the start of a sample, the mass
    # moves at its mean: O(w h) of the mechanical turnover (0.01 % measured), 0.1 % allowed
    assert abs(e["oil"] - e["mass"]) < 1e-3 * e["gross_m"], e


# ---- the fit -------------------------------------------------------------------------------
def test_the_stored_fitted_set_meets_the_goal_against_eqn_3_1():
    res = hydraulic_fit.evaluate(FITTED)
    assert res.max_db_fit <= hydraulic_fit.GOAL_DB
    assert res.max_deg_fit <= hydraulic_fit.GOAL_DEG
    # independently of the fit module: python-control's responses over 2-50 Hz
    w = 2 * np.pi * np.geomspace(2, 50, 150)
    ratio = (ct.frequency_response(linearized(FITTED, M), w).complex.ravel()
             / ct.frequency_response(paper.plant_tf(), w).complex.ravel())
    assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) <= 1.0
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) <= 5.0
    for name, (lo, hi) in hydraulic_fit.BOUNDS.items():
        assert lo <= getattr(FITTED, name) <= hi, name


def test_the_fit_regenerates_the_stored_set():
    """The command in hydraulic.py's comment, re-run from the first guesses, lands on the
    stored set (1e-3: the optimiser's tolerance with room for BLAS differences)."""
    res = hydraulic_fit.fit(base=HydraulicParameters())
    assert res.meets_goal
    for name in hydraulic_fit.NAMES:
        assert getattr(res.params, name) == pytest.approx(getattr(FITTED, name), rel=1e-3)


# ---- stability -------------------------------------------------------------------------------
def _stiffest():
    """The stiffest oil column of the fit's bounds: top bulk modulus, least dead volume,
    the piston 1 mm from an end, no damping at all."""
    lo_v = hydraulic_fit.BOUNDS["dead_volume_m3"][0]
    return dataclasses.replace(UNDAMPED, bulk_modulus_pa=hydraulic_fit.BULK_MODULUS_RANGE_PA[1],
                               dead_volume_m3=lo_v)


def test_stable_at_the_fastest_oil_column_of_the_bounds():
    p = _stiffest()
    s0 = p.half_stroke_m - 1e-3
    margin = stability_margin(p, M, RATE, s0)
    assert margin > 4.0                          # 2 / (w_h h): about 5 at 230 Hz
    act = HydraulicActuator(p, RATE)
    _, _, f = fixed_base(act, np.zeros(8000), stroke0=s0, v0=1e-3)
    first, last = np.ptp(f[:400]), np.ptp(f[-400:])
    # undamped symplectic Euler keeps a modified energy: the ring neither grows nor dies
    assert last == pytest.approx(first, rel=0.05)
    assert ring_frequency_hz(f) == pytest.approx(p.oil_column_hz(M, s0), rel=0.01)
    # a full-opening command step: bounded, the pressures in their range
    act = HydraulicActuator(dataclasses.replace(p, leakage_m3_s_pa=FITTED.leakage_m3_s_pa),
                            RATE)
    xs, _, f = fixed_base(act, np.full(400, 2.0 / p.valve_gain_per_command), stroke0=0.0)
    assert np.all(np.isfinite(f)) and np.max(np.abs(f)) <= p.max_force_n * 1.0001
    assert act.spool_saturated_samples > 0


def test_the_margin_is_real_the_coupling_fails_beyond_it():
    """The check can fail: at a physics rate that puts w_h h above 2 the ring grows."""
    p = _stiffest()
    s0 = p.half_stroke_m - 1e-3
    w = 2 * math.pi * p.oil_column_hz(M, s0)
    rate = w / 2.2                                # w h = 2.2
    assert stability_margin(p, M, rate, s0) < 1.0
    act = HydraulicActuator(p, rate)
    x, v, h = s0, 1e-3, 1.0 / rate
    forces = []
    for _ in range(100):
        f = act.step(0.0, x, v)
        v += h * (-f) / M
        x += h * v
        forces.append(abs(f))
    # from a ring of ~80 N (1 mm/s) to the pressure limits (the force capacity)
    assert forces[0] < 200.0          # it grows about 2.4x a sample (w h = 2.2)
    assert act.clamped_samples > 0 and max(forces) > 0.5 * p.max_force_n


# ---- the rig and the configuration ----------------------------------------------------------
HYDRAULIC_RUN = {"rig": {"kind": "mujoco", "end_stops": False}, "cms": {"mass_kg": 140.0},
                 "motion": {"duration_s": 3.0, "pga_of": "record", "highpass_hz": 0.5},
                 "actuator": {"model": "hydraulic"}}
"""A case whose stroke stays inside the cylinder (the paper's 52.7 kg drives it out at
about 2 s without end stops: test_a_run_whose_piston_leaves_the_cylinder_stops)."""


def test_a_short_mujoco_run_with_the_hydraulic_actuator():
    cfg = RunConfig().replace(**HYDRAULIC_RUN)
    assert isinstance(build_actuator(cfg), HydraulicActuator)
    res = run(cfg)
    # completed (not stopped); the spool sits at its travel on ~19 % of the samples (the
    # valve's flow limit), which is "limits exceeded", named as such
    assert res.summary["status"] == "limits exceeded"
    assert [e["name"] for e in res.summary["limits_exceeded"]] == ["spool travel"]
    assert res.histories.t[-1] == pytest.approx(3.0, abs=2e-3)
    assert np.all(np.isfinite(res.histories.achieved_force))
    assert np.max(np.abs(res.histories.achieved_force)) > 100.0     # it pushed
    assert res.summary["rig"]["mujoco_warnings"] == {}


OUT_OF_STROKE = {"rig": {"kind": "mujoco", "end_stops": False},
                 "cms": {"stroke_limit_m": 0.04},   # a +-40 mm cylinder: the stroke reaches 55
                 "motion": {"duration_s": 4.0, "pga_of": "record"},
                 "actuator": {"model": "hydraulic", "hydraulic": {"half_stroke_m": 0.04}}}


def test_a_run_whose_piston_leaves_the_cylinder_stops():
    cfg = RunConfig().replace(**OUT_OF_STROKE)
    with pytest.raises(UnstableRunError, match=r"left the cylinder.*40\.0 mm"):
        run(cfg)
    res = run(cfg, keep_unstable=True)                    # what was recorded stays
    s = res.summary
    assert s["status"] == "unstable" and "left the cylinder" in s["reason"]
    assert "half_stroke_m" in s["reason"] and 1.0 < s["unstable_at_s"] < 4.0
    assert res.histories.t[-1] == pytest.approx(s["unstable_at_s"])
    L = 0.04
    assert np.max(np.abs(res.histories.stroke)) > L + CYLINDER_TOLERANCE_M
    assert s["actuator"]["out_of_stroke_samples"] > 0


def test_a_run_inside_the_stroke_is_not_stopped():
    # the in-stroke case: 140 kg, 0.5 Hz high-pass, end stops in place
    cfg = RunConfig().replace(rig={"kind": "mujoco"}, cms={"mass_kg": 140.0},
                              motion={"duration_s": 4.0, "pga_of": "record", "highpass_hz": 0.5},
                              actuator={"model": "hydraulic"},
                              interface={"command_limit_v": 0.0})   # as measured: unclamped
    res = run(cfg)
    # completed, not stopped; beyond the spool's travel alone (see the run above)
    assert res.summary["status"] == "limits exceeded"
    assert [e["name"] for e in res.summary["limits_exceeded"]] == ["spool travel"]
    assert res.summary["actuator"]["out_of_stroke_samples"] == 0
    assert res.summary["stroke"]["peak_mm"] < 78.0


def test_the_end_stops_touching_is_not_leaving_the_cylinder():
    """A soft end stop lets the piston penetrate a fraction of a mm past +-L: counted, not
    stopped (the tolerance :data:`CYLINDER_TOLERANCE_M`)."""
    act = HydraulicActuator(FITTED)
    L = FITTED.half_stroke_m
    act.step(0.0, L + 0.5e-3, 0.0)
    assert act.out_of_stroke_samples == 1 and act.left_cylinder() is None
    act.step(0.0, -(L + CYLINDER_TOLERANCE_M + 1e-4), 0.0)
    assert "left the cylinder" in act.left_cylinder()
    act.reset()
    assert act.left_cylinder() is None and act.peak_outside_stroke_m == 0.0


def test_the_transfer_function_stays_the_default():
    cfg = RunConfig()
    assert cfg.actuator.model == "transfer-function"
    assert isinstance(build_actuator(cfg), IdentifiedActuator)
    assert RunConfig.from_dict(cfg.to_dict()) == cfg               # [actuator] round trip


def test_configuration_errors(tmp_path):
    with pytest.raises(ConfigError, match=r"actuator\.model.*rig\.kind"):
        RunConfig().replace(actuator={"model": "hydraulic"})          # the twin
    # one friction key: the old rig.piston_friction_n is the hydraulic model's seal friction
    cfg = RunConfig().replace(rig={"kind": "mujoco", "piston_friction_n": 20.0},
                              actuator={"model": "hydraulic"})
    assert hydraulic_parameters(cfg).coulomb_friction_n == 20.0
    assert build_actuator(cfg).params.coulomb_friction_n == 20.0
    with pytest.raises(ConfigError, match=r"actuator\.model"):
        RunConfig().replace(actuator={"model": "pneumatic"})
    with pytest.raises(ConfigError, match=r"actuator\.parameters_file"):
        RunConfig().replace(rig={"kind": "mujoco"},
                            actuator={"model": "hydraulic", "parameters_file": "/nope.json"})
    bad = tmp_path / "bad.json"
    bad.write_text('{"bulk_modulus": 1e9}')
    cfg = RunConfig().replace(rig={"kind": "mujoco"},
                              actuator={"model": "hydraulic", "parameters_file": str(bad)})
    with pytest.raises(ConfigError, match=r"actuator\.parameters_file.*bulk_modulus"):
        build_actuator(cfg)
    good = tmp_path / "good.json"
    good.write_text('{"bulk_modulus_pa": 1.2e9}')
    cfg = RunConfig().replace(rig={"kind": "mujoco"},
                              actuator={"model": "hydraulic", "parameters_file": str(good)})
    p = hydraulic_parameters(cfg)
    assert p.bulk_modulus_pa == 1.2e9
    assert p.dead_volume_m3 == FITTED.dead_volume_m3             # the rest: the fitted set
