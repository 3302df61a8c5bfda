"""input_filter: pulses shorter than min_width never pass, longer ones pass with a fixed delay;
a new min_width applies from the next edge."""

from __future__ import annotations

import random

import cocotb
import pytest
from cocotb.triggers import ClockCycles, FallingEdge, RisingEdge

from theodolite_hdl.bench_util import reset
from theodolite_hdl.hdl_runner import run_bench


class TB:
    def __init__(self, dut):
        self.dut = dut
        dut.in_async.value = 0
        dut.min_width.value = 4
        self.edges: list[tuple[int, int, int]] = []  # (cycle, bit, new level)
        self.cycle = 0
        cocotb.start_soon(self._watch())

    async def _watch(self):
        while True:
            await RisingEdge(self.dut.clk)
            self.cycle += 1
            rise, fall = int(self.dut.rise.value), int(self.dut.fall.value)
            for bit in range(4):
                if rise >> bit & 1:
                    self.edges.append((self.cycle, bit, 1))
                if fall >> bit & 1:
                    self.edges.append((self.cycle, bit, 0))

    async def drive(self, bit: int, level: int):
        await FallingEdge(self.dut.clk)
        value = int(self.dut.in_async.value)
        self.dut.in_async.value = (value | (1 << bit)) if level else (value & ~(1 << bit))
        return self.cycle


@cocotb.test()
async def glitches_shorter_than_min_width_are_removed(dut):
    tb = TB(dut)
    await reset(dut)
    for width in (1, 2, 3):
        await tb.drive(0, 1)
        await ClockCycles(dut.clk, width)  # high for exactly `width` clocks
        await tb.drive(0, 0)
        await ClockCycles(dut.clk, 10)
    assert tb.edges == [], tb.edges
    assert int(dut.level.value) == 0


@cocotb.test()
async def long_pulses_pass_with_constant_latency(dut):
    tb = TB(dut)
    await reset(dut)
    starts = []
    for width in (4, 5, 9, 30):
        start = await tb.drive(1, 1)
        await ClockCycles(dut.clk, width)  # high for exactly `width` clocks
        await tb.drive(1, 0)
        await ClockCycles(dut.clk, 20)
        starts.append((start, width))
    rises = [c for c, b, v in tb.edges if b == 1 and v == 1]
    falls = [c for c, b, v in tb.edges if b == 1 and v == 0]
    assert len(rises) == len(falls) == 4, tb.edges
    widths = [f - r for r, f in zip(rises, falls, strict=True)]
    assert widths == [w for _, w in starts], widths  # width preserved exactly
    delays = {r - s for r, (s, _) in zip(rises, starts, strict=True)}
    assert len(delays) == 1, delays  # same latency for every pulse


@cocotb.test()
async def random_chatter_never_passes_a_short_glitch(dut):
    tb = TB(dut)
    await reset(dut)
    dut.min_width.value = 6
    rng = random.Random(7)
    for _ in range(200):
        bit = rng.randrange(4)
        await tb.drive(bit, rng.getrandbits(1))
        await ClockCycles(dut.clk, rng.choice([0, 1, 2, 3, 12]))
    await ClockCycles(dut.clk, 20)
    by_bit: dict[int, list[int]] = {}
    for cycle, bit, _ in tb.edges:
        by_bit.setdefault(bit, []).append(cycle)
    for cycles in by_bit.values():
        gaps = [b - a for a, b in zip(cycles, cycles[1:], strict=False)]
        assert all(g >= 6 for g in gaps), gaps  # every passed level held >= min_width


@cocotb.test()
async def a_new_width_set_while_idle_applies_to_the_next_edge(dut):
    tb = TB(dut)
    await reset(dut)
    latencies = []
    for width in (4, 9, 2, 1, 6):
        dut.min_width.value = width
        await ClockCycles(dut.clk, 20)  # nothing moves on the inputs meanwhile
        start = await tb.drive(2, 1)
        await ClockCycles(dut.clk, 12)
        await tb.drive(2, 0)
        await ClockCycles(dut.clk, 20)
        rises = [c for c, b, v in tb.edges if b == 2 and v == 1]
        latencies.append(rises[-1] - start)
    assert [lat - latencies[0] for lat in latencies] == [0, 5, -2, -3, 2], latencies


@pytest.mark.hdl
def test_input_filter():
    run_bench("tb_input_filter", ["input_filter.v"], "test_input_filter", {}, seed=11)
