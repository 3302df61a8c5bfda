"""Running the demo's steps: a numbered line per step on stderr, its time and verdict, and a
record of what ran for the summary. A step that fails does not stop the others that do not
need it; a step whose input is missing is skipped and says which step it waited for."""

from __future__ import annotations

import sys
import time
import traceback
from dataclasses import dataclass, field

from theodolite.errors import TheodoliteError


@dataclass
class StepRecord:
    name: str
    status: str = "pending"  # ok | failed | skipped
    seconds: float = 0.0
    detail: str = ""


@dataclass
class Steps:
    total: int
    stream: object = None  # None: sys.stderr at the time of writing
    records: list[StepRecord] = field(default_factory=list)

    def log(self, text: str) -> None:
        print(text, file=self.stream or sys.stderr, flush=True)

    def run(self, name: str, func, *, needs: tuple[str, ...] = ()):
        """Run func() as step `name`; returns its value, or None when it failed or was skipped."""
        record = StepRecord(name)
        self.records.append(record)
        head = f"[{len(self.records)}/{self.total}] {name}"
        missing = [n for n in needs if not self.ok(n)]
        if missing:
            record.status = "skipped"
            record.detail = f"needs {', '.join(missing)}, which did not succeed"
            self.log(f"{head}: SKIPPED ({record.detail})")
            return None
        self.log(f"{head} ...")
        start = time.perf_counter()
        try:
            value = func()
        except TheodoliteError as exc:
            record.status, record.detail = "failed", str(exc)
        except Exception as exc:  # a bug in a part: say where, keep the other steps running
            where = traceback.extract_tb(exc.__traceback__)[-1]
            record.status = "failed"
            record.detail = f"{type(exc).__name__}: {exc} ({where.filename}:{where.lineno})"
        else:
            record.status = "ok"
        record.seconds = time.perf_counter() - start
        if record.status == "ok":
            self.log(f"{head}: ok ({record.seconds:.1f} s)")
            return value
        self.log(f"{head}: FAILED after {record.seconds:.1f} s: {record.detail}")
        return None

    def ok(self, name: str) -> bool:
        return any(r.name == name and r.status == "ok" for r in self.records)
