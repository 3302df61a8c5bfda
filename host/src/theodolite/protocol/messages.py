"""Pack and unpack message bodies from a generated Protocol (mona_spec, ccpu_spec).

A payload is type:u8, seq:u8, body; the body is the little-endian struct of the message's
layout for its direction. Arrays decode to tuples.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from functools import cache

from theodolite.protocol.schema import SCALAR_TYPES, Layout, Message, Protocol


class MessageError(ValueError):
    """A payload that does not match the protocol: unknown type or wrong body length."""


@dataclass(frozen=True)
class Decoded:
    name: str
    seq: int
    fields: dict


@cache
def _struct(layout: Layout) -> struct.Struct:
    return struct.Struct(
        "<" + "".join(f"{f.count}{SCALAR_TYPES[f.base][0]}" for f in layout.fields)
    )


def _by_name(proto: Protocol, name: str) -> Message:
    for msg in proto.messages:
        if msg.name == name:
            return msg
    raise MessageError(f"{proto.name} protocol has no message {name}")


def wire_type(proto: Protocol, name: str, direction: str) -> int:
    msg = _by_name(proto, name)
    return msg.id | (proto.reply_flag if direction == "to_host" else 0)


def encode(proto: Protocol, name: str, direction: str, seq: int, **values) -> bytes:
    """Payload (without framing) for message `name` travelling in `direction`."""
    msg = _by_name(proto, name)
    layout: Layout | None = getattr(msg, direction)
    if layout is None:
        raise MessageError(f"{name} has no {direction} layout")
    missing = {f.name for f in layout.fields} ^ set(values)
    if missing:
        raise MessageError(f"{name}: fields mismatch: {sorted(missing)}")
    flat: list = []
    for f in layout.fields:
        v = values[f.name]
        flat.extend(v if f.count > 1 else [v])
    header = bytes([wire_type(proto, name, direction), seq & 0xFF])
    try:
        return header + _struct(layout).pack(*flat)
    except struct.error as exc:
        raise MessageError(f"{name}: {exc}") from exc


def decode(proto: Protocol, payload: bytes, direction: str) -> Decoded:
    """Inverse of encode(); raises MessageError for unknown types or bad lengths."""
    if len(payload) < 2:
        raise MessageError(f"payload of {len(payload)} bytes has no header")
    wtype, seq, body = payload[0], payload[1], payload[2:]
    flag = proto.reply_flag if direction == "to_host" else 0
    for msg in proto.messages:
        layout: Layout | None = getattr(msg, direction)
        if layout is not None and (msg.id | flag) == wtype:
            break
    else:
        raise MessageError(f"unknown {proto.name} {direction} type 0x{wtype:02X}")
    st = _struct(layout)
    if len(body) != st.size:
        raise MessageError(f"{msg.name}: body is {len(body)} bytes, expected {st.size}")
    flat = list(st.unpack(body))
    fields = {}
    for f in layout.fields:
        if f.count > 1:
            fields[f.name], flat = tuple(flat[: f.count]), flat[f.count :]
        else:
            fields[f.name] = flat.pop(0)
    return Decoded(msg.name, seq, fields)
