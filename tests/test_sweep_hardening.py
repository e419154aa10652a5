"""Sweeps that isolate failures: a killed worker costs only its point (run once more), no
worker outlives a killed sweep, a damaged part file is set aside, a huge grid is refused
before it is built, and the exit code counts every status."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from sstt_mj.cli.sweep import cmd_sweep
from sstt_mj.outputs.status import EXIT_ERROR, EXIT_OK, EXIT_STRICT, EXIT_UNSTABLE
from sstt_mj.sweep.pool import WorkerDied, WorkerPool
from sstt_mj.sweep.runner import exit_code, load_spec, run_sweep
from sweep_helpers import args, write

QUIET = dict(progress=False, log=lambda *_: None)




THREE = """
[base]
motion = { duration_s = 1.0 }
[grid]
"cms.mass_kg" = [120.0, 140.0, 160.0]
"""


def test_the_pool_reruns_a_task_whose_worker_died_once_and_gives_up_the_second_time():
    killed = []

    def on_start(key, pid):  # SIGKILL the worker just handed the task
        if key == "always" or (key == "once" and key not in killed):
            killed.append(key)
            os.kill(pid, signal.SIGKILL)

    deaths = []
    # a task of 0.3 s: the kill lands while it runs (an instant task could finish first,
    # and the death would then be charged to the worker's next task)
    pool = WorkerPool("time:sleep", 2, retries=1, on_start=on_start,
                      on_death=lambda *a: deaths.append(a))
    out = {key: (ok, value) for key, ok, value in
           pool.run([(k, (0.3,)) for k in ("once", "always", "a", "b", "c")])}
    assert sorted(killed) == ["always", "always", "once"]
    assert sorted(deaths) == [("always", "killed by SIGKILL", False),
                              ("always", "killed by SIGKILL", True),
                              ("once", "killed by SIGKILL", True)]
    assert all(out[k] == (True, None) for k in ("once", "a", "b", "c"))
    assert not out["always"][0] and isinstance(out["always"][1], WorkerDied)
    assert "died 2 times" in str(out["always"][1])


def test_a_killed_worker_costs_only_its_point_which_runs_once_more(tmp_path):
    spec = load_spec(write(tmp_path / "three.toml", THREE))
    victim = spec.points[1].point_id
    killed = []

    def on_start(point_id, worker_pid):
        if point_id == victim and not killed:
            killed.append(point_id)
            os.kill(worker_pid, signal.SIGKILL)

    logs = []
    report = run_sweep(tmp_path / "three.toml", tmp_path / "out", workers=2, progress=False,
                       log=logs.append, on_start=on_start)
    assert killed == [victim] and report.ran == 3 and report.counts["error"] == 0
    df = pd.read_parquet(report.results).set_index("point_id")
    assert df["status"].isin(["ok", "limits exceeded"]).all()
    assert df.loc[victim, "attempts"] == 2 and (df.drop(victim)["attempts"] == 1).all()
    assert sum("died (killed by SIGKILL); running it once more" in line for line in logs) == 1
    assert report.exit_code() == EXIT_OK
    third = spec.points[2].point_id

    # A truncated part file (a full disk, a half copy) is set aside and its point re-run.
    part = tmp_path / "out" / "parts" / f"{third}.parquet"
    data = part.read_bytes()
    part.write_bytes(data[: len(data) // 2])
    logs.clear()
    again = run_sweep(tmp_path / "three.toml", tmp_path / "out", workers=1, progress=False,
                      log=logs.append)
    assert again.ran == 1 and again.skipped == 2
    assert again.set_aside == [tmp_path / "out" / "parts" / "damaged" / f"{third}.parquet"]
    assert again.set_aside[0].read_bytes() == data[: len(data) // 2]
    assert any("is damaged" in line and str(part) in line for line in logs)
    df = pd.read_parquet(again.results).set_index("point_id")
    assert df.loc[third, "status"] in ("ok", "limits exceeded") and len(df) == 3


def _children(pid: int) -> set[int]:
    out = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out |= {int(c) for c in (task / "children").read_text().split()}
        except OSError:
            pass
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_killing_the_sweep_leaves_no_worker_behind(tmp_path):
    spec = write(tmp_path / "six.toml", """
[base]
motion = { duration_s = 4.0 }
[grid]
"cms.mass_kg" = [110.0, 120.0, 130.0, 140.0, 150.0, 160.0]
""")
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "sstt_mj.cli", "sweep", str(spec), "--out",
                             str(out), "--workers", "1", "--quiet"],
                            start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not list((out / "parts").glob("*.parquet")):  # the workers are busy now
            assert proc.poll() is None and time.monotonic() < deadline, "no part file"
            time.sleep(0.02)
        workers = _children(proc.pid)
        assert workers, "no worker"  # the worker (and multiprocessing's resource tracker)
        os.kill(proc.pid, signal.SIGKILL)  # the parent only, not its process group
        proc.wait()
        deadline = time.monotonic() + 10  # PR_SET_PDEATHSIG is immediate; watchdog 0.5 s
        while any(_alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not [w for w in workers if _alive(w)], "orphaned workers"
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # whatever is left of what this test started
        except ProcessLookupError:
            pass
        proc.wait()


def test_a_huge_grid_is_counted_at_once_and_needs_yes(tmp_path, capsys):
    axis = ", ".join(f"{100.0 + k}" for k in range(100))
    body = (f'[grid]\n"cms.mass_kg" = [{axis}]\n"cms.stroke_limit_m" = '
            f'[{", ".join(f"{0.05 + k * 1e-3:.3f}" for k in range(100))}]\n'
            f'"actuator.added_delay_s" = [{", ".join(f"{k * 1e-4:.4f}" for k in range(100))}]\n')
    spec = write(tmp_path / "million.toml", body)
    t0 = time.perf_counter()
    assert cmd_sweep(args(spec, tmp_path / "out")) == 2
    assert time.perf_counter() - t0 < 5.0  # counted, not built (building takes minutes)
    captured = capsys.readouterr()
    assert "1000000 points (grid 100 x 100 x 100)" in captured.out
    assert "sstt: error:" in captured.err and "--yes" in captured.err and str(spec) in captured.err
    assert not (tmp_path / "out").exists()
    # With --yes the count passes and the points are built: here the first one is refused.
    bad = write(tmp_path / "bad.toml", body.replace("[100.0,", "[-1.0,"))
    assert cmd_sweep(args(bad, tmp_path / "out", "--yes")) == 2
    err = capsys.readouterr().err
    assert "[grid] point 1" in err and "cms.mass_kg" in err and "--yes" not in err


def test_exit_codes_count_every_status(tmp_path, capsys):
    counts = dict.fromkeys(("ok", "limits exceeded", "unstable", "error"), 0)
    assert exit_code({**counts, "ok": 3}) == EXIT_OK
    assert exit_code({**counts, "ok": 1, "limits exceeded": 2}) == EXIT_OK
    assert exit_code({**counts, "limits exceeded": 2}, strict=True) == EXIT_STRICT
    assert exit_code({**counts, "unstable": 1}) == EXIT_OK
    assert exit_code({**counts, "unstable": 1, "limits exceeded": 1}, strict=True) == EXIT_UNSTABLE
    assert exit_code({**counts, "error": 1, "unstable": 1}, strict=True) == EXIT_ERROR
    assert exit_code({**counts, "error": 1}) == EXIT_ERROR

    # The command: a record that exists but is not a record fails its point at run time.
    write(tmp_path / "junk.AT2", "not a ground motion\n")
    spec = write(tmp_path / "mixed.toml", """
[base]
motion = { duration_s = 1.0 }
[[points]]
"cms.mass_kg" = 140.0
[[points]]
"motion.file" = "junk.AT2"
""")
    assert cmd_sweep(args(spec, tmp_path / "out", "--workers", "1")) == EXIT_ERROR
    captured = capsys.readouterr()
    assert "error 1" in captured.out and "exit 2" in captured.err
    df = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert df["status"].iloc[0] in ("ok", "limits exceeded")
    assert df["status"].iloc[1] == "error" and "junk.AT2" in df["error"].iloc[1]
