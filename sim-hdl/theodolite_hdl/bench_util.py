"""Small helpers shared by the cocotb benches: reset, waiting whole clocks."""

from __future__ import annotations

from cocotb.triggers import ClockCycles, ReadOnly, RisingEdge


async def reset(dut, cycles: int = 4) -> None:
    """Hold rst for `cycles` clocks, then release it and let one clock pass."""
    dut.rst.value = 1
    await ClockCycles(dut.clk, cycles)
    dut.rst.value = 0
    await RisingEdge(dut.clk)


async def settle(dut) -> None:
    """Wait for the next rising edge and for its updates to land, so outputs can be read."""
    await RisingEdge(dut.clk)
    await ReadOnly()
