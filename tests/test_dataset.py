"""Dataset CSV format, validation messages, plans, simulation and the held-out split."""

from __future__ import annotations

import numpy as np
import pytest

from theodolite.bearing import dataset, plans
from theodolite.bearing.dataset import COLUMNS, DatasetError, parse_csv, read_csv
from theodolite.bearing.scene import Robot

pytestmark = pytest.mark.host

HEADER = ",".join(COLUMNS)


def small(robot_seed: int = 1, plan: str = "paper") -> dataset.Dataset:
    rng = np.random.default_rng(robot_seed)
    return dataset.simulate(Robot.from_seed(robot_seed), plans.get_plan(plan), 2, rng=rng)


def test_paper_plan_is_the_papers_m_400():
    plan = plans.get_plan("paper")
    assert plan.size == 400 == len(plan.points())
    assert plan.angles_deg == (-30.0, -15.0, 0.0, 15.0, 30.0)
    assert plan.distances_cm == tuple(float(d) for d in range(5, 21))
    assert plan.repeats == 5


def test_dense_plan_covers_angles_between_and_beyond():
    dense = plans.get_plan("dense")
    paper = set(plans.get_plan("paper").angles_deg)
    assert min(dense.angles_deg) < -30 and max(dense.angles_deg) > 30
    assert set(dense.angles_deg) - paper
    assert dense.size == len(dense.points())


def test_unknown_plan_is_a_clear_error():
    with pytest.raises(Exception, match="unknown plan 'wide'"):
        plans.get_plan("wide")


def test_csv_round_trip_keeps_every_value(tmp_path):
    ds = small()
    path = tmp_path / "d.csv"
    dataset.write_csv(path, ds, ("robot_seed=1",))
    back = read_csv(path)
    assert path.read_text().splitlines()[1] == HEADER
    for name in ("angle_deg", "distance_cm", "repeat", "intensities"):
        assert np.array_equal(getattr(back, name), getattr(ds, name))
    assert len(back.sha256) == 64


def test_same_robot_and_noise_seed_give_the_same_file(tmp_path):
    assert small(4).to_csv_text() == small(4).to_csv_text()
    assert small(4).to_csv_text() != small(5).to_csv_text()


ROW = "15,6,0,100,20,0,0,0,0,0,30"


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "no header line"),
        ("angle_deg,distance_cm\n1,2\n", "missing column(s) repeat, ir1"),
        (HEADER + ",extra\n", "unknown column(s) extra"),
        (HEADER + "\n", "no data rows"),
        (HEADER + "\n15,6,0,100\n", ":2: 4 fields, the header has 11"),
        (HEADER + "\n" + ROW + "\n15,6,0,1x0,20,0,0,0,0,0,30\n", ":3:4: column ir1: '1x0' is not"),
        (HEADER + "\n15,6,0,nan,20,0,0,0,0,0,30\n", ":2:4: column ir1: nan is not a finite"),
        (HEADER + "\n15,6,0,100,-1,0,0,0,0,0,30\n", ":2:5: column ir2: negative intensity"),
        (HEADER + "\n15,6,0,100,20,0,0,0,0,0,1024\n", ":2:11: column ir8: intensity 1024.0 above"),
        (HEADER + "\n15,6,0,100.5,20,0,0,0,0,0,30\n", ":2:4: column ir1: intensity 100.5 is not"),
        (HEADER + "\n15,0,0,100,20,0,0,0,0,0,30\n", ":2:2: column distance_cm: distance 0.0"),
        (HEADER + "\n15,6,0.5,100,20,0,0,0,0,0,30\n", ":2:3: column repeat: repeat 0.5"),
        (HEADER + "\n200,6,0,100,20,0,0,0,0,0,30\n", ":2:1: column angle_deg: bearing 200.0"),
    ],
)
def test_malformed_files_are_rejected_with_line_and_column(text, message):
    with pytest.raises(DatasetError) as exc:
        parse_csv(text, "data.csv")
    assert message in str(exc.value)
    assert str(exc.value).startswith("data.csv")


def test_columns_may_come_in_any_order_and_comments_are_skipped():
    names = list(reversed(COLUMNS))
    row = list(reversed(ROW.split(",")))
    ds = parse_csv("# provenance\n" + ",".join(names) + "\n" + ",".join(row) + "\n")
    assert ds.angle_deg[0] == 15 and ds.intensities[0, 0] == 100 and ds.intensities[0, 7] == 30


def test_missing_file_is_a_dataset_error(tmp_path):
    with pytest.raises(DatasetError, match="no such dataset file"):
        read_csv(tmp_path / "nope.csv")


def test_holdout_takes_whole_cells_at_every_angle():
    ds = small()
    mask = dataset.holdout_mask(ds, 0.25, seed=3)
    cells_out = {(a, d) for a, d in zip(ds.angle_deg[mask], ds.distance_cm[mask], strict=True)}
    cells_in = {(a, d) for a, d in zip(ds.angle_deg[~mask], ds.distance_cm[~mask], strict=True)}
    assert not cells_out & cells_in  # no cell is split between training and held-out
    for angle in plans.get_plan("paper").angles_deg:
        assert sum(1 for a, _ in cells_out if a == angle) == 4  # 25 % of 16 distances
    assert np.array_equal(mask, dataset.holdout_mask(ds, 0.25, seed=3))
    assert not np.array_equal(mask, dataset.holdout_mask(ds, 0.25, seed=4))


@pytest.mark.parametrize("fraction", [0.0, 1.0, 1.5])
def test_holdout_fraction_must_leave_both_sides(fraction):
    with pytest.raises(Exception, match="--holdout"):
        dataset.holdout_mask(small(), fraction, seed=0)


class _Bench:
    """A neighbour on the scene model: place() moves it, measure() reads like READ_RAW."""

    def __init__(self, stop_after_cells: int | None = None):
        self.robot = Robot.from_seed(2)
        self.where = None
        self.placed = 0
        self.stop_after = stop_after_cells

    def place(self, angle, dist):
        if self.stop_after is not None and self.placed == self.stop_after:
            raise KeyboardInterrupt
        self.placed += 1
        self.where = (angle, dist)

    def measure(self):
        return self.robot.read_raw_batch([self.where[0]], [self.where[1]], samples=2)[0]


def test_collect_resumes_an_interrupted_file(tmp_path):
    plan = plans.get_plan("paper")
    whole, part = tmp_path / "whole.csv", tmp_path / "part.csv"
    bench = _Bench()
    dataset.collect(plan, whole, bench.place, bench.measure)
    assert bench.placed == 80  # one placement per (angle, distance) cell
    with pytest.raises(KeyboardInterrupt):
        first = _Bench(stop_after_cells=7)
        dataset.collect(plan, part, first.place, first.measure)
    assert dataset.read_csv(part).size == 7 * 5  # every finished cell is on disk
    second = _Bench()
    progress = []
    dataset.collect(plan, part, second.place, second.measure, lambda d, t: progress.append(d))
    assert second.placed == 80 - 7  # nothing measured twice
    assert part.read_bytes() == whole.read_bytes()
    assert progress[0] == 40 and progress[-1] == 400


def test_collect_refuses_a_file_of_another_plan(tmp_path):
    path = tmp_path / "d.csv"
    dataset.write_csv(path, small(plan="dense"))
    bench = _Bench()
    with pytest.raises(DatasetError, match="does not measure"):
        dataset.collect(plans.get_plan("paper"), path, bench.place, bench.measure)
