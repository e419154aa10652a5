"""sstt plan (sstt_mj.plan): the test's demands against independent computations, and the
named corner and mass re-run to show they really bring the stroke inside."""

import json

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from sstt_mj import assemble
from sstt_mj.config import ConfigError, RunConfig
from sstt_mj.metrics import rms_error_percent
from sstt_mj.plan import corner_grid, demands, make_plan, mass_grid, plan_text
from sstt_mj.structure.entire import entire_response

SHORT = RunConfig().replace(motion={"duration_s": 6.0, "pga_of": "record"})
"""The paper case on the first 6 s of the embedded motion: already outside +-78 mm."""


@pytest.fixture(scope="module")
def short_plan():
    return make_plan(SHORT)


def _exact_double_integral(a, h):
    """Velocity and displacement of the piecewise-linear acceleration ``a`` (exact, unlike
    the trapezoidal rule applied to the velocity)."""
    v, d = np.zeros_like(a), np.zeros_like(a)
    for n in range(len(a) - 1):
        v[n + 1] = v[n] + h * (a[n] + a[n + 1]) / 2
        d[n + 1] = d[n] + h * v[n] + h * h * (2 * a[n] + a[n + 1]) / 6
    return v, d


def test_demands_against_independent_computations(short_plan):
    c = short_plan.configured
    r = assemble.run(SHORT, keep_unstable=True)          # a direct run of the same test
    H = r.histories
    # the stroke reported is the direct run's peak stroke, bit for bit
    assert c.demand("cms.stroke_limit_m").demand == float(np.max(np.abs(H.stroke)))
    assert c.demand("cms.stroke_limit_m").demand * 1e3 == pytest.approx(
        r.summary["stroke"]["peak_mm"], rel=1e-15)
    # the table's displacement: the record integrated twice (scipy's trapezoid) and, as a
    # second, different integrator, exactly for the piecewise-linear record; the two differ
    # by the trapezoid's O((w h)^2 / 12) on the velocity, ~1e-4 at 1 Hz and h = 5 ms
    motion, _ = assemble.prepare_motion(SHORT)
    disp = cumulative_trapezoid(cumulative_trapezoid(motion.accel, dx=motion.dt, initial=0),
                                dx=motion.dt, initial=0)
    table = c.demand("table.stroke_m").demand
    assert table == pytest.approx(np.max(np.abs(disp)), rel=1e-12)
    _, exact = _exact_double_integral(motion.accel, motion.dt)
    assert table == pytest.approx(np.max(np.abs(exact)), rel=1e-3)
    # the record's samples (5 ms) lie on the 1 ms grid, and linear interpolation between
    # them never exceeds them: the table's peak acceleration is the record's, exactly
    assert c.demand("table.acceleration_m_s2").demand == float(np.max(np.abs(motion.accel)))
    # the drive force: platen times acceleration plus the specimen's base shear by
    # momentum; the base shear independently as story 1's spring and dashpot force on the
    # table (Newmark keeps equilibrium at every step: equal to round-off)
    building = assemble.building_from(SHORT)
    k1, c1 = building.stiffnesses[0], building.dashpots[0]
    story1 = -(k1 * H.u[:, 0] + c1 * H.v[:, 0])
    drive = SHORT.rig.table_mass_kg * H.table_accel + story1
    assert c.demand("table.force_n").demand == pytest.approx(np.max(np.abs(drive)),
                                                             rel=1e-9)
    assert c.demand("table.payload_kg").demand == pytest.approx(2 * 35.0 + 52.7)
    # the actuator's peak force and the oil flow (piston area times the stroke rate)
    assert c.demand("actuator.force_capacity_n").demand == float(np.max(np.abs(H.force_fast)))
    params = assemble.hydraulic_parameters(SHORT)
    v = c.demand("cms.velocity").demand
    assert c.demand("cms.flow").demand == pytest.approx(params.piston_area_m2 * v, rel=1e-15)
    # the stroke rate against the largest finite difference of the stroke (within the
    # central difference's averaging over two steps: a few per cent)
    assert v == pytest.approx(np.max(np.abs(np.diff(H.stroke))) / SHORT.integration.dt_s,
                              rel=0.05)
    assert c.demand("cms.velocity").limit == pytest.approx(params.max_velocity_m_s)


def test_the_named_corner_and_mass_bring_the_stroke_inside(short_plan):
    p = short_plan
    assert not p.feasible
    assert "Infeasible as configured" in plan_text(p)
    corner, mass = p.remedy("corner"), p.remedy("mass")
    assert corner.found and mass.found
    f = corner.changes["motion.highpass_hz"]
    m = mass.changes["cms.mass_kg"]
    limit = SHORT.cms.stroke_limit_m * (1 - p.margin)
    # re-run each named value from scratch: the stroke is inside 90 % of +-78 mm
    for cfg in (SHORT.replace(motion={"highpass_hz": f}), SHORT.replace(cms={"mass_kg": m})):
        stroke = np.max(np.abs(assemble.run(cfg, keep_unstable=True).histories.stroke))
        assert stroke <= limit
    # the table's stroke is inside with the corner too
    assert corner.measured.demand("table.stroke_m").ratio <= 1 - p.margin
    # the search is tight: one grid step less mass is outside
    grid = mass_grid(SHORT.cms.mass_kg, 140.0)
    k = grid.index(m)
    if k > 0:
        less = assemble.run(SHORT.replace(cms={"mass_kg": grid[k - 1]}), keep_unstable=True)
        assert np.max(np.abs(less.histories.stroke)) > limit
    assert SHORT.cms.mass_kg < m <= 140.0
    # the cost of the corner: the filtered entire structure against the original one,
    # recomputed here
    b = assemble.building_from(SHORT)
    dt = SHORT.integration.dt_s
    tops = []
    for cfg in (SHORT, SHORT.replace(motion={"highpass_hz": f})):
        motion, _ = assemble.prepare_motion(cfg)
        ag = assemble.physics_samples(motion, dt, SHORT.integration.substeps)[::4]
        E = entire_response(b, ag, dt)
        tops.append(np.column_stack([E.u[:, -1], E.v[:, -1], E.a_abs[:, -1]]))
    e = rms_error_percent(tops[0], tops[1])
    cost = corner.cost["entire_filtered_vs_original"]
    assert [cost["displacement"], cost["velocity"], cost["acceleration"]] == \
        pytest.approx(e.tolist(), rel=1e-12)
    assert corner.cost["test_vs_entire_filtered"] == corner.measured.top_rms
    # the mass warns that Eqn 3.1 was identified with 52.7 kg
    assert "52.7 kg" in mass.note and "identif" in mass.note


def test_a_feasible_test_needs_no_remedy():
    p = make_plan(RunConfig().replace(motion={"duration_s": 2.0, "pga_of": "record", "target_pga_g": 0.02}))
    assert p.feasible and p.remedies == [] and p.runs == 1
    assert plan_text(p).startswith("**Feasible**")


def test_grids():
    g = corner_grid(0.05, 2.5)
    assert g[0] == 0.051 and g[-1] == 2.5 and 1.3 in g and all(np.diff(g) > 0)
    assert mass_grid(52.7, 140.0)[:2] == [53.0, 54.0] and mass_grid(52.7, 140.0)[-1] == 140.0
    assert mass_grid(200.0, 140.0)[0] == 199.0 and mass_grid(200.0, 140.0)[-1] == 140.0
    with pytest.raises(ConfigError, match="margin"):
        make_plan(SHORT, margin=1.5)


def test_the_table_limits_are_configuration():
    cfg = SHORT.replace(table={"stroke_m": 0.5})
    assert RunConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ConfigError, match="table.force_n"):
        RunConfig().replace(table={"force_n": 0.0})
    r = assemble.run(cfg)
    rows = demands(cfg, r.histories, r.summary["motion"]["table_demand"])
    row = next(d for d in rows if d.key == "table.stroke_m")
    assert row.limit == 0.5 and not row.assumed
    assert next(d for d in rows if d.key == "cms.stroke_limit_m").limit == 0.078


def test_sstt_plan_command(tmp_path, capsys):
    from sstt_mj.cli import main

    out = tmp_path / "plan"
    assert main(["plan", "--duration", "3", "--no-remedies", "--out", str(out),
                 "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "Infeasible as configured" in printed and "+-78 mm" in printed
    assert {p.name for p in out.iterdir()} >= {"plan.md", "plan.json", "plan.png",
                                               "config.toml"}
    data = json.loads((out / "plan.json").read_text())
    assert data["feasible"] is False
    assert main(["plan", "--duration", "3", "--no-remedies", "--out", str(out), "--quiet",
                 "--strict", "--overwrite"]) == 1
    capsys.readouterr()
    assert main(["plan", "--margin", "2", "--out", str(out), "--quiet", "--overwrite"]) == 2
    assert "sstt: error: plan margin" in capsys.readouterr().err


def test_every_report_has_the_plan_section(tmp_path):
    from sstt_mj.outputs.run_folder import write_run

    cfg = RunConfig().replace(motion={"duration_s": 2.0, "pga_of": "record"})
    write_run(assemble.run(cfg), tmp_path, recording=False)
    text = (tmp_path / "report.md").read_text()
    assert "## What the test demands of the table and of the controlled mass" in text
    assert "sstt plan --config config.toml" in text


@pytest.mark.slow
def test_the_paper_case_on_tcu068(ground_motions_dir):
    """Done-when of the plan: TCU068-E at 0.5 g is infeasible on +-78 mm and the plan names
    a corner and a mass-and-corner that make it feasible, with their costs."""
    cfg = RunConfig().replace(motion={
        "file": str(ground_motions_dir / "RSN1505_CHICHI_TCU068-E.AT2")})
    p = make_plan(cfg)
    assert not p.feasible
    assert p.configured.demand("cms.stroke_limit_m").demand > 1.0       # metres
    corner, both = p.remedy("corner"), p.remedy("both")
    assert corner.found and both.found
    for r in (corner, both):
        assert r.measured.demand("cms.stroke_limit_m").ratio <= 0.9
        assert np.isfinite(r.cost["entire_filtered_vs_original"]["displacement"])
