"""Run a campaign's cases in worker processes, each keeping one virtual board across its cases.

A task is a module-level function `task(seeds) -> CampaignResult`. Inside a worker it reaches
its board through `worker_board(start)`, which starts the board on first use and stops it when
the worker exits; run in the calling process (workers=1) the board stops at the end of `run`.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import util
from typing import Any

from theodolite import progress
from theodolite.dev.reliability.registry import CampaignResult, Scale

WORKERS = 2  # the machine's cores: one board (and its simavr process) per core
CHUNKS_PER_WORKER = 8  # progress granularity

_boards: dict[str, Any] = {}


def worker_board(key: str, start: Callable[[], Any]) -> Any:
    """This process's board for `key`, started on first use; must have .close()."""
    if key not in _boards:
        _boards[key] = start()
        if multiprocessing.parent_process() is not None:  # a worker: stop it at exit
            util.Finalize(None, _close, args=(key,), exitpriority=10)
    return _boards[key]


def replace_board(key: str, start: Callable[[], Any]) -> Any:
    """Stop this process's board for `key` (after a crash or a hang) and start another."""
    _close(key)
    return worker_board(key, start)


def _close(key: str) -> None:
    board = _boards.pop(key, None)
    if board is not None:
        board.close()


def run(
    task: Callable[[list[int]], CampaignResult],
    seeds: Sequence[int],
    label: str,
    workers: int = WORKERS,
) -> CampaignResult:
    """Every seed through `task`, split over `workers` processes; the merged result."""
    seeds = list(seeds)
    bar = progress.bar(label)
    result = CampaignResult()
    if workers <= 1 or len(seeds) < 2:
        try:
            result.merge(task(seeds))
        finally:
            for key in list(_boards):
                _close(key)
        return result
    size = max(1, len(seeds) // (workers * CHUNKS_PER_WORKER))
    chunks = [seeds[i : i + size] for i in range(0, len(seeds), size)]
    done = 0
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = {pool.submit(task, chunk): len(chunk) for chunk in chunks}
        for future in as_completed(futures):
            result.merge(future.result())
            done += futures[future]
            if bar:
                bar(done, len(seeds))
    return result


def run_counted(
    task: Callable[[list[int]], CampaignResult], seeds: Sequence[int], label: str, scale: Scale
) -> CampaignResult:
    """`run` on every worker in a full run (one otherwise), with each chunk's count rows summed."""
    result = run(task, seeds, label, workers=WORKERS if scale == "full" else 1)
    totals: dict[str, int] = {}
    for name, count in result.rows:
        totals[name] = totals.get(name, 0) + int(count)
    result.rows = [(name, f"{count:,}") for name, count in totals.items()]
    return result
