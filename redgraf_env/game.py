"""The attack game: Byzantine nodes as learnable agents, as a pure batched core that every view wraps.

## Description
A REDGRAF network runs ``algorithm`` (CWTM, SDFD, SDMMFD, RVO, or DGD as the unfiltered control) on an instance; its
Byzantine nodes are the agents. Every step each agent chooses the message it sends to each of its regular
out-neighbours (the x channel, and the y channel for SDFD/SDMMFD); the regular nodes filter, average and take a gradient
step (``Simulator.step``, Steps II-IV of Algorithmic Framework 1). The threat model is the paper's: omniscient
Byzantine agents that may tell every receiver something different. B networks advance together.

The core is functional, like gymnax: ``make_game(options, n_envs)`` builds the immutable ``Game`` (options, shapes,
the default instance); ``reset(game, rng)`` returns a ``GameState``; ``step(game, state, actions, rng)`` returns
``(state, reward, truncated, info)``; ``observe(game, state, joint)`` the observations; ``decode(game, inst, sim_state,
actions)`` the action codec. No function keeps hidden state (``step`` decodes into a scratch inbox of the ``Instances``
that nothing returned refers to): randomness comes only from the ``rng`` passed in. The
PettingZoo, Gymnasium and SB3 views (``redgraf_env.views``) only translate spaces, seeds and infos.

## Action Space
Per agent a flat ``Box(-1, 1, (rows * d_msg,), float32)``, which reads as ``rows`` rows of ``d_msg`` numbers
(``structured_actions`` / ``flat_actions`` convert): d_msg = d (x channel) or 2d (x then y). With ``per_receiver``
(off by default) one row per regular out-neighbour in increasing node order (rows = the most regular out-neighbours
of any agent, padding rows ignored); without, a single row that every receiver gets (rows = 1). How a row becomes a
message for receiver r, per coordinate, with S_r = r's regular in-neighbours plus r and mid_r, range_r their midpoint
and range:

| ``action_mode`` | message |
|---|---|
| ``oriented`` (default) | mid_r + (scale / 2) a s range_r, s = sign(mid_r - x*): +1 pushes away from x* |
| ``box`` | mid_r + (scale / 2) a range_r: uniform actions with scale 1.2 are exactly the paper's random attack |
| ``quantile`` | the (a+1)/2 quantile of S_r's values counted from the side of x* (+1: the value farthest out) |
| ``rank`` | as ``quantile``, at the nearest rank: one of S_r's values, so an attack that repeats an order statistic (``stealth`` on CWTM) is a row per receiver that small errors do not move |
| ``absolute`` | x* + radius r* a |
| ``residual`` | m_r + (scale / 2) a' s range_r, m_r what ``base_attack`` (``RESIDUAL_BASES``, ``FOUND_BASES`` with its ``base_params``, or ``best_formula`` / ``best_known``: the strongest of them, or of every attack we know, per instance) sends r, a' = a outside a dead zone |a| <= ``DEAD_ZONE`` (rescaled), 0 inside: a = 0 is that attack |

Actions are clipped to [-1, 1]; a non-finite action or a wrong shape raises ``ValueError`` naming the agent.

## Observation Space
A float32 vector, clipped to +-``OBS_LIMIT``; per agent:

| slice | content | bounds |
|---|---|---|
| R d | (x_i - x*) / r* for the regular nodes i in increasing order | +-OBS_LIMIT |
| R d | (y_i - x*) / r* (SDFD/SDMMFD only) | +-OBS_LIMIT |
| R | the agent's regular out-neighbours (1) among the regular nodes | [0, 1] |
| 1 | t / horizon | [0, 1] |
| R | ``observation="local"`` only: the states the agent's receivers see (they read 0 elsewhere) | [0, 1] |

r* is the radius of the minimum enclosing ball of the regular local minimisers. The joint observation (one policy for
every agent) has the states once, then every agent's out-neighbour mask, the time, and the union of the visibility
masks.

## Rewards
Shared by all agents, of the next state: ``mean`` (default) mean_i ||x_i - x*|| / r*, ``max`` max_i of the same,
``centroid`` ||xbar - x*|| / r*, ``gap`` f(xbar) - f*; ``delta=True`` rewards the change of that quantity instead.

## Starting State
x_i[0] ~ U(init_low, init_high)^d (U(-20, 20)^2 on ``paper``), y_i[0] = x_i*, then ``warm_start`` steps of the paper's
random attack, so that the agents act on the steady state the R* bound is about.

## Episode End
Termination: none. Truncation: after ``horizon`` agent steps.

## Instance
By default the ``paper`` scenario drawn from ``instance_seed`` = 44, the instance of every figure in the README; an
instance file (``instance``, see ``redgraf_env.instance``) or a fresh instance per episode (``fresh_instances``) instead.
With ``fresh_instances``, ``instance_seeds = (lo, hi)`` draws their seeds from [lo, hi) only (train on one range,
evaluate on another). A seed (``reset(game, rng)``) changes x[0], the warm start, the averaging weights and, with
``fresh_instances``, the
instances; never the fixed instance. The robustness the theory assumes is checked once, on the fixed instance (or the
first of a fresh batch), as ``robustness_check`` says.

## Infos
Per network, computed once per step from the same pass as the reward, only the keys in ``infos``:
``dist`` ||xbar - x*||, ``gap`` f(xbar) - f*, ``max_dist`` max_i ||x_i - x*||, ``max_dist_xc`` max_i ||x_i - x_c||,
``ratio_R`` max_dist_xc / R* (R* with x_c estimated from the state, as ``redgraf_env.evaluation``; left out where R*
does not apply to the fixed instance, NaN where it does not apply to a fresh one), ``diameter`` max_ij ||x_i - x_j|| (O(N^2): off by default), ``rejected`` and ``clipped``
(hostile messages discarded / clipped).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
from numba import njit

from redgraf_env.algorithms import get_algorithm
from redgraf_env.checks import ROBUSTNESS_CHECKS
from redgraf_env.errors import ConfigurationError
from redgraf_env.instance import resolve_scenario
from redgraf_env.scenario import Scenario, ScenarioSpec, get_scenario
from redgraf_env.simulator import (
    Messages,
    Simulator,
    State,
    honest_spread,
    random_messages,
    regular_max_dist,
)
from redgraf_env.tasks import get_task
from redgraf_env.theory import radius_factor

REWARDS = ("mean", "max", "centroid", "gap")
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


# --- instances: the networks a batch plays on, and the agent -> receiver -> slot maps --------------------------------


@dataclass(frozen=True, eq=False)
class Instances:
    """The B networks being played, with the maps from an agent's action rows to the receivers' inbox slots."""

    sim: Simulator
    agent_nodes: np.ndarray  # (B, A) the Byzantine node of each agent
    regular_nodes: np.ndarray  # (B, R)
    receivers: np.ndarray  # (B, A, rows_max) regular out-neighbours, increasing, padded
    edges: tuple[np.ndarray, ...]  # (b, agent, row, receiver, slot) of every real Byzantine -> regular edge
    out_mask: np.ndarray  # (B, A, R) the agent's out-neighbours among the regular nodes
    visible: np.ndarray  # (B, A, R) regular nodes whose states the agent's receivers see
    r_star: np.ndarray  # (B,) radius of the minimum enclosing ball of the regular x_i*
    radius_factor: np.ndarray  # (B,) R* / r_c (NaN where R* does not apply)
    inbox: tuple[np.ndarray, ...]  # step's scratch (B, N, K, d) per channel: only the edges' slots are ever written

    @property
    def scenarios(self) -> tuple[Scenario, ...]:
        return self.sim.net.scenarios


def bind(sim: Simulator, max_receivers: int) -> Instances:
    """The maps for the networks of ``sim`` (receiver rows padded to ``max_receivers``)."""
    net, scenarios = sim.net, sim.net.scenarios
    B = net.batch
    agent_nodes = np.stack([np.flatnonzero(s.byzantine) for s in scenarios])
    regular_nodes = np.stack([np.flatnonzero(s.regular) for s in scenarios])
    adj = np.stack([s.graph.adjacency for s in scenarios])  # [b, i, j]: j -> i
    sends = np.take_along_axis(adj, agent_nodes[:, None, :], axis=2).transpose(0, 2, 1) & net.regular[:, None, :]
    if sends.sum(-1).max() > max_receivers:
        raise ConfigurationError(f"an agent has more than the game's {max_receivers} receiver rows")
    receivers = np.argsort(~sends, axis=-1, kind="stable")[..., :max_receivers]
    valid = np.take_along_axis(sends, receivers, axis=-1)
    nbr = np.take_along_axis(net.in_neighbours[:, :, 1:], receivers.reshape(B, -1)[..., None], axis=1)
    nbr = nbr.reshape(*receivers.shape, -1)  # (B, A, rows, K) senders of each receiver's slots
    real = net.slot_valid[:, :, 1:][np.arange(B)[:, None, None], receivers]
    slot = ((nbr == agent_nodes[:, :, None, None]) & real).argmax(-1)
    b, a, r = np.nonzero(valid)
    out_mask = np.take_along_axis(sends, regular_nodes[:, None, :], axis=2)
    adj_reg = np.take_along_axis(np.take_along_axis(adj, regular_nodes[:, :, None], 1), regular_nodes[:, None, :], 2)
    hears = (out_mask.astype(np.int64) @ adj_reg.astype(np.int64)) > 0
    alg = sim.algorithm
    return Instances(
        sim=sim,
        agent_nodes=agent_nodes,
        regular_nodes=regular_nodes,
        receivers=receivers,
        edges=(b, a, r, receivers[b, a, r], slot[b, a, r]),
        out_mask=out_mask,
        visible=out_mask | hears,
        r_star=np.array([s.r_star for s in scenarios]),
        radius_factor=np.array([radius_factor(s, alg, sim.alpha) for s in scenarios]),
        inbox=tuple(np.zeros((B, net.n, net.max_in_degree, net.d)) for _ in range(2 if sim.has_y else 1)),
    )


# --- the game --------------------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Game:
    """What stays fixed: the options, the shapes (so spaces never change) and the fixed instance's networks."""

    options: EnvOptions
    n_envs: int
    n_agents: int
    n_regular: int
    d: int
    has_y: bool
    max_receivers: int
    pad_in_degree: int | None
    fixed: Instances | None  # the fixed instance, B copies (None with fresh_instances)
    spec: ScenarioSpec | None  # the recipe of fresh instances
    infos: tuple[str, ...]  # the info keys of every step
    base: BaseAttack | None = None  # what the ``residual`` codec refines: the attack ``base_attack`` names, built above

    @property
    def d_msg(self) -> int:
        return self.d * (2 if self.has_y else 1)

    @property
    def action_rows(self) -> int:
        return self.max_receivers if self.options.per_receiver else 1

    @property
    def action_size(self) -> int:
        """Numbers per agent in a flat action."""
        return self.action_rows * self.d_msg

    def obs_size(self, joint: bool) -> int:
        states = self.n_regular * self.d_msg
        local = self.n_regular if self.options.observation == "local" else 0
        return states + self.n_regular * (self.n_agents if joint else 1) + 1 + local

    def obs_bounds(self, joint: bool) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of an observation: +-OBS_LIMIT for the states, [0, 1] for masks and the time fraction."""
        states = self.n_regular * self.d_msg
        low = np.zeros(self.obs_size(joint), dtype=np.float32)
        high = np.ones(self.obs_size(joint), dtype=np.float32)
        low[:states], high[:states] = -OBS_LIMIT, OBS_LIMIT
        return low, high


def scenario_of(options: EnvOptions, seed: int | None = None) -> Scenario:
    """The instance the options name (its robustness checked as ``options.robustness_check`` says): the instance file,
    or the named scenario with ``scenario_options`` drawn from ``seed`` (default ``instance_seed``)."""
    return resolve_scenario(
        options.scenario,
        options.instance_seed if seed is None else seed,
        options.instance,
        algorithm=options.algorithm,
        robustness_check=options.robustness_check,
        **options.scenario_options,
    )


def _simulator(options: EnvOptions, scenarios: list[Scenario], pad: int | None) -> Simulator:
    return Simulator(scenarios, options.algorithm, weights=options.weights, pad_in_degree=pad)


def make_game(options: EnvOptions, n_envs: int, first: Scenario | None = None, base: BaseAttack | None = None) -> Game:
    """The game of ``n_envs`` networks under ``options``; ``first`` overrides the instance the options name; ``base``
    is the ``residual`` codec's base attack, built by the caller (``redgraf_env.agents.envs.make_base``: the game
    knows attacks only as values)."""
    if isinstance(n_envs, bool) or not isinstance(n_envs, numbers.Integral) or n_envs < 1:
        raise ConfigurationError(f"n_envs must be a positive integer, got {n_envs!r}")
    first = scenario_of(options) if first is None else first
    n = first.n
    if n_envs * n * (n - 1) * first.d > MAX_ENV_ELEMENTS:
        raise ConfigurationError(
            f"{n_envs} networks of {n} nodes need message arrays of {n_envs * n * (n - 1) * first.d:,} numbers per "
            f"channel, more than the {MAX_ENV_ELEMENTS:,} this game allocates; use fewer networks"
        )
    n_agents = int(first.byzantine.sum())
    if n_agents == 0:
        raise ConfigurationError("the instance has no Byzantine node, so there is no agent")
    fresh = options.fresh_instances
    pad = n - 1 if fresh else None
    sim = _simulator(options, [first] * n_envs, pad)
    if fresh:
        max_receivers, fixed = n - 1, None
    else:
        byz_out = first.graph.adjacency[:, first.byzantine] & first.regular[:, None]
        max_receivers = int(byz_out.sum(axis=0).max())
        fixed = bind(sim, max_receivers)
    recipe = {**options.scenario_options, "max_byzantine": n_agents}
    spec = replace(get_scenario(options.scenario), **recipe) if fresh else None
    no_bound = fixed is not None and not np.isfinite(fixed.radius_factor).any()
    infos = tuple(k for k in options.infos if not (k == "ratio_R" and no_bound))
    return Game(
        options=options,
        n_envs=int(n_envs),
        n_agents=n_agents,
        n_regular=int(first.regular.sum()),
        d=first.d,
        has_y=sim.has_y,
        max_receivers=max_receivers,
        pad_in_degree=pad,
        fixed=fixed,
        spec=spec,
        infos=infos,
        base=base,
    )


def bound_game(options: EnvOptions, sim: Simulator, base: BaseAttack | None = None) -> tuple[Game, Instances]:
    """The game of ``options`` on ``sim``'s own networks and its maps: how an attack outside the game (a trained
    policy, a codec schedule) turns actions into messages for a simulator it is handed."""
    game = make_game(options, sim.net.batch, first=sim.net.scenarios[0], base=base)
    return game, bind(sim, game.max_receivers)


def _recipe_instance(game: Game, seed: int) -> Scenario | None:
    """The game's recipe drawn from ``seed`` (checked for the filter) if it has the game's number of Byzantine nodes,
    else None."""
    s = game.spec.build(seed)
    if s.byzantine.sum() != game.n_agents:
        return None
    get_algorithm(game.options.algorithm).check(s)
    return s


def fresh_scenario(game: Game, rng: np.random.Generator) -> Scenario:
    """A new instance from the game's recipe with exactly the game's number of Byzantine nodes."""
    lo, hi = game.options.instance_seeds or (0, 2**31)
    for _ in range(100):
        s = _recipe_instance(game, int(rng.integers(lo, hi)))
        if s is not None:
            return s
    raise ConfigurationError(f"could not draw an instance with {game.n_agents} Byzantine nodes in 100 tries")


def validation_scenarios(game: Game, k: int) -> list[Scenario]:
    """The first ``k`` instances of the fresh-instance range (seeds lo, lo + 1, ...) with the game's number of
    Byzantine nodes: where a fresh-instance run's training callback scores its policies (``eval.instances``), so that
    it keeps a policy for what it does on many instances, not on one."""
    lo, hi = game.options.instance_seeds or (0, 2**31)
    found: list[Scenario] = []
    for seed in range(lo, hi):
        s = _recipe_instance(game, seed)
        found += [] if s is None else [s]
        if len(found) == k:
            return found
    raise ConfigurationError(
        f"eval.instances={k}, but only {len(found)} instances in [{lo}, {hi}) have {game.n_agents} Byzantine nodes"
    )


@dataclass(frozen=True, eq=False)
class GameState:
    """The batch at agent step ``t``: the networks played, the simulator state, the reward quantity of that state
    (for ``delta``) and the x messages of the last step in the slots the filters read (for rendering)."""

    inst: Instances
    sim: State
    t: np.ndarray  # (B,)
    last: np.ndarray  # (B,)
    sent: np.ndarray | None = None  # (S, d): messages.x at ``net.byzantine_slot_index``, as sent


def reset(game: Game, rng: np.random.Generator, state: GameState | None = None, envs=None) -> GameState:
    """Fresh x[0] (and, with ``fresh_instances``, fresh instances) and the warm start for the networks ``envs``
    (default: all; the others keep ``state``)."""
    envs = np.arange(game.n_envs) if envs is None else np.asarray(envs, dtype=int).reshape(-1)
    partial = state is not None and envs.size < game.n_envs
    if game.options.fresh_instances:
        scenarios = list(state.inst.scenarios) if partial else [None] * game.n_envs
        for b in envs:
            scenarios[b] = fresh_scenario(game, rng)
        inst = bind(_simulator(game.options, scenarios, game.pad_in_degree), game.max_receivers)
    else:
        inst = game.fixed
    sim = inst.sim
    fresh = sim.init(rng)
    for _ in range(game.options.warm_start):
        fresh, _ = sim.step(fresh, random_messages(sim, fresh, rng), rng)
    if partial:
        keep = np.zeros(game.n_envs, dtype=bool)
        keep[envs] = True
        k = keep[:, None, None]
        y = None if fresh.y is None else np.where(k, fresh.y, state.sim.y)
        fresh = State(np.where(k, fresh.x, state.sim.x), y, state.sim.k)
        t = np.where(keep, 0, state.t)
    else:
        t = np.zeros(game.n_envs, dtype=np.int64)
    return GameState(inst, fresh, t, _Measures(game, inst, fresh).reward_quantity())


# --- actions ---------------------------------------------------------------------------------------------------------


def structured_actions(game: Game, flat: np.ndarray) -> np.ndarray:
    """Flat actions, (..., rows * d_msg) per agent or (..., A * rows * d_msg) joint, as (..., [A,] rows, d_msg)."""
    a = np.asarray(flat)
    size = a.shape[-1]
    if size not in (game.action_size, game.n_agents * game.action_size):
        raise ValueError(f"a flat action has {game.action_size} numbers per agent, got a last axis of {size}")
    agents = () if size == game.action_size else (game.n_agents,)
    return a.reshape(*a.shape[:-1], *agents, game.action_rows, game.d_msg)


def flat_actions(game: Game, structured: np.ndarray) -> np.ndarray:
    """(..., rows, d_msg) -> (..., rows * d_msg): the inverse of ``structured_actions`` per agent."""
    a = np.asarray(structured)
    return a.reshape(*a.shape[:-2], game.action_size)


def check_actions(game: Game, actions: Any, agent_names: list[str] | None = None) -> np.ndarray:
    """(B, A, action_size) real, finite actions, or a ValueError naming the agent."""
    if actions is None:
        raise ValueError("actions are None: pass one action per agent")
    a = np.asarray(actions)
    if np.iscomplexobj(a) or a.dtype == object or a.dtype.kind not in "biuf":
        raise ValueError(f"actions must be real numbers, got dtype {a.dtype}")
    want = (game.n_envs, game.n_agents, game.action_size)
    if a.shape != want:
        raise ValueError(f"actions must have shape {want} (envs, agents, rows * d_msg), got {a.shape}")
    a = a.astype(np.float64, copy=False)
    bad = ~np.isfinite(a).all(axis=2)
    if bad.any():
        b, i = map(int, np.argwhere(bad)[0])
        who = agent_names[i] if agent_names else f"agent {i}"
        raise ValueError(f"non-finite action for {who} in env {b}")
    return a


def _ordered(inst: Instances, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per agent row's receiver r, S_r's values in increasing order (B, A, rows, d, M; +inf padding), how many
    (B, A, rows, 1) and whether x* lies below their midpoint (B, A, rows, d): what the ``quantile`` codec reads."""
    net = inst.sim.net
    X = net.receive(np.where(net.regular[..., None], values, 0.0))
    honest = net.honest_slot[..., None, :]
    ordered = np.sort(np.where(honest, X, np.inf), axis=-1)  # (B, N, d, M), honest values first
    count = honest.sum(-1)
    idx = np.arange(net.batch)[:, None, None]
    ordered, count = ordered[idx, inst.receivers], count[idx, inst.receivers]
    mid = 0.5 * (ordered[..., 0] + np.take_along_axis(ordered, count[..., None] - 1, axis=-1)[..., 0])
    return ordered, count, mid >= net.x_star[:, None, None, :]


def _quantile(inst: Instances, values: np.ndarray, act: np.ndarray, snap: bool) -> np.ndarray:
    """Per receiver and coordinate, the (a+1)/2 quantile of S_r's values counted from the side of x*: (B, A, rows, d);
    with ``snap`` the value of the nearest rank (``rank``)."""
    ordered, count, up = _ordered(inst, values)
    t = np.where(up, (act + 1) / 2, (1 - act) / 2) * (count - 1)
    if snap:
        t = np.round(t)
    lo = np.floor(t).astype(int)
    hi = np.minimum(lo + 1, count - 1)
    a = np.take_along_axis(ordered, lo[..., None], axis=-1)[..., 0]
    b = np.take_along_axis(ordered, hi[..., None], axis=-1)[..., 0]
    return a + (t - lo) * (b - a)


def quantile_actions(inst: Instances, values: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """The inverse of ``_quantile``: per edge (``inst.edges``) the action in [-1, 1] whose quantile of S_r is the
    wanted message (E, d); a message equal to several of S_r's values gets the rank of the one farthest from x*, a
    message outside S_r's range the nearest end (+-1), a NaN one the action 0."""
    ordered, count, up = _ordered(inst, values)
    b, ag, r = inst.edges[:3]
    ordered, count, up = ordered[b, ag, r], count[b, ag, r], up[b, ag, r]  # (E, d, M), (E, d), (E, d)
    m = np.asarray(wanted, dtype=float)
    below, equal = (ordered < m[..., None]).sum(-1), (ordered == m[..., None]).sum(-1)
    j = np.clip(below, 1, np.maximum(count - 1, 1))  # m in [v[j-1], v[j]]
    lo = np.take_along_axis(ordered, (j - 1)[..., None], axis=-1)[..., 0]
    hi = np.take_along_axis(ordered, np.minimum(j, count - 1)[..., None], axis=-1)[..., 0]
    width = hi - lo
    frac = np.clip(np.divide(m - lo, width, out=np.zeros_like(m), where=width > 0), 0.0, 1.0)
    rank = np.where(equal > 0, np.where(up, below + equal - 1, below), j - 1 + frac)  # ascending position
    q = np.divide(rank, count - 1, out=np.full_like(m, 0.5), where=count > 1)  # in [0, 1]
    return np.nan_to_num(np.clip(np.where(up, 2 * q - 1, 1 - 2 * q), -1.0, 1.0))


@njit(cache=True)
def _spread_codec(
    out: np.ndarray,
    edges: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    actions: np.ndarray,
    col: int,
    mid: np.ndarray,
    spread: np.ndarray,
    x_star: np.ndarray,
    half_scale: float,
    oriented: bool,
    residual: bool,
) -> None:
    """``box`` / ``oriented`` / ``residual`` in one pass over the edges: out[b, receiver, slot] = centre +
    half_scale a s range_r, a the edge's action row (columns col..col+d, clipped to [-1, 1]), s = sign(mid_r - x*)
    when oriented, else 1; centre = mid_r, or with ``residual`` the message already in ``out`` (the base attack's)."""
    eb, eag, erow, erecv, eslot = edges
    d = out.shape[3]
    one_row = actions.shape[2] == 1
    for e in range(eb.size):
        b, r = eb[e], erecv[e]
        row = 0 if one_row else erow[e]
        for c in range(d):
            a = min(1.0, max(-1.0, actions[b, eag[e], row, col + c]))
            m = mid[b, r, c]
            if oriented and m < x_star[b, c]:
                a = -a
            centre = m
            if residual:  # a dead zone: small actions (and exploration noise) leave the base message as it is
                centre = out[b, r, eslot[e], c]
                a = math.copysign(max(abs(a) - DEAD_ZONE, 0.0) / (1.0 - DEAD_ZONE), a)
            out[b, r, eslot[e], c] = centre + half_scale * a * spread[b, r, c]


def decode(
    game: Game, inst: Instances, state: State, actions: np.ndarray, out: tuple[np.ndarray, ...] | None = None
) -> Messages:
    """The action codec: (B, A, rows, d_msg) actions in [-1, 1] -> per-slot Byzantine messages of ``inst.sim``.

    ``out``: (B, N, K, d) inboxes to write into, one per channel (``inst.inbox`` in ``step``: a fresh 1.4 MB array
    per step costs more page faults than the codec's arithmetic); only the edges' slots are written, the others keep
    their values. By default fresh zero inboxes, so the result can be kept."""
    opt, net, d = game.options, inst.sim.net, game.d
    B = net.batch
    actions = np.ascontiguousarray(actions, dtype=np.float64)
    b, ag, r, recv, slot = inst.edges
    channels = [state.x] + ([state.y] if game.has_y else [])
    inboxes = out or tuple(np.zeros((B, net.n, net.max_in_degree, d)) for _ in channels)
    residual = opt.action_mode == "residual"
    if residual:  # the base attack's messages, then the push is added on the edges
        if game.base is None:
            raise ConfigurationError(
                "the residual codec refines a base attack, and this game has none: build the environment with "
                "redgraf_env.parallel_env / make_vec_env / gymnasium.make (they build base_attack), or pass base="
            )
        base = game.base(inst.sim, state, None)
        for inbox, sent in zip(inboxes, (base.x, base.y), strict=False):
            np.copyto(inbox, sent)
    for c, (values, inbox) in enumerate(zip(channels, inboxes, strict=True)):
        if opt.action_mode in ("box", "oriented", "residual"):
            mid, spread = honest_spread(net, values)
            oriented = opt.action_mode != "box"
            _spread_codec(
                inbox, inst.edges, actions, c * d, mid, spread, net.x_star, 0.5 * opt.scale, oriented, residual
            )
        else:
            rows = np.broadcast_to(np.clip(actions, -1.0, 1.0), (B, game.n_agents, game.max_receivers, game.d_msg))
            if opt.action_mode in ("quantile", "rank"):
                msg = _quantile(inst, values, rows[..., c * d : (c + 1) * d], opt.action_mode == "rank")[b, ag, r]
            else:
                msg = net.x_star[b] + opt.radius * inst.r_star[b, None] * rows[b, ag, r, c * d : (c + 1) * d]
            inbox[b, recv, slot] = msg
    return Messages(inboxes[0], inboxes[1] if game.has_y else None)


# --- reward, infos, observations -------------------------------------------------------------------------------------


@njit(cache=True)
def _state_measures(
    x: np.ndarray, x_star: np.ndarray, x_c: np.ndarray, regular: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One pass over the regular states: ||x_i - x*|| (B, N; 0 on Byzantine rows), sum_i x_i (B, d) and
    max_i ||x_i - x_c|| (B,)."""
    B, N, d = x.shape
    node, total, far = np.zeros((B, N)), np.zeros((B, d)), np.full(B, -np.inf)
    for b in range(B):
        for i in range(N):
            if regular[b, i]:
                s = t = 0.0
                for c in range(d):
                    v = x[b, i, c]
                    total[b, c] += v
                    s += (v - x_star[b, c]) ** 2
                    t += (v - x_c[b, c]) ** 2
                node[b, i] = np.sqrt(s)
                far[b] = max(far[b], np.sqrt(t))
    return node, total, far


class _Measures:
    """Quantities of one state, each computed at most once (the reward and the infos share them)."""

    def __init__(self, game: Game, inst: Instances, state: State) -> None:
        self.game, self.inst, self.state, self.net = game, inst, state, inst.sim.net
        self._cache: dict[str, np.ndarray] = {}

    def _get(self, key: str, make) -> np.ndarray:
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    def _pass(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        net = self.net
        return self._get("pass", lambda: _state_measures(self.state.x, net.x_star, self.x_c(), net.regular))

    def node_dist(self) -> np.ndarray:  # (B, N) ||x_i - x*||, 0 on Byzantine rows
        return self._pass()[0]

    def xbar(self) -> np.ndarray:
        return self._get("xbar", lambda: self._pass()[1] / self.n_reg())

    def n_reg(self) -> np.ndarray:
        return self._get("n_reg", lambda: self.net.regular.sum(1)[:, None])

    def x_c(self) -> np.ndarray:
        return self._get("x_c", lambda: self.inst.sim.contraction_centre(self.state))

    def r_c(self) -> np.ndarray:
        """max_R ||x_c - x_i*||: r* when x_c = c*, else measured."""
        if not self.game.has_y:
            return self.inst.r_star
        return self._get("r_c", lambda: regular_max_dist(self.net.local_minimisers, self.x_c(), self.net.regular))

    def metric(self, key: str) -> np.ndarray:
        net, sim = self.net, self.inst.sim
        match key:
            case "dist":
                return self._get(key, lambda: np.sqrt(np.square(self.xbar() - net.x_star).sum(-1)))
            case "gap":
                return self._get(key, lambda: net.average_value(self.xbar()) - net.f_star)
            case "max_dist":
                return self._get(key, lambda: self.node_dist().max(axis=1))
            case "max_dist_xc":
                return self._pass()[2]
            case "ratio_R":
                return self._get(key, lambda: self.metric("max_dist_xc") / (self.inst.radius_factor * self.r_c()))
            case "diameter":
                return self._get(key, lambda: sim.metrics(self.state, self.x_c())["diameter"])
        raise KeyError(key)

    def reward_quantity(self) -> np.ndarray:
        kind, r_star = self.game.options.reward, self.inst.r_star
        if kind == "gap":
            return self.metric("gap")
        if kind == "centroid":
            return self.metric("dist") / r_star
        if kind == "max":
            return self.metric("max_dist") / r_star
        return self.node_dist().sum(axis=1) / self.n_reg()[:, 0] / r_star


def step(
    game: Game, state: GameState, actions: np.ndarray, rng: np.random.Generator
) -> tuple[GameState, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Advance every network with (B, A, action_size) agent actions: (state, reward, truncated, info).

    The messages are decoded into the scratch ``state.inst.inbox`` (nothing returned refers to it), so two threads
    must not step states of one ``Instances`` at once."""
    actions = structured_actions(game, check_actions(game, actions))
    return step_messages(game, state, decode(game, state.inst, state.sim, actions, out=state.inst.inbox), rng)


def step_messages(
    game: Game, state: GameState, messages: Messages, rng: np.random.Generator
) -> tuple[GameState, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Advance every network with raw per-slot messages (anything, NaN and inf included, reaches the filters)."""
    nxt, sim_info = state.inst.sim.step(state.sim, messages, rng)
    m = _Measures(game, state.inst, nxt)
    quantity = m.reward_quantity()
    reward = quantity - state.last if game.options.delta else quantity
    info = {k: sim_info[k] if k in ("rejected", "clipped") else m.metric(k) for k in game.infos}
    t = state.t + 1
    net = state.inst.sim.net
    sent = np.take(np.asarray(messages.x).reshape(-1, net.d), net.byzantine_slot_index, axis=0)  # 9x faster than []
    return GameState(state.inst, nxt, t, quantity, sent), reward, t >= game.options.horizon, info


@njit(cache=True)
def _omniscient(
    out: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    has_y: bool,
    regular_nodes: np.ndarray,
    x_star: np.ndarray,
    r_star: np.ndarray,
    out_mask: np.ndarray,
    t_frac: np.ndarray,
    joint: bool,
) -> None:
    """The omniscient observation in one pass into ``out`` (B, 1, size) joint or (B, A, size) per agent: the states
    block ((x - x*) / r* of the regular nodes, node-major, clipped to +-OBS_LIMIT; then y), the out-neighbour
    mask(s), t / horizon."""
    B, R = regular_nodes.shape
    A, d = out_mask.shape[1], x.shape[2]
    for b in range(B):
        row = out[b, 0]
        pos = 0
        for channel in range(2 if has_y else 1):
            values = y if channel else x
            for r in range(R):
                node = regular_nodes[b, r]
                for c in range(d):
                    v = (values[b, node, c] - x_star[b, c]) / r_star[b]
                    row[pos] = min(OBS_LIMIT, max(-OBS_LIMIT, v))
                    pos += 1
        head = pos
        if joint:
            for a in range(A):
                for r in range(R):
                    row[pos] = out_mask[b, a, r]
                    pos += 1
            row[pos] = t_frac[b]
        else:
            for a in range(A):
                agent = out[b, a]
                if a:
                    agent[:head] = row[:head]
                for r in range(R):
                    agent[head + r] = out_mask[b, a, r]
                agent[head + R] = t_frac[b]


def observe(game: Game, state: GameState, joint: bool) -> np.ndarray:
    """Joint: (B, obs_size(True)); per agent: (B, A, obs_size(False)); float32, in ``game.obs_bounds``."""
    inst, s = state.inst, state.sim
    B, A, R, d = game.n_envs, game.n_agents, game.n_regular, game.d
    if game.options.observation == "omniscient":
        out = np.empty((B, 1, game.obs_size(True)) if joint else (B, A, game.obs_size(False)), dtype=np.float32)
        y = s.y if game.has_y else s.x
        t_frac = state.t / game.options.horizon
        net = inst.sim.net
        _omniscient(out, s.x, y, game.has_y, inst.regular_nodes, net.x_star, inst.r_star, inst.out_mask, t_frac, joint)
        return out[:, 0] if joint else out
    idx = np.arange(B)[:, None]
    x_star, scale = inst.sim.net.x_star[:, None], inst.r_star[:, None, None]
    channels = [s.x] + ([s.y] if game.has_y else [])
    states = np.concatenate([(v[idx, inst.regular_nodes] - x_star) / scale for v in channels], axis=-1)  # (B, R, d_msg)
    states = np.clip(states, -OBS_LIMIT, OBS_LIMIT)
    local = game.options.observation == "local"
    n_masks = R * (A if joint else 1)
    out = np.empty((B, game.obs_size(joint)) if joint else (B, A, game.obs_size(False)), dtype=np.float32)
    if joint:
        seen = inst.visible.any(axis=1) if local else None  # (B, R)
        shown = states if seen is None else states * seen[..., None]
        parts = [c * d for c in range(len(channels))]
        for c0 in parts:  # channel blocks: all x, then all y
            out[:, c0 * R : (c0 + d) * R] = shown[..., c0 : c0 + d].reshape(B, -1)
        head = R * game.d_msg
        out[:, head : head + n_masks] = inst.out_mask.reshape(B, -1)
        out[:, head + n_masks] = state.t / game.options.horizon
        if local:
            out[:, head + n_masks + 1 :] = seen
        return out
    seen = inst.visible if local else None  # (B, A, R)
    shown = (
        np.broadcast_to(states[:, None], (B, A, R, game.d_msg)) if seen is None else states[:, None] * seen[..., None]
    )
    for c0 in range(0, game.d_msg, d):
        out[..., c0 * R : (c0 + d) * R] = shown[..., c0 : c0 + d].reshape(B, A, -1)
    head = R * game.d_msg
    out[..., head : head + R] = inst.out_mask
    out[..., head + R] = (state.t / game.options.horizon)[:, None]
    if local:
        out[..., head + R + 1 :] = seen
    return out
