"""The paper's figures as PNG (matplotlib, Agg backend).

error_vs_distance: Figs. 7, 12, 17; error_spread: Figs. 8, 13, 18; fitness_history:
Figs. 10, 15; weight_distributions: Figs. 9, 14; calibration_figures: the set for one fit.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from theodolite.bearing.evaluate import Evaluation  # noqa: E402
from theodolite.fileio import atomic_write_bytes  # noqa: E402

if TYPE_CHECKING:
    from theodolite.bearing.calibration import Calibration

DPI = 110


def _save(fig, path: Path) -> Path:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return path


def error_vs_distance(ev: Evaluation, title: str, path: Path) -> Path:
    """Bearing error e against distance, one line per true angle (mean over repeats)."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for angle in np.unique(ev.angle_deg):
        at = ev.angle_deg == angle
        dists = np.unique(ev.distance_cm[at])
        means = [ev.errors[at & (ev.distance_cm == d)].mean() for d in dists]
        ax.scatter(ev.distance_cm[at], ev.errors[at], s=6, alpha=0.35)
        ax.plot(dists, means, marker="o", ms=3, label=f"{angle:g} deg")
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlabel("distance l (cm)")
    ax.set_ylabel("bearing error e (deg)")
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def error_spread(ev: Evaluation, title: str, path: Path) -> Path:
    """Spread of the error at each true angle over all distances and repeats."""
    angles = np.unique(ev.angle_deg)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    ax.boxplot(
        [ev.errors[ev.angle_deg == a] for a in angles], tick_labels=[f"{a:g}" for a in angles]
    )
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlabel("true bearing (deg)")
    ax.set_ylabel("bearing error e (deg)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def fitness_history(history: np.ndarray, title: str, path: Path) -> Path:
    """Best sqrt(J) of each generation: every repetition faintly, the median and the best."""
    rms = np.sqrt(history)
    gens = np.arange(rms.shape[1])
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for row in rms[:: max(1, len(rms) // 50)]:
        ax.plot(gens, row, color="0.75", lw=0.6)
    ax.plot(gens, np.median(rms, axis=0), label="median over repetitions", lw=1.5)
    ax.plot(gens, rms[np.argmin(rms[:, -1])], label="best repetition", lw=1.5)
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness sqrt(J) (deg)")
    ax.set_title(title)
    ax.legend()
    ax.grid(alpha=0.3)
    return _save(fig, path)


def weight_distributions(rep_params: np.ndarray, names: list[str], title: str, path: Path) -> Path:
    """Distribution over the repetitions of each weight found (one box per weight)."""
    fig, ax = plt.subplots(figsize=(max(6, 0.7 * len(names) + 2), 4.2))
    ax.boxplot([rep_params[:, k] for k in range(len(names))], tick_labels=names)
    for k in range(len(names)):
        jitter = np.random.default_rng(k).uniform(-0.15, 0.15, len(rep_params))
        ax.scatter(k + 1 + jitter, rep_params[:, k], s=5, alpha=0.4)
    ax.set_ylim(-0.05, 2.05)
    ax.set_ylabel("weight value")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def sensor_layout(moves, title: str, path: Path) -> Path:
    """The board seen from above with each sensor's nominal and re-laid position (Fig. 16).

    moves: layout.SensorMove list; angles clockwise from IR1 at the top (GUIDE convention).
    """
    fig, ax = plt.subplots(figsize=(5, 5))
    ring = np.linspace(0, 2 * np.pi, 200)
    ax.plot(np.sin(ring), np.cos(ring), color="0.6")
    for m in moves:
        old, new = np.radians(m.psi_deg), np.radians(m.psi_new_deg)
        ax.plot(np.sin(old), np.cos(old), "o", color="0.5", ms=9)
        ax.plot(np.sin(new), np.cos(new), "o", color="tab:red", ms=9)
        ax.annotate(
            "",
            (np.sin(new), np.cos(new)),
            (np.sin(old), np.cos(old)),
            arrowprops={"arrowstyle": "->", "color": "tab:red"},
        )
        ax.text(
            1.18 * np.sin(old), 1.18 * np.cos(old), f"IR{m.sensor + 1}", ha="center", va="center"
        )
        ax.text(
            0.72 * np.sin(new),
            0.72 * np.cos(new),
            f"{m.psi_new_deg:.1f}",
            ha="center",
            va="center",
            fontsize=7,
            color="tab:red",
        )
    ax.plot([], [], "o", color="0.5", label="nominal psi")
    ax.plot([], [], "o", color="tab:red", label="psi_new = lambda psi (Eq. 6)")
    ax.legend(loc="lower center", fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlim(-1.4, 1.4)
    ax.set_ylim(-1.4, 1.4)
    ax.axis("off")
    ax.set_title(title)
    return _save(fig, path)


def calibration_figures(cal: Calibration, out: Path) -> list[Path]:
    """Eq. 1 against the fit on the whole dataset (Figs. 7, 8, 12, 13, 17, 18), and with the
    GA its fitness history and weight spread (Figs. 9, 10, 14, 15); returns the files."""
    from theodolite.bearing import evaluate as ev_mod
    from theodolite.bearing.weights import FRONT_SENSORS

    mode, optimizer = cal.settings.mode, cal.settings.optimizer
    weights = cal.result.weights
    out.mkdir(parents=True, exist_ok=True)
    tag = mode.replace("-", "_")
    before = ev_mod.evaluate(cal.data, None, cal.engine)
    after = ev_mod.evaluate(cal.data, weights, cal.engine)
    label = "eta" if mode == "eta" else "eta and lambda"
    paths = [
        error_vs_distance(
            before, "Eq. 1, uncalibrated (Fig. 7)", out / "error_vs_distance_uncalibrated.png"
        ),
        error_spread(before, "Eq. 1, uncalibrated (Fig. 8)", out / "error_spread_uncalibrated.png"),
        error_vs_distance(
            after,
            f"after optimising {label} with {optimizer} (Figs. 12, 17)",
            out / f"error_vs_distance_{tag}.png",
        ),
        error_spread(
            after, f"after optimising {label} (Figs. 13, 18)", out / f"error_spread_{tag}.png"
        ),
    ]
    run = cal.result.ga
    if run is not None:
        sensors = [f"IR{i + 1}" for i in FRONT_SENSORS]
        names = [f"eta{k + 1}\n{ir}" for k, ir in enumerate(sensors)]
        if mode != "eta":
            names += [f"lambda{k + 1}\n{ir}" for k, ir in enumerate(sensors)]
        paths.append(
            fitness_history(
                run.history, f"GA fitness, {label} (Figs. 10, 15)", out / f"fitness_{tag}.png"
            )
        )
        paths.append(
            weight_distributions(
                run.rep_params,
                names,
                f"weights over {len(run.rep_params)} repetitions (Figs. 9, 14)",
                out / f"weights_{tag}.png",
            )
        )
    return paths


def range_error_vs_distance(ev: Evaluation, title: str, path: Path) -> Path:
    """Relative range error against distance, one line per true angle (unflagged readings),
    and the flagged share per distance."""
    from theodolite.bearing.correction import RANGE_STATUS

    ok = ev.extra["range_status"] == RANGE_STATUS["OK"]
    rel = (ev.extra["range_cm"] - ev.distance_cm) / ev.distance_cm * 100.0
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(7, 5.6), sharex=True, height_ratios=(3, 1))
    for angle in np.unique(ev.angle_deg):
        at = (ev.angle_deg == angle) & ok
        dists = np.unique(ev.distance_cm[at])
        means = [rel[at & (ev.distance_cm == d)].mean() for d in dists]
        ax.scatter(ev.distance_cm[at], rel[at], s=6, alpha=0.35)
        ax.plot(dists, means, marker="o", ms=3, label=f"{angle:g} deg")
    ax.axhline(0, color="k", lw=0.6)
    ax.set_ylabel("range error (% of distance)")
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    dists = np.unique(ev.distance_cm)
    bx.bar(dists, [100.0 * (~ok[ev.distance_cm == d]).mean() for d in dists], width=0.6)
    bx.set_xlabel("distance l (cm)")
    bx.set_ylabel("flagged (%)")
    bx.grid(alpha=0.3)
    return _save(fig, path)
