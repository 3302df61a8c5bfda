"""The paper protocol at full size (slow: `theodolite bench calibration` times it)."""

from __future__ import annotations

import numpy as np
import pytest

from theodolite.bearing import dataset, ga, model, optimize, plans
from theodolite.bearing.scene import Robot


@pytest.mark.slow
@pytest.mark.host
def test_paper_ga_and_lsq_reach_the_same_optimum_on_m_400():
    robot = Robot.from_seed(1)
    data = dataset.simulate(robot, plans.get_plan("paper"), 8, rng=np.random.default_rng(1))
    assert data.size == 400
    for mode in ("eta", "eta-lambda"):
        objective = model.Objective(data.angle_deg, data.intensities, mode)
        best = ga.run(objective, model.MODES[mode], ga.GAConfig(), seed=0)
        lsq = optimize.fit_lsq(data.angle_deg, data.intensities, mode)
        j0 = float(model.fitness_j(data.angle_deg, data.intensities))
        assert best.best_j < 0.5 * j0
        # lsq is the better optimiser: never more than a hair above the GA's best of 100.
        assert np.sqrt(lsq.j) <= np.sqrt(best.best_j) + 0.05
