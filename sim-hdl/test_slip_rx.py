"""slip_rx: the unstuffed bytes of every frame equal payload || crc as the host framed them;
a bad escape spoils a frame, ESC then END aborts it, and the receiver resynchronises."""

from __future__ import annotations

import random

import cocotb
import pytest
from cocotb.triggers import ClockCycles, FallingEdge, RisingEdge

from theodolite.protocol.crc import crc16
from theodolite.protocol.slip import encode_frame
from theodolite_hdl.bench_util import reset
from theodolite_hdl.hdl_runner import run_bench


class TB:
    def __init__(self, dut):
        self.dut = dut
        self.frames: list[bytes] = []
        self.current = bytearray()
        self.bad_escapes = 0
        self.aborts = 0
        dut.rx_valid.value = 0
        dut.rx_data.value = 0
        cocotb.start_soon(self._collect())

    async def _collect(self):
        while True:
            await RisingEdge(self.dut.clk)
            strobes = [
                int(self.dut.data_valid.value),
                int(self.dut.frame_end.value),
                int(self.dut.bad_escape.value),
                int(self.dut.aborted.value),
            ]
            assert sum(strobes) <= 1, strobes  # one verdict a byte
            if strobes[0]:
                self.current.append(int(self.dut.data.value))
            if strobes[1]:
                self.frames.append(bytes(self.current))
                self.current.clear()
            self.bad_escapes += strobes[2]
            self.aborts += strobes[3]
            if strobes[3]:
                self.current.clear()

    async def bytes_in(self, data: bytes, gap: int = 2):
        for byte in data:
            await FallingEdge(self.dut.clk)
            self.dut.rx_data.value = byte
            self.dut.rx_valid.value = 1
            await FallingEdge(self.dut.clk)
            self.dut.rx_valid.value = 0
            await ClockCycles(self.dut.clk, gap)
        await ClockCycles(self.dut.clk, 3)


@cocotb.test()
async def frames_are_unstuffed(dut):
    tb = TB(dut)
    await reset(dut)
    rng = random.Random(5)
    payloads = [bytes([0xC0, 0xDB, 0xDC, 0xDD, 0xC0])]
    payloads += [rng.randbytes(rng.randint(1, 20)) for _ in range(12)]
    for payload in payloads:
        await tb.bytes_in(encode_frame(payload), gap=rng.randint(2, 6))
    # each frame is END ... END: the empty frames between are idle line
    got = [f for f in tb.frames if f]
    assert got == [p + crc16(p).to_bytes(2, "big") for p in payloads]
    assert tb.bad_escapes == 0 and tb.aborts == 0


@cocotb.test()
async def bad_escapes_spoil_and_abort(dut):
    tb = TB(dut)
    await reset(dut)
    await tb.bytes_in(bytes([0xC0, 0x10, 0xDB, 0x01, 0x02, 0xC0]))  # ESC then a plain byte
    assert tb.bad_escapes == 1 and tb.aborts == 0
    await tb.bytes_in(bytes([0x10, 0xDB, 0xC0]))  # ESC then END: aborted, not a frame end
    assert tb.aborts == 1
    ends = len(tb.frames)
    await tb.bytes_in(bytes([0xDB, 0xDB]))  # ESC ESC: bad, and the escape is over
    assert tb.bad_escapes == 2
    await tb.bytes_in(encode_frame(b"\x01\x02"))
    assert tb.frames[-1] == b"\x01\x02" + crc16(b"\x01\x02").to_bytes(2, "big")
    assert len(tb.frames) == ends + 2  # the END that closes the spoiled bytes, then the frame


@pytest.mark.hdl
def test_slip_rx():
    run_bench("tb_slip_rx", ["slip_rx.v"], "test_slip_rx", {}, seed=31)
