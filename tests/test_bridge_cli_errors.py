"""The bridge's limits follow the configuration; bad bridge inputs are ``sstt: error``s.

* the host's safety limits are the configured stroke (``cms.stroke_limit_m``) and force
  capacity (``actuator.force_capacity_n``), not the paper's 78 mm and 24.5 kN; a
  ``--stroke-limit 0`` is refused, not replaced by 78 mm;
* malformed controller files (not JSON, not a table, missing or mistyped fields, made for
  1 kHz on the 4 kHz rig) give ``sstt: error: --controller: <file> ...`` from
  ``rig-emulator`` and ``export-c``, never a traceback;
* an authenticated session (both ends with the key) reproduces the in-process run to the
  bit: the tag changes no arithmetic.
"""

import json
import threading

import numpy as np
import pytest

from controllers.force_controller import ForceController
from controllers.realization import StateSpaceFilter
from hardware_bridge.emulator import RigEmulator
from hardware_bridge.host import run_config
from hardware_bridge.links import InProcessTarget, UdpTarget
from hardware_bridge.safety import SafetyLimits, limits_for
from hardware_bridge.target import build_parts, make_engine
from sstt_mj.assemble import run
from sstt_mj.cli import main
from sstt_mj.config import RunConfig

CFG = RunConfig().replace(motion={"duration_s": 1.0, "pga_of": "record"})


def test_limits_follow_the_configured_stroke_and_force():
    cfg = CFG.replace(cms={"stroke_limit_m": 0.05}, actuator={"force_capacity_n": 8000.0})
    lim = limits_for(cfg)
    assert (lim.stroke_m, lim.force_n) == (0.05, 8000.0)
    assert limits_for(cfg, stroke_m=0.2).stroke_m == 0.2
    assert limits_for(RunConfig()) == SafetyLimits()  # the paper's rig: its defaults


@pytest.mark.parametrize("section, value, what", [
    ("cms", {"stroke_limit_m": 0.004}, "beyond the limit 4 mm"),
    ("actuator", {"force_capacity_n": 10.0}, "beyond the limit 10 N"),
])
def test_the_host_stops_at_the_configured_limits(section, value, what):
    # the first second of the paper case needs 10.7 mm of stroke and 27 N of reference
    # (measured: sstt_mj.assemble.run); the paper's 78 mm and 24.5 kN let it complete
    cfg = CFG.replace(**{section: value})
    link = InProcessTarget(make_engine(cfg, "twin", stroke_limit_m=1.0))
    res = run_config(cfg, link, paced=False, ramp_s=0.02)
    assert not res.completed and what in res.message, res.message


def test_stroke_limit_zero_is_refused(capsys):
    assert main(["host", "--stroke-limit", "0", "--duration", "0.1", "--no-pace"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sstt: error: --stroke-limit") and "> 0" in err


def _controller_files(tmp_path):
    paper = build_parts(RunConfig(), "twin")[1]
    d = json.loads(paper.save(tmp_path / "good.json").read_text())
    f = paper.filt
    slow = ForceController(StateSpaceFilter(f.A, f.B, f.C, f.D, 1000.0), None, "made for 1 kHz")
    files = {"not_json.json": "{", "a_list.json": "[1, 2]",
             "missing.json": json.dumps({k: v for k, v in d.items() if k != "A"}),
             "mistyped.json": json.dumps({**d, "A": "x"}),
             "nan.json": json.dumps({**d, "D": float("nan")})}
    out = {}
    for name, text in files.items():
        (tmp_path / name).write_text(text)
        out[name] = tmp_path / name
    out["slow.json"] = slow.save(tmp_path / "slow.json")
    return out


@pytest.mark.parametrize("command", ["rig-emulator", "export-c"])
def test_malformed_controller_files_are_errors(tmp_path, capsys, command):
    for name, path in _controller_files(tmp_path).items():
        if command == "rig-emulator":
            argv = ["rig-emulator", "--peer", "127.0.0.1:9", "--rig", "twin",
                    "--idle-timeout", "0.5", "--controller", str(path)]
        elif name == "slow.json":
            continue  # export-c writes a controller at its own rate: nothing to refuse
        else:
            argv = ["export-c", "--controller", str(path), "--out", str(tmp_path / "c")]
        code = main(argv)
        captured = capsys.readouterr()
        assert code == 2, (name, captured)
        assert captured.err.startswith("sstt: error: --controller"), (name, captured.err)
        assert name in captured.err and "Traceback" not in captured.err, captured.err
        if name == "slow.json":
            assert "1000 Hz" in captured.err and "4000 Hz" in captured.err


def test_an_authenticated_session_reproduces_the_in_process_run():
    key = b"0123456789abcdef0123456789abcdef"
    cfg = RunConfig().replace(motion={"duration_s": 0.5, "pga_of": "record"})
    wide = SafetyLimits(stroke_m=1.0)
    link = UdpTarget(("127.0.0.1", 9), key=key)
    emu = RigEmulator(make_engine(cfg, "twin", stroke_limit_m=1.0), link.address,
                      dt=cfg.integration.dt_s, watchdog_s=2.0, linger_s=0.05, pace=False,
                      log=lambda m: None, key=key)
    link.set_peer(emu.address)
    th = threading.Thread(target=emu.serve, daemon=True)
    th.start()
    try:
        res = run_config(cfg, link, limits=wide, paced=False, sample_timeout_s=1.0)
    finally:
        th.join(5)
        link.close()
        emu.close()
    ref = run(cfg).histories
    assert res.completed, res.message
    assert np.array_equal(res.top_disp, ref.u[:, -1])
    assert np.array_equal(res.achieved_force, ref.achieved_force)
    assert emu.counts["auth"] == 0 and link.counts["auth"] == 0
