"""The live virtual laser rig: the CCPU Verilog under Verilator, driven by the laser scene for
as long as it runs, with the CCPU's UART on a pty that stands in for the FPGA board's USB serial.

`python -m theodolite_hdl.rig_run` runs it (sim-hdl/theodolite_hdl/rig_bench.py). This class
starts it, reads its `port:`, `control:` and `setup:` lines and drives its control socket,
as theodolite.dev.board does for the virtual Mona board:

    with VirtualRig(RigRequest(position_mm=(1000, 0, 0), lines=1024)) as rig:
        # theodolite laser track --port rig.port --setup rig.setup_path --mode tracking
        rig.move((1100, 50, 0))
        rig.times()["ratio"]  # simulated seconds per wall second

The receiver stays put, follows a path file (`load_path`) or goes where `move` puts it (at the
next chunk of scene events, a quarter of a revolution on). The rig's process and its
simulator die with the process that started them (PR_SET_PDEATHSIG).
"""

from __future__ import annotations

import csv
import ctypes
import json
import math
import os
import select
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from theodolite.dev import control_socket
from theodolite.dev.ccpu_sim import DEFAULT_CLOCKS_PER_COUNT, SimRequest
from theodolite.dev.ccpu_sim import check_request as check_sim_request
from theodolite.errors import TheodoliteError
from theodolite.laser.scene import Scene, SceneError

START_TIMEOUT_S = 900.0  # the first start builds the Verilog under Verilator (a minute or more)
CONTROL_TIMEOUT_S = 10.0  # one control command and its reply (served every 2000 CCPU clocks)
STOP_TIMEOUT_S = 10.0
PATH_COLUMNS = ("t_s", "x_mm", "y_mm", "z_mm")
PATH_ANGLES = ("yaw_deg", "pitch_deg", "roll_deg")
PR_SET_PDEATHSIG = 1


class RigError(TheodoliteError):
    """The rig could not start, died, or refused a control command."""


@dataclass
class RigRequest:
    position_mm: tuple = (1000.0, 0.0, 0.0)
    orientation_deg: tuple = (0.0, 0.0, 0.0)
    baseline_mm: float = 400.0
    noise: str = "none"  # none | typical
    lines: int = 5126  # encoder lines: 4 x lines counts per revolution (fewer: faster)
    clocks_per_count: int = DEFAULT_CLOCKS_PER_COUNT
    seed: int = 1
    path: list = field(default_factory=list)  # [[t_s, x, y, z, yaw, pitch, roll], ...]
    loop: bool = False

    def sim_request(self) -> SimRequest:
        return SimRequest(
            position_mm=tuple(self.position_mm),
            baseline_mm=self.baseline_mm,
            noise=self.noise,
            seed=self.seed,
            clocks_per_count=self.clocks_per_count,
            lines=self.lines,
            simulator="verilator",
            scene={"orientation_deg": list(self.orientation_deg)},
        )

    def rig_config(self) -> dict:
        """rig_bench.RigConfig as JSON-ready values."""
        return {
            "scene": self.sim_request().scene_dict(),
            "clocks_per_count": self.clocks_per_count,
            "path": self.path,
            "loop": self.loop,
        }


def check_request(req: RigRequest) -> None:
    """Refuse a rig that cannot run, with a message saying why (and check the tools)."""
    if req.lines < 64:
        raise RigError(f"--lines must be at least 64 (256 counts per revolution), got {req.lines}")
    check_sim_request(req.sim_request())
    for row in req.path:
        position, orientation = row[1:4], row[4:7]
        config = req.sim_request().scene_config()
        try:
            Scene(_with_pose(config, position, orientation)).check_coverage()
        except SceneError as exc:
            raise RigError(f"path at t = {row[0]:g} s: {exc}") from None


def _with_pose(config, position, orientation):
    return replace(config, position_mm=tuple(position), orientation_deg=tuple(orientation))


def load_path(path: Path | str) -> list[list[float]]:
    """A path file: CSV with columns t_s,x_mm,y_mm,z_mm (and optionally yaw_deg,pitch_deg,
    roll_deg), time in the scene's seconds (motors near 10 rev/s), strictly increasing. The
    receiver moves linearly between rows and holds the last (or repeats, with loop)."""
    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise RigError(f"cannot read the path file {path}: {exc.strerror}") from None
    if not rows:
        raise RigError(f"{path} is empty: it needs a header {','.join(PATH_COLUMNS)}")
    header = [h.strip() for h in rows[0]]
    if tuple(header) not in (PATH_COLUMNS, PATH_COLUMNS + PATH_ANGLES):
        raise RigError(
            f"{path}: line 1: the header must be {','.join(PATH_COLUMNS)} (and optionally "
            f"{','.join(PATH_ANGLES)}), got {','.join(header)}"
        )
    out: list[list[float]] = []
    for line, row in enumerate(rows[1:], start=2):
        try:
            values = [float(v) for v in row]
        except ValueError:
            values = []
        if len(values) != len(header) or not all(math.isfinite(v) for v in values):
            raise RigError(f"{path}: line {line}: needs {len(header)} finite numbers, got {row}")
        if out and values[0] <= out[-1][0]:
            raise RigError(f"{path}: line {line}: t_s must increase, got {values[0]:g}")
        out.append(values + [0.0] * (7 - len(values)))
    if not out:
        raise RigError(f"{path}: no rows after the header")
    return out


def _die_with_parent() -> None:
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


class VirtualRig:
    """Context manager: `with VirtualRig(RigRequest(...)) as rig: ... rig.port ...`."""

    def __init__(self, request: RigRequest | None = None):
        self.request = request or RigRequest()
        self.port: str | None = None
        self.control_path: str | None = None
        self.setup_path: str | None = None
        self._proc: subprocess.Popen | None = None
        self._sock: socket.socket | None = None
        self._reader = None
        self._log = tempfile.TemporaryFile(mode="w+")

    # ------------------------------------------------------------------ process
    def start(self) -> VirtualRig:
        check_request(self.request)
        env = {**os.environ, "CCPU_RIG_PARENT": str(os.getpid())}
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "theodolite_hdl.rig_run", json.dumps(self.request.rig_config())],
            stdout=subprocess.PIPE,
            stderr=self._log,
            env=env,
            preexec_fn=_die_with_parent,
        )
        try:
            lines = self._read_lines(3)
        except BaseException:  # Ctrl-C while it builds: take the rig down with us
            self.stop()
            raise
        info = dict(line.split(": ", 1) for line in lines if ": " in line)
        if set(info) != {"port", "control", "setup"}:
            self.stop()
            said = " ".join(lines).strip() or (self.log().strip().splitlines() or ["no output"])[-1]
            raise RigError(f"the virtual rig did not start: {said}")
        self.port, self.control_path, self.setup_path = info["port"], info["control"], info["setup"]
        self._connect()
        return self

    def _read_lines(self, count: int) -> list[str]:
        """The first `count` lines rig_run prints (fewer if it fails or the time runs out);
        read from the pipe's descriptor, so no buffer hides a line from select."""
        assert self._proc and self._proc.stdout
        fd = self._proc.stdout.fileno()
        deadline = time.monotonic() + START_TIMEOUT_S
        data = b""
        while data.count(b"\n") < count and not data.startswith(b"error"):
            ready, _, _ = select.select([fd], [], [], max(0.0, deadline - time.monotonic()))
            chunk = os.read(fd, 4096) if ready else b""
            if not chunk:
                break
            data += chunk
        return [line.strip() for line in data.decode(errors="replace").splitlines()]

    def _connect(self) -> None:
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.settimeout(CONTROL_TIMEOUT_S)
        try:
            sock.connect(str(self.control_path))
        except OSError as exc:
            sock.close()
            self.stop()
            raise RigError(f"cannot reach the rig's control socket: {exc}") from None
        self._sock = sock
        self._reader = sock.makefile("r")

    def log(self) -> str:
        """What the rig's build and simulator printed so far."""
        self._log.seek(0)
        return self._log.read()

    def alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def stop(self) -> None:
        if self._sock and self.alive():
            try:
                self.command("quit")
            except RigError:
                pass
        if self._sock:
            self._sock.close()
            self._sock = None
        if self._proc and self._proc.poll() is None:
            try:
                self._proc.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self._proc.terminate()
                try:
                    self._proc.wait(timeout=STOP_TIMEOUT_S)
                except subprocess.TimeoutExpired:
                    self._proc.kill()
                    self._proc.wait()
        if self._proc and self._proc.stdout:
            self._proc.stdout.close()

    def __enter__(self) -> VirtualRig:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
        self._log.close()

    # ------------------------------------------------------------------ control
    def command(self, line: str) -> str:
        """Send one control command; returns what follows "ok"."""
        if not self._sock or not self.alive():
            raise RigError(f"the virtual rig is not running: {self.log().strip()[-300:]}")
        return control_socket.command(self._sock, self._reader, line, RigError, "the rig")

    def move(self, position_mm, orientation_deg=None) -> None:
        """Put the receiver here (mm; orientation yaw, pitch, roll in deg); stops a path."""
        values = list(position_mm) + ([] if orientation_deg is None else list(orientation_deg))
        self.command("move " + " ".join(f"{float(v):.6g}" for v in values))

    def where(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        values = [float(v) for v in self.command("where").split()]
        return tuple(values[:3]), tuple(values[3:])

    def times(self) -> dict[str, float]:
        """sim_s, revs (simulated revolutions), wall_s, ratio (sim s per wall s), cpu_s and
        cpu_ratio (the simulator's CPU time: the ratio with the machine's load taken out),
        rev_sim_s."""
        return {k: float(v) for k, v in (kv.split("=") for kv in self.command("time").split())}

    def stats(self) -> dict[str, str | int]:
        """The CCPU's last mode, bytes each way, host commands by name, dropped frames."""
        pairs = (kv.split("=") for kv in self.command("stats").split())
        return {k: (v if k == "mode" else int(v)) for k, v in pairs}
