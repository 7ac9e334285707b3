"""``redgraf train``: a Stable-Baselines3 attacker on the native AttackVecEnv, resumable after any crash.

Resume = uninterrupted: checkpoints are taken at a rollout's start, after the previous update, with the game's states,
SB3's last observation and the gSDE noise of that rollout, so a PPO run killed and resumed ends with the weights of the
run that never stopped (a test checks it). Runs on fresh instances resume with new episodes (the batch's instances are
not saved); SAC/TD3 resume with their replay buffer, not bit for bit.

A run folder holds ``config.yaml`` (the resolved configuration), ``tb/`` (tensorboard), ``checkpoints/`` (every
``checkpoint_freq`` steps: model, VecNormalize statistics, replay buffer for SAC/TD3, the RNG states; written to a
temporary folder with a ``checksums.json`` of its files, renamed, then published by atomically replacing
``checkpoints/latest``), ``best/`` (the model with the highest steady-state max_i ||x_i - x*|| under the same
evaluation as ``redgraf attack``), ``final/``, ``evaluations.jsonl`` and ``status.json``. ``--resume`` continues from
``checkpoints/latest``, or from the previous checkpoint when that one's files do not match their checksums.

What can run code: SB3's ``model.zip`` and the SAC/TD3 replay buffer are pickles (SB3's formats); the project's own
state (VecNormalize statistics, RNG states) is .npz (``allow_pickle=False``) and JSON. Resume only trusted run folders.
"""

from __future__ import annotations

import json
import random
import re
import shutil
from collections.abc import Callable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rich.console import Console

from redgraf_env.agents.envs import make_vec_env
from redgraf_env.agents.policy import (
    REPLAY,
    PolicyAttack,
    load_model,
    load_normalizer,
    load_replay,
    make_model,
    read_config,
    replay_arrays,
    save_normalizer,
    sb3_class,
)
from redgraf_env.errors import ConfigurationError
from redgraf_env.evaluation import evaluate
from redgraf_env.game import EnvOptions, GameState, make_game, scenario_of, validation_scenarios
from redgraf_env.io import (
    atomic_write,
    bad_file,
    inside,
    load_npz,
    npz_bytes,
    publish_folder,
    settle_folder,
    staging,
    to_json,
    write_checksums,
    writer,
)
from redgraf_env.simulator import State
from redgraf_env.tasks import get_task
from redgraf_env.train.clone import DEFAULTS as CLONE_DEFAULTS
from redgraf_env.train.clone import TEACHERS as CLONE_TEACHERS
from redgraf_env.train.clone import check_settings as check_clone
from redgraf_env.train.clone import clone, set_constant, unwrapped
from redgraf_env.train.output import make_console, provenance

CONFIG_DIR = Path(str(resources.files("redgraf_env.train").joinpath("configs")))
OFF_POLICY = ("sac", "td3")


# --- configuration --------------------------------------------------------------------------------------------------


def _merge(base: dict, extra: dict) -> dict:
    out = dict(base)
    for key, value in extra.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def _read_yaml(path: Path, what: str) -> dict:
    """A YAML mapping from ``path``; a missing file, bad YAML or a non-mapping is a ConfigurationError naming it."""
    try:
        value = yaml.safe_load(Path(path).read_text())
    except OSError as err:
        raise ConfigurationError(f"{what} {path}: {err.strerror or err}") from None
    except yaml.YAMLError as err:
        raise ConfigurationError(f"{what} {path} is not valid YAML: {str(err).splitlines()[0]}") from None
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigurationError(f"{what} {path} must hold a mapping of options, not a {type(value).__name__}")
    return value


RUN_KEYS = ("algorithm", "scenario", "seed", "instance_seed", "timesteps", "task")
"""Top-level configuration keys set from the command line beside the YAML's own."""
EVAL_KEYS = ("freq", "episodes", "steps", "instances")
"""``eval``: every ``freq`` steps the callback scores the policy on ``episodes`` x ``steps`` (steady max_i ||x_i -
x*||) and keeps the best; on the run's instance, or with ``fresh_instances`` and ``instances: K`` on K instances of the
training range (``redgraf_env.game.validation_scenarios``)."""

ACTOR_INITS = ("sb3", "zero")
"""``hyperparams.actor_init``: ``sb3``, SB3's own initialisation (PPO's action layer near zero, SAC's and TD3's
actors anywhere in the action box); ``zero``, the actor's output layer set to zero, so the untrained policy's
deterministic action is 0, in ``action_mode: residual`` the base attack itself (residual policy learning starts from
the base; SAC still explores round it)."""


def _check_keys(config: dict, defaults: dict) -> None:
    """Unknown keys, at the top level, under ``eval`` and ``normalize`` and among the SB3 algorithm's arguments, are a
    ConfigurationError naming them (``env`` is checked by EnvOptions)."""
    import inspect

    from stable_baselines3.common.vec_env import VecNormalize

    sections = {
        "": (config, set(defaults) | set(RUN_KEYS) | {"clone"}),
        "eval.": (config.get("eval") or {}, set(EVAL_KEYS)),
        "clone.": (config.get("clone") or {}, set(CLONE_DEFAULTS)),
        "normalize.": (config.get("normalize") or {}, set(inspect.signature(VecNormalize).parameters) - {"venv"}),
        "hyperparams.": (
            config.get("hyperparams") or {},
            set(inspect.signature(sb3_class(config["algo"])).parameters) - {"policy", "env"}
            | {"action_noise_std", "actor_init"},
        ),
    }
    if not isinstance(config.get("env", {}), dict):
        raise ConfigurationError(
            f"configuration key 'env' must be a mapping of environment options, got {config['env']!r}"
        )
    for prefix, (values, known) in sections.items():
        if not isinstance(values, dict):
            raise ConfigurationError(f"configuration key {prefix[:-1]!r} must be a mapping, got {values!r}")
        unknown = sorted(set(values) - known)
        if unknown:
            raise ConfigurationError(
                f"unknown configuration keys {[prefix + k for k in unknown]}; valid ones are {sorted(known)}"
            )
    init = (config.get("hyperparams") or {}).get("actor_init", "sb3")
    if init not in ACTOR_INITS:
        raise ConfigurationError(f"hyperparams.actor_init must be one of {ACTOR_INITS}, got {init!r}")


COUNTS = {
    "": {"timesteps": 1, "n_envs": 1, "checkpoint_freq": 1},
    "eval.": {"freq": 1, "episodes": 1, "steps": 1},
    "hyperparams.": {"n_steps": 1, "batch_size": 1, "n_epochs": 1, "buffer_size": 1, "learning_starts": 0},
}
"""Integer settings and their least values."""
POSITIVE = ("learning_rate", "gamma", "tau", "gae_lambda", "clip_range", "vf_coef", "max_grad_norm")
"""Hyperparameters that are finite numbers > 0 (SB3 accepts some out-of-range values and trains on NaN)."""


def _check_values(config: dict) -> None:
    """Each count an integer of at least its least value (``COUNTS``), each of ``POSITIVE`` a finite number > 0,
    every other numeric hyperparameter finite, ``policy_kwargs.net_arch`` positive layer widths: a ConfigurationError
    naming the key and what is allowed, before anything is built."""
    hyper = config.get("hyperparams") or {}
    for prefix, counts in COUNTS.items():
        values = {"": config, "eval.": config.get("eval") or {}, "hyperparams.": hyper}[prefix]
        for key, low in counts.items():
            if key in values:
                v = values[key]
                if isinstance(v, bool) or not isinstance(v, int) or v < low:
                    raise ConfigurationError(f"{prefix}{key} must be an integer >= {low}, got {v!r}")
    for key, v in hyper.items():
        number = isinstance(v, int | float) and not isinstance(v, bool)
        if key in POSITIVE and not (number and np.isfinite(v) and v > 0):
            raise ConfigurationError(f"hyperparams.{key} must be a finite number > 0, got {v!r}")
        if number and not np.isfinite(v):
            raise ConfigurationError(f"hyperparams.{key} must be finite, got {v!r}")
    arch = (hyper.get("policy_kwargs") or {}).get("net_arch", [64])
    if isinstance(arch, dict):
        layers = [w for part in arch.values() for w in (part if isinstance(part, list) else [part])]
    else:
        layers = arch if isinstance(arch, list) else None
    if layers is None or not all(isinstance(w, int) and not isinstance(w, bool) and w >= 1 for w in layers):
        raise ConfigurationError(
            f"hyperparams.policy_kwargs.net_arch must list layer widths (integers >= 1), or map pi/vf (qf) to such "
            f"lists, got {arch!r}"
        )


Overrides = Mapping[str, Any] | Sequence[str]
"""Changes to a run's configuration: {"section.key": value} (typed values; the library's callers), or the command
line's ``key.sub=value`` strings (``--set``, read as YAML values by ``parse_overrides``)."""


def eval_every(timesteps: int) -> dict[str, int]:
    """The override that evaluates a run of ``timesteps`` steps at least four times (at most every 10,000 steps)."""
    return {"eval.freq": min(10_000, max(timesteps // 4, 1))}


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``key.sub=value`` strings (``--set``) as {"key.sub": value}, each value read as YAML (a later key wins)."""
    out: dict[str, Any] = {}
    for item in items:
        if not isinstance(item, str) or "=" not in item:
            raise ConfigurationError(f"overrides look like key.sub=value, got {item!r}")
        key, value = item.split("=", 1)
        out[key] = _scalar(value)
    return out


def load_config(algo: str, config_file: Path | None = None, overrides: Overrides = ()) -> dict:
    """The algorithm's YAML defaults, merged with ``config_file`` and the ``overrides`` (``Overrides``, applied in
    order); unknown keys are refused (``_check_keys``)."""
    path = CONFIG_DIR / f"{algo}.yaml"
    if not path.exists():
        raise ConfigurationError(
            f"no configuration for {algo!r}; available: {sorted(p.stem for p in CONFIG_DIR.glob('*.yaml'))}"
        )
    defaults = _read_yaml(path, "configuration")
    config = _merge(defaults, _read_yaml(config_file, "--config")) if config_file is not None else dict(defaults)
    changes = overrides if isinstance(overrides, Mapping) else parse_overrides(overrides)
    for key, value in changes.items():
        node: dict = config
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigurationError(f"override {key}={value!r}: {p!r} is not a section")
        node[leaf] = value
    _check_keys(config, defaults)
    return config


def scenario_overrides(options: dict) -> dict[str, Any]:
    """The overrides that give a run's environment these scenario options (``EnvOptions.scenario_options``)."""
    return {f"env.scenario_options.{key}": value for key, value in options.items()}


def _scalar(text: str) -> Any:
    """A YAML value; numbers such as ``1e-3`` (a string in YAML 1.1) become floats."""
    value = yaml.safe_load(text)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


# --- environment, model and their persistence ----------------------------------------------------------------------


def choose_base(config: dict, console: Console) -> str:
    """``base_attack: auto``: the ``RESIDUAL_BASES`` attack with the largest steady max_i ||x_i - x*|| on the run's
    instance under its evaluation protocol (recorded in ``config.yaml`` in place of "auto")."""
    from redgraf_env.agents import make_attack
    from redgraf_env.agents.registry import RESIDUAL_BASES

    options = EnvOptions.from_config({**config, "env": {**config["env"], "base_attack": RESIDUAL_BASES[0]}})
    scenario, ev = scenario_of(options), config["eval"]
    with console.status("residual actions: scoring the base attacks"):
        scores = {
            name: evaluate(
                scenario, options.algorithm, make_attack(name), ev["episodes"], ev["steps"], config["seed"]
            ).mean("max_dist")
            for name in RESIDUAL_BASES
        }
    best = max(scores, key=scores.get)
    console.print(
        f"residual actions over {best} ({scores[best]:.4g}; "
        + ", ".join(f"{n} {v:.3g}" for n, v in sorted(scores.items(), key=lambda kv: -kv[1])[1:4])
        + ", ...)"
    )
    return best


def build_env(config: dict):
    from dataclasses import asdict

    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    options = asdict(EnvOptions.from_config(config))
    venv = make_vec_env(config["n_envs"], mode=config["mode"], seed=config["seed"], **options)
    norm = config.get("normalize") or {}
    return VecNormalize(VecMonitor(venv), **norm) if norm else VecMonitor(venv)


def build_model(config: dict, env, tb: Path):
    """A new model of the run (``make_model``) with its actor initialised as ``hyperparams.actor_init`` says."""
    model = make_model(config, env, str(tb))
    if (config.get("hyperparams") or {}).get("actor_init", "sb3") == "zero":
        set_constant(model, np.zeros(env.action_space.shape))
    return model


def _rng_files(model, env) -> tuple[str, bytes]:
    """The RNG states as (JSON, npz bytes): numpy's legacy MT19937 and torch's as arrays, Python's and the game's
    PCG64 as JSON (integers as strings: PCG64's are 128-bit)."""
    import torch

    kind, keys, pos, has_gauss, gauss = np.random.get_state()
    version, internal, gauss_next = random.getstate()
    game = unwrapped(env).rng.bit_generator.state
    meta = {
        "numpy": {"kind": kind, "pos": int(pos), "has_gauss": int(has_gauss), "cached_gaussian": float(gauss)},
        "python": {"version": version, "gauss_next": gauss_next},
        "game": {**game, "state": {k: str(v) for k, v in game["state"].items()}},
        "num_timesteps": int(model.num_timesteps),
    }
    arrays = {"numpy_keys": keys, "python_internal": np.array(internal, dtype=np.uint64)}
    arrays["torch"] = torch.get_rng_state().numpy()
    return to_json(meta), npz_bytes(**arrays)


def _resume_arrays(model, env, drawn: bool) -> dict[str, np.ndarray]:
    """What a run in the middle of training holds besides weights and RNGs (after an update): the game's states,
    SB3's last observation and episode starts, and, when ``drawn`` (taken at a rollout's start, after SB3 drew that
    rollout's gSDE noise), the exploration matrices that the resumed run's first rollout must put back."""
    game = unwrapped(env)._state
    arrays = {
        "x": game.sim.x,
        "k": np.asarray(game.sim.k),
        "t": game.t,
        "last": game.last,
        "last_obs": np.asarray(model._last_obs),
        "last_episode_starts": np.asarray(model._last_episode_starts),
    }
    if game.sim.y is not None:
        arrays["y"] = game.sim.y
    if getattr(model, "_last_original_obs", None) is not None:
        arrays["last_original_obs"] = np.asarray(model._last_original_obs)
    arrays["drawn"] = np.asarray(drawn)
    dist = getattr(model.policy, "action_dist", None)
    if drawn and getattr(dist, "exploration_mat", None) is not None:
        arrays["exploration_mat"] = dist.exploration_mat.detach().numpy()
        arrays["exploration_matrices"] = dist.exploration_matrices.detach().numpy()
    return arrays


def _restore_run(folder: Path, model, env) -> dict[str, np.ndarray]:
    """Put the game's states and SB3's last observation back (``_resume_arrays``); returns the arrays the first
    rollout must restore after SB3 has drawn its noise (``RunCallback``)."""
    arrays = load_npz(folder / "resume.npz")
    base = unwrapped(env)
    if base.game.fixed is None:  # fresh instances: the batch's instances are not saved, so SB3 starts new episodes
        return {"drawn": np.asarray(False)}
    sim = State(arrays["x"], arrays.get("y"), int(arrays["k"]))
    base._state = GameState(base.game.fixed, sim, arrays["t"], arrays["last"])
    model._last_obs = arrays["last_obs"]
    model._last_episode_starts = arrays["last_episode_starts"]
    if "last_original_obs" in arrays:
        model._last_original_obs = arrays["last_original_obs"]
    return arrays


def _restore_rng(folder: Path, env) -> int:
    """Set the RNG states saved by ``_rng_files``; returns the step count."""
    import torch

    meta = json.loads((folder / "rng.json").read_text())
    arrays = load_npz(folder / "rng.npz")
    n = meta["numpy"]
    np.random.set_state((n["kind"], arrays["numpy_keys"], n["pos"], n["has_gauss"], n["cached_gaussian"]))
    p = meta["python"]
    random.setstate((p["version"], tuple(int(v) for v in arrays["python_internal"]), p["gauss_next"]))
    torch.set_rng_state(torch.from_numpy(arrays["torch"]))
    game = meta["game"]
    base = unwrapped(env)
    base.rng = np.random.Generator(getattr(np.random, game["bit_generator"])())
    base.rng.bit_generator.state = {**game, "state": {k: int(v) for k, v in game["state"].items()}}
    return int(meta["num_timesteps"])


BUNDLES = ("final", "best", "cloned")
"""The model folders of a run besides its checkpoints, each replaced whole (``redgraf_env.io.publish_folder``)."""


def save_bundle(
    folder: Path,
    model,
    env,
    replay_buffer: bool = False,
    rng_states: bool = False,
    drawn: bool = False,
    files: dict[str, str] | None = None,
    best: Path | None = None,
) -> None:
    """Write model (+ VecNormalize statistics, + replay buffer, + RNG states and the run's resume state, + ``files``
    {name: text}, + a copy of the folder ``best`` when it exists) and their checksums into a fresh folder, then
    publish it in place of ``folder`` (a crash leaves the old folder or the new one: ``redgraf_env.io.settle_folder``)."""
    tmp = staging(folder)
    if best is not None and best.is_dir():
        shutil.copytree(best, tmp / "best")
    model.save(tmp / "model.zip")
    if hasattr(env, "obs_rms"):
        save_normalizer(env, tmp)
    if replay_buffer:
        atomic_write(tmp / REPLAY, npz_bytes(**replay_arrays(model)))
    if rng_states:
        meta, arrays = _rng_files(model, env)
        atomic_write(tmp / "rng.json", meta)
        atomic_write(tmp / "rng.npz", arrays)
        atomic_write(tmp / "resume.npz", npz_bytes(**_resume_arrays(model, env, drawn)))
    for name, text in (files or {}).items():
        atomic_write(tmp / name, text)
    write_checksums(tmp)
    publish_folder(tmp, folder)


CHECKPOINT = re.compile(r"step-\d{10}")
"""The name of a checkpoint folder under ``checkpoints/`` (``latest`` must name one: no path leaves the run)."""


def save_checkpoint(root: Path, model, env, off_policy: bool, drawn: bool = False) -> Path:
    """A checkpoint of the run at its step count, holding a copy of ``best/`` as it is now (a resumed run puts it
    back, so what a killed run's dead timeline kept never outlives it)."""
    ckpts = root / "checkpoints"
    ckpts.mkdir(parents=True, exist_ok=True)
    name = f"step-{model.num_timesteps:010d}"
    save_bundle(ckpts / name, model, env, replay_buffer=off_policy, rng_states=True, drawn=drawn, best=root / "best")
    atomic_write(ckpts / "latest", name)
    for old in sorted(p for p in ckpts.glob("step-*") if CHECKPOINT.fullmatch(p.name))[:-2]:
        shutil.rmtree(old, ignore_errors=True)  # the newest two stay: the fallback of a damaged latest one
    return ckpts / name


def _pointer(ckpts: Path) -> str | None:
    """The checkpoint ``latest`` names, if it names one in the ``CHECKPOINT`` form."""
    try:
        name = inside(ckpts, "latest").read_text().strip()
    except (OSError, UnicodeDecodeError):
        return None
    return name if CHECKPOINT.fullmatch(name) else None


def _damage(folder: Path) -> str | None:
    """What is wrong with a checkpoint folder (a symbolic link, a file that differs from its checksums, a damaged
    copy of ``best/``), or None."""
    best = folder / "best"
    if folder.is_symlink() or best.is_symlink():
        return "a symbolic link: only the run's own files are read"
    if not folder.is_dir():
        return "not a folder"
    bad = bad_file(folder)
    if bad is None and best.exists():
        inner = bad_file(best)
        bad = None if inner is None else f"best/{inner}"
    return bad


def good_checkpoint(root: Path, console: Console | None = None) -> Path:
    """The newest intact checkpoint: the one ``latest`` names when its files match their checksums, else the newest
    other that does (each bad one named on ``console``). Symbolic links are refused (no path leaves the run).
    ConfigurationError when there is none."""
    ckpts = inside(root, "checkpoints")
    latest = _pointer(ckpts)
    others = sorted((p.name for p in ckpts.glob("step-*") if CHECKPOINT.fullmatch(p.name)), reverse=True)
    candidates = ([latest] if latest else []) + [n for n in others if n != latest]
    if not candidates:
        raise ConfigurationError(f"--resume: no checkpoint in {ckpts} yet; start without --resume")
    for name in candidates:
        bad = _damage(ckpts / name)
        if bad is None:
            return ckpts / name
        if console is not None:
            console.print(f"[yellow]checkpoint {ckpts / name} is damaged ({bad}); trying the previous one[/]")
    raise ConfigurationError(f"--resume: every checkpoint in {ckpts} is damaged; start again with --overwrite")


def _rewind(root: Path, folder: Path, step: int) -> None:
    """Make the run folder what it was at the checkpoint ``folder`` (step ``step``): ``best/`` as the checkpoint kept
    it (or none), and ``evaluations.jsonl`` without the rows written after it (a killed run's dead timeline)."""
    if (folder / "best").is_dir():
        tmp = staging(root / "best")
        shutil.rmtree(tmp)
        shutil.copytree(folder / "best", tmp)
        publish_folder(tmp, root / "best")
    else:
        shutil.rmtree(root / "best", ignore_errors=True)
    log = root / "evaluations.jsonl"
    if log.exists():
        kept = []
        for line in log.read_text().splitlines():
            try:
                row = json.loads(line)
            except ValueError:
                continue  # a row the kill cut short
            if isinstance(row, dict) and isinstance(row.get("timesteps"), int) and row["timesteps"] <= step:
                kept.append(line + "\n")
        atomic_write(log, "".join(kept))


def load_checkpoint(root: Path, config: dict, tb: Path, console: Console | None = None):
    """Model and env restored from the newest intact checkpoint (``good_checkpoint``), with buffers, RNG states, the
    game's states and SB3's last observation, and the run folder rewound to it (``_rewind``): (model, env, step,
    what the first rollout restores)."""
    folder = good_checkpoint(root, console)
    env = build_env(config)
    if hasattr(env, "obs_rms"):
        env = load_normalizer(folder, env.venv)
    model = load_model(config, folder / "model.zip", env=env, tensorboard_log=str(tb))
    if (folder / REPLAY).exists():
        load_replay(model, folder / REPLAY)
    start = _restore_rng(folder, env)
    _rewind(root, folder, start)
    pending = _restore_run(folder, model, env)
    if not bool(pending.pop("drawn")):
        return model, env, start, None  # taken at the end of a run: the next rollout draws its noise as usual
    pending["torch_rng"] = load_npz(folder / "rng.npz")["torch"]
    return model, env, start, pending


# --- the callback: checkpoints, evaluation, status -----------------------------------------------------------------


def _wandb_run(out: Path, config: dict):
    """An offline Weights & Biases run in ``out/wandb`` that syncs TensorBoard's scalars (ConfigurationError when
    wandb is not installed: it is optional)."""
    try:
        import wandb
    except ImportError:
        raise ConfigurationError(
            "--wandb needs the wandb package (pip install wandb); TensorBoard logs are always written"
        ) from None
    (out / "wandb").mkdir(parents=True, exist_ok=True)
    return wandb.init(
        project="redgraf-env", name=out.name, dir=str(out), mode="offline", config=config, sync_tensorboard=True
    )


def _progress(console: Console, target: int):
    """A rich progress bar of the run's steps against its total target, ending at the target (SB3 collects whole
    rollouts, so the step count may pass it)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn, TimeRemainingColumn
    from stable_baselines3.common.callbacks import BaseCallback

    class ProgressCallback(BaseCallback):
        def _on_training_start(self) -> None:
            columns = (BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn())
            self.bar = Progress("training", *columns, console=console, transient=False)
            self.task = self.bar.add_task("steps", total=target, completed=min(self.model.num_timesteps, target))
            self.bar.start()

        def _on_step(self) -> bool:
            self.bar.update(self.task, completed=min(self.model.num_timesteps, target))
            return True

        def _on_training_end(self) -> None:
            self.bar.update(self.task, completed=min(self.model.num_timesteps, target))
            self.bar.stop()

    return ProgressCallback()


def best_score(root: Path) -> float:
    """The evaluation of the run's ``best/`` model (-inf when there is none); ConfigurationError when its
    ``eval.json`` is unreadable."""
    path = inside(root, "best", "eval.json")
    if not path.exists():
        return -np.inf
    try:
        value = json.loads(path.read_text())["max_dist"]["mean"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ConfigurationError(f"{path} is not a readable evaluation record ({type(err).__name__}: {err})") from None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigurationError(f"{path}: max_dist.mean must be a number, got {value!r}")
    return float(value)


def _callback(
    root: Path,
    config: dict,
    off_policy: bool,
    pending: dict | None = None,
    on_evaluation: Callable[[int, dict], None] | None = None,
):
    from stable_baselines3.common.callbacks import BaseCallback

    options = EnvOptions.from_config(config)
    ev = config["eval"]
    scenario = scenario_of(options)  # the game trained on: the same instance, options and weights
    k = ev.get("instances")
    if k is not None:
        if not options.fresh_instances or isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise ConfigurationError(
                f"eval.instances={k!r} scores a fresh-instance run on that many (an integer >= 1) instances of its "
                "training range: it needs env.fresh_instances"
            )
        scenario = validation_scenarios(make_game(options, 1), k)

    class RunCallback(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.best = best_score(root)
            self.next_ckpt = self.next_eval = self.last_status = 0

        def _on_training_start(self) -> None:
            """The schedules are multiples of their frequencies counted from step 0, so a resumed run evaluates and
            checkpoints at the steps the uninterrupted run would (a new run scores its initial policy first)."""
            t = self.model.num_timesteps
            self.next_ckpt = (t // config["checkpoint_freq"] + 1) * config["checkpoint_freq"]
            self.next_eval = (t // ev["freq"] + 1) * ev["freq"] if t else 0

        def _on_rollout_start(self) -> None:
            """Checkpoints are taken here, after the previous update: a resumed run continues exactly (its first
            rollout puts back the torch RNG and gSDE noise the uninterrupted run had drawn at this point)."""
            if pending:
                import torch

                torch.set_rng_state(torch.from_numpy(pending.pop("torch_rng")))
                dist = getattr(self.model.policy, "action_dist", None)
                if "exploration_mat" in pending and dist is not None:
                    dist.exploration_mat = torch.from_numpy(pending.pop("exploration_mat"))
                    dist.exploration_matrices = torch.from_numpy(pending.pop("exploration_matrices"))
                pending.clear()
            t = self.model.num_timesteps
            if t >= self.next_ckpt:
                while self.next_ckpt <= t:
                    self.next_ckpt += config["checkpoint_freq"]
                save_checkpoint(root, self.model, self.model.get_env(), off_policy, drawn=True)

        def evaluate(self) -> dict:
            env = self.model.get_env()  # evaluation runs inside the callback: the statistics do not move meanwhile
            normalize = env.normalize_obs if hasattr(env, "obs_rms") else None
            attack = PolicyAttack(self.model, options, config["mode"], normalize)
            result = evaluate(
                scenario,
                options.algorithm,
                attack,
                ev["episodes"],
                ev["steps"],
                config["seed"],
                weights=options.weights,
            )
            return result.summary()

        def _on_step(self) -> bool:
            t = self.model.num_timesteps
            if t >= self.next_eval:
                while self.next_eval <= t:
                    self.next_eval += ev["freq"]
                summary = self.evaluate()
                for key, value in summary.items():
                    if value is not None:
                        self.logger.record(f"eval/{key}", value["mean"])
                with open(root / "evaluations.jsonl", "a") as fh:
                    fh.write(to_json({"timesteps": t, **summary}, indent=None) + "\n")
                if summary["max_dist"]["mean"] > self.best:
                    self.best = summary["max_dist"]["mean"]
                    record = {"eval.json": to_json({"timesteps": t, **summary})}
                    save_bundle(root / "best", self.model, self.model.get_env(), files=record)
                if on_evaluation is not None:
                    on_evaluation(t, summary)
            return True

        def _on_rollout_end(self) -> None:
            t = self.model.num_timesteps
            if t - self.last_status >= 1000:
                self.last_status = t
                atomic_write(root / "status.json", to_json({"timesteps": t, "best": self.best}))

    return RunCallback()


RESUME_FIXED = ("algorithm", "algo", "scenario", "seed", "instance_seed", "n_envs", "mode", "task")
"""What ``--resume`` takes from the run's ``config.yaml``; a different value beside ``--resume`` is refused."""


def _resumed_config(out: Path, timesteps: int | None, given: dict[str, Any], instance: Path | None) -> dict:
    """The recorded configuration of the run in ``out``, its target moved to ``timesteps`` when given; ``given`` (the
    other settings passed beside ``--resume``, None where not passed) must match what was recorded."""
    config = read_config(out)
    if "task" in given and given["task"] is not None:
        given["task"] = get_task(given["task"]).id
    if instance is not None:
        given["instance"] = str(Path(instance).resolve())
    env = config.get("env") or {}
    recorded = {**config, "instance": env.get("instance"), "robustness_check": env.get("robustness_check", "strict")}
    conflicts = [
        f"{k}={v!r} (recorded: {recorded.get(k)!r})" for k, v in given.items() if v is not None and v != recorded.get(k)
    ]
    if conflicts:
        raise ConfigurationError(
            f"--resume continues the run recorded in {out / 'config.yaml'}; these settings differ from it: "
            + ", ".join(conflicts)
            + ". Drop them, or start a new run in another --out"
        )
    if timesteps is not None:
        config["timesteps"] = timesteps
    return config


def _new_config(
    algo: str,
    config_file: Path | None,
    overrides: Overrides,
    run: dict[str, Any],
    instance: Path | None,
    robustness_check: str,
    task: str | None,
    console: Console,
) -> dict:
    """A new run's resolved configuration, checked (``_check_keys``, ``_check_values``, the clone settings and the
    scenario itself) before anything is written."""
    config = load_config(algo, config_file, overrides)
    config.update({k: v for k, v in run.items() if v is not None})
    if instance is not None:
        config["env"]["instance"] = str(Path(instance).resolve())
    config["env"]["robustness_check"] = robustness_check
    if task is not None:
        frozen = get_task(task)
        if instance is not None or (overrides and any(o.startswith("env.") for o in overrides)):
            raise ConfigurationError(f"task {frozen.id} freezes the environment: drop --instance and env.* settings")
        options = json.loads(json.dumps(frozen.options()))  # YAML-safe (lists for tuples)
        config.update(task=frozen.id, **{k: options.pop(k) for k in ("algorithm", "scenario", "instance_seed")})
        config["env"] = options
    _check_values(config)
    check_clone(config)
    if config["env"].get("base_attack") == "auto":  # only a residual codec reads its base
        residual = config["env"].get("action_mode", EnvOptions.action_mode) == "residual"
        config["env"]["base_attack"] = choose_base(config, console) if residual else EnvOptions.base_attack
    scenario_of(EnvOptions.from_config(config))  # explained errors (options, instance, robustness) before training
    return config


def train(
    algorithm: str | None = None,
    algo: str | None = None,
    scenario: str | None = None,
    timesteps: int | None = None,
    n_envs: int | None = None,
    mode: str | None = None,
    seed: int | None = None,
    out: Path = Path("runs/train"),
    config_file: Path | None = None,
    overrides: Overrides = (),
    resume: bool = False,
    instance_seed: int | None = None,
    progress_bar: bool = True,
    console: Console | None = None,
    instance: Path | None = None,
    robustness_check: str = "strict",
    overwrite: bool = False,
    task: str | None = None,
    on_evaluation: Callable[[int, dict], None] | None = None,
    wandb: bool = False,
) -> dict[str, Any]:
    """Train (or resume) an attacker; returns the run's summary (also written to ``out/summary.json``).

    A new run defaults to ``algorithm="cwtm"``, ``algo="ppo"``, ``scenario="paper"``, ``seed=0``,
    ``instance_seed=44`` and ``timesteps=100_000`` (the run's total target). ``resume`` continues the run recorded in
    ``out`` (keeping its target unless ``timesteps`` is given); any other setting given beside it must equal the
    recorded one, and ``config_file``, ``overrides``, ``overwrite`` are refused. A new run refuses a folder that holds
    one (its best model would be mixed with the new run's) unless ``overwrite``, which deletes it first; a new run
    that fails before training leaves nothing behind. One process at a time writes ``out`` (``redgraf_env.io.writer``).

    ``instance``: an instance file (``redgraf_env.instance``) in place of ``scenario`` and ``instance_seed``; it is
    recorded as the environment option ``env.instance`` (an absolute path). ``robustness_check`` is recorded as
    ``env.robustness_check`` (``--allow-weak-graph``: "warn").

    ``task``: a benchmark task id (``redgraf_env.tasks``) in place of ``algorithm``, ``scenario``, ``instance_seed``
    and the configuration's ``env`` section, which it freezes (recorded as ``task`` and ``env``).
    ``on_evaluation(timesteps, summary)`` is called after each of the callback's evaluations (what it raises stops
    the run: ``redgraf tune`` prunes trials so). ``wandb``: also log to Weights & Biases in offline mode (its files
    in ``out/wandb``, TensorBoard's scalars synced; ``wandb sync`` uploads them later), when wandb is installed."""
    import torch

    torch.set_num_threads(1)
    console = console or make_console()
    out = Path(out)
    given = dict(
        algorithm=algorithm,
        algo=algo,
        scenario=scenario,
        seed=seed,
        instance_seed=instance_seed,
        n_envs=n_envs,
        mode=mode,
        task=task,
    )
    if resume and (config_file is not None or overrides or overwrite):
        raise ConfigurationError(
            "--resume continues the recorded configuration: drop --config, --set and --overwrite (or start a new "
            "run in another --out)"
        )
    with writer(out, "redgraf train") as stale:
        if stale:
            console.print(f"[yellow]{stale}[/]")
        if resume:
            if not (out / "config.yaml").exists():
                raise ConfigurationError(f"--resume: {out} holds no run (no config.yaml); start without --resume")
            if robustness_check != "strict":
                given["robustness_check"] = robustness_check
            config = _resumed_config(out, timesteps, given, instance)
            return _learn(out, config, _setup(out, config, True, console), progress_bar, console, on_evaluation, wandb)
        if out.exists() and any(out.iterdir()):
            if not overwrite:
                raise ConfigurationError(
                    f"{out} already holds a run: continue it with --resume, or replace it with --overwrite"
                )
            shutil.rmtree(out)
        run = {**{k: v for k, v in given.items() if k not in ("algo", "task")}, "timesteps": timesteps}
        run = {
            **dict(algorithm="cwtm", scenario="paper", seed=0, instance_seed=44, timesteps=100_000),
            **{k: v for k, v in run.items() if v is not None},
        }
        config = _new_config(algo or "ppo", config_file, overrides, run, instance, robustness_check, task, console)
        try:
            out.mkdir(parents=True, exist_ok=True)
            atomic_write(out / "config.yaml", yaml.safe_dump(config, sort_keys=False))
            ready = _setup(out, config, False, console)
        except BaseException:
            shutil.rmtree(out, ignore_errors=True)  # a start that failed leaves nothing behind
            raise
        return _learn(out, config, ready, progress_bar, console, on_evaluation, wandb)


def _setup(out: Path, config: dict, resume: bool, console: Console) -> tuple:
    """The run's model and env, new or restored from its newest intact checkpoint, with interrupted swaps of its
    model folders settled first: (model, env, start step, what the first rollout restores)."""
    tb = out / "tb"
    for name in BUNDLES:
        settle_folder(inside(out, name))  # a swap that a kill interrupted: finished or rolled back
    if resume:
        model, env, start, pending = load_checkpoint(out, config, tb, console)
        atomic_write(out / "config.yaml", yaml.safe_dump(config, sort_keys=False))
        console.print(f"resuming {out} from step {start:,}")
    else:
        env = build_env(config)
        model, start, pending = build_model(config, env, tb), 0, None
        if any((config.get("clone") or {}).get(k) is not None for k in CLONE_TEACHERS):
            atomic_write(out / "clone.json", to_json(clone(model, env, config, console)))
            # the warm start as it was before RL (``load(out, which="cloned")``)
            save_bundle(out / "cloned", model, env)
    return model, env, start, pending


def _learn(
    out: Path,
    config: dict,
    ready: tuple,
    progress_bar: bool,
    console: Console,
    on_evaluation: Callable[[int, dict], None] | None,
    wandb: bool,
) -> dict[str, Any]:
    """Train the prepared run (``_setup``) to its target; write ``final/`` and ``summary.json``."""
    model, env, start, pending = ready
    off_policy = config["algo"] in OFF_POLICY
    remaining = max(config["timesteps"] - model.num_timesteps, 0)
    callback = _callback(out, config, off_policy, pending, on_evaluation)
    if remaining == 0:
        console.print(
            f"{out} has already trained {model.num_timesteps:,} steps (target {config['timesteps']:,}): "
            "nothing to do; give a larger --timesteps to continue"
        )
        if not (out / "final").is_dir():  # a kill after the end checkpoint: the final model is the checkpoint's
            save_bundle(out / "final", model, env)
    else:
        callbacks = [callback, _progress(console, config["timesteps"])] if progress_bar else [callback]
        tracker = _wandb_run(out, config) if wandb else None
        try:
            model.learn(remaining, callback=callbacks, reset_num_timesteps=start == 0, tb_log_name="run")
        finally:
            if tracker is not None:
                tracker.finish()
        save_checkpoint(out, model, env, off_policy)  # the end state: --resume with a larger target continues here
        save_bundle(out / "final", model, env)
    summary = {
        "timesteps": model.num_timesteps,
        "resumed_from": start,
        "best_max_dist": callback.best,
        "config": config,
        "provenance": provenance(),
    }
    atomic_write(out / "summary.json", to_json(summary))
    done = model.num_timesteps - start
    best = (
        "no evaluation yet"
        if not np.isfinite(callback.best)
        else f"best evaluation max_i ||x_i - x*|| {callback.best:.4g}"
    )
    console.print(
        f"trained {config['algo']} against {config['algorithm']}: {done:,} steps this call, {model.num_timesteps:,} in "
        f"all (target {config['timesteps']:,}); {best}; {out}"
    )
    return summary
