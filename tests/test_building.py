"""Your building: per-floor masses, story stiffnesses and dashpots, and Newmark's stability.

Each check is against something independent of ShearBuilding: matrices assembled by hand
here, 2x2 closed forms, the uniform chain's closed-form frequencies, the entire structure
(exact coupling), the numerical twin (for the MuJoCo rig), the shorthand (bit for bit).
"""

import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import scipy.linalg  # noqa: E402

from sstt_mj import assemble  # noqa: E402
from sstt_mj.cli import main  # noqa: E402
from sstt_mj.config import ConfigError, RunConfig  # noqa: E402
from sstt_mj.metrics import rms_error_percent  # noqa: E402
from sstt_mj.structure.building import (NewmarkStabilityError, ShearBuilding,  # noqa: E402
                                       check_newmark_stability)

ROOT = Path(__file__).resolve().parents[1]
M4 = [40.0, 35.0, 30.0, 25.0]
K4 = [2.0e5, 1.6e5, 1.2e5, 0.8e5]
C4 = [600.0, 300.0, 450.0, 150.0]  # non-proportional story dashpots [N s/m]
NONUNIFORM = {"floors": 4, "split_floor": 2, "floor_masses_kg": M4,
              "story_stiffness_n_per_m": K4}
EXAMPLE = {"floors": 5, "split_floor": 2, "floor_masses_kg": [45.0, 40.0, 35.0, 35.0, 30.0],
           "story_stiffness_n_per_m": [2.6e5, 2.3e5, 2.0e5, 1.6e5, 1.2e5]}
"""The building of examples/building_nonuniform.toml."""


def _hand_K(k):
    """The 4-story stiffness, written out (not through the package's chain helper)."""
    k1, k2, k3, k4 = k
    return np.array([[k1 + k2, -k2, 0, 0], [-k2, k2 + k3, -k3, 0], [0, -k3, k3 + k4, -k4],
                     [0, 0, -k4, k4]], dtype=float)


def _two_dof_hz(m1, m2, ka, kb):
    """Closed-form frequencies of [[ka+kb, -kb], [-kb, kb]] on diag(m1, m2) [Hz]: the roots
    of m1 m2 l^2 - (m1 kb + m2 (ka + kb)) l + ka kb = 0."""
    b = m1 * kb + m2 * (ka + kb)
    disc = np.sqrt(b * b - 4 * m1 * m2 * ka * kb)
    lam = np.array([(b - disc), (b + disc)]) / (2 * m1 * m2)
    return np.sqrt(lam) / (2 * np.pi)


# ---- the model ---------------------------------------------------------------------------
def test_nonuniform_frequencies_against_hand_matrices_and_closed_forms():
    """Entire structure against scipy.linalg.eigh on the hand-assembled K and M; each
    substructure on its fixed base against the 2x2 closed form. eigh on a 4x4 and the
    quadratic formula are both good to ~1e-15 relative; 1e-12 leaves room for either."""
    b = ShearBuilding.from_lists(M4, K4)
    f_ref = np.sqrt(scipy.linalg.eigh(_hand_K(K4), np.diag(M4), eigvals_only=True)) / (2 * np.pi)
    np.testing.assert_allclose(b.natural_frequencies_hz, f_ref, rtol=1e-12)
    M, C, K = b.matrices()
    np.testing.assert_array_equal(K, _hand_K(K4))
    np.testing.assert_array_equal(M, np.diag(M4))
    exp, comp = b.split(2)
    # experimental: floors 1-2 with story 3 cut (free top); computational: floors 3-4 on 2
    np.testing.assert_allclose(exp.frequencies_hz(), _two_dof_hz(M4[0], M4[1], K4[0], K4[1]),
                               rtol=1e-12)
    np.testing.assert_allclose(comp.frequencies_hz(), _two_dof_hz(M4[2], M4[3], K4[2], K4[3]),
                               rtol=1e-12)
    assert (exp.base_story_stiffness, comp.base_story_stiffness) == (K4[0], K4[2])
    # the damping ratio as stiffness-proportional story dashpots: 5 % in mode 1 exactly,
    # dashpots a1 k_j with a1 = 2 zeta / omega_1 (closed form of the modal ratio)
    freqs, zetas, _ = b.modes()
    w1 = 2 * np.pi * f_ref[0]
    np.testing.assert_allclose(b.dashpots, 2 * 0.05 / w1 * np.array(K4), rtol=1e-12)
    np.testing.assert_allclose(zetas, 0.05 * f_ref / f_ref[0], rtol=1e-12)


def test_story_dashpots_as_given():
    """Given dashpots are C's story chain as written by hand; modal ratios are phi^T C phi
    / (2 omega), checked here by a separate eigen-solution."""
    b = ShearBuilding.from_lists(M4, K4, C4)
    _, C, _ = b.matrices()
    np.testing.assert_array_equal(C, _hand_K(C4))
    lam, phi = scipy.linalg.eigh(_hand_K(K4), np.diag(M4))
    ref = np.diag(phi.T @ _hand_K(C4) @ phi) / (2 * np.sqrt(lam))
    np.testing.assert_allclose(b.modes()[1], ref, rtol=1e-10)
    with pytest.raises(ValueError, match="damping_model"):
        ShearBuilding.from_lists(M4, K4, C4, damping_model="rayleigh")
    with pytest.raises(ValueError, match=r"story_stiffnesses\[1\]"):
        ShearBuilding.from_lists(M4, [1.0, -1.0, 1.0, 1.0])


# ---- the split ---------------------------------------------------------------------------
@pytest.mark.parametrize("damping", [{}, {"story_damping_n_s_per_m": C4}],
                         ids=["ratio", "dashpots"])
def test_ideal_no_lag_split_reproduces_the_nonuniform_entire_structure(damping):
    """As tests/test_coupling.py for the uniform building: with f_m = R_{i+1} at the same
    instant the two substructures are a change of coordinates of the entire structure and
    Newmark is linear, so only round-off separates them (1e-10 of the peak)."""
    cfg = RunConfig().replace(structure={**NONUNIFORM, **damping},
                              motion={"duration_s": 5.0, "pga_of": "record"},
                              interface={"model": "ideal", "delay_steps": 0})
    r = assemble.run(cfg)
    H, E = r.histories, r.entire
    assert H.u.shape[1] == 4
    for sub, ent in ((H.u, E.u), (H.v, E.v), (H.a_abs, E.a_abs)):
        assert np.max(np.abs(sub - ent)) < 1e-10 * np.max(np.abs(ent))
    np.testing.assert_allclose(H.base_shear, E.story_shear[:, 2],
                               atol=1e-10 * np.max(np.abs(E.story_shear[:, 2])))
    s = r.summary["structure"]
    assert s["floor_masses_kg"] == M4 and s["story_stiffness_n_per_m"] == K4


def test_uniform_shorthand_and_explicit_lists_are_bit_identical():
    """The shorthand (today's paper case) and the same building as lists: the same numbers,
    bit for bit (no tolerance), on the full controlled-mass pipeline."""
    k = ShearBuilding().story_stiffness
    lists = {"floor_masses_kg": [35.0] * 6, "story_stiffness_n_per_m": [k] * 6}
    short = RunConfig().replace(motion={"duration_s": 3.0, "pga_of": "record"})
    a = assemble.run(short)
    b = assemble.run(short.replace(structure=lists))
    for name in ("u", "v", "a_abs", "base_shear", "stroke"):
        np.testing.assert_array_equal(getattr(a.histories, name), getattr(b.histories, name))
    np.testing.assert_array_equal(a.entire.u, b.entire.u)
    assert a.summary["rms_error_percent"] == b.summary["rms_error_percent"]
    assert a.summary["structure"] == b.summary["structure"]
    # and a run folder's config.toml of the lists repeats them exactly (TOML floats round-trip)
    assert RunConfig.from_dict(json.loads(json.dumps(b.config.to_dict()))) == b.config


# ---- the MuJoCo rig ------------------------------------------------------------------------
def test_mujoco_model_takes_each_floor_and_story():
    from sstt_mj.experimental.mujoco_rig import MuJoCoRigOptions, build_model

    b = ShearBuilding.from_lists(M4, K4, C4)
    args = assemble.mujoco_rig_arguments(RunConfig().replace(structure=NONUNIFORM))
    m = build_model(b, **args)
    for j in range(1, 3):
        assert m.body(f"floor{j}").mass[0] == M4[j - 1]
        jnt = m.joint(f"story{j}")
        assert m.jnt_stiffness[jnt.id] == K4[j - 1]
        assert m.dof_damping[jnt.dofadr[0]] == C4[j - 1]
    # the flexible mount's cylinder comes out of floor i's own mass (35, not floor 1's 40)
    args["options"] = MuJoCoRigOptions(mount_stiffness_n_per_m=2e6)
    m = build_model(b, **args)
    assert m.body("floor2").mass[0] + m.body("cylinder").mass[0] == pytest.approx(M4[1])


def test_mujoco_rig_matches_twin_on_a_nonuniform_building():
    """The full pipeline (paper controller, identified actuator, stops off as in
    tests/test_mujoco_rig.py::test_cms_pipeline_against_entire_structure), 10 s of the
    default motion, on the example's 5-floor building: the MuJoCo rig's top-floor Eqn 4.1
    errors against the entire structure within the 0.5 percentage point the uniform case is
    held to, and within 0.1 % relative of the twin's (the issue's figure for the linear
    rig). Measured: 0.015 / 0.006 / 0.018 pt, 0.065 % relative at most (the uniform
    building: 0.005 pt, 0.03 %); 20 s gives 0.058 % at most.

    (The 4-floor NONUNIFORM building split at 2 is not used here: with the paper's CMS and
    the one-step lag it diverges on the twin at 4.2 s, the actuator at its capacity.)"""
    out = {}
    for kind in ("twin", "mujoco"):
        cfg = RunConfig().replace(structure=EXAMPLE, motion={"duration_s": 10.0, "pga_of": "record"},
                                  rig={"kind": kind, "end_stops": False})
        r = assemble.run(cfg)
        # the 52.7 kg mass asks this building for 146 mm of stroke (+-78 mm): completed,
        # beyond the stroke alone (no end stops here)
        assert r.summary["status"] == "limits exceeded"
        assert [e["name"] for e in r.summary["limits_exceeded"]] == ["stroke"]
        out[kind] = r
    E = out["twin"].entire
    for q in ("u", "v", "a_abs"):
        ref = getattr(E, q)
        e_twin = rms_error_percent(ref, getattr(out["twin"].histories, q))[-1]
        e_mj = rms_error_percent(ref, getattr(out["mujoco"].histories, q))[-1]
        assert np.isfinite(e_mj) and abs(e_mj - e_twin) < 0.5, (q, e_twin, e_mj)
        assert abs(e_mj - e_twin) < 1e-3 * e_twin, (q, e_twin, e_mj)


# ---- Newmark's stability -------------------------------------------------------------------
def _stiff_chain(n=3, m=10.0, k=5.0e7):
    """A uniform chain whose top mode is fast: omega_r = 2 sqrt(k/m) sin((2r-1) pi /
    (2 (2n+1))) (fixed-free chain, closed form)."""
    w_max = 2 * np.sqrt(k / m) * np.sin((2 * n - 1) * np.pi / (2 * (2 * n + 1)))
    return ShearBuilding.from_lists([m] * n, [k] * n), w_max


def test_stability_check_fires_just_above_the_limit_and_not_below():
    """Linear acceleration is stable for omega dt <= 2 sqrt(3): 1e-9 either side of the
    closed-form critical step (eigh's top eigenvalue is good to ~1e-15)."""
    b, w_max = _stiff_chain()
    dt_crit = 2 * np.sqrt(3) / w_max
    check_newmark_stability(b, 1, dt_crit * (1 - 1e-9), 0.5, 1 / 6)
    with pytest.raises(NewmarkStabilityError) as exc:
        check_newmark_stability(b, 1, dt_crit * (1 + 1e-9), 0.5, 1 / 6)
    msg = str(exc.value)
    assert "entire structure's mode 3" in msg and f"{w_max / (2 * np.pi):.4g} Hz" in msg
    assert "3.464" in msg and "integration.beta = 0.25" in msg
    check_newmark_stability(b, 1, 10 * dt_crit, 0.5, 0.25)  # average acceleration: no limit


def test_a_building_too_fast_for_beta_one_sixth_runs_with_one_quarter():
    b, w_max = _stiff_chain()
    assert w_max * 1e-3 > 2 * np.sqrt(3)  # fails at the paper's dt = 1 ms
    structure = {"floors": 3, "split_floor": 1, "floor_masses_kg": list(b.floor_masses),
                 "story_stiffness_n_per_m": list(b.story_stiffnesses)}
    cfg = RunConfig().replace(structure=structure, motion={"duration_s": 2.0, "pga_of": "record"},
                              interface={"model": "ideal", "delay_steps": 0})
    with pytest.raises(ConfigError, match=r"integration: .*mode 3 .*integration.beta = 0.25"):
        assemble.run(cfg)
    r = assemble.run(cfg.replace(integration={"beta": 0.25}))
    assert r.summary["status"] == "ok"
    H, E = r.histories, r.entire
    # exact coupling as above: round-off of the peak
    assert np.max(np.abs(H.u - E.u)) < 1e-10 * np.max(np.abs(E.u))


# ---- configuration ---------------------------------------------------------------------------
@pytest.mark.parametrize("structure, message", [
    ({"story_stiffness_n_per_m": [2e5, 1.6e5, 1.2e5, -1.0]},
     r"structure\.story_stiffness_n_per_m\[3\]: must be > 0"),
    ({"floor_masses_kg": [40.0, 0.0, 30.0, 25.0]}, r"structure\.floor_masses_kg\[1\]: must be > 0"),
    ({"story_damping_n_s_per_m": [1.0, 1.0, -2.0, 1.0]},
     r"structure\.story_damping_n_s_per_m\[2\]: must be >= 0"),
    ({"floor_masses_kg": [40.0, 35.0, 30.0]}, r"structure\.floor_masses_kg: needs one value per floor \(4"),
    ({"floor_masses_kg": M4, "floor_mass_kg": 30.0}, r"structure\.floor_mass_kg: floor_masses_kg replaces"),
    ({"story_stiffness_n_per_m": K4, "first_frequency_hz": 3.0},
     r"structure\.first_frequency_hz: story_stiffness_n_per_m replaces"),
    ({"story_damping_n_s_per_m": C4, "damping_model": "rayleigh"},
     r"structure\.damping_model: story_damping_n_s_per_m replaces"),
])
def test_config_errors_name_key_and_index(structure, message):
    with pytest.raises(ConfigError, match=message):
        RunConfig().replace(structure={"floors": 4, "split_floor": 2, **structure})


def test_cli_error_names_key_and_index(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[structure]\nfloors = 4\nsplit_floor = 2\n"
                   "story_stiffness_n_per_m = [2e5, 1.6e5, 1.2e5, -1.0]\n")
    assert main(["run", "--config", str(bad), "--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert "sstt: error:" in capsys.readouterr().err


def test_the_readme_example_runs(tmp_path, capsys):
    """`sstt run --config examples/building_nonuniform.toml --duration 5` (README, "Your
    building"): a complete run of the example building."""
    example = ROOT / "examples" / "building_nonuniform.toml"
    assert f"sstt run --config examples/{example.name} --duration 5" in \
        (ROOT / "README.md").read_text()
    out = tmp_path / "run"
    assert main(["run", "--config", str(example), "--duration", "5", "--out", str(out),
                 "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    # completed; the stroke demand (146 mm) is beyond the paper's +-78 mm: exit 0 all the same
    assert summary["status"] == "limits exceeded" and summary["motion"]["duration_s"] == \
        pytest.approx(5.0)
    assert [e["name"] for e in summary["limits_exceeded"]] == ["stroke"]
    assert summary["structure"]["floor_masses_kg"] == EXAMPLE["floor_masses_kg"]
    assert summary["structure"]["story_stiffness_n_per_m"] == EXAMPLE["story_stiffness_n_per_m"]
    assert "floor masses 45, 40, 35, 35, 30 kg" in (out / "report.md").read_text()
