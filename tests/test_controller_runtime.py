"""The run-time controller: balanced realisation, exact file round trip, clear errors."""

import control as ct
import numpy as np
import pytest

from sstt_mj.paper_case import controller_tf, plant_tf
from controllers.realization import StateSpaceFilter, balanced_ss
from controllers.force_controller import ForceController


def test_balancing_tames_the_companion_form():
    """Eqn 3.1's companion form spans ~1e15 in condition number; balanced it is O(10)
    and still the same transfer function (frequency responses equal to 1e-9)."""
    raw = ct.ss(plant_tf())
    bal = balanced_ss(plant_tf())
    assert np.linalg.cond(raw.A) > 1e12 and np.linalg.cond(bal.A) < 1e3
    w = 2 * np.pi * np.array([0.5, 5, 50, 500])
    np.testing.assert_allclose(bal(1j * w).ravel(), plant_tf()(1j * w).ravel(), rtol=1e-9)


def test_discrete_controller_matches_the_continuous_one_at_low_frequency():
    """Tustin at 4 kHz warps 10 Hz by (pi f / fs)^2 / 3 ~ 2e-5: gains equal to 1e-4."""
    filt = StateSpaceFilter.from_lti(controller_tf(), 4000.0)
    d = filt.to_lti()
    for f in (1.0, 10.0):
        z = np.exp(2j * np.pi * f / 4000.0)
        assert abs(d(z)) == pytest.approx(abs(controller_tf()(2j * np.pi * f)), rel=1e-4)


def test_save_and_load_round_trip_exactly(tmp_path):
    """JSON holds float64 exactly (repr round-trips), so the loaded controller gives the
    same commands to the last bit."""
    ctrl = ForceController(StateSpaceFilter.from_lti(controller_tf(), 4000.0), 5.0, "paper")
    path = ctrl.save(tmp_path / "ctrl.json")
    again = ForceController.load(path)
    rng = np.random.default_rng(1)
    r, m = 200 * rng.standard_normal(4000), 200 * rng.standard_normal(4000)
    out1 = [ctrl.step(a, b) for a, b in zip(r, m)]
    out2 = [again.step(a, b) for a, b in zip(r, m)]
    assert out1 == out2
    assert again.command_limit == 5.0 and again.name == "paper" and again.rate_hz == 4000.0
    assert ctrl.saturated_samples == again.saturated_samples > 0


@pytest.mark.parametrize("text", ["not json", '{"format": "other/1"}'])
def test_a_bad_controller_file_is_refused(tmp_path, text):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(ValueError, match="bad.json"):
        ForceController.load(path)


def _imports(path):
    """Every module an ``import`` or ``from ... import`` names in a file, at any depth
    (inside functions and classes too), relative imports resolved within its package."""
    import ast

    tree = ast.parse(path.read_text(), str(path))
    package = path.parent.name
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            yield package if node.level else node.module


def test_controllers_import_nothing_from_sstt_mj_and_have_no_command_line():
    from pathlib import Path

    import controllers

    files = sorted(Path(controllers.__file__).parent.glob("*.py"))
    assert len(files) >= 8
    for path in files:
        names = list(_imports(path))
        bad = [n for n in names if n and (n.split(".")[0] in ("sstt_mj", "hardware_bridge")
                                          or n.split(".")[0] == "argparse")]
        assert not bad, f"{path.name} imports {bad}"


def test_argparse_lives_only_in_the_command_line_package():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    users = sorted(str(p.relative_to(root)) for pkg in ("sstt_mj", "controllers",
                                                         "hardware_bridge")
                   for p in (root / pkg).rglob("*.py") if "argparse" in _imports(p))
    assert users and all(u.startswith("sstt_mj/cli/") for u in users), users
