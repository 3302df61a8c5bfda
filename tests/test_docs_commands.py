"""The docs cannot rot: every command block in README.md and docs/*.md runs, or says why not.

Info strings of fenced blocks (docs/conventions.md, "Commands in these docs"):

- `sh runnable`: run in the quick suite (make test).
- `sh runnable slow`: a campaign of more than ~30 s (or one a faster twin next to it stands in
  for); a document with such blocks is run again, every block in order, with the slow
  campaigns (make test-all).
- `sh runnable interrupt`: a command that runs until Ctrl-C (a server, the virtual board); it
  must still be running after INTERRUPT_AFTER_S, then gets SIGINT like a terminal's Ctrl-C,
  must stop cleanly within STOP_WITHIN_S and must have printed something on stdout (the
  virtual board's port line) before that.
- `sh hardware`: needs hardware the simulators cannot stand in for (a real board's serial
  port, flashing, programming an FPGA, Vivado); not run, and the block must name that
  hardware (a /dev/ path, flash, avrdude, iceprog, vivado).
- `sh test-suite`: runs the test suite itself (make test, make test-all, .ci/run, pytest),
  which is what runs this file; not run, and it may hold nothing else.
- anything else (`text`, `json`, `toml`, `python`, ...) is not a command block.

A shell block (`sh`, `bash`, `shell`, `console`) with none of these markers fails the test,
and so does an unlabelled block that holds a `theodolite` or `make` command: a command shown
in the docs is run or says why it cannot be.

The blocks of one document run in order, as one bash script each (set -euo pipefail), in one
temporary directory that links the checkout's top-level entries, so commands are written as
a user types them at the root of a clone. $PORT is a running virtual Mona board's pty (the
robot's serial port on real hardware), from the first block that uses it to the last, with
the EEPROM kept in between; `theodolite` is the checkout's .venv/bin/theodolite.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

from theodolite.dev.ctrl_c import default_sigint

REPO = Path(__file__).resolve().parent.parent
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
FENCE = re.compile(r"^```(?P<info>[^\n`]*)\n(?P<body>.*?)^```\s*$", re.M | re.S)
BLOCK_TIMEOUT_S = 300
SLOW_BLOCK_TIMEOUT_S = 1200  # full-resolution CCPU simulation, FPGA flows on shared cores
INTERRUPT_AFTER_S = 5
STOP_WITHIN_S = 15
SKIP_LINKS = {".git", "demo-out", "bench-out"}

SHELL = {"sh", "bash", "shell", "console"}
RUN_MODIFIERS = {"slow", "interrupt"}
# a theodolite or make command: at the start of a line (after an optional `$ ` prompt),
# or after ; && || | ( , optionally behind VAR=value assignments or a path
COMMAND = re.compile(
    r"(?:^|[;&|(])\s*(?:\$\s+)?(?:sudo\s+)?(?:\w+=\S*\s+)*(?:\S*/)?(?:theodolite|make)(?=\s|$)",
    re.M,
)
HARDWARE = re.compile(r"/dev/|\b(?:flash|avrdude|iceprog|vivado|openFPGALoader)\b", re.I)
SUITE_LINE = re.compile(r"^(?:make (?:test|test-all)|\.ci/run|(?:\.venv/bin/)?pytest)\b")


@dataclass(frozen=True)
class Fence:
    line: int
    info: tuple[str, ...]
    body: str

    @property
    def runnable(self) -> bool:
        return bool(self.info) and self.info[0] in SHELL and self.info[1:2] == ("runnable",)

    @property
    def slow(self) -> bool:
        return "slow" in self.info[2:]

    @property
    def interrupt(self) -> bool:
        return "interrupt" in self.info[2:]


def fences(text: str) -> list[Fence]:
    return [
        Fence(text.count("\n", 0, m.start()) + 1, tuple(m.group("info").split()), m.group("body"))
        for m in FENCE.finditer(text)
    ]


def blocks(path: Path) -> list[Fence]:
    """Every runnable block of a Markdown file, in order."""
    return [f for f in fences(path.read_text()) if f.runnable]


def problems(text: str) -> list[str]:
    """Why each command block of a document is neither run nor honestly exempt."""
    found = []
    for f in fences(text):
        where = f"line {f.line} (```{' '.join(f.info)})"
        if not f.info:
            if COMMAND.search(f.body):
                found.append(f"{where}: unlabelled block with a command: mark it `sh runnable`")
            continue
        if f.info[0] not in SHELL:
            continue
        kind, rest = f.info[1:2], f.info[2:]
        if kind == ("runnable",):
            if not set(rest) <= RUN_MODIFIERS:
                found.append(f"{where}: unknown modifier (known: {sorted(RUN_MODIFIERS)})")
        elif kind == ("hardware",):
            if not HARDWARE.search(f.body):
                found.append(f"{where}: `sh hardware` block names no hardware: run it instead")
        elif kind == ("test-suite",):
            lines = [ln.split("#")[0].strip() for ln in f.body.splitlines()]
            if any(ln and not SUITE_LINE.match(ln) for ln in lines):
                found.append(f"{where}: `sh test-suite` may only hold test-suite commands")
        else:
            found.append(
                f"{where}: shell block neither run nor exempt: mark it `sh runnable`, "
                "or `sh hardware` if it needs the real hardware"
            )
    return found


def _documents(slow: bool):
    for doc in DOCS:
        found = blocks(doc)
        runnable = found if slow else [b for b in found if not b.slow]
        if runnable and (not slow or any(b.slow for b in found)):
            yield pytest.param(doc, runnable, id=doc.name)


def _workdir(tmp_path: Path) -> Path:
    for entry in REPO.iterdir():
        if entry.name not in SKIP_LINKS:
            (tmp_path / entry.name).symlink_to(entry)
    return tmp_path


def _fail(doc: Path, block: Fence, why: str, out: str = "", err: str = "") -> None:
    tail = (out[-1500:] + err[-1500:]).strip()
    pytest.fail(f"{doc.name}:{block.line}: {why}\n{block.body}--- output ---\n{tail}")


def _run_until_interrupt(doc: Path, block: Fence, cwd: Path, env: dict) -> None:
    proc = subprocess.Popen(
        ["bash", "-euo", "pipefail", "-c", block.body],
        cwd=cwd,
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a terminal's foreground job
        preexec_fn=default_sigint,  # SIGINT not ignored, even when the suite runs in the background
    )
    try:
        out, err = proc.communicate(timeout=INTERRUPT_AFTER_S)
        _fail(doc, block, f"stopped by itself (exit {proc.returncode}) before Ctrl-C", out, err)
    except subprocess.TimeoutExpired:
        pass
    os.killpg(proc.pid, signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=STOP_WITHIN_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        _fail(doc, block, f"still running {STOP_WITHIN_S} s after Ctrl-C", out, err)
    if proc.returncode not in (0, 130, -signal.SIGINT) or "Traceback" in err:
        _fail(doc, block, f"exit {proc.returncode} on Ctrl-C", out, err)
    if not out.strip():
        _fail(doc, block, f"printed nothing on stdout in {INTERRUPT_AFTER_S} s", out, err)


def _run_block(doc: Path, block: Fence, cwd: Path, env: dict) -> None:
    if block.interrupt:
        _run_until_interrupt(doc, block, cwd, env)
        return
    limit = SLOW_BLOCK_TIMEOUT_S if block.slow else BLOCK_TIMEOUT_S
    try:
        proc = subprocess.run(
            ["bash", "-euo", "pipefail", "-c", block.body],
            cwd=cwd,
            env=env,
            capture_output=True,
            text=True,
            timeout=limit,
            stdin=subprocess.DEVNULL,
        )
    except subprocess.TimeoutExpired:
        _fail(doc, block, f"block ran over {limit} s")
    if proc.returncode != 0:
        _fail(doc, block, f"exit {proc.returncode}", proc.stdout, proc.stderr)


def _run_document(doc: Path, runnable: list[Fence], tmp_path: Path, request) -> None:
    """Run the blocks in order; the virtual board runs from the first block that uses $PORT
    to the last (simavr keeps a core busy, so it is not left spinning beside the rest)."""
    from theodolite.dev.board import VirtualBoard

    cwd = _workdir(tmp_path)
    env = dict(os.environ, PATH=f"{REPO / '.venv' / 'bin'}:{os.environ['PATH']}", MPLBACKEND="Agg")
    env.pop("PORT", None)
    uses_port = [i for i, b in enumerate(runnable) if "$PORT" in b.body]
    with contextlib.ExitStack() as board_running:
        for i, block in enumerate(runnable):
            if uses_port and i == uses_port[0]:
                build = request.getfixturevalue("firmware_build")
                board = VirtualBoard(build / "mona.elf", build / "virtual_board")
                env["PORT"] = board_running.enter_context(board).port
            _run_block(doc, block, cwd, env)
            if uses_port and i == uses_port[-1]:
                board_running.close()
                del env["PORT"]


@pytest.mark.host
def test_marker_finds_blocks():
    """The extractor sees the blocks the docs mark (an empty list would test nothing)."""
    assert any(blocks(doc) for doc in DOCS), "no `sh runnable` block in README.md or docs/"
    sample = (
        "x\n```sh runnable\necho a\n```\n```sh hardware\nflash\n```\n```sh runnable slow\nb\n```\n"
    )
    found = [(f.line, f.info, f.body, f.runnable, f.slow) for f in fences(sample)]
    assert found == [
        (2, ("sh", "runnable"), "echo a\n", True, False),
        (5, ("sh", "hardware"), "flash\n", False, False),
        (8, ("sh", "runnable", "slow"), "b\n", True, True),
    ]


@pytest.mark.host
def test_unmarked_command_blocks_are_caught():
    """The classification check fails on what it must fail on, and passes what is honest."""
    bad = {
        "```sh\ntheodolite bearing info --port P\n```\n": "neither run nor exempt",
        "```bash\nls\n```\n": "neither run nor exempt",
        "```console\n$ make -C firmware-avr\n```\n": "neither run nor exempt",
        "```\ncd x && theodolite laser setup a.toml\n```\n": "unlabelled block with a command",
        "```\nFOO=1 .venv/bin/theodolite --version\n```\n": "unlabelled block with a command",
        '```sh hardware\ntheodolite bearing info --port "$PORT"\n```\n': "names no hardware",
        "```sh test-suite\nmake test\nmake demo\n```\n": "only hold test-suite",
        "```sh runnable slwo\nmake\n```\n": "unknown modifier",
        "```sh later\nmake\n```\n": "neither run nor exempt",
    }
    for text, why in bad.items():
        found = problems(text)
        assert len(found) == 1 and why in found[0], (text, found)
    good = (
        "```sh runnable\nmake -C fpga lint\n```\n"
        "```sh runnable slow interrupt\ntheodolite sim board\n```\n"
        "```sh hardware\nmake -C firmware-avr flash PORT=/dev/ttyACM0\n```\n"
        "```sh test-suite\nmake test   # all layers\n.venv/bin/pytest -m avr\n```\n"
        "```text\nmake demo -> demo-out/\n```\n"
        "```\n  host  --->  board (makes a frame)\n```\n"
        "```toml\nformat = 'x'\n```\n"
    )
    assert problems(good) == []


@pytest.mark.host
@pytest.mark.parametrize("doc", DOCS, ids=[d.name for d in DOCS])
def test_every_command_block_runs_or_says_why(doc):
    found = problems(doc.read_text())
    assert not found, f"{doc.relative_to(REPO)}:\n" + "\n".join(found)


@pytest.mark.avr
@pytest.mark.parametrize("doc, runnable", list(_documents(slow=False)))
def test_doc_commands(doc, runnable, tmp_path, request):
    _run_document(doc, runnable, tmp_path, request)


@pytest.mark.avr
@pytest.mark.slow
@pytest.mark.parametrize("doc, runnable", list(_documents(slow=True)))
def test_doc_commands_slow(doc, runnable, tmp_path, request):
    _run_document(doc, runnable, tmp_path, request)
