"""What stays fixed (``Game``: options, shapes, the fixed instance) and what moves (``GameState``): made and reset."""

from __future__ import annotations

import numbers
from dataclasses import dataclass, replace

import numpy as np

from redgraf_env.algorithms import get_algorithm
from redgraf_env.errors import ConfigurationError
from redgraf_env.game.instances import Instances, bind, make_simulator, scenario_of
from redgraf_env.game.measures import Measures
from redgraf_env.game.options import MAX_ENV_ELEMENTS, OBS_LIMIT, BaseAttack, EnvOptions
from redgraf_env.scenario import Scenario, ScenarioSpec, get_scenario
from redgraf_env.simulator import (
    Simulator,
    State,
    random_messages,
)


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
    sim = make_simulator(options, [first] * n_envs, pad)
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
        inst = bind(make_simulator(game.options, scenarios, game.pad_in_degree), game.max_receivers)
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
    return GameState(inst, fresh, t, Measures(game.options, inst, fresh).reward_quantity())
