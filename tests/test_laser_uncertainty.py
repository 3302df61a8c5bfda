"""Uncertainty propagation: covariance against Monte-Carlo, GDOP, and the two CLI commands."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from theodolite.laser.geometry import forward_angles
from theodolite.laser.uncertainty import monte_carlo, propagate, propagate_point

pytestmark = pytest.mark.host

BASELINE = 400.0


def laser(*args):
    return subprocess.run(
        [sys.executable, "-m", "theodolite.cli", "laser", *args], capture_output=True, text=True
    )


@pytest.mark.parametrize("sigma_deg", [0.0205, 0.1])
@pytest.mark.parametrize("point", [(1000.0, 200.0, -300.0), (600.0, -500.0, 400.0)])
def test_analytic_covariance_agrees_with_monte_carlo(point, sigma_deg):
    sigma = np.deg2rad(sigma_deg)
    analytic = propagate_point(np.array(point), BASELINE, sigma)
    mc = monte_carlo(np.array(point), BASELINE, sigma, 100_000, np.random.default_rng(3))
    np.testing.assert_allclose(mc.std_mm, analytic.std_mm, rtol=0.05)
    # Correlations too, not only the diagonal: compare the covariance in units of the stds.
    scale = np.outer(analytic.std_mm, analytic.std_mm)
    np.testing.assert_allclose(mc.cov_mm2 / scale, analytic.cov_mm2 / scale, atol=0.05)


def test_std_scales_with_sigma_and_gdop_does_not():
    p = np.array([800.0, 100.0, 50.0])
    small = propagate_point(p, BASELINE, 1e-4)
    big = propagate_point(p, BASELINE, 3e-4)
    np.testing.assert_allclose(big.std_mm, 3 * small.std_mm)
    assert big.gdop == pytest.approx(small.gdop)
    assert small.gdop > 1.0


def test_per_laser_sigma_only_phi_d_noise_moves_only_z():
    angles = forward_angles(np.array([700.0, 50.0, -200.0]), BASELINE)
    u = propagate(*angles, BASELINE, [0.0, 0.0, 1e-3])
    assert u.std_mm[0] == 0 and u.std_mm[1] == 0 and u.std_mm[2] > 0


def test_cli_triangulate_json_has_the_documented_keys():
    a, c, d = np.rad2deg(forward_angles(np.array([900.0, -100.0, 300.0]), BASELINE))
    proc = laser(
        "triangulate",
        "--baseline",
        "400",
        "--angles",
        f"{a},{c},{d}",
        "--sigma-deg",
        "0.02",
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert set(out) == {"position_mm", "std_mm", "cov_mm2", "gdop"}
    np.testing.assert_allclose(out["position_mm"], [900.0, -100.0, 300.0], atol=1e-6)
    assert np.array(out["cov_mm2"]).shape == (3, 3) and out["gdop"] > 0


@pytest.mark.parametrize(
    "args, words",
    [
        (["--angles", "100,100,0"], "behind"),
        (["--angles", "60,60"], "3 comma-separated numbers"),
        (["--angles", "60,x,5"], "3 comma-separated numbers"),
        (["--angles", "0,60,5"], "phi_A"),
        (["--angles", "60,60,5", "--sigma-deg", "0.1,0.2"], "one std or three"),
        (["--angles", "60,60,5", "--sigma-deg", "-0.1"], "must be >= 0"),
    ],
)
def test_cli_triangulate_bad_input_is_one_line(args, words):
    proc = laser("triangulate", "--baseline", "400", *args)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith("error:") and words in proc.stderr
    assert proc.stderr.count("\n") == 1


def test_cli_error_reports_analytic_and_monte_carlo_within_5_percent():
    proc = laser(
        "error",
        "--position",
        "1500,300,-400",
        "--baseline",
        "400",
        "--sigma-deg",
        "0.1",
        "--samples",
        "50000",
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    np.testing.assert_allclose(out["mc_over_analytic"], 1.0, atol=0.05)
    assert np.array(out["sensitivity_mm_per_deg"]).shape == (3, 3)
    text = laser("error", "--position", "1500,300,-400", "--baseline", "400", "--samples", "5000")
    assert "Monte-Carlo" in text.stdout and "sensitivity" in text.stdout


def test_cli_per_laser_sigma_matches_the_library():
    a, c, d = 60.0, 60.0, 300.0  # a raw D sweep above 270 deg: the point is above the lasers
    proc = laser(
        "triangulate",
        "--baseline",
        "400",
        "--angles",
        f"{a},{c},{d}",
        "--sigma-deg",
        "0.02,0.02,0.03",
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    want = propagate(*np.deg2rad([a, c, d]), BASELINE, np.deg2rad([0.02, 0.02, 0.03]))
    np.testing.assert_allclose(out["cov_mm2"], want.cov_mm2)
    assert out["position_mm"][2] > 0
