"""``redgraf train``: a Stable-Baselines3 attacker on the native AttackVecEnv, resumable after any crash.

A run folder holds ``config.yaml`` (the resolved configuration), ``tb/`` (tensorboard), ``checkpoints/`` (every
``checkpoint_freq`` steps: model, VecNormalize statistics, replay buffer for SAC/TD3, the RNG states; written to a
temporary folder, renamed, then published by atomically replacing ``checkpoints/latest``), ``best/`` (the model with
the highest steady-state max_i ||x_i - x*|| under the same evaluation as ``redgraf attack``), ``final/``,
``evaluations.jsonl`` and ``status.json``. ``--resume`` continues from ``checkpoints/latest``.
"""

from __future__ import annotations

import json
import os
import pickle
import random
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from redgraf_env.agents.policy import PolicyAttack, sb3_class
from redgraf_env.train.output import make_console
from rich.console import Console

from redgraf_env.envs import make_vec_env
from redgraf_env.errors import ConfigurationError
from redgraf_env.evaluation import evaluate
from redgraf_env.game import EnvOptions, scenario_of
from redgraf_env.io import atomic_write, to_json

CONFIG_DIR = Path(__file__).parent / "configs"
OFF_POLICY = ("sac", "td3")


# --- configuration --------------------------------------------------------------------------------------------------


def _merge(base: dict, extra: dict) -> dict:
    out = dict(base)
    for key, value in extra.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def load_config(algo: str, config_file: Path | None = None, overrides: list[str] | tuple[str, ...] = ()) -> dict:
    """The algorithm's YAML defaults, merged with ``config_file`` and ``key.sub=value`` overrides (YAML values)."""
    path = CONFIG_DIR / f"{algo}.yaml"
    if not path.exists():
        raise ConfigurationError(
            f"no configuration for {algo!r}; available: {sorted(p.stem for p in CONFIG_DIR.glob('*.yaml'))}"
        )
    config = yaml.safe_load(path.read_text())
    if config_file is not None:
        config = _merge(config, yaml.safe_load(Path(config_file).read_text()) or {})
    for item in overrides:
        if "=" not in item:
            raise ConfigurationError(f"overrides look like key.sub=value, got {item!r}")
        key, value = item.split("=", 1)
        node: dict = config
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = _scalar(value)
    return config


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


def build_env(config: dict):
    from dataclasses import asdict

    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    options = asdict(EnvOptions.from_config(config))
    venv = make_vec_env(config["n_envs"], mode=config["mode"], seed=config["seed"], **options)
    norm = config.get("normalize") or {}
    return VecNormalize(VecMonitor(venv), **norm) if norm else VecMonitor(venv)


def build_model(config: dict, env, tb: Path):
    hyper = dict(config["hyperparams"])
    if config["algo"] == "td3":
        from stable_baselines3.common.noise import NormalActionNoise

        std = hyper.pop("action_noise_std", 0.1)
        shape = env.action_space.shape
        hyper["action_noise"] = NormalActionNoise(np.zeros(shape), std * np.ones(shape))
    return sb3_class(config["algo"])(
        "MlpPolicy", env, seed=config["seed"], tensorboard_log=str(tb), device="cpu", verbose=0, **hyper
    )


def _base(env):
    """The AttackVecEnv under SB3's wrappers."""
    while hasattr(env, "venv"):
        env = env.venv
    return env


def save_bundle(folder: Path, model, env, replay_buffer: bool = False, rng_states: bool = False) -> None:
    """Write model (+ VecNormalize, + replay buffer, + RNG states) into a fresh folder, then move it into place."""
    import torch

    tmp = folder.with_name(f".{folder.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    model.save(tmp / "model.zip")
    if hasattr(env, "obs_rms"):
        env.save(tmp / "vecnormalize.pkl")
    if replay_buffer:
        model.save_replay_buffer(tmp / "replay_buffer.pkl")
    if rng_states:
        rng = {
            "numpy": np.random.get_state(),
            "python": random.getstate(),
            "torch": torch.get_rng_state(),
            "game": _base(env).rng.bit_generator.state,
            "num_timesteps": model.num_timesteps,
        }
        with open(tmp / "rng.pkl", "wb") as fh:
            pickle.dump(rng, fh)
    old = folder.with_name(f".{folder.name}.old")
    shutil.rmtree(old, ignore_errors=True)
    if folder.exists():
        os.replace(folder, old)
    os.replace(tmp, folder)
    shutil.rmtree(old, ignore_errors=True)


def save_checkpoint(root: Path, model, env, off_policy: bool) -> Path:
    ckpts = root / "checkpoints"
    ckpts.mkdir(parents=True, exist_ok=True)
    name = f"step-{model.num_timesteps:010d}"
    save_bundle(ckpts / name, model, env, replay_buffer=off_policy, rng_states=True)
    previous = (ckpts / "latest").read_text().strip() if (ckpts / "latest").exists() else None
    atomic_write(ckpts / "latest", name)
    for old in ckpts.glob("step-*"):
        if old.name not in (name, previous):
            shutil.rmtree(old, ignore_errors=True)
    return ckpts / name


def load_checkpoint(root: Path, config: dict, tb: Path):
    """Model and env restored from ``checkpoints/latest`` (with buffers and RNG states)."""
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    pointer = root / "checkpoints" / "latest"
    if not pointer.exists():
        raise ConfigurationError(f"--resume: no checkpoint in {root / 'checkpoints'} yet; start without --resume")
    folder = root / "checkpoints" / pointer.read_text().strip()
    env = build_env(config)
    if isinstance(env, VecNormalize):
        env = VecNormalize.load(str(folder / "vecnormalize.pkl"), env.venv)
    model = sb3_class(config["algo"]).load(folder / "model.zip", env=env, device="cpu", tensorboard_log=str(tb))
    if (folder / "replay_buffer.pkl").exists():
        model.load_replay_buffer(folder / "replay_buffer.pkl")
    with open(folder / "rng.pkl", "rb") as fh:
        rng = pickle.load(fh)
    np.random.set_state(rng["numpy"])
    random.setstate(rng["python"])
    torch.set_rng_state(rng["torch"])
    base = _base(env)
    base.rng = np.random.Generator(np.random.PCG64())
    base.rng.bit_generator.state = rng["game"]
    return model, env, int(rng["num_timesteps"])


# --- the callback: checkpoints, evaluation, status -----------------------------------------------------------------


def _callback(root: Path, config: dict, off_policy: bool):
    from stable_baselines3.common.callbacks import BaseCallback

    options = EnvOptions.from_config(config)
    scenario = scenario_of(options)  # the game trained on: the same instance, options and weights
    ev = config["eval"]

    class RunCallback(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            best_file = root / "best" / "eval.json"
            self.best = json.loads(best_file.read_text())["max_dist"]["mean"] if best_file.exists() else -np.inf
            self.next_ckpt = self.next_eval = self.last_status = 0

        def _on_training_start(self) -> None:
            t = self.model.num_timesteps
            self.next_ckpt = t + config["checkpoint_freq"]
            self.next_eval = t + ev["freq"]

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
                self.next_eval += ev["freq"]
                summary = self.evaluate()
                for key, value in summary.items():
                    if value is not None:
                        self.logger.record(f"eval/{key}", value["mean"])
                with open(root / "evaluations.jsonl", "a") as fh:
                    fh.write(to_json({"timesteps": t, **summary}, indent=None) + "\n")
                if summary["max_dist"]["mean"] > self.best:
                    self.best = summary["max_dist"]["mean"]
                    save_bundle(root / "best", self.model, self.model.get_env())
                    atomic_write(root / "best" / "eval.json", to_json({"timesteps": t, **summary}))
            if t >= self.next_ckpt:
                self.next_ckpt += config["checkpoint_freq"]
                save_checkpoint(root, self.model, self.model.get_env(), off_policy)
            return True

        def _on_rollout_end(self) -> None:
            t = self.model.num_timesteps
            if t - self.last_status >= 1000:
                self.last_status = t
                atomic_write(root / "status.json", to_json({"timesteps": t, "best": self.best}))

    return RunCallback()


def train(
    algorithm: str = "cwtm",
    algo: str = "ppo",
    scenario: str = "paper",
    timesteps: int | None = None,
    n_envs: int | None = None,
    mode: str | None = None,
    seed: int = 0,
    out: Path = Path("runs/train"),
    config_file: Path | None = None,
    overrides: list[str] | tuple[str, ...] = (),
    resume: bool = False,
    instance_seed: int = 44,
    progress_bar: bool = True,
    console: Console | None = None,
    instance: Path | None = None,
    robustness_check: str = "strict",
    overwrite: bool = False,
) -> dict[str, Any]:
    """Train (or resume) an attacker; returns the run's summary (also written to ``out/summary.json``).

    ``timesteps`` is the run's total target (default 100,000); ``resume`` keeps the recorded target unless given. A new
    run refuses a folder that holds one (its best model would be mixed with the new run's) unless ``overwrite``, which
    deletes it first.

    ``instance``: an instance file (``redgraf_env.instance``) in place of ``scenario`` and ``instance_seed``; it is
    recorded as the environment option ``env.instance`` (an absolute path). ``robustness_check`` is recorded as
    ``env.robustness_check`` (``--allow-weak-graph``: "warn")."""
    import torch

    torch.set_num_threads(1)
    console = console or make_console()
    out = Path(out)
    tb = out / "tb"
    if resume:
        if not (out / "config.yaml").exists():
            raise ConfigurationError(f"--resume: {out} holds no run (no config.yaml); start without --resume")
        config = yaml.safe_load((out / "config.yaml").read_text())
        if timesteps is not None:
            config["timesteps"] = timesteps
            atomic_write(out / "config.yaml", yaml.safe_dump(config, sort_keys=False))
    else:
        if out.exists() and any(out.iterdir()):
            if not overwrite:
                raise ConfigurationError(
                    f"{out} already holds a run: continue it with --resume, or replace it with --overwrite"
                )
            shutil.rmtree(out)
        timesteps = 100_000 if timesteps is None else timesteps
        config = load_config(algo, config_file, overrides)
        config.update(
            algorithm=algorithm, scenario=scenario, seed=seed, instance_seed=instance_seed, timesteps=timesteps
        )
        if n_envs is not None:
            config["n_envs"] = n_envs
        if mode is not None:
            config["mode"] = mode
        if instance is not None:
            config["env"]["instance"] = str(Path(instance).resolve())
        config["env"]["robustness_check"] = robustness_check
        scenario_of(EnvOptions.from_config(config))  # explained errors (options, instance, robustness) before training
        out.mkdir(parents=True, exist_ok=True)
        atomic_write(out / "config.yaml", yaml.safe_dump(config, sort_keys=False))
    off_policy = config["algo"] in OFF_POLICY
    if resume:
        model, env, start = load_checkpoint(out, config, tb)
        console.print(f"resuming {out} from step {start:,}")
    else:
        env = build_env(config)
        model, start = build_model(config, env, tb), 0
    remaining = max(config["timesteps"] - model.num_timesteps, 0)
    callback = _callback(out, config, off_policy)
    model.learn(
        remaining, callback=callback, reset_num_timesteps=not resume, progress_bar=progress_bar, tb_log_name="run"
    )
    save_bundle(out / "final", model, env)
    summary = {
        "timesteps": model.num_timesteps,
        "resumed_from": start,
        "best_max_dist": callback.best,
        "config": config,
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
