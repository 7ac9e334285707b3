"""The project's training configurations in rl_zoo3's format, shipped as the modules rl_zoo3's ``-conf`` loads.

``python -m rl_zoo3.train --algo ppo --env redgraf_env/CWTM-paper-v2 --gym-packages redgraf_env -conf
redgraf_env.train.zoo.ppo`` trains rl_zoo3's own PPO on a task's Gymnasium view (one network, one policy for every
Byzantine node) with the hyperparameters ``redgraf train`` uses: the tuned ones (``train/configs/tuned``) where the
task has them, else the learner's defaults (``train/configs/<learner>.yaml``). ``redgraf_env.train.zoo.{ppo,sac,td3}``
each hold ``hyperparams`` (rl_zoo3's name), built from those files on import, so they never go stale; ``redgraf tasks
--rl-zoo3 DIR`` writes the same as YAML files to edit.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from redgraf_env.io import atomic_write
from redgraf_env.tasks import TASKS
from redgraf_env.train.config import load_config
from redgraf_env.train.tune import tuned_config

ZOO_LEARNERS = ("ppo", "sac", "td3")
ZOO_TIMESTEPS = 200_000
"""``n_timesteps`` of every entry: the standard benchmark's steps per run."""


def _python_dict(values: dict) -> str:
    """``dict(a=1, b=True)``: the form rl_zoo3 evaluates for ``normalize`` (a YAML mapping there is read as "on",
    with its settings dropped)."""
    return "dict(" + ", ".join(f"{k}={v!r}" for k, v in values.items()) + ")"


def zoo_entry(task: str, learner: str) -> dict:
    """One rl_zoo3 hyperparameter entry: ``redgraf train``'s configuration of (task, learner) in rl_zoo3's keys.
    ``actor_init`` (ours) is left out; TD3's ``action_noise_std`` becomes rl_zoo3's ``noise_type`` / ``noise_std``."""
    tuned = tuned_config(task, learner)
    config = load_config(learner, tuned if tuned.exists() else None)
    hyper = {k: v for k, v in config["hyperparams"].items() if k != "actor_init"}
    entry: dict = {"n_timesteps": float(ZOO_TIMESTEPS), "policy": "MlpPolicy", "n_envs": config["n_envs"]}
    if config.get("normalize"):
        entry["normalize"] = _python_dict(config["normalize"])
    if learner == "td3":
        entry |= {"noise_type": "normal", "noise_std": hyper.pop("action_noise_std", 0.1)}
    return entry | hyper


def zoo_hyperparams(learner: str) -> dict[str, dict]:
    """rl_zoo3's hyperparameter file for ``learner``: an entry per registered task, keyed by its Gymnasium id."""
    return {f"redgraf_env/{task}": zoo_entry(task, learner) for task in TASKS}


def write_zoo_files(folder: Path) -> list[Path]:
    """``folder/<learner>.yml`` for each of ``ZOO_LEARNERS`` (written atomically); the paths."""
    folder.mkdir(parents=True, exist_ok=True)
    header = "# rl_zoo3 hyperparameters written by `redgraf tasks --rl-zoo3` (redgraf_env.train.zoo)\n"
    return [
        atomic_write(folder / f"{learner}.yml", header + yaml.safe_dump(zoo_hyperparams(learner), sort_keys=False))
        for learner in ZOO_LEARNERS
    ]
