"""The serial reader loop: one thread owns the port and hands every chunk to the pipeline the
moment it arrives, stamped with the host's UNIX time."""

from __future__ import annotations

import threading
import time

from theodolite.errors import TheodoliteError
from theodolite.laser.pipeline import Pipeline
from theodolite.transport import SerialPort

READ_TIMEOUT_S = 0.05  # pyserial read granularity: how fast the reader notices a stop request


class PortReader:
    """Reads `port` into `pipeline` on its own thread until stopped, until `max_fixes` fixes,
    or until the port fails (then `error` says why; the caller reports it)."""

    def __init__(self, port: SerialPort, pipeline: Pipeline, max_fixes: int | None = None) -> None:
        self.port = port
        self.pipeline = pipeline
        self.max_fixes = max_fixes
        self.stopped = threading.Event()  # set by stop(), or by the loop when it ends
        self.error: str | None = None
        self._thread = threading.Thread(target=self.run, name="port-reader", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self.stopped.set()

    def join(self, timeout: float | None = None) -> None:
        self._thread.join(timeout)

    def run(self) -> None:
        """The loop itself (start() runs it on the reader thread)."""
        try:
            while not self.stopped.is_set():
                data = self.port.read()
                if data:
                    self.pipeline.feed(time.time(), data)
                    if self.max_fixes is not None and self.pipeline.fixes >= self.max_fixes:
                        break
        except TheodoliteError as exc:  # the port failed (reading, or the follower writing)
            self.error = str(exc)
        except OSError as exc:  # a consumer failed: the log's disk, a closed stdout
            self.error = f"reading {self.port.url} failed: {exc}"
        finally:
            self.stopped.set()


def open_port(url: str, baud: int) -> SerialPort:
    """The CCPU's port, read in READ_TIMEOUT_S steps."""
    return SerialPort(url, baud, READ_TIMEOUT_S)
