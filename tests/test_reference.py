"""The entire-structure Newmark solution against an exact solution of the same problem."""

import numpy as np
import scipy.signal

from sstt_mj.motion.synthetic import default_motion
from sstt_mj.metrics import rms_error_percent
from sstt_mj.structure.entire import entire_response
from sstt_mj.structure.building import ShearBuilding


def exact_by_lsim(building, ag, dt):
    """Exact response to the piecewise-linear ground acceleration: scipy.signal.lsim with
    linear interpolation between samples integrates x' = A x + B a_g exactly (matrix
    exponential of the augmented system)."""
    M, C, K = building.matrices()
    n = building.floors
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    B = np.concatenate([np.zeros(n), -np.ones(n)])[:, None]
    Cout = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), np.eye(n)],
                     [-Minv @ K, -Minv @ C]])
    D = np.zeros((3 * n, 1))  # the acceleration rows give a_abs = -M^-1 (K u + C v)
    t = np.arange(len(ag)) * dt
    _, y, _ = scipy.signal.lsim((A, B, Cout, D), ag, t, interp=True)
    return y[:, :n], y[:, n:2 * n], y[:, 2 * n:]


def test_entire_structure_matches_exact_solution():
    """Newmark (linear acceleration) at dt = 1 ms against the exact solution on 12 s of the
    embedded motion. Newmark's only error here is the period error (w dt)^2 / 24: 1.0e-5 in
    mode 1, 6.5e-4 in mode 6 (20 Hz). Over the ~30 strong cycles of mode 1 that bounds the
    Eqn 4.1 error by ~0.05 %; it measures 0.004-0.006 %. The bound 0.02 % holds with margin
    at 1 ms and fails at 4 ms (0.065 %), where the second check shows the dt^2 scaling."""
    b = ShearBuilding()
    dt = 1e-3
    ag = default_motion().resampled(dt).accel[: 12001]
    E = entire_response(b, ag, dt)
    u, v, a = exact_by_lsim(b, ag, dt)
    for name, num, ex in (("u", E.u, u), ("v", E.v, v), ("a", E.a_abs, a)):
        err = rms_error_percent(ex, num)
        assert np.all(err < 0.02), (name, err)
    # and the error really comes from the step: at 4 ms it is ~16x larger
    ag4 = ag[::4]
    E4 = entire_response(b, ag4, 4e-3)
    u4, _, _ = exact_by_lsim(b, ag4, 4e-3)
    ratio = rms_error_percent(u4, E4.u)[-1] / rms_error_percent(u, E.u)[-1]
    assert 8 < ratio < 24


def test_story_shear_is_base_shear_of_floors_above():
    """Dynamic equilibrium: R_{j} equals the sum of the inertia forces of floors j..n."""
    b = ShearBuilding()
    dt = 1e-3
    ag = default_motion().resampled(dt).accel[:3001]
    E = entire_response(b, ag, dt)
    inertia = -E.a_abs * b.floor_mass
    above = np.cumsum(inertia[:, ::-1], axis=1)[:, ::-1]
    np.testing.assert_allclose(E.story_shear, above, atol=1e-8 * np.max(np.abs(above)))
