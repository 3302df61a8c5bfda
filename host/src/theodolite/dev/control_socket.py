"""The control socket of a simulator the dev tools start (the virtual board, the virtual rig):
one command a line, answered by a line "ok [value]" or by the reason it was refused."""

from __future__ import annotations

import socket
from typing import TextIO

from theodolite.errors import TheodoliteError


def command(
    sock: socket.socket, reader: TextIO, line: str, error: type[TheodoliteError], device: str
) -> str:
    """Send one command line; returns the value after "ok" (may be empty). A failed socket or
    a refusal raises `error`, naming the command and `device` (e.g. "the rig")."""
    name = line.split()[0]
    try:
        sock.sendall(line.encode() + b"\n")
        reply = reader.readline()
    except OSError as exc:
        raise error(f"control socket failed on {name!r}: {exc}") from None
    if not reply.startswith("ok"):
        raise error(f"{device} refused {name!r}: {reply.strip() or 'no reply'}")
    return reply[2:].strip()
