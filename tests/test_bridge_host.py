"""The host runtime against the in-process target: exactness, safety, e-stop, the cycle log.

Exact checks only (the runs are unpaced unless timing is the point): the host loop is
``CouplingLoop`` split at the target link, so against the same rig it must reproduce
``sstt_mj.assemble.run`` to the bit; every limit must end the test in the safe state
without one out-of-limit message leaving the host (checked on every message of every test).
"""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from hardware_bridge.cyclelog import read_log
from hardware_bridge.host import run_config
from hardware_bridge.protocol import Cmd, Status
from hardware_bridge.links import InProcessTarget
from hardware_bridge.safety import SafetyLimits, outgoing_violations
from hardware_bridge.target import make_engine
from sstt_mj.config import RunConfig
from sstt_mj.assemble import run

DT = 1e-3
CFG = RunConfig().replace(motion={"duration_s": 3.0, "pga_of": "record"})
WIDE = SafetyLimits(stroke_m=1.0)
"""The paper case on the embedded motion needs ~264 mm of stroke in its first 3 s (README:
the stroke demand exceeds the 911D's +-78 mm); the twin has no end stops, so runs that must
complete widen the stroke limit. Every other limit is the default."""


class CommandRecorder:
    """The rig with every valve command it is stepped with recorded (what the valve saw)."""

    def __init__(self, rig, commands):
        self.rig, self.commands = rig, commands

    def step(self, command, table_accel):
        self.commands.append(command)
        self.rig.step(command, table_accel)

    def __getattr__(self, name):
        return getattr(self.rig, name)


def _rig(limits, cfg=CFG, stroke=1.0):
    sent, commands = [], []
    eng = make_engine(cfg, "twin", limits=limits, stroke_limit_m=stroke)
    eng.force_loop.rig = CommandRecorder(eng.rig, commands)
    return InProcessTarget(eng, on_send=sent.append), sent, commands


def _assert_nothing_out_of_limits(sent, commands, limits):
    assert sent, "nothing was sent"
    assert outgoing_violations(sent, limits, DT) == []
    h = 1.0 / 4000.0
    prev = 0.0
    for u in commands:  # every valve command the target applied
        assert limits.check_command(u, prev, h) is None
        prev = u


def test_in_process_host_reproduces_the_simulation_to_the_bit(tmp_path):
    ref = run(CFG).histories
    rig, sent, commands = _rig(WIDE)
    res = run_config(CFG, rig, limits=WIDE, paced=False, log_path=tmp_path / "c.log")
    assert res.completed and res.steps == 3000, res.message
    assert np.array_equal(res.top_disp, ref.u[:, -1])
    assert np.array_equal(res.achieved_force, ref.achieved_force)
    assert np.array_equal(res.stroke, ref.stroke)
    # the whole record of the structural side is the coupling loop's (StructuralSteps)
    for name in ("u", "v", "a_abs", "base_shear", "reference_force", "achieved_force",
                 "separation_accel", "computational_base_accel", "table_accel", "command"):
        assert np.array_equal(getattr(res.histories, name), getattr(ref, name)), name
    _assert_nothing_out_of_limits(sent, commands, WIDE)
    assert sent[-1].flags & Cmd.STOP and sent[-2].reference == 0.0  # ramped, then STOP
    _, cols, info = read_log(tmp_path / "c.log")
    assert info["records"] == len(sent) - 1 and info["torn_tail_bytes"] == 0
    assert np.array_equal(cols["cycle"], np.arange(info["records"]))


@pytest.mark.parametrize("limit, what", [
    ({"force_n": 200.0}, "reference force"),
    ({"force_rate_n_per_s": 2.0e3}, "reference force rate"),
    ({"table_accel_m_s2": 2.0}, "table acceleration"),
])
def test_an_outgoing_limit_sends_the_host_to_its_safe_state_before_sending(limit, what):
    lim = SafetyLimits(**{"stroke_m": 1.0, **limit})
    rig, sent, commands = _rig(lim)
    res = run_config(CFG, rig, limits=lim, paced=False, ramp_s=0.05)
    assert not res.completed and res.state == "stopped"
    assert what in res.message and "(not sent)" in res.message and "ramped" in res.message
    _assert_nothing_out_of_limits(sent, commands, lim)
    assert sent[-1].flags & Cmd.STOP and sent[-2].reference == 0.0


def test_the_stroke_limit_ends_the_test_safely():
    rig, sent, commands = _rig(SafetyLimits(), stroke=0.078)
    res = run_config(CFG, rig, limits=SafetyLimits(), paced=False)
    assert not res.completed and "stroke" in res.message, res.message
    assert np.nanmax(np.abs(res.stroke)) <= 0.078
    _assert_nothing_out_of_limits(sent, commands, SafetyLimits())


def test_the_target_refuses_a_valve_command_beyond_its_limit():
    target_limits = SafetyLimits(stroke_m=1.0, command_v=20.0)
    rig, sent, commands = _rig(target_limits)
    res = run_config(CFG, rig, limits=WIDE, paced=False)
    assert not res.completed and "the target reports a limit" in res.message, res.message
    assert rig.engine.status & Status.STOPPED and "refused" in rig.engine.reason
    assert commands[-1] == 0.0  # the target ramped its valve command to zero
    _assert_nothing_out_of_limits(sent, commands, target_limits)


@pytest.mark.parametrize("how", ["method", "SIGINT"])
def test_emergency_stop(how):
    rig, sent, commands = _rig(WIDE)
    from hardware_bridge.host import HostRuntime
    from hardware_bridge.target import build_parts
    from sstt_mj.assemble import physics_samples, prepare_motion

    _, _, comp, S, dt = build_parts(CFG, "twin")
    host = HostRuntime(rig, comp, S, dt, limits=WIDE, paced=False)

    def at(cycle):
        if cycle == 500:
            if how == "method":
                host.emergency_stop("test button")
            else:
                os.kill(os.getpid(), signal.SIGINT)

    host.on_cycle = at
    before = signal.getsignal(signal.SIGINT)   # SIG_IGN when pytest was started in the
    res = host.run(physics_samples(prepare_motion(CFG)[0], dt, S))   # background
    assert res.state == "e-stopped" and res.steps == 500, res.message
    assert ("test button" if how == "method" else "SIGINT") in res.message
    assert sent[-1].flags & Cmd.ESTOP and rig.engine.status & Status.ESTOP
    assert signal.getsignal(signal.SIGINT) is before  # restored
    _assert_nothing_out_of_limits(sent, commands, WIDE)


def test_a_killed_host_leaves_its_log_readable_up_to_the_last_block(tmp_path):
    log = tmp_path / "killed.log"
    proc = subprocess.Popen([sys.executable, "-m", "sstt_mj.cli", "host",
                             "--rig", "inprocess", "--duration", "30", "--stroke-limit", "1",
                             "--log", str(log), "--block", "100"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        t_end = time.monotonic() + 60
        while time.monotonic() < t_end and (not log.exists() or log.stat().st_size < 60_000):
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=30)
    header, cols, info = read_log(log)
    assert info["records"] >= 400 and info["records"] % 100 == 0
    assert info["torn_tail_bytes"] == 0
    assert np.array_equal(cols["cycle"], np.arange(info["records"]))
    assert header["block_cycles"] == 100 and np.all(cols["state"] == 0)
    assert np.all(np.isfinite(cols["force_n"]))
