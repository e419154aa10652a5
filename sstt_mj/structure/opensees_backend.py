"""OpenSees (OpenSeesPy) as the computational engine: the optional extra ``sstt-mj[opensees]``.

The model
---------
Either the building's floors above the split, built from the same description as the
built-in Newmark (:func:`build_chain`: a 1-D model, node 0 at floor ``i`` fixed, node ``j``
at floor ``i+j`` with the floor's mass, a ``zeroLength`` element per story whose material
is ``Elastic`` or ``BoucWen`` (the parameters of :mod:`sstt_mj.structure.bouc_wen`:
``ko = k0``, ``alpha``, ``n``, ``gamma_OS = gamma / x_y^n``, ``beta_OS = beta / x_y^n``,
``Ao = 1``, no degradation) in parallel with a ``Viscous`` story dashpot; Rayleigh damping
``C = a0 M + a1 K_init`` through ``rayleigh`` and the elements' ``-doRayleigh``), or your
own model: a Python function ``build(ops)`` named ``module:function`` (or ``file.py:function``) that, given the
``openseespy.opensees`` module, creates the model builder, nodes, masses, materials,
elements and damping, with the interface node (floor ``i``) fixed in the shaking's DOF.
It must not create time series, patterns or an analysis: the backend owns them.

The step
--------
The backend owns the excitation, the integrator and the analysis: Newmark with the
configured gamma and beta (1/2, 1/6 by default), ``NormDispIncr`` at 1e-12 m with Newton
(at most 50 iterations; a linear model converges in one), and as the load of every step a
``UniformExcitation`` in the shaking's DOF whose ``Constant`` series is the separation
floor's absolute acceleration at the end of the step (removed and replaced each step), so
the DOFs are relative to floor ``i`` as in the built-in. One ``analyze(1, dt)`` per
structural step from the coupling loop; the base shear is minus the interface node's
reaction in that DOF (``reactions -dynamic``: the element forces with their Rayleigh damping; keep
no mass on the interface node, floor ``i``'s mass is the experimental part's). A failed step raises
:class:`OpenSeesAnalysisError` naming the step and the time.

One per process
---------------
OpenSeesPy holds one global domain per process, so one OpenSees-backed substructure can
exist per process: a second one while the first is alive is refused
(:class:`OpenSeesBusyError`); :meth:`OpenSeesSubstructure.close` (or its garbage
collection) frees the domain. Sweeps run their points in worker processes, each with its
own domain. This guard is the module's only state, and it mirrors OpenSees' own.
"""

from __future__ import annotations

import importlib
import importlib.util
import weakref
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sstt_mj.config import ConfigError

TOLERANCE_M = 1e-12
MAX_ITERATIONS = 50
_owner: list = [None]   # weakref to the substructure that holds the domain


class OpenSeesAnalysisError(ConfigError):
    """An OpenSees step failed to converge; ``step`` and ``time_s`` say where."""

    def __init__(self, message: str, step: int, time_s: float):
        super().__init__(message)
        self.step, self.time_s = step, time_s


class OpenSeesBusyError(ConfigError):
    """A second OpenSees-backed model in a process whose domain is taken."""


def opensees_module():
    """``openseespy.opensees``, or a ConfigError saying how to install it."""
    try:
        import openseespy.opensees as ops
    except ImportError as exc:
        raise ConfigError(
            "computational.engine: 'opensees' needs OpenSeesPy: pip install 'sstt-mj[opensees]'"
            f" (and on Debian/Ubuntu: apt-get install libblas3 liblapack3) ({exc})") from None
    return ops


@dataclass(frozen=True)
class RecordedDofs:
    """What the coupling loop needs of a substructure's DOFs: their floor numbers."""

    floors: tuple[int, ...]

    @property
    def ndof(self) -> int:
        return len(self.floors)


def bouc_wen_arguments(k0: float, p) -> tuple[float, ...]:
    """``alpha, ko, n, gamma, beta, Ao, deltaA, deltaNu, deltaEta, tol`` of OpenSees'
    ``BoucWen`` for a :class:`~sstt_mj.structure.bouc_wen.BoucWen` story of stiffness
    ``k0`` (its ``z`` in metres; tolerance on it 1e-12 of the yield drift)."""
    xn = p.yield_drift ** p.n
    return (p.post_yield_ratio, k0, p.n, p.gamma / xn, p.beta / xn, 1.0, 0.0, 0.0, 0.0,
            1e-12 * p.yield_drift)


def build_chain(ops, masses, stiffnesses, dashpots, yielding=(), rayleigh=(0.0, 0.0)):
    """Build a shear chain in OpenSees: node 0 fixed (the base), nodes ``1..nd`` with the
    floor masses, story ``j`` a zeroLength of its spring (Elastic or BoucWen) and dashpot
    (Viscous, when > 0); ``rayleigh = (a0, a1)`` adds ``a0 M + a1 K_init`` (the
    zeroLength elements with ``-doRayleigh 1``, which they lack by default). Returns the
    node tags ``1..nd``."""
    ops.model("basic", "-ndm", 1, "-ndf", 1)
    ops.node(0, 0.0)
    ops.fix(0, 1)
    for j, (m, k, c) in enumerate(zip(masses, stiffnesses, dashpots), start=1):
        ops.node(j, 0.0)
        ops.mass(j, float(m))
        p = yielding[j - 1] if len(yielding) else None
        if p is None:
            ops.uniaxialMaterial("Elastic", 10 * j, float(k))
        else:
            ops.uniaxialMaterial("BoucWen", 10 * j, *bouc_wen_arguments(float(k), p),
                                 MAX_ITERATIONS)
        tag = 10 * j
        if c > 0:
            ops.uniaxialMaterial("Viscous", 10 * j + 1, float(c), 1.0)
            ops.uniaxialMaterial("Parallel", 10 * j + 2, 10 * j, 10 * j + 1)
            tag = 10 * j + 2
        extra = ("-doRayleigh", 1) if any(rayleigh) else ()   # zeroLength: off by default
        ops.element("zeroLength", j, j - 1, j, "-mat", tag, "-dir", 1, *extra)
    if any(rayleigh):
        ops.rayleigh(float(rayleigh[0]), 0.0, float(rayleigh[1]), 0.0)
    return list(range(1, len(masses) + 1))


def chain_builder(building, floors):
    """A ``build(ops)`` of the building's floors ``floors`` (1-based, consecutive) on a base
    below the first, with the built-in's damping (story dashpots, or Rayleigh's
    ``a0 M + a1 K`` of the initial stiffnesses)."""
    fl = np.asarray(floors)
    masses, k = building.masses[fl - 1], building.stiffnesses[fl - 1]
    yielding = tuple(building.yielding[f - 1] for f in fl) if building.yielding else ()
    if building.damping_model == "rayleigh" and not building.story_dampings:
        dash, ray = np.zeros(len(fl)), (building.mass_proportional_coefficient,
                                        building.stiffness_proportional_coefficient)
    else:
        dash, ray = building.dashpots[fl - 1], (0.0, 0.0)

    def build(ops):
        return build_chain(ops, masses, k, dash, yielding, ray)

    return build


def load_function(spec: str, key: str = "computational.opensees_model"):
    """The function of ``module:function`` or ``path/file.py:function`` (ConfigError
    naming ``key``)."""
    module, _, name = spec.rpartition(":")
    try:
        if module.endswith(".py"):
            path = Path(module).expanduser()
            loader = importlib.util.spec_from_file_location(f"sstt_user_{path.stem}", path)
            if loader is None:
                raise ImportError(f"{path}: cannot be imported")
            mod = importlib.util.module_from_spec(loader)
            loader.loader.exec_module(mod)
        else:
            mod = importlib.import_module(module)
    except Exception as exc:   # the user's module: any error in it is theirs to see
        raise ConfigError(f"{key}: {module}: cannot be imported ({type(exc).__name__}: "
                          f"{exc})") from None
    fn = getattr(mod, name, None)
    if not callable(fn):
        raise ConfigError(f"{key}: {module} has no function {name!r}")
    return fn


def _claim(owner) -> None:
    current = _owner[0]() if _owner[0] is not None else None
    if current is not None and current is not owner and not current.closed:
        raise OpenSeesBusyError(
            "computational.engine: OpenSeesPy has one global domain per process and an "
            f"OpenSees-backed model ({current.description}) is alive in this one: close it "
            "(OpenSeesSubstructure.close) or run the second in its own process (sweeps do)")
    _owner[0] = weakref.ref(owner)


class OpenSeesSubstructure:
    """An OpenSees model stepped from the coupling loop (module docstring), with the
    interface of :class:`~sstt_mj.computational.ComputationalSubstructure`: ``sub.ndof``,
    ``reset(a0)``, ``step(a) -> R``, ``state`` (``[u, v, a]`` of the recorded nodes relative
    to the interface node).

    Parameters
    ----------
    build : callable(ops)
        Builds the model (nodes, masses, materials, elements, damping, the interface
        node's fixity).
    interface_node, recorded_nodes, dof : the node at floor ``i``, the nodes recorded
        (bottom first) and the DOF along the shaking.
    dt, gamma, beta : Newmark's step and parameters.
    floors : tuple of int
        Floor numbers the recorded nodes take in the histories.
    description : str
        For messages ("the building's floors 3-6", "mymodel:build").
    """

    def __init__(self, build, interface_node: int, recorded_nodes, dof: int, dt: float,
                 gamma: float = 0.5, beta: float = 1 / 6, floors=None,
                 description: str = "OpenSees model", key: str = "computational"):
        self.closed = False
        self.description = description
        self.ops = ops = opensees_module()
        _claim(self)
        self.dt, self.gamma, self.beta = float(dt), float(gamma), float(beta)
        self.interface, self.dof = int(interface_node), int(dof)
        self.nodes = [int(n) for n in recorded_nodes]
        nd = len(self.nodes)
        self.sub = RecordedDofs(tuple(floors) if floors is not None else tuple(range(1, nd + 1)))
        self.state = np.zeros(3 * nd)
        ops.wipe()
        try:
            build(ops)
        except Exception as exc:   # the user's function: say where it failed
            raise ConfigError(f"{key}: building the OpenSees model ({description}) failed: "
                              f"{type(exc).__name__}: {exc}") from None
        self._check_nodes(key)
        ops.constraints("Transformation")
        ops.numberer("RCM")
        ops.system("BandGeneral")
        ops.test("NormDispIncr", TOLERANCE_M, MAX_ITERATIONS)
        ops.algorithm("Newton")
        ops.integrator("Newmark", self.gamma, self.beta)
        ops.analysis("Transient")
        self.steps = 0
        self._has_pattern = False

    def _check_nodes(self, key: str) -> None:
        ops = self.ops
        tags = set(ops.getNodeTags())
        if self.interface not in tags:
            raise ConfigError(f"{key}.opensees_interface_node: node {self.interface} is not "
                              f"in the model ({self.description})")
        missing = [n for n in self.nodes if n not in tags]
        if missing:
            raise ConfigError(f"{key}.opensees_recorded_nodes: node(s) {missing} not in the "
                              f"model ({self.description})")
        fixed = self.interface in ops.getFixedNodes() and \
            self.dof in ops.getFixedDOFs(self.interface)
        if not fixed:
            raise ConfigError(f"{key}.opensees_interface_node: node {self.interface} must be "
                              f"fixed in DOF {self.dof} (it is floor i, the base of the "
                              f"substructure) in {self.description}")

    def close(self) -> None:
        """Free OpenSees' domain for another model of this process."""
        if not self.closed:
            self.closed = True
            self.ops.wipe()

    def _free_nodes(self):
        ops = self.ops
        fixed = set(ops.getFixedNodes())
        for n in ops.getNodeTags():
            if n not in fixed or self.dof not in ops.getFixedDOFs(n):
                yield n

    def reset(self, a0: float = 0.0) -> float:
        """The model at rest with the acceleration ``-a0`` relative to its base (what the
        equation of motion gives at rest; the built-in's initial acceleration)."""
        if a0:
            for n in self._free_nodes():
                self.ops.setNodeAccel(n, self.dof, -float(a0), "-commit")
        self.steps = 0
        self._read_state()
        return self._shear()

    def step(self, a: float) -> float:
        """One structural step under the separation floor's absolute acceleration ``a`` at
        its end; returns the base shear [N]."""
        ops = self.ops
        if self.closed:
            raise ConfigError(f"{self.description}: the OpenSees model was closed")
        if self._has_pattern:
            ops.remove("loadPattern", 1)
            ops.remove("timeSeries", 1)
        ops.timeSeries("Constant", 1, "-factor", float(a))
        ops.pattern("UniformExcitation", 1, self.dof, "-accel", 1)
        self._has_pattern = True
        if ops.analyze(1, self.dt) != 0:
            step = self.steps + 1
            raise OpenSeesAnalysisError(
                f"OpenSees: the analysis of {self.description} did not converge at step "
                f"{step} (t = {step * self.dt:.4f} s; NormDispIncr {TOLERANCE_M:g} m in "
                f"{MAX_ITERATIONS} Newton iterations). Shorten integration.dt_s or soften "
                "the model's nonlinearity.", step, step * self.dt)
        self.steps += 1
        self._read_state()
        return self._shear()

    def _read_state(self) -> None:
        ops, d, nd = self.ops, self.dof, len(self.nodes)
        for j, n in enumerate(self.nodes):
            self.state[j] = ops.nodeDisp(n, d)
            self.state[nd + j] = ops.nodeVel(n, d)
            self.state[2 * nd + j] = ops.nodeAccel(n, d)

    def _shear(self) -> float:
        self.ops.reactions("-dynamic")
        return -float(self.ops.nodeReaction(self.interface, self.dof))

    def run(self, base_accel) -> tuple[np.ndarray, np.ndarray]:
        """Step a whole base-acceleration history from rest: states (N, 3 nd) and base
        shears (N)."""
        a = np.asarray(base_accel, dtype=float)
        states, shear = np.empty((len(a), len(self.state))), np.empty(len(a))
        shear[0] = self.reset(a[0])
        states[0] = self.state
        for k in range(1, len(a)):
            shear[k] = self.step(a[k])
            states[k] = self.state
        return states, shear


def opensees_substructure(cfg, building) -> OpenSeesSubstructure:
    """The OpenSees-backed computational substructure of ``cfg``: the building's floors
    above the split, or ``computational.opensees_model``."""
    c, it, i = cfg.computational, cfg.integration, cfg.structure.split_floor
    if c.opensees_model:
        nodes = [int(v) for v in c.opensees_recorded_nodes]
        return OpenSeesSubstructure(load_function(c.opensees_model), c.opensees_interface_node,
                                    nodes, c.opensees_dof, it.dt_s, it.gamma, it.beta,
                                    floors=tuple(range(i + 1, i + len(nodes) + 1)),
                                    description=c.opensees_model)
    floors = tuple(range(i + 1, building.floors + 1))
    return OpenSeesSubstructure(chain_builder(building, floors), 0,
                                list(range(1, len(floors) + 1)), 1, it.dt_s, it.gamma,
                                it.beta, floors=floors,
                                description=f"the building's floors {floors[0]}-{floors[-1]}")


def opensees_entire_response(building, ground_accel, dt: float, gamma: float = 0.5,
                             beta: float = 1 / 6):
    """The entire building in OpenSees under the ground motion, as an
    :class:`~sstt_mj.structure.entire.EntireResponse` (story shears NaN: not read back)."""
    floors = tuple(range(1, building.floors + 1))
    model = OpenSeesSubstructure(chain_builder(building, floors), 0, list(floors), 1, dt,
                                 gamma, beta, floors=floors,
                                 description=f"the entire {building.floors}-floor building")
    try:
        return _response(model, ground_accel, dt)
    finally:
        model.close()


def _response(model: OpenSeesSubstructure, ground_accel, dt: float):
    from sstt_mj.structure.entire import EntireResponse

    ag = np.asarray(ground_accel, dtype=float)
    states, _ = model.run(ag)
    n = model.sub.ndof
    u, v, a = states[:, :n], states[:, n:2 * n], states[:, 2 * n:] + ag[:, None]
    return EntireResponse(np.arange(len(ag)) * dt, u, v, a, np.full_like(u, np.nan))


def user_entire_response(cfg, building, ground_accel):
    """The entire structure of a run with your own OpenSees model: your model, its
    interface node released in the shaking's DOF and carried by the experimental floors
    ``1..i`` of ``[structure]`` (a chain of zeroLength stories on a fixed table node, the
    interface node floor ``i`` with floor ``i``'s mass added), under the ground motion.
    The experimental floors take story dashpots (Rayleigh damping of ``[structure]`` cannot
    be added to your model's domain without changing your model's damping: refused)."""
    c, it, i = cfg.computational, cfg.integration, cfg.structure.split_floor
    if building.damping_model == "rayleigh" and not building.story_dampings:
        raise ConfigError("computational.opensees_model: the entire-structure reference of "
                          "your model needs story dashpots in [structure] (damping_model "
                          "'story' or story_damping_n_s_per_m), not 'rayleigh'")
    user = load_function(c.opensees_model)
    node, d = int(c.opensees_interface_node), int(c.opensees_dof)
    holder = {}

    def build(ops):
        user(ops)
        ops.remove("sp", node, d)
        base = max(ops.getNodeTags()) + 1
        coords = ops.nodeCoord(node)
        ndf = len(ops.nodeMass(node))
        tags = [base + j for j in range(i)] + [node]        # table, floors 1..i-1, floor i
        ops.node(tags[0], *coords)
        ops.fix(tags[0], *([1] * ndf))
        for j in range(1, i + 1):
            tag = tags[j]
            if j < i:
                ops.node(tag, *coords)
                if ndf > 1:
                    ops.fix(tag, *[0 if q == d else 1 for q in range(1, ndf + 1)])
            mass = list(ops.nodeMass(tag)) if j == i else [0.0] * ndf
            mass[d - 1] += float(building.masses[j - 1])
            ops.mass(tag, *mass)
            k, c_j = float(building.stiffnesses[j - 1]), float(building.dashpots[j - 1])
            p = building.story_yielding(j)
            mt = 10 * (base + j)
            if p is None:
                ops.uniaxialMaterial("Elastic", mt, k)
            else:
                ops.uniaxialMaterial("BoucWen", mt, *bouc_wen_arguments(k, p), MAX_ITERATIONS)
            if c_j > 0:
                ops.uniaxialMaterial("Viscous", mt + 1, c_j, 1.0)
                ops.uniaxialMaterial("Parallel", mt + 2, mt, mt + 1)
                mt += 2
            ops.element("zeroLength", base + j, tags[j - 1], tag, "-mat", mt, "-dir", d)
        holder["table"], holder["floors"] = tags[0], tags[1:]

    model = _EntireModel(build, holder, [int(v) for v in c.opensees_recorded_nodes], d,
                         it.dt_s, it.gamma, it.beta, c.opensees_model)
    try:
        return _response(model, ground_accel, it.dt_s)
    finally:
        model.close()


class _EntireModel(OpenSeesSubstructure):
    """The entire structure with a user's model: the table node is the fixed base."""

    def __init__(self, build, holder, recorded, dof, dt, gamma, beta, spec):
        self._holder, self._recorded = holder, recorded
        super().__init__(build, -1, [], dof, dt, gamma, beta,
                         description=f"{spec} on the experimental floors")

    def _check_nodes(self, key: str) -> None:
        self.interface = self._holder["table"]
        self.nodes = list(self._holder["floors"]) + self._recorded
        nd = len(self.nodes)
        self.sub = RecordedDofs(tuple(range(1, nd + 1)))
        self.state = np.zeros(3 * nd)
        super()._check_nodes(key)
