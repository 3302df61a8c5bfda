"""Files in and out, the same way for every command (GUIDE section 2).

Writes are atomic (a reader never sees a half-written file) and honour the umask like any
other program's files. Inputs are read through read_text / load_json, and outputs checked up
front with check_output_path, so that a missing, binary or deeply nested file, or an output
that is a directory, unwritable or one of the inputs, is a one-line error naming the file
and what to do, never a traceback or a clobbered input.
"""

from __future__ import annotations

import contextlib
import json
import os
import stat
import tempfile
from pathlib import Path
from typing import Any

from theodolite.errors import TheodoliteError

NEW_FILE_MODE = 0o666  # what open() asks for; the umask takes its bits away


class OutputError(TheodoliteError):
    """An output path that cannot be written, or that would overwrite an input."""


class InputError(TheodoliteError):
    """An input file that cannot be read as what it should be."""


def _umask() -> int:
    """The process's umask, read without changing it where /proc allows."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0o022)  # elsewhere: set and restore (the only portable way to read it)
    os.umask(mask)
    return mask


def _mode_for(path: Path) -> int:
    """An existing file keeps its mode; a new one gets what the umask allows."""
    try:
        return stat.S_IMODE(path.stat().st_mode)
    except OSError:
        return NEW_FILE_MODE & ~_umask()


def _cannot_write(path: Path, exc: OSError) -> OutputError:
    if isinstance(exc, IsADirectoryError) or path.is_dir():
        return OutputError(f"cannot write {path}: it is a directory: give a file name")
    reason = exc.strerror or str(exc)
    return OutputError(f"cannot write {path}: {reason}: choose a writable path")


def atomic_write_bytes(path: Path | str, data: bytes) -> None:
    """Write data to a temporary file beside path, fsync it, then rename it over path.

    Missing parent folders are created. Failure leaves path as it was and no temporary file,
    and is an OutputError naming the path."""
    path = Path(path)
    try:
        if path.is_dir():
            raise IsADirectoryError(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise _cannot_write(path, exc) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            os.fchmod(fh.fileno(), _mode_for(path))  # mkstemp's 0600 is for the temporary name
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:  # Ctrl-C included: no temporary file is left behind
        with contextlib.suppress(FileNotFoundError):  # gone if it was renamed already
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise _cannot_write(path, exc) from None
        raise


def atomic_write_text(path: Path | str, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def check_output_path(output: Path | str | None, *inputs: Path | str | None) -> None:
    """Refuse, before any work, an output that is one of `inputs` (or the same file under
    another name), an existing directory, or one under a path that is not a directory."""
    if output is None:
        return
    out = Path(output)
    for given in inputs:
        if given is None:
            continue
        src = Path(given)
        if _same_file(out, src) or out.resolve() == src.resolve():
            raise OutputError(
                f"the output {out} is also an input: write it somewhere else "
                "(the input would be lost)"
            )
    if out.is_dir():
        raise OutputError(f"cannot write {out}: it is a directory: give a file name")
    for parent in out.resolve().parents:  # the nearest that exists must be a writable folder
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"cannot write {out}: {parent} is not a directory")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise OutputError(
                    f"cannot write {out}: {parent} is not writable: choose a writable path"
                )
            break


def check_output_dir(folder: Path | str | None) -> None:
    """Refuse, before any work, an output folder that is a file or cannot be created."""
    if folder is None:
        return
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out} exists and is not a directory: give a folder for the output")
    missing = []  # the folders a writer would create, made and removed again as a trial
    while not out.exists():
        missing.append(out)
        out = out.parent
    try:
        for made in reversed(missing):
            made.mkdir()
    except OSError as exc:
        raise _cannot_write(Path(folder), exc) from None
    finally:
        for made in missing:
            if made.is_dir():
                made.rmdir()
    if not os.access(out, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write into {out}: not writable: choose a writable folder")


def read_text(path: Path | str, what: str, error: type[TheodoliteError] = InputError) -> str:
    """The text of the `what` file at path, or `error` saying why it cannot be read."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except IsADirectoryError:
        raise error(f"cannot read {what} file {path}: it is a directory") from None
    except OSError as exc:
        raise error(f"cannot read {what} file {path}: {exc.strerror or exc}") from None
    try:
        return data.decode()
    except UnicodeDecodeError as exc:
        raise error(
            f"cannot read {what} file {path}: not text (byte 0x{data[exc.start]:02X} at "
            f"offset {exc.start} is not UTF-8)"
        ) from None


def parse_json(text: str, where: str, error: type[TheodoliteError] = InputError) -> Any:
    """JSON text -> value, or `error` with the line; nesting too deep to parse is an error too."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"{where}: not JSON ({exc.msg} at line {exc.lineno})") from None
    except RecursionError:
        raise error(f"{where}: JSON nested too deeply to be read") from None


def load_json(path: Path | str, what: str, error: type[TheodoliteError] = InputError) -> Any:
    """read_text then parse_json: the parsed `what` file, or `error`."""
    return parse_json(read_text(path, what, error), str(path), error)
