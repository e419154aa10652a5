"""The rig emulator's target always honours a stop, and acts on nothing else it should not.

Regression tests of issue 14 ("the rig emulator's target can be made to ignore E-STOP and
STOP"), each against a :class:`~hardware_bridge.emulator.RigEmulator` served in a thread
of this process (twin rig, unpaced) and a raw UDP socket as its peer, so the test sees
exactly which valve commands and table targets reached the rig (:class:`Recorder`):

* a valid STEP with sequence number 2^32 - 1 is refused (not adopted): later steps run
  and a STOP reusing their number acts;
* STOP and E-STOP reusing the last sequence number act;
* datagrams the target does not act on (old, duplicated, jumped, RESET while running) do
  not feed its watchdog: it fires while they keep coming;
* a RESET while running is refused (the valve command is not stepped to zero);
* a table target of 1e6 m/s^2, inf or NaN, or a NaN reference, is not applied: the
  target ramps the command to zero and stops with LIMIT;
* with a shared key only tagged datagrams act; a short fuzz run (junk, corrupted,
  foreign, untagged, wrongly tagged, duplicated, old, jumped datagrams) acts on none, and
  a STOP is honoured after it.
"""

import math
import os
import random
import socket
import threading
import time

import numpy as np
import pytest

from hardware_bridge import protocol as P
from hardware_bridge.emulator import (EXIT_ESTOP, EXIT_LIMIT, EXIT_OK, EXIT_WATCHDOG,
                                      SEQ_WINDOW, RigEmulator)
from hardware_bridge.target import make_engine
from sstt_mj.config import RunConfig

CFG = RunConfig().replace(motion={"duration_s": 1.0, "pga_of": "record"})
S = 4
DT = 1e-3
KEY = b"k" * 32


class Recorder:
    """The rig with every (valve command, table target) it is stepped with recorded."""

    def __init__(self, rig, applied):
        self.rig, self.applied = rig, applied

    def step(self, command, table_accel):
        self.applied.append((command, table_accel))
        self.rig.step(command, table_accel)

    def __getattr__(self, name):
        return getattr(self.rig, name)


class Session:
    """An emulator in a thread and a peer socket talking to it."""

    def __init__(self, watchdog_s=5.0, key=None):
        self.engine = make_engine(CFG, "twin", stroke_limit_m=1.0)
        self.applied = []
        self.engine.force_loop.rig = Recorder(self.engine.rig, self.applied)
        self.peer = _udp()
        self.key = key
        self.emu = RigEmulator(self.engine, self.peer.getsockname(), dt=DT,
                               watchdog_s=watchdog_s, linger_s=0.05, idle_timeout_s=10.0,
                               max_run_s=60.0, pace=False, log=lambda m: None, key=key)
        self.code = None
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        self.code = self.emu.serve()

    def send(self, mtype, seq, payload=(), flags=P.Cmd.RUN, key="session", sock=None):
        key = self.key if key == "session" else key
        (sock or self.peer).sendto(P.encode(mtype, seq, payload, flags=flags, key=key),
                                   self.emu.address)

    def reply(self, timeout=2.0):
        self.peer.settimeout(timeout)
        try:
            while True:
                data, _ = self.peer.recvfrom(4096)
                return P.decode(data, self.key)
        except socket.timeout:
            return None

    def start(self, steps=3, reference=0.0):
        self.send(P.MsgType.RESET, 0, (0.0, DT, float(S)))
        assert self.reply().type == P.MsgType.SAMPLE
        for k in range(1, steps + 1):
            self.step(k, reference * k / steps)
        assert len(self.applied) == S * steps

    def step(self, seq, reference=0.0, table=(0.0,) * S, **kw):
        self.send(P.MsgType.STEP, seq, (reference, *table), **kw)
        return self.reply()

    def drain(self):
        self.peer.settimeout(0.0)
        try:
            while True:
                self.peer.recvfrom(4096)
        except (BlockingIOError, socket.timeout):
            pass

    def end(self, timeout=5.0):
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "the emulator did not stop"
        self.emu.close()
        self.peer.close()
        return self.code


def _udp():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s


def test_a_huge_sequence_number_is_refused_not_adopted():
    s = Session()
    s.start(3)
    s.send(P.MsgType.STEP, 2**32 - 1, (0.0,) * (1 + S))
    assert s.reply(0.2) is None                     # not answered,
    assert len(s.applied) == 3 * S                  # the jumped step was not run
    assert s.emu.counts["seq_jump"] == 1
    msg = s.step(4)                                 # the session goes on
    assert msg is not None and msg.type == P.MsgType.SAMPLE and msg.ack == 4
    assert len(s.applied) == 4 * S
    s.send(P.MsgType.STOP, 4)                       # a STOP reusing the last number
    assert s.end() == EXIT_OK and s.engine.stopped
    assert "stopped by the host" in s.emu.message


@pytest.mark.parametrize("kind", ["stop", "estop"])
def test_stop_and_estop_reusing_the_last_sequence_number_act(kind):
    s = Session()
    s.start(3, reference=300.0)
    assert s.engine.command != 0.0
    if kind == "stop":
        s.send(P.MsgType.STOP, 3, flags=P.Cmd.STOP)
    else:  # as UdpTarget sends it: a STEP of zeros with the ESTOP flag
        s.send(P.MsgType.STEP, 3, (0.0,) * (1 + S), flags=P.Cmd.ESTOP)
    code = s.end()
    assert code == (EXIT_OK if kind == "stop" else EXIT_ESTOP)
    assert s.engine.stopped and s.engine.command == 0.0
    if kind == "estop":
        assert s.engine.status & P.Status.ESTOP
    else:  # ramped: every command of the ramp moved towards zero, the last is zero
        ramp = [u for u, _ in s.applied[3 * S:]]
        assert ramp and ramp[-1] == 0.0
        assert all(abs(b) <= abs(a) for a, b in zip(ramp, ramp[1:]))


def test_an_old_stop_acts_too():
    s = Session()
    s.start(5)
    s.send(P.MsgType.STOP, 1)
    assert s.end() == EXIT_OK


def test_refused_datagrams_do_not_feed_the_watchdog():
    s = Session(watchdog_s=0.3)
    s.start(3)
    t0 = time.monotonic()
    k = 0
    while s.thread.is_alive() and time.monotonic() - t0 < 2.0:
        k += 1
        s.send(P.MsgType.STEP, (1, 2, 3, 3 + SEQ_WINDOW + k)[k % 4], (0.0,) * (1 + S))
        s.send(P.MsgType.RESET, 7 + k, (0.0, DT, float(S)))
        time.sleep(0.005)
    fired = time.monotonic() - t0
    assert s.end() == EXIT_WATCHDOG
    # fed by nothing, the 0.3 s watchdog fires while the refused datagrams keep coming
    # (margin 0.5 s for a loaded 2-core machine)
    assert fired < 0.8, fired
    assert len(s.applied) > 3 * S and all(a == 0.0 for _, a in s.applied[3 * S:])
    c = s.emu.counts
    assert c["old"] >= 1 and c["duplicate"] >= 1 and c["seq_jump"] >= 1
    assert c["reset_refused"] >= 1


def test_reset_while_running_is_refused():
    s = Session()
    s.start(3, reference=300.0)
    before = s.engine.command
    assert before != 0.0
    s.send(P.MsgType.RESET, 4, (0.0, DT, float(S)))
    assert s.reply(0.2) is None
    assert s.emu.counts["reset_refused"] == 1
    assert s.engine.command == before and len(s.applied) == 3 * S
    assert s.step(4, 300.0).type == P.MsgType.SAMPLE   # the session goes on
    s.send(P.MsgType.STOP, 5)
    assert s.end() == EXIT_OK


@pytest.mark.parametrize("reference, bad", [(0.0, 1.0e6), (0.0, math.inf),
                                            (0.0, math.nan), (math.nan, 0.0),
                                            (1.0e9, 0.0)])
def test_an_out_of_limit_or_non_finite_step_is_not_applied(reference, bad):
    s = Session()
    s.start(3, reference=300.0)
    msg = s.step(4, reference, (0.0, 0.0, bad, 0.0))
    assert msg is not None and msg.type == P.MsgType.STATUS
    assert msg.flags & P.Status.LIMIT and msg.flags & P.Status.STOPPED
    assert not msg.flags & P.Status.OK
    assert s.end() == EXIT_LIMIT and "target refused a step" in s.emu.message
    limit = s.engine.limits.table_accel_m_s2
    for u, a in s.applied:  # nothing out of limits reached the rig; ramped to zero
        assert math.isfinite(u) and math.isfinite(a) and abs(a) <= limit
    assert s.applied[-1][0] == 0.0 and s.engine.command == 0.0


def test_a_non_finite_reset_is_refused_without_a_traceback():
    s = Session()
    s.send(P.MsgType.RESET, 0, (math.nan, DT, math.nan))
    msg = s.reply()
    assert msg.type == P.MsgType.STATUS and msg.flags & P.Status.STOPPED
    assert s.end() == EXIT_LIMIT and "non-finite" in s.emu.message
    assert s.applied == []


def test_with_a_key_only_tagged_datagrams_act():
    s = Session(key=KEY)
    s.send(P.MsgType.RESET, 0, (0.0, DT, float(S)), key=None)     # untagged: refused
    s.send(P.MsgType.RESET, 0, (0.0, DT, float(S)), key=b"x" * 32)  # wrong key
    assert s.reply(0.2) is None and s.emu.counts["auth"] == 2
    s.start(2)
    s.send(P.MsgType.STOP, 2, key=None)                              # untagged STOP
    assert s.reply(0.2) is None and s.thread.is_alive()
    s.send(P.MsgType.STOP, 2)
    assert s.end() == EXIT_OK and s.emu.counts["auth"] == 3


def _junk(rng, s, good_seq):
    """One datagram the target must not act on, and the socket to send it from."""
    k = rng.randrange(11)
    step = (rng.uniform(-3e4, 3e4), *(rng.uniform(-50, 50) for _ in range(S)))
    if k == 0:
        return os.urandom(rng.randrange(0, 200)), None
    if k == 1:  # corrupted valid step (one bit)
        d = bytearray(P.encode(P.MsgType.STEP, good_seq + 1, step, key=KEY))
        d[rng.randrange(len(d))] ^= 1 << rng.randrange(8)
        return bytes(d), None
    if k == 2:  # truncated or padded
        d = P.encode(P.MsgType.STEP, good_seq + 1, step, key=KEY)
        return (d[:rng.randrange(len(d))] if rng.random() < 0.5 else d + b"\0" * 8), None
    if k == 3:  # untagged next step
        return P.encode(P.MsgType.STEP, good_seq + 1, step), None
    if k == 4:  # wrongly tagged next step
        return P.encode(P.MsgType.STEP, good_seq + 1, step, key=b"w" * 32), None
    if k == 5:  # sequence jump beyond the window
        return P.encode(P.MsgType.STEP, rng.randrange(good_seq + SEQ_WINDOW + 1, 2**32),
                        step, key=KEY), None
    if k == 6:  # duplicate of the last step, another payload
        return P.encode(P.MsgType.STEP, good_seq, step, key=KEY), None
    if k == 7:  # old
        return P.encode(P.MsgType.STEP, rng.randrange(0, good_seq), step, key=KEY), None
    if k == 8:  # RESET while running
        return P.encode(P.MsgType.RESET, rng.randrange(2**32), (0.0, DT, float(S)),
                        key=KEY), None
    if k == 9:  # a valid next step from a foreign address
        return P.encode(P.MsgType.STEP, good_seq + 1, step, key=KEY), "foreign"
    # wrong payload length
    return P.encode(P.MsgType.STEP, good_seq + 1, step[:rng.randrange(S)], key=KEY), None


def test_udp_fuzz_acts_on_nothing_and_a_stop_is_still_honoured():
    s = Session(key=KEY)
    s.start(3)
    rogue = _udp()
    rng = random.Random(14)
    t_end = time.monotonic() + 2.0  # a few seconds of fuzz (issue 14)
    sent = 0
    try:
        while time.monotonic() < t_end:
            for _ in range(20):
                data, who = _junk(rng, s, 3)
                (rogue if who else s.peer).sendto(data, s.emu.address)
                sent += 1
            s.drain()
            time.sleep(0.002)
    finally:
        rogue.close()
    time.sleep(0.1)
    assert s.thread.is_alive() and not s.engine.stopped
    assert len(s.applied) == 3 * S and s.emu.steps == 3   # no command acted on
    c = s.emu.counts
    print(f"\nfuzz: {sent} datagrams, target counts {dict(c)}")
    for key in ("foreign", "auth", "seq_jump", "duplicate", "old", "reset_refused",
                "bad_step"):
        assert c[key] >= 1, (key, dict(c))
    s.send(P.MsgType.STOP, 3)
    assert s.end() == EXIT_OK and s.engine.stopped and s.engine.command == 0.0


def test_in_process_target_refuses_a_nan_step_too():
    from hardware_bridge.links import InProcessTarget, StepCommand

    eng = make_engine(CFG, "twin", stroke_limit_m=1.0)
    link = InProcessTarget(eng)
    link.open(0.0, DT, S)
    link.write(StepCommand(1, 100.0, (0.0,) * S))
    assert link.read(0).status & P.Status.OK
    link.write(StepCommand(2, 100.0, (0.0, np.nan, 0.0, 0.0)))
    st = link.read(0).status
    assert st & P.Status.LIMIT and st & P.Status.STOPPED and eng.command == 0.0
