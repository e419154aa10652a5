"""Configuration: the defaults are the paper case; files round-trip; bad input is named."""

import pytest

from sstt_mj.config import ConfigError, RunConfig


def test_defaults_are_the_paper_case():
    c = RunConfig()
    s = c.structure
    assert (s.floors, s.floor_mass_kg, s.first_frequency_hz, s.damping_ratio, s.split_floor) == (
        6, 35.0, 2.5, 0.05, 2)
    assert (c.integration.dt_s, c.integration.gamma, c.integration.beta) == (0.001, 0.5, 1 / 6)
    assert c.integration.dt_s / c.integration.substeps == pytest.approx(1 / 4000)
    assert (c.cms.mass_kg, c.cms.stroke_limit_m, c.actuator.force_capacity_n) == (
        52.7, 0.078, 24.5e3)
    assert c.motion.target_pga_g == 0.5 and c.interface.model == "cms"


def test_toml_round_trip_is_exact(tmp_path):
    c = RunConfig().replace(structure={"floors": 8, "split_floor": 3},
                            interface={"controller_den": [1.0, 344.0, 5.3394e4, 7.956e5, 0.0]})
    path = c.save(tmp_path / "config.toml")
    assert RunConfig.load(path) == c


@pytest.mark.parametrize("text, where", [
    ("[structure]\nfloorz = 3\n", "structure.floorz"),
    ("[structure]\nfloors = 'six'\n", "structure.floors"),
    ("[structure]\nfloors = 6\nsplit_floor = 6\n", "structure.split_floor"),
    ("[interface]\nmodel = 'magic'\n", "interface.model"),
    ("[motion]\ntarget_pga_g = -1\n", "motion.target_pga_g"),
    ("[integration]\ndt_s = 0\n", "integration.dt_s"),
    ("[cms]\nmass_kg = 0\n", "cms.mass_kg"),
    ("[nonsense]\na = 1\n", "[nonsense]"),
    ("[structure\n", "not valid TOML"),
])
def test_bad_files_are_refused_with_the_key_named(tmp_path, text, where):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as exc:
        RunConfig.load(path)
    assert where in str(exc.value) and "bad.toml" in str(exc.value)


def test_missing_file():
    with pytest.raises(ConfigError, match="file not found"):
        RunConfig.load("/nonexistent/config.toml")


def test_guard_keys_are_in_the_file_and_round_trip(tmp_path):
    """The resource guards are ordinary keys: written into a run's config.toml with their
    defaults, and an override survives the file."""
    text = RunConfig().to_toml()
    for key in ("max_floors = 100", "max_steps = 1000000", "max_samples = 1000000"):
        assert key in text
    c = RunConfig().replace(structure={"floors": 120, "max_floors": 120},
                            integration={"max_steps": 5}, motion={"max_samples": 10})
    assert RunConfig.load(c.save(tmp_path / "config.toml")) == c
    with pytest.raises(ConfigError, match=r"integration\.max_steps: must be >= 1"):
        RunConfig().replace(integration={"max_steps": 0})
