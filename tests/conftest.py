"""Fixtures shared by every test layer: builds through make, and the virtual Mona board."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def make(directory: str, *targets: str) -> None:
    """Run make in a subdirectory; a failed build fails the test with make's output."""
    proc = subprocess.run(
        ["make", "-s", "-C", str(REPO / directory), *targets],
        capture_output=True,
        text=True,
    )
    if proc.returncode != 0:
        pytest.fail(f"make -C {directory} {' '.join(targets)} failed:\n{proc.stdout}{proc.stderr}")


@pytest.fixture(scope="session")
def firmware_host_tests() -> Path:
    """The host-compiled C test programs in firmware-avr/build/host/."""
    make("firmware-avr", "host-tests")
    return REPO / "firmware-avr" / "build" / "host"


@pytest.fixture(scope="session")
def firmware_build() -> Path:
    """The AVR firmware ELF and the simavr harness, built once per session."""
    make("firmware-avr", "firmware", "sim")
    return REPO / "firmware-avr" / "build"


@pytest.fixture
def virtual_board(firmware_build):
    """A running virtual Mona board; yields it, with .port set to its pty."""
    from theodolite.dev.board import VirtualBoard

    board = VirtualBoard(firmware_build / "mona.elf", firmware_build / "virtual_board")
    with board:
        yield board
