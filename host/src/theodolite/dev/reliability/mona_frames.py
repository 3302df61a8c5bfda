"""Fuzz input for the Mona firmware, built from the protocol definition, and what it must answer.

Valid requests come from `theodolite.protocol.mona_spec` (every to-device message, its fields
and enums), so a change to protocol/mona.toml carries through; SET_CORRECTION's values come
from the host's own correction encoder (`bearing.correction.Correction`). The mutations work
on the wire bytes or on field values; the model (`expect`) is the documented behaviour of
docs/firmware-avr.md ("Protocol behaviour"): the host's own frame decoder predicts the
firmware's framing verdicts, and the request rules predict each reply, and which requests may
write the EEPROM (`COMMITS`, valid and in range).
"""

from __future__ import annotations

import math
import random
import struct
from dataclasses import dataclass

from theodolite.bearing.correction import Correction
from theodolite.protocol import messages
from theodolite.protocol.crc import crc16
from theodolite.protocol.framing_spec import SLIP_END, SLIP_ESC, SLIP_ESC_END, SLIP_ESC_ESC
from theodolite.protocol.mona_spec import PROTOCOL
from theodolite.protocol.schema import SCALAR_TYPES, Field, Message
from theodolite.protocol.slip import FrameError, encode_frame, stuff

ERROR = PROTOCOL.enums["error"]
# Valid fuzz frames are drawn from every request of the definition; a request without value
# rules in `expect` must get its own reply (a new one with rules shows up as wrong replies).
REQUESTS: tuple[Message, ...] = tuple(m for m in PROTOCOL.messages if m.to_device is not None)
REQUEST_IDS = {m.id: m for m in REQUESTS}
# The only requests that may write the EEPROM, and only when valid and in range.
COMMITS = ("SET_WEIGHTS", "SET_CORRECTION")
READ_RAW_MAX_SETS = 16
WEIGHT_MAX = 2.0
STREAM_SETS_MAX = 40  # valid STREAM dividers drawn up to this, so a stream stays a trickle
# The end-of-burst STREAM 0 and PING use these sequence numbers in turn, and fuzz frames never
# do: a late reply to an earlier burst's sentinel is told from the current one.
SENTINEL_SEQS = range(0xA0, 0xA8)
FLOAT_NEXT_ABOVE_2 = struct.unpack("<f", struct.pack("<I", 0x40000001))[0]
BAD_FLOATS = (
    math.nan,
    -math.nan,
    struct.unpack("<f", struct.pack("<I", 0x7F800001))[0],  # signalling NaN
    math.inf,
    -math.inf,
    -1e-30,
    -0.5,
    FLOAT_NEXT_ABOVE_2,
    2.5,
    3.4e38,
)
EDGE_FLOATS = (0.0, -0.0, 2.0, 2.0 - 2.0**-14, 1e-40, 2.0**-15, 1.0)
CORR_FLAGS_OK = (0, 1, 3)  # bit 0 range, bit 1 bearing correction (only with bit 0)
# SET_CORRECTION's fields the firmware checks (docs/firmware-avr.md), and values it refuses.
CORR_CHECKED = ("flags", "emitter_gain", "range_h")
BAD_CORR_FLAGS = (2, 4, 5, 6, 7, 0x80, 0xFF)
BAD_RANGE_H = (-1, -2, -32768)
# Its fields are all integers, so a NaN has no wire form; a host that sent a float32's bits
# there would send these (NaN, signalling, negative NaN, infinity), read as the integers.
FLOAT_BITS = tuple(struct.pack("<f", v) for v in BAD_FLOATS[:5]) + tuple(
    struct.pack(">f", v) for v in BAD_FLOATS[:5]
)


def _seq(rng: random.Random) -> int:
    seq = rng.randrange(256)
    return seq if seq not in SENTINEL_SEQS else 0


def _int_range(f: Field) -> tuple[int, int]:
    bits = SCALAR_TYPES[f.base][2] * 8
    return (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if f.base[0] == "i" else (0, (1 << bits) - 1)


def _valid_value(msg: Message, f: Field, rng: random.Random):
    """A value the firmware must accept for this field."""
    if f.enum:
        return rng.choice(list(PROTOCOL.enums[f.enum].values()))
    if (msg.name, f.name) == ("READ_RAW", "sets"):
        return rng.randint(1, READ_RAW_MAX_SETS)
    if (msg.name, f.name) == ("STREAM", "sets"):
        return rng.choice((0, 0, rng.randint(1, STREAM_SETS_MAX)))
    if f.base == "f32":
        return rng.choice(EDGE_FLOATS) if rng.random() < 0.2 else rng.uniform(0.0, WEIGHT_MAX)
    return rng.randint(*_int_range(f))


def _ints(rng: random.Random, n: int, lo: int, hi: int) -> tuple[int, ...]:
    """n integers in lo..hi, the ends drawn often."""
    return tuple(rng.choice((lo, hi, rng.randint(lo, hi))) for _ in range(n))


def random_correction(rng: random.Random) -> Correction:
    """A correction the host's encoder accepts: H 0..32767, G and C int8, the emitter gain
    0.1..10, the bearing correction only with the range model."""
    range_on = rng.random() < 0.75
    return Correction(
        _ints(rng, 9, 0, 32767),
        _ints(rng, 9, -128, 127),
        _ints(rng, 45, -128, 127),
        range_on,
        range_on and rng.random() < 0.6,
        rng.choice((0.1, 10.0, rng.uniform(0.1, 10.0))),
    )


def correction_fields(corr: Correction) -> dict:
    """SET_CORRECTION's fields for `corr`, as MonaClient.set_correction sends them."""
    return {
        "flags": corr.flags,
        "emitter_gain": corr.gain_code(),
        "range_h": corr.range_q11,
        "gain_g": corr.gain_q5,
        "bearing_c": corr.bearing_steps,
    }


def request_fields(msg: Message, rng: random.Random) -> dict:
    assert msg.to_device is not None
    if msg.name == "SET_CORRECTION":
        fields = correction_fields(random_correction(rng))
        if rng.random() < 0.2:  # the firmware's own ends of emitter_gain, past the encoder's
            fields["emitter_gain"] = rng.choice((1, 0xFFFF))
        return fields
    out: dict = {}
    for f in msg.to_device.fields:
        values = [_valid_value(msg, f, rng) for _ in range(f.count)]
        out[f.name] = tuple(values) if f.count > 1 else values[0]
    return out


def _encode(msg: Message, rng: random.Random, fields: dict) -> bytes:
    return messages.encode(PROTOCOL, msg.name, "to_device", _seq(rng), **fields)


def valid_request(rng: random.Random, allow_commit: bool) -> bytes:
    """The payload of a random valid request (SET_WEIGHTS, SET_CORRECTION only when
    allow_commit)."""
    msg = rng.choice([m for m in REQUESTS if allow_commit or m.name not in COMMITS])
    return _encode(msg, rng, request_fields(msg, rng))


def commit_request(rng: random.Random) -> bytes:
    """A valid, in-range SET_WEIGHTS or SET_CORRECTION: a request that writes the EEPROM."""
    name = rng.choice(COMMITS)
    msg = next(m for m in REQUESTS if m.name == name)
    return _encode(msg, rng, request_fields(msg, rng))


def _checked(msg: Message, f: Field) -> bool:
    """Whether the firmware checks this field's value (so it has values to refuse)."""
    if msg.name == "SET_CORRECTION":
        return f.name in CORR_CHECKED
    return bool(f.enum) or f.base == "f32" or (msg.name, f.name) == ("READ_RAW", "sets")


def _bad_correction(rng: random.Random, fields: dict, name: str) -> None:
    """Make SET_CORRECTION's field `name` one the firmware must refuse (in place)."""
    if name == "flags":
        fields["flags"] = rng.choice(BAD_CORR_FLAGS + (rng.randint(4, 255),))
    elif name == "emitter_gain":
        fields["emitter_gain"] = 0
    else:
        h = list(fields["range_h"])
        for i in rng.sample(range(len(h)), rng.randint(1, len(h))):
            h[i] = rng.choice(BAD_RANGE_H + (rng.randint(-32768, -1),))
        fields["range_h"] = tuple(h)


def _float_bits_over_correction(rng: random.Random, payload: bytes) -> bytes:
    """A float32 NaN's or infinity's bytes written over SET_CORRECTION's checked fields
    (flags .. range_h: body bytes 0..20); the model judges the integers they make."""
    body = bytearray(payload[2:])
    at = rng.randrange(0, 18)
    body[at : at + 4] = rng.choice(FLOAT_BITS)
    return payload[:2] + bytes(body)


def bad_field_request(rng: random.Random) -> bytes:
    """A well-framed request with one or more fields out of range, NaN or an unknown enum."""
    targets = [
        (m, f)
        for m in REQUESTS
        for f in m.to_device.fields  # type: ignore[union-attr]
        if _checked(m, f)
    ]
    msg, chosen = rng.choice(targets)
    fields = request_fields(msg, rng)
    if msg.name == "SET_CORRECTION":
        if rng.random() < 0.2:
            return _float_bits_over_correction(rng, _encode(msg, rng, fields))
        for name in CORR_CHECKED:
            if name == chosen.name or rng.random() < 0.3:
                _bad_correction(rng, fields, name)
        return _encode(msg, rng, fields)
    for f in msg.to_device.fields:  # type: ignore[union-attr]
        if not _checked(msg, f):
            continue
        if f is not chosen and rng.random() < 0.5:
            continue  # the chosen field is always bad, the others sometimes
        values = list(fields[f.name]) if f.count > 1 else [fields[f.name]]
        for i in rng.sample(range(f.count), rng.randint(1, f.count)):
            if f.base == "f32":
                values[i] = rng.choice(BAD_FLOATS)
            elif f.enum:
                known = set(PROTOCOL.enums[f.enum].values())
                values[i] = rng.choice([v for v in range(256) if v not in known])
            else:
                values[i] = rng.choice((0, READ_RAW_MAX_SETS + 1, 255))
        fields[f.name] = tuple(values) if f.count > 1 else values[0]
    return _encode(msg, rng, fields)


def _framed_with_crc(payload: bytes, crc: int) -> bytes:
    return bytes([SLIP_END]) + stuff(payload + crc.to_bytes(2, "big")) + bytes([SLIP_END])


def mutated_frame(rng: random.Random) -> tuple[str, bytes]:
    """(mutation name, wire bytes) of one broken frame."""
    payload = valid_request(rng, allow_commit=True)
    kind = rng.choice(
        ("bit-flip", "truncate", "extend", "wrong-length", "bad-stuffing", "bad-crc")
        + ("unknown-type", "bad-field", "bad-field", "empty", "header-only")
    )
    frame = encode_frame(payload)
    if kind == "bit-flip":
        b = bytearray(frame)
        for _ in range(rng.randint(1, 3)):
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
        return kind, bytes(b)
    if kind == "truncate":
        cut = frame[: rng.randrange(1, len(frame) - 1)]
        return kind, cut + (bytes([SLIP_END]) if rng.random() < 0.7 else b"")
    if kind == "extend":
        extra = rng.randbytes(rng.randint(1, 40))
        if rng.random() < 0.5:
            return kind, encode_frame(payload + extra)  # valid CRC: a wrong body length
        return kind, frame[:-1] + stuff(extra) + bytes([SLIP_END])
    if kind == "wrong-length":
        body = payload[2:]
        if body and rng.random() < 0.5:
            body = body[: rng.randrange(len(body))]
        else:
            body = body + rng.randbytes(rng.randint(1, 8))
        return kind, encode_frame(payload[:2] + body[: PROTOCOL.max_payload - 2])
    if kind == "bad-stuffing":
        b = bytearray(frame[:-1])
        at = rng.randrange(1, len(b) + 1)
        bad = rng.choice([v for v in range(256) if v not in (SLIP_ESC_END, SLIP_ESC_ESC, SLIP_END)])
        insert = [SLIP_ESC] if rng.random() < 0.3 and at == len(b) else [SLIP_ESC, bad]
        b[at:at] = bytes(insert)
        return kind, bytes(b) + bytes([SLIP_END])
    if kind == "bad-crc":
        return kind, _framed_with_crc(payload, crc16(payload) ^ rng.randint(1, 0xFFFF))
    if kind == "unknown-type":
        unknown = [t for t in range(256) if t not in REQUEST_IDS]
        body = rng.randbytes(rng.randint(0, 20))
        return kind, encode_frame(bytes([rng.choice(unknown), _seq(rng)]) + body)
    if kind == "bad-field":
        return kind, encode_frame(bad_field_request(rng))
    if kind == "empty":
        return kind, bytes([SLIP_END, rng.randrange(256) & 0x3F, SLIP_END])
    return kind, encode_frame(payload[:1])  # header-only: one byte and the CRC


def flood(rng: random.Random) -> tuple[str, bytes]:
    """(kind, bytes) of one flood: random bytes, oversized frames, END and ESC floods,
    or valid frames back to back at the line's full rate."""
    kind = rng.choice(("random", "oversized", "end-flood", "esc-flood", "end-esc", "valid-run"))
    if kind == "random":
        return kind, rng.randbytes(rng.randint(1, 600))
    if kind == "oversized":
        body = bytes(b if b != SLIP_END else 0 for b in rng.randbytes(rng.randint(90, 1500)))
        return kind, bytes([SLIP_END]) + body + bytes([SLIP_END])
    if kind == "end-flood":
        return kind, bytes([SLIP_END]) * rng.randint(200, 3000)
    if kind == "esc-flood":
        return kind, bytes([SLIP_ESC]) * rng.randint(100, 2000) + bytes([SLIP_END])
    if kind == "end-esc":
        return kind, bytes([SLIP_END, SLIP_ESC]) * rng.randint(20, 200) + bytes([SLIP_END])
    frames = [
        encode_frame(valid_request(rng, allow_commit=False)) for _ in range(rng.randint(5, 40))
    ]
    return kind, b"".join(frames)


def sentinel(seq: int) -> bytes:
    """STREAM 0 (stop any stream the burst started), then the PING that ends every burst."""
    stop = messages.encode(PROTOCOL, "STREAM", "to_device", seq, sets=0)
    return encode_frame(stop) + encode_frame(messages.encode(PROTOCOL, "PING", "to_device", seq))


# ---------------------------------------------------------------------------- the model


@dataclass(frozen=True)
class Expect:
    """The reply a request must get: `name`, and for ERROR its request type and code."""

    name: str
    seq: int
    request_type: int = 0
    code: int = 0
    commits: bool = False  # a valid, in-range SET_WEIGHTS or SET_CORRECTION: may write

    def matches(self, reply: messages.Decoded) -> bool:
        if reply.seq != self.seq:
            return False
        if reply.name != self.name:
            return False
        if self.name == "ERROR":
            return (reply.fields["request_type"], reply.fields["code"]) == (
                self.request_type,
                self.code,
            )
        return True

    def __str__(self) -> str:
        if self.name == "ERROR":
            names = {v: k for k, v in ERROR.items()}
            return f"ERROR {names.get(self.code, self.code)} (type 0x{self.request_type:02X})"
        return f"{self.name} seq {self.seq}"


def _weight_code(value: float) -> int:
    if math.isnan(value) or math.isinf(value):
        return ERROR["NOT_FINITE"]
    if value < 0 or value > WEIGHT_MAX:  # -0.0 < 0 is False: counts as 0
        return ERROR["OUT_OF_RANGE"]
    return ERROR["NONE"]


def expect(event: bytes | FrameError, streaming: bool) -> Expect:
    """The reply the firmware owes one decoded frame (docs/firmware-avr.md)."""
    if isinstance(event, FrameError):
        return Expect("ERROR", 0, 0, event.number)
    wtype, seq, body = event[0], event[1], event[2:]
    msg = REQUEST_IDS.get(wtype)
    if msg is None or msg.to_device is None:
        return Expect("ERROR", seq, wtype, ERROR["UNKNOWN_COMMAND"])
    if len(body) != msg.to_device.size:
        return Expect("ERROR", seq, wtype, ERROR["BAD_LENGTH"])
    fields = messages.decode(PROTOCOL, event, "to_device").fields

    def refuse(code: str) -> Expect:
        return Expect("ERROR", seq, wtype, ERROR[code])

    if msg.name == "READ_RAW":
        if not 1 <= fields["sets"] <= READ_RAW_MAX_SETS:
            return refuse("OUT_OF_RANGE")
        if streaming:
            return refuse("BUSY")
    if msg.name == "EMIT" and fields["mode"] not in PROTOCOL.enums["emit"].values():
        return refuse("OUT_OF_RANGE")
    if msg.name == "SET_WEIGHTS":
        if streaming:
            return refuse("BUSY")
        codes = [_weight_code(v) for v in fields["eta"] + fields["lam"]]
        if ERROR["NOT_FINITE"] in codes:
            return refuse("NOT_FINITE")
        if ERROR["OUT_OF_RANGE"] in codes:
            return refuse("OUT_OF_RANGE")
        if fields["window"] not in PROTOCOL.enums["window"].values():
            return refuse("BAD_WINDOW")
        return Expect("SET_WEIGHTS", seq, commits=True)
    if msg.name == "SET_CORRECTION":
        if streaming:
            return refuse("BUSY")
        if (
            fields["flags"] not in CORR_FLAGS_OK
            or fields["emitter_gain"] == 0
            or min(fields["range_h"]) < 0  # log2 of a range of at least 0.1 mm
        ):
            return refuse("OUT_OF_RANGE")
        return Expect("SET_CORRECTION", seq, commits=True)
    return Expect(msg.name, seq)


def streams_after(event: bytes | FrameError, streaming: bool) -> bool:
    """Whether the board streams after this frame (a valid STREAM sets it)."""
    stream_id = messages.wire_type(PROTOCOL, "STREAM", "to_device")
    if isinstance(event, bytes) and event[0] == stream_id:
        try:
            return messages.decode(PROTOCOL, event, "to_device").fields["sets"] != 0
        except messages.MessageError:
            return streaming
    return streaming
