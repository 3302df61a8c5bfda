"""The pose solver's figures for `theodolite bench laser`, each beside Eq. 5.3 from the same run.

All but the arm path use the host's own scene model (laser.scene) for speed: it gives every
(laser, photodiode) pulse centre, and this module adds what the CCPU would: the edge
quantisation of its clock (0.00098 deg at 20504 counts x 18 clocks), Gaussian angle noise per
hit where a figure needs noise (the setup's angle_noise_deg, the thesis's 0.0205 deg, drawn
independently per hit), reflections and occlusion. The arm path figure comes from the CCPU
Verilog (dev.demo.laser, cached between the demo and the bench).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from theodolite.laser.geometry import GeometryError, triangulate
from theodolite.laser.hits import Hit
from theodolite.laser.motion import MotionEstimator
from theodolite.laser.pose import PoseFix, PoseRefused, PoseSettings, PoseSolver
from theodolite.laser.rotation import exp_map, log_map, to_euler_deg
from theodolite.laser.scene import Scene, SceneConfig, SceneError
from theodolite.laser.uncertainty import propagate

QUANTUM_RAD = 2 * np.pi / (20504 * 18)  # one CCPU clock of a full-scale revolution
QUANTISATION_VAR = QUANTUM_RAD**2 / 24  # a hit's centre: the mean of two edges, each uniform
CHI2_3DOF_3SIGMA = 14.156  # chi-square quantile, 3 dof, at 0.9973 (the 3-sigma probability)
THESIS_BASELINE_MM = 39.92 * 25.4  # thesis Appendix B-3: len = 39.92 inches
# thesis Section 6.3: the mean angles theta_1, theta_2, theta_3 of its repeatability run
THESIS_THETA_DEG = (153.4368, 45.0018, 153.4335)
THESIS_STD_MM = (0.1854, 0.1117, 0.3353)  # thesis Table 6-2
SIGMA_DEG = 0.0205  # the thesis's angle noise, the setup default
THESIS_ANGLE_STD_DEG = (0.0205, 0.0207, 0.0203)  # Section 6.3: theta_1, theta_3, theta_2
# thesis Section 6.3, Eq. 6.1-6.4 evaluated at those angles: its own predicted std
THESIS_THEORY_STD_MM = (0.06858, 0.1016, 0.1828)
NOISE_DRAWS = 20  # noisy fixes per observable pose for the 3-sigma share

Progress = Callable[[int, int], None] | None


def thesis_point() -> np.ndarray:
    """The thesis's repeatability position in the GUIDE's angles (phi = 180 - theta_1, ...)."""
    t1, t2, t3 = np.deg2rad(THESIS_THETA_DEG)
    return np.asarray(triangulate(np.pi - t1, np.pi - t3, np.pi / 2 - t2, THESIS_BASELINE_MM))


@dataclass
class Look:
    """One scene's hits as the CCPU would report them, and the truth."""

    scene: Scene
    hits: list[Hit]
    widths: dict[tuple[int, int], float]  # (laser, photo) -> pulse width, for Eq. 5.3

    @property
    def truth(self) -> np.ndarray:
        return self.scene.reference_point_mm()


def look(
    scene: Scene,
    rng: np.random.Generator,
    sigma_rad: float = 0.0,
    t: float = 0.0,
    occluded: tuple = (),
) -> Look:
    """Hits of every lit (laser, photodiode): centre angle, edge quantisation, noise.
    sigma_rad is each hit's whole noise, the quantisation's share included (as the setup's
    angle_noise_deg, which the solver weighs by, must be): the Gaussian part is the rest."""
    hits, widths = [], {}
    gauss = np.sqrt(max(sigma_rad**2 - QUANTISATION_VAR, 0.0)) if sigma_rad else 0.0
    for p in scene.pulses():
        if p.photo in occluded:
            continue
        quant = QUANTUM_RAD * (rng.random(2) - 0.5).mean()
        phi = p.centre_rad + quant + gauss * rng.standard_normal()
        width = 2 * p.half_width_rad / (2 * np.pi) * scene.config.counts_per_rev
        hits.append(Hit(p.laser, p.photo, float(phi), t, width, 1, True))
        widths[(p.laser, p.photo)] = width
    return Look(scene, hits, widths)


def eq53(hits: list[Hit], widths: dict, baseline_mm: float) -> np.ndarray | None:
    """Eq. 5.3 on the same hits: each laser's pulse-width-weighted angle, triangulated."""
    phis = []
    for m in range(3):
        mine = [h for h in hits if h.laser == m]
        if not mine:
            return None
        w = np.array([widths.get((h.laser, h.photo), h.width_counts) for h in mine])
        ref = mine[0].phi_rad
        d = np.array([(h.phi_rad - ref + np.pi) % (2 * np.pi) - np.pi for h in mine])
        phis.append(ref + float((w * d).sum() / w.sum()))
    try:
        return np.asarray(triangulate(*phis, baseline_mm))
    except GeometryError:
        return None


def random_rotation_deg(rng: np.random.Generator) -> tuple:
    """Yaw, pitch, roll of a rotation drawn uniformly over all orientations."""
    q = rng.standard_normal(4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    rot = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    return tuple(float(v) for v in to_euler_deg(rot))


def coverage_scenes(
    n: int, rng: np.random.Generator, *, orientations: bool = False, edge_mm: float = 30.0
) -> list[Scene]:
    """n scenes with the receiver somewhere every laser sees it (the workspace 500-2000 mm
    out, +-600 mm sideways, +-400 mm up and down), upright or in a random orientation."""
    base = np.asarray(SceneConfig().photodiodes_mm) * (edge_mm / 30.0)
    out: list[Scene] = []
    while len(out) < n:
        pos = (rng.uniform(500, 2000), rng.uniform(-600, 600), rng.uniform(-400, 400))
        ori = random_rotation_deg(rng) if orientations else (0.0, 0.0, 0.0)
        scene = Scene(
            SceneConfig(
                position_mm=pos, orientation_deg=ori, photodiodes_mm=tuple(map(tuple, base))
            )
        )
        try:
            scene.check_coverage()
        except SceneError:
            continue
        out.append(scene)
    return out


def _err(a, b) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)))


def _stats(errors: list[float]) -> dict:
    e = np.asarray(errors, float)
    if not len(e):
        return {"n": 0, "mean_mm": None, "max_mm": None}
    return {"n": len(e), "mean_mm": float(e.mean()), "max_mm": float(e.max())}


def _solve(scene: Scene, hits: list[Hit], settings: PoseSettings | None = None, setup=None):
    return PoseSolver(setup or scene.setup(), settings).solve(hits)


def noise_free(scenes: list[Scene], rng: np.random.Generator, progress: Progress = None) -> dict:
    """Known-orientation accuracy at the CCPU's quantisation, beside Eq. 5.3."""
    pose, ref, refused = [], [], 0
    for k, scene in enumerate(scenes):
        seen = look(scene, rng)
        fix = _try(scene, seen.hits, None, None)
        if fix is None:
            refused += 1
        else:
            pose.append(_err(fix.position_mm, seen.truth))
        ref.append(_err(eq53(seen.hits, seen.widths, scene.config.baseline_mm), seen.truth))
        if progress:
            progress(k + 1, len(scenes))
    return {"pose": _stats(pose), "eq53": _stats(ref), "refused": refused}


def orientation_sensitivity(
    scenes: list[Scene], rng: np.random.Generator, degrees=(1.0, 5.0)
) -> dict:
    """Position error when the setup's orientation is off by `deg` about a random axis (the
    outlier screen off: the figure is the sensitivity, not what the screen makes of it)."""
    out = {}
    for deg in degrees:
        errors = []
        for scene in scenes:
            seen = look(scene, rng)
            axis = rng.standard_normal(3)
            wrong = scene.setup().rotation @ exp_map(np.deg2rad(deg) * axis / np.linalg.norm(axis))
            setup = scene.setup().with_changes(orientation_deg=tuple(to_euler_deg(wrong)))
            fix = _solve(scene, seen.hits, PoseSettings(outlier_sigmas=np.inf), setup)
            errors.append(_err(fix.position_mm, seen.truth))
        out[f"{deg:g}_deg"] = _stats(errors)
    return out


def orientation_error_d2(truth: np.ndarray, fix: PoseFix) -> tuple[float, bool]:
    """-> (Mahalanobis distance squared, every axis within 3 sigma) of a fix's orientation
    error e = log(R_true^T R_est), the body-frame rotation vector its covariance describes.
    "Within 3 predicted sigma" is d2 = e^T C^-1 e <= CHI2_3DOF_3SIGMA (probability 0.9973);
    the per-axis test (|e_k| <= 3 sigma_k for all three) holds with 0.992 at best."""
    e = log_map(truth.T @ fix.rotation)
    cov = fix.orientation_cov_rad2
    d2 = float(e @ np.linalg.solve(cov, e))
    return d2, bool(np.all(np.abs(e) <= 3 * np.sqrt(np.diag(cov))))


def orientation_observability(
    edge_mm: float,
    n: int,
    rng: np.random.Generator,
    sigma_rad: float | None = None,
    progress: Progress = None,
) -> dict:
    """Random poses (uniform orientations) of an edge_mm tetrahedron, sigma_rad per hit (the
    setup says the same): the share where the noise-free hits determine the orientation
    (mode "pose") and its error, and over NOISE_DRAWS noisy fixes of each such pose the share
    within 3 predicted sigma (orientation_error_d2), the fixes that declined the orientation
    (mode "position" or refused) and the position error with the estimated orientation beside
    the known one. The solver starts 5 deg off (a rough mount)."""
    scenes = coverage_scenes(n, rng, orientations=True, edge_mm=edge_mm)
    settings = PoseSettings(orientation="estimate")
    sigma = np.deg2rad(SIGMA_DEG) if sigma_rad is None else sigma_rad
    observable = declined = 0
    clean_err, d2s, per_axis, pos_est, pos_known = [], [], [], [], []
    for k, scene in enumerate(scenes):
        exact = scene.setup().with_changes(angle_noise_deg=float(np.rad2deg(sigma)))
        truth_rot = exact.rotation
        axis = rng.standard_normal(3)
        start = truth_rot @ exp_map(np.deg2rad(5.0) * axis / np.linalg.norm(axis))
        rough = exact.with_changes(orientation_deg=tuple(to_euler_deg(start)))
        clean = _try(scene, look(scene, rng).hits, settings, rough)
        if clean is not None and clean.mode == "pose":
            observable += 1
            clean_err.append(np.rad2deg(np.linalg.norm(log_map(truth_rot.T @ clean.rotation))))
            for _ in range(NOISE_DRAWS):
                noisy = look(scene, rng, sigma)
                fix = _try(scene, noisy.hits, settings, rough)
                if fix is None or fix.mode != "pose":
                    declined += 1
                    continue
                d2, axes_ok = orientation_error_d2(truth_rot, fix)
                d2s.append(d2)
                per_axis.append(axes_ok)
                pos_est.append(_err(fix.position_mm, noisy.truth))
                known = _try(scene, noisy.hits, None, exact)
                if known is not None:
                    pos_known.append(_err(known.position_mm, noisy.truth))
        if progress:
            progress(k + 1, len(scenes))
    clean = np.asarray(clean_err)
    d2 = np.asarray(d2s)
    return {
        "edge_mm": edge_mm,
        "sigma_deg": float(np.rad2deg(sigma)),
        "poses": len(scenes),
        "observable_share": observable / len(scenes),
        "orientation_error_deg_median": float(np.median(clean)) if len(clean) else None,
        "orientation_error_deg_max": float(clean.max()) if len(clean) else None,
        "noisy_fixes": len(d2) + declined,
        "pose_fixes": len(d2),
        "declined": declined,
        "within_3_sigma_share": float(np.mean(d2 <= CHI2_3DOF_3SIGMA)) if len(d2) else None,
        "within_3_sigma_per_axis_share": float(np.mean(per_axis)) if per_axis else None,
        "mean_d2": float(d2.mean()) if len(d2) else None,  # 3 for an honest covariance
        "position_mean_mm_estimated_orientation": float(np.mean(pos_est)) if pos_est else None,
        "position_mean_mm_known_orientation": float(np.mean(pos_known)) if pos_known else None,
    }


def _try(scene, hits, settings, setup) -> PoseFix | None:
    try:
        return _solve(scene, hits, settings, setup)
    except PoseRefused:
        return None


def typical_hit_sigma_rad(cfg: SceneConfig | None = None) -> float:
    """The angle noise of one hit under SceneConfig.typical(): the centre of two edges, each
    with the photodiode jitter (seconds of sweep), the encoder jitter (counts) and the clock
    quantisation (uniform over one clock). The wobble is measured by the encoder itself."""
    cfg = cfg or SceneConfig.typical()
    rate = 2 * np.pi * float(np.mean(cfg.rev_hz))  # rad/s
    edge = np.sqrt(
        (cfg.photo_jitter_s * rate) ** 2
        + (cfg.encoder_jitter_counts * 2 * np.pi / cfg.counts_per_rev) ** 2
        + QUANTUM_RAD**2 / 12
    )
    return float(edge / np.sqrt(2))


def pooled_std(stds) -> np.ndarray:
    """The scatter that fixes with these predicted per-axis stds make together: the root of
    their mean variance. (Their mean std is smaller whenever the stds differ: one fix with
    fewer hits and a 20 x larger std among 200 doubles the scatter, not the mean std.)"""
    return np.sqrt(np.mean(np.square(np.asarray(stds, dtype=float)), axis=0))


def repeatability(
    fixes: int,
    rng: np.random.Generator,
    sigma_rad: float | None = None,
    per_laser_rad: tuple | None = None,
) -> dict:
    """The thesis geometry (baseline 39.92 in, its Section 6.3 angles), `fixes` fixes.

    sigma_rad: independent noise per hit (the setup says the same, as a calibration would),
    the case the solver's predicted std is for. per_laser_rad: instead, each laser's hits
    shift together by one draw of that laser's std per fix, as the thesis's noise is defined:
    the scatter of each laser's Eq. 5.3 angle (Table 6-1), whatever it was made of. The
    solver, weighing hits as independent, has no predicted std for that case; the first-order
    propagation of those three angle noises (uncertainty.propagate) is beside it."""
    point = thesis_point()
    scene = Scene(SceneConfig(position_mm=tuple(point), baseline_mm=THESIS_BASELINE_MM))
    scene.check_coverage()
    common = per_laser_rad is not None
    sigma = float(np.mean(per_laser_rad)) if common else sigma_rad or np.deg2rad(SIGMA_DEG)
    setup = scene.setup().with_changes(angle_noise_deg=float(np.rad2deg(sigma)))
    solver = PoseSolver(setup)
    pos, ref, std = [], [], []
    refused = 0
    for _ in range(fixes):
        seen = look(scene, rng, 0.0 if common else sigma)
        if common:
            shift = np.asarray(per_laser_rad) * rng.standard_normal(3)
            seen.hits = [replace(h, phi_rad=h.phi_rad + float(shift[h.laser])) for h in seen.hits]
        try:
            fix = solver.solve(seen.hits)
        except PoseRefused:
            refused += 1
            continue
        pos.append(fix.position_mm)
        std.append(fix.std_mm)
        ref.append(eq53(seen.hits, seen.widths, THESIS_BASELINE_MM))
    measured = np.std(pos, axis=0, ddof=1)
    predicted = pooled_std(std)
    out = {
        "point_mm": point.tolist(),
        "noise": "per laser (thesis Table 6-1)" if common else "per hit, independent",
        "sigma_deg": float(np.rad2deg(sigma)),
        "fixes": len(pos),
        "refused": refused,
        "hits_per_fix": len(seen.hits),
        "measured_std_mm": measured.tolist(),
        "predicted_std_mm": None if common else predicted.tolist(),
        "predicted_over_measured": None if common else (predicted / measured).tolist(),
        "eq53_std_mm": np.std(ref, axis=0, ddof=1).tolist(),
        "thesis_std_mm": list(THESIS_STD_MM),
        "thesis_theory_std_mm": list(THESIS_THEORY_STD_MM),
    }
    if common:
        t1, t2, t3 = np.deg2rad(THESIS_THETA_DEG)
        angles = (np.pi - t1, np.pi - t3, np.pi / 2 - t2)
        out["propagated_std_mm"] = propagate(
            *angles, THESIS_BASELINE_MM, np.asarray(per_laser_rad)
        ).std_mm.tolist()
    return out


VERILOG_REPEATABILITY_FIXES = 210
VERILOG_REPEATABILITY_SEED = 5


def repeatability_verilog(fixes: int = VERILOG_REPEATABILITY_FIXES) -> dict:
    """Repeatability through the CCPU Verilog (Verilator, full scale, tracking) at the thesis
    geometry with the scene's typical noise (wobble, encoder and photodiode jitter, comparator
    chatter, the clock quantisation): the pose solver and Eq. 5.3 on its UART bytes. The run
    is stored like the arm path's (dev.demo.laser.cached_simulate): a second bench reuses it."""
    from theodolite.dev.ccpu_sim import SimRequest
    from theodolite.dev.demo.laser import cached_simulate
    from theodolite.laser.pipeline import EstimatorSettings, fixes_from_chunks

    req = SimRequest(
        position_mm=tuple(float(v) for v in thesis_point()),
        baseline_mm=THESIS_BASELINE_MM,
        noise="typical",
        mode="tracking",
        fixes=fixes,
        seed=VERILOG_REPEATABILITY_SEED,
        simulator="verilator",
    )
    run = cached_simulate(req, reuse=True)
    scene = Scene(req.scene_config())
    sigma = typical_hit_sigma_rad(scene.config)
    setup = scene.setup().with_changes(angle_noise_deg=float(np.rad2deg(sigma)))
    chunks = [(t, bytes.fromhex(data)) for t, data in run["rx"]]
    out: dict = {"sigma_deg": float(np.rad2deg(sigma)), "cached": run["cached"]}
    for name in ("pose", "eq53"):
        records = fixes_from_chunks(setup, chunks, EstimatorSettings(name))
        made = [r for r in records if r["position_mm"]]
        pos = np.array([r["position_mm"] for r in made])
        out[name] = {
            "fixes": len(made),
            "refused": len(records) - len(made),
            "measured_std_mm": np.std(pos, axis=0, ddof=1).tolist(),
            "predicted_std_mm": pooled_std([r["std_mm"] for r in made]).tolist(),
            "mean_error_mm": float(
                np.mean(np.linalg.norm(pos - scene.reference_point_mm(), axis=1))
            ),
        }
    pose = out["pose"]
    pose["predicted_over_measured"] = (
        np.asarray(pose["predicted_std_mm"]) / np.asarray(pose["measured_std_mm"])
    ).tolist()
    out["crc_errors"] = run["crc_errors"]
    out["wall_s"] = run.get("wall_s")
    return out


def _with_reflection(seen: Look, rng: np.random.Generator) -> tuple[list[Hit], dict]:
    """One photodiode of one laser sees a second pulse of any strength 1-20 deg away: the
    CCPU flags it (pulses = 2) and reports the wider of the two."""
    k = int(rng.integers(len(seen.hits)))
    h = seen.hits[k]
    strength = rng.uniform(0.05, 3.0)  # width relative to the true pulse
    widths = dict(seen.widths)
    phi, width = h.phi_rad, h.width_counts
    if strength > 1.0:
        phi = h.phi_rad + np.deg2rad(rng.uniform(1.0, 20.0)) * rng.choice([-1, 1])
        width = h.width_counts * strength
        widths[(h.laser, h.photo)] = width
    bad = Hit(h.laser, h.photo, float(phi), h.t, width, 2, True)
    return seen.hits[:k] + [bad] + seen.hits[k + 1 :], widths


def reflections(scenes: list[Scene], rng: np.random.Generator, share: float = 0.1) -> dict:
    """A second pulse in `share` of the windows (captures), as in a session: the solver has the
    previous fix (the same pose without the reflection). Every one must be flagged (dropped
    or kept as agreeing), and the fix must not move by more than 3 predicted sigma."""
    sigma = np.deg2rad(SIGMA_DEG)
    moved, flagged, eq53_moved, windows, refused = [], 0, [], 0, 0
    for scene in scenes:
        seen = look(scene, rng, sigma)
        for _ in range(3):  # a fix is three windows
            windows += 1
            if rng.random() >= share:
                continue
            hits, widths = _with_reflection(seen, rng)
            solver = PoseSolver(scene.setup())
            try:
                clean = solver.solve(seen.hits)
            except PoseRefused:
                continue  # no reference fix to compare with
            try:
                fix = solver.solve(hits)
            except PoseRefused as exc:
                refused += 1
                flagged += any(d.reason == "reflection" for d in exc.dropped)
                continue
            notes = [d.reason for d in fix.dropped + fix.flagged]
            flagged += any(n.startswith("reflection") for n in notes)
            d = fix.position_mm - clean.position_mm  # in the fix's own predicted sigma
            moved.append(float(np.max(np.abs(d) / fix.std_mm)))
            e_clean = eq53(seen.hits, seen.widths, scene.config.baseline_mm)
            e_bad = eq53(hits, widths, scene.config.baseline_mm)
            if e_clean is not None and e_bad is not None:
                eq53_moved.append(float(np.max(np.abs(e_bad - e_clean) / clean.std_mm)))
    m = np.asarray(moved)
    count = len(m) + refused
    return {
        "windows": windows,
        "reflections": count,
        "flagged": flagged,
        "refused": refused,
        "max_move_sigma": float(m.max()) if len(m) else None,
        "share_within_3_sigma": float(np.mean(m <= 3.0)) if len(m) else None,
        "eq53_max_move_sigma": float(np.max(eq53_moved)) if eq53_moved else None,
    }


def occlusion(scenes: list[Scene], rng: np.random.Generator) -> dict:
    """Each photodiode blocked in turn: the share of fixes produced (and of those within 3
    predicted sigma of the truth, every axis) and refused with a reason; Eq. 5.3 beside."""
    sigma = np.deg2rad(SIGMA_DEG)
    produced = within = refused = with_reason = total = 0
    eq53_err, pose_err = [], []
    for scene in scenes:
        for j in range(4):
            total += 1
            seen = look(scene, rng, sigma, occluded=(j,))
            try:
                fix = _solve(scene, seen.hits)
            except PoseRefused as exc:
                refused += 1
                with_reason += bool(exc.reason)
                continue
            produced += 1
            within += bool(np.all(np.abs(fix.position_mm - seen.truth) <= 3 * fix.std_mm))
            pose_err.append(_err(fix.position_mm, seen.truth))
            e = eq53(seen.hits, seen.widths, scene.config.baseline_mm)
            if e is not None:
                eq53_err.append(_err(e, seen.truth))
    return {
        "cases": total,
        "produced_share": produced / total,
        "within_3_sigma_share_of_produced": within / produced if produced else None,
        "refused_share": refused / total,
        "refused_with_reason": with_reason,
        "pose_mean_mm": float(np.mean(pose_err)) if pose_err else None,
        "eq53_mean_mm": float(np.mean(eq53_err)) if eq53_err else None,
    }


def _moving_scene(path, s: float, base: SceneConfig) -> Scene:
    return Scene(replace(base, position_mm=tuple(float(v) for v in path(s))))


def _sweep_fraction(base: SceneConfig, m: int, phi_rad: float) -> float:
    """Where in its revolution laser m's plane is at geometric angle phi (0..1 from zero)."""
    return (base.direction[m] * (np.rad2deg(phi_rad) - base.zero_offset_deg[m]) / 360) % 1


def moving_captures(path, duration_s: float, speed_mm_s: float, rng) -> list[tuple]:
    """(stamp, laser, hits, widths) of a receiver moving along `path` (arc length in mm ->
    point) at speed_mm_s: laser m's plane meets photodiode j when the motor angle reaches the
    photodiode's azimuth at that moment (a fixed point: the receiver moves meanwhile). One
    capture per laser per revolution (tracking), stamped 1 ms after its last pulse."""
    base = SceneConfig()
    ref = Scene(base)
    captures = []
    for m in range(3):
        first, last = np.ceil(ref.theta(m, 0.0)), np.floor(ref.theta(m, duration_s))
        for k in np.arange(first, last):
            t = float(ref.time_of(m, np.array([k + 0.5]))[0])
            scene = _moving_scene(path, speed_mm_s * t, base)
            try:
                pulses = [p for p in scene.pulses() if p.laser == m]
            except SceneError:
                continue
            hits, widths = [], {}
            for p in pulses:
                t_hit = float(
                    ref.time_of(m, np.array([k + _sweep_fraction(base, m, p.centre_rad)]))[0]
                )
                for _ in range(3):
                    at = _moving_scene(path, speed_mm_s * np.clip(t_hit, 0.0, duration_s), base)
                    phi = float(at.lasers[m].azimuth_rad(at.photodiodes[p.photo]))
                    t_hit = float(ref.time_of(m, np.array([k + _sweep_fraction(base, m, phi)]))[0])
                if not 0.0 <= t_hit <= duration_s:
                    continue
                width = 2 * p.half_width_rad / (2 * np.pi) * base.counts_per_rev
                quant = QUANTUM_RAD * (rng.random(2) - 0.5).mean()
                hits.append((p.photo, phi + quant, t_hit, width))
                widths[(m, p.photo)] = width
            if hits:
                stamp = max(h[2] for h in hits) + 1e-3
                captured = [Hit(m, j, phi, stamp, w, 1, True) for j, phi, _, w in hits]
                captures.append((stamp, m, captured, widths))
    captures.sort(key=lambda c: c[0])
    return captures


def motion(path, length_mm: float, speed_mm_s: float, rng: np.random.Generator) -> dict:
    """Along `path` at speed_mm_s, noise-free: the motion-aware estimator, the per-fix solver
    and Eq. 5.3, fix by fix (a fix whenever every laser has a new capture), against the
    reference point at the fix's time."""
    base = SceneConfig()
    duration = length_mm / speed_mm_s
    setup = Scene(base).setup()
    per_fix, moving = PoseSolver(setup), MotionEstimator(setup)
    latest: dict[int, tuple] = {}
    fresh: set[int] = set()
    e_fix, e_motion, e_eq53, speeds, refused = [], [], [], [], 0
    for stamp, m, hits, widths in moving_captures(path, duration, speed_mm_s, rng):
        latest[m] = (hits, widths)
        moving.add(m, hits)
        fresh.add(m)
        if len(fresh) < 3:
            continue
        fresh.clear()
        truth = _moving_scene(path, speed_mm_s * min(stamp, duration), base).reference_point_mm()
        all_hits = [h for hs, _ in latest.values() for h in hs]
        all_widths = {k: v for _, w in latest.values() for k, v in w.items()}
        try:
            e_fix.append(_err(per_fix.solve(all_hits).position_mm, truth))
            fix = moving.solve_window()
        except PoseRefused:
            refused += 1
            continue
        if fix.velocity_mm_s is not None:
            e_motion.append(_err(fix.position_mm, truth))
            speeds.append(float(np.linalg.norm(fix.velocity_mm_s)))
        e = eq53(all_hits, all_widths, base.baseline_mm)
        if e is not None:
            e_eq53.append(_err(e, truth))
    return {
        "speed_mm_s": speed_mm_s,
        "fixes": len(e_fix),
        "refused": refused,
        "motion": _stats(e_motion),
        "per_fix": _stats(e_fix),
        "eq53": _stats(e_eq53),
        "speed_estimated_mean_mm_s": float(np.mean(speeds)) if speeds else None,
    }


def path_function(points: np.ndarray):
    """-> (s_mm -> point, length_mm): a polyline walked by arc length."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])

    def at(s: float) -> np.ndarray:
        return np.array([np.interp(s, arc, points[:, k]) for k in range(3)])

    return at, float(arc[-1])


def arm_path_verilog(progress: Progress = None) -> dict:
    """The demo's 27-point arm path on the CCPU Verilog (Verilator, full scale), its stored
    runs reused when the request and the sources are the same; pose and Eq. 5.3 errors."""
    import tempfile
    from concurrent.futures import ProcessPoolExecutor
    from pathlib import Path

    from theodolite.dev.demo import laser as demo

    cfg = demo.LaserConfig(reuse_runs=True, check_simulator=None)
    done = [0]

    def log(_line: str) -> None:
        done[0] += 1
        if progress:
            progress(min(done[0], cfg.points), cfg.points)

    with tempfile.TemporaryDirectory(prefix="theodolite-arm-path-") as tmp:
        logs = Path(tmp)
        demo.build(cfg, logs)
        with ProcessPoolExecutor(max_workers=cfg.jobs) as pool:
            result = demo.run_path(cfg, log, pool, logs)
        demo.path_table(cfg, result, logs)
    points = result["points"]
    return {
        "simulator": cfg.simulator,
        "scale": cfg.scale,
        "points": len(points),
        "pose": {
            "n": result["fixes"],
            "mean_mm": result["mean_error_mm"],
            "max_mm": result["max_error_mm"],
        },
        "eq53": {
            "n": result["eq53_fixes"],
            "mean_mm": result["eq53_mean_error_mm"],
            "max_mm": result["eq53_max_error_mm"],
        },
        "ccpu_mean_mm": result["ccpu_mean_error_mm"],
        "crc_errors": sum(p["crc_errors"] for p in points),
    }
