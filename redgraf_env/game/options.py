"""Every option of the game (``EnvOptions``) and the constants the options name; the module docstring of
``redgraf_env.game`` says what each does."""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from redgraf_env.algorithms import get_algorithm
from redgraf_env.checks import ROBUSTNESS_CHECKS
from redgraf_env.errors import ConfigurationError
from redgraf_env.scenario import ScenarioSpec, get_scenario
from redgraf_env.simulator import (
    Messages,
    Simulator,
    State,
)
from redgraf_env.tasks import get_task

REWARDS = ("mean", "max", "max_xc", "centroid", "gap")


OBSERVATIONS = ("omniscient", "local")


ACTION_MODES = ("oriented", "box", "quantile", "rank", "absolute", "residual")


DEAD_ZONE = 0.2
"""``residual`` actions with |a| <= DEAD_ZONE send the base attack's message unchanged (the rest is rescaled to
[0, 1]): the base attacks sit on a filter's cut, where any outward push is trimmed, so an untrained policy's small
outputs and exploration noise must not move them."""


BaseAttack = Callable[[Simulator, State, "np.random.Generator | None"], Messages]
"""An attack as the game sees it (``redgraf_env.agents``'s are): ``attack(sim, state, rng) -> Messages``."""


WEIGHTS = ("random", "uniform")


INFO_KEYS = ("dist", "gap", "max_dist", "max_dist_xc", "ratio_R", "diameter", "rejected", "clipped")


DEFAULT_INFOS = ("dist", "max_dist", "max_dist_xc", "ratio_R", "rejected")


OBS_LIMIT = 1e6
"""Observations are clipped to +-OBS_LIMIT (units of r*), so the observation space is finite."""


MAX_ENV_ELEMENTS = 2**28
"""Largest n_envs * N * (N - 1) * d message array a game allocates per channel (about 2 GB of float64)."""


@dataclass(frozen=True)
class EnvOptions:
    """Every option of the game and its views (the module docstring says what each does); validated on creation."""

    algorithm: str = "cwtm"
    scenario: str = "paper"
    scenario_options: dict[str, Any] = field(default_factory=dict)
    instance_seed: int = 44
    instance: str | None = None
    fresh_instances: bool = False
    instance_seeds: tuple[int, int] | None = None  # fresh instances' seeds in [lo, hi) (default: any 31-bit seed)
    weights: str = "random"
    horizon: int = 100
    warm_start: int = 100
    action_mode: str = "oriented"
    base_attack: str = "stealth"
    base_params: dict[str, Any] = field(default_factory=dict)  # the base attack's parameters (``make_attack``)
    per_receiver: bool = False
    scale: float = 1.2
    radius: float = 5.0
    reward: str = "mean"
    delta: bool = False
    observation: str = "omniscient"
    infos: tuple[str, ...] = DEFAULT_INFOS
    robustness_check: str = "strict"

    def __post_init__(self) -> None:
        get_algorithm(self.algorithm)
        get_scenario(self.scenario)
        if not isinstance(self.base_attack, str) or not self.base_attack:
            raise ConfigurationError(f"option base_attack={self.base_attack!r} must name an attack")
        for name, allowed in (
            ("weights", WEIGHTS),
            ("action_mode", ACTION_MODES),
            ("reward", REWARDS),
            ("observation", OBSERVATIONS),
            ("robustness_check", ROBUSTNESS_CHECKS),
        ):
            if getattr(self, name) not in allowed:
                raise ConfigurationError(f"option {name}={getattr(self, name)!r} is not one of {allowed}")
        for name in ("fresh_instances", "per_receiver", "delta"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise ConfigurationError(f"option {name}={getattr(self, name)!r} must be True or False")
        for name, low in (("horizon", 1), ("warm_start", 0), ("instance_seed", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low:
                raise ConfigurationError(f"option {name}={value!r} must be an integer >= {low}")
        for name in ("scale", "radius"):
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, numbers.Real)
                or not (math.isfinite(value) and value > 0)
            ):
                raise ConfigurationError(f"option {name}={value!r} must be a finite number > 0")
        if not isinstance(self.base_params, dict):
            raise ConfigurationError(f"option base_params must be a dict, got {self.base_params!r}")
        if not isinstance(self.scenario_options, dict):
            raise ConfigurationError(f"option scenario_options must be a dict, got {self.scenario_options!r}")
        known = {f.name for f in fields(ScenarioSpec)} - {"name"}
        unknown = sorted(set(self.scenario_options) - known)
        if unknown:
            raise ConfigurationError(f"unknown scenario_options {unknown}; valid ones are {sorted(known)}")
        if self.instance_seeds is not None:
            seeds = tuple(self.instance_seeds)
            if (
                len(seeds) != 2
                or not all(isinstance(v, numbers.Integral) for v in seeds)
                or not 0 <= seeds[0] < seeds[1]
            ):
                raise ConfigurationError(
                    f"option instance_seeds={self.instance_seeds!r} must be [lo, hi) with 0 <= lo < hi"
                )
            if not self.fresh_instances:
                raise ConfigurationError(
                    "option instance_seeds sets where fresh instances come from: it needs fresh_instances"
                )
            object.__setattr__(self, "instance_seeds", (int(seeds[0]), int(seeds[1])))
        infos = tuple(self.infos)
        bad = [k for k in infos if k not in INFO_KEYS]
        if bad:
            raise ConfigurationError(f"option infos names unknown metrics {bad}; choose from {INFO_KEYS}")
        object.__setattr__(self, "infos", infos)
        if self.instance is not None:
            if self.fresh_instances or self.scenario_options:
                raise ConfigurationError(
                    "an instance file fixes the instance: it cannot be combined with fresh_instances or scenario_options"
                )
            object.__setattr__(self, "instance", str(self.instance))

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> EnvOptions:
        """The options of a ``redgraf train`` configuration: its ``env`` section with its algorithm, scenario and
        instance seed."""
        top = {k: config[k] for k in ("algorithm", "scenario", "instance_seed") if k in config}
        return cls.from_dict({**top, **(config.get("env") or {})})

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> EnvOptions:
        """Options from a mapping (a YAML config); unknown names are a ConfigurationError naming them."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ConfigurationError(f"unknown environment options {unknown}; valid ones are {sorted(known)}")
        values = dict(values)
        if "infos" in values:
            values["infos"] = tuple(values["infos"])
        return cls(**values)


def resolve_options(task: str | None = None, **options: Any) -> EnvOptions:
    """A view's options: a benchmark task's frozen ones (``redgraf_env.tasks``; any option beside the task is refused,
    naming it and the task), else the given ones (unknown names refused)."""
    if task is not None:
        frozen = get_task(task)
        if options:
            raise ConfigurationError(
                f"task {frozen.id} freezes every option; {sorted(options)} would make it another task: drop them, or "
                "give the options without a task"
            )
        options = frozen.options()
    return EnvOptions.from_dict(options)
