"""Live tracking: bytes from the CCPU -> frames -> angles -> fixes -> NDJSON, log, TCP feed.

One reader thread owns the port. Everything downstream of it is non-blocking: the TCP feed
queues lines per client and drops the oldest for a client that does not keep up, the live view
drains its own queue on the GUI thread, and the log is an append-only file. The log keeps the
raw bytes as read, so `replay` runs the very same decoder over them (CRC errors, resyncs and
all) and reproduces the session's fixes.
"""

from __future__ import annotations

import json
import os
import selectors
import socket
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from theodolite.errors import TheodoliteError
from theodolite.laser.geometry import GeometryError
from theodolite.laser.uncertainty import propagate

LOG_FORMAT = "theodolite.laser-log/1"
CLIENT_BACKLOG_LINES = 256  # per TCP client; older lines are dropped for a slow client
LOG_FSYNC_S = 1.0  # an interrupted session loses at most this much of its log
LOOPBACK = "127.0.0.1"


class TrackError(TheodoliteError):
    """A tracking session that cannot start or a log that cannot be replayed."""


def parse_serve(text: str) -> tuple[str, int]:
    """'PORT' or 'HOST:PORT' -> (host, port); a bare port binds to loopback only."""
    host, _, port = text.rpartition(":")
    host = host.strip("[]") or LOOPBACK
    try:
        number = int(port)
    except ValueError:
        number = -1
    if not 0 <= number <= 65535:
        raise TrackError(f"--serve takes PORT or HOST:PORT, got {text!r}")
    return host, number


class _Client:
    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.lines: deque[bytes] = deque(maxlen=CLIENT_BACKLOG_LINES)
        self.pending = b""  # the part of a line the socket has not taken yet
        self.dropped = 0


class FixServer:
    """Streams NDJSON lines to any number of TCP clients without ever blocking publish()."""

    def __init__(self, host: str = LOOPBACK, port: int = 0) -> None:
        self._listener = socket.create_server((host, port))
        self._listener.setblocking(False)
        self.address = self._listener.getsockname()[:2]
        self._sel = selectors.DefaultSelector()
        self._sel.register(self._listener, selectors.EVENT_READ)
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)
        self._sel.register(self._wake_r, selectors.EVENT_READ)
        self._clients: dict[socket.socket, _Client] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.dropped_lines = 0
        self.clients_served = 0
        self._thread = threading.Thread(target=self._loop, name="fix-server", daemon=True)
        self._thread.start()

    def publish(self, line: bytes) -> None:
        with self._lock:
            for client in self._clients.values():
                if len(client.lines) == client.lines.maxlen:
                    client.dropped += 1
                    self.dropped_lines += 1
                client.lines.append(line)
        try:
            self._wake_w.send(b"\0")
        except BlockingIOError:
            pass  # a wake-up is already pending

    @property
    def client_count(self) -> int:
        with self._lock:
            return len(self._clients)

    def _loop(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                for client in self._clients.values():
                    want = selectors.EVENT_READ
                    if client.pending or client.lines:
                        want |= selectors.EVENT_WRITE
                    self._sel.modify(client.sock, want)
            for key, events in self._sel.select(timeout=0.5):
                if key.fileobj is self._listener:
                    self._accept()
                elif key.fileobj is self._wake_r:
                    try:
                        while self._wake_r.recv(4096):
                            pass
                    except BlockingIOError:
                        pass
                else:
                    self._service(key.fileobj, events)

    def _accept(self) -> None:
        try:
            sock, _ = self._listener.accept()
        except BlockingIOError:
            return
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        with self._lock:
            self._clients[sock] = _Client(sock)
            self.clients_served += 1
        self._sel.register(sock, selectors.EVENT_READ)

    def _service(self, sock, events) -> None:
        with self._lock:
            client = self._clients.get(sock)
        if client is None:
            return
        try:
            if events & selectors.EVENT_READ and not sock.recv(4096):
                raise ConnectionResetError  # the client hung up
            if events & selectors.EVENT_WRITE:
                with self._lock:
                    if not client.pending and client.lines:
                        client.pending = b"".join(client.lines)
                        client.lines.clear()
                sent = sock.send(client.pending)
                client.pending = client.pending[sent:]
        except BlockingIOError:
            pass
        except OSError:
            self._drop(sock)

    def _drop(self, sock) -> None:
        with self._lock:
            self._clients.pop(sock, None)
        self._sel.unregister(sock)
        sock.close()

    def close(self) -> None:
        self._stop.set()
        self.publish(b"")
        self._thread.join(timeout=2.0)
        for sock in list(self._clients):
            self._drop(sock)
        self._sel.close()
        for s in (self._listener, self._wake_r, self._wake_w):
            s.close()


class SessionLog:
    """The session's raw bytes and fixes as NDJSON, written to FILE.partial, renamed on close.

    Line 1 is a header with the format and the setup text; then {"t", "rx": hex} for every
    chunk read from the port and {"t", "fix": {...}} for every fix. A crash leaves FILE.partial,
    which replay reads up to its last whole line.
    """

    def __init__(self, path: Path | str, setup_toml: str, source: str) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise TrackError(
                f"{self.path} exists: choose another log name (logs are never overwritten)"
            )
        self.partial = self.path.with_name(self.path.name + ".partial")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.partial, "w", buffering=1)
        self._synced = time.monotonic()
        header = {
            "format": LOG_FORMAT,
            "source": source,
            "started": time.time(),
            "setup": setup_toml,
        }
        self._write(header)

    def _write(self, record: dict) -> None:
        self._fh.write(json.dumps(record, separators=(",", ":")) + "\n")
        if time.monotonic() - self._synced > LOG_FSYNC_S:
            os.fsync(self._fh.fileno())
            self._synced = time.monotonic()

    def rx(self, t: float, data: bytes) -> None:
        self._write({"t": t, "rx": data.hex()})

    def fix(self, fix: dict) -> None:
        self._write({"t": fix["t"], "fix": fix})

    def close(self) -> None:
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
        os.replace(self.partial, self.path)


def read_log(path: Path | str):
    """-> (header, iterator of (t, bytes)) over a session log or an interrupted .partial."""
    path = Path(path)
    try:
        fh = open(path)
    except OSError as exc:
        raise TrackError(f"cannot read log {path}: {exc.strerror}") from None
    first = fh.readline()
    try:
        header = json.loads(first)
    except json.JSONDecodeError:
        header = None
    if not isinstance(header, dict) or header.get("format") != LOG_FORMAT:
        fh.close()
        raise TrackError(f"{path} is not a laser session log ({LOG_FORMAT})")

    def chunks():
        with fh:
            for number, line in enumerate(fh, 2):
                if not line.endswith("\n"):
                    return  # the torn last line of an interrupted session
                try:
                    record = json.loads(line)
                except json.JSONDecodeError:
                    raise TrackError(f"{path}:{number}: not a JSON record") from None
                if "rx" in record:
                    yield float(record["t"]), bytes.fromhex(record["rx"])

    return header, chunks()


LASER_NAMES = ("A", "C", "D")  # laser index in CCPU frames (protocol/ccpu.toml)


@dataclass(frozen=True)
class LaserAngle:
    """One laser's result from one capture window, as the angle stage hands it on."""

    laser: int  # 0, 1, 2 = A, C, D
    phi_rad: float | None  # geometric angle; None when the capture gave no usable angle
    problem: str | None = None  # why not: "no_hit", "stall", ... (None when phi_rad is set)


class FixAssembler:
    """Collects one angle per laser and turns each complete set into one NDJSON fix record.

    A set completes when every laser has reported since the last fix; a failed capture makes
    the fix's status name the laser and the problem, with position null, so a controller sees
    the gap instead of a stale position. Degenerate geometry becomes status "degenerate".
    """

    def __init__(self, setup) -> None:
        self.setup = setup
        self.sigma_rad = np.deg2rad(setup.angle_noise_deg)
        self.tool = np.asarray(setup.tool_offset_mm)
        self._latest: dict[int, LaserAngle] = {}
        self.seq = 0
        self.counts = {"ok": 0, "failed": 0}

    def add(self, t: float, angle: LaserAngle) -> dict | None:
        self._latest[angle.laser] = angle
        if len(self._latest) < len(LASER_NAMES):
            return None
        fix = self._fix(t)
        self._latest.clear()
        return fix

    def _fix(self, t: float) -> dict:
        record = {"t": t, "seq": self.seq, "position_mm": None, "std_mm": None}
        self.seq += 1
        bad = [a for a in self._latest.values() if a.phi_rad is None]
        if bad:
            record["status"] = ", ".join(
                f"{a.problem or 'no angle'} {LASER_NAMES[a.laser]}" for a in bad
            )
        else:
            phi = [self._latest[i].phi_rad for i in range(3)]
            try:
                u = propagate(*phi, self.setup.baseline_mm, self.sigma_rad)
            except GeometryError as exc:
                record["status"] = f"degenerate: {exc}"
            else:
                record["position_mm"] = [round(v, 4) for v in (u.position_mm + self.tool).tolist()]
                record["std_mm"] = [round(v, 4) for v in u.std_mm.tolist()]
                record["status"] = "ok"
        self.counts["ok" if record["status"] == "ok" else "failed"] += 1
        record["revs_per_fix"] = None
        return record


class Pipeline:
    """Bytes in, fixes out: angle stage -> assembler -> stdout, log, TCP feed, live view."""

    def __init__(
        self, stage, assembler: FixAssembler, *, out=None, log=None, server=None, view_queue=None
    ) -> None:
        self.stage = stage
        self.assembler = assembler
        self.out = out
        self.log = log
        self.server = server
        self.view_queue = view_queue
        self.fixes = 0

    def feed(self, t: float, data: bytes) -> None:
        if self.log:
            self.log.rx(t, data)
        for angle in self.stage.feed(data):
            fix = self.assembler.add(t, angle)
            if fix is not None:
                self._emit(fix)

    def _emit(self, fix: dict) -> None:
        line = json.dumps(fix, separators=(",", ":")) + "\n"
        self.fixes += 1
        if self.out is not None:
            self.out.write(line)
            self.out.flush()
        if self.log:
            self.log.fix(fix)
        if self.server:
            self.server.publish(line.encode())
        if self.view_queue is not None:
            self.view_queue.put_nowait(fix)
