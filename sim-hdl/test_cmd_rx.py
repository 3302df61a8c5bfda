"""cmd_rx: every command in protocol/ccpu.toml is applied; corrupt, unknown, short and
out-of-range frames change nothing and count as errors."""

from __future__ import annotations

import cocotb
import pytest
from cocotb.triggers import ClockCycles, FallingEdge, RisingEdge

from theodolite.protocol import messages
from theodolite.protocol.ccpu_spec import PROTOCOL
from theodolite.protocol.slip import encode_frame
from theodolite_hdl.bench_util import reset
from theodolite_hdl.hdl_runner import run_bench


class TB:
    def __init__(self, dut):
        self.dut = dut
        self.ok = 0
        self.errors = 0
        self.status_requests = 0
        dut.rx_valid.value = 0
        dut.rx_data.value = 0
        cocotb.start_soon(self._count())

    async def _count(self):
        while True:
            await RisingEdge(self.dut.clk)
            self.ok += int(self.dut.cmd_ok.value)
            self.errors += int(self.dut.cmd_error.value)
            self.status_requests += int(self.dut.status_request.value)

    async def bytes_in(self, data: bytes):
        for byte in data:
            await FallingEdge(self.dut.clk)
            self.dut.rx_data.value = byte
            self.dut.rx_valid.value = 1
            await FallingEdge(self.dut.clk)
            self.dut.rx_valid.value = 0
            await ClockCycles(self.dut.clk, 2)
        await ClockCycles(self.dut.clk, 3)

    async def command(self, name: str, seq: int, **fields):
        payload = messages.encode(PROTOCOL, name, "to_device", seq, **fields)
        await self.bytes_in(encode_frame(payload))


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
    await tb.command("SET_WINDOW", 8, laser=1, lo=0xC0DB0102, hi=20000)  # needs stuffing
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
    corrupt = bytearray(encode_frame(good))
    corrupt[3] ^= 0x01  # a CRC byte flipped
    await tb.bytes_in(bytes(corrupt))
    await tb.bytes_in(encode_frame(bytes([0x10, 2, 9])))  # SET_MODE with mode 9: out of range
    await tb.bytes_in(encode_frame(bytes([0x10, 3])))  # SET_MODE without its body
    await tb.bytes_in(encode_frame(bytes([0x55, 4, 0])))  # unknown type
    await tb.bytes_in(bytes([0xC0, 0x10, 0x05, 0xDB, 0x01, 0xC0]))  # bad stuffing
    await tb.bytes_in(bytes([0xC0]) + bytes(40) + bytes([0xC0]))  # oversized
    await tb.bytes_in(bytes([0xC0, 0xC0, 0xC0]))  # idle line: nothing
    await tb.command("SET_WINDOW", 5, laser=3, lo=1, hi=2)  # no laser 3
    assert tb.errors == 7 and tb.ok == 0
    assert int(dut.mode.value) == 1
    await tb.bytes_in(encode_frame(good))  # the decoder has resynchronised
    assert tb.ok == 1 and int(dut.mode.value) == 2


@pytest.mark.hdl
def test_cmd_rx():
    run_bench("tb_cmd_rx", ["cmd_rx.v"], "test_cmd_rx", {}, seed=29)
