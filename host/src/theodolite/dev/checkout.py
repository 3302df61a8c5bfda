"""Where the theodolite source checkout is: the one setting the dev layer reads.

The simulators, the demo and the benchmarks run the checkout's build outputs (the firmware ELF,
the simavr harness, the Verilog and its cocotb benches). They find the checkout from, in order:

1. `use(path)`: what `theodolite --checkout DIR` passes;
2. the environment variable THEODOLITE_CHECKOUT;
3. the checkout this package was installed from in editable mode (`pip install -e host`,
   which `make deps` does), read from the installation's own record (PEP 610 direct_url.json).

A wheel installed on a lab machine has none of these, and a command that needs the checkout
says so in one line (CheckoutMissing).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from urllib.parse import unquote, urlparse

from theodolite.errors import TheodoliteError

ENV_VAR = "THEODOLITE_CHECKOUT"
MARKERS = ("VERSION", "firmware-avr", "fpga", "sim-hdl", "protocol")  # what makes a checkout
HOW_TO_GET = (
    f"clone theodolite, run `make deps` in it, and use that .venv, or point {ENV_VAR} "
    "(or theodolite --checkout DIR) at the clone"
)

_override: Path | None = None


class CheckoutMissing(TheodoliteError):
    """A command needs the source checkout and none was found."""


@dataclass(frozen=True)
class Checkout:
    root: Path

    @property
    def firmware_dir(self) -> Path:
        return self.root / "firmware-avr"

    @property
    def firmware_elf(self) -> Path:
        return self.firmware_dir / "build" / "mona.elf"

    @property
    def virtual_board(self) -> Path:
        return self.firmware_dir / "build" / "virtual_board"

    @property
    def kernel_library(self) -> Path:
        return self.firmware_dir / "build" / "host" / "libbearing.so"

    @property
    def fpga_dir(self) -> Path:
        return self.root / "fpga"

    @property
    def sim_hdl(self) -> Path:
        return self.root / "sim-hdl"

    @property
    def protocol_dir(self) -> Path:
        return self.root / "protocol"


def use(path: Path | str | None) -> None:
    """Make `path` the checkout for this process (None: back to the environment's)."""
    global _override
    _override = Path(path) if path is not None else None


def _editable_source() -> Path | None:
    """The checkout an editable install of this package points at, if it is one."""
    try:
        text = metadata.distribution("theodolite").read_text("direct_url.json")
    except metadata.PackageNotFoundError:
        return None
    if not text:
        return None
    record = json.loads(text)
    if not record.get("dir_info", {}).get("editable"):
        return None
    url = urlparse(record.get("url", ""))
    if url.scheme != "file":
        return None
    return Path(unquote(url.path)).parent  # the install was of CHECKOUT/host


def _is_checkout(path: Path) -> bool:
    return all((path / name).exists() for name in MARKERS)


def find(needed_for: str) -> Checkout:
    """The checkout, or CheckoutMissing naming what needed it and how to get one."""
    if _override is not None:
        candidate, source = _override, "--checkout"
    elif os.environ.get(ENV_VAR):
        candidate, source = Path(os.environ[ENV_VAR]), ENV_VAR
    else:
        candidate, source = _editable_source(), "the editable install"
    if candidate is None:
        raise CheckoutMissing(f"{needed_for} runs from a theodolite source checkout: {HOW_TO_GET}")
    candidate = candidate.expanduser().resolve()
    if not _is_checkout(candidate):
        raise CheckoutMissing(
            f"{candidate} (from {source}) is not a theodolite checkout (it lacks one of "
            f"{', '.join(MARKERS)}); {needed_for} needs one: {HOW_TO_GET}"
        )
    return Checkout(candidate)
