"""Slack of every register input from nextpnr's SDF: `sdf_slack.py FILE.sdf MHZ [ROWS]`.

nextpnr reports only the single worst path of a clock. This reads the delays it writes with
`--sdf` (cell arcs, every net's delay to every sink, setup times) and finds, for each register
input with a setup check, the latest arrival from any clocked output (a flip-flop or a block
RAM): slack = period - arrival - setup. It prints the failing endpoints grouped by source and
destination block, worst first, and a machine-readable last line (JSON). Inputs from pins are
not clocked and are left out, as nextpnr leaves them out of the clock's Fmax.
"""

from __future__ import annotations

import json
import re
import sys
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

Pin = tuple[str, str]  # (instance, port)

_NET = re.compile(r"\(INTERCONNECT (\S+) (\S+) \((\d+):")
_CELL = re.compile(r"\s*\(CELLTYPE \"\w+\"\)\s+\(INSTANCE ([^\n]*)\)\n")
_ARC = re.compile(r"\(IOPATH (?:\(posedge )?(\w+)\)? (\w+) \((\d+):")
_SETUP = re.compile(r"\(SETUPHOLD \((?:posedge|negedge) (\w+)\) \(posedge \w+\) \((\d+):")
_CLOCKS = ("CLK", "RCLK")


@dataclass
class TimingGraph:
    launch: dict[Pin, float] = field(default_factory=dict)  # clocked output -> clock-to-out
    setup: dict[Pin, float] = field(default_factory=dict)  # register input -> setup time
    # into each pin: (source pin, delay), from nets and from arcs through a cell
    fanin: dict[Pin, list[tuple[Pin, float]]] = field(default_factory=lambda: defaultdict(list))


def _pin(text: str) -> Pin:
    inst, port = text.replace("\\", "").rsplit("/", 1)
    return inst, port


def parse(text: str) -> TimingGraph:
    """The timing graph of an SDF file as nextpnr writes it (times in ps)."""
    graph = TimingGraph()
    for m in _NET.finditer(text):
        graph.fanin[_pin(m[2])].append((_pin(m[1]), float(m[3])))
    for chunk in text.split("(CELL\n")[1:]:
        head = _CELL.match(chunk)
        if not head:
            continue
        inst = head[1].replace("\\", "").strip()
        for m in _ARC.finditer(chunk):
            src, dst, delay = m[1], m[2], float(m[3])
            if src in _CLOCKS:
                graph.launch[(inst, dst)] = delay
            else:
                graph.fanin[(inst, dst)].append(((inst, src), delay))
        for m in _SETUP.finditer(chunk):
            key = (inst, m[1])
            graph.setup[key] = max(graph.setup.get(key, 0.0), float(m[2]))
    return graph


def arrivals(graph: TimingGraph) -> dict[Pin, tuple[float, str]]:
    """Latest arrival at every pin reached from a clocked output, with that output's instance."""
    done: dict[Pin, tuple[float, str] | None] = {}

    def visit(root: Pin) -> None:
        # iterative depth-first search: combinational depth can exceed Python's recursion limit
        stack = [(root, False)]
        while stack:
            pin, expanded = stack.pop()
            if pin in done and not expanded:
                continue
            ins = graph.fanin.get(pin, ())
            if not expanded:
                done[pin] = None  # in progress: a combinational loop ends here
                stack.append((pin, True))
                stack.extend((src, False) for src, _ in ins if src not in done)
                continue
            best = (graph.launch[pin], pin[0]) if pin in graph.launch else None
            for src, delay in ins:
                got = done.get(src)
                if got is not None and (best is None or got[0] + delay > best[0]):
                    best = (got[0] + delay, got[1])
            done[pin] = best

    for pin in graph.setup:
        visit(pin)
    return {pin: a for pin, a in done.items() if a is not None}


def slacks(graph: TimingGraph, period_ps: float) -> list[tuple[float, Pin, str]]:
    """(slack ps, register input, source instance) for every clocked register input, worst first."""
    arrive = arrivals(graph)
    rows = [
        (period_ps - arrive[pin][0] - setup, pin, arrive[pin][1])
        for pin, setup in graph.setup.items()
        if pin in arrive
    ]
    return sorted(rows)


def block(instance: str) -> str:
    """The design name behind a packed cell's instance name, with indices folded."""
    name = re.sub(r"_SB_.*|_DFFLC$|_LC$|\$.*", "", instance)
    return re.sub(r"\[\d+\]", "[k]", name)


def main(argv: list[str]) -> int:
    if len(argv) not in (3, 4):
        print(__doc__.splitlines()[0], file=sys.stderr)
        return 2
    sdf = Path(argv[1])
    try:
        mhz = float(argv[2])
        rows_shown = int(argv[3]) if len(argv) == 4 else 20
    except ValueError:
        mhz = rows_shown = 0
    if not 0 < mhz < 1e6 or rows_shown < 0:
        print(
            f"error: MHZ must be a positive number and ROWS a count, got {' '.join(argv[2:])!r}",
            file=sys.stderr,
        )
        return 1
    if not sdf.is_file():
        print(f"error: no SDF at {sdf}: run `make -C fpga bitstream` first", file=sys.stderr)
        return 1
    graph = parse(sdf.read_text())
    if not graph.setup:
        print(f"error: {sdf} has no setup checks: is it an SDF from nextpnr?", file=sys.stderr)
        return 1
    period = 1e6 / mhz
    rows = slacks(graph, period)
    failing = [r for r in rows if r[0] < 0]
    worst = rows[0][0] if rows else 0.0
    print(
        f"{len(rows)} register inputs at {mhz:g} MHz ({period / 1000:.3f} ns): "
        f"{len(failing)} failing, worst slack {worst / 1000:.2f} ns "
        f"(Fmax {1e6 / (period - worst):.2f} MHz)"
    )
    groups: dict[tuple[str, str], list[float]] = defaultdict(list)
    for slack, (inst, _port), source in failing:
        groups[(block(source), block(inst))].append(slack)
    ordered = sorted(groups.items(), key=lambda kv: min(kv[1]))
    for (src, dst), group in ordered[:rows_shown]:
        print(f"  {min(group) / 1000:6.2f} ns  {len(group):4d}  {src} -> {dst}")
    if len(ordered) > rows_shown:
        print(f"  ... {len(ordered) - rows_shown} more groups")
    summary = {
        "mhz": mhz,
        "endpoints": len(rows),
        "failing": len(failing),
        "worst_slack_ns": round(worst / 1000, 3),
    }
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
