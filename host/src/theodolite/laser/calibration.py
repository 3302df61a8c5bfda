"""calibrate-geometry: per-laser zero offsets (and optionally the baseline) from known points.

Input: readings of the raw sweep angles at >= 3 points whose coordinates are known in the laser
frame (the reported point, i.e. the tool tip; the setup's tool offset is taken off to get the
receiver centroid). CSV with a header, '#' comments allowed:

    x_mm,y_mm,z_mm,raw_a_deg,raw_c_deg,raw_d_deg

Model: phi_k = zero_offset_k + direction_k * raw_k must equal the forward model's phi_k(p, l).
The residuals (wrapped angle differences, radians) are minimised by scipy's least_squares. The
unknowns are identifiable when the residual Jacobian has full column rank; the fit refuses when
its scaled condition number is too large, naming the unknown that the points leave free.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from theodolite.errors import TheodoliteError
from theodolite.fileio import read_text
from theodolite.laser.geometry import forward_angles, triangulate
from theodolite.laser.setup import LASERS, LaserMapping, Setup

COLUMNS = ("x_mm", "y_mm", "z_mm", "raw_a_deg", "raw_c_deg", "raw_d_deg")
MIN_POINTS = 3
# Two points closer than this count as one when judging whether there are enough points.
DISTINCT_MM = 1.0
# Above this condition number (columns scaled to unit norm) an unknown is not constrained.
MAX_CONDITION = 1e4


class CalibrationError(TheodoliteError):
    """Calibration points that are unreadable or do not constrain the unknowns."""


@dataclass(frozen=True)
class Points:
    known_mm: np.ndarray  # (n, 3) reported (tool) points
    raw_rad: np.ndarray  # (n, 3) raw sweep angles of A, C, D
    lines: tuple  # CSV line number of each point


def load_points(path: Path | str) -> Points:
    path = Path(path)
    text = read_text(path, "points", CalibrationError)
    rows = [(n, line) for n, line in enumerate(text.splitlines(), 1)]
    rows = [(n, line) for n, line in rows if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise CalibrationError(f"{path}: no data; expected a header {','.join(COLUMNS)}")
    header_no, header = rows[0]
    names = [c.strip() for c in next(csv.reader([header]))]
    missing = [c for c in COLUMNS if c not in names]
    if missing:
        raise CalibrationError(
            f"{path}:{header_no}: header lacks {', '.join(missing)}; expected {','.join(COLUMNS)}"
        )
    index = [names.index(c) for c in COLUMNS]
    values, lines = [], []
    for number, line in rows[1:]:
        cells = next(csv.reader([line]))
        try:
            row = [float(cells[i]) for i in index]
        except (ValueError, IndexError):
            raise CalibrationError(
                f"{path}:{number}: expected {len(names)} numbers, got {line.strip()!r}"
            ) from None
        if not np.all(np.isfinite(row)):
            raise CalibrationError(f"{path}:{number}: values must be finite")
        values.append(row)
        lines.append(number)
    data = np.array(values).reshape(-1, 6)
    return Points(data[:, :3], np.deg2rad(data[:, 3:]), tuple(lines))


@dataclass(frozen=True)
class Calibration:
    setup: Setup
    unknowns: tuple  # names of the fitted parameters
    values: np.ndarray  # fitted values (deg for offsets, mm for the baseline)
    std: np.ndarray  # standard errors from the residual scatter (0 without spare readings)
    residual_deg: np.ndarray  # (n, 3) angle residuals
    residual_mm: np.ndarray  # (n, 3) triangulated minus known point
    rms_deg: float


def _wrap(a):
    return np.mod(a + np.pi, 2.0 * np.pi) - np.pi


def _distinct(points: np.ndarray) -> int:
    keep: list[np.ndarray] = []
    for p in points:
        if all(np.linalg.norm(p - q) >= DISTINCT_MM for q in keep):
            keep.append(p)
    return len(keep)


def calibrate(points: Points, setup: Setup, *, fit_baseline: bool = False) -> Calibration:
    n = len(points.known_mm)
    distinct = _distinct(points.known_mm)
    if distinct < MIN_POINTS:
        raise CalibrationError(
            f"need readings at >= {MIN_POINTS} distinct known points, got {distinct} "
            f"(points closer than {DISTINCT_MM:g} mm count once)"
        )
    receiver = points.known_mm - np.asarray(setup.tool_offset_mm)
    if np.any(receiver[:, 0] <= 0):
        bad = points.lines[int(np.flatnonzero(receiver[:, 0] <= 0)[0])]
        raise CalibrationError(f"line {bad}: the receiver must be in front of the lasers (x > 0)")
    directions = np.array([setup.lasers[k].direction for k in LASERS], dtype=float)
    unknowns = tuple(f"zero_offset_{k}" for k in LASERS) + (("baseline",) if fit_baseline else ())

    def residuals(params):
        base = params[3] if fit_baseline else setup.baseline_mm
        phi = np.stack(forward_angles(receiver, base), axis=1)
        return _wrap(params[:3] + directions * points.raw_rad - phi).ravel()

    # Start each offset from the circular mean of what the points imply: no local minimum.
    phi0 = np.stack(forward_angles(receiver, setup.baseline_mm), axis=1)
    x0 = np.angle(np.exp(1j * (phi0 - directions * points.raw_rad)).mean(axis=0))
    if fit_baseline:
        x0 = np.append(x0, setup.baseline_mm)
    jac = _numeric_jacobian(residuals, np.asarray(x0, float))
    _check_identifiable(jac, unknowns)
    fit = least_squares(residuals, x0, x_scale="jac", method="lm")
    if not fit.success:
        raise CalibrationError(f"least squares did not converge: {fit.message}")
    params = fit.x
    if fit_baseline and params[3] <= 0:
        raise CalibrationError("the fitted baseline is not positive: check the readings")
    dof = fit.fun.size - params.size
    s2 = float(fit.fun @ fit.fun) / dof if dof > 0 else 0.0
    cov = s2 * np.linalg.inv(fit.jac.T @ fit.jac)
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    lasers = {
        k: LaserMapping(float(np.rad2deg(_wrap(params[i]))), setup.lasers[k].direction)
        for i, k in enumerate(LASERS)
    }
    new = setup.with_changes(
        lasers=lasers, baseline_mm=float(params[3]) if fit_baseline else setup.baseline_mm
    )
    phi = np.stack(new.geometric_angles(*points.raw_rad.T), axis=1)
    measured = triangulate(phi[:, 0], phi[:, 1], phi[:, 2], new.baseline_mm)
    values = np.rad2deg(_wrap(params[:3]))
    std_out = np.rad2deg(std[:3])
    if fit_baseline:
        values = np.append(values, params[3])
        std_out = np.append(std_out, std[3])
    res = fit.fun.reshape(n, 3)
    return Calibration(
        setup=new,
        unknowns=unknowns,
        values=values,
        std=std_out,
        residual_deg=np.rad2deg(res),
        residual_mm=measured + np.asarray(setup.tool_offset_mm) - points.known_mm,
        rms_deg=float(np.rad2deg(np.sqrt(np.mean(res**2)))),
    )


def _numeric_jacobian(fun, x, step=1e-6):
    f0 = fun(x)
    jac = np.empty((f0.size, x.size))
    for i in range(x.size):
        h = step * max(1.0, abs(x[i]))
        dx = np.zeros_like(x)
        dx[i] = h
        jac[:, i] = (fun(x + dx) - fun(x - dx)) / (2 * h)
    return jac


def _check_identifiable(jac: np.ndarray, unknowns: tuple) -> None:
    norms = np.linalg.norm(jac, axis=0)
    if np.any(norms == 0):
        name = unknowns[int(np.flatnonzero(norms == 0)[0])]
        raise CalibrationError(f"the points do not constrain {name}: no reading depends on it")
    _, sv, vt = np.linalg.svd(jac / norms, full_matrices=False)
    condition = sv[0] / sv[-1] if sv[-1] > 0 else np.inf
    if condition > MAX_CONDITION:
        weak = vt[-1]
        involved = [unknowns[i] for i in np.argsort(-np.abs(weak)) if abs(weak[i]) > 0.3]
        hint = (
            "spread the points in x and y (points differing only in z see lasers A and C "
            "under the same angles)"
            if "baseline" in involved
            else "add points at other positions"
        )
        raise CalibrationError(
            f"the points do not constrain {' and '.join(involved)} separately (condition "
            f"number {condition:.3g} > {MAX_CONDITION:g}): {hint}"
        )
