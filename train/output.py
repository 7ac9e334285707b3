"""Writing results the same way from every command."""

from __future__ import annotations

import functools
import inspect
import platform
import subprocess
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

from rich.console import Console

from redgraf_env.errors import ConfigurationError
from redgraf_env.io import atomic_write, read_json, to_json, writer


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


def quiet_console() -> Console:
    """A console that prints nothing: the library's experiments are silent unless their caller passes a console
    (every command passes ``make_console()``)."""
    return Console(quiet=True)


def one_writer(what: str) -> Callable:
    """Decorate a command whose ``out`` argument is its run folder: the folder is held for this process for the
    whole call (``redgraf_env.io.writer``), from before the command looks at what it holds, so two commands started
    together into one folder never mix; the second is refused, naming the first's pid."""

    def decorate(command: Callable) -> Callable:
        signature = inspect.signature(command)

        @functools.wraps(command)
        def run(*args, **kwargs):
            bound = signature.bind(*args, **kwargs)
            bound.apply_defaults()
            with writer(Path(bound.arguments["out"]), what):
                return command(*args, **kwargs)

        return run

    return decorate


def fresh_folder(out: Path, overwrite: bool, what: str) -> None:
    """Make ``out`` an empty folder: one that holds files is refused unless ``overwrite`` (which deletes it first),
    so a report never mixes two runs."""
    import shutil

    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise ConfigurationError(f"{out} already holds a {what}: give another --out, or --overwrite to replace it")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)


def claim_folder(out: Path, manifest_file: str, manifest: dict, what: str, overwrite: bool | None = False) -> None:
    """Make ``out`` the folder of the run ``manifest`` describes (recorded in ``out/manifest_file``): an empty folder,
    or one holding this very run, whose work then continues; anything else is refused, naming what it holds, unless
    ``overwrite`` (None: the command has no such option), which deletes it first. So a folder never mixes two runs."""
    import shutil

    path = out / manifest_file
    if out.exists() and any(out.iterdir()):
        if path.exists() and read_json(path, what) == manifest:
            return
        if not overwrite:
            held = f"another {what}" if path.exists() else "other files"
            hint = "" if overwrite is None else ", or --overwrite to replace it"
            raise ConfigurationError(f"{out} holds {held}: give a fresh --out{hint}")
        shutil.rmtree(out)
    atomic_write(path, to_json(manifest))


PACKAGES = ("numpy", "scipy", "numba", "torch", "stable_baselines3", "gymnasium", "pettingzoo", "optuna")
"""The packages whose version can move a trained run's numbers (recorded by ``provenance``)."""


def commit() -> str:
    """The source tree's git commit, "+dirty" when it has uncommitted changes ("unknown" outside a checkout)."""
    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "-uno"], cwd=root, capture_output=True, text=True)
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def _cpu() -> str:
    """The CPU's model name and its widest vector extension (numpy's and torch's kernels dispatch on it)."""
    try:
        info = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or platform.machine()
    fields = {
        key.strip(): value.strip() for key, value in (line.split(":", 1) for line in info.splitlines() if ":" in line)
    }
    flags = fields.get("flags", "").split()
    widest = next((f for f in ("avx512f", "avx2", "avx", "sse4_2") if f in flags), "")
    return " ".join(v for v in (fields.get("model name", ""), widest) if v) or platform.machine()


def provenance() -> dict:
    """What a trained run's numbers (and a ``redgraf bench`` speed) depend on besides its seed: the commit, Python,
    the packages of ``PACKAGES``, the platform and the CPU. Training is bit-reproducible for a fixed provenance; a package release or another CPU (other
    vector kernels in numpy and torch) changes the last bits, which RL training can amplify into another policy."""
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "commit": commit(),
        "python": platform.python_version(),
        "packages": versions,
        "platform": platform.platform(),
        "cpu": _cpu(),
    }
