"""The 90 s paper case on the real Chi-Chi record (slow: run with `make test-all`)."""

import numpy as np
import pytest

from sstt_mj import assemble
from sstt_mj.config import RunConfig

pytestmark = pytest.mark.slow


@pytest.fixture
def chichi(ground_motions_dir):
    return str(ground_motions_dir / "RSN1505_CHICHI_TCU068-E.AT2")


def test_exact_coupling_reproduces_the_entire_structure_over_90_s(chichi):
    """Round-off stays round-off over 90 000 steps (1e-9 of the peak)."""
    r = assemble.run(RunConfig().replace(motion={"file": chichi},
                                           interface={"model": "ideal", "delay_steps": 0}))
    H, E = r.histories, r.entire
    assert H.t[-1] == pytest.approx(90.0, abs=0.01)
    assert np.max(np.abs(H.u - E.u)) < 1e-9 * np.max(np.abs(E.u))
    assert r.scale_factor == pytest.approx(0.5 / 0.5117, rel=1e-3)


def test_paper_cms_case_is_stable_and_of_the_papers_order(chichi):
    """The paper reports 9.59 / 10.08 / 9.64 % for an unnamed Chi-Chi station; on TCU068-E
    the corrected controller must stay stable and within a factor 5 of those figures; the
    CMS lag must show as a J1 delay between 10 and 50 ms (the loop's phase at 2.5 Hz
    corresponds to ~26 ms)."""
    s = assemble.run(RunConfig().replace(motion={"file": chichi})).summary
    top = s["rms_error_percent"]["top"]
    for q, paper in (("displacement", 9.59), ("velocity", 10.08), ("acceleration", 9.64)):
        assert paper / 5 < top[q] < paper * 5, (q, top[q])
    assert 10 < s["interface_force"]["J1_ms"] < 50


def test_feedforward_compensation_on_the_mujoco_rig_reaches_one_percent(chichi):
    """Issue goal: top-floor RMS errors under 1 % on TCU068-E at 0.5 g. The virtual rig's
    actuator is Eqn 3.1 itself, so the model-based inverse is exact but for the 4 kHz
    discretisation and the base-shear predictor (measured ~0.05 %); 1 % is the goal."""
    cfg = RunConfig().replace(motion={"file": chichi}, compensator={"kind": "feedforward"},
                              rig={"kind": "mujoco", "end_stops": False})
    s = assemble.run(cfg).summary
    for q, v in s["rms_error_percent"]["top"].items():
        assert v < 1.0, (q, v)
    assert s["rig"]["mujoco_warnings"] == {} or not any(s["rig"]["mujoco_warnings"].values())
