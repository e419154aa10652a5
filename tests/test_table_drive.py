"""The table's drive (table_drive.csv, histories.npz's table_displacement): its acceleration
integrated twice by an independent rule (scipy's trapezoid) gives its displacement, and on
the MuJoCo rig its displacement is the table LVDT's reading, sample for sample."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.integrate import cumulative_trapezoid  # noqa: E402

from sstt_mj import assemble  # noqa: E402
from sstt_mj.cli import main  # noqa: E402
from sstt_mj.config import RunConfig  # noqa: E402
from sstt_mj.outputs import files, table_drive  # noqa: E402

H = 0.25e-3
"""The paper case's physics step [s] (4 kHz)."""


@pytest.fixture(scope="module")
def twin_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("drive") / "run"
    assert main(["run", "--duration", "1", "--out", str(out), "--quiet",
                 "--no-recording"]) == 0
    return out


def test_the_csv_has_its_units_in_the_header_and_the_default_rate(twin_run):
    lines = (twin_run / table_drive.FILE).read_text().splitlines()
    assert lines[0] == "time_s,displacement_m,velocity_m_s,acceleration_m_s2"
    d = table_drive.read_csv(twin_run / table_drive.FILE)
    assert len(d["time_s"]) == 1001 and d["time_s"][0] == 0.0
    np.testing.assert_allclose(np.diff(d["time_s"]), 1e-3, rtol=1e-9)  # 1 kHz
    # histories.npz keeps the same drive at the structural steps (1 ms): the same numbers
    h = files.load_histories(twin_run)
    np.testing.assert_array_equal(h["table_displacement"], d["displacement_m"])
    np.testing.assert_array_equal(h["table_velocity"], d["velocity_m_s"])
    assert files.load_history_meta(twin_run)["arrays"]["table_displacement"]["unit"] == "m"


def test_the_arrays_of_histories_are_labelled(twin_run):
    """histories.npz's _meta table: every array with its unit, what it is, its time array
    (of its length) and, for a 2-D array, one label per column; readable without pickle."""
    import json

    with np.load(twin_run / files.HISTORIES) as data:
        meta = json.loads(str(data[files.META]))
        arrays = {k: data[k] for k in data.files if k != files.META}
    assert meta["schema"] == files.HISTORIES_SCHEMA and set(meta["arrays"]) == set(arrays)
    for name, row in meta["arrays"].items():
        assert row["unit"] and row["what"] and row["time"] in ("t", "t_fast"), name
        assert len(arrays[row["time"]]) == len(arrays[name]), name
        if arrays[name].ndim == 2:
            assert len(row["columns"]) == arrays[name].shape[1], name
    assert meta["arrays"]["u"]["columns"][:3] == ["floor 1 (experimental)",
                                                  "floor 2 (experimental)",
                                                  "floor 3 (computational)"]
    assert meta["arrays"]["command_fast"]["unit"].startswith("V")
    assert files.load_histories(twin_run).keys() == arrays.keys()
    assert "valve command (peak)" in (twin_run / "report.md").read_text()


def test_the_acceleration_integrated_twice_is_the_displacement(twin_run):
    """cumulative_trapezoid of the CSV's acceleration (1 kHz) against its velocity and
    displacement (the rig's semi-implicit Euler rule at 4 kHz). The two rules differ by
    known first-order terms: v_E = v_T + h/2 (a - a_0) and x_E = x_T + h/2 (v_E + v_T)
    - h/2 a_0 t (discrete identities of the two sums). Raw, the displacement differs by
    about h max|v| (7.5e-4 of its peak here); with those terms removed, what remains is the
    trapezoid's second-order error on the 1 kHz grid (measured 3.2e-8 m, 0.7 % of
    h max|v|). The bounds: 2e-3 of the peak raw, 5 % of h max|v| corrected; a sample shifted
    by one step or a wrong factor breaks both by far more."""
    d = table_drive.read_csv(twin_run / table_drive.FILE)
    t, x, v, a = (d[k] for k in table_drive.HEADER)
    vT = cumulative_trapezoid(a, t, initial=0.0)
    xT = cumulative_trapezoid(vT, t, initial=0.0)
    peak = np.max(np.abs(x))
    assert peak > 1e-3                                     # the table does move (m)
    assert np.max(np.abs(x - xT)) <= 2e-3 * peak
    lead = H * np.max(np.abs(v))
    assert np.max(np.abs(x - xT - H / 2 * (v + vT) + H / 2 * a[0] * t)) <= 0.05 * lead
    # the velocity: the record is linear between samples on the 1 kHz grid, so the
    # trapezoid is exact there and only round-off remains (measured 4e-17 m/s)
    assert np.max(np.abs(v - vT - H / 2 * (a - a[0]))) <= 1e-12 * np.max(np.abs(v))


def test_the_drive_is_the_mujoco_rigs_table_lvdt(tmp_path):
    """A 1 s MuJoCo run written at --drive-rate 4000 (every physics sample), against the
    table LVDT of the same run replayed by the dm_env environment (bit-for-bit the run:
    tests/test_env.py). The ideal table's acceleration is the command to ~1e-13 relative
    (sstt_mj/experimental/table.py), so the integrated positions agree to round-off
    (measured 4e-16 of the peak); 1e-12 relative allows the summation order only."""
    from sstt_mj.lab.environment import act, make_environment

    out = tmp_path / "mj"
    assert main(["run", "--rig", "mujoco", "--duration", "1", "--drive-rate", "4000",
                 "--out", str(out), "--quiet", "--no-recording"]) == 0
    x = table_drive.read_csv(out / table_drive.FILE)["displacement_m"]
    cfg = RunConfig.load(out / "config.toml")
    env = make_environment(cfg)
    rig = env.physics.stepped.loop.rig
    controller = assemble.build_loop(cfg, assemble.building_from(cfg)).controller
    controller.reset()
    ts = env.reset()
    lvdt = [rig.data.sensor("table_lvdt").data[0]]
    while not ts.last():
        ts = env.step(act(controller, ts.observation))
        lvdt.append(rig.data.sensor("table_lvdt").data[0])
    assert len(lvdt) == len(x) == 4001
    assert np.max(np.abs(np.array(lvdt) - x)) <= 1e-12 * np.max(np.abs(x))


def test_an_off_grid_rate_is_interpolated_and_a_bad_rate_refused(tmp_path, capsys):
    """300 Hz is not a whole number of 4 kHz samples: the drive is interpolated at j/300 s
    (linear between physics samples, so within the physics-rate values around it); 0 and
    more than the physics rate are refused before anything runs or is written."""
    x, v, a = table_drive.physics_rate_drive(np.sin(np.arange(4001) * H * 2 * np.pi), H)
    rows = table_drive.resample((x, v, a), H, 300.0)
    assert len(rows) == 301
    np.testing.assert_allclose(rows[:, 0], np.arange(301) / 300.0, rtol=0, atol=1e-15)
    # every third row (t = m / 100 s) falls on physics sample 40 m: its value exactly there
    # (to the round-off of the interpolation weights, 1e-12 of the peak)
    np.testing.assert_allclose(rows[::3, 1:], np.column_stack([x, v, a])[::40], rtol=0,
                               atol=1e-12 * np.max(np.abs(x)))
    between = rows[1::3, 1]                  # and in between, within its two neighbours
    k = np.floor(rows[1::3, 0] / H).astype(int)
    assert np.all((between - x[k]) * (between - x[k + 1]) <= 0)
    for rate in ("0", "5000"):
        out = tmp_path / f"r{rate}"
        assert main(["run", "--duration", "0.1", "--drive-rate", rate, "--out", str(out),
                     "--quiet"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("sstt: error: --drive-rate") and not out.exists()
