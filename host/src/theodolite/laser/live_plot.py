"""Live 3D view of the fixes: workspace box, current position, path trace (thesis Fig. 6-9).

The view never reads the port. The reader thread puts fixes on a queue; the GUI thread
(matplotlib must own the main thread) drains the queue every REDRAW_S and redraws, so a slow
redraw delays the picture, never the NDJSON feed. Non-interactive views (interactive=False,
matplotlib's Agg backend) only save PNGs.
"""

from __future__ import annotations

import io
import queue
import threading
from collections import deque
from collections.abc import Sequence
from itertools import product
from pathlib import Path
from typing import Any

import numpy as np

from theodolite.errors import TheodoliteError
from theodolite.fileio import atomic_write_bytes

REDRAW_S = 0.1
TRACE_POINTS = 2000  # path trace length kept on screen


class LiveView:
    """The workspace box from the setup, the lasers, the path trace of the last TRACE_POINTS
    fixes and the current position with its std in the title."""

    def __init__(
        self,
        workspace_min_mm: Sequence[float],
        workspace_max_mm: Sequence[float],
        baseline_mm: float,
        *,
        interactive: bool,
    ) -> None:
        import matplotlib

        if not interactive:
            matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        if interactive and matplotlib.get_backend().lower() == "agg":
            raise TheodoliteError("no display for --plot: run under a desktop, or use --png FILE")
        self._plt = plt
        self.interactive = interactive
        self.trace: deque[list[float]] = deque(maxlen=TRACE_POINTS)
        self.fig = plt.figure(figsize=(8, 6.5))
        self.ax = self.fig.add_subplot(projection="3d")
        lo, hi = np.asarray(workspace_min_mm, float), np.asarray(workspace_max_mm, float)
        self._draw_box(lo, hi)
        self._draw_lasers(baseline_mm)
        self.ax.set_xlim(min(lo[0], 0), hi[0])
        self.ax.set_ylim(lo[1], hi[1])
        self.ax.set_zlim(lo[2], hi[2])
        self.ax.set_xlabel("x (mm)")
        self.ax.set_ylabel("y (mm)")
        self.ax.set_zlabel("z (mm)")
        (self._path,) = self.ax.plot([], [], [], "-", color="tab:blue", lw=1, alpha=0.7)
        (self._now,) = self.ax.plot([], [], [], "o", color="tab:red", ms=9)
        self._title = self.ax.set_title("waiting for fixes")
        self.fixes = 0

    def _draw_box(self, lo: np.ndarray, hi: np.ndarray) -> None:
        corners = np.array(list(product(*zip(lo, hi, strict=True))))
        for i, j in product(range(8), range(8)):
            if i < j and np.count_nonzero(corners[i] != corners[j]) == 1:
                seg = corners[[i, j]]
                self.ax.plot(*seg.T, color="tab:red", lw=0.8, ls="--")

    def _draw_lasers(self, baseline_mm: float) -> None:
        half = baseline_mm / 2
        self.ax.scatter([0, 0, 0], [-half, 0, half], [0, 0, 0], marker="^", c="k", s=30)
        self.ax.text(0, 0, 0, " lasers", fontsize=8)

    def add(self, fix: dict[str, Any]) -> None:
        if fix.get("position_mm") is not None:
            self.trace.append(fix["position_mm"])
            self.fixes += 1
            x, y, z = fix["position_mm"]
            std = fix.get("std_mm") or [0, 0, 0]
            self._title.set_text(
                f"x {x:8.2f}  y {y:8.2f}  z {z:8.2f} mm   (std {max(std):.2f} mm, "
                f"fix {fix.get('seq', self.fixes)})"
            )

    def redraw(self) -> None:
        if self.trace:
            path = np.array(self.trace)
            self._path.set_data_3d(path[:, 0], path[:, 1], path[:, 2])
            self._now.set_data_3d(path[-1:, 0], path[-1:, 1], path[-1:, 2])
        self.fig.canvas.draw_idle()

    def drain(self, fixes: queue.Queue[dict[str, Any]]) -> None:
        """Take every fix waiting on the queue, then redraw."""
        while True:
            try:
                self.add(fixes.get_nowait())
            except queue.Empty:
                break
        self.redraw()

    def run(self, fixes: queue.Queue[dict[str, Any]], done: threading.Event) -> None:
        """GUI loop on the calling (main) thread until done is set or the window closes."""
        self._plt.show(block=False)
        while not done.is_set() and self._plt.fignum_exists(self.fig.number):
            self.drain(fixes)
            self._plt.pause(REDRAW_S)
        self.drain(fixes)

    def show(self) -> None:
        """Show the view in its window until the user closes it (interactive views)."""
        self.redraw()
        self._plt.show()

    def save_png(self, path: Path | str) -> None:
        self.redraw()
        buf = io.BytesIO()
        self.fig.savefig(buf, format="png", dpi=100)
        atomic_write_bytes(path, buf.getvalue())

    def close(self) -> None:
        self._plt.close(self.fig)
