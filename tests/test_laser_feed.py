"""Track plumbing: the TCP feed (loopback, slow clients), the session log, the live view."""

from __future__ import annotations

import json
import queue
import socket
import threading
import time

import pytest

from theodolite.laser.feed_server import CLIENT_BACKLOG_LINES, FeedError, FixServer, parse_serve
from theodolite.laser.live_plot import LiveView
from theodolite.laser.session_log import LogError, SessionLog, read_log

pytestmark = pytest.mark.host

DEADLINE_S = 10.0


def wait_for(predicate, what):
    end = time.monotonic() + DEADLINE_S
    while not predicate():
        if time.monotonic() > end:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.01)


def read_lines(sock, count):
    buf = b""
    sock.settimeout(DEADLINE_S)
    while buf.count(b"\n") < count:
        chunk = sock.recv(65536)
        if not chunk:
            break
        buf += chunk
    return buf.splitlines()


def test_parse_serve_defaults_to_loopback():
    assert parse_serve("5555") == ("127.0.0.1", 5555)
    assert parse_serve("0.0.0.0:80") == ("0.0.0.0", 80)
    with pytest.raises(FeedError, match="PORT or HOST:PORT"):
        parse_serve("localhost:http")


def test_server_streams_lines_to_every_client_in_order():
    server = FixServer("127.0.0.1", 0)
    try:
        a = socket.create_connection(server.address, timeout=DEADLINE_S)
        b = socket.create_connection(server.address, timeout=DEADLINE_S)
        wait_for(lambda: server.client_count == 2, "two clients")
        for i in range(50):
            server.publish(json.dumps({"seq": i}).encode() + b"\n")
        for sock in (a, b):
            got = [json.loads(line)["seq"] for line in read_lines(sock, 50)]
            assert got == list(range(50))
            sock.close()
        wait_for(lambda: server.client_count == 0, "clients to hang up")
    finally:
        server.close()


def test_a_client_that_never_reads_does_not_stall_publish_and_loses_only_old_lines():
    server = FixServer("127.0.0.1", 0)
    try:
        stalled = socket.socket()
        stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        stalled.connect(server.address)
        fast = socket.create_connection(server.address, timeout=DEADLINE_S)
        wait_for(lambda: server.client_count == 2, "two clients")
        received = []
        lock = threading.Lock()

        def reader():
            buf = b""
            while len(received) < 3000 and (chunk := fast.recv(65536)):
                *lines, buf = (buf + chunk).split(b"\n")
                with lock:
                    received.extend(int(line[:8]) for line in lines)

        threading.Thread(target=reader, daemon=True).start()

        def publish_all():
            for batch in range(30):  # batches smaller than the backlog: fast keeps up
                for i in range(100 * batch, 100 * batch + 100):
                    server.publish(b"%08d" % i + b"x" * 1000 + b"\n")
                wait_for(lambda b=batch: len(received) >= 100 * b + 100, "the fast client")

        publisher = threading.Thread(target=publish_all)
        publisher.start()
        publisher.join(timeout=3 * DEADLINE_S)
        assert not publisher.is_alive(), "publish blocked on a client that does not read"
        assert received == list(range(3000))
        assert 0 < server.dropped_lines <= 3000 - CLIENT_BACKLOG_LINES
        stalled.close()
        fast.close()
    finally:
        server.close()


def test_session_log_is_partial_until_closed_and_replayable(tmp_path):
    path = tmp_path / "s.ndjson"
    log = SessionLog(path, "setup text", "sim")
    log.rx(1.5, b"\xc0\x01\x02")
    log.fix({"t": 1.6, "seq": 0, "position_mm": [1, 2, 3]})
    assert not path.exists() and (tmp_path / "s.ndjson.partial").exists()
    header, chunks = read_log(tmp_path / "s.ndjson.partial")  # a crashed session is readable
    assert header["setup"] == "setup text" and list(chunks) == [(1.5, b"\xc0\x01\x02")]
    log.close()
    assert path.exists() and not (tmp_path / "s.ndjson.partial").exists()
    with pytest.raises(LogError, match="exists"):
        SessionLog(path, "", "sim")


def test_torn_last_line_is_ignored_and_foreign_files_refused(tmp_path):
    path = tmp_path / "s.ndjson"
    log = SessionLog(path, "", "sim")
    log.rx(1.0, b"ab")
    log.close()
    with open(path, "a") as fh:
        fh.write('{"t": 2.0, "rx": "61')
    assert list(read_log(path)[1]) == [(1.0, b"ab")]
    (tmp_path / "other.txt").write_text("hello\n")
    with pytest.raises(LogError, match="not a laser session log"):
        read_log(tmp_path / "other.txt")


def test_live_view_draws_trace_and_saves_png(tmp_path):
    view = LiveView((100, -500, -500), (1500, 500, 500), 400.0, interactive=False)
    fixes = queue.Queue()
    for i in range(20):
        fixes.put({"seq": i, "position_mm": [500 + 10 * i, 0, 5 * i], "std_mm": [0.1, 0.1, 0.2]})
    view.drain(fixes)
    assert view.fixes == 20 and len(view.trace) == 20
    assert "fix 19" in view._title.get_text()
    view.save_png(tmp_path / "v.png")
    view.close()
    assert (tmp_path / "v.png").read_bytes()[:4] == b"\x89PNG"


def test_serve_on_a_taken_port_says_so_in_one_line():
    from theodolite.laser.feed_server import serve

    taken = FixServer("127.0.0.1", 0)
    try:
        with pytest.raises(FeedError, match=r"cannot serve on 127\.0\.0\.1:\d+: "):
            serve(f"{taken.address[1]}")
    finally:
        taken.close()
