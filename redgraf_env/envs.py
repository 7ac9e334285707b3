"""Byzantine nodes as learnable agents: one batched game, and its PettingZoo, Gymnasium and SB3 views.

The game. A REDGRAF network runs ``algorithm`` on ``scenario``; its Byzantine nodes are the agents. Every step each
agent chooses the message it sends to each of its regular out-neighbours (x channel, and y channel for SDFD/SDMMFD);
the regular nodes filter, average and take a gradient step (``Simulator.step``).

Observation (omniscient, the paper's threat model), a float32 vector:
    [x_i - x* for regular i, scaled by 1/r*]  (R * d)
    [y_i - x* for regular i, scaled by 1/r*]  (R * d, only for algorithms with y)
    [out-neighbour mask over the regular nodes] (R per agent: the agent's own in the per-agent views, every agent's in
                                                 the joint view)
    [k / horizon]                              (1)
  with r* the radius of the minimum enclosing ball of the regular local minimisers. ``observation="local"`` shows an
  agent only what its receivers see (the states of its regular receivers and of their regular in-neighbours; the
  joint view shows the union over agents): the other states read 0 and a visibility mask (R) is appended.
Action, per agent: ``Box(-1, 1, (action_rows, d_msg))``, d_msg = d (x channel) or 2d (x then y), one row per regular
  out-neighbour in increasing node order, padding rows ignored (action_rows = max_receivers); with
  ``per_receiver=False`` a single row that every receiver gets (action_rows = 1). The joint view stacks agents:
  (A, action_rows, d_msg).
  ``action_mode="box"``: message = mid_r + (scale / 2) * a * range_r per coordinate, mid and range over receiver r's
  regular in-neighbours plus r, so uniform random actions with scale 1.2 are exactly the paper's random attack.
  ``action_mode="oriented"``: the same with each coordinate of a signed so that +1 points away from x*
  (a * sign(mid_r - x*)); uniform random actions still give the paper's attack in distribution, and a constant action is a
  consistent push away from the minimiser.
  ``action_mode="quantile"``: per coordinate, the (a+1)/2 quantile of the receiver's honest values counted from the
  side of x* (+1: the honest value farthest away from x*), interpolated between order statistics; a family that
  contains the trimming filters' kept edges.
  ``action_mode="absolute"``: message = x* + radius * r* * a. Actions outside the box are clipped; a non-finite or
  wrongly shaped action raises ValueError naming the agent.
Reward (shared by all agents): ``mean`` (default) mean_i ||x_i[k+1] - x*|| / r*, ``max`` max_i of the same,
  ``centroid`` ||xbar[k+1] - x*|| / r*, ``gap`` f(xbar[k+1]) - f*; ``delta=True`` rewards the change of that quantity.
Start: x_i[0] ~ U(-20, 20)^d, y_i[0] = x_i*, then ``warm_start`` steps of the paper's random attack before the agents
  act, so the reward measures the steady state that the R* bound is about.
Episode end: truncation after ``horizon`` agent steps; there is no termination.
Instance: the scenario built from ``instance_seed`` (default: the env's seed), the instance file ``instance``
  (``redgraf_env.instance``; it replaces ``scenario``), or a fresh one per episode with ``fresh_instances``.
Infos: dist, gap, diameter, max_dist, max_dist_xc, ratio_R (max_dist_xc / R* where the theory applies, else NaN),
  rejected (discarded non-finite messages).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from redgraf_env.errors import ConfigurationError
from redgraf_env.instance import load_instance
from redgraf_env.scenario import SCENARIOS, Scenario
from redgraf_env.seeding import derive_rng
from redgraf_env.simulator import Messages, Simulator, State, honest_spread, random_messages
from redgraf_env.theory import analyse

REWARDS = ("mean", "max", "centroid", "gap")
OBSERVATIONS = ("omniscient", "local")
ACTION_MODES = ("box", "oriented", "quantile", "absolute")


@dataclass(frozen=True)
class EnvOptions:
    """Every option of the environments (all views share them); see the module docstring for their meaning."""

    algorithm: str = "cwtm"
    scenario: str = "paper"
    scenario_options: dict[str, Any] = field(default_factory=dict)
    weights: str = "random"
    horizon: int = 100
    warm_start: int = 100
    action_mode: str = "box"
    scale: float = 1.2
    radius: float = 5.0
    reward: str = "mean"
    delta: bool = False
    fresh_instances: bool = False
    observation: str = "omniscient"
    instance_seed: int | None = None
    per_receiver: bool = True
    instance: str | None = None

    def __post_init__(self) -> None:
        if self.observation not in OBSERVATIONS:
            raise ConfigurationError(f"unknown observation {self.observation!r}; choose one of {OBSERVATIONS}")
        if self.reward not in REWARDS:
            raise ConfigurationError(f"unknown reward {self.reward!r}; choose one of {REWARDS}")
        if self.action_mode not in ACTION_MODES:
            raise ConfigurationError(f"unknown action_mode {self.action_mode!r}; choose one of {ACTION_MODES}")
        if self.horizon < 1 or self.warm_start < 0:
            raise ConfigurationError(f"need horizon >= 1 and warm_start >= 0, got {self.horizon}, {self.warm_start}")
        if self.scenario not in SCENARIOS:
            raise ConfigurationError(f"unknown scenario {self.scenario!r}; named scenarios are {sorted(SCENARIOS)}")
        if self.instance is not None and (self.fresh_instances or self.scenario_options):
            raise ConfigurationError(
                "an instance file fixes the instance: it cannot be combined with fresh_instances or scenario_options"
            )


class AttackGame:
    """B copies of the game advanced together; the views below are thin layers over it."""

    render_mode: str | None = None

    def __init__(self, n_envs: int, options: EnvOptions, seed: int | None = 0) -> None:
        self.options = options
        self.n_envs = n_envs
        self.spec = replace(SCENARIOS[options.scenario], **options.scenario_options)
        self.seed(seed)
        if options.instance is not None:
            first = load_instance(options.instance)
        else:
            first = self.spec.build(self._base_seed if options.instance_seed is None else options.instance_seed)
        self.n_agents = int(first.byzantine.sum())
        if self.n_agents == 0:
            raise ConfigurationError("the scenario has no Byzantine node, so there is no agent")
        self._bind([first] * n_envs)
        self.state: State | None = None
        self.last_messages: Messages | None = None
        self.t = np.zeros(n_envs, dtype=int)

    # --- instances and their index maps ---------------------------------------------------------------------------

    def seed(self, seed: int | None) -> None:
        self._base_seed = 0 if seed is None else int(seed)
        self.rng = derive_rng(self._base_seed, "game")

    def _bind(self, scenarios: list[Scenario]) -> None:
        """Build the simulator and the agent -> receiver -> inbox-slot maps for these instances."""
        opt, n = self.options, scenarios[0].n
        pad = n - 1 if opt.fresh_instances else None
        self.scenarios = scenarios
        self.sim = Simulator(scenarios, opt.algorithm, weights=opt.weights, pad_in_degree=pad)
        net = self.sim.net
        self.agent_nodes = np.stack([np.flatnonzero(s.byzantine) for s in scenarios])  # (B, A)
        self.regular_nodes = np.stack([np.flatnonzero(s.regular) for s in scenarios])  # (B, R)
        adj = np.stack([s.graph.adjacency for s in scenarios])  # (B, N, N), [b, i, j]: j -> i
        sends = np.take_along_axis(adj, self.agent_nodes[:, None, :], axis=2).transpose(0, 2, 1)  # (B, A, N)
        sends &= net.regular[:, None, :]
        self.max_receivers = n - 1 if opt.fresh_instances else int(sends.sum(-1).max())
        order = np.argsort(~sends, axis=-1, kind="stable")[..., : self.max_receivers]  # receivers first, by index
        self.receivers = order  # (B, A, max_receivers)
        self.receiver_valid = np.take_along_axis(sends, order, axis=-1)
        # inbox slot k (0-based over in-neighbours) at which receiver r hears agent a
        nbr = net.in_neighbours[:, :, 1:]  # (B, N, K)
        recv_nbr = np.take_along_axis(nbr, order.reshape(len(scenarios), -1)[..., None], axis=1)
        recv_nbr = recv_nbr.reshape(*order.shape, -1)  # (B, A, Rmax, K)
        hit = (recv_nbr == self.agent_nodes[:, :, None, None]) & net.slot_valid[:, :, 1:][
            np.arange(len(scenarios))[:, None, None], order
        ]
        self.receiver_slot = hit.argmax(-1)
        b, a, r = np.nonzero(self.receiver_valid)
        self._edges = (b, a, r, self.receivers[b, a, r], self.receiver_slot[b, a, r])
        self.regular_mask_of_agent = np.take_along_axis(sends, self.regular_nodes[:, None, :], axis=2)  # (B, A, R)
        reg_idx = self.regular_nodes
        adj_reg = np.take_along_axis(np.take_along_axis(adj, reg_idx[:, :, None], 1), reg_idx[:, None, :], 2)
        hears = (self.regular_mask_of_agent.astype(int) @ adj_reg.astype(int)) > 0  # in-neighbours of receivers
        self.visible = self.regular_mask_of_agent | hears  # (B, A, R) what the agent's receivers see
        self.r_star = np.array([s.r_star for s in scenarios])
        self.R_star = np.array([_r_star(s, opt.algorithm) for s in scenarios])

    def _fresh(self) -> Scenario:
        for _ in range(100):
            s = replace(self.spec, max_byzantine=self.n_agents).build(int(self.rng.integers(2**31)))
            if s.byzantine.sum() == self.n_agents:
                return s
        raise ConfigurationError(f"could not draw an instance with {self.n_agents} Byzantine nodes in 100 tries")

    # --- spaces ---------------------------------------------------------------------------------------------------

    @property
    def d(self) -> int:
        return self.sim.net.d

    @property
    def d_msg(self) -> int:
        return self.d * (2 if self.sim.has_y else 1)

    @property
    def action_rows(self) -> int:
        return self.max_receivers if self.options.per_receiver else 1

    @property
    def n_regular(self) -> int:
        return self.regular_nodes.shape[1]

    def obs_size(self, joint: bool) -> int:
        states = self.n_regular * self.d * (2 if self.sim.has_y else 1)
        local = self.n_regular if self.options.observation == "local" else 0
        return states + self.n_regular * (self.n_agents if joint else 1) + 1 + local

    # --- dynamics -------------------------------------------------------------------------------------------------

    def reset(self, envs: np.ndarray | None = None) -> None:
        """Reset the given envs (default: all): fresh x[0] (and instance), then the warm start."""
        envs = np.arange(self.n_envs) if envs is None else np.asarray(envs)
        if self.options.fresh_instances:
            scenarios = list(self.scenarios)
            for b in envs:
                scenarios[b] = self._fresh()
            self._bind(scenarios)
        fresh = self.sim.init(self.rng)
        for _ in range(self.options.warm_start):
            fresh, _ = self.sim.step(fresh, random_messages(self.sim, fresh, self.rng), self.rng)
        if self.state is None or envs.size == self.n_envs:
            self.state = State(fresh.x, fresh.y, 0)
        else:
            keep = np.zeros(self.n_envs, dtype=bool)
            keep[envs] = True
            k = keep[:, None, None]
            y = None if fresh.y is None else np.where(k, fresh.y, self.state.y)
            self.state = State(np.where(k, fresh.x, self.state.x), y, self.state.k)
        self.t[envs] = 0
        self._last = self._reward_quantity(self.state)

    def messages(self, actions: np.ndarray) -> Messages:
        """Turn (B, A, action_rows, d_msg) actions in [-1, 1] into per-slot Byzantine messages."""
        opt, net, d = self.options, self.sim.net, self.d
        a = np.broadcast_to(np.clip(actions, -1.0, 1.0), (self.n_envs, self.n_agents, self.max_receivers, self.d_msg))
        channels = [self.state.x] + ([self.state.y] if self.sim.has_y else [])
        out = []
        b, ag, r, recv, slot = self._edges
        for c, values in enumerate(channels):
            act = a[..., c * d : (c + 1) * d]
            if opt.action_mode == "quantile":
                msg = self._quantile_messages(values, act)
            elif opt.action_mode in ("box", "oriented"):
                mid, spread = honest_spread(net, values)
                idx = np.arange(self.n_envs)[:, None, None]
                mid, spread = mid[idx, self.receivers], spread[idx, self.receivers]
                if opt.action_mode == "oriented":  # +1 points away from x*, coordinate by coordinate
                    act = act * np.where(mid >= net.x_star[:, None, None, :], 1.0, -1.0)
                msg = mid + 0.5 * opt.scale * act * spread
            else:
                msg = net.x_star[:, None, None, :] + opt.radius * self.r_star[:, None, None, None] * act
            inbox = np.zeros((self.n_envs, net.n, net.max_in_degree, d))
            inbox[b, recv, slot] = msg[b, ag, r]
            out.append(inbox)
        return Messages(out[0], out[1] if self.sim.has_y else None)

    def _quantile_messages(self, values: np.ndarray, act: np.ndarray) -> np.ndarray:
        """Per receiver and coordinate, the (a+1)/2 quantile of the receiver's honest values (its regular
        in-neighbours and itself), counted from the side of x* (so +1 is the honest value farthest out, away from
        x*); linear interpolation between order statistics. Returns (B, A, max_receivers, d)."""
        net = self.sim.net
        X = net.receive(np.where(net.regular[..., None], values, 0.0))
        honest = net.honest_slot[..., None, :]
        ordered = np.sort(np.where(honest, X, np.inf), axis=-1)  # (B, N, d, M), honest first
        count = honest.sum(-1)  # (B, N, 1)
        idx = np.arange(self.n_envs)[:, None, None]
        ordered, count = ordered[idx, self.receivers], count[idx, self.receivers]  # (B, A, R, d, M), (B, A, R, 1)
        mid = 0.5 * (ordered[..., 0] + np.take_along_axis(ordered, count[..., None] - 1, axis=-1)[..., 0])
        up = mid >= net.x_star[:, None, None, :]
        t = np.where(up, (act + 1) / 2, (1 - act) / 2) * (count - 1)
        lo = np.floor(t).astype(int)
        hi = np.minimum(lo + 1, count - 1)
        a = np.take_along_axis(ordered, lo[..., None], axis=-1)[..., 0]
        b = np.take_along_axis(ordered, hi[..., None], axis=-1)[..., 0]
        return a + (t - lo) * (b - a)

    def validate(self, actions: np.ndarray) -> np.ndarray:
        want = (self.n_envs, self.n_agents, self.action_rows, self.d_msg)
        actions = np.asarray(actions, dtype=float)
        if actions.shape != want:
            raise ValueError(
                f"actions must have shape {want} (envs, agents, receivers, message size), got {actions.shape}"
            )
        bad = ~np.isfinite(actions).all(axis=(2, 3))
        if bad.any():
            b, a = map(int, np.argwhere(bad)[0])
            raise ValueError(
                f"non-finite action for agent {a} (Byzantine node {int(self.agent_nodes[b, a])}) in env {b}"
            )
        return actions

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Advance every env with agent actions; returns (reward, truncated, infos) per env."""
        return self.step_messages(self.messages(self.validate(actions)))

    def step_messages(self, messages: Messages) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Advance every env with raw per-slot messages (anything, NaN and inf included, reaches the filters)."""
        nxt, info = self.sim.step(self.state, messages, self.rng)
        self.state, self.last_messages = nxt, messages
        self.t += 1
        quantity = self._reward_quantity(nxt)
        reward = quantity - self._last if self.options.delta else quantity
        self._last = quantity
        metrics = self.sim.metrics(nxt, self.sim.contraction_centre(nxt))
        metrics["ratio_R"] = metrics["max_dist_xc"] / self.R_star
        metrics["rejected"] = info["rejected"]
        return reward, self.t >= self.options.horizon, metrics

    def _reward_quantity(self, state: State) -> np.ndarray:
        net, kind = self.sim.net, self.options.reward
        if kind == "gap":
            return self.sim.metrics(state, net.x_star)["gap"]
        if kind == "centroid":
            return self.sim.metrics(state, net.x_star)["dist"] / self.r_star
        dist = np.linalg.norm(state.x - net.x_star[:, None, :], axis=-1) / self.r_star[:, None]
        if kind == "max":
            return np.where(net.regular, dist, -np.inf).max(axis=1)
        return np.where(net.regular, dist, 0.0).sum(axis=1) / net.regular.sum(axis=1)

    def observations(self, joint: bool) -> np.ndarray:
        """Joint: (B, obs_size(True)); per agent: (B, A, obs_size(False))."""
        idx = np.arange(self.n_envs)[:, None]
        scale = self.r_star[:, None, None]
        parts = [(self.state.x[idx, self.regular_nodes] - self.sim.net.x_star[:, None]) / scale]
        if self.sim.has_y:
            parts.append((self.state.y[idx, self.regular_nodes] - self.sim.net.x_star[:, None]) / scale)
        tfrac = (self.t / self.options.horizon)[:, None]
        masks = self.regular_mask_of_agent.astype(float)
        local = self.options.observation == "local"
        if joint:
            seen = self.visible.any(axis=1) if local else np.ones((self.n_envs, self.n_regular), dtype=bool)
            states = np.concatenate([(p * seen[..., None]).reshape(self.n_envs, -1) for p in parts], axis=1)
            extra = [seen.astype(float)] if local else []
            return np.concatenate([states, masks.reshape(self.n_envs, -1), tfrac, *extra], axis=1).astype(np.float32)
        a = self.n_agents
        seen = self.visible if local else np.ones((self.n_envs, a, self.n_regular), dtype=bool)
        states = np.concatenate([(p[:, None] * seen[..., None]).reshape(self.n_envs, a, -1) for p in parts], axis=2)
        extra = [seen.astype(float)] if local else []
        return np.concatenate([states, masks, np.repeat(tfrac[:, None], a, axis=1), *extra], axis=2).astype(np.float32)


def _render(game: AttackGame, mode: str | None) -> np.ndarray | None:
    """``rgb_array``: the frame; ``human``: shown through matplotlib when a display exists, returns None."""
    if mode is None:
        return None
    from redgraf_env.plotting import render_game, show_frame

    frame = render_game(game, 0)
    if mode == "human":
        show_frame(frame)
        return None
    return frame


def _info(metrics: dict[str, np.ndarray], b: int) -> dict[str, float]:
    """Per-env info dict; ``ratio_R`` only where R* applies."""
    return {k: float(v[b]) for k, v in metrics.items() if k != "ratio_R" or np.isfinite(v[b])}


def _r_star(scenario: Scenario, algorithm: str) -> float:
    th = analyse(scenario, algorithm)
    return np.nan if th.R_star is None else th.R_star


# --- views ----------------------------------------------------------------------------------------------------------

import gymnasium as gym  # noqa: E402
from gymnasium import spaces  # noqa: E402
from pettingzoo import ParallelEnv  # noqa: E402
from stable_baselines3.common.vec_env import VecEnv  # noqa: E402


def _box(shape: tuple[int, ...], bound: float = np.inf) -> spaces.Box:
    return spaces.Box(-bound, bound, shape=shape, dtype=np.float32)


class ParallelAttackEnv(ParallelEnv):
    """PettingZoo parallel view: one agent per Byzantine node (``byzantine_<node>``), one network."""

    metadata = {"name": "redgraf_v0", "render_modes": ["rgb_array", "human"], "is_parallelizable": True}

    def __init__(self, render_mode: str | None = None, seed: int | None = 0, **options: Any) -> None:
        self.options = EnvOptions(**options)
        self.game = AttackGame(1, self.options, seed)
        self.render_mode = render_mode
        self.possible_agents = [f"byzantine_{int(v)}" for v in self.game.agent_nodes[0]]
        self.agents: list[str] = []
        self._obs_space = _box((self.game.obs_size(False),))
        self._act_space = spaces.Box(-1.0, 1.0, (self.game.action_rows, self.game.d_msg), np.float32)
        self.state_space = _box((self.game.obs_size(True),))

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space

    def _obs(self) -> dict[str, np.ndarray]:
        per_agent = self.game.observations(joint=False)[0]
        return {a: per_agent[i] for i, a in enumerate(self.possible_agents)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.game.seed(seed)
        self.game.reset()
        self.agents = list(self.possible_agents)
        return self._obs(), {a: {} for a in self.agents}

    def _finish(self, reward, truncated, metrics):
        info = _info(metrics, 0)
        obs = self._obs()
        agents = self.agents
        out = (
            obs,
            {a: float(reward[0]) for a in agents},
            {a: False for a in agents},
            {a: bool(truncated[0]) for a in agents},
            {a: dict(info) for a in agents},
        )
        if truncated[0]:
            self.agents = []
        return out

    def step(self, actions: dict[str, np.ndarray]):
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for agent(s) {missing}")
        stacked = np.stack([np.asarray(actions[a], dtype=float) for a in self.possible_agents])[None]
        for i, a in enumerate(self.possible_agents):
            if stacked[0, i].shape != self._act_space.shape:
                raise ValueError(f"action of {a} must have shape {self._act_space.shape}, got {stacked[0, i].shape}")
            if not np.isfinite(stacked[0, i]).all():
                raise ValueError(f"non-finite action for agent {a}")
        return self._finish(*self.game.step(stacked))

    def raw_messages(self, messages: Messages):
        """Inject arbitrary per-slot messages (shape (1, N, K, d) per channel) straight into the filters."""
        return self._finish(*self.game.step_messages(messages))

    def state(self) -> np.ndarray:
        return self.game.observations(joint=True)[0]

    def render(self):
        return _render(self.game, self.render_mode)

    def close(self) -> None:
        pass


class JointAttackEnv(gym.Env):
    """Gymnasium single-agent view: one policy sends every Byzantine node's messages (they may coordinate)."""

    metadata = {"render_modes": ["rgb_array", "human"]}

    def __init__(self, render_mode: str | None = None, **options: Any) -> None:
        self.options = EnvOptions(**options)
        self.game = AttackGame(1, self.options, 0)
        self.render_mode = render_mode
        self.observation_space = _box((self.game.obs_size(True),))
        self.action_space = spaces.Box(
            -1.0, 1.0, (self.game.n_agents, self.game.action_rows, self.game.d_msg), np.float32
        )

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.game.seed(seed)
        self.game.reset()
        return self.game.observations(joint=True)[0], {}

    def step(self, action):
        reward, truncated, metrics = self.game.step(np.asarray(action, dtype=float)[None])
        info = _info(metrics, 0)
        return self.game.observations(joint=True)[0], float(reward[0]), False, bool(truncated[0]), info

    def render(self):
        return _render(self.game, self.render_mode)


class AttackVecEnv(VecEnv):
    """Native SB3 VecEnv over one batched game: ``joint`` = one env per network, ``shared`` = one env per Byzantine
    node (parameter sharing; the n_agents envs of a network share its reward). All envs run in one batch."""

    def __init__(self, n_envs: int, mode: str = "joint", seed: int | None = 0, **options: Any) -> None:
        if mode not in ("joint", "shared"):
            raise ConfigurationError(f"mode must be 'joint' or 'shared', got {mode!r}")
        self.mode = mode
        self.options = EnvOptions(**options)
        self.game = AttackGame(n_envs, self.options, seed)
        g = self.game
        if mode == "joint":
            obs, act, num = _box((g.obs_size(True),)), (g.n_agents, g.action_rows, g.d_msg), n_envs
        else:
            obs, act, num = _box((g.obs_size(False),)), (g.action_rows, g.d_msg), n_envs * g.n_agents
        super().__init__(num, obs, spaces.Box(-1.0, 1.0, act, np.float32))
        self._actions: np.ndarray | None = None

    def _obs(self) -> np.ndarray:
        joint = self.mode == "joint"
        obs = self.game.observations(joint)
        return obs if joint else obs.reshape(self.num_envs, -1)

    def reset(self):
        if self._seeds[0] is not None:
            self.game.seed(self._seeds[0])
        self._reset_seeds()
        self._reset_options()
        self.game.reset()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._obs()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=float)

    def step_wait(self):
        g = self.game
        actions = self._actions.reshape(g.n_envs, g.n_agents, g.action_rows, g.d_msg)
        reward, truncated, metrics = g.step(actions)
        obs = self._obs()
        per = 1 if self.mode == "joint" else g.n_agents
        rewards = np.repeat(reward, per).astype(np.float32)
        dones = np.repeat(truncated, per)
        infos = [_info(metrics, b) for b in np.repeat(np.arange(g.n_envs), per)]
        if truncated.any():
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = obs[i]
                infos[i]["TimeLimit.truncated"] = True
            g.reset(np.flatnonzero(truncated))
            obs = self._obs()
        return obs, rewards, dones, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.game, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.game, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        method = getattr(self.game, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


def parallel_env(algorithm: str = "cwtm", scenario: str = "paper", **options: Any) -> ParallelAttackEnv:
    """The PettingZoo parallel environment (see the module docstring for every option)."""
    return ParallelAttackEnv(algorithm=algorithm, scenario=scenario, **options)


def make_vec_env(
    n_envs: int,
    algorithm: str = "cwtm",
    scenario: str = "paper",
    mode: str = "joint",
    seed: int | None = 0,
    **options: Any,
) -> AttackVecEnv:
    """A native SB3 VecEnv of ``n_envs`` networks advanced as one batch."""
    return AttackVecEnv(n_envs, mode=mode, seed=seed, algorithm=algorithm, scenario=scenario, **options)
