"""Attack policies (installed as ``redgraf_env.agents``): every attack is ``attack(sim, state, rng) -> Messages``.

``make_attack(name, **params)`` builds one by name (``redgraf_env.agents.registry``: this catalogue's and your own,
``register_attack``); ``load(path)`` wraps a trained Stable-Baselines3 policy
behind the same interface (see ``redgraf_env.agents.policy``).
"""

from __future__ import annotations

from redgraf_env.agents.base import Attack
from redgraf_env.agents.formulas import (
    ALIE,
    IPM,
    BoxCorner,
    Dissensus,
    Gaussian,
    Honest,
    Isolation,
    Mimic,
    MinMax,
    MinSum,
    Random,
    SignFlip,
    Stubborn,
    TwoFaced,
)
from redgraf_env.agents.registry import BUILT_IN, PLUGGED, make_attack, register_attack
from redgraf_env.agents.search import CEM, BestFormula, BestKnown, Directional, LineSearch
from redgraf_env.agents.stealth import Coherent, Split, Stealth
from redgraf_env.agents.view import View

ATTACKS: dict[str, type[Attack]] = {
    cls.name: cls
    for cls in (
        Honest,
        Random,
        Stubborn,
        Gaussian,
        SignFlip,
        IPM,
        ALIE,
        Mimic,
        MinMax,
        MinSum,
        Dissensus,
        Isolation,
        TwoFaced,
        Stealth,
        LineSearch,
        CEM,
    )
}


WHITE_BOX = ("whitebox",)
"""Attacks outside ``ATTACKS`` ("all"): the white-box attack (``redgraf_env.agents.whitebox``, torch, about a minute
of search per filter)."""
SELECTORS: dict[str, type[Attack]] = {cls.name: cls for cls in (BestFormula, BestKnown)}
"""Attacks outside ``ATTACKS`` that play, per instance, the strongest of several others there (a residual base for
fresh instances): on a fixed instance they equal one of them, so the attack tables leave them out."""
FOUND: dict[str, type[Attack]] = {BoxCorner.name: BoxCorner}
"""Attacks that a search found, outside the hand-made catalogue ``ATTACKS`` whose strongest is the stress test's
yardstick."""
LESSONS: dict[str, type[Attack]] = {cls.name: cls for cls in (Coherent, Split)}
"""Attacks built from what the exact worst case teaches (``redgraf worstcase`` scores them); outside the stress test's
yardstick until its figures are re-run with them."""
FAMILIES: dict[str, type[Attack]] = {Directional.name: Directional}
"""Parameterised attack families, played with the parameters a search fitted (``cem``'s theta of ``directional``)."""


def _whitebox(**params) -> Attack:
    """The white-box attack, imported on first use (it needs torch)."""
    from redgraf_env.agents.whitebox import WhiteBox

    return WhiteBox(**params)


BUILT_IN.update({**ATTACKS, **SELECTORS, **FOUND, **LESSONS, **FAMILIES, "whitebox": _whitebox})


def load(path, **kwargs) -> Attack:
    """A trained Stable-Baselines3 attacker saved by ``redgraf train`` (a run folder or a model .zip)."""
    from redgraf_env.agents.policy import PolicyAttack

    return PolicyAttack.load(path, **kwargs)


__all__ = [
    "ATTACKS",
    "CEM",
    "FAMILIES",
    "FOUND",
    "LESSONS",
    "PLUGGED",
    "SELECTORS",
    "WHITE_BOX",
    "Attack",
    "BestFormula",
    "BestKnown",
    "BoxCorner",
    "Coherent",
    "Directional",
    "LineSearch",
    "Split",
    "View",
    "load",
    "make_attack",
    "register_attack",
]
