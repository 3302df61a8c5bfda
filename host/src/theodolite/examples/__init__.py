"""Example files shipped inside the package, so a lab machine can try every command at once.

mona-robot1-paper.csv   the paper's plan (400 samples) on simulated robot 1
ccpu-session.ndjson     a recorded `laser track` session of the simulated CCPU
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

DESCRIPTIONS = {
    "mona-robot1-paper.csv": "Mona dataset: the paper's plan, 400 samples, simulated robot 1 "
    "(bearing calibrate / evaluate)",
    "ccpu-session.ndjson": "laser session log: the CCPU Verilog at 1000,0,0 mm, tracking "
    "(laser replay)",
}


def files() -> list[Path]:
    """The example files, in DESCRIPTIONS order."""
    root = resources.files(__name__)
    return [Path(str(root / name)) for name in DESCRIPTIONS]


def describe(name: str) -> str:
    return DESCRIPTIONS[name]
