"""Client for the Mona board's serial protocol (protocol/mona.toml)."""

from __future__ import annotations

from dataclasses import dataclass

from theodolite.errors import TheodoliteError
from theodolite.protocol import messages
from theodolite.protocol.mona_spec import PROTOCOL
from theodolite.transport import CorruptFrame, NoReply, SerialTransport

REQUEST_RETRIES = 2  # extra attempts after a lost or corrupted reply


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


class MonaClient:
    """Request/reply over a SerialTransport; each request carries a fresh sequence number."""

    def __init__(self, transport: SerialTransport):
        self.transport = transport
        self._seq = 0

    @classmethod
    def open(cls, port: str, **kwargs) -> MonaClient:
        return cls(SerialTransport(port, PROTOCOL.max_payload, **kwargs))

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
        while True:  # drop stale replies to earlier, retried requests
            reply = messages.decode(PROTOCOL, self.transport.receive(), "to_host")
            if reply.seq == seq:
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
