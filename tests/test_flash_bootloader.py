"""`make flash` against the real Arduino Mega 2560 bootloader (Debian's arduino-core-avr) and
avrdude: the virtual board in bootloader mode boots the STK500v2 image from the boot section,
avrdude writes and verifies the firmware through the pty, and the board then runs it."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import REPO

pytestmark = pytest.mark.avr

APP_START_S = 1.2  # the bootloader's 0.83 s wait (paced to the wall clock), and some margin
WEIGHTS = {"eta": (1.2, 0.9, 1.1, 1, 1, 1, 0.8, 1.05), "lam": (1, 1.1, 0.95, 1, 1, 1, 1.02, 0.9)}


def make_flash(board, *extra: str, target: str = "flash", reset: bool = True):
    args = ["make", "-s", "-C", str(REPO / "firmware-avr"), target, f"PORT={board.port}"]
    if reset:
        args.append(f"SIM_CONTROL={board.control_path}")
    return subprocess.run([*args, *extra], capture_output=True, text=True, timeout=120)


@pytest.fixture
def bootloader_board(firmware_build, tmp_path):
    from theodolite.dev.board import VirtualBoard

    with VirtualBoard(
        harness=firmware_build / "virtual_board", flash=tmp_path / "flash.bin", robot_seed=1
    ) as board:
        yield board


def connect(board):
    from theodolite.bearing.client import MonaClient

    return MonaClient.connect(board.port)


def weights():
    from theodolite.bearing.weights import Weights

    return Weights(WEIGHTS["eta"], WEIGHTS["lam"], "front", 7)


def test_a_fresh_board_holds_only_the_bootloader_and_runs_what_avrdude_writes(bootloader_board):
    from theodolite import __version__
    from theodolite.bearing.kernel import quantize
    from theodolite.dev.board import BOOTLOADER_HEX

    flash = bootloader_board.flash.read_bytes()
    assert len(flash) == 256 * 1024 and set(flash[:0x3E000]) == {0xFF}
    assert flash[0x3E000:0x3E010] != b"\xff" * 16 and BOOTLOADER_HEX.exists()

    proc = make_flash(bootloader_board)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout + proc.stderr
    assert "device signature = 0x1e9801" in out and "bytes of flash verified" in out
    hex_bytes = _hex_image(REPO / "firmware-avr" / "build" / "mona.hex")
    time.sleep(APP_START_S)
    assert bootloader_board.flash.read_bytes()[: len(hex_bytes)] == hex_bytes

    bootloader_board.reset()  # the bootloader again, then the application it wrote
    time.sleep(APP_START_S)
    bootloader_board.set_neighbour(0.0, 10.0)
    with connect(bootloader_board) as client:
        info = client.info()
        assert info.firmware_version == __version__ and info.weight_status == "DEFAULTS"
        time.sleep(0.1)
        bearing = client.get_bearing()
        assert bearing.valid and abs(bearing.deg) < 10
        slot, seq = client.upload(weights())
        assert client.get_weights() == quantize(weights())


def test_reflashing_over_another_image_keeps_the_eeprom_weights(bootloader_board, tmp_path):
    from theodolite.bearing.kernel import quantize

    # the "older" image: this firmware with other bytes in a page beyond its end
    older = tmp_path / "older.hex"
    lines = (REPO / "firmware-avr" / "build" / "mona.hex").read_text().splitlines(keepends=True)
    older.write_text("".join(lines[:-1]) + _record(0, 0x8000, bytes(range(16))) + lines[-1])
    assert make_flash(bootloader_board, f"HEX={older}").returncode == 0
    time.sleep(APP_START_S)
    with connect(bootloader_board) as client:
        slot, seq = client.upload(weights())
    proc = make_flash(bootloader_board)  # -D: the image goes over the old one, EEPROM stays
    assert proc.returncode == 0, proc.stdout + proc.stderr
    time.sleep(APP_START_S)
    with connect(bootloader_board) as client:
        info = client.info()
        assert (info.weight_status, info.weight_seq) == (slot, seq)
        assert client.get_weights() == quantize(weights())
    current = _hex_image(REPO / "firmware-avr" / "build" / "mona.hex")
    assert bootloader_board.flash.read_bytes()[: len(current)] == current


def test_weights_written_by_avrdude_are_the_boards_after_a_reset(bootloader_board, tmp_path):
    from theodolite.bearing import eeprom_image
    from theodolite.bearing.kernel import quantize

    assert make_flash(bootloader_board).returncode == 0
    image = tmp_path / "w.eep"
    eeprom_image.write_image(image, weights(), "B", 5)
    time.sleep(APP_START_S)
    proc = make_flash(bootloader_board, f"EEPROM={image}", target="flash-eeprom")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    bootloader_board.reset()
    time.sleep(APP_START_S)
    with connect(bootloader_board) as client:
        info = client.info()
        assert (info.weight_status, info.weight_seq) == ("SLOT_B", 5)
        assert client.get_weights() == quantize(weights())


def test_an_image_reaching_into_the_boot_section_is_refused_before_avrdude(
    bootloader_board, tmp_path
):
    big = tmp_path / "big.hex"  # 16 bytes at 0x3E000, where the bootloader lives
    big.write_text(_record(4, 0, b"\x00\x03") + _record(0, 0xE000, bytes(16)) + _record(1, 0, b""))
    proc = make_flash(bootloader_board, f"HEX={big}")
    assert proc.returncode == 2
    assert "inside the bootloader's boot section" in proc.stderr and "253952" in proc.stderr
    assert "avrdude" not in proc.stdout + proc.stderr.replace("avrdude failed", "")


def test_a_wrong_signature_shows_avrdudes_error(bootloader_board):
    proc = make_flash(bootloader_board, "MCU=atmega1280")
    assert proc.returncode != 0
    assert "signature" in proc.stderr.lower() and "error: avrdude failed" in proc.stderr


@pytest.mark.slow  # avrdude gives up after its retries: about 35 s
def test_no_reset_means_no_bootloader_and_a_one_line_hint(bootloader_board):
    assert make_flash(bootloader_board).returncode == 0
    time.sleep(APP_START_S)  # the application runs; nothing resets the board for avrdude
    proc = make_flash(bootloader_board, reset=False)
    assert proc.returncode != 0
    hints = [ln for ln in proc.stderr.splitlines() if ln.startswith("error: avrdude failed")]
    assert len(hints) == 1 and "SIM_CONTROL" in hints[0] and "reset" in hints[0]


def _record(kind: int, addr: int, payload: bytes) -> str:
    body = bytes([len(payload), addr >> 8, addr & 0xFF, kind]) + payload
    return f":{body.hex().upper()}{(-sum(body)) & 0xFF:02X}\n"


def _hex_image(path: Path) -> bytes:
    """The bytes an Intel HEX file puts at 0.. (0xFF in gaps)."""
    data, base = bytearray(), 0
    for line in path.read_text().split():
        count, addr, kind = int(line[1:3], 16), int(line[3:7], 16), int(line[7:9], 16)
        payload = bytes.fromhex(line[9 : 9 + 2 * count])
        if kind == 2:
            base = int.from_bytes(payload, "big") << 4
        elif kind == 4:
            base = int.from_bytes(payload, "big") << 16
        elif kind == 0:
            end = base + addr + count
            data.extend(b"\xff" * (end - len(data)))
            data[base + addr : end] = payload
    return bytes(data)


def test_a_flash_file_without_bootloader_mode_is_a_one_line_error(firmware_build):
    proc = subprocess.run(
        [sys.executable, "-m", "theodolite.cli", "sim", "board", "--flash", "x.bin"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and "add --bootloader" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
