"""cocotb module of the live virtual rig: ccpu_top (tb_ccpu_rig.v) running for as long as the
rig runs, the laser scene fed to it a chunk at a time, its UART bridged to a pty.

The pty stands in for the FPGA board's USB serial: every byte the CCPU sends is written to the
pty's master a whole frame at a time (a frame that no longer fits the pty's buffer, because
nobody reads the port, is dropped whole and counted, as the board drops data nobody reads),
and every byte the host writes to the port goes to the CCPU's uart_rx at the simulated baud.
A control socket (one line per command, `ok ...` or `error ...` back) moves the receiver and
reports simulated time and counts; theodolite.dev.rig is its client.

The configuration is a JSON RigConfig named by $CCPU_RIG_CONFIG. Once the port and the
socket exist, ready.json in the run directory names them.
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import json
import os
import signal
import socket
import termios
import time
import tty
from collections import Counter, deque
from dataclasses import dataclass, field
from pathlib import Path

import cocotb
import numpy as np
from cocotb.triggers import ClockCycles, Event, Timer

from theodolite.laser.frames import CcpuFrameReader, Status
from theodolite.protocol import messages
from theodolite.protocol.ccpu_spec import PROTOCOL
from theodolite.protocol.framing_spec import SLIP_END
from theodolite.protocol.slip import FrameDecoder, FrameError
from theodolite_hdl.ccpu_bench import BenchConfig
from theodolite_hdl.rig_scene import ChunkedScene, chunk_name
from theodolite_hdl.uart_source import UartSource

CONFIG_ENV = "CCPU_RIG_CONFIG"
PARENT_ENV = "CCPU_RIG_PARENT"  # pid of the process that must outlive the simulator
READY_FILE = "ready.json"
POLL_CLOCKS = 2000  # how often the pty and the control socket are read, in CCPU clocks
PTY_LIMIT = 2048  # bytes waiting in the pty beyond which a frame is dropped (nobody reads)
PR_SET_PDEATHSIG = 1


@dataclass
class RigConfig:
    scene: dict = field(default_factory=dict)  # SceneConfig fields; "typical": true for noise
    clocks_per_count: int = 18
    clk_hz: int = 48_000_000
    baud: int = 4_000_000
    path: list = field(default_factory=list)  # [[t_s, x, y, z, yaw, pitch, roll], ...]
    loop: bool = False  # repeat the path
    control: str = "control.sock"

    def bench(self) -> BenchConfig:
        """The bench configuration with the same scene and time scale (HDL parameters)."""
        return BenchConfig(
            scene=self.scene,
            clocks_per_count=self.clocks_per_count,
            clk_hz=self.clk_hz,
            baud=self.baud,
        )


def load_config() -> RigConfig:
    return RigConfig(**json.loads(Path(os.environ[CONFIG_ENV]).read_text()))


def die_with_parent() -> None:
    """SIGTERM when the rig's runner dies, even by SIGKILL: no orphaned simulator."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    parent = os.environ.get(PARENT_ENV)
    if parent and os.getppid() != int(parent):  # it died before prctl took effect
        os.kill(os.getpid(), signal.SIGTERM)


class PathFollower:
    """The receiver's pose at scene time t: linear between the path's points (held at the
    ends, or repeated with loop), or where the last `move` put it."""

    def __init__(self, config: RigConfig, scene_config):
        self.table = np.asarray(config.path, float).reshape(-1, 7)
        self.loop = config.loop
        self.fixed = (tuple(scene_config.position_mm), tuple(scene_config.orientation_deg))
        self.following = len(self.table) > 0

    def move(self, position_mm, orientation_deg) -> None:
        self.fixed = (tuple(position_mm), tuple(orientation_deg))
        self.following = False

    def pose(self, t_s: float):
        if not self.following:
            return self.fixed
        times = self.table[:, 0]
        if self.loop and times[-1] > times[0]:
            t_s = times[0] + (t_s - times[0]) % (times[-1] - times[0])
        values = [float(np.interp(t_s, times, self.table[:, k])) for k in range(1, 7)]
        return tuple(values[:3]), tuple(values[3:])


class Rig:
    def __init__(self, dut, config: RigConfig):
        self.dut = dut
        self.config = config
        bench = config.bench()
        self.scene_config = bench.scene_config()
        self.rev_sim_s = self.scene_config.counts_per_rev * config.clocks_per_count / config.clk_hz
        nominal_hz = float(np.mean(self.scene_config.rev_hz))
        self.time_scale = self.rev_sim_s * nominal_hz  # sim seconds per scene second
        clock_s = 1.0 / (config.clk_hz * self.time_scale)
        self.scene = ChunkedScene(self.scene_config, clock_s, self.time_scale)
        self.follower = PathFollower(config, self.scene_config)
        self.source = UartSource(dut.rxd, int(dut.BAUD.value))
        self.poll_ps = POLL_CLOCKS * 1e12 / config.clk_hz
        self.counts: Counter = Counter()  # tx/rx bytes, dropped frames, commands by name
        self.tx_frames = CcpuFrameReader()  # the rig's own view of what the CCPU said
        self.commands = FrameDecoder(PROTOCOL.max_payload)
        self.mode = "reset"
        self.to_ccpu: deque[bytes] = deque()
        self.to_ccpu_ready = Event()
        self.stopping = False
        self.wall0 = time.monotonic()
        self.cpu0 = time.process_time()
        self._tx = bytearray()
        self._clients: dict[socket.socket, bytearray] = {}
        dut.start.value = 0
        dut.rxd.value = 1

    # ------------------------------------------------------------------ lifecycle
    async def run(self) -> None:
        self.open_port()
        self.open_control()
        for _ in range(2):
            self.write_chunk()
        self.dut.rst.value = 1
        await ClockCycles(self.dut.clk, 4)
        self.dut.rst.value = 0
        self.dut.start.value = 1
        self.wall0 = time.monotonic()
        self.cpu0 = time.process_time()
        cocotb.start_soon(self.forward_tx())
        cocotb.start_soon(self.send_rx())
        cocotb.start_soon(self.feed_chunks())
        self.announce()
        while not self.stopping:
            await Timer(self.poll_ps, "ps", round_mode="round")
            self.read_port()
            self.serve_control()
        for sock in list(self._clients):
            sock.close()
        self.listener.close()

    def open_port(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)  # no echo, no line editing: bytes as they are, both ways
        os.set_blocking(self.master, False)
        self.port = os.ttyname(self.slave)

    def open_control(self) -> None:
        self.control_path = Path(self.config.control).resolve()
        self.listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.listener.bind(str(self.control_path))
        self.listener.listen(4)
        self.listener.setblocking(False)

    def announce(self) -> None:
        info = {"port": self.port, "control": str(self.control_path), "pid": os.getpid()}
        Path(READY_FILE + ".partial").write_text(json.dumps(info))
        Path(READY_FILE + ".partial").replace(READY_FILE)

    # ------------------------------------------------------------------ scene
    def write_chunk(self) -> None:
        index = self.scene.index
        position, orientation = self.follower.pose(self.scene.start_s(index))
        self.scene.write_next(Path.cwd(), position, orientation)

    async def feed_chunks(self) -> None:
        """When the wrapper opens chunk n, write n + 1 and delete n - 1."""
        while True:
            await self.dut.chunk.value_change
            playing = int(self.dut.chunk.value)
            self.write_chunk()
            Path(chunk_name(playing - 1)).unlink(missing_ok=True)
            self.counts["chunks"] = playing

    # ------------------------------------------------------------------ UART <-> pty
    async def forward_tx(self) -> None:
        """Each byte the CCPU sends; whole frames to the pty."""
        while True:
            await self.dut.tx_count.value_change
            byte = int(self.dut.tx_byte.value)
            self.counts["tx_bytes"] += 1
            self._tx.append(byte)
            if byte == SLIP_END and len(self._tx) > 1:
                self.flush_frame(bytes(self._tx))
                self._tx.clear()

    def flush_frame(self, frame: bytes) -> None:
        for decoded in self.tx_frames.feed(frame):
            if isinstance(decoded, Status):
                self.mode = decoded.mode_name
        pending = int.from_bytes(
            fcntl.ioctl(self.slave, termios.FIONREAD, b"\0\0\0\0"), "little", signed=False
        )
        if pending + len(frame) > PTY_LIMIT:
            self.counts["tx_frames_dropped"] += 1
            return
        try:
            written = os.write(self.master, frame)
        except BlockingIOError:
            written = 0
        if written < len(frame):
            self.counts["tx_frames_cut"] += 1

    def read_port(self) -> None:
        try:
            data = os.read(self.master, 4096)
        except BlockingIOError:
            return
        except OSError as exc:
            if exc.errno == errno.EIO:  # no process has the port open
                return
            raise
        if not data:
            return
        self.counts["rx_bytes"] += len(data)
        for payload in self.commands.feed(data):
            if isinstance(payload, FrameError):
                self.counts["rx_bad_frames"] += 1
                continue
            try:
                name = messages.decode(PROTOCOL, payload, "to_device").name
            except messages.MessageError:
                name = "unknown"
            self.counts[f"cmd_{name}"] += 1
        self.to_ccpu.append(data)
        self.to_ccpu_ready.set()

    async def send_rx(self) -> None:
        """The host's bytes onto the CCPU's rxd, in order, at the simulated baud."""
        while True:
            if not self.to_ccpu:
                self.to_ccpu_ready.clear()
                await self.to_ccpu_ready.wait()
                continue
            await self.source.write(self.to_ccpu.popleft())

    # ------------------------------------------------------------------ control socket
    def serve_control(self) -> None:
        try:
            while True:
                sock, _ = self.listener.accept()
                sock.setblocking(False)
                self._clients[sock] = bytearray()
        except BlockingIOError:
            pass
        for sock, buf in list(self._clients.items()):
            try:
                data = sock.recv(4096)
            except BlockingIOError:
                continue
            except OSError:
                data = b""
            if not data:
                del self._clients[sock]
                sock.close()
                continue
            buf.extend(data)
            while b"\n" in buf:
                line, _, rest = bytes(buf).partition(b"\n")
                buf[:] = rest
                reply = self.command(line.decode(errors="replace").split())
                try:
                    sock.sendall(reply.encode() + b"\n")
                except OSError:
                    break

    def command(self, words: list[str]) -> str:
        if not words:
            return "error empty command"
        name, args = words[0], words[1:]
        try:
            if name == "move":
                return self.cmd_move(args)
            if name == "where":
                (x, y, z), (a, b, c) = self.follower.pose(self.scene_time_s())
                return f"ok {x:g} {y:g} {z:g} {a:g} {b:g} {c:g}"
            if name == "time":
                return "ok " + " ".join(f"{k}={v:.9g}" for k, v in self.times().items())
            if name == "stats":
                stats = {**self.counts, **self.tx_frames.stats.as_dict()}
                stats["tx_framing_errors"] = int(self.dut.tx_framing.value)
                return f"ok mode={self.mode} " + " ".join(f"{k}={v}" for k, v in stats.items())
            if name == "quit":
                self.stopping = True
                return "ok"
        except ValueError as exc:
            return f"error {name}: {exc}"
        return f"error unknown command {name!r} (move, where, time, stats, quit)"

    def cmd_move(self, args: list[str]) -> str:
        if len(args) not in (3, 6):
            raise ValueError("takes X Y Z [YAW PITCH ROLL] (mm, deg)")
        values = [float(v) for v in args]
        if not all(np.isfinite(values)):
            raise ValueError("values must be finite")
        position = tuple(values[:3])
        orientation = tuple(values[3:]) if len(values) == 6 else self.follower.fixed[1]
        try:
            self.scene.receiver(position, orientation).check_coverage()
        except Exception as exc:  # SceneError: say why, keep the receiver where it was
            raise ValueError(str(exc)) from None
        self.follower.move(position, orientation)
        return "ok"

    def sim_s(self) -> float:
        return cocotb.utils.get_sim_time("ns") * 1e-9

    def scene_time_s(self) -> float:
        return self.sim_s() / self.time_scale

    def times(self) -> dict[str, float]:
        wall = time.monotonic() - self.wall0
        cpu = time.process_time() - self.cpu0  # the simulator's own CPU time: load aside
        sim = self.sim_s()
        return {
            "sim_s": sim,
            "revs": sim / self.rev_sim_s,
            "wall_s": wall,
            "ratio": sim / wall if wall > 0 else 0.0,
            "cpu_s": cpu,
            "cpu_ratio": sim / cpu if cpu > 0 else 0.0,
            "rev_sim_s": self.rev_sim_s,
        }


@cocotb.test()
async def live_rig(dut):
    die_with_parent()
    await Rig(dut, load_config()).run()
