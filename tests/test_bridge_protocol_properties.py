"""Property-based tests (hypothesis) of the datagram decoder and its authentication.

Properties, each over generated datagrams:

* encode then decode gives back every field and every float64 bit pattern (NaN
  payloads included: the decoder is not where NaN is refused, the target is);
* arbitrary bytes either decode to a message or raise ``ProtocolError`` with one of the
  documented reasons, never another exception;
* changing any one byte of a valid datagram, tagged or not, is refused (CRC32 detects every
  error burst of up to 32 bits; the tag covers every byte before it);
* a tagged datagram is refused under any other key, untagged ones by a keyed receiver and
  tagged ones by a receiver without a key.
"""

import struct

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from hardware_bridge import protocol as P  # noqa: E402

SETTINGS = settings(max_examples=150, deadline=None, database=None)
"""150 examples per property keep the file under ~3 s on a loaded 2-core machine; no
example database (nothing written into the checkout)."""

u32 = st.integers(0, 2**32 - 1)
i64 = st.integers(-2**63, 2**63 - 1)
keys = st.one_of(st.none(), st.binary(min_size=16, max_size=64))
payloads = st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), max_size=20)
types = st.sampled_from(list(P.MsgType))


def _bits(values):
    return struct.pack(f"<{len(values)}d", *values)


@st.composite
def datagrams(draw):
    key = draw(keys)
    fields = dict(mtype=draw(types), seq=draw(u32), payload=draw(payloads), ack=draw(u32),
                  host_ns=draw(i64), target_ns=draw(i64), flags=draw(u32))
    return key, fields, P.encode(**fields, key=key)


@SETTINGS
@given(datagrams())
def test_encode_decode_round_trip(d):
    key, f, data = d
    assert len(data) == P.size(len(f["payload"]), key is not None)
    m = P.decode(data, key)
    assert (m.type, m.seq, m.ack, m.host_ns, m.target_ns, m.flags) == (
        f["mtype"], f["seq"], f["ack"], f["host_ns"], f["target_ns"], f["flags"])
    assert _bits(m.payload) == _bits(f["payload"])


@SETTINGS
@given(st.binary(max_size=1200), keys)
def test_arbitrary_bytes_decode_or_raise_a_protocol_error(data, key):
    try:
        P.decode(data, key)
    except P.ProtocolError as exc:
        assert exc.reason in P.REASONS


@SETTINGS
@given(datagrams(), st.data())
def test_any_changed_byte_is_refused(d, data):
    key, _, good = d
    i = data.draw(st.integers(0, len(good) - 1))
    new = data.draw(st.integers(0, 255).filter(lambda b: b != good[i]))
    bad = good[:i] + bytes([new]) + good[i + 1:]
    with pytest.raises(P.ProtocolError) as exc:
        P.decode(bad, key)
    assert exc.value.reason in P.REASONS


@SETTINGS
@given(datagrams(), st.binary(min_size=16, max_size=64))
def test_keys_must_match(d, other):
    key, _, data = d
    if key is None:  # untagged: refused by a receiver that has a key
        with pytest.raises(P.ProtocolError) as exc:
            P.decode(data, other)
        assert exc.value.reason == "auth"
        return
    with pytest.raises(P.ProtocolError) as exc:  # tagged: refused without the key
        P.decode(data, None)
    assert exc.value.reason == "auth"
    if other != key:
        with pytest.raises(P.ProtocolError) as exc:
            P.decode(data, other)
        assert exc.value.reason == "auth"


@SETTINGS
@given(datagrams(), st.tuples(st.sampled_from(["127.0.0.1", "127.0.0.2", "10.0.0.1"]),
                              st.integers(1, 65535)))
def test_a_foreign_sender_is_dropped_before_parsing(d, addr):
    key, _, data = d
    rx = P.Receiver(("127.0.0.1", 40000), key)
    if addr == rx.peer:
        assert rx.accept(data, addr) is not None
    else:  # not even looked at: an object that is not bytes at all is dropped as well
        assert rx.accept(data, addr) is None and rx.accept(object(), addr) is None
        assert rx.counts == {"foreign": 2}
