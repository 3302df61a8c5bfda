"""Where the checkout's build outputs live (the simulators run from a source checkout)."""

from __future__ import annotations

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[3]
FIRMWARE_DIR = REPO_ROOT / "firmware-avr"
FIRMWARE_ELF = FIRMWARE_DIR / "build" / "mona.elf"
VIRTUAL_BOARD_BIN = FIRMWARE_DIR / "build" / "virtual_board"
