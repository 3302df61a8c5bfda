"""The docs cannot rot: every fenced block marked runnable in README.md and docs/*.md runs.

A block whose info string is `sh runnable` runs in the quick suite; a document with
`sh runnable slow` blocks is run again, every block in order, with the slow campaigns
(make test-all). Plain `sh` blocks are for hardware the simulators
cannot stand in for (flashing, Vivado) and are not run. The blocks of one document run in
order, as one bash script each (set -e), in one temporary directory that links the
checkout's top-level entries, so commands are written as a user types them at the root of a
clone. $PORT is a running virtual Mona board's pty (the robot's serial port on real
hardware); `theodolite` is the checkout's .venv/bin/theodolite.
"""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
FENCE = re.compile(r"^```(?P<info>[^\n`]*)\n(?P<body>.*?)^```\s*$", re.M | re.S)
BLOCK_TIMEOUT_S = 300
SLOW_BLOCK_TIMEOUT_S = 1200  # full-resolution CCPU simulation, FPGA flows on shared cores
SKIP_LINKS = {".git", "demo-out", "bench-out"}


def blocks(path: Path) -> list[tuple[int, str, bool]]:
    """(line number, script, slow) for every runnable block of a Markdown file."""
    text = path.read_text()
    found = []
    for m in FENCE.finditer(text):
        words = m.group("info").split()
        if words[:2] != ["sh", "runnable"]:
            continue
        line = text.count("\n", 0, m.start()) + 1
        found.append((line, m.group("body"), "slow" in words[2:]))
    return found


def _documents(slow: bool):
    for doc in DOCS:
        found = blocks(doc)
        runnable = found if slow else [b for b in found if not b[2]]
        if runnable and (not slow or any(b[2] for b in found)):
            yield pytest.param(doc, runnable, id=doc.name)


def _workdir(tmp_path: Path) -> Path:
    for entry in REPO.iterdir():
        if entry.name not in SKIP_LINKS:
            (tmp_path / entry.name).symlink_to(entry)
    return tmp_path


def _run_document(doc: Path, runnable, tmp_path: Path, request) -> None:
    cwd = _workdir(tmp_path)
    env = dict(os.environ, PATH=f"{REPO / '.venv' / 'bin'}:{os.environ['PATH']}", MPLBACKEND="Agg")
    if any("$PORT" in body for _, body, _ in runnable):
        board = request.getfixturevalue("virtual_board")
        env["PORT"] = board.port
    for line, body, slow in runnable:
        limit = SLOW_BLOCK_TIMEOUT_S if slow else BLOCK_TIMEOUT_S
        try:
            proc = subprocess.run(
                ["bash", "-euo", "pipefail", "-c", body],
                cwd=cwd,
                env=env,
                capture_output=True,
                text=True,
                timeout=limit,
                stdin=subprocess.DEVNULL,
            )
        except subprocess.TimeoutExpired:
            pytest.fail(f"{doc.name}:{line}: block ran over {limit} s:\n{body}")
        if proc.returncode != 0:
            tail = (proc.stdout[-1500:] + proc.stderr[-1500:]).strip()
            pytest.fail(
                f"{doc.name}:{line}: exit {proc.returncode}\n{body}\n--- output ---\n{tail}"
            )


@pytest.mark.host
def test_marker_finds_blocks():
    """The extractor sees the blocks the docs mark (an empty list would test nothing)."""
    assert any(blocks(doc) for doc in DOCS), "no `sh runnable` block in README.md or docs/"
    sample = "x\n```sh runnable\necho a\n```\n```sh\nflash\n```\n```sh runnable slow\nb\n```\n"
    found = [(m.group("info"), m.group("body")) for m in FENCE.finditer(sample)]
    assert found == [("sh runnable", "echo a\n"), ("sh", "flash\n"), ("sh runnable slow", "b\n")]


@pytest.mark.avr
@pytest.mark.parametrize("doc, runnable", list(_documents(slow=False)))
def test_doc_commands(doc, runnable, tmp_path, request):
    _run_document(doc, runnable, tmp_path, request)


@pytest.mark.avr
@pytest.mark.slow
@pytest.mark.parametrize("doc, runnable", list(_documents(slow=True)))
def test_doc_commands_slow(doc, runnable, tmp_path, request):
    _run_document(doc, runnable, tmp_path, request)
