"""The experiments' typed settings, one dataclass per idea: which instance (``InstanceRef``), how an attack is scored
(``Protocol``), a stress test's budget (``Budget``), a training run (``TrainConfig``) and a stress test
(``StressSpec``). The experiments (``train_attacker``, ``stress``, ``frontier``, ``compare``, ``attack``, ``worstcase``, ...) take
them; command-line strings are turned into them at the CLI's edge only (``from_args``, ``with_overrides``).

Names: ``algorithm`` is always the filter (``redgraf_env.algorithms``), ``learner`` the Stable-Baselines3 algorithm
that trains an attacker (recorded as ``algo`` in a run's ``config.yaml``, rl-zoo's key).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from redgraf_env.algorithms import Algorithm
from redgraf_env.errors import ConfigurationError
from redgraf_env.instance import resolve_scenario
from redgraf_env.scenario import Scenario
from redgraf_env.train.config import parse_overrides, scenario_overrides


@dataclass(frozen=True)
class InstanceRef:
    """One instance: the scenario family ``scenario`` drawn from ``seed`` with the scenario ``options``
    (``redgraf_env.scenario.ScenarioSpec``), or the instance file ``instance`` in place of all three.
    ``robustness_check``: "strict" refuses a graph certified less robust than the filter's theorem assumes, "warn"
    (``--allow-weak-graph``) only warns, "off" skips the check (``redgraf_env.checks``)."""

    scenario: str = "paper"
    seed: int = 44
    instance: Path | None = None
    options: Mapping[str, Any] = field(default_factory=dict)
    robustness_check: str = "strict"

    @property
    def name(self) -> str:
        """The scenario's name, or the instance file's stem."""
        return self.scenario if self.instance is None else Path(self.instance).stem

    def resolve(self, algorithm: str | Algorithm | None = None) -> Scenario:
        """The instance (``redgraf_env.instance.resolve_scenario``), checked for ``algorithm`` when given."""
        return resolve_scenario(
            self.scenario, self.seed, self.instance, algorithm, self.robustness_check, **dict(self.options)
        )

    def training_overrides(self) -> dict[str, Any]:
        """The overrides that give a training run's environment these scenario options."""
        return scenario_overrides(dict(self.options))

    @classmethod
    def from_args(cls, args: Any) -> InstanceRef:
        """From a command's parsed arguments (``--scenario``, ``--seed``, ``--instance``, ``--scenario-option``,
        ``--allow-weak-graph``; those a command lacks take their defaults)."""
        return cls(
            scenario=getattr(args, "scenario", cls.scenario),
            seed=getattr(args, "seed", cls.seed),
            instance=getattr(args, "instance", None),
            options=dict(getattr(args, "scenario_options", ())),
            robustness_check=getattr(args, "robustness_check", cls.robustness_check),
        )


@dataclass(frozen=True)
class Protocol:
    """How an attack is scored (``redgraf_env.evaluation.evaluate``): ``episodes`` episodes of ``steps`` steps drawn
    from ``seed``, with averaging ``weights`` "random" (the paper's) or "uniform"."""

    episodes: int = 16
    steps: int = 300
    seed: int = 44
    weights: str = "random"

    @classmethod
    def from_args(cls, args: Any) -> Protocol:
        return cls(args.episodes, args.steps, args.seed, getattr(args, "weights", cls.weights))


@dataclass(frozen=True)
class Budget:
    """A stress test's budget: every attack scored on ``episodes`` x ``steps``, each learned attacker trained for
    ``timesteps``."""

    episodes: int
    steps: int
    timesteps: int


BUDGETS = {
    "quick": Budget(episodes=4, steps=150, timesteps=50_000),
    "standard": Budget(episodes=16, steps=300, timesteps=200_000),
    "full": Budget(episodes=32, steps=500, timesteps=1_000_000),
}


@dataclass(frozen=True)
class TrainConfig:
    """What ``redgraf_env.train.train.train_attacker`` trains: the SB3 ``learner`` (default "ppo") attacking the filter
    ``algorithm`` (default "cwtm") on ``scenario`` (default "paper") drawn from ``instance_seed`` (default 44), or on
    the instance file ``instance``, or on the benchmark ``task`` (which freezes filter, instance and environment), for
    ``timesteps`` (default 100,000) steps over ``n_envs`` networks (``mode``: the batch's kind), seeded by ``seed``
    (default 0). ``config_file``: a YAML file of the learner's settings; ``overrides``: ``{"section.key": value}``,
    applied last. A field left None takes, on ``--resume``, the run's recorded value, else the default."""

    algorithm: str | None = None
    learner: str | None = None
    scenario: str | None = None
    instance_seed: int | None = None
    instance: Path | None = None
    task: str | None = None
    timesteps: int | None = None
    n_envs: int | None = None
    mode: str | None = None
    seed: int | None = None
    config_file: Path | None = None
    overrides: Mapping[str, Any] = field(default_factory=dict)
    robustness_check: str = "strict"

    @classmethod
    def on(cls, where: InstanceRef, **fields: Any) -> TrainConfig:
        """A run on the instance ``where`` (its scenario options become environment overrides, before ``fields``'
        own ``overrides``)."""
        overrides = {**where.training_overrides(), **fields.pop("overrides", {})}
        return cls(
            scenario=where.scenario,
            instance_seed=where.seed,
            instance=where.instance,
            robustness_check=where.robustness_check,
            overrides=overrides,
            **fields,
        )

    def with_overrides(self, items: Sequence[str] | Mapping[str, Any]) -> TrainConfig:
        """A copy with more overrides (``--set`` strings, or a mapping), applied after this one's."""
        more = items if isinstance(items, Mapping) else parse_overrides(items)
        return replace(self, overrides={**self.overrides, **more})


@dataclass(frozen=True)
class StressSpec:
    """A stress test (``redgraf_env.train.stress``): every filter of ``algorithms`` on every scenario of
    ``scenarios`` drawn from ``seed`` with ``scenario_options`` (or on the instance file ``instance`` alone), under
    the ``budget`` (``BUDGETS``), attacks scored from ``seed`` with ``weights``; a learned attacker per training seed
    of ``seeds`` (none when empty), ``training``: overrides of its configuration applied last; ``whitebox`` scores
    the white-box attack too, ``warm_start`` clones it into the learned attackers first."""

    algorithms: tuple[str, ...]
    scenarios: tuple[str, ...] = ("paper", "tight")
    budget: str = "quick"
    seed: int = 44
    seeds: tuple[int, ...] = (0,)
    weights: str = "random"
    whitebox: bool = False
    warm_start: bool = False
    training: Mapping[str, Any] = field(default_factory=dict)
    instance: Path | None = None
    scenario_options: Mapping[str, Any] = field(default_factory=dict)
    robustness_check: str = "strict"

    def __post_init__(self) -> None:
        if self.budget not in BUDGETS:
            raise ConfigurationError(f"budget {self.budget!r} is not one of {sorted(BUDGETS)}")
        names = [ref.name for ref in self.instances()]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ConfigurationError(f"scenarios {repeated} are named more than once: name each once")

    def instances(self) -> tuple[InstanceRef, ...]:
        """The instances it runs on: each scenario, or the instance file alone."""
        names = ("paper",) if self.instance is not None else self.scenarios
        return tuple(
            InstanceRef(name, self.seed, self.instance, self.scenario_options, self.robustness_check) for name in names
        )

    @property
    def plan(self) -> Budget:
        return BUDGETS[self.budget]

    def protocol(self) -> Protocol:
        """How its attacks are scored."""
        return Protocol(self.plan.episodes, self.plan.steps, self.seed, self.weights)
