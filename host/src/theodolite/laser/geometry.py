"""Laser-frame geometry: the inverse (triangulation) and forward models and their Jacobian.

Frame (GUIDE section 2): lasers A, D, C on the y axis at y = -l/2, 0, +l/2, x into the
workspace, z completing a right-handed frame. Geometric angles, in radians throughout this
module:

    phi_a = atan2(x, y + l/2)      phi_c = atan2(x, l/2 - y)      phi_d = atan2(-z, x)

The thesis measures theta_A = pi - phi_a, theta_C = pi - phi_c and theta_2 = pi/2 - phi_d;
its Eq. 3.1-3.4 and the second region (theta_2 > 180 deg, Eq. 3.5-3.7) both become the single
inverse below once phi_d is wrapped into (-pi, pi]: raw sweep angles just above 270 deg and
just below 90 deg are the same half-space x > 0, above and below the plane of the lasers.

Every function broadcasts over numpy arrays. Degenerate geometry raises GeometryError; no
function returns inf or NaN.
"""

from __future__ import annotations

import numpy as np

from theodolite.errors import TheodoliteError

# Smallest angle (radians) the geometry accepts between two things that must not coincide:
# the rays from A and C at the receiver, a ray and the laser line, the D ray and the y-z
# plane. 0.05 deg puts the farthest accepted point at about 1150 baselines from the lasers.
MIN_ANGLE_RAD = np.deg2rad(0.05)


class GeometryError(TheodoliteError):
    """Angles or points for which the laser geometry has no (well-conditioned) answer."""


def wrap_phi_d(phi_d):
    """phi_d wrapped into (-pi, pi], so a raw sweep angle in (3pi/2, 2pi) becomes negative."""
    phi_d = np.asarray(phi_d, dtype=float)
    return np.pi - np.mod(np.pi - phi_d, 2.0 * np.pi)


def _first_bad(mask) -> str:
    bad = np.flatnonzero(np.ravel(mask))
    where = (
        ""
        if np.ndim(mask) == 0
        else f" ({bad.size} of {np.size(mask)}, first at flat index {bad[0]})"
    )
    return where


def _check_angles(phi_a, phi_c, phi_d, min_angle: float) -> None:
    gap = np.pi - phi_a - phi_c  # angle between the A and C rays at the receiver
    fine = (phi_a > min_angle) & (phi_c > min_angle) & (gap >= min_angle)
    fine &= np.abs(phi_d) < np.pi / 2 - min_angle  # NaN fails every comparison
    if fine.all():
        return  # the common case in one pass; the checks below only name the problem
    finite = np.isfinite(phi_a) & np.isfinite(phi_c) & np.isfinite(phi_d)
    if not np.all(finite):
        raise GeometryError(f"angles must be finite numbers{_first_bad(~finite)}")
    for name, phi in (("phi_A", phi_a), ("phi_C", phi_c)):
        bad = (phi <= min_angle) | (phi >= np.pi - min_angle)
        if np.any(bad):
            raise GeometryError(
                f"{name} must lie inside (0, 180) deg, at least {np.rad2deg(min_angle):g} deg "
                f"from the laser line{_first_bad(bad)}; check the zero offset and direction"
            )
    behind = gap <= 0.0
    if np.any(behind):
        raise GeometryError(
            "phi_A + phi_C >= 180 deg: the A and C rays do not meet in front of the laser "
            f"line (point behind it or at infinity){_first_bad(behind)}"
        )
    parallel = gap < min_angle
    if np.any(parallel):
        raise GeometryError(
            f"the A and C rays are nearly parallel (meet at < {np.rad2deg(min_angle):g} deg): "
            f"the point is too far for this baseline{_first_bad(parallel)}"
        )
    steep = np.abs(phi_d) >= np.pi / 2 - min_angle
    if np.any(steep):
        raise GeometryError(
            "phi_D must lie inside (-90, 90) deg (raw sweep (270, 360) or [0, 90)), at least "
            f"{np.rad2deg(min_angle):g} deg from the vertical{_first_bad(steep)}"
        )


def triangulate(phi_a, phi_c, phi_d, baseline_mm, *, min_angle_rad: float = MIN_ANGLE_RAD):
    """Geometric angles (radians) -> points (..., 3) in mm; Eq. 3.1-3.7 in the GUIDE's angles."""
    base = float(baseline_mm)
    if not np.isfinite(base) or base <= 0.0:
        raise GeometryError(f"baseline must be a positive length in mm, got {baseline_mm!r}")
    phi_a, phi_c, phi_d = np.broadcast_arrays(
        np.asarray(phi_a, dtype=float), np.asarray(phi_c, dtype=float), wrap_phi_d(phi_d)
    )
    _check_angles(phi_a, phi_c, phi_d, min_angle_rad)
    # x = l / (cot A + cot C) = l sin A sin C / sin(A + C): no division by tan near 90 deg.
    sin_a = np.sin(phi_a)
    x = base * sin_a * np.sin(phi_c) / np.sin(phi_a + phi_c)
    out = np.empty(phi_a.shape + (3,))
    out[..., 0] = x
    out[..., 1] = x * np.cos(phi_a) / sin_a - 0.5 * base
    out[..., 2] = -x * np.tan(phi_d)
    return out


def forward_angles(points_mm, baseline_mm) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points (..., 3) in mm -> (phi_a, phi_c, phi_d) in radians: the measurement model."""
    p = np.asarray(points_mm, dtype=float)
    if p.shape[-1:] != (3,):
        raise GeometryError(f"points must have shape (..., 3), got {p.shape}")
    base = float(baseline_mm)
    if not np.isfinite(base) or base <= 0.0:
        raise GeometryError(f"baseline must be a positive length in mm, got {baseline_mm!r}")
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    if np.any(x <= 0.0):
        raise GeometryError("points must lie in front of the laser line (x > 0 mm)")
    return np.arctan2(x, y + 0.5 * base), np.arctan2(x, 0.5 * base - y), np.arctan2(-z, x)


def jacobian(phi_a, phi_c, phi_d, baseline_mm, *, min_angle_rad: float = MIN_ANGLE_RAD):
    """d(x, y, z)/d(phi_a, phi_c, phi_d) in mm/rad, shape (..., 3, 3), rows x, y, z.

    From x = l/(cot A + cot C), d cot/d phi = -(1 + cot^2): dx/dA = x^2 (1 + cot^2 A)/l,
    y = x cot A - l/2 and z = -x tan D.
    """
    p = triangulate(phi_a, phi_c, phi_d, baseline_mm, min_angle_rad=min_angle_rad)
    return jacobian_at(p, phi_a, phi_c, phi_d, baseline_mm)


def jacobian_at(p, phi_a, phi_c, phi_d, baseline_mm):
    """jacobian() for angles already triangulated (and so checked) to the points p."""
    base = float(baseline_mm)
    x = p[..., 0]
    phi_a, phi_c, phi_d = np.broadcast_arrays(
        np.asarray(phi_a, dtype=float), np.asarray(phi_c, dtype=float), wrap_phi_d(phi_d)
    )
    csc2_a = 1.0 / np.sin(phi_a) ** 2
    cot_a = np.cos(phi_a) / np.sin(phi_a)
    tan_d = np.tan(phi_d)
    dx_da = x * x * csc2_a / base
    dx_dc = x * x / (base * np.sin(phi_c) ** 2)
    jac = np.zeros(x.shape + (3, 3))
    jac[..., 0, 0] = dx_da
    jac[..., 0, 1] = dx_dc
    jac[..., 1, 0] = dx_da * cot_a - x * csc2_a
    jac[..., 1, 1] = dx_dc * cot_a
    jac[..., 2, 0] = -dx_da * tan_d
    jac[..., 2, 1] = -dx_dc * tan_d
    jac[..., 2, 2] = -x / np.cos(phi_d) ** 2
    return jac
