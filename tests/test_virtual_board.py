"""The firmware ELF in simavr, through a real pty with pyserial: protocol, EEPROM weight store
(with resets and power loss), ambient rejection, and the firmware's bearing against the host's
bit-exact kernel."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from conftest import make

from theodolite import __version__
from theodolite.bearing import eeprom_image, kernel
from theodolite.bearing.client import DeviceError, MonaClient
from theodolite.bearing.weights import Weights
from theodolite.protocol import messages
from theodolite.protocol.mona_spec import PROTOCOL
from theodolite.protocol.slip import encode_frame

pytestmark = pytest.mark.avr

ERR = PROTOCOL.enums["error"]
WEIGHTS_A = Weights(
    (1.0, 0.8, 1.2, 1.0, 1.0, 1.0, 0.7, 1.1), (1.0, 1.1, 0.9, 1.0, 1.0, 1.0, 1.05, 0.95)
)
WEIGHTS_B = Weights((0.5,) * 8, (1.5,) * 8, "rotating", robot_id=9)


@pytest.fixture(scope="module")
def kernel_library():
    make("firmware-avr", "host-lib")


@pytest.fixture
def board(firmware_build, kernel_library, tmp_path):
    """A virtual board with its EEPROM in tmp_path/eeprom.bin and an ideal robot."""
    from theodolite.dev.board import VirtualBoard

    vb = VirtualBoard(
        firmware_build / "mona.elf",
        firmware_build / "virtual_board",
        eeprom=tmp_path / "eeprom.bin",
        heterogeneity=0.0,
    )
    with vb:
        yield vb


@pytest.fixture
def client(board):
    with MonaClient.open(board.port) as c:
        c.handshake()
        yield c


def fresh_bearing(client):
    """A bearing from a measurement set that started after the scene last changed."""
    client.read_raw(2)
    return client.get_bearing()


def test_ping_reports_the_firmware_version(virtual_board):
    assert virtual_board.port.startswith("/dev/pts/")
    with MonaClient.open(virtual_board.port) as client:
        info = client.handshake()
    assert info.firmware_version == __version__
    assert info.protocol_version == f"{PROTOCOL.major}.{PROTOCOL.minor}"
    assert info.schema_hash == PROTOCOL.schema_hash


def test_blank_eeprom_boots_with_defaults(client):
    info = client.info()
    assert (info.weight_status, info.weight_seq, info.window) == ("DEFAULTS", 0, "front")
    assert client.get_weights() == Weights.defaults()


def test_upload_download_reset_download(board, client):
    slot, seq = client.set_weights(WEIGHTS_A)
    assert (slot, seq) == ("SLOT_A", 1)
    first = client.get_weights()
    assert first == kernel.quantize(WEIGHTS_A)
    assert client.set_weights(WEIGHTS_B) == ("SLOT_B", 2)
    board.reset()
    client.handshake()
    assert client.get_weights() == kernel.quantize(WEIGHTS_B)
    info = client.info()
    assert (info.weight_status, info.weight_seq, info.robot_id) == ("SLOT_B", 2, 9)


def test_eeprom_survives_a_restart_of_the_simulator(firmware_build, tmp_path):
    from theodolite.dev.board import VirtualBoard

    args = (firmware_build / "mona.elf", firmware_build / "virtual_board")
    with VirtualBoard(*args, eeprom=tmp_path / "e.bin") as vb, MonaClient.open(vb.port) as c:
        c.set_weights(WEIGHTS_B)
    with VirtualBoard(*args, eeprom=tmp_path / "e.bin") as vb, MonaClient.open(vb.port) as c:
        assert c.get_weights() == kernel.quantize(WEIGHTS_B)


def _raw_reply(client, raw: bytes):
    client.transport.write_raw(raw)
    return messages.decode(PROTOCOL, client.transport.receive(), "to_host")


def _weights_payload(eta, lam, window=0, seq=0x30, robot=1):
    return messages.encode(
        PROTOCOL, "SET_WEIGHTS", "to_device", seq, eta=eta, lam=lam, window=window, robot_id=robot
    )


BAD_FRAMES = {
    "bad-crc": (
        encode_frame(_weights_payload((1.0,) * 8, (1.0,) * 8))[:-3] + b"\x00\x00\xc0",
        "BAD_CRC",
    ),
    "truncated": (bytes([0xC0, 0x08, 0xC0]), "TRUNCATED"),
    "oversized": (bytes([0xC0]) + bytes(PROTOCOL.max_payload + 3) + bytes([0xC0]), "OVERSIZED"),
    "bad-stuffing": (bytes([0xC0, 0x08, 0xDB, 0x41, 0x00, 0x00, 0xC0]), "BAD_STUFFING"),
    "unknown-command": (encode_frame(bytes([0x55, 0x31])), "UNKNOWN_COMMAND"),
    "short-set-weights": (
        encode_frame(_weights_payload((1.0,) * 8, (1.0,) * 8)[:-1]),
        "BAD_LENGTH",
    ),
    "nan-weight": (
        encode_frame(_weights_payload((1.0,) * 7 + (math.nan,), (1.0,) * 8)),
        "NOT_FINITE",
    ),
    "inf-weight": (
        encode_frame(_weights_payload((1.0,) * 8, (math.inf,) + (1.0,) * 7)),
        "NOT_FINITE",
    ),
    "weight-above-2": (
        encode_frame(_weights_payload((2.5,) + (1.0,) * 7, (1.0,) * 8)),
        "OUT_OF_RANGE",
    ),
    "negative-weight": (
        encode_frame(_weights_payload((1.0,) * 8, (1.0,) * 7 + (-0.1,))),
        "OUT_OF_RANGE",
    ),
    "unknown-window": (
        encode_frame(_weights_payload((1.0,) * 8, (1.0,) * 8, window=7)),
        "BAD_WINDOW",
    ),
}


def test_every_bad_frame_gets_its_error_and_the_eeprom_stays_byte_identical(board, client):
    client.set_weights(WEIGHTS_A)
    before = board.eeprom_bytes()
    writes = board.stats()["eeprom_writes"]
    seen = set()
    for name, (raw, code) in BAD_FRAMES.items():
        reply = _raw_reply(client, raw)
        assert reply.name == "ERROR", name
        assert reply.fields["code"] == ERR[code], name
        seen.add(code)
        assert client.ping().firmware_version == __version__  # still serving
    assert len(seen) == 9  # every distinct code of a bad request
    assert board.eeprom_bytes() == before
    assert board.stats()["eeprom_writes"] == writes
    assert client.get_weights() == kernel.quantize(WEIGHTS_A)


def test_firmware_refusals_reach_the_client_as_device_errors(client):
    with pytest.raises(DeviceError, match="NOT_FINITE"):
        client.set_weights_raw((math.nan,) * 8, (1.0,) * 8, window=0)
    with pytest.raises(DeviceError, match="OUT_OF_RANGE"):
        client.request("READ_RAW", sets=17)


@pytest.mark.parametrize("writes", [1, 2, 5, 13, 21, 29, 37, 40, 41, 42, 43, 60])
def test_power_loss_during_a_commit_leaves_old_or_new_weights(board, client, writes):
    client.set_weights(WEIGHTS_A)  # slot A, seq 1; slot B still erased
    # The commit of B into the erased slot B changes every record byte that is not 0xFF.
    needed = sum(b != 0xFF for b in eeprom_image.encode_record(WEIGHTS_B, seq=2))
    board.reset_after_eeprom_writes(writes)
    # One frame, no retries: a client retry would commit again after the reset.
    client.transport.send(_weights_payload(WEIGHTS_B.eta, WEIGHTS_B.lam, window=1, robot=9))
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and board.stats()["resets"] == 0 and writes < needed:
        time.sleep(0.01)
    client.transport.close()
    with MonaClient.open(board.port) as again:
        again.handshake()
        got = again.get_weights()
        slot = again.weight_store()
    if writes < needed:
        assert got == kernel.quantize(WEIGHTS_A) and slot == ("SLOT_A", 1)
    else:
        assert got == kernel.quantize(WEIGHTS_B) and slot == ("SLOT_B", 2)


def test_reset_at_a_given_cycle(board, client):
    client.set_weights(WEIGHTS_A)
    board.reset_after_cycles(8_000_000)  # half a second of AVR time
    assert board.stats()["resets"] == 0  # not yet
    deadline = time.monotonic() + 20.0
    while board.stats()["resets"] == 0 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert board.stats()["resets"] == 1
    client.handshake()
    assert client.info().weight_status == "SLOT_A"  # rebooted with the stored weights


@pytest.mark.parametrize("bearing_deg", [-75.0, -40.0, -12.0, 0.0, 22.0, 47.0, 88.0])
def test_simulated_neighbour_bearings_match_the_host_kernel(board, client, bearing_deg):
    client.set_weights(WEIGHTS_A)
    board.set_neighbour(bearing_deg, 10.0)
    b = fresh_bearing(client)
    deg, valid = kernel.bearing_batch(np.array([b.s]), WEIGHTS_A)
    assert b.valid and valid[0]
    assert b.deg == deg[0]
    assert abs(b.deg - bearing_deg) < 20.0  # Eq. 3 on an ideal board: near the truth


@pytest.mark.parametrize("bearing_deg", [-40.0, -10.0, 15.0, 40.0])
def test_constant_ambient_moves_the_bearing_by_at_most_0_1_deg(board, client, bearing_deg):
    board.set_neighbour(bearing_deg, 7.0)  # strong but unsaturated: 1 count is < 0.1 deg
    dark = fresh_bearing(client)
    board.set_ambient(300.0)
    lit = fresh_bearing(client)
    assert dark.valid and lit.valid and not lit.saturated
    assert abs(lit.deg - dark.deg) <= 0.1


def test_ambient_into_full_scale_is_flagged_saturated(board, client):
    board.set_neighbour(0.0, 5.0)
    board.set_ambient(4800.0)
    b = fresh_bearing(client)
    assert b.saturated & 0b1  # IR1 faces the neighbour and clips


def test_no_neighbour_is_reported_as_such(board, client):
    board.clear_neighbour()
    board.set_ambient(700.0)  # constant light alone is not a neighbour
    b = fresh_bearing(client)
    assert not b.valid and b.deg == 0.0 and b.active == 0


@pytest.mark.parametrize("window,count", [("front", 1000), ("rotating", 400)])
def test_kernel_is_bit_exact_with_the_firmware_on_random_vectors(board, client, window, count):
    rng = np.random.default_rng(11 if window == "front" else 12)
    weights = Weights(tuple(rng.uniform(0.2, 2, 8)), tuple(rng.uniform(0, 2, 8)), window)
    client.set_weights(weights)
    seen: dict[tuple, tuple] = {}
    while len(seen) < count:
        scale = rng.choice([8, 64, 1024])
        board.set_raw(rng.integers(0, scale, 8))
        b = client.get_bearing()  # whichever set is latest: the reply names its intensities
        seen[b.s] = (b.angle_bam16, b.valid, b.centre)
    s = np.array(list(seen))
    angle, status, centre = kernel.bearing_batch_raw(s, weights)
    fw = np.array(list(seen.values()))
    np.testing.assert_array_equal(angle, fw[:, 0])
    np.testing.assert_array_equal(status != kernel.NO_NEIGHBOUR, fw[:, 1].astype(bool))
    np.testing.assert_array_equal(centre, fw[:, 2])
    assert (~fw[:, 1].astype(bool)).any() and fw[:, 1].astype(bool).sum() > count // 2


def test_stream_delivers_bearings_until_stopped(board, client):
    board.set_neighbour(30.0, 10.0)
    assert client.start_stream(3) == 3
    got = [b for _, b in zip(range(5), client.streamed(), strict=False)]
    assert all(b.valid for b in got)
    with pytest.raises(DeviceError, match="BUSY"):
        client.read_raw(1)
    client.stop_stream()
    assert client.read_raw(1).shape == (8,)


def test_emit_modes(client):
    for mode in ("on", "modulated", "off"):
        client.emit(mode)
        assert client.info().emit == mode


def test_unknown_command_gets_its_error(virtual_board):
    with MonaClient.open(virtual_board.port) as client:
        client.transport.send(bytes([0x55, 0x10]))
        reply = messages.decode(PROTOCOL, client.transport.receive(), "to_host")
    assert reply.name == "ERROR" and reply.seq == 0x10
    assert reply.fields == {"request_type": 0x55, "code": ERR["UNKNOWN_COMMAND"]}


def test_ping_with_a_body_gets_bad_length(virtual_board):
    with MonaClient.open(virtual_board.port) as client:
        client.transport.send(bytes([0x01, 0x21, 0x99]))
        reply = messages.decode(PROTOCOL, client.transport.receive(), "to_host")
    assert reply.name == "ERROR" and reply.seq == 0x21
    assert reply.fields == {"request_type": 0x01, "code": ERR["BAD_LENGTH"]}
