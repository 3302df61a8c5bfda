"""reg_copy: its input a clock later, edge for edge."""

from __future__ import annotations

import random

import cocotb
import pytest
from cocotb.triggers import FallingEdge, ReadOnly, RisingEdge

from theodolite_hdl.hdl_runner import run_bench


@cocotb.test()
async def the_copy_follows_a_clock_later(dut):
    dut.d.value = 0
    rng = random.Random(5)
    driven = []
    for _ in range(60):
        await FallingEdge(dut.clk)
        level = rng.getrandbits(1)
        dut.d.value = level
        driven.append(level)
        await RisingEdge(dut.clk)
        await ReadOnly()
        assert int(dut.q.value) == driven[-1]


@pytest.mark.hdl
def test_reg_copy():
    run_bench("tb_reg_copy", ["reg_copy.v"], "test_reg_copy", {}, seed=17)
