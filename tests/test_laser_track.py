"""The tracking pipeline: CCPU bytes -> NDJSON fixes, through a pty and a log, and replay."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from theodolite.dev.bench.laser import ideal_ccpu_frames, ideal_frames_for_angles
from theodolite.laser.pipeline import Pipeline
from theodolite.laser.setup import Setup

pytestmark = pytest.mark.host


def ideal_setup():
    from theodolite.laser.setup import LaserMapping

    return Setup().with_changes(
        lasers={"A": LaserMapping(30, 1), "C": LaserMapping(200, -1), "D": LaserMapping(10, 1)},
        tool_offset_mm=(0.0, 0.0, 10.0),
    )


POINTS = np.array([[900.0, 100.0, -200.0], [1500.0, -300.0, 400.0], [600.0, 0.0, 0.0]])


def test_pipeline_turns_frames_into_fixes_and_never_a_corrupted_frame():
    setup = ideal_setup()
    frames = ideal_ccpu_frames(setup, POINTS)
    # Corrupt one byte of the first point's D capture: that point must not give a fix.
    bad = bytearray(frames[3])
    bad[10] ^= 0x01
    frames[3] = bytes(bad)
    out = io.StringIO()
    pipeline = Pipeline(setup, out=out)
    for i, frame in enumerate(frames):
        pipeline.feed(float(i), frame)
    fixes = [json.loads(line) for line in out.getvalue().splitlines()]
    stats = pipeline.reader.stats
    assert stats.crc_errors == 1 and stats.resyncs == 1 and stats.seq_gaps == 1
    # A and C of point 0 pair with D of point 1 only once the set is complete: the assembler
    # needs a fresh capture from every laser, so the first fix appears at point 1's D.
    assert all(f["status"] == "ok" for f in fixes)
    want = POINTS[1:] + [0.0, 0.0, 10.0]
    np.testing.assert_allclose([f["position_mm"] for f in fixes][-2:], want, atol=0.01)
    assert fixes[-1]["revs_per_fix"] > 0
    assert "1 CRC errors" in pipeline.summary()


@pytest.mark.parametrize(
    "estimator, status", [("pose", "refused: degenerate geometry:"), ("eq53", "degenerate:")]
)
def test_degenerate_geometry_is_a_record_with_null_position(estimator, status):
    from theodolite.laser.pipeline import EstimatorSettings

    setup = ideal_setup()
    out = io.StringIO()
    pipeline = Pipeline(setup, out=out, estimator=EstimatorSettings(estimator))
    for frame in ideal_frames_for_angles(setup, np.deg2rad([[100.0, 100.0, 5.0]])):
        pipeline.feed(0.0, frame)
    (fix,) = [json.loads(line) for line in out.getvalue().splitlines()]
    assert fix["status"].startswith(status) and "behind" in fix["status"]
    assert fix["position_mm"] is None and fix["std_mm"] is None
    assert fix["estimator"] == estimator
    assert pipeline.records.failed == 1


DEADLINE_S = 20.0


def laser_cli(*args, **kw):
    import subprocess
    import sys

    return subprocess.Popen(
        [sys.executable, "-m", "theodolite.cli", "laser", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def read_until(fd, predicate, what):
    import os
    import select
    import time

    buf = b""
    end = time.monotonic() + DEADLINE_S
    while not predicate(buf):
        ready, _, _ = select.select([fd], [], [], max(0.0, end - time.monotonic()))
        if not ready:
            pytest.fail(f"timed out waiting for {what}")
        buf += os.read(fd, 4096)
    return buf


def test_track_over_a_pty_with_log_and_tcp_feed_then_replay_reproduces_it(tmp_path):
    import os
    import socket
    import time

    from theodolite.laser.setup import save_setup

    setup = ideal_setup()
    save_setup(setup, tmp_path / "s.toml")
    master, slave = os.openpty()
    wanted = 8
    proc = laser_cli(
        "track",
        "--port",
        os.ttyname(slave),
        "--setup",
        str(tmp_path / "s.toml"),
        "--fixes",
        str(wanted),
        "--log",
        str(tmp_path / "run.ndjson"),
        "--serve",
        "127.0.0.1:0",
    )
    try:
        line = read_until(proc.stderr.fileno(), lambda b: b"\n" in b, "the serve line")
        host_port = line.decode().split("serving fixes on ")[1].split()[0]
        host, port = host_port.rsplit(":", 1)
        read_until(master, lambda b: b.count(b"\xc0") >= 2, "the SET_MODE command")
        client = socket.create_connection((host, int(port)), timeout=DEADLINE_S)
        client.setblocking(False)
        got = b""
        end = time.monotonic() + DEADLINE_S
        i = 0
        while proc.poll() is None and time.monotonic() < end:
            point = [800.0 + 20 * i, -100.0 + 5 * i, 50.0 - 3 * i]
            os.write(master, b"".join(ideal_ccpu_frames(setup, [point], seq0=4 * i)))
            i += 1
            time.sleep(0.05)
            try:
                got += client.recv(65536)
            except BlockingIOError:
                pass
        out, err = proc.communicate(timeout=DEADLINE_S)
    finally:
        os.close(master)
        os.close(slave)
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    lines = out.splitlines()
    assert len(lines) == wanted
    fixes = [json.loads(x) for x in lines]
    assert all(f["status"] == "ok" and f["std_mm"] for f in fixes)
    assert [f["seq"] for f in fixes] == list(range(wanted))
    xs = [f["position_mm"][0] for f in fixes]
    np.testing.assert_allclose(xs, 800.0 + 20 * np.arange(wanted), atol=0.01)
    assert "0 CRC errors" in err
    served = got.decode().splitlines()
    assert served and all(s in lines for s in served)  # the feed carries the same lines
    assert (tmp_path / "run.ndjson").exists()
    assert not (tmp_path / "run.ndjson.partial").exists()
    replayed = laser_cli("replay", str(tmp_path / "run.ndjson"))
    r_out, r_err = replayed.communicate(timeout=DEADLINE_S)
    assert replayed.returncode == 0, r_err
    assert r_out.splitlines()[:wanted] == lines
    assert f"the session logged {wanted} fixes" in r_err


def test_track_refuses_a_missing_port_and_replay_a_foreign_file(tmp_path):
    from theodolite.laser.setup import save_setup

    save_setup(ideal_setup(), tmp_path / "s.toml")
    proc = laser_cli("track", "--port", str(tmp_path / "nope"), "--setup", str(tmp_path / "s.toml"))
    _, err = proc.communicate(timeout=DEADLINE_S)
    assert proc.returncode == 1 and "cannot open" in err and "Traceback" not in err
    (tmp_path / "x.ndjson").write_text("{}\n")
    proc = laser_cli("replay", str(tmp_path / "x.ndjson"))
    _, err = proc.communicate(timeout=DEADLINE_S)
    assert proc.returncode == 2 and "not a laser session log" in err


def test_tracking_mode_aims_each_lasers_window_at_its_last_pulse(tmp_path):
    import os

    from theodolite.laser.angles import tracking_window
    from theodolite.laser.frames import CcpuFrameReader
    from theodolite.laser.setup import save_setup
    from theodolite.protocol import messages
    from theodolite.protocol.ccpu_spec import PROTOCOL
    from theodolite.protocol.slip import FrameDecoder

    setup = ideal_setup()
    save_setup(setup, tmp_path / "s.toml")
    master, slave = os.openpty()
    proc = laser_cli(
        "track",
        "--port",
        os.ttyname(slave),
        "--setup",
        str(tmp_path / "s.toml"),
        "--mode",
        "tracking",
        "--fixes",
        "1",
    )
    try:
        sent = read_until(master, lambda b: b.count(b"\xc0") >= 2, "the SET_MODE command")
        point = [900.0, 100.0, -200.0]
        frames = ideal_ccpu_frames(setup, [point])
        os.write(master, b"".join(frames))
        out, err = proc.communicate(timeout=DEADLINE_S)
        sent += read_until(
            master, lambda b: b.count(b"\xc0") >= 8, "three SET_WINDOW and SET_MODE tracking"
        )
    finally:
        os.close(master)
        os.close(slave)
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    commands = [
        messages.decode(PROTOCOL, p, "to_device")
        for p in FrameDecoder(PROTOCOL.max_payload).feed(sent)
        if isinstance(p, bytes)
    ]
    assert [c.name for c in commands] == ["SET_MODE"] + ["SET_WINDOW"] * 3 + ["SET_MODE"]
    modes = PROTOCOL.enums["mode"]
    assert commands[0].fields["mode"] == modes["ACQUISITION"]  # windows are empty after reset
    assert commands[-1].fields["mode"] == modes["TRACKING"]  # once every laser has a window
    windows = {c.fields["laser"]: (c.fields["lo"], c.fields["hi"]) for c in commands[1:-1]}
    captures = [f for f in CcpuFrameReader().feed(b"".join(frames)) if hasattr(f, "laser")]
    assert windows == {c.laser: tracking_window(c, setup, 2.0) for c in captures}


@pytest.mark.parametrize(
    "args,message",
    [
        ((), "track needs --port P --setup S (or --sim"),
        (("--sim", "--port", "loop://"), "--sim brings its own CCPU and setup"),
        (("--sim", "--position", "1,2"), "--position must be X,Y,Z"),
    ],
    ids=["nothing", "sim-and-port", "bad-position"],
)
def test_track_source_arguments_are_checked(args, message):
    proc = laser_cli("track", *args)
    _, err = proc.communicate(timeout=DEADLINE_S)
    assert proc.returncode == 2 and message in err and "Traceback" not in err


@pytest.mark.hdl
@pytest.mark.slow
def test_track_sim_streams_fixes_from_the_verilog_and_logs_them(tmp_path):
    log = tmp_path / "sim.ndjson"
    proc = laser_cli(
        "track", "--sim", "--lines", "1024", "--mode", "tracking", "--fixes", "3", "--log", str(log)
    )
    out, err = proc.communicate(timeout=1800)
    assert proc.returncode == 0, err
    fixes = [json.loads(line) for line in out.splitlines()]
    assert len(fixes) >= 3 and all(f["status"].startswith("ok") for f in fixes)
    assert all(abs(f["position_mm"][0] - 1000.0) < 1.0 for f in fixes)
    assert log.exists() and "0 CRC errors" in err  # revolutions per fix: tests/test_laser_rig.py


def test_session_follows_each_lasers_pulses_reports_stats_and_stops_on_time():
    import os

    from theodolite.laser.angles import tracking_window
    from theodolite.laser.frames import CcpuFrameReader
    from theodolite.laser.reader import open_port
    from theodolite.laser.session import TRACK_BAUD, SessionSettings, run_session
    from theodolite.protocol import messages
    from theodolite.protocol.ccpu_spec import PROTOCOL
    from theodolite.protocol.slip import FrameDecoder

    setup = ideal_setup()
    master, slave = os.openpty()
    frames = ideal_ccpu_frames(setup, [[900.0, 100.0, -200.0]])
    stats: list[str] = []
    try:
        with open_port(os.ttyname(slave), TRACK_BAUD) as port:
            os.write(master, b"".join(frames))  # waits in the pty until the reader reads it
            out = io.StringIO()
            settings = SessionSettings(mode="tracking", duration_s=1.2, stats_every_s=0.0)
            result = run_session(port, Pipeline(setup, out=out), settings, on_stats=stats.append)
        sent = read_until(
            master, lambda b: b.count(b"\xc0") >= 10, "SET_MODE, 3 SET_WINDOW, SET_MODE"
        )
    finally:
        os.close(master)
        os.close(slave)
    assert result.fixes == 1 and result.error is None and not result.interrupted
    assert "1 fixes" in result.summary and stats and all("fixes" in s for s in stats)
    (fix,) = [json.loads(line) for line in out.getvalue().splitlines()]
    assert fix["status"] == "ok"
    commands = [
        messages.decode(PROTOCOL, p, "to_device")
        for p in FrameDecoder(PROTOCOL.max_payload).feed(sent)
        if isinstance(p, bytes)
    ]
    assert [c.name for c in commands] == ["SET_MODE"] + ["SET_WINDOW"] * 3 + ["SET_MODE"]
    windows = {c.fields["laser"]: (c.fields["lo"], c.fields["hi"]) for c in commands[1:-1]}
    captures = [f for f in CcpuFrameReader().feed(b"".join(frames)) if hasattr(f, "laser")]
    assert windows == {c.laser: tracking_window(c, setup, 2.0) for c in captures}


def test_session_ends_with_the_error_of_a_port_that_goes_away():
    import os
    import threading
    import time

    from theodolite.laser.reader import open_port
    from theodolite.laser.session import TRACK_BAUD, SessionSettings, run_session

    master, slave = os.openpty()
    name = os.ttyname(slave)
    try:
        with open_port(name, TRACK_BAUD) as port:
            threading.Timer(0.2, os.close, (master,)).start()  # the device is unplugged
            t0 = time.monotonic()
            result = run_session(port, Pipeline(ideal_setup()), SessionSettings(duration_s=10))
    finally:
        os.close(slave)
    assert time.monotonic() - t0 < 5.0
    assert result.fixes == 0 and result.error.startswith(f"reading {name} failed")


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"mode": "scan"}, "acquisition or tracking"),
        ({"max_fixes": 0}, "--fixes must be at least 1"),
        ({"duration_s": -1.0}, "--duration must be a positive time"),
    ],
)
def test_session_settings_refuse_what_cannot_run(kwargs, message):
    from theodolite.laser.session import SessionError, SessionSettings

    with pytest.raises(SessionError, match=message):
        SessionSettings(**kwargs)


def test_a_recorded_stream_gives_the_same_fixes_in_one_call_as_chunk_by_chunk():
    setup = ideal_setup()
    stream = b"".join(ideal_ccpu_frames(setup, POINTS))
    chunks = [(i * 0.01, stream[i : i + 50]) for i in range(0, len(stream), 50)]
    one, two = io.StringIO(), io.StringIO()
    Pipeline(setup, out=one).feed_all(chunks)
    pipeline = Pipeline(setup, out=two)
    for t, data in chunks:
        pipeline.feed(t, data)
    assert one.getvalue() == two.getvalue() and len(one.getvalue().splitlines()) == 3
