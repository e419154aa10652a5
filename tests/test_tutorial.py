"""docs/tutorial.md runs: every fenced ```python and ```sh block, in order, in one fresh
folder, on the embedded motion (a user's clone has no ground-motion records), as a new user
would type them. A block that fails fails the test, naming the block."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TUTORIAL = ROOT / "docs" / "tutorial.md"
BLOCK = re.compile(r"^```(python|sh)\n(.*?)^```$", re.S | re.M)


def blocks() -> list[tuple[str, str, int]]:
    """(language, code, line number) of every block the test runs."""
    text = TUTORIAL.read_text()
    return [(m.group(1), m.group(2), text[:m.start()].count("\n") + 1)
            for m in BLOCK.finditer(text)]


def test_the_tutorial_has_code_and_needs_no_shared_data():
    text = TUTORIAL.read_text()
    langs = [lang for lang, _, _ in blocks()]
    assert langs.count("python") >= 3 and langs.count("sh") >= 5
    assert "../shared" not in text and "ground_motions" not in text
    # every command of the tutorial's story is in it
    for command in ("sstt identify --file", "sstt plan", "sstt run", "sstt sweep",
                    "sstt design", "sstt replay", "sstt export-c"):
        assert command in text, command


def test_the_tutorial_runs_end_to_end(tmp_path):
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env.setdefault("MUJOCO_GL", "egl")
    for k, (lang, code, line) in enumerate(blocks()):
        if lang == "python":
            script = tmp_path / f".tutorial_block_{k}.py"
            script.write_text(code)
            cmd = [sys.executable, str(script)]
        else:
            cmd = ["bash", "-euo", "pipefail", "-c", code]
        p = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True,
                           timeout=120)
        if p.returncode != 0:
            pytest.fail(f"docs/tutorial.md line {line} ({lang} block) exited "
                        f"{p.returncode}:\n{code}\n--- stdout\n{p.stdout[-3000:]}\n"
                        f"--- stderr\n{p.stderr[-3000:]}")
    # what the tutorial said it makes is there
    for path in ("my_lab.toml", "id_test.csv", "identify/plant_fit.json", "plan/plan.md",
                 "plan/plan.png", "runs/first/report.md", "runs/first/recording.rrd",
                 "design/bode.png", "c_export"):
        assert (tmp_path / path).exists(), path


def test_the_api_examples_run(tmp_path):
    """docs/api.md's run in five lines and controller in ten run as written."""
    text = (ROOT / "docs" / "api.md").read_text()
    codes = re.findall(r"^```python\n(.*?)^```$", text, re.S | re.M)
    assert len(codes) == 2
    assert len(codes[0].strip().splitlines()) == 5
    assert len(codes[1].strip().splitlines()) <= 10
    for code in codes:
        script = tmp_path / "api_example.py"
        script.write_text(code + "\nassert result.summary['status'] in ('ok', 'limits exceeded')\n")
        p = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                           text=True, timeout=120)
        assert p.returncode == 0, p.stderr[-2000:]
