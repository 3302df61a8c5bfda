"""The firmware's EEPROM weight record (firmware-avr/src/weight_store.c) on the host.

`theodolite bearing export-eeprom` writes a weights file as an EEPROM image: Intel HEX
(`.eep`, for `avrdude -U eeprom:w:FILE:i`) or a raw 4 KiB image (`.bin`, what the virtual
board's --eeprom file holds). The layout is docs/firmware-avr.md, "EEPROM weight store".
"""

from __future__ import annotations

import struct
from pathlib import Path

from theodolite.bearing.correction import Correction
from theodolite.bearing.kernel import WINDOW_CODES, weight_codes
from theodolite.bearing.weights import WINDOWS, Weights
from theodolite.errors import TheodoliteError
from theodolite.fileio import atomic_write_bytes, atomic_write_text
from theodolite.protocol.crc import crc16

EEPROM_BYTES = 4096  # ATmega2560
MAGIC = 0x4D57
LAYOUT = 1
SLOTS = {"A": 0x000, "B": 0x040}
RECORD = struct.Struct("<HBBHH8H8H")  # magic, layout, window, seq, robot_id, eta, lambda
RECORD_BYTES = RECORD.size + 2  # + CRC-16/CCITT-FALSE of the rest
HEX_LINE_BYTES = 16
# The correction record (range model + bearing correction) beside the weights.
CORR_MAGIC = 0x4D43
CORR_LAYOUT = 1
CORR_SLOTS = {"A": 0x080, "B": 0x100}
CORR_RECORD = struct.Struct("<HBBHH9h9b45b")  # magic, layout, flags, seq, gain, H, G, C
CORR_RECORD_BYTES = CORR_RECORD.size + 2


class EepromImageError(TheodoliteError):
    """An EEPROM image or record that cannot be written or read."""


def encode_record(weights: Weights, seq: int = 1) -> bytes:
    """The 42-byte record the firmware's store_commit writes for these weights."""
    if not 0 <= seq <= 0xFFFF:
        raise EepromImageError(f"sequence number {seq} must be 0..65535")
    eta, lam = weight_codes(weights)
    body = RECORD.pack(
        MAGIC, LAYOUT, WINDOW_CODES[weights.window], seq, weights.robot_id, *eta, *lam
    )
    return body + struct.pack("<H", crc16(body))


def decode_record(record: bytes) -> tuple[Weights, int] | None:
    """(weights, seq) of a valid record, None for an erased, torn or corrupt one."""
    if len(record) < RECORD_BYTES:
        return None
    body, (crc,) = record[: RECORD.size], struct.unpack("<H", record[RECORD.size : RECORD_BYTES])
    fields = RECORD.unpack(body)
    magic, layout, window, seq, robot_id = fields[:5]
    codes = fields[5:]
    if magic != MAGIC or layout != LAYOUT or crc != crc16(body) or window >= len(WINDOWS):
        return None
    if max(codes) > 2 * 16384:
        return None
    eta = tuple(q / 16384 for q in codes[:8])
    lam = tuple(q / 16384 for q in codes[8:])
    return Weights(eta, lam, WINDOWS[window], robot_id), seq


def encode_correction(corr: Correction, seq: int = 1) -> bytes:
    """The 82-byte record the firmware's corr_store_commit writes for this correction."""
    body = CORR_RECORD.pack(
        CORR_MAGIC,
        CORR_LAYOUT,
        corr.flags,
        seq,
        corr.gain_code(),
        *corr.range_q11,
        *corr.gain_q5,
        *corr.bearing_steps,
    )
    return body + struct.pack("<H", crc16(body))


def image(weights: Weights, slot: str = "A", seq: int = 1, corr: Correction | None = None) -> bytes:
    """A whole erased EEPROM (0xFF) holding one record in `slot` (and the correction's)."""
    if slot not in SLOTS:
        raise EepromImageError(f"slot {slot!r} is unknown: use A or B")
    if not 0 <= seq <= 0xFFFF:
        raise EepromImageError(f"sequence number {seq} must be 0..65535")
    data = bytearray(b"\xff" * EEPROM_BYTES)
    rec = encode_record(weights, seq)
    data[SLOTS[slot] : SLOTS[slot] + RECORD_BYTES] = rec
    if corr is not None:
        at = CORR_SLOTS[slot]
        data[at : at + CORR_RECORD_BYTES] = encode_correction(corr, seq)
    return bytes(data)


def weights_in_image(data: bytes) -> tuple[Weights, str, int] | None:
    """What the firmware boots with: (weights, slot, seq) of the newest valid slot, or None."""
    found = []
    for name, offset in SLOTS.items():
        rec = decode_record(data[offset : offset + RECORD_BYTES])
        if rec:
            found.append((rec[0], name, rec[1]))
    if len(found) == 2:
        ahead = (found[0][2] - found[1][2]) & 0xFFFF  # int16(seq_a - seq_b) > 0: A is newer
        return found[0] if 0 < ahead < 0x8000 else found[1]
    return found[0] if found else None


def intel_hex(data: bytes) -> str:
    """Intel HEX records for data at address 0, skipping all-0xFF lines (erased EEPROM)."""
    lines = []
    for addr in range(0, len(data), HEX_LINE_BYTES):
        chunk = data[addr : addr + HEX_LINE_BYTES]
        if chunk == b"\xff" * len(chunk):
            continue
        rec = bytes([len(chunk), addr >> 8, addr & 0xFF, 0]) + chunk
        lines.append(f":{rec.hex().upper()}{(-sum(rec)) & 0xFF:02X}")
    lines.append(":00000001FF")
    return "\n".join(lines) + "\n"


def write_image(
    path, weights: Weights, slot: str = "A", seq: int = 1, corr: Correction | None = None
) -> str:
    """Write .eep/.hex (Intel HEX) or .bin (raw 4 KiB) atomically; returns the format used."""
    path = Path(path)
    data = image(weights, slot, seq, corr)
    if path.suffix.lower() in (".eep", ".hex"):
        atomic_write_text(path, intel_hex(data))
        return "Intel HEX"
    if path.suffix.lower() == ".bin":
        atomic_write_bytes(path, data)
        return "raw 4 KiB image"
    raise EepromImageError(
        f"cannot tell the format of {path}: name it .eep or .hex (Intel HEX) or .bin (raw)"
    )
