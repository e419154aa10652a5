"""Yielding stories compiled, against the Python path to the bit.

The MuJoCo rig's Bouc-Wen stories (``SampledStories``: ``z`` moved every physics sample,
the hysteretic forces on the joints as ``qfrc_applied``) run inside the compiled samples
(:mod:`sstt_mj.coupling.compiled`); each case runs a configuration with
``SSTT_PYTHON_LOOP=1`` and compiled and compares every history with ``np.array_equal``
(``test_compiled._same``: no tolerance, the same operations in the same order), the rig's
report (each story's peak ductility and hysteretic energy as integrated) and the parts'
states. The update of ``z`` itself is compared with the Python functions on random
increments, knees and degradation, both integrations.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_compiled import _same

from sstt_mj.config import RunConfig
from sstt_mj.coupling import compiled
from sstt_mj.structure.bouc_wen import update_z, update_z_trapezoidal

ROOT = Path(__file__).resolve().parents[1]


def _yielding(duration_s: float = 1.0, **structure) -> RunConfig:
    """examples/building_yielding.toml on the MuJoCo rig, its yield drifts cut to 0.4 and
    1 mm so that its first second yields."""
    cfg = RunConfig.load(ROOT / "examples" / "building_yielding.toml")
    structure = {"yield_drift_m": [0.0004, 0, 0.001, 0, 0, 0], **structure}
    return cfg.replace(motion={"duration_s": duration_s},
                       rig={"kind": "mujoco", "end_stops": False}, structure=structure)


def test_update_z_compiled_is_pythons():
    """Both updates of z (backward Euler, trapezoidal with its sub-increments and its
    fallback), value and tangent, on 4000 random increments: knees n = 1 to 40, beta 0 to
    1, degradation factors nu, eta 1 to 4, z0 on the envelope and inside, increments from
    1e-7 to 0.1 m (up to 100 yield drifts: many sub-increments)."""
    rng = np.random.default_rng(16)
    for i in range(2000):
        z0 = float(rng.choice([0.0, 1.0, -1.0])) if i % 7 == 0 else float(rng.uniform(-1, 1))
        dx = float(rng.standard_normal() * 10.0 ** rng.uniform(-7, -1))
        x_y = float(rng.uniform(1e-3, 5e-3))
        n = float(rng.choice([1.0, 1.5, 2.0, 3.7, 10.0, 18.0, 40.0]))
        beta = float(rng.choice([0.0, 0.5, 1.0, rng.uniform()]))
        nu = float(rng.choice([1.0, 1.0 + rng.uniform(0, 3)]))
        eta = float(rng.choice([1.0, 1.0 + rng.uniform(0, 3)]))
        args = (dx, x_y, n, beta, 1.0 - beta, nu, eta)
        for python, fast in ((update_z, compiled.bw_update_z),
                             (update_z_trapezoidal, compiled.bw_update_z_trapezoidal)):
            want, got = python(np.float64(z0), *args), fast(z0, *args)
            assert want[0] == got[0]
            assert want[1] == got[1] or (np.isnan(want[1]) and np.isnan(got[1]))


@pytest.mark.parametrize("integration", ["backward_euler", "trapezoidal"])
def test_mujoco_yielding_stories(monkeypatch, integration):
    """The yielding building on the MuJoCo rig (story 1 yields on the rig), 1 s, each
    update of z: the stories in the compiled samples, the computational floors'
    hysteretic step in Python."""
    lp, _ = _same(_yielding(bouc_wen_integration=integration), monkeypatch)
    assert lp.rig.report()["yielding"]["peak_ductility"][0] > 1.0   # it did yield


def test_mujoco_yielding_degrading_servo_noise(monkeypatch):
    """Baber-Noori degradation of both yielding stories, a sharp knee (n = 4), the servo
    table (no applied forces in its drive), sensor noise, trapezoidal z."""
    cfg = _yielding(bouc_wen_n=[4, 1, 4, 1, 1, 1], bouc_wen_delta_nu=[0.3, 0, 0.3, 0, 0, 0],
                    bouc_wen_delta_eta=[0.2, 0, 0.2, 0, 0, 0])
    cfg = cfg.replace(rig={"table": "servo", "accel_noise_rms_m_s2": 0.02,
                           "force_noise_rms_n": 5.0})
    lp, _ = _same(cfg, monkeypatch)
    assert lp.rig._stories.energy[0] > 0.0


def _newmark(monkeypatch, python: bool, yielding, dt=0.001):
    """A 4-floor chain with the given yielding stories (story 0 at the base among them)
    and two inputs (the ground acceleration and a force on the top floor)."""
    from sstt_mj.structure.bouc_wen import HystereticNewmark

    if python:
        monkeypatch.setenv(compiled.ENV_PYTHON_LOOP, "1")
    else:
        monkeypatch.delenv(compiled.ENV_PYTHON_LOOP, raising=False)
    m = np.array([35.0, 35.0, 30.0, 25.0])
    k0 = np.array([4.0e5, 3.5e5, 3.0e5, 2.0e5])
    K = np.diag(k0 + np.append(k0[1:], 0.0)) - np.diag(k0[1:], 1) - np.diag(k0[1:], -1)
    M = np.diag(m)
    C = 0.3 * M + 2e-4 * K
    loads = np.column_stack([-m, [0.0, 0.0, 0.0, 1.0]])
    nm = HystereticNewmark(M, C, k0, yielding, loads, dt)
    assert (nm._compiled is None) == python
    return nm


@pytest.mark.parametrize("integration", ["backward_euler", "trapezoidal"])
def test_hysteretic_newmark_compiled_is_pythons(monkeypatch, integration):
    """HystereticNewmark's Newton step compiled against its Python step: 1500 steps of a
    strong random ground motion and top force (every story yields), every state, z,
    energy and iteration count equal to the bit, a trial step (commit=False) too; stories
    0, 1 and 3 yield (the base story's drift is u_0 itself), one with a sharp knee and
    degradation."""
    from sstt_mj.structure.bouc_wen import BoucWen

    yielding = [BoucWen(0.002, n=1.0, integration=integration), BoucWen(0.003, n=6.0,
                delta_nu=0.2, delta_eta=0.1, integration=integration), None,
                BoucWen(0.002, beta=0.9, integration=integration)]
    rng = np.random.default_rng(5)
    inputs = np.column_stack([np.cumsum(rng.standard_normal(1500)) * 1.5,
                              rng.standard_normal(1500) * 300.0])
    runs = []
    for python in (True, False):
        nm = _newmark(monkeypatch, python, yielding)
        nm.reset()
        rows = []
        for k, inp in enumerate(inputs):
            if k % 100 == 50:
                trial = nm.step(inp, commit=False)
                rows.append((trial.copy(), nm.trial_z.copy()))
            nm.step(inp)
            rows.append((nm.state.copy(), nm.z.copy(), nm.energy.copy(), nm.x.copy(),
                         nm.last_iterations))
        runs.append(rows)
        assert max(abs(nm.x) / 0.003) > 2.0   # well into yielding
    for want, got in zip(*runs):
        for a, b in zip(want, got):
            assert np.array_equal(a, b)


def test_hysteretic_newmark_compiled_fails_as_python(monkeypatch):
    """Iterations that do not converge (MAX_ITER cut to 1) stop both steps with the same
    BoucWenConvergenceError (story, step, residual in the message)."""
    from sstt_mj.structure.bouc_wen import BoucWen, BoucWenConvergenceError

    messages = []
    for python in (True, False):
        nm = _newmark(monkeypatch, python, [BoucWen(0.001, n=4.0), None, None, None])
        nm.MAX_ITER = 1
        nm.reset()
        with pytest.raises(BoucWenConvergenceError) as err:
            for k in range(200):
                nm.step([30.0 * np.sin(0.05 * k), 0.0])
        messages.append((str(err.value), err.value.story, err.value.step))
    assert messages[0] == messages[1]


@pytest.mark.parametrize("integration", ["backward_euler", "trapezoidal"])
def test_story_response_compiled_is_pythons(monkeypatch, integration):
    """BoucWenStory.response (the hysteresis figures and the summary recompute z from the
    drifts) compiled and in Python: the same force and z to the bit, on a strided drift
    column (as story_hysteresis passes it), with degradation and without."""
    from sstt_mj.structure.bouc_wen import BoucWen, BoucWenStory

    rng = np.random.default_rng(3)
    drifts = np.column_stack([np.cumsum(rng.standard_normal(5000)) * 2e-4] * 2)
    for p in (BoucWen(0.002, n=2.0, integration=integration),
              BoucWen(0.002, n=3.0, delta_nu=0.3, delta_eta=0.2, integration=integration)):
        story = BoucWenStory(3.0e5, p)
        monkeypatch.setenv(compiled.ENV_PYTHON_LOOP, "1")
        want = story.response(drifts[:, 1])
        monkeypatch.delenv(compiled.ENV_PYTHON_LOOP)
        got = story.response(drifts[:, 1])
        assert np.array_equal(want[0], got[0]) and np.array_equal(want[1], got[1])
        assert np.max(np.abs(drifts)) > 3 * 0.002   # well past the yield drift
