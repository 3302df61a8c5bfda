"""Load and check machine-readable protocol definitions (a folder like the checkout's protocol/).

This is the code generator's input side; the package itself uses the generated modules, so an
installed `theodolite` never needs the TOML files at run time.
"""

from __future__ import annotations

import hashlib
import json
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

SCALAR_TYPES = {  # definition type -> (struct code, C type, size in bytes)
    "u8": ("B", "uint8_t", 1),
    "i8": ("b", "int8_t", 1),
    "u16": ("H", "uint16_t", 2),
    "i16": ("h", "int16_t", 2),
    "u32": ("I", "uint32_t", 4),
    "i32": ("i", "int32_t", 4),
    "f32": ("f", "float", 4),
}
HEADER_BYTES = 2  # type + seq in front of every body
CRC_BYTES = 2
_TYPE_RE = re.compile(r"^(?P<base>[a-z0-9]+)(\[(?P<count>[1-9][0-9]*)\])?$")
_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")


class SchemaError(ValueError):
    """A protocol definition file is malformed."""


@dataclass(frozen=True)
class Field:
    name: str
    base: str  # one of SCALAR_TYPES
    count: int  # 1 for a scalar, N for an array
    enum: str | None = None

    @property
    def size(self) -> int:
        return SCALAR_TYPES[self.base][2] * self.count


@dataclass(frozen=True)
class Layout:
    """One direction of one message: the body after type and seq."""

    fields: tuple[Field, ...]

    @property
    def size(self) -> int:
        return sum(f.size for f in self.fields)


@dataclass(frozen=True)
class Message:
    name: str
    id: int
    doc: str
    to_device: Layout | None
    to_host: Layout | None


@dataclass(frozen=True)
class Protocol:
    name: str
    major: int
    minor: int
    max_payload: int
    reply_flag: int
    enums: dict[str, dict[str, int]]
    messages: tuple[Message, ...]
    schema_hash: int


@dataclass(frozen=True)
class Framing:
    slip: dict[str, int]
    crc: dict[str, int | str]
    decode_errors: dict[str, int]


def _load_toml(path: Path) -> dict:
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise SchemaError(f"{path}: {exc}") from exc


def load_framing(directory: Path) -> tuple[Framing, dict]:
    raw = _load_toml(directory / "framing.toml")
    return Framing(raw["slip"], raw["crc"], raw["decode_errors"]), raw


def _parse_field(where: str, raw: dict, enums: dict) -> Field:
    name = raw.get("name", "")
    if not _NAME_RE.match(name):
        raise SchemaError(f"{where}: field name {name!r} must be lower_snake_case")
    m = _TYPE_RE.match(raw.get("type", ""))
    if not m or m["base"] not in SCALAR_TYPES:
        raise SchemaError(f"{where}.{name}: unknown type {raw.get('type')!r}")
    enum = raw.get("enum")
    if enum is not None and enum not in enums:
        raise SchemaError(f"{where}.{name}: unknown enum {enum!r}")
    return Field(name, m["base"], int(m["count"] or 1), enum)


def _parse_layout(where: str, raw: list | None, enums: dict) -> Layout | None:
    if raw is None:
        return None
    fields = tuple(_parse_field(where, f, enums) for f in raw)
    names = [f.name for f in fields]
    if len(set(names)) != len(names):
        raise SchemaError(f"{where}: duplicate field names")
    return Layout(fields)


def schema_hash(framing_raw: dict, protocol_raw: dict) -> int:
    """First 32 bits of SHA-256 over the canonical JSON of framing and protocol definitions."""
    canonical = json.dumps([framing_raw, protocol_raw], sort_keys=True, separators=(",", ":"))
    return int.from_bytes(hashlib.sha256(canonical.encode()).digest()[:4], "big")


def load_protocol(directory: Path, name: str) -> Protocol:
    path = directory / f"{name}.toml"
    raw = _load_toml(path)
    _, framing_raw = load_framing(directory)
    head = raw["protocol"]
    enums = {k: dict(v) for k, v in raw.get("enums", {}).items()}
    messages = []
    for m in raw.get("message", []):
        where = f"{path.name}:{m.get('name')}"
        if not re.match(r"^[A-Z][A-Z0-9_]*$", m.get("name", "")):
            raise SchemaError(f"{where}: message name must be UPPER_SNAKE_CASE")
        msg = Message(
            m["name"],
            int(m["id"]),
            m.get("doc", ""),
            _parse_layout(where + ".to_device", m.get("to_device"), enums),
            _parse_layout(where + ".to_host", m.get("to_host"), enums),
        )
        for layout in (msg.to_device, msg.to_host):
            if layout and HEADER_BYTES + layout.size > head["max_payload"]:
                raise SchemaError(f"{where}: body of {layout.size} bytes exceeds max_payload")
        messages.append(msg)
    _check_unique_ids(path, messages, head["reply_flag"])
    return Protocol(
        head["name"],
        head["major"],
        head["minor"],
        head["max_payload"],
        head["reply_flag"],
        enums,
        tuple(messages),
        schema_hash(framing_raw, raw),
    )


def _check_unique_ids(path: Path, messages: list[Message], reply_flag: int) -> None:
    """Wire types must be unique per direction (the two directions never share a decoder)."""
    for direction in ("to_device", "to_host"):
        seen: dict[int, str] = {}
        for msg in messages:
            if getattr(msg, direction) is None:
                continue
            wire = msg.id | (reply_flag if direction == "to_host" else 0)
            if wire in seen:
                raise SchemaError(
                    f"{path.name}: {direction} type 0x{wire:02X} is used by both "
                    f"{seen[wire]} and {msg.name}"
                )
            seen[wire] = msg.name
