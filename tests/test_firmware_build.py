"""Firmware build targets: flash (avrdude over the Mega 2560 bootloader) and PlatformIO."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.cfw


def make(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["make", "-s", "-C", str(REPO / "firmware-avr"), *args], capture_output=True, text=True
    )


def test_flash_runs_avrdude_with_the_wiring_programmer(firmware_build):
    proc = make("-n", "flash", "PORT=/dev/ttyACM0")
    assert proc.returncode == 0, proc.stderr
    line = " ".join(proc.stdout.split())
    assert "avrdude -p atmega2560 -c wiring -P /dev/ttyACM0 -b 115200 -D" in line
    assert "-U flash:w:build/mona.hex:i" in line


def test_flash_programmer_and_port_are_overridable(firmware_build):
    proc = make("-n", "flash", "AVRDUDE_PORT=/dev/ttyUSB1", "AVRDUDE_PROGRAMMER=stk500v2")
    assert "-c stk500v2 -P /dev/ttyUSB1" in " ".join(proc.stdout.split())


def test_flash_refuses_an_empty_port(firmware_build):
    proc = make("flash", "PORT=")
    assert proc.returncode != 0
    assert "error: PORT is empty" in proc.stderr
    assert "avrdude" not in proc.stdout


def test_build_leaves_hex_eep_map_and_size_report(firmware_build):
    for name in ("mona.elf", "mona.hex", "mona.eep", "mona.map"):
        assert (firmware_build / name).stat().st_size > 0
    proc = make("size")
    assert "Program:" in proc.stdout and "Data:" in proc.stdout


def test_platformio_config_is_valid():
    """The PlatformIO env parses offline; building with it needs its toolchain download."""
    pio = Path(sys.executable).parent / "pio"
    proc = subprocess.run(
        [str(pio), "project", "config", "-d", str(REPO / "firmware-avr")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "env:megaatmega2560" in proc.stdout
    lines = {" ".join(line.split()) for line in proc.stdout.splitlines()}
    assert {"board = megaatmega2560", "platform = atmelavr", "upload_protocol = wiring"} <= lines


@pytest.mark.avr
def test_bench_prints_its_summary_line(firmware_build):
    proc = subprocess.run(
        ["make", "-s", "-C", str(REPO / "firmware-avr"), "bench"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    last = proc.stdout.strip().splitlines()[-1]
    keys = [kv.split("=")[0] for kv in last.split()]
    assert keys == [
        "bearing_cycles",
        "rotating_cycles",
        "corrected_cycles",
        "float_cycles",
        "naive_cycles",
        "max_err_deg",
        "flash_bytes",
        "ram_bytes",
        "adc_bound_hz",
        "achieved_hz",
    ]
    values = {kv.split("=")[0]: float(kv.split("=")[1]) for kv in last.split()}
    assert values["naive_cycles"] > values["float_cycles"] > values["bearing_cycles"] > 0
    assert values["corrected_cycles"] > values["bearing_cycles"]
    assert 0 < values["achieved_hz"] <= values["adc_bound_hz"]
