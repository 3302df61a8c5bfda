"""The host decoders' properties (Hypothesis), shared by make test and make reliability.

SLIP + CRC framing against an independent reference decoder in any chunking, encoded frames
decoding back, resynchronisation after any garbage, message bodies of both protocols round
tripping, random payloads raising nothing but MessageError, and the CCPU frame reader
counting every frame. A first probe threw 200,000 random and mutated inputs at these decoders
and found 0 exceptions and 0 disagreements; tests/test_decoder_properties.py runs each
property on a few hundred derandomised examples, campaign_host_decoders on many more.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

from hypothesis import given
from hypothesis import strategies as st

from theodolite.laser.frames import CcpuFrameReader
from theodolite.protocol import messages
from theodolite.protocol.ccpu_spec import PROTOCOL as CCPU
from theodolite.protocol.crc import crc16
from theodolite.protocol.mona_spec import PROTOCOL as MONA
from theodolite.protocol.schema import SCALAR_TYPES
from theodolite.protocol.slip import FrameDecoder, FrameError, encode_frame

END, ESC, ESC_END, ESC_ESC = 0xC0, 0xDB, 0xDC, 0xDD
_PLAIN: dict[str, tuple[Callable, tuple]] = {}  # property name -> (function, strategies)


def _prop(*strategies):
    """Register a property with the strategies of its arguments (build() makes the test)."""

    def register(fn: Callable) -> Callable:
        _PLAIN[fn.__name__] = (fn, strategies)
        return fn

    return register


MAX = MONA.max_payload


def reference_decode(data: bytes, max_payload: int) -> list[bytes | str]:
    """An independent SLIP + CRC-16 decoder: split at END, unstuff, check, in one pass."""
    out: list[bytes | str] = []
    for raw in data.split(bytes([END]))[:-1]:  # the bytes after the last END are pending
        if not raw:
            continue
        body, i, error = bytearray(), 0, None
        while i < len(raw):
            b = raw[i]
            if b == ESC:
                if i + 1 >= len(raw) or raw[i + 1] not in (ESC_END, ESC_ESC):
                    error = error or "BAD_STUFFING"
                    i += 2
                    continue
                b = END if raw[i + 1] == ESC_END else ESC
                i += 1
            if error is None and len(body) >= max_payload + 2:
                error = "OVERSIZED"
            if error is None:
                body.append(b)
            i += 1
        if error:
            out.append(error)
        elif len(body) < 4:
            out.append("TRUNCATED")
        elif crc16(bytes(body)) != 0:
            out.append("BAD_CRC")
        else:
            out.append(bytes(body[:-2]))
    return out


def decode_all(data: bytes, cuts: list[int], max_payload: int = MAX) -> list[bytes | str]:
    decoder = FrameDecoder(max_payload)
    events: list[bytes | str] = []
    start = 0
    for cut in sorted(c % (len(data) + 1) for c in cuts) + [len(data)]:
        for e in decoder.feed(data[start:cut]):
            events.append(e.code if isinstance(e, FrameError) else e)
        start = max(start, cut)
    return events


frames = st.lists(st.binary(min_size=0, max_size=MAX), max_size=6).map(
    lambda ps: b"".join(encode_frame(p) for p in ps)
)


@st.composite
def mutated(draw) -> bytes:
    """Valid frames with bytes flipped, dropped and inserted, or plain random bytes."""
    data = bytearray(draw(frames))
    for _ in range(draw(st.integers(0, 6))):
        kind = draw(st.sampled_from(["flip", "drop", "insert", "special"]))
        pos = draw(st.integers(0, max(0, len(data))))
        if kind == "flip" and pos < len(data):
            data[pos] ^= 1 << draw(st.integers(0, 7))
        elif kind == "drop" and pos < len(data):
            del data[pos]
        elif kind == "insert":
            data.insert(pos, draw(st.integers(0, 255)))
        else:
            data.insert(pos, draw(st.sampled_from([END, ESC, ESC_END, ESC_ESC])))
    return bytes(data)


@_prop(st.one_of(st.binary(max_size=400), mutated()), st.lists(st.integers(0, 500), max_size=8))
def the_frame_decoder_agrees_with_the_reference_whatever_the_input_and_chunking(data, cuts):
    assert decode_all(data, cuts) == reference_decode(data, MAX)


@_prop(st.lists(st.binary(max_size=MAX), max_size=5))
def encoded_frames_decode_back_exactly(payloads):
    data = b"".join(encode_frame(p) for p in payloads)
    expected = [p if len(p) >= 2 else "TRUNCATED" for p in payloads]
    assert decode_all(data, []) == expected


@_prop(st.binary(max_size=300), st.binary(min_size=2, max_size=MAX))
def after_any_garbage_the_next_frame_decodes(garbage, payload):
    """Resynchronisation within one frame: a frame opens with END, so whatever came before
    costs at most that earlier frame."""
    events = decode_all(garbage + encode_frame(payload), [])
    assert events and events[-1] == payload


def _valid_fields(layout, draw) -> dict:
    fields = {}
    for f in layout.fields:
        code = SCALAR_TYPES[f.base][0]
        if code == "f":
            value = st.floats(width=32, allow_nan=False)
        else:
            bits = 8 * SCALAR_TYPES[f.base][2]
            lo, hi = (
                (-(1 << (bits - 1)), (1 << (bits - 1)) - 1)
                if code.islower()
                else (0, (1 << bits) - 1)
            )
            value = st.integers(lo, hi)
        fields[f.name] = tuple(draw(value) for _ in range(f.count)) if f.count > 1 else draw(value)
    return fields


@st.composite
def messages_of(draw, proto):
    msg = draw(st.sampled_from([m for m in proto.messages]))
    direction = draw(st.sampled_from([d for d in ("to_host", "to_device") if getattr(msg, d)]))
    layout = getattr(msg, direction)
    return msg.name, direction, draw(st.integers(0, 255)), _valid_fields(layout, draw)


@_prop(st.sampled_from([MONA, CCPU]).flatmap(lambda p: st.tuples(st.just(p), messages_of(p))))
def message_bodies_round_trip(case):
    proto, (name, direction, seq, fields) = case
    decoded = messages.decode(
        proto, messages.encode(proto, name, direction, seq, **fields), direction
    )
    assert (decoded.name, decoded.seq, decoded.fields) == (name, seq, fields)


@_prop(
    st.sampled_from([MONA, CCPU]),
    st.binary(max_size=120),
    st.sampled_from(["to_host", "to_device"]),
)
def a_random_payload_decodes_or_is_a_message_error(proto, payload, direction):
    try:
        messages.decode(proto, payload, direction)
    except messages.MessageError:
        pass


@_prop(st.one_of(st.binary(max_size=600), mutated()), st.lists(st.integers(0, 600), max_size=6))
def the_ccpu_reader_never_raises_and_counts_every_frame(data, cuts):
    reader = CcpuFrameReader()
    got = []
    start = 0
    for cut in sorted(c % (len(data) + 1) for c in cuts) + [len(data)]:
        got += reader.feed(data[start:cut])
        start = max(start, cut)
    s = reader.stats
    closed = len(reference_decode(data, CCPU.max_payload))
    assert s.frames == len(got) == s.captures + s.statuses
    assert s.frames + s.unknown + s.resyncs == closed


def build(name: str):
    """A fresh Hypothesis test of property `name` (settings and seed are the caller's), that
    counts its examples in EXAMPLES_RUN."""
    fn, strategies = _PLAIN[name]

    @functools.wraps(fn)
    def counted(*args, **kwargs):
        EXAMPLES_RUN[name] = EXAMPLES_RUN.get(name, 0) + 1
        return fn(*args, **kwargs)

    return given(*strategies)(counted)


EXAMPLES_RUN: dict[str, int] = {}
PROPERTIES = tuple(sorted(_PLAIN))
