"""The host package's layers: the core imports neither the CLI, argparse, the dev layer nor the
checkout, and mypy finds no error in it (what py.typed promises). docs/architecture.md."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO

pytestmark = pytest.mark.host

PACKAGE = REPO / "host" / "src" / "theodolite"
CORE = ["protocol", "bearing", "laser", "examples"] + [
    "__init__.py",
    "_version.py",
    "errors.py",
    "fileio.py",
    "progress.py",
    "transport.py",
]
FORBIDDEN_IMPORTS = ("argparse", "theodolite.cli", "theodolite.dev", "theodolite_hdl", "cocotb")
# a module that finds files relative to itself reads the checkout (examples use
# importlib.resources, which works from a wheel)
FORBIDDEN_NAMES = ("__file__",)


def core_modules() -> list[Path]:
    found: list[Path] = []
    for entry in CORE:
        path = PACKAGE / entry
        found += sorted(path.rglob("*.py")) if path.is_dir() else [path]
    return found


def violations(source: str, where: str) -> list[str]:
    """What in `source` breaks the core's rules, one line each."""
    out = []
    for node in ast.walk(ast.parse(source)):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{alias.name}" for alias in node.names]
        hits = [n for n in names if any(n == b or n.startswith(b + ".") for b in FORBIDDEN_IMPORTS)]
        if hits:
            out.append(f"{where}:{node.lineno}: imports {hits[0]}")
        if isinstance(node, ast.Name) and node.id in FORBIDDEN_NAMES:
            out.append(f"{where}:{node.lineno}: uses {node.id} (a path into the checkout)")
    return out


def test_the_rules_catch_what_they_forbid():
    bad = (
        "import argparse\n"
        "from theodolite.cli import main\n"
        "def f():\n"
        "    from theodolite.dev import checkout\n"
        "    import theodolite_hdl.ccpu_run\n"
        "    return Path(__file__).parents[3]\n"
    )
    found = violations(bad, "m.py")
    assert len(found) == 5, found
    assert violations("from theodolite.bearing import model\nimport numpy\n", "ok.py") == []


def test_the_core_imports_no_cli_no_argparse_no_dev_layer_and_no_checkout_path():
    modules = core_modules()
    assert len(modules) > 30  # the rules looked at the whole core
    found = [v for path in modules for v in violations(path.read_text(), str(path))]
    assert found == [], "\n".join(found)


def test_mypy_finds_no_error_in_the_core():
    proc = subprocess.run(
        [str(Path(sys.executable).with_name("mypy"))],
        cwd=REPO / "host",
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Success" in proc.stdout
