"""`theodolite examples`: where the example files that ship inside the package are."""

from __future__ import annotations

from pathlib import Path

from theodolite import examples
from theodolite.cli import add_command
from theodolite.errors import TheodoliteError
from theodolite.fileio import atomic_write_bytes, check_output_dir


def _examples(args) -> int:
    files = examples.files()
    if args.copy is None:
        for path in files:
            print(f"{path}  {examples.describe(path.name)}")
        return 0
    target = Path(args.copy)
    check_output_dir(target)
    for path in files:
        dest = target / path.name
        if dest.exists():
            raise TheodoliteError(f"{dest} exists: copy into an empty or new folder")
    for path in files:
        atomic_write_bytes(target / path.name, path.read_bytes())
        print(f"copied {target / path.name}")
    return 0


def register(subparsers) -> None:
    p = add_command(
        subparsers,
        "list",
        help="list the example dataset, weights, setup and session recording (or copy them)",
        description="Print the path and a line about each example file shipped in the "
        "package: a Mona calibration dataset, a laser setup and a recorded CCPU session, "
        "ready for `bearing calibrate`, `bearing evaluate` and `laser replay`.",
    )
    p.add_argument("--copy", metavar="DIR", help="copy them into DIR instead")
    p.set_defaults(handler=_examples)
