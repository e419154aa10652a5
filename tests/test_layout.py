"""The layout's rules, read from the source: no import cycles, controllers stands alone,
and the shipped MJCF holds the paper's numbers of sstt_mj.paper_case.

Imports are collected with ``ast`` at every depth (function-level, "lazy" imports too), so
a cycle hidden inside a function is found as well.
"""

import ast
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sstt_mj", "controllers", "hardware_bridge")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The project modules that module ``name`` imports (at any depth of its source)."""
    is_pkg = path.name == "__init__.py"
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod
                       for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:   # "a.b.c" of a package attribute -> "a.b"
                t = t.rpartition(".")[0]
            if t and t != name:
                out.add(t)
    return out


def _graph():
    mods = _modules()
    known = set(mods)
    return {m: _imports(m, p, known) for m, p in mods.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_cycle():
    """The check itself can fail: a lazy import back into a module is a cycle."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_anywhere():
    graph = _graph()
    assert len(graph) > 40     # the walk saw the packages
    assert _cycles(graph) == []


def test_controllers_import_nothing_of_sstt_mj_or_the_bridge():
    graph = _graph()
    bad = {m: sorted(d for d in deps if not d.startswith("controllers"))
           for m, deps in graph.items() if m.startswith("controllers")}
    assert {m: d for m, d in bad.items() if d} == {}


def test_the_mjcf_holds_the_paper_case():
    """rig.xml is the paper case as shipped (the parametric model overwrites these values
    from the configuration, so a mismatch would only mislead a reader of the file)."""
    mujoco = pytest.importorskip("mujoco")
    from sstt_mj import paper_case as paper
    from sstt_mj.experimental.assets import mjcf_dir

    m = mujoco.MjModel.from_xml_path(str(mjcf_dir() / "rig.xml"))
    mass = lambda geom: m.body_mass[m.geom_bodyid[m.geom(geom).id]]  # noqa: E731
    assert mass("floor1_slab") == pytest.approx(paper.FLOOR_MASS_KG)
    assert mass("floor2_slab") == pytest.approx(paper.FLOOR_MASS_KG)
    assert mass("cms_block") == pytest.approx(paper.CMS_MASS_KG)
    piston = m.joint("piston")
    np.testing.assert_allclose(m.jnt_range[piston.id], [-paper.STROKE_LIMIT_M,
                                                        paper.STROKE_LIMIT_M])
    act = m.actuator("actuator_force")
    np.testing.assert_allclose(m.actuator_forcerange[act.id], [-paper.FORCE_CAPACITY_N,
                                                               paper.FORCE_CAPACITY_N])
    assert m.opt.timestep == pytest.approx(1.0 / paper.CONTROL_RATE_HZ)
    assert paper.SUBSTEPS == round(paper.CONTROL_RATE_HZ * paper.DT_S)
    floors = [b for b in range(m.nbody) if m.body(b).name.startswith("floor")]
    assert len(floors) == paper.SPLIT_FLOOR
