"""Ground-motion readers and processing, checked against the real PEER records in
../shared/ground_motions (values from its README) and against closed forms."""

import re
from pathlib import Path

import numpy as np
import pytest

from sstt_mj.units import G
from sstt_mj.motion.records import (
    GroundMotion,
    GroundMotionError,
    load_motion,
    read_at2,
    read_csv,
    read_two_column,
)

# The README table: file, dt (s), NPTS, PGA (g, rounded to 4 decimals), sign of the
# peak sample, time of the peak (s).
README_RECORDS = [
    ("RSN1505_CHICHI_TCU068-E.AT2", 0.005, 18000, 0.5117, +1, 35.180),
    ("RSN1505_CHICHI_TCU068-N.AT2", 0.005, 18000, 0.3709, -1, 35.220),
    ("RSN1546_CHICHI_TCU122-N.AT2", 0.005, 18000, 0.2609, -1, 40.540),
    ("RSN6_IMPVALL.I_I-ELC180-hor1.AT2", 0.01, 5372, 0.2808, -1, 2.180),
    ("RSN1106_KOBE_KJM000.AT2", 0.02, 7500, 0.8342, -1, 8.520),
    ("RSN1086_NORTHR_SYL360.AT2", 0.02, 2000, 0.8434, +1, 4.200),
]
CHICHI = "RSN1505_CHICHI_TCU068-E.AT2"


def at2_text(values_g, *, dt=0.01, npts=None, line3="ACCELERATION TIME SERIES IN UNITS OF G",
             line4=None, newline="\n"):
    """A small NGA-West2 style AT2 file: 4 header lines, then 5 values per line."""
    npts = len(values_g) if npts is None else npts
    line4 = f"NPTS={npts:7d}, DT={dt:9.4f} SEC," if line4 is None else line4
    lines = ["PEER NGA STRONG MOTION DATABASE RECORD", "Test Event, 1/1/2000, STA, 90", line3, line4]
    tokens = [v if isinstance(v, str) else f"{v:15.7E}" for v in values_g]
    lines += ["".join(f"{tok:>15}" for tok in tokens[i:i + 5]) for i in range(0, len(tokens), 5)]
    return newline.join(lines) + newline


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode("latin-1"))
    return path


def expect_error(path: Path, line: int | None, *fragments: str, reader=read_at2, **kwargs):
    """The reader must raise GroundMotionError naming the file, the line and the cause."""
    with pytest.raises(GroundMotionError) as info:
        reader(path, **kwargs)
    message = str(info.value)
    assert path.name in message
    if line is not None:
        assert re.search(rf"\bline {line}\b", message), message
    for fragment in fragments:
        assert fragment.lower() in message.lower(), message
    return message


SMALL = [0.01 * np.sin(0.3 * k) for k in range(23)]  # 23 values: 4 full lines and 3 left over


# --- the six real records ------------------------------------------------------------
@pytest.mark.parametrize("fname, dt, npts, pga_g, sign, t_peak", README_RECORDS)
def test_real_records_match_readme(ground_motions_dir, fname, dt, npts, pga_g, sign, t_peak):
    motion = read_at2(ground_motions_dir / fname)
    assert motion.npts == npts
    assert motion.dt == pytest.approx(dt, rel=1e-12)  # ".0050" parses to the float 0.005
    assert abs(motion.pga_g - pga_g) <= 5e-5  # the README rounds to 4 decimals
    k = int(np.argmax(np.abs(motion.accel)))
    assert k * motion.dt == pytest.approx(t_peak, abs=1e-9)  # the peak sample itself
    assert np.sign(motion.accel[k]) == sign
    assert motion.name == Path(fname).stem
    assert motion.accel.dtype == np.float64 and not motion.accel.flags.writeable
    assert motion.duration == pytest.approx((npts - 1) * dt, rel=1e-12)
    assert load_motion(ground_motions_dir / fname) == motion


def test_crlf_record_parses(ground_motions_dir):
    path = ground_motions_dir / "RSN1546_CHICHI_TCU122-N.AT2"
    assert b"\r\n" in path.read_bytes()[:200]  # really the CRLF variant
    motion = read_at2(path)
    assert motion.npts == 18000
    assert motion.description == "Chi-Chi Taiwan, 9/20/1999, TCU122, N"  # no stray "\r"


def test_header_variants_in_real_files(ground_motions_dir):
    kobe = (ground_motions_dir / "RSN1106_KOBE_KJM000.AT2").read_text().splitlines()[3]
    sylmar = (ground_motions_dir / "RSN1086_NORTHR_SYL360.AT2").read_text().splitlines()[3]
    assert "NPTS =" in kobe and " ," in kobe  # spaces around "=" and before commas
    assert not sylmar.rstrip().endswith(",")  # no trailing comma
    assert read_at2(ground_motions_dir / "RSN1106_KOBE_KJM000.AT2").dt == pytest.approx(0.02)
    assert read_at2(ground_motions_dir / "RSN1086_NORTHR_SYL360.AT2").npts == 2000


# --- malformed AT2 files made from the head of a real record --------------------------
def real_head(ground_motions_dir, n_data_lines, npts_text=None):
    lines = (ground_motions_dir / CHICHI).read_text().splitlines()[: 4 + n_data_lines]
    if npts_text is not None:
        lines[3] = lines[3].replace("NPTS=  18000", npts_text)
    return "\n".join(lines) + "\n"


def test_truncated_file(ground_motions_dir, tmp_path):
    path = write(tmp_path, "trunc.AT2", real_head(ground_motions_dir, 100))
    expect_error(path, 104, "truncated", "18000", "500")  # last data line is 4 + 100


def test_more_values_than_npts(ground_motions_dir, tmp_path):
    path = write(tmp_path, "long.AT2", real_head(ground_motions_dir, 100, "NPTS=    493"))
    # Line L holds values 5(L-5)+1 .. 5(L-4), so value 494 is on line 103.
    expect_error(path, 103, "more values", "493")


def test_real_head_with_matching_npts_parses(ground_motions_dir, tmp_path):
    path = write(tmp_path, "head.AT2", real_head(ground_motions_dir, 100, "NPTS=    500"))
    full = read_at2(ground_motions_dir / CHICHI)
    np.testing.assert_array_equal(read_at2(path).accel, full.accel[:500])


@pytest.mark.parametrize("token", ["NaN", "inf", "-Infinity"])
def test_non_finite_value(tmp_path, token):
    values = list(SMALL)
    values[12] = token  # value 13 is on data line 3, i.e. file line 7
    path = write(tmp_path, "nan.AT2", at2_text(values))
    expect_error(path, 7, "non-finite", token)


def test_non_numeric_token(tmp_path):
    values = list(SMALL)
    values[21] = "abc"  # value 22 is on data line 5, file line 9
    path = write(tmp_path, "text.AT2", at2_text(values))
    expect_error(path, 9, "non-numeric", "'abc'")


@pytest.mark.parametrize("dt_text", [".0000", "-.0050"])
def test_dt_not_positive(tmp_path, dt_text):
    path = write(tmp_path, "dt.AT2", at2_text(SMALL, line4=f"NPTS=     23, DT=   {dt_text} SEC,"))
    expect_error(path, 4, "DT", "> 0")


@pytest.mark.parametrize("quantity", ["VELOCITY TIME SERIES IN UNITS OF CM/SEC",
                                      "DISPLACEMENT TIME SERIES IN UNITS OF CM"])
def test_velocity_or_displacement_header(tmp_path, quantity):
    path = write(tmp_path, "RSN_X.VT2", at2_text(SMALL, line3=quantity))
    expect_error(path, 3, "units that cannot be acceleration")
    expect_error(path, 3, "cannot be acceleration", reader=load_motion)  # .VT2 goes to read_at2


def test_acceleration_not_in_g(tmp_path):
    path = write(tmp_path, "cms.AT2", at2_text(SMALL, line3="ACCELERATION IN UNITS OF CM/S/S"))
    expect_error(path, 3, "UNITS OF G")


def test_missing_npts_line(tmp_path):
    path = write(tmp_path, "nonpts.AT2", at2_text(SMALL, line4="   .1234E-02   .2345E-02"))
    expect_error(path, 4, "NPTS and DT not found")


def test_missing_header_line(tmp_path):
    path = write(tmp_path, "short.AT2", "PEER NGA STRONG MOTION DATABASE RECORD\nTest, 1/1/2000\n")
    expect_error(path, 3, "missing header line")


@pytest.mark.parametrize("line3, line4", [
    # NGA-West1 style (pystrata's NIS090.AT2): numbers first.
    ("ACCELERATION TIME HISTORY IN UNITS OF G", "  23    0.0100    NPTS, DT"),
    # Filter information after DT (NGA-West2 RSN1063_NORTHR_RRS228.AT2).
    (None, "NPTS=     23, DT=   .0100 SEC,   0 POLE @    30.00000 HZ,  -5 POLE @      .05000"),
    (None, "NPTS=     23, DT=   .0100 SEC"),  # no trailing comma
    (None, "NPTS =     23 , DT =   .0100 SEC ,"),  # spaces around "=" and before commas
])
def test_header_styles(tmp_path, line3, line4):
    text = at2_text(SMALL, line3=line3 or "ACCELERATION TIME SERIES IN UNITS OF G", line4=line4)
    for newline in ("\n", "\r\n"):
        motion = read_at2(write(tmp_path, "style.at2", text.replace("\n", newline)))
        assert motion.npts == 23 and motion.dt == 0.01
        # Values are written with 8 significant digits: relative rounding <= 5e-8.
        np.testing.assert_allclose(motion.accel, np.array(SMALL) * G, rtol=1e-7, atol=1e-12)


def test_missing_file(tmp_path):
    for reader in (load_motion, read_at2, read_two_column, read_csv):
        with pytest.raises(GroundMotionError, match="nothere.AT2: file not found"):
            reader(tmp_path / "nothere.AT2")


# --- two-column and CSV readers ------------------------------------------------------
DT = 0.01
T_COL = np.arange(301) * DT
A_COL = 0.3 * np.sin(2 * np.pi * 1.3 * T_COL)  # in the file's units


def column_text(t=T_COL, a=A_COL, sep="  ", header=None):
    rows = [header] if header else []
    rows += [f"{ti:.10f}{sep}{ai:.12e}" for ti, ai in zip(t, a)]
    return "# synthetic test record\n# time  accel\n" + "\n".join(rows) + "\n"


@pytest.mark.parametrize("units, factor", [("g", G), ("m/s2", 1.0), ("cm/s2", 0.01), ("mm/s2", 1e-3)])
def test_two_column_round_trip(tmp_path, units, factor):
    motion = read_two_column(write(tmp_path, "rec.txt", column_text()), units=units)
    assert motion.npts == 301 and motion.dt == pytest.approx(DT, rel=1e-12)
    # 13 significant digits in the file: relative rounding 5e-13.
    np.testing.assert_allclose(motion.accel, A_COL * factor, rtol=1e-11, atol=1e-14)


def test_two_column_time_checks(tmp_path):
    t = T_COL.copy()
    t[150] += 1e-7 * DT  # 0.1 x the 1e-6 relative tolerance: accepted
    assert read_two_column(write(tmp_path, "ok.txt", column_text(t))).npts == 301
    t[150] = T_COL[150] + 1e-4 * DT  # 100 x the tolerance; data row 151 is file line 153
    expect_error(write(tmp_path, "nonuni.txt", column_text(t)), 153, "non-uniform",
                 reader=read_two_column)
    t = T_COL.copy()
    t[10] = t[9]  # repeated time, row 11 = file line 13
    expect_error(write(tmp_path, "dup.txt", column_text(t)), 13, "strictly increasing",
                 reader=read_two_column)


def test_two_column_bad_lines(tmp_path):
    lines = column_text().splitlines()
    lines[7] += "  3.0"  # three columns on file line 8
    expect_error(write(tmp_path, "three.txt", "\n".join(lines)), 8, "expected 2 columns",
                 reader=read_two_column)
    lines = column_text().splitlines()
    lines[20] = "0.18 x1"
    expect_error(write(tmp_path, "tok.txt", "\n".join(lines)), 21, "non-numeric", "'x1'",
                 reader=read_two_column)


@pytest.mark.parametrize("units", ["m", "cm/s", "m/s", "furlongs"])
def test_bad_units(tmp_path, units):
    path = write(tmp_path, "rec.txt", column_text())
    expect_error(path, None, "cannot be acceleration", reader=read_two_column, units=units)
    expect_error(path, None, "cannot be acceleration", reader=read_csv, units=units)


@pytest.mark.parametrize("header, factor", [
    ("time,accel_g", G),
    ("time_s,acc [m/s2]", 1.0),
    ("t,acc (cm/s^2)", 0.01),
    ("time [s],acc mm/s2", 1e-3),  # units as the last word
    ("Time (sec),Acceleration (gal)", 0.01),
])
def test_csv_round_trip_and_header_units(tmp_path, header, factor):
    path = write(tmp_path, "rec.csv", column_text(sep=",", header=header))
    motion = read_csv(path)
    np.testing.assert_allclose(motion.accel, A_COL * factor, rtol=1e-11, atol=1e-14)
    assert load_motion(path) == motion


@pytest.mark.parametrize("header", [None, "time,ground_accel", "t,a"])
def test_csv_units_are_never_assumed(tmp_path, header):
    """Issue 14: a CSV file that names no units used to be read as g; now the units come
    from the header or the caller, and the same file reads with units given."""
    path = write(tmp_path, "rec.csv", column_text(sep=",", header=header))
    expect_error(path, None, "not assumed", reader=read_csv)
    expect_error(path, None, "not assumed", reader=load_motion)
    np.testing.assert_allclose(read_csv(path, units="g").accel, A_COL * G, rtol=1e-11)


def test_csv_explicit_units_win_and_header_checked(tmp_path):
    path = write(tmp_path, "rec.csv", column_text(sep=",", header="time,accel_g"))
    np.testing.assert_allclose(read_csv(path, units="m/s2").accel, A_COL, rtol=1e-11)
    bad = write(tmp_path, "vel.csv", column_text(sep=",", header="time,vel [m/s]"))
    expect_error(bad, None, "'m/s' cannot be acceleration", reader=read_csv)
    lines = column_text(sep=",", header="time,accel").splitlines()
    lines[40] = "0.37,1.0,2.0"
    expect_error(write(tmp_path, "cols.csv", "\n".join(lines)), 41, "expected 2 columns",
                 reader=read_csv)


def test_load_motion_dispatch(tmp_path):
    txt = write(tmp_path, "rec.dat", column_text())
    assert load_motion(txt, units="cm/s2").accel == pytest.approx(A_COL * 0.01)
    at2 = write(tmp_path, "rec.at2", at2_text(SMALL))
    assert load_motion(at2).npts == 23
    expect_error(at2, None, "AT2 files are in g", reader=load_motion, units="m/s2")


# --- the GroundMotion object -----------------------------------------------------------
def sine_motion(amplitude=2.0, freq=1.0, dt=0.001, duration=5.0):
    t = np.arange(int(round(duration / dt)) + 1) * dt
    return GroundMotion("sine", dt, amplitude * np.sin(2 * np.pi * freq * t), "test")


@pytest.mark.parametrize("dt, accel", [
    (0.0, [0.0, 1.0]), (-0.01, [0.0, 1.0]), (float("nan"), [0.0, 1.0]),
    (0.01, [1.0]), (0.01, [[0.0, 1.0]]), (0.01, [0.0, float("nan")]), (0.01, ["a", "b"]),
])
def test_invalid_motion(dt, accel):
    with pytest.raises(GroundMotionError):
        GroundMotion("bad", dt, accel, "test")


def test_motion_is_immutable_copy():
    raw = np.array([0.0, 1.0, -2.0])
    motion = GroundMotion("m", 0.01, raw, "test")
    raw[1] = 99.0
    assert motion.accel[1] == 1.0
    with pytest.raises(ValueError):
        motion.accel[0] = 1.0
    assert motion.npts == 3 and motion.duration == pytest.approx(0.02)
    np.testing.assert_allclose(motion.time, [0.0, 0.01, 0.02])
    assert motion.pga == 2.0 and motion.pga_g == pytest.approx(2.0 / G)


def test_scaling(ground_motions_dir):
    chichi = read_at2(ground_motions_dir / CHICHI)
    scaled, factor = chichi.scaled_to_pga(0.5)
    assert scaled.pga_g == pytest.approx(0.5, rel=1e-12)  # one rounding of a product
    assert factor == pytest.approx(0.5 / 0.5117, abs=1e-4)  # README: 0.977
    np.testing.assert_allclose(scaled.accel, chichi.accel * factor, rtol=1e-15)
    np.testing.assert_array_equal(chichi.scaled(2.0).accel, 2.0 * chichi.accel)
    for bad in (0.0, -0.5, float("inf")):
        with pytest.raises(GroundMotionError):
            chichi.scaled_to_pga(bad)
    with pytest.raises(GroundMotionError, match="all zeros"):
        GroundMotion("zero", 0.01, np.zeros(10), "test").scaled_to_pga(0.5)


def test_resample_keeps_original_samples(ground_motions_dir):
    chichi = read_at2(ground_motions_dir / CHICHI).trimmed(20.0)
    fine = chichi.resampled(0.001)  # 5 steps per sample
    assert fine.npts == 5 * (chichi.npts - 1) + 1 and fine.duration == pytest.approx(chichi.duration)
    # k*0.001 and j*0.005 differ by at most an ulp of t, so the values agree to ~1e-12 m/s^2.
    np.testing.assert_allclose(fine.accel[::5], chichi.accel, rtol=0, atol=1e-9)
    assert chichi.resampled(chichi.dt) is chichi


def test_resample_linear_ramp_is_exact():
    ramp = GroundMotion("ramp", 0.01, 0.7 * np.arange(101) * 0.01 - 0.2, "test")  # 1 s
    out = ramp.resampled(0.0013)  # does not divide 1 s: last sample at 769 * 0.0013 = 0.9997 s
    assert out.npts == 770
    # Linear interpolation reproduces a linear function to rounding (~1e-16 m/s^2).
    np.testing.assert_allclose(out.accel, 0.7 * out.time - 0.2, rtol=0, atol=1e-13)


def test_trimmed():
    motion = sine_motion(duration=5.0)
    assert motion.trimmed(2.0).npts == 2001 and motion.trimmed(10.0) is motion
    with pytest.raises(GroundMotionError):
        motion.trimmed(0.0)


def test_baseline_removes_constant_offset():
    # Base record whose velocity v0 = sin^2(pi t/T) cos(4 pi t/T) ends at rest and has,
    # in the continuum, zero mean and zero linear trend (it is even about T/2 and the
    # mean integral vanishes), so a correct order-1 fit finds only the added offset.
    T, dt, c = 20.0, 0.002, 0.05
    t = np.arange(int(round(T / dt)) + 1) * dt
    p = np.pi / T
    a0 = p * np.sin(2 * p * t) * np.cos(4 * p * t) - 4 * p * np.sin(p * t) ** 2 * np.sin(4 * p * t)
    motion = GroundMotion("offset", dt, a0 + c, "test")
    assert motion.velocity()[-1] == pytest.approx(c * T, rel=1e-6)  # 1 m/s of drift before
    corrected = motion.baseline_corrected(1)
    vel = corrected.velocity()
    # Trapezoid error of v0 is ~dt^2 max|a0'|/12 ~ 1e-7 m/s; 1e-5 m/s leaves margin.
    assert abs(vel[-1]) < 1e-5
    slope = np.polynomial.polynomial.polyfit(t, vel, 1)[1]
    assert abs(slope) < 1e-10  # exact by construction: the fit removed the whole slope
    np.testing.assert_allclose(corrected.accel, a0, atol=1e-6)


def test_baseline_is_exact_on_real_record(ground_motions_dir):
    chichi = read_at2(ground_motions_dir / CHICHI)
    t = chichi.time
    # An order-n correction removes any acceleration polynomial of degree n-1 exactly;
    # only rounding remains (~1e-13 m/s^2 against a 5 m/s^2 peak).
    for order, drift in ((1, 0.03 + 0 * t), (2, 0.03 - 0.001 * t), (3, 0.01 + 2e-5 * t**2)):
        a = chichi.baseline_corrected(order).accel
        b = GroundMotion("d", chichi.dt, chichi.accel + drift, "t").baseline_corrected(order).accel
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(chichi.baseline_corrected(0).accel, chichi.accel)
    for bad in (-1, 4, 1.5):
        with pytest.raises(GroundMotionError):
            chichi.baseline_corrected(bad)


def test_highpass_removes_low_keeps_high():
    dt = 0.01
    t = np.arange(20001) * dt  # 200 s: ten periods of the 0.05 Hz sine
    low, high = np.sin(2 * np.pi * 0.05 * t), np.sin(2 * np.pi * 5.0 * t)
    out = GroundMotion("mix", dt, low + high, "test").highpassed(0.5, order=4)
    inner = (t > 40) & (t < 160)  # away from the edge transients (a few corner periods)
    # Forward-backward order-4 Butterworth: gain (f/fc)^8/(1+(f/fc)^8), i.e. 1e-8 at
    # 0.05 Hz and 1 - 1e-8 at 5 Hz, zero phase.  1 % is the required accuracy.
    assert np.max(np.abs(out.accel[inner] - high[inner])) < 0.01
    only_low = GroundMotion("low", dt, low, "test").highpassed(0.5)
    assert np.max(np.abs(only_low.accel[inner])) < 0.01
    for bad in (0.0, -1.0, 50.0, 60.0):  # Nyquist is 50 Hz
        with pytest.raises(GroundMotionError, match="corner"):
            only_low.highpassed(bad)


def test_velocity_displacement_closed_form():
    A, f, dt = 2.0, 1.0, 0.001
    w = 2 * np.pi * f
    motion = sine_motion(A, f, dt, 5.0)
    t, T = motion.time, motion.duration
    v_exact = A / w * (1 - np.cos(w * t))
    d_exact = A / w * (t - np.sin(w * t) / w)
    # Euler-Maclaurin: the trapezoid rule errs by dt^2/12 (f'(t) - f'(0)), so the
    # velocity error is <= dt^2 A w / 6 and the displacement error <= T dt^2 A w / 6 +
    # dt^2 A / 6.  A rectangle rule (error ~ dt A) would fail by three orders.
    v_tol = dt**2 * A * w / 6
    d_tol = T * v_tol + dt**2 * A / 6
    np.testing.assert_allclose(motion.velocity(), v_exact, rtol=0, atol=1.5 * v_tol)
    np.testing.assert_allclose(motion.displacement(), d_exact, rtol=0, atol=1.5 * d_tol)
    demand = motion.table_demand()
    assert set(demand) == {"peak_accel_m_s2", "peak_velocity_m_s", "peak_displacement_m",
                           "displacement_range_m"}
    assert demand["peak_accel_m_s2"] == pytest.approx(A, rel=1e-12)  # t = 0.25 s is a sample
    assert demand["peak_velocity_m_s"] == pytest.approx(2 * A / w, abs=1.5 * v_tol)
    d_end = A / w * (T - np.sin(w * T) / w)  # v >= 0: d is monotonic, min 0 at t = 0
    assert demand["peak_displacement_m"] == pytest.approx(d_end, abs=1.5 * d_tol)
    assert demand["displacement_range_m"] == pytest.approx(d_end, abs=1.5 * d_tol)
