"""Writing results the same way from every command."""

from __future__ import annotations

from pathlib import Path

from rich.console import Console

from redgraf_env.errors import ConfigurationError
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


def claim_folder(out: Path, manifest_file: str, manifest: dict, what: str, overwrite: bool | None = False) -> None:
    """Make ``out`` the folder of the run ``manifest`` describes (recorded in ``out/manifest_file``): an empty folder,
    or one holding this very run, whose work then continues; anything else is refused, naming what it holds, unless
    ``overwrite`` (None: the command has no such option), which deletes it first. So a folder never mixes two runs."""
    import json
    import shutil

    path = out / manifest_file
    if out.exists() and any(out.iterdir()):
        if path.exists() and json.loads(path.read_text()) == manifest:
            return
        if not overwrite:
            held = f"another {what}" if path.exists() else "other files"
            hint = "" if overwrite is None else ", or --overwrite to replace it"
            raise ConfigurationError(f"{out} holds {held}: give a fresh --out{hint}")
        shutil.rmtree(out)
    atomic_write(path, to_json(manifest))
