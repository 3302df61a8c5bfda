"""The campaign registry and what a campaign returns (the package docstring shows the API)."""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Literal

Scale = Literal["full", "small", "one"]
# full: the campaign's target size (make reliability); small: a few seconds, for make test;
# one: exactly one case, the one whose seed is given (replays a reported case).
SCALES: tuple[Scale, ...] = ("full", "small", "one")

# The last line's fields after cases= and failures=, in order. A campaign fills its own;
# hdl_faults is a pair (faults that behaved as documented, faults tried).
FIGURES = (
    "fuzz_frames",
    "power_cuts",
    "torn",
    "link_bad_fixes",
    "hdl_faults",
    "host_cases",
    "tracebacks",
)
PAIR_FIGURES = ("hdl_faults",)
KEPT_FAILURES = 20  # failing cases listed per campaign; the count covers them all


@dataclass(frozen=True)
class Case:
    """One case: its seed replays it alone (--seed SEED --scale one)."""

    seed: int
    input: str  # what the case sent or did, short enough for one table line
    detail: str = ""  # what happened (the failure, or the figure that made it the worst)


@dataclass
class CampaignResult:
    cases: int = 0
    failures: int = 0
    worst: Case | None = None  # the worst failure; with none, the closest call
    failed: list[Case] = field(default_factory=list)  # the first KEPT_FAILURES failures
    figures: dict[str, int | tuple[int, int]] = field(default_factory=dict)
    rows: list[tuple[str, str]] = field(default_factory=list)  # extra table lines
    # Sets whose sizes the table prints as "distinct NAME" (merged by union across workers).
    distinct: dict[str, set] = field(default_factory=dict)
    _worst_key: tuple[bool, float] | None = None

    @staticmethod
    def case_seeds(seed: int, scale: Scale, *, full: int, small: int) -> range:
        """Case i has seed `seed + i`, so a reported case replays alone with scale one."""
        return range(seed, seed + {"full": full, "small": small, "one": 1}[scale])

    def record(self, case: Case, *, failed: bool, score: float = 0.0) -> None:
        """Count one case; the worst is the failure (or case) with the highest score."""
        self.cases += 1
        if failed:
            self.failures += 1
            if len(self.failed) < KEPT_FAILURES:
                self.failed.append(case)
        key = (failed, score)
        if self._worst_key is None or key > self._worst_key:
            self._worst_key, self.worst = key, case

    def merge(self, other: CampaignResult) -> None:
        """Add a worker's result to this one (cases, failures, figures, the worst)."""
        self.cases += other.cases
        self.failures += other.failures
        self.failed.extend(other.failed[: KEPT_FAILURES - len(self.failed)])
        if other._worst_key is not None and (
            self._worst_key is None or other._worst_key > self._worst_key
        ):
            self._worst_key, self.worst = other._worst_key, other.worst
        for name, value in other.figures.items():
            self.figures[name] = add_figure(self.figures.get(name), value)
        self.rows.extend(other.rows)
        for name, values in other.distinct.items():
            self.distinct.setdefault(name, set()).update(values)


def add_figure(a: int | tuple[int, int] | None, b: int | tuple[int, int]) -> int | tuple[int, int]:
    if a is None:
        return b
    if isinstance(a, tuple) and isinstance(b, tuple):
        return (a[0] + b[0], a[1] + b[1])
    if isinstance(a, int) and isinstance(b, int):
        return a + b
    raise TypeError(f"cannot add figures {a!r} and {b!r}")


Runner = Callable[[int, Scale], CampaignResult]


@dataclass(frozen=True)
class Campaign:
    name: str
    number: int  # the campaign number: the order of the tables
    title: str
    run: Runner


_REGISTRY: dict[str, Campaign] = {}


def campaign(name: str, *, number: int, title: str) -> Callable[[Runner], Runner]:
    """Register `run(seed, scale) -> CampaignResult` under `name`."""

    def register(run: Runner) -> Runner:
        if name in _REGISTRY and _REGISTRY[name].run is not run:
            raise ValueError(f"campaign {name!r} is registered twice")
        _REGISTRY[name] = Campaign(name, number, title, run)
        return run

    return register


def _import_campaign_modules() -> Iterator[str]:
    from theodolite.dev import reliability

    for info in pkgutil.iter_modules(reliability.__path__):
        if info.name.startswith("campaign_"):
            importlib.import_module(f"{reliability.__name__}.{info.name}")
            yield info.name


def campaigns() -> list[Campaign]:
    """Every campaign of the package's campaign_*.py modules, in the issue's order."""
    for _ in _import_campaign_modules():
        pass
    return sorted(_REGISTRY.values(), key=lambda c: (c.number, c.name))
