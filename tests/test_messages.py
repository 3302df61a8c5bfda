"""Message codec over the generated Mona spec."""

from __future__ import annotations

import pytest

from theodolite.protocol import messages
from theodolite.protocol.mona_spec import PROTOCOL

pytestmark = pytest.mark.host


def test_ping_reply_round_trip():
    fields = dict(
        fw_major=1, fw_minor=2, fw_patch=3, proto_major=1, proto_minor=0, schema_hash=0xDEADBEEF
    )
    payload = messages.encode(PROTOCOL, "PING", "to_host", 9, **fields)
    assert payload[:2] == bytes([0x81, 9])
    assert payload[-4:] == (0xDEADBEEF).to_bytes(4, "little")
    decoded = messages.decode(PROTOCOL, payload, "to_host")
    assert (decoded.name, decoded.seq, decoded.fields) == ("PING", 9, fields)


def test_wrong_length_and_unknown_type_are_refused():
    with pytest.raises(messages.MessageError, match="body is 1 bytes, expected 2"):
        messages.decode(PROTOCOL, bytes([0xFF, 0, 5]), "to_host")
    with pytest.raises(messages.MessageError, match="unknown mona to_host type 0x42"):
        messages.decode(PROTOCOL, bytes([0x42, 0]), "to_host")


def test_encode_refuses_missing_fields():
    with pytest.raises(messages.MessageError, match="fields mismatch"):
        messages.encode(PROTOCOL, "ERROR", "to_host", 0, code=1)


def test_device_error_names_the_code():
    from theodolite.bearing.client import DeviceError

    err = DeviceError("SET_WEIGHTS", PROTOCOL.enums["error"]["NOT_FINITE"])
    assert str(err) == "the board refused SET_WEIGHTS: NOT_FINITE"
