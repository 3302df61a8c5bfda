"""frame_writer: the STATUS and CAPTURE bytes it commits to the queue decode, with the host's
decoder, to the fields it was given (the photodiode chain played by the bench); a CAPTURE goes
before a due STATUS, and with the queue full a CAPTURE is dropped whole and said so."""

from __future__ import annotations

import os
import random
from pathlib import Path

import cocotb
import pytest
from cocotb.triggers import ClockCycles, FallingEdge, RisingEdge

from theodolite.protocol import messages
from theodolite.protocol.ccpu_spec import PROTOCOL as CCPU
from theodolite.protocol.schema import load_protocol
from theodolite_hdl.bench_util import reset
from theodolite_hdl.hdl_runner import run_bench

# the definition the RTL under test was generated from: a reordered copy in
# tests/test_rtl_offsets.py, else protocol/ccpu.toml
_DEFINITION = os.environ.get("CCPU_PROTOCOL_DIR")
PROTOCOL = load_protocol(Path(_DEFINITION), "ccpu") if _DEFINITION else CCPU

PHOTOS = 4
# the chain's fields, their register widths in bits (tb_frame_writer), in frame order
REGISTER_BITS = {
    "fall_count": 32,
    "width": 8,
    "rise_dt": 12,
    "rise_span": 12,
    "fall_dt": 12,
    "fall_span": 12,
    "pulses": 4,
}
CAPTURE = next(m for m in PROTOCOL.messages if m.name == "CAPTURE").to_host
CHAIN_FIELDS = [(f.name, REGISTER_BITS[f.name]) for f in CAPTURE.fields if f.name in REGISTER_BITS]
CLK_HZ = 48_000_000


class TB:
    def __init__(self, dut, rng: random.Random):
        self.dut = dut
        self.rng = rng
        self.mem = bytearray(128)
        self.frames: list[bytes] = []
        self.chain: list[int] = []
        self.strobes = {"status_take": 0, "capture_drop": 0, "frame_done": 0}
        for name in (
            "frame_start",
            "status_due",
            "queue_full",
            "laser",
            "flags",
            "rev_count",
            "start_count",
            "chain_in",
        ):
            getattr(dut, name).value = 0
        self.status = dict(
            mode=2,
            laser_mask=0b101,
            faults=0xC5,
            rev_counts=(20504, 4096, 1),
            commands_ok=17,
            command_errors=3,
            frames_dropped=250,
            last_command_seq=0x99,
        )
        dut.mode.value = self.status["mode"]
        dut.laser_mask.value = self.status["laser_mask"]
        dut.faults.value = self.status["faults"]
        dut.rev_counts.value = sum(c << (32 * i) for i, c in enumerate(self.status["rev_counts"]))
        dut.cmds_ok.value = self.status["commands_ok"]
        dut.cmd_errors.value = self.status["command_errors"]
        dut.frames_dropped.value = self.status["frames_dropped"]
        dut.last_seq.value = self.status["last_command_seq"]
        cocotb.start_soon(self._queue_and_chain())

    async def _queue_and_chain(self):
        while True:
            await RisingEdge(self.dut.clk)
            for name in self.strobes:
                self.strobes[name] += int(getattr(self.dut, name).value)
            if int(self.dut.chain_shift.value) and self.chain:
                self.chain.pop(0)  # past its end the chain gives zeros (the header's slots)
            self.dut.chain_in.value = self.chain[0] if self.chain else 0
            if int(self.dut.wr_en.value):
                self.mem[int(self.dut.wr_addr.value)] = int(self.dut.wr_data.value)
            if int(self.dut.wr_commit.value):
                self.frames.append(bytes(self.mem[: int(self.dut.wr_len.value)]))

    def load_capture(self) -> dict:
        """Header inputs and the chain's contents: returns the CAPTURE fields they make."""
        r = self.rng
        fields = dict(
            laser=r.randrange(3),
            flags=r.randrange(128),
            rev_count=r.getrandbits(32),
            start_count=r.getrandbits(32),
        )
        for name in ("laser", "flags", "rev_count", "start_count"):
            getattr(self.dut, name).value = fields[name]
        self.chain = []
        for name, bits in CHAIN_FIELDS:
            values = tuple(r.getrandbits(bits) for _ in range(PHOTOS))
            fields[name] = values
            for v in values:
                self.chain += [(v >> (4 * n)) & 0xF for n in range(bits // 4)]
        return fields

    async def until(self, name: str, clocks: int = 400):
        for _ in range(clocks):
            await RisingEdge(self.dut.clk)
            if int(getattr(self.dut, name).value):
                return
        raise AssertionError(f"no {name} within {clocks} clocks")

    async def strobe(self, name: str):
        await FallingEdge(self.dut.clk)
        getattr(self.dut, name).value = 1
        await FallingEdge(self.dut.clk)
        getattr(self.dut, name).value = 0


def decoded(frame: bytes):
    msg = messages.decode(PROTOCOL, frame[:1] + b"\x00" + frame[1:], "to_host")  # seq: slip_tx's
    return msg.name, msg.fields


@cocotb.test()
async def status_and_capture_bytes(dut):
    tb = TB(dut, random.Random(41))
    await reset(dut)
    dut.status_due.value = 1
    await tb.until("status_take")
    dut.status_due.value = 0
    await tb.until("wr_commit")
    await ClockCycles(dut.clk, 2)
    name, fields = decoded(tb.frames[-1])
    assert name == "STATUS"
    assert fields == {**tb.status, "clk_hz": CLK_HZ, "schema_hash": PROTOCOL.schema_hash}
    for _ in range(3):
        want = tb.load_capture()
        await tb.strobe("frame_start")
        await tb.until("frame_done")
        await ClockCycles(dut.clk, 4)
        assert decoded(tb.frames[-1]) == ("CAPTURE", want)
        assert not tb.chain  # every nibble of the chain was read, none twice
    assert tb.strobes == {"status_take": 1, "capture_drop": 0, "frame_done": 3}


@cocotb.test()
async def a_capture_goes_first_and_a_full_queue_drops_it(dut):
    tb = TB(dut, random.Random(43))
    await reset(dut)
    want = tb.load_capture()
    dut.status_due.value = 1
    await tb.until("status_take")  # the writer is busy with a STATUS ...
    await tb.strobe("frame_start")  # ... when a CAPTURE and another STATUS wait
    await tb.until("status_take")
    dut.status_due.value = 0
    await tb.until("wr_commit")
    await ClockCycles(dut.clk, 4)
    assert [decoded(f)[0] for f in tb.frames] == ["STATUS", "CAPTURE", "STATUS"]
    assert decoded(tb.frames[1])[1] == want
    dut.queue_full.value = 1
    dut.status_due.value = 1
    tb.load_capture()
    await tb.strobe("frame_start")
    await tb.until("frame_done")
    await ClockCycles(dut.clk, 200)
    assert len(tb.frames) == 3  # dropped, and no STATUS written to a full queue
    assert tb.strobes == {"status_take": 2, "capture_drop": 1, "frame_done": 2}
    dut.queue_full.value = 0
    await tb.until("status_take")


@pytest.mark.hdl
def test_frame_writer():
    run_bench("tb_frame_writer", ["frame_writer.v"], "test_frame_writer", {}, seed=43)
