"""laser.session.WindowFollower, tracking mode's closed loop, fed decoded captures (ideal CCPU
frames with their flags set as the CCPU sets them) and read back as the commands it wrote; and
the session's count of the commands the CCPU refused (StatusWatch).

The same follower against the CCPU Verilog: sim-hdl/test_faults.py (out-of-view scenarios) and
tests/test_laser_rig.py (the live rig)."""

from __future__ import annotations

from dataclasses import replace
from functools import cache

import pytest

from theodolite.dev.bench.laser import ideal_ccpu_frames
from theodolite.laser.angles import tracking_window
from theodolite.laser.frames import CAPTURE_FLAGS, Capture, CcpuFrameReader
from theodolite.laser.session import (
    PROBE_AFTER_EMPTY,
    RESEND_MODE_AFTER,
    TRACK_WINDOW_MARGIN_DEG,
    WIDEN_DEG_PER_REV,
    WindowFollower,
)
from theodolite.laser.setup import Setup
from theodolite.protocol import messages
from theodolite.protocol.ccpu_spec import PROTOCOL
from theodolite.protocol.slip import FrameDecoder

pytestmark = pytest.mark.host

HERE = [900.0, 100.0, -200.0]
ELSEWHERE = [1200.0, -250.0, 150.0]
SETUP = Setup()
MODES = {v: k.lower() for k, v in PROTOCOL.enums["mode"].items()}
TRACKING, NO_HIT, MISSED = (1 << CAPTURE_FLAGS[f] for f in ("TRACKING", "NO_HIT", "MISSED"))


class Port:
    def __init__(self) -> None:
        self.written = b""

    def write(self, data: bytes) -> None:
        self.written += data

    def sent(self) -> list[tuple]:
        """The commands written since the last call: ("mode", name) or ("window", laser, lo, hi)."""
        out: list[tuple] = []
        for p in FrameDecoder(PROTOCOL.max_payload).feed(self.written):
            f = messages.decode(PROTOCOL, p, "to_device").fields
            out.append(("mode", MODES[f["mode"]]) if "mode" in f else ("window", *f.values()))
        self.written = b""
        return out


def captures(point) -> list[Capture]:
    """One acquisition capture per laser (A, C, D) of a receiver at `point`."""
    return list(_captures(tuple(point)))


@cache
def _captures(point: tuple) -> tuple[Capture, ...]:
    frames = CcpuFrameReader().feed(b"".join(ideal_ccpu_frames(SETUP, [list(point)])))
    return tuple(f for f in frames if isinstance(f, Capture))


def tracked(cap: Capture) -> Capture:
    return replace(cap, flags=TRACKING)


def empty(laser: int, flags: int = TRACKING) -> Capture:
    cap = captures(HERE)[laser]
    return replace(cap, flags=flags | NO_HIT, pulses=(0, 0, 0, 0))


def window(cap: Capture, margin_deg: float = TRACK_WINDOW_MARGIN_DEG) -> tuple:
    return ("window", cap.laser, *tracking_window(cap, SETUP, margin_deg))


def tracking_follower() -> tuple[WindowFollower, Port]:
    port = Port()
    follower = WindowFollower(port, SETUP)
    follower.start()
    for cap in captures(HERE):
        follower(cap)
    assert port.sent() == [
        ("mode", "acquisition"),
        *(window(c) for c in captures(HERE)),
        ("mode", "tracking"),
    ]
    return follower, port


PROBE = [("mode", "acquisition"), ("mode", "tracking")]


def lose(follower: WindowFollower, port: Port) -> list[tuple]:
    """Every laser's window served empty, a revolution at a time, until the follower probes:
    what it sent, the probe (one acquisition window, then tracking again) last."""
    for _ in range(PROBE_AFTER_EMPTY):
        for laser in range(3):
            follower(empty(laser))
            sent = port.sent()
            if sent[-2:] == PROBE:
                assert follower.tracking
                return sent
    raise AssertionError("no probe")


def test_acquires_then_tracks_each_window_at_its_last_pulse():
    follower, port = tracking_follower()
    for cap in captures(HERE):
        follower(tracked(cap))
    assert port.sent() == [window(c) for c in captures(HERE)] and follower.tracking


def test_an_empty_window_is_aimed_at_the_last_hit_widened_per_revolution_and_a_miss_keeps_it():
    follower, port = tracking_follower()
    a = captures(HERE)[0]
    follower(empty(0, TRACKING | MISSED))  # not served: no revolution lost, nothing sent
    assert port.sent() == []
    c, d = captures(HERE)[1:]
    for lost in range(1, PROBE_AFTER_EMPTY):  # A's photodiodes blocked, C and D hit
        for cap in (empty(0), tracked(c), tracked(d)):
            follower(cap)
        widened = window(a, TRACK_WINDOW_MARGIN_DEG + WIDEN_DEG_PER_REV * lost)
        assert port.sent() == [widened, window(c), window(d)]
    assert follower.tracking  # out of view for a while: no acquisition yet
    follower(tracked(a))  # back where it left: the base margin again, still tracking
    assert port.sent() == [window(a)] and follower.tracking
    for _ in range(PROBE_AFTER_EMPTY - 1):  # the count starts again after a hit
        follower(empty(0))
    assert follower.tracking


def test_a_probe_that_finds_the_receiver_where_it_left_keeps_tracking():
    follower, port = tracking_follower()
    lose(follower, port)
    c = captures(HERE)[1]
    follower(c)  # the probe's acquisition window, inside C's kept window
    assert port.sent() == [window(c)] and follower.tracking


def test_a_probe_that_finds_the_receiver_elsewhere_acquires_every_laser_anew():
    follower, port = tracking_follower()
    lose(follower, port)
    moved = captures(ELSEWHERE)
    follower(moved[1])  # outside C's kept window: the kept windows are stale
    assert port.sent() == [window(moved[1]), ("mode", "acquisition")] and not follower.tracking
    for _ in range(3):  # acquisition windows without a hit: nothing kept to go back to
        follower(empty(2, 0))
    assert port.sent() == [] and not follower.tracking
    follower(moved[2])
    follower(moved[0])
    assert port.sent() == [window(moved[2]), window(moved[0]), ("mode", "tracking")]


def test_probes_come_every_few_revolutions_while_the_kept_windows_widen():
    follower, port = tracking_follower()
    margins = []
    for _ in range(3):
        sent = lose(follower, port)
        assert sent[0][:2] == ("window", 0) and len(sent) == 3  # A's 5th empty window probes
        follower(empty(1, 0))  # the probe's acquisition window: nothing
        assert port.sent() == [] and follower.tracking
        margins.append(follower.margin_for(0))
    step = WIDEN_DEG_PER_REV * (PROBE_AFTER_EMPTY + 1)  # and the probe's revolution
    assert margins == pytest.approx([TRACK_WINDOW_MARGIN_DEG + step * k for k in (1, 2, 3)])
    follower(tracked(captures(HERE)[2]))  # back: D's window narrows, the others stay wide
    assert port.sent() == [window(captures(HERE)[2])] and follower.tracking


def status_frame(seq: int, command_errors: int) -> bytes:
    from theodolite.dev.bench.laser import IDEAL_CLK_HZ
    from theodolite.protocol.slip import encode_frame

    fields = dict(mode=PROTOCOL.enums["mode"]["ACQUISITION"], faults=0, laser_mask=7)
    fields |= dict(rev_counts=[SETUP.counts_per_rev] * 3, clk_hz=IDEAL_CLK_HZ, commands_ok=0)
    fields |= dict(schema_hash=PROTOCOL.schema_hash, frames_dropped=0, last_command_seq=0)
    payload = messages.encode(
        PROTOCOL, "STATUS", "to_host", seq, command_errors=command_errors, **fields
    )
    return encode_frame(payload)


def test_a_session_reports_the_ccpus_refused_commands_and_warns_when_they_grew():
    """STATUS's command_errors is an 8-bit count since the CCPU's reset: 254 at the session's
    start, then 255, 0, 1 (wrapped): 3 refused during the session."""
    import os

    from theodolite.laser.pipeline import Pipeline
    from theodolite.laser.reader import open_port
    from theodolite.laser.session import TRACK_BAUD, SessionSettings, run_session

    statuses = b"".join(status_frame(s, e) for s, e in ((100, 254), (101, 255), (102, 1)))
    frames = ideal_ccpu_frames(SETUP, [HERE], seq0=103)[1:]  # its captures, after the STATUSes
    results = []
    master, slave = os.openpty()
    try:
        with open_port(os.ttyname(slave), TRACK_BAUD) as port:
            for stream in (status_frame(99, 254) + b"".join(frames), statuses + b"".join(frames)):
                os.write(master, stream)  # waits in the pty until the reader reads it
                settings = SessionSettings(mode="acquisition", max_fixes=1)
                results.append(run_session(port, Pipeline(SETUP), settings))
    finally:
        os.close(master)
        os.close(slave)
    calm, noisy = results
    assert calm.fixes == noisy.fixes == 1
    assert calm.summary.endswith(", 254 commands refused by the CCPU (0 new)")
    assert (calm.command_errors, calm.new_command_errors, calm.command_warning) == (254, 0, None)
    assert noisy.summary.endswith(", 1 commands refused by the CCPU (3 new)")
    assert (noisy.command_errors, noisy.new_command_errors) == (1, 3)
    assert noisy.command_warning.startswith("warning: the CCPU refused 3 of the host's commands")


def test_a_mode_or_window_the_ccpu_refused_is_sent_again():
    follower, port = tracking_follower()
    a, c, d = captures(HERE)
    for _ in range(2):  # acquisition captures: the SET_MODE tracking was refused
        follower(a)
    assert port.sent() == [window(a)] * 2
    follower(a)
    assert port.sent() == [("mode", "tracking"), window(a)]
    for cap in (c, d) * 3:  # tracking: no capture from A while C and D give 3 revolutions
        follower(tracked(cap))
    assert port.sent() == [window(cap) for cap in (c, d, c, d, c, a, d)]
    for _ in range(2):
        follower(tracked(c))
    assert ("window", 0) not in [x[:2] for x in port.sent()]
    lose(follower, port)
    follower(captures(ELSEWHERE)[1])  # moved: acquisition
    assert port.sent()[-1] == ("mode", "acquisition") and not follower.tracking
    for _ in range(RESEND_MODE_AFTER):  # tracking captures: the SET_MODE acquisition refused
        follower(empty(1))
    assert port.sent() == [("mode", "acquisition")] and not follower.tracking
