"""The datagram protocol, the safety checks and the cycle log: exact checks, no timing.

What is compared: the encoded layout against the table of docs/protocol.md, float64
payloads through encode/decode (bit-exact), and every way a datagram can be wrong against
the reason the decoder counts.
"""

import struct
import zlib

import numpy as np
import pytest

from hardware_bridge import protocol as P
from hardware_bridge.cyclelog import CycleLog, read_log
from hardware_bridge.links import StepCommand
from hardware_bridge.safety import SafetyLimits, outgoing_violations
from hardware_bridge.target import Sample

PEER = ("127.0.0.1", 40000)


def test_layout_matches_the_documented_table():
    d = P.encode(P.MsgType.STEP, 7, [1.5, -2.0], ack=3, host_ns=11, target_ns=13, flags=5)
    assert P.HEADER.size == 40 and len(d) == 40 + 16 + 4 == P.size(2)
    assert d[0:4] == b"SSTB" and d[4] == 1 and d[5] == 2
    assert struct.unpack_from("<HIIqqII", d, 6) == (2, 7, 3, 11, 13, 5, 0)
    assert struct.unpack_from("<2d", d, 40) == (1.5, -2.0)
    assert struct.unpack_from("<I", d, 56)[0] == zlib.crc32(d[:56])


def test_float64_payload_round_trips_bit_exactly():
    rng = np.random.default_rng(1)
    vals = list(rng.standard_normal(20) * 10.0 ** rng.integers(-300, 300, 20))
    vals += [0.0, -0.0, 5e-324, 1.7976931348623157e308, np.pi]
    msg = P.decode(P.encode(P.MsgType.SAMPLE, 2**32 - 1, vals, ack=9, flags=P.Status.OK))
    assert msg.payload == tuple(vals) and msg.seq == 2**32 - 1 and msg.ack == 9


def test_sample_payload_round_trip():
    s = Sample(4, 1, 1.0, 2.0, 3.0, 4.0, 5.0, np.array([6.0, 7.0]), np.array([8.0, 9.0]),
               np.array([10.0, 11.0]))
    b = Sample.from_payload(tuple(s.payload()), 4, 1)
    assert (b.separation_accel, b.force, b.stroke, b.table_accel, b.command) == (1, 2, 3, 4, 5)
    assert b.u.tolist() == [6, 7] and b.v.tolist() == [8, 9] and b.a_abs.tolist() == [10, 11]
    with pytest.raises(ValueError):
        Sample.from_payload((1.0,) * 7, 0, 0)


def _reason(data):
    with pytest.raises(P.ProtocolError) as exc:
        P.decode(data)
    return exc.value.reason


def test_decoder_rejects_each_kind_of_bad_datagram_with_its_reason():
    good = P.encode(P.MsgType.STEP, 1, [1.0, 2.0, 3.0, 4.0, 5.0])
    assert _reason(good[:10]) == "short"
    assert _reason(b"XXXX" + good[4:]) == "magic"
    assert _reason(good[:4] + b"\x02" + good[5:]) == "version"
    assert _reason(good[:5] + b"\x63" + good[6:]) == "type"
    assert _reason(good[:-5]) == "length"            # truncated
    assert _reason(good + b"\x00" * 8) == "length"   # padded
    # every single-bit flip anywhere in the datagram is refused
    for i in range(len(good)):
        for bit in range(8):
            bad = bytearray(good)
            bad[i] ^= 1 << bit
            assert _reason(bytes(bad)) in P.REASONS


def test_receiver_counts_refusals_and_foreign_senders():
    rx = P.Receiver(PEER)
    good = P.encode(P.MsgType.STEP, 1, [0.0] * 5)
    bad = bytearray(good)
    bad[45] ^= 0x01
    assert rx.accept(good, PEER).seq == 1
    assert rx.accept(good, ("127.0.0.1", 40001)) is None   # other port
    assert rx.accept(good, ("127.0.0.2", 40000)) is None   # other address
    assert rx.accept(bytes(bad), PEER) is None
    assert rx.accept(good[:-3], PEER) is None
    assert dict(rx.counts) == {"accepted": 1, "foreign": 2, "crc": 1, "length": 1}


def test_parse_address():
    assert P.parse_address("127.0.0.1:5000") == ("127.0.0.1", 5000)
    for bad in ("127.0.0.1", ":5", "h:70000", "h:x"):
        with pytest.raises(ValueError):
            P.parse_address(bad)


def test_safety_checks_name_what_was_exceeded():
    lim = SafetyLimits(force_n=100.0, force_rate_n_per_s=1e4, stroke_m=0.05, command_v=10.0,
                       command_rate_v_per_s=1e3, table_accel_m_s2=5.0)
    assert lim.check_step(99.0, 90.0, [1.0, 2.0], 1e-3) is None
    assert "reference force" in lim.check_step(101.0, 100.0, [0.0], 1e-3)
    assert "rate" in lim.check_step(50.0, 30.0, [0.0], 1e-3)       # 2e4 N/s
    assert "table" in lim.check_step(0.0, 0.0, [0.0, 6.0], 1e-3)
    assert "reference force" in lim.check_step(float("nan"), 0.0, [0.0], 1e-3)
    assert "valve command" in lim.check_command(11.0, 10.5, 2.5e-4)
    assert "rate" in lim.check_command(1.0, 0.0, 2.5e-4)           # 4e3 V/s
    # a ramp from 100 N never exceeds 1e4 N/s, and lasts at least the asked time
    n = lim.ramp_samples(100.0, 0.001, 1e-3, 1e4)
    assert n >= 10 and 100.0 / n <= 1e4 * 1e-3
    with pytest.raises(ValueError):
        SafetyLimits(force_n=0.0)


def test_outgoing_violations_sees_every_out_of_limit_message():
    lim = SafetyLimits(force_n=100.0, force_rate_n_per_s=1e5)
    ok = [P.encode(P.MsgType.STEP, k, [float(k), 0.0]) for k in range(1, 4)]
    assert outgoing_violations(ok, lim, 1e-3) == []
    bad = ok + [P.encode(P.MsgType.STEP, 4, [150.0, 0.0])]
    assert "reference force 150 N" in outgoing_violations(bad, lim, 1e-3)[0]
    jump = ok + [P.encode(P.MsgType.STEP, 4, [99.0, 0.0])]   # 96 N in 1 ms: 9.6e4 N/s, ok
    assert outgoing_violations(jump, lim, 1e-3) == []
    jump = ok + [P.encode(P.MsgType.STEP, 4, [-99.0, 0.0])]  # 1.02e5 N/s
    assert "rate" in outgoing_violations(jump, lim, 1e-3)[0]
    estop = ok + [P.encode(P.MsgType.STEP, 4, [0.0, 0.0], flags=P.Cmd.ESTOP)]
    assert outgoing_violations(estop, lim, 1e-3) == []
    assert outgoing_violations([StepCommand(1, 101.0, (0.0,))], lim, 1e-3)


def test_cycle_log_keeps_complete_blocks_and_ignores_a_torn_tail(tmp_path):
    path = tmp_path / "c.log"
    log = CycleLog(path, ("cycle", "x"), block_cycles=10, meta={"note": "t"})
    for k in range(35):
        log.append((k, k * 0.5))
    raw_before_close = path.read_bytes()
    log.close()
    header, cols, info = read_log(path)
    assert header["note"] == "t" and info["records"] == 35 and info["blocks"] == 4
    assert cols["cycle"].tolist() == list(range(35))
    # what a kill before close() leaves: 3 blocks; a torn block at the end is skipped
    path.write_bytes(raw_before_close + path.read_bytes()[len(raw_before_close):][:50])
    _, cols, info = read_log(path)
    assert info["records"] == 30 and info["torn_tail_bytes"] == 50
