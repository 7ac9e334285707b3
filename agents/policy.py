"""A trained Stable-Baselines3 attacker behind the attack interface ``attack(sim, state, rng) -> Messages``.

The policy sees what it saw in training: the game's observation (``redgraf_env.envs``) of the simulator's state,
normalised with the run's VecNormalize statistics, its time feature read as k mod horizon. Its actions become
messages through the game's action mapping. It acts deterministically unless told otherwise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml
from redgraf_env.agents.attacks import Attack

from redgraf_env.envs import AttackGame, EnvOptions
from redgraf_env.errors import ConfigurationError
from redgraf_env.simulator import Simulator, State

ALGOS = ("ppo", "sac", "td3")


def sb3_class(algo: str):
    import stable_baselines3 as sb3

    if algo not in ALGOS:
        raise ConfigurationError(f"unknown SB3 algorithm {algo!r}; choose one of {ALGOS}")
    return {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[algo]


class PolicyAttack(Attack):
    """``model`` predicts actions from observations passed through ``normalize`` (VecNormalize's ``normalize_obs``)."""

    name = "learned"

    def __init__(
        self,
        model,
        options: EnvOptions,
        mode: str,
        normalize: Callable[[np.ndarray], np.ndarray] | None = None,
        deterministic: bool = True,
    ) -> None:
        self.model, self.mode, self.normalize = model, mode, normalize
        self.options = replace(options, fresh_instances=False)
        self.deterministic = deterministic
        self._game: AttackGame | None = None
        self._sim: Simulator | None = None

    @classmethod
    def load(cls, path: str | Path, which: str = "best", deterministic: bool = True) -> PolicyAttack:
        """Load ``which`` ("best", falling back to "final" when no evaluation ran; "final"; or a checkpoint folder) of a
        ``redgraf train`` run folder."""
        from stable_baselines3.common.vec_env import VecNormalize

        run = Path(path)
        config = yaml.safe_load((run / "config.yaml").read_text())
        if which == "best" and not (run / "best").is_dir():
            which = "final"
        folder = run / which if (run / which).is_dir() else Path(which)
        if not (folder / "model.zip").exists():
            raise ConfigurationError(f"no model.zip in {folder}: train first, or pick 'best' / 'final'")
        model = sb3_class(config["algo"]).load(folder / "model.zip", device="cpu")
        normalize = None
        if (folder / "vecnormalize.pkl").exists():
            import pickle

            with open(folder / "vecnormalize.pkl", "rb") as fh:
                norm: VecNormalize = pickle.load(fh)
            normalize = norm.normalize_obs if norm.norm_obs else None
        return cls(model, EnvOptions(**config["env"]), config["mode"], normalize, deterministic=deterministic)

    def reset(self, sim, state, rng):
        if self._sim is not sim:
            game = AttackGame(sim.net.batch, replace(self.options, algorithm=sim.algorithm.name), seed=0)
            game._bind(list(sim.net.scenarios))
            if game.sim.net.max_in_degree != sim.net.max_in_degree:
                raise ConfigurationError("the policy's game and the simulator pad in-neighbour slots differently")
            self._game, self._sim = game, sim

    def __call__(self, sim: Simulator, state: State, rng: np.random.Generator):
        self.reset(sim, state, rng)
        game = self._game
        game.state = state
        game.t[:] = state.k % self.options.horizon
        joint = self.mode == "joint"
        obs = game.observations(joint)
        flat = obs if joint else obs.reshape(game.n_envs * game.n_agents, -1)
        if self.normalize is not None:
            flat = self.normalize(flat)
        action, _ = self.model.predict(flat.astype(np.float32), deterministic=self.deterministic)
        return game.messages(np.asarray(action).reshape(game.n_envs, game.n_agents, game.action_rows, game.d_msg))
