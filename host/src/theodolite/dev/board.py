"""The virtual Mona board: the firmware ELF in simavr with UART0 on a pty and a live IR scene.

`firmware-avr/build/virtual_board` runs the ELF; this class starts it, reads its
`port: /dev/pts/N` line, and drives its control socket (docs/firmware-avr.md, "Virtual
board"): the neighbour's millivolts at ADC0..ADC7 for emitter on and off (the neighbour
modulates at 500 Hz), ambient, noise, resets and cycle counts. The IR physics comes from
`theodolite.bearing.scene`; raw per-channel counts can be injected instead.
"""

from __future__ import annotations

import math
import os
import selectors
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from theodolite.dev import checkout, control_socket
from theodolite.errors import TheodoliteError

BOOT_TIMEOUT_S = 10.0  # until the harness prints its port line
# Debian's arduino-core-avr: the Arduino Mega 2560 STK500v2 ("wiring") bootloader, built
BOOTLOADER_HEX = Path(
    "/usr/share/arduino/hardware/arduino/avr/bootloaders/stk500v2/stk500boot_v2_mega2560.hex"
)
MCU_HZ = 16_000_000  # the harness's ATmega2560 clock
BOOTLOADER_WAIT_S = 0.83  # from reset until the bootloader starts the application
CONTROL_TIMEOUT_S = 5.0  # one control command and its reply
VREF_MV = 5000.0  # the harness's AVcc; simavr converts with floor(mv * 1023 / VREF)
ADC_SCALE = 1023
CHANNELS = 8
TEMP_PREFIX = "mona-board-"  # each board's temporary folder (EEPROM, control socket)
OWNER_FILE = "owner.pid"  # in that folder: the process that created it


class SimulatorError(TheodoliteError):
    """The virtual board could not start, died, or refused a control command."""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's process
    return True


def remove_orphaned_folders() -> list[Path]:
    """Remove the temporary folders of boards whose owner died without cleaning up (killed
    by SIGKILL: no Python cleanup runs; the harness itself exits once orphaned)."""
    removed = []
    for folder in Path(tempfile.gettempdir()).glob(TEMP_PREFIX + "*"):
        try:
            pid = int((folder / OWNER_FILE).read_text())
        except (OSError, ValueError):
            continue  # not a board's, or one being created right now
        if not _alive(pid):
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed


def counts_to_mv(counts) -> np.ndarray:
    """The smallest whole millivolts that simavr converts to exactly these counts."""
    c = np.clip(np.asarray(counts, dtype=np.int64), 0, ADC_SCALE)
    return -((-c * int(VREF_MV)) // ADC_SCALE)  # ceil(c * 5000 / 1023)


class VirtualBoard:
    """Context manager: `with VirtualBoard(robot_seed=3) as board: MonaClient.open(board.port)`.

    eeprom: a file that holds the 4 KiB EEPROM across restarts (created when missing); None
    keeps it in a temporary file for the board's lifetime (it still survives reset()).
    elf, harness: default to the checkout's build outputs (theodolite.dev.checkout).
    flash: bootloader mode, as a new Arduino Mega: this file holds the 256 KiB flash across
    runs (created holding only the bootloader; True: a file in the board's temporary folder),
    every reset starts the bootloader, and what avrdude writes through the pty
    (`make -C firmware-avr flash PORT=... SIM_CONTROL=...`) is what runs; the ELF is not
    loaded.
    """

    def __init__(
        self,
        elf: Path | None = None,
        harness: Path | None = None,
        *,
        robot_seed: int = 0,
        eeprom: Path | str | None = None,
        heterogeneity: float = 1.0,
        flash: Path | str | bool | None = None,
    ):
        bootloader = flash is not None and flash is not False
        if bootloader and not BOOTLOADER_HEX.exists():
            raise SimulatorError(
                f"the Mega 2560 bootloader {BOOTLOADER_HEX} is missing: apt install "
                "arduino-core-avr (make deps installs it)"
            )
        if elf is None or harness is None:
            tree = checkout.find("the virtual Mona board")
            elf = tree.firmware_elf if elf is None else elf
            harness = tree.virtual_board if harness is None else harness
        needed = [(harness, "simavr harness")] + ([] if bootloader else [(elf, "firmware ELF")])
        for path, what in needed:
            if not Path(path).exists():
                raise SimulatorError(f"{what} {path} is missing: run make -C firmware-avr all sim")
        self.elf = Path(elf)
        self.harness = Path(harness)
        self.robot_seed = robot_seed
        self.heterogeneity = heterogeneity
        self.port: str | None = None
        remove_orphaned_folders()
        self._tmp = tempfile.TemporaryDirectory(prefix=TEMP_PREFIX)
        (Path(self._tmp.name) / OWNER_FILE).write_text(str(os.getpid()))
        self.flash: Path | None = None
        if bootloader:
            self.flash = Path(self._tmp.name) / "flash.bin" if flash is True else Path(flash)
        self.eeprom = Path(eeprom) if eeprom is not None else Path(self._tmp.name) / "eeprom.bin"
        self.control_path = Path(self._tmp.name) / "control.sock"
        self._proc: subprocess.Popen | None = None
        self._sock: socket.socket | None = None
        self._reader = None
        self._log = tempfile.TemporaryFile(mode="w+")
        self._robot = None
        self._neighbour: tuple[float, float] | None = None
        self._raw: np.ndarray | None = None
        self._ambient_mv = 0.0

    # ------------------------------------------------------------------ process

    def start(self) -> VirtualBoard:
        image = [str(self.elf)]
        if self.flash is not None:
            image = ["--bootloader", str(BOOTLOADER_HEX), "--flash", str(self.flash)]
        self._proc = subprocess.Popen(
            [
                str(self.harness),
                *image,
                "--eeprom",
                str(self.eeprom),
                "--control",
                str(self.control_path),
            ],
            stdout=subprocess.PIPE,
            stderr=self._log,
            text=True,
        )
        line = self._read_port_line()
        if not line.startswith("port: "):
            self.stop()
            raise SimulatorError(f"virtual board did not start: {line.strip() or self.log()}")
        self.port = line.split(" ", 1)[1].strip()
        self._connect()
        self._send_scene()
        return self

    def _read_port_line(self) -> str:
        assert self._proc and self._proc.stdout
        sel = selectors.DefaultSelector()
        sel.register(self._proc.stdout, selectors.EVENT_READ)
        if not sel.select(BOOT_TIMEOUT_S):
            return f"no port line within {BOOT_TIMEOUT_S} s"
        return self._proc.stdout.readline()

    def _connect(self) -> None:
        deadline = time.monotonic() + BOOT_TIMEOUT_S
        while True:
            try:
                sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
                sock.settimeout(CONTROL_TIMEOUT_S)
                sock.connect(str(self.control_path))
                break
            except OSError as exc:
                sock.close()
                if time.monotonic() > deadline or not self.alive():
                    self.stop()
                    raise SimulatorError(
                        f"cannot reach the board's control socket: {exc}: {self.log()}"
                    ) from None
                time.sleep(0.02)
        self._sock = sock
        self._reader = sock.makefile("r")

    def log(self) -> str:
        """What simavr printed on stderr so far."""
        self._log.seek(0)
        return self._log.read()

    def alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def stop(self) -> None:
        if self._sock:
            self._sock.close()
            self._sock = None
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
        self._tmp.cleanup()

    # ------------------------------------------------------------------ control

    def command(self, line: str) -> str:
        """Send one control command; returns the value after "ok" (may be empty)."""
        if not self._sock or not self.alive():
            raise SimulatorError(f"the virtual board is not running: {self.log().strip()}")
        return control_socket.command(
            self._sock, self._reader, line, SimulatorError, "the virtual board"
        )

    def set_mv(self, on_mv, off_mv) -> None:
        """Millivolts at ADC0..ADC7 while the neighbour's emitter is on, and while it is off."""
        values = np.concatenate([np.ravel(on_mv), np.ravel(off_mv)]).astype(float)
        if values.size != 2 * CHANNELS or not np.all(np.isfinite(values)):
            raise SimulatorError("set_mv needs 8 finite values for each emitter phase")
        values = np.clip(values, 0.0, VREF_MV)
        self.command("mv " + " ".join(f"{v:.0f}" for v in values))

    def _robot_model(self):
        if self._robot is None:
            from theodolite.bearing.scene import Robot

            self._robot = Robot.from_seed(self.robot_seed, self.heterogeneity)
        return self._robot

    def _send_scene(self) -> None:
        ambient = np.full(CHANNELS, self._ambient_mv)
        if self._raw is not None:
            self.set_mv(counts_to_mv(self._raw) + ambient, ambient)
        elif self._neighbour is not None:
            robot = self._robot_model()
            b, d = self._neighbour
            on = robot.sensor_mv(b, d, emitter_on=True, ambient_mv=self._ambient_mv)
            off = robot.sensor_mv(b, d, emitter_on=False, ambient_mv=self._ambient_mv)
            self.set_mv(np.floor(on), np.floor(off))
        else:
            self.set_mv(ambient, ambient)

    def set_neighbour(self, bearing_deg: float, distance_cm: float) -> None:
        """A modulating neighbour at this bearing and rim-to-rim distance (scene model)."""
        if not (math.isfinite(bearing_deg) and math.isfinite(distance_cm) and distance_cm > 0):
            raise SimulatorError("neighbour needs a finite bearing and a distance > 0 cm")
        self._neighbour, self._raw = (float(bearing_deg), float(distance_cm)), None
        self._send_scene()

    def set_raw(self, counts) -> None:
        """Inject the neighbour's modulated contribution per channel in ADC counts (0..1023)."""
        c = np.asarray(counts)
        if c.shape != (CHANNELS,) or np.any(c < 0) or np.any(c > ADC_SCALE):
            raise SimulatorError("set_raw needs 8 counts in 0..1023")
        self._raw, self._neighbour = c.astype(np.int64), None
        self._send_scene()

    def clear_neighbour(self) -> None:
        self._raw = self._neighbour = None
        self._send_scene()

    def set_ambient(self, mv: float) -> None:
        """A constant IR offset (mV) on every channel, in both emitter phases."""
        if not (math.isfinite(mv) and 0 <= mv <= VREF_MV):
            raise SimulatorError(f"ambient must lie in 0..{VREF_MV:g} mV")
        self._ambient_mv = float(mv)
        self._send_scene()

    def set_noise(self, seed: int, sigma_mv: float) -> None:
        """Gaussian noise on every conversion (sigma 0 turns it off)."""
        self.command(f"noise {int(seed)} {float(sigma_mv)}")

    def reset(self) -> None:
        """Reset the MCU now; EEPROM and scene stay."""
        self.command("reset")

    def reset_after_cycles(self, cycles: int) -> None:
        self.command(f"reset-after-cycles {int(cycles)}")

    def reset_cycles_after_next_write(self, cycles: int) -> None:
        """Reset `cycles` MCU cycles after the next EEPROM byte write lands (0: right after
        it): a power cut at a point of a commit that does not depend on host timing."""
        self.command(f"reset-after-cycles {int(cycles)} next-write")

    def reset_after_eeprom_writes(self, writes: int) -> None:
        """Reset right after the n-th further EEPROM byte write (power loss in a commit)."""
        self.command(f"reset-after-writes {int(writes)}")

    def cancel_resets(self) -> None:
        """Forget every armed reset that has not happened (after a commit it missed)."""
        self.command("reset-cancel")

    def cycles(self) -> int:
        return int(self.command("cycles"))

    def sleep_simulated(self, seconds: float, timeout: float = 120.0) -> None:
        """Wait until the MCU has run `seconds` of simulated time: on a loaded machine simavr
        runs slower than the wall clock, and a wall-clock sleep ends too early."""
        target = self.cycles() + seconds * MCU_HZ
        deadline = time.monotonic() + timeout
        while self.cycles() < target:
            if time.monotonic() > deadline:
                raise SimulatorError(f"the board ran under {seconds} s of AVR time in {timeout} s")
            time.sleep(0.02)

    def stats(self) -> dict[str, int]:
        """conversions, sets, resets (asked for), eeprom_writes, cycles, boots (every start
        at the reset vector), watchdog_resets (boots with WDRF set), rx_bytes, tx_bytes,
        tx_dropped (output lost while the host did not read)."""
        return {k: int(v) for k, v in (kv.split("=") for kv in self.command("stats").split())}

    def eeprom_bytes(self) -> bytes:
        return self.eeprom.read_bytes()
