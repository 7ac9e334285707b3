"""Stale compiled kernels are dropped before any is loaded: on the first kernel's definition (``njit``, which every
kernel module imports from here), not on ``import redgraf_env``.

numba's ``cache=True`` keys a compiled function by the stamp of its own source file only, so a kernel that calls into
another file (``fused.py`` into ``filters.order_stats``) keeps running the old callee after that file is edited, say by
``git pull`` in an editable install. ``drop_stale_kernels`` keeps a digest of every source file that defines kernels
beside the cache; when the digest changes it deletes the package's cached kernels, which numba then recompiles. (A
cache moved elsewhere with ``NUMBA_CACHE_DIR`` is not watched; processes still running old code while the files
change can write old kernels back.)
"""

from __future__ import annotations

import hashlib
import importlib.util
from functools import cache
from pathlib import Path

import numba

STAMP = "kernels.sha256"
"""The digest's file, in the first folder's ``__pycache__``."""


def kernel_digest(folders: list[Path]) -> str:
    """SHA-256 over the names and contents of the ``.py`` files under ``folders`` that define numba kernels."""
    digest = hashlib.sha256()
    for folder in folders:
        for path in sorted(folder.rglob("*.py")):
            text = path.read_bytes()
            if b"@njit" in text:
                digest.update(str(path.relative_to(folder)).encode() + b"\0" + text + b"\0")
    return digest.hexdigest()


def drop_stale_kernels(folders: list[Path]) -> bool:
    """Delete the cached kernels (``__pycache__/*.nbi``, ``*.nbc``) under ``folders`` if their sources' digest differs
    from the recorded one, and record it. Returns whether they were dropped. Best effort: an unreadable or read-only
    install is left as it is."""
    stamp = folders[0] / "__pycache__" / STAMP
    try:
        digest = kernel_digest(folders)
        if stamp.exists() and stamp.read_text() == digest:
            return False
        for folder in folders:
            for cached in [*folder.rglob("__pycache__/*.nbi"), *folder.rglob("__pycache__/*.nbc")]:
                cached.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:
        return False
    return True


def package_folders() -> list[Path]:
    """This package's folder and, where it lives elsewhere (an editable install), ``redgraf_env.agents``'s."""
    here = Path(__file__).parent
    agents = Path(next(iter(importlib.util.find_spec("redgraf_env.agents").submodule_search_locations)))
    return [here] if agents.resolve().is_relative_to(here.resolve()) else [here, agents]


@cache
def _housekeeping() -> bool:
    return drop_stale_kernels(package_folders())


def njit(*args, **kwargs):
    """``numba.njit``, after the package's stale cached kernels are dropped (once per process)."""
    _housekeeping()
    return numba.njit(*args, **kwargs)
