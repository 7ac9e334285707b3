"""Writing results the same way from every command."""

from __future__ import annotations

import json
from pathlib import Path

from rich.console import Console


def write_json(path: Path | None, payload: dict, console: Console) -> None:
    """Write ``payload`` as indented JSON to ``path`` (creating its folder) and say so; nothing when path is None."""
    if path is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2))
    console.print(f"wrote {path}")


def make_console() -> Console:
    """A rich console; 140 columns wide when the output is not a terminal (logs), so tables are not truncated."""
    import sys

    return Console() if sys.stdout.isatty() else Console(width=140)
