"""The one check of an (instance, algorithm) pair that every entry point runs: the filter's in-degree condition and the
robustness the theory assumes (Theorem 'thm: contraction').

``robustness_check``: "strict" (a graph certified too weak is a ConfigurationError naming the condition and the
certificate), "warn" (a RobustnessWarning instead: the ``--allow-weak-graph`` flag of every command) or "off" (no
robustness check; the in-degree condition, without which a filter is undefined, is always checked).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from redgraf_env.algorithms import get_algorithm
from redgraf_env.errors import ConfigurationError
from redgraf_env.robustness import Robustness, check_robustness

if TYPE_CHECKING:
    from redgraf_env.scenario import Scenario

ROBUSTNESS_CHECKS = ("strict", "warn", "off")


def check_setup(
    scenario: Scenario, algorithm: str, robustness_check: str = "strict", time_limit: float = 60.0
) -> Robustness | None:
    """Raise (or warn) when ``algorithm`` cannot run on ``scenario`` as the paper assumes; returns the certified
    robustness (None when not checked, or for DGD, which assumes nothing)."""
    if robustness_check not in ROBUSTNESS_CHECKS:
        raise ConfigurationError(f"robustness_check must be one of {ROBUSTNESS_CHECKS}, got {robustness_check!r}")
    get_algorithm(algorithm).check(scenario)
    if robustness_check == "off":
        return None
    return check_robustness(
        scenario.graph, algorithm, scenario.d, scenario.F, time_limit, strict=robustness_check == "strict"
    )
