"""MonaClient against a scripted transport: the version handshake, stale and streamed frames."""

from __future__ import annotations

import pytest

from theodolite.bearing.client import MonaClient, VersionMismatch, rate_to_sets
from theodolite.errors import TheodoliteError
from theodolite.protocol import messages
from theodolite.protocol.mona_spec import PROTOCOL

pytestmark = pytest.mark.host


class ScriptedTransport:
    """Answers each request with the payloads a function returns (no device involved)."""

    port = "scripted"

    def __init__(self, answer):
        self.answer = answer
        self.queue: list[bytes] = []

    def send(self, payload: bytes) -> None:
        req = messages.decode(PROTOCOL, payload, "to_device")
        self.queue.extend(self.answer(req))

    def receive(self, timeout: float = 0.5) -> bytes:
        return self.queue.pop(0)

    def close(self) -> None:
        pass


def ping_reply(seq, major=PROTOCOL.major, schema=PROTOCOL.schema_hash):
    return messages.encode(
        PROTOCOL,
        "PING",
        "to_host",
        seq,
        fw_major=0,
        fw_minor=9,
        fw_patch=1,
        proto_major=major,
        proto_minor=3,
        schema_hash=schema,
    )


def test_handshake_accepts_the_same_protocol():
    client = MonaClient(ScriptedTransport(lambda req: [ping_reply(req.seq)]))
    assert client.handshake().firmware_version == "0.9.1"


def test_handshake_refuses_another_major_version_naming_both():
    client = MonaClient(ScriptedTransport(lambda req: [ping_reply(req.seq, major=7)]))
    with pytest.raises(VersionMismatch, match=r"speaks protocol 7\.3, this host speaks 2\.0"):
        client.handshake()


def test_handshake_refuses_another_schema_naming_both_hashes():
    client = MonaClient(ScriptedTransport(lambda req: [ping_reply(req.seq, schema=0x12345678)]))
    with pytest.raises(
        VersionMismatch, match=f"0x12345678, this host has 0x{PROTOCOL.schema_hash:08X}"
    ):
        client.handshake()


def bearing_frame(seq):
    return messages.encode(
        PROTOCOL,
        "BEARING",
        "to_host",
        seq,
        status=0,
        angle=4096,
        signal=10,
        active=2,
        saturated=0,
        centre=0,
        range=1234,
        range_status=0,
        s=(1,) * 8,
    )


def test_stale_replies_are_dropped_and_streamed_frames_kept():
    def answer(req):
        # A stale PING reply, a streamed frame whose seq collides, then the real reply.
        return [ping_reply(req.seq - 1), bearing_frame(req.seq), ping_reply(req.seq)]

    client = MonaClient(ScriptedTransport(answer))
    assert client.ping().protocol_version == f"{PROTOCOL.major}.3"
    first = next(client.streamed())
    assert first.deg == pytest.approx(22.5) and first.valid


def test_rate_to_sets():
    assert rate_to_sets(10.0, 3328) == 31  # 10 Hz needs a frame every 31 sets of 3.3 ms
    assert rate_to_sets(1e6, 3328) == 1
    with pytest.raises(TheodoliteError, match="positive"):
        rate_to_sets(0.0, 3328)
