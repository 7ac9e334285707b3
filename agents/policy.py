"""A trained Stable-Baselines3 attacker behind the attack interface ``attack(sim, state, rng) -> Messages``.

The policy sees what it saw in training: the game's observation (``redgraf_env.game``) of the simulator's state,
normalised with the run's VecNormalize statistics, its time feature read as k mod horizon. Its actions become
messages through the game's action codec (``redgraf_env.game.decode``). It acts deterministically unless told
otherwise. The VecNormalize statistics are plain arrays and JSON (``save_normalizer``); SB3's model zip holds pickled
entries, which ``load_model`` replaces by what the run's configuration determines, so none is executed (SAC/TD3 replay
buffers, which ``--resume`` loads, remain pickles): load only run folders you trust all the same.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml
from redgraf_env.agents.attacks import Attack

from redgraf_env.errors import ConfigurationError
from redgraf_env.game import (
    EnvOptions,
    Game,
    GameState,
    Instances,
    bound_game,
    decode,
    observe,
    structured_actions,
)
from redgraf_env.simulator import Simulator, State

ALGOS = ("ppo", "sac", "td3")
NORMALIZER = ("vecnormalize.npz", "vecnormalize.json")
"""VecNormalize's statistics (arrays) and settings (JSON): no pickle."""
_SETTINGS = ("training", "norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")


def load_model(config: dict, path: Path, env=None, **kwargs):
    """SB3's ``load`` with every pickled entry of the zip's ``data`` replaced (``custom_objects``) by what the run's
    configuration determines (policy and buffer classes, spaces, schedules) or by nothing (the last observation and
    episode buffers, which ``redgraf train`` keeps in npz), so no pickle of the zip is executed; its tensors load with
    ``weights_only=True`` (SB3). ``env``: the VecEnv to attach, else spaces from a one-network view of the game."""
    from stable_baselines3.common.buffers import ReplayBuffer, RolloutBuffer
    from stable_baselines3.common.utils import FloatSchedule

    from redgraf_env.views.sb3_vec_env import AttackVecEnv

    algo = sb3_class(config["algo"])
    spaces = env if env is not None else AttackVecEnv(1, mode=config["mode"], **_options(config))
    hyper = config.get("hyperparams") or {}
    custom = {
        "policy_class": algo.policy_aliases["MlpPolicy"],
        "observation_space": spaces.observation_space,
        "action_space": spaces.action_space,
        "rollout_buffer_class": RolloutBuffer,
        "replay_buffer_class": ReplayBuffer,
        "lr_schedule": FloatSchedule(hyper.get("learning_rate", 3e-4)),
        "clip_range": FloatSchedule(hyper.get("clip_range", 0.2)),
        "_last_obs": None,
        "_last_episode_starts": None,
        "_last_original_obs": None,
        "ep_info_buffer": None,
        "ep_success_buffer": None,
    }
    return algo.load(path, env=env, device="cpu", custom_objects=custom, **kwargs)


def _options(config: dict) -> dict:
    from dataclasses import asdict

    return asdict(EnvOptions.from_config(config))


def save_normalizer(env, folder: Path) -> None:
    """Write a VecNormalize's running statistics and settings as ``NORMALIZER`` (atomically)."""
    from redgraf_env.io import atomic_write, npz_bytes, to_json

    arrays = {"returns": np.asarray(env.returns)}
    for key in ("obs_rms", "ret_rms"):
        rms = getattr(env, key)
        arrays |= {f"{key}_mean": rms.mean, f"{key}_var": rms.var, f"{key}_count": np.asarray(rms.count)}
    atomic_write(folder / NORMALIZER[0], npz_bytes(**arrays))
    atomic_write(folder / NORMALIZER[1], to_json({k: getattr(env, k) for k in _SETTINGS}))


def load_normalizer(folder: Path, venv=None):
    """With ``venv``: a VecNormalize around it holding the saved statistics; without: the observation normaliser
    (VecNormalize's formula clip((obs - mean) / sqrt(var + epsilon), +-clip_obs)), or None when obs were not
    normalised. ConfigurationError when the files are malformed."""
    import json

    from redgraf_env.io import load_npz

    try:
        arrays = load_npz(folder / NORMALIZER[0])
        settings = json.loads((folder / NORMALIZER[1]).read_text())
        mean, var = arrays["obs_rms_mean"], arrays["obs_rms_var"]
    except (OSError, ValueError, KeyError) as err:
        raise ConfigurationError(f"{folder}: unreadable VecNormalize statistics ({err})") from None
    if venv is None:
        if not settings["norm_obs"]:
            return None
        scale = np.sqrt(var + settings["epsilon"])
        clip = settings["clip_obs"]
        return lambda obs: np.clip((obs - mean) / scale, -clip, clip)
    from stable_baselines3.common.vec_env import VecNormalize

    env = VecNormalize(venv, **{k: v for k, v in settings.items() if k != "training"})
    env.training = settings["training"]
    for key in ("obs_rms", "ret_rms"):
        rms = getattr(env, key)
        rms.mean, rms.var = arrays[f"{key}_mean"], arrays[f"{key}_var"]
        rms.count = float(arrays[f"{key}_count"])
    env.returns = arrays["returns"]
    return env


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
        self.options = options
        self.deterministic = deterministic
        self._bound: tuple[Simulator, Game, Instances] | None = None

    @classmethod
    def load(cls, path: str | Path, which: str = "best", deterministic: bool = True) -> PolicyAttack:
        """Load ``which`` ("best", falling back to "final" when no evaluation ran; "final"; or a checkpoint folder under
        ``checkpoints/``) of a ``redgraf train`` run folder (trusted: see the module docstring). Only folders inside
        the run folder are read."""
        run = Path(path).resolve()
        config = yaml.safe_load((run / "config.yaml").read_text())
        if which == "best" and not (run / "best").is_dir():
            which = "final"
        folder = (run / which).resolve()
        if run not in folder.parents:
            raise ConfigurationError(f"{which!r} is outside the run folder {run}: only its own models are loaded")
        if not (folder / "model.zip").exists():
            raise ConfigurationError(f"no model.zip in {folder}: train first, or pick 'best' / 'final'")
        model = load_model(config, folder / "model.zip")
        normalize = load_normalizer(folder) if (folder / NORMALIZER[0]).exists() else None
        return cls(model, EnvOptions.from_config(config), config["mode"], normalize, deterministic=deterministic)

    def reset(self, sim, state, rng):
        """Bind the policy's game to the simulator's networks (the same action rows and observations as in
        training, whichever options it was trained with)."""
        if self._bound is None or self._bound[0] is not sim:
            self._bound = (sim, *bound_game(self.options, sim))

    def __call__(self, sim: Simulator, state: State, rng: np.random.Generator):
        self.reset(sim, state, rng)
        _, game, inst = self._bound
        t = np.full(game.n_envs, state.k % self.options.horizon)
        gstate = GameState(inst, state, t, np.zeros(game.n_envs))
        joint = self.mode == "joint"
        obs = observe(game, gstate, joint)
        flat = obs if joint else obs.reshape(game.n_envs * game.n_agents, -1)
        if self.normalize is not None:
            flat = self.normalize(flat)
        action, _ = self.model.predict(flat.astype(np.float32), deterministic=self.deterministic)
        actions = structured_actions(game, np.asarray(action).reshape(game.n_envs, game.n_agents, game.action_size))
        return decode(game, inst, state, actions)
