"""uart_rx: bytes arrive intact at +-3 % baud error; a low stop bit is a framing error."""

from __future__ import annotations

import random

import cocotb
import pytest
from cocotb.triggers import RisingEdge, Timer

from theodolite_hdl.bench_util import reset
from theodolite_hdl.hdl_runner import run_bench
from theodolite_hdl.uart_source import UartSource


class TB:
    def __init__(self, dut):
        self.dut = dut
        self.baud = int(dut.BAUD.value)
        self.received: list[int] = []
        self.framing_errors = 0
        dut.rxd.value = 1
        cocotb.start_soon(self._collect())

    async def _collect(self):
        while True:
            await RisingEdge(self.dut.clk)
            if int(self.dut.valid.value):
                self.received.append(int(self.dut.data.value))
            if int(self.dut.framing_error.value):
                self.framing_errors += 1


@cocotb.test()
async def bytes_arrive_at_nominal_and_skewed_baud(dut):
    tb = TB(dut)
    await reset(dut)
    rng = random.Random(4)
    for scale in (1.0, 0.97, 1.03):
        tb.received.clear()
        data = bytes(rng.getrandbits(8) for _ in range(24)) + b"\x00\xff"
        await UartSource(dut.rxd, tb.baud, scale).write(data)
        await Timer(2e9 / tb.baud, "ns")
        assert bytes(tb.received) == data, scale
    assert tb.framing_errors == 0


@cocotb.test()
async def low_stop_bit_is_a_framing_error(dut):
    tb = TB(dut)
    await reset(dut)
    await UartSource(dut.rxd, tb.baud).write(b"\x55", stop_bit=0)
    await Timer(12e9 / tb.baud, "ns")
    await UartSource(dut.rxd, tb.baud).write(b"\xa5")
    await Timer(2e9 / tb.baud, "ns")
    assert tb.framing_errors == 1
    assert tb.received == [0xA5]


@pytest.mark.hdl
@pytest.mark.parametrize(
    "clk_hz,baud", [(48_000_000, 1_000_000), (48_000_000, 4_000_000)], ids=["1M", "4M"]
)
def test_uart_rx(clk_hz, baud):
    run_bench("tb_uart_rx", ["uart_rx.v"], "test_uart_rx", {"CLK_HZ": clk_hz, "BAUD": baud}, 23)
