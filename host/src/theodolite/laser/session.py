"""A live tracking session: the CCPU's port read into the pipeline on a reader thread, while
the calling thread runs the live view (matplotlib must own the main thread) or waits, reports
frame statistics now and then, and stops the session on time.

    with contextlib.ExitStack() as stack:
        port = stack.enter_context(open_port("/dev/ttyUSB1", TRACK_BAUD))
        pipeline = open_pipeline(setup, Outputs(log="run.ndjson"), "/dev/ttyUSB1", stack)
        result = run_session(port, pipeline, SessionSettings(mode="tracking", max_fixes=100))
"""

from __future__ import annotations

import contextlib
import math
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from theodolite.errors import TheodoliteError
from theodolite.laser.angles import AngleError, raw_angle, tracking_window
from theodolite.laser.feed_server import serve
from theodolite.laser.frames import (
    LASER_NAMES,
    Capture,
    CcpuFrameReader,
    CommandEncoder,
    Frame,
    Status,
)
from theodolite.laser.pipeline import EstimatorSettings, FixQueue, Pipeline, TextSink
from theodolite.laser.reader import PortReader
from theodolite.laser.session_log import SessionLog
from theodolite.laser.setup import Setup, dump_setup
from theodolite.transport import SerialPort

if TYPE_CHECKING:
    from theodolite.laser.live_plot import LiveView

TRACK_BAUD = 1_000_000  # the CCPU's UART (docs/ccpu.md)
TRACK_WINDOW_MARGIN_DEG = 2.0  # tracking window: the last pulses plus this on each side
PROBE_AFTER_EMPTY = 5  # a laser's tracking windows served running empty: probe (acquisition)
WIDEN_DEG_PER_REV = 0.5  # a lost laser's window, each side, per revolution (100 mm/s at 1 m)
WIDEN_MAX_DEG = 10.0  # the widening's cap: wider windows would overlap each other's often
RESEND_MODE_AFTER = 3  # captures running of the other mode than commanded: SET_MODE again
RESEND_WINDOW_REVS = 3  # tracking: revolutions of captures with none from a laser: its window
TRACK_STATS_EVERY_S = 10.0  # frame statistics this often during a session
WAIT_STEP_S = 0.5  # without a live view: how often the session drains the view, checks the clock
READER_JOIN_S = 2.0  # how long the end of a session waits for the reader thread
MODES = ("acquisition", "tracking")


class SessionError(TheodoliteError):
    """Session settings that cannot run."""


@dataclass(frozen=True)
class Outputs:
    """Where a session's fixes go besides the NDJSON stream (`out` of open_pipeline)."""

    serve: str | None = None  # "[HOST:]PORT": the NDJSON lines to TCP clients (laser.feed_server)
    log: Path | str | None = None  # session log of raw bytes and fixes; never overwritten
    view: bool = False  # queue the fixes for a LiveView (Pipeline.view_queue)


def open_pipeline(
    setup: Setup,
    outputs: Outputs,
    source: str,
    stack: contextlib.ExitStack,
    *,
    out: TextSink | None = None,
    estimator: EstimatorSettings | None = None,
) -> Pipeline:
    """A Pipeline with `outputs` opened; `stack` closes them (the log is renamed from .partial
    then). `source` names the port in the log header."""
    pipeline = Pipeline(
        setup,
        out=out,
        view_queue=queue.Queue() if outputs.view else None,
        estimator=estimator,
    )
    if outputs.serve:
        pipeline.server = serve(outputs.serve)
        stack.callback(pipeline.server.close)
    if outputs.log:
        pipeline.log = SessionLog(
            outputs.log, dump_setup(setup), source, pipeline.records.estimator.name
        )
        stack.callback(pipeline.log.close)
    return pipeline


@dataclass(frozen=True)
class SessionSettings:
    mode: str = "acquisition"  # the CCPU mode commanded at start (MODES)
    max_fixes: int | None = None  # stop after this many fixes
    duration_s: float | None = None  # stop after this many seconds
    stats_every_s: float = TRACK_STATS_EVERY_S  # on_stats this often
    window_margin_deg: float = TRACK_WINDOW_MARGIN_DEG  # tracking mode's window margin

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise SessionError(f"the mode must be acquisition or tracking, not {self.mode!r}")
        if self.max_fixes is not None and self.max_fixes < 1:
            raise SessionError(f"--fixes must be at least 1, got {self.max_fixes}")
        if self.duration_s is not None and not self.duration_s > 0:
            raise SessionError(f"--duration must be a positive time in s, got {self.duration_s}")


@dataclass(frozen=True)
class SessionResult:
    fixes: int  # NDJSON records emitted (failed ones included)
    summary: str  # Pipeline.summary() and StatusWatch.summary() at the end
    error: str | None = None  # why the port stopped, when it failed (one line)
    interrupted: bool = False  # Ctrl-C ended the session
    command_errors: int | None = None  # the CCPU's count of refused commands, last STATUS
    new_command_errors: int = 0  # how much that count grew during the session

    @property
    def command_warning(self) -> str | None:
        """One line when the CCPU refused commands during the session, else None."""
        if not self.new_command_errors:
            return None
        return (
            f"warning: the CCPU refused {self.new_command_errors} of the host's commands during "
            "the session (corrupted on the line: check the cable, the baud rate and the ground)"
        )


class StatusWatch(CcpuFrameReader):
    """The CCPU frame reader of a session, also following STATUS's `command_errors`: the
    CCPU's count of the commands it refused (bad CRC, stuffing, length, type or value), an
    8-bit counter that wraps, so the growth is summed from one STATUS to the next."""

    def __init__(self) -> None:
        super().__init__()
        self.last_errors: int | None = None  # the count in the last STATUS
        self.new_errors = 0  # how much it grew since the session's first STATUS

    def feed(self, data: bytes) -> list[Frame]:
        frames = super().feed(data)
        for frame in frames:
            if isinstance(frame, Status):
                if self.last_errors is not None:
                    self.new_errors += (frame.command_errors - self.last_errors) % 0x100
                self.last_errors = frame.command_errors
        return frames

    def summary(self) -> str:
        if self.last_errors is None:
            return ", no STATUS from the CCPU"
        return f", {self.last_errors} commands refused by the CCPU ({self.new_errors} new)"


class WindowFollower:
    """Tracking mode in closed loop. The CCPU acquires first (a revolution per laser: its
    tracking windows are empty after reset); every capture that hit aims its laser's next
    window at its pulses plus a margin (SET_WINDOW back to the CCPU), and once every laser
    has a window the CCPU is switched to tracking. A window the CCPU could not serve in time
    (MISSED: another laser's window overlapped it) keeps its window. Runs on the reader
    thread, as Pipeline.on_capture.

    Losing the receiver (out of view, blocked) keeps each laser's last hit: a tracking window
    served without a hit is aimed at that hit again, widened by WIDEN_DEG_PER_REV for every
    revolution since (the motion the receiver may have made), so a receiver that comes back
    where it left is tracked at once. A laser whose window is served PROBE_AFTER_EMPTY
    times running without a hit sends a probe (the receiver may have moved elsewhere, and
    one laser's acquisition window finds it anywhere): SET_MODE acquisition and SET_MODE
    tracking back to back, so the CCPU, waiting between windows, opens one acquisition window
    (it ends a window it has begun whatever the mode) and then tracks the kept windows again.
    A probe's hit inside its laser's widened last window is the receiver back; one outside
    it means the receiver moved: the kept windows are dropped and the CCPU acquires until
    every laser has a new one. A probe the CCPU did not take (a tracking window was open
    the while) costs nothing: the next comes PROBE_AFTER_EMPTY revolutions later.

    A command the CCPU refused (corrupted on the line; STATUS counts it) is sent again: the
    mode after RESEND_MODE_AFTER captures running of the other mode (after a switch the CCPU
    ends the window it is in), a laser's window when the others gave RESEND_WINDOW_REVS
    revolutions of captures while tracking and it none (its window may be the empty one of a
    reset)."""

    def __init__(
        self,
        port: SerialPort,
        setup: Setup,
        margin_deg: float = TRACK_WINDOW_MARGIN_DEG,
        commands: CommandEncoder | None = None,
    ) -> None:
        self.port = port
        self.setup = setup
        self.margin_deg = margin_deg
        self.commands = commands or CommandEncoder()
        self.tracking = False  # the CCPU was told to track
        self._last: dict[int, Capture] = {}  # per laser: the hit its window is aimed at
        self._fresh: set[int] = set()  # lasers hit since the last acquisition began
        self._empty: dict[int, int] = {}  # per laser: tracking windows served running empty
        self._lost_revs: dict[int, int] = {}  # per laser: revolutions since its last hit
        self._other_mode = 0  # captures running of the other mode than commanded
        self._quiet: dict[int, int] = {}  # tracking: others' captures since a laser's last

    def start(self) -> None:
        self.port.write(self.commands.set_mode("acquisition"))

    def margin_for(self, laser: int) -> float:
        """The window's margin (deg): the base one, widened for every revolution lost."""
        lost = self._lost_revs.get(laser, 0)
        return self.margin_deg + min(WIDEN_DEG_PER_REV * lost, WIDEN_MAX_DEG)

    def __call__(self, capture: Capture) -> None:
        self._resend_refused(capture)
        if capture.hit:
            self._hit(capture)
        elif capture.has("TRACKING"):
            self._empty_window(capture)
        else:
            self._empty_acquisition()

    def _hit(self, capture: Capture) -> None:
        laser = capture.laser
        kept = not capture.has("TRACKING") and laser in self._last and laser not in self._fresh
        moved = kept and not self._inside_last(capture)
        self._lost_revs.pop(laser, None)
        self._empty.pop(laser, None)
        if not self._aim(capture, self.margin_deg):
            return
        if moved:  # the other kept windows are stale: acquire them anew
            self._last = {i: c for i, c in self._last.items() if i in self._fresh}
            if self.tracking:  # the acquisition window the CCPU ended after a switch
                self._acquire()
        self._last[laser] = capture
        self._fresh.add(laser)
        if not self.tracking and len(self._last) == len(LASER_NAMES):
            self._track()

    def _empty_window(self, capture: Capture) -> None:
        laser = capture.laser
        if not self.tracking or capture.has("MISSED"):
            return
        self._lost_revs[laser] = self._lost_revs.get(laser, 0) + 1
        self._empty[laser] = self._empty.get(laser, 0) + 1
        if laser in self._last:
            self._aim(self._last[laser], self.margin_for(laser))
        if self._empty[laser] >= PROBE_AFTER_EMPTY:
            self._probe()

    def _empty_acquisition(self) -> None:
        if self.tracking:  # a probe's revolution: the kept windows were not served
            for laser in self._last:
                self._lost_revs[laser] = self._lost_revs.get(laser, 0) + 1

    def _probe(self) -> None:
        self._empty.clear()
        self._fresh.clear()  # the probe's hit is checked against its laser's kept window
        self._other_mode = 0
        acquire, track = self.commands.set_mode("acquisition"), self.commands.set_mode("tracking")
        self.port.write(acquire + track)  # one write: back to back on the line

    def _resend_refused(self, capture: Capture) -> None:
        if capture.has("TRACKING") == self.tracking:
            self._other_mode = 0
        else:
            self._other_mode += 1
            if self._other_mode >= RESEND_MODE_AFTER:
                self._other_mode = 0
                mode = "tracking" if self.tracking else "acquisition"
                self.port.write(self.commands.set_mode(mode))
        if not self.tracking:
            self._quiet.clear()
            return
        self._quiet[capture.laser] = 0
        for laser, last in self._last.items():
            if laser == capture.laser:
                continue
            self._quiet[laser] = self._quiet.get(laser, 0) + 1
            if self._quiet[laser] >= RESEND_WINDOW_REVS * (len(LASER_NAMES) - 1):
                self._quiet[laser] = 0
                self._aim(last, self.margin_for(laser))

    def _inside_last(self, capture: Capture) -> bool:
        """Whether the hit lies within its laser's last window, widened (deg on the circle)."""
        try:
            now = raw_angle(capture, self.setup)
            then = raw_angle(self._last[capture.laser], self.setup)
        except AngleError:
            return False
        apart = abs(math.degrees((now - then + math.pi) % (2 * math.pi) - math.pi))
        return apart <= self.margin_for(capture.laser)

    def _aim(self, capture: Capture, margin_deg: float) -> bool:
        try:
            lo, hi = tracking_window(capture, self.setup, margin_deg)
        except AngleError:
            return False
        self.port.write(self.commands.set_window(capture.laser, lo, hi))
        return True

    def _acquire(self) -> None:
        self.tracking = False
        self._other_mode = 0
        self._fresh.clear()
        self._empty.clear()
        self.port.write(self.commands.set_mode("acquisition"))

    def _track(self) -> None:
        self.tracking = True
        self._other_mode = 0
        self._empty.clear()
        self.port.write(self.commands.set_mode("tracking"))


def run_session(
    port: SerialPort,
    pipeline: Pipeline,
    settings: SessionSettings | None = None,
    *,
    view: LiveView | None = None,
    on_stats: Callable[[str], None] | None = None,
) -> SessionResult:
    """Command the mode, read `port` into `pipeline` until max_fixes, duration, Ctrl-C, a
    closed live view or a failing port, and say how it went.

    With an interactive `view` its GUI loop runs on the calling thread; a non-interactive one
    (a PNG at the end) is kept drained. `pipeline.view_queue` must exist when `view` is given.
    on_stats gets the summary (Pipeline.summary() and the CCPU's refused commands, StatusWatch)
    every stats_every_s; the final one is in the result."""
    settings = settings or SessionSettings()
    fixes: FixQueue | None = pipeline.view_queue
    if view is not None and fixes is None:
        raise SessionError("a live view needs a pipeline opened with Outputs(view=True)")
    if not isinstance(pipeline.reader, StatusWatch):
        pipeline.reader = StatusWatch()  # before the first byte: the session's frames only
    watch = pipeline.reader
    commands = CommandEncoder()
    if settings.mode == "tracking":
        follower = WindowFollower(port, pipeline.setup, settings.window_margin_deg, commands)
        pipeline.on_capture = follower
        follower.start()
    else:
        port.write(commands.set_mode(settings.mode))
    reader = PortReader(port, pipeline, settings.max_fixes)
    reader.start()
    interrupted = False
    try:
        if view is not None and fixes is not None and view.interactive:
            _run_view(view, fixes, reader, settings.duration_s)
        else:
            _wait(reader, pipeline, watch, settings, view, on_stats)
    except KeyboardInterrupt:
        interrupted = True
    reader.stop()
    reader.join(READER_JOIN_S)
    if view is not None and fixes is not None:
        view.drain(fixes)
    return SessionResult(
        pipeline.fixes,
        pipeline.summary() + watch.summary(),
        reader.error,
        interrupted,
        watch.last_errors,
        watch.new_errors,
    )


def _run_view(
    view: LiveView, fixes: FixQueue, reader: PortReader, duration_s: float | None
) -> None:
    """The GUI loop until the reader stops, the duration is up or the window is closed."""
    timer = None
    if duration_s is not None:
        timer = threading.Timer(duration_s, reader.stop)
        timer.daemon = True
        timer.start()
    try:
        view.run(fixes, reader.stopped)
    finally:
        if timer is not None:
            timer.cancel()


def _wait(
    reader: PortReader,
    pipeline: Pipeline,
    watch: StatusWatch,
    settings: SessionSettings,
    view: LiveView | None,
    on_stats: Callable[[str], None] | None,
) -> None:
    end = None if settings.duration_s is None else time.monotonic() + settings.duration_s
    shown = time.monotonic()
    while not reader.stopped.wait(WAIT_STEP_S):
        if view is not None and pipeline.view_queue is not None:
            view.drain(pipeline.view_queue)  # keep the queue short
        if on_stats is not None and time.monotonic() - shown > settings.stats_every_s:
            on_stats(pipeline.summary() + watch.summary())
            shown = time.monotonic()
        if end is not None and time.monotonic() > end:
            break
