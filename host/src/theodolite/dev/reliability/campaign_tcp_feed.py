"""Campaign 6: the TCP feed of `laser track` (laser.feed_server.FixServer) under abuse.

Scenarios, each a case: a bare --serve PORT binds loopback only; a client that never reads
while lines are published (publish never waits, the backlog stays bounded, drops are
counted); a client that sends garbage (ignored, the others still served); clients connecting
and leaving in a loop (50 at a time, for CHURN_S; no file descriptor or thread left behind);
and the process out of file descriptors (accept fails with EMFILE: the server thread lives,
counts the refusals and serves a new client once descriptors are back).
"""

from __future__ import annotations

import os
import random
import resource
import socket
import threading
import time

from theodolite.dev.reliability.registry import CampaignResult, Case, Scale, campaign
from theodolite.laser.feed_server import CLIENT_BACKLOG_LINES, FixServer, parse_serve

WAIT_S = 30.0  # how long a check waits for the server to catch up (a loaded machine)
CHURN_CLIENTS = 50
CHURN_S = {"full": 60.0, "small": 1.0, "one": 60.0}
LINE = b'{"t":1.0,"seq":0,"position_mm":[1000.0,0.0,0.0],"status":"ok"}\n'


def _fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def _wait(predicate) -> bool:
    end = time.monotonic() + WAIT_S
    while not predicate():
        if time.monotonic() > end:
            return False
        time.sleep(0.01)
    return True


def _reads_a_line(server: FixServer) -> bool:
    """A new client connects and receives a line published after it arrived. The line is
    published again until it comes: the server may still be accepting connections queued
    before this one (after EMFILE, the clients that connected while it could not accept), and
    a client gets only the lines published once it is accepted."""
    with socket.create_connection(server.address, timeout=WAIT_S) as c:
        c.settimeout(0.2)
        end = time.monotonic() + WAIT_S
        while time.monotonic() < end:
            server.publish(LINE)
            try:
                return c.recv(4096).startswith(b"{")
            except TimeoutError:
                continue
    return False


def loopback() -> str:
    host, _ = parse_serve("0")
    with FixServer(host, 0) as server:
        bound = server.address[0]
    return "" if host == bound == "127.0.0.1" else f"bare port binds {bound}"


def never_reading(rng: random.Random) -> str:
    with FixServer() as server:
        stalled = socket.socket()
        stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        stalled.connect(server.address)
        if not _wait(lambda: server.client_count == 1):
            return "client not accepted"
        # at least a random count, then on until the kernel's socket buffers (megabytes on
        # loopback) are full and a drop must come; 1M lines is far past any buffer
        lines, least = 0, rng.randrange(5_000, 20_000)
        start = time.monotonic()
        while lines < least or (server.dropped_lines == 0 and lines < 1_000_000):
            server.publish(LINE)
            lines += 1
        took = time.monotonic() - start
        queued = server.queued_lines()
        ok = _reads_a_line(server)
        stalled.close()
        if queued > 2 * CLIENT_BACKLOG_LINES:
            return f"{queued} lines queued for a client that never reads"
        if server.dropped_lines == 0:
            return f"{lines} lines to a stalled client and no drop counted"
        if not ok:
            return "a second client was not served"
        return "" if took < WAIT_S else f"publishing took {took:.1f} s"


def garbage(rng: random.Random) -> str:
    with FixServer() as server:
        noisy = socket.create_connection(server.address, timeout=WAIT_S)
        for _ in range(50):
            noisy.sendall(rng.randbytes(rng.randrange(1, 8192)))
        ok = _reads_a_line(server)
        noisy.close()
        return "" if ok else "a client was not served while another sent garbage"


def churn(seconds: float) -> str:
    fds, threads = _fds(), threading.active_count()
    with FixServer() as server:
        end = time.monotonic() + seconds
        rounds = 0
        while time.monotonic() < end or rounds == 0:
            socks = [
                socket.create_connection(server.address, timeout=WAIT_S)
                for _ in range(CHURN_CLIENTS)
            ]
            server.publish(LINE)
            for s in socks:
                s.close()
            rounds += 1
        if not _wait(lambda: server.client_count == 0):
            return f"{server.client_count} clients still held after they left"
    if not _wait(lambda: _fds() <= fds and threading.active_count() <= threads):
        return f"fds {fds} -> {_fds()}, threads {threads} -> {threading.active_count()}"
    return ""


def out_of_fds() -> str:
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    with FixServer() as server:
        clients = [socket.socket() for _ in range(4)]  # their descriptors exist already
        filler: list[int] = []
        resource.setrlimit(
            resource.RLIMIT_NOFILE, (max(map(int, os.listdir("/proc/self/fd"))) + 16, hard)
        )
        try:
            while True:  # every descriptor left taken, so only the server's accept() fails
                try:
                    filler.append(os.dup(0))
                except OSError:
                    break
            for c in clients:
                c.settimeout(WAIT_S)
                c.connect(server.address)  # connect needs no new descriptor; accept does
            _wait(lambda: server.accept_failures > 0)
        finally:
            for fd in filler:
                os.close(fd)
            resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))
        failures = server.accept_failures
        for c in clients:
            c.close()
        if failures == 0:
            return "accept never ran out of descriptors (the case did not happen)"
        alive = server.alive
        ok = _reads_a_line(server)
        return "" if alive and ok else f"after EMFILE: thread alive {alive}, new client served {ok}"


SCENARIOS = ("loopback", "never-reading", "garbage", "churn", "out-of-fds")


@campaign("tcp-feed", number=6, title="the TCP feed of laser track")
def run(seed: int, scale: Scale) -> CampaignResult:
    result = CampaignResult()
    for case_seed in result.case_seeds(seed, scale, full=len(SCENARIOS), small=len(SCENARIOS)):
        name = SCENARIOS[case_seed % len(SCENARIOS)]
        rng = random.Random(case_seed)
        start = time.monotonic()
        if name == "never-reading":
            problem = never_reading(rng)
        elif name == "garbage":
            problem = garbage(rng)
        elif name == "churn":
            problem = churn(CHURN_S[scale])
        else:
            problem = loopback() if name == "loopback" else out_of_fds()
        result.record(
            Case(case_seed, name, problem or "ok"),
            failed=bool(problem),
            score=time.monotonic() - start,
        )
    return result
