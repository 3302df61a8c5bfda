"""ccpu_top end to end: the scene model drives the Verilog, the host pipeline decodes frames,
computes angles and triangulates. These are the short versions (a scaled-down revolution of
4096 counts); the 20504-count accuracy runs are marked slow and run in `make -C fpga bench`.

Position checks compare against two references: the true centroid, and the ideal Eq. 5.3
fix computed from the exact pulses (the tetrahedral receiver's own bias, which is not the
CCPU's doing)."""

from __future__ import annotations

import pytest

from theodolite.laser.scene import Scene, SceneConfig
from theodolite_hdl.ccpu_bench import BenchConfig
from theodolite_hdl.ccpu_run import run

SHORT = dict(clocks_per_count=8, baud=12_000_000)
SHORT_SCENE = {"lines": 1024}


def short(mode: str, fixes: int, **scene) -> BenchConfig:
    return BenchConfig(scene={**SHORT_SCENE, **scene}, mode=mode, fixes=fixes, **SHORT)


def flags(result: dict) -> set[str]:
    return {f for fl in result["capture_flags"] for f in fl}


@pytest.mark.hdl
def test_acquisition_point_receiver_is_accurate_and_takes_three_revolutions():
    r = run(short("acquisition", 3, receiver_scale=0.0), seed=101)
    assert len(r["estimates"]) == 3
    # 4096 counts x 8 clocks: one clock is 0.011 deg, about 0.19 mm at 1 m
    assert r["max_error_mm"] < 0.5, r["estimates"]
    assert 2.9 < r["revs_per_fix"] <= 3.05
    assert r["crc_errors"] == 0 and r["stats"]["resyncs"] == 0 and r["stats"]["seq_gaps"] == 0
    assert flags(r) == set()


@pytest.mark.hdl
def test_tracking_with_typical_noise_needs_about_one_revolution_per_fix():
    r = run(short("tracking", 4, typical=True, position_mm=[900.0, 150.0, -120.0]), seed=102)
    assert r["fix_modes"][0] == "acquisition" and len(r["estimates"]) == 4
    assert r["revs_per_fix"] <= 1.25
    assert r["ccpu_max_error_mm"] < 1.0, (r["estimates"], r["ideal_mm"])
    assert r["max_error_mm"] < 30.0  # the tetrahedron's Eq. 5.3 bias is a few mm
    assert "TRACKING" in flags(r)


@pytest.mark.hdl
def test_flicker_chatter_and_reflections_do_not_move_the_fix():
    r = run(
        short("acquisition", 2, flicker_hz=100.0, reflections=True, chatter=True, seed=4),
        seed=103,
    )
    assert len(r["estimates"]) == 2
    assert r["ccpu_max_error_mm"] < 1.0
    assert "REFLECTION" in flags(r)  # reported, and the widest pulse was used


@pytest.mark.hdl
def test_stalled_motor_is_reported_and_the_others_keep_running():
    cfg = short("acquisition", 5, stalled=2, stall_at_s=0.15)  # more fixes than it can give
    cfg.max_revs = 9.0
    r = run(cfg, seed=104)
    assert len(r["estimates"]) <= 1  # the stall came before the second fix
    assert "STALL" in flags(r)
    assert any("STALL_D" in f for f in r["status_faults"])
    assert r["captures"] >= 5  # lasers A and C are still measured


@pytest.mark.hdl
def test_an_occluded_photodiode_leaves_the_others():
    scene = Scene(SceneConfig(lines=1024))
    lit = sorted({p.photo for p in scene.pulses()})
    r = run(short("acquisition", 2, occluded=[lit[0]]), seed=105)
    assert len(r["estimates"]) == 2 and r["ccpu_max_error_mm"] < 1.0


@pytest.mark.hdl
def test_corrupt_commands_are_counted_and_ignored():
    from theodolite.laser.frames import CommandEncoder

    good = CommandEncoder().set_mode("acquisition")
    bad = bytearray(good)
    bad[2] ^= 0x40
    cfg = short("acquisition", 1)
    cfg.commands = [bytes(bad).hex(), bytes([0xC0, 0x10, 0xC0]).hex(), good.hex()]
    r = run(cfg, seed=106)
    assert len(r["estimates"]) == 1
    assert any("COMMAND_ERROR" in f for f in r["status_faults"])


@pytest.mark.hdl
def test_a_uart_too_slow_for_the_frames_drops_whole_frames_and_says_so():
    """500 kbaud drains about one frame a revolution against two made (a CAPTURE and a STATUS):
    the queue fills, new CAPTURE frames are dropped whole, STATUS reports it, and every frame
    that is sent still arrives intact and in sequence."""
    cfg = BenchConfig(
        scene=dict(SHORT_SCENE), mode="acquisition", fixes=5, clocks_per_count=8, baud=500_000
    )
    cfg.max_revs = 10.0
    r = run(cfg, seed=108)
    assert any("FRAME_DROPPED" in f for f in r["status_faults"]), r["status_faults"]
    assert r["captures"] >= 2
    assert r["crc_errors"] == 0 and r["stats"]["resyncs"] == 0 and r["stats"]["seq_gaps"] == 0


@pytest.mark.hdl
def test_verilator_sends_the_same_bytes_as_icarus():
    """The fast simulator is only worth using if it runs the same design: every UART byte the
    CCPU sends, and when, must match Icarus on a run with noise and tracking commands."""
    cfg = short("tracking", 2, typical=True, position_mm=[950.0, -120.0, 80.0])
    icarus = run(cfg, seed=107, simulator="icarus")
    verilator = run(cfg, seed=107, simulator="verilator")
    assert len(icarus["estimates"]) == 2 and icarus["frames"] > 10
    assert verilator["rx"] == icarus["rx"]
    assert verilator["estimates"] == icarus["estimates"]
