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
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rich.console import Console

from redgraf_env.agents.policy import PolicyAttack, read_config
from redgraf_env.errors import ConfigurationError
from redgraf_env.evaluation import evaluate
from redgraf_env.game import EnvOptions, make_game, scenario_of, validation_scenarios
from redgraf_env.io import atomic_write, inside, settle_folder, to_json, writer
from redgraf_env.tasks import get_task
from redgraf_env.train.clone import TEACHERS as CLONE_TEACHERS
from redgraf_env.train.clone import check_settings as check_clone
from redgraf_env.train.clone import clone
from redgraf_env.train.config import OFF_POLICY, check_values, load_config
from redgraf_env.train.output import provenance, quiet_console
from redgraf_env.train.persistence import (
    BUNDLES,
    build_env,
    build_model,
    load_checkpoint,
    save_bundle,
    save_checkpoint,
)
from redgraf_env.train.specs import TrainConfig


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


def _new_config(cfg: TrainConfig, run: dict[str, Any], console: Console) -> dict:
    """A new run's resolved configuration, checked (``_check_keys``, ``check_values``, the clone settings and the
    scenario itself) before anything is written."""
    instance, overrides, task = cfg.instance, cfg.overrides, cfg.task
    config = load_config(cfg.learner or "ppo", cfg.config_file, overrides)
    config.update({k: v for k, v in run.items() if v is not None})
    if instance is not None:
        config["env"]["instance"] = str(Path(instance).resolve())
    config["env"]["robustness_check"] = cfg.robustness_check
    if task is not None:
        frozen = get_task(task)
        if instance is not None or (overrides and any(o.startswith("env.") for o in overrides)):
            raise ConfigurationError(f"task {frozen.id} freezes the environment: drop --instance and env.* settings")
        options = json.loads(json.dumps(frozen.options()))  # YAML-safe (lists for tuples)
        config.update(task=frozen.id, **{k: options.pop(k) for k in ("algorithm", "scenario", "instance_seed")})
        config["env"] = options
        config["eval"]["steps"] = min(config["eval"]["steps"], frozen.steps)  # never past the task's own score
    check_values(config)
    check_clone(config)
    if config["env"].get("base_attack") == "auto":  # only a residual codec reads its base
        residual = config["env"].get("action_mode", EnvOptions.action_mode) == "residual"
        config["env"]["base_attack"] = choose_base(config, console) if residual else EnvOptions.base_attack
    scenario_of(EnvOptions.from_config(config))  # explained errors (options, instance, robustness) before training
    return config


@dataclass(frozen=True)
class RunSummary:
    """What a ``train`` call did (also written to ``out/summary.json``): the model's ``timesteps`` in all, the step
    it ``resumed_from`` (0 for a new run), the best steady max_i ||x_i - x*|| of its evaluations (``best_max_dist``,
    -inf before the first), the resolved ``config`` and the ``provenance``."""

    timesteps: int
    resumed_from: int
    best_max_dist: float
    config: dict[str, Any]
    provenance: dict[str, Any]


def train_attacker(
    cfg: TrainConfig,
    out: Path = Path("runs/train"),
    *,
    resume: bool = False,
    overwrite: bool = False,
    progress_bar: bool = True,
    console: Console | None = None,
    on_evaluation: Callable[[int, dict], None] | None = None,
    wandb: bool = False,
) -> RunSummary:
    """Train (or resume) the attacker ``cfg`` describes (``redgraf_env.train.specs.TrainConfig``) into the run
    folder ``out``; returns its ``RunSummary``. Silent unless given a ``console`` (the CLI passes its own).

    ``resume`` continues the run recorded in ``out`` (keeping its target unless ``cfg.timesteps`` is given); any
    other setting of ``cfg`` given beside it must equal the recorded one, and ``cfg.config_file``,
    ``cfg.overrides``, ``overwrite`` are refused. A new run refuses a folder that holds one (its best model would be
    mixed with the new run's) unless ``overwrite``, which deletes it first; a new run that fails before training
    leaves nothing behind. One process at a time writes ``out`` (``redgraf_env.io.writer``).

    ``cfg.instance`` is recorded as the environment option ``env.instance`` (an absolute path) and
    ``cfg.robustness_check`` as ``env.robustness_check``; ``cfg.task`` is recorded as ``task`` with the ``env``
    section it freezes. ``on_evaluation(timesteps, summary)`` is called after each of the callback's evaluations
    (what it raises stops the run: ``redgraf tune`` prunes trials so). ``wandb``: also log to Weights & Biases in
    offline mode (its files in ``out/wandb``, TensorBoard's scalars synced; ``wandb sync`` uploads them later), when
    wandb is installed."""
    import torch

    torch.set_num_threads(1)
    console = console or quiet_console()
    out = Path(out)
    given = dict(
        algorithm=cfg.algorithm,
        algo=cfg.learner,
        scenario=cfg.scenario,
        seed=cfg.seed,
        instance_seed=cfg.instance_seed,
        n_envs=cfg.n_envs,
        mode=cfg.mode,
        task=cfg.task,
    )
    if resume and (cfg.config_file is not None or cfg.overrides or overwrite):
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
            if cfg.robustness_check != "strict":
                given["robustness_check"] = cfg.robustness_check
            config = _resumed_config(out, cfg.timesteps, given, cfg.instance)
            return _learn(out, config, _setup(out, config, True, console), progress_bar, console, on_evaluation, wandb)
        if out.exists() and any(out.iterdir()):
            if not overwrite:
                raise ConfigurationError(
                    f"{out} already holds a run: continue it with --resume, or replace it with --overwrite"
                )
            shutil.rmtree(out)
        run = {**{k: v for k, v in given.items() if k not in ("algo", "task")}, "timesteps": cfg.timesteps}
        run = {
            **dict(algorithm="cwtm", scenario="paper", seed=0, instance_seed=44, timesteps=100_000),
            **{k: v for k, v in run.items() if v is not None},
        }
        config = _new_config(cfg, run, console)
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
) -> RunSummary:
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
    summary = RunSummary(model.num_timesteps, start, callback.best, config, provenance())
    atomic_write(out / "summary.json", to_json(asdict(summary)))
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
