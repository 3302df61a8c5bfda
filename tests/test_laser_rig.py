"""The live virtual rig: `laser track --port` against the CCPU Verilog under Verilator through
a pty, in closed loop, and the rig's own parts (chunked scene, path file, lifecycle).

One rig serves the module (a reduced 2048 counts per revolution keeps it quick); the 50-fix
target run is `theodolite bench rig` (the slow test at the end)."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from theodolite.laser.scene import Scene, SceneConfig

RIG_LINES = 512  # 2048 counts per revolution: about ten times faster than full scale
POSITION = (1000.0, 100.0, -50.0)
TRACK_TIMEOUT_S = 600
GONE_WITHIN_S = 15.0


def theodolite(*args) -> list[str]:
    return [sys.executable, "-m", "theodolite.cli", *args]


@pytest.fixture(scope="module")
def rig():
    from theodolite.dev.rig import RigRequest, VirtualRig

    with VirtualRig(RigRequest(position_mm=POSITION, lines=RIG_LINES)) as r:
        yield r


def track(rig, *args) -> subprocess.Popen:
    return subprocess.Popen(
        theodolite("laser", "track", "--port", rig.port, "--setup", rig.setup_path, *args),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def fixes_of(out: str) -> list[dict]:
    return [json.loads(line) for line in out.splitlines()]


def error_mm(fix: dict, truth) -> float:
    return float(np.linalg.norm(np.subtract(fix["position_mm"], truth)))


def _sent(rig, before: dict, name: str) -> int:
    return int(rig.stats().get(name, 0)) - int(before.get(name, 0))


# -- the rig's parts, without the simulator -------------------------------------------------


@pytest.mark.host
def test_chunked_scene_plays_the_same_motor_edges_as_one_scene_and_every_whole_pulse():
    from theodolite_hdl.rig_scene import ChunkedScene

    cfg = SceneConfig(position_mm=POSITION, lines=256)
    clock_s = 1e-7
    chunks = ChunkedScene(cfg, clock_s, 1.0)
    chunks.aim(POSITION, (0.0, 0.0, 0.0))
    parts = []
    for i in range(12):
        chunks.index = i  # chunk 0 alone sets the encoders' starting levels
        parts.append(chunks._edges(chunks.start_s(i), chunks.start_s(i + 1)))
    t = np.concatenate([p[0] for p in parts])
    index = np.concatenate([p[1] for p in parts])
    level = np.concatenate([p[2] for p in parts])
    assert np.all(np.diff(t) >= 0)
    whole = Scene(cfg).events(chunks.start_s(12), clock_s)
    motors = 3 * 3  # encoder A, B and beam-break of each motor
    for sig in range(motors):
        mine, theirs = t[index == sig], whole.t_s[whole.index == sig]
        n = min(len(mine), len(theirs)) - 2  # one scene leaves out the edges at its very end
        assert n >= (4 if sig >= 6 else 1000)
        np.testing.assert_allclose(mine[:n], theirs[:n], rtol=0, atol=1e-12)
        assert np.array_equal(level[index == sig][:n], whole.level[whole.index == sig][:n])
    chunked = {(round(a, 12), b, c) for a, b, c in zip(t, index, level, strict=True) if b >= motors}
    pulses = whole.index >= motors
    assert pulses.sum() > 20
    assert all(
        (round(a, 12), b, c) in chunked
        for a, b, c in zip(whole.t_s[pulses], whole.index[pulses], whole.level[pulses], strict=True)
    )


@pytest.mark.host
def test_a_photodiode_left_lit_by_a_move_is_put_out_at_the_next_chunk():
    from theodolite_hdl.rig_scene import ChunkedScene

    cfg = SceneConfig(position_mm=POSITION, lines=256)
    chunks = ChunkedScene(cfg, 1e-7, 1.0)
    chunks._lit = {20}
    t, index, level = chunks._put_out_stale(0.5, np.array([0.6]), np.array([3]), np.array([1]))
    assert (t[0], index[0], level[0]) == (0.5, 20, 0)


@pytest.mark.host
@pytest.mark.parametrize(
    "text,message",
    [
        ("t,x,y,z\n0,1000,0,0\n", "line 1: the header must be t_s,x_mm,y_mm,z_mm"),
        ("t_s,x_mm,y_mm,z_mm\n0,1000,0\n", "line 2: needs 4 finite numbers"),
        ("t_s,x_mm,y_mm,z_mm\n0,1000,0,0\n0,1100,0,0\n", "line 3: t_s must increase"),
        ("t_s,x_mm,y_mm,z_mm\n", "no rows after the header"),
    ],
    ids=["header", "short-row", "time-order", "empty"],
)
def test_a_bad_path_file_is_one_line_naming_the_line(tmp_path, text, message):
    from theodolite.dev.rig import RigError, load_path

    path = tmp_path / "path.csv"
    path.write_text(text)
    with pytest.raises(RigError, match=message):
        load_path(path)


@pytest.mark.host
def test_a_path_outside_coverage_is_refused_before_the_rig_starts(tmp_path):
    from theodolite.dev.rig import RigError, RigRequest, check_request, load_path

    path = tmp_path / "path.csv"
    path.write_text("t_s,x_mm,y_mm,z_mm\n0,1000,0,0\n2,-50,0,0\n")
    with pytest.raises(RigError, match="path at t = 2 s: .*behind the lasers"):
        check_request(RigRequest(path=load_path(path)))


@pytest.mark.host
def test_the_path_follower_interpolates_holds_and_loops():
    from theodolite_hdl.rig_bench import PathFollower, RigConfig

    table = [[0, 1000, 0, 0, 0, 0, 0], [2, 1200, 100, 0, 10, 0, 0]]
    cfg = SceneConfig()
    held = PathFollower(RigConfig(path=table), cfg)
    assert held.pose(1.0) == ((1100.0, 50.0, 0.0), (5.0, 0.0, 0.0))
    assert held.pose(5.0)[0] == (1200.0, 100.0, 0.0)
    looped = PathFollower(RigConfig(path=table, loop=True), cfg)
    assert looped.pose(3.0)[0] == (1100.0, 50.0, 0.0)
    looped.move((900.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert looped.pose(3.0)[0] == (900.0, 0.0, 0.0)


# -- the rig itself: its lifecycle first, before the shared rig runs beside it -----------


@pytest.mark.hdl
def test_killing_sim_rig_leaves_no_simulator_and_no_directory():
    proc = subprocess.Popen(
        theodolite("sim", "rig", "--lines", str(RIG_LINES)),
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        lines = [proc.stdout.readline() for _ in range(3)]
    finally:
        rig_run = _children(proc.pid)
        simulators = [c for p in rig_run for c in _children(p)]
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert [x.split(":")[0] for x in lines] == ["port", "control", "setup"], lines
    run_dir = Path(lines[2].split(": ", 1)[1].strip()).parent
    assert rig_run and simulators
    deadline = time.monotonic() + GONE_WITHIN_S
    while time.monotonic() < deadline and (
        any(_alive(p) for p in rig_run + simulators) or run_dir.exists()
    ):
        time.sleep(0.1)
    assert not any(_alive(p) for p in rig_run + simulators)
    assert not run_dir.exists()


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir() if path.exists() else []:
        out += [int(c) for c in (task / "children").read_text().split()]
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.hdl
def test_track_closes_the_loop_through_the_rig_with_log_feed_and_png(rig, tmp_path):
    from theodolite.laser.session_log import replay_log

    before = rig.stats()
    log, png = tmp_path / "session.ndjson", tmp_path / "track.png"
    args = ("--mode", "tracking", "--fixes", "6", "--log", str(log), "--png", str(png))
    proc = track(rig, *args, "--serve", "0")
    fed: list[str] = []
    line = proc.stderr.readline()
    assert line.startswith("serving fixes on "), line
    host, port = line.split()[-1].rsplit(":", 1)
    client = socket.create_connection((host, int(port)), timeout=TRACK_TIMEOUT_S)
    reader = threading.Thread(target=lambda: fed.extend(client.makefile("r")), daemon=True)
    reader.start()
    out, err = proc.communicate(timeout=TRACK_TIMEOUT_S)
    reader.join(5.0)
    client.close()
    assert proc.returncode == 0, err
    fixes = fixes_of(out)
    assert len(fixes) == 6 and all(f["status"].startswith("ok") for f in fixes), out
    assert max(error_mm(f, POSITION) for f in fixes) < 0.5
    summary = [line for line in err.splitlines() if "CRC errors" in line][-1]
    assert ", 0 CRC errors" in summary
    # the host's own commands reached the CCPU's uart_rx, and the CCPU tracks
    assert _sent(rig, before, "cmd_SET_WINDOW") >= 3 and _sent(rig, before, "cmd_SET_MODE") >= 2
    assert rig.stats()["mode"] == "tracking" and _sent(rig, before, "rx_bad_frames") == 0
    assert fed and [json.loads(x) for x in fed] == fixes[-len(fed) :]
    replayed, logged = replay_log(log, out=None)
    assert [f["position_mm"] for f in logged] == [f["position_mm"] for f in fixes]
    assert replayed.fixes == 6 and replayed.reader.stats.crc_errors == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.hdl
def test_track_in_acquisition_sends_no_windows_and_reports_a_command_the_ccpu_refused(rig):
    """A STATUS request with its CRC hit, written to the port once the session's SET_MODE is
    on its way: the CCPU refuses it and counts it, and track's summary says so."""
    import os

    from theodolite.laser.frames import CommandEncoder

    before = rig.stats()
    proc = track(rig, "--mode", "acquisition", "--fixes", "2")
    deadline = time.monotonic() + TRACK_TIMEOUT_S
    while _sent(rig, before, "cmd_SET_MODE") < 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    bad = bytearray(CommandEncoder().request_status())
    bad[-2] ^= 0x01  # the CRC's last byte (the frame ends with END)
    fd = os.open(rig.port, os.O_WRONLY | os.O_NOCTTY)
    try:
        os.write(fd, bytes(bad))
    finally:
        os.close(fd)
    out, err = proc.communicate(timeout=TRACK_TIMEOUT_S)
    assert proc.returncode == 0, err
    fixes = fixes_of(out)
    assert len(fixes) == 2 and max(error_mm(f, POSITION) for f in fixes) < 0.5
    assert _sent(rig, before, "cmd_SET_WINDOW") == 0 and _sent(rig, before, "rx_bad_frames") == 1
    assert rig.stats()["mode"] == "acquisition"
    summary, warning = err.splitlines()[-2:]
    assert "commands refused by the CCPU (1 new)" in summary, err
    assert warning.startswith("warning: the CCPU refused 1 of the host's commands"), err


@pytest.mark.hdl
def test_the_control_socket_moves_the_receiver_and_refuses_a_move_out_of_coverage(rig):
    """A jump mid-session, far out of every tracking window: the follower's probe finds the
    receiver elsewhere and the CCPU acquires it anew (docs/laser-tools.md, section 7)."""
    from theodolite.dev.rig import RigError

    target = (1150.0, -80.0, 40.0)
    with pytest.raises(RigError, match="behind the lasers"):
        rig.move((-10.0, 0.0, 0.0))
    before = rig.stats()
    try:
        proc = track(rig, "--mode", "tracking", "--fixes", "12")
        first = [json.loads(proc.stdout.readline()) for _ in range(2)]
        rig.move(target)
        assert rig.where()[0] == pytest.approx(target)
        out, err = proc.communicate(timeout=TRACK_TIMEOUT_S)
    finally:
        rig.move(POSITION)
    assert proc.returncode == 0, err
    assert max(error_mm(f, POSITION) for f in first) < 0.5
    # how many fixes the re-acquisition refuses depends on the simulation's pace: the
    # receiver must be found at the target, then kept there to the last fix
    after = fixes_of(out)  # the fixes after the two read before the move
    found = [
        i for i, f in enumerate(after) if f["status"].startswith("ok") and error_mm(f, target) < 0.5
    ]
    assert found, out
    kept = after[found[0] :]
    assert all(f["status"].startswith("ok") for f in kept[-2:]), out
    assert max(error_mm(f, target) for f in kept if f["position_mm"]) < 0.5, out
    # acquisition, tracking, the probe's two, acquisition anew, tracking
    assert _sent(rig, before, "cmd_SET_MODE") >= 6


@pytest.mark.hdl
def test_the_rig_reports_its_simulated_time(rig):
    first = rig.times()
    time.sleep(1.0)
    later = rig.times()
    assert later["sim_s"] > first["sim_s"] and later["wall_s"] > first["wall_s"]
    assert later["revs"] == pytest.approx(later["sim_s"] / later["rev_sim_s"])
    assert later["ratio"] == pytest.approx(later["sim_s"] / later["wall_s"], rel=1e-3)


@pytest.mark.hdl
@pytest.mark.slow
def test_bench_rig_tracks_50_consecutive_fixes_without_crc_errors():
    proc = subprocess.run(theodolite("bench", "rig"), capture_output=True, text=True, timeout=3600)
    assert proc.returncode == 0, proc.stderr
    figures = json.loads(proc.stdout.splitlines()[-1])
    assert figures["consecutive_tracking_fixes"] >= 50
    assert 1.0 <= figures["revs_per_fix_tracking_mean"] <= 1.2
    assert figures["crc_errors"] == 0 and figures["set_window_sent"] >= 50


@pytest.mark.hdl
@pytest.mark.slow
def test_the_receiver_follows_a_path_file(tmp_path):
    from theodolite.dev.rig import RigRequest, VirtualRig, load_path

    path = tmp_path / "path.csv"
    path.write_text("t_s,x_mm,y_mm,z_mm\n0,1000,0,0\n3,1100,100,50\n")
    with VirtualRig(RigRequest(lines=RIG_LINES, path=load_path(path))) as moving:
        proc = track(moving, "--mode", "tracking", "--fixes", "10")
        out, err = proc.communicate(timeout=TRACK_TIMEOUT_S)
        where = moving.where()[0]
    assert proc.returncode == 0, err
    xs = [f["position_mm"][0] for f in fixes_of(out) if f["status"] == "ok"]
    assert len(xs) >= 5 and xs[-1] - xs[0] > 10.0 and 1000.0 < where[0] <= 1100.0
