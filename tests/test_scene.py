"""The IR scene model: deterministic robots, inverse-square physics, ADC limits, ambient."""

from __future__ import annotations

import numpy as np
import pytest

from theodolite.bearing import scene
from theodolite.bearing.scene import ADC_BITS, VREF_MV, Robot, adc_counts

pytestmark = pytest.mark.host


def test_contract_constants():
    assert VREF_MV == 5000.0
    assert ADC_BITS == 10


def test_same_seed_same_robot_and_different_seed_differs():
    a, b = Robot.from_seed(7), Robot.from_seed(7)
    assert a == b
    assert np.array_equal(a.sensor_mv(15, 6), b.sensor_mv(15, 6))
    assert Robot.from_seed(8).gain != a.gain


def test_heterogeneity_zero_is_the_ideal_symmetric_board():
    ideal = Robot.from_seed(3, heterogeneity=0.0)
    assert ideal.gain == (1.0,) * 8
    left, right = ideal.sensor_mv(-20, 10), ideal.sensor_mv(20, 10)
    # Mirror image: IR2 <-> IR8, IR3 <-> IR7, IR4 <-> IR6.
    mirror = [0, 7, 6, 5, 4, 3, 2, 1]
    np.testing.assert_allclose(left, right[mirror], rtol=1e-12)


def test_sensor_mv_shape_range_and_facing_sensor_strongest():
    mv = Robot.from_seed(1, heterogeneity=0.0).sensor_mv(0, 12)
    assert mv.shape == (8,)
    assert np.all((mv >= 0) & (mv <= VREF_MV))
    assert np.argmax(mv) == 0
    assert np.all(mv[3:6] == 0)  # the rear sensors are hidden by the board


def test_inverse_square_far_field():
    """On axis the emitter-receiver range is the rim gap, so the signal goes as 1/d^2."""
    robot = Robot.from_seed(2, heterogeneity=0.0)
    near, far = robot.signal_mv([0, 0], [10, 20])[:, 0]
    assert near / far == pytest.approx(4.0, rel=1e-9)


def test_saturation_at_vref_and_adc_1023():
    robot = Robot.from_seed(2, heterogeneity=0.0)
    mv = robot.sensor_mv(0, 0.5)
    assert mv[0] == VREF_MV
    assert adc_counts(mv)[0] == 1023
    assert adc_counts(-5.0) == 0
    assert adc_counts(VREF_MV / 1024 * 100 + 1e-9) == 100


def test_emitter_off_leaves_only_ambient():
    robot = Robot.from_seed(4)
    amb = np.arange(8) * 100.0
    np.testing.assert_array_equal(robot.sensor_mv(0, 5, emitter_on=False, ambient_mv=amb), amb)
    on = robot.sensor_mv(0, 5, emitter_on=True, ambient_mv=300.0)
    np.testing.assert_allclose(on, np.clip(robot.sensor_mv(0, 5) + 300.0, 0, VREF_MV))


def test_noise_is_reproducible_from_the_rng_and_absent_without_it():
    robot = Robot.from_seed(5)
    a = robot.sensor_mv(10, 8, rng=np.random.default_rng(1))
    b = robot.sensor_mv(10, 8, rng=np.random.default_rng(1))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, robot.sensor_mv(10, 8))


def test_batch_matches_single_calls():
    robot = Robot.from_seed(6)
    bearings, distances = np.array([-30.0, 0.0, 45.0]), np.array([5.0, 11.0, 20.0])
    batch = robot.sensor_mv_batch(bearings, distances)
    for row, (b, d) in zip(batch, zip(bearings, distances, strict=True), strict=True):
        np.testing.assert_array_equal(row, robot.sensor_mv(b, d))


def test_read_raw_rejects_constant_ambient():
    robot = Robot.from_seed(9)
    dark = robot.read_raw_batch([15.0], [10.0], samples=4)
    lit = robot.read_raw_batch([15.0], [10.0], samples=4, ambient_mv=250.0)
    assert np.abs(dark - lit).max() <= 1  # only the quantisation step moves
    assert dark.dtype.kind == "i"


def test_uncalibrated_heterogeneous_robot_has_paper_sized_errors():
    """Eq. 1 with unit weights: the ideal board keeps the narrow-receiver bias of a few deg,
    heterogeneity adds errors of the paper's order (its uncalibrated RMS is about 18 deg)."""
    psi = np.radians(np.asarray(scene.NOMINAL_PSI_DEG)[[0, 1, 2, 6, 7]])
    angles = np.repeat([-30.0, -15.0, 0.0, 15.0, 30.0], 16)
    dists = np.tile(np.arange(5.0, 21.0), 5)

    def rms(robot):
        s = robot.signal_mv(angles, dists)[:, [0, 1, 2, 6, 7]]
        est = np.degrees(np.arctan2(s @ np.sin(psi), s @ np.cos(psi)))
        return float(np.sqrt(np.mean((angles - est) ** 2)))

    ideal = rms(Robot.from_seed(0, heterogeneity=0.0))
    assert 2.0 < ideal < 8.0
    assert np.median([rms(Robot.from_seed(s)) for s in range(10)]) > ideal + 3.0


def test_ideal_board_error_falls_with_distance():
    """Section 6.1: closer robots err more (parallax, emitter beam, narrow receivers)."""
    robot = Robot.from_seed(0, heterogeneity=0.0)
    psi = np.radians(np.asarray(scene.NOMINAL_PSI_DEG)[[0, 1, 2, 6, 7]])
    dists = np.arange(5.0, 21.0)
    s = robot.signal_mv(np.full(dists.size, 15.0), dists)[:, [0, 1, 2, 6, 7]]
    err = 15.0 - np.degrees(np.arctan2(s @ np.sin(psi), s @ np.cos(psi)))
    assert np.all(np.diff(np.abs(err)) < 0)
    assert abs(err[0]) > 3 * abs(err[-1])
