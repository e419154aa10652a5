"""Every figure sstt_mj writes, as a lab report needs it: a unit in brackets in every axis
label, no configuration key in any text, one length unit per figure, a vector copy (SVG)
beside every PNG whose text holds the same axis labels.

The Figure objects are inspected on their way to the file (``figures.save`` wrapped by
``monkeypatch``); the SVG files are parsed independently of matplotlib."""

import re
import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest

from sstt_mj import assemble
from sstt_mj.config import RunConfig
from sstt_mj.outputs import figures
from sstt_mj.outputs.run_folder import write_run

SVG = "{http://www.w3.org/2000/svg}"


def config_keys() -> set[str]:
    """Every configuration key, dotted (``cms.mass_kg``) and bare when it has a unit
    suffix or an underscore (``mass_kg``, ``stroke_limit_m``)."""
    keys = set()
    for section, fields in RunConfig().to_dict().items():
        for name in (fields if isinstance(fields, dict) else {}):
            keys.add(f"{section}.{name}")
            if "_" in name:
                keys.add(name)
    return keys


KEYS = config_keys()


@pytest.fixture
def captured(monkeypatch):
    """(path, texts) of every figure saved while the test runs: per axes its x and y label,
    title, legend entries and tick labels."""
    out = []
    save = figures.save

    def spy(fig, path):
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        written = save(fig, path)   # laid out and drawn: the layout is final, the ticks set
        canvas = FigureCanvasAgg(fig)   # save closed the figure: a canvas to measure with
        axes = []
        for ax in fig.axes:
            if not ax.get_visible():
                continue
            legend = ax.get_legend()
            axes.append({"x": ax.get_xlabel(), "y": ax.get_ylabel(), "title": ax.get_title(),
                         "legend": [t.get_text() for t in legend.get_texts()] if legend else [],
                         "ticks": [t.get_text() for t in ax.get_xticklabels()
                                   + ax.get_yticklabels()]})
        suptitle = fig._suptitle.get_text() if fig._suptitle else ""
        # the box of everything drawn, after the layout of the draw [inch]
        box = fig.get_tightbbox(canvas.get_renderer())
        out.append((path, axes, suptitle, box))
        return written

    monkeypatch.setattr(figures, "save", spy)
    return out


def assert_margins(ink, name):
    """Nothing cut off at the picture's borders and no more white than the pad: on each side
    the first drawn pixel lies between 0.04 inch (6 px) and 0.2 inch (30 px) from the edge.
    The crop pads the tight box by 0.1 inch (15 px); the box is measured at the figure's own
    dpi, so text drawn at 150 dpi may reach up to 5 px beyond it (hinting: measured 10 px from
    the edge at the least, a right-hand legend's frame), and a box's own blank part (a text's
    descent, a legend below) leaves up to 23 px. Anything cut at a border is ink at 0 px."""
    rows, cols = np.nonzero(ink.any(axis=1))[0], np.nonzero(ink.any(axis=0))[0]
    assert rows.size and cols.size, name
    gaps = {"top": rows[0], "bottom": ink.shape[0] - 1 - rows[-1],
            "left": cols[0], "right": ink.shape[1] - 1 - cols[-1]}
    for side, gap in gaps.items():
        assert 0.04 * figures.PNG_DPI <= gap <= 0.2 * figures.PNG_DPI, (name, side, gaps)


def check(captured, expected_names):
    """The checks of the module docstring on every captured figure."""
    from PIL import Image

    names = {p.name for p, *_ in captured}
    assert names >= set(expected_names), names
    for path, axes, suptitle, box in captured:
        # the PNG is cropped to that box plus 0.1 inch a side, at 150 dpi: nothing drawn
        # (legend, colour bar, title) is cut off. 1.5 %: a constrained layout moves by a
        # few pixels from one draw to the next (measured: 4 px of 650); a box measured
        # before the layout cuts a title or a colour bar off (100 px and more)
        with Image.open(path) as png:
            size = png.size
            ink = (np.asarray(png.convert("RGB")) < 250).any(axis=2)   # not white
        want = ((box.width + 0.2) * figures.PNG_DPI, (box.height + 0.2) * figures.PNG_DPI)
        for got, w in zip(size, want):
            assert abs(got - w) <= max(2.0, 0.015 * w), (path.name, size, want)
        assert_margins(ink, path.name)
        labels = [a[k] for a in axes for k in ("x", "y") if a[k]]
        assert labels, path.name   # a categorical axis (the plan's rows, box groups) has none
        lengths = set()
        for label in labels:
            units = figures.units_of(label)
            assert units, f"{path.name}: axis label {label!r} has no [unit]"
            for u in units:
                lengths |= figures.length_units(u)
        assert len(lengths) <= 1, f"{path.name}: length units {lengths}"
        texts = labels + [suptitle] + [a["title"] for a in axes] + [
            t for a in axes for t in a["legend"] + a["ticks"]]
        for text in texts:
            for key in KEYS:
                assert not re.search(rf"(?<![\w.]){re.escape(key)}(?![\w])", text), \
                    f"{path.name}: configuration key {key!r} in {text!r}"
        svg = path.with_suffix(".svg")
        assert path.stat().st_size > 5000 and svg.stat().st_size > 5000, path.name
        root = ET.parse(svg).getroot()
        in_svg = {}
        for g in root.iter(f"{SVG}g"):
            gid = g.get("id", "")
            if re.fullmatch(r"[xy]label-\d+", gid):
                in_svg[gid] = "".join(g.itertext()).strip()
        for k, a in enumerate(axes):   # the SVG keeps every non-mathtext label as text
            for axis in ("x", "y"):
                if a[axis] and "$" not in a[axis]:
                    assert in_svg.get(f"{axis}label-{k}") == a[axis], (path.name, axis, k)


def test_run_folder_figures(captured, tmp_path):
    """A 1.5 s yielding twin run: its six figures (four, the strong-motion zoom, the loop)."""
    cfg = RunConfig().replace(motion={"duration_s": 1.5, "pga_of": "record"},
                              structure={"yield_drift_m": [0.002, 0, 0, 0, 0, 0]})
    folder = tmp_path / "run"
    write_run(assemble.run(cfg), folder, recording=False)
    expected = ["interface_force.png", "top_floor.png", "stroke.png", "ground_motion.png",
                "strong_motion.png", "hysteresis.png"]
    check(captured, expected)
    for png in folder.glob("*.png"):   # nothing else in the folder lacks its vector copy
        assert png.with_suffix(".svg").exists(), png.name
    assert sorted(p.name for p in folder.glob("*.png")) == sorted(expected)


def test_force_test_figures(captured, tmp_path):
    from sstt_mj.lab.force_test import figure, interaction_figure, run_force_test

    res = run_force_test(duration_s=1.0, steady_from_s=0.5)
    figure(res, tmp_path / "force_test.png")
    interaction_figure({("hydraulic", "fixed"): res, ("hydraulic", "free"): res},
                       tmp_path / "interaction.png", window_s=0.3)
    check(captured, ["force_test.png", "interaction.png"])


def test_frequency_response_figures(captured, tmp_path):
    """The rig's FRF (``sstt rig-frf``) and the identification's fit (``sstt identify``),
    on the paper's plant Eqn 3.1 as every curve (the labels are what is checked)."""
    from sstt_mj import paper_case as paper
    from sstt_mj.cli.identify import _figure
    from sstt_mj.lab.frf import figure

    f = np.linspace(0.0, 100.0, 401)
    H = paper.plant_tf()(2j * np.pi * f)
    figure({"f": f, "H": H, "T": H, "Td": H, "coherence": np.ones_like(f)},
           tmp_path / "rig_frf.png")
    _figure({"f": f, "H": H, "band": (f > 1) & (f < 40), "fit": paper.plant_tf()},
            tmp_path / "frf_fit.png")
    check(captured, ["rig_frf.png", "frf_fit.png"])


def test_design_bode_figure(captured, tmp_path):
    """``sstt design``'s Bode plot goes through the same writer (PNG and SVG)."""
    from sstt_mj.cli import main

    assert main(["design", "--out", str(tmp_path / "design")]) == 0
    check(captured, ["bode.png"])
    assert (tmp_path / "design" / "bode.svg").exists()


def test_sweep_maps(captured, tmp_path):
    """Maps over two configuration keys and the box plots: the axes read in words."""
    from sstt_mj.sweep.maps import make_boxplots, make_maps

    rows = []
    for k, (m, d) in enumerate([(m, d) for m in (20.0, 30.0) for d in (0, 1)]):
        rows.append({"cms.mass_kg": m, "interface.delay_steps": d, "status": "ok",
                     "top_rms_disp_pct": 4.0 + k, "top_rms_vel_pct": 5.0, "top_rms_acc_pct": 4.0,
                     "J1_ms": 1.0, "J2_pct": 2.0, "J3_pct": 3.0, "stroke_peak_mm": 60.0 + k,
                     "stroke_limit_mm": 78.0, "force_clamped_samples": 0, "draw": k % 2,
                     "compensator.kind": "none" if k < 2 else "polynomial"})
    table = tmp_path / "results.parquet"
    pd.DataFrame(rows).to_parquet(table)
    make_maps(table, tmp_path, "cms.mass_kg", "interface.delay_steps")
    make_boxplots(table, tmp_path, ["compensator.kind"])
    check(captured, ["map_rms.png", "map_stroke.png", "box_metrics.png"])


def test_plan_figure(captured, tmp_path):
    """``plan.png`` with a remedy: its legend names the change in words and units."""
    from sstt_mj.plan import Demand, Measured, Plan, Remedy, plan_figure

    cfg = RunConfig()
    rows = [Demand("controlled mass", "stroke", "cms.stroke_limit_m", 0.12, 0.078, "mm", 1e3),
            Demand("table", "velocity", "table.velocity_m_s", 0.5, 1.0, "m/s")]
    cut = [Demand("controlled mass", "stroke", "cms.stroke_limit_m", 0.07, 0.078, "mm", 1e3),
           Demand("table", "velocity", "table.velocity_m_s", 0.4, 1.0, "m/s")]
    plan = Plan(cfg, 0.1, Measured("as configured", cfg, rows, "ok", {}, 1.0),
                [Remedy("corner", {"motion.highpass_hz": 1.6}, True,
                        Measured("high-pass", cfg, cut, "ok", {}, 1.0), 3)], 2.0, 4)
    plan_figure(plan, tmp_path / "plan.png")
    check(captured, ["plan.png"])
    (_, axes, _, _), = captured
    assert any("high-pass corner 1.6 Hz" in t for t in axes[0]["legend"])


def test_label_table_and_window():
    assert figures.axis_label("cms.mass_kg") == "controlled mass [kg]"
    assert figures.axis_label("rig.some_new_length_m") == "rig some new length [mm]"
    assert figures.axis_scale("rig.some_new_length_m") == 1e3
    assert figures.length_units("mm/s$^2$") == {"mm"} and not figures.length_units("ms")
    # a stationary sine: Arias intensity grows linearly, so 5-95 % is 0.5-9.5 s of 10 s
    # (to the half period over which a^2 is not yet averaged: 0.05 s at 10 Hz)
    t = np.linspace(0.0, 10.0, 100001)
    t5, t95 = figures.arias_window(t, np.sin(2 * np.pi * 10 * t))
    assert abs(t5 - 0.5) < 0.05 and abs(t95 - 9.5) < 0.05


def _figure_with_outside_legend(where, layout=None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(6, 4), sharex=True, layout=layout)
    t = np.linspace(0.0, 10.0, 500)
    for k, ax in enumerate(axes):
        ax.plot(t, np.sin(t + k), label="a rather long legend entry for the first curve")
        ax.plot(t, np.cos(t + k), label="second [mm]")
        ax.set_ylabel(f"displacement {k} [mm]")
    axes[-1].set_xlabel("time [s]")
    if layout == "constrained":
        fig.colorbar(axes[0].scatter(t[:5], t[:5], c=t[:5]), ax=axes, label="colour [-]")
    figures.legend_outside(axes[0], where)
    return fig


@pytest.mark.parametrize("where,layout", [("right", None), ("below", None),
                                          ("below", "constrained")])
def test_saved_legend_inside_and_one_draw_per_file(tmp_path, where, layout):
    """``figures.save`` on a figure whose legend lies outside its axes (beside, below; with a
    colour bar and a constrained layout): the legend, measured at the PNG's 150 dpi, lies
    inside the PNG with its frame drawn there, nothing touches the borders, and each file is
    one draw (matplotlib's ``savefig`` draws a figure that keeps a layout engine twice: this
    fails if ``_layout_once`` no longer removes the engine)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from PIL import Image

    fig = _figure_with_outside_legend(where, layout)
    draws = []
    draw = Figure.draw

    def counting(self, renderer):
        draws.append(type(renderer).__name__)
        return draw(self, renderer)

    Figure.draw = counting
    try:
        figures.save(fig, tmp_path / "f.png")
    finally:
        Figure.draw = draw
    assert sorted(draws) == ["MixedModeRenderer", "RendererAgg"], draws
    assert fig.get_layout_engine() is None
    with Image.open(tmp_path / "f.png") as png:
        width, height = png.size
        ink = (np.asarray(png.convert("RGB")) < 250).any(axis=2)
    assert_margins(ink, where)
    # the crop: the tight box at the figure's dpi plus 0.1 inch; the legend at 150 dpi
    box = fig.get_tightbbox(FigureCanvasAgg(fig).get_renderer()).padded(0.1)   # [inch]
    fig.set_dpi(figures.PNG_DPI)
    leg = fig.axes[0].get_legend().get_window_extent(FigureCanvasAgg(fig).get_renderer())
    x0, x1 = leg.x0 - box.x0 * figures.PNG_DPI, leg.x1 - box.x0 * figures.PNG_DPI
    y0, y1 = (height - (leg.y1 - box.y0 * figures.PNG_DPI),
              height - (leg.y0 - box.y0 * figures.PNG_DPI))   # PNG rows count from the top
    assert 0 < x0 < x1 < width and 0 < y0 < y1 < height, ((x0, x1, y0, y1), (width, height))
    i0, i1, j0, j1 = int(y0) + 2, int(y1) - 2, int(x0) + 2, int(x1) - 2
    assert ink[i0:i1, j0:j1].mean() > 0.02, "no legend drawn where it was placed"


def test_layout_is_the_one_savefig_drew():
    """``_layout_once`` lays a figure out as ``fig.tight_layout()`` does (its measuring once
    per axes changes nothing), and a constrained figure as ``draw_without_rendering`` then
    the PNG's ``savefig`` at 150 dpi did: the same Axes positions, as drawn, to 1e-12 of the
    figure (the same arithmetic in the same order: equal but for rounding)."""
    import matplotlib.pyplot as plt

    for layout in (None, "constrained"):
        ours, theirs = (_figure_with_outside_legend("below", layout) for _ in range(2))
        figures._layout_once(ours)
        ours.draw_without_rendering()   # no engine left: places a colour bar, lays out nothing
        if layout is None:
            theirs.tight_layout()
        else:
            theirs.draw_without_rendering()
            theirs.set_dpi(figures.PNG_DPI)
            theirs.draw_without_rendering()
        for a, b in zip(ours.axes, theirs.axes):
            assert np.allclose(a.get_position().bounds, b.get_position().bounds,
                               rtol=0, atol=1e-12), layout
        plt.close(ours)
        plt.close(theirs)
