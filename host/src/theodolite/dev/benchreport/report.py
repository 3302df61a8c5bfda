"""Run the benchmark commands one after another (never two heavy jobs at once), keep each
one's full output, and write the report."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from theodolite.dev import checkout
from theodolite.dev.benchreport.figures import ParseError, figures_for, parse_last_line
from theodolite.errors import TheodoliteError
from theodolite.fileio import atomic_write_text

DEFAULT_OUT = Path("bench-out")
PY = sys.executable


@dataclass(frozen=True)
class Suite:
    name: str
    title: str
    command: list[str]
    quick_args: list[str]  # appended with --quick (a smoke run, figures not comparable)
    timeout_s: int


SUITES = [
    Suite(
        "firmware",
        "Mona firmware in simavr",
        ["make", "--no-print-directory", "-C", "firmware-avr", "bench"],
        [],
        900,
    ),
    Suite(
        "calibration",
        "bearing calibration",
        [PY, "-m", "theodolite.cli", "bench", "calibration"],
        ["--robots", "1", "--deap-repeats", "1"],
        1800,
    ),
    Suite(
        "ccpu",
        "CCPU Verilog and FPGA builds",
        [PY, "-m", "theodolite.cli", "bench", "ccpu"],
        ["--no-fpga", "--fixes", "2", "--no-icarus-speed"],
        3600,
    ),
    Suite(
        "laser",
        "laser host tools",
        [PY, "-m", "theodolite.cli", "bench", "laser"],
        ["--quick"],
        900,
    ),
    Suite(
        "rig",
        "live virtual laser rig",
        [PY, "-m", "theodolite.cli", "bench", "rig"],
        ["--fixes", "5"],
        3600,
    ),
]


def log(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def run_suite(suite: Suite, out: Path, quick: bool) -> dict:
    cmd = suite.command + (suite.quick_args if quick else [])
    shown = " ".join(Path(c).name if c == PY else c for c in cmd)
    start = time.perf_counter()
    record = {"suite": suite.name, "title": suite.title, "command": shown}
    try:
        proc = subprocess.run(
            cmd,
            capture_output=True,
            text=True,
            timeout=suite.timeout_s,
            cwd=checkout.find("the benchmarks").root,
        )
    except subprocess.TimeoutExpired as exc:
        stdout = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        record.update(status="failed", error=f"timed out after {suite.timeout_s} s")
        atomic_write_text(out / f"{suite.name}.log", stdout)
        record["seconds"] = time.perf_counter() - start
        return record
    record["seconds"] = time.perf_counter() - start
    atomic_write_text(out / f"{suite.name}.log", proc.stdout + "\n--- stderr ---\n" + proc.stderr)
    if proc.returncode != 0:
        tail = " | ".join((proc.stderr or proc.stdout).strip().splitlines()[-3:])
        record.update(status="failed", error=f"exit {proc.returncode}: {tail}")
        return record
    try:
        values = parse_last_line(proc.stdout)
    except ParseError as exc:
        record.update(status="failed", error=str(exc))
        return record
    rows = []
    known = set()
    for fig in figures_for(suite.name, values):
        known.add(fig.key)
        value = fig.value(values)
        target = f"{fig.target[0]} {fig.target[1]:g}" if fig.target else ""
        rows.append(
            {
                "figure": fig.label,
                "key": fig.key,
                "value": value,
                "unit": fig.unit,
                "target": target,
                "verdict": fig.verdict(value),
                "anchor": fig.anchor_text(values),
            }
        )
    record.update(status="ok", figures=rows, raw=values)
    record["other"] = {k: v for k, v in values.items() if k not in known}
    return record


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:,.0f}" if abs(value) >= 1e5 else f"{value:.4g}"
    return "n/a" if value is None else str(value)


def markdown(records: list[dict], quick: bool, wall: float) -> str:
    lines = ["# theodolite benchmark report", ""]
    if quick:
        lines += [
            "**Quick run** (--quick): smoke settings, not the figures of record.",
            "",
        ]
    lines += [
        "Every figure below was printed by the command named above its table, in this run "
        "(`make bench`). Target: the project's; anchor: the paper's, the thesis's, or a baseline "
        f"measured in the same run. Total {wall:.0f} s.",
        "",
    ]
    missed = []
    for r in records:
        lines += [f"## {r['title']}", "", f"`{r['command']}` ({r['seconds']:.0f} s)", ""]
        if r["status"] != "ok":
            lines += [
                f"**Did not produce figures:** {r['error']} (full output: {r['suite']}.log)",
                "",
            ]
            continue
        lines += ["| figure | measured | target | verdict | anchor |", "|---|---|---|---|---|"]
        for f in r["figures"]:
            unit = f" {f['unit']}" if f["unit"] and f["value"] is not None else ""
            lines.append(
                f"| {f['figure']} | {_fmt(f['value'])}{unit} | {f['target']} | {f['verdict']} "
                f"| {f['anchor']} |"
            )
            if f["verdict"] in ("MISSED", "not measured"):
                missed.append(f"{r['suite']}: {f['figure']} ({f['verdict']})")
        if r["other"]:
            other = ", ".join(f"{k}={_fmt(v)}" for k, v in r["other"].items())
            lines += ["", f"Other figures on the last line: {other}"]
        lines.append("")
    failed = [r["suite"] for r in records if r["status"] != "ok"]
    lines += ["## Verdict", ""]
    lines.append(f"- suites that did not run: {', '.join(failed) or 'none'}")
    lines.append(f"- targets missed or not measured: {'; '.join(missed) or 'none'}")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m theodolite.dev.benchreport",
        description="Run every subsystem's benchmark command (make bench) and write "
        "REPORT.md and report.json with each figure next to its target and anchor.",
    )
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output directory")
    names = [s.name for s in SUITES]
    p.add_argument("--suite", action="append", choices=names, help="run only this one (repeatable)")
    p.add_argument("--quick", action="store_true", help="smoke settings (for tests)")
    args = p.parse_args(argv)
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"error: cannot create {args.out}: {exc}", file=sys.stderr)
        return 1
    chosen = [s for s in SUITES if not args.suite or s.name in args.suite]
    records = []
    start = time.perf_counter()
    for k, suite in enumerate(chosen):
        log(f"[{k + 1}/{len(chosen)}] {suite.title}: {' '.join(suite.command[-3:])} ...")
        try:
            record = run_suite(suite, args.out, args.quick)
        except (OSError, TheodoliteError) as exc:
            record = {
                "suite": suite.name,
                "title": suite.title,
                "command": suite.name,
                "status": "failed",
                "error": str(exc),
                "seconds": 0.0,
            }
        records.append(record)
        verdict = "ok" if record["status"] == "ok" else f"FAILED: {record['error']}"
        log(f"[{k + 1}/{len(chosen)}] {suite.name}: {verdict} ({record['seconds']:.0f} s)")
    wall = time.perf_counter() - start
    text = markdown(records, args.quick, wall)
    atomic_write_text(args.out / "REPORT.md", text)
    doc = {
        "format": "theodolite.bench-report/1",
        "quick": args.quick,
        "wall_s": wall,
        "suites": records,
    }
    atomic_write_text(args.out / "report.json", json.dumps(doc, indent=2, default=str) + "\n")
    print(text)
    log(f"wrote {args.out / 'REPORT.md'} and {args.out / 'report.json'}")
    return 0 if all(r["status"] == "ok" for r in records) else 1
