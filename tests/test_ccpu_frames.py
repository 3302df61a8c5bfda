"""CCPU frame reader: decodes CAPTURE and STATUS in any chunking, resynchronises after
corruption and counts what it dropped; commands encode to the to_device layouts."""

from __future__ import annotations

import random

import pytest

from theodolite.laser.frames import Capture, CcpuFrameReader, CommandEncoder, Status
from theodolite.protocol import messages
from theodolite.protocol.ccpu_spec import PROTOCOL
from theodolite.protocol.slip import FrameDecoder, encode_frame

pytestmark = pytest.mark.host

CAPTURE = dict(
    laser=2,
    flags=0b10100,
    rev_count=20504,
    start_count=17,
    fall_count=(10270, 10330, 0, 0xC0DB),
    width=(20, 30, 0, 0xDBC0),
    rise_dt=(5, 200, 0, 0xC0),
    rise_span=(234, 240, 0, 0xDB),
    fall_dt=(1, 2, 0, 3),
    fall_span=(230, 236, 0, 4),
    pulses=(1, 2, 0, 1),
)
STATUS = dict(
    mode=2,
    faults=0b1000001,
    laser_mask=7,
    rev_counts=(20504, 20503, 20504),
    clk_hz=48_000_000,
    schema_hash=PROTOCOL.schema_hash,
    commands_ok=3,
    command_errors=1,
    frames_dropped=0,
    last_command_seq=9,
)


def wire(name: str, seq: int, fields: dict) -> bytes:
    return encode_frame(messages.encode(PROTOCOL, name, "to_host", seq, **fields))


def test_frames_decode_in_any_chunking():
    stream = wire("STATUS", 0, STATUS) + wire("CAPTURE", 1, CAPTURE) + wire("CAPTURE", 2, CAPTURE)
    rng = random.Random(1)
    reader = CcpuFrameReader()
    frames = []
    i = 0
    while i < len(stream):
        n = rng.randrange(1, 9)
        frames += reader.feed(stream[i : i + n])
        i += n
    assert [type(f) for f in frames] == [Status, Capture, Capture]
    status, cap = frames[0], frames[1]
    assert status.mode_name == "tracking" and status.schema_matches
    assert status.fault_names == ("STALL_A", "FRAME_DROPPED")
    assert cap == Capture(seq=1, **CAPTURE)
    assert cap.laser_name == "D" and cap.flag_names == ("REFLECTION", "TRACKING")
    assert cap.hit and cap.has("TRACKING") and not cap.has("STALL")
    assert reader.stats.as_dict() == {
        "frames": 3,
        "captures": 2,
        "statuses": 1,
        "crc_errors": 0,
        "resyncs": 0,
        "unknown": 0,
        "seq_gaps": 0,
    }


def test_corruption_is_counted_and_the_next_frame_survives():
    good = wire("CAPTURE", 5, CAPTURE)
    bad = bytearray(wire("CAPTURE", 6, CAPTURE))
    bad[20] ^= 0x01
    reader = CcpuFrameReader()
    # the reader starts mid-frame (a port opened late), then one frame is corrupted
    frames = reader.feed(good[30:] + bytes(bad) + wire("CAPTURE", 7, CAPTURE))
    assert [f.seq for f in frames] == [7]
    assert reader.stats.resyncs == 2  # the partial first frame and the corrupted one
    assert reader.stats.crc_errors == 2  # both fail their CRC
    frames = reader.feed(wire("CAPTURE", 10, CAPTURE))
    assert reader.stats.seq_gaps == 2  # 8 and 9 never arrived


def test_unknown_types_and_lengths_are_counted_not_raised():
    reader = CcpuFrameReader()
    assert reader.feed(encode_frame(bytes([0x77, 0, 1, 2]))) == []
    assert reader.feed(encode_frame(bytes([0x02, 1, 1, 2]))) == []  # CAPTURE, short body
    assert reader.stats.unknown == 2 and reader.stats.frames == 0


def test_commands_encode_to_the_device_layouts():
    enc = CommandEncoder()
    cases = [
        (enc.set_mode("tracking"), "SET_MODE", {"mode": 2}),
        (enc.set_window(1, 100, -5), "SET_WINDOW", {"laser": 1, "lo": 100, "hi": 0xFFFFFFFB}),
        (
            enc.set_config(5, 4, 250000),
            "SET_CONFIG",
            {"laser_mask": 5, "glitch_width": 4, "motor_timeout_us": 250000},
        ),
        (enc.request_status(), "STATUS", {}),
    ]
    for seq, (data, name, fields) in enumerate(cases, start=1):
        (payload,) = list(FrameDecoder(96).feed(data))
        msg = messages.decode(PROTOCOL, payload, "to_device")
        assert (msg.name, msg.seq, msg.fields) == (name, seq, fields)
