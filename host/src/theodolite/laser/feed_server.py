"""The TCP feed of a tracking session: NDJSON fix lines to any number of clients.

FixServer runs its own selector thread. publish() only appends the line to each client's
bounded queue and wakes the thread, so a client that does not read loses its oldest lines
(counted), never the reader's time. Clients are line-oriented: connect, read lines; what a
client sends is read and thrown away. When the process runs out of file descriptors, accept
fails: the server stops listening for ACCEPT_BACKOFF_S (counting the refusal) and carries on
serving the clients it has; the thread never dies of it.
"""

from __future__ import annotations

import errno
import selectors
import socket
import threading
import time
from collections import deque

from theodolite.errors import TheodoliteError

CLIENT_BACKLOG_LINES = 256  # per TCP client; older lines are dropped for a slow client
LOOPBACK = "127.0.0.1"  # a bare --serve PORT binds here only
SELECT_TIMEOUT_S = 0.5  # how often the server thread looks at its stop flag when idle
CLOSE_JOIN_S = 2.0  # how long close() waits for the server thread
ACCEPT_BACKOFF_S = 1.0  # out of file descriptors: how long before the server accepts again
CLIENT_RECV_BYTES = 4096  # what a client sent is read in pieces this size and dropped
# accept() failures that mean "not now" rather than "this listener is broken"
_ACCEPT_LATER = {errno.EMFILE, errno.ENFILE, errno.ENOBUFS, errno.ENOMEM}


class FeedError(TheodoliteError):
    """A TCP feed that cannot be set up."""


def parse_serve(text: str) -> tuple[str, int]:
    """'PORT' or 'HOST:PORT' -> (host, port); a bare port binds to loopback only."""
    host, _, port = text.rpartition(":")
    host = host.strip("[]") or LOOPBACK
    try:
        number = int(port)
    except ValueError:
        number = -1
    if not 0 <= number <= 65535:
        raise FeedError(f"--serve takes PORT or HOST:PORT, got {text!r}")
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
        self.address: tuple[str, int] = self._listener.getsockname()[:2]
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
        self.accept_failures = 0  # connections refused for want of file descriptors
        self._accept_paused_until: float | None = None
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

    @property
    def alive(self) -> bool:
        """The server thread is running (it must until close())."""
        return self._thread.is_alive()

    def queued_lines(self) -> int:
        """Lines waiting for clients, all clients together (bounded by the backlog)."""
        with self._lock:
            return sum(len(c.lines) + c.pending.count(b"\n") for c in self._clients.values())

    def __enter__(self) -> FixServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def summary(self) -> str:
        """One line for the end of a session."""
        return (
            f"feed: {self.clients_served} clients served, {self.dropped_lines} lines dropped "
            f"for slow clients, {self.accept_failures} connections refused (no file descriptors)"
        )

    def _loop(self) -> None:
        while not self._stop.is_set():
            self._resume_accepting()
            with self._lock:
                for client in self._clients.values():
                    want = selectors.EVENT_READ
                    if client.pending or client.lines:
                        want |= selectors.EVENT_WRITE
                    self._sel.modify(client.sock, want)
            for key, events in self._sel.select(timeout=SELECT_TIMEOUT_S):
                if key.fileobj is self._listener:
                    self._accept()
                elif key.fileobj is self._wake_r:
                    try:
                        while self._wake_r.recv(4096):
                            pass
                    except BlockingIOError:
                        pass
                elif isinstance(key.fileobj, socket.socket):
                    self._service(key.fileobj, events)

    def _accept(self) -> None:
        try:
            sock, _ = self._listener.accept()
        except BlockingIOError:
            return
        except OSError as exc:
            if exc.errno in _ACCEPT_LATER:  # the listener stays readable: stop asking for now
                self.accept_failures += 1
                self._sel.unregister(self._listener)
                self._accept_paused_until = time.monotonic() + ACCEPT_BACKOFF_S
            return  # ECONNABORTED and the like: that client is gone already
        try:
            sock.setblocking(False)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        except OSError:  # reset before we got to it
            sock.close()
            return
        with self._lock:
            self._clients[sock] = _Client(sock)
            self.clients_served += 1
        self._sel.register(sock, selectors.EVENT_READ)

    def _resume_accepting(self) -> None:
        if self._accept_paused_until is not None and time.monotonic() >= self._accept_paused_until:
            self._accept_paused_until = None
            self._sel.register(self._listener, selectors.EVENT_READ)

    def _service(self, sock: socket.socket, events: int) -> None:
        with self._lock:
            client = self._clients.get(sock)
        if client is None:
            return
        try:
            if events & selectors.EVENT_READ and not sock.recv(CLIENT_RECV_BYTES):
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

    def _drop(self, sock: socket.socket) -> None:
        with self._lock:
            self._clients.pop(sock, None)
        self._sel.unregister(sock)
        sock.close()

    def close(self) -> None:
        self._stop.set()
        self.publish(b"")
        self._thread.join(timeout=CLOSE_JOIN_S)
        for sock in list(self._clients):
            self._drop(sock)
        self._sel.close()
        for s in (self._listener, self._wake_r, self._wake_w):
            s.close()


def serve(text: str) -> FixServer:
    """A FixServer on --serve's '[HOST:]PORT', or a FeedError saying why it cannot listen."""
    host, number = parse_serve(text)
    try:
        return FixServer(host, number)
    except OSError as exc:
        raise FeedError(f"cannot serve on {host}:{number}: {exc.strerror}") from None
