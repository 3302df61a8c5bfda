"""Weight calibration as typed functions: fit eta (Eq. 2) or eta and lambda (Eq. 3) to a dataset
with the paper's GA, least squares or differential evolution, and score the result.

    result = fit(train, FitSettings(mode="eta-lambda", optimizer="lsq"))
    report = calibrate(data, FitSettings(optimizer="ga"), holdout=0.25)

Design: docs/bearing-calibration.md.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from theodolite.bearing import correction as corr_mod
from theodolite.bearing import dataset as ds_mod
from theodolite.bearing import evaluate as ev_mod
from theodolite.bearing import ga, model, optimize
from theodolite.bearing.search_objective import SearchObjective
from theodolite.bearing.weights import Weights
from theodolite.errors import TheodoliteError

OPTIMIZERS = ("ga", "lsq", "de")
CORRECTIONS = ("none", "range")  # range: range model + range-aware bearing correction
AGREEMENT_LIMIT_DEG = 0.02  # float model vs firmware kernel, on the dataset


class CalibrationError(TheodoliteError):
    """Settings or data that a fit cannot use."""


@dataclass(frozen=True)
class FitSettings:
    """Which weights, which optimiser, and its knobs; the defaults are the paper's (Table 2)."""

    mode: str = "eta"  # a key of model.MODES
    optimizer: str = "lsq"  # one of OPTIMIZERS
    seed: int = 0  # all randomness: GA, DE, lsq starts
    repeats: int = 100  # GA: independent repetitions
    generations: int = 50  # GA
    population: int = 100  # GA, even
    starts: int = optimize.LSQ_STARTS  # lsq eta-lambda: random starts

    def __post_init__(self) -> None:
        if self.mode not in model.MODES:
            raise CalibrationError(
                f"mode must be one of {', '.join(model.MODES)}, not {self.mode!r}"
            )
        if self.optimizer not in OPTIMIZERS:
            raise CalibrationError(
                f"optimizer must be one of {', '.join(OPTIMIZERS)}, not {self.optimizer!r}"
            )
        if self.starts < 0:
            raise CalibrationError("lsq starts must be >= 0")

    def ga_config(self) -> ga.GAConfig:
        try:
            return ga.GAConfig(
                population=self.population,
                generations=self.generations,
                repetitions=self.repeats,
            )
        except ValueError as exc:
            raise CalibrationError(f"GA settings: {exc}") from None

    def describe(self) -> str:
        if self.optimizer == "ga":
            return (
                f"{self.repeats} repetitions x {self.generations} generations"
                f" x population {self.population}"
            )
        return "defaults"


@dataclass(frozen=True)
class FitResult:
    params: np.ndarray  # (5,) or (10,): eta1..5 [, lambda1..5] of the front window
    weights: Weights
    seconds: float
    ga: ga.GAResult | None  # the GA's repetitions and history (Figs. 9, 10, 14, 15)


def weights_from_params(params, mode: str, robot_id: int = 0) -> Weights:
    eta, lam = model.split_params(params, mode)
    return Weights(model.full_weights(eta), model.full_weights(lam), "front", robot_id)


def fit(
    train: ds_mod.Dataset,
    settings: FitSettings,
    progress: Callable[[int, int], None] | None = None,
    robot_id: int = 0,
) -> FitResult:
    """Run one optimiser on the training data. progress(done, total): GA generations or DE
    iterations (lsq is too quick to report)."""
    start = time.perf_counter()
    ga_result = None
    if settings.optimizer == "ga":
        objective = SearchObjective(train.angle_deg, train.intensities, settings.mode)
        k = model.MODES[settings.mode]
        ga_result = ga.run(objective, k, settings.ga_config(), settings.seed, progress)
        params = ga_result.best_params
    elif settings.optimizer == "lsq":
        params = optimize.fit_lsq(
            train.angle_deg, train.intensities, settings.mode, settings.seed, settings.starts
        ).params
    else:
        params = optimize.fit_de(
            train.angle_deg, train.intensities, settings.mode, settings.seed, progress
        ).params
    weights = weights_from_params(params, settings.mode, robot_id)
    return FitResult(params, weights, time.perf_counter() - start, ga_result)


@dataclass(frozen=True)
class Calibration:
    """A fit with its scores before (Eq. 1) and after, on training and held-out cells."""

    settings: FitSettings
    data: ds_mod.Dataset
    train: ds_mod.Dataset
    held: ds_mod.Dataset
    result: FitResult
    engine: str  # what scored it: "kernel" (the firmware's bits) or "float"
    agreement_deg: float | None  # float model vs kernel on the whole dataset (kernel only)
    train_before: ev_mod.Evaluation
    train_after: ev_mod.Evaluation
    held_before: ev_mod.Evaluation | None
    held_after: ev_mod.Evaluation | None
    correction: corr_mod.Correction | None = None  # with --correction range
    train_corrected: ev_mod.Evaluation | None = None
    held_corrected: ev_mod.Evaluation | None = None

    @property
    def agreement_ok(self) -> bool:
        return self.agreement_deg is not None and self.agreement_deg <= AGREEMENT_LIMIT_DEG

    def fitness(self) -> dict:
        """What the weights file keeps about the fit."""
        out = {
            "J_deg2": self.train_after.j,
            "rms_deg": self.train_after.rms,
            "holdout_rms_deg": self.held_after.rms if self.held_after else None,
        }
        if self.train_corrected is not None:
            out["corrected_rms_deg"] = self.train_corrected.rms
            out["corrected_holdout_rms_deg"] = (
                self.held_corrected.rms if self.held_corrected else None
            )
            out.update({f"train_{k}": v for k, v in self.train_corrected.range_stats().items()})
            if self.held_corrected is not None:
                out.update(
                    {f"holdout_{k}": v for k, v in self.held_corrected.range_stats().items()}
                )
        return out


def fit_correction(
    train: ds_mod.Dataset,
    weights: Weights,
    emitter_gain: float = 1.0,
    unresolved_rel_rms: float | None = corr_mod.UNRESOLVED_REL_RMS,
) -> corr_mod.Correction:
    """The range model and bearing correction on top of fitted weights (front window);
    unresolved_rel_rms: see correction.fit (None: no sector refused)."""
    from theodolite.bearing import kernel

    if weights.window != "front":
        raise CalibrationError("the range model and correction serve the front window only")
    angle, status, _ = kernel.bearing_batch_raw(train.intensities, weights)
    return corr_mod.fit(
        train.angle_deg,
        train.distance_cm,
        angle,
        status == kernel.STATUS_OK,
        train.intensities,
        corr_mod.saturation_mask(train.intensities),
        emitter_gain,
        unresolved_rel_rms,
    )


def calibrate(
    data: ds_mod.Dataset,
    settings: FitSettings,
    holdout: float | None = None,
    engine: str = "auto",
    progress: Callable[[int, int], None] | None = None,
    robot_id: int = 0,
    correction: str = "none",
    emitter_gain: float = 1.0,
) -> Calibration:
    """Hold out whole (angle, distance) cells (a share `holdout`, drawn from the settings'
    seed), fit on the rest, and score Eq. 1 and the fit with `engine`; correction "range"
    also fits the range model and bearing correction and scores them (kernel only)."""
    if correction not in CORRECTIONS:
        raise CalibrationError(f"correction must be one of {', '.join(CORRECTIONS)}")
    engine = ev_mod.resolve_engine(engine)
    if correction == "range" and engine != "kernel":
        raise CalibrationError("--correction range is scored with the kernel: drop --engine float")
    mask = (
        ds_mod.holdout_mask(data, holdout, settings.seed)
        if holdout is not None
        else np.zeros(data.size, dtype=bool)
    )
    train, held = data.subset(~mask), data.subset(mask)
    result = fit(train, settings, progress, robot_id)
    agreement = ev_mod.agreement_deg(data, result.weights) if engine == "kernel" else None
    scored = held.size > 0
    corr = fit_correction(train, result.weights, emitter_gain) if correction == "range" else None
    return Calibration(
        settings=settings,
        data=data,
        train=train,
        held=held,
        result=result,
        engine=engine,
        agreement_deg=agreement,
        train_before=ev_mod.evaluate(train, None, engine),
        train_after=ev_mod.evaluate(train, result.weights, engine),
        held_before=ev_mod.evaluate(held, None, engine) if scored else None,
        held_after=ev_mod.evaluate(held, result.weights, engine) if scored else None,
        correction=corr,
        train_corrected=ev_mod.evaluate(train, result.weights, engine, corr) if corr else None,
        held_corrected=(
            ev_mod.evaluate(held, result.weights, engine, corr) if corr and scored else None
        ),
    )
