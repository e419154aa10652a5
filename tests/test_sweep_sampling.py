"""Random-sampling sweeps ([sample]): the distributions against scipy's closed forms, the
draws' reproducibility, the refusals naming the key, the distribution summary and drivers,
and a three-draw smoke run of examples/sweep_perturbed_hydraulic.toml."""

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import tomli_w
from scipy import stats

from sstt_mj.config import ConfigError
from sstt_mj.experimental.hydraulic import PARAMETER_BOUNDS
from sstt_mj.sweep.distribution import drivers, summarize
from sstt_mj.sweep.runner import load_spec, run_sweep
from sstt_mj.sweep.sampling import parse_distribution

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "sweep_perturbed_hydraulic.toml"
HYDRAULIC = '[base]\nrig = { kind = "mujoco" }\nactuator = { model = "hydraulic" }\n'


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def sample_spec(params: str, seed=7, draws=5, extra="") -> str:
    return (HYDRAULIC + extra + f"[sample]\nseed = {seed}\ndraws = {draws}\n"
            f"[sample.parameters]\n{params}")


@pytest.mark.parametrize("table, mean, var", [
    # closed forms of the truncated distributions (scipy.stats), not of the sampler
    ({"distribution": "normal", "mean": 10.0, "std": 2.0, "low": 9.0, "high": 16.0},
     *stats.truncnorm.stats(-0.5, 3.0, loc=10.0, scale=2.0)),
    ({"distribution": "uniform", "low": -1.0, "high": 3.0}, 1.0, 16.0 / 12.0),
    ({"distribution": "lognormal", "median": 2.0, "sigma": 0.4},
     2.0 * math.exp(0.08), 4.0 * math.exp(0.16) * (math.exp(0.16) - 1.0)),
    ({"distribution": "lognormal", "mean": 5.0, "std": 1.5}, 5.0, 2.25),
])
def test_the_draws_follow_their_distribution(table, mean, var):
    d = parse_distribution("x.y", table, "spec")
    x = d.draws(seed=3, n=40_000)
    se = math.sqrt(var / len(x))
    assert abs(x.mean() - mean) < 5 * se  # 5 standard errors: a 1-in-1.7e6 false alarm
    assert x.var() == pytest.approx(var, rel=0.05)  # SE of a variance at n=4e4: < 2 %
    assert x.min() >= d.low and x.max() <= d.high


def test_draws_are_reproducible_and_independent_of_order_and_count(tmp_path):
    a = '"actuator.hydraulic.bulk_modulus_pa" = { distribution = "lognormal", median = 0.7e9, sigma = 0.3 }\n'
    b = '"cms.mass_kg" = { distribution = "normal", mean = 140.0, std = 5.0 }\n'
    one = load_spec(write(tmp_path / "a.toml", sample_spec(a + b)))
    again = load_spec(write(tmp_path / "b.toml", sample_spec(b + a)))
    more = load_spec(write(tmp_path / "c.toml", sample_spec(a + b, draws=8)))
    other = load_spec(write(tmp_path / "d.toml", sample_spec(a + b, seed=8)))
    alone = load_spec(write(tmp_path / "e.toml", sample_spec(b)))
    assert [p.point_id for p in one.points] == [p.point_id for p in again.points]
    assert [p.point_id for p in more.points[:5]] == [p.point_id for p in one.points]
    assert not {p.point_id for p in other.points} & {p.point_id for p in one.points}
    assert [p.overrides["cms.mass_kg"] for p in alone.points] == [
        p.overrides["cms.mass_kg"] for p in one.points]
    assert [p.draw for p in one.points] == [0, 1, 2, 3, 4]
    # the resolved spec (spec.toml of the folder) draws the same points
    resolved = load_spec(write(tmp_path / "r.toml", one.to_toml()))
    assert [p.point_id for p in resolved.points] == [p.point_id for p in one.points]


def test_a_hydraulic_parameter_is_truncated_to_its_physical_bounds(tmp_path):
    lo, hi = PARAMETER_BOUNDS["bulk_modulus_pa"][:2]
    spec = load_spec(write(tmp_path / "s.toml", sample_spec(
        '"actuator.hydraulic.bulk_modulus_pa" = { distribution = "lognormal", '
        'median = 0.7e9, sigma = 1.5 }\n', draws=200)))
    values = [p.config["actuator"]["hydraulic"]["bulk_modulus_pa"] for p in spec.points]
    assert lo <= min(values) and max(values) <= hi
    # sigma 1.5 puts 43 % of the untruncated mass outside: truncated, not clipped to a bound
    assert sum(v in (lo, hi) for v in values) == 0 and len(set(values)) == 200


@pytest.mark.parametrize("params, extra, needle", [
    ('"cms.mass_kg" = { distribution = "gauss", mean = 1.0, std = 1.0 }\n', "",
     "'cms.mass_kg': distribution 'gauss': unknown"),
    ('"cms.mass_kg" = { distribution = "normal", mean = 140.0 }\n', "",
     "'cms.mass_kg': a normal distribution needs mean and std"),
    ('"cms.mass_kg" = { distribution = "normal", mean = 140.0, std = -1.0 }\n', "",
     "'cms.mass_kg': std must be > 0"),
    ('"cms.mass_kg" = { distribution = "lognormal", median = 1.0, std = 1.0 }\n', "",
     "'cms.mass_kg': a lognormal distribution needs median and sigma"),
    ('"cms.mass_kg" = { distribution = "uniform", low = 2.0 }\n', "",
     "'cms.mass_kg': a uniform distribution needs low and high"),
    ('"cms.mass_kg" = { distribution = "normal", mean = 1.0, std = 1.0, spread = 2 }\n', "",
     "'cms.mass_kg': unknown key 'spread'"),
    ('"actuator.hydraulic.bulk_modulus_pa" = { distribution = "uniform", low = 0.1e9, '
     'high = 1e9 }\n', "", "'actuator.hydraulic.bulk_modulus_pa': low = 100000000.0 is "
     "outside the parameter's physical bounds"),
    ('"actuator.hydraulic.bulk_modulus_pa" = { distribution = "normal", mean = 7e6, '
     'std = 1e6 }\n', "", "'actuator.hydraulic.bulk_modulus_pa': only"),
    ('"structure.floors" = { distribution = "normal", mean = 5.0, std = 1.0 }\n', "",
     "'structure.floors': only a number field can be sampled"),
    ('"cms.mas_kg" = { distribution = "normal", mean = 5.0, std = 1.0 }\n', "",
     "'cms.mas_kg'"),
    ('"cms.mass_kg" = { distribution = "normal", mean = 140.0, std = 1.0 }\n',
     '[grid]\n"cms.mass_kg" = [1.0]\n', "'cms.mass_kg' is also a [grid] axis"),
    ('"cms.mass_kg" = { distribution = "normal", mean = -5.0, std = 1.0 }\n', "",
     "[sample] draw 1"),
])
def test_a_bad_sample_is_refused_naming_the_key(tmp_path, params, extra, needle):
    path = write(tmp_path / "bad.toml", sample_spec(params, extra=extra))
    with pytest.raises(ConfigError) as exc:
        load_spec(path)
    assert needle in str(exc.value) and str(path) in str(exc.value), str(exc.value)


def test_summary_and_drivers_against_numpy_and_a_known_ranking():
    rng = np.random.default_rng(1)
    n = 30
    a, b = rng.uniform(0, 1, n), rng.uniform(0, 1, n)
    rows = []
    for kind, scale in (("none", 1.0), ("adaptive", 0.1)):
        y = scale * (1.0 + 5.0 * a ** 2)  # a strictly increasing function of a alone
        status = ["ok"] * n
        status[int(np.argmax(b))] = "unstable"  # the largest b: unstable, worst of all
        for i in range(n):
            rows.append({"draw": i, "compensator.kind": kind, "status": status[i],
                         "p.a": a[i], "p.b": b[i],
                         "top_rms_disp_pct": np.nan if status[i] == "unstable" else y[i],
                         "J1_ms": -y[i], "J2_pct": y[i], "J3_pct": y[i]})
    df = pd.DataFrame(rows)
    s = summarize(df, ["compensator.kind"])
    assert [g["label"] for g in s] == ["compensator.kind = none", "compensator.kind = adaptive"]
    done = df[(df["compensator.kind"] == "none") & (df["status"] == "ok")]["top_rms_disp_pct"]
    m = s[0]["metrics"]["top_rms_disp_pct"]
    assert m["median"] == np.median(done) and m["p5"] == np.percentile(done, 5)
    assert m["worst"] == done.max() and m["n"] == n - 1
    assert s[0]["counts"] == {"ok": n - 1, "limits exceeded": 0, "unstable": 1, "error": 0}
    assert s[0]["metrics"]["J1_ms"]["worst"] == -done.max()  # largest magnitude, sign kept
    # Spearman: without the unstable draw y is monotonic in a (rho = 1 exactly); the
    # unstable draw ranks above all, which scipy's own spearmanr on those ranks gives.
    r = drivers(df, ["compensator.kind"], ["p.a", "p.b"])
    ok = df[df["compensator.kind"] == "none"]
    ranked = np.where(ok["status"] == "unstable", 1e9, ok["top_rms_disp_pct"])
    for name in ("p.a", "p.b"):
        rho = next(x["rho"] for x in r[0]["ranking"] if x["parameter"] == name)
        assert rho == pytest.approx(stats.spearmanr(ok[name], ranked).statistic, abs=1e-12)
    assert r[0]["worst_draw"] == int(np.argmax(b))
    assert r[0]["ranking"][0]["parameter"] == "p.a"
    top = drivers(df[df["status"] == "ok"], ["compensator.kind"], ["p.a", "p.b"])[1]
    top = top["ranking"][0]
    assert top["parameter"] == "p.a" and top["rho"] == pytest.approx(1.0, abs=1e-12)
    assert top["worst_value"] == a[np.arange(n) != np.argmax(b)].max()


def test_the_example_spec_is_the_perturbed_hydraulic_study(ground_motions_dir):
    spec = load_spec(EXAMPLE)
    kinds = spec.grid["compensator.kind"]
    assert spec.sample.draws >= 20 and set(kinds) == {"none", "polynomial", "feedforward",
                                                      "adaptive"}
    assert len(spec.points) == spec.sample.draws * len(kinds)
    for key in ("actuator.hydraulic.bulk_modulus_pa", "actuator.hydraulic.valve_frequency_hz",
                "actuator.hydraulic.leakage_m3_s_pa", "actuator.seal_friction_n",
                "actuator.hydraulic.supply_pressure_pa", "cms.mass_kg"):
        assert key in spec.sampled
    cfg = spec.points[0].config
    assert cfg["rig"]["kind"] == "mujoco" and cfg["rig"]["end_stops"] is True
    assert cfg["actuator"]["model"] == "hydraulic" and cfg["motion"]["highpass_hz"] == 0.5
    assert "TCU068" in cfg["motion"]["file"]


def test_three_draws_of_the_example_with_each_compensator(tmp_path):
    data = tomllib.loads(EXAMPLE.read_text())
    data["sample"]["draws"] = 3
    # the embedded motion's first 0.5 s instead of the 90 s record: a smoke run
    data["base"]["motion"] = {"file": "", "duration_s": 0.5, "highpass_hz": 0.5}
    spec = write(tmp_path / "smoke.toml", tomli_w.dumps(data))
    logs = []
    report = run_sweep(spec, tmp_path / "out", workers=2, progress=False, log=logs.append)
    kinds = data["grid"]["compensator.kind"]
    assert report.ran == 3 * len(kinds) and report.counts["error"] == 0
    df = pd.read_parquet(report.results)
    assert list(df["draw"]) == [d for d in range(3) for _ in kinds]
    assert list(df["compensator.kind"]) == kinds * 3
    expected = load_spec(spec)
    for p, (_, row) in zip(expected.points, df.iterrows()):  # drawn in the parent: the table
        for key, value in p.overrides.items():  # holds exactly the draws of the spec
            assert row[key] == value
    per_draw = df.groupby("draw")["actuator.hydraulic.bulk_modulus_pa"].nunique()
    assert (per_draw == 1).all()  # each draw's plant runs with each compensator
    assert (report.out / "box_metrics.png").stat().st_size > 0
    assert report.maps == [report.out / "box_metrics.png"]  # no heatmap of random draws
    dist = json.loads(report.distribution.read_text())
    assert [g["label"] for g in dist["summary"]] == [f"compensator.kind = {k}" for k in kinds]
    assert {r["parameter"] for r in dist["drivers"]["top_rms_disp_pct"][0]["ranking"]} == set(
        expected.sampled)
    assert any("driver" in line for line in logs) and any("median" in line for line in logs)
