"""Attacks by name: the catalogue's (``redgraf_env.agents`` fills ``BUILT_IN`` when it is imported) and your own
(``register_attack``), built with ``make_attack``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from redgraf_env.errors import ConfigurationError

BUILT_IN: dict[str, Callable[..., Any]] = {}
"""Every attack of the catalogue by name (``ATTACKS``, ``SELECTORS``, ``FOUND``, ``LESSONS``, ``FAMILIES``, the
white-box attack): its class, or a factory."""
RESIDUAL_BASES = ("stealth", "mimic", "min_max", "min_sum", "alie", "ipm", "sign_flip", "dissensus", "isolation")
"""The hand-made attacks a ``residual`` action refines: deterministic and stateless."""
FOUND_BASES = ("box_corner", "directional")
"""``base_attack``s that a search found, deterministic and stateless like ``RESIDUAL_BASES``: ``box_corner`` (the
white-box search's corner, ``redgraf_env.agents.FOUND``) and ``directional`` with ``base_params`` {theta: [a, c, z]},
the family ``cem`` searches (``redgraf stress`` passes the theta its ``cem`` fitted)."""
LESSON_BASES = ("coherent", "split")
"""``base_attack``s from what the exact worst case teaches (``redgraf_env.agents.LESSONS``), with ``base_params``
{replan: true, horizon: h, objective}: the pattern chosen again at every step by a lookahead of h steps, which makes
them stateless (each step then also runs h simulator steps on a batch P times the run's, P = 2^d (2n + 1) patterns
for ``split`` on SDFD / SDMMFD, 2^d (n + 1) elsewhere)."""
SELECTED_BASES = ("best_formula", "best_known")
"""``base_attack``s besides ``RESIDUAL_BASES``, for ``fresh_instances``, where no single one is the strongest
everywhere: per network, the one of them strongest on its instance (``redgraf_env.agents.BestFormula``), or the
strongest of them, ``box_corner`` and a ``cem`` search there (``BestKnown``)."""
BASES = (*RESIDUAL_BASES, *FOUND_BASES, *LESSON_BASES, *SELECTED_BASES)
"""Every ``base_attack`` a ``residual`` codec can refine."""
PLUGGED: dict[str, Callable[..., Any]] = {}
"""The attacks registered with ``register_attack``: "all" (``redgraf attack``, ``compare``, ``stress``) includes
them beside the hand-made catalogue."""


def register_attack(factory: Callable[..., Any], name: str | None = None, exist_ok: bool = False):
    """Make your own attack known by name everywhere an attack is named (``make_attack``, ``--attack``, "all",
    ``redgraf stress``; ``--plugin`` on the command line). ``factory(**params)`` builds it (a class with a ``name``
    attribute, typically a subclass of ``redgraf_env.agents.Attack``); the attack is ``attack(sim, state, rng) ->
    Messages``. A name already taken is refused; ``exist_ok`` accepts the same factory again. Returns ``factory``, so
    that it can decorate a class."""
    name = getattr(factory, "name", None) if name is None else name
    if not isinstance(name, str) or not name or name == "all" or "," in name or name.startswith("run:"):
        raise ConfigurationError(f"an attack needs a name (not 'all', no ',' and no 'run:' prefix), got {name!r}")
    known = BUILT_IN.get(name) or PLUGGED.get(name)
    if known is not None and not (exist_ok and known is factory):
        raise ConfigurationError(f"an attack named {name!r} is already registered; give yours another name")
    if not callable(factory):
        raise ConfigurationError(f"register_attack takes a class or a factory, got {factory!r}")
    PLUGGED[name] = factory
    return factory


def make_attack(name: str, **params):
    """A fresh attack by name (the catalogue's or a registered one), with its parameters overridden by ``params``."""
    factory = BUILT_IN.get(name) or PLUGGED.get(name)
    if factory is None:
        raise ConfigurationError(f"unknown attack {name!r}; choose one of {sorted([*BUILT_IN, *PLUGGED])}")
    return factory(**params)
