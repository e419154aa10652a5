"""One [actuator] section: the moved keys and their old spellings, the per-parameter
overrides of the hydraulic model, and the one friction key."""

import dataclasses
import tomllib

import pytest

from sstt_mj.assemble import build_actuator, hydraulic_parameters, mujoco_rig_arguments
from sstt_mj.cli import main
from sstt_mj.cli.run import config_from_args
from sstt_mj.config import ALIASES, ConfigError, RunConfig
from sstt_mj.experimental.hydraulic import FITTED, PARAMETER_BOUNDS, HydraulicParameters

OLD = """[interface]
added_delay_s = 0.004
[rig]
kind = "mujoco"
piston_friction_n = 3.0
[cms]
mass_kg = 60.0
force_capacity_n = 2.0e4
"""
NEW = """[actuator]
added_delay_s = 0.004
seal_friction_n = 3.0
force_capacity_n = 2.0e4
[rig]
kind = "mujoco"
[cms]
mass_kg = 60.0
"""


def _load(tmp_path, text, name="c.toml"):
    path = tmp_path / name
    path.write_text(text)
    return RunConfig.load(path)


def test_old_spellings_load_to_the_same_config_and_are_written_back_new(tmp_path):
    old, new = _load(tmp_path, OLD, "old.toml"), _load(tmp_path, NEW, "new.toml")
    assert old == new
    a = old.actuator
    assert (a.added_delay_s, a.seal_friction_n, a.force_capacity_n) == (0.004, 3.0, 2.0e4)
    written = tomllib.loads(old.to_toml())
    for (sec, key), (new_sec, new_key) in ALIASES.items():
        assert key not in written[sec] and new_key in written[new_sec]
    assert RunConfig.load(old.save(tmp_path / "back.toml")) == old


@pytest.mark.parametrize("old, new", [(f"{s}.{k}", f"{ns}.{nk}")
                                      for (s, k), (ns, nk) in ALIASES.items()])
def test_a_file_setting_both_spellings_is_refused_naming_both(tmp_path, old, new):
    (sec, key), (nsec, nkey) = old.split("."), new.split(".")
    value = 1.0 if "friction" in key else 0.001 if "delay" in key else 2e4
    text = f'[rig]\nkind = "mujoco"\n[{nsec}]\n{nkey} = {value}\n'
    text = text.replace("[rig]\n", f"[rig]\n{key} = {value}\n") if sec == "rig" else \
        text + f"[{sec}]\n{key} = {value}\n"
    with pytest.raises(ConfigError) as exc:
        _load(tmp_path, text)
    assert old in str(exc.value) and new in str(exc.value) and "c.toml" in str(exc.value)


def test_replace_and_the_cli_take_the_old_spellings():
    cfg = RunConfig().replace(interface={"added_delay_s": 0.002}, cms={"force_capacity_n": 1e4})
    assert (cfg.actuator.added_delay_s, cfg.actuator.force_capacity_n) == (0.002, 1e4)
    from sstt_mj.cli import parser

    a = parser().parse_args(["run", "--added-delay", "0.003"])
    assert config_from_args(a).actuator.added_delay_s == 0.003


def test_the_moved_keys_reach_the_parts():
    cfg = RunConfig().replace(rig={"kind": "mujoco"},
                              actuator={"seal_friction_n": 4.0, "force_capacity_n": 1.5e4,
                                        "added_delay_s": 0.001})
    act = build_actuator(cfg)
    assert act.force_capacity == 1.5e4 and act.delay.samples == 4
    args = mujoco_rig_arguments(cfg)
    assert args["force_capacity"] == 1.5e4 and args["options"].piston_friction_n == 4.0
    # the hydraulic model: the same key is its Coulomb seal friction, not MuJoCo's
    hyd = cfg.replace(actuator={"model": "hydraulic"})
    assert mujoco_rig_arguments(hyd)["options"].piston_friction_n == 0.0
    p = build_actuator(hyd).params
    assert p.coulomb_friction_n == 4.0 and p.spool_delay_s == pytest.approx(0.001)
    with pytest.raises(ConfigError, match=r"actuator\.seal_friction_n.*mujoco"):
        RunConfig().replace(actuator={"seal_friction_n": 1.0})        # the twin


def test_hydraulic_overrides_over_the_fitted_set_and_over_a_file(tmp_path):
    text = ('[rig]\nkind = "mujoco"\n[actuator]\nmodel = "hydraulic"\n'
            '[actuator.hydraulic]\nbulk_modulus_pa = 0.5e9\nsupply_pressure_pa = 2.5e7\n')
    cfg = _load(tmp_path, text)
    assert cfg.actuator.hydraulic == (("bulk_modulus_pa", 0.5e9), ("supply_pressure_pa", 2.5e7))
    p = hydraulic_parameters(cfg)
    assert (p.bulk_modulus_pa, p.supply_pressure_pa) == (0.5e9, 2.5e7)
    assert p.dead_volume_m3 == FITTED.dead_volume_m3
    assert RunConfig.load(cfg.save(tmp_path / "back.toml")) == cfg      # [actuator.hydraulic]
    assert "[actuator.hydraulic]" in cfg.to_toml()
    assert "[actuator.hydraulic]" not in RunConfig().to_toml()
    f = dataclasses.replace(FITTED, dead_volume_m3=1e-4).save(tmp_path / "p.json")
    on_file = cfg.replace(actuator={"parameters_file": str(f)})
    q = hydraulic_parameters(on_file)
    assert (q.dead_volume_m3, q.bulk_modulus_pa) == (1e-4, 0.5e9)


@pytest.mark.parametrize("key, value, bound", [
    ("bulk_modulus_pa", 5e9, "[3e+08, 1.7e+09] Pa"),
    ("valve_frequency_hz", 1.0, "[10, 300] Hz"),
    ("spool_delay_s", -0.001, "[0, 0.05] s"),
    ("oil_colour", 1.0, "not a hydraulic parameter"),
    ("coulomb_friction_n", 5.0, "actuator.seal_friction_n"),
])
def test_a_hydraulic_override_outside_its_bounds_is_refused(tmp_path, key, value, bound):
    text = ('[rig]\nkind = "mujoco"\n[actuator]\nmodel = "hydraulic"\n'
            f'[actuator.hydraulic]\n{key} = {value}\n')
    with pytest.raises(ConfigError) as exc:
        _load(tmp_path, text)
    assert f"actuator.hydraulic.{key}" in str(exc.value) and bound in str(exc.value)


def test_hydraulic_overrides_need_the_hydraulic_model_and_consistent_pressures(tmp_path):
    with pytest.raises(ConfigError, match=r"actuator\.hydraulic.*model = 'hydraulic'"):
        RunConfig().replace(actuator={"hydraulic": {"bulk_modulus_pa": 1e9}})
    with pytest.raises(ConfigError, match=r"actuator\.hydraulic\.bulk_modulus_pa.*number"):
        RunConfig().replace(rig={"kind": "mujoco"}, actuator={
            "model": "hydraulic", "hydraulic": {"bulk_modulus_pa": "stiff"}})
    cfg = RunConfig().replace(rig={"kind": "mujoco"}, actuator={
        "model": "hydraulic", "hydraulic": {"supply_pressure_pa": 1.5e6,
                                            "return_pressure_pa": 1.8e6}})
    with pytest.raises(ConfigError, match=r"actuator\.hydraulic.*supply_pressure_pa"):
        hydraulic_parameters(cfg)


def test_every_parameter_has_bounds_and_the_defaults_lie_inside():
    names = {f.name for f in dataclasses.fields(HydraulicParameters)}
    assert names == set(PARAMETER_BOUNDS)
    for name, (lo, hi, unit, source) in PARAMETER_BOUNDS.items():
        assert lo <= getattr(FITTED, name) <= hi, name
        assert unit and source


def test_sstt_run_with_the_old_key_in_its_config(tmp_path, capsys):
    cfg = tmp_path / "old.toml"
    cfg.write_text('[interface]\nmodel = "ideal"\nadded_delay_s = 0.002\n')
    out = tmp_path / "run"
    assert main(["run", "--config", str(cfg), "--duration", "0.5", "--out", str(out),
                 "--quiet", "--no-recording"]) == 0
    written = tomllib.loads((out / "config.toml").read_text())
    assert written["actuator"]["added_delay_s"] == 0.002
    assert "added_delay_s" not in written["interface"]
