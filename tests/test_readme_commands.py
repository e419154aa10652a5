"""Every command the README shows works as written: the README's list is this test's input.

Each code block of the README that shows ``sstt ...`` or ``make ...`` lines is preceded by an
HTML comment (invisible on the rendered page) that repeats each of its commands with a tag:

    <!-- commands (tests/test_readme_commands.py ...):
    sstt run                       # run
    sstt replay runs/demo          # probe: what is checked
    sstt render runs/demo          # slow: why
    -->

``run``: executed as written (``sstt.cli.main``, in-process) in a fresh folder laid out like a
clone (its ``examples/``), after ``make demo``'s own ``sstt`` line from the Makefile;
``records``: the same, with ``$SSTT_RECORDS`` at the real records (skipped, saying why, when
they are absent); ``help``: a ``--help`` command, run as written; ``probe``: started as a
process, checked to listen on 127.0.0.1 only (the kernel's socket table), stopped; ``slow``:
run as written under ``-m slow`` (``make test-all``); ``excluded``: not run, for the reason
given. A command in a block without its tag, or a tag without its command, fails here, so the
two cannot drift apart.
"""

from __future__ import annotations

import os
import re
import select
import shlex
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from net_probe import PROC, bound
from sstt_mj.cli import main, parser

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
MAKEFILE = ROOT / "Makefile"
TAGS = ("run", "records", "help", "probe", "slow", "excluded")
NEEDS_REASON = ("probe", "slow", "excluded")
PLACEHOLDERS = {"PORT": "6000", "REC.csv": "rec.csv"}
BLOCK = re.compile(r"```[a-z]*\n(.*?)```", re.S)


def _command(line: str) -> str | None:
    """The ``sstt``/``make`` command of a code-block line (prompt and comment removed)."""
    line = line.strip().removeprefix("$ ")
    if not line.startswith(("sstt ", "make ")):
        return None
    return line.split(" #")[0].strip()


def readme_blocks() -> list[tuple[list[str], dict[str, tuple[str, str]] | None]]:
    """Per code block with commands: its commands and the tags of the comment before it
    (``{command: (tag, reason)}``, None when there is no such comment)."""
    text = README.read_text()
    out = []
    for block in BLOCK.finditer(text):
        commands = [c for c in map(_command, block.group(1).splitlines()) if c]
        if not commands:
            continue
        before = text[:block.start()]
        tags = None
        if before.endswith("-->\n") and "<!-- commands" in before:
            comment = before[before.rindex("<!-- commands"):-len("-->\n")]
            assert "-->" not in comment, f"a comment before {commands} is not closed"
            tags = {}
            for line in comment.splitlines()[1:]:
                command, _, tag = line.partition(" #")
                name, _, reason = tag.strip().partition(":")
                tags[command.strip()] = (name.strip(), reason.strip())
        out.append((commands, tags))
    return out


def tagged_commands() -> list[tuple[str, str, str]]:
    """``(command, tag, reason)`` of every README command (placeholders filled in)."""
    out = []
    for commands, tags in readme_blocks():
        for c in commands:
            tag, reason = (tags or {}).get(c, ("untagged", ""))
            for key, value in PLACEHOLDERS.items():
                c = c.replace(key, value)
            out.append((c, tag, reason))
    return out


def test_every_readme_command_is_tagged_and_every_tag_is_shown():
    blocks = readme_blocks()
    assert sum(len(c) for c, _ in blocks) >= 25
    for commands, tags in blocks:
        assert tags is not None, f"no <!-- commands ... --> comment before {commands}"
        assert sorted(tags) == sorted(set(commands)) and len(commands) == len(set(commands)), \
            f"the comment's commands {sorted(tags)} are not the block's {commands}"
        for command, (tag, reason) in tags.items():
            assert tag in TAGS, f"{command}: tag {tag!r} is not one of {TAGS}"
            assert reason or tag not in NEEDS_REASON, f"{command}: '{tag}' needs a reason"
    shown = [c for c, _, _ in tagged_commands()]
    assert "sstt run" in shown and "make demo" in shown
    assert "sstt run --motion RSN1505_CHICHI_TCU068-E.AT2 --pga 0.5" in shown


@pytest.mark.parametrize("command", [c for c, _, _ in tagged_commands() if c.startswith("sstt ")])
def test_the_parser_accepts_every_readme_command(command):
    argv = shlex.split(command)[1:]
    try:
        args = parser().parse_args(argv)
    except SystemExit as exc:      # --help/--version print and exit 0; a bad option exits 2
        assert exc.code == 0, command
        return
    assert callable(args.func)


def make_recipe(target: str) -> list[list[str]]:
    """The ``sstt`` command lines of a Makefile target's recipe, as argv after ``sstt``."""
    text = MAKEFILE.read_text()
    recipe = re.search(rf"^{target}:[^\n]*\n((?:\t[^\n]*\n)+)", text, re.M)
    assert recipe, f"Makefile has no target {target}"
    out = []
    for line in recipe.group(1).splitlines():
        argv = shlex.split(line.strip())
        if argv and argv[0] == "$(BIN)/sstt":
            out.append(argv[1:])
    return out


def run_as_written(argv: list[str], capsys) -> tuple[int, str]:
    """``sstt ARGV`` in-process: its exit code (``--help``/``--version`` exit 0) and stderr."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().err


@pytest.fixture(scope="module")
def clone(tmp_path_factory) -> Path:
    """A folder laid out like a fresh clone (its ``examples/``), where ``make demo``'s own
    ``sstt`` line has run (``runs/demo``, which the README's later commands use)."""
    folder = tmp_path_factory.mktemp("clone")
    (folder / "examples").symlink_to(ROOT / "examples")
    here = Path.cwd()
    os.chdir(folder)
    try:
        demo = make_recipe("demo")
        assert demo == [["run", "--out", "runs/demo", "--overwrite"]], demo
        for argv in demo:
            assert main(argv) == 0, argv
    finally:
        os.chdir(here)
    assert (folder / "runs" / "demo" / "recording.rrd").is_file()
    return folder


def _executed(tags):
    return [pytest.param(c, t, marks=[pytest.mark.slow] if t == "slow" else [], id=c)
            for c, t, _ in tagged_commands() if t in tags and c.startswith("sstt ")]


@pytest.mark.parametrize("command, tag", _executed(("run", "records", "help", "slow")))
def test_the_readme_command_runs_as_written(command, tag, clone, monkeypatch, capsys, request):
    monkeypatch.chdir(clone)
    monkeypatch.delenv("SSTT_RECORDS", raising=False)
    if tag == "records" or ".AT2" in command:
        monkeypatch.setenv("SSTT_RECORDS", str(request.getfixturevalue("ground_motions_dir")))
    code, err = run_as_written(shlex.split(command)[1:], capsys)
    assert code == 0 and "sstt: error" not in err, f"{command}: exit {code}\n{err[-2000:]}"


def test_make_demo_says_where_sstt_is():
    recipe = re.search(r"^demo:[^\n]*\n((?:\t[^\n]*\n)+)", MAKEFILE.read_text(), re.M).group(1)
    assert "sstt is in $(BIN): run $(BIN)/sstt or \\`source $(BIN)/activate\\`" in recipe
    readme = README.read_text()
    assert "`.venv/bin/sstt`" in readme and "source .venv/bin/activate" in readme


# --- start, probe, stop ----------------------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.skipif(not (PROC / "tcp").exists(), reason="no /proc/net (not Linux)")
@pytest.mark.parametrize("command", [c for c, t, _ in tagged_commands() if t == "probe"])
def test_the_readme_server_listens_on_loopback(command, clone, tmp_path):
    """Started as written (``sstt replay`` with two free ports added, so that it cannot meet
    another server on its defaults), checked in the kernel's table, stopped."""
    argv = shlex.split(command)[1:]
    ports = {}
    if argv[0] == "replay":
        pytest.importorskip("rerun")
        ports = {"tcp": [_free_port(), _free_port()]}
        argv += ["--port", str(ports["tcp"][0]), "--grpc-port", str(ports["tcp"][1])]
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.Popen([sys.executable, "-u", "-m", "sstt_mj.cli", *argv], cwd=clone,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env, start_new_session=True)
    said = ""
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if select.select([proc.stdout], [], [], 0.2)[0]:
                said += proc.stdout.readline()
            found = re.search(r"listening on 127\.0\.0\.1:(\d+)", said)
            if argv[0] == "rig-emulator" and found:
                ports = {"udp": [int(found.group(1))]}
            if ports and all(bound(p, proto) for proto, ps in ports.items() for p in ps):
                break
        assert ports, f"{command}: no address printed\n{said}"
        for proto, ps in ports.items():
            for p in ps:
                assert bound(p, proto) == {"127.0.0.1"}, f"{command}: {proto} {p}\n{said}"
    finally:
        try:
            os.killpg(proc.pid, signal.SIGTERM)     # the group this test started
            proc.wait(15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(15)
        except ProcessLookupError:
            pass
        proc.stdout.close()
