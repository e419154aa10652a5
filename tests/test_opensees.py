"""OpenSees (OpenSeesPy) as the computational engine, against the built-in Newmark.

Skipped when OpenSeesPy is not installed (the optional extra ``sstt-mj[opensees]``; CI
installs it). Independent paths: OpenSees' own Newmark, zeroLength elements, Viscous and
BoucWen materials against the built-in Newmark and Bouc-Wen (sstt_mj.structure).
"""

import numpy as np
import pytest

ops = pytest.importorskip("openseespy.opensees",
                          reason="OpenSeesPy not installed (pip install 'sstt-mj[opensees]')")

from sstt_mj import assemble  # noqa: E402
from sstt_mj.config import ConfigError, RunConfig  # noqa: E402
from sstt_mj.metrics import rms_error_percent  # noqa: E402
from sstt_mj.structure.entire import entire_response  # noqa: E402
from sstt_mj.structure.opensees_backend import (OpenSeesAnalysisError,  # noqa: E402
                                                OpenSeesBusyError, OpenSeesSubstructure,
                                                opensees_entire_response)

OPENSEES = {"engine": "opensees"}


def peak_relative(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(a)))


def test_linear_paper_case_equals_the_builtin_newmark():
    cfg = RunConfig().replace(motion={"duration_s": 1.5, "pga_of": "record"})
    base = assemble.run(cfg)
    osr = assemble.run(cfg.replace(computational=OPENSEES))
    # the same linear Newmark (gamma 1/2, beta 1/6) in two codes: round-off apart
    # (measured 3e-15 of peak); the bar is 1e-8 of peak
    for key in ("base_shear", "u", "v", "a_abs", "achieved_force"):
        assert peak_relative(getattr(base.histories, key), getattr(osr.histories, key)) \
            <= 1e-8, key


def test_rayleigh_damping_equals_the_builtin():
    cfg = RunConfig().replace(motion={"duration_s": 1.0, "pga_of": "record"},
                              structure={"damping_model": "rayleigh"})
    base = assemble.run(cfg)
    osr = assemble.run(cfg.replace(computational=OPENSEES))
    # Rayleigh a0 M + a1 K_init on -doRayleigh zeroLength elements (measured 5e-14)
    assert peak_relative(base.histories.base_shear, osr.histories.base_shear) <= 1e-8


def test_yielding_upper_floors_agree_with_the_builtin_bouc_wen():
    y = {"yield_drift_m": [0, 0, 0.0008, 0, 0, 0], "bouc_wen_n": [2.0] * 6}
    cfg = RunConfig().replace(motion={"duration_s": 3.0, "pga_of": "record"}, structure=y)
    base = assemble.run(cfg)
    osr = assemble.run(cfg.replace(computational=OPENSEES))
    assert base.summary["yielding"]["peak_ductility"][0] >= 2     # it does yield
    # Eqn 4.1 on the top floor: both integrate z by backward Euler in the drift, Newton
    # on the step (measured ~1e-11 %); the bar is 1 %
    for key in ("u", "v", "a_abs"):
        e = rms_error_percent(getattr(base.histories, key), getattr(osr.histories, key))[-1]
        assert e < 1.0, (key, e)
        assert e < 1e-6, (key, e)   # and in fact to the solvers' tolerances


def test_entire_yielding_building_agrees_with_opensees_at_ductility_5():
    """Issue 12 item 2: the entire yielding building (Bouc-Wen first story) in OpenSees'
    BoucWen on zeroLength elements, Newmark 1/2, 1/6 at 1 ms, against entire.py."""
    cfg = RunConfig().replace(motion={"duration_s": 5.0, "pga_of": "record"},
                              structure={"yield_drift_m": [0.0015, 0, 0, 0, 0, 0],
                                         "bouc_wen_n": [2.0] * 6})
    building = assemble.building_from(cfg)
    motion, _ = assemble.prepare_motion(cfg)
    ag = motion.resampled(1e-3).accel
    e0 = entire_response(building, ag, 1e-3)
    e1 = opensees_entire_response(building, ag, 1e-3)
    ductility = np.max(np.abs(e0.u[:, 0])) / 0.0015
    assert ductility >= 5, ductility        # measured 8.5
    for key in ("u", "v", "a_abs"):
        e = rms_error_percent(getattr(e0, key), getattr(e1, key))[-1]
        assert e < 1.0, (key, e)            # measured ~1e-10 %


USER_MODEL = '''
def build(ops):
    """The paper's floors 3-6 as a 2-D model: node 10 at floor 2 (fixed), 11..14 above."""
    ops.model("basic", "-ndm", 2, "-ndf", 2)
    ops.node(10, 0.0, 0.0)
    ops.fix(10, 1, 1)
    for j in range(1, 5):
        ops.node(10 + j, 0.0, 0.0)
        ops.fix(10 + j, 0, 1)
        ops.mass(10 + j, MASS, 0.0)
        ops.uniaxialMaterial("Elastic", j, K)
        ops.uniaxialMaterial("Viscous", 100 + j, C, 1.0)
        ops.uniaxialMaterial("Parallel", 200 + j, j, 100 + j)
        ops.element("zeroLength", j, 9 + j, 10 + j, "-mat", 200 + j, "-dir", 1)
'''


def user_config(tmp_path, duration=1.0):
    from sstt_mj.structure.building import ShearBuilding

    b = ShearBuilding()
    (tmp_path / "mymodel.py").write_text(
        f"MASS, K, C = {float(b.masses[0])!r}, {b.story_stiffness!r}, {b.story_damping!r}\n"
        + USER_MODEL)
    (tmp_path / "run.toml").write_text(
        f'[motion]\nduration_s = {duration}\n'
        '[computational]\nengine = "opensees"\nopensees_model = "mymodel.py:build"\n'
        'opensees_interface_node = 10\nopensees_recorded_nodes = [11, 12, 13, 14]\n')
    return RunConfig.load(tmp_path / "run.toml")


def test_user_model_and_its_entire_reference_equal_the_builtin(tmp_path):
    cfg = user_config(tmp_path)
    assert cfg.computational.opensees_model.startswith(str(tmp_path.resolve()))
    base = assemble.run(cfg.replace(computational={"engine": "newmark", "opensees_model": "",
                                                   "opensees_interface_node": -1,
                                                   "opensees_recorded_nodes": []}))
    osr = assemble.run(cfg)
    for key in ("base_shear", "u"):
        assert peak_relative(getattr(base.histories, key), getattr(osr.histories, key)) \
            <= 1e-8, key
    # the reference: your model on the experimental floors built below its node 10
    for key in ("u", "v", "a_abs"):
        assert peak_relative(getattr(base.entire, key), getattr(osr.entire, key)) <= 1e-8
    assert osr.summary["rms_error_percent"]["top"]["displacement"] == pytest.approx(
        base.summary["rms_error_percent"]["top"]["displacement"], rel=1e-6)


def test_user_model_errors_name_the_key(tmp_path):
    cfg = user_config(tmp_path)
    building = assemble.building_from(cfg)
    bad = cfg.replace(computational={"opensees_model": str(tmp_path / "mymodel.py") + ":nope"})
    with pytest.raises(ConfigError, match="opensees_model: .*no function 'nope'"):
        assemble.build_loop(bad, building)
    bad = cfg.replace(computational={"opensees_interface_node": 11,
                                     "opensees_recorded_nodes": [12, 13, 14]})
    with pytest.raises(ConfigError, match="opensees_interface_node: node 11 must be fixed"):
        assemble.build_loop(bad, building)
    with pytest.raises(ConfigError, match="opensees_recorded_nodes"):
        RunConfig().replace(computational={"engine": "opensees", "opensees_model": "m:f",
                                           "opensees_interface_node": 0})
    with pytest.raises(ConfigError, match="delay_steps = 0"):
        assemble.build_loop(cfg.replace(interface={"model": "ideal", "delay_steps": 0}),
                            building)


def free_mass(ops):
    """A mass on a spring of zero stiffness: a singular step matrix, no convergence."""
    ops.model("basic", "-ndm", 1, "-ndf", 1)
    ops.node(0, 0.0)
    ops.fix(0, 1)
    ops.node(1, 0.0)
    ops.node(2, 0.0)
    ops.mass(1, 1.0)
    ops.uniaxialMaterial("Elastic", 1, 1.0)
    ops.element("zeroLength", 1, 0, 1, "-mat", 1, "-dir", 1)


def test_failed_step_names_the_step_and_one_domain_per_process():
    model = OpenSeesSubstructure(free_mass, 0, [1], 1, 1e-3, description="free_mass")
    with pytest.raises(OpenSeesBusyError, match="one global domain per process"):
        OpenSeesSubstructure(free_mass, 0, [1], 1, 1e-3)
    model.reset(0.0)
    with pytest.raises(OpenSeesAnalysisError, match=r"free_mass did not converge at step 1 "
                                                    r"\(t = 0.0010 s"):
        model.step(1.0)
    model.close()
    second = OpenSeesSubstructure(free_mass, 0, [1], 1, 1e-3)   # the domain is free again
    second.close()
