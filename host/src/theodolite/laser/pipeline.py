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
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from theodolite.errors import TheodoliteError
from theodolite.laser.angles import AngleError, FixAssembler
from theodolite.laser.frames import LASER_NAMES, Capture, CcpuFrameReader, Frame, Status
from theodolite.laser.geometry import GeometryError
from theodolite.laser.hits import Hit, capture_hits
from theodolite.laser.motion import MotionEstimator, MotionSettings
from theodolite.laser.pose import Dropped, PoseFix, PoseRefused, PoseSettings, PoseSolver
from theodolite.laser.rotation import to_euler_deg
from theodolite.laser.setup import Setup
from theodolite.laser.uncertainty import propagate

if TYPE_CHECKING:
    from theodolite.laser.feed_server import FixServer
    from theodolite.laser.session_log import SessionLog

FixRecord = dict[str, Any]  # one NDJSON object (docs/laser-tools.md, section 7)
FixQueue = queue.Queue[FixRecord]  # fixes for a live view on another thread
ESTIMATORS = ("pose", "eq53", "motion")


class TextSink(Protocol):
    """Where NDJSON lines go: sys.stdout, a StringIO, a benchmark's stamp."""

    def write(self, text: str, /) -> object: ...

    def flush(self) -> object: ...


@dataclass(frozen=True)
class EstimatorSettings:
    """Which estimator turns captures into fixes, and its settings.

    pose: every hit in one solve (laser.pose), eq53: the thesis's Eq. 5.3 angles triangulated,
    motion: the pose solver over a sliding window with a velocity (laser.motion)."""

    name: str = "pose"
    pose: PoseSettings = field(default_factory=PoseSettings)
    motion: MotionSettings = field(default_factory=MotionSettings)

    def __post_init__(self) -> None:
        if self.name not in ESTIMATORS:
            raise TheodoliteError(
                f"estimator must be one of {', '.join(ESTIMATORS)}, not {self.name!r}"
            )


def _r(values, digits: int = 4) -> list:
    return np.round(np.asarray(values, float), digits).tolist()


class FixRecords:
    """CCPU frames -> one NDJSON-ready record per fix.

    eq53: angles.FixAssembler makes a fix whenever each laser has a new hit, with its
    first-order std; degenerate geometry (or an unusable angle) gives status "degenerate: ..."
    ("no angle: ...") and position null.
    pose and motion: a fix whenever each laser has reported since the last one (a hit or a
    capture without one); a laser that missed lends its previous capture's hits once (said in
    the status). Hits the solver drops are listed with the reason; a refused fix has status
    "refused: <why>" and position null. Captures without a hit are counted.
    revs_per_fix is the host time between fixes over the motor period the CCPU measured
    (rev_count encoder steps of span clocks at clk_hz from STATUS); null until both are known.
    """

    def __init__(self, setup: Setup, estimator: EstimatorSettings | None = None) -> None:
        self.setup = setup
        self.estimator = estimator or EstimatorSettings()
        self.assembler = FixAssembler(setup)
        self.sigma_rad = np.deg2rad(setup.angle_noise_deg)
        self.tool = np.asarray(setup.tool_offset_mm)
        self.clk_hz: int | None = None
        self.seq = 0
        self.ok = 0
        self.failed = 0  # degenerate geometry, no usable angle or a refused fix
        self.dropped_hits = 0
        self._last_t: float | None = None
        self._period_s: float | None = None
        self._misses = 0
        name = self.estimator.name
        self.solver: PoseSolver | None = None
        if name == "motion":
            self.solver = MotionEstimator(setup, self.estimator.pose, self.estimator.motion)
        elif name == "pose":
            self.solver = PoseSolver(setup, self.estimator.pose)
        self._latest: dict[int, list[Hit]] = {}  # each laser's last hits
        self._reported: dict[int, bool] = {}  # laser -> hit (True) or miss since the last fix
        self._lent: set[int] = set()  # lasers whose hits a fix already borrowed once

    @property
    def misses(self) -> int:
        return self.assembler.misses + self._misses

    def add(self, t: float, frame: Frame) -> FixRecord | None:
        if isinstance(frame, Status):
            self.clk_hz = frame.clk_hz or None
            return None
        self._measure_period(frame)
        if self.solver is not None:
            return self._add_hits(t, frame)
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
        record = self._record(t, u.position_mm, ", ".join(["ok", *notes]), u.std_mm)
        record["cov_mm2"] = _r(u.cov_mm2, 6)
        return record

    def _add_hits(self, t: float, capture: Capture) -> FixRecord | None:
        hits = capture_hits(capture, self.setup, t)
        if not hits:
            self._misses += 1
        else:
            self._latest[capture.laser] = hits
            self._lent.discard(capture.laser)
        if isinstance(self.solver, MotionEstimator):
            self.solver.add(capture.laser, hits)
        self._reported[capture.laser] = bool(hits)
        if len(self._reported) < 3:
            return None
        notes, use = [], []
        for m in range(3):
            if self._reported[m]:
                use += self._latest[m]
            elif m in self._latest and m not in self._lent:
                use += self._latest[m]
                self._lent.add(m)
                notes.append(f"laser {LASER_NAMES[m]} missed: its previous hits used")
            else:
                notes.append(f"laser {LASER_NAMES[m]} missed")
        self._reported.clear()
        assert self.solver is not None
        try:
            if isinstance(self.solver, MotionEstimator):
                fix = self.solver.solve_window()
            else:
                fix = self.solver.solve(use)
        except PoseRefused as exc:
            self.dropped_hits += len(exc.dropped)
            record = self._record(t, None, "; ".join([exc.reason, *notes]))
            record.update(self._fields(None, exc.dropped, exc.reason))
            return record
        self.dropped_hits += len(fix.dropped)
        notes += [f"dropped {d.hit.name} ({d.reason})" for d in fix.dropped]
        notes += [f"reflection on {d.hit.name} kept (agrees)" for d in fix.flagged]
        record = self._record(t, fix.position_mm, ", ".join(["ok", *notes]), fix.std_mm)
        record.update(self._fields(fix, fix.dropped, None))
        return record

    def _fields(self, fix: PoseFix | None, dropped: list[Dropped], refused: str | None) -> dict:
        out: dict[str, Any] = {
            "mode": fix.mode if fix else None,
            "hits": len(fix.hits) if fix else 0,
            "dropped": [d.as_json() for d in dropped],
            "flagged": [d.as_json() for d in fix.flagged] if fix else [],
            "refused": refused,
        }
        if fix is None:
            return out
        out["cov_mm2"] = _r(fix.cov_mm2, 6)
        out["residuals_deg"] = {
            h.name: round(float(np.rad2deg(r)), 6)
            for h, r in zip(fix.hits, fix.residuals_rad, strict=True)
        }
        if fix.orientation_cov_rad2 is not None:
            out["orientation_deg"] = _r(to_euler_deg(fix.rotation), 4)
            out["orientation_std_deg"] = _r(fix.orientation_std_deg, 4)
        if self.estimator.name == "motion":
            v = fix.velocity_mm_s
            out["velocity_mm_s"] = None if v is None else _r(v, 3)
            out["velocity_std_mm_s"] = (
                None if fix.velocity_cov is None else _r(np.sqrt(np.diag(fix.velocity_cov)), 3)
            )
        return out

    def _measure_period(self, capture: Capture) -> None:
        spans = [s for s, n in zip(capture.rise_span, capture.pulses, strict=True) if n and s]
        if self.clk_hz and capture.rev_count and spans:
            self._period_s = capture.rev_count * float(np.mean(spans)) / self.clk_hz

    def _record(self, t: float, position, status: str, std=None) -> FixRecord:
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
        if position is not None:
            record["position_mm"] = _r(np.asarray(position) + self.tool)
            record["std_mm"] = _r(std)
            self.ok += 1
        else:
            self.failed += 1
        record["status"] = status
        record["revs_per_fix"] = revs
        record["estimator"] = self.estimator.name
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
        estimator: EstimatorSettings | None = None,
    ) -> None:
        self.reader = CcpuFrameReader()
        self.on_capture = on_capture
        self.records = FixRecords(setup, estimator)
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
            f"{r.ok} fixes, {r.failed} failed, {r.misses} captures without a hit, "
            f"{r.dropped_hits} hits dropped ({r.estimator.name}); "
            f"{st.frames} frames, {st.crc_errors} CRC errors, {st.resyncs} resyncs, "
            f"{st.unknown} unknown, {st.seq_gaps} lost (sequence gaps)"
        )


def fixes_from_chunks(
    setup: Setup, chunks: Iterable[tuple[float, bytes]], estimator: EstimatorSettings | None = None
) -> list[FixRecord]:
    """The records a Pipeline makes from a recorded stream (a simulator run's UART chunks)."""
    records: FixQueue = queue.Queue()
    Pipeline(setup, estimator=estimator, view_queue=records).feed_all(chunks)
    return [records.get_nowait() for _ in range(records.qsize())]
