"""Style gates that make test enforces: ruff on all Python, verilator -Wall on all RTL."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
RUFF = Path(sys.executable).parent / "ruff"


@pytest.mark.host
@pytest.mark.parametrize("args", [["check"], ["format", "--check"]], ids=["lint", "format"])
def test_ruff(args):
    proc = subprocess.run([str(RUFF), *args, "."], cwd=REPO, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.hdl
def test_verilator_lint_is_clean():
    proc = subprocess.run(
        ["make", "-s", "-C", "fpga", "lint"], cwd=REPO, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "%Warning" not in proc.stderr


@pytest.mark.cfw
def test_handwritten_c_follows_clang_format():
    from theodolite.dev.codegen import outputs

    generated = set(outputs(REPO))
    sources = [
        p
        for p in sorted((REPO / "firmware-avr").rglob("*.[ch]"))
        if p not in generated and "build" not in p.parts
    ]
    assert sources
    proc = subprocess.run(
        ["clang-format", "--dry-run", "--Werror", *map(str, sources)],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
