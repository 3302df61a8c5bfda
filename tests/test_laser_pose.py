"""The pose solver (laser.pose), its outlier screen and the motion-aware estimator
(laser.motion) on the host's scene model, and the fix records they give the pipeline."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from theodolite.dev.bench import laser_pose as lp
from theodolite.laser.hits import Hit
from theodolite.laser.motion import MotionEstimator
from theodolite.laser.pose import PoseRefused, PoseSettings, PoseSolver, solve_hits
from theodolite.laser.rotation import exp_map, log_map, to_euler_deg
from theodolite.laser.scene import Scene, SceneConfig

pytestmark = pytest.mark.host

SIGMA = np.deg2rad(0.0205)


def exact_hits(scene: Scene) -> list[Hit]:
    return [Hit(p.laser, p.photo, p.centre_rad, 0.0, 5.0, 1, True) for p in scene.pulses()]


def test_known_orientation_recovers_the_reference_point_where_eq53_is_biased():
    rng = np.random.default_rng(1)
    for scene in lp.coverage_scenes(15, rng, orientations=True):
        fix = PoseSolver(scene.setup()).solve(exact_hits(scene))
        assert fix.mode == "position"
        assert np.linalg.norm(fix.position_mm - scene.reference_point_mm()) < 1e-6
        assert np.max(np.abs(fix.residuals_rad)) < 1e-9
    seen = lp.look(scene, rng)
    bias = np.linalg.norm(lp.eq53(seen.hits, seen.widths, 400.0) - seen.truth)
    assert bias > 1.0  # the lit faces pull Eq. 5.3 towards the lasers


def test_predicted_std_matches_the_scatter_of_noisy_fixes():
    rng = np.random.default_rng(2)
    scene = Scene(SceneConfig(position_mm=(900.0, 150.0, -100.0)))
    solver = PoseSolver(scene.setup())
    fixes = [solver.solve(lp.look(scene, rng, SIGMA).hits) for _ in range(400)]
    measured = np.std([f.position_mm for f in fixes], axis=0)
    predicted = np.mean([f.std_mm for f in fixes], axis=0)
    np.testing.assert_allclose(predicted / measured, 1.0, atol=0.15)


def test_a_disagreeing_reflection_is_dropped_an_agreeing_one_kept_both_flagged():
    scene = Scene(SceneConfig(position_mm=(1000.0, 100.0, 50.0)))
    hits = exact_hits(scene)
    assert len(hits) >= 5
    solver = PoseSolver(scene.setup())
    clean = solver.solve(hits)
    h = hits[0]
    wide = Hit(h.laser, h.photo, h.phi_rad + np.deg2rad(10.0), 0.0, 12.0, 2, True)
    fix = solver.solve([wide, *hits[1:]])
    assert [d.reason for d in fix.dropped] == ["reflection"] and not fix.flagged
    assert np.max(np.abs(fix.position_mm - clean.position_mm) / fix.std_mm) < 1e-3
    narrow = Hit(h.laser, h.photo, h.phi_rad, 0.0, 5.0, 2, True)  # the widest pulse is true
    fix = solver.solve([narrow, *hits[1:]])
    assert not fix.dropped and [d.hit for d in fix.flagged] == [narrow]


def test_partial_pulses_and_residual_outliers_are_dropped_with_the_reason():
    rng = np.random.default_rng(4)
    for scene in lp.coverage_scenes(200, rng, orientations=True):
        hits = exact_hits(scene)
        counts = [sum(h.laser == m for h in hits) for m in range(3)]
        if max(counts) >= 3 and sorted(counts)[1] >= 2:
            break  # the shifted hit's laser keeps two others to tell which one is wrong
    h1 = next(h for h in hits if h.laser == int(np.argmax(counts)))
    h0 = next(h for h in hits if h.laser != h1.laser and counts[h.laser] >= 2)
    hits = [h0, h1, *(h for h in hits if h not in (h0, h1))]
    cut = Hit(h0.laser, h0.photo, h0.phi_rad, 0.0, 5.0, 1, False)
    off = Hit(h1.laser, h1.photo, h1.phi_rad + np.deg2rad(0.5), 0.0, 5.0, 1, True)
    fix = PoseSolver(scene.setup()).solve([cut, off, *hits[2:]])
    reasons = {d.hit.name: d.reason for d in fix.dropped}
    assert reasons[cut.name] == "partial pulse"
    assert reasons[off.name].startswith("residual") and reasons[off.name].endswith("sigma")
    assert np.linalg.norm(fix.position_mm - scene.reference_point_mm()) < 1e-6


def test_an_outlier_two_hits_cannot_tell_apart_is_refused_not_guessed():
    scene = Scene(SceneConfig(position_mm=(1000.0, -100.0, 50.0)))
    hits = exact_hits(scene)
    assert sum(h.laser == 0 for h in hits) == 2  # upright: two faces see laser A
    h = next(h for h in hits if h.laser == 0)
    off = Hit(h.laser, h.photo, h.phi_rad + np.deg2rad(0.5), 0.0, 5.0, 1, True)
    with pytest.raises(PoseRefused, match="disagree and the others cannot tell"):
        PoseSolver(scene.setup()).solve([off if g is h else g for g in hits])


def test_fixes_the_hits_do_not_determine_are_refused_with_the_reason():
    scene = Scene(SceneConfig(position_mm=(1000.0, 0.0, 0.0)))
    hits = exact_hits(scene)
    with pytest.raises(PoseRefused, match="no earlier fix"):
        PoseSolver(scene.setup()).solve([h for h in hits if h.laser != 2])
    solver = PoseSolver(scene.setup())
    solver.solve(hits)
    with pytest.raises(PoseRefused, match="degenerate geometry, hits from lasers A, C"):
        solver.solve([h for h in hits if h.laser != 2])  # A and C planes both contain z
    with pytest.raises(PoseRefused, match="2 usable hit"):
        solver.solve(hits[:2])


def _three_faces_scene() -> Scene:
    """A 100 mm receiver turned so photodiode 0 points away from the lasers: the other three
    face them, and eight hits from three photodiodes determine the orientation."""
    away = np.ones(3) / np.sqrt(3)
    axis = np.cross(away, [1.0, 0.0, 0.0])
    turn = exp_map(axis / np.linalg.norm(axis) * np.arccos(away[0]))
    diodes = np.asarray(SceneConfig().photodiodes_mm) * 100.0 / 30.0
    return Scene(
        SceneConfig(
            position_mm=(900.0, 100.0, 50.0),
            orientation_deg=tuple(to_euler_deg(turn)),
            photodiodes_mm=tuple(map(tuple, diodes)),
        )
    )


def test_orientation_is_estimated_where_observable_and_carried_where_not():
    scene = _three_faces_scene()
    truth = scene.setup().rotation
    start = truth @ exp_map(np.deg2rad([3.0, -2.0, 2.0]))
    rough = scene.setup().with_changes(orientation_deg=tuple(to_euler_deg(start)))
    settings = PoseSettings(orientation="estimate", max_orientation_std_deg=5.0)
    solver = PoseSolver(rough, settings)
    hits = exact_hits(scene)
    assert len(hits) == 8 and len({h.photo for h in hits}) == 3
    fix = solver.solve(hits)
    assert fix.mode == "pose"
    assert np.rad2deg(np.linalg.norm(log_map(truth.T @ fix.rotation))) < 0.01
    assert np.linalg.norm(fix.position_mm - scene.reference_point_mm()) < 1e-4
    assert fix.orientation_std_deg is not None and np.all(fix.orientation_std_deg < 5.0)
    few = [h for h in hits if h.photo != 3]  # two photodiodes: the orientation is not determined
    carried = solver.solve(few)
    assert carried.mode == "pose, carried orientation"
    assert np.rad2deg(np.linalg.norm(log_map(truth.T @ carried.rotation))) < 0.01
    known = PoseSolver(scene.setup(), PoseSettings(orientation="known")).solve(hits)
    assert known.mode == "position" and known.orientation_cov_rad2 is None


def test_orientation_two_poses_fit_equally_is_declined():
    """Photodiodes 0 and 3 seen by all three lasers fix two points; photodiode 1, seen by laser
    A alone, lies on a circle about the line through them that meets A's plane twice."""
    scene = Scene(
        SceneConfig(position_mm=(545.5, 248.4, -100.6), orientation_deg=(-94.5, -39.5, 76.6))
    )
    setup = scene.setup().with_changes(angle_noise_deg=0.0004)
    hits = exact_hits(scene)
    assert sorted(h.name for h in hits) == ["A0", "A1", "A3", "C0", "C3", "D0", "D3"]
    solver = PoseSolver(setup, PoseSettings(orientation="estimate"))
    fix = solver.solve(hits)
    assert fix.mode == "position" and fix.orientation_cov_rad2 is None
    # the twin is real: some restart lands on another orientation that fits as well
    truth = setup.rotation
    t = scene.reference_point_mm()
    others = []
    for deg in (5.0, 20.0, 60.0):
        for axis in np.eye(3):
            for sign in (1.0, -1.0):
                start = truth @ exp_map(sign * np.deg2rad(deg) * axis)
                sol = solve_hits(solver.model, hits, t, start, orientation=True)
                if sol.converged and np.max(np.abs(sol.residuals)) < 1e-9:
                    others.append(np.rad2deg(np.linalg.norm(log_map(truth.T @ sol.rotation))))
    assert min(others) < 1e-6 and max(others) > 1.0


def test_estimated_orientation_is_within_its_predicted_sigma():
    """Noisy fixes of a pose whose hits determine the orientation: the error's Mahalanobis
    distance under the reported covariance is chi-square with 3 dof (mean 3, 0.27 % above
    14.16), started 5 deg off as a rough mount would be."""
    scene = _three_faces_scene()
    truth = scene.setup().rotation
    sigma_deg = 0.0004
    start = truth @ exp_map(np.deg2rad([3.0, -3.0, 2.0]))
    rough = scene.setup().with_changes(
        orientation_deg=tuple(to_euler_deg(start)), angle_noise_deg=sigma_deg
    )
    rng = np.random.default_rng(6)
    d2 = []
    for _ in range(30):
        fix = PoseSolver(rough, PoseSettings(orientation="estimate")).solve(
            lp.look(scene, rng, np.deg2rad(sigma_deg)).hits
        )
        assert fix.mode == "pose"
        d2.append(lp.orientation_error_d2(truth, fix)[0])
    assert 1.8 < np.mean(d2) < 4.5  # 30 draws: the mean's own std is 0.45
    assert np.sum(np.asarray(d2) > lp.CHI2_3DOF_3SIGMA) <= 1


def test_motion_estimator_follows_a_moving_receiver_and_reports_its_velocity():
    rng = np.random.default_rng(3)
    start, end = np.array([900.0, -50.0, 0.0]), np.array([1000.0, 50.0, 20.0])
    length = float(np.linalg.norm(end - start))

    def path(s):
        return start + (end - start) * s / length

    result = lp.motion(path, length, 100.0, rng)
    assert result["fixes"] >= 10
    assert result["motion"]["mean_mm"] < 0.5 < result["per_fix"]["mean_mm"]
    assert result["speed_estimated_mean_mm_s"] == pytest.approx(100.0, rel=0.05)


def test_motion_estimator_without_a_second_look_is_a_plain_fix():
    scene = Scene(SceneConfig(position_mm=(1000.0, 0.0, 0.0)))
    est = MotionEstimator(scene.setup())
    for m in range(3):
        est.add(m, [h for h in exact_hits(scene) if h.laser == m])
    fix = est.solve_window()
    assert fix.velocity_mm_s is None and fix.mode == "position"


def test_pipeline_records_say_estimator_mode_residuals_and_velocity():
    from theodolite.dev.bench.laser import ideal_ccpu_frames
    from theodolite.laser.pipeline import EstimatorSettings, Pipeline

    scene = Scene(SceneConfig())
    setup = scene.setup().with_changes(photodiodes_mm=((0.0, 0.0, 0.0),) * 4)
    points = [[900.0 + 10 * k, 0.0, 0.0] for k in range(4)]
    for name in ("pose", "motion", "eq53"):
        out = io.StringIO()
        pipeline = Pipeline(setup, out=out, estimator=EstimatorSettings(name))
        for k, frame in enumerate(ideal_ccpu_frames(setup, points)):
            pipeline.feed(0.1 * k, frame)
        records = [json.loads(line) for line in out.getvalue().splitlines()]
        assert len(records) == 4 and all(r["estimator"] == name for r in records)
        if name == "eq53":
            np.testing.assert_allclose([r["position_mm"] for r in records], points, atol=0.01)
            continue
        assert {"mode", "hits", "dropped", "refused", "cov_mm2", "residuals_deg"} <= set(records[0])
        if name == "pose":
            np.testing.assert_allclose([r["position_mm"] for r in records], points, atol=0.01)
            continue
        # the receiver steps 10 mm between fixes, 0.3 s apart: 33 mm/s on average, and the fix
        # is extrapolated to its newest hit
        assert records[0]["velocity_mm_s"] is None  # one look at each laser yet
        assert records[-1]["velocity_mm_s"][0] == pytest.approx(33.3, rel=0.2)
        assert abs(records[-1]["position_mm"][0] - points[-1][0]) < 10.0


def test_replay_of_the_shipped_session_with_the_pose_solver_removes_the_bias():
    from importlib.resources import files

    from theodolite.laser.session_log import replay_log

    example = files("theodolite.examples") / "ccpu-session.ndjson"
    out = io.StringIO()
    pose, logged = replay_log(example, out=out)
    assert logged and pose.fixes >= len(logged)
    assert pose.records.estimator.name == "pose"  # a log from before estimators
    assert abs(logged[0]["position_mm"][0] - 1000.0) > 5.0  # it logged Eq. 5.3 fixes
    first = json.loads(out.getvalue().splitlines()[0])
    assert np.linalg.norm(np.asarray(first["position_mm"]) - [1000.0, 0.0, 0.0]) < 0.1


def test_setup_keeps_orientation_and_reference_and_reads_older_files():
    from theodolite.laser.setup import Setup, SetupError, dump_setup, parse_setup

    old = dump_setup(Setup()).replace("orientation_deg = [0.0, 0.0, 0.0]", "")
    assert "orientation_deg" not in old.split("[receiver]")[1].split("[workspace]")[0]
    plain = parse_setup(old, "old.toml")
    np.testing.assert_allclose(plain.rotation, np.eye(3))
    np.testing.assert_allclose(plain.reference_point_mm, 0.0, atol=1e-12)
    turned = Setup().with_changes(orientation_deg=(10.0, -20.0, 30.0), reference_mm=(1.0, 2.0, 3.0))
    again = parse_setup(dump_setup(turned), "turned.toml")
    assert again.orientation_deg == (10.0, -20.0, 30.0) and again.reference_mm == (1.0, 2.0, 3.0)
    np.testing.assert_allclose(to_euler_deg(again.rotation), (10.0, -20.0, 30.0))
    bad = dump_setup(Setup()).replace("orientation_deg = [0.0, 0.0, 0.0]", "orientation_deg = [1]")
    with pytest.raises(SetupError, match=r"bad.toml: line \d+: receiver.orientation_deg must be 3"):
        parse_setup(bad, "bad.toml")
