"""One force loop (sstt_mj.coupling.force_loop): every user reproduces the others to the bit.

Each test runs two paths through the same arithmetic and asks for ``np.array_equal``: the
coupling loop, the sample-by-sample loop, the bridge's target engine, the lab experiments
(force test, rig FRF, identification plant) and the loop written out by hand as the method
states it (``y = load_cell(); u = controller.step(r, y); rig.step(u, a_table)``). Any
reordering of the floating-point work, a sample off by one or a noise draw out of turn
shows as a difference in the last bit. The MuJoCo rig runs with sensor noise where it is
cheap, so the noise generator's draws must also stay in step.
"""

import numpy as np
import pytest

from hardware_bridge.safety import SafetyLimits
from hardware_bridge.target import TargetEngine
from sstt_mj import assemble
from sstt_mj.config import RunConfig
from sstt_mj.coupling.force_loop import CommandRefused, ForceLoop
from sstt_mj.coupling.stepped import SteppedLoop

NOISY_MUJOCO = {"kind": "mujoco", "accel_noise_rms_m_s2": 0.02, "force_noise_rms_n": 2.0,
                "displacement_noise_rms_m": 1e-5}


def _parts(cfg):
    """A coupling loop of ``cfg`` and its ground motion at the physics rate."""
    it = cfg.integration
    loop = assemble.build_loop(cfg, assemble.building_from(cfg))
    motion, _ = assemble.prepare_motion(cfg)
    return loop, assemble.physics_samples(motion, it.dt_s, it.substeps), it.dt_s


def _written_out(rig, controller, references, table_accels):
    """The force loop by hand: one reference and one table target per sample."""
    n = len(references)
    command, force = np.zeros(n + 1), np.zeros(n + 1)
    for k in range(n):
        command[k + 1] = u = controller.step(references[k], rig.load_cell())
        rig.step(u, table_accels[k])
        force[k + 1] = rig.load_cell()
    return command, force


@pytest.mark.parametrize("rig", [{"kind": "twin"}, NOISY_MUJOCO], ids=["twin", "mujoco"])
def test_force_loop_step_is_the_loop_written_out(rig):
    """Blocks of 4 samples per reference (a structural step) against the hand-written loop
    on a second, identical rig and controller; random references and table targets."""
    cfg = RunConfig().replace(rig=rig)
    (a, _, _), (b, _, _) = _parts(cfg), _parts(cfg)
    rng = np.random.default_rng(1)
    S, steps = cfg.integration.substeps, 400
    refs = np.repeat(rng.normal(0.0, 300.0, steps), S)
    table = rng.normal(0.0, 0.5, steps * S).tolist()
    loop = ForceLoop(a.rig, a.controller)
    loop.reset(0.0)
    rec = tuple(np.zeros(steps * S + 1) for _ in range(3))
    for n in range(steps):
        last = loop.step(refs[n * S], table[n * S:(n + 1) * S], rec, n * S)
        assert last == rec[1][(n + 1) * S] == loop.command
    b.rig.reset(0.0)
    b.controller.reset()
    command, force = _written_out(b.rig, b.controller, refs, table)
    assert np.array_equal(rec[0][1:], refs)
    assert np.array_equal(rec[1], command)
    assert np.array_equal(rec[2], force)
    sa, sb = a.rig.sample(), b.rig.sample()
    for name in ("u", "v", "a_abs", "force", "stroke", "separation_accel_true"):
        assert np.array_equal(getattr(sa, name), getattr(sb, name)), name


@pytest.mark.parametrize("rig", [{"kind": "twin"}, NOISY_MUJOCO], ids=["twin", "mujoco"])
def test_stepped_loop_reproduces_the_coupling_loop(rig):
    """The coupling loop's controller, computed outside and applied one sample at a time
    (ForceLoop.apply), gives the coupling loop's run (ForceLoop.step) to the bit."""
    cfg = RunConfig().replace(motion={"duration_s": 1.0, "pga_of": "record"}, rig=rig)
    loop, ag, dt = _parts(cfg)
    ref = loop.run(ag, dt)
    stepped_loop, _, _ = _parts(cfg)
    controller = _parts(cfg)[0].controller
    stepped = SteppedLoop(stepped_loop, ag, dt)
    controller.reset()
    while not stepped.done:
        stepped.step(controller.step(stepped.reference, stepped.measured_force()))
    for name, value in ref.as_arrays().items():
        assert np.array_equal(getattr(stepped.H, name), value), name


def test_target_engine_reproduces_the_coupling_loop_on_the_mujoco_rig():
    """The bridge's target engine (ForceLoop.step with the command check) fed the coupling
    loop's references and table targets: the same valve commands and samples. Limits wide
    enough never to refuse; the check itself must not change the arithmetic."""
    cfg = RunConfig().replace(motion={"duration_s": 1.0, "pga_of": "record"}, rig=NOISY_MUJOCO)
    loop, ag, dt = _parts(cfg)
    H = loop.run(ag, dt)
    other, _, _ = _parts(cfg)
    S = cfg.integration.substeps
    eng = TargetEngine(other.rig, other.controller, S, stroke_limit_m=1.0,
                       limits=SafetyLimits(stroke_m=1.0, command_v=1e9,
                                           command_rate_v_per_s=1e12))
    s = eng.reset(float(ag[0]))
    forces, strokes = [s.force], [s.stroke]
    for n in range(len(H.t) - 1):
        s = eng.step(n + 1, H.reference_force[n + 1], ag[n * S + 1:(n + 1) * S + 1].tolist())
        assert not eng.stopped, eng.reason
        assert s.command == H.command_fast[(n + 1) * S]
        forces.append(s.force)
        strokes.append(s.stroke)
    assert np.array_equal(forces, H.achieved_force)
    assert np.array_equal(strokes, H.stroke)


def test_a_refused_command_never_reaches_the_valve():
    """The check refuses the first command beyond 1 V: the samples before it ran, the refused
    one did not (the rig is where the hand-written loop of the accepted samples left it),
    and ``command`` is the last one applied."""
    cfg = RunConfig().replace(rig={"kind": "twin"})
    (a, _, _), (b, _, _) = _parts(cfg), _parts(cfg)
    loop = ForceLoop(a.rig, a.controller, check=lambda u, prev: "too big" if abs(u) > 1.0 else None)
    loop.reset(0.0)
    refs, table = [500.0] * 40, [0.0] * 40
    with pytest.raises(CommandRefused) as exc:
        for n in range(10):
            loop.step(500.0, table[:4])
    k = exc.value.samples + 4 * n   # samples applied before the refusal
    assert abs(exc.value.command) > 1.0 and exc.value.reason == "too big"
    b.rig.reset(0.0)
    b.controller.reset()
    command, force = _written_out(b.rig, b.controller, refs[:k], table[:k])
    assert loop.command == command[-1] and abs(command[-1]) <= 1.0
    assert a.rig.load_cell() == force[-1]
    assert np.array_equal(a.rig.sample().u, b.rig.sample().u)


def test_rig_frf_runs_the_written_out_loop():
    """sstt rig-frf (one ForceLoop.step per sample, the reference moving every sample)
    against the hand-written loop on the same configuration."""
    from sstt_mj.lab.frf import measure

    res = measure(duration_s=1.0, segment_s=0.5)
    cfg = RunConfig().replace(rig={"end_stops": False}).replace(
        rig={"kind": "mujoco", "table": "ideal"}, interface={"model": "cms"})
    loop, _, _ = _parts(cfg)
    loop.rig.reset(0.0)
    loop.controller.reset()
    r = res["reference"]
    _, force = _written_out(loop.rig, loop.controller, r[:-1], [0.0] * (len(r) - 1))
    assert np.array_equal(res["force"], force)


def test_force_test_runs_the_written_out_loop():
    """sstt force-test against the hand-written loop from the same start (the mass's start
    velocity the test reports)."""
    from sstt_mj.lab.force_test import run_force_test

    res = run_force_test(duration_s=1.0, steady_from_s=0.5)
    cfg = RunConfig().replace(rig={"kind": "mujoco", "table": "ideal"},
                              interface={"model": "cms"})
    loop, _, _ = _parts(cfg)
    rig = loop.rig
    rig.reset(0.0)
    loop.controller.reset()
    rig.set_piston_velocity(res["summary"]["displacement"]["mass_start_velocity_m_s"])
    r = res["reference"]
    command, force = _written_out(rig, loop.controller, r[:-1], [0.0] * (len(r) - 1))
    force[0] = res["force"][0]
    assert np.array_equal(res["force"], force)
    assert np.array_equal(res["command"][:-1], command[1:])


def test_identification_plant_is_the_rig_stepped_open_loop():
    """The MuJoCo plant of ``sstt identify --virtual`` (ForceLoop.apply) against the rig
    stepped by hand with the same valve commands."""
    from sstt_mj.lab.identification import mujoco_rig_plant

    plant, other = mujoco_rig_plant(), mujoco_rig_plant()
    u = np.random.default_rng(2).normal(0.0, 0.2, 2000)
    plant.reset()
    y = [plant.step(c) for c in u]
    rig = other.rig
    rig.reset(0.0)
    y_hand = []
    for c in u:
        rig.step(c, 0.0)
        y_hand.append(rig.load_cell())
    assert np.array_equal(y, y_hand)
