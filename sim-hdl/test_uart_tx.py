"""uart_tx: bytes leave as 8N1 at the configured baud, back to back, honouring ready/valid."""

from __future__ import annotations

import random

import cocotb
import pytest
from cocotb.triggers import ClockCycles, RisingEdge, Timer

from theodolite_hdl.hdl_runner import run_bench
from theodolite_hdl.uart_sink import UartSink


class TB:
    def __init__(self, dut):
        self.dut = dut
        self.baud = int(dut.BAUD.value)
        self.sink = UartSink(dut.txd, self.baud)
        dut.in_valid.value = 0
        dut.in_data.value = 0
        cocotb.start_soon(self.sink.run())

    async def reset(self):
        self.dut.rst.value = 1
        await ClockCycles(self.dut.clk, 4)
        self.dut.rst.value = 0
        await ClockCycles(self.dut.clk, 4)

    async def send(self, data: bytes):
        for byte in data:
            self.dut.in_data.value = byte
            self.dut.in_valid.value = 1
            await RisingEdge(self.dut.clk)
            while not int(self.dut.in_ready.value):
                await RisingEdge(self.dut.clk)
        self.dut.in_valid.value = 0

    async def drain(self, nbytes: int):
        await Timer(int((nbytes + 1) * 10 * 1e9 / self.baud), "ns")


@cocotb.test()
async def random_bytes_arrive_intact(dut):
    tb = TB(dut)
    await tb.reset()
    assert int(dut.txd.value) == 1, "line must idle high after reset"
    data = bytes(random.getrandbits(8) for _ in range(48)) + b"\x00\xff\x55\xaa"
    await tb.send(data)
    await tb.drain(2)
    assert bytes(tb.sink.received) == data


@cocotb.test()
async def bytes_go_back_to_back_at_the_bit_rate(dut):
    tb = TB(dut)
    await tb.reset()
    await tb.send(bytes(range(16)))
    await tb.drain(2)
    starts = tb.sink.bit_times_ns
    frame_ns = 10 * 1e9 / tb.baud
    clk_ns = 1e9 / int(dut.CLK_HZ.value)
    gaps = [b - a for a, b in zip(starts, starts[1:], strict=False)]
    # DIVIDER rounds the bit time to whole clocks: at most half a clock per bit off.
    assert all(abs(g - frame_ns) <= 10 * clk_ns for g in gaps), gaps


@cocotb.test()
async def valid_held_low_sends_nothing(dut):
    tb = TB(dut)
    await tb.reset()
    await tb.drain(3)
    assert tb.sink.received == []
    assert int(dut.busy.value) == 0


@pytest.mark.hdl
@pytest.mark.parametrize(
    "clk_hz,baud",
    [(48_000_000, 1_000_000), (12_000_000, 115_200)],
    ids=["48MHz-1Mbaud", "12MHz-115200"],
)
def test_uart_tx(clk_hz, baud):
    run_bench(
        "tb_uart_tx", ["uart_tx.v"], "test_uart_tx", {"CLK_HZ": clk_hz, "BAUD": baud}, seed=2026
    )
