"""Start and stop the virtual Mona board: the firmware ELF in simavr with UART0 on a pty."""

from __future__ import annotations

import selectors
import subprocess
import tempfile
from pathlib import Path

from theodolite.errors import TheodoliteError
from theodolite.paths import FIRMWARE_ELF, VIRTUAL_BOARD_BIN

BOOT_TIMEOUT_S = 10.0  # until the harness prints its port line


class SimulatorError(TheodoliteError):
    """The virtual board could not start or died."""


class VirtualBoard:
    """Context manager: `with VirtualBoard() as board: MonaClient.open(board.port)`."""

    def __init__(self, elf: Path = FIRMWARE_ELF, harness: Path = VIRTUAL_BOARD_BIN):
        for path, what in ((elf, "firmware ELF"), (harness, "simavr harness")):
            if not path.exists():
                raise SimulatorError(f"{what} {path} is missing: run make -C firmware-avr all sim")
        self.elf = elf
        self.harness = harness
        self.port: str | None = None
        self._proc: subprocess.Popen | None = None
        self._log = tempfile.TemporaryFile(mode="w+")

    def start(self) -> VirtualBoard:
        self._proc = subprocess.Popen(
            [str(self.harness), str(self.elf)],
            stdout=subprocess.PIPE,
            stderr=self._log,
            text=True,
        )
        line = self._read_port_line()
        if not line.startswith("port: "):
            self.stop()
            raise SimulatorError(f"virtual board did not start: {line.strip() or self.log()}")
        self.port = line.split(" ", 1)[1].strip()
        return self

    def _read_port_line(self) -> str:
        assert self._proc and self._proc.stdout
        sel = selectors.DefaultSelector()
        sel.register(self._proc.stdout, selectors.EVENT_READ)
        if not sel.select(BOOT_TIMEOUT_S):
            return f"no port line within {BOOT_TIMEOUT_S} s"
        return self._proc.stdout.readline()

    def log(self) -> str:
        """What simavr printed on stderr so far."""
        self._log.seek(0)
        return self._log.read()

    def alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def stop(self) -> None:
        if self._proc and self._proc.poll() is None:
            self._proc.terminate()
            try:
                self._proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()

    def __enter__(self) -> VirtualBoard:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
        self._log.close()
