"""slip_tx: the wire bytes equal the host's encode_frame for random payloads, with stalls on
both sides, and the host's decoder accepts them (CRC computed on the fly)."""

from __future__ import annotations

import random

import cocotb
import pytest
from cocotb.triggers import FallingEdge, RisingEdge

from theodolite.protocol.slip import FrameDecoder, encode_frame
from theodolite_hdl.bench_util import reset
from theodolite_hdl.hdl_runner import run_bench


class TB:
    def __init__(self, dut, rng: random.Random):
        self.dut = dut
        self.rng = rng
        self.out: list[int] = []
        dut.in_valid.value = 0
        dut.in_last.value = 0
        dut.in_data.value = 0
        dut.out_ready.value = 0
        cocotb.start_soon(self._sink())

    async def _sink(self):
        while True:
            await FallingEdge(self.dut.clk)
            self.dut.out_ready.value = int(self.rng.random() < 0.6)
            await RisingEdge(self.dut.clk)
            if int(self.dut.out_valid.value) and int(self.dut.out_ready.value):
                self.out.append(int(self.dut.out_data.value))

    async def send(self, payload: bytes):
        for i, byte in enumerate(payload):
            while True:
                await FallingEdge(self.dut.clk)
                if self.rng.random() < 0.8:
                    break
                self.dut.in_valid.value = 0
            self.dut.in_data.value = byte
            self.dut.in_last.value = int(i == len(payload) - 1)
            self.dut.in_valid.value = 1
            await RisingEdge(self.dut.clk)
            while not int(self.dut.in_ready.value):
                await RisingEdge(self.dut.clk)
        await FallingEdge(self.dut.clk)
        self.dut.in_valid.value = 0


@cocotb.test()
async def frames_match_the_host_encoder(dut):
    rng = random.Random(31)
    tb = TB(dut, rng)
    await reset(dut)
    payloads = [bytes([0x02, 0x00]), bytes([0xC0, 0xDB, 0xC0, 0xDB])]
    payloads += [bytes(rng.getrandbits(8) for _ in range(rng.randrange(2, 90))) for _ in range(12)]
    payloads.append(bytes([0xC0] * 40))  # worst-case stuffing
    for p in payloads:
        await tb.send(p)
    for _ in range(2000):
        await RisingEdge(dut.clk)
    expected = b"".join(encode_frame(p) for p in payloads)
    assert bytes(tb.out) == expected
    decoded = list(FrameDecoder(96).feed(bytes(tb.out)))
    assert decoded == payloads


@pytest.mark.hdl
def test_slip_tx():
    run_bench("tb_slip_tx", ["slip_tx.v"], "test_slip_tx", {}, seed=17)
