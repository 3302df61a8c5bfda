"""The demo pipeline (make demo): a quick bearing-only run asserts what it writes; the full
demo, CCPU included, is a slow campaign."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from theodolite.dev.demo.steps import Steps
from theodolite.errors import TheodoliteError

REPO = Path(__file__).resolve().parent.parent
FITS = ["eta ga", "eta lsq", "eta-lambda ga", "eta-lambda lsq"]


def _demo(out: Path, *args: str, timeout: int) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "theodolite.dev.demo", "--out", str(out), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=REPO,
    )


@pytest.mark.host
def test_failed_step_is_reported_and_its_dependents_skipped(capsys):
    steps = Steps(3)

    def broken():
        raise TheodoliteError("no board")

    assert steps.run("start", broken) is None
    assert steps.run("collect", lambda: 1, needs=("start",)) is None
    assert steps.run("laser", lambda: 2) == 2
    status = [(r.name, r.status) for r in steps.records]
    assert status == [("start", "failed"), ("collect", "skipped"), ("laser", "ok")]
    err = capsys.readouterr().err
    assert "FAILED" in err and "no board" in err and "SKIPPED (needs start" in err


@pytest.mark.avr
def test_quick_bearing_demo_writes_tables_and_plots(firmware_build, tmp_path):
    proc = _demo(tmp_path, "--quick", "--no-laser", timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "theodolite demo summary" in proc.stdout
    bearing = tmp_path / "bearing"
    tables = json.loads((bearing / "tables_4_6_10.json").read_text())
    assert list(tables) == ["uncalibrated", *FITS]
    for row in tables.values():
        assert row["M"] == 6  # quick held-out plan: 3 angles x 2 distances x 1 repeat
        assert set(row["mean_error_by_angle"]) == {"-30", "0", "30"}
        assert row["host_vs_board_max_deg"] == 0.0  # the host kernel is bit-exact
    assert all(tables[f]["train_rms_deg"] < tables["uncalibrated"]["train_rms_deg"] for f in FITS)
    layout = json.loads((bearing / "table_9.json").read_text())
    assert list(layout) == ["eta-lambda ga", "eta-lambda lsq"]
    for moves in layout.values():
        assert [m["sensor"] for m in moves] == ["IR1", "IR2", "IR3", "IR7", "IR8"]
        for m in moves:
            assert m["alpha_deg"] == pytest.approx(abs(m["lambda"] * m["psi_deg"] - m["psi_deg"]))
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [s["status"] for s in summary["steps"]] == ["ok"] * 8
    assert summary["headline"]["persisted_after_reset"] is True
    assert summary["headline"]["corrected_ratio"] > 0
    corrected = json.loads((bearing / "tables_4_6_10_corrected.json").read_text())
    assert corrected["agreement"]["host_vs_board_max_deg"] == 0.0  # bit-exact on board
    assert corrected["agreement"]["range_host_vs_board_max_01mm"] == 0
    assert corrected["agreement"]["range_status_agree"] is True
    ranges = json.loads((bearing / "range_by_distance.json").read_text())
    assert set(ranges) == {"6.5", "12.5", "all"}
    assert "range_rel_rms" in ranges["all"] and "range_flagged_share" in ranges["6.5"]
    for name in ("dataset_paper.csv", "eeprom.bin", "calibration.md", "tables_4_6_10.md"):
        assert (bearing / name).stat().st_size > 0
    pngs = sorted(p.name for p in bearing.glob("*.png"))
    assert "error_vs_distance_uncalibrated.png" in pngs and "fitness_eta_lambda.png" in pngs
    assert (tmp_path / "summary.md").read_text().startswith("## theodolite demo summary")


@pytest.mark.hdl
def test_quick_laser_demo_tracks_the_path_and_measures_tracking(tmp_path):
    proc = _demo(tmp_path, "--quick", "--no-bearing", timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    laser = tmp_path / "laser"
    path = json.loads((laser / "arm_path.json").read_text())
    assert path["simulator"] == "icarus" and path["fixes"] == 3
    # quick scale: 1024 counts x 8 clocks, one clock is 0.044 deg, about 0.8 mm at 1 m
    assert all(p["crc_errors"] == 0 and p["ccpu_error_mm"] < 4.0 for p in path["points"])
    assert "first_point_rx" not in path  # the cross-check's bytes are not written out
    tracking = json.loads((laser / "tracking.json").read_text())
    # one tracking interval at this scale: faster than acquisition's 3; colliding windows
    # (served next turn) can add part of a revolution. The <= 1.2 target is the bench's.
    assert tracking["revs_per_fix"] < 2.0
    summary = json.loads((tmp_path / "summary.json").read_text())
    names = [s["name"] for s in summary["steps"]]
    assert "Icarus cross-check: the same UART bytes" not in names  # --quick: Icarus alone
    assert all(s["status"] == "ok" for s in summary["steps"])
    assert (laser / "arm_path_3d.png").stat().st_size > 0


@pytest.mark.avr
@pytest.mark.hdl
@pytest.mark.slow
def test_full_demo(firmware_build, tmp_path):
    proc = _demo(tmp_path, timeout=1800)
    assert proc.returncode == 0, proc.stderr[-3000:]
    path = json.loads((tmp_path / "laser" / "arm_path.json").read_text())
    assert len(path["points"]) == 27
    assert path["fixes"] == 27
    assert (tmp_path / "laser" / "arm_path_3d.png").stat().st_size > 0
    assert path["simulator"] == "verilator" and path["scale"].startswith("20504 counts/rev")
    check = json.loads((tmp_path / "laser" / "cross_check.json").read_text())
    assert check["same_bytes"] is True and check["bytes"] > 100
    tracking = json.loads((tmp_path / "laser" / "tracking.json").read_text())
    assert tracking["counts_per_rev"] == 20504 and tracking["revs_per_fix"] <= 1.2
    tables = json.loads((tmp_path / "bearing" / "tables_4_6_10.json").read_text())
    assert tables["uncalibrated"]["M"] == 150
    assert tables["eta-lambda lsq"]["rms_deg"] < tables["uncalibrated"]["rms_deg"]
