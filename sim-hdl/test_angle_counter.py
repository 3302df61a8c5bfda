"""angle_counter: zero at the beam-break, latch the last full revolution (not one measured
across a stall), stall timeout."""

from __future__ import annotations

import random

import cocotb
import pytest
from cocotb.triggers import ClockCycles, FallingEdge, ReadOnly, RisingEdge

from theodolite_hdl.bench_util import reset
from theodolite_hdl.hdl_runner import run_bench


class TB:
    def __init__(self, dut):
        self.dut = dut
        for name in ("step", "beam_rise", "tick_us"):
            getattr(dut, name).value = 0
        dut.up.value = 1
        self.timeout = min(50, (1 << int(dut.AGE_W.value)) - 1)
        dut.timeout_us.value = self.timeout

    async def pulse(self, name: str, **also):
        await FallingEdge(self.dut.clk)
        getattr(self.dut, name).value = 1
        for other, v in also.items():
            getattr(self.dut, other).value = v
        await FallingEdge(self.dut.clk)
        getattr(self.dut, name).value = 0
        for other in also:
            getattr(self.dut, other).value = 0

    async def steps(self, n: int, up: int = 1):
        self.dut.up.value = up
        for _ in range(n):
            await self.pulse("step")


@cocotb.test()
async def revolution_count_is_latched_between_beam_breaks(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.steps(37)  # before the first beam-break: not a full revolution
    assert int(dut.zeroed.value) == 0
    await tb.pulse("beam_rise")
    assert int(dut.count.value) == 0 and int(dut.zeroed.value) == 1
    assert int(dut.rev_valid.value) == 0
    await tb.steps(250)
    assert int(dut.count.value) == 250
    await tb.pulse("beam_rise")
    assert int(dut.rev_valid.value) == 1 and int(dut.rev_count.value) == 250
    await tb.steps(248)
    await tb.pulse("beam_rise", step=1)  # a step in the beam-break's clock counts after it
    assert int(dut.rev_count.value) == 248
    assert int(dut.count.value) == 1


@cocotb.test()
async def counts_down_and_wraps(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.pulse("beam_rise")
    await tb.steps(3, up=0)
    width = int(dut.COUNTER_WIDTH.value)
    assert int(dut.count.value) == (1 << width) - 3
    await tb.steps(5, up=1)  # back up through zero: the carry crosses every section
    assert int(dut.count.value) == 2
    await tb.steps(2, up=0)
    assert int(dut.count.value) == 0
    await tb.pulse("beam_rise", step=1, up=0)  # restarts at -1: the flags restart with it
    assert int(dut.count.value) == (1 << width) - 1
    await tb.steps(1, up=1)
    assert int(dut.count.value) == 0


async def random_walk(dut, rng: random.Random, model: int, centre: int, clocks: int, beams: bool):
    """Step on most clocks, turning at random near `centre` (and heading back to it when
    further than 40 steps away), with random beam-breaks if `beams`: the count is checked
    against the model on every clock. Returns the model's count."""
    width = int(dut.COUNTER_WIDTH.value)
    mask = (1 << width) - 1
    for _ in range(clocks):
        await FallingEdge(dut.clk)
        offset = ((model - centre + (1 << (width - 1))) & mask) - (1 << (width - 1))
        step = int(rng.random() < 0.9)
        up = int(rng.random() < 0.5) if abs(offset) < 40 else int(offset < 0)
        beam = int(beams and rng.random() < 0.01)
        dut.step.value = step
        dut.up.value = up
        dut.beam_rise.value = beam
        delta = (1 if up else -1) if step else 0
        model = (delta if beam else model + delta) & mask
        await RisingEdge(dut.clk)
        await ReadOnly()
        assert int(dut.count.value) == model
    await FallingEdge(dut.clk)
    dut.step.value = 0
    dut.beam_rise.value = 0
    return model


@cocotb.test()
async def steps_on_consecutive_clocks_stay_exact_across_sections(dut):
    """Steps on consecutive clocks, turning at random, around zero (where every section
    carries or borrows, with beam-breaks restarting the count) and around the first section
    boundary: the count is exact on every clock."""
    await reset(dut)
    rng = random.Random(5)
    model = await random_walk(dut, rng, 0, 0, 2000, beams=True)
    width = int(dut.COUNTER_WIDTH.value)
    if width > 16:
        await FallingEdge(dut.clk)
        dut.beam_rise.value = 1  # restart, then straight up to just below 2^16
        await FallingEdge(dut.clk)
        dut.beam_rise.value = 0
        dut.up.value = 1
        dut.step.value = 1
        await ClockCycles(dut.clk, (1 << 16) - 30, rising=False)
        dut.step.value = 0
        model = (1 << 16) - 30
        await random_walk(dut, rng, model, 1 << 16, 1000, beams=False)


@cocotb.test()
async def no_beam_break_within_the_timeout_is_a_stall(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.pulse("beam_rise")
    for _ in range(tb.timeout - 1):
        await tb.pulse("tick_us")
    assert int(dut.stalled.value) == 0
    await tb.pulse("tick_us")
    await ClockCycles(dut.clk, 2)  # the comparison is registered in two steps
    assert int(dut.stalled.value) == 0
    await ClockCycles(dut.clk, 1)
    assert int(dut.stalled.value) == 1
    await tb.pulse("beam_rise")
    await ClockCycles(dut.clk, 3)
    assert int(dut.stalled.value) == 0


@cocotb.test()
async def a_count_across_a_stall_is_not_latched(dut):
    """Missed beam-breaks: the count since the last one is several revolutions, and the motor
    was reported stalled meanwhile; rev_count keeps the last good revolution, and the first
    whole revolution after the stall is latched again."""
    tb = TB(dut)
    await reset(dut)
    await tb.pulse("beam_rise")
    await tb.steps(100)
    await tb.pulse("beam_rise")
    assert int(dut.rev_count.value) == 100
    await tb.steps(150)  # the beam-break that should come here is missing
    for _ in range(tb.timeout):
        await tb.pulse("tick_us")
    await ClockCycles(dut.clk, 3)
    assert int(dut.stalled.value) == 1
    await tb.steps(90)
    await tb.pulse("beam_rise")  # 240 steps since the last one, across the stall
    assert int(dut.rev_count.value) == 100 and int(dut.rev_valid.value) == 1
    await tb.steps(120)
    await tb.pulse("beam_rise")
    assert int(dut.rev_count.value) == 120


def short_age() -> bool:
    """In the simulator: AGE_W is small enough to count the age to its maximum."""
    top = getattr(cocotb, "top", None)  # None when pytest imports this module
    return top is not None and int(top.AGE_W.value) <= 8


@cocotb.skipif(not short_age(), reason="2^AGE_W ticks to saturate: only with a short age")
@cocotb.test()
async def the_age_saturates_instead_of_wrapping(dut):
    tb = TB(dut)
    full = (1 << int(dut.AGE_W.value)) - 1
    dut.timeout_us.value = full  # stalled only once the age has reached its maximum
    await reset(dut)
    await tb.pulse("beam_rise")
    for _ in range(full - 1):
        await tb.pulse("tick_us")
    await ClockCycles(dut.clk, 3)
    assert int(dut.stalled.value) == 0  # the age is one below the timeout
    for _ in range(full + 3):  # at the maximum; a wrapping age would drop below it again
        await tb.pulse("tick_us")
        await ClockCycles(dut.clk, 3)
        assert int(dut.stalled.value) == 1


@cocotb.skipif(not short_age(), reason="every timeout: only with a short age")
@cocotb.test()
async def every_timeout_is_met_exactly(dut):
    """The stall comparison is split into registered parts: each timeout is met at its tick."""
    tb = TB(dut)
    await reset(dut)
    for timeout in range(1, 1 << int(dut.AGE_W.value)):
        dut.timeout_us.value = timeout
        await tb.pulse("beam_rise")
        for _ in range(timeout - 1):
            await tb.pulse("tick_us")
        await ClockCycles(dut.clk, 3)
        assert int(dut.stalled.value) == 0, timeout
        await tb.pulse("tick_us")
        await ClockCycles(dut.clk, 3)
        assert int(dut.stalled.value) == 1, timeout


@pytest.mark.hdl
@pytest.mark.parametrize("width,age_w", [(32, 24), (16, 24), (16, 4)])
def test_angle_counter(width, age_w):
    run_bench(
        "tb_angle_counter",
        ["angle_counter.v"],
        "test_angle_counter",
        {"COUNTER_WIDTH": width, "AGE_W": age_w},
        seed=9,
    )
