"""Client for the Mona board's serial protocol (protocol/mona.toml, docs/firmware-avr.md)."""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from theodolite.bearing.scene import ADC_MAX
from theodolite.bearing.weights import SENSORS, WINDOWS, Weights, WeightsError
from theodolite.errors import DeviceFailure, TheodoliteError
from theodolite.protocol import messages
from theodolite.protocol.mona_spec import PROTOCOL
from theodolite.transport import REPLY_TIMEOUT_S, CorruptFrame, NoReply, SerialTransport

REQUEST_RETRIES = 2  # extra attempts after a lost or corrupted reply
READ_RAW_MAX_SETS = 16  # the firmware averages at most this many measurement sets
STREAM_REPLY_TIMEOUT_S = 2.0  # between streamed frames at the slowest rate, with simavr lag
# A request's whole life, retries included: a board that keeps streaming BEARING frames while
# the reply is lost must not keep the host waiting.
REQUEST_DEADLINE_S = (1 + REQUEST_RETRIES) * REPLY_TIMEOUT_S
STREAM_BACKLOG = 64  # BEARING frames kept while a request waits; older ones are dropped
BAM16_DEG = 360.0 / 65536.0  # the firmware's bearing unit
WINDOW_NAMES = {PROTOCOL.enums["window"][w.upper()]: w for w in WINDOWS}
SLOT_NAMES = {v: k for k, v in PROTOCOL.enums["weight_status"].items()}
EMIT_MODES = {k.lower(): v for k, v in PROTOCOL.enums["emit"].items()}
NO_NEIGHBOUR = PROTOCOL.enums["bearing_status"]["NO_NEIGHBOUR"]
RANGE_STATUS_NAMES = {v: k for k, v in PROTOCOL.enums["range_status"].items()}


class DeviceError(DeviceFailure):
    """The board answered a request with ERROR."""

    def __init__(self, request: str, code: int):
        names = {v: k for k, v in PROTOCOL.enums["error"].items()}
        self.code = code
        self.code_name = names.get(code, f"code {code}")
        super().__init__(f"the board refused {request}: {self.code_name}")


class VersionMismatch(DeviceFailure):
    """The firmware speaks a different protocol major version or schema."""


class BadReply(DeviceFailure):
    """A reply with a good CRC whose values the protocol does not allow."""


def _check_reply(reply: messages.Decoded) -> messages.Decoded:
    """Every enum field holds one of its values, and intensities lie in the ADC's range."""
    msg = next(m for m in PROTOCOL.messages if m.name == reply.name)
    layout = msg.to_host
    assert layout is not None  # decode() found the reply by its to_host layout
    for f in layout.fields:
        value = reply.fields[f.name]
        if f.enum is not None and value not in PROTOCOL.enums[f.enum].values():
            raise BadReply(
                f"{reply.name} reply has {f.name} = {value}, which is no {f.enum} value: "
                "is the firmware from this checkout? (theodolite bearing info)"
            )
    for name, top in (("s", ADC_MAX), ("active", SENSORS), ("centre", SENSORS - 1)):
        values = reply.fields.get(name)
        values = (values,) if isinstance(values, int) else values
        if values is not None and any(v > top for v in values):
            raise BadReply(
                f"{reply.name} reply has {name} = {max(values)}, above its range 0..{top}: "
                "firmware bug, or not a Mona board"
            )
    return reply


@dataclass(frozen=True)
class PingInfo:
    firmware_version: str
    protocol_version: str
    schema_hash: int


@dataclass(frozen=True)
class BoardInfo:
    """INFO: versions, which weights are in use, and the sampling configuration."""

    firmware_version: str
    protocol_version: str
    schema_hash: int
    weight_status: str  # DEFAULTS, SLOT_A or SLOT_B
    weight_seq: int
    robot_id: int
    window: str
    emit: str
    samples: int  # ADC samples per channel and measurement set
    set_us: int  # nominal duration of one measurement set


@dataclass(frozen=True)
class Bearing:
    """One bearing as the firmware computed it, with its quality and intensities."""

    deg: float  # 0 = IR1, clockwise positive; 0 when there is no neighbour
    valid: bool  # False: every intensity below the detection threshold
    angle_bam16: int
    signal: int  # sum of the window's intensities (counts)
    active: int  # sensors at or above the threshold
    saturated: int  # bit i: IR(i+1) saturated
    centre: int  # 0-based sensor at the window centre
    s: tuple[int, ...]  # IR1..IR8 intensities (counts)
    range_01mm: int = 0  # 0.1 mm; 0 with range_status NONE
    range_status: str = "NONE"  # OK, NEARER (an upper bound), FARTHER (a lower bound), NONE

    @property
    def range_cm(self) -> float | None:
        return None if self.range_status == "NONE" else self.range_01mm / 100.0

    @classmethod
    def from_fields(cls, f: dict) -> Bearing:
        return cls(
            deg=f["angle"] * BAM16_DEG,
            valid=f["status"] != NO_NEIGHBOUR,
            angle_bam16=f["angle"],
            signal=f["signal"],
            active=f["active"],
            saturated=f["saturated"],
            centre=f["centre"],
            s=tuple(f["s"]),
            range_01mm=f["range"],
            range_status=RANGE_STATUS_NAMES[f["range_status"]],
        )


class MonaClient:
    """Request/reply over a SerialTransport; each request carries a fresh sequence number."""

    def __init__(self, transport: SerialTransport):
        self.transport = transport
        self._seq = 0
        self._streamed: deque[messages.Decoded] = deque(maxlen=STREAM_BACKLOG)
        self.stream_errors = 0  # corrupted or undecodable frames skipped by streamed()

    @classmethod
    def open(cls, port: str, **kwargs) -> MonaClient:
        return cls(SerialTransport(port, PROTOCOL.max_payload, **kwargs))

    @classmethod
    def connect(cls, port: str, **kwargs) -> MonaClient:
        """open() and handshake(): a client for a board that speaks this protocol."""
        client = cls.open(port, **kwargs)
        try:
            client.handshake()
        except BaseException:
            client.close()
            raise
        return client

    def close(self) -> None:
        self.transport.close()

    def __enter__(self) -> MonaClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def request(self, name: str, **fields) -> dict:
        """Send one request and return the fields of its reply; raises DeviceError on ERROR,
        NoReply when no reply came within REQUEST_DEADLINE_S (retries included)."""
        last_error: Exception | None = None
        deadline = time.monotonic() + REQUEST_DEADLINE_S
        for _ in range(1 + REQUEST_RETRIES):
            if time.monotonic() >= deadline:
                break
            self._seq = (self._seq + 1) & 0xFF
            self.transport.send(messages.encode(PROTOCOL, name, "to_device", self._seq, **fields))
            try:
                reply = self._reply_for(name, self._seq, deadline)
            except (NoReply, CorruptFrame) as exc:
                last_error = exc
                continue
            if reply.name == "ERROR":
                raise DeviceError(name, reply.fields["code"])
            if reply.name != name:
                raise BadReply(f"{name} was answered with {reply.name}: firmware bug?")
            return reply.fields
        raise last_error or self._past_deadline(name, 0)

    def _past_deadline(self, name: str, streamed: int) -> NoReply:
        note = f", though it streamed {streamed} BEARING frames" if streamed else ""
        return NoReply(
            f"no reply from {self.transport.port} to {name} within the request deadline of "
            f"{REQUEST_DEADLINE_S:g} s{note}: is the firmware running at "
            f"{self.transport.baud} baud? (theodolite bearing info --port ...)"
        )

    def _reply_for(self, name: str, seq: int, deadline: float) -> messages.Decoded:
        streamed = 0
        while True:  # drop stale replies to earlier, retried requests; keep streamed frames
            left = deadline - time.monotonic()
            if left <= 0:
                raise self._past_deadline(name, streamed)
            try:
                payload = self.transport.receive(min(REPLY_TIMEOUT_S, left))
                reply = messages.decode(PROTOCOL, payload, "to_host")
            except NoReply:
                if time.monotonic() >= deadline:
                    raise self._past_deadline(name, streamed) from None
                raise
            except messages.MessageError as exc:
                raise BadReply(f"undecodable reply from {self.transport.port}: {exc}") from None
            if reply.name == "BEARING":
                self._streamed.append(reply)
                streamed += 1
            elif reply.seq == seq:
                return _check_reply(reply)

    def ping(self) -> PingInfo:
        f = self.request("PING")
        return PingInfo(
            f"{f['fw_major']}.{f['fw_minor']}.{f['fw_patch']}",
            f"{f['proto_major']}.{f['proto_minor']}",
            f["schema_hash"],
        )

    def handshake(self) -> PingInfo:
        """PING, then refuse a firmware built from a different protocol definition."""
        info = self.ping()
        ours = f"{PROTOCOL.major}.{PROTOCOL.minor}"
        if info.protocol_version.split(".")[0] != str(PROTOCOL.major):
            raise VersionMismatch(
                f"firmware {info.firmware_version} speaks protocol {info.protocol_version}, "
                f"this host speaks {ours}: flash a matching firmware (make -C firmware-avr flash)"
            )
        if info.schema_hash != PROTOCOL.schema_hash:
            raise VersionMismatch(
                f"firmware {info.firmware_version} was built from protocol schema "
                f"0x{info.schema_hash:08X}, this host has 0x{PROTOCOL.schema_hash:08X} "
                f"(both {ours}): rebuild and flash the firmware from this checkout"
            )
        return info

    def info(self) -> BoardInfo:
        f = self.request("INFO")
        if not f["set_us"] or not f["samples"]:
            raise BadReply(
                f"INFO reports {f['samples']} samples in {f['set_us']} us per set: the board's "
                "sampling is not configured (firmware bug?)"
            )
        emit_names = {v: k for k, v in EMIT_MODES.items()}
        return BoardInfo(
            firmware_version=f"{f['fw_major']}.{f['fw_minor']}.{f['fw_patch']}",
            protocol_version=f"{f['proto_major']}.{f['proto_minor']}",
            schema_hash=f["schema_hash"],
            weight_status=SLOT_NAMES[f["weight_status"]],
            weight_seq=f["weight_seq"],
            robot_id=f["robot_id"],
            window=WINDOW_NAMES[f["window"]],
            emit=emit_names[f["emit"]],
            samples=f["samples"],
            set_us=f["set_us"],
        )

    def read_raw(self, samples: int = 4) -> np.ndarray:
        """Ambient-corrected intensities IR1..IR8 (counts), averaged over `samples` sets."""
        if not 1 <= samples <= READ_RAW_MAX_SETS:
            raise TheodoliteError(f"samples must be 1..{READ_RAW_MAX_SETS}, got {samples}")
        f = self.request("READ_RAW", sets=samples)
        return np.asarray(f["s"], dtype=np.int64)

    def get_bearing(self) -> Bearing:
        return Bearing.from_fields(self.request("GET_BEARING"))

    def get_weights(self) -> Weights:
        f = self.request("GET_WEIGHTS")
        try:
            return Weights(
                tuple(f["eta"]), tuple(f["lam"]), WINDOW_NAMES[f["window"]], f["robot_id"]
            )
        except WeightsError as exc:
            raise BadReply(f"the board holds weights no firmware should accept: {exc}") from None

    def weight_store(self) -> tuple[str, int]:
        """(DEFAULTS | SLOT_A | SLOT_B, sequence number) of the weights in use."""
        f = self.request("GET_WEIGHTS")
        return SLOT_NAMES[f["weight_status"]], f["weight_seq"]

    def set_weights(self, weights: Weights) -> tuple[str, int]:
        """Commit weights to the board's EEPROM; returns (slot, sequence number)."""
        codes = PROTOCOL.enums["window"]
        f = self.request(
            "SET_WEIGHTS",
            eta=weights.eta,
            lam=weights.lam,
            window=codes[weights.window.upper()],
            robot_id=weights.robot_id,
        )
        return SLOT_NAMES[f["weight_status"]], f["weight_seq"]

    def upload(self, weights: Weights) -> tuple[str, int]:
        """set_weights, then read back: raises unless the board now holds exactly what the
        firmware stores for `weights` (their Q2.14 codes); returns (slot, sequence number)."""
        from theodolite.bearing.kernel import quantize

        check = f"check with `theodolite bearing info --port {self.transport.port}`"
        try:
            slot, seq = self.set_weights(weights)
        except DeviceError:
            raise  # the board refused: nothing was written
        except DeviceFailure as exc:
            raise DeviceFailure(
                f"{exc}; SET_WEIGHTS was sent, so the board may or may not hold the new "
                f"weights: {check} (slot and sequence) and upload again"
            ) from None
        except KeyboardInterrupt:
            raise KeyboardInterrupt(
                f"during SET_WEIGHTS: the board may or may not hold the new weights: {check}"
            ) from None
        try:
            back, expected = self.get_weights(), quantize(weights)
        except (DeviceFailure, KeyboardInterrupt) as exc:
            done = f"the new weights were committed (slot {slot.split('_')[1]}, sequence {seq})"
            if isinstance(exc, KeyboardInterrupt):
                raise KeyboardInterrupt(f"{done} but not read back: {check}") from None
            raise DeviceFailure(f"{done} but reading them back failed: {exc}; {check}") from None
        if back != expected:
            raise TheodoliteError(
                f"read-back differs after the commit (slot {slot}, seq {seq}): board has "
                f"{back}, expected {expected}"
            )
        return slot, seq

    def set_correction(self, corr) -> tuple[str, int]:
        """Commit a range model and bearing correction (bearing.correction.Correction) to the
        board's EEPROM and read it back; returns (slot, sequence number)."""
        f = self.request(
            "SET_CORRECTION",
            flags=corr.flags,
            emitter_gain=corr.gain_code(),
            range_h=corr.range_q11,
            gain_g=corr.gain_q5,
            bearing_c=corr.bearing_steps,
        )
        back = self.request("GET_CORRECTION")
        sent = (corr.flags, tuple(corr.range_q11), tuple(corr.gain_q5), tuple(corr.bearing_steps))
        got = (
            back["flags"],
            tuple(back["range_h"]),
            tuple(back["gain_g"]),
            tuple(back["bearing_c"]),
        )
        if got != sent:
            raise TheodoliteError("correction read-back differs after the commit")
        return SLOT_NAMES[f["correction_status"]], f["correction_seq"]

    def correction_state(self) -> tuple[str, int, int]:
        """(DEFAULTS | SLOT_A | SLOT_B, sequence number, flags) of the correction in use."""
        f = self.request("INFO")
        return SLOT_NAMES[f["correction_status"]], f["correction_seq"], f["correction_flags"]

    def set_weights_raw(self, eta, lam, window: int, robot_id: int = 0) -> tuple[str, int]:
        """SET_WEIGHTS without host-side validation (to see the firmware refuse bad values)."""
        f = self.request(
            "SET_WEIGHTS", eta=tuple(eta), lam=tuple(lam), window=window, robot_id=robot_id
        )
        return SLOT_NAMES[f["weight_status"]], f["weight_seq"]

    def emit(self, mode: str) -> None:
        if mode not in EMIT_MODES:
            raise TheodoliteError(f"emit mode {mode!r} is unknown: use {', '.join(EMIT_MODES)}")
        self.request("EMIT", mode=EMIT_MODES[mode])

    def start_stream(self, sets: int) -> int:
        """BEARING frames after every `sets` measurement sets; returns the divider in use."""
        if not 1 <= sets <= 0xFFFF:
            raise TheodoliteError(f"stream divider must be 1..65535 sets, got {sets}")
        return self.request("STREAM", sets=sets)["sets"]

    def stop_stream(self) -> None:
        self.request("STREAM", sets=0)
        self._streamed.clear()

    def streamed(self, timeout: float = STREAM_REPLY_TIMEOUT_S) -> Iterator[Bearing]:
        """Streamed bearings as they arrive (after start_stream); raises NoReply when no
        BEARING came for `timeout` s. Corrupted and undecodable frames are skipped (counted
        in stream_errors); a BEARING with impossible values is a BadReply."""
        last = time.monotonic()
        while True:
            while self._streamed:
                last = time.monotonic()
                yield Bearing.from_fields(_check_reply(self._streamed.popleft()).fields)
            left = last + timeout - time.monotonic()
            if left <= 0:
                raise NoReply(f"no BEARING from {self.transport.port} for {timeout:g} s")
            try:
                reply = messages.decode(PROTOCOL, self.transport.receive(left), "to_host")
            except (CorruptFrame, messages.MessageError):
                self.stream_errors += 1
                continue
            if reply.name == "BEARING":
                self._streamed.append(reply)


def rate_to_sets(rate_hz: float, set_us: int) -> int:
    """The stream divider that gives at most rate_hz bearings per second."""
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise TheodoliteError(f"rate must be a positive number of Hz, got {rate_hz}")
    return max(1, min(0xFFFF, math.ceil(1e6 / (rate_hz * set_us))))
