"""laser_sequencer: acquisition gives each laser one revolution of its own motor; tracking
serves every window about once per revolution; stalls, missed windows and misses are reported
with flags and never stop the machine; at most one laser is on at any time; a pulse cut by the
laser switching on is never taken for the beam's edge."""

from __future__ import annotations

import cocotb
import pytest
from cocotb.triggers import ClockCycles, ReadOnly, RisingEdge

from theodolite.protocol.ccpu_spec import PROTOCOL
from theodolite_hdl.bench_util import reset
from theodolite_hdl.hdl_runner import run_bench

FLAG = {k: 1 << v for k, v in PROTOCOL.enums["capture_flag"].items()}
MODE = PROTOCOL.enums["mode"]
PERIODS = (10, 11, 9)  # clocks per step of the toy motors in the wrapper


class TB:
    def __init__(self, dut):
        self.dut = dut
        self.rev = int(dut.REV.value)
        self.frames: list[dict] = []
        self.cycle = 0
        self.overlap = 0
        self.on_cycles = [0, 0, 0]
        self.windows: list[tuple[int, int]] = []  # (laser, clocks on) per finished window
        dut.mode.value = MODE["IDLE"]
        dut.laser_mask.value = 0b111
        dut.freeze.value = 0
        dut.stalled.value = 0
        dut.win_lo.value = 0
        dut.win_hi.value = 0
        self.set_hits(40, 120, 170)
        cocotb.start_soon(self._watch())

    def set_hits(self, *at: int):
        self.dut.hit_at.value = at[0] | at[1] << 8 | at[2] << 16

    def set_windows(self, windows):
        lo = hi = 0
        for i, (a, b) in enumerate(windows):
            lo |= a << (32 * i)
            hi |= b << (32 * i)
        self.dut.win_lo.value = lo
        self.dut.win_hi.value = hi

    async def _watch(self):
        prev_en = on_since = 0
        while True:
            await RisingEdge(self.dut.clk)
            await ReadOnly()
            self.cycle += 1
            en = int(self.dut.laser_en.value)
            if bin(en).count("1") > 1:
                self.overlap += 1
            for i in range(3):
                self.on_cycles[i] += en >> i & 1
            if en and not prev_en:
                on_since = self.cycle
            if prev_en and not en:
                self.windows.append((prev_en.bit_length() - 1, self.cycle - on_since))
            prev_en = en
            if int(self.dut.frame_start.value):
                self.frames.append(
                    {
                        "cycle": self.cycle,
                        "laser": int(self.dut.active.value),
                        "flags": int(self.dut.flags.value),
                        "rise": int(self.dut.rise_count.value),
                        "pulses": int(self.dut.pulses.value),
                    }
                )

    async def revs(self, n: float):
        await ClockCycles(self.dut.clk, int(n * self.rev * max(PERIODS)))


@cocotb.test()
async def acquisition_takes_one_revolution_per_laser(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.revs(1.2)  # every motor has passed its beam-break
    dut.mode.value = MODE["ACQUISITION"]
    await tb.revs(9.5)
    frames = tb.frames
    assert len(frames) >= 6
    order = [f["laser"] for f in frames]
    assert order[:6] == [1, 2, 0, 1, 2, 0]
    hits = {0: 40, 1: 120, 2: 170}
    for f in frames:
        assert f["flags"] == 0, f
        assert f["rise"] == hits[f["laser"]] and f["pulses"] == 1
    assert tb.overlap == 0
    # each window is the switch-on time and then one revolution of its own motor (plus at most
    # a pulse's drain)
    assert len(tb.windows) >= 6
    switch_on = int(dut.SWITCH_ON.value)
    for laser, clocks in tb.windows:
        one_rev = clocks - switch_on
        assert abs(one_rev - tb.rev * PERIODS[laser]) <= 2 * PERIODS[laser], (laser, clocks)
    gaps = [b["cycle"] - a["cycle"] for a, b in zip(frames, frames[1:], strict=False)]
    assert max(gaps) < tb.rev * max(PERIODS) + switch_on + 20


@cocotb.test()
async def a_stalled_motor_is_reported_and_skipped(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.revs(1.2)
    dut.freeze.value = 0b100
    dut.stalled.value = 0b100
    dut.laser_mask.value = 0b111
    dut.mode.value = MODE["ACQUISITION"]
    await tb.revs(5)
    stalls = [f for f in tb.frames if f["laser"] == 2]
    assert stalls and all(f["flags"] & FLAG["STALL"] for f in stalls)
    # no window opened, so nothing can have been hit (whatever the last window left)
    assert all(f["flags"] & FLAG["NO_HIT"] for f in stalls), stalls
    others = [f for f in tb.frames if f["laser"] != 2]
    assert len(others) >= 3 and all(f["flags"] == 0 for f in others)


@cocotb.test()
async def a_stall_in_the_middle_of_a_window_cuts_it_short(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.revs(1.2)
    dut.laser_mask.value = 0b001
    dut.mode.value = MODE["ACQUISITION"]
    await tb.revs(0.3)
    dut.freeze.value = 0b001  # the motor stops with laser A on
    await tb.revs(0.3)
    dut.stalled.value = 0b001  # the timeout runs out
    await tb.revs(0.2)
    assert tb.frames and tb.frames[-1]["flags"] & FLAG["STALL"]
    assert int(dut.laser_en.value) == 0


@cocotb.test()
async def masked_lasers_are_never_switched_on(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.revs(1.2)
    dut.laser_mask.value = 0b101
    dut.mode.value = MODE["ACQUISITION"]
    await tb.revs(5)
    assert {f["laser"] for f in tb.frames} == {0, 2}
    assert tb.on_cycles[1] == 0


@cocotb.test()
async def tracking_serves_each_window_once_per_revolution(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.revs(1.2)
    tb.set_windows([(30, 56), (110, 136), (160, 186)])
    dut.mode.value = MODE["TRACKING"]
    await tb.revs(10)
    frames = [f for f in tb.frames if f["cycle"] > 2 * tb.rev * max(PERIODS)]
    for laser, hit in ((0, 40), (1, 120), (2, 170)):
        mine = [f for f in frames if f["laser"] == laser]
        assert len(mine) >= 6, (laser, len(mine))
        assert all(f["flags"] & FLAG["TRACKING"] for f in mine)
        # a window opened late, behind another laser's, may miss the start of its pulse
        served = [f for f in mine if not f["flags"] & (FLAG["MISSED"] | FLAG["NO_HIT"])]
        assert len(served) >= 4 and all(f["rise"] == hit for f in served), (laser, mine)
    assert tb.overlap == 0
    # each laser is on only inside its window: 26 of 200 counts, 13 % of the time
    assert all(on < 0.16 * tb.cycle for on in tb.on_cycles), (tb.on_cycles, tb.cycle)


@cocotb.test()
async def tracking_reports_missed_windows_and_misses(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.revs(1.2)
    tb.set_hits(40, 255, 170)  # laser C never hits
    tb.set_windows([(30, 56), (110, 136), (250, 260)])  # D's window is beyond its revolution
    dut.mode.value = MODE["TRACKING"]
    await tb.revs(8)
    by_laser = {i: [f for f in tb.frames if f["laser"] == i] for i in range(3)}
    assert by_laser[1] and all(f["flags"] & FLAG["NO_HIT"] for f in by_laser[1])
    assert by_laser[2] and all(f["flags"] & FLAG["MISSED"] for f in by_laser[2])
    hits_a = [f for f in by_laser[0] if not f["flags"] & FLAG["NO_HIT"]]
    assert len(hits_a) >= 4 and all(f["rise"] == 40 for f in hits_a)


@cocotb.test()
async def a_pulse_cut_by_the_switch_on_is_not_taken(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.revs(1.2)
    dut.laser_mask.value = 0b011
    # laser A's window opens halfway through its pulse (counts 40..45): the photodiode lights
    # up as the laser switches on, which is not the beam's edge
    tb.set_windows([(42, 60), (110, 136), (0, 0)])
    dut.mode.value = MODE["TRACKING"]
    await tb.revs(5)
    a = [f for f in tb.frames if f["laser"] == 0]
    assert len(a) >= 3 and all(f["flags"] & FLAG["NO_HIT"] for f in a), a
    c = [f for f in tb.frames if f["laser"] == 1]
    served = [f for f in c if not f["flags"] & (FLAG["MISSED"] | FLAG["NO_HIT"])]
    assert len(served) >= 2 and all(f["rise"] == 120 for f in served), c


@cocotb.test()
async def idle_mode_switches_everything_off(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.revs(1.2)
    dut.mode.value = MODE["ACQUISITION"]
    await tb.revs(1.5)
    dut.mode.value = MODE["IDLE"]
    await tb.revs(1.2)  # the running window finishes, then nothing more
    n = len(tb.frames)
    await tb.revs(2)
    assert len(tb.frames) == n and int(dut.laser_en.value) == 0


@pytest.mark.hdl
def test_laser_sequencer():
    run_bench(
        "tb_laser_sequencer",
        ["laser_sequencer.v", "photo_capture.v"],
        "test_laser_sequencer",
        {"REV": 200},
        seed=37,
    )
