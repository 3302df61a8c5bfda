"""The bench's range bound: the estimate that knows the robot's own scene model."""

import numpy as np
import pytest

from theodolite.bearing.scene import Robot
from theodolite.dev.bench import range_bound

REGION = range_bound.Region((-30.0, 30.0), (5.0, 20.0))


def test_on_the_ideal_board_the_bound_finds_the_range():
    robot = Robot.from_seed(0, heterogeneity=0.0)
    angles = np.array([-22.0, -7.5, 0.0, 12.25, 26.0])
    dists = np.array([5.5, 8.0, 12.3, 16.0, 19.0])
    counts = robot.read_raw_batch(angles, dists, 8, rng=np.random.default_rng(3))
    est = range_bound.estimate_range(robot, counts, REGION, 8)
    assert np.all(np.abs(est / dists - 1) < 0.03)


def test_where_the_counts_fold_the_bound_cannot_tell_the_distances_apart():
    """Robot 4's strongest receiver reads about the same at 9.5 and 13.5 cm near 11 deg
    (docs/bearing-calibration.md): the bound, knowing the robot, still cannot split them,
    while at 0 deg on the ideal board the same distances come out apart."""
    folded = Robot.from_seed(4, 1.0)
    ideal = Robot.from_seed(0, 0.0)
    dists = np.array([9.5, 13.5])
    rng = np.random.default_rng(5)
    for robot, angle, at_least in ((folded, 11.25, None), (ideal, 0.0, 0.9)):
        counts = robot.read_raw_batch(np.full(2, angle), dists, 8, rng=rng)
        est = range_bound.estimate_range(robot, counts, REGION, 8)
        spread = (est[1] - est[0]) / (dists[1] - dists[0])
        if at_least is None:
            assert spread < 0.6
        else:
            assert spread > at_least


def test_the_bench_prints_the_bound_beside_the_fitted_range():
    from theodolite.dev.bench import range_correction as rc

    (result,) = rc.run_all(1)
    text, fields = rc.report([result])
    unrefused = result.unrefused.range_stats()["range_rel_rms"]
    assert 0 < result.bound < unrefused  # the fitted model cannot beat what knows the robot
    assert float(fields["range_bound_worst"]) == round(result.bound, 4)
    assert set(result.candidates) == {2, 3} and "cubic candidate" in text
    assert "range bound on those readings" in text


def test_the_candidate_polynomial_follows_range_from_the_count_shape():
    """On a robot whose counts carry the range, the cubic fits it and stays in 5-20 cm."""
    from theodolite.dev.bench import range_candidate as rcand
    from theodolite.dev.bench import range_correction as rc

    train, held = rc.robot_data(2, "range"), rc.robot_data(2, "range-between")
    model = rcand.PolynomialRange(3, train.intensities, train.distance_cm)
    est = model.range_cm(held.intensities)
    assert np.sqrt(np.mean((est / held.distance_cm - 1) ** 2)) < 0.05  # a line in the logs: 20%
    far = model.range_cm(np.zeros((1, 8), dtype=np.int64))  # darker than any calibration
    assert far[0] == pytest.approx(rcand.RANGE_CM[1], rel=0.25) and far[0] <= 20.0
