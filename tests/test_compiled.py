"""The compiled force loop (sstt_mj.coupling.compiled) against the Python path, to the bit.

Each case runs the same configuration twice, once with ``SSTT_PYTHON_LOOP=1`` (the Python
force loop: ForceLoop.step, the rig's and the actuator's own step methods) and once
compiled, and compares every history with ``np.array_equal`` (no tolerance: the compiled
path does the same floating-point operations in the same order, the state-space products
through the very BLAS routine numpy.dot calls), the rig's report (end-stop events, MuJoCo
warnings) and the actuator's and the controller's states and counters after the run.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from sstt_mj.assemble import build_loop, building_from, physics_samples, prepare_motion
from sstt_mj.config import RunConfig
from sstt_mj.coupling import compiled
from sstt_mj.coupling.loop import UnstableRunError

DURATION_S = 2.0
ROOT = Path(__file__).resolve().parents[1]


def _run(cfg: RunConfig, python: bool, monkeypatch):
    if python:
        monkeypatch.setenv(compiled.ENV_PYTHON_LOOP, "1")
    else:
        monkeypatch.delenv(compiled.ENV_PYTHON_LOOP, raising=False)
    loop = build_loop(cfg, building_from(cfg))
    motion, _ = prepare_motion(cfg)
    it = cfg.integration
    ag = physics_samples(motion, it.dt_s, it.substeps)
    covered = compiled.not_compiled_reason(loop.rig, loop.controller) is None
    try:
        H, why = loop.run(ag, it.dt_s), None
    except UnstableRunError as exc:
        H, why = exc.histories, exc.detail
    return loop, H, why, covered


def _state(obj) -> dict:
    """The plain-number and array attributes of a part (its state and counters)."""
    out = {}
    for k, v in vars(obj).items():
        if isinstance(v, (bool, int, float, list)):
            out[k] = v
        elif isinstance(v, np.ndarray):
            out[k] = v.tolist()
    return out


def _same(cfg: RunConfig, monkeypatch):
    lp, Hp, why_p, covered_p = _run(cfg, True, monkeypatch)
    lc, Hc, why_c, covered_c = _run(cfg, False, monkeypatch)
    assert not covered_p and covered_c   # the two paths really were the two paths
    assert why_p == why_c
    a, b = Hp.as_arrays(), Hc.as_arrays()
    bad = [k for k in a if not np.array_equal(a[k], b[k], equal_nan=True)]
    assert not bad, f"histories differ: {bad}"
    if hasattr(lp.rig, "report"):
        assert lp.rig.report() == lc.rig.report()
    assert _state(lp.rig.actuator) == _state(lc.rig.actuator)
    for part in ("filt", "delay"):   # the transfer function's state and delay line
        if hasattr(lp.rig.actuator, part):
            assert _state(getattr(lp.rig.actuator, part)) == \
                _state(getattr(lc.rig.actuator, part))
    ctrl_p, ctrl_c = lp.controller, lc.controller
    assert ctrl_p.saturated_samples == ctrl_c.saturated_samples
    inner_p = getattr(ctrl_p, "controller", ctrl_p)
    if hasattr(inner_p, "filt"):
        assert np.array_equal(inner_p.filt.x, getattr(ctrl_c, "controller", ctrl_c).filt.x)
    assert lp.force_loop.command == lc.force_loop.command
    kp, kc = lp.steps.compensator, lc.steps.compensator
    for part in ("", "predictor", "filter"):   # the compensator's state after the run
        if kp is not None and (not part or hasattr(kp, part)):
            assert _state(getattr(kp, part) if part else kp) == \
                _state(getattr(kc, part) if part else kc)
    return lp, Hc


def _cfg(**kw) -> RunConfig:
    return RunConfig().replace(motion={"duration_s": DURATION_S, "pga_of": "record"}, **kw)


def test_mujoco_transfer_function(monkeypatch):
    _same(_cfg(rig={"kind": "mujoco", "end_stops": False}), monkeypatch)


def test_mujoco_transfer_function_noise_stops_servo_delay(monkeypatch):
    """Noise on every sensor (the rig's seeded generator), a 1 mm stroke so the end stops
    are hit, the servo table, a command delay and a force clamp that bites."""
    lp, H = _same(_cfg(rig={"kind": "mujoco", "end_stops": True, "table": "servo",
                            "force_noise_rms_n": 5.0, "accel_noise_rms_m_s2": 0.02,
                            "displacement_noise_rms_m": 1e-5},
                       cms={"stroke_limit_m": 0.001},
                       actuator={"added_delay_s": 0.001, "force_capacity_n": 300.0}),
                  monkeypatch)
    assert lp.rig.report()["end_stop_hits"] >= 2   # the bookkeeping was exercised
    assert lp.rig.actuator.clamped_samples > 0


def test_mujoco_hydraulic_floor_velocity_mount(monkeypatch):
    """The hydraulic actuator with the floor-velocity compensation and guide friction fed
    forward, on a flexible mount with the load cell there, with noise."""
    _same(_cfg(rig={"kind": "mujoco", "end_stops": False, "mount_stiffness_n_per_m": 2e7,
                    "load_cell": "mount", "force_noise_rms_n": 5.0},
               actuator={"model": "hydraulic"},
               compensator={"interaction": "floor-velocity", "guide_friction_n_s_m": 500.0}),
          monkeypatch)


def test_mujoco_hydraulic_stops_rod_cell(monkeypatch):
    """The hydraulic actuator's rod load cell, end stops hit, a spool delay, Coulomb
    friction, the spool saturated and the pressures clipped."""
    lp, _ = _same(_cfg(rig={"kind": "mujoco", "end_stops": True},
                       cms={"stroke_limit_m": 0.002},
                       actuator={"model": "hydraulic", "seal_friction_n": 50.0,
                                 "hydraulic": {"spool_delay_s": 0.0005,
                                               "spool_limit": 0.05}}),
                  monkeypatch)
    assert lp.rig.report()["end_stop_hits"] >= 1


def test_seal_friction_reading_is_the_efc_row(monkeypatch):
    """The seal friction as the rig reads it (the piston's qfrc_constraint less its end
    stop's limit row, arrays at fixed addresses) against the friction row's own efc_force
    (the reading it replaced, from MuJoCo's arena), every sample of a 1 s run whose
    stroke sits on both stops: exactly equal within the stroke (the row is the only one on
    the piston's dof: qfrc_constraint[vp] = 1.0 * efc_force); past a stop within the
    round-off of the addition and the subtraction of the stop's force, 2 eps (|friction| +
    |stop force|), which the stops here keep below 1e-12 of the friction."""
    import mujoco

    from sstt_mj.experimental import mujoco_rig

    cfg = _cfg(rig={"kind": "mujoco", "end_stops": True}, cms={"stroke_limit_m": 0.001},
               actuator={"seal_friction_n": 60.0})
    rig = build_loop(cfg, building_from(cfg)).rig
    step2, seen = mujoco.mj_step2, []

    def step2_then_rows(m, d):
        step2(m, d)
        kind, ids = d.efc_type[:d.nefc], d.efc_id[:d.nefc]
        fric = (kind == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF) & (ids == rig._vp)
        stop = np.flatnonzero(kind == mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT)
        side = np.sign(d.efc_J.reshape(d.nefc, m.nv)[stop[0], rig._vp]) if len(stop) else 0
        seen.append((float(d.efc_force[fric].sum()),
                     float(d.efc_force[stop].sum()) if len(stop) else 0.0, side))
    monkeypatch.setattr(mujoco_rig.mujoco, "mj_step2", step2_then_rows)
    rig.reset(0.0)
    eps = np.finfo(float).eps
    worst = 0.0
    sides = set()
    for k in range(4000):
        rig.step(20.0 * np.sin(2 * np.pi * 3 * k / 4000), 0.0)   # 290 N: 18 hits
        row, stop, side = seen[-1]
        assert abs(row) <= 60.0
        if stop == 0.0:
            assert rig._seal == row
        else:
            sides.add(side)
            assert abs(rig._seal - row) <= 2 * eps * (abs(row) + stop)
            worst = max(worst, abs(rig._seal - row) / 60.0)
    assert sides == {-1.0, 1.0}   # both stops, so both Jacobian signs, were checked
    assert max(abs(r) for r, _, _ in seen) == 60.0   # the seals slipped (friction level)
    assert worst < 1e-12


def test_mujoco_transfer_function_seal_friction_stops(monkeypatch):
    """The piston's seal friction (MuJoCo frictionloss) with the transfer-function
    actuator and its in-line load cell (the friction in it), noise, the stops hit."""
    lp, _ = _same(_cfg(rig={"kind": "mujoco", "end_stops": True, "force_noise_rms_n": 5.0},
                       cms={"stroke_limit_m": 0.001},
                       actuator={"seal_friction_n": 80.0}), monkeypatch)
    assert lp.rig.report()["end_stop_hits"] >= 2
    assert lp.rig._seal != 0.0


def test_mujoco_hydraulic_rod_cell_seal_friction(monkeypatch):
    """MuJoCo's frictionloss on the piston under the hydraulic actuator, whose load cell
    is in its rod (the configuration gives the hydraulic model its own Coulomb friction
    instead; here the rig is built with both), the stops hit."""
    from sstt_mj import assemble

    arguments = assemble.mujoco_rig_arguments

    def with_friction(cfg):
        out = arguments(cfg)
        out["options"] = dataclasses.replace(out["options"], piston_friction_n=120.0)
        return out
    monkeypatch.setattr(assemble, "mujoco_rig_arguments", with_friction)
    lp, _ = _same(_cfg(rig={"kind": "mujoco", "end_stops": True},
                       cms={"stroke_limit_m": 0.002},
                       actuator={"model": "hydraulic", "seal_friction_n": 50.0}),
                  monkeypatch)
    assert lp.rig._friction and lp.rig._rod
    assert lp.rig.report()["end_stop_hits"] >= 1


def test_twin(monkeypatch):
    _same(_cfg(rig={"kind": "twin"}), monkeypatch)


def test_python_path_kept_where_not_covered(monkeypatch):
    monkeypatch.delenv(compiled.ENV_PYTHON_LOOP, raising=False)
    assert compiled.blas_reason() is None   # numpy.dot's own products, checked to the bit
    loop = build_loop(_cfg(rig={"kind": "mujoco"}), building_from(_cfg()))
    assert compiled.not_compiled_reason(loop.rig, loop.controller) is None
    assert "check" in compiled.not_compiled_reason(loop.rig, loop.controller, check=print)

    class Mine:
        def reset(self):
            pass

        def step(self, reference, measurement):
            return 0.0
    assert "Python class" in compiled.not_compiled_reason(loop.rig, Mine())
    monkeypatch.setenv(compiled.ENV_PYTHON_LOOP, "1")
    assert compiled.ENV_PYTHON_LOOP in compiled.not_compiled_reason(loop.rig, loop.controller)


@pytest.mark.parametrize("n", [1, 2, 3, 5, 7])
def test_floor_velocity_sum_is_numpys(n):
    """The separation velocity summed as numpy sums the story rates (association matters
    in the last bit: values chosen so that it does)."""
    rng = np.random.default_rng(n)
    for _ in range(200):
        qvel = rng.standard_normal(n + 2) * 10.0 ** rng.integers(-8, 8, n + 2)
        want = float(qvel[0] + qvel[1:n + 1].sum())
        assert compiled._floor_velocity(qvel, 0, 1, n) == want


def test_twin_yielding(monkeypatch):
    """Yielding stories on the twin: the samples compiled, its hysteretic floors' step in
    Python (examples/building_yielding.toml, 1 s)."""
    cfg = RunConfig.load(ROOT / "examples" / "building_yielding.toml")
    cfg = cfg.replace(motion={"duration_s": 1.0}, rig={"kind": "twin"})
    _same(cfg, monkeypatch)


def test_twin_whole_steps_stop_as_the_python_loop_does(monkeypatch):
    """The twin's whole compiled steps (structural side included) stop a run held at its
    force capacity at the same check as the Python loop, with the same histories."""
    cfg = _cfg(rig={"kind": "twin"}, actuator={"force_capacity_n": 150.0})
    lp, H = _same(cfg, monkeypatch)
    _, _, why, _ = _run(cfg, False, monkeypatch)
    assert why is not None and "force capacity" in why


COMPENSATED_RIGS = {
    "twin": {"rig": {"kind": "twin"}},
    "mujoco-tf": {"rig": {"kind": "mujoco", "end_stops": False, "force_noise_rms_n": 5.0}},
    "mujoco-hydraulic-fvc": {"rig": {"kind": "mujoco", "end_stops": False},
                             "actuator": {"model": "hydraulic"},
                             "compensator": {"interaction": "floor-velocity"}},
}


@pytest.mark.parametrize("kind", ["polynomial", "feedforward", "adaptive"])
@pytest.mark.parametrize("rig", list(COMPENSATED_RIGS))
def test_whole_steps_with_a_compensator(kind, rig, monkeypatch):
    """The compensator run inside the whole compiled steps (twin_steps): every history,
    the parts' and the compensator's states as the Python loop leaves them."""
    kw = {k: dict(v) for k, v in COMPENSATED_RIGS[rig].items()}
    kw["compensator"] = {**kw.get("compensator", {}), "kind": kind}
    cfg = _cfg(**kw)
    monkeypatch.delenv(compiled.ENV_PYTHON_LOOP, raising=False)
    loop = build_loop(cfg, building_from(cfg))
    assert compiled.compiled_steps(loop.force_loop).whole_steps_reason(loop.steps) is None
    lp, H = _same(cfg, monkeypatch)
    assert not np.array_equal(H.reference_force, H.base_shear)   # it did compensate
    if kind == "adaptive":   # the RLS adapted (its coefficients moved off their start)
        k = lp.steps.compensator
        assert not np.array_equal(k.theta, k.theta0)


def test_whole_steps_with_a_compensator_of_another_type_kept_python(monkeypatch):
    """A compensator of another type (here a subclass) keeps the structural side in
    Python, the samples compiled."""
    from controllers.compensators import PolynomialExtrapolation

    class Mine(PolynomialExtrapolation):
        pass
    cfg = _cfg(rig={"kind": "twin"}, compensator={"kind": "polynomial"})
    monkeypatch.delenv(compiled.ENV_PYTHON_LOOP, raising=False)
    loop = build_loop(cfg, building_from(cfg))
    k = loop.steps.compensator
    loop.steps.compensator = Mine(k.delay_s, k.dt, k.order, k.gain)
    fast = compiled.compiled_steps(loop.force_loop)
    assert "another type" in fast.whole_steps_reason(loop.steps)


def test_mujoco_hydraulic_leaves_the_cylinder_as_in_python(monkeypatch):
    """The cylinder test inside the whole compiled steps stops the run at the same step,
    with the same reason and histories (the stroke leaves a 40 mm cylinder)."""
    cfg = _cfg(rig={"kind": "mujoco", "end_stops": False}, cms={"stroke_limit_m": 0.04},
               actuator={"model": "hydraulic", "hydraulic": {"half_stroke_m": 0.04}})
    cfg = cfg.replace(motion={"duration_s": 4.0})
    _same(cfg, monkeypatch)
    _, _, why, _ = _run(cfg, False, monkeypatch)
    assert why is not None and "left the cylinder" in why


def test_twin_whole_steps_without_a_compensator(monkeypatch):
    monkeypatch.delenv(compiled.ENV_PYTHON_LOOP, raising=False)
    loop = build_loop(_cfg(rig={"kind": "twin"}), building_from(_cfg()))
    assert compiled.compiled_steps(loop.force_loop).whole_steps_reason(loop.steps) is None
