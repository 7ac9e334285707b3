"""Writing results the same way from every command."""

from __future__ import annotations

from pathlib import Path

from rich.console import Console

from redgraf_env.io import atomic_write, to_json


def write_json(path: Path | None, payload: dict, console: Console) -> None:
    """Write ``payload`` as indented strict JSON to ``path``, atomically, and say so; nothing when path is None."""
    if path is None:
        return
    atomic_write(path, to_json(payload))
    console.print(f"wrote {path}")


def make_console() -> Console:
    """A rich console; 140 columns wide when the output is not a terminal (logs), so tables are not truncated."""
    import sys

    return Console() if sys.stdout.isatty() else Console(width=140)
