"""Replay a tracking session's log through the same pipeline as `track`.

The log holds the bytes exactly as they were read, so replay re-runs frame decoding (CRC
errors and resyncs included), angles and triangulation; with the session's own setup (kept in
the log header) it reproduces the logged fixes, and with another setup (say, after
calibrate-geometry) it re-analyses the session.
"""

from __future__ import annotations

from pathlib import Path

from theodolite.laser.setup import parse_setup
from theodolite.laser.track import Pipeline, read_log


def replay_log(path: Path | str, *, setup=None, out=None, view_queue=None):
    """-> (pipeline after the whole log, fixes the session itself logged)."""
    logged: list = []
    header, chunks = read_log(path, logged)
    if setup is None:
        setup = parse_setup(header.get("setup", ""), f"{path} (setup kept in the log)")
    pipeline = Pipeline(setup, out=out, view_queue=view_queue)
    for t, data in chunks:
        pipeline.feed(t, data)
    return pipeline, logged
