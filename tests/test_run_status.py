"""A run is never called ok when it failed (issue 14, item 3).

Each case here ended "ok" before: a 99-step run whose floors left the range (checked only
every 100 steps and never at the end), a run whose force sat at capacity (347 samples)
for longer than a stated share. The checks are against the histories themselves (the
first step beyond the limit, the counted samples), not against the code's own verdict.
"""

import json

import numpy as np
import pytest

from sstt_mj import assemble
from sstt_mj.cli import main
from sstt_mj.config import RunConfig
from sstt_mj.coupling.loop import UnstableRunError
from sstt_mj.outputs import status
from sstt_mj.outputs.report import warnings
from sstt_mj.outputs.summary import summary_table

# dt = 100 ms with average acceleration (no Newmark limit) and the one-step lag: the
# coupled response grows by orders of magnitude within 99 steps (183 m at the end before;
# the every-100-steps check never ran)
UNCLAMPED = {"interface": {"command_limit_v": 0.0}}
"""The valve command without its default clamp (500 V), as these force-capacity cases were
measured: the clamp would keep the force loop off its capacity."""
COARSE = {"integration": {"dt_s": 0.1, "beta": 0.25}, "motion": {"duration_s": 9.9, "pga_of": "record"}}
FITS = {"motion": {"duration_s": 3.0, "pga_of": "record", "highpass_hz": 0.5}, "cms": {"mass_kg": 140.0}}
"""A test that fits the rig: 9.7 mm of stroke, no sample at capacity."""


def test_a_short_diverging_run_is_stopped_at_the_first_step_beyond_the_limit():
    cfg = RunConfig().replace(interface={"model": "ideal"}, **COARSE)
    with pytest.raises(UnstableRunError, match="peak floor displacement"):
        assemble.run(cfg)
    r = assemble.run(cfg, keep_unstable=True)
    s, u = r.summary, r.histories.u
    limit = cfg.integration.divergence_limit_m
    peaks = np.max(np.abs(u), axis=1)
    assert s["status"] == status.UNSTABLE and len(u) < 100    # shorter than a window
    # checked every step: the last row recorded is the first beyond the limit
    assert peaks[-1] > limit and np.all(peaks[:-1] <= limit)
    assert s["unstable_at_s"] == pytest.approx(r.histories.t[-1])


def test_a_short_run_held_at_force_capacity_is_unstable():
    """The paper's controlled mass on the same coarse step: the actuator sits at its
    capacity for 363 of the 396 physics samples (the saturated limit cycle of an unstable
    force loop, which the clamp keeps bounded); the last, short window is checked."""
    r = assemble.run(RunConfig().replace(**COARSE, **UNCLAMPED), keep_unstable=True)
    s = r.summary
    assert s["status"] == status.UNSTABLE and "force capacity" in s["reason"]
    physics = len(r.histories.force_fast) - 1
    capacity = RunConfig().actuator.force_capacity_n
    at_capacity = np.count_nonzero(np.abs(r.histories.force_fast) >= capacity * (1 - 1e-12))
    assert s["actuator"]["clamped_samples"] == at_capacity > physics // 2


def test_the_end_check_finds_a_non_finite_value_anywhere():
    """A value no per-step check looks at (a floor velocity) made NaN after the run:
    the end check refuses the histories, at the first bad step."""
    cfg = RunConfig().replace(**FITS)
    building = assemble.building_from(cfg)
    motion, _ = assemble.prepare_motion(cfg)
    ag = assemble.physics_samples(motion, cfg.integration.dt_s, cfg.integration.substeps)
    loop = assemble.build_loop(cfg, building)
    H = loop.run(ag, cfg.integration.dt_s)
    N = len(H.t) - 1
    loop.steps.end(H, N)        # the run as it is passes
    H.v[1234, 2] = np.nan
    with pytest.raises(UnstableRunError, match="non-finite") as exc:
        loop.steps.end(H, N)
    assert exc.value.steps == 1234 and exc.value.time_s == pytest.approx(H.t[1234])


def test_a_run_inside_every_limit_is_ok():
    r = assemble.run(RunConfig().replace(**FITS))
    s = r.summary
    assert s["status"] == status.OK and s["limits_exceeded"] == []
    assert np.max(np.abs(r.histories.stroke)) < RunConfig().cms.stroke_limit_m
    assert "force_clamped_samples" not in s["controller"]   # one counter, in "actuator"


def test_added_delay_at_force_capacity_is_limits_exceeded(tmp_path, capsys):
    """`--added-delay 0.02 --duration 1.299`: 347 samples at force capacity (6.7 % of 5180,
    above the stated 1 %) and the stroke far beyond +-78 mm. Exit 0, 1 with --strict;
    named in summary.json, report.md and on stdout."""
    unclamped = tmp_path / "unclamped.toml"   # as measured: no valve clamp (UNCLAMPED), the
    unclamped.write_text("[interface]\ncommand_limit_v = 0.0\n"   # record scaled whole
                         '[motion]\npga_of = "record"\n')
    args = ["run", "--config", str(unclamped), "--added-delay", "0.02", "--duration",
            "1.299", "--quiet", "--no-recording"]
    assert main(args + ["--out", str(tmp_path / "a")]) == 0
    printed = capsys.readouterr().out
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert s["status"] == status.LIMITS_EXCEEDED
    named = {e["name"]: e for e in s["limits_exceeded"]}
    assert set(named) == {"stroke", "force capacity"}
    with np.load(tmp_path / "a" / "histories.npz") as h:
        capacity = RunConfig().actuator.force_capacity_n
        at_capacity = np.count_nonzero(np.abs(h["force_fast"]) >= capacity * (1 - 1e-12))
        physics = len(h["force_fast"]) - 1
        beyond = np.count_nonzero(np.abs(h["stroke"]) >= RunConfig().cms.stroke_limit_m)
    assert named["force capacity"]["number"] == at_capacity == 347
    assert at_capacity > assemble.FORCE_CAPACITY_SHARE * physics
    assert named["stroke"]["number"] == beyond > 0
    assert "limits exceeded" in printed and "force capacity" in printed
    report = (tmp_path / "a" / "report.md").read_text()
    assert "limits exceeded" in report and "force capacity" in report and "stroke" in report
    assert main(args + ["--out", str(tmp_path / "b"), "--strict"]) == status.EXIT_STRICT


def test_the_summary_table_and_report_say_the_status():
    cfg = RunConfig().replace(motion={"duration_s": 5.0, "pga_of": "record"})
    s = assemble.run(cfg).summary        # the unfiltered motion: 264 mm of stroke
    assert s["status"] == status.LIMITS_EXCEEDED
    assert "LIMITS EXCEEDED: stroke" in summary_table(s)
    assert any(w.startswith("**Status: limits exceeded.**") for w in warnings(cfg, s))
