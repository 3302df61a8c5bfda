"""SLIP framing with a trailing big-endian CRC-16 (protocol/framing.toml).

encode_frame() builds END, stuffed(payload || crc), END. FrameDecoder is fed bytes as they arrive
and yields one event per frame: the payload, or a FrameError naming what was wrong. It
resynchronises at the next END after any error, so one bad frame never swallows the next.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from theodolite.protocol.crc import crc16
from theodolite.protocol.framing_spec import (
    CRC_BYTES,
    DECODE_ERRORS,
    HEADER_BYTES,
    SLIP_END,
    SLIP_ESC,
    SLIP_ESC_END,
    SLIP_ESC_ESC,
)

_STUFF = {SLIP_END: bytes([SLIP_ESC, SLIP_ESC_END]), SLIP_ESC: bytes([SLIP_ESC, SLIP_ESC_ESC])}
_UNSTUFF = {SLIP_ESC_END: SLIP_END, SLIP_ESC_ESC: SLIP_ESC}


@dataclass(frozen=True)
class FrameError:
    """A frame the decoder rejected; code is one of framing.toml's decode_errors."""

    code: str
    length: int  # bytes received for the frame before it was rejected

    @property
    def number(self) -> int:
        return DECODE_ERRORS[self.code]


def stuff(data: bytes) -> bytes:
    return b"".join(_STUFF.get(b, bytes([b])) for b in data)


def encode_frame(payload: bytes) -> bytes:
    """END + stuffed(payload || crc16 big-endian) + END."""
    body = payload + crc16(payload).to_bytes(CRC_BYTES, "big")
    return bytes([SLIP_END]) + stuff(body) + bytes([SLIP_END])


class FrameDecoder:
    """Incremental SLIP + CRC decoder; max_payload bounds type + seq + body."""

    def __init__(self, max_payload: int):
        self.max_payload = max_payload
        self._buf = bytearray()
        self._escaped = False
        self._error: str | None = None  # set once a frame is known bad; cleared at END
        self._received = 0

    @property
    def pending(self) -> int:
        """Bytes of a frame received so far (for "partial frame (N bytes)" messages)."""
        return self._received

    def feed(self, data: bytes) -> Iterator[bytes | FrameError]:
        for byte in data:
            event = self._push(byte)
            if event is not None:
                yield event

    def _push(self, byte: int) -> bytes | FrameError | None:
        if byte == SLIP_END:
            return self._end()
        self._received += 1
        if self._error:
            return None
        if self._escaped:
            self._escaped = False
            if byte not in _UNSTUFF:
                self._error = "BAD_STUFFING"
                return None
            byte = _UNSTUFF[byte]
        elif byte == SLIP_ESC:
            self._escaped = True
            return None
        if len(self._buf) >= self.max_payload + CRC_BYTES:
            self._error = "OVERSIZED"
            return None
        self._buf.append(byte)
        return None

    def _end(self) -> bytes | FrameError | None:
        buf, received = bytes(self._buf), self._received
        error = self._error or ("BAD_STUFFING" if self._escaped else None)  # ESC then END
        self._buf.clear()
        self._escaped = False
        self._error = None
        self._received = 0
        if received == 0:
            return None  # back-to-back ENDs: idle line or the leading END of a frame
        if error:
            return FrameError(error, received)
        if len(buf) < HEADER_BYTES + CRC_BYTES:
            return FrameError("TRUNCATED", received)
        if crc16(buf) != 0:
            return FrameError("BAD_CRC", received)
        return buf[:-CRC_BYTES]
