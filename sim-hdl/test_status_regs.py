"""status_regs: a STATUS is due after reset, once a period, after an accepted command, on
request and on a stall or stuck-photodiode change; taking it snapshots the faults seen since the
last one and clears them; the counters count."""

from __future__ import annotations

import cocotb
import pytest
from cocotb.triggers import ClockCycles, FallingEdge, ReadOnly, RisingEdge

from theodolite.protocol.ccpu_spec import PROTOCOL
from theodolite_hdl.bench_util import reset
from theodolite_hdl.hdl_runner import run_bench

PERIOD_US = 20  # tb_status_regs
FAULT_BIT = PROTOCOL.enums["fault_bit"]


class TB:
    def __init__(self, dut):
        self.dut = dut
        for name in (
            "tick_us",
            "stalled",
            "illegal",
            "cmd_ok",
            "cmd_error",
            "status_request",
            "take",
            "dropped",
            "window_end",
            "photo_lit",
        ):
            getattr(dut, name).value = 0

    async def pulse(self, name: str, value: int = 1):
        await FallingEdge(self.dut.clk)
        getattr(self.dut, name).value = value
        await FallingEdge(self.dut.clk)
        getattr(self.dut, name).value = 0
        await ClockCycles(self.dut.clk, 3)

    async def take(self) -> int:
        """The writer takes the STATUS: returns the faults it snapshots."""
        assert int(self.dut.due.value) == 1
        await self.pulse("take")
        await ReadOnly()
        assert int(self.dut.due.value) == 0
        return int(self.dut.faults.value)

    async def microseconds(self, n: int):
        for _ in range(n):
            await self.pulse("tick_us")


def bits(*names: str) -> int:
    return sum(1 << FAULT_BIT[n] for n in names)


@cocotb.test()
async def due_on_each_cause(dut):
    tb = TB(dut)
    await reset(dut)
    assert await tb.take() == 0  # one STATUS right after reset
    await tb.microseconds(PERIOD_US - 1)
    assert int(dut.due.value) == 0
    await tb.microseconds(1)
    assert int(dut.due.value) == 1  # the period
    await tb.take()
    await tb.microseconds(PERIOD_US - 2)  # the timer runs on whatever takes the STATUS
    for cause in ("cmd_ok", "status_request"):
        await tb.pulse(cause)
        assert int(dut.due.value) == 1, cause
        await tb.take()
    await FallingEdge(dut.clk)
    dut.stalled.value = 0b100
    await ClockCycles(dut.clk, 3)
    assert int(dut.due.value) == 1
    assert await tb.take() == bits("STALL_D")  # the stall is a state: reported while it lasts
    await tb.pulse("cmd_error")
    assert int(dut.due.value) == 0  # a refused command is only counted


@cocotb.test()
async def faults_are_sticky_until_taken(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.take()
    await tb.pulse("illegal", 0b010)
    await tb.pulse("dropped")
    await tb.pulse("dropped")
    await tb.pulse("cmd_error")
    await tb.pulse("cmd_ok")
    faults = await tb.take()
    assert faults == bits("ILLEGAL_C", "FRAME_DROPPED", "COMMAND_ERROR"), hex(faults)
    assert int(dut.frames_dropped.value) == 2 and int(dut.cmd_errors.value) == 1
    assert int(dut.cmds_ok.value) == 1
    await tb.pulse("status_request")
    assert await tb.take() == 0  # cleared by the take
    await FallingEdge(dut.clk)
    await reset(dut)
    await RisingEdge(dut.clk)
    assert int(dut.due.value) == 1 and int(dut.frames_dropped.value) == 0


@cocotb.test()
async def a_photodiode_lit_as_a_window_closes_is_stuck_until_one_closes_dark(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.take()
    await FallingEdge(dut.clk)
    dut.photo_lit.value = 0b1000  # lit between windows: not looked at
    await tb.microseconds(PERIOD_US)
    assert await tb.take() == 0
    await FallingEdge(dut.clk)
    dut.photo_lit.value = 0b0100
    await tb.pulse("window_end")
    assert int(dut.due.value) == 1  # the change is reported at once
    assert await tb.take() == bits("PHOTO_STUCK_2")
    await tb.pulse("window_end")  # still lit: no change, no extra STATUS
    assert int(dut.due.value) == 0
    await tb.microseconds(PERIOD_US)
    assert await tb.take() == bits("PHOTO_STUCK_2")  # a state: reported while it lasts
    await FallingEdge(dut.clk)
    dut.photo_lit.value = 0
    await tb.microseconds(PERIOD_US)
    assert await tb.take() == bits("PHOTO_STUCK_2")  # dark, but no window has closed yet
    await tb.pulse("window_end")
    assert int(dut.due.value) == 1
    assert await tb.take() == 0


@pytest.mark.hdl
def test_status_regs():
    run_bench("tb_status_regs", ["status_regs.v"], "test_status_regs", {}, seed=37)
