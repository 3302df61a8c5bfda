"""ccpu_top end to end: the scene model drives the Verilog, the host pipeline decodes frames,
computes angles and triangulates. These are the short versions (a scaled-down revolution of
4096 counts); the 20504-count accuracy runs are marked slow and run in `make -C fpga bench`.

Position checks compare against two references: the true centroid, and the ideal Eq. 5.3
fix computed from the exact pulses (the tetrahedral receiver's own bias, which is not the
CCPU's doing).

Every run is its own simulator process, so the module runs them all first, two at a time
(the machine's two cores), and each test checks its own."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor

import pytest

from theodolite.laser.frames import CommandEncoder
from theodolite.laser.scene import Scene, SceneConfig
from theodolite_hdl import fault_scenarios as fs
from theodolite_hdl.ccpu_bench import BenchConfig
from theodolite_hdl.ccpu_run import build, run

SHORT = dict(clocks_per_count=8, baud=12_000_000)
SHORT_SCENE = {"lines": 1024}
JOBS = 2


def short(mode: str, fixes: int, **scene) -> BenchConfig:
    return BenchConfig(scene={**SHORT_SCENE, **scene}, mode=mode, fixes=fixes, **SHORT)


def flags(result: dict) -> set[str]:
    return {f for fl in result["capture_flags"] for f in fl}


def _stalled() -> BenchConfig:
    cfg = short("acquisition", 5, stalled=2, stall_at_s=0.15)  # more fixes than it can give
    cfg.max_revs = 6.0
    return cfg


def _occluded() -> BenchConfig:
    lit = sorted({p.photo for p in Scene(SceneConfig(**SHORT_SCENE)).pulses()})
    return short("acquisition", 2, occluded=[lit[0]])


def _corrupt_commands() -> BenchConfig:
    good = CommandEncoder().set_mode("acquisition")
    bad = bytearray(good)
    bad[2] ^= 0x40
    cfg = short("acquisition", 1)
    cfg.commands = [bytes(bad).hex(), bytes([0xC0, 0x10, 0xC0]).hex(), good.hex()]
    return cfg


def _slow_uart() -> BenchConfig:
    cfg = BenchConfig(
        scene=dict(SHORT_SCENE), mode="acquisition", fixes=5, clocks_per_count=8, baud=500_000
    )
    cfg.max_revs = 10.0
    return cfg


def _cross_check() -> BenchConfig:
    """At the fault campaign's time scale (fault_scenarios): its Verilator build serves both."""
    return BenchConfig(
        scene={"lines": fs.LINES, "typical": True, "position_mm": [950.0, -120.0, 80.0]},
        mode="tracking",
        fixes=2,
        clocks_per_count=fs.CLOCKS_PER_COUNT,
        baud=fs.BAUD,
    )


# name -> (bench, seed, simulator)
RUNS = {
    "acquisition": (short("acquisition", 2, receiver_scale=0.0), 101, "icarus"),
    "tracking": (short("tracking", 3, typical=True, position_mm=[900, 150, -120]), 102, "icarus"),
    "flicker": (
        short("acquisition", 2, flicker_hz=100.0, reflections=True, chatter=True, seed=4),
        103,
        "icarus",
    ),
    "stalled": (_stalled(), 104, "icarus"),
    "occluded": (_occluded(), 105, "icarus"),
    "corrupt_commands": (_corrupt_commands(), 106, "icarus"),
    "slow_uart": (_slow_uart(), 108, "icarus"),
    "cross_check_icarus": (_cross_check(), 107, "icarus"),
    "cross_check_verilator": (_cross_check(), 107, "verilator"),
}


def _run(name: str) -> dict:
    bench, seed, simulator = RUNS[name]
    return run(bench, seed=seed, simulator=simulator, prebuilt=True)


@pytest.fixture(scope="module")
def results() -> dict:
    """Every run of RUNS, JOBS at a time, each simulator built first and once (parallel runs
    must never rebuild one directory at the same time)."""
    builds = {(str(b.hdl_parameters()), sim): (b, sim) for b, _, sim in RUNS.values()}
    for bench, simulator in builds.values():
        build(bench, simulator)
    with ProcessPoolExecutor(max_workers=JOBS) as pool:
        futures = {name: pool.submit(_run, name) for name in RUNS}
        return {name: f.result() for name, f in futures.items()}


@pytest.mark.hdl
def test_acquisition_point_receiver_is_accurate_and_takes_three_revolutions(results):
    r = results["acquisition"]
    assert len(r["estimates"]) == 2
    # 4096 counts x 8 clocks: one clock is 0.011 deg, about 0.19 mm at 1 m
    assert r["max_error_mm"] < 0.5, r["estimates"]
    assert 2.9 < r["revs_per_fix"] <= 3.05
    assert r["crc_errors"] == 0 and r["stats"]["resyncs"] == 0 and r["stats"]["seq_gaps"] == 0
    assert flags(r) == set()


@pytest.mark.hdl
def test_tracking_with_typical_noise_needs_about_one_revolution_per_fix(results):
    r = results["tracking"]
    assert r["fix_modes"][0] == "acquisition" and len(r["estimates"]) == 3
    assert r["revs_per_fix"] <= 1.25
    assert r["ccpu_max_error_mm"] < 1.0, (r["estimates"], r["ideal_mm"])
    assert r["max_error_mm"] < 30.0  # the tetrahedron's Eq. 5.3 bias is a few mm
    assert "TRACKING" in flags(r)


@pytest.mark.hdl
def test_flicker_chatter_and_reflections_do_not_move_the_fix(results):
    r = results["flicker"]
    assert len(r["estimates"]) == 2
    assert r["ccpu_max_error_mm"] < 1.0
    assert "REFLECTION" in flags(r)  # reported, and the widest pulse was used


@pytest.mark.hdl
def test_stalled_motor_is_reported_and_the_others_keep_running(results):
    r = results["stalled"]
    assert len(r["estimates"]) <= 1  # the stall came before the second fix
    assert "STALL" in flags(r)
    assert any("STALL_D" in f for f in r["status_faults"])
    assert r["captures"] >= 5  # lasers A and C are still measured


@pytest.mark.hdl
def test_an_occluded_photodiode_leaves_the_others(results):
    r = results["occluded"]
    assert len(r["estimates"]) == 2 and r["ccpu_max_error_mm"] < 1.0


@pytest.mark.hdl
def test_corrupt_commands_are_counted_and_ignored(results):
    r = results["corrupt_commands"]
    assert len(r["estimates"]) == 1
    assert any("COMMAND_ERROR" in f for f in r["status_faults"])


@pytest.mark.hdl
def test_a_uart_too_slow_for_the_frames_drops_whole_frames_and_says_so(results):
    """500 kbaud drains about one frame a revolution against two made (a CAPTURE and a STATUS):
    the queue fills, new CAPTURE frames are dropped whole, STATUS reports it, and every frame
    that is sent still arrives intact and in sequence."""
    r = results["slow_uart"]
    assert any("FRAME_DROPPED" in f for f in r["status_faults"]), r["status_faults"]
    assert r["captures"] >= 2
    assert r["crc_errors"] == 0 and r["stats"]["resyncs"] == 0 and r["stats"]["seq_gaps"] == 0


@pytest.mark.hdl
def test_verilator_sends_the_same_bytes_as_icarus(results):
    """The fast simulator is only worth using if it runs the same design: every UART byte the
    CCPU sends, and when, must match Icarus on a run with noise and tracking commands."""
    icarus, verilator = results["cross_check_icarus"], results["cross_check_verilator"]
    assert len(icarus["estimates"]) == 2 and icarus["frames"] > 10
    assert verilator["rx"] == icarus["rx"]
    assert verilator["estimates"] == icarus["estimates"]
