"""``redgraf tune``: Optuna search over an SB3 algorithm's hyperparameters on one benchmark task.

Each trial trains ``redgraf train --task`` with the sampled hyperparameters (TPE sampler, seeded) and is scored by
its training callback's last evaluation (steady max_i ||x_i - x*|| on the task's training instance, never on its test
instances, so the tuned figure stays out of the benchmark's score; the last, not the best: the best includes the
untrained policy, which the residual actions make as strong as their base attack); a median pruner stops trials whose
evaluations fall below the median of earlier trials at the same step (``--pruner none``: every trial runs to its
end). Several workers share a study through ``--storage`` (``sqlite:///F``): start the same command in several
shells; each worker seeds its sampler from ``--seed`` and the number of trials the study holds when it joins
(``sampler_seed``), so a worker that joins or resumes a study does not repeat the suggestions of the one before it.
The best trial's hyperparameters, merged over the algorithm's defaults, are written as a YAML config
(``redgraf train --config``; ``redgraf benchmark --tuned`` reads ``train/configs/tuned/<task>-<algo>.yaml``). The first trial of a study is the algorithm's default configuration, so
the tuned one is never worse than it on the study's objective.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rich.console import Console

from redgraf_env.errors import ConfigurationError
from redgraf_env.io import atomic_write, check_writable, writer
from redgraf_env.tasks import get_task
from redgraf_env.train.config import ACTOR_INITS, eval_every, load_config
from redgraf_env.train.output import claim_folder, make_console
from redgraf_env.train.specs import TrainConfig
from redgraf_env.train.train import train_attacker

TUNED_DIR = Path(str(resources.files("redgraf_env.train").joinpath("configs", "tuned")))
PRUNERS = ("median", "none")
MANIFEST = "tune.json"


def tuned_config(task: str, learner: str) -> Path:
    """Where the tuned configuration of (task, learner) lives in the package."""
    return TUNED_DIR / f"{get_task(task).id}-{learner}.yaml"


def sample(trial, learner: str) -> dict[str, Any]:
    """The search space: hyperparameters of ``learner`` (SB3 argument names; ``policy_kwargs`` whole)."""
    lr = trial.suggest_float("learning_rate", 1e-5, 1e-3, log=True)
    gamma = trial.suggest_categorical("gamma", [0.98, 0.99, 0.995, 0.999])
    init = trial.suggest_categorical("actor_init", list(ACTOR_INITS))  # start on the residual base or not
    if learner == "ppo":
        return {
            "learning_rate": lr,
            "gamma": gamma,
            "actor_init": init,
            "n_steps": trial.suggest_categorical("n_steps", [64, 128, 256]),
            "n_epochs": trial.suggest_categorical("n_epochs", [3, 5, 10]),
            "gae_lambda": trial.suggest_categorical("gae_lambda", [0.8, 0.9, 0.95]),
            "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3]),
            "use_sde": trial.suggest_categorical("use_sde", [True, False]),  # gSDE's noise or SB3's per-step noise
            "policy_kwargs": {"net_arch": [64, 64], "log_std_init": trial.suggest_float("log_std_init", -3.0, -0.5)},
        }
    params = {
        "learning_rate": lr,
        "gamma": gamma,
        "actor_init": init,
        "tau": trial.suggest_categorical("tau", [0.005, 0.02, 0.05]),
        "batch_size": trial.suggest_categorical("batch_size", [128, 256, 512]),
    }
    # exploration is how the off-policy learners leave a strong residual base (README, baselines): search its size
    if learner == "td3":
        params["action_noise_std"] = trial.suggest_categorical("action_noise_std", [0.02, 0.05, 0.1, 0.2])
    if learner == "sac":
        params["ent_coef"] = trial.suggest_categorical("ent_coef", ["auto", "auto_0.01", "auto_0.001"])
    return params


_SB3_DEFAULTS = {"actor_init": "sb3", "ent_coef": "auto"}
"""Searched hyperparameters that the default configs leave to SB3 (or to ``redgraf train``), with their values."""


class _Defaults:
    """A stand-in for an Optuna trial that answers each of ``sample``'s suggestions with the algorithm's default
    configuration (``train/configs/<learner>.yaml``), so that the untuned configuration is a trial of every study."""

    def __init__(self, learner: str) -> None:
        self.hyper = load_config(learner)["hyperparams"]
        self.params: dict[str, Any] = {}

    def _answer(self, name: str, inside: Callable[[Any], bool]) -> Any:
        value = self.hyper.get(name, self.hyper.get("policy_kwargs", {}).get(name, _SB3_DEFAULTS.get(name)))
        if value is None or not inside(value):
            raise ConfigurationError(f"the default {name} = {value!r} lies outside redgraf tune's search space")
        self.params[name] = value
        return value

    def suggest_float(self, name: str, low: float, high: float, log: bool = False) -> float:
        return self._answer(name, lambda v: low <= v <= high)

    def suggest_categorical(self, name: str, choices: list) -> Any:
        return self._answer(name, lambda v: v in choices)


def default_params(learner: str) -> dict[str, Any]:
    """The default configuration of ``learner`` as a point of the search space (Optuna parameter names)."""
    defaults = _Defaults(learner)
    sample(defaults, learner)
    return defaults.params


def _overrides(params: dict[str, Any]) -> dict[str, Any]:
    """The overrides of the hyperparameters."""
    return {f"hyperparams.{k}": v for k, v in params.items()}


def _pruner(name: str):
    """``median``: stop a trial whose evaluation falls below the median of earlier trials' at that step (after three
    trials and the first evaluation); ``none``: never stop one."""
    import optuna

    if name == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=3, n_warmup_steps=1)
    if name == "none":
        return optuna.pruners.NopPruner()
    raise ConfigurationError(f"unknown pruner {name!r}; choose one of {PRUNERS}")


def sampler_seed(seed: int, trials_so_far: int) -> int:
    """The TPE sampler's seed for a worker joining a study that holds ``trials_so_far`` trials: ``seed`` for a new
    study (its suggestions are those of a single-worker run), else one derived from both (a seeded sampler restarts
    its draws, so reusing ``seed`` would repeat the first worker's trials)."""
    if trials_so_far == 0:
        return seed
    return int(np.random.SeedSequence([seed, trials_so_far]).generate_state(1)[0])


def _trials_so_far(storage: str | None, study_name: str) -> int:
    """How many trials the stored study holds (0 when there is none, or no storage)."""
    import optuna

    if storage is None:
        return 0
    summaries = optuna.get_all_study_summaries(storage, include_best_trial=False)
    return next((s.n_trials for s in summaries if s.study_name == study_name), 0)


def tune(
    task: str,
    learner: str = "ppo",
    trials: int = 20,
    timesteps: int = 50_000,
    out: Path = Path("runs/tune"),
    storage: str | None = None,
    study_name: str | None = None,
    seed: int = 0,
    write: Path | None = None,
    console: Console | None = None,
    pruner: str = "median",
) -> dict:
    """Run ``trials`` trials of the study (module docstring) and write the best configuration to ``write`` (default
    ``out/tuned.yaml``); returns {"best_value", "best_params", "trials", "config"}. ``pruner="none"`` runs every trial
    to its end (the median pruner stops trials below the others mid-run, which this last-evaluation objective can
    punish: a trial on its base early may end above those that learned and fell back)."""
    import optuna
    import torch

    torch.set_num_threads(1)
    console = console or make_console()
    task_id = get_task(task).id
    study_name = study_name or f"{task_id}-{learner}"
    out = Path(out)
    check_writable(write, "--write")
    # workers of one stored study share OUT (each trial folder has one writer); without a storage OUT is this run's
    with writer(out, "redgraf tune", shared=storage is not None):
        if storage is None and out.exists() and any(out.iterdir()):  # an in-memory study cannot continue another's
            raise ConfigurationError(
                f"{out} is not empty and a study without --storage cannot be shared: a fresh --out"
            )
        manifest = {"task": task_id, "algo": learner, "timesteps": timesteps, "study": study_name, "storage": storage}
        claim_folder(out, MANIFEST, manifest, "run or study", overwrite=None)
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        study = open_study(storage, study_name, seed, _pruner(pruner))
        return _optimize(study, task_id, learner, trials, timesteps, out, seed, write, console)


TRANSIENT = ("IntegrityError", "OperationalError", "DuplicatedStudyError")
"""What a storage raises when several workers create its schema or the study at once (retried)."""


def open_study(storage: str | None, study_name: str, seed: int, pruner, attempts: int = 8):
    """Create the study, or load it when it exists, retrying the races of workers started together on a fresh
    storage (``TRANSIENT``); a storage that cannot be opened is a ConfigurationError naming it."""
    import time

    import optuna

    for attempt in range(attempts):
        try:
            return optuna.create_study(
                study_name=study_name,
                storage=storage,
                load_if_exists=True,
                direction="maximize",
                sampler=optuna.samplers.TPESampler(seed=sampler_seed(seed, _trials_so_far(storage, study_name))),
                pruner=pruner,
            )
        except Exception as err:
            if type(err).__name__ in TRANSIENT and attempt + 1 < attempts:
                time.sleep(0.1 * (attempt + 1))
                continue
            message = str(err).splitlines()[0] if str(err) else ""
            raise ConfigurationError(
                f"--storage {storage!r}: the study cannot be opened ({type(err).__name__}: {message}); give an "
                "Optuna storage URL such as sqlite:///tune.db"
            ) from None
    raise AssertionError("unreachable")


def _optimize(study, task_id: str, learner: str, trials: int, timesteps: int, out: Path, seed: int, write, console):
    """Run this worker's ``trials`` trials and write the best configuration (``tune``)."""
    import optuna

    study_name = study.study_name

    study.enqueue_trial(default_params(learner), skip_if_exists=True)  # trial 0: the untuned configuration

    def objective(trial) -> float:
        params = sample(trial, learner)

        last: list[float] = []

        def report(t: int, summary: dict) -> None:
            last[:] = [summary["max_dist"]["mean"]]
            trial.report(last[0], t)
            if trial.should_prune():
                raise optuna.TrialPruned

        folder = out / f"trial-{trial.number}"
        cfg = TrainConfig(
            learner=learner,
            task=task_id,
            timesteps=timesteps,
            seed=seed,
            overrides={**eval_every(timesteps), **_overrides(params)},
        )
        train_attacker(
            cfg,
            folder,
            progress_bar=False,
            console=console,
            on_evaluation=report,
            overwrite=True,
        )
        console.print(f"trial {trial.number}: last evaluation {last[0]:.4g} with {params}")
        return last[0]

    study.optimize(objective, n_trials=trials)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if not done:
        raise ConfigurationError(f"study {study_name}: no trial completed")
    best = study.best_trial
    config = load_config(learner, overrides=_overrides(sample(optuna.trial.FixedTrial(best.params), learner)))
    config.pop("env")  # the task freezes it
    header = (
        f"# Tuned by `redgraf tune --task {task_id} --algo {learner}`: study {study_name}, {len(done)} complete trials of "
        f"{timesteps:,} steps; best trial {best.number}, last callback evaluation {best.value:.4g}.\n"
        "# No env section: the task freezes it (use with `redgraf train --task` or `redgraf benchmark --tuned`).\n"
    )
    path = Path(write) if write is not None else out / "tuned.yaml"
    atomic_write(path, header + yaml.safe_dump(config, sort_keys=False))
    pruned = sum(t.state == optuna.trial.TrialState.PRUNED for t in study.trials)
    console.print(f"{len(done)} complete, {pruned} pruned trials; best {best.value:.4g} (trial {best.number}); {path}")
    return {"best_value": best.value, "best_params": best.params, "trials": len(study.trials), "config": str(path)}
