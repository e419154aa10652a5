"""The embedded synthetic default record: deterministic, self-contained, playable."""

import builtins
import io
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from scipy import signal

from sstt_mj.units import G
from sstt_mj.motion import synthetic as dm
from sstt_mj.motion.synthetic import DEFAULT_MOTION_NAME, default_motion
from sstt_mj.motion.records import GroundMotion


def test_deterministic_and_cached():
    first = default_motion()
    assert default_motion() is first  # lru_cache: the same immutable object
    fresh = default_motion.__wrapped__()  # bypass the cache: recomputed from the seed
    assert fresh is not first
    np.testing.assert_array_equal(fresh.accel, first.accel)  # bit for bit
    assert fresh == first
    assert isinstance(first, GroundMotion) and not first.accel.flags.writeable
    assert first.name == DEFAULT_MOTION_NAME == "synthetic_cp_19990920"
    assert first.source == "embedded:clough-penzien seed=19990920"


def test_pga_and_duration():
    motion = default_motion()
    assert motion.pga_g == pytest.approx(0.5, rel=1e-12)  # scaling is one multiplication
    assert motion.pga == pytest.approx(0.5 * G, rel=1e-12)
    assert motion.dt == 0.005 and motion.npts == 6001
    assert motion.duration == pytest.approx(30.0, rel=1e-12)


def test_ends_at_rest():
    # H(0) = H'(0) = 0 makes the final velocity and displacement of the filtered,
    # modulated noise vanish; what remains comes from the filter tail cut at 30 s
    # (the envelope is 0.0045 there) and the order-1 baseline correction.  The bounds
    # are 1 cm/s and 1 cm, 2 % and 4 % of the peaks (actual: 0.3 cm/s and 0.2 cm).
    # Modulating a filtered stationary process instead ends at -0.11 m/s and -4.3 m.
    motion = default_motion()
    vel, disp = motion.velocity(), motion.displacement()
    assert abs(vel[-1]) < 0.01
    assert abs(disp[-1]) < 0.01
    demand = motion.table_demand()
    # Peak displacement 0.25 m and velocity 0.47 m/s: the low-frequency content of a
    # Clough-Penzien record with omega_f = 1.5 rad/s.  Stay within 2x of that.
    assert demand["peak_displacement_m"] < 0.5
    assert demand["peak_velocity_m_s"] < 1.0


def test_spectrum_peaks_between_1_and_5_hz():
    motion = default_motion()
    f, psd = signal.welch(motion.accel, fs=1.0 / motion.dt, nperseg=1024)
    # Kanai-Tajimi with omega_g = 15.6 rad/s (2.48 Hz), zeta_g = 0.6, times the
    # Clough-Penzien high-pass: |H|^2 peaks at 2.03 Hz and puts 64 % of its power
    # (up to the 100 Hz Nyquist) in 1-5 Hz.  The Welch estimate of one 30 s record
    # gives 58 %; 45 % leaves room for its scatter but fails for a misplaced filter.
    assert 1.0 <= f[np.argmax(psd)] <= 5.0
    band = (f >= 1.0) & (f <= 5.0)
    assert psd[band].sum() > 0.45 * psd.sum()


def test_needs_no_outside_file(monkeypatch, tmp_path):
    expected = default_motion()

    def forbidden(*args, **kwargs):
        raise AssertionError(f"default_motion read a file: {args!r}")

    for owner, attr in [(builtins, "open"), (io, "open"), (pathlib.Path, "open"),
                        (pathlib.Path, "read_text"), (pathlib.Path, "read_bytes"),
                        (np, "load"), (np, "loadtxt"), (np, "genfromtxt"), (np, "fromfile")]:
        monkeypatch.setattr(owner, attr, forbidden)
    np.testing.assert_array_equal(dm.default_motion.__wrapped__().accel, expected.accel)
    monkeypatch.undo()

    # And in a fresh interpreter, away from the project and with no shared folder.
    code = ("from sstt_mj.motion.synthetic import default_motion as d; m = d(); "
            "print(m.npts, repr(m.pga_g), repr(float(m.accel.sum())))")
    env = {"SSTT_SHARED": str(tmp_path / "none"), "PATH": "/usr/bin:/bin"}
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=120, check=True).stdout.split()
    assert int(out[0]) == 6001
    assert float(out[1]) == pytest.approx(0.5, rel=1e-12)
    assert float(out[2]) == pytest.approx(float(expected.accel.sum()), rel=1e-9, abs=1e-9)
