"""Files and folders that a crash, a second writer or a hostile file cannot corrupt, in strict JSON.

``atomic_write`` writes to a temporary file in the same folder, fsyncs it and renames it over the target (a crash
leaves the old file or the new one, never a mix). ``to_json`` turns NaN and infinities into ``null`` (strict parsers
reject the ``NaN`` / ``Infinity`` tokens Python's ``json`` writes by default) and numpy values into Python's.
``load_npz`` reads plain arrays only. ``writer`` holds a folder for one process (``FolderBusyError`` for a second);
``publish_folder`` / ``settle_folder`` replace a whole folder so that a crash at any point leaves the old or the new
one complete; ``inside`` keeps every path a loader reads within its run folder.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import shutil
import tempfile
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from redgraf_env.errors import ConfigurationError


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


def read_json(path: str | Path, what: str = "file") -> Any:
    """The JSON value in ``path``; a missing, unreadable or malformed file is a ConfigurationError naming it."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ConfigurationError(f"{what} {path} does not exist") from None
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise ConfigurationError(f"{what} {path} is not readable JSON: {str(err).splitlines()[0]}") from None


def check_writable(path: str | Path | None, what: str, folder: bool = False) -> None:
    """Refuse, before any computation, an output path that cannot be written: a file path that is a folder (or a
    ``folder`` path that is a file), one under a file, or one whose nearest existing folder refuses a new entry
    (tried: a probe is created there and removed)."""
    if path is None:
        return
    path = Path(path)
    if folder and path.exists() and not path.is_dir():
        raise ConfigurationError(f"{what} {path} is a file; give a folder")
    if not folder and path.is_dir():
        raise ConfigurationError(f"{what} {path} is a folder; give a file name")
    for parent in (path, *path.parents) if folder else path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ConfigurationError(f"{what} {path}: {parent} is a file, not a folder")
            try:
                os.rmdir(tempfile.mkdtemp(dir=parent, prefix=".redgraf-probe-"))
            except OSError as err:
                raise ConfigurationError(f"{what} {path}: {parent} is not writable ({err.strerror})") from None
            break


def npz_bytes(**arrays: np.ndarray) -> bytes:
    """An uncompressed .npz of plain arrays (for ``atomic_write``; loaded with ``allow_pickle=False``)."""
    import io

    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def load_npz(path: str | Path, what: str = "file") -> dict[str, np.ndarray]:
    """The arrays of an .npz, read whole; object arrays (pickles) are refused, so nothing in it can run code. A
    missing, empty, truncated or non-npz file, or one holding object arrays, is a ConfigurationError naming it."""
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files"):
                raise ValueError("a bare .npy array, not an .npz archive of named arrays")
            return {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise ConfigurationError(f"{what} {path} does not exist") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as err:
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        if "allow_pickle" in reason:
            reason = "it holds object arrays (pickles), which are never loaded"
        raise ConfigurationError(f"{what} {path} is not a readable .npz of plain arrays: {reason}") from None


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
        if Path(name).name != name or path.is_symlink() or not path.is_file() or sha256(path) != digest:
            return name  # a name with a folder in it, or a link, could point outside ``folder``
    return None


def inside(root: str | Path, *parts: str) -> Path:
    """``root/parts...``, refused (ConfigurationError) when it would leave ``root``: a part that is absolute or
    holds "..", or a symbolic link anywhere from ``root`` down (a link could point into another run)."""
    root = Path(root).resolve()
    path = root
    for part in Path(*parts).parts if parts else ():
        if part in ("..", "/") or Path(part).is_absolute():
            raise ConfigurationError(f"{Path(*parts)} is outside the run folder {root}: only its own files are read")
        path = path / part
        if path.is_symlink():
            raise ConfigurationError(f"{path} is a symbolic link: a run folder's files are read only from inside it")
    return path


class FolderBusyError(ConfigurationError):
    """Another live process writes the folder (the message names it and its pid)."""


def _lock_file(folder: Path) -> Path:
    """The lock of ``folder``: a hidden file beside it, so that deleting or replacing the folder keeps the lock."""
    folder = Path(folder).absolute()
    return folder.with_name(f".{folder.name}.lock")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextlib.contextmanager
def writer(folder: str | Path, what: str = "run", shared: bool = False) -> Iterator[str | None]:
    """Hold ``folder`` for this process while the block runs: an exclusive ``flock`` on ``.NAME.lock`` beside it
    (``shared``: a shared one, for cooperating workers of one study), taken before the caller looks at what the folder
    holds. A second holder gets ``FolderBusyError`` naming the holder's pid and command. The kernel drops the lock when its
    process dies, so a lock left by a killed process never blocks; the block receives a note naming such a dead
    holder (None otherwise). The lock file records the holder and is removed on release."""
    path = _lock_file(Path(folder))
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = fcntl.LOCK_SH if shared else fcntl.LOCK_EX
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, mode | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 4096, 0).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise FolderBusyError(
                f"{folder} is being written by {holder}: wait for it, or give another --out"
            ) from None
        try:  # the file may have been released and removed between open and flock: lock the one on disk
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    previous = os.pread(fd, 4096, 0).decode(errors="replace").strip()
    stale = None
    pid = previous.split("pid ", 1)[-1].split()[0] if "pid " in previous else ""
    if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)) and not shared:
        stale = f"the previous writer of {folder} ({previous}) died without releasing it; taking over"
    if not shared:
        import sys

        record = f"{what} pid {os.getpid()} ({' '.join(sys.argv[:3])})"
        os.ftruncate(fd, 0)
        os.pwrite(fd, record.encode(), 0)
    try:
        yield stale
    finally:
        if not shared:
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
        os.close(fd)


def _complete(folder: Path) -> bool:
    return folder.is_dir() and bad_file(folder) is None


def _stage(folder: Path, stage: str) -> Path:
    return folder.with_name(f".{folder.name}.{stage}")


def publish_folder(tmp: Path, folder: Path) -> None:
    """Move the complete folder ``tmp`` (its ``checksums.json`` written last) into place as ``folder``: the old one is
    renamed aside, ``tmp`` renamed in, the old one deleted. A crash at any point leaves a state from which
    ``settle_folder`` restores the old folder or the new one, complete."""
    old = _stage(folder, "old")
    shutil.rmtree(old, ignore_errors=True)
    if folder.exists():
        os.replace(folder, old)
    os.replace(tmp, folder)
    shutil.rmtree(old, ignore_errors=True)


def staging(folder: Path) -> Path:
    """The empty temporary folder in which the next version of ``folder`` is written (``publish_folder``)."""
    tmp = _stage(folder, "tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    return tmp


def settle_folder(folder: Path) -> None:
    """Finish or roll back a ``publish_folder`` that a crash interrupted: a complete new version (``.NAME.tmp``, its
    checksums matching) is moved in; an incomplete one is dropped, and a folder renamed aside (``.NAME.old``) is put
    back where none is in place; then whatever is left aside is deleted. Called before ``folder`` is read."""
    tmp, old = _stage(folder, "tmp"), _stage(folder, "old")
    if tmp.exists():
        if _complete(tmp):
            publish_folder(tmp, folder)
            return
        shutil.rmtree(tmp)
    if old.exists():
        if not folder.exists() and _complete(old):
            os.replace(old, folder)
        else:
            shutil.rmtree(old)
