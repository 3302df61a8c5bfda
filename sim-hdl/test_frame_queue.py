"""frame_queue: frames come out whole and in order with a sequence number after the type;
when every slot is full the writer is told so and nothing is overwritten."""

from __future__ import annotations

import random

import cocotb
import pytest
from cocotb.triggers import FallingEdge, RisingEdge

from theodolite_hdl.bench_util import reset
from theodolite_hdl.hdl_runner import run_bench


class TB:
    def __init__(self, dut):
        self.dut = dut
        self.ready_p = 1.0
        self.frames: list[bytes] = []
        self._cur: list[int] = []
        for name in ("wr_en", "wr_commit", "wr_addr", "wr_data", "wr_len", "out_ready"):
            getattr(dut, name).value = 0
        cocotb.start_soon(self._reader())

    async def _reader(self):
        rng = random.Random(2)
        while True:
            await FallingEdge(self.dut.clk)
            self.dut.out_ready.value = int(rng.random() < self.ready_p)
            await RisingEdge(self.dut.clk)
            if int(self.dut.out_valid.value) and int(self.dut.out_ready.value):
                self._cur.append(int(self.dut.out_data.value))
                if int(self.dut.out_last.value):
                    self.frames.append(bytes(self._cur))
                    self._cur = []

    async def write(self, frame: bytes) -> bool:
        """Write type + body into the current slot and commit; False if the queue was full."""
        await FallingEdge(self.dut.clk)
        if int(self.dut.full.value):
            return False
        for i, byte in enumerate(frame):
            self.dut.wr_en.value = 1
            self.dut.wr_addr.value = i
            self.dut.wr_data.value = byte
            await FallingEdge(self.dut.clk)
        self.dut.wr_en.value = 0
        self.dut.wr_commit.value = 1
        self.dut.wr_len.value = len(frame)
        await FallingEdge(self.dut.clk)
        self.dut.wr_commit.value = 0
        return True


def with_seq(frame: bytes, seq: int) -> bytes:
    return frame[:1] + bytes([seq & 0xFF]) + frame[1:]


@cocotb.test()
async def frames_keep_order_and_get_sequence_numbers(dut):
    tb = TB(dut)
    await reset(dut)
    rng = random.Random(8)
    tb.ready_p = 0.7
    sent = []
    for _ in range(10):
        frame = bytes(rng.getrandbits(8) for _ in range(rng.randrange(1, 80)))
        while not await tb.write(frame):
            pass
        sent.append(frame)
    for _ in range(3000):
        await RisingEdge(dut.clk)
    assert tb.frames == [with_seq(f, i) for i, f in enumerate(sent)]


@cocotb.test()
async def a_full_queue_refuses_frames(dut):
    tb = TB(dut)
    tb.ready_p = 0.0  # the UART is stuck
    await reset(dut)
    slots = int(dut.SLOTS.value)
    accepted = [await tb.write(bytes([0x10 + i, i])) for i in range(slots + 2)]
    assert accepted == [True] * slots + [False, False]
    tb.ready_p = 1.0
    for _ in range(200):
        await RisingEdge(dut.clk)
    assert tb.frames == [bytes([0x10 + i, i, i]) for i in range(slots)]


@pytest.mark.hdl
def test_frame_queue():
    run_bench("tb_frame_queue", ["frame_queue.v"], "test_frame_queue", {"SLOTS": 4}, seed=19)
