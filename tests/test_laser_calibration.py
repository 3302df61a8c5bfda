"""calibrate-geometry: recovers offsets and baseline from readings, refuses when it must."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from theodolite.laser.calibration import CalibrationError, Points, calibrate, load_points
from theodolite.laser.geometry import forward_angles
from theodolite.laser.setup import LASERS, LaserMapping, Setup, load_setup, save_setup

pytestmark = pytest.mark.host

TRUE = Setup().with_changes(
    baseline_mm=412.0,
    lasers={"A": LaserMapping(37.5, 1), "C": LaserMapping(-121.0, -1), "D": LaserMapping(200.0, 1)},
    tool_offset_mm=(0.0, 0.0, 25.0),
)


def readings(known, setup=TRUE, noise_deg=0.0, seed=0):
    """Raw angles a CCPU would report at known tool points under the true setup."""
    receiver = np.asarray(known) - np.asarray(setup.tool_offset_mm)
    phi = forward_angles(receiver, setup.baseline_mm)
    rng = np.random.default_rng(seed)
    raw = [
        setup.lasers[k].raw_rad(p) + np.deg2rad(noise_deg) * rng.standard_normal(len(known))
        for k, p in zip(LASERS, phi, strict=True)
    ]
    return Points(np.asarray(known, float), np.stack(raw, axis=1), tuple(range(2, 2 + len(known))))


GRID = [[x, y, z] for x in (600.0, 1200.0) for y in (-400.0, 300.0) for z in (-200.0, 350.0)]


def start_setup():
    # Directions and tool offset known; offsets and baseline wrong.
    return TRUE.with_changes(
        baseline_mm=400.0, lasers={k: LaserMapping(0.0, TRUE.lasers[k].direction) for k in LASERS}
    )


def test_recovers_zero_offsets_with_known_baseline():
    cal = calibrate(readings(GRID), start_setup().with_changes(baseline_mm=412.0))
    for k in LASERS:
        got = cal.setup.lasers[k].zero_offset_deg
        assert np.mod(got - TRUE.lasers[k].zero_offset_deg + 180, 360) - 180 == pytest.approx(
            0, abs=1e-7
        )
    assert np.max(np.abs(cal.residual_mm)) < 1e-6


def test_recovers_baseline_under_noise_with_honest_residuals():
    cal = calibrate(readings(GRID, noise_deg=0.01, seed=4), start_setup(), fit_baseline=True)
    assert cal.unknowns[-1] == "baseline"
    assert abs(cal.setup.baseline_mm - 412.0) < 4 * cal.std[-1] + 1e-9
    assert 0.003 < cal.rms_deg < 0.02  # the residuals show the noise, not zero
    assert cal.residual_deg.shape == (len(GRID), 3)


def test_refuses_too_few_distinct_points():
    pts = readings([[800.0, 0.0, 0.0]] * 4)
    with pytest.raises(CalibrationError, match="distinct known points, got 1"):
        calibrate(pts, start_setup())


def test_refuses_baseline_when_points_differ_only_in_z():
    pts = readings([[900.0, 100.0, z] for z in (-300.0, 0.0, 300.0, 500.0)])
    calibrate(pts, start_setup())  # offsets alone are fine
    with pytest.raises(CalibrationError, match="do not constrain .*baseline.*spread the points"):
        calibrate(pts, start_setup(), fit_baseline=True)


def write_csv(path, pts):
    rows = ["# known points and raw readings", "x_mm,y_mm,z_mm,raw_a_deg,raw_c_deg,raw_d_deg"]
    for p, r in zip(pts.known_mm, np.rad2deg(pts.raw_rad), strict=True):
        rows.append(",".join(f"{v:.10f}" for v in (*p, *r)))
    path.write_text("\n".join(rows) + "\n")


def test_cli_writes_calibrated_setup(tmp_path):
    write_csv(tmp_path / "pts.csv", readings(GRID, noise_deg=0.005))
    save_setup(start_setup(), tmp_path / "s.toml")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "theodolite.cli",
            "laser",
            "calibrate-geometry",
            str(tmp_path / "pts.csv"),
            "--setup",
            str(tmp_path / "s.toml"),
            "-o",
            str(tmp_path / "s2.toml"),
            "--fit-baseline",
            "--json",
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert len(out["residual_mm"]) == len(GRID)
    assert load_setup(tmp_path / "s2.toml").baseline_mm == pytest.approx(412.0, abs=1.0)


def test_bad_csv_names_the_line(tmp_path):
    path = tmp_path / "pts.csv"
    path.write_text("x_mm,y_mm,z_mm,raw_a_deg,raw_c_deg,raw_d_deg\n1,2,3,4,5,6\n1,2,x,4,5,6\n")
    with pytest.raises(CalibrationError, match=r"pts.csv:3: expected 6 numbers"):
        load_points(path)
    path.write_text("x,y,z\n")
    with pytest.raises(CalibrationError, match="header lacks x_mm"):
        load_points(path)
