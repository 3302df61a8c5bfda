"""The session log of a tracking run, and its replay through the same pipeline.

The log keeps the raw bytes as read, so replay runs the very same decoder over them (CRC
errors, resyncs and all), angles and triangulation: with the session's own setup (kept in the
log header) it reproduces the logged fixes, with another setup (say, after
calibrate-geometry) it re-analyses the session.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from theodolite.errors import TheodoliteError
from theodolite.laser.pipeline import (
    EstimatorSettings,
    FixQueue,
    FixRecord,
    Pipeline,
    TextSink,
)
from theodolite.laser.pose import PoseSettings
from theodolite.laser.setup import Setup, parse_setup

LOG_FORMAT = "theodolite.laser-log/1"
LOG_FSYNC_S = 1.0  # an interrupted session loses at most this much of its log


class LogError(TheodoliteError):
    """A session log that cannot be written, or a file that cannot be replayed."""


class SessionLog:
    """The session's raw bytes and fixes as NDJSON, written to FILE.partial, renamed on close.

    Line 1 is a header with the format and the setup text; then {"t", "rx": hex} for every
    chunk read from the port and {"t", "fix": {...}} for every fix. A crash leaves FILE.partial,
    which replay reads up to its last whole line.
    """

    def __init__(
        self, path: Path | str, setup_toml: str, source: str, estimator: str = "pose"
    ) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise LogError(
                f"{self.path} exists: choose another log name (logs are never overwritten)"
            )
        self.partial = self.path.with_name(self.path.name + ".partial")
        if self.partial.exists():
            raise LogError(
                f"{self.partial} exists: it is the log of an interrupted session (replay it "
                "with theodolite laser replay); move it away or choose another log name"
            )
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(self.partial, "x", buffering=1)
        except OSError as exc:
            raise LogError(f"cannot write log {self.partial}: {exc.strerror}") from None
        self._synced = time.monotonic()
        header = {
            "format": LOG_FORMAT,
            "source": source,
            "started": time.time(),
            "setup": setup_toml,
            "estimator": estimator,
        }
        self._write(header)

    def _write(self, record: dict[str, Any]) -> None:
        self._fh.write(json.dumps(record, separators=(",", ":")) + "\n")
        if time.monotonic() - self._synced > LOG_FSYNC_S:
            os.fsync(self._fh.fileno())
            self._synced = time.monotonic()

    def rx(self, t: float, data: bytes) -> None:
        self._write({"t": t, "rx": data.hex()})

    def fix(self, fix: FixRecord) -> None:
        self._write({"t": fix["t"], "fix": fix})

    def close(self) -> None:
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
        os.replace(self.partial, self.path)


def read_log(
    path: Path | str, fixes: list[FixRecord] | None = None
) -> tuple[dict[str, Any], Iterator[tuple[float, bytes]]]:
    """-> (header, iterator of (t, bytes)) over a session log or an interrupted .partial.

    The logged fixes are appended to `fixes` (if given) as the iterator passes them."""
    path = Path(path)
    if path.is_dir():
        raise LogError(f"{path} is a directory: give the session log file itself")
    try:
        fh = open(path, errors="strict")
        first = fh.readline()
    except OSError as exc:
        raise LogError(f"cannot read log {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        first = ""
    try:
        header = json.loads(first)
    except (json.JSONDecodeError, RecursionError):
        header = None
    if not isinstance(header, dict) or header.get("format") != LOG_FORMAT:
        fh.close()
        raise LogError(f"{path} is not a laser session log ({LOG_FORMAT})")
    if not isinstance(header.get("setup", ""), str):
        fh.close()
        raise LogError(f"{path}: the header's setup is not the text of a setup file")

    def chunks() -> Iterator[tuple[float, bytes]]:
        with fh:
            number = 1  # the header's
            try:
                for line in fh:
                    number += 1
                    if not line.endswith("\n"):
                        return  # the torn last line of an interrupted session
                    record = json.loads(line)
                    if not isinstance(record, dict):
                        raise ValueError("not a record")
                    if "rx" in record:
                        yield float(record["t"]), bytes.fromhex(record["rx"])
                    elif "fix" in record and fixes is not None:
                        fixes.append(record["fix"])
            except (ValueError, TypeError, KeyError, RecursionError):  # JSONDecodeError too
                raise LogError(
                    f"{path}:{number}: not a session log record ({{'t', 'rx': hex}} or "
                    "{'t', 'fix'}): is the log damaged?"
                ) from None

    return header, chunks()


def replay_log(
    path: Path | str,
    *,
    setup: Setup | None = None,
    out: TextSink | None = None,
    view_queue: FixQueue | None = None,
    estimator: EstimatorSettings | None = None,
    orientation: str = "known",
) -> tuple[Pipeline, list[FixRecord]]:
    """A session log through a fresh Pipeline (the log's own setup and estimator unless
    `setup` or `estimator` is given; logs from before estimators: pose) -> (the pipeline after
    the whole log, the fixes the session itself logged)."""
    logged: list[FixRecord] = []
    header, chunks = read_log(path, logged)
    if setup is None:
        setup = parse_setup(header.get("setup", ""), f"{path} (setup kept in the log)")
    if estimator is None:
        name = header.get("estimator", "pose")
        estimator = EstimatorSettings(name, pose=PoseSettings(orientation=orientation))
    pipeline = Pipeline(setup, out=out, view_queue=view_queue, estimator=estimator)
    pipeline.feed_all(chunks)
    return pipeline, logged
