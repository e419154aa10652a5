"""Error measures against signals whose answers are known in closed form."""

import numpy as np
import pytest

from sstt_mj.metrics import compatibility_percent, delay_ms, rms_error_percent, tracking

DT = 1e-3
T = np.arange(30000) * DT


def burst(t, f=2.5):
    return np.sin(2 * np.pi * f * t) * np.exp(-(((t - 15) / 4) ** 2))


@pytest.mark.parametrize("delay", [0.001, 0.0263, -0.004, 0.1])
def test_J1_recovers_a_known_delay(delay):
    """A parabola through the correlation peak of a 2.5 Hz burst sampled at 1 kHz is
    accurate to ~1e-3 of a sample; 0.01 ms is ten times that."""
    assert delay_ms(burst(T), burst(T - delay), DT) == pytest.approx(delay * 1e3, abs=0.01)


def test_J1_is_not_biased_by_a_record_cut_mid_motion():
    """A sine cut off at full amplitude at both ends, delayed by exactly one sample."""
    r = np.sin(2 * np.pi * 2.5 * T)
    assert delay_ms(r[1:], r[:-1], DT) == pytest.approx(1.0, abs=0.01)


def test_J2_J3_of_a_scaled_signal():
    """f = 0.9 r: the error is -0.1 r, so J2 = J3 = 10 % exactly."""
    r = burst(T)
    j = tracking(r, 0.9 * r, DT)
    assert j["J2_percent"] == pytest.approx(10.0, rel=1e-12)
    assert j["J3_percent"] == pytest.approx(10.0, rel=1e-12)
    assert j["J1_ms"] == pytest.approx(0.0, abs=1e-6)


def test_eqn_4_1():
    """E = RMS(phi_E - phi_S) / max|phi_E|: a sine and the same sine + 0.05 offset gives
    0.05 / 1 = 5 %."""
    e = np.sin(2 * np.pi * T)[:, None]
    assert rms_error_percent(e, e + 0.05)[0] == pytest.approx(5.0, rel=1e-9)
    assert compatibility_percent(e[:, 0], e[:, 0] + 0.05) == pytest.approx(5.0, rel=1e-9)


@pytest.mark.parametrize("noise", [0.0, 0.05])
def test_computational_acceleration_compatibility_sees_the_accelerometer_noise(noise):
    """Condition 2 compares what drove the computational floors (floor i's accelerometer on
    the MuJoCo rig) with floor i's true absolute acceleration. Noise-free, the two are the
    same number: exactly 0. With seeded white noise of RMS sigma the difference is that
    noise, so the error is 100 sigma / peak: the RMS of 3001 Gaussian samples scatters by
    1/sqrt(2 N) = 1.3 %, hence 5 % (4 sigma) relative."""
    from sstt_mj.assemble import run
    from sstt_mj.config import RunConfig

    cfg = RunConfig().replace(motion={"duration_s": 3.0, "pga_of": "record"},
                              rig={"kind": "mujoco", "end_stops": False,
                                   "accel_noise_rms_m_s2": noise})
    result = run(cfg)
    H, got = result.histories, result.summary["compatibility_percent"]
    if noise == 0.0:
        assert got["computational_acceleration"] == 0.0
        return
    expected = 100 * noise / np.max(np.abs(H.separation_accel))
    assert got["computational_acceleration"] == pytest.approx(expected, rel=0.05)
    assert not np.array_equal(H.separation_accel, H.computational_base_accel)
