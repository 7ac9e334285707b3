"""The Gymnasium views of the attack game (the game is documented in ``redgraf_env.game``): one network
(``JointAttackEnv``) and a batch of networks advanced together (``AttackVectorEnv``, the id's vector entry point)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from redgraf_env.errors import ConfigurationError
from redgraf_env.game import BaseAttack, GameState, check_actions, make_game, observe, reset, resolve_options, step
from redgraf_env.views.common import no_options, render, require_base, seeded_rng


def _spaces(game) -> tuple[spaces.Box, spaces.Box]:
    """The joint observation and flat joint action spaces of one network."""
    low, high = game.obs_bounds(joint=True)
    obs = spaces.Box(low, high, dtype=np.float32)
    act = spaces.Box(-1.0, 1.0, (game.n_agents * game.action_size,), np.float32)
    return obs, act


def _joint(game, action: Any) -> np.ndarray:
    """(B, A * action_size) flat joint actions -> the game's (B, A, action_size), checked."""
    a = np.asarray(action)
    if a.ndim != 2 or a.shape[1] != game.n_agents * game.action_size:
        raise ValueError(f"actions must have shape (n, {game.n_agents * game.action_size}), got {a.shape}")
    return check_actions(game, a.reshape(a.shape[0], game.n_agents, game.action_size))


class JointAttackEnv(gym.Env):
    """One network; one policy sends every Byzantine node's messages (so the agents may coordinate).

    | Creation | Agents | Action Shape | Action Values | Observation Shape |
    |---|---|---|---|---|
    | ``gymnasium.make("redgraf_env/REDGRAF-v1", algorithm=...)`` | 1 (all Byzantine nodes) | (A * rows * d_msg,) | [-1, 1] | (joint obs_size,) |

    Action: the agents' flat actions one after the other (agent k's ``game.action_size`` numbers at k *
    action_size; see "Action Space" in ``redgraf_env.game``). Observation: the joint observation ("Observation Space").
    Reward: the game's. Start: ``reset(seed=...)`` seeds ``np_random`` (x[0], warm start, averaging weights); the
    instance stays unless ``fresh_instances``. End: terminated never; truncated after ``horizon`` steps (registered as
    ``max_episode_steps`` = 100, the default horizon: pass both when changing it). Infos: the game's info keys.
    """

    metadata = {"render_modes": ["rgb_array", "human"]}

    def __init__(
        self, render_mode: str | None = None, task: str | None = None, base: BaseAttack | None = None, **options: Any
    ) -> None:
        self.options = resolve_options(task, **options)
        self.game = make_game(self.options, 1, base=base)
        require_base(self.game)
        self.render_mode = render_mode
        self.observation_space, self.action_space = _spaces(self.game)
        self._state: GameState | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        no_options(options)
        if seed is not None:
            seeded_rng(seed)  # a clear error for a bad seed before Gymnasium's own
        super().reset(seed=seed)
        self._state = reset(self.game, self.np_random)
        return observe(self.game, self._state, joint=True)[0], {}

    def step(self, action):
        if self._state is None:
            raise ValueError("Call reset before using step method.")
        if self._state.t[0] >= self.options.horizon:
            raise ValueError("the episode was truncated: call reset before using step method")
        self._state, reward, truncated, info = step(self.game, self._state, _joint(self.game, [action]), self.np_random)
        infos = {k: float(v[0]) for k, v in info.items()}
        return observe(self.game, self._state, joint=True)[0], float(reward[0]), False, bool(truncated[0]), infos

    def render(self):
        return render(self.game, self._state, self.render_mode)


VECTOR_ARGUMENTS = ("render_mode", "autoreset_mode", "max_episode_steps")
"""``AttackVectorEnv``'s arguments that are not options of the game."""


class AttackVectorEnv(VectorEnv):
    """``num_envs`` networks advanced as one batch, with the spaces of ``JointAttackEnv`` per network.

    ``gymnasium.make_vec("redgraf_env/REDGRAF-v1", num_envs=64, vectorization_mode="vector_entry_point", **options)``.
    Autoreset as ``SyncVectorEnv`` does (``autoreset_mode`` NEXT_STEP by default, or SAME_STEP): with NEXT_STEP, the
    step after a network's episode ends resets it (its action is ignored, reward 0, not truncated); with SAME_STEP it
    resets at once and the last observation and infos go to ``infos["final_obs"]`` / ``infos["final_info"]``.
    ``reset(seed=s)`` seeds the whole batch from s (a list: its first seed); one generator drives every network, so
    the numbers differ from n separately seeded copies. Infos: each key an array over the networks, with the ``_key``
    masks Gymnasium's vector envs use. ``max_episode_steps`` (which ``make_vec`` passes from the registration) sets
    the horizon unless ``horizon`` is given.
    """

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        max_episode_steps: int | None = None,
        task: str | None = None,
        base: BaseAttack | None = None,
        **options: Any,
    ) -> None:
        if max_episode_steps is not None and task is None:  # gymnasium.make_vec passes the registered one
            options.setdefault("horizon", max_episode_steps)  # horizon, if given, wins
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ConfigurationError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {mode}")
        self.options = resolve_options(task, **options)
        if task is not None and max_episode_steps not in (None, self.options.horizon):
            raise ConfigurationError(
                f"task {task} freezes its horizon ({self.options.horizon}); max_episode_steps={max_episode_steps} "
                "would make it another task"
            )
        self.game = make_game(self.options, num_envs, base=base)
        require_base(self.game)
        self.num_envs = self.game.n_envs
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.single_observation_space, self.single_action_space = _spaces(self.game)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._state: GameState | None = None
        self._rng: np.random.Generator | None = None
        self._autoreset = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        no_options(options)
        if isinstance(seed, list | tuple):
            seed = seed[0] if seed else None
        if seed is not None or self._rng is None:
            self._rng = seeded_rng(seed)
        self._state = reset(self.game, self._rng)
        self._autoreset[:] = False
        return observe(self.game, self._state, joint=True), {}

    def _infos(self, info: dict[str, np.ndarray], valid: np.ndarray) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for key, value in info.items():
            out[key] = np.asarray(value, dtype=np.float64)
            out[f"_{key}"] = valid
        return out

    def step(self, actions):
        if self._state is None:
            raise ValueError("Call reset before using step method.")
        game, mode = self.game, self.metadata["autoreset_mode"]
        self._state, reward, truncated, info = step(game, self._state, _joint(game, actions), self._rng)
        reward = reward.astype(np.float64)
        terminated = np.zeros(self.num_envs, dtype=bool)
        infos = self._infos(info, np.ones(self.num_envs, dtype=bool))
        if mode == AutoresetMode.NEXT_STEP:
            again = np.flatnonzero(self._autoreset)
            if again.size:  # these networks ended last step: reset them now, their action ignored
                self._state = reset(game, self._rng, self._state, again)
                reward[again], truncated[again] = 0.0, False
                for key in info:
                    infos[key][again], infos[f"_{key}"][again] = np.nan, False
            obs = observe(game, self._state, joint=True)
            self._autoreset = truncated.copy()
        else:
            obs = observe(game, self._state, joint=True)
            ended = np.flatnonzero(truncated)
            if ended.size:
                final = np.full(self.num_envs, None, dtype=object)  # as SyncVectorEnv: the rows that ended
                for e in ended:
                    final[e] = obs[e]
                infos["final_obs"] = final
                infos["_final_obs"] = truncated.copy()
                infos["final_info"] = self._infos(info, truncated.copy())
                infos["_final_info"] = truncated.copy()
                self._state = reset(game, self._rng, self._state, ended)
                obs = observe(game, self._state, joint=True)
        return obs, reward, terminated, truncated, infos

    def render(self):
        return render(self.game, self._state, self.render_mode)

    def close_extras(self, **kwargs: Any) -> None:
        pass
