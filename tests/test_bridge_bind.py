"""Every server of the lab binds 127.0.0.1 unless told otherwise (issue 14, item 2).

The bound addresses are read from the kernel's own tables (``/proc/net/{tcp,udp}`` and
their IPv6 twins: local address and port of every socket), not from what the programs
print: the rig emulator (with the address ``sstt rig-emulator`` parses when no ``--bind``
is given, and with its own default), the host's UDP link, and ``sstt replay`` without a display (rerun's web viewer and gRPC server,
which listened on every interface before). A non-loopback address needs an explicit
``--bind`` and, for the bridge, a key or an explicit ``--no-auth``.
"""

import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from hardware_bridge.links import UdpTarget
from net_probe import PROC, bound
from sstt_mj.cli import main, parser

pytestmark = pytest.mark.skipif(not (PROC / "tcp").exists(),
                                reason="no /proc/net (not Linux): bound addresses unreadable")



def _free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_host_link_binds_loopback_by_default():
    a = parser().parse_args(["host", "--link", "udp", "--peer", "127.0.0.1:9"])
    assert a.bind == "127.0.0.1:0"
    link = UdpTarget(("127.0.0.1", 9))
    try:
        assert bound(link.address[1], "udp") == {"127.0.0.1"}
    finally:
        link.close()


def test_sstt_rig_emulator_binds_loopback_by_default():
    from hardware_bridge.emulator import RigEmulator
    from hardware_bridge.target import make_engine
    from sstt_mj.config import RunConfig

    a = parser().parse_args(["rig-emulator", "--peer", "127.0.0.1:9"])
    assert a.bind == "127.0.0.1" and a.port == 0
    engine = make_engine(RunConfig(), "twin")
    for emu in (RigEmulator(engine, ("127.0.0.1", 9), (a.bind, a.port)),  # as the CLI
                RigEmulator(engine, ("127.0.0.1", 9))):                   # the default
        try:
            assert bound(emu.address[1], "udp") == {"127.0.0.1"}
        finally:
            emu.close()


@pytest.mark.parametrize("argv, what", [
    (["rig-emulator", "--peer", "127.0.0.1:9", "--bind", "0.0.0.0"], "--bind 0.0.0.0"),
    (["host", "--link", "udp", "--peer", "127.0.0.1:9", "--bind", "0.0.0.0:0"],
     "--bind 0.0.0.0"),
])
def test_a_non_loopback_bind_needs_a_key_or_no_auth(argv, what, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("sstt: error: ") and what in err and "--auth-key" in err
    assert "Traceback" not in err


def test_a_short_or_missing_key_file_is_an_error(tmp_path, capsys):
    short = tmp_path / "short.key"
    short.write_bytes(b"abc\n")
    for path, why in ((short, "at least 16 bytes"), (tmp_path / "none.key", "cannot read")):
        assert main(["rig-emulator", "--peer", "127.0.0.1:9", "--auth-key", str(path)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("sstt: error: --auth-key: ") and str(path) in err and why in err


def _tiny_recording(path):
    import rerun as rr

    rec = rr.RecordingStream("sstt_bind_test")
    rec.save(str(path))
    rec.log("/info", rr.TextDocument("bind test"), static=True)
    rec.flush()
    rec.disconnect()
    return path


def test_sstt_replay_without_a_display_listens_on_loopback_only(tmp_path):
    pytest.importorskip("rerun")
    rrd = _tiny_recording(tmp_path / "recording.rrd")
    web, grpc = _free_tcp_port(), _free_tcp_port()
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    log = open(tmp_path / "replay.log", "w")
    proc = subprocess.Popen([sys.executable, "-m", "sstt_mj.cli", "replay", str(rrd),
                             "--port", str(web), "--grpc-port", str(grpc)],
                            stdout=log, stderr=subprocess.STDOUT, env=env,
                            start_new_session=True)
    try:
        t_end = time.monotonic() + 60
        while time.monotonic() < t_end and proc.poll() is None:
            if bound(web, "tcp") and bound(grpc, "tcp"):
                break
            time.sleep(0.2)
        log.flush()
        text = (tmp_path / "replay.log").read_text()
        assert bound(web, "tcp") == {"127.0.0.1"}, text
        assert bound(grpc, "tcp") == {"127.0.0.1"}, text
    finally:
        try:
            os.killpg(proc.pid, signal.SIGTERM)  # the group this test started: sstt, rerun
            proc.wait(15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(15)
        except ProcessLookupError:
            pass
        log.close()


def _processes_naming(text: str) -> list[int]:
    """The live processes whose command line holds ``text`` (from /proc)."""
    pids = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/cmdline", "rb") as fh:
                    cmd = fh.read().decode(errors="replace")
                with open(f"/proc/{d}/stat") as fh:
                    zombie = fh.read().rsplit(")", 1)[1].split()[0] == "Z"
            except OSError:
                continue
            if text in cmd and not zombie:
                pids.append(int(d))
    return pids


def test_sstt_replay_told_to_stop_leaves_no_viewer_behind(tmp_path):
    """SIGTERM to ``sstt replay`` alone (not its group: a lab's ``kill PID``) stops the
    viewer it started, rerun's binary included (it is a grandchild: ``python -m rerun``
    starts it); before, both were left serving."""
    pytest.importorskip("rerun")
    rrd = _tiny_recording(tmp_path / "recording.rrd")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.Popen([sys.executable, "-m", "sstt_mj.cli", "replay", str(rrd),
                             "--port", "0", "--grpc-port", "0"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                            start_new_session=True)
    try:
        t_end = time.monotonic() + 60
        while time.monotonic() < t_end and len(_processes_naming(str(rrd))) < 3:
            time.sleep(0.2)   # sstt, python -m rerun, rerun's binary
        assert len(_processes_naming(str(rrd))) >= 3, "the viewer did not start"
        proc.send_signal(signal.SIGTERM)
        proc.wait(20)
        t_end = time.monotonic() + 10
        while time.monotonic() < t_end and _processes_naming(str(rrd)):
            time.sleep(0.2)
        assert _processes_naming(str(rrd)) == [], "a viewer process outlived sstt replay"
    finally:
        for pid in _processes_naming(str(rrd)):   # never leave one behind, even failing
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_the_viewer_command_always_names_the_bind_address():
    from sstt_mj.outputs.replay import viewer_command

    for display in (True, False):
        cmd = viewer_command("r.rrd", display)
        assert cmd[cmd.index("--bind") + 1] == "127.0.0.1"
    cmd = viewer_command("r.rrd", False, "10.1.2.3", 8000, 8001)
    assert cmd[cmd.index("--bind") + 1] == "10.1.2.3" and "--serve-web" in cmd
    assert cmd[cmd.index("--web-viewer-port") + 1] == "8000"
    assert cmd[cmd.index("--port") + 1] == "8001"
