"""The paper case's numbers do not move when the code is reorganised.

The twin with the paper's controlled-mass model (Eqns 3.1/3.2, corrected reading, one-step
lag) on Chi-Chi TCU068-E scaled to 0.5 g. The pinned values are the ones the code gave
before the layout of issue 10 (commit aeacff3); the layout changes no physics, so they must
hold to round-off. 1e-12 relative leaves room for a summation order changed by a removed
duplicate (that moves the 16th digit) and for nothing else: a changed step, coefficient or
sign moves these numbers by far more than 1e-6.

Independent checks of the same physics are elsewhere (exact coupling against the entire
structure in test_coupling.py, Newmark against closed forms in test_newmark.py); this file
is the regression guard the issue asks for.
"""

import pytest

from sstt_mj.assemble import run
from sstt_mj.config import RunConfig

PINNED_TOP_RMS_PERCENT = {"displacement": 4.104829862612799,
                          "velocity": 5.301464707503988,
                          "acceleration": 4.195108928433364}


@pytest.fixture(scope="module")
def paper_case(ground_motions_dir):
    record = ground_motions_dir / "RSN1505_CHICHI_TCU068-E.AT2"
    return run(RunConfig().replace(motion={"file": str(record)})).summary


def test_top_floor_rms_errors_are_todays_to_round_off(paper_case):
    top = paper_case["rms_error_percent"]["top"]
    for quantity, pinned in PINNED_TOP_RMS_PERCENT.items():
        assert top[quantity] == pytest.approx(pinned, rel=1e-12, abs=0), quantity


def test_interface_force_delay_is_todays(paper_case):
    # J1 is a cross-correlation lag on the 1 ms grid refined by a parabola; the README
    # prints it to 0.1 ms
    assert round(paper_case["interface_force"]["J1_ms"], 1) == 26.9


def test_the_run_completes_beyond_the_stroke_only(paper_case):
    """The paper's 52.7 kg mass on the record as it is (no high-pass) asks for metres of
    stroke (4.8 m peak) against the +-78 mm: the run completes, honestly "limits exceeded"
    for the stroke alone (the twin has no end stops); the force never sits at capacity and
    the valve never saturates."""
    assert paper_case["status"] == "limits exceeded"
    assert [e["name"] for e in paper_case["limits_exceeded"]] == ["stroke"]
    assert paper_case["stroke"]["peak_mm"] > 78.0
