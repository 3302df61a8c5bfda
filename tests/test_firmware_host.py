"""Hardware-free firmware modules compiled for the host: EEPROM slots (torn writes included),
request handling and ambient rejection. Each C program prints "ok N checks" or its failures."""

from __future__ import annotations

import subprocess

import pytest

pytestmark = pytest.mark.cfw


@pytest.mark.parametrize("program", ["weight_store_checks", "handler_checks", "bearing_checks"])
def test_c_checks_pass(firmware_host_tests, program):
    proc = subprocess.run(
        [str(firmware_host_tests / program)], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.startswith("ok ") and int(proc.stdout.split()[1]) > 10


def test_firmware_fits_its_budget(firmware_build):
    """Flash <= 12 KiB (8 KiB before the range model and correction) and static RAM <= 1 KiB:
    the budget beside a user's robot code."""
    proc = subprocess.run(
        ["avr-size", "-A", str(firmware_build / "mona.elf")], capture_output=True, text=True
    )
    sizes = {
        line.split()[0]: int(line.split()[1])
        for line in proc.stdout.splitlines()
        if line.startswith(".")
    }
    assert sizes[".text"] + sizes[".data"] <= 12 * 1024
    assert sizes[".data"] + sizes[".bss"] <= 1024
