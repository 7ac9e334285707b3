"""The benchmark's named, versioned tasks: every option of the attack game frozen, and the evaluation protocol.

A task id reads ``<FILTER>-<instance>-v<version>``:

- filter: ``DGD`` (the unfiltered control), ``CWTM``, ``SDFD``, ``SDMMFD``, ``RVO`` (``redgraf_env.algorithms``);
- instance: ``paper`` (the paper's Section 6 network, instance seed 44), ``tight`` (the stress test's scenario where R*
  is tightest for SDFD / SDMMFD / RVO, ``redgraf_env.scenario``), ``fresh`` (a generalisation task: every training
  episode plays a fresh ``paper``-recipe instance with a seed in ``TRAIN_SEEDS``; the score is taken on the disjoint
  ``TEST_SEEDS`` instances, which training never sees, as Procgen splits its levels), ``small`` (a 1-D network small
  enough that the exact worst case, ``redgraf_env.worstcase``, is the reference: below).

Every task plays the same game (``redgraf_env.game``): the reward max_i ||x_i - x*|| per step, episodes of ``horizon``
100 agent steps after a 100-step warm start of the paper's random attack, the omniscient observation and random
averaging weights (but the ``small`` tasks, below). The versions differ in what an action is:

- **v1** (learning over a base): residual actions (a push of at most 10% of the receiver's honest range, ``scale``
  0.2) over the strongest formula attack of its training instance (``base_attack``, frozen here): the defaults
  ``redgraf train`` learns with. The zero action already plays that attack, so a v1 score is mostly the base's.
- **v2** (learning from scratch): ``oriented`` actions with ``scale`` 1.2 (mid_r + 0.6 a s range_r per coordinate,
  s pointing away from x*: a = 0 sends the midpoint of the receiver's honest values, uniform actions resemble the
  paper's random attack, a = +1 everywhere is a constant outward push); no base attack inside. Filters CWTM, SDFD,
  SDMMFD, RVO (the unfiltered DGD control is left out: its strongest attacks diverge, far beyond what a bounded push
  can reach, so its score would be 0 for every policy).

The ``small`` tasks (v2 only; CWTM, SDFD, RVO, the filters the exact worst case models) play the worst case's own
task: the ``small`` scenario (K_n, one Byzantine node, d = 1) with the (n, T) of ``SMALL``, episodes of T steps from
x[0] (no warm start), uniform weights, the reward's change per step (``delta``: an episode's return is
max_i |x_i[T] - x*| less its value at x[0]), and the score is max_i |x_i[T] - x*| itself (``steps`` = T, whose last
10% is step T). Their reference (the score's 1) is the exact optimum of every evaluation episode's x[0], the
largest value any attack can reach (``exact_reference``), so a score says what share of the true worst case was
learned, and no attack can score above 1.

What scores 0 (``floor_attacks``): the paper's random attack in v1; in v2 the strongest of the trivial attackers (the
paper's random attack, the zero action and uniformly random actions), so that no policy that learned nothing scores
above 0.

The score (``redgraf_env.train.scoring``) is the steady max_i ||x_i - x*|| of the exact simulator (the mean over the last 10%
of ``steps`` steps) over ``episodes`` networks per evaluation instance and evaluation seed, averaged over them.

The version rule: a change to a task's dynamics, options, reward or protocol is a new version, and the old version
stays in ``TASKS``. The frozen reference scores (``redgraf_env/data/benchmark_reference.json``) record each task's
``fingerprint`` (a hash of its specification); ``tests/test_benchmark.py`` fails when a registered task no longer
matches its recorded fingerprint, i.e. when a task was edited in place instead of versioned.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from typing import Any

from redgraf_env.errors import ConfigurationError

TRAIN_SEEDS = (0, 10_000)
"""The ``fresh`` tasks' training instances: seeds in [0, 10,000)."""
TEST_SEEDS = (10_000, 10_001)
"""The ``fresh`` tasks' test instances (the first seeds from 10,000 whose instance has
the ``paper`` instance's 2 Byzantine nodes and passes every filter's in-degree check)."""
PAPER_SEED = 44
"""The instance seed of the ``paper`` and ``tight`` tasks (the one the README's figures use)."""


@dataclass(frozen=True)
class Task:
    """One benchmark task. ``env`` holds the game's options (``redgraf_env.game.EnvOptions``, all frozen) but for
    the filter, scenario and instance, which are fields of their own."""

    name: str  # "<FILTER>-<instance>"
    version: int
    algorithm: str
    scenario: str
    instance_seed: int  # the training instance (with ``fresh``: only the spaces come from it)
    test_instances: tuple[int, ...]  # the evaluation instances' seeds
    env: tuple[tuple[str, Any], ...]  # sorted (option, value) pairs
    horizon: int = 100
    episodes: int = 16  # evaluation networks per (instance, evaluation seed)
    steps: int = 300  # steps per evaluation episode, from x[0]
    eval_seeds: tuple[int, ...] = (PAPER_SEED,)  # x[0] and the weight streams of the evaluation

    @property
    def id(self) -> str:
        return f"{self.name}-v{self.version}"

    @property
    def gym_id(self) -> str:
        return f"redgraf_env/{self.id}"

    def options(self) -> dict[str, Any]:
        """Keyword arguments of ``EnvOptions`` (and of every view's constructor) for this task."""
        return {
            "algorithm": self.algorithm,
            "scenario": self.scenario,
            "instance_seed": self.instance_seed,
            "horizon": self.horizon,
            **dict(self.env),
        }

    def spec(self) -> dict[str, Any]:
        """The whole specification as plain JSON values."""
        return json.loads(json.dumps(asdict(self)))

    @property
    def fingerprint(self) -> str:
        """sha256 of the specification's canonical JSON: any edit of a task changes it."""
        text = json.dumps(self.spec(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


GAME = {
    "warm_start": 100,
    "reward": "max",
    "action_mode": "residual",
    "scale": 0.2,
    "weights": "random",
    "observation": "omniscient",
    "per_receiver": False,
    "robustness_check": "strict",
}
"""The game options every v1 task shares (the defaults of ``train/configs/*.yaml``)."""

BASES_V1 = {
    ("dgd", "paper"): "dissensus",
    ("cwtm", "paper"): "stealth",
    ("sdfd", "paper"): "stealth",
    ("sdmmfd", "paper"): "mimic",
    ("rvo", "paper"): "min_sum",
    ("dgd", "tight"): "isolation",
    ("cwtm", "tight"): "stealth",
    ("sdfd", "tight"): "mimic",
    ("sdmmfd", "tight"): "mimic",
    ("rvo", "tight"): "stealth",
}
"""The residual's base attack per (filter, instance): the ``RESIDUAL_BASES`` attack with the largest steady
max_i ||x_i - x*|| on the task's training instance under the task's protocol (``redgraf benchmark --calibrate``
prints the ranking it was chosen from); ``fresh`` tasks use the ``paper`` task's."""


GAME_V2 = {**{k: v for k, v in GAME.items() if k != "action_mode"}, "action_mode": "oriented", "scale": 1.2}
"""The game options of the v2 tasks: ``oriented`` actions with scale 1.2, no base attack."""


SMALL = {"cwtm": (5, 4), "sdfd": (5, 2), "rvo": (5, 6)}
"""The ``small`` tasks' network size n and horizon T per filter: the exact optimum of one x[0] solves in about 2 s
(CWTM), 1 s (RVO) and 5-10 s (SDFD; at T = 3 it takes 4-6 minutes) on one core."""
SMALL_SEED = 1
"""The ``small`` tasks' instance (the first ``small`` seed of ``redgraf worstcase``'s results)."""
GAME_SMALL = {**GAME_V2, "warm_start": 0, "weights": "uniform", "delta": True}
"""The game options of the ``small`` tasks: the v2 codec on the worst case's own task (module docstring)."""


def _task(version: int, algorithm: str, instance: str) -> Task:
    fresh, small = instance == "fresh", instance == "small"
    scenario = "paper" if fresh else instance
    env = {**GAME, "base_attack": BASES_V1[algorithm, scenario]} if version == 1 else dict(GAME_V2)
    if fresh:
        env.update(fresh_instances=True, instance_seeds=TRAIN_SEEDS)
    if small:
        n, horizon = SMALL[algorithm]
        env = {**GAME_SMALL, "scenario_options": {"n": n}}
    seed = SMALL_SEED if small else PAPER_SEED
    return Task(
        name=f"{algorithm.upper()}-{instance}",
        version=version,
        algorithm=algorithm,
        scenario=scenario,
        instance_seed=seed,
        test_instances=TEST_SEEDS if fresh else (seed,),
        env=tuple(sorted(env.items())),
        **({"horizon": horizon, "steps": horizon} if small else {}),
    )


FILTERS = ("dgd", "cwtm", "sdfd", "sdmmfd", "rvo")
FILTERS_V2 = ("cwtm", "sdfd", "sdmmfd", "rvo")
INSTANCES = ("paper", "tight", "fresh")
TASKS: dict[str, Task] = {
    t.id: t
    for t in (
        *(_task(1, a, i) for i in INSTANCES for a in FILTERS),
        *(_task(2, a, i) for i in INSTANCES for a in FILTERS_V2),
        *(_task(2, a, "small") for a in SMALL),
    )
}
"""Every registered task by id, old versions included."""

TRIVIAL = ("random", "zero_action", "random_action")
"""The attackers that learned nothing: the paper's random attack, the zero action (``ConstantAction``) and uniformly
random actions (``UniformAction``) in the task's codec."""


def exact_reference(task: Task) -> bool:
    """Whether ``task``'s reference is the exact optimum of each evaluation episode (the ``small`` tasks) rather than
    the strongest known attack."""
    return task.scenario == "small"


def floor_attacks(task: Task) -> tuple[str, ...]:
    """What scores 0 on ``task`` (the strongest of them): the paper's random attack in v1, every ``TRIVIAL``
    attacker from v2 on (module docstring)."""
    return ("random",) if task.version == 1 else TRIVIAL


def latest() -> list[str]:
    """The newest version of every task name, in registry order."""
    newest: dict[str, Task] = {}
    for task in TASKS.values():
        if task.name not in newest or task.version > newest[task.name].version:
            newest[task.name] = task
    return [t.id for t in newest.values()]


def get_task(task: str | Task) -> Task:
    """A task by id (``SDMMFD-paper-v1``, also with the ``redgraf_env/`` prefix), or the task itself."""
    if isinstance(task, Task):
        return task
    key = task.removeprefix("redgraf_env/")
    if key not in TASKS:
        raise ConfigurationError(f"unknown task {task!r}; registered tasks are {list(TASKS)}")
    return TASKS[key]


def select(patterns: list[str]) -> list[str]:
    """Task ids matching each pattern: an id, a name without version (its newest version), a glob over the newest
    versions' names (``*-paper``, ``SDFD-*``) or, ending in a version, over every id (``*-v2``: the v2 tasks); ``all``
    is every newest version."""
    import fnmatch
    import re

    out: list[str] = []
    for pattern in patterns:
        if pattern == "all":
            found = latest()
        elif pattern in TASKS:
            found = [pattern]
        elif re.search(r"-v[0-9*?\[\]]+$", pattern):
            found = [t for t in TASKS if fnmatch.fnmatchcase(t, pattern)]
        else:
            found = [t for t in latest() if fnmatch.fnmatchcase(t.rsplit("-v", 1)[0], pattern)]
        if not found:
            raise ConfigurationError(f"no task matches {pattern!r}; registered tasks are {list(TASKS)}")
        out += [t for t in found if t not in out]
    return out
