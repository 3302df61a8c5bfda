"""Bytes in, fixes out: CCPU frames -> angles -> fixes -> NDJSON lines and their consumers.

Pipeline.feed(t, chunk) is the one path every source takes: a live port (laser.reader), a
recorded simulator run and a session log's replay (laser.session_log). Everything downstream
of it is non-blocking: the TCP feed queues lines per client, the live view drains its own
queue on the GUI thread, and the log is an append-only file.
"""

from __future__ import annotations

import json
import queue
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from theodolite.laser.angles import AngleError, FixAssembler
from theodolite.laser.frames import Capture, CcpuFrameReader, Frame, Status
from theodolite.laser.geometry import GeometryError
from theodolite.laser.setup import Setup
from theodolite.laser.uncertainty import Uncertainty, propagate

if TYPE_CHECKING:
    from theodolite.laser.feed_server import FixServer
    from theodolite.laser.session_log import SessionLog

FixRecord = dict[str, Any]  # one NDJSON object: t, seq, position_mm, std_mm, status, revs_per_fix
FixQueue = queue.Queue[FixRecord]  # fixes for a live view on another thread


class TextSink(Protocol):
    """Where NDJSON lines go: sys.stdout, a StringIO, a benchmark's stamp."""

    def write(self, text: str, /) -> object: ...

    def flush(self) -> object: ...


class FixRecords:
    """CCPU frames -> one NDJSON-ready record per fix, on top of angles.FixAssembler.

    The assembler makes a fix whenever each laser has a new hit; here each fix gets its
    first-order std (setup's angle noise), the tool offset, a status and the revolutions it
    took. Degenerate geometry (or an unusable angle) gives a record with status
    "degenerate: ..." ("no angle: ...") and position null; captures without a hit are counted
    and never become a fix.
    revs_per_fix is the host time between fixes over the motor period the CCPU measured
    (rev_count encoder steps of span clocks at clk_hz from STATUS); null until both are known.
    """

    def __init__(self, setup: Setup) -> None:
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

    def add(self, t: float, frame: Frame) -> FixRecord | None:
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
        phi_a, phi_c, phi_d = fix.angles_rad
        u = propagate(phi_a, phi_c, phi_d, self.setup.baseline_mm, self.sigma_rad)
        notes = [f"reflection {c.laser_name}" for c in fix.captures if c.has("REFLECTION")]
        return self._record(t, u, ", ".join(["ok", *notes]))

    def _measure_period(self, capture: Capture) -> None:
        spans = [s for s, n in zip(capture.rise_span, capture.pulses, strict=True) if n and s]
        if self.clk_hz and capture.rev_count and spans:
            self._period_s = capture.rev_count * float(np.mean(spans)) / self.clk_hz

    def _record(self, t: float, u: Uncertainty | None, status: str) -> FixRecord:
        revs = None
        if self._last_t is not None and self._period_s:
            revs = round((t - self._last_t) / self._period_s, 3)
        self._last_t = t
        record: FixRecord = {
            "t": round(t, 6),
            "seq": self.seq,
            "position_mm": None,
            "std_mm": None,
        }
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
    """Bytes in, fixes out: frame reader -> fix records -> stdout, log, TCP feed, live view.

    on_capture sees every decoded capture before it pairs into a fix (the tracking-window
    follower of laser.session); feed() runs on the reader's thread, so consumers must not
    block it.
    """

    def __init__(
        self,
        setup: Setup,
        *,
        out: TextSink | None = None,
        log: SessionLog | None = None,
        server: FixServer | None = None,
        view_queue: FixQueue | None = None,
        on_capture: Callable[[Capture], None] | None = None,
    ) -> None:
        self.reader = CcpuFrameReader()
        self.on_capture = on_capture
        self.records = FixRecords(setup)
        self.out = out
        self.log = log
        self.server = server
        self.view_queue = view_queue
        self.fixes = 0

    @property
    def setup(self) -> Setup:
        return self.records.setup

    def feed(self, t: float, data: bytes) -> None:
        if self.log:
            self.log.rx(t, data)
        for frame in self.reader.feed(data):
            if self.on_capture is not None and isinstance(frame, Capture):
                self.on_capture(frame)
            fix = self.records.add(t, frame)
            if fix is not None:
                self._emit(fix)

    def feed_all(self, chunks: Iterable[tuple[float, bytes]]) -> None:
        """A recorded stream, (time, bytes) chunk by chunk, as a live port would hand it over."""
        for t, data in chunks:
            self.feed(t, data)

    def _emit(self, fix: FixRecord) -> None:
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
