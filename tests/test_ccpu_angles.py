"""Angles from captures: sub-count interpolation, Eq. 5.1 and the width-weighted Eq. 5.3,
raw -> geometric through the setup, fixes through geometry.triangulate; and the scene model's
sweep geometry agrees with geometry.forward_angles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from theodolite.laser.angles import (
    AngleError,
    FixAssembler,
    edge_position,
    fix_position,
    geometric_angles,
    photo_angles,
    raw_angle,
    tracking_window,
)
from theodolite.laser.frames import Capture
from theodolite.laser.geometry import forward_angles
from theodolite.laser.scene import Scene, SceneConfig, SceneError
from theodolite.laser.setup import LaserMapping, Setup

pytestmark = pytest.mark.host
N = 20504


def capture(laser: int, edges: list[tuple[float, float]], rev_count: int = N, flags: int = 0):
    """A capture whose photodiode pulses span the given (rise, fall) positions in counts,
    with 200 clocks per count."""
    fc, width, rdt, fdt = [0] * 4, [0] * 4, [0] * 4, [0] * 4
    span, pulses = [0] * 4, [0] * 4
    for j, (rise, fall) in enumerate(edges):
        rdt[j], width[j] = round((rise % 1) * 200), int(fall) - int(rise)
        fc[j], fdt[j] = int(fall) % rev_count, round((fall % 1) * 200)
        span[j], pulses[j] = 200, 1
    return Capture(
        seq=0,
        laser=laser,
        flags=flags,
        rev_count=rev_count,
        start_count=0,
        fall_count=tuple(fc),
        width=tuple(width),
        rise_dt=tuple(rdt),
        rise_span=tuple(span),
        fall_dt=tuple(fdt),
        fall_span=tuple(span),
        pulses=tuple(pulses),
    )


def test_edge_position_interpolates_and_refuses_saturated_timing():
    assert edge_position(100, 50, 200) == (100.25, True)
    assert edge_position(100, 0, 0xFFFF) == (100.5, False)
    assert edge_position(7, 10, 0) == (7.5, False)


def test_eq51_and_eq53_weighting():
    setup = Setup()
    cap = capture(0, [(1000.0, 1010.0), (1100.0, 1130.0)])
    a = photo_angles(cap, setup)
    assert [p.width for p in a] == [10.0, 30.0]
    assert a[0].raw_rad == pytest.approx(1005 / N * 2 * math.pi)
    expected = (10 * 1005 + 30 * 1115) / 40 / N * 2 * math.pi
    assert raw_angle(cap, setup) == pytest.approx(expected)


def test_measured_count_per_revolution_normalises():
    setup = Setup()
    assert raw_angle(capture(0, [(5000.0, 5002.0)], rev_count=20000), setup) == pytest.approx(
        5001 / 20000 * 2 * math.pi
    )


def test_a_pulse_across_the_beam_break_is_unwrapped():
    cap = capture(0, [(N - 3.0, N + 5.0)])
    assert raw_angle(cap, Setup()) == pytest.approx((N + 1) / N * 2 * math.pi % (2 * math.pi))


def test_no_hit_is_an_error():
    cap = capture(1, [], flags=1 << 1)
    with pytest.raises(AngleError, match="laser C"):
        raw_angle(cap, Setup())


def test_captures_synthesised_from_a_point_triangulate_back():
    setup = Setup(
        lasers={
            "A": LaserMapping(270.0, 1),
            "C": LaserMapping(270.0, -1),
            "D": LaserMapping(180.0, 1),
        }
    )
    point = np.array([1000.0, 123.0, -77.0])
    phi = np.array(forward_angles(point, setup.baseline_mm))
    caps = {}
    for i, name in enumerate(("A", "C", "D")):
        raw = setup.lasers[name].raw_rad(phi[i])
        centre = raw / (2 * math.pi) * N
        caps[i] = capture(i, [(centre - 20.0, centre + 20.0)])
    np.testing.assert_allclose(geometric_angles(caps, setup), phi, atol=1e-5)
    np.testing.assert_allclose(fix_position(caps, setup), point, atol=0.05)
    asm = FixAssembler(setup)
    assert asm.add(caps[0]) is None and asm.add(caps[1]) is None
    fix = asm.add(caps[2])
    np.testing.assert_allclose(fix.position_mm, point, atol=0.05)
    lo, hi = tracking_window(caps[0], setup, margin_deg=1.0)
    assert lo < caps[0].rise_count[0] and hi > caps[0].fall_count[0]


def test_scene_sweep_geometry_agrees_with_forward_angles():
    rng = np.random.default_rng(3)
    scene = Scene(SceneConfig())
    points = rng.uniform([200, -600, -400], [2000, 600, 400], (50, 3))
    ours = np.stack([laser.azimuth_rad(points) for laser in scene.lasers], axis=-1)
    theirs = np.stack(forward_angles(points, 400.0), axis=-1)
    np.testing.assert_allclose(ours, theirs, atol=1e-12)


def test_scene_refuses_positions_out_of_coverage():
    with pytest.raises(SceneError, match="behind the lasers"):
        Scene(SceneConfig(position_mm=(-100.0, 0.0, 0.0))).check_coverage()
    with pytest.raises(SceneError, match="fan"):
        Scene(SceneConfig(position_mm=(500.0, 0.0, 900.0))).check_coverage()
