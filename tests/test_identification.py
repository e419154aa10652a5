"""White-noise identification of the actuator (controllers.identification, paper Sec. 3.3)."""

import json

import control as ct
import numpy as np
import pytest

from controllers import identification as ident
from sstt_mj.cli import main
from sstt_mj.paper_case import CONTROL_RATE_HZ, plant_tf
from sstt_mj.experimental.actuator import IdentifiedActuator, PistonAtRest

RATE = CONTROL_RATE_HZ


@pytest.fixture(scope="module")
def virtual_test():
    """60 s of 0.5-100 Hz white noise (1 V RMS) into the fixed-base virtual actuator."""
    return ident.white_noise_test(PistonAtRest(IdentifiedActuator(RATE)), 60.0, RATE, seed=0)


def test_virtual_rig_recovers_eqn_3_1(virtual_test):
    """The issue's requirement: the identified model is Eqn 3.1 within 1 dB and 5 deg,
    1 to 80 Hz (checked on a dense grid, not only at the report frequencies)."""
    r = ident.identify(*virtual_test, RATE, orders=(2, 6), lead_samples=0.5)
    assert r["stable"]
    f = np.linspace(1.0, 80.0, 800)
    ratio = r["fit"](2j * np.pi * f) / plant_tf()(2j * np.pi * f)
    assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 1.0
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 5.0
    # with load-cell noise (1 N RMS) it still holds: H1 is unbiased by output noise
    x, y = virtual_test
    y = y + np.random.default_rng(1).normal(0, 1.0, len(y))
    ratio = ident.identify(x, y, RATE, lead_samples=0.5)["fit"](2j * np.pi * f) \
        / plant_tf()(2j * np.pi * f)
    assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 1.0
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 5.0


def test_sk_fit_recovers_a_known_2_6_system_exactly():
    """Noise-free FRF of a known 2/6 system (Eqn 3.1 itself, coefficients over 20 decades):
    SK recovers the coefficients to 1e-6 relative."""
    P = plant_tf()
    f = np.logspace(-0.5, 2.5, 300)
    fit = ident.fit_rational(f, P(2j * np.pi * f), 2, 6)
    np.testing.assert_allclose(fit.num[0][0], P.num[0][0], rtol=1e-6)
    np.testing.assert_allclose(fit.den[0][0], P.den[0][0], rtol=1e-6)


def test_sk_reflects_unstable_poles():
    """An unstable system's FRF is fitted with a stable one of the same gain."""
    G = ct.tf([100.0], [1.0, -2.0, 100.0])
    f = np.logspace(-1, 1.5, 200)
    fit = ident.fit_rational(f, G(2j * np.pi * f), 0, 2)
    assert np.all(np.real(ct.poles(fit)) < 0)
    np.testing.assert_allclose(sorted(np.abs(ct.poles(fit))), [10.0, 10.0], rtol=1e-6)


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_recorded_file_round_trip(virtual_test, tmp_path, suffix):
    x, y = virtual_test
    path = ident.save_record(tmp_path / f"rec{suffix}", x, y)
    direct = ident.identify(x, y, RATE, lead_samples=0.5)
    out = tmp_path / "out"
    assert main(["identify", "--file", str(path), "--rate", str(RATE), "--lead", "0.5",
                 "--out", str(out)]) == 0
    data = json.loads((out / "plant_fit.json").read_text())
    np.testing.assert_allclose(data["num"], direct["fit"].num[0][0], rtol=1e-9)
    np.testing.assert_allclose(data["den"], direct["fit"].den[0][0], rtol=1e-9)
    assert (out / "frf_fit.png").stat().st_size > 10_000
    assert "num =" in (out / "plant_fit.txt").read_text()
    from controllers.force_controller import ForceController
    assert ForceController.load(out / "plant_ss.json").rate_hz == RATE


def test_malformed_files(tmp_path):
    bad = tmp_path / "cols.csv"
    bad.write_text("cmd,force\n" + "1,2\n" * 5000)
    with pytest.raises(ident.IdentificationError, match="missing columns \\['command'\\]"):
        ident.load_record(bad, RATE)
    nan = tmp_path / "nan.csv"
    rows = ["0.1,0.2"] * 5000
    rows[1234] = "nan,0.2"
    nan.write_text("command,force\n" + "\n".join(rows))
    with pytest.raises(ident.IdentificationError, match="command is not finite at sample 1234"):
        ident.load_record(nan, RATE)
    short = tmp_path / "short.npz"
    np.savez(short, command=np.ones(100), force=np.ones(100))
    with pytest.raises(ident.IdentificationError, match="too short"):
        ident.load_record(short, RATE)
    nokey = tmp_path / "nokey.npz"
    np.savez(nokey, command=np.ones(10000))
    with pytest.raises(ident.IdentificationError, match="missing arrays \\['force'\\]"):
        ident.load_record(nokey, RATE)
    text = tmp_path / "text.csv"
    text.write_text("command,force\n" + "1,2\n" * 5000 + "1,abc\n")
    with pytest.raises(ident.IdentificationError, match="text.csv"):
        ident.load_record(text, RATE)


def test_cli_error_exit_code(tmp_path, capsys):
    assert main(["identify", "--file", str(tmp_path / "none.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sstt: error:") and "none.csv" in err and "Traceback" not in err


def test_comparison_with_a_reference_plant_given_as_argument(virtual_test):
    """Without a reference there is no comparison; with one, the errors are the ratio of
    the fit to the reference evaluated directly, and the reference against itself is 0."""
    x, y = virtual_test
    assert "errors_vs_reference" not in ident.identify(x, y, RATE, lead_samples=0.5)
    r = ident.identify(x, y, RATE, lead_samples=0.5, reference=plant_tf())
    for f, e in r["errors_vs_reference"].items():
        ratio = complex(r["fit"](2j * np.pi * f)) / complex(plant_tf()(2j * np.pi * f))
        assert e["gain_error_db"] == pytest.approx(20 * np.log10(abs(ratio)), abs=1e-12)
        assert e["phase_error_deg"] == pytest.approx(np.degrees(np.angle(ratio)), abs=1e-12)
    assert set(r["frf_vs_reference"]) == set(ident.REPORT_FREQUENCIES_HZ)
    same = ident.compare(plant_tf(), plant_tf())
    assert all(v == {"gain_error_db": 0.0, "phase_error_deg": 0.0} for v in same.values())
