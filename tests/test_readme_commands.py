"""Every ``sstt`` command the README shows is one the command line accepts as written, and
the quick ones run as written.

The long commands (a 90 s MuJoCo run, a sweep, the force test, the rig FRF, an
identification) are parsed here and run by their own tests (test_coupling, test_sweep,
test_force_test, test_rig_frf, test_identification, test_bridge_e2e).
"""

import re
import shlex
from pathlib import Path

import pytest

from sstt_mj.cli import main, parser

README = Path(__file__).resolve().parents[1] / "README.md"
PLACEHOLDERS = {"PORT": "6000", "REC.csv": "rec.csv"}


def readme_commands() -> list[str]:
    """The ``sstt ...`` lines inside the README's code blocks, comments removed."""
    text = README.read_text()
    out = []
    for block in re.findall(r"```[a-z]*\n(.*?)```", text, flags=re.S):
        for line in block.splitlines():
            line = line.strip().removeprefix("$ ")
            if line.startswith("sstt "):
                line = line.split(" #")[0].strip()
                for key, value in PLACEHOLDERS.items():
                    line = line.replace(key, value)
                out.append(line)
    return out


def test_the_readme_shows_commands():
    commands = readme_commands()
    assert len(commands) >= 15 and "sstt run" in commands


@pytest.mark.parametrize("command", readme_commands())
def test_the_parser_accepts_every_readme_command(command):
    argv = shlex.split(command)[1:]
    try:
        args = parser().parse_args(argv)
    except SystemExit as exc:      # --help prints and exits 0; a bad option exits 2
        assert exc.code == 0, command
        return
    assert callable(args.func)


def test_the_quick_readme_commands_run_as_written(tmp_path, monkeypatch, capsys):
    """``make demo``'s run, then the README's commands on its folder."""
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--out", "runs/demo", "--quiet"]) == 0
    shown = readme_commands()
    for command in ("sstt replay --print runs/demo", "sstt run --config runs/demo/config.toml",
                    "sstt design"):
        assert command in shown, command
        argv = shlex.split(command)[1:]
        if argv[0] == "run":
            argv += ["--quiet", "--no-recording"]   # keep the test short; same run
        assert main(argv) == 0, command
    out = capsys.readouterr().out
    assert "recording.rrd" in out or "runs/demo" in out
