"""The substructured simulation against the entire structure and against python-control."""

import control as ct
import numpy as np
import pytest
import scipy.integrate

from controllers.models import closed_loop_tf

from sstt_mj.paper_case import controller_tf, plant_tf
from controllers.realization import StateSpaceFilter
from controllers.force_controller import ForceController
from sstt_mj import assemble
from sstt_mj.experimental.actuator import IdentifiedActuator
from sstt_mj.config import RunConfig

SHORT = {"duration_s": 8.0, "pga_of": "record"}


def run(**interface):
    return assemble.run(RunConfig().replace(motion=SHORT, interface=interface))


def test_ideal_interface_without_lag_is_the_entire_structure():
    """With f_m = R_{i+1} at the same instant the split is exact: the two substructures are
    a change of coordinates of the entire structure, and Newmark is linear, so only
    round-off separates them (1e-10 of the peak, ~1e6 times the float64 epsilon budget of
    8000 steps of 18x18 products)."""
    r = run(model="ideal", delay_steps=0)
    H, E = r.histories, r.entire
    for sub, ent in ((H.u, E.u), (H.v, E.v), (H.a_abs, E.a_abs)):
        assert np.max(np.abs(sub - ent)) < 1e-10 * np.max(np.abs(ent))
    # the base shear of the upper part is the story-3 shear of the entire structure
    np.testing.assert_allclose(H.base_shear, E.story_shear[:, 2],
                               atol=1e-10 * np.max(np.abs(E.story_shear[:, 2])))


def test_one_step_lag_costs_little_but_not_nothing():
    """The paper's explicit coupling lags the base shear by dt = 1 ms: 0.9 deg at 2.5 Hz.
    A lagged spring force acts as negative damping of ~ k dt / 2 per story, so the error is
    first order in dt: a fraction of a percent, and it halves with dt."""
    e1 = run(model="ideal", delay_steps=1).summary["rms_error_percent"]["top"]["displacement"]
    cfg = RunConfig().replace(motion=SHORT, interface={"model": "ideal"},
                              integration={"dt_s": 5e-4, "substeps": 2})
    e2 = assemble.run(cfg).summary["rms_error_percent"]["top"]["displacement"]
    assert 1e-3 < e1 < 2.0
    assert e1 / e2 == pytest.approx(2.0, rel=0.15)


def test_controlled_mass_loop_equals_python_control_feedback():
    """The loop's controller/actuator stepping is the discrete feedback interconnection of
    the same two discrete systems as python-control builds it: equal to 1e-9 of the peak."""
    r = run(model="cms")
    H = r.histories
    rate = 4000.0
    Cd = StateSpaceFilter.from_lti(controller_tf(), rate, "tustin").to_lti()
    Pd = IdentifiedActuator(rate).filt.to_lti()
    Td = ct.feedback(Pd * Cd, 1)
    # at sample k the loop holds the reference r_k = reference_fast[k + 1]
    resp = ct.forced_response(Td, U=H.reference_fast[1:])
    y = np.asarray(resp.outputs).ravel()
    np.testing.assert_allclose(y, H.force_fast[:-1], atol=1e-9 * np.max(np.abs(y)))


def test_controlled_mass_tracks_a_sine_like_the_continuous_closed_loop():
    """The paper's force test (89 N, 6 Hz) through the run-time objects. In steady state
    the amplitude ratio and phase equal the continuous closed loop's at 6 Hz; the only
    differences are the ZOH half-sample delay (0.27 deg) and Tustin warping (<0.01 %), so
    0.5 % and 0.5 deg."""
    rate, f, amp = 4000.0, 6.0, 89.0
    ctrl = ForceController(StateSpaceFilter.from_lti(controller_tf(), rate))
    act = IdentifiedActuator(rate)
    t = np.arange(int(8 * rate)) / rate
    ref = amp * np.sin(2 * np.pi * f * t)
    force = np.empty_like(t)
    for k, rk in enumerate(ref):
        force[k] = act.force
        act.step(ctrl.step(rk, act.force), 0.0, 0.0)
    tail = t > 4.0  # transients of the slowest closed-loop pole (~8 rad/s) are gone
    basis = np.column_stack([np.sin(2 * np.pi * f * t[tail]), np.cos(2 * np.pi * f * t[tail])])
    a, b = np.linalg.lstsq(basis, force[tail], rcond=None)[0]
    T = closed_loop_tf(plant_tf(), controller_tf())(2j * np.pi * f)
    assert np.hypot(a, b) / amp == pytest.approx(abs(T), rel=5e-3)
    assert np.degrees(np.arctan2(b, a)) == pytest.approx(np.degrees(np.angle(T)), abs=0.5)


def test_stroke_is_the_double_integral_of_the_relative_acceleration():
    """The stroke the twin reports equals an independent double integration (scipy's
    cumulative trapezoid) of -f_m/m_a minus floor i's absolute acceleration."""
    r = run(model="cms")
    H = r.histories
    acc = -H.achieved_force / r.config.cms.mass_kg - H.separation_accel
    vel = scipy.integrate.cumulative_trapezoid(acc, H.t, initial=0.0)
    disp = scipy.integrate.cumulative_trapezoid(vel, H.t, initial=0.0)
    # trapezoid twice differs from the twin's trapezoidal (Newmark 1/2, 1/4) update by
    # O(dt^2) of the acceleration: 1e-3 of the peak is ample and far below any physics
    np.testing.assert_allclose(H.stroke, disp, atol=1e-3 * np.max(np.abs(disp)))
    assert r.summary["stroke"]["peak_mm"] == pytest.approx(1e3 * np.max(np.abs(disp)), rel=1e-3)


def test_twin_compatibility_errors():
    """The twin's table is ideal and floor i's acceleration reaches the upper part exactly
    (the drive of the computational floors is the true acceleration, recorded separately)."""
    r = run(model="cms")
    s, H = r.summary, r.histories
    assert s["compatibility_percent"]["experimental_acceleration"] == 0.0
    assert s["compatibility_percent"]["computational_acceleration"] == 0.0
    assert np.array_equal(H.separation_accel, H.computational_base_accel)
    assert np.max(np.abs(H.separation_accel)) > 0.1  # a real signal, not two zero arrays
    assert s["compatibility_percent"]["interface_force"] > 0.1  # the CMS lags


MUJOCO_8S = {"motion": SHORT, "rig": {"kind": "mujoco", "end_stops": False}}
"""The MuJoCo rig on the 8 s motion; without end stops, whose +-78 mm the paper case
exceeds within the first seconds (README), so that the run is the linear loop throughout."""


def test_mujoco_rig_without_sensor_noise_meets_condition_2_exactly():
    """Without accelerometer noise the computational floors are driven by floor i's true
    absolute acceleration: condition 2 is exactly zero (no tolerance: the same numbers)."""
    r = assemble.run(RunConfig().replace(**MUJOCO_8S))
    H = r.histories
    assert np.array_equal(H.separation_accel, H.computational_base_accel)
    assert np.max(np.abs(H.separation_accel)) > 1.0
    assert r.summary["compatibility_percent"]["computational_acceleration"] == 0.0


def test_accelerometer_noise_shows_in_condition_2_as_its_closed_form():
    """White accelerometer noise of RMS sigma on floor i: the drive of the computational
    floors is the true acceleration plus the noise, so condition 2 (RMS of the difference
    over the peak of the true acceleration, Eqn 4.1 style) is 100 sigma / max|a_i|.

    The recorded noise is N = 8001 independent normal samples; the RMS of N of them
    estimates sigma with a relative standard error 1 / sqrt(2 N) = 0.79 %, so 4 standard
    errors (3.2 %). The seed is fixed, so the test is deterministic; the tolerance says how
    far the statistics could put it (measured: 0.9 %)."""
    sigma = 0.05
    cfg = RunConfig().replace(**MUJOCO_8S).replace(rig={"accel_noise_rms_m_s2": sigma})
    r = assemble.run(cfg)
    H = r.histories
    n = len(H.t)
    closed_form = 100 * sigma / np.max(np.abs(H.separation_accel))
    measured = r.summary["compatibility_percent"]["computational_acceleration"]
    assert measured > 0.5
    assert measured == pytest.approx(closed_form, rel=4 / np.sqrt(2 * n))


def test_no_lag_needs_the_ideal_interface():
    with pytest.raises(ValueError, match="needs model = 'ideal'"):
        RunConfig().replace(interface={"model": "cms", "delay_steps": 0})


def test_a_diverging_run_stops_early_with_a_clear_status():
    """A controller with ten times the paper's gain destabilises the force loop (gain
    margin 12.5 dB, i.e. x4.2): the run must stop with UnstableRunError, long before the end,
    instead of filling the histories with overflow."""
    from sstt_mj.coupling.loop import UnstableRunError
    cfg = RunConfig().replace(motion={"duration_s": 20.0, "pga_of": "record"}, interface={
        "controller_den": [0.1, 34.4, 5.3394e3, 7.956e4, 0.0]})
    with pytest.raises(UnstableRunError) as exc:
        assemble.run(cfg)
    assert 0 < exc.value.time_s < 20.0
    assert "diverged" in str(exc.value)


def test_added_delay_shows_in_J1():
    """An added command delay of 5 ms on the ideal interface moves J1 (delay of the achieved
    force behind the base shear) from the method's 1 ms to 1 + 5 = 6 ms; the cross-
    correlation peak is refined to well under a sample, so 0.1 ms."""
    s0 = run(model="ideal").summary["interface_force"]["J1_ms"]
    cfg = RunConfig().replace(motion=SHORT, interface={"model": "ideal", "added_delay_s": 0.005})
    s5 = assemble.run(cfg).summary["interface_force"]["J1_ms"]
    assert s0 == pytest.approx(1.0, abs=0.1)
    assert s5 == pytest.approx(6.0, abs=0.1)
