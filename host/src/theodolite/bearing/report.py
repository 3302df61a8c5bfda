"""Text tables for calibration and evaluation reports."""

from __future__ import annotations

from theodolite.bearing.evaluate import PAPER_ANGLE_ORDER, Evaluation


def _angle_columns(evaluations: list[Evaluation]) -> list[float]:
    present = set().union(*(e.mean_error_by_angle() for e in evaluations))
    paper = [a for a in PAPER_ANGLE_ORDER if a in present]
    return paper + sorted(present - set(paper))


def _grid(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    line = "  ".join(
        h.rjust(w) if i else h.ljust(w) for i, (h, w) in enumerate(zip(header, widths, strict=True))
    )
    out = [line, "-" * len(line)]
    for r in rows:
        out.append(
            "  ".join(
                c.rjust(w) if i else c.ljust(w)
                for i, (c, w) in enumerate(zip(r, widths, strict=True))
            )
        )
    return "\n".join(out)


def mean_error_table(labelled: list[tuple[str, Evaluation]]) -> str:
    """Average error per angle, the form of Tables 4, 6 and 10 (plus RMS and M)."""
    angles = _angle_columns([e for _, e in labelled])
    header = ["average error (deg)", *[f"{a:g}" for a in angles], "RMS", "M"]
    rows = []
    for label, ev in labelled:
        by = ev.mean_error_by_angle()
        cells = [f"{by[a]:+.4f}" if a in by else "" for a in angles]
        rows.append([label, *cells, f"{ev.rms:.4f}", str(ev.m)])
    return _grid(header, rows)


def rms_cell_table(labelled: list[tuple[str, Evaluation]], key: str) -> str:
    """RMS error (deg) per angle or per distance for each labelled evaluation."""
    keys = sorted(set().union(*(ev.rms_by(key) for _, ev in labelled)))
    unit = "deg" if key == "angle" else "cm"
    header = [f"RMS (deg) by {key} ({unit})", *[f"{k:g}" for k in keys]]
    rows = []
    for label, ev in labelled:
        by = ev.rms_by(key)
        rows.append([label, *[f"{by[k]:.2f}" if k in by else "" for k in keys]])
    return _grid(header, rows)


def _fmt_opt(v, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def range_table(ev: Evaluation) -> str:
    """Range error per distance: relative RMS and RMS (cm) over the unflagged readings, the
    share of readings flagged (nearer/farther than: saturated or beyond the table; or no
    range: an unresolved sector), and of the unsaturated ones the share refused."""
    header = ["distance (cm)", "rel RMS", "RMS (cm)", "max rel", "flagged", "refused"]
    rows = []
    for d, st in [*ev.range_by_distance().items(), ("all", ev.range_stats())]:
        rows.append(
            [
                d if isinstance(d, str) else f"{d:g}",
                _fmt_opt(st["range_rel_rms"], ".1%"),
                _fmt_opt(st["range_rms_cm"], ".3f"),
                _fmt_opt(st["range_max_rel_error"], ".1%"),
                f"{st['range_flagged_share']:.0%}",
                f"{st['range_refused_share']:.0%}",
            ]
        )
    return _grid(header, rows)
