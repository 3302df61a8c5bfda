"""The runner's output: one table per campaign and the machine-readable last line."""

from __future__ import annotations

from theodolite.dev.reliability.registry import (
    FIGURES,
    PAIR_FIGURES,
    Campaign,
    CampaignResult,
    add_figure,
)

INPUT_SHOWN = 160  # characters of a case's input in the table


def _figure_text(value: int | tuple[int, int]) -> str:
    return f"{value[0]}/{value[1]}" if isinstance(value, tuple) else f"{value:,}"


def table(c: Campaign, result: CampaignResult, seconds: float) -> str:
    lines = [f"campaign {c.number} {c.name}: {c.title}"]
    rows: list[tuple[str, str]] = [
        ("cases run", f"{result.cases:,}"),
        ("failures", f"{result.failures:,}"),
    ]
    rows += [(name, _figure_text(v)) for name, v in result.figures.items()]
    rows += result.rows
    rows += [(f"distinct {name}", f"{len(values):,}") for name, values in result.distinct.items()]
    if result.worst is not None:
        kind = "worst failure" if result.failures else "worst case (closest call)"
        w = result.worst
        shown = w.input if len(w.input) <= INPUT_SHOWN else w.input[:INPUT_SHOWN] + "..."
        rows += [
            (kind, f"seed {w.seed}: {w.detail}" if w.detail else f"seed {w.seed}"),
            ("  input", shown),
            ("  replay", f"make reliability CAMPAIGN={c.name} SEED={w.seed} SCALE=one"),
        ]
    for case in result.failed:
        if case is not result.worst:
            rows.append(("  also failed", f"seed {case.seed}: {case.detail}"))
    rows.append(("time", f"{seconds:.1f} s"))
    width = max(len(k) for k, _ in rows)
    lines += [f"  {k:<{width}}  {v}" for k, v in rows]
    return "\n".join(lines)


def last_line(results: list[CampaignResult]) -> str:
    """`reliability: cases=N failures=N fuzz_frames=N ...`; fields no campaign filled are 0."""
    totals: dict[str, int | tuple[int, int]] = {
        name: (0, 0) if name in PAIR_FIGURES else 0 for name in FIGURES
    }
    for r in results:
        for name, value in r.figures.items():
            if name in totals:
                totals[name] = add_figure(totals[name], value)
    cases = sum(r.cases for r in results)
    failures = sum(r.failures for r in results)
    fields = " ".join(
        f"{name}={v[0]}/{v[1]}" if isinstance(v, tuple) else f"{name}={v}"
        for name, v in totals.items()
    )
    return f"reliability: cases={cases} failures={failures} {fields}"
