"""Figures for a lab report: how every figure of sstt_mj is saved, labelled and zoomed.

:func:`save`
    Writes a figure as PNG (150 dpi) and, beside it, the same figure as SVG (text kept as
    text, so a report's editor can restyle it), each atomically, with whatever lies outside
    the axes (legends, colour bars) inside the picture; closes the figure. Every figure
    writer of the package saves through it (``figures.save(fig, path)``, looked up on this
    module at the call, so a test can wrap it to inspect the Figure objects).
:data:`CONFIG_LABELS`, :func:`axis_label`, :func:`axis_scale`
    A configuration key (``cms.mass_kg``) as an axis label with its unit
    (``controlled mass [kg]``), and the factor from the key's unit to the label's (lengths
    are shown in mm, as every figure of a run: one length unit per figure).
:func:`setting_text`
    A setting (key and value) in words, for a legend.
:func:`legend_outside`
    A legend beside or below the axes, clear of the data.
:func:`arias_window`
    The 5-95 % Arias-intensity window of a ground motion: the strong motion a zoomed figure
    shows.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from sstt_mj.outputs.files import atomic_path

PNG_DPI = 150
PNG_COMPRESS_LEVEL = 3   # zlib level: 3 encodes in 0.7 of the time of PIL's 6, files 11 % larger
PAD_INCH = 0.1   # white margin around the tight box of what is drawn [inch]
VECTOR_SUFFIX = ".svg"
LENGTH_UNIT = "mm"

CONFIG_LABELS = {  # key -> (words, unit shown, factor from the key's unit to the shown one)
    "structure.floors": ("number of floors", "-", 1.0),
    "structure.split_floor": ("split floor i", "-", 1.0),
    "structure.floor_mass_kg": ("floor mass", "kg", 1.0),
    "structure.first_frequency_hz": ("first natural frequency", "Hz", 1.0),
    "structure.damping_ratio": ("damping ratio", "%", 100.0),
    "structure.yield_drift_m": ("yield drift", "mm", 1e3),
    "structure.post_yield_ratio": ("post-yield stiffness ratio", "-", 1.0),
    "motion.target_pga_g": ("PGA", "g", 1.0),
    "motion.duration_s": ("record duration", "s", 1.0),
    "motion.highpass_hz": ("high-pass corner", "Hz", 1.0),
    "motion.baseline_order": ("baseline polynomial order", "-", 1.0),
    "integration.dt_s": ("time step", "ms", 1e3),
    "integration.substeps": ("substeps per step", "-", 1.0),
    "interface.delay_steps": ("base-shear delay", "steps", 1.0),
    "interface.command_limit_v": ("valve command limit", "V", 1.0),
    "compensator.order": ("compensator order", "-", 1.0),
    "compensator.delay_s": ("compensated delay", "ms", 1e3),
    "compensator.rolloff_hz": ("compensator roll-off", "Hz", 1.0),
    "compensator.forgetting": ("forgetting factor", "-", 1.0),
    "compensator.interaction_gain_v_s_per_m": ("interaction gain", "V s/mm", 1e-3),
    "compensator.guide_friction_n_s_m": ("guide friction", "N s/mm", 1e-3),
    "compensator.interaction_fraction": ("interaction compensation fraction", "-", 1.0),
    "cms.mass_kg": ("controlled mass", "kg", 1.0),
    "cms.stroke_limit_m": ("stroke limit", "mm", 1e3),
    "rig.servo_bandwidth_hz": ("table servo bandwidth", "Hz", 1.0),
    "rig.servo_damping_ratio": ("table servo damping ratio", "-", 1.0),
    "rig.table_mass_kg": ("table mass", "kg", 1.0),
    "rig.stop_stiffness_n_per_m": ("end-stop stiffness", "kN/mm", 1e-6),
    "rig.stop_damping_ratio": ("end-stop damping ratio", "-", 1.0),
    "rig.mount_stiffness_n_per_m": ("mount stiffness", "kN/mm", 1e-6),
    "rig.mount_damping_ratio": ("mount damping ratio", "-", 1.0),
    "rig.noise_seed": ("noise seed", "-", 1.0),
    "rig.accel_noise_rms_m_s2": ("acceleration noise RMS", "mm/s$^2$", 1e3),
    "rig.force_noise_rms_n": ("force noise RMS", "N", 1.0),
    "rig.displacement_noise_rms_m": ("displacement noise RMS", "mm", 1e3),
    "actuator.substeps": ("actuator substeps", "-", 1.0),
    "actuator.added_delay_s": ("added command delay", "ms", 1e3),
    "actuator.seal_friction_n": ("seal friction", "N", 1.0),
    "actuator.force_capacity_n": ("actuator force capacity", "kN", 1e-3),
    "table.stroke_m": ("table stroke", "mm", 1e3),
    "table.velocity_m_s": ("table velocity limit", "mm/s", 1e3),
    "table.acceleration_m_s2": ("table acceleration limit", "g", 1.0 / 9.80665),
    "table.force_n": ("table force limit", "kN", 1e-3),
    "table.payload_kg": ("table payload", "kg", 1.0),
}
"""Readable axis labels of the configuration keys a sweep varies."""

_SUFFIXES = (  # a key's unit suffix -> (unit shown, factor); the longest first
    ("_n_per_m", "N/mm", 1e-3), ("_m_s2", "mm/s$^2$", 1e3), ("_m_s", "mm/s", 1e3),
    ("_hz", "Hz", 1.0), ("_kg", "kg", 1.0), ("_ms", "ms", 1.0), ("_s", "s", 1.0),
    ("_mm", "mm", 1.0), ("_m", "mm", 1e3), ("_n", "N", 1.0), ("_v", "V", 1.0),
    ("_g", "g", 1.0), ("_pct", "%", 1.0), ("_percent", "%", 1.0),
)


def _describe(key: str) -> tuple[str, str, float]:
    if key in CONFIG_LABELS:
        return CONFIG_LABELS[key]
    section, _, name = key.rpartition(".")
    unit, factor = "-", 1.0
    for suffix, u, k in _SUFFIXES:
        if name.endswith(suffix):
            name, unit, factor = name[: -len(suffix)], u, k
            break
    words = name.replace("_", " ")
    return (f"{section.replace('_', ' ')} {words}" if section else words), unit, factor


def words(key: str) -> str:
    """``compensator.kind`` -> ``compensator kind``: a key in words, without its unit."""
    return _describe(key)[0]


def axis_label(key: str) -> str:
    """``cms.mass_kg`` -> ``controlled mass [kg]``: a configuration key (or a result
    column) as words and a unit in brackets (``[-]`` for a pure number)."""
    words, unit, _ = _describe(key)
    return f"{words} [{unit}]"


def axis_scale(key: str) -> float:
    """Factor from the key's own unit to the unit :func:`axis_label` shows."""
    return _describe(key)[2]


def setting_text(key: str, value) -> str:
    """``("motion.highpass_hz", 1.6)`` -> ``"high-pass corner 1.6 Hz"``: a configuration
    setting in words for a legend or a title."""
    words, unit, factor = _describe(key)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return f"{words} {value * factor:g}" + ("" if unit == "-" else f" {unit}")
    return f"{words} {value}"


def legend_outside(ax, where: str = "right", **kw):
    """A legend beside (``where="right"``) or below (``"below"``) the axes, off the data."""
    kw.setdefault("fontsize", 8)
    if where == "below":   # 42 points under the axes: below the tick labels and the x label
        from matplotlib.transforms import ScaledTranslation

        kw.setdefault("ncol", 3)
        shift = ScaledTranslation(0.0, -42.0 / 72.0, ax.figure.dpi_scale_trans)
        return ax.legend(loc="upper center", bbox_to_anchor=(0.5, 0.0),
                         bbox_transform=ax.transAxes + shift, frameon=False, **kw)
    return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kw)


def arias_window(t, accel, low: float = 0.05, high: float = 0.95) -> tuple[float, float]:
    """Times at which the Arias intensity ``pi/(2g) int a^2 dt`` reaches ``low`` and
    ``high`` of its total (the 5-95 % significant duration by default) [s]. The constant
    factor cancels: the cumulative trapezoidal integral of ``a^2`` is interpolated."""
    t, a2 = np.asarray(t, float), np.asarray(accel, float) ** 2
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (a2[1:] + a2[:-1]) * np.diff(t))])
    if not cum[-1] > 0:
        return float(t[0]), float(t[-1])
    cum /= cum[-1]
    return float(np.interp(low, cum, t)), float(np.interp(high, cum, t))


_UNIT = re.compile(r"\[[^\]]+\]")


def save(fig, path) -> Path:
    """Write ``fig`` to ``path`` (PNG, :data:`PNG_DPI`) and the same figure as SVG beside it
    (``path`` with suffix ``.svg``), each atomically; close the figure; return ``path``.

    The axis labels carry SVG ids ``xlabel-K``/``ylabel-K`` (K: the axes' index in
    ``fig.axes``), so the vector copy names them. A figure made without a layout engine gets
    matplotlib's tight layout, one with an engine (constrained) its engine's layout; the
    layout is then frozen, and the picture is cropped to the figure's tight box plus
    :data:`PAD_INCH` a side (computed once for both files), which keeps legends and colour
    bars outside the axes in it. Each file is one draw (:func:`_layout_once`)."""
    import matplotlib
    import matplotlib.pyplot as plt

    path = Path(path)
    _layout_once(fig)
    for k, ax in enumerate(fig.axes):
        ax.xaxis.label.set_gid(f"xlabel-{k}")
        ax.yaxis.label.set_gid(f"ylabel-{k}")
    try:
        box = fig.get_tightbbox(fig.canvas.get_renderer()).padded(PAD_INCH)   # [inch]
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=PNG_DPI, bbox_inches=box,
                        pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
        with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "sstt_mj"}), \
                atomic_path(path.with_suffix(VECTOR_SUFFIX)) as tmp:
            fig.savefig(tmp, format="svg", bbox_inches=box, metadata={"Date": None})
    finally:
        plt.close(fig)
    return path


def _layout_once(fig) -> None:
    """Lay ``fig`` out and leave it without a layout engine, so that neither the box
    measurement nor the two ``savefig`` calls lay it out again: each file is one draw.

    Every pass over a figure (a layout, a tight box, a draw) places and measures every tick
    and text, the expensive part of saving. ``fig.tight_layout()`` leaves a placeholder
    engine behind, and ``savefig`` draws a figure that has an engine twice (once without
    rendering, for the engine) -- two draws per file. Here

    * the tight layout runs through :class:`~matplotlib.layout_engine.TightLayoutEngine`
      directly (which sets no engine) and measures each axes once instead of once in each of
      its two passes (the axes do not move between them: the subplot parameters are set after
      both), the same subplot parameters as ``fig.tight_layout()``;
    * a constrained layout runs as the earlier ``draw_without_rendering`` and PNG
      ``savefig`` ran it: at the figure's dpi, then at :data:`PNG_DPI`, so that the PNG
      shows the same layout as before. Twice, because it need not settle: with a legend
      wider than its axes (the sweep maps) each pass narrows the axes a little further. The
      engine is then dropped (``_layout_engine``: matplotlib has no public way to remove
      one; ``tests/test_figures.py`` fails if this stops working).

    Measured by ``bench/bench_figures.py``."""
    from matplotlib.layout_engine import TightLayoutEngine

    engine = fig.get_layout_engine()
    if engine is not None:
        engine.execute(fig)
        dpi = fig.dpi
        try:
            fig.set_dpi(PNG_DPI)
            engine.execute(fig)
        finally:
            fig.set_dpi(dpi)
        fig._layout_engine = None
        return
    for ax in fig.axes:
        memo, measure = {}, ax.get_tightbbox

        def once(renderer=None, *, _memo=memo, _measure=measure, **kw):
            key = (id(renderer), tuple(sorted(kw.items())))
            if key not in _memo:
                _memo[key] = _measure(renderer, **kw)
            return _memo[key]

        ax.get_tightbbox = once
    try:
        TightLayoutEngine().execute(fig)
    finally:
        for ax in fig.axes:
            del ax.get_tightbbox


def units_of(label: str) -> list[str]:
    """The units in brackets of a label (``"stroke [mm]"`` -> ``["mm"]``)."""
    return [m[1:-1] for m in _UNIT.findall(label)]


def length_units(unit: str) -> set[str]:
    """The length units a unit string holds (``mm/s`` -> ``{"mm"}``, ``m/s$^2$`` -> ``{"m"}``)."""
    return set(re.findall(r"(?<![A-Za-z])(mm|cm|km|m)(?![A-Za-z])", unit))
