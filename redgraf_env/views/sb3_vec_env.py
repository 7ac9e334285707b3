"""The native Stable-Baselines3 ``VecEnv`` view of the attack game (the game is documented in ``redgraf_env.game``)."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from redgraf_env.errors import ConfigurationError
from redgraf_env.game import BaseAttack, GameState, make_game, observe, reset, resolve_options, step
from redgraf_env.views.common import info_dicts, no_options, render, require_base, seeded_rng

MODES = ("joint", "shared")


class AttackVecEnv(VecEnv):
    """B networks advanced as one batch.

    | Creation | Envs | Action Shape | Action Values | Observation Shape |
    |---|---|---|---|---|
    | ``redgraf_env.make_vec_env(B, algorithm, mode=...)`` | ``joint``: B (one per network); ``shared``: B x A (one per Byzantine node, parameters shared) | joint (A * rows * d_msg,), shared (rows * d_msg,) | [-1, 1] | joint / per-agent obs_size |

    Env index e is network e (``joint``) or agent e % A of network e // A (``shared``); the A envs of a network share
    its reward. ``step_wait`` steps every network, then resets the truncated ones, setting ``terminal_observation``
    and ``TimeLimit.truncated``. ``reset()`` takes the seed set by ``seed(s)`` (one generator for the batch, from s).
    ``env_method("reset", indices=...)`` resets the networks of those envs only and returns their observations;
    ``get_attr`` gives one value per index; ``set_attr`` is refused (the networks of a batch share one game).
    """

    def __init__(
        self,
        n_envs: int,
        mode: str = "joint",
        render_mode: str | None = None,
        task: str | None = None,
        base: BaseAttack | None = None,
        **options: Any,
    ) -> None:
        if mode not in MODES:
            raise ConfigurationError(f"mode must be one of {MODES}, got {mode!r}")
        self.mode, self.render_mode = mode, render_mode
        self.options = resolve_options(task, **options)
        self.game = g = make_game(self.options, n_envs, base=base)
        require_base(g)
        self._per = 1 if mode == "joint" else g.n_agents
        low, high = g.obs_bounds(joint=mode == "joint")
        size = g.action_size * (g.n_agents if mode == "joint" else 1)
        super().__init__(
            g.n_envs * self._per, spaces.Box(low, high, dtype=np.float32), spaces.Box(-1.0, 1.0, (size,), np.float32)
        )
        self._state: GameState | None = None
        self.rng: np.random.Generator | None = None  # the batch's generator (checkpoints save its state)
        self._actions: np.ndarray | None = None

    def _obs(self) -> np.ndarray:
        joint = self.mode == "joint"
        obs = observe(self.game, self._state, joint)
        return obs if joint else obs.reshape(self.num_envs, -1)

    def reset(self) -> np.ndarray:
        no_options(next((o for o in self._options if o), None))
        if self._seeds[0] is not None or self.rng is None:
            self.rng = seeded_rng(self._seeds[0])
        self._reset_seeds()
        self._reset_options()
        self._state = reset(self.game, self.rng)
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._obs()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        g = self.game
        actions = np.asarray(self._actions)
        if actions.shape != (self.num_envs, *self.action_space.shape):
            raise ValueError(
                f"actions must have shape {(self.num_envs, *self.action_space.shape)}, got {actions.shape}"
            )
        self._state, reward, truncated, info = step(
            g, self._state, actions.reshape(g.n_envs, g.n_agents, g.action_size), self.rng
        )
        obs = self._obs()
        rewards = np.repeat(reward, self._per).astype(np.float32)
        dones = np.repeat(truncated, self._per)
        per_network = info_dicts(info, g.n_envs)
        infos = per_network if self._per == 1 else [per_network[e // self._per] for e in range(self.num_envs)]
        if truncated.any():
            for e in np.flatnonzero(dones):
                infos[e] = {**infos[e], "terminal_observation": obs[e]}  # a copy: the agents of a network share one
                infos[e]["TimeLimit.truncated"] = True
            self._state = reset(g, self.rng, self._state, np.flatnonzero(truncated))
            obs = self._obs()
        return obs, rewards, dones, infos

    def _networks(self, indices) -> np.ndarray:
        return np.unique(np.asarray(self._get_indices(indices), dtype=int) // self._per)

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        owner = self if attr_name in ("render_mode", "mode", "options", "game") else self.options
        if not hasattr(owner, attr_name):
            raise AttributeError(f"no attribute {attr_name!r}: the envs share render_mode, mode, options and game")
        return [getattr(owner, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise ConfigurationError(
            f"set_attr({attr_name!r}) is refused: the networks of one batch share one game; make a new VecEnv"
        )

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        """``reset`` (those envs' networks, returning each env's new observation) or ``render`` (their frames)."""
        idx = list(self._get_indices(indices))
        if method_name == "reset":
            if self._state is None:
                raise RuntimeError("call reset() on the VecEnv first")
            self._state = reset(self.game, self.rng, self._state, self._networks(indices))
            obs = self._obs()
            return [obs[e] for e in idx]
        if method_name == "render":
            return [render(self.game, self._state, self.render_mode or "rgb_array", e // self._per) for e in idx]
        raise AttributeError(f"env_method supports 'reset' and 'render', not {method_name!r}")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def render(self, mode: str | None = None):
        return render(self.game, self._state, mode or self.render_mode or "rgb_array")
