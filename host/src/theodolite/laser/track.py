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
from pathlib import Path

import numpy as np

from theodolite.errors import TheodoliteError
from theodolite.laser.angles import AngleError, FixAssembler
from theodolite.laser.frames import Capture, CcpuFrameReader, Status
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


def read_log(path: Path | str, fixes: list | None = None):
    """-> (header, iterator of (t, bytes)) over a session log or an interrupted .partial.

    The logged fixes are appended to `fixes` (if given) as the iterator passes them."""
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
                elif "fix" in record and fixes is not None:
                    fixes.append(record["fix"])

    return header, chunks()


class FixRecords:
    """CCPU frames -> one NDJSON-ready record per fix, on top of angles.FixAssembler.

    The assembler (CCPU issue) makes a fix whenever each laser has a new hit; here each fix
    gets its first-order std (setup's angle noise), the tool offset, a status and the
    revolutions it took. Degenerate geometry (or an unusable angle) gives a record with status
    "degenerate: ..." ("no angle: ...") and position null; captures without a hit are counted
    and never become a fix.
    revs_per_fix is the host time between fixes over the motor period the CCPU measured
    (rev_count encoder steps of span clocks at clk_hz from STATUS); null until both are known.
    """

    def __init__(self, setup) -> None:
        self.setup = setup
        self.assembler = FixAssembler(setup)
        self.sigma_rad = np.deg2rad(setup.angle_noise_deg)
        self.tool = np.asarray(setup.tool_offset_mm)
        self.clk_hz: int | None = None
        self.seq = 0
        self.ok = 0
        self.failed = 0  # degenerate geometry or no usable angle
        self._last_t: float | None = None
        self._period_s: float | None = None

    @property
    def misses(self) -> int:
        return self.assembler.misses

    def add(self, t: float, frame) -> dict | None:
        if isinstance(frame, Status):
            self.clk_hz = frame.clk_hz or None
            return None
        self._measure_period(frame)
        try:
            fix = self.assembler.add(frame)
        except GeometryError as exc:
            return self._record(t, None, f"degenerate: {exc}")
        except AngleError as exc:
            return self._record(t, None, f"no angle: {exc}")
        if fix is None:
            return None
        u = propagate(*fix.angles_rad, self.setup.baseline_mm, self.sigma_rad)
        notes = [f"reflection {c.laser_name}" for c in fix.captures if c.has("REFLECTION")]
        return self._record(t, u, ", ".join(["ok", *notes]))

    def _measure_period(self, capture) -> None:
        spans = [s for s, n in zip(capture.rise_span, capture.pulses, strict=True) if n and s]
        if self.clk_hz and capture.rev_count and spans:
            self._period_s = capture.rev_count * float(np.mean(spans)) / self.clk_hz

    def _record(self, t: float, u, status: str) -> dict:
        revs = None
        if self._last_t is not None and self._period_s:
            revs = round((t - self._last_t) / self._period_s, 3)
        self._last_t = t
        record = {"t": round(t, 6), "seq": self.seq, "position_mm": None, "std_mm": None}
        self.seq += 1
        if u is not None:
            record["position_mm"] = [round(v, 4) for v in (u.position_mm + self.tool).tolist()]
            record["std_mm"] = [round(v, 4) for v in u.std_mm.tolist()]
            self.ok += 1
        else:
            self.failed += 1
        record["status"] = status
        record["revs_per_fix"] = revs
        return record


class Pipeline:
    """Bytes in, fixes out: frame reader -> fix records -> stdout, log, TCP feed, live view."""

    def __init__(
        self, setup, *, out=None, log=None, server=None, view_queue=None, on_capture=None
    ) -> None:
        self.reader = CcpuFrameReader()
        self.on_capture = on_capture  # e.g. the tracking-window updater
        self.records = FixRecords(setup)
        self.out = out
        self.log = log
        self.server = server
        self.view_queue = view_queue
        self.fixes = 0
        self.error: str | None = None  # set by read_port when the port fails

    def feed(self, t: float, data: bytes) -> None:
        if self.log:
            self.log.rx(t, data)
        for frame in self.reader.feed(data):
            if self.on_capture is not None and isinstance(frame, Capture):
                self.on_capture(frame)
            fix = self.records.add(t, frame)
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

    def summary(self) -> str:
        st = self.reader.stats
        r = self.records
        return (
            f"{r.ok} fixes, {r.failed} failed, {r.misses} captures without a hit; "
            f"{st.frames} frames, {st.crc_errors} CRC errors, {st.resyncs} resyncs, "
            f"{st.unknown} unknown, {st.seq_gaps} lost (sequence gaps)"
        )


READ_TIMEOUT_S = 0.05  # pyserial read granularity: how fast the reader notices a stop request


def open_port(url: str, baud: int):
    import serial

    try:
        return serial.serial_for_url(url, baudrate=baud, timeout=READ_TIMEOUT_S)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise TrackError(f"cannot open {url}: {exc}: check the port name") from None


def read_port(port, pipeline: Pipeline, stop: threading.Event, max_fixes: int | None) -> None:
    """The reader loop: every chunk goes into the pipeline the moment it arrives.

    A failing port ends the loop with pipeline.error set, so the caller can report it."""
    import serial

    try:
        while not stop.is_set():
            data = port.read(max(1, port.in_waiting))
            if data:
                pipeline.feed(time.time(), data)
                if max_fixes is not None and pipeline.fixes >= max_fixes:
                    break
    except (serial.SerialException, OSError) as exc:
        pipeline.error = str(exc)
    finally:
        stop.set()
