"""cocotb module: the CCPU physics bench with faults (fault_events) and a host loop that keeps
every frame with its time. In tracking mode the host is laser.session's WindowFollower (the
same closed loop as `laser track`), so re-acquisition after the receiver comes back is the
host's own decision. Optionally the serial line corrupts bytes both ways (campaign 3).

Config: $CCPU_BENCH_CONFIG is a JSON {"bench": BenchConfig fields, "faults": [...],
"line_error_rate": r, "line_seed": n, "timed_commands": [[rev, hex], ...],
"probe_direction": bool}; the result goes to bench_result.json.
"""

from __future__ import annotations

import json
import os
import random
from pathlib import Path

import cocotb
import numpy as np
from cocotb.triggers import ClockCycles, Edge, Timer

from theodolite.errors import TheodoliteError
from theodolite.laser.frames import Capture, CcpuFrameReader, Status
from theodolite.laser.session import WindowFollower
from theodolite_hdl import fault_events
from theodolite_hdl.ccpu_bench import CONFIG_ENV, RESULT_FILE, BenchConfig, CcpuBench

POLL_REVS = 0.02


class _Port:
    """What WindowFollower writes to: bytes queued for the UART source."""

    def __init__(self) -> None:
        self.queued: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.queued.append(data)


def flip_bytes(data: bytes, rate: float, rng: random.Random) -> tuple[bytes, int]:
    """Each byte with one bit flipped with probability `rate` (noise on an 8N1 line)."""
    out = bytearray(data)
    hits = 0
    for i in range(len(out)):
        if rng.random() < rate:
            out[i] ^= 1 << rng.randrange(8)
            hits += 1
    return bytes(out), hits


def frame_dict(frame) -> dict:
    """What the checks read of a decoded frame."""
    if isinstance(frame, Status):
        return {"type": "STATUS", "seq": frame.seq, "faults": list(frame.fault_names),
                "mode": frame.mode_name, "laser_mask": frame.laser_mask,
                "rev_counts": list(frame.rev_counts), "commands_ok": frame.commands_ok,
                "command_errors": frame.command_errors}  # fmt: skip
    return {"type": "CAPTURE", "seq": frame.seq, "laser": frame.laser,
            "flags": list(frame.flag_names), "pulses": list(frame.pulses), "hit": frame.hit,
            "rev_count": frame.rev_count, "fall_count": list(frame.fall_count)}  # fmt: skip


class FaultBench(CcpuBench):
    def __init__(self, dut, cfg: dict):
        super().__init__(dut, BenchConfig(**cfg["bench"]))
        self.faults = cfg.get("faults", [])
        self.rate = float(cfg.get("line_error_rate", 0.0))
        self.line_rng = random.Random(cfg.get("line_seed", 1))
        self.timed = sorted(cfg.get("timed_commands", []))
        self.probe = cfg.get("probe_direction", False)
        self.host_reader = CcpuFrameReader()  # what the host decodes (after line errors)
        self.frames: list[dict] = []  # every frame the host decoded, with its time (revs)
        self.fix_revs: list[list] = []  # [rev, mode, all captures TRACKING-flagged]
        self.direction_changes = 0
        self.refused: list[list] = []  # [rev, why] of captures that completed no fix
        self.rx_flipped = self.tx_flipped = self.tx_bytes = 0
        self.rx_hit_offsets: list[int] = []  # offsets in the line's bytes that were flipped
        self._host_offset = 0
        self.port = _Port()
        self.follower = WindowFollower(self.port, self.setup)

    async def start(self) -> None:
        revs = self.scene_revs()
        nominal_hz = float(np.mean(self.cfg.rev_hz))
        duration = revs / nominal_hz
        clock_s = 1.0 / (self.bench.clk_hz * self.time_scale)
        events = self.scene.events(duration, clock_s)
        events = fault_events.apply(events, self.faults, 1.0 / nominal_hz, clock_s)
        events.write("events.txt", self.time_scale)
        self.dut.rst.value = 1
        await ClockCycles(self.dut.clk, 4)
        self.dut.rst.value = 0
        self.dut.start.value = 1
        cocotb.start_soon(self.sink.run())
        if self.probe:
            cocotb.start_soon(self._count_direction_changes())
        for hex_frame in self.bench.commands:
            await self.send(bytes.fromhex(hex_frame))

    async def _count_direction_changes(self) -> None:
        """The decoders' direction outputs (`ups` in ccpu_top): every motor turns one way, so
        each change is an encoder glitch that passed the filter (a step and its return)."""
        ups = self.dut.dut.ups
        while True:
            await Edge(ups)
            self.direction_changes += 1

    async def send(self, data: bytes) -> None:
        if self.rate:
            data, hits = flip_bytes(data, self.rate, self.line_rng)
            self.tx_flipped += hits
        self.tx_bytes += len(data)
        await self.source.write(data)

    def rev(self, t_s: float) -> float:
        return t_s / self.rev_sim_s

    def host_poll(self) -> list[tuple[float, object]]:
        start, end = self._read, len(self.sink.received)
        self._read = end
        out = []
        for t_s, piece in self._segments(start, end):
            if self.rate:
                flipped, hits = flip_bytes(piece, self.rate, self.line_rng)
                self.rx_flipped += hits
                self.rx_hit_offsets += [
                    self._host_offset + i
                    for i, (a, b) in enumerate(zip(piece, flipped, strict=True))
                    if a != b
                ]
                self._host_offset += len(piece)
                piece = flipped
            for frame in self.host_reader.feed(piece):
                out.append((t_s, frame))
        return out

    def record(self, t_s: float, frame) -> None:
        self.frames.append({"rev": round(self.rev(t_s), 4), **frame_dict(frame)})

    async def run(self) -> dict:
        await self.start()
        tracking = self.bench.mode == "tracking"
        if tracking:
            self.follower.start()
        end_s = self.scene_revs() * self.rev_sim_s
        while self.now_s() < end_s:
            await Timer(POLL_REVS * self.rev_sim_s * 1e9, "ns", round_mode="round")
            while self.timed and self.timed[0][0] <= self.rev(self.now_s()):
                await self.send(bytes.fromhex(self.timed.pop(0)[1]))
            for t_s, frame in self.host_poll():
                self.record(t_s, frame)
                if not isinstance(frame, Capture):
                    continue
                if tracking:
                    self.follower(frame)
                try:
                    fix = self.assembler.add(frame)
                except TheodoliteError as exc:  # angles no fix can come from: the host refuses
                    self.refused.append([round(self.rev(t_s), 4), str(exc)])
                    continue
                if fix is not None:
                    every_tracking = all(c.has("TRACKING") for c in fix.captures)
                    self.fix_revs.append(
                        [round(self.rev(t_s), 4), fix.position_mm.tolist(), every_tracking]
                    )
            for data in self.port.queued:
                await self.send(data)
            self.port.queued.clear()
        return {
            "frames": self.frames,
            "fixes": self.fix_revs,
            "refused": self.refused,
            "stream": bytes(self.sink.received).hex(),  # the line's bytes, before line errors
            "reader_stats": self.host_reader.stats.as_dict(),
            "direction_changes": self.direction_changes,
            "rx_flipped": self.rx_flipped,
            "rx_hit_offsets": self.rx_hit_offsets,
            "tx_flipped": self.tx_flipped,
            "tx_bytes": self.tx_bytes,
            "revs": self.rev(self.now_s()),
            "truth": list(self.cfg.position_mm),
        }


@cocotb.test()
async def run_fault_bench(dut):
    cfg = json.loads(Path(os.environ[CONFIG_ENV]).read_text())
    result = await FaultBench(dut, cfg).run()
    with open(RESULT_FILE, "w") as fh:
        json.dump(result, fh)
