"""Laser triangulation: round trip against the forward model, Jacobian, degenerate geometry."""

from __future__ import annotations

import numpy as np
import pytest

from theodolite.errors import TheodoliteError
from theodolite.laser.geometry import (
    GeometryError,
    forward_angles,
    jacobian,
    triangulate,
    wrap_phi_d,
)

pytestmark = pytest.mark.host

BASELINE = 400.0


def workspace_points(n, seed=1):
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [rng.uniform(100, 3000, n), rng.uniform(-1500, 1500, n), rng.uniform(-1000, 1000, n)]
    )


def test_round_trip_random_workspace_points():
    points = workspace_points(20000)
    back = triangulate(*forward_angles(points, BASELINE), BASELINE)
    assert back.shape == points.shape
    assert np.max(np.abs(back - points)) < 1e-6


def test_guide_formulas_on_a_hand_worked_point():
    # x = 300, y = 0, z = -300 with l = 400: phi_A = phi_C = atan2(300, 200), phi_D = 45 deg.
    phi = np.arctan2(300.0, 200.0)
    np.testing.assert_allclose(
        triangulate(phi, phi, np.pi / 4, BASELINE), [300.0, 0.0, -300.0], atol=1e-9
    )


def test_raw_sweep_angle_above_270_is_the_upper_region():
    p = np.array([500.0, 120.0, 250.0])
    a, c, d = forward_angles(p, BASELINE)
    assert d < 0
    np.testing.assert_allclose(triangulate(a, c, d + 2 * np.pi, BASELINE), p, atol=1e-9)
    assert wrap_phi_d(3 * np.pi / 2 + 0.1) == pytest.approx(-np.pi / 2 + 0.1)


def test_broadcasting_scalar_baseline_and_mixed_shapes():
    a, c, d = forward_angles(workspace_points(6).reshape(2, 3, 3), BASELINE)
    out = triangulate(a, c, d[0, 0], BASELINE)
    assert out.shape == (2, 3, 3)


def test_jacobian_matches_finite_differences():
    p = np.array([[800.0, -300.0, 200.0], [1500.0, 700.0, -900.0]])
    angles = np.array(forward_angles(p, BASELINE))
    jac = jacobian(*angles, BASELINE)
    h = 1e-7
    for k in range(3):
        step = np.zeros((3, 1))
        step[k] = h
        num = (
            triangulate(*(angles + step), BASELINE) - triangulate(*(angles - step), BASELINE)
        ) / (2 * h)
        np.testing.assert_allclose(jac[..., :, k], num, rtol=1e-5, atol=1e-3)


@pytest.mark.parametrize(
    "angles_deg, words",
    [
        ((0.0, 60.0, 10.0), "phi_A must lie inside (0, 180)"),
        ((60.0, 180.0, 10.0), "phi_C must lie inside (0, 180)"),
        ((100.0, 100.0, 10.0), "behind"),
        ((90.0, 89.99, 10.0), "nearly parallel"),
        ((60.0, 60.0, 90.0), "phi_D must lie inside (-90, 90)"),
        ((60.0, 60.0, -120.0), "phi_D"),
        ((float("nan"), 60.0, 0.0), "finite"),
    ],
)
def test_degenerate_geometry_is_a_clear_error(angles_deg, words):
    with pytest.raises(GeometryError, match=words.replace("(", r"\(").replace(")", r"\)")):
        triangulate(*np.deg2rad(angles_deg), BASELINE)


def test_degenerate_element_in_an_array_is_reported_with_its_index():
    a = np.deg2rad([60.0, 60.0, 100.0])
    c = np.deg2rad([60.0, 60.0, 100.0])
    with pytest.raises(GeometryError, match="first at flat index 2"):
        triangulate(a, c, 0.0, BASELINE)


def test_bad_baseline_and_points_behind_are_rejected():
    assert issubclass(GeometryError, TheodoliteError)
    with pytest.raises(GeometryError, match="baseline"):
        triangulate(1.0, 1.0, 0.0, -5.0)
    with pytest.raises(GeometryError, match="x > 0"):
        forward_angles([-10.0, 0.0, 0.0], BASELINE)
