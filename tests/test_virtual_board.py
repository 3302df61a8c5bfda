"""The firmware ELF boots in simavr and answers the protocol over a real pty with pyserial."""

from __future__ import annotations

import pytest

from theodolite import __version__
from theodolite.bearing.client import MonaClient
from theodolite.protocol import messages
from theodolite.protocol.mona_spec import PROTOCOL

pytestmark = pytest.mark.avr


def test_ping_reports_the_firmware_version(virtual_board):
    assert virtual_board.port.startswith("/dev/pts/")
    with MonaClient.open(virtual_board.port) as client:
        info = client.handshake()
    assert info.firmware_version == __version__
    assert info.protocol_version == f"{PROTOCOL.major}.{PROTOCOL.minor}"
    assert info.schema_hash == PROTOCOL.schema_hash


def test_unknown_command_gets_its_error(virtual_board):
    with MonaClient.open(virtual_board.port) as client:
        client.transport.send(bytes([0x55, 0x10]))
        reply = messages.decode(PROTOCOL, client.transport.receive(), "to_host")
    assert reply.name == "ERROR" and reply.seq == 0x10
    assert reply.fields == {
        "request_type": 0x55,
        "code": PROTOCOL.enums["error"]["UNKNOWN_COMMAND"],
    }


@pytest.mark.parametrize(
    "raw,code",
    [
        (bytes([0xC0, 0x01, 0x07, 0x00, 0x00, 0xC0]), "BAD_CRC"),
        (bytes([0xC0, 0x01, 0xC0]), "TRUNCATED"),
        (bytes([0xC0, 0x01, 0xDB, 0x41, 0x00, 0x00, 0xC0]), "BAD_STUFFING"),
        (bytes([0xC0]) + bytes(PROTOCOL.max_payload + 3) + bytes([0xC0]), "OVERSIZED"),
    ],
    ids=["bad-crc", "truncated", "bad-stuffing", "oversized"],
)
def test_corrupted_frames_get_distinct_errors(virtual_board, raw, code):
    with MonaClient.open(virtual_board.port) as client:
        client.transport.write_raw(raw)
        reply = messages.decode(PROTOCOL, client.transport.receive(), "to_host")
        assert reply.name == "ERROR"
        assert reply.fields["code"] == PROTOCOL.enums["error"][code]
        assert client.ping().firmware_version == __version__  # still serving after the error


def test_ping_with_a_body_gets_bad_length(virtual_board):
    with MonaClient.open(virtual_board.port) as client:
        client.transport.send(bytes([0x01, 0x21, 0x99]))
        reply = messages.decode(PROTOCOL, client.transport.receive(), "to_host")
    assert reply.name == "ERROR" and reply.seq == 0x21
    assert reply.fields == {"request_type": 0x01, "code": PROTOCOL.enums["error"]["BAD_LENGTH"]}
