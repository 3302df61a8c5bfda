"""The range model and range-aware bearing correction on heterogeneous robots: the part of
`theodolite bench calibration` that measures them (docs/bearing-calibration.md).

Every robot is calibrated on plan `range` (9 angles x 16 distances) and judged on plan
`range-between` (the 8 angles and 15 distances half way between, fresh noise): eta-lambda
(lsq) against the same weights plus the correction, both scored with the firmware kernel.
The range figures are those of the readings the board reports (status OK), beside the
shares it flags nearer or refuses as unresolved, and the relative RMS over all unsaturated
readings of the same fit with no sector refused (the target as first set), and beside it
on those same readings a richer model than the board's, in float on the host
(range_candidate.py), and the bound: the estimate that knows the robot's own scene model
(range_bound.py), which no calibration can beat on average.
Then the neighbour's emitter is made 20% weaker and stronger than in calibration, read
without and with its gain (measured in the rig against the reference emitter).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from theodolite import progress
from theodolite.bearing import correction as corr_mod
from theodolite.bearing import dataset as ds_mod
from theodolite.bearing import evaluate as ev_mod
from theodolite.bearing import plans
from theodolite.bearing.calibration import FitSettings, fit, fit_correction
from theodolite.bearing.scene import Robot
from theodolite.dev.bench import range_bound, range_candidate

HETEROGENEITY = 1.0
FIRST_ROBOT = 1
READ_RAW_SETS = 8
HELD_NOISE = 0x48454C44  # "HELD": the held-out plan's own noise stream
NEIGHBOUR_GAINS = (0.8, 1.2)
RATIO_MEDIAN_TARGET, RATIO_WORST_TARGET, RANGE_TARGET = 0.6, 0.9, 0.10
CANDIDATE_DEGREES = (2, 3)


@dataclass(frozen=True)
class RobotResult:
    seed: int
    plain: ev_mod.Evaluation  # eta-lambda on the held-out plan
    corrected: ev_mod.Evaluation  # the same weights + correction
    unrefused: ev_mod.Evaluation  # the same, fitted with no sector refused (range everywhere)
    candidates: dict  # degree -> rel RMS of range_candidate's polynomial on those readings
    bound: float  # rel RMS of the scene-model estimate on unrefused's reported readings
    neighbours: dict  # gain -> (uncompensated, compensated) Evaluation
    measured_gain: dict  # gain -> the gain measured in the rig

    @property
    def ratio(self) -> float:
        return self.corrected.rms / self.plain.rms


def robot_data(seed: int, plan: str, gain: float = 1.0, heterogeneity: float = HETEROGENEITY):
    """`plan` on robot `seed` with the neighbour's emitter `gain` times the calibration one."""
    base = Robot.from_seed(seed, heterogeneity)
    robot = replace(
        base, params=replace(base.params, intensity_mv_cm2=base.params.intensity_mv_cm2 * gain)
    )
    stream = 0 if plan == "range" else HELD_NOISE
    rng = np.random.default_rng([ds_mod.NOISE_STREAM, seed, stream, int(round(gain * 100))])
    return ds_mod.simulate(robot, plans.get_plan(plan), READ_RAW_SETS, rng=rng)


def rig_gain(gain: float) -> float:
    """A neighbour's emitter gain as the rig measures it: the ideal reference receiver sees
    the neighbour's emitter and the reference emitter over the paper plan."""
    ref = robot_data(0, "paper", 1.0, heterogeneity=0.0)
    other = robot_data(0, "paper", gain, heterogeneity=0.0)
    return corr_mod.estimate_emitter_gain(ref.intensities, other.intensities)


def _rel_rms(estimate_cm, true_cm) -> float:
    return float(np.sqrt(np.mean((np.asarray(estimate_cm) / np.asarray(true_cm) - 1.0) ** 2)))


def run_robot(seed: int, gains: dict, fit_seed: int = 0) -> RobotResult:
    train = robot_data(seed, "range")
    held = robot_data(seed, "range-between")
    weights = fit(train, FitSettings(mode="eta-lambda", optimizer="lsq", seed=fit_seed)).weights
    corr = fit_correction(train, weights)
    everywhere = fit_correction(train, weights, unresolved_rel_rms=None)
    unrefused = ev_mod.evaluate(held, weights, "kernel", everywhere)
    ok = corr_mod.RANGE_STATUS["OK"]
    reported = unrefused.extra["range_status"] == ok
    trained = ev_mod.evaluate(train, weights, "kernel", everywhere).extra["range_status"] == ok
    truth = held.distance_cm[reported]
    candidates = {
        d: _rel_rms(
            range_candidate.PolynomialRange(
                d, train.intensities[trained], train.distance_cm[trained]
            ).range_cm(held.intensities[reported]),
            truth,
        )
        for d in CANDIDATE_DEGREES
    }
    region = range_bound.region_of(held.angle_deg, held.distance_cm)
    robot = Robot.from_seed(seed, HETEROGENEITY)
    bound = _rel_rms(
        range_bound.estimate_range(robot, held.intensities[reported], region, READ_RAW_SETS),
        truth,
    )
    neighbours = {}
    for g, measured in gains.items():
        data = robot_data(seed, "range-between", g)
        neighbours[g] = (
            ev_mod.evaluate(data, weights, "kernel", corr),
            ev_mod.evaluate(data, weights, "kernel", corr, neighbour_gain=measured),
        )
    return RobotResult(
        seed,
        ev_mod.evaluate(held, weights, "kernel"),
        ev_mod.evaluate(held, weights, "kernel", corr),
        unrefused,
        candidates,
        bound,
        neighbours,
        gains,
    )


def run_all(robots: int, fit_seed: int = 0) -> list[RobotResult]:
    gains = {g: rig_gain(g) for g in NEIGHBOUR_GAINS}
    bar = progress.bar("range correction")
    out = []
    for k in range(robots):
        out.append(run_robot(FIRST_ROBOT + k, gains, fit_seed))
        if bar:
            bar(k + 1, robots)
    return out


def _pooled(evs: list[ev_mod.Evaluation]) -> ev_mod.Evaluation:
    """One evaluation of all the robots' readings together."""
    cat = np.concatenate
    return ev_mod.Evaluation(
        evs[0].engine,
        cat([ev.angle_deg for ev in evs]),
        cat([ev.distance_cm for ev in evs]),
        cat([ev.errors for ev in evs]),
        cat([ev.valid for ev in evs]),
        {k: cat([ev.extra[k] for ev in evs]) for k in evs[0].extra},
    )


def _pct(v) -> str:
    return "   -" if v is None else f"{v:6.1%}"


def report(results: list[RobotResult]) -> tuple[str, dict]:
    """The printed tables and the key=value fields for the bench's last line."""
    lines = [
        f"range model + range-aware bearing correction: robots {FIRST_ROBOT}.."
        f"{FIRST_ROBOT + len(results) - 1} at heterogeneity {HETEROGENEITY:g}, trained on plan "
        "range, judged on plan range-between (angles and distances between the trained ones), "
        "firmware kernel",
        f"{'robot':>5} {'eta-lambda':>11} {'corrected':>10} {'ratio':>7} {'range rel':>10}"
        f" {'RMS cm':>7} {'max rel':>8} {'nearer':>7} {'refused':>8} {'unrefused':>10}"
        f" {'quad':>6} {'cubic':>6} {'bound':>7}",
    ]
    for r in results:
        st = r.corrected.range_stats()
        lines.append(
            f"{r.seed:5d} {r.plain.rms:10.3f}d {r.corrected.rms:9.3f}d {r.ratio:7.3f}"
            f" {_pct(st['range_rel_rms']):>10} {st['range_rms_cm'] or 0:7.3f}"
            f" {_pct(st['range_max_rel_error']):>8} {st['range_nearer_share']:7.1%}"
            f" {st['range_refused_share']:8.1%}"
            f" {_pct(r.unrefused.range_stats()['range_rel_rms']):>10}"
            f" {_pct(r.candidates[2]):>6} {_pct(r.candidates[3]):>6} {_pct(r.bound):>7}"
        )
    lines.append(
        "(range rel, RMS cm, max rel: the readings the board reports (status OK); nearer: "
        "saturated or above the table; refused: of the other readings, the share in a sector "
        "calibration marked unresolved (range NONE); unrefused: rel RMS over all those other "
        "readings with the fit that refuses no sector; quad, cubic: on the same readings, a "
        "polynomial in log IR1, IR2, IR8 fitted on the same calibration, in float, not on the "
        "board; bound: the estimate that knows the robot's own scene model, which no "
        "calibration beats on average)"
    )
    ratios = [r.ratio for r in results]
    stats = [r.corrected.range_stats() for r in results]
    rel = [st["range_rel_rms"] or 0.0 for st in stats]
    unrefused = [r.unrefused.range_stats()["range_rel_rms"] or 0.0 for r in results]
    refused = [st["range_refused_share"] for st in stats]
    worst = results[int(np.argmax(ratios))].seed
    lines.append(
        f"bearing ratio corrected / eta-lambda: median {np.median(ratios):.3f} (target <= "
        f"{RATIO_MEDIAN_TARGET}), worst {max(ratios):.3f} on robot {worst} (target <= "
        f"{RATIO_WORST_TARGET})"
    )
    lines.append(
        f"range relative RMS (reported readings): median {np.median(rel):.1%}, worst "
        f"{max(rel):.1%} (target <= {RANGE_TARGET:.0%}); robots within: "
        f"{sum(v <= RANGE_TARGET for v in rel)} of {len(rel)}; refused as unresolved: median "
        f"{np.median(refused):.1%}, worst {max(refused):.1%}"
    )
    lines.append(
        f"range relative RMS (all unsaturated readings, no sector refused: the target as the "
        f"issue writes it): median {np.median(unrefused):.1%}, worst {max(unrefused):.1%}; "
        f"robots within: {sum(v <= RANGE_TARGET for v in unrefused)} of {len(unrefused)}"
    )
    bounds = [r.bound for r in results]
    candidate_fields = {}
    for d, name in zip(CANDIDATE_DEGREES, ("quadratic", "cubic"), strict=True):
        v = [r.candidates[d] for r in results]
        lines.append(
            f"range relative RMS of the {name} candidate (host float, same readings): median "
            f"{np.median(v):.1%}, worst {max(v):.1%}; robots within: "
            f"{sum(x <= RANGE_TARGET for x in v)} of {len(v)}"
        )
        candidate_fields[f"range_candidate{d}_median"] = f"{np.median(v):.4f}"
        candidate_fields[f"range_candidate{d}_within"] = f"{sum(x <= RANGE_TARGET for x in v)}"
    lines.append(
        f"range bound on those readings (the robot's own scene model): median "
        f"{np.median(bounds):.1%}, worst {max(bounds):.1%}; robots whose intensities allow "
        f"{RANGE_TARGET:.0%}: {sum(v <= RANGE_TARGET for v in bounds)} of {len(bounds)}"
    )
    lines += ["", "range by distance, all robots pooled (rel RMS of the reported readings):"]
    lines.append(f"{'cm':>5} {'rel RMS':>8} {'flagged':>8} {'nearer':>7} {'refused':>8}")
    for d, st in _pooled([r.corrected for r in results]).range_by_distance().items():
        lines.append(
            f"{d:5g} {_pct(st['range_rel_rms']):>8} {st['range_flagged_share']:8.1%}"
            f" {st['range_nearer_share']:7.1%} {st['range_refused_share']:8.1%}"
        )
    lines += ["", "neighbour emitter unlike the calibration one (medians over robots):"]
    lines.append(f"{'gain':>5} {'rig':>6} {'bearing':>8} {'range rel':>10} {'with gain':>10}")
    base_b = np.median([r.corrected.rms for r in results])
    lines.append(f"{1.0:5.2f} {1.0:6.3f} {base_b:7.3f}d {np.median(rel):10.1%} {'':>10}")
    fields = {
        "corrected_ratio_median": f"{np.median(ratios):.3f}",
        "corrected_ratio_worst": f"{max(ratios):.3f}",
        "range_rel_rms_median": f"{np.median(rel):.4f}",
        "range_rel_rms_worst": f"{max(rel):.4f}",
        "range_refused_median": f"{np.median(refused):.4f}",
        "range_refused_worst": f"{max(refused):.4f}",
        "range_rel_rms_unrefused_median": f"{np.median(unrefused):.4f}",
        "range_rel_rms_unrefused_worst": f"{max(unrefused):.4f}",
        "range_bound_median": f"{np.median(bounds):.4f}",
        "range_bound_worst": f"{max(bounds):.4f}",
        "range_bound_within": f"{sum(v <= RANGE_TARGET for v in bounds)}",
        **candidate_fields,
    }
    for g in NEIGHBOUR_GAINS:
        raw = [r.neighbours[g][0] for r in results]
        comp = [r.neighbours[g][1] for r in results]
        b = np.median([ev.rms for ev in raw])
        rr = np.median([ev.range_stats()["range_rel_rms"] or 0.0 for ev in raw])
        rc = np.median([ev.range_stats()["range_rel_rms"] or 0.0 for ev in comp])
        lines.append(f"{g:5.2f} {results[0].measured_gain[g]:6.3f} {b:7.3f}d {rr:10.1%} {rc:10.1%}")
        tag = f"{int(round(g * 100))}"
        fields[f"gain{tag}_bearing_rms"] = f"{b:.3f}"
        fields[f"gain{tag}_range_rel_rms"] = f"{rr:.4f}"
        fields[f"gain{tag}_range_rel_rms_with_gain"] = f"{rc:.4f}"
    lines.append(
        "(rig: the gain measured against the reference emitter; with gain: the receiver "
        "knows its neighbour's gain, from the neighbour's weights file)"
    )
    return "\n".join(lines), fields
