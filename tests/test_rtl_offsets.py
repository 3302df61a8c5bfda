"""The CCPU RTL takes its frame layout from protocol/ccpu.toml (ccpu_protocol.vh), not from
numbers typed by hand.

Two checks. The RTL's text has no frame-layout number (a byte or nibble offset, a length)
outside ccpu_protocol.vh. And with the fields of every CCPU message reordered in a copy of
protocol/ccpu.toml, the copy's generated header makes the frame writer and the command decoder
follow: their cocotb benches, which encode and decode with the reordered definition, still pass.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
from conftest import REPO

from theodolite.dev import codegen
from theodolite.protocol.schema import CRC_BYTES, HEADER_BYTES, load_framing, load_protocol

RTL = REPO / "fpga" / "rtl"
# Numbers a frame layout gives that the RTL also needs for other reasons: small ones (bit
# indices, counts) and register widths. The reordering test below covers those.
SMALLEST = 17
WIDTHS = {24, 32, 48, 64, 128, 255, 256}


def layout_numbers() -> set[int]:
    """Every CCPU message's field offsets in bytes and in nibbles (slots), and its lengths."""
    proto = load_protocol(REPO / "protocol", "ccpu")
    numbers: set[int] = set()
    for msg in proto.messages:
        for layout in (msg.to_host, msg.to_device):
            if layout is None:
                continue
            framed = layout.size + HEADER_BYTES + CRC_BYTES
            numbers |= {layout.size, framed, 2 * layout.size, 2 * framed}
            offset = 0
            for f in layout.fields:
                numbers |= {offset, 2 * offset}
                offset += f.size
    return {n for n in numbers if n >= SMALLEST and n not in WIDTHS}


# Numbers the RTL uses that happen to equal one of them, each with what it is instead.
NOT_LAYOUT = {
    ("ccpu_top.v", 27): "photo_capture's shift ports: 7 fields x 4 bits",
    ("photo_capture.v", 27): "its shift ports: 7 fields x 4 bits",
    ("photo_capture.v", 20): "the fall_span field's nibble on the shift ports (bits 23:20)",
}


def literals(text: str) -> set[int]:
    """Decimal numbers in Verilog source outside comments and strings: plain, and the value of
    a sized decimal (8'd52); not sizes, and not hex or binary (codes and masks here)."""
    text = re.sub(r"//.*", "", text)
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    text = re.sub(r'"[^"]*"', "", text)
    text = re.sub(r"(\d+)?'[sS]?[hHbBoO][0-9a-fA-F_xXzZ?]+", " ", text)
    found = {int(m.replace("_", "")) for m in re.findall(r"'[sS]?[dD]\s*([0-9_]+)", text)}
    text = re.sub(r"(\d+)?'[sS]?[dD]\s*[0-9_]+", " ", text)
    text = re.sub(r"`?\b[A-Za-z_$][\w$]*", " ", text)  # identifiers, with their digits
    text = re.sub(r"\d+(\.\d+)?\s*[mnpf]?s\b", " ", text)  # timescale
    return found | {int(m.replace("_", "")) for m in re.findall(r"\b\d[\d_]*\b", text)}


@pytest.mark.host
def test_no_frame_layout_number_is_typed_in_the_rtl():
    numbers = layout_numbers()
    assert {52, 68, 132} <= numbers  # the CAPTURE slots the writer once had by hand
    found = []
    for path in sorted(RTL.glob("*.v")):
        for n in sorted(literals(path.read_text()) & numbers):
            if (path.name, n) not in NOT_LAYOUT:
                found.append(f"{path.name}: {n}")
    assert not found, f"frame-layout numbers typed in fpga/rtl (use ccpu_protocol.vh): {found}"


@pytest.mark.host
def test_the_scan_finds_a_typed_offset():
    assert literals("if (q < 132) x = 1;  // 58 nibbles\nwire [3:0] y = 8'd52;") == {
        132,
        1,
        3,
        0,
        52,
    }
    assert literals("localparam A = 8'hC0; reg r_26 = 1'b0; `timescale 1ns / 1ps") == set()


def reorder(toml: str) -> str:
    """protocol/ccpu.toml with the fields of every message in another order: the CAPTURE
    header and photodiode fields each among themselves (the writer sends the header first),
    the rest reversed. Each field is a line of its own between `to_x = [` and `]`."""
    out: list[str] = []
    block: list[str] | None = None
    message = ""
    for line in toml.splitlines():
        if line.startswith("name = "):
            message = line.split('"')[1]
        if block is None:
            out.append(line)
            if re.match(r"to_(host|device) = \[$", line):
                block = []
            continue
        if line != "]":
            block.append(line)
            continue
        if message == "CAPTURE":
            head, photos = block[:4], block[4:]
            block = head[::-1] + photos[1:] + photos[:1]
        else:
            block = block[::-1]
        out += [*block, line]
        block = None
    return "\n".join(out) + "\n"


@pytest.fixture(scope="module")
def reordered(tmp_path_factory) -> Path:
    """A copy of fpga/rtl and protocol/ with the fields reordered and the header regenerated."""
    root = tmp_path_factory.mktemp("reordered")
    shutil.copytree(REPO / "protocol", root / "protocol")
    toml = root / "protocol" / "ccpu.toml"
    toml.write_text(reorder(toml.read_text()))
    shutil.copytree(RTL, root / "rtl")
    framing, _ = load_framing(root / "protocol")
    header = codegen.render_protocol_verilog(load_protocol(root / "protocol", "ccpu"), framing)
    (root / "rtl" / "ccpu_protocol.vh").write_text(header)
    return root


@pytest.mark.host
def test_the_reordering_moves_every_field(reordered):
    before = load_protocol(REPO / "protocol", "ccpu")
    after = load_protocol(reordered / "protocol", "ccpu")
    for old, new in zip(before.messages, after.messages, strict=True):
        for direction in ("to_host", "to_device"):
            a, b = getattr(old, direction), getattr(new, direction)
            if a is not None and len(a.fields) > 1:
                assert [f.name for f in a.fields] != [f.name for f in b.fields], old.name
                assert sorted(a.fields, key=lambda f: f.name) == sorted(
                    b.fields, key=lambda f: f.name
                )
    assert (reordered / "rtl" / "ccpu_protocol.vh").read_text() != (
        RTL / "ccpu_protocol.vh"
    ).read_text()


@pytest.mark.hdl
@pytest.mark.parametrize(
    ("toplevel", "source", "module"),
    [
        ("tb_frame_writer", "frame_writer.v", "test_frame_writer"),
        ("tb_cmd_decoder", "cmd_decoder.v", "test_cmd_decoder"),
    ],
)
def test_the_rtl_follows_a_reordered_definition(reordered, toplevel, source, module, monkeypatch):
    from theodolite_hdl.hdl_runner import run_bench

    monkeypatch.syspath_prepend(str(REPO / "sim-hdl"))  # the benches' cocotb modules

    run_bench(
        toplevel,
        [source],
        module,
        {},
        seed=47,
        extra_env={"CCPU_PROTOCOL_DIR": str(reordered / "protocol")},
        rtl_dir=reordered / "rtl",
    )
