"""The pose solver: the receiver's position (and, where the hits determine it, orientation)
from every (laser, photodiode) hit, by weighted least squares (docs/laser-tools.md).

Hit i says laser m's plane, at its measured geometric angle phi_i, passes through photodiode j:

    p_j = t + v (t_i - t_ref) + R exp([w]x) (d_j - c)
    r_i = wrap(azimuth_m(p_j) - phi_i),  azimuth_m(p) = atan2((p - o_m).v_m, (p - o_m).u_m)

t is the reference point c (receiver frame; the photodiodes' centroid by default) in the laser
frame, d_j the photodiode offsets from the setup, R the orientation (the setup's, or carried
from earlier fixes), w a small rotation solved for in the 6-DoF mode, v a velocity (only the
motion estimator, laser.motion, solves it). Gauss-Newton with d azimuth / d p = n_m / rho,
n_m the plane's normal, rho the distance from the laser's axis. The covariance is
(J^T W J)^-1 with W = 1 / sigma^2 from the setup's angle noise (plus the prior of a carried
orientation); a hit whose standardised residual r_i / (sigma sqrt(1 - h_ii)) exceeds
outlier_sigmas is dropped and the solve repeated.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from theodolite.errors import TheodoliteError
from theodolite.laser.frames import LASER_NAMES
from theodolite.laser.geometry import GeometryError, triangulate
from theodolite.laser.hits import Hit
from theodolite.laser.rotation import exp_map, log_map, skew
from theodolite.laser.scene import make_lasers
from theodolite.laser.setup import Setup

ORIENTATIONS = ("known", "estimate")
MAX_ITERATIONS = 30
STEP_TOLERANCE = 1e-9  # relative to the parameters' scale: converged
ROTATION_TOLERANCE = 1e-10  # rad: a rotation step this small has converged too
# restarts about each principal axis of the orientation's covariance: a third photodiode seen
# by one laser only lies on a circle about the line through the other two, and that circle
# meets its laser plane twice, so two orientations can fit the hits equally well
TWIN_STARTS_DEG = (5.0, 10.0, 20.0, 60.0)
TWIN_CHI2 = 9.0  # a second solution within this chi-square of the best one: ambiguous
TWIN_D2 = 14.16  # ... and this far from it (chi-square 3 dof at 0.9973, "3 sigma")
TWIN_ITERATIONS = 20  # a restart not converged by then is not taken as a second solution
# (12 missed a second minimum 10 deg away on a 30 mm receiver: a fix 10 deg off, d^2 5,000)
SIGMA_FLOOR_DEG = 1e-4  # a setup with angle_noise_deg = 0 still gets a finite covariance
AMBIGUOUS = 0.9  # a runner-up this close to the worst residual: the outlier is not identifiable
SUSPECT_PREDICTION = 3.0  # a reflection is checked only against a fix that predicts it this well


class PoseRefused(TheodoliteError):
    """The hits do not determine a fix; the message says why."""

    def __init__(self, reason: str, dropped: list[Dropped] | None = None) -> None:
        super().__init__(reason)
        self.reason = reason
        self.dropped = dropped or []


@dataclass(frozen=True)
class PoseSettings:
    orientation: str = "known"  # known: the setup's R; estimate: 6-DoF where observable
    outlier_sigmas: float = 5.0  # standardised residual above which a hit is dropped
    max_std_mm: float = 50.0  # refuse a fix whose predicted std is worse (degenerate geometry)
    max_orientation_std_deg: float = 1.0  # orientation counts as observable below this
    min_pose_hits: int = 6  # hits (from all three lasers) before orientation is tried
    orientation_drift_deg: float = 0.5  # how far a carried orientation may move per fix (1 sigma)


@dataclass(frozen=True)
class Dropped:
    hit: Hit
    reason: str  # reflection | partial pulse | residual N.N sigma

    def as_json(self) -> dict:
        return {"hit": self.hit.name, "reason": self.reason}


@dataclass
class PoseFix:
    position_mm: np.ndarray  # the reference point, laser frame (tool offset not added)
    cov_mm2: np.ndarray  # 3 x 3
    rotation: np.ndarray  # R used or estimated
    orientation_cov_rad2: np.ndarray | None  # body-frame rotation vector; None: not estimated
    mode: str  # position | pose | pose, carried orientation
    hits: list[Hit]
    residuals_rad: np.ndarray
    dropped: list[Dropped] = field(default_factory=list)
    flagged: list[Dropped] = field(default_factory=list)  # suspect hits kept: they agree
    velocity_mm_s: np.ndarray | None = None
    velocity_cov: np.ndarray | None = None

    @property
    def std_mm(self) -> np.ndarray:
        return np.sqrt(np.diag(self.cov_mm2))

    @property
    def orientation_std_deg(self) -> np.ndarray | None:
        if self.orientation_cov_rad2 is None:
            return None
        return np.rad2deg(np.sqrt(np.diag(self.orientation_cov_rad2)))


@dataclass(frozen=True)
class Prior:
    """A carried orientation: R with the covariance of its body-frame rotation vector."""

    rotation: np.ndarray
    cov_rad2: np.ndarray


class HitModel:
    """The measurement model of hits for one setup: laser planes and photodiode offsets."""

    def __init__(self, setup: Setup) -> None:
        lasers = make_lasers(setup.baseline_mm)
        self.origin = np.array([las.origin for las in lasers])
        self.u = np.array([las.u for las in lasers])
        self.v = np.array([las.v for las in lasers])
        self.offsets = np.asarray(setup.photodiodes_mm, float) - setup.reference_point_mm
        self.sigma_rad = float(np.deg2rad(max(setup.angle_noise_deg, SIGMA_FLOOR_DEG)))
        self.baseline_mm = setup.baseline_mm

    def residuals(self, points: np.ndarray, lasers: np.ndarray, phi: np.ndarray):
        """Angle residuals (rad) and d azimuth / d point (rad/mm) of points seen by lasers."""
        rel = points - self.origin[lasers]
        x = np.einsum("ij,ij->i", rel, self.u[lasers])
        y = np.einsum("ij,ij->i", rel, self.v[lasers])
        r = (np.arctan2(y, x) - phi + np.pi) % (2 * np.pi) - np.pi
        rho2 = x * x + y * y
        grad = (x[:, None] * self.v[lasers] - y[:, None] * self.u[lasers]) / rho2[:, None]
        return r, grad


@dataclass
class Solution:
    t: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray | None
    residuals: np.ndarray
    jac_hits: np.ndarray  # unweighted d r / d params, rows = hits
    info: np.ndarray  # J^T W J (with the prior)
    converged: bool


def solve_hits(
    model: HitModel,
    hits: list[Hit],
    seed: np.ndarray,
    rotation: np.ndarray,
    *,
    orientation: bool = False,
    velocity: bool = False,
    t_ref: float = 0.0,
    seed_velocity: np.ndarray | None = None,
    prior: Prior | None = None,
    max_iterations: int = MAX_ITERATIONS,
) -> Solution:
    lasers = np.array([h.laser for h in hits])
    photos = np.array([h.photo for h in hits])
    phi = np.array([h.phi_rad for h in hits])
    dt = np.array([h.t - t_ref for h in hits])
    e = model.offsets[photos]
    e_skew = np.array([skew(x) for x in e])
    t = np.asarray(seed, float).copy()
    vel = np.zeros(3) if seed_velocity is None else np.asarray(seed_velocity, float).copy()
    rot = np.asarray(rotation, float).copy()
    w_hit = 1.0 / model.sigma_rad
    prior_w = None
    if prior is not None:
        prior_w = np.linalg.cholesky(np.linalg.inv(prior.cov_rad2)).T  # W^T W = P^-1
    converged = False
    for _ in range(max_iterations):
        arm = e @ rot.T
        points = t + arm + (vel * dt[:, None] if velocity else 0.0)
        r, grad = model.residuals(points, lasers, phi)
        blocks = [grad]
        if velocity:
            blocks.append(grad * dt[:, None])
        if orientation:
            blocks.append(-np.einsum("ij,ijk->ik", grad, rot @ e_skew))
        jac = np.hstack(blocks)
        a, b = jac * w_hit, -r * w_hit
        if orientation and prior_w is not None:
            e0 = log_map(prior.rotation.T @ rot)  # type: ignore[union-attr]
            rows = np.zeros((3, jac.shape[1]))
            rows[:, -3:] = prior_w
            a, b = np.vstack([a, rows]), np.concatenate([b, -prior_w @ e0])
        step, *_ = np.linalg.lstsq(a, b, rcond=None)
        t = t + step[:3]
        k = 3
        if velocity:
            vel = vel + step[k : k + 3]
            k += 3
        if orientation:
            rot = rot @ exp_map(step[k : k + 3])
        small = np.linalg.norm(step[:3]) < STEP_TOLERANCE * max(1.0, float(np.linalg.norm(t)))
        if small and (not orientation or np.linalg.norm(step[-3:]) < ROTATION_TOLERANCE):
            converged = bool(np.all(np.isfinite(t)))
            break
    arm = e @ rot.T
    points = t + arm + (vel * dt[:, None] if velocity else 0.0)
    r, _ = model.residuals(points, lasers, phi)
    info = a.T @ a
    return Solution(t, rot, vel if velocity else None, r, jac, info, converged)


def _cov(info: np.ndarray) -> np.ndarray | None:
    """(J^T W J)^-1, or None when the information matrix is singular."""
    if not np.all(np.isfinite(info)) or np.linalg.cond(info) > 1e14:
        return None
    return np.linalg.inv(info)


def screen(hits: list[Hit]) -> tuple[list[Hit], list[Hit], list[Dropped]]:
    """-> (clean hits, reflections, dropped). A partial pulse (edges without timing, a cut
    width) is dropped; a reflection (more than one pulse on the photodiode in the window: the
    CCPU reports the widest, which may be the reflection) is suspect until it is checked."""
    kept, suspects, dropped = [], [], []
    for h in hits:
        if h.partial:
            dropped.append(Dropped(h, "partial pulse"))
        elif h.pulses > 1:
            suspects.append(h)
        else:
            kept.append(h)
    return kept, suspects, dropped


def eq53_seed(hits: list[Hit], baseline_mm: float) -> np.ndarray | None:
    """The Eq. 5.3-like start: each laser's mean hit angle, triangulated (None without a hit
    from every laser; GeometryError for angles that do not meet in front of the lasers)."""
    means = []
    for m in range(3):
        phis = [h.phi_rad for h in hits if h.laser == m]
        if not phis:
            return None
        ref = phis[0]
        means.append(ref + float(np.mean([(p - ref + np.pi) % (2 * np.pi) - np.pi for p in phis])))
    return np.asarray(triangulate(means[0], means[1], means[2], baseline_mm), float)


def _lasers_text(hits: list[Hit]) -> str:
    present = sorted({h.laser for h in hits})
    return ", ".join(LASER_NAMES[m] for m in present) or "none"


class PoseSolver:
    """Fix by fix: screen, seed (previous fix or Eq. 5.3 point), solve, drop outliers, decide
    the mode, carry the orientation (estimate mode) to the next fix."""

    def __init__(self, setup: Setup, settings: PoseSettings | None = None) -> None:
        self.setup = setup
        self.settings = settings or PoseSettings()
        if self.settings.orientation not in ORIENTATIONS:
            raise TheodoliteError(
                f"orientation must be one of {', '.join(ORIENTATIONS)}, "
                f"not {self.settings.orientation!r}"
            )
        self.model = HitModel(setup)
        self.previous: np.ndarray | None = None
        self._previous_cov = np.zeros((3, 3))
        self.prior: Prior | None = None

    def solve(self, hits: list[Hit]) -> PoseFix:
        kept, suspects, dropped = screen(hits)
        prior = self.prior  # a second solve below must not count this fix's hits twice
        try:
            fix = self._robust(kept, dropped)
            ref = fix.position_mm, fix.rotation, fix.cov_mm2
        except PoseRefused:
            if not suspects or self.previous is None:
                raise PoseRefused(*self._refusal(kept, suspects, dropped)) from None
            fix = None  # the reflections may be what this fix needs: check them on the last fix
            ref = self.previous, self._rotation(), self._previous_cov
        agree, disagree = self._check(suspects, *ref)
        if disagree and fix is not None and self.previous is not None:
            # the other hits cannot predict these well: the previous fix may
            again, disagree = self._check(disagree, self.previous, *ref[1:2], self._previous_cov)
            agree += again
        reflections = [Dropped(h, "reflection") for h in disagree]
        if agree or fix is None:
            self.prior = prior
            fix = self._robust(kept + agree, dropped + reflections)
        else:
            fix.dropped = fix.dropped + reflections
        fix.flagged = [Dropped(h, "reflection, kept: agrees with the fix") for h in agree]
        self.previous, self._previous_cov = fix.position_mm, fix.cov_mm2
        return fix

    def _refusal(self, kept, suspects, dropped) -> tuple[str, list[Dropped]]:
        dropped = dropped + [Dropped(h, "reflection") for h in suspects]
        try:
            self._robust(kept, dropped)
        except PoseRefused as exc:
            return exc.reason, exc.dropped
        raise AssertionError("unreachable: the clean hits were refused a moment ago")

    def _rotation(self) -> np.ndarray:
        return self.prior.rotation if self.prior is not None else self.setup.rotation

    def _check(self, suspects: list[Hit], position, rotation, cov) -> tuple[list[Hit], list[Hit]]:
        """Split reflections into those within outlier_sigmas of a fix and the rest. The fix
        must predict the hit's angle about as well as the hit measures it (within
        SUSPECT_PREDICTION x sigma): a reflection the fix needs cannot be checked by it."""
        agree: list[Hit] = []
        disagree: list[Hit] = []
        sigma = self.model.sigma_rad
        for h in suspects:
            point = position + rotation @ self.model.offsets[h.photo]
            r, grad = self.model.residuals(point[None], np.array([h.laser]), np.array([h.phi_rad]))
            predicted = np.sqrt(grad[0] @ cov @ grad[0])
            spread = np.sqrt(sigma**2 + predicted**2)
            ok = predicted <= SUSPECT_PREDICTION * sigma
            ok = ok and abs(r[0]) <= self.settings.outlier_sigmas * spread
            (agree if ok else disagree).append(h)
        return agree, disagree

    def _seed(self, hits: list[Hit], dropped: list[Dropped]) -> np.ndarray:
        try:
            seed = eq53_seed(hits, self.setup.baseline_mm)
        except GeometryError as exc:
            if self.previous is None:
                raise PoseRefused(f"refused: degenerate geometry: {exc}", dropped) from None
            seed = None
        if seed is None:
            seed = self.previous
        if seed is None:
            raise PoseRefused(
                f"refused: hits from lasers {_lasers_text(hits)} only and no earlier fix to "
                "start from",
                dropped,
            )
        return seed

    def _robust(self, hits: list[Hit], dropped: list[Dropped]) -> PoseFix:
        s = self.settings
        rotation = self._rotation()
        prior = self._drifted_prior()
        while True:
            if len(hits) < 3:
                raise PoseRefused(
                    f"refused: {len(hits)} usable hit(s) (3 needed for a position)", dropped
                )
            seed = self._seed(hits, dropped)
            sol = self._fit(hits, seed, rotation)
            cov = _cov(sol.info)
            if cov is None or not sol.converged:
                raise PoseRefused(
                    f"refused: degenerate geometry, hits from lasers {_lasers_text(hits)} do not "
                    "determine the position",
                    dropped,
                )
            mode = "position"
            if s.orientation == "estimate" and sol.velocity is None:
                mode, sol, cov = self._orient(hits, sol, cov, prior)
            (worst, score), (other, second) = _worst(sol, cov, self.model.sigma_rad)
            if score > s.outlier_sigmas and second > AMBIGUOUS * score:
                raise PoseRefused(
                    f"refused: hits {hits[worst].name} and {hits[other].name} disagree and the "
                    "others cannot tell which is wrong",
                    dropped,
                )
            if score > s.outlier_sigmas and len(hits) > 3:
                dropped = [*dropped, Dropped(hits[worst], f"residual {score:.1f} sigma")]
                hits = hits[:worst] + hits[worst + 1 :]
                continue
            break
        std = float(np.sqrt(np.max(np.linalg.eigvalsh(cov[:3, :3]))))
        if std > s.max_std_mm:
            raise PoseRefused(
                f"refused: degenerate geometry, hits from lasers {_lasers_text(hits)} give a "
                f"predicted std of {std:.1f} mm (> {s.max_std_mm:g} mm)",
                dropped,
            )
        fix = PoseFix(sol.t, cov[:3, :3], sol.rotation, None, mode, hits, sol.residuals, dropped)
        if sol.velocity is not None:
            fix.velocity_mm_s = sol.velocity
            fix.velocity_cov = cov[3:6, 3:6]
        if mode != "position":
            fix.orientation_cov_rad2 = cov[3:, 3:]
            self.prior = Prior(sol.rotation, cov[3:, 3:])
        return fix

    def _fit(self, hits: list[Hit], seed: np.ndarray, rotation: np.ndarray) -> Solution:
        """The position-only solve (laser.motion overrides it with a moving receiver)."""
        return solve_hits(self.model, hits, seed, rotation)

    def _orient(self, hits: list[Hit], sol: Solution, cov: np.ndarray, prior: Prior | None):
        """-> (mode, solution, covariance): 6-DoF where this fix's hits determine the
        orientation (mode "pose"), leaning on the carried orientation where they do not
        ("pose, carried orientation"), else the position solve as it was."""
        s = self.settings
        observable = False
        if len(hits) >= s.min_pose_hits and len({h.laser for h in hits}) == 3:
            own = solve_hits(self.model, hits, sol.t, sol.rotation, orientation=True)
            own_cov = _cov(own.info) if own.converged else None
            observable = own_cov is not None and (
                np.rad2deg(np.sqrt(np.max(np.linalg.eigvalsh(own_cov[3:, 3:]))))
                <= s.max_orientation_std_deg
            )
            if observable and own_cov is not None:
                observable = not _twin(self.model, hits, own, own_cov)
            if observable and prior is None:
                return "pose", own, own_cov
        if prior is None:
            return "position", sol, cov  # the setup's orientation, as known
        both = solve_hits(self.model, hits, sol.t, sol.rotation, orientation=True, prior=prior)
        both_cov = _cov(both.info) if both.converged else None
        if both_cov is None:
            return "position", sol, cov
        return ("pose" if observable else "pose, carried orientation"), both, both_cov

    def _drifted_prior(self) -> Prior | None:
        if self.prior is None:
            return None
        q = np.deg2rad(self.settings.orientation_drift_deg) ** 2
        return Prior(self.prior.rotation, self.prior.cov_rad2 + q * np.eye(3))


def _chi2(sol: Solution, sigma: float) -> float:
    return float(np.sum(sol.residuals**2)) / sigma**2


def _twin(model: HitModel, hits: list[Hit], best: Solution, cov: np.ndarray) -> bool:
    """Whether another orientation, well outside best's 3 sigma, fits the hits about as well:
    Gauss-Newton restarted from best turned about each principal axis of its orientation
    covariance. Such a fix's orientation is ambiguous, and its covariance would be a lie."""
    chi2 = _chi2(best, model.sigma_rad)
    rot_cov = cov[3:, 3:]
    _, axes = np.linalg.eigh(rot_cov)
    for axis in axes.T:
        for deg in TWIN_STARTS_DEG:
            for sign in (1.0, -1.0):
                start = best.rotation @ exp_map(sign * np.deg2rad(deg) * axis)
                other = solve_hits(
                    model, hits, best.t, start, orientation=True, max_iterations=TWIN_ITERATIONS
                )
                if not other.converged or _chi2(other, model.sigma_rad) > chi2 + TWIN_CHI2:
                    continue
                e = log_map(best.rotation.T @ other.rotation)
                if e @ np.linalg.solve(rot_cov, e) > TWIN_D2:
                    return True
    return False


def _scores(sol: Solution, cov: np.ndarray, sigma: float) -> np.ndarray:
    """Standardised residuals r / (sigma sqrt(1 - h_ii)); 0 where h_ii = 1 (untestable).
    Dropping hit i lowers the fit's chi-square by exactly score_i^2."""
    jac = sol.jac_hits
    lever = np.einsum("ij,jk,ik->i", jac, cov, jac) / sigma**2
    free = 1.0 - lever
    spread = sigma * np.sqrt(np.maximum(free, 1e-12))
    return np.where(free > 1e-6, np.abs(sol.residuals) / spread, 0.0)


def _worst(sol: Solution, cov: np.ndarray, sigma: float) -> tuple[tuple, tuple]:
    """-> ((index, score) of the largest standardised residual, the runner-up's): a runner-up
    close to the worst means the outlier cannot be told apart."""
    score = _scores(sol, cov, sigma)
    order = np.argsort(score)[::-1]
    other = int(order[1]) if len(order) > 1 else int(order[0])
    second = float(score[other]) if len(order) > 1 else 0.0
    return (int(order[0]), float(score[order[0]])), (other, second)
