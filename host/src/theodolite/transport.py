"""Serial links over any pyserial URL or device path (/dev/ttyACM0, a pty, loop://).

SerialPort is the one place that opens pyserial: it opens (or says which port to check),
reads what has arrived, writes and closes. SerialTransport adds framing on top: it sends
payloads and returns payloads, and tells "no data", "stream stopped" and "partial frame" apart
when a reply does not come. The laser tracker reads raw bytes from a SerialPort directly.
"""

from __future__ import annotations

import sys
import termios
import time
from collections.abc import Callable

import serial

from theodolite.errors import DeviceFailure, TheodoliteError
from theodolite.protocol.slip import FrameDecoder, FrameError, encode_frame

DEFAULT_BAUD = 115200
REPLY_TIMEOUT_S = 2.0  # the firmware answers within ms; simavr on a loaded machine can lag by 1 s
READ_CHUNK_TIMEOUT_S = 0.02  # pyserial read granularity while waiting for a reply

Trace = Callable[[str, bytes], None]  # (">" or "<", the bytes written or read)
# What pyserial raises when the device goes away under it: termios.error from tcdrain and
# tcsetattr is no OSError.
LINK_ERRORS = (serial.SerialException, OSError, termios.error)


class TransportError(DeviceFailure):
    """The serial link failed: cannot open, no reply, or a corrupted reply."""


class PortVanished(TransportError):
    """The port stopped working while open: the device was unplugged, reset or killed."""


class NoReply(TransportError):
    """Nothing, or only part of a frame, arrived within the timeout."""


class CorruptFrame(TransportError):
    """A frame arrived but the decoder rejected it."""

    def __init__(self, port: str, error: FrameError):
        super().__init__(f"corrupted frame from {port}: {error.code} after {error.length} bytes")
        self.error = error


class SerialPort:
    """One open serial port, raw bytes in and out.

    read() waits at most `timeout` seconds for the first byte, then returns everything that
    has arrived, so a reader loop sees each chunk the moment it lands and notices a stop
    request within `timeout`.
    """

    def __init__(
        self, url: str, baud: int = DEFAULT_BAUD, timeout: float = READ_CHUNK_TIMEOUT_S
    ) -> None:
        self.url = url
        self.baud = baud
        if not isinstance(baud, int) or baud <= 0:
            raise TheodoliteError(f"the baud rate must be a positive number, got {baud}")
        try:
            # exclusive: a second program on the same port is refused (flock), not left to
            # steal half the replies
            self._serial = serial.serial_for_url(
                url, baudrate=baud, timeout=timeout, exclusive=True
            )
        except (*LINK_ERRORS, ValueError) as exc:
            reason = _reason(exc)
            hint = "check the port name"
            if "exclusively lock" in reason:
                reason, hint = "another program has it open", "close that program (or its tab)"
            raise TransportError(f"cannot open {url}: {reason}: {hint}") from None

    def read(self) -> bytes:
        """The bytes that arrived (b"" when none did within the timeout)."""
        try:
            data: bytes = self._serial.read(max(1, self._serial.in_waiting))
        except LINK_ERRORS as exc:
            raise PortVanished(f"reading {self.url} failed: {_reason(exc)}{_GONE}") from None
        return data

    def write(self, data: bytes) -> None:
        try:
            self._serial.write(data)
            self._serial.flush()
        except LINK_ERRORS as exc:
            raise PortVanished(f"writing to {self.url} failed: {_reason(exc)}{_GONE}") from None

    def close(self) -> None:
        try:
            self._serial.close()
        except LINK_ERRORS:
            pass  # a port that vanished is closed as far as anyone can tell

    def __enter__(self) -> SerialPort:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_GONE = ": was the device unplugged or reset? check it and the cable, then try again"


def _reason(exc: BaseException) -> str:
    """pyserial's message, or errno's text, on one line."""
    if isinstance(exc, termios.error) and len(exc.args) == 2:
        return str(exc.args[1])
    text = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
    return " ".join(str(text).split())


class SerialTransport:
    """Send and receive framed payloads on one serial port."""

    def __init__(
        self,
        port: str,
        max_payload: int,
        baud: int = DEFAULT_BAUD,
        trace: Trace | None = None,
    ):
        self.port = port
        self.baud = baud
        self._trace = trace
        self._serial = SerialPort(port, baud, READ_CHUNK_TIMEOUT_S)
        self._decoder = FrameDecoder(max_payload)
        self._ready: list[bytes | FrameError] = []

    def close(self) -> None:
        self._serial.close()

    def __enter__(self) -> SerialTransport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def send(self, payload: bytes) -> None:
        self.write_raw(encode_frame(payload))

    def write_raw(self, data: bytes) -> None:
        """Bytes as they are, unframed (line tests, fault injection)."""
        if self._trace:
            self._trace(">", data)
        self._serial.write(data)

    def receive(self, timeout: float = REPLY_TIMEOUT_S) -> bytes:
        """Next valid payload; raises NoReply or CorruptFrame."""
        deadline = time.monotonic() + timeout
        received_any = False
        while True:
            if self._ready:
                event = self._ready.pop(0)
                if isinstance(event, FrameError):
                    raise CorruptFrame(self.port, event)
                return event
            if time.monotonic() >= deadline:
                break
            chunk = self._serial.read()
            if chunk:
                received_any = True
                if self._trace:
                    self._trace("<", chunk)
                self._ready.extend(self._decoder.feed(chunk))
        if self._decoder.pending:
            raise NoReply(
                f"partial frame ({self._decoder.pending} bytes) from {self.port} within "
                f"{timeout:.3g} s: is the baud rate {self.baud}?"
            )
        if received_any:
            raise NoReply(f"stream from {self.port} stopped before a whole frame arrived")
        raise NoReply(
            f"no reply from {self.port} within {timeout:.3g} s: is the firmware running at "
            f"{self.baud} baud?"
        )


def hexdump_trace(direction: str, data: bytes) -> None:
    """A --trace sink: one line per chunk on stderr."""
    print(f"{direction} {data.hex(' ')}", file=sys.stderr)
