"""report.md says when the hydraulic actuator left its physical range (saturated spool,
clipped pressures, piston outside the cylinder), and says nothing when it did not."""

from sstt_mj.assemble import run
from sstt_mj.config import RunConfig
from sstt_mj.outputs.report import warnings


def test_hydraulic_limits_reach_the_report():
    cfg = RunConfig().replace(motion={"duration_s": 1.0, "pga_of": "record"})
    summary = run(cfg).summary
    assert not [w for w in warnings(cfg, summary) if "hydraulic" in w]
    summary["actuator"] = {"model": "HydraulicActuator", "clamped_samples": 3,
                           "spool_saturated_samples": 2, "out_of_stroke_samples": 0}
    found = [w for w in warnings(cfg, summary) if "hydraulic" in w]
    assert len(found) == 2
    assert any("spool" in w and "2 samples" in w for w in found)
    assert any("pressure" in w and "3 samples" in w for w in found)
