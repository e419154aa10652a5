"""The general linear computational substructure from a matrices file (NPZ and CSV).

Checks against independent paths: the shear building's upper floors written as matrices
give the built-in run bit for bit; the same floors in drift coordinates (a non-diagonal
mass, influence [1, 0, 0]) give the same base shear and experimental floors to round-off;
the assembled entire-structure reference equals the building's; every bad file is refused
naming the file and the key.
"""

import numpy as np
import pytest

from sstt_mj import assemble
from sstt_mj.computational import ComputationalSubstructure
from sstt_mj.config import ConfigError, RunConfig
from sstt_mj.structure.building import ShearBuilding
from sstt_mj.structure.matrices import (MatrixFileError, MatrixModel, check_stability,
                                        from_substructure, load_matrices, write_matrices)

SHORT = {"duration_s": 1.0, "pga_of": "record"}


def paper_upper_floors():
    cfg = RunConfig()
    building = assemble.building_from(cfg)
    return cfg, building, building.split(cfg.structure.split_floor)


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_shear_building_as_matrices_reproduces_the_builtin_run(tmp_path, suffix):
    cfg, _, (_, comp_sub) = paper_upper_floors()
    path = write_matrices(tmp_path / f"upper{suffix}", from_substructure(comp_sub))
    base = assemble.run(cfg.replace(motion=SHORT))
    mat = assemble.run(cfg.replace(motion=SHORT, computational={"matrices_file": str(path)}))
    # the same Newmark class on the same matrices (CSV at 17 digits reads back exactly) and
    # the same base-shear row: every history is bit for bit the built-in one
    for key in ("u", "v", "a_abs", "base_shear", "achieved_force", "stroke"):
        assert np.array_equal(getattr(base.histories, key), getattr(mat.histories, key)), key
    # the reference: the experimental floors coupled with the file, Newmark in the
    # coordinates [u_1..u_i, y] instead of [u_1..u_n]; the same linear algorithm in other
    # coordinates, so equal to round-off (measured 5e-14 of peak; 1e-10 leaves room)
    for key in ("u", "v", "a_abs"):
        e0, e1 = getattr(base.entire, key), getattr(mat.entire, key)
        assert np.max(np.abs(e0 - e1)) <= 1e-10 * np.max(np.abs(e0)), key
    top0 = base.summary["rms_error_percent"]["top"]
    top1 = mat.summary["rms_error_percent"]["top"]
    for q in top0:
        assert top1[q] == pytest.approx(top0[q], rel=1e-9)


def drift_coordinates(model: MatrixModel) -> MatrixModel:
    """The same floors with the story drifts as DOFs: ``y = T x``, T lower-triangular ones."""
    nd = model.ndof
    T = np.tril(np.ones((nd, nd)))
    return MatrixModel(T.T @ model.M @ T, T.T @ model.C @ T, T.T @ model.K @ T,
                       np.linalg.solve(T, model.influence), model.shear_k @ T,
                       model.shear_c @ T)


def test_drift_coordinates_give_the_same_base_shear(tmp_path):
    """An independent model file of the same structure: full mass matrix, influence
    [1, 0, ..., 0] (a rigid motion of the base is a drift of the first story only), shear
    row [k, 0, ..., 0] on the drifts. The base shear and the experimental floors must not change."""
    cfg, _, (_, comp_sub) = paper_upper_floors()
    model = drift_coordinates(from_substructure(comp_sub))
    nd = model.ndof
    assert np.array_equal(model.influence, np.eye(nd)[0]) and np.count_nonzero(model.M) == nd**2
    path = write_matrices(tmp_path / "drifts.csv", model)
    base = assemble.run(cfg.replace(motion=SHORT))
    mat = assemble.run(cfg.replace(motion=SHORT, computational={"matrices_file": str(path)}))
    ne = cfg.structure.split_floor
    # Newmark is invariant under a linear change of coordinates; what differs is round-off
    # of the transformed matrices (measured ~1e-13 of peak; 1e-9 leaves room)
    for key in ("base_shear", "achieved_force"):
        h0, h1 = getattr(base.histories, key), getattr(mat.histories, key)
        assert np.max(np.abs(h0 - h1)) <= 1e-9 * np.max(np.abs(h0)), key
    for key in ("u", "a_abs"):
        h0, h1 = getattr(base.histories, key)[:, :ne], getattr(mat.histories, key)[:, :ne]
        assert np.max(np.abs(h0 - h1)) <= 1e-9 * np.max(np.abs(h0)), key
    # the reference's experimental floors agree too (the assembly honours r and the rows)
    assert np.allclose(mat.entire.u[:, :ne], base.entire.u[:, :ne], rtol=0,
                       atol=1e-9 * np.max(np.abs(base.entire.u)))


def test_exact_coupling_of_a_matrix_model_reproduces_its_assembled_reference(tmp_path):
    """No lag, ideal interface, numerical twin: the loop solves both parts together each
    step, so it must equal the assembled entire structure to round-off; checked on the
    drift-coordinate model, whose influence is not all ones."""
    cfg, _, (_, comp_sub) = paper_upper_floors()
    path = write_matrices(tmp_path / "drifts.npz", drift_coordinates(from_substructure(comp_sub)))
    r = assemble.run(cfg.replace(motion=SHORT, interface={"model": "ideal", "delay_steps": 0},
                                 computational={"matrices_file": str(path)}))
    ne = cfg.structure.split_floor
    for key in ("u", "v", "a_abs"):
        e, h = getattr(r.entire, key)[:, :ne], getattr(r.histories, key)[:, :ne]
        # round-off of two solutions of the same linear equations (measured ~1e-13)
        assert np.max(np.abs(e - h)) <= 1e-9 * np.max(np.abs(e)), key


def test_from_matrices_steps_like_the_builtin():
    _, building, (_, comp_sub) = paper_upper_floors()
    a = np.sin(np.linspace(0, 20, 500)) * 3.0
    c0 = ComputationalSubstructure(comp_sub, 1e-3)
    c1 = ComputationalSubstructure.from_matrices(from_substructure(comp_sub), 2, 1e-3)
    assert c0.reset(a[0]) == c1.reset(a[0])
    assert all(c0.step(x) == c1.step(x) for x in a[1:])
    assert c1.sub.floors == (3, 4, 5, 6)[: comp_sub.ndof]


def good_model():
    _, _, (_, comp_sub) = paper_upper_floors()
    return from_substructure(comp_sub)


def write_npz(path, **arrays):
    arrays = {**good_model().arrays(), **arrays}
    np.savez(path, **{k: v for k, v in arrays.items() if v is not None})
    return path


ND = 4   # the paper's computational floors 3..6


def _unsymmetric():
    M = np.diag([35.0] * ND)
    M[0, 1] = 1.0
    return M


@pytest.mark.parametrize("change, words", [
    ({"M": _unsymmetric()}, ["'M'", "not symmetric", "M[0,1] = 1"]),
    ({"M": np.diag([35, 0, 35.0, 35])}, ["'M'", "positive definite"]),
    ({"K": np.zeros((ND, ND))}, ["'K'", "positive definite", "floor i"]),
    ({"C": -np.eye(ND)}, ["'C'", "semi-definite"]),
    ({"influence": np.ones(2)}, ["'influence'", "shape (2,)", f"({ND},)"]),
    ({"shear_k": np.array([1.0, np.nan, 0, 0])}, ["'shear_k'", "not finite"]),
    ({"shear_c": None}, ["missing", "'shear_c'"]),
    ({"labels": np.zeros(ND)}, ["unknown", "'labels'"]),
])
def test_bad_npz_refused_naming_the_key(tmp_path, change, words):
    assert good_model().ndof == ND
    path = write_npz(tmp_path / "bad.npz", **change)
    with pytest.raises(MatrixFileError) as exc:
        load_matrices(path)
    msg = str(exc.value)
    assert str(path) in msg
    for w in words:
        assert w in msg, (w, msg)


def test_bad_csv_refused_naming_the_line(tmp_path):
    path = write_matrices(tmp_path / "m.csv", good_model())
    lines = path.read_text().splitlines()
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines[:3] + ["M,1,2"] + lines[4:]) + "\n")
    with pytest.raises(MatrixFileError, match=r"bad\.csv: line 4: key 'M' has 2 values"):
        load_matrices(bad)
    bad.write_text("\n".join(lines[:3] + ["Mass,1,2,3,4"] + lines[4:]) + "\n")
    with pytest.raises(MatrixFileError, match="line 4: unknown key 'Mass'"):
        load_matrices(bad)
    bad.write_text("\n".join(lines[:2] + ["M,35,0,0,x"] + lines[3:]) + "\n")
    with pytest.raises(MatrixFileError, match="line 3: key 'M': not a number"):
        load_matrices(bad)


def test_stability_check_names_the_mode_and_average_acceleration_passes():
    model = good_model()
    f_top = model.frequencies_hz()[-1]
    dt = 0.6 / f_top                  # past 0.551 of the shortest period
    with pytest.raises(MatrixFileError, match=rf"mode {ND} .*beta = 0.25"):
        check_stability(model, dt, 0.5, 1 / 6)
    check_stability(model, 0.5 / f_top, 0.5, 1 / 6)    # within the limit
    check_stability(model, dt, 0.5, 0.25)              # unconditionally stable


def test_config_resolves_the_file_against_its_folder_and_reports_errors(tmp_path):
    write_matrices(tmp_path / "upper.npz", good_model())
    (tmp_path / "run.toml").write_text('[computational]\nmatrices_file = "upper.npz"\n')
    cfg = RunConfig.load(tmp_path / "run.toml")
    assert cfg.computational.matrices_file == str((tmp_path / "upper.npz").resolve())
    # the resolved path survives config.toml (absolute)
    assert RunConfig.from_dict(cfg.to_dict()) == cfg
    write_npz(tmp_path / "bad.npz", M=np.diag([35, -1, 35.0, 35]))
    (tmp_path / "bad.toml").write_text('[computational]\nmatrices_file = "bad.npz"\n')
    with pytest.raises(ConfigError, match=r"computational\.matrices_file: .*bad\.npz: key 'M'"):
        RunConfig.load(tmp_path / "bad.toml")
    with pytest.raises(ConfigError, match="computational.matrices_file: .*file not found"):
        RunConfig().replace(computational={"matrices_file": str(tmp_path / "none.npz")})
    with pytest.raises(ConfigError, match="computational.engine"):
        RunConfig().replace(computational={"engine": "abaqus"})


def test_unstable_step_and_yielding_refused_at_assembly(tmp_path):
    path = write_matrices(tmp_path / "upper.npz", good_model())
    cfg = RunConfig().replace(computational={"matrices_file": str(path)},
                              integration={"dt_s": 0.06})
    building = ShearBuilding()
    with pytest.raises(ConfigError, match=rf"computational\.matrices_file: .*mode {ND}"):
        assemble.build_loop(cfg, building)
    ok = cfg.replace(integration={"beta": 0.25})
    assemble.build_loop(ok, ShearBuilding())   # average acceleration: accepted
    yielding = RunConfig().replace(computational={"matrices_file": str(path)},
                                   structure={"yield_drift_m": [0.01] + [0.0] * 5})
    with pytest.raises(ConfigError, match="reference of a matrix substructure is not "
                                          "available"):
        assemble.build_loop(yielding, assemble.building_from(yielding))
