"""photo_capture: counts plus clock timing interpolate the pulse edges exactly; the width in
steps is the fall's count less the rise's; the widest of several pulses is kept and counted as a
reflection, a pulse too wide to measure is counted but not kept; nothing outside the window is
taken."""

from __future__ import annotations

import random

import cocotb
import pytest
from cocotb.triggers import ClockCycles, FallingEdge, ReadOnly

from theodolite_hdl.bench_util import reset
from theodolite_hdl.hdl_runner import run_bench


class TB:
    def __init__(self, dut):
        self.dut = dut
        self.step_clks = int(dut.STEP_CLKS.value)
        self.time_w = int(dut.TIME_W.value)
        self.width_w = int(dut.WIDTH_W.value)
        dut.clear.value = 0
        dut.accept.value = 1
        dut.pd.value = 0
        dut.shift.value = 0
        dut.shift_in.value = 0

    async def clear(self):
        await FallingEdge(self.dut.clk)
        self.dut.clear.value = 1
        await FallingEdge(self.dut.clk)
        self.dut.clear.value = 0

    async def pulse(self, width: int):
        await FallingEdge(self.dut.clk)
        self.dut.pd.value = 1
        await ClockCycles(self.dut.clk, width)
        await FallingEdge(self.dut.clk)
        self.dut.pd.value = 0

    async def wait_idle(self):
        for _ in range(10 * self.step_clks):
            await FallingEdge(self.dut.clk)
            if not int(self.dut.busy.value):
                return
        raise AssertionError("capture stayed busy")

    def edges(self) -> tuple[float, float]:
        """Interpolated rise and fall positions in counts."""
        d = self.dut
        rise = int(d.rise_count.value) + int(d.rise_dt.value) / int(d.rise_span.value)
        fall = int(d.fall_count.value) + int(d.fall_dt.value) / int(d.fall_span.value)
        return rise, fall


@cocotb.test()
async def interpolated_width_is_exact(dut):
    tb = TB(dut)
    await reset(dut)
    rng = random.Random(21)
    for _ in range(25):
        await tb.clear()
        await ClockCycles(dut.clk, rng.randrange(1, 40))
        width = rng.randrange(1, 200)
        await tb.pulse(width)
        await tb.wait_idle()
        await ReadOnly()
        assert int(dut.hit.value) == 1 and int(dut.pulses.value) == 1
        spans = (
            int(dut.rise_span.value),
            int(dut.fall_span.value),
            int(dut.rise_dt.value),
            int(dut.fall_dt.value),
            width,
        )
        assert spans[:2] == (tb.step_clks, tb.step_clks), spans
        assert 1 <= int(dut.rise_dt.value) <= tb.step_clks
        rise, fall = tb.edges()
        assert abs((fall - rise) - width / tb.step_clks) < 1e-9, (width, rise, fall)


@cocotb.test()
async def interpolated_position_tracks_time(dut):
    tb = TB(dut)
    await reset(dut)
    positions = []
    for gap in (1, 3, 7, 11):
        await tb.clear()
        await FallingEdge(dut.clk)
        while int(dut.since_step.value) != 1:  # align to a step, then wait `gap` clocks
            await FallingEdge(dut.clk)
        await ClockCycles(dut.clk, gap)
        await tb.pulse(25)
        await tb.wait_idle()
        await ReadOnly()
        rise, _ = tb.edges()
        positions.append(rise % 1.0)
        await ClockCycles(dut.clk, 1)
    fractions = [round(p * tb.step_clks) % tb.step_clks for p in positions]
    assert fractions == [(fractions[0] + g - 1) % tb.step_clks for g in (1, 3, 7, 11)], fractions


@cocotb.test()
async def widest_of_several_pulses_is_kept(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.clear()
    await tb.pulse(40)
    await ClockCycles(dut.clk, 30)
    await tb.pulse(120)  # the real beam
    await ClockCycles(dut.clk, 30)
    await tb.pulse(60)
    await tb.wait_idle()
    await ReadOnly()
    assert int(dut.pulses.value) == 3
    rise, fall = tb.edges()
    assert abs((fall - rise) - 120 / tb.step_clks) < 1e-9


@cocotb.test()
async def pulses_outside_the_window_are_ignored(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.clear()
    dut.accept.value = 0
    await tb.pulse(30)  # window closed: not taken
    await ClockCycles(dut.clk, 5)
    assert int(dut.hit.value) == 0 and int(dut.busy.value) == 0
    await FallingEdge(dut.clk)
    dut.pd.value = 1  # a pulse already high when the window opens
    await ClockCycles(dut.clk, 3)
    dut.accept.value = 1
    await ClockCycles(dut.clk, 20)
    await FallingEdge(dut.clk)
    dut.pd.value = 0  # its fall alone is not a pulse
    await ClockCycles(dut.clk, 30)
    assert int(dut.hit.value) == 0 and int(dut.pulses.value) == 0


FIELDS = ("fall_count", "width", "rise_dt", "rise_span", "fall_dt", "fall_span", "pulses")


@cocotb.test()
async def a_pulse_too_wide_to_measure_is_counted_but_not_kept(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.clear()
    await tb.pulse(3 * tb.step_clks)
    await ClockCycles(dut.clk, 2 * tb.step_clks)
    await tb.pulse((1 << tb.width_w) * tb.step_clks)  # its width saturates
    await tb.wait_idle()
    await ReadOnly()
    assert int(dut.pulses.value) == 2
    assert int(dut.width.value) in (2, 3, 4), int(dut.width.value)  # the first pulse stays


@cocotb.test()
async def results_shift_out_a_nibble_at_a_time(dut):
    tb = TB(dut)
    # pulses read out as 4 bits, the width as WIDTH_W, the timing fields as TIME_W
    field_bits = (32, tb.width_w, *[tb.time_w] * 4, 4)
    await reset(dut)
    await tb.clear()
    await tb.pulse(30)
    await ClockCycles(dut.clk, 20)
    await tb.pulse(57)
    await tb.wait_idle()
    await ReadOnly()
    expected = [int(getattr(dut, name).value) for name in FIELDS]
    assert expected[-1] == 2
    await FallingEdge(dut.clk)
    dut.pd.value = 1  # a pulse that opens before the read-out and closes during it
    await ClockCycles(dut.clk, 3)
    await FallingEdge(dut.clk)
    got = [0] * len(FIELDS)
    fed = 0x5A3C96F1  # nibble n goes into the top of every field at shift n
    dut.shift.value = 1
    for n in range(8):
        dut.shift_in.value = (fed >> (4 * n) & 0xF) * 0x1111111
        await ReadOnly()
        out = int(dut.shift_out.value)
        for k, bits in enumerate(field_bits):
            if 4 * n < bits:
                got[k] |= (out >> (4 * k) & 0xF) << (4 * n)
        await FallingEdge(dut.clk)
        if n == 4:
            dut.pd.value = 0  # closes while shifting: must not be taken
    dut.shift.value = 0
    dut.shift_in.value = 0
    assert got == expected, (got, expected)
    await ClockCycles(dut.clk, 3 * tb.step_clks)
    await ReadOnly()
    # each field holds the last nibbles fed in, and nothing was written over them
    held = [int(getattr(dut, name).value) for name in FIELDS]
    assert held == [
        fed >> (32 - bits) & (7 if k == 6 else (1 << bits) - 1) for k, bits in enumerate(field_bits)
    ], held


@pytest.mark.hdl
@pytest.mark.parametrize(("step_clks", "time_w"), [(10, 8), (37, 16)])
def test_photo_capture(step_clks, time_w):
    run_bench(
        "tb_photo_capture",
        ["photo_capture.v"],
        "test_photo_capture",
        {"STEP_CLKS": step_clks, "TIME_W": time_w},
        seed=13,
    )
