"""mkdocs hook: the import tree that the API reference reads. ``pyproject.toml`` installs ``agents/`` and ``train/``
as ``redgraf_env.agents`` and ``redgraf_env.train``, which mkdocstrings' static reader cannot follow, so the build
first copies the sources as they are imported into ``.docs-api/redgraf_env`` (git-ignored). It does so on startup,
before any plugin reads its configuration: mkdocstrings drops a ``paths`` entry that does not exist yet."""

from __future__ import annotations

import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TREE = ROOT / ".docs-api" / "redgraf_env"


def on_startup(command, dirty):
    shutil.rmtree(TREE, ignore_errors=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(ROOT / "redgraf_env", TREE, ignore=ignore)
    for name in ("agents", "train"):
        shutil.copytree(ROOT / name, TREE / name, ignore=ignore)
