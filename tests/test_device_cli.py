"""`theodolite bearing ...` and `theodolite sim board` against the virtual board's pty."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from theodolite.bearing import eeprom_image, kernel
from theodolite.bearing.client import MonaClient
from theodolite.bearing.weights import Weights, load_weights, save_weights
from theodolite.cli import main

pytestmark = pytest.mark.avr

WEIGHTS = Weights((1.0, 0.9, 1.1, 1.0, 1.0, 1.0, 0.8, 1.2), (1.0,) * 7 + (1.3,), "rotating", 4)


@pytest.fixture
def board(firmware_build, tmp_path):
    from theodolite.dev.board import VirtualBoard

    vb = VirtualBoard(
        firmware_build / "mona.elf", firmware_build / "virtual_board", eeprom=tmp_path / "ee.bin"
    )
    with vb:
        yield vb


def run(capsys, *argv) -> tuple[int, str, str]:
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_upload_then_download_round_trip(board, tmp_path, capsys):
    src = tmp_path / "w.json"
    save_weights(src, WEIGHTS, mode="eta-lambda", optimizer="ga", seed=3)
    rc, out, _ = run(capsys, "bearing", "upload", str(src), "--port", board.port)
    assert rc == 0 and "EEPROM slot A, sequence 1" in out and "verified" in out
    dst = tmp_path / "down.json"
    rc, out, _ = run(capsys, "bearing", "download", "-o", str(dst), "--port", board.port)
    assert rc == 0
    got, meta = load_weights(dst)
    assert got == kernel.quantize(WEIGHTS)
    assert meta["device"]["weight_status"] == "SLOT_A" and meta["device"]["weight_seq"] == 1
    rc, out, _ = run(capsys, "bearing", "info", "--port", board.port)
    assert "EEPROM slot A, sequence 1" in out and "rotating" in out


def test_invalid_weights_file_is_refused_before_the_board_is_touched(board, tmp_path, capsys):
    before = board.eeprom_bytes()
    bad = tmp_path / "bad.json"
    doc = {"format": "theodolite.bearing-weights/1", "eta": [1] * 8, "lambda": [1] * 7 + [3]}
    bad.write_text(json.dumps(doc))
    rc, out, err = run(capsys, "bearing", "upload", str(bad), "--port", board.port)
    assert rc == 2 and out == ""
    assert err.startswith(f"error: {bad}: lambda[7] (IR8) is 3.0") and err.count("\n") == 1
    assert board.eeprom_bytes() == before


def test_read_watch_emit_and_trace(board, capsys):
    board.set_neighbour(25.0, 9.0)
    rc, out, _ = run(capsys, "bearing", "read", "--port", board.port)
    lines = out.splitlines()
    assert rc == 0 and lines[0].startswith("IR1..IR8") and len(lines[0].split()) == 9
    assert "deg" in lines[1]
    rc, out, _ = run(capsys, "bearing", "watch", "--port", board.port, "--count", "3")
    assert rc == 0 and len(out.splitlines()) == 3 and all("deg" in x for x in out.splitlines())
    rc, out, err = run(capsys, "bearing", "emit", "modulated", "--port", board.port, "--trace")
    assert rc == 0 and out == "emitters modulated\n"
    assert err.startswith("> c0 01") and "\n< " in err


def test_export_eeprom_image_boots_the_board(firmware_build, tmp_path, capsys):
    from theodolite.dev.board import VirtualBoard

    src = tmp_path / "w.json"
    save_weights(src, WEIGHTS)
    image = tmp_path / "weights.bin"
    rc, out, _ = run(capsys, "bearing", "export-eeprom", str(src), "-o", str(image), "--seq", "7")
    assert rc == 0 and "raw 4 KiB image" in out
    hex_path = tmp_path / "weights.eep"
    rc, out, _ = run(capsys, "bearing", "export-eeprom", str(src), "-o", str(hex_path))
    assert rc == 0 and "avrdude" in out
    lines = hex_path.read_text().splitlines()
    assert lines[0].startswith(":10000000574D") and lines[-1] == ":00000001FF"
    args = (firmware_build / "mona.elf", firmware_build / "virtual_board")
    with VirtualBoard(*args, eeprom=image) as vb, MonaClient.open(vb.port) as client:
        assert client.get_weights() == kernel.quantize(WEIGHTS)
        assert client.weight_store() == ("SLOT_A", 7)
    assert eeprom_image.weights_in_image(image.read_bytes())[1:] == ("A", 7)
    rc, _, err = run(capsys, "bearing", "export-eeprom", str(src), "-o", str(tmp_path / "x.txt"))
    assert rc == 2 and "name it .eep or .hex" in err


def test_a_silent_port_gets_a_clear_error(capsys):
    master, slave = os.openpty()
    try:
        rc, _, err = run(capsys, "bearing", "info", "--port", os.ttyname(slave))
    finally:
        os.close(master)
        os.close(slave)
    assert rc == 1
    assert err.startswith("error: no reply from /dev/pts/") and "115200 baud" in err


def test_sim_board_prints_its_port_first(firmware_build, tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "theodolite.cli", "sim", "board", "--eeprom", str(tmp_path / "e")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        first = proc.stdout.readline()
        assert first.startswith("port: /dev/pts/")
        with MonaClient.open(first.split()[1]) as client:
            assert client.handshake().protocol_version == "2.0"
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    assert (tmp_path / "e").stat().st_size == 4096
