"""A yielding run's folder: hysteresis.png (one panel per yielding story, test and entire
structure), named in report.md, its loops enclosing the summary's dissipated energy; the
replay holds the loops; a linear run has no hysteresis.png."""

import matplotlib.image
import numpy as np
import pytest

from sstt_mj import assemble
from sstt_mj.config import RunConfig
from sstt_mj.outputs import plots
from sstt_mj.outputs.files import load_histories, load_summary
from sstt_mj.outputs.hysteresis import loop_area, story_loops
from sstt_mj.outputs.run_folder import write_run

YIELD_DRIFT = 0.002   # story 1 yields at 2 mm: peak ductility 4.7 in the test over 3 s


@pytest.fixture(scope="module")
def yielding(tmp_path_factory):
    """The 3 s twin run with story 1 yielding; the plotted lines of hysteresis.png are
    captured on their way to the file (the figure is saved through plots._save)."""
    folder = tmp_path_factory.mktemp("hyst") / "run"
    cfg = RunConfig().replace(structure={"yield_drift_m": [YIELD_DRIFT, 0, 0, 0, 0, 0]},
                              motion={"duration_s": 3.0, "pga_of": "record"})
    assert cfg.rig.kind == "twin"
    result = assemble.run(cfg)
    captured = {}
    save = plots._save

    def spy(fig, path):
        if path.name == "hysteresis.png":
            captured["axes"] = [[(line.get_label(), np.asarray(line.get_xdata(), float),
                                  np.asarray(line.get_ydata(), float))
                                 for line in ax.get_lines() if not line.get_label().startswith("_")]
                                for ax in fig.axes]
            captured["titles"] = [ax.get_title() for ax in fig.axes]
        return save(fig, path)

    plots._save = spy
    try:
        write_run(result, folder)
    finally:
        plots._save = save
    return result, folder, captured


def test_folder_has_the_figure_and_the_report_names_it(yielding):
    result, folder, captured = yielding
    assert result.summary["yielding"]["stories"] == [1]
    assert result.summary["yielding"]["peak_ductility"][0] > 2   # it has yielded
    img = matplotlib.image.imread(folder / "hysteresis.png")
    assert img.shape[0] > 200 and img.shape[1] > 200
    rgb = img[..., :3]
    # not blank: many non-white pixels, and the two series' colours are there
    assert np.mean(np.any(rgb < 0.9, axis=-1)) > 0.01
    assert np.std(rgb) > 0.05
    assert "](hysteresis.png)" in (folder / "report.md").read_text()
    assert not [p for p in folder.iterdir() if p.name.startswith(".")]   # atomic writes
    (ax,) = captured["axes"]
    assert [label for label, _, _ in ax] == ["entire structure", "substructured test"]
    y = load_summary(folder)["yielding"]
    title = captured["titles"][0]
    assert f"peak ductility {y['peak_ductility'][0]:.2f}" in title
    assert f"dissipated energy {y['hysteretic_energy_j'][0]:.4g} J" in title


def test_plotted_loop_encloses_the_summary_energy(yielding):
    """The plotted loop (drift [mm], force [kN]: kN mm = J) integrated by the trapezoid
    over its samples is the work done on the spring: the dissipated (hysteretic) energy
    plus what the post-yield spring alpha k0 x still stores at the end. That part is
    alpha k0 x dx, linear in x, which the trapezoid integrates exactly to
    alpha k0 (x_N^2 - x_0^2) / 2. The summary integrates the hysteretic force h(z) over the
    same drift samples with the same z (story_hysteresis), so what is left is round-off
    (the mm/kN scaling and summing 3000 terms: measured 2e-16 relative); rel 1e-9 is far
    above it and far below any real difference (a sample set off by one, a missing elastic
    term: 1e-3 to 10 %)."""
    result, folder, captured = yielding
    y = load_summary(folder)["yielding"]
    p = assemble.building_from(result.config).yielding[0]
    k0 = result.summary["structure"]["story_stiffness_n_per_m"][0]
    h = load_histories(folder)
    lines = {label: (x, f) for label, x, f in captured["axes"][0]}
    for label, key, u in (("substructured test", "hysteretic_energy_j", h["u"]),
                          ("entire structure", "entire_hysteretic_energy_j", h["entire_u"])):
        x_mm, f_kn = lines[label]
        np.testing.assert_allclose(x_mm, u[:, 0] * 1e3, rtol=0, atol=1e-15)  # from u
        x = x_mm / 1e3
        stored = 0.5 * p.post_yield_ratio * k0 * (x[-1] ** 2 - x[0] ** 2)
        area = loop_area(x_mm, f_kn)   # kN mm = J
        assert y[key][0] > 0.5
        assert area - stored == pytest.approx(y[key][0], rel=1e-9), label
        assert stored < 0.5 * area   # the loop is mostly dissipation


def test_replay_holds_the_hysteresis_series(yielding):
    rc = pytest.importorskip("rerun.chunk")
    result, folder, _ = yielding
    h = load_histories(folder)
    data = {}
    for chunk in rc.RrdReader(str(folder / "recording.rrd")).store().stream():
        rb = chunk.to_record_batch()
        ent = data.setdefault(chunk.entity_path, {})
        for name in rb.schema.names:
            if not name.startswith("rerun.controls"):
                ent.setdefault(name, []).extend(rb.column(name).to_pylist())
    (loop,) = story_loops(result.config, h["u"], h["entire_u"])
    for key, name in (("test", "substructured"), ("entire", "entire")):
        drift = np.array([v[0] for v in
                          data[f"/hysteresis/story1/drift_mm/{name}"]["Scalars:scalars"]])
        force = np.array([v[0] for v in
                          data[f"/hysteresis/story1/force_kn/{name}"]["Scalars:scalars"]])
        assert len(drift) == len(force) == len(h["t"])
        np.testing.assert_array_equal(drift, loop[key]["drift"] * 1e3)
        np.testing.assert_array_equal(force, loop[key]["force"] / 1e3)
        strip = data[f"/hysteresis_loop/story1/{name}"]
        (points,) = strip["LineStrips2D:strips"][0]
        assert len(points) == len(h["t"])
        # float32 in the strip: ductility to 1e-6 relative
        np.testing.assert_allclose(np.array(points)[:, 0],
                                   loop[key]["drift"] / YIELD_DRIFT, rtol=0, atol=1e-5)
    # the per-story series are not mistaken for the linear run's list
    assert "/hysteresis/story2/drift_mm/entire" not in data


def test_linear_run_has_no_hysteresis_figure(tmp_path):
    result = assemble.run(RunConfig().replace(motion={"duration_s": 1.0, "pga_of": "record"}))
    assert "yielding" not in result.summary
    write_run(result, tmp_path, recording=False)
    assert not (tmp_path / "hysteresis.png").exists()
    assert "hysteresis.png" not in (tmp_path / "report.md").read_text()
