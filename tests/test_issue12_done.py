"""Issue 12's "Done when" leftovers: the engine named in summary.json, a failed Bouc-Wen step
as a user error of ``sstt run``, the matrices file and OpenSees with the MuJoCo rig and in a
sweep (against the built-in engine), every new configuration key refused by name, and the
README's example files.

Independent paths: the shear building's own floors as a matrices file (the same algebra
through another route: bit for bit), OpenSees' own Newmark on zeroLength elements (the
issue's bar 1e-8 of peak), the configuration loader's messages against the key's path.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: offscreen rendering

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from sstt_mj import assemble  # noqa: E402
from sstt_mj.cli import main  # noqa: E402
from sstt_mj.config import ConfigError, RunConfig  # noqa: E402
from sstt_mj.structure.bouc_wen import HystereticNewmark  # noqa: E402
from sstt_mj.structure.building import ShearBuilding  # noqa: E402
from sstt_mj.structure.matrices import from_substructure, write_matrices  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
HISTORIES = ("u", "v", "a_abs", "base_shear", "achieved_force")


def has_opensees() -> bool:
    try:
        import openseespy.opensees  # noqa: F401
    except ImportError:
        return False
    return True


needs_opensees = pytest.mark.skipif(
    not has_opensees(), reason="OpenSeesPy not installed (pip install 'sstt-mj[opensees]')")


def paper_matrices(tmp_path) -> str:
    """The paper's floors 3-6 written as a matrices file."""
    path = tmp_path / "upper.npz"
    write_matrices(path, from_substructure(ShearBuilding().split(2)[1]))
    return str(path)


def peak_relative(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(a)))


# ---------------------------------------------------------------- summary.json's engine

def test_summary_names_the_engine(tmp_path):
    cfg = RunConfig().replace(motion={"duration_s": 0.2, "pga_of": "record"})
    s = assemble.run(cfg).summary["computational"]
    assert s["engine"] == "newmark" and s["model"] == "floors 3-6 of [structure]"
    assert "Newton" not in s["integrator"]
    y = assemble.run(cfg.replace(structure={"yield_drift_m": [0, 0, 0.002, 0, 0, 0]}))
    assert "Newton on the Bouc-Wen stories" in y.summary["computational"]["integrator"]
    path = paper_matrices(tmp_path)
    m = assemble.run(cfg.replace(computational={"matrices_file": path})).summary
    assert m["computational"]["engine"] == "matrices" and path in m["computational"]["model"]


# ---------------------------------------------------------------- Bouc-Wen failure in sstt run

def test_failed_bouc_wen_step_is_a_user_error_of_sstt_run(tmp_path, monkeypatch, capsys):
    """Newton allowed a single iteration: the first step whose z moves cannot meet the
    1e-10 tests, and ``sstt run`` says so as ``sstt: error:`` with exit code 2, naming the
    story and the step; the run folder says it is incomplete."""
    monkeypatch.setattr(HystereticNewmark, "MAX_ITER", 1)
    out = tmp_path / "run"
    code = main(["run", "--config", str(EXAMPLES / "building_yielding.toml"), "--duration",
                 "0.5", "--out", str(out), "--quiet", "--no-recording"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    errors = [line for line in err.splitlines() if line.startswith("sstt: error:")]
    assert len(errors) == 1, err             # one line, after any warnings of the run
    line = errors[0]
    assert line.startswith("sstt: error: Bouc-Wen Newton iterations did not converge"), line
    assert "in story 1 " in line or "in story 3 " in line    # a yielding story of the file
    assert " at step " in line and "(t = " in line
    assert (out / "INCOMPLETE").exists() or not (out / "summary.json").exists()


# ---------------------------------------------------------------- MuJoCo rig and sweeps

def test_matrices_file_on_the_mujoco_rig_equals_the_builtin(tmp_path):
    """The paper's upper floors as matrices on the MuJoCo rig: the same Newmark algebra from
    the same matrices, so the run is the built-in one to round-off (measured: bit for
    bit); 1e-12 of peak leaves room for a different summation order only."""
    cfg = RunConfig().replace(motion={"duration_s": 0.5, "pga_of": "record"}, rig={"kind": "mujoco"})
    base = assemble.run(cfg)
    mat = assemble.run(cfg.replace(computational={"matrices_file": paper_matrices(tmp_path)}))
    for key in HISTORIES:
        assert peak_relative(getattr(base.histories, key),
                             getattr(mat.histories, key)) <= 1e-12, key


@needs_opensees
def test_opensees_on_the_mujoco_rig_equals_the_builtin():
    """OpenSees' Newmark on the paper's upper floors under the MuJoCo rig: the issue's bar
    1e-8 of peak (the two codes' linear Newmark, round-off apart: measured ~1e-15)."""
    cfg = RunConfig().replace(motion={"duration_s": 0.5, "pga_of": "record"}, rig={"kind": "mujoco"})
    base = assemble.run(cfg)
    osr = assemble.run(cfg.replace(computational={"engine": "opensees"}))
    assert osr.summary["computational"]["engine"] == "opensees"
    for key in HISTORIES:
        assert peak_relative(getattr(base.histories, key),
                             getattr(osr.histories, key)) <= 1e-8, key


def test_matrices_and_opensees_in_a_sweep(tmp_path, monkeypatch):
    """A sweep over the engine (the matrices file named relative to the spec, as a
    configuration file names it): the matrices point equals the built-in point to round-off
    (measured 1.4e-14 relative), the OpenSees point (in its worker process, one domain per
    process) to the issue's 1e-8 (measured 8e-15) on the top-floor errors and the peak
    base shear."""
    import pandas as pd

    from sstt_mj.sweep.runner import run_sweep

    paper_matrices(tmp_path)   # upper.npz beside the spec, named relative to it
    points = ['[[points]]\n"computational.engine" = "newmark"\n',
              '[[points]]\n"computational.matrices_file" = "upper.npz"\n']
    if has_opensees():
        points.append('[[points]]\n"computational.engine" = "opensees"\n')
    spec = tmp_path / "engines.toml"
    spec.write_text("[base]\nmotion = { duration_s = 0.5 }\n\n" + "\n".join(points))
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")   # the file is found from the spec's folder
    run_sweep(spec, tmp_path / "out", workers=1, progress=False, log=lambda *a, **k: None)
    df = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert len(df) == len(points) and (df["error"] == "").all(), df["error"].tolist()
    base = df[df["computational.matrices_file"].isna() | (df["computational.matrices_file"]
                                                          == "")]
    base = base[base["computational.engine"].fillna("newmark") == "newmark"].iloc[0]
    cols = ["top_rms_disp_pct", "top_rms_vel_pct", "top_rms_acc_pct", "base_shear_peak_n"]
    mat = df[df["computational.matrices_file"].fillna("") != ""].iloc[0]
    for c in cols:
        assert mat[c] == pytest.approx(base[c], rel=1e-12, abs=0), c
    if has_opensees():
        osr = df[df["computational.engine"] == "opensees"].iloc[0]
        for c in cols:
            assert osr[c] == pytest.approx(base[c], rel=1e-8, abs=0), c


# ---------------------------------------------------------------- every new key validated

M = "def build(ops):\n    pass\n"
OPS = '[computational]\nengine = "opensees"\nopensees_model = "m.py:build"\n'
NODES = "opensees_interface_node = 1\nopensees_recorded_nodes = [2]\n"
Y = "[structure]\nyield_drift_m = [0.003, 0, 0, 0, 0, 0]\n"

BAD = {
    "engine": ('[computational]\nengine = "abaqus"\n', "computational.engine"),
    "engine type": ("[computational]\nengine = 3\n", "computational.engine"),
    "unknown key": ('[computational]\nengin = "opensees"\n', "computational.engin"),
    "matrices missing": ('[computational]\nmatrices_file = "missing.npz"\n',
                         "computational.matrices_file"),
    "matrices type": ("[computational]\nmatrices_file = 5\n", "computational.matrices_file"),
    "matrices with opensees": ('[computational]\nengine = "opensees"\nmatrices_file = "x.npz"\n',
                               "computational.matrices_file"),
    "model without colon": ('[computational]\nengine = "opensees"\nopensees_model = "m.py"\n'
                            + NODES, "computational.opensees_model"),
    "model with newmark": ('[computational]\nopensees_model = "m.py:build"\n',
                           "computational.opensees_model"),
    "model file missing": ('[computational]\nengine = "opensees"\n'
                           'opensees_model = "missing.py:build"\n' + NODES,
                           "computational.opensees_model"),
    "interface node missing": (OPS + "opensees_recorded_nodes = [2]\n",
                               "computational.opensees_interface_node"),
    "interface node fraction": (OPS + "opensees_interface_node = 1.5\n"
                                "opensees_recorded_nodes = [2]\n",
                                "computational.opensees_interface_node"),
    "interface node without model": ('[computational]\nengine = "opensees"\n'
                                     "opensees_interface_node = 3\n",
                                     "computational.opensees_interface_node"),
    "recorded nodes empty": (OPS + "opensees_interface_node = 1\nopensees_recorded_nodes = []\n",
                             "computational.opensees_recorded_nodes"),
    "recorded node fraction": (OPS + "opensees_interface_node = 1\n"
                               "opensees_recorded_nodes = [2.5]\n",
                               "computational.opensees_recorded_nodes[0]"),
    "recorded nodes hold the interface": (OPS + "opensees_interface_node = 1\n"
                                          "opensees_recorded_nodes = [1, 2]\n",
                                          "computational.opensees_recorded_nodes"),
    "recorded nodes not a list": (OPS + 'opensees_interface_node = 1\n'
                                  'opensees_recorded_nodes = "2"\n',
                                  "computational.opensees_recorded_nodes"),
    "dof 0": (OPS + NODES + "opensees_dof = 0\n", "computational.opensees_dof"),
    "yield drift negative": ("[structure]\nyield_drift_m = [-0.001, 0, 0, 0, 0, 0]\n",
                             "structure.yield_drift_m[0]"),
    "yield drift nan": ("[structure]\nyield_drift_m = [nan, 0, 0, 0, 0, 0]\n",
                        "structure.yield_drift_m[0]"),
    "yield drift length": ("[structure]\nyield_drift_m = [0.003]\n", "structure.yield_drift_m"),
    "yield drift not a list": ('[structure]\nyield_drift_m = "a"\n', "structure.yield_drift_m"),
    "post-yield ratio 1": (Y + "post_yield_ratio = [1.0, 0.1, 0.1, 0.1, 0.1, 0.1]\n",
                           "structure.post_yield_ratio[0]"),
    "post-yield ratio length": (Y + "post_yield_ratio = [0.1]\n", "structure.post_yield_ratio"),
    "post-yield ratio without yield drift": (
        "[structure]\npost_yield_ratio = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]\n",
        "structure.post_yield_ratio"),
    "n below 1": (Y + "bouc_wen_n = [0.5, 1, 1, 1, 1, 1]\n", "structure.bouc_wen_n[0]"),
    "beta above 1": (Y + "bouc_wen_beta = [1.5, 0.5, 0.5, 0.5, 0.5, 0.5]\n",
                     "structure.bouc_wen_beta[0]"),
    "beta not a number": (Y + 'bouc_wen_beta = ["x", 0.5, 0.5, 0.5, 0.5, 0.5]\n',
                          "structure.bouc_wen_beta"),
    "delta nu negative": (Y + "bouc_wen_delta_nu = [-0.1, 0, 0, 0, 0, 0]\n",
                          "structure.bouc_wen_delta_nu[0]"),
    "delta eta negative": (Y + "bouc_wen_delta_eta = [-0.1, 0, 0, 0, 0, 0]\n",
                           "structure.bouc_wen_delta_eta[0]"),
    "integration": (Y + 'bouc_wen_integration = "rk4"\n', "structure.bouc_wen_integration"),
    "integration type": (Y + "bouc_wen_integration = 2\n", "structure.bouc_wen_integration"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_issue12_keys_are_refused_naming_the_key(case, tmp_path):
    text, key = BAD[case]
    (tmp_path / "m.py").write_text(M)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        RunConfig.load(path)
    message = str(err.value)
    assert message.startswith(f"{path}: {key}: "), message   # the whole path, then the key


def test_a_bad_key_reaches_the_user_as_sstt_error(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(BAD["integration"][0])
    assert main(["run", "--config", str(path), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert f"sstt: error: {path}: structure.bouc_wen_integration: " in err, err
    assert "Traceback" not in err and not (tmp_path / "run").exists()


@needs_opensees
def test_trapezoidal_z_with_opensees_yielding_floors_is_refused():
    """OpenSees' BoucWen updates z by backward Euler: asking for the trapezoidal update
    with a yielding computational story and engine = "opensees" would silently run another
    scheme, so it is refused naming the key; a yielding story on the rig only is fine."""
    cfg = RunConfig().replace(motion={"duration_s": 0.1, "pga_of": "record"}, computational={"engine": "opensees"},
                              structure={"yield_drift_m": [0, 0, 0.002, 0, 0, 0],
                                         "bouc_wen_integration": "trapezoidal"})
    with pytest.raises(ConfigError, match=r"^structure\.bouc_wen_integration: 'trapezoidal' "
                       r"with engine = 'opensees' and yielding story 3"):
        assemble.run(cfg)
    rig_only = cfg.replace(structure={"yield_drift_m": [0.003, 0, 0, 0, 0, 0],
                                      "bouc_wen_integration": "trapezoidal"})
    assert assemble.run(rig_only).summary["computational"]["engine"] == "opensees"


# ---------------------------------------------------------------- the README's example files

@pytest.mark.parametrize("name, engine, yielding", [
    ("building_yielding", "newmark", (0.003, 0.0, 0.002, 0.0, 0.0, 0.0)),
    ("opensees_paper", "opensees", ()),
    ("opensees_yielding", "opensees", (0.003, 0.0, 0.002, 0.0, 0.0, 0.0))])
def test_example_files_are_what_they_say(name, engine, yielding):
    cfg = RunConfig.load(EXAMPLES / f"{name}.toml")
    assert cfg.computational.engine == engine and cfg.structure.yield_drift_m == yielding
    if engine == "opensees" and yielding:   # OpenSees' BoucWen: backward Euler in z
        assert cfg.structure.bouc_wen_integration == "backward_euler"
    assert f"sstt run --config examples/{name}.toml" in (EXAMPLES / f"{name}.toml").read_text()
