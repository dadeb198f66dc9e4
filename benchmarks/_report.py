"""What every campaign script does last: write its Markdown report (creating the folder) and print it."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path


def write_report(path: str | Path, lines: Sequence[str]) -> str:
    """Join ``lines``, write them to ``path`` (its folder created) and print them; returns the text."""
    text = "\n".join(lines) + "\n"
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(text)
    print(text)
    return text
