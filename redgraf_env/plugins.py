"""Your own parts, loaded by module name: a plug-in is a Python module that registers a filter
(``redgraf_env.register_filter``), an attack (``register_attack``) or a scenario (``register_scenario``) when it is
imported. ``redgraf --plugin MODULE`` (any command) and ``load_plugins`` import it; processes the experiments spawn
(the benchmark's workers) import it again, because the module names travel in the environment variable
``PLUGINS_VARIABLE``.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Iterable
from pathlib import Path

from redgraf_env.errors import ConfigurationError

PLUGINS_VARIABLE = "REDGRAF_PLUGINS"
"""Comma-separated module names (or ``.py`` paths) of the plug-ins loaded so far, inherited by child processes."""


def load_plugins(modules: Iterable[str] | None = None) -> list[str]:
    """Import each plug-in (a module name, or the path of a ``.py`` file, whose folder joins ``sys.path``) once and
    remember it in ``PLUGINS_VARIABLE``; without ``modules``, the ones that variable names (a spawned worker's
    start). Returns every plug-in loaded in this process. A module that fails to import is a ConfigurationError
    naming it."""
    known = [m for m in os.environ.get(PLUGINS_VARIABLE, "").split(",") if m]
    wanted = known if modules is None else [*known, *(m for m in modules if m not in known)]
    for module in wanted:
        _import(module)
    os.environ[PLUGINS_VARIABLE] = ",".join(wanted)
    return wanted


def _import(module: str) -> None:
    path = Path(module)
    if path.suffix == ".py":
        if not path.is_file():
            raise ConfigurationError(f"plug-in {module}: no such file")
        folder = str(path.resolve().parent)
        if folder not in sys.path:
            sys.path.insert(0, folder)
        module = path.stem
    try:
        importlib.import_module(module)
    except ImportError as err:
        raise ConfigurationError(f"plug-in {module!r} could not be imported: {err}") from None
