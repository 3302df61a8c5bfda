"""quad_decoder: 4x and XOR-2x counting in both directions; simultaneous changes are flagged."""

from __future__ import annotations

import random

import cocotb
import pytest
from cocotb.triggers import ClockCycles, FallingEdge

from theodolite_hdl.bench_util import reset
from theodolite_hdl.hdl_runner import run_bench

GRAY = [(0, 0), (1, 0), (1, 1), (0, 1)]  # A leads B: counting up


class TB:
    def __init__(self, dut):
        self.dut = dut
        self.phase = 0
        self.x2 = int(dut.X2_XOR.value)
        dut.a.value = 0
        dut.b.value = 0

    async def move(self, steps: int, hold: int = 3):
        """Advance the encoder by `steps` quadrature states (negative: backwards)."""
        for _ in range(abs(steps)):
            self.phase = (self.phase + (1 if steps > 0 else -1)) % 4
            await FallingEdge(self.dut.clk)
            self.dut.a.value, self.dut.b.value = GRAY[self.phase]
            await ClockCycles(self.dut.clk, hold)

    def expected(self, states: int) -> int:
        return states // 2 if self.x2 else states


@cocotb.test()
async def counts_every_edge_up_and_down(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.move(400)
    await ClockCycles(dut.clk, 2)
    assert int(dut.count.value) == tb.expected(400)
    await tb.move(-120)
    await ClockCycles(dut.clk, 2)
    assert int(dut.count.value) == tb.expected(400 - 120)
    assert int(dut.illegal_count.value) == 0


@cocotb.test()
async def random_walk_ends_where_it_should(dut):
    tb = TB(dut)
    await reset(dut)
    rng = random.Random(3)
    total = 0
    for _ in range(60):
        n = rng.choice([-1, 1]) * 2 * rng.randrange(1, 20)  # even: exact in 2x mode
        await tb.move(n, hold=rng.randrange(1, 4))
        total += n
    await ClockCycles(dut.clk, 2)
    assert int(dut.count.value) == tb.expected(total) & 0xFFFFFFFF


@cocotb.test()
async def both_channels_changing_at_once_is_illegal(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.move(4)
    before = int(dut.count.value)
    for _ in range(5):
        await FallingEdge(dut.clk)
        dut.a.value = 1 - int(dut.a.value)
        dut.b.value = 1 - int(dut.b.value)
        await ClockCycles(dut.clk, 3)
    assert int(dut.illegal_count.value) == 5
    assert int(dut.count.value) == before  # illegal jumps are not counted


@pytest.mark.hdl
@pytest.mark.parametrize("x2", [0, 1], ids=["4x", "xor2x"])
def test_quad_decoder(x2):
    run_bench("tb_quad_decoder", ["quad_decoder.v"], "test_quad_decoder", {"X2_XOR": x2}, seed=5)
