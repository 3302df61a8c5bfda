"""Tables the demo writes: Markdown for people, JSON for programs, both atomically."""

from __future__ import annotations

import json
from pathlib import Path

from theodolite.fileio import atomic_write_text


def markdown(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def write_table(
    out: Path, stem: str, title: str, header: list[str], rows: list[list[str]], data
) -> str:
    """Write out/stem.md (title + table) and out/stem.json (data); returns the Markdown."""
    text = f"### {title}\n\n" + markdown(header, rows)
    atomic_write_text(out / f"{stem}.md", text)
    atomic_write_text(out / f"{stem}.json", json.dumps(data, indent=2) + "\n")
    return text
