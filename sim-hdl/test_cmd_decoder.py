"""cmd_decoder: every command in protocol/ccpu.toml is applied; corrupt, unknown, short,
spoiled and out-of-range frames change nothing and count as errors. The bench plays slip_rx's
strobes: the unstuffed payload || crc, then the frame's END."""

from __future__ import annotations

import os
from pathlib import Path

import cocotb
import pytest
from cocotb.triggers import ClockCycles, FallingEdge, RisingEdge

from theodolite.protocol import messages
from theodolite.protocol.ccpu_spec import PROTOCOL as CCPU
from theodolite.protocol.crc import crc16
from theodolite.protocol.schema import load_protocol
from theodolite_hdl.bench_util import reset
from theodolite_hdl.hdl_runner import run_bench

# the definition the RTL under test was generated from: a reordered copy in
# tests/test_rtl_offsets.py, else protocol/ccpu.toml
_DEFINITION = os.environ.get("CCPU_PROTOCOL_DIR")
PROTOCOL = load_protocol(Path(_DEFINITION), "ccpu") if _DEFINITION else CCPU


def framed(payload: bytes) -> bytes:
    return payload + crc16(payload).to_bytes(2, "big")


class TB:
    def __init__(self, dut):
        self.dut = dut
        self.ok = 0
        self.errors = 0
        self.status_requests = 0
        for name in ("in_data", "in_data_valid", "in_frame_end", "in_bad_escape", "in_aborted"):
            getattr(dut, name).value = 0
        cocotb.start_soon(self._count())

    async def _count(self):
        while True:
            await RisingEdge(self.dut.clk)
            self.ok += int(self.dut.cmd_ok.value)
            self.errors += int(self.dut.cmd_error.value)
            self.status_requests += int(self.dut.status_request.value)

    async def strobe(self, name: str, data: int = 0):
        await FallingEdge(self.dut.clk)
        self.dut.in_data.value = data
        getattr(self.dut, name).value = 1
        await FallingEdge(self.dut.clk)
        getattr(self.dut, name).value = 0
        await ClockCycles(self.dut.clk, 3)  # bytes are a UART byte time apart

    async def frame(self, data: bytes, end: str = "in_frame_end"):
        for byte in data:
            await self.strobe("in_data_valid", byte)
        await self.strobe(end)
        await ClockCycles(self.dut.clk, 4)

    async def command(self, name: str, seq: int, **fields):
        await self.frame(framed(messages.encode(PROTOCOL, name, "to_device", seq, **fields)))


def window(dut, laser: int) -> tuple[int, int]:
    lo, hi = int(dut.win_lo.value), int(dut.win_hi.value)
    return (lo >> (32 * laser)) & 0xFFFFFFFF, (hi >> (32 * laser)) & 0xFFFFFFFF


@cocotb.test()
async def commands_are_applied(dut):
    tb = TB(dut)
    await reset(dut)
    assert int(dut.mode.value) == 1 and int(dut.laser_mask.value) == 0b111  # defaults
    await tb.command("SET_MODE", 7, mode=2)
    assert int(dut.mode.value) == 2 and int(dut.last_seq.value) == 7
    await tb.command("SET_WINDOW", 8, laser=1, lo=0xC0DB0102, hi=20000)
    assert window(dut, 1) == (0xC0DB0102, 20000) and window(dut, 0) == (0, 0)
    await tb.command("SET_WINDOW", 9, laser=2, lo=20000, hi=300)
    assert window(dut, 2) == (20000, 300)
    await tb.command("SET_CONFIG", 10, laser_mask=0b101, glitch_width=9, motor_timeout_us=123456)
    assert int(dut.laser_mask.value) == 0b101 and int(dut.glitch_width.value) == 9
    assert int(dut.timeout_us.value) == 123456
    await tb.command("SET_CONFIG", 11, laser_mask=7, glitch_width=2, motor_timeout_us=1 << 30)
    assert int(dut.timeout_us.value) == (1 << 24) - 1  # saturates to the counter's range
    await tb.command("STATUS", 12)
    assert tb.ok == 6 and tb.errors == 0 and tb.status_requests == 1


@cocotb.test()
async def bad_frames_change_nothing(dut):
    tb = TB(dut)
    await reset(dut)
    good = messages.encode(PROTOCOL, "SET_MODE", "to_device", 1, mode=2)
    corrupt = bytearray(framed(good))
    corrupt[3] ^= 0x01  # a CRC byte flipped
    await tb.frame(bytes(corrupt))
    await tb.frame(framed(bytes([0x10, 2, 9])))  # SET_MODE with mode 9: out of range
    await tb.frame(framed(bytes([0x10, 3])))  # SET_MODE without its body
    await tb.frame(framed(bytes([0x55, 4, 0])))  # unknown type
    await tb.frame(framed(bytes(40)))  # oversized
    await tb.frame(
        framed(messages.encode(PROTOCOL, "SET_WINDOW", "to_device", 5, laser=3, lo=1, hi=2))
    )  # no laser 3
    # a bad escape inside an otherwise good frame spoils it
    data = framed(good)
    for byte in data[:2]:
        await tb.strobe("in_data_valid", byte)
    await tb.strobe("in_bad_escape")
    await tb.frame(data[2:])
    await tb.frame(data[:3], end="in_aborted")  # ESC then END: refused at once
    await tb.frame(b"")  # idle line: nothing
    assert tb.errors == 8 and tb.ok == 0
    assert int(dut.mode.value) == 1
    await tb.frame(framed(good))  # the decoder has resynchronised
    assert tb.ok == 1 and int(dut.mode.value) == 2


@pytest.mark.hdl
def test_cmd_decoder():
    run_bench("tb_cmd_decoder", ["cmd_decoder.v"], "test_cmd_decoder", {}, seed=29)
