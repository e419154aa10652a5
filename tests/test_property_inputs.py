"""Property-based tests (hypothesis) of what sstt_mj reads from a user: the ground-motion
readers (AT2, two-column, CSV) and the configuration loader.

The properties: a reader returns a record whose samples are exactly the file's numbers
times the unit's factor, or raises GroundMotionError, never another exception; the CSV
reader accepts a header exactly when its columns are time and an acceleration in known
units (an oracle built from the header's parts); a configuration file with random values
for random keys is either a RunConfig or a ConfigError. Short runs (40-100 examples, no
deadline, no example database in the checkout).
"""

import math
import string

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sstt_mj import assemble
from sstt_mj.config import ConfigError, RunConfig
from sstt_mj.motion.records import (GroundMotion, GroundMotionError, load_motion, read_at2,
                                    read_csv, read_two_column)
from sstt_mj.units import G

SETTINGS = dict(deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

finite = st.floats(min_value=-50.0, max_value=50.0, allow_nan=False, allow_infinity=False)
steps = st.sampled_from([0.001, 0.002, 0.005, 0.01, 0.02, 0.025, 0.1])


def write(tmp_path, name, text) -> "Path":  # noqa: F821
    path = tmp_path / name
    path.write_bytes(text.encode("latin-1", "replace") if isinstance(text, str) else text)
    return path


# ---- AT2 -------------------------------------------------------------------------------
@settings(max_examples=50, **SETTINGS)
@given(values=st.lists(finite, min_size=2, max_size=40), dt=steps,
       per_line=st.integers(1, 8), style=st.sampled_from(["{:15.7E}", "{!r}", "{:.10g}"]),
       header=st.sampled_from(["NPTS={n:7d}, DT={dt:9.4f} SEC,", "NPTS={n}, DT={dt}",
                               "{n}    {dt}    NPTS, DT"]),
       crlf=st.booleans())
def test_at2_round_trip(tmp_path, values, dt, per_line, style, header, crlf):
    tokens = [style.format(v) for v in values]
    body = [" ".join(tokens[i:i + per_line]) for i in range(0, len(tokens), per_line)]
    lines = ["TITLE", "Event, 1/1/2000, STA, 90", "ACCELERATION TIME SERIES IN UNITS OF G",
             header.format(n=len(values), dt=dt)] + body
    path = write(tmp_path, "rec.AT2", ("\r\n" if crlf else "\n").join(lines) + "\n")
    motion = read_at2(path)
    assert motion.npts == len(values) and motion.dt == pytest.approx(dt, rel=1e-12)
    # Exactly the file's numbers (as Python parses them) times G.
    np.testing.assert_array_equal(motion.accel, np.array([float(t) for t in tokens]) * G)


junk_token = st.one_of(
    st.sampled_from(["1_000", "nan", "inf", "-inf", "1e400", "1e300", "0x10", "1,0", "--1",
                     "1e", "", "NPTS=", "1.0.0", "\x00", "\xff"]),
    finite.map(repr), st.integers(-10**30, 10**30).map(str),
    st.text(alphabet=string.printable, max_size=8))


@settings(max_examples=80, **SETTINGS)
@given(line3=st.sampled_from(["ACCELERATION TIME SERIES IN UNITS OF G",
                              "VELOCITY IN CM/S", "acceleration in units of g", "", "G"]),
       npts=junk_token, dt=junk_token, sep=st.sampled_from([", ", ",", " ", "  ,"]),
       body=st.lists(st.lists(junk_token, max_size=6), max_size=12),
       cut=st.integers(0, 6))
def test_at2_fuzz_is_a_record_or_a_ground_motion_error(tmp_path, line3, npts, dt, sep, body,
                                                       cut):
    lines = ["T", "E", line3, f"NPTS={npts}{sep}DT={dt} SEC"] + [" ".join(r) for r in body]
    path = write(tmp_path, "f.AT2", "\n".join(lines[: max(len(lines) - cut, 0)]))
    try:
        motion = read_at2(path)
    except GroundMotionError as exc:
        assert str(path) in str(exc)
        return
    assert isinstance(motion, GroundMotion) and motion.npts == int(npts)
    assert np.all(np.isfinite(motion.accel)) and math.isfinite(motion.dt) and motion.dt > 0


@settings(max_examples=40, **SETTINGS)
@given(data=st.binary(max_size=400), suffix=st.sampled_from([".AT2", ".txt", ".csv", ".dat"]),
       units=st.sampled_from([None, "g", "m/s2", "furlongs"]))
def test_any_bytes_are_a_record_or_a_ground_motion_error(tmp_path, data, suffix, units):
    path = write(tmp_path, "f" + suffix, data)
    try:
        motion = load_motion(path, units=units)
    except GroundMotionError:
        return
    assert motion.npts >= 2 and np.all(np.isfinite(motion.accel))


# ---- two-column ---------------------------------------------------------------------------
@settings(max_examples=40, **SETTINGS)
@given(values=st.lists(finite, min_size=2, max_size=60), dt=steps,
       t0=st.sampled_from([0.0, 1.0, 12.5]),
       units=st.sampled_from([("g", G), ("m/s2", 1.0), ("cm/s2", 1e-2), ("mm/s2", 1e-3),
                              ("gal", 1e-2)]),
       sep=st.sampled_from([" ", "\t", "   "]), comment=st.booleans())
def test_two_column_round_trip(tmp_path, values, dt, t0, units, sep, comment):
    rows = [f"{t0 + k * dt!r}{sep}{v!r}" + ("  # c" if comment else "")
            for k, v in enumerate(values)]
    path = write(tmp_path, "rec.txt", ("# header\n" if comment else "") + "\n".join(rows))
    motion = read_two_column(path, units=units[0])
    assert motion.npts == len(values)
    assert motion.dt == pytest.approx(dt, rel=1e-6)  # the mean step of rounded times
    np.testing.assert_array_equal(motion.accel, np.array(values) * units[1])


@settings(max_examples=50, **SETTINGS)
@given(rows=st.lists(st.lists(junk_token, min_size=0, max_size=3), max_size=30),
       units=st.sampled_from(["g", "m/s2"]))
def test_two_column_fuzz(tmp_path, rows, units):
    path = write(tmp_path, "f.txt", "\n".join(" ".join(r) for r in rows))
    try:
        motion = read_two_column(path, units=units)
    except GroundMotionError as exc:
        assert str(path) in str(exc)
        return
    assert motion.npts >= 2 and np.all(np.isfinite(motion.accel)) and motion.dt > 0


# ---- CSV: the header oracle -----------------------------------------------------------------
ACCEL_UNITS = {"g": G, "m/s2": 1.0, "cm/s2": 1e-2, "mm/s2": 1e-3, "gal": 1e-2, "m/s^2": 1.0,
               "cm/s/s": 1e-2}
OTHER_UNITS = ["in", "m/s", "cm", "s", "furlong", "mm"]
TIME_OK = ["t", "time", "time_s", "time [s]", "Time (sec)", "t (s)"]
TIME_BAD = ["time [ms]", "x", "velocity", "sample"]
ACCEL_WORDS = ["a", "acc", "accel", "acceleration", "ground_accel", "Acceleration"]
OTHER_WORDS = ["velocity", "vel", "disp", "displacement", "force", "x"]
FORMS = ["_{u}", " [{u}]", " ({u})", " {u}", "[{u}]"]


@settings(max_examples=80, **SETTINGS)
@given(time=st.sampled_from(TIME_OK + TIME_BAD),
       word=st.sampled_from(ACCEL_WORDS + OTHER_WORDS),
       unit=st.sampled_from([None] + list(ACCEL_UNITS) + OTHER_UNITS),
       form=st.sampled_from(FORMS),
       given_units=st.sampled_from([None, "g", "m/s2", "cm/s2"]),
       values=st.lists(finite, min_size=2, max_size=20), dt=steps)
def test_csv_header_oracle(tmp_path, time, word, unit, form, given_units, values, dt):
    name = word if unit is None else word + form.format(u=unit)
    rows = "\n".join(f"{k * dt!r},{v!r}" for k, v in enumerate(values))
    path = write(tmp_path, "rec.csv", f"{time},{name}\n{rows}\n")
    accepted = (time in TIME_OK and word in ACCEL_WORDS and unit not in OTHER_UNITS
                and (unit is not None or given_units is not None))
    try:
        motion = read_csv(path, units=given_units)
    except GroundMotionError as exc:
        assert not accepted, f"refused {time!r},{name!r} (units={given_units!r}): {exc}"
        assert str(path) in str(exc)
        return
    assert accepted, f"accepted {time!r},{name!r} (units={given_units!r})"
    factor = ACCEL_UNITS[given_units or unit]  # the caller's units win over the header's
    np.testing.assert_array_equal(motion.accel, np.array(values) * factor)


# ---- the configuration loader ----------------------------------------------------------------
def config_keys():
    """Every (section, TOML key) of a configuration file, the tables included."""
    keys = [(sec, key) for sec, values in RunConfig().to_dict().items() for key in values]
    return sorted(set(keys) | {("actuator", "hydraulic"), ("controller", "arguments")})


KEYS = config_keys()
scalar = st.one_of(
    st.booleans(), st.integers(-2**63, 2**63 - 1), st.integers(-5, 5000),
    st.floats(allow_nan=True, allow_infinity=True), st.floats(-10, 10),
    st.sampled_from(["", ".", "..", "/", "~", "~nosuchuser/x", "x\x00y", "a.toml", "cms",
                     "twin", "mujoco", "hydraulic", "ideal", "servo", "story", "rayleigh",
                     "tustin", "zoh", "none", "polynomial", "mount", "newmark", "opensees",
                     "m:f", "x.py:f", "\xe9", "-1"]),
    st.text(max_size=12))
value = st.one_of(scalar, st.lists(scalar, max_size=7),
                  st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=8),
                  st.dictionaries(st.sampled_from(["bulk_modulus_pa", "gain", "x", "k"]),
                                  scalar, max_size=3))


DEFAULTS = RunConfig().to_dict()


def typed(key):
    """Values of the key's own type (near and far from its default), or any value."""
    sec, name = key
    default = DEFAULTS.get(sec, {}).get(name)
    if isinstance(default, bool):
        own = st.booleans()
    elif isinstance(default, int):
        own = st.one_of(st.integers(-3, 3 * max(abs(default), 2)), st.integers(-2**63, 2**63 - 1),
                        st.sampled_from([default, default + 1, -1, 0, 10**6]))
    elif isinstance(default, float):
        own = st.one_of(st.floats(allow_nan=False), st.sampled_from([0.0, -0.0, 1e-300, 1e300]),
                        st.floats(0.0, 4.0 * max(abs(default), 1.0)).map(float))
    elif isinstance(default, list):
        own = st.lists(st.floats(-1e6, 1e6), max_size=9)
    else:
        own = scalar
    return st.tuples(st.just(key), st.one_of(own, own, value))


@settings(max_examples=100, **SETTINGS)
@given(assignments=st.lists(st.sampled_from(KEYS).flatmap(typed), min_size=1, max_size=4))
def test_random_configuration_is_a_run_config_or_a_config_error(tmp_path, assignments):
    data: dict = {}
    for (sec, key), v in assignments:
        data.setdefault(sec, {})[key] = v
    try:
        text = tomli_w.dumps(data)
    except (TypeError, ValueError):  # not representable in TOML (a NUL key, mixed types)
        return
    path = tmp_path / "cfg dir" / "config.toml"
    path.parent.mkdir(exist_ok=True)
    path.write_text(text, encoding="utf-8")
    try:
        cfg = RunConfig.load(path)
    except ConfigError as exc:
        assert str(path) in str(exc), exc  # the whole path, then the key
        return
    assert isinstance(cfg, RunConfig)
    try:  # the controller an accepted configuration names can be built (cheap)
        assemble.build_controller(cfg)
    except ConfigError:
        pass
    # What was accepted survives its own file: the run folder's config.toml.
    assert RunConfig.load(cfg.save(tmp_path / "again.toml")) == cfg


@settings(max_examples=40, **SETTINGS)
@given(data=st.binary(max_size=300))
def test_any_bytes_as_a_configuration_file(tmp_path, data):
    path = tmp_path / "config.toml"
    path.write_bytes(data)
    try:
        RunConfig.load(path)
    except ConfigError as exc:
        assert str(path) in str(exc)
