"""A trained Stable-Baselines3 attacker behind the attack interface ``attack(sim, state, rng) -> Messages``.

The policy sees what it saw in training: the game's observation (``redgraf_env.game``) of the simulator's state,
normalised with the run's VecNormalize statistics, its time feature read as k mod horizon. Its actions become
messages through the game's action codec (``redgraf_env.game.decode``). It acts deterministically unless told
otherwise.

Nothing loaded from a run folder can run code: the model is rebuilt from the run's ``config.yaml`` (``yaml.safe_load``)
and takes only the tensors of SB3's ``model.zip`` (``torch.load(weights_only=True)``) and a few plain numbers of its
JSON (``load_model``); SB3's pickled entries are never read. VecNormalize statistics, replay buffers and RNG states
are ``.npz`` of plain arrays (``allow_pickle=False``) and JSON. SB3's own ``PPO.load(".../model.zip")`` still works on
the zip, and unpickles it: use it only on files you trust.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

from redgraf_env.agents.base import Attack
from redgraf_env.agents.envs import make_base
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


MODEL_STATE = ("num_timesteps", "_n_updates", "_episode_num", "_current_progress_remaining")
"""The counters of SB3's zip ``data`` that a rebuilt model takes over (plain JSON numbers, type-checked)."""


def make_model(config: dict, env, tensorboard_log: str | None = None):
    """A new SB3 model of the run's configuration (``algo``, ``hyperparams``, ``seed``) on ``env``; TD3's action noise
    from ``hyperparams.action_noise_std`` (``actor_init`` is applied by ``redgraf train``)."""
    hyper = {k: v for k, v in (config.get("hyperparams") or {}).items() if k != "actor_init"}
    if config["algo"] == "td3":
        from stable_baselines3.common.noise import NormalActionNoise

        std = hyper.pop("action_noise_std", 0.1)
        shape = env.action_space.shape
        hyper["action_noise"] = NormalActionNoise(np.zeros(shape), std * np.ones(shape))
    try:
        return sb3_class(config["algo"])(
            "MlpPolicy", env, seed=config["seed"], tensorboard_log=tensorboard_log, device="cpu", verbose=0, **hyper
        )
    except (ValueError, TypeError, AssertionError, RuntimeError, OverflowError) as err:
        message = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ConfigurationError(f"{config['algo'].upper()} refused the hyperparameters {hyper}: {message}") from None


def load_model(config: dict, path: Path, env=None, tensorboard_log: str | None = None):
    """The run's SB3 model, rebuilt from its configuration (``make_model``), with the weights and optimiser states of
    the zip at ``path`` (tensors only: ``torch.load(weights_only=True)``) and the counters ``MODEL_STATE`` of its
    JSON ``data``. Nothing of the zip is unpickled: SB3's pickled entries (``:serialized:``) are never read, whatever
    they hold. ``env``: the VecEnv to attach, else a one-network view of the game (for its spaces)."""
    import json
    import zipfile

    from stable_baselines3.common.save_util import load_from_zip_file

    from redgraf_env.agents.envs import make_vec_env

    spaces = env if env is not None else make_vec_env(1, mode=config["mode"], seed=None, **_options(config))
    with warnings.catch_warnings():  # PPO's batch size against a one-network view's rollout: nothing rolls out here
        warnings.filterwarnings("ignore", message="You have specified a mini-batch size")
        model = make_model(config, spaces, tensorboard_log)
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data")) if "data" in archive.namelist() else {}
        _, params, variables = load_from_zip_file(path, load_data=False, device="cpu")
        model.set_parameters(params, exact_match=True, device="cpu")
    except Exception as err:  # a damaged or foreign zip: name the file, never run what it holds
        message = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ConfigurationError(f"{path} is not a model saved by redgraf train for this run: {message}") from None
    names = model._get_torch_save_params()[1]
    for name, value in (variables or {}).items():
        if name not in names or not hasattr(value, "data"):
            raise ConfigurationError(f"{path}: unexpected tensor {name!r} (expected {names})")
        target = model
        for attr in name.split("."):
            target = getattr(target, attr)
        target.data = value.data
    for key in MODEL_STATE:
        value = data.get(key, getattr(model, key)) if isinstance(data, dict) else None
        if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
            raise ConfigurationError(f"{path}: the model's {key} must be a finite number, got {value!r}")
        setattr(model, key, type(getattr(model, key))(value))
    return model


REPLAY = "replay_buffer.npz"
"""SAC/TD3's replay buffer in a checkpoint: its arrays and position, no pickle."""
_REPLAY_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def replay_arrays(model) -> dict[str, np.ndarray]:
    """The replay buffer's arrays and (pos, full), for ``npz_bytes``."""
    buffer = model.replay_buffer
    arrays = {k: getattr(buffer, k) for k in _REPLAY_ARRAYS if getattr(buffer, k, None) is not None}
    return arrays | {"pos": np.asarray(buffer.pos), "full": np.asarray(buffer.full)}


def load_replay(model, path: Path) -> None:
    """Fill the model's replay buffer from ``path`` (``replay_arrays``); shapes and dtypes must match the run's."""
    from redgraf_env.io import load_npz

    arrays = load_npz(path, "replay buffer")
    buffer = model.replay_buffer
    for key in (k for k in _REPLAY_ARRAYS if getattr(buffer, k, None) is not None):
        have, want = arrays.get(key), getattr(buffer, key)
        if have is None or have.shape != want.shape or have.dtype != want.dtype:
            got = "missing" if have is None else f"{have.dtype}{list(have.shape)}"
            raise ConfigurationError(f"{path}: {key} must be {want.dtype}{list(want.shape)}, got {got}")
        setattr(buffer, key, have)
    pos = arrays.get("pos")
    if pos is None or pos.shape != () or not 0 <= int(pos) < buffer.buffer_size:
        raise ConfigurationError(f"{path}: pos must be an integer in [0, {buffer.buffer_size})")
    buffer.pos, buffer.full = int(pos), bool(arrays.get("full", False))


def read_config(run: Path) -> dict:
    """A run folder's ``config.yaml`` (``yaml.safe_load``: no tags that build objects); ConfigurationError naming the
    file when it is missing, unreadable or not a run's mapping."""
    from redgraf_env.io import inside

    path = inside(run, "config.yaml")
    try:
        config = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigurationError(f"{run} holds no run (no config.yaml)") from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise ConfigurationError(f"{path} is not a readable run configuration: {str(err).splitlines()[0]}") from None
    missing = [k for k in ("algo", "mode", "seed", "env") if not isinstance(config, dict) or k not in config]
    if missing:
        raise ConfigurationError(f"{path} is not a run configuration: it lacks {missing}")
    return config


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
        if not isinstance(settings, dict) or set(settings) != set(_SETTINGS):
            raise ValueError(f"the settings must be a mapping of {list(_SETTINGS)}")
        if not all(isinstance(v, bool | int | float) for v in settings.values()):
            raise ValueError("the settings must be numbers and booleans")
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


class CodecAttack(Attack):
    """Actions of the game ``options`` turned into messages through its codec (``redgraf_env.game.decode``), for any
    simulator it is handed: how an attacker that acts as an RL agent plays outside the environment. Subclasses give
    ``actions(game, state, rng)``: (B, A, action_size) flat actions per network and agent."""

    def __init__(self, options: EnvOptions) -> None:
        self.options = options
        self._bound: tuple[Simulator, Game, Instances] | None = None

    def actions(self, game: Game, state: GameState, rng: np.random.Generator) -> np.ndarray:
        raise NotImplementedError

    def reset(self, sim, state, rng):
        """Bind the game to the simulator's networks (the same action rows and observations as in training,
        whichever options it was trained with)."""
        if self._bound is None or self._bound[0] is not sim:
            self._bound = (sim, *bound_game(self.options, sim, make_base(self.options)))

    def __call__(self, sim: Simulator, state: State, rng: np.random.Generator):
        self.reset(sim, state, rng)
        _, game, inst = self._bound
        t = np.full(game.n_envs, state.k % self.options.horizon)
        action = self.actions(game, GameState(inst, state, t, np.zeros(game.n_envs)), rng)
        return decode(game, inst, state, structured_actions(game, action))


class ConstantAction(CodecAttack):
    """The same action ``value`` in every coordinate, every step: 0 is the codec's zero action (``residual``: the
    base attack itself; ``oriented`` and ``box``: the midpoint of each receiver's honest values), named
    ``zero_action``; another value is named ``constant_action_<value>``."""

    def __init__(self, options: EnvOptions, value: float = 0.0) -> None:
        super().__init__(options)
        self.value = float(value)
        self.name = "zero_action" if self.value == 0 else f"constant_action_{self.value:g}"

    def actions(self, game: Game, state: GameState, rng: np.random.Generator) -> np.ndarray:
        return np.full((game.n_envs, game.n_agents, game.action_size), self.value)


class UniformAction(CodecAttack):
    """Actions drawn uniformly from [-1, 1] per coordinate, agent and step: an untrained stochastic policy."""

    name = "random_action"

    def actions(self, game: Game, state: GameState, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(-1.0, 1.0, (game.n_envs, game.n_agents, game.action_size))


class PolicyAttack(CodecAttack):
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
        super().__init__(options)
        self.model, self.mode, self.normalize = model, mode, normalize
        self.deterministic = deterministic

    @classmethod
    def load(cls, path: str | Path, which: str = "best", deterministic: bool = True) -> PolicyAttack:
        """Load ``which`` ("best", falling back to "final" when no evaluation ran; "final"; "cloned"; or a checkpoint
        folder under ``checkpoints/``) of a ``redgraf train`` run folder. Only files inside the run folder are read
        (no symbolic links), a swap of the folder that a crash interrupted is finished or rolled back first
        (``redgraf_env.io.settle_folder``), and nothing is unpickled (module docstring)."""
        from redgraf_env.io import inside, settle_folder

        run = Path(path).resolve()
        if not run.is_dir():
            raise ConfigurationError(f"no run folder {path}: give a folder written by redgraf train")
        config = read_config(run)
        if which == "best":
            settle_folder(inside(run, "best"))
            if not (run / "best").is_dir():
                which = "final"
        folder = inside(run, which)
        settle_folder(folder)
        zip_path = inside(run, which, "model.zip")
        if not zip_path.is_file():
            raise ConfigurationError(f"no model.zip in {folder}: train first, or pick 'best' / 'final'")
        model = load_model(config, zip_path)
        normalize = load_normalizer(folder) if inside(run, which, NORMALIZER[0]).exists() else None
        return cls(model, EnvOptions.from_config(config), config["mode"], normalize, deterministic=deterministic)

    def actions(self, game: Game, state: GameState, rng: np.random.Generator) -> np.ndarray:
        joint = self.mode == "joint"
        obs = observe(game, state, joint)
        flat = obs if joint else obs.reshape(game.n_envs * game.n_agents, -1)
        if self.normalize is not None:
            flat = self.normalize(flat)
        action, _ = self.model.predict(flat.astype(np.float32), deterministic=self.deterministic)
        return np.asarray(action).reshape(game.n_envs, game.n_agents, game.action_size)
