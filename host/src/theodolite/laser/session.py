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
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from theodolite.errors import TheodoliteError
from theodolite.laser.angles import AngleError, tracking_window
from theodolite.laser.feed_server import serve
from theodolite.laser.frames import LASER_NAMES, Capture, CommandEncoder
from theodolite.laser.pipeline import EstimatorSettings, FixQueue, Pipeline, TextSink
from theodolite.laser.reader import PortReader
from theodolite.laser.session_log import SessionLog
from theodolite.laser.setup import Setup, dump_setup
from theodolite.transport import SerialPort

if TYPE_CHECKING:
    from theodolite.laser.live_plot import LiveView

TRACK_BAUD = 1_000_000  # the CCPU's UART (docs/ccpu.md)
TRACK_WINDOW_MARGIN_DEG = 2.0  # tracking window: the last pulses plus this on each side
REACQUIRE_AFTER_EMPTY = 2  # tracking windows of one laser served running without a hit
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
    summary: str  # Pipeline.summary() at the end
    error: str | None = None  # why the port stopped, when it failed (one line)
    interrupted: bool = False  # Ctrl-C ended the session


class WindowFollower:
    """Tracking mode in closed loop. The CCPU acquires first (a revolution per laser: its
    tracking windows are empty after reset); every capture that hit aims its laser's next
    window at its pulses plus a margin (SET_WINDOW back to the CCPU), and once every laser
    has a window the CCPU is switched to tracking. A laser whose tracking window is served
    twice running without a hit (the receiver moved out, or was blocked) sends the CCPU back
    to acquisition; once is not enough, since the switch to tracking can come while a window
    is already open and its pulse is then cut. A window the CCPU could not serve in time
    (MISSED: another laser's window overlapped it) keeps its window. Runs on the reader
    thread, as Pipeline.on_capture."""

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
        self._aimed: set[int] = set()  # lasers with a window since the last acquisition
        self._empty: dict[int, int] = {}  # per laser: tracking windows served without a hit

    def start(self) -> None:
        self.port.write(self.commands.set_mode("acquisition"))

    def __call__(self, capture: Capture) -> None:
        if not capture.hit:
            if self.tracking and not capture.has("MISSED"):
                self._empty[capture.laser] = self._empty.get(capture.laser, 0) + 1
                if self._empty[capture.laser] >= REACQUIRE_AFTER_EMPTY:
                    self.tracking = False
                    self._aimed.clear()
                    self._empty.clear()
                    self.port.write(self.commands.set_mode("acquisition"))
            return
        self._empty.pop(capture.laser, None)
        try:
            lo, hi = tracking_window(capture, self.setup, self.margin_deg)
        except AngleError:
            return
        self.port.write(self.commands.set_window(capture.laser, lo, hi))
        self._aimed.add(capture.laser)
        if not self.tracking and len(self._aimed) == len(LASER_NAMES):
            self.tracking = True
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
    on_stats gets Pipeline.summary() every stats_every_s; the final one is in the result."""
    settings = settings or SessionSettings()
    fixes: FixQueue | None = pipeline.view_queue
    if view is not None and fixes is None:
        raise SessionError("a live view needs a pipeline opened with Outputs(view=True)")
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
            _wait(reader, pipeline, settings, view, on_stats)
    except KeyboardInterrupt:
        interrupted = True
    reader.stop()
    reader.join(READER_JOIN_S)
    if view is not None and fixes is not None:
        view.drain(fixes)
    return SessionResult(pipeline.fixes, pipeline.summary(), reader.error, interrupted)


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
            on_stats(pipeline.summary())
            shown = time.monotonic()
        if end is not None and time.monotonic() > end:
            break
