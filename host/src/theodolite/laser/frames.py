"""CCPU frames on the host: decode the FPGA's byte stream into Capture and Status frames.

    reader = CcpuFrameReader()
    for frame in reader.feed(chunk):          # bytes from a serial port, a pty or a file
        if isinstance(frame, Capture): ...
    reader.stats.crc_errors, reader.stats.resyncs, reader.stats.seq_gaps

The reader never raises on bad input: a frame with a bad CRC, bad stuffing, the wrong length
or an unknown type is counted and dropped, and decoding carries on at the next frame (SLIP's
END byte is the resynchronisation point). Layouts come from protocol/ccpu.toml through the
generated theodolite.protocol.ccpu_spec; commands are encoded with encode_command().
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from theodolite.protocol import messages
from theodolite.protocol.ccpu_spec import PROTOCOL
from theodolite.protocol.slip import FrameDecoder, FrameError, encode_frame
from theodolite.transport import CorruptFrame, SerialTransport

LASER_NAMES = ("A", "C", "D")  # laser index in frames -> name
CAPTURE_FLAGS = PROTOCOL.enums["capture_flag"]
FAULT_BITS = PROTOCOL.enums["fault_bit"]
MODES = PROTOCOL.enums["mode"]
MODE_NAMES = {v: k.lower() for k, v in MODES.items()}


def _names(bits: int, table: dict[str, int]) -> tuple[str, ...]:
    return tuple(name for name, bit in table.items() if bits >> bit & 1)


@dataclass(frozen=True)
class Capture:
    """One laser window: for each photodiode the widest pulse's edges.

    fall_count is the encoder count since the motor's beam-break and width the pulse's length
    in encoder steps, so the rise is at rise_count = fall_count - width (below zero when the
    beam-break came inside the pulse); rise_dt/fall_dt are the clocks from the
    last encoder step to the edge and rise_span/fall_span the clocks between the steps around
    it, so an edge sits at count + dt / span counts. pulses[j] = 0 means photodiode j saw
    nothing; > 1 a reflection (the widest pulse is reported)."""

    seq: int
    laser: int
    flags: int
    rev_count: int
    start_count: int
    fall_count: tuple[int, ...]
    width: tuple[int, ...]
    rise_dt: tuple[int, ...]
    rise_span: tuple[int, ...]
    fall_dt: tuple[int, ...]
    fall_span: tuple[int, ...]
    pulses: tuple[int, ...]

    @property
    def rise_count(self) -> tuple[int, ...]:
        return tuple(f - w for f, w in zip(self.fall_count, self.width, strict=True))

    @property
    def laser_name(self) -> str:
        return LASER_NAMES[self.laser]

    @property
    def flag_names(self) -> tuple[str, ...]:
        return _names(self.flags, CAPTURE_FLAGS)

    def has(self, flag: str) -> bool:
        return bool(self.flags >> CAPTURE_FLAGS[flag] & 1)

    @property
    def hit(self) -> bool:
        return any(self.pulses) and not self.has("NO_HIT")


@dataclass(frozen=True)
class Status:
    """The CCPU's periodic status: mode, fault bits, measured counts per revolution."""

    seq: int
    mode: int
    faults: int
    laser_mask: int
    rev_counts: tuple[int, ...]
    clk_hz: int
    schema_hash: int
    commands_ok: int
    command_errors: int
    frames_dropped: int
    last_command_seq: int

    @property
    def mode_name(self) -> str:
        return MODE_NAMES.get(self.mode, f"unknown({self.mode})")

    @property
    def fault_names(self) -> tuple[str, ...]:
        return _names(self.faults, FAULT_BITS)

    @property
    def schema_matches(self) -> bool:
        """False when the FPGA was built from a different protocol definition."""
        return self.schema_hash == PROTOCOL.schema_hash


Frame = Capture | Status


@dataclass
class FrameStats:
    frames: int = 0  # frames decoded and understood
    captures: int = 0
    statuses: int = 0
    crc_errors: int = 0  # frames whose CRC failed
    resyncs: int = 0  # every frame dropped for any framing error (CRC included)
    unknown: int = 0  # good CRC, but an unknown type or a body of the wrong length
    seq_gaps: int = 0  # frames missing according to the sequence numbers
    errors_by_code: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {
            "frames": self.frames,
            "captures": self.captures,
            "statuses": self.statuses,
            "crc_errors": self.crc_errors,
            "resyncs": self.resyncs,
            "unknown": self.unknown,
            "seq_gaps": self.seq_gaps,
        }


class CcpuFrameReader:
    """Incremental CCPU frame decoder with statistics; feed it bytes in any chunks."""

    def __init__(self) -> None:
        self._decoder = FrameDecoder(PROTOCOL.max_payload)
        self._last_seq: int | None = None
        self.stats = FrameStats()

    def feed(self, data: bytes) -> list[Frame]:
        """Decode every whole frame in `data` (plus what earlier calls left pending)."""
        return self._collect(self._decoder.feed(data))

    def receive(self, transport: SerialTransport, timeout: float) -> list[Frame]:
        """The next good frame(s) from a SerialTransport; corrupt frames are counted."""
        try:
            payloads: Iterable[bytes | FrameError] = [transport.receive(timeout)]
        except CorruptFrame as exc:
            payloads = [exc.error]
        return self._collect(payloads)

    def _collect(self, events: Iterable[bytes | FrameError]) -> list[Frame]:
        out = []
        for event in events:
            if isinstance(event, FrameError):
                self._error(event.code)
                continue
            frame = self._decode(event)
            if frame is not None:
                out.append(frame)
        return out

    def _error(self, code: str) -> None:
        self.stats.resyncs += 1
        self.stats.errors_by_code[code] = self.stats.errors_by_code.get(code, 0) + 1
        if code == "BAD_CRC":
            self.stats.crc_errors += 1

    def _decode(self, payload: bytes) -> Frame | None:
        try:
            msg = messages.decode(PROTOCOL, payload, "to_host")
        except messages.MessageError:
            self.stats.unknown += 1
            return None
        seq = payload[1]
        if self._last_seq is not None:
            self.stats.seq_gaps += (seq - self._last_seq - 1) % 256
        self._last_seq = seq
        self.stats.frames += 1
        f: dict[str, Any] = {
            k: tuple(v) if isinstance(v, list | tuple) else v for k, v in msg.fields.items()
        }
        if msg.name == "CAPTURE":
            self.stats.captures += 1
            return Capture(seq=seq, **f)
        self.stats.statuses += 1
        return Status(seq=seq, **f)


class CommandEncoder:
    """Wire bytes for CCPU commands, numbering them (the STATUS reply echoes the last seq)."""

    def __init__(self) -> None:
        self.seq = 0

    def encode(self, name: str, **fields) -> bytes:
        self.seq = (self.seq + 1) % 256
        return encode_frame(messages.encode(PROTOCOL, name, "to_device", self.seq, **fields))

    def set_mode(self, mode: str) -> bytes:
        return self.encode("SET_MODE", mode=MODES[mode.upper()])

    def set_window(self, laser: int, lo: int, hi: int) -> bytes:
        return self.encode("SET_WINDOW", laser=laser, lo=lo & 0xFFFFFFFF, hi=hi & 0xFFFFFFFF)

    def set_config(self, laser_mask: int, glitch_width: int, motor_timeout_us: int) -> bytes:
        return self.encode(
            "SET_CONFIG",
            laser_mask=laser_mask,
            glitch_width=glitch_width,
            motor_timeout_us=motor_timeout_us,
        )

    def request_status(self) -> bytes:
        return self.encode("STATUS")
