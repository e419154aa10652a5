"""Validated run configuration, read from and written to TOML.

A run folder keeps ``config.toml``, the fully resolved configuration of the run; passing it
back with ``sstt run --config`` repeats the run. Unknown keys, wrong types and values out of
range are refused with a message naming the section and key. The defaults are the paper
case (Stehman & Nakata, Sections 3-4) on the embedded default motion.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from controllers.compensators import KINDS as COMPENSATORS
from sstt_mj import paper_case as paper
from sstt_mj.experimental.rig_options import MuJoCoRigOptions
from sstt_mj.structure.building import DAMPING_MODELS
from sstt_mj.outputs import files as _files

INTERACTIONS = ("none", "floor-velocity")
"""Compensations of the actuator-structure interaction (``compensator.interaction``)."""


class ConfigError(ValueError):
    """A configuration value or file that cannot be used."""


MAX_FLOORS = 100
"""Default resource guard ``structure.max_floors`` (the paper's building has 6)."""
MAX_STEPS = 1_000_000
"""Default resource guard ``integration.max_steps``: 1000 s at the paper's 1 ms (its case
has 90,000 steps)."""
MAX_RECORD_SAMPLES = 1_000_000
"""Default resource guard ``motion.max_samples`` (the longest PEER records hold < 100,000)."""


def read_toml(path, error=None) -> dict:
    """Parse a TOML file; a missing or malformed file raises ``error`` (ConfigError by
    default) with a message naming the file."""
    error = error or ConfigError
    path = Path(path)
    if path.exists() and not path.is_file():
        raise error(f"{path}: not a file (a directory or a device): give a TOML file")
    try:
        text = path.read_bytes().decode("utf-8")
        return tomllib.loads(text)
    except FileNotFoundError:
        raise error(f"{path}: file not found") from None
    except UnicodeDecodeError as exc:
        line = exc.object[:exc.start].count(b"\n") + 1
        raise error(f"{path}, line {line}: not UTF-8 text (byte 0x{exc.object[exc.start]:02x}); "
                    "TOML files are UTF-8: save it as UTF-8") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML ({exc})") from None
    except (OSError, ValueError) as exc:  # permission, I/O error, a NUL in the name
        raise error(f"{path}: cannot read ({getattr(exc, 'strerror', None) or exc})") from None


PATH_KEYS = (("motion", "file"), ("actuator", "plant_file"), ("actuator", "parameters_file"))
"""The ``(section, key)`` of the file paths in :data:`_SECTIONS`' sections that name an
input file; :func:`resolve_paths` makes them absolute against the configuration's folder
(``[controller]`` and ``[computational]`` resolve their own)."""


def absolute_path(value: str, base_dir, where: str) -> str:
    """``value`` (``~`` expanded) made absolute against ``base_dir``; a path that cannot be
    a path (a ``~user`` without a home, a NUL) is a ConfigError naming ``where``."""
    try:
        p = Path(value).expanduser()
        return str(p if p.is_absolute() else (Path(base_dir) / p).resolve())
    except (RuntimeError, ValueError, OSError) as exc:
        raise ConfigError(f"{where}: {value!r} is not a usable path ({exc})") from None


def _resolve_input_paths(data: dict, base_dir) -> dict:
    """``data`` with the relative :data:`PATH_KEYS` made absolute against ``base_dir``; a
    ``motion.file`` that is a bare name not in ``base_dir`` is looked for in
    ``motion.records_dir`` and ``$SSTT_RECORDS`` (:func:`sstt_mj.motion.records.find_record`)."""
    out = dict(data)
    motion = out.get("motion")
    if isinstance(motion, dict) and isinstance(motion.get("records_dir"), str) \
            and motion["records_dir"]:
        motion = {**motion, "records_dir": absolute_path(motion["records_dir"], base_dir,
                                                         "motion.records_dir")}
        out["motion"] = motion
    if isinstance(motion, dict) and isinstance(motion.get("file"), str):
        from sstt_mj.motion.records import GroundMotionError, find_record, is_bare_name

        name = motion["file"]
        if is_bare_name(name) and not (Path(base_dir) / name).exists():
            try:
                found = find_record(name, ("the configuration's folder", Path(base_dir)),
                                    motion.get("records_dir") or "")
            except GroundMotionError as exc:
                raise ConfigError(f"motion.file: {exc}") from None
            out["motion"] = {**motion, "file": str(found)}
    for sec, key in PATH_KEYS:
        values = out.get(sec)
        if isinstance(values, dict) and isinstance(values.get(key), str) and values[key]:
            out[sec] = {**values, key: absolute_path(values[key], base_dir, f"{sec}.{key}")}
    return out


def _check(cond: bool, where: str, msg: str) -> None:
    if not cond:
        raise ConfigError(f"{where}: {msg}")


@dataclass(frozen=True)
class StructureConfig:
    """The building and its split.

    The uniform paper building is the shorthand (``floor_mass_kg``, ``first_frequency_hz``,
    ``damping_ratio`` in ``damping_model``). Your own building gives lists, one value per
    floor or story, bottom first: each list replaces its shorthand, which must then stay at
    its default (a changed shorthand beside its list is refused rather than ignored).
    """

    floors: int = paper.FLOORS
    floor_mass_kg: float = paper.FLOOR_MASS_KG
    """Mass of every floor [kg] (shorthand; replaced by floor_masses_kg)."""
    first_frequency_hz: float = paper.FIRST_FREQUENCY_HZ
    """First fixed-base frequency [Hz]; sets the equal story stiffness (shorthand; replaced
    by story_stiffness_n_per_m, with which the frequencies follow from the matrices)."""
    damping_ratio: float = paper.DAMPING_RATIO
    """Damping ratio [-]: of mode 1 for "story" (stiffness-proportional story dashpots
    c_j = a1 k_j, which keep the split exact for any building), of modes 1 and 2 for
    "rayleigh". Not used with story_damping_n_s_per_m."""
    damping_model: str = "story"
    split_floor: int = paper.SPLIT_FLOOR
    floor_masses_kg: tuple[float, ...] = ()
    """Mass of floor j [kg], `floors` values (> 0); empty: floor_mass_kg on every floor."""
    story_stiffness_n_per_m: tuple[float, ...] = ()
    """Stiffness of story j [N/m] (between floors j-1 and j), `floors` values (> 0); empty:
    equal stories giving first_frequency_hz."""
    story_damping_n_s_per_m: tuple[float, ...] = ()
    """Dashpot of story j [N s/m], `floors` values (>= 0); needs damping_model = "story" and
    damping_ratio left at its default; empty: damping_ratio in damping_model."""
    yield_drift_m: tuple[float, ...] = ()
    """Bouc-Wen yield drift of story j [m], `floors` values (>= 0; 0: story j stays elastic);
    empty: every story elastic. The yield force is the story stiffness times it."""
    post_yield_ratio: tuple[float, ...] = ()
    """Post-yield stiffness ratio alpha of story j [-], in [0, 1); empty: 0.1 in every
    yielding story. Needs yield_drift_m."""
    bouc_wen_n: tuple[float, ...] = ()
    """Bouc-Wen exponent n of story j (>= 1; larger: sharper knee); empty: 1. Needs
    yield_drift_m."""
    bouc_wen_beta: tuple[float, ...] = ()
    """Bouc-Wen beta of story j, in [0, 1] (gamma = 1 - beta; 0.5 unloads with the initial
    stiffness); empty: 0.5. Needs yield_drift_m."""
    bouc_wen_delta_nu: tuple[float, ...] = ()
    """Baber-Noori strength degradation of story j [-], >= 0: nu = 1 + delta_nu e with e
    the story's hysteretic energy over k0 x_y^2; empty: 0 (none). Needs yield_drift_m."""
    bouc_wen_delta_eta: tuple[float, ...] = ()
    """Baber-Noori stiffness degradation of story j [-], >= 0: eta = 1 + delta_eta e;
    empty: 0 (none). Needs yield_drift_m."""
    bouc_wen_integration: str = "backward_euler"
    """The update of the Bouc-Wen z over a drift increment, in every yielding story:
    "backward_euler" (first order, as OpenSees' BoucWen) or "trapezoidal" (second
    order)."""
    max_floors: int = MAX_FLOORS
    """Resource guard: more floors than this are refused before anything is built (the
    structure's matrices are dense: 3000 floors take hours); raise it to run a taller
    building."""

    def yielding(self) -> tuple:
        """Per story a :class:`~sstt_mj.structure.bouc_wen.BoucWen` or None (elastic);
        empty when no story yields."""
        from sstt_mj.structure.bouc_wen import BoucWen

        if not any(self.yield_drift_m):
            return ()
        out = []
        for j, xy in enumerate(self.yield_drift_m):
            if xy == 0:
                out.append(None)
                continue
            pick = lambda values, default: values[j] if values else default  # noqa: E731
            out.append(BoucWen(xy, pick(self.post_yield_ratio, 0.1),
                               pick(self.bouc_wen_n, 1.0), pick(self.bouc_wen_beta, 0.5),
                               pick(self.bouc_wen_delta_nu, 0.0),
                               pick(self.bouc_wen_delta_eta, 0.0), self.bouc_wen_integration))
        return tuple(out)

    def validate(self) -> None:
        w = "structure"
        _check(self.floors >= 2, f"{w}.floors", f"need >= 2 floors, got {self.floors}")
        _check(self.max_floors >= 2, f"{w}.max_floors", f"must be >= 2, got {self.max_floors}")
        _check(self.floors <= self.max_floors, f"{w}.floors",
               f"{self.floors} floors is more than the guard structure.max_floors = "
               f"{self.max_floors}; raise structure.max_floors to run it")
        _check(self.floor_mass_kg > 0, f"{w}.floor_mass_kg", "must be > 0")
        _check(self.first_frequency_hz > 0, f"{w}.first_frequency_hz", "must be > 0")
        _check(0 <= self.damping_ratio < 1, f"{w}.damping_ratio", "must be in [0, 1)")
        _check(self.damping_model in DAMPING_MODELS, f"{w}.damping_model",
               f"must be one of {DAMPING_MODELS}, got {self.damping_model!r}")
        _check(1 <= self.split_floor < self.floors, f"{w}.split_floor",
               f"must be in 1..{self.floors - 1}, got {self.split_floor}")
        default = StructureConfig.__dataclass_fields__
        for key, shorthand, what, positive in (
                ("floor_masses_kg", ("floor_mass_kg",), "floor", True),
                ("story_stiffness_n_per_m", ("first_frequency_hz",), "story", True),
                ("story_damping_n_s_per_m", ("damping_ratio", "damping_model"), "story",
                 False)):
            values = getattr(self, key)
            if not values:
                continue
            _check(len(values) == self.floors, f"{w}.{key}",
                   f"needs one value per {what} ({self.floors} for floors = {self.floors}), "
                   f"got {len(values)}")
            for j, v in enumerate(values):
                _check(math.isfinite(v) and (v > 0 if positive else v >= 0),
                       f"{w}.{key}[{j}]", f"must be {'> 0' if positive else '>= 0'} and "
                       f"finite, got {v:g} ({what} {j + 1})")
            for short in shorthand:
                _check(getattr(self, short) == default[short].default, f"{w}.{short}",
                       f"{key} replaces it: leave {short} at its default "
                       f"({default[short].default!r}) or drop {key}")
        for key, ok, what in (
                ("yield_drift_m", lambda v: v >= 0, ">= 0 (0: an elastic story)"),
                ("post_yield_ratio", lambda v: 0 <= v < 1, "in [0, 1)"),
                ("bouc_wen_n", lambda v: v >= 1, ">= 1"),
                ("bouc_wen_beta", lambda v: 0 <= v <= 1, "in [0, 1]"),
                ("bouc_wen_delta_nu", lambda v: v >= 0, ">= 0"),
                ("bouc_wen_delta_eta", lambda v: v >= 0, ">= 0")):
            values = getattr(self, key)
            if not values:
                continue
            _check(key == "yield_drift_m" or bool(self.yield_drift_m), f"{w}.{key}",
                   "needs yield_drift_m (the yielding stories' yield drifts)")
            _check(len(values) == self.floors, f"{w}.{key}",
                   f"needs one value per story ({self.floors} for floors = {self.floors}), "
                   f"got {len(values)}")
            for j, v in enumerate(values):
                _check(math.isfinite(v) and ok(v), f"{w}.{key}[{j}]",
                       f"must be {what} and finite, got {v:g} (story {j + 1})")
        integrations = ("backward_euler", "trapezoidal")  # sstt_mj.structure.bouc_wen
        _check(self.bouc_wen_integration in integrations, f"{w}.bouc_wen_integration",
               f"must be one of {integrations}, got {self.bouc_wen_integration!r}")


@dataclass(frozen=True)
class MotionConfig:
    file: str = ""
    """Path of an AT2, two-column or CSV record (relative: to the configuration file's
    folder); empty for the embedded default."""
    units: str = ""
    """Units of a two-column/CSV file ("g", "m/s2", "cm/s2", "mm/s2"); empty: g for a
    two-column file, the header's for a CSV file (one that names none is refused)."""
    target_pga_g: float = paper.TARGET_PGA_G
    """Scale the record to this PGA [g]; 0 keeps the record as it is."""
    baseline_order: int = -1
    """Polynomial baseline correction order 0..3; -1 for none."""
    highpass_hz: float = 0.0
    """Zero-phase Butterworth high-pass corner [Hz]; 0 for none."""
    start_s: float = 0.0
    """Start of the window of the record that is run [s] (its time origin moves there)."""
    duration_s: float = 0.0
    """Length of the window from ``start_s`` [s]; 0 for the rest of the record. The window is
    cut after the baseline correction and the high-pass (which see the whole record) and
    before the scaling, so it reaches ``target_pga_g`` (see ``pga_of``)."""
    window: str = ""
    """A strong-motion window instead of ``start_s``/``duration_s``: ``"arias-5-95"`` (from
    5 % to 95 % of the record's Arias intensity; any ``"arias-LOW-HIGH"``); empty: none."""
    pga_of: str = "window"
    """What ``target_pga_g`` is the PGA of: ``"window"`` (the part that is run) or
    ``"record"`` (the whole processed record, the window keeping that scale factor: the
    meaning of ``duration_s`` before ``sstt_mj.config/2``)."""
    records_dir: str = ""
    """Folder searched for a ``file`` given as a bare name that is not in the configuration's
    folder (relative: to that folder), before the folders of ``$SSTT_RECORDS``."""
    max_samples: int = MAX_RECORD_SAMPLES
    """Resource guard: a record file with more samples than this is refused while it is
    read (before its values are held in memory); raise it for a longer record."""

    def validate(self) -> None:
        w = "motion"
        _check(self.max_samples >= 2, f"{w}.max_samples", f"must be >= 2, got {self.max_samples}")
        _check(self.target_pga_g >= 0, f"{w}.target_pga_g", "must be >= 0")
        _check(-1 <= self.baseline_order <= 3, f"{w}.baseline_order", "must be -1..3")
        _check(self.highpass_hz >= 0, f"{w}.highpass_hz", "must be >= 0")
        _check(self.duration_s >= 0, f"{w}.duration_s", "must be >= 0")
        _check(self.start_s >= 0, f"{w}.start_s", "must be >= 0")
        _check(self.pga_of in PGA_OF, f"{w}.pga_of",
               f"must be one of {', '.join(PGA_OF)}, got {self.pga_of!r}")
        if self.window:
            arias_percents(self.window)
            _check(not (self.start_s or self.duration_s), f"{w}.window",
                   f"{self.window!r} sets the window itself: give start_s/duration_s "
                   "(--start/--duration) or window (--window), not both")


PGA_OF = ("window", "record")
"""What ``motion.target_pga_g`` is the PGA of (``motion.pga_of``)."""


def arias_percents(window: str) -> tuple[float, float]:
    """``"arias-5-95"`` -> ``(5.0, 95.0)``; anything else is a ConfigError."""
    parts = window.split("-")
    try:
        ok = len(parts) == 3 and parts[0] == "arias"
        low, high = (float(parts[1]), float(parts[2])) if ok else (0.0, 0.0)
    except ValueError:
        ok = False
    _check(ok and 0.0 <= low < high <= 100.0, "motion.window",
           f"{window!r} is not a window: write 'arias-LOW-HIGH' in % of the Arias "
           "intensity with 0 <= LOW < HIGH <= 100, e.g. 'arias-5-95'")
    return low, high


@dataclass(frozen=True)
class IntegrationConfig:
    dt_s: float = paper.DT_S
    gamma: float = paper.NEWMARK_GAMMA
    beta: float = paper.NEWMARK_BETA
    """Newmark's beta: 1/6 (linear acceleration, the paper's) is stable only for
    omega dt <= 2 sqrt(3) (dt <= 0.551 of the shortest period), checked for the entire
    structure and both substructures when the run is assembled; 0.25 (average
    acceleration) is unconditionally stable."""
    substeps: int = paper.SUBSTEPS
    """Physics/controller samples per structural step (4 gives 4 kHz at dt = 1 ms)."""
    divergence_limit_m: float = 10.0
    """A floor displacement beyond this stops the run as unstable."""
    max_steps: int = MAX_STEPS
    """Resource guard: a run of more structural steps than this (the record's duration
    over ``dt_s``) is refused before it starts (the histories it keeps grow with the
    steps); raise it for a longer run."""

    def validate(self) -> None:
        w = "integration"
        _check(self.divergence_limit_m > 0, f"{w}.divergence_limit_m", "must be > 0")
        _check(0 < self.dt_s <= 0.1, f"{w}.dt_s", f"must be in (0, 0.1] s, got {self.dt_s}")
        _check(self.gamma >= 0.5, f"{w}.gamma", "must be >= 1/2")
        _check(self.beta >= 0, f"{w}.beta", "must be >= 0")
        _check(1 <= self.substeps <= 100, f"{w}.substeps", "must be in 1..100")
        _check(self.max_steps >= 1, f"{w}.max_steps", f"must be >= 1, got {self.max_steps}")


@dataclass(frozen=True)
class InterfaceConfig:
    model: str = "cms"
    """"cms": the paper's closed-loop controlled mass; "ideal": the force is the reference."""
    delay_steps: int = paper.BASE_SHEAR_DELAY_STEPS
    """Structural steps between computing the base shear and applying it (paper: 1).
    0 is only possible with the ideal interface on the numerical twin (exact coupling)."""
    controller_reading: str = "corrected"
    """Reading of Eqn 3.2's garbled coefficient: "corrected" (5.3394e4) or "literal"."""
    controller_den: tuple[float, ...] = ()
    """Controller denominator to use instead of the paper's (highest power first)."""
    discretization: str = "tustin"
    command_limit_v: float = 500.0
    """Valve command clamp [V, the units of Eqn 3.1's input, which the paper does not name];
    0 for none. The default is 2.5 times the paper case's peak command (200.6 V on TCU068-E
    at 0.5 g, twin and MuJoCo rig alike), so the paper case never reaches it. (The command
    delay is ``actuator.added_delay_s``; ``interface.added_delay_s`` is read as its
    alias.)"""

    def validate(self) -> None:
        w = "interface"
        _check(self.model in ("cms", "ideal"), f"{w}.model",
               f"must be 'cms' or 'ideal', got {self.model!r}")
        _check(self.delay_steps in (0, 1), f"{w}.delay_steps", "must be 0 or 1")
        _check(not (self.delay_steps == 0 and self.model != "ideal"), f"{w}.delay_steps",
               "0 (no lag) needs model = 'ideal'")
        _check(self.controller_reading in paper.READINGS, f"{w}.controller_reading",
               f"must be one of {sorted(paper.READINGS)}")
        _check(self.discretization in ("tustin", "zoh"), f"{w}.discretization",
               "must be 'tustin' or 'zoh'")
        _check(self.command_limit_v >= 0, f"{w}.command_limit_v", "must be >= 0")
        _check(all(math.isfinite(c) for c in self.controller_den), f"{w}.controller_den",
               "coefficients must be finite")
        den = self.controller_den
        if den:
            order = len(paper.CONTROLLER_NUM) - 1
            _check(den[0] != 0, f"{w}.controller_den", f"the first coefficient (of the "
                   f"highest power) must be non-zero, got {list(den)}: write the "
                   "polynomial without leading zeros")
            _check(len(den) - 1 >= order, f"{w}.controller_den",
                   f"needs degree >= {order} (at least {order + 1} coefficients, highest "
                   f"power first) to keep Eqn 3.2 proper with its degree-{order} "
                   f"numerator, got {len(den)}")
            _check(abs(den[0]) >= 1e-12 * max(abs(c) for c in den), f"{w}.controller_den",
                   f"the leading coefficient of {list(den)} is more than 12 orders of "
                   "magnitude below the largest: a degenerate polynomial")


@dataclass(frozen=True)
class CompensatorConfig:
    kind: str = "none"
    """Delay/lag compensation of the interface force: "none" (the paper), "polynomial"
    (extrapolation of the reference, Horiuchi et al. 1999), "feedforward" (approximate
    inverse of the closed loop with a roll-off) or "adaptive" (tunes itself in the run)."""
    order: int = 2
    """Polynomial order of the extrapolation."""
    delay_s: float = 0.0
    """Delay the compensator assumes [s]; 0 lets it take the closed loop's own estimate."""
    rolloff_hz: float = 100.0
    """Corner of the roll-off filter that keeps the feedforward inverse proper [Hz] (at 30 Hz
    the roll-off's own lag destabilises the paper case; docs/controllers.md)."""
    forgetting: float = 0.999
    """Forgetting factor of the adaptive compensator's recursive least squares."""
    design_loop: str = "plant"
    """The closed force loop the compensator is designed on: "plant", the configured plant
    (Eqn 3.1 or ``actuator.plant_file``) under the controller, as identified on a fixed
    base; "in-situ", the loop as it sits on floor i (with the hydraulic actuator: its
    linearisation with the floor's motion and the interaction compensation in it,
    :func:`sstt_mj.assemble.in_situ_loop`)."""
    interaction: str = "none"
    """Compensation of the hydraulic actuator's natural velocity feedback, beside ``kind``:
    "none" or "floor-velocity" (the valve command plus ``interaction_gain`` times floor
    i's measured velocity; :mod:`controllers.interaction`, docs/hydraulics.md). Needs the
    MuJoCo rig."""
    interaction_gain_v_s_per_m: float = 0.0
    """``g`` of the floor-velocity compensation [V per m/s]; 0 takes ``-1 / v_nl`` of the
    hydraulic model's parameters (``v_nl = K_q k_v / A``, the free piston's velocity per
    volt). Required (nonzero) with the transfer-function actuator, which has no flow."""
    guide_friction_n_s_m: float = 0.0
    """The controlled mass's guide friction fed forward into the reference [N s/m]: the
    controller tracks ``reference - b v_rel`` (``v_rel`` the measured stroke rate), so that
    floor i, which takes the rod force plus the guides' friction, gets the reference; 0
    for none. The hydraulic model's fitted ``b`` is its ``viscous_friction_n_s_m``
    (docs/hydraulics.md). Needs the MuJoCo rig."""
    interaction_fraction: float = 1.0
    """The share of that gain fed back [-]: 1 compensates the natural velocity feedback
    exactly; less leaves part of it (with a 140 kg mass and Eqn 3.2 the full gain
    destabilises a 13 Hz mode and 0.6 does not: docs/hydraulics.md)."""

    def validate(self) -> None:
        w = "compensator"
        _check(self.interaction in INTERACTIONS, f"{w}.interaction",
               f"must be one of {INTERACTIONS}")
        _check(self.design_loop in ("plant", "in-situ"), f"{w}.design_loop",
               "must be 'plant' or 'in-situ'")
        _check(math.isfinite(self.guide_friction_n_s_m) and self.guide_friction_n_s_m >= 0,
               f"{w}.guide_friction_n_s_m", "must be a finite number >= 0")
        _check(math.isfinite(self.interaction_gain_v_s_per_m),
               f"{w}.interaction_gain_v_s_per_m", "must be a finite number")
        _check(math.isfinite(self.interaction_fraction)
               and 0.0 < self.interaction_fraction <= 2.0,
               f"{w}.interaction_fraction", "must be in (0, 2]")
        _check(self.kind in COMPENSATORS, f"{w}.kind", f"must be one of {COMPENSATORS}")
        _check(0 <= self.order <= 4, f"{w}.order", "must be 0..4")
        _check(0 <= self.delay_s <= 0.5, f"{w}.delay_s", "must be in [0, 0.5] s")
        _check(self.rolloff_hz > 0, f"{w}.rolloff_hz", "must be > 0")
        _check(0.9 <= self.forgetting <= 1.0, f"{w}.forgetting", "must be in [0.9, 1]")


@dataclass(frozen=True)
class CmsConfig:
    """The controlled mass and the stroke it may travel. (The force capacity is the
    actuator's: ``actuator.force_capacity_n``; ``cms.force_capacity_n`` is read as its
    alias.)"""

    mass_kg: float = paper.CMS_MASS_KG
    stroke_limit_m: float = paper.STROKE_LIMIT_M

    def validate(self) -> None:
        for name in ("mass_kg", "stroke_limit_m"):
            _check(getattr(self, name) > 0, f"cms.{name}", "must be > 0")


@dataclass(frozen=True)
class TableConfig:
    """The shake table's limits, against which ``sstt plan`` and every report set what the
    test demands of it (:mod:`sstt_mj.plan`).

    The defaults are **assumed**, not any particular table's: a small uniaxial
    servo-hydraulic table of +-150 mm, 1 m/s, 2 g (bare table), a 50 kN drive and a 1 t
    payload. Give your table's. The platen's moving mass is ``rig.table_mass_kg``.
    """

    stroke_m: float = 0.15
    """Displacement the table can travel either side of centre [m]."""
    velocity_m_s: float = 1.0
    """Peak velocity [m/s]."""
    acceleration_m_s2: float = 2.0 * 9.80665
    """Peak acceleration [m/s^2]."""
    force_n: float = 50.0e3
    """Force of the table's drive [N]: against the platen's mass times its acceleration
    plus the base shear of the specimen on it."""
    payload_kg: float = 1000.0
    """Mass the table may carry [kg]: against the experimental floors plus the controlled
    mass."""

    def validate(self) -> None:
        for name in ("stroke_m", "velocity_m_s", "acceleration_m_s2", "force_n",
                     "payload_kg"):
            _check(getattr(self, name) > 0, f"table.{name}", "must be > 0")


_RIG = MuJoCoRigOptions()
"""The MuJoCo rig's defaults: the ``[rig]`` section's defaults are these."""


@dataclass(frozen=True)
class RigConfig:
    kind: str = "twin"
    """"twin": the numerical experimental substructure (the paper's method);
    "mujoco": the MuJoCo virtual rig (assets/mjcf)."""
    table: str = _RIG.table
    """MuJoCo rig table drive: "ideal" (acceleration = ground motion) or "servo"."""
    servo_bandwidth_hz: float = _RIG.servo_bandwidth_hz
    """Closed-loop bandwidth of the servo table's displacement controller [Hz]."""
    servo_damping_ratio: float = _RIG.servo_damping_ratio
    table_mass_kg: float = _RIG.table_mass_kg
    """Moving mass of the shake table platen [kg] (servo mode)."""
    end_stops: bool = _RIG.end_stops
    """Simulate the actuator's end stops at +-stroke; false lets the stroke run free
    (the run still reports the demand against the real stroke)."""
    stop_stiffness_n_per_m: float = _RIG.stop_stiffness_n_per_m
    """Stiffness of an end stop's contact [N/m]."""
    stop_damping_ratio: float = _RIG.stop_damping_ratio
    mount_stiffness_n_per_m: float = _RIG.mount_stiffness_n_per_m
    """Flexibility of the actuator's mount on floor i [N/m]; 0 for a rigid mount. A plant
    mismatch: the identified Eqn 3.1 knows nothing of it."""
    mount_damping_ratio: float = _RIG.mount_damping_ratio
    load_cell: str = _RIG.load_cell
    """Where the MuJoCo rig's load cell sits: "piston" (in line with the rod, the paper's
    911D) or "mount" (between the actuator's flexible mount and floor i, so that the
    controller feeds back the mount's dynamics; needs mount_stiffness_n_per_m > 0)."""
    noise_seed: int = _RIG.noise_seed
    accel_noise_rms_m_s2: float = _RIG.accel_noise_rms_m_s2
    force_noise_rms_n: float = _RIG.force_noise_rms_n
    displacement_noise_rms_m: float = _RIG.displacement_noise_rms_m

    def validate(self) -> None:
        w = "rig"
        _check(self.kind in RIG_KINDS, f"{w}.kind", f"must be one of {RIG_KINDS}")
        _check(0 <= self.noise_seed < 2 ** 63, f"{w}.noise_seed",
               f"must be an integer >= 0 (a seed of numpy's generator), got {self.noise_seed}")
        _check(self.table in ("ideal", "servo"), f"{w}.table", "must be 'ideal' or 'servo'")
        _check(self.load_cell in ("piston", "mount"), f"{w}.load_cell",
               "must be 'piston' or 'mount'")
        _check(self.load_cell == "piston" or self.mount_stiffness_n_per_m > 0,
               f"{w}.load_cell", "'mount' needs a flexible mount (mount_stiffness_n_per_m > 0)")
        for name in ("servo_bandwidth_hz", "servo_damping_ratio", "table_mass_kg",
                     "stop_stiffness_n_per_m"):
            _check(getattr(self, name) > 0, f"{w}.{name}", "must be > 0")
        for name in ("stop_damping_ratio", "accel_noise_rms_m_s2", "force_noise_rms_n",
                     "displacement_noise_rms_m", "mount_stiffness_n_per_m",
                     "mount_damping_ratio"):
            _check(getattr(self, name) >= 0, f"{w}.{name}", "must be >= 0")
        _check(not (self.kind == "twin" and self.table != "ideal"), f"{w}.table",
               "the numerical twin has an ideal table only; use kind = 'mujoco' for 'servo'")
        _check(not (self.kind == "twin" and self.mount_stiffness_n_per_m),
               f"{w}.kind", "mount flexibility needs kind = 'mujoco'")


RIG_KINDS = ("twin", "mujoco")

ACTUATOR_MODELS = ("transfer-function", "hydraulic")


@dataclass(frozen=True)
class ActuatorConfig:
    """Everything about the actuator (docs/hydraulics.md): its model, its parameters, the
    command delay, the seal friction and the force capacity.

    Old spellings are read as aliases (:data:`ALIASES`): ``interface.added_delay_s``,
    ``rig.piston_friction_n``, ``cms.force_capacity_n``; a file is written with the new
    keys, and a file setting both an old and its new key is refused.
    """

    model: str = "transfer-function"
    """"transfer-function": the identified Eqn 3.1 as a force source (the paper case);
    "hydraulic": the physical servo-hydraulic actuator (servo-valve, oil column, seals),
    which needs ``rig.kind = "mujoco"``."""
    plant_file: str = ""
    """The identified plant (valve command to force) of the transfer-function model, and
    of the force loop that compensators and ``sstt design`` analyse: the ``plant_fit.json``
    or ``plant_ss.json`` of ``sstt identify``, or a plain ``{"num": [...], "den": [...]}``
    continuous transfer function (:func:`controllers.plant_file.load_plant`); empty for
    Eqn 3.1 (:mod:`sstt_mj.paper_case`). Path resolved like ``motion.file``. With
    ``model = "hydraulic"`` it is only the plant the compensators and ``sstt design`` work
    on; the hydraulic model's own parameters come from ``parameters_file`` (fit them to the
    same file with ``sstt fit-actuator --plant FILE``)."""
    parameters_file: str = ""
    """JSON of hydraulic parameters (HydraulicParameters field names; missing fields and
    an empty path take the set fitted to Eqn 3.1)."""
    substeps: int = 2
    """Internal steps of the hydraulic model per physics sample."""
    added_delay_s: float = 0.0
    """Extra pure delay of the valve command [s] (a plant mismatch: DAQ, network or valve
    latency), rounded to whole physics samples; 0 for none. With the hydraulic model it adds
    to the spool's own delay. Alias: ``interface.added_delay_s``."""
    seal_friction_n: float = 0.0
    """Coulomb friction of the piston's seals [N]; 0 for none (a plant mismatch). The one
    friction key: the hydraulic model's ``coulomb_friction_n`` (replacing the parameter
    set's value when > 0), the MuJoCo ``frictionloss`` of the piston joint with the
    transfer-function model (MuJoCo rig only). Alias: ``rig.piston_friction_n``."""
    force_capacity_n: float = paper.FORCE_CAPACITY_N
    """The actuator's force capacity [N] (the 911D's 24.5 kN dynamic rating): the clamp of
    the transfer-function actuator and the MuJoCo motor's force range. The hydraulic
    model's pressure force is bounded by ``A (P_s - P_r)`` itself (24.5 kN for the fitted
    set). Alias: ``cms.force_capacity_n``."""
    hydraulic: tuple[tuple[str, float], ...] = ()
    """Per-parameter overrides of the hydraulic model, ``[actuator.hydraulic]
    bulk_modulus_pa = 0.5e9``: over the fitted default or ``parameters_file``, each inside
    its physical bounds (:data:`~sstt_mj.experimental.hydraulic.PARAMETER_BOUNDS`).
    ``coulomb_friction_n`` is ``seal_friction_n``."""

    def validate(self) -> None:
        w = "actuator"
        _check(self.model in ACTUATOR_MODELS, f"{w}.model",
               f"must be one of {ACTUATOR_MODELS}, got {self.model!r}")
        _check(1 <= self.substeps <= 20, f"{w}.substeps", "must be in 1..20")
        _check(0 <= self.added_delay_s <= 1.0, f"{w}.added_delay_s", "must be in [0, 1] s")
        _check(self.seal_friction_n >= 0, f"{w}.seal_friction_n", "must be >= 0")
        _check(self.force_capacity_n > 0, f"{w}.force_capacity_n", "must be > 0")
        _check(not (self.parameters_file and self.model != "hydraulic"),
               f"{w}.parameters_file", "only with model = 'hydraulic'")
        _check(not (self.hydraulic and self.model != "hydraulic"), f"{w}.hydraulic",
               "overrides of the hydraulic parameters only with model = 'hydraulic'")
        from sstt_mj.experimental.hydraulic import check_bounds

        for key, value in self.hydraulic:
            _check(key != "coulomb_friction_n", f"{w}.hydraulic.{key}",
                   "the seal friction is actuator.seal_friction_n (one friction key)")
            problem = check_bounds(key, value)
            _check(problem is None, f"{w}.hydraulic.{key}", problem or "")
        if self.parameters_file:
            _check(Path(self.parameters_file).expanduser().is_file(),
                   f"{w}.parameters_file", f"{self.parameters_file}: file not found")
        if self.plant_file:
            from controllers.plant_file import PlantFileError, load_plant

            try:
                load_plant(self.plant_file)
            except PlantFileError as exc:
                raise ConfigError(f"{w}.plant_file: {exc}") from None


@dataclass(frozen=True)
class ControllerConfig:
    """Your force controller in place of Eqn 3.2 (docs/controllers.md, "Your controller"):
    a controller ``file`` or a Python ``class``, not both; empty: Eqn 3.2 as configured in
    ``[interface]``. Relative paths are resolved against the configuration file's folder."""

    file: str = ""
    """A controller file (:func:`controllers.controller_file.load_controller`: JSON or TOML,
    a discrete state space or transfer function at the rig's force-loop rate,
    ``integration.substeps / integration.dt_s``)."""
    class_name: str = ""
    """TOML key ``class``: ``"module:Class"`` (a dotted module on the Python path, or a
    ``.py`` file) with ``step(reference, measurement) -> command`` (and ``reset()``),
    made with the keyword arguments of ``[controller.arguments]``."""
    arguments: tuple[tuple[str, Any], ...] = ()
    """``[controller.arguments]``: keyword arguments of the class (numbers, strings,
    booleans or lists of them)."""

    TOML_KEYS = {"class": "class_name"}
    """TOML keys that are not the field's name (``class`` is a Python keyword)."""

    def validate(self) -> None:
        w = "controller"
        _check(not (self.file and self.class_name), f"{w}.file",
               "give a controller file or a class, not both (controller.class is set too)")
        _check(not (self.arguments and not self.class_name), f"{w}.arguments",
               "are the keyword arguments of controller.class, which is not set")


def _check_controller(cfg) -> None:
    """``[controller]`` against the interface and the rate: the file or class is loaded
    and checked (rate, finiteness, poles; import, step) when the configuration is made."""
    c, itf = cfg.controller, cfg.interface
    if not (c.file or c.class_name):
        return
    key = "controller.file" if c.file else "controller.class"
    _check(itf.model == "cms", key, "needs interface.model = 'cms' (the ideal interface "
           "has no force loop)")
    default = InterfaceConfig()
    for name in ("controller_reading", "controller_den", "discretization",
                 "command_limit_v"):
        _check(getattr(itf, name) == getattr(default, name), f"interface.{name}",
               f"configures Eqn 3.2, which {key} replaces: leave it at its default "
               f"({getattr(default, name)!r}); a controller file carries its own "
               "command_limit")
    from controllers.controller_file import ControllerFileError, load_class, load_controller

    rate = cfg.integration.substeps / cfg.integration.dt_s
    try:
        if c.file:
            load_controller(c.file, rate)
        else:
            load_class(c.class_name, dict(c.arguments), rate)
    except ControllerFileError as exc:
        raise ConfigError(f"{key}: {exc}") from None


def resolve_paths(data: dict, base_dir) -> dict:
    """``data`` (the sections of a configuration file) with the relative paths of
    ``[controller]`` (``file``, a ``.py`` module of ``class``) made absolute against
    ``base_dir``, the folder of the file that names them."""
    data = _resolve_computational_paths(_resolve_input_paths(data, base_dir), base_dir)
    return _resolve_section_paths(data, base_dir, "controller", "file", "class")


def _resolve_section_paths(data: dict, base_dir, section: str, file_key: str,
                           module_key: str) -> dict:
    """``data`` with ``[section]``'s relative ``file_key`` and the ``.py`` module of its
    ``module_key`` (``path.py:Name``) made absolute against ``base_dir``."""
    sec = data.get(section)
    if not isinstance(sec, dict):
        return data
    sec = dict(sec)

    def absolute(p):
        p = Path(p).expanduser()
        return str(p if p.is_absolute() else (Path(base_dir) / p).resolve())

    if isinstance(sec.get(file_key), str) and sec[file_key]:
        sec[file_key] = absolute(sec[file_key])
    spec = sec.get(module_key)
    if isinstance(spec, str) and ":" in spec and spec.rpartition(":")[0].endswith(".py"):
        module, _, name = spec.rpartition(":")
        sec[module_key] = f"{absolute(module)}:{name}"
    return {**data, section: sec}


ENGINES = ("newmark", "opensees")


@dataclass(frozen=True)
class ComputationalConfig:
    """The computational substructure's engine and model (docs/computational.md).

    Default: the built-in Newmark on the building's floors above the split. Paths are
    resolved against the folder of the configuration file that names them."""

    engine: str = "newmark"
    """"newmark": the built-in Newmark (linear, or Newton iterations on Bouc-Wen stories);
    "opensees": OpenSeesPy (the optional extra ``sstt-mj[opensees]``), one per process."""
    matrices_file: str = ""
    """A general linear substructure from matrices instead of the building's upper floors:
    an .npz or .csv of M, C, K, influence, shear_k, shear_c (docs/computational.md);
    engine "newmark" only. Empty: the building's floors i+1..n."""
    opensees_model: str = ""
    """engine "opensees": your own OpenSees model, ``module:function`` or
    ``path/to/file.py:function``; the function builds nodes, masses, materials, elements
    and the interface node's fixity (the backend owns the excitation, the integrator and
    the analysis). Empty: the building's floors i+1..n built in OpenSees."""
    opensees_interface_node: int = -1
    """Tag of your model's node at floor i (fixed in ``opensees_dof``); needs
    opensees_model."""
    opensees_recorded_nodes: tuple[float, ...] = ()
    """Tags of the nodes recorded as the floors above i, bottom first (the last is the top
    floor of the errors); needs opensees_model."""
    opensees_dof: int = 1
    """The DOF of your model along the shaking (the excitation's direction)."""

    def validate(self) -> None:
        w = "computational"
        _check(self.engine in ENGINES, f"{w}.engine",
               f"must be one of {ENGINES}, got {self.engine!r}")
        _check(not (self.matrices_file and self.engine != "newmark"), f"{w}.matrices_file",
               "only with engine = 'newmark' (an OpenSees model is opensees_model)")
        _check(not (self.opensees_model and self.engine != "opensees"), f"{w}.opensees_model",
               "only with engine = 'opensees'")
        model = self.opensees_model
        if model:
            module, _, name = model.rpartition(":")
            _check(bool(module) and name.isidentifier(), f"{w}.opensees_model",
                   f"must be 'module:function' or 'file.py:function', got {model!r}")
            if module.endswith(".py"):
                _check(Path(module).expanduser().is_file(), f"{w}.opensees_model",
                       f"{module}: file not found")
            _check(self.opensees_interface_node >= 0, f"{w}.opensees_interface_node",
                   "needed with opensees_model (the tag of the node at floor i, >= 0)")
            nodes = self.opensees_recorded_nodes
            _check(len(nodes) > 0, f"{w}.opensees_recorded_nodes",
                   "needed with opensees_model (the nodes above floor i, bottom first)")
            for j, v in enumerate(nodes):
                _check(v == int(v) and v >= 0, f"{w}.opensees_recorded_nodes[{j}]",
                       f"must be a node tag (an integer >= 0), got {v:g}")
            _check(int(self.opensees_interface_node) not in [int(v) for v in nodes],
                   f"{w}.opensees_recorded_nodes", "must not hold the interface node")
            _check(self.opensees_dof >= 1, f"{w}.opensees_dof", "must be >= 1")
        else:
            for key in ("opensees_interface_node", "opensees_recorded_nodes", "opensees_dof"):
                default = ComputationalConfig.__dataclass_fields__[key].default
                _check(getattr(self, key) == default, f"{w}.{key}",
                       "only with opensees_model (your own OpenSees model)")
        if self.matrices_file:
            from sstt_mj.structure.matrices import MatrixFileError, load_matrices

            try:
                load_matrices(self.matrices_file)
            except MatrixFileError as exc:
                raise ConfigError(f"{w}.matrices_file: {exc}") from None


def _resolve_computational_paths(data: dict, base_dir) -> dict:
    """``[computational]``'s relative ``matrices_file`` and ``.py`` model made absolute
    against ``base_dir``."""
    return _resolve_section_paths(data, base_dir, "computational", "matrices_file",
                                  "opensees_model")


def check_run_length(cfg, duration_s: float, source: str = "the record") -> int:
    """The structural steps of a run of ``duration_s`` at ``integration.dt_s``; more than
    ``integration.max_steps`` (the resource guard) is a ConfigError saying how to run it
    (a shorter ``motion.duration_s`` or a larger ``integration.max_steps``)."""
    it = cfg.integration
    steps = float(duration_s) / it.dt_s
    _check(math.isfinite(steps) and steps <= it.max_steps, "integration.max_steps",
           f"{source} lasts {duration_s:.6g} s: {steps:.4g} steps of dt_s = {it.dt_s:g} s, "
           f"more than the guard integration.max_steps = {it.max_steps}; use "
           "motion.duration_s (--duration) to run its first seconds, or raise "
           "integration.max_steps")
    return int(math.floor(steps + 1e-9))  # the slack of GroundMotion.resampled


def _check_actuator_against_rig(actuator: ActuatorConfig, rig: RigConfig) -> None:
    _check(not (rig.kind == "twin" and actuator.seal_friction_n), "actuator.seal_friction_n",
           "seal friction needs rig.kind = 'mujoco'")
    if actuator.model != "hydraulic":
        return
    _check(rig.kind == "mujoco", "actuator.model",
           "'hydraulic' needs rig.kind = 'mujoco' (the numerical twin exchanges forces "
           f"once per structural step, too slowly for an oil column; rig.kind is "
           f"{rig.kind!r})")


ALIASES = {("interface", "added_delay_s"): ("actuator", "added_delay_s"),
           ("rig", "piston_friction_n"): ("actuator", "seal_friction_n"),
           ("cms", "force_capacity_n"): ("actuator", "force_capacity_n")}
"""Old spellings of moved keys: ``(section, key)`` -> ``(section, key)`` of today."""


def canonical_key(section: str, key: str) -> tuple[str, str]:
    """Today's ``(section, key)`` of a possibly old spelling (:data:`ALIASES`)."""
    return ALIASES.get((section, key), (section, key))


def _resolve_aliases(data: dict, where: str) -> dict:
    """``data`` (sections of a file) with old spellings moved to today's keys; a file that
    sets both an old key and its new one is refused naming both."""
    out = {name: dict(values) if isinstance(values, dict) else values
           for name, values in data.items()}
    for (old_sec, old_key), (new_sec, new_key) in ALIASES.items():
        sec = out.get(old_sec)
        if not isinstance(sec, dict) or old_key not in sec:
            continue
        target = out.setdefault(new_sec, {})
        _check(isinstance(target, dict), f"{where}: [{new_sec}]", "must be a table")
        _check(new_key not in target, f"{where}: {old_sec}.{old_key}",
               f"sets the same thing as {new_sec}.{new_key} (its old spelling): "
               f"keep only {new_sec}.{new_key}")
        target[new_key] = sec.pop(old_key)
    return out


@dataclass(frozen=True)
class RunConfig:
    structure: StructureConfig = field(default_factory=StructureConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    integration: IntegrationConfig = field(default_factory=IntegrationConfig)
    interface: InterfaceConfig = field(default_factory=InterfaceConfig)
    compensator: CompensatorConfig = field(default_factory=CompensatorConfig)
    cms: CmsConfig = field(default_factory=CmsConfig)
    rig: RigConfig = field(default_factory=RigConfig)
    actuator: ActuatorConfig = field(default_factory=ActuatorConfig)
    table: TableConfig = field(default_factory=TableConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    computational: ComputationalConfig = field(default_factory=ComputationalConfig)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            getattr(self, f.name).validate()
        _check_actuator_against_rig(self.actuator, self.rig)
        _check_controller(self)

    # ---- conversions ----------------------------------------------------------------
    def to_dict(self) -> dict[str, dict[str, Any]]:
        out = {}
        for f in dataclasses.fields(self):
            sec = dataclasses.asdict(getattr(self, f.name))
            out[f.name] = {k: list(v) if isinstance(v, tuple) else v for k, v in sec.items()}
        overrides = out["actuator"].pop("hydraulic")
        if overrides:
            out["actuator"]["hydraulic"] = {k: v for k, v in overrides}
        ctrl = self.controller
        out["controller"] = {"file": ctrl.file, "class": ctrl.class_name}
        if ctrl.arguments:
            out["controller"]["arguments"] = {k: list(v) if isinstance(v, tuple) else v
                                              for k, v in ctrl.arguments}
        return out

    def to_toml(self) -> str:
        return ("# sstt_mj run configuration (re-run with: sstt run --config THIS_FILE)\n"
                + tomli_w.dumps({"schema": CONFIG_SCHEMA, **self.to_dict()}))

    def save(self, path) -> Path:
        path = Path(path)
        _files.write_text(path, self.to_toml())
        return path

    @classmethod
    def from_dict(cls, data: dict, where: str = "config") -> "RunConfig":
        sections = {}
        known = {f.name: f.type for f in dataclasses.fields(cls)}
        data = dict(data)
        schema = data.pop("schema", CONFIG_SCHEMA)
        _check(schema == CONFIG_SCHEMA, f"{where}: schema",
               f"{schema!r} is not {CONFIG_SCHEMA!r}, the layout this sstt_mj reads (a file "
               "written by another version of sstt_mj: use that version, or write it anew)")
        data = _resolve_aliases(data, where)
        for name, values in data.items():
            _check(name in known, f"{where}: [{name}]",
                   f"unknown section (known: {', '.join(known)})")
            _check(isinstance(values, dict), f"{where}: [{name}]", "must be a table")
            sec_cls = _SECTIONS[name]
            sections[name] = _build(sec_cls, values, f"{where}: {name}")
        try:
            return cls(**sections)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None

    @classmethod
    def load(cls, path) -> "RunConfig":
        """The configuration file ``path``; one without ``schema`` (written before
        ``sstt_mj.config/2``) is migrated by :func:`migrate_config`."""
        data = migrate_config(read_toml(path))
        try:
            data = resolve_paths(data, Path(path).resolve().parent)
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc}") from None
        return cls.from_dict(data, where=str(path))

    def replace(self, **sections: dict[str, Any]) -> "RunConfig":
        """A copy with some fields changed: ``cfg.replace(motion={"target_pga_g": 0.3})``."""
        data = self.to_dict()
        for name, values in sections.items():
            _check(name in data, name, "unknown section")
            for key, value in values.items():
                sec, key = canonical_key(name, key)
                data[sec][key] = value
        return RunConfig.from_dict(data, where="override")


CONFIG_SCHEMA = "sstt_mj.config/2"
"""Version of the configuration's layout, the top-level ``schema`` key of ``config.toml``
(named like ``summary.json``'s ``sstt_mj.summary/2``). ``/2``: ``motion.duration_s`` is a window
cut before the scaling (with ``motion.start_s``, ``motion.window``, ``motion.pga_of``). A file
without it is ``/1`` and is migrated (:func:`migrate_config`); another value is refused."""


def migrate_config(data: dict) -> dict:
    """A configuration file's sections read as ``sstt_mj.config/2``. Without ``schema``
    (``/1``), ``motion.duration_s`` kept the first seconds of the record scaled as a whole;
    such a file gets ``motion.pga_of = "record"``, which is that run again, bit for bit
    (docs/records.md). Nothing else changed meaning."""
    if "schema" in data:
        return data
    data = {**data, "schema": CONFIG_SCHEMA}
    motion = data.get("motion")
    if isinstance(motion, dict) and motion.get("duration_s") and "pga_of" not in motion:
        data["motion"] = {**motion, "pga_of": "record"}
    return data


_SECTIONS = {"structure": StructureConfig, "motion": MotionConfig,
             "integration": IntegrationConfig, "interface": InterfaceConfig,
             "compensator": CompensatorConfig,
             "cms": CmsConfig, "rig": RigConfig, "actuator": ActuatorConfig,
             "table": TableConfig, "controller": ControllerConfig,
             "computational": ComputationalConfig}


def _build(sec_cls, values: dict, where: str):
    fields = {f.name: f for f in dataclasses.fields(sec_cls)}
    toml_keys = getattr(sec_cls, "TOML_KEYS", {})
    fields.update({k: fields.pop(v) for k, v in toml_keys.items()})
    kwargs = {}
    for key, value in values.items():
        _check(key in fields, f"{where}.{key}",
               f"unknown key (known: {', '.join(fields)})")
        if sec_cls is ActuatorConfig and key == "hydraulic":
            kwargs[key] = _overrides(value, f"{where}.{key}")
            continue
        if sec_cls is ControllerConfig and key == "arguments":
            kwargs[key] = _arguments(value, f"{where}.{key}")
            continue
        if key in toml_keys:
            kwargs[toml_keys[key]] = _coerce(value, fields[key].default, f"{where}.{key}")
            continue
        default = fields[key].default
        kwargs[key] = _coerce(value, default, f"{where}.{key}")
    return sec_cls(**kwargs)


def _overrides(values, where: str) -> tuple[tuple[str, float], ...]:
    """``[actuator.hydraulic]``: a table of numbers, kept as sorted ``(key, value)`` pairs."""
    _check(isinstance(values, dict), where, f"must be a table, got {values!r}")
    return tuple((key, _coerce(v, 0.0, f"{where}.{key}")) for key, v in sorted(values.items()))


def _arguments(values, where: str) -> tuple[tuple[str, Any], ...]:
    """``[controller.arguments]``: a table of numbers, strings, booleans or lists of them,
    kept as sorted ``(key, value)`` pairs (lists as tuples)."""
    _check(isinstance(values, dict), where, f"must be a table, got {values!r}")
    scalar = (int, float, str, bool)
    out = []
    for key, v in sorted(values.items()):
        ok = isinstance(v, scalar) or (isinstance(v, (list, tuple))
                                       and all(isinstance(x, scalar) for x in v))
        _check(ok, f"{where}.{key}", f"must be a number, string, boolean or a list of "
               f"them, got {v!r}")
        _check(not isinstance(v, float) or math.isfinite(v), f"{where}.{key}",
               "must be finite")
        out.append((key, tuple(v) if isinstance(v, (list, tuple)) else v))
    return tuple(out)


def _coerce(value, default, where: str):
    if isinstance(default, bool):
        _check(isinstance(value, bool), where, f"must be true or false, got {value!r}")
        return value
    if isinstance(default, int):
        _check(isinstance(value, int) and not isinstance(value, bool), where,
               f"must be an integer, got {value!r}")
        return value
    if isinstance(default, float):
        _check(isinstance(value, (int, float)) and not isinstance(value, bool), where,
               f"must be a number, got {value!r}")
        _check(math.isfinite(value), where, "must be finite")
        return float(value)
    if isinstance(default, str):
        _check(isinstance(value, str), where, f"must be a string, got {value!r}")
        return value
    if isinstance(default, tuple):
        _check(isinstance(value, (list, tuple)), where, f"must be a list, got {value!r}")
        _check(all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value),
               where, "must be a list of numbers")
        return tuple(float(v) for v in value)
    raise ConfigError(f"{where}: unsupported field type")  # pragma: no cover
