"""The feasibility plan of a test (``sstt plan``): what it demands of the table and of the
controlled mass against their limits, and what would bring it inside them, measured.

What the test demands (:func:`demands`, from one run of the configured test):

* of the shake table: its peak displacement and velocity (the record integrated from rest,
  :meth:`~sstt_mj.motion.records.GroundMotion.table_demand`), its peak acceleration, the
  force of its drive with the specimen on it, ``m_t a_t + V_b`` (``m_t`` the platen,
  ``rig.table_mass_kg``; ``V_b = sum_j m_j a_j - f_m`` the base shear of the experimental
  floors ``1..i`` and the controlled mass, by momentum: the actuator's force ``f_m`` on
  floor ``i`` is internal to the specimen), and the payload (floors ``1..i`` plus the
  controlled mass), against the ``[table]`` limits;
* of the controlled mass: its peak stroke (against ``cms.stroke_limit_m``), the actuator's
  peak force (``actuator.force_capacity_n``), the peak stroke rate (against the hydraulic
  model's largest no-load piston velocity ``K_q / A``) and the oil flow that rate takes,
  ``A |v|``, against the valve's rated flow (the piston area and the valve of
  :func:`sstt_mj.assemble.hydraulic_parameters`: assumed for the paper's 911D).

What would bring an infeasible test inside (:func:`make_plan`), each found by measured
runs of the configured test, not estimated:

* the high-pass corner of the record (``motion.highpass_hz``): a corner on a grid of two
  significant digits, up to the building's first natural frequency, at which the table's
  displacement and the controlled mass's stroke are inside ``(1 - margin)`` of their
  limits, with what else stays outside; costed two ways in top-floor Eqn 4.1 error
  (:func:`sstt_mj.metrics.rms_error_percent`): the substructured test against the entire
  structure under the filtered record, and the filtered entire structure against the
  original one;
* the controlled mass (``cms.mass_kg``): the mass nearest the configured one, towards the
  upper floors' mass (where the mass moves with floor ``i`` and the stroke is least),
  that brings the controlled mass's stroke inside; with the warning that Eqn 3.1 was
  identified with 52.7 kg on the actuator, so another mass needs a new identification
  (or the hydraulic model, whose mass is physical);
* both, when the mass leaves something outside (or when no mass alone does it: then with
  the upper floors' mass, where the stroke is least): the corner that then brings
  everything a corner or a mass acts on inside (strokes, velocities, the oil flow).

The searches bracket the boundary between the configured value (outside) and the far end
of the grid (measured first: when it is outside too, no value on the grid helps, and the
plan says so), and close it by interpolating the log of the worst demand/limit ratio in the
grid index, falling back to bisection, until two neighbouring grid values bracket it. The
demands need not fall monotonically with the corner (the record is rescaled to its PGA
after filtering): the named corner is the one the bracketing found, and its run is the
measured proof that it is inside, not a claim that no lower corner is.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sstt_mj.config import RunConfig
from sstt_mj.metrics import rms_error_percent

MARGIN = 0.1
"""Default share of each limit a remedy keeps in reserve: the named corner or mass brings
every demand it acts on within 90 % of its limit."""

LOWEST_CORNER_HZ = 0.05
"""The lowest high-pass corner the plan tries [Hz]."""

TABLE, CMS = "table", "controlled mass"

CORNER_ACTS_ON = ("table.stroke_m", "table.velocity_m_s", "cms.stroke_limit_m",
                  "cms.velocity", "cms.flow")
"""The limits a high-pass filter of the record lowers the demand on."""
MASS_ACTS_ON = ("cms.stroke_limit_m", "cms.velocity", "cms.flow")
"""The limits a different controlled mass lowers the demand on."""
CORNER_TARGETS = ("table.stroke_m", "cms.stroke_limit_m")
"""What the corner alone is sought for: the table's and the controlled mass's strokes."""
MASS_TARGETS = ("cms.stroke_limit_m",)
"""What the mass alone is sought for: the controlled mass's stroke."""
BOTH_TARGETS = CORNER_ACTS_ON
"""What the mass and a corner together are sought for: every limit either acts on."""

IDENTIFICATION_WARNING = (
    "Eqn 3.1 (the actuator's plant) was identified with the 52.7 kg mass on the actuator "
    "(paper, Section 3.3): on a real rig another mass changes the plant, so it needs a new "
    "identification (`sstt identify`, then `[actuator] plant_file`), or the hydraulic "
    "model (`actuator.model = \"hydraulic\"`), where the mass is physical. On the "
    "numerical twin with a fixed plant the mass changes the stroke, not the force tracking.")


@dataclass(frozen=True)
class Demand:
    """One thing the test demands, against its limit (SI units).

    ``key`` names the limit's configuration key (``cms.velocity`` and ``cms.flow`` are the
    hydraulic parameters' ``max_velocity_m_s`` and ``rated_flow_m3_s``); ``unit`` and
    ``scale`` say how to print it (value times scale, in unit); ``assumed`` marks a limit
    that is an assumption (the default table, the assumed valve)."""

    part: str
    name: str
    key: str
    demand: float
    limit: float
    unit: str
    scale: float = 1.0
    assumed: bool = False

    @property
    def ratio(self) -> float:
        """Demand over limit (> 1: outside)."""
        return self.demand / self.limit

    @property
    def within(self) -> bool:
        return self.demand <= self.limit

    def text(self, value: float | None = None) -> str:
        v = (self.demand if value is None else value) * self.scale
        return f"{v:.0f} {self.unit}" if abs(v) >= 1000 else f"{v:.3g} {self.unit}"

    def to_dict(self) -> dict:
        return {"part": self.part, "name": self.name, "key": self.key,
                "demand": self.demand, "limit": self.limit, "unit": self.unit,
                "scale": self.scale, "assumed": self.assumed, "ratio": self.ratio,
                "within": self.within}


def _defaults_of(section) -> bool:
    return section == type(section)()


def demands(cfg: RunConfig, h, table_demand: dict) -> list[Demand]:
    """What the run of ``cfg`` demanded, row by row, against the limits of ``cfg``.

    ``h``: the run's time histories, a :class:`~sstt_mj.coupling.loop.Histories` or a
    mapping with its names (a run folder's ``histories.npz``): ``t``, ``table_accel``,
    ``a_abs``, ``achieved_force``, ``force_fast``, ``stroke``. ``table_demand``: the
    record's :meth:`~sstt_mj.motion.records.GroundMotion.table_demand` (``summary.json``'s
    ``motion.table_demand``).
    """
    from sstt_mj.assemble import building_from, hydraulic_parameters

    get = (lambda k: np.asarray(h[k])) if hasattr(h, "keys") else \
        (lambda k: np.asarray(getattr(h, k)))
    t, stroke = get("t"), get("stroke")
    i = cfg.structure.split_floor
    masses = building_from(cfg).masses[:i]
    a_table = get("table_accel")
    base_shear = get("a_abs")[:, :i] @ masses - get("achieved_force")
    drive = cfg.rig.table_mass_kg * a_table + base_shear
    rate = np.gradient(stroke, t) if len(t) > 1 else np.zeros_like(stroke)
    v_peak = float(np.max(np.abs(rate)))
    hp = hydraulic_parameters(cfg)
    tb = cfg.table
    assumed_table = _defaults_of(tb)
    assumed_valve = not cfg.actuator.parameters_file and not any(
        k in ("rated_flow_m3_s", "piston_area_m2", "supply_pressure_pa",
              "rated_pressure_drop_pa") for k, _ in cfg.actuator.hydraulic)
    return [
        Demand(TABLE, "peak displacement", "table.stroke_m",
               float(table_demand["peak_displacement_m"]), tb.stroke_m, "mm", 1e3,
               assumed_table),
        Demand(TABLE, "peak velocity", "table.velocity_m_s",
               float(table_demand["peak_velocity_m_s"]), tb.velocity_m_s, "m/s", 1.0,
               assumed_table),
        Demand(TABLE, "peak acceleration", "table.acceleration_m_s2",
               float(np.max(np.abs(a_table))), tb.acceleration_m_s2, "g", 1 / 9.80665,
               assumed_table),
        Demand(TABLE, "drive force (platen + specimen)", "table.force_n",
               float(np.max(np.abs(drive))), tb.force_n, "kN", 1e-3, assumed_table),
        Demand(TABLE, "payload (floors 1..i + controlled mass)", "table.payload_kg",
               float(masses.sum() + cfg.cms.mass_kg), tb.payload_kg, "kg", 1.0,
               assumed_table),
        Demand(CMS, "peak stroke", "cms.stroke_limit_m", float(np.max(np.abs(stroke))),
               cfg.cms.stroke_limit_m, "mm", 1e3),
        Demand(CMS, "peak force", "actuator.force_capacity_n",
               float(np.max(np.abs(get("force_fast")))), cfg.actuator.force_capacity_n,
               "kN", 1e-3),
        Demand(CMS, "peak velocity (no-load limit K_q/A)", "cms.velocity", v_peak,
               hp.max_velocity_m_s, "m/s", 1.0, assumed_valve),
        Demand(CMS, "oil flow A|v| (valve's rated flow)", "cms.flow",
               hp.piston_area_m2 * v_peak, hp.rated_flow_m3_s, "l/min", 6e4, assumed_valve),
    ]


# ---- measured runs --------------------------------------------------------------------
@dataclass
class Measured:
    """One measured run of the plan: what changed, its demands and its top-floor errors."""

    label: str
    config: RunConfig
    demands: list
    status: str
    top_rms: dict
    seconds: float
    result: object = field(default=None, repr=False)

    def worst(self, keys, margin: float) -> float:
        """The largest demand over ``(1 - margin)`` limit among the rows of ``keys``
        (an unstable run counts as far outside)."""
        if self.status == "unstable":
            return 1e6
        return max(d.demand / (d.limit * (1 - margin)) for d in self.demands if d.key in keys)

    def demand(self, key: str) -> Demand:
        return next(d for d in self.demands if d.key == key)


def measure(cfg: RunConfig, label: str = "as configured") -> Measured:
    """Run ``cfg`` (the reference and the substructured test) and take its demands."""
    from sstt_mj import assemble

    t0 = time.perf_counter()
    r = assemble.run(cfg, keep_unstable=True)
    d = demands(cfg, r.histories, r.summary["motion"]["table_demand"])
    return Measured(label, cfg, d, r.summary.get("status", "ok"),
                    dict(r.summary["rms_error_percent"]["top"]),
                    time.perf_counter() - t0, r)


def _search(values, make_cfg, label, keys, margin, start: Measured, log):
    """The first of ``values`` (ordered away from the configured value) whose measured run
    is inside on ``keys``; ``(measured, runs)``, measured None when not even the last is."""
    runs = []

    def run(k):
        m = measure(make_cfg(values[k]), label(values[k]))
        runs.append(m)
        log(m, m.worst(keys, margin))
        return m

    hi = len(values) - 1
    m_hi = run(hi)
    w_hi = m_hi.worst(keys, margin)
    if w_hi > 1:
        return None, runs, m_hi
    lo, w_lo = -1, start.worst(keys, margin)
    best, last_side, repeats = m_hi, None, 0
    while hi - lo > 1:
        g_lo, g_hi = math.log(min(w_lo, 1e6)), math.log(max(w_hi, 1e-6))
        k = lo + (hi - lo) * g_lo / (g_lo - g_hi) if g_lo > g_hi else (lo + hi) / 2
        if repeats >= 2:                   # the same end moved twice: bisect
            k = (lo + hi) / 2
        k = min(max(int(round(k)), lo + 1), hi - 1)
        m = run(k)
        w = m.worst(keys, margin)
        side = "hi" if w <= 1 else "lo"
        repeats = repeats + 1 if side == last_side else 1
        last_side = side
        if w <= 1:
            hi, w_hi, best = k, w, m
        else:
            lo, w_lo = k, w
    return best, runs, best


def corner_grid(lowest: float, highest: float) -> list[float]:
    """High-pass corners of two significant digits in ``(lowest, highest]`` [Hz]."""
    out = []
    e = math.floor(math.log10(lowest)) - 1
    while 10.0 ** e <= highest:
        for m in range(10, 100):
            f = round(m * 10.0 ** e, 10)
            if lowest < f <= highest * (1 + 1e-12):
                out.append(f)
        e += 1
    return sorted(set(out))


def mass_grid(current: float, target: float) -> list[float]:
    """Controlled masses from ``current`` (excluded) to ``target`` (included), on a grid of
    three significant digits of ``target`` [kg], ordered away from ``current``."""
    step = 10.0 ** (math.floor(math.log10(target)) - 2)
    if current < target:
        n = range(math.floor(current / step + 1e-9) + 1, math.ceil(target / step - 1e-9) + 1)
    else:
        n = range(math.ceil(current / step - 1e-9) - 1, math.floor(target / step + 1e-9) - 1, -1)
    return [round(k * step, 10) for k in n] or [target]


@dataclass
class Remedy:
    """A change that brings the test inside (or the reason none on the grid does)."""

    kind: str                       # "corner", "mass" or "both"
    changes: dict                   # {"motion.highpass_hz": 1.6, ...}
    found: bool
    measured: Measured | None       # the run at the named value (or at the grid's end)
    runs: int
    cost: dict = field(default_factory=dict)
    note: str = ""

    def describe(self) -> str:
        return ", ".join(f"{k} = {v:g}" for k, v in self.changes.items())


@dataclass
class Plan:
    """The feasibility plan of a configuration (:func:`make_plan`)."""

    config: RunConfig
    margin: float
    configured: Measured
    remedies: list
    seconds: float
    runs: int

    @property
    def feasible(self) -> bool:
        return self.configured.status != "unstable" and all(
            d.within for d in self.configured.demands)

    def remedy(self, kind: str) -> Remedy | None:
        return next((r for r in self.remedies if r.kind == kind), None)

    def to_dict(self) -> dict:
        def m(x):
            return None if x is None else {"label": x.label, "status": x.status,
                                           "top_rms_error_percent": x.top_rms,
                                           "demands": [d.to_dict() for d in x.demands]}
        return {"feasible": self.feasible, "margin": self.margin,
                "configured": m(self.configured), "runs": self.runs,
                "seconds": self.seconds,
                "remedies": [{"kind": r.kind, "changes": r.changes, "found": r.found,
                              "runs": r.runs, "cost": r.cost, "note": r.note,
                              "measured": m(r.measured)} for r in self.remedies]}


def _top(E, H=None):
    """Top-floor (relative displacement, velocity, absolute acceleration) of an entire
    response (or of the test's histories ``H``) as an (n, 3) array."""
    src = H if H is not None else E
    return np.column_stack([src.u[:, -1], src.v[:, -1], src.a_abs[:, -1]])


def _rms3(reference, other) -> dict:
    n = min(len(reference), len(other))
    e = rms_error_percent(reference[:n], other[:n])
    return {"displacement": float(e[0]), "velocity": float(e[1]),
            "acceleration": float(e[2])}


def _corner_cost(configured: Measured, filtered: Measured) -> dict:
    original = _top(configured.result.entire)
    entire_f = _top(filtered.result.entire)
    test_f = _top(None, filtered.result.histories)
    return {"test_vs_entire_filtered": dict(filtered.top_rms),
            "entire_filtered_vs_original": _rms3(original, entire_f),
            "test_filtered_vs_entire_original": _rms3(original, test_f)}


def make_plan(cfg: RunConfig, margin: float = MARGIN, progress=None,
              remedies: bool = True) -> Plan:
    """The feasibility plan of ``cfg``: its demands and, when it is outside a limit, the
    corner, the mass and both that bring it inside (module docstring).

    ``progress(line)`` (or None) is called with a line of text after every measured run.
    ``remedies=False`` measures only the configured test.
    """
    if not 0 <= margin < 1:
        from sstt_mj.config import ConfigError
        raise ConfigError(f"plan margin must be in [0, 1), got {margin!r}")
    from sstt_mj.assemble import building_from

    t0 = time.perf_counter()
    say = progress or (lambda line: None)
    count = [0]

    def log(m: Measured, worst: float):
        count[0] += 1
        s = m.demand("cms.stroke_limit_m")
        tbl = m.demand("table.stroke_m")
        say(f"plan: run {count[0]:2d} ({m.label}): stroke {s.text()} of +-{s.text(s.limit)}, "
            f"table {tbl.text()} of +-{tbl.text(tbl.limit)}, worst {worst:.2f} of "
            f"{1 - margin:g} x limit, {m.status}, {m.seconds:.1f} s")

    configured = measure(cfg)
    log(configured, configured.worst([d.key for d in configured.demands], margin))
    plan = Plan(cfg, margin, configured, [], 0.0, 1)
    if not remedies or plan.feasible:
        plan.seconds, plan.runs = time.perf_counter() - t0, count[0]
        return plan

    building = building_from(cfg)
    f1 = float(building.natural_frequencies_hz[0])
    start_f = max(cfg.motion.highpass_hz, LOWEST_CORNER_HZ)

    def corner_search(base_cfg: RunConfig, base: Measured, kind: str, extra: dict,
                      targets):
        grid = corner_grid(start_f, f1)
        if not grid:
            return Remedy(kind, {**extra}, False, None, 0,
                          note=f"no corner between {start_f:g} Hz and the first mode "
                               f"({f1:.3g} Hz)")
        best, runs, last = _search(
            grid, lambda f: base_cfg.replace(motion={"highpass_hz": f}),
            lambda f: ", ".join([f"{k} = {v:g}" for k, v in extra.items()]
                                + [f"highpass {f:g} Hz"]),
            targets, margin, base, log)
        f = best.config.motion.highpass_hz if best else grid[-1]
        rem = Remedy(kind, {**extra, "motion.highpass_hz": f}, best is not None,
                     best or last, len(runs))
        if best is None:
            rem.note = (f"no corner up to the first mode ({f1:.3g} Hz) brings it inside: "
                        f"at {grid[-1]:g} Hz the worst demand is still "
                        f"{last.worst(targets, margin):.2f} of {1 - margin:g} x limit")
        rem.cost = _corner_cost(configured, best or last)
        return rem

    # the high-pass corner
    if any(d.key in CORNER_TARGETS and not d.within for d in configured.demands):
        plan.remedies.append(corner_search(cfg, configured, "corner", {}, CORNER_TARGETS))
    # the controlled mass
    if any(d.key in MASS_TARGETS and not d.within for d in configured.demands):
        upper = float(building.masses[cfg.structure.split_floor:].sum())
        grid = mass_grid(cfg.cms.mass_kg, upper)
        best, runs, last = _search(
            grid, lambda m: cfg.replace(cms={"mass_kg": m}), lambda m: f"mass {m:g} kg",
            MASS_TARGETS, margin, configured, log)
        mass = best.config.cms.mass_kg if best else grid[-1]
        rem = Remedy("mass", {"cms.mass_kg": mass}, best is not None, best or last,
                     len(runs))
        rem.cost = {"test_vs_entire": dict((best or last).top_rms)}
        notes = []
        if best is None:
            notes.append(f"no mass up to the upper floors' {upper:g} kg (where the mass "
                         "moves with floor i) brings the stroke inside: "
                         f"{last.demand('cms.stroke_limit_m').text()} at {mass:g} kg.")
        if cfg.actuator.model == "hydraulic":
            notes.append("The hydraulic model's mass is physical: the run above is the "
                         "new mass on the same actuator.")
        elif cfg.actuator.plant_file:
            notes.append(f"The plant file {cfg.actuator.plant_file} was identified with "
                         "the mass then on the actuator: identify it again with the new "
                         "mass (`sstt identify`).")
        else:
            notes.append(IDENTIFICATION_WARNING)
        rem.note = " ".join(notes)
        plan.remedies.append(rem)
        # both: the mass found (or, when none is, the upper floors' mass, where the stroke
        # is least) and the corner that then brings everything they act on inside
        base = best or last
        if any(not d.within and d.key in CORNER_ACTS_ON for d in base.demands):
            both = corner_search(base.config, base, "both", {"cms.mass_kg": mass},
                                 BOTH_TARGETS)
            plan.remedies.append(both)
    plan.seconds, plan.runs = time.perf_counter() - t0, count[0]
    return plan


# ---- the table, the text and the figure -----------------------------------------------
COLUMNS = {"corner": "high-pass", "mass": "mass", "both": "mass + high-pass"}


def _limit_text(d: Demand) -> str:
    sign = "+-" if d.key in ("table.stroke_m", "cms.stroke_limit_m") else ""
    return f"{sign}{d.text(d.limit)}" + (" (assumed)" if d.assumed else "")


def demand_table(rows: list, columns: list | None = None) -> str:
    """Markdown table of demand rows (:func:`demands`) against their limits; ``columns``:
    ``(title, demands)`` of other runs, shown beside."""
    columns = columns or []
    head = "| part | demand | limit | as configured | " + "".join(
        f"{t} | " for t, _ in columns)
    out = [head, "|" + "---|" * (4 + len(columns))]

    def cell(d):
        mark = "" if d.within else " **exceeds**"
        return f"{d.text()} ({d.ratio:.2f}){mark}"

    for k, d in enumerate(rows):
        out.append(f"| {d.part} | {d.name} | {_limit_text(d)} | {cell(d)} | "
                   + "".join(f"{cell(ds[k])} | " for _, ds in columns))
    return "\n".join(out)


def _rms_text(c: dict) -> str:
    return (f"{c['displacement']:.2f} / {c['velocity']:.2f} / {c['acceleration']:.2f} %")


def plan_table(plan: Plan) -> str:
    """The plan's demand table: as configured, and with each remedy found beside."""
    cols = [(f"{COLUMNS[r.kind]}: {r.describe()}", r.measured.demands)
            for r in plan.remedies if r.found]
    return demand_table(plan.configured.demands, cols)


def _still_outside(m: Measured) -> str:
    left = [d for d in m.demands if not d.within]
    return ("; still outside: " + ", ".join(f"{d.part} {d.name} {d.text()} of "
                                            f"{_limit_text(d)}" for d in left)) if left else ""


def plan_text(plan: Plan) -> str:
    """The plan in words (Markdown): verdict, table, remedies and their costs."""
    cfg, c = plan.config, plan.configured
    out = []
    bad = [d for d in c.demands if not d.within]
    motion = Path(cfg.motion.file).name if cfg.motion.file else "the embedded default motion"
    if plan.feasible:
        out.append(f"**Feasible**: {motion} at {cfg.motion.target_pga_g:g} g is inside "
                   "every limit of the table and of the controlled mass.")
    else:
        out.append(f"**Infeasible as configured** ({motion}, PGA "
                   f"{cfg.motion.target_pga_g:g} g, controlled mass {cfg.cms.mass_kg:g} kg"
                   + (f", high-passed at {cfg.motion.highpass_hz:g} Hz"
                      if cfg.motion.highpass_hz else "") + "): "
                   + "; ".join(f"{d.part} {d.name} {d.text()} against {_limit_text(d)}"
                               for d in bad) + "."
                   + (" The run went unstable." if c.status == "unstable" else ""))
    out += ["", plan_table(plan), "",
            "Ratios are demand / limit (> 1: outside). Top-floor Eqn 4.1 RMS error of the "
            f"test as configured (disp / vel / acc): {_rms_text(c.top_rms)}."]
    if plan.remedies:
        out += ["", "What brings it inside, from measured runs (the corner is sought for "
                    "the table's and the controlled mass's strokes, the mass for the "
                    "controlled mass's stroke, both together for every limit they act on; "
                    f"each within {1 - plan.margin:g} x its limit):", ""]
    for r in plan.remedies:
        m = r.measured
        if r.kind in ("corner", "both"):
            cost = r.cost
            what = "high-pass corner" if r.kind == "corner" else "controlled mass and corner"
            if r.found:
                s = m.demand("cms.stroke_limit_m")
                line = (f"- **{what}: {r.describe()}** (stroke {s.text()}, table "
                        f"{m.demand('table.stroke_m').text()}; {r.runs} runs). Cost in "
                        "top-floor error: the test against the entire structure under the "
                        f"filtered record {_rms_text(cost['test_vs_entire_filtered'])}; the "
                        "filtered entire structure against the original "
                        f"{_rms_text(cost['entire_filtered_vs_original'])}; the test under "
                        "the filtered record against the original entire structure "
                        f"{_rms_text(cost['test_filtered_vs_entire_original'])}"
                        + _still_outside(m) + ".")
            else:
                line = f"- {what} ({r.describe()}): {r.note}."
        else:
            if r.found:
                s = m.demand("cms.stroke_limit_m")
                line = (f"- **controlled mass: {r.describe()} kg** (stroke {s.text()}; "
                        f"{r.runs} runs), top-floor error of the test "
                        f"{_rms_text(r.cost['test_vs_entire'])}" + _still_outside(m)
                        + f". Warning: {r.note}")
            else:
                line = f"- controlled mass: {r.note}"
        out.append(line)
    rest = [d for d in bad if d.key not in CORNER_ACTS_ON]
    if rest and plan.remedies:
        out += ["", "Neither a corner nor a mass changes: " + "; ".join(
            f"{d.part} {d.name} ({d.key})" for d in rest) + ": a larger table or actuator."]
    notes = []
    if any(d.assumed and d.part == TABLE for d in c.demands):
        notes.append("the `[table]` defaults are an assumed small uniaxial table (+-150 mm, "
                     "1 m/s, 2 g, 50 kN, 1 t): give your table's")
    if any(d.assumed and d.part == CMS for d in c.demands):
        notes.append("the valve's rated flow and the piston area are those of the "
                     "hydraulic model's set for the paper's 911D (with `actuator.model = "
                     "\"hydraulic\"`, `[actuator.hydraulic]` rated_flow_m3_s and "
                     "piston_area_m2 set your valve's and cylinder's)")
    if notes:
        out += ["", "(assumed): " + "; ".join(notes) + "."]
    out += ["", f"{plan.runs} measured runs in {plan.seconds:.1f} s."]
    return "\n".join(out)


def plan_figure(plan: Plan, path) -> Path:
    """``plan.png``: every demand over its limit, as configured and with each remedy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sstt_mj.outputs import figures

    sets = [("as configured", plan.configured.demands)] + [
        (f"{COLUMNS[r.kind]}: "
         + ", ".join(figures.setting_text(k, v) for k, v in r.changes.items()),
         r.measured.demands)
        for r in plan.remedies if r.found]
    rows = plan.configured.demands
    n, k = len(rows), len(sets)
    fig, ax = plt.subplots(figsize=(9, 0.55 * n * max(k, 2) / 2 + 1.8))
    h = 0.8 / k
    for j, (label, ds) in enumerate(sets):
        y = np.arange(n) + (j - (k - 1) / 2) * h
        ax.barh(y, [max(d.ratio, 1e-3) for d in ds], height=h, label=label,
                color=f"C{j}")
    ax.axvline(1.0, color="k", lw=1.2, label="limit")
    ax.axvline(1 - plan.margin, color="k", lw=0.8, ls="--",
               label=f"{1 - plan.margin:g} x limit (the remedies' target)")
    ax.set_yticks(np.arange(n), [f"{d.part}: {d.name}\n{d.text()} of {_limit_text(d)}"
                                 for d in rows], fontsize=7)
    ax.invert_yaxis()
    ax.set_xscale("log")
    ax.set_xlabel("demand / limit [-]")
    ax.set_title("What the test demands of the table and of the controlled mass")
    figures.legend_outside(ax, "below", fontsize=7, ncol=2)
    return figures.save(fig, path)


def write_plan(plan: Plan, folder) -> Path:
    """Write ``plan.md``, ``plan.json`` and ``plan.png`` into ``folder``; returns it."""
    import json

    from sstt_mj.outputs import files

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    plan_figure(plan, folder / "plan.png")
    files.write_text(folder / "plan.json",
                     json.dumps(files.jsonable(plan.to_dict()), indent=2) + "\n")
    files.write_text(folder / "config.toml", plan.config.to_toml())
    files.write_text(folder / "plan.md", "# sstt_mj feasibility plan\n\n" + plan_text(plan)
                     + "\n\n![demand against limit](plan.png)\n")
    return folder


def report_section(cfg: RunConfig, summary: dict, folder) -> list[str]:
    """The plan's section of a run's ``report.md``: the run's demands against the limits
    (from the folder's ``histories.npz``), with the way to the remedies."""
    from sstt_mj.outputs import files

    path = Path(folder) / files.HISTORIES
    if not path.exists():
        return []
    with np.load(path) as h:
        rows = demands(cfg, {k: h[k] for k in ("t", "table_accel", "a_abs",
                                               "achieved_force", "force_fast", "stroke")},
                       summary["motion"]["table_demand"])
    bad = [d for d in rows if not d.within]
    lines = ["## What the test demands of the table and of the controlled mass", "",
             demand_table(rows), ""]
    if bad:
        lines += ["Outside: " + ", ".join(f"{d.part} {d.name}" for d in bad) + ". `sstt plan "
                  "--config config.toml` measures the high-pass corner and the controlled "
                  "mass that would bring it inside, and their cost in top-floor error.", ""]
    if any(d.assumed for d in rows):
        lines += ["(assumed): limits of an assumed small uniaxial table (`[table]`) and of "
                  "the hydraulic model's assumed valve.", ""]
    return lines


__all__ = ["Demand", "Plan", "Remedy", "demands", "make_plan", "plan_text", "plan_table",
           "write_plan", "report_section", "MARGIN"]
