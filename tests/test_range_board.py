"""The range model and bearing correction on the firmware in simavr, over the pty: an old
EEPROM image boots with its weights and the correction off, a committed correction gives the
host kernel's range and corrected bearing bit for bit, saturation reports "nearer than"."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import make

from theodolite.bearing import correction, eeprom_image, kernel
from theodolite.bearing.client import DeviceError, MonaClient
from theodolite.bearing.weights import Weights
from theodolite.protocol.mona_spec import PROTOCOL

pytestmark = pytest.mark.avr

WEIGHTS = Weights(
    (1.0, 0.8, 1.2, 1.0, 1.0, 1.0, 0.7, 1.1), (1.0, 1.1, 0.9, 1.0, 1.0, 1.0, 1.05, 0.95)
)
# A plausible range table (falling with the window sum) and a non-trivial correction.
CORR = correction.Correction(
    tuple(27000 - 1100 * i for i in range(9)),
    (3, -2, 5, 0, -4, 1, 2, -3, 0),
    tuple((7 * i) % 41 - 20 for i in range(45)),
    range_on=True,
    bearing_on=True,
    emitter_gain=1.1,
)


@pytest.fixture(scope="module")
def kernel_library():
    make("firmware-avr", "host-lib")


def _board(firmware_build, eeprom):
    from theodolite.dev.board import VirtualBoard

    return VirtualBoard(
        firmware_build / "mona.elf",
        firmware_build / "virtual_board",
        eeprom=eeprom,
        heterogeneity=0.0,
    )


def test_an_old_image_keeps_its_weights_and_boots_with_the_correction_off(firmware_build, tmp_path):
    old = tmp_path / "old.bin"
    old.write_bytes(eeprom_image.image(WEIGHTS, "B", seq=7))  # what the /1 firmware wrote
    with _board(firmware_build, old) as vb, MonaClient.open(vb.port) as c:
        c.handshake()
        info = c.info()
        assert (info.weight_status, info.weight_seq) == ("SLOT_B", 7)
        assert c.correction_state() == ("DEFAULTS", 0, 0)
        vb.set_neighbour(10.0, 10.0)
        c.read_raw(2)
        b = c.get_bearing()
        assert b.valid and b.range_status == "NONE" and b.range_01mm == 0 and b.range_cm is None


def test_committed_correction_gives_the_host_kernels_range_bit_for_bit(
    firmware_build, kernel_library, tmp_path
):
    with _board(firmware_build, tmp_path / "e.bin") as vb, MonaClient.open(vb.port) as c:
        c.handshake()
        c.set_weights(WEIGHTS)
        assert c.set_correction(CORR) == ("SLOT_A", 1)
        assert c.correction_state() == ("SLOT_A", 1, 3)
        seen = 0
        for bearing, dist in [(-20.0, 6.0), (0.0, 9.0), (12.0, 14.0), (25.0, 19.0)]:
            vb.set_neighbour(bearing, dist)
            c.read_raw(2)
            b = c.get_bearing()
            want = correction.range_batch(np.array([b.s]), [b.saturated], WEIGHTS, CORR)
            assert b.angle_bam16 == want.angle[0]
            assert b.range_01mm == want.range_01mm[0]
            assert b.range_status == list(correction.RANGE_STATUS)[want.status[0]]
            seen += b.range_status == "OK"
        assert seen >= 2
        vb.reset()
        assert c.correction_state() == ("SLOT_A", 1, 3)  # survives the reset


def test_saturated_window_reports_nearer_than_its_range(firmware_build, tmp_path):
    with _board(firmware_build, tmp_path / "e.bin") as vb, MonaClient.open(vb.port) as c:
        c.handshake()
        c.set_correction(CORR)
        vb.set_neighbour(0.0, 5.0)
        vb.set_ambient(4800.0)  # IR1 clips: the sum is an underestimate
        c.read_raw(2)
        b = c.get_bearing()
        assert b.saturated & 0b1
        assert b.range_status == "NEARER" and b.range_01mm > 0  # an upper bound, flagged


def test_an_unresolved_sector_reports_no_range_and_a_corrected_bearing(
    firmware_build, kernel_library, tmp_path
):
    """G = -128 at the 15 deg node: neighbours at 18 and 22 deg (raw bearings on its two
    segments) read range NONE and 0 with the bearing still corrected, one at -20 deg keeps its
    range; all three as the host kernel says."""
    g = list(CORR.gain_q5)
    g[6] = correction.UNRESOLVED
    corr = replace(CORR, gain_q5=tuple(g))
    with _board(firmware_build, tmp_path / "e.bin") as vb, MonaClient.open(vb.port) as c:
        c.handshake()
        c.set_weights(WEIGHTS)
        c.set_correction(corr)
        got = {}
        for bearing in (18.0, 22.0, -20.0):
            vb.set_neighbour(bearing, 10.0)
            c.read_raw(2)
            b = c.get_bearing()
            want = correction.range_batch(np.array([b.s]), [b.saturated], WEIGHTS, corr)
            assert (b.angle_bam16, b.range_01mm) == (want.angle[0], want.range_01mm[0])
            assert b.range_status == list(correction.RANGE_STATUS)[want.status[0]]
            got[bearing] = b
    raw = kernel.bearing_batch_raw(np.array([got[18.0].s]), WEIGHTS)[0][0]
    assert got[18.0].angle_bam16 != raw  # corrected
    assert all(got[a].range_status == "NONE" and got[a].range_01mm == 0 for a in (18.0, 22.0))
    assert got[-20.0].range_status == "OK" and got[-20.0].range_01mm > 0


def test_a_bad_correction_is_refused_and_nothing_is_written(firmware_build, tmp_path):
    err = PROTOCOL.enums["error"]
    with _board(firmware_build, tmp_path / "e.bin") as vb, MonaClient.open(vb.port) as c:
        c.handshake()
        before = vb.eeprom_bytes()
        for flags, h in [(2, CORR.range_q11), (4, CORR.range_q11), (1, (-1,) * 9)]:
            with pytest.raises(DeviceError) as exc:
                c.request(
                    "SET_CORRECTION",
                    flags=flags,
                    emitter_gain=16384,
                    range_h=h,
                    gain_g=CORR.gain_q5,
                    bearing_c=CORR.bearing_steps,
                )
            assert exc.value.code == err["OUT_OF_RANGE"]
        assert vb.eeprom_bytes() == before
        assert c.correction_state()[0] == "DEFAULTS"


def test_range_is_bit_exact_with_the_firmware_on_random_vectors(
    firmware_build, kernel_library, tmp_path
):
    """Injected counts (the virtual board's set_raw) of every magnitude: the firmware's
    corrected angle, range and range status equal the host's for each reported set."""
    rng = np.random.default_rng(21)
    with _board(firmware_build, tmp_path / "e.bin") as vb, MonaClient.open(vb.port) as c:
        c.handshake()
        c.set_weights(WEIGHTS)
        c.set_correction(CORR)
        seen: dict[tuple, tuple] = {}
        while len(seen) < 150:
            scale = rng.choice([16, 128, 1024])
            vb.set_raw(rng.integers(0, scale, 8))
            b = c.get_bearing()
            seen[(b.s, b.saturated)] = (b.angle_bam16, b.range_01mm, b.range_status)
    s = np.array([k[0] for k in seen])
    sat = np.array([k[1] for k in seen])
    want = correction.range_batch(s, sat, WEIGHTS, CORR)
    names = list(correction.RANGE_STATUS)
    got = list(seen.values())
    assert [g[0] for g in got] == want.angle.tolist()
    assert [g[1] for g in got] == want.range_01mm.tolist()
    assert [g[2] for g in got] == [names[v] for v in want.status]
    assert sum(g[2] == "OK" for g in got) > 50
