"""Delay/lag compensators of the interface force (controllers.compensators)."""

import numpy as np
import pytest

from controllers import compensators as C
from controllers.models import closed_loop_tf
from sstt_mj.paper_case import FIRST_FREQUENCY_HZ, controller_tf, plant_tf
from sstt_mj import assemble
from sstt_mj.config import RunConfig
from sstt_mj.metrics import summarize
from sstt_mj.structure.entire import entire_response

DT = 1e-3
F1 = FIRST_FREQUENCY_HZ
T = closed_loop_tf(plant_tf(), controller_tf("corrected"))


def test_polynomial_extrapolation_is_exact_for_polynomials():
    """A degree-`order` polynomial is predicted exactly, `delay` ahead (after start-up)."""
    t = np.arange(200) * DT
    p = lambda x: 3.0 - 2e2 * x + 5e4 * x**2 - 1e6 * x**3  # noqa: E731
    for order in (1, 2, 3):
        q = lambda x: np.polyval(np.polyfit(t, p(t), order), x)  # noqa: E731 (deg-order poly)
        ex = C.PolynomialExtrapolation(0.0265, DT, order)
        out = np.array([ex.step(v, 0.0) for v in q(t)])
        np.testing.assert_allclose(out[order:], q(t[order:] + 0.0265), rtol=1e-9, atol=1e-9)
    ex.reset()
    assert ex.step(1.0, 0.0) == 1.0                        # start-up holds the sample


def test_feedforward_then_closed_loop_reproduces_a_band_limited_input():
    """R -> feedforward -> path model (ZOH of T at 1 kHz) gives back R: band-limited noise
    (0-10 Hz, the building's first four modes) within 1 % RMS, and the inverse's states
    stay bounded (it is stable: T has no right-half-plane zeros)."""
    import control as ct
    import scipy.signal

    ff = C.ModelFeedforward(T, DT, rolloff_hz=100.0, f_ref_hz=F1)
    assert ff.reflected_zeros == 0
    rng = np.random.default_rng(0)
    sos = scipy.signal.butter(6, 10.0, fs=1 / DT, output="sos")
    R = scipy.signal.sosfilt(sos, rng.standard_normal(20000)) * 1e3
    r = np.empty_like(R)
    peak_state = 0.0
    for k, v in enumerate(R):
        r[k] = ff.step(v, 0.0)
        peak_state = max(peak_state, float(np.max(np.abs(ff.filter.x))))
    _, f = ct.forced_response(C.path_model(T, DT), U=r)
    e = (f - R)[2000:]
    assert np.sqrt(np.mean(e**2)) / np.sqrt(np.mean(R[2000:] ** 2)) < 0.01
    assert peak_state < 100 * np.max(np.abs(R))


def test_feedforward_reflects_non_minimum_phase_zeros():
    import control as ct

    Tn = ct.tf([-0.01, 1.0], [1 / 200.0**2, 2 * 0.7 / 200.0, 1.0])   # zero at +100 rad/s
    F, reflected = C.minimum_phase_inverse(Tn, 50.0)
    assert reflected == 1 and np.all(np.real(ct.poles(F)) < 0)
    assert abs(F(0j) * Tn(0j)) == pytest.approx(1.0)


def test_adaptive_converges_to_a_pure_delay():
    """On a pure-delay plant (the value sent at step n arrives at step n + 24, i.e. the
    loop's convention f_{n+1} <- r_n plus 23 steps: tau = 24 ms) the coefficients converge
    to about (1, tau, ~0) (a0 within 0.1: three backward-difference terms fit
    exp(s tau) only approximately) from a start 20 % off (20 ms; the clip allows 0.5..1.5 of the
    start), and the achieved force tracks the desired one at the same instant."""
    d, tau0 = 25, 0.020
    comp = C.AdaptiveCompensator(tau0, DT, gain=1.0, forgetting=0.999)
    t = np.arange(30000) * DT
    R = 100 * np.sin(2 * np.pi * 2.5 * t) + 30 * np.sin(2 * np.pi * 1.1 * t + 1)
    line = np.zeros(d)
    f = 0.0
    out = np.empty_like(R)
    for k, v in enumerate(R):
        r = comp.step(v, f)
        f = line[k % d]                   # value sent d steps ago
        line[k % d] = r
        out[k] = f
    a0, a1, a2 = comp.coefficients
    assert a0 == pytest.approx(1.0, abs=0.1)      # 3 backward-difference terms: not exactly 1
    assert a1 == pytest.approx((d - 1) * DT, rel=0.07)   # backward differences lag half a step
    err = out[-5000:] - R[-5000:]
    # truncation of the 3-term series, ~(w tau)^3 / 6 = 0.9 % at 2.5 Hz: measured 2.1 %
    assert np.sqrt(np.mean(err**2)) / np.sqrt(np.mean(R**2)) < 0.03


def test_build_compensator_from_physical_arguments():
    assert C.build_compensator("none", DT, T, F1) is None
    p = C.build_compensator("polynomial", DT, T, F1)
    assert p.delay_s == pytest.approx(C.path_delay_s(T, DT, 2.5))
    assert p.delay_s * 1e3 == pytest.approx(26.5, abs=0.2)      # 26.0 loop + 0.5 hold
    f = C.build_compensator("feedforward", DT, T, F1, rolloff_hz=100.0)
    assert isinstance(f, C.ModelFeedforward)
    a = C.build_compensator("adaptive", DT, T, F1)
    assert a.tau == pytest.approx(p.delay_s)
    assert C.build_compensator("polynomial", DT, 1.0, F1).delay_s == pytest.approx(DT)
    with pytest.raises(ValueError, match="unknown compensator kind 'smith'"):
        C.build_compensator("smith", DT, T, F1)


def test_the_run_builds_the_compensator_its_configuration_names():
    """assemble passes the configuration's compensator section on unchanged: the loop's
    compensator steps bit for bit like one built here from the same physical arguments."""
    cfg = RunConfig().replace(compensator={"kind": "feedforward", "order": 3,
                                           "rolloff_hz": 80.0})
    built = assemble.build_loop(cfg, assemble.building_from(cfg)).compensator
    mine = C.build_compensator("feedforward", DT, T, F1, order=3, rolloff_hz=80.0)
    x = np.sin(np.arange(500) * 0.05) * 100.0
    assert [built.step(v, 0.0) for v in x] == [mine.step(v, 0.0) for v in x]


@pytest.fixture(scope="module")
def default_case():
    cfg = RunConfig().replace(motion={"duration_s": 20.0, "pga_of": "record"})
    building = assemble.building_from(cfg)
    motion, _ = assemble.prepare_motion(cfg)
    return cfg, building, assemble.physics_samples(motion, DT, 4)


def _top_disp_error(case, compensator: dict):
    cfg, building, ag = case
    loop = assemble.build_loop(cfg.replace(compensator=compensator), building)
    H = loop.run(ag, DT)
    entire = entire_response(building, H.ground_accel, DT)
    return summarize(entire, H, DT, 0.078)["rms_error_percent"]["top"]["displacement"]


def test_each_compensator_reduces_the_top_floor_error(default_case):
    """20 s of the embedded default motion, paper CMS. Measured (2 cores, this commit):
    none 15.43 %, polynomial 1.51 %, feedforward (100 Hz roll-off) 0.16 %, adaptive 1.80 %."""
    none = _top_disp_error(default_case, {"kind": "none"})
    assert none == pytest.approx(15.43, abs=0.1)
    kinds = {"polynomial": {}, "feedforward": {"rolloff_hz": 100.0}, "adaptive": {}}
    got = {}
    for kind, extra in kinds.items():
        got[kind] = _top_disp_error(default_case, {"kind": kind, **extra})
    assert got["polynomial"] < 2.0
    assert got["feedforward"] < 0.3
    assert got["adaptive"] < 2.5
    assert all(v < none / 5 for v in got.values())
