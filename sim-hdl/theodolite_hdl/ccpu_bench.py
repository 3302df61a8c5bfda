"""The CCPU physics bench: the laser scene model drives ccpu_top (tb_ccpu_top.v) and the host
pipeline (frame reader, angles, triangulation) closes the loop, sending tracking windows back
over the UART like the real host would.

Time is scaled: the scene runs in physical seconds (motors near 10 rev/s), the simulated CCPU
sees a revolution in counts_per_rev * clocks_per_count clocks. Everything the scene does
(speeds, jitter, flicker) scales with it; glitch widths are given in clocks.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import cocotb
import numpy as np
from cocotb.triggers import ClockCycles, Timer

from theodolite.laser.angles import FixAssembler, tracking_window
from theodolite.laser.frames import Capture, CcpuFrameReader, CommandEncoder, Status
from theodolite.laser.geometry import triangulate
from theodolite.laser.scene import Scene, SceneConfig
from theodolite.protocol.framing_spec import SLIP_END
from theodolite_hdl.uart_sink import UartSink
from theodolite_hdl.uart_source import UartSource

CONFIG_ENV = "CCPU_BENCH_CONFIG"  # path of a JSON BenchConfig for the `run` test
RESULT_FILE = "bench_result.json"  # written in the run directory
WINDOW_MARGIN_DEG = 1.0  # tracking window beyond the pulses seen last time
POLL_REVS = 0.02  # how often the host reads the UART, in revolutions


@dataclass
class BenchConfig:
    scene: dict = field(default_factory=dict)  # SceneConfig fields; "typical": true for noise
    mode: str = "acquisition"  # acquisition | tracking
    fixes: int = 3  # fixes to collect in `mode` (tracking: after the acquisition fix)
    clocks_per_count: int = 24
    clk_hz: int = 48_000_000
    baud: int = 4_000_000  # the UART scales with the revolution too (1 Mbaud at 10 rev/s)
    max_revs: float = 0.0  # 0: enough for the fixes asked for
    commands: list = field(default_factory=list)  # extra raw command frames, hex, at start

    def scene_config(self) -> SceneConfig:
        opts = dict(self.scene)
        typical = opts.pop("typical", False)
        for key in ("position_mm", "orientation_deg", "rev_hz", "occluded", "photodiodes_mm"):
            if key in opts:
                opts[key] = tuple(
                    tuple(v) if isinstance(v, list) else v for v in opts[key]
                )  # JSON lists -> the tuples SceneConfig uses
        return SceneConfig.typical(**opts) if typical else SceneConfig(**opts)

    def hdl_parameters(self) -> dict[str, int]:
        """ccpu_top parameters matching this bench's time scale."""
        cfg = self.scene_config()
        rev_s = cfg.counts_per_rev * self.clocks_per_count / self.clk_hz
        return {
            "CLK_HZ": self.clk_hz,
            "BAUD": self.baud,
            "COUNTS_PER_REV": cfg.counts_per_rev,
            "STATUS_PERIOD_US": max(1, int(rev_s * 1e6)),
            "DEFAULT_TIMEOUT_US": max(1, int(2.5 * rev_s * 1e6)),
            "DEFAULT_GLITCH": 4,
        }


def load_config() -> BenchConfig:
    path = os.environ.get(CONFIG_ENV)
    if not path:
        return BenchConfig()
    return BenchConfig(**json.loads(Path(path).read_text()))


@dataclass
class Timeline:
    t_s: list = field(default_factory=list)  # sim time of the frame that completed each fix
    positions: list = field(default_factory=list)
    modes: list = field(default_factory=list)


class CcpuBench:
    """Owns the scene playback, the UART models and the host loop for one ccpu_top run."""

    def __init__(self, dut, bench: BenchConfig):
        self.dut = dut
        self.bench = bench
        self.cfg = bench.scene_config()
        self.scene = Scene(self.cfg)
        self.setup = self.scene.setup()
        nominal_hz = float(np.mean(self.cfg.rev_hz))
        self.rev_sim_s = self.cfg.counts_per_rev * bench.clocks_per_count / bench.clk_hz
        self.time_scale = self.rev_sim_s * nominal_hz  # sim seconds per scene second
        self.baud = int(dut.BAUD.value)
        self.sink = UartSink(dut.txd, self.baud)
        self.source = UartSource(dut.rxd, self.baud)
        self.reader = CcpuFrameReader()
        self.commands = CommandEncoder()
        self.assembler = FixAssembler(self.setup)
        self.captures: list[tuple[float, Capture]] = []
        self.statuses: list[Status] = []
        self.fixes = Timeline()
        self._read = 0
        self.rx_chunks: list[list] = []  # [sim time s, bytes hex]: replayable by `track --sim`
        dut.start.value = 0
        dut.rxd.value = 1

    def scene_revs(self) -> float:
        if self.bench.max_revs:
            return self.bench.max_revs
        if self.bench.mode == "tracking":
            return 6.0 + 1.6 * self.bench.fixes
        return 2.0 + 3.4 * (self.bench.fixes + 1)

    async def start(self) -> None:
        revs = self.scene_revs()
        duration = revs / float(np.mean(self.cfg.rev_hz))
        clock_s = 1.0 / (self.bench.clk_hz * self.time_scale)
        self.scene.events(duration, clock_s).write("events.txt", self.time_scale)
        self.dut.rst.value = 1
        await ClockCycles(self.dut.clk, 4)
        self.dut.rst.value = 0
        self.dut.start.value = 1
        cocotb.start_soon(self.sink.run())
        for hex_frame in self.bench.commands:
            await self.source.write(bytes.fromhex(hex_frame))

    def now_s(self) -> float:
        return cocotb.utils.get_sim_time("ns") * 1e-9

    def _segments(self, start: int, end: int):
        """received[start:end] cut after each SLIP END, each piece with the simulated time its
        last byte's stop bit ended: frame times then do not depend on how often we poll."""
        data = self.sink.received
        cut = start
        for k in range(start, end):
            if data[k] == SLIP_END or k == end - 1:
                stop_ns = self.sink.bit_times_ns[k] + 10 * self.sink.bit_ns
                yield stop_ns * 1e-9, bytes(data[cut : k + 1])
                cut = k + 1

    def poll(self) -> list[tuple[float, object]]:
        """Decode what arrived since the last poll; returns (time, fix) for each new fix."""
        start, end = self._read, len(self.sink.received)
        self._read = end
        if end > start:
            self.rx_chunks.append([self.now_s(), bytes(self.sink.received[start:end]).hex()])
        fixes = []
        for t_s, piece in self._segments(start, end):
            for frame in self.reader.feed(piece):
                if isinstance(frame, Status):
                    self.statuses.append(frame)
                    continue
                self.captures.append((t_s, frame))
                fix = self.assembler.add(frame)
                if fix is not None:
                    fixes.append((t_s, fix))
        return fixes

    async def send(self, data: bytes) -> None:
        await self.source.write(data)

    async def track(self, fix) -> None:
        """Set every laser's window around its last pulses."""
        for cap in fix.captures:
            lo, hi = tracking_window(cap, self.setup, WINDOW_MARGIN_DEG)
            await self.send(self.commands.set_window(cap.laser, lo, hi))

    async def run(self) -> dict:
        """Collect the fixes asked for; returns the bench's result dictionary."""
        wall0 = time.perf_counter()
        await self.start()
        want = self.bench.fixes
        tracking = self.bench.mode == "tracking"
        end_s = self.scene_revs() * self.rev_sim_s
        in_mode = 0
        mode = "acquisition"
        while self.now_s() < end_s and in_mode < want:
            await Timer(POLL_REVS * self.rev_sim_s * 1e9, "ns", round_mode="round")
            for t_s, fix in self.poll():
                self.fixes.t_s.append(t_s)
                self.fixes.positions.append(fix.position_mm.tolist())
                self.fixes.modes.append(mode)
                if mode == self.bench.mode:
                    in_mode += 1
                if tracking:
                    await self.track(fix)
                    if mode == "acquisition":
                        await self.send(self.commands.set_mode("tracking"))
                        mode = "tracking"
        wall = time.perf_counter() - wall0
        return self.result(wall)

    def result(self, wall_s: float) -> dict:
        truth = np.asarray(self.cfg.position_mm, float)
        est = np.asarray(self.fixes.positions, float).reshape(-1, 3)
        modes = self.fixes.modes
        mine = [i for i, m in enumerate(modes) if m == self.bench.mode]
        errors = np.linalg.norm(est - truth, axis=1) if len(est) else np.zeros(0)
        sel = errors[mine] if mine else errors
        times = np.asarray(self.fixes.t_s)[mine]
        revs_per_fix = (
            float((times[-1] - times[0]) / (len(times) - 1) / self.rev_sim_s)
            if len(times) >= 2
            else None
        )
        stats = self.reader.stats.as_dict()
        ideal = triangulate(*self.scene.eq53_angles_rad(), self.cfg.baseline_mm)
        ccpu_err = np.linalg.norm(est - ideal, axis=1)[mine] if mine else np.zeros(0)
        return {
            "truth": truth.tolist(),
            "estimates": est[mine].tolist() if mine else est.tolist(),
            "mean_error_mm": float(sel.mean()) if len(sel) else None,
            "max_error_mm": float(sel.max()) if len(sel) else None,
            "revs_per_fix": revs_per_fix,
            "ideal_mm": np.asarray(ideal).tolist(),  # Eq. 5.3 with exact pulses: receiver bias
            "ccpu_mean_error_mm": float(ccpu_err.mean()) if len(ccpu_err) else None,
            "ccpu_max_error_mm": float(ccpu_err.max()) if len(ccpu_err) else None,
            "frames": stats["frames"],
            "crc_errors": stats["crc_errors"],
            "stats": stats,
            "mode": self.bench.mode,
            "fix_modes": modes,
            "captures": len(self.captures),
            "capture_flags": [list(c.flag_names) for _, c in self.captures],
            "status_faults": [list(s.fault_names) for s in self.statuses],
            "statuses": len(self.statuses),
            "wall_s": wall_s,
            "sim_s": self.now_s(),
            "revs_simulated": self.now_s() / self.rev_sim_s,
            "quantisation_deg": 360.0 / (self.cfg.counts_per_rev * self.bench.clocks_per_count),
            "bench": asdict(self.bench),
            "rx": self.rx_chunks,
            "rx_start_ns": self.sink.bit_times_ns,  # each received byte's start bit
        }


def with_scene(bench: BenchConfig, **scene) -> BenchConfig:
    return replace(bench, scene={**bench.scene, **scene})
