"""The PettingZoo parallel view of the attack game (the game is documented in ``redgraf_env.game``)."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from redgraf_env.game import (
    BaseAttack,
    GameState,
    check_actions,
    make_game,
    observe,
    reset,
    resolve_options,
    step,
    step_messages,
)
from redgraf_env.simulator import Messages
from redgraf_env.views.common import agent_names, info_dicts, no_options, render, require_base, seeded_rng


class ParallelAttackEnv(ParallelEnv):
    """One network; one agent per Byzantine node.

    | Creation | Agents | Action Shape | Action Values | Observation Shape | State Shape |
    |---|---|---|---|---|---|
    | ``redgraf_env.parallel_env(algorithm, **options)`` | the Byzantine nodes (2 on ``paper``) | (rows * d_msg,) | [-1, 1] | (obs_size,) | (joint obs_size,) |

    Action: the agent's flat row(s) of message numbers (``game.action_size``; see "Action Space" in
    ``redgraf_env.game``). Observation: the agent's view ("Observation Space"); ``state()`` is the joint observation.
    Reward: the shared reward of the game, the same for every agent. Start: ``reset(seed=...)`` seeds the game's
    generator (x[0], warm start, averaging weights); the instance stays unless ``fresh_instances``. End: no
    termination; every agent is truncated after ``horizon`` steps and ``agents`` empties. Infos: the game's info keys
    (the same dict for every agent). ``raw_messages`` injects arbitrary per-slot messages into the filters.
    """

    metadata = {"name": "redgraf_v1", "render_modes": ["rgb_array", "human"], "is_parallelizable": True}

    def __init__(
        self, render_mode: str | None = None, task: str | None = None, base: BaseAttack | None = None, **options: Any
    ) -> None:
        self.options = resolve_options(task, **options)
        self.game = make_game(self.options, 1, base=base)
        require_base(self.game)
        self.render_mode = render_mode
        self.possible_agents = agent_names(self.game)
        self.agents: list[str] = []
        low, high = self.game.obs_bounds(joint=False)
        self._obs_space = spaces.Box(low, high, dtype=np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, (self.game.action_size,), np.float32)
        self.observation_spaces = dict.fromkeys(self.possible_agents, self._obs_space)
        self.action_spaces = dict.fromkeys(self.possible_agents, self._act_space)
        low, high = self.game.obs_bounds(joint=True)
        self.state_space = spaces.Box(low, high, dtype=np.float32)
        self._state: GameState | None = None
        self._rng: np.random.Generator | None = None

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    def _obs(self) -> dict[str, np.ndarray]:
        per_agent = observe(self.game, self._state, joint=False)[0]
        return {a: per_agent[i] for i, a in enumerate(self.possible_agents)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        no_options(options)
        if seed is not None or self._rng is None:
            self._rng = seeded_rng(seed)
        self._state = reset(self.game, self._rng)
        self.agents = list(self.possible_agents)
        return self._obs(), {a: {} for a in self.agents}

    def _finish(self, state: GameState, reward, truncated, info):
        self._state = state
        done = bool(truncated[0])
        metrics = info_dicts(info, 1)[0]
        out = (
            self._obs(),
            dict.fromkeys(self.agents, float(reward[0])),
            dict.fromkeys(self.agents, False),
            dict.fromkeys(self.agents, done),
            {a: dict(metrics) for a in self.agents},
        )
        if done:
            self.agents = []
        return out

    def _check_live(self) -> None:
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        if not self.agents:
            raise RuntimeError("the episode is over (every agent was truncated): call reset()")

    def step(self, actions: dict[str, np.ndarray]):
        self._check_live()
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict from agent name to action, got {type(actions).__name__}")
        missing = [a for a in self.agents if a not in actions]
        extra = [a for a in actions if a not in self.agents]
        if missing or extra:
            raise ValueError(f"actions: missing agents {missing}, unknown agents {extra}; the agents are {self.agents}")
        stacked = []
        for a in self.possible_agents:
            act = np.asarray(actions[a]) if actions[a] is not None else None
            if act is None or act.shape != self._act_space.shape:
                shape = None if act is None else act.shape
                raise ValueError(f"action of {a} must have shape {self._act_space.shape}, got {shape}")
            stacked.append(act)
        batch = check_actions(self.game, np.stack(stacked)[None], self.possible_agents)
        return self._finish(*step(self.game, self._state, batch, self._rng))

    def raw_messages(self, messages: Messages):
        """Inject arbitrary per-slot messages (shape (1, N, K, d) per channel) straight into the filters."""
        self._check_live()
        return self._finish(*step_messages(self.game, self._state, messages, self._rng))

    @property
    def game_state(self) -> GameState | None:
        """The game's current state (read-only: the view replaces it every step)."""
        return self._state

    def state(self) -> np.ndarray:
        if self._state is None:
            raise RuntimeError("call reset() before state()")
        return observe(self.game, self._state, joint=True)[0]

    def render(self):
        return render(self.game, self._state, self.render_mode)

    def close(self) -> None:
        pass
