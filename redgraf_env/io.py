"""Outputs written so that a reader never sees half a file, in strict JSON.

``atomic_write`` writes to a temporary file in the same folder, fsyncs it and renames it over the target (a crash
leaves the old file or the new one, never a mix). ``to_json`` turns NaN and infinities into ``null`` (strict parsers
reject the ``NaN`` / ``Infinity`` tokens Python's ``json`` writes by default) and numpy values into Python's.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np


def atomic_write(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` atomically (creating its folder)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data.encode() if isinstance(data, str) else data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def strict(value: Any) -> Any:
    """``value`` with non-finite floats as None and numpy scalars / arrays as Python numbers / lists."""
    if isinstance(value, dict):
        return {str(k): strict(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [strict(v) for v in value]
    if isinstance(value, np.ndarray):
        return strict(value.tolist())
    if isinstance(value, np.generic):
        return strict(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def to_json(value: Any, indent: int | None = 2) -> str:
    """Strict JSON text of ``value`` (see ``strict``)."""
    return json.dumps(strict(value), indent=indent, allow_nan=False)


def check_writable(path: str | Path | None, what: str) -> None:
    """Refuse, before any computation, an output path that cannot be written: a folder, or under a file."""
    from redgraf_env.errors import ConfigurationError

    if path is None:
        return
    path = Path(path)
    if path.is_dir():
        raise ConfigurationError(f"{what} {path} is a folder; give a file name")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ConfigurationError(f"{what} {path}: {parent} is a file, not a folder")
            if not os.access(parent, os.W_OK):
                raise ConfigurationError(f"{what} {path}: {parent} is not writable")
            break


def npz_bytes(**arrays: np.ndarray) -> bytes:
    """An uncompressed .npz of plain arrays (for ``atomic_write``; loaded with ``allow_pickle=False``)."""
    import io

    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def load_npz(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of an .npz, refusing object arrays (nothing in it can run code)."""
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def sha256(path: str | Path) -> str:
    import hashlib

    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


CHECKSUMS = "checksums.json"


def write_checksums(folder: str | Path) -> None:
    """Record the sha256 of every file of ``folder`` in ``folder/checksums.json``."""
    folder = Path(folder)
    sums = {p.name: sha256(p) for p in sorted(folder.iterdir()) if p.is_file() and p.name != CHECKSUMS}
    atomic_write(folder / CHECKSUMS, to_json(sums))


def bad_file(folder: str | Path) -> str | None:
    """The first file of ``folder`` that is missing or differs from ``checksums.json`` (or that file itself when it
    is absent or unreadable); None when everything matches."""
    folder = Path(folder)
    try:
        sums = json.loads((folder / CHECKSUMS).read_text())
    except (OSError, ValueError):
        return CHECKSUMS
    if not isinstance(sums, dict):
        return CHECKSUMS
    for name, digest in sums.items():
        path = folder / name
        if not path.is_file() or sha256(path) != digest:
            return name
    return None
