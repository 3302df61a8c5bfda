"""A misbehaving Mona board on a real pty, for the host campaigns.

The host opens the pty's slave end with pyserial exactly as it opens a robot; this side holds
the master and answers with the protocol's own encoders, the way a board that is broken in
one chosen way would: silent, garbage, another protocol version, values no firmware sends,
a stream of BEARING frames while replies are lost, or gone in the middle of a command (the
master closed, so the host's next read or write fails as an unplugged USB adapter does).
The real firmware runs in the virtual board (theodolite.dev.board); this is for the faults
the firmware cannot be made to produce.
"""

from __future__ import annotations

import fcntl
import os
import random
import select
import threading
import tty
from dataclasses import dataclass

from theodolite.protocol import messages
from theodolite.protocol.mona_spec import PROTOCOL
from theodolite.protocol.slip import FrameDecoder, encode_frame

POLL_S = 0.02  # how often the device thread looks at its stop flag
STREAM_EVERY_S = 0.005  # "stream": a BEARING frame this often, whatever the host asks
BEHAVIOURS = (
    "ok",  # answers every request as the firmware would
    "silent",  # reads and never answers
    "garbage",  # answers every request with random bytes
    "wrong-version",  # PING says protocol major + 1
    "wrong-schema",  # PING's schema hash differs
    "bad-enum",  # INFO and GET_WEIGHTS carry enum values the protocol lacks
    "bad-counts",  # READ_RAW and BEARING carry intensities of 65535
    "stream",  # replies lost, BEARING frames streamed without end
    "vanish",  # closes its end on the request named by `vanish_on`
    "stall",  # answers until the request named by `vanish_on`, then never again
    "busy",  # another program holds the port (flock, as pyserial's exclusive open takes)
)


def _fields(name: str, **override) -> dict:
    """Plausible to_host fields of `name` (zeros, versions and hash of this protocol)."""
    msg = next(m for m in PROTOCOL.messages if m.name == name)
    assert msg.to_host is not None
    fields: dict = {f.name: (0,) * f.count if f.count > 1 else 0 for f in msg.to_host.fields}
    defaults = {
        "proto_major": PROTOCOL.major,
        "proto_minor": PROTOCOL.minor,
        "fw_major": 1,
        "schema_hash": PROTOCOL.schema_hash,
        "weight_status": 1,
        "weight_seq": 3,
        "samples": 4,
        "set_us": 3328,
        "s": (100,) * 8,
        "eta": (1.0,) * 8,
        "lam": (1.0,) * 8,
        "signal": 500,
        "active": 3,
    }
    fields.update({k: v for k, v in defaults.items() if k in fields})
    fields.update({k: v for k, v in override.items() if k in fields})
    return fields


@dataclass
class DeviceLog:
    requests: list[str]  # the names of the requests it received, in order
    vanished: bool = False


class PtyDevice:
    """A pty with a scripted board behind it; `port` is the path for --port."""

    def __init__(self, behaviour: str = "ok", vanish_on: str = "", seed: int = 0) -> None:
        if behaviour not in BEHAVIOURS:
            raise ValueError(f"behaviour {behaviour!r} is not one of {BEHAVIOURS}")
        self.behaviour = behaviour
        self.vanish_on = vanish_on
        self._rng = random.Random(seed)
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._holder: int | None = None
        if behaviour == "busy":
            self._holder = os.open(self.port, os.O_RDWR | os.O_NOCTTY)
            fcntl.flock(self._holder, fcntl.LOCK_EX | fcntl.LOCK_NB)
        self.log = DeviceLog([])
        self._decoder = FrameDecoder(PROTOCOL.max_payload)
        self._weights: dict = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="pty-device", daemon=True)

    def __enter__(self) -> PtyDevice:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        self._close_master()
        for fd in (self._slave, self._holder):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._slave = self._holder = None  # type: ignore[assignment]

    def _close_master(self) -> None:
        if self._master is not None:
            os.close(self._master)
            self._master = None  # type: ignore[assignment]

    def _vanish(self) -> None:
        """Both ends go, as when the adapter is unplugged: the host's fd then fails (EIO)."""
        self.log.vanished = True
        self._close_master()
        self._stop.set()

    def _send(self, data: bytes) -> None:
        if self._master is not None:
            try:
                os.write(self._master, data)
            except OSError:
                pass

    def _run(self) -> None:
        while not self._stop.is_set() and self._master is not None:
            wait = STREAM_EVERY_S if self.behaviour == "stream" else POLL_S
            ready, _, _ = select.select([self._master], [], [], wait)
            if self.behaviour == "stream" and self.log.requests:
                self._send(self._frame("BEARING", 0, s=(100,) * 8))
            if not ready:
                continue
            try:
                data = os.read(self._master, 4096)
            except OSError:
                return  # the host closed its end
            for event in self._decoder.feed(data):
                if isinstance(event, bytes):
                    self._answer(event)
                if self._master is None:
                    return

    def _frame(self, name: str, seq: int, **override) -> bytes:
        payload = messages.encode(PROTOCOL, name, "to_host", seq, **_fields(name, **override))
        return encode_frame(payload)

    def _answer(self, payload: bytes) -> None:
        try:
            req = messages.decode(PROTOCOL, payload, "to_device")
        except messages.MessageError:
            return
        self.log.requests.append(req.name)
        b = self.behaviour
        if b == "vanish" and req.name == self.vanish_on:
            if req.name == "SET_WEIGHTS":  # the commit happened, the reply is lost with the board
                self._weights = dict(req.fields)
            self._vanish()
            return
        if b == "stall" and req.name == self.vanish_on:
            self.behaviour = b = "silent"
        if b in ("silent", "stream", "busy"):
            return
        if b == "garbage":
            self._send(bytes(self._rng.randrange(256) for _ in range(self._rng.randrange(1, 64))))
            return
        override: dict = {}
        if b == "wrong-version" and req.name in ("PING", "INFO"):
            override["proto_major"] = PROTOCOL.major + 1
        if b == "wrong-schema" and req.name in ("PING", "INFO"):
            override["schema_hash"] = PROTOCOL.schema_hash ^ 0x5A5A
        if b == "bad-enum":
            override.update(weight_status=7, window=9, emit=5, status=4)
        if b == "bad-counts":
            override.update(s=(65535,) * 8)
        if req.name == "SET_WEIGHTS":  # stored as the firmware does, in Q2.14
            q = {k: tuple(round(v * 16384) / 16384 for v in req.fields[k]) for k in ("eta", "lam")}
            self._weights = {**req.fields, **q}
        if req.name in ("GET_WEIGHTS",) and self._weights:
            override = {**self._weights, **override}
        if req.name in ("READ_RAW", "STREAM"):
            override.setdefault("sets", req.fields.get("sets", 0))
        if req.name == "EMIT":
            override["mode"] = req.fields["mode"]
        self._send(self._frame(req.name, req.seq, **override))
