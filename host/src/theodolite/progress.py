"""The one progress bar: long work reports `progress(done, total)` and this draws it (tqdm).

Core functions take any such callback (or None) and know nothing of terminals. The bar is drawn
on stderr only when both stdout and stderr are terminals and the user did not ask for --quiet,
so pipes, logs and tests get no bar.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from tqdm import tqdm

ProgressCallback = Callable[[int, int], None]

_quiet = False


def set_quiet(quiet: bool) -> None:
    """--quiet: no bars in this process."""
    global _quiet
    _quiet = quiet


def live() -> bool:
    return not _quiet and sys.stdout.isatty() and sys.stderr.isatty()


class Bar:
    """A ProgressCallback that draws one tqdm bar, closed when done reaches total."""

    def __init__(self, label: str) -> None:
        self.label = label
        self._bar: tqdm | None = None

    def __call__(self, done: int, total: int) -> None:
        if self._bar is None:
            self._bar = tqdm(total=total, desc=self.label, file=sys.stderr, leave=True)
        self._bar.total = total
        self._bar.n = done
        self._bar.refresh()
        if done >= total:
            self._bar.close()


def bar(label: str) -> ProgressCallback | None:
    """A bar for `label` when bars are shown, else None (the core then skips its reports)."""
    return Bar(label) if live() else None
