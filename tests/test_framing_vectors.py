"""The shared framing vectors (protocol/vectors.json) hold for the Python and C decoders."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from theodolite.protocol.crc import crc16
from theodolite.protocol.framing_spec import CRC_CHECK, DECODE_ERRORS
from theodolite.protocol.slip import FrameDecoder, FrameError, encode_frame

VECTORS = json.loads((Path(__file__).parents[1] / "protocol" / "vectors.json").read_text())


def python_events(max_payload: int, stream: bytes) -> list[list[str]]:
    out = []
    for ev in FrameDecoder(max_payload).feed(stream):
        out.append([ev.code] if isinstance(ev, FrameError) else ["OK", ev.hex()])
    return out


@pytest.mark.host
def test_vectors_cover_every_decode_error():
    seen = {e[0] for v in VECTORS["decode"] for e in v["events"]}
    assert set(DECODE_ERRORS) <= seen


@pytest.mark.host
def test_crc_check_value():
    assert crc16(b"123456789") == CRC_CHECK == 0x29B1


@pytest.mark.host
@pytest.mark.parametrize("v", VECTORS["crc"], ids=lambda v: v["data"] or "empty")
def test_python_crc(v):
    assert crc16(bytes.fromhex(v["data"])) == int(v["crc"], 16)


@pytest.mark.host
@pytest.mark.parametrize("v", VECTORS["encode"], ids=lambda v: v["name"])
def test_python_encode(v):
    assert encode_frame(bytes.fromhex(v["payload"])).hex() == v["frame"]


@pytest.mark.host
@pytest.mark.parametrize("v", VECTORS["decode"], ids=lambda v: v["name"])
def test_python_decode(v):
    assert python_events(v["max_payload"], bytes.fromhex(v["stream"])) == v["events"]


@pytest.mark.host
def test_python_decode_byte_by_byte_matches_bulk():
    for v in VECTORS["decode"]:
        stream = bytes.fromhex(v["stream"])
        dec = FrameDecoder(v["max_payload"])
        events = [e for b in stream for e in dec.feed(bytes([b]))]
        assert [[e.code] if isinstance(e, FrameError) else ["OK", e.hex()] for e in events] == v[
            "events"
        ]


def run_c_tool(tool: Path, lines: list[str]) -> list[str]:
    proc = subprocess.run(
        [str(tool)], input="\n".join(lines) + "\n", capture_output=True, text=True, check=True
    )
    return proc.stdout.splitlines()


@pytest.mark.cfw
def test_c_crc_and_encode(firmware_host_tests):
    tool = firmware_host_tests / "frame_vectors"
    lines = [f"crc {v['data']}" for v in VECTORS["crc"]]
    lines += [f"enc {v['payload']}" for v in VECTORS["encode"]]
    expected = [v["crc"] for v in VECTORS["crc"]] + [v["frame"] for v in VECTORS["encode"]]
    assert run_c_tool(tool, lines) == expected


@pytest.mark.cfw
@pytest.mark.parametrize("v", VECTORS["decode"], ids=lambda v: v["name"])
def test_c_decode(firmware_host_tests, v):
    out = run_c_tool(
        firmware_host_tests / "frame_vectors", [f"dec {v['max_payload']} {v['stream']}"]
    )
    assert out[-1] == "END"
    codes = {str(n): name for name, n in DECODE_ERRORS.items()}
    events = [
        ["OK", line.split()[1] if len(line.split()) > 1 else ""]
        if line.startswith("OK")
        else [codes[line.split()[1]]]
        for line in out[:-1]
    ]
    assert events == v["events"]
