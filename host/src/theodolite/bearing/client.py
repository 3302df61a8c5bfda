"""Client for the Mona board's serial protocol (protocol/mona.toml, docs/firmware-avr.md)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from theodolite.bearing.weights import WINDOWS, Weights
from theodolite.errors import TheodoliteError
from theodolite.protocol import messages
from theodolite.protocol.mona_spec import PROTOCOL
from theodolite.transport import CorruptFrame, NoReply, SerialTransport

REQUEST_RETRIES = 2  # extra attempts after a lost or corrupted reply
READ_RAW_MAX_SETS = 16  # the firmware averages at most this many measurement sets
STREAM_REPLY_TIMEOUT_S = 2.0  # between streamed frames at the slowest rate, with simavr lag
BAM16_DEG = 360.0 / 65536.0  # the firmware's bearing unit
WINDOW_NAMES = {PROTOCOL.enums["window"][w.upper()]: w for w in WINDOWS}
SLOT_NAMES = {v: k for k, v in PROTOCOL.enums["weight_status"].items()}
EMIT_MODES = {k.lower(): v for k, v in PROTOCOL.enums["emit"].items()}
NO_NEIGHBOUR = PROTOCOL.enums["bearing_status"]["NO_NEIGHBOUR"]


class DeviceError(TheodoliteError):
    """The board answered a request with ERROR."""

    def __init__(self, request: str, code: int):
        names = {v: k for k, v in PROTOCOL.enums["error"].items()}
        self.code = code
        self.code_name = names.get(code, f"code {code}")
        super().__init__(f"the board refused {request}: {self.code_name}")


class VersionMismatch(TheodoliteError):
    """The firmware speaks a different protocol major version or schema."""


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
        )


class MonaClient:
    """Request/reply over a SerialTransport; each request carries a fresh sequence number."""

    def __init__(self, transport: SerialTransport):
        self.transport = transport
        self._seq = 0
        self._streamed: list[messages.Decoded] = []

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
        """Send one request and return the fields of its reply; raises DeviceError on ERROR."""
        last_error: Exception | None = None
        for _ in range(1 + REQUEST_RETRIES):
            self._seq = (self._seq + 1) & 0xFF
            self.transport.send(messages.encode(PROTOCOL, name, "to_device", self._seq, **fields))
            try:
                reply = self._reply_for(self._seq)
            except (NoReply, CorruptFrame) as exc:
                last_error = exc
                continue
            if reply.name == "ERROR":
                raise DeviceError(name, reply.fields["code"])
            if reply.name != name:
                raise TheodoliteError(f"{name} was answered with {reply.name}: firmware bug?")
            return reply.fields
        assert last_error is not None
        raise last_error

    def _reply_for(self, seq: int) -> messages.Decoded:
        while True:  # drop stale replies to earlier, retried requests; keep streamed frames
            try:
                reply = messages.decode(PROTOCOL, self.transport.receive(), "to_host")
            except messages.MessageError as exc:
                raise TheodoliteError(
                    f"undecodable reply from {self.transport.port}: {exc}"
                ) from None
            if reply.name == "BEARING":
                self._streamed.append(reply)
            elif reply.seq == seq:
                return reply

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
        return Weights(tuple(f["eta"]), tuple(f["lam"]), WINDOW_NAMES[f["window"]], f["robot_id"])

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

        slot, seq = self.set_weights(weights)
        back, expected = self.get_weights(), quantize(weights)
        if back != expected:
            raise TheodoliteError(
                f"read-back differs after the commit (slot {slot}, seq {seq}): board has "
                f"{back}, expected {expected}"
            )
        return slot, seq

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
        """Streamed bearings as they arrive (after start_stream); stops on a silent link."""
        while True:
            while self._streamed:
                yield Bearing.from_fields(self._streamed.pop(0).fields)
            reply = messages.decode(PROTOCOL, self.transport.receive(timeout), "to_host")
            if reply.name == "BEARING":
                self._streamed.append(reply)


def rate_to_sets(rate_hz: float, set_us: int) -> int:
    """The stream divider that gives at most rate_hz bearings per second."""
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise TheodoliteError(f"rate must be a positive number of Hz, got {rate_hz}")
    return max(1, min(0xFFFF, math.ceil(1e6 / (rate_hz * set_us))))
