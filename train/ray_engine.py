"""Beyond one process, on Ray (the optional ``ray`` extra, in its own environment: ``bash scripts/setup.sh ray``).

- ``sweep``: the benchmark's runs as Ray Tune trials (``redgraf benchmark --engine ray``), one CPU each, on a local
  Ray (default) or a cluster (``--address``); a trial whose worker is lost is retried (``FailureConfig``) and its
  training resumes from the run folder's latest checkpoint, so the folder must be on storage every node shares.
- ``rllib_train``: RLlib's multi-agent PPO on the PettingZoo view of a task through ``ParallelPettingZooEnv``, one
  policy shared by every Byzantine agent (``redgraf train --engine rllib``), scored with the benchmark's protocol.

RLlib checkpoints hold pickles: load only your own.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from rich.console import Console

from redgraf_env.agents.policy import PolicyAttack
from redgraf_env.errors import ConfigurationError
from redgraf_env.game import EnvOptions
from redgraf_env.io import atomic_write, to_json
from redgraf_env.tasks import get_task
from redgraf_env.train import scoring as bm
from redgraf_env.train.output import make_console

POLICY = "byzantine"
"""The one RLlib policy every Byzantine agent maps to (parameter sharing)."""


def require_ray() -> None:
    """A ConfigurationError saying how to install the ``ray`` extra when Ray (or RLlib) is missing."""
    import importlib.util

    if importlib.util.find_spec("ray") is None or importlib.util.find_spec("ray.rllib") is None:
        raise ConfigurationError(
            "Ray Tune and RLlib come with the ray extra, which pins gymnasium 1.2.2 and so lives in its own "
            'environment: bash scripts/setup.sh ray (then use .venv-ray/bin/redgraf), or pip install -e ".[ray]"'
        )


def _init(address: str | None, num_cpus: int | None = None) -> None:
    import ray

    if not ray.is_initialized():
        ray.init(address=address, num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)


def sweep(
    jobs: list[dict], run: Callable[[dict], dict], out: Path, address: str | None = None, concurrent: int = 2
) -> None:
    """Run ``run(job)`` for every job as a Ray Tune trial (at most ``concurrent`` at once, one CPU each, up to two
    retries after a lost worker); ``run`` keeps its results in the run folders, which the caller reads."""
    require_ray()
    from ray import tune

    _init(address, None if address else concurrent)

    def trainable(config: dict) -> None:
        import torch

        torch.set_num_threads(1)
        tune.report({"normalized": run(config["job"])["normalized"]})

    tuner = tune.Tuner(
        tune.with_resources(trainable, {"cpu": 1}),
        param_space={"job": tune.grid_search(jobs)},
        tune_config=tune.TuneConfig(max_concurrent_trials=concurrent),
        run_config=tune.RunConfig(
            name="benchmark",
            storage_path=str((out / "ray").resolve()),
            failure_config=tune.FailureConfig(max_failures=2),
            verbose=1,
        ),
    )
    errors = [r.error for r in tuner.fit() if r.error is not None]
    if errors:
        raise RuntimeError(f"{len(errors)} Ray Tune trial(s) failed; the first: {errors[0]}")


class RLModulePredictor:
    """An RLlib RLModule behind SB3's ``predict(obs, deterministic)``: the Gaussian's mean (deterministic) or a
    sample, clipped to the action box [-1, 1]."""

    def __init__(self, module) -> None:
        self.module = module

    def predict(self, obs: np.ndarray, deterministic: bool = True):
        import torch

        with torch.no_grad():
            out = self.module.forward_inference({"obs": torch.as_tensor(obs, dtype=torch.float32)})
        mean, log_std = out["action_dist_inputs"].chunk(2, dim=-1)
        action = mean if deterministic else mean + log_std.exp() * torch.randn_like(mean)
        return np.clip(action.numpy(), -1.0, 1.0), None


def rllib_train(
    task: str,
    iterations: int = 2,
    seed: int = 0,
    out: Path = Path("runs/rllib"),
    batch: int = 2000,
    console: Console | None = None,
) -> dict:
    """Train RLlib PPO for ``iterations`` iterations of ``batch`` env steps on ``task`` (one env per runner, the
    driver only), save its checkpoint in ``out/checkpoint`` and score it (``redgraf_env.train.scoring``); the summary
    (per-iteration episode returns, raw and normalised score) goes to ``out/summary.json``."""
    require_ray()
    import ray
    import torch
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    from ray.tune.registry import register_env

    import redgraf_env

    torch.set_num_threads(1)
    console = console or make_console()
    frozen = get_task(task)
    register_env("redgraf_task", lambda cfg: ParallelPettingZooEnv(redgraf_env.parallel_env(task=cfg["task"])))
    _init(None, 1)
    config = (
        PPOConfig()
        .environment("redgraf_task", env_config={"task": frozen.id})
        .multi_agent(policies={POLICY}, policy_mapping_fn=lambda agent_id, episode, **kw: POLICY)
        .env_runners(num_env_runners=0, rollout_fragment_length=frozen.horizon)
        .training(train_batch_size_per_learner=batch, minibatch_size=min(256, batch), num_epochs=5, lr=3e-4)
        .debugging(seed=seed)
    )
    algo = config.build_algo()
    history = []
    try:
        for i in range(iterations):
            start = time.perf_counter()
            result = algo.train()
            ret = result["env_runners"].get("episode_return_mean", float("nan"))
            history.append(
                {"iteration": i + 1, "episode_return_mean": float(ret), "seconds": time.perf_counter() - start}
            )
            console.print(f"rllib {frozen.id}: iteration {i + 1}/{iterations}, episode return {ret:.4g}")
        out.mkdir(parents=True, exist_ok=True)
        algo.save(str((out / "checkpoint").resolve()))
        module = algo.get_module(POLICY)
        attack = PolicyAttack(RLModulePredictor(module), EnvOptions(**frozen.options()), "shared")
        raw = bm.evaluate(attack, frozen)
    finally:
        algo.stop()
        ray.shutdown()
    summary = {
        "task": frozen.id,
        "engine": "rllib",
        "ray": ray.__version__,
        "iterations": history,
        "raw": raw,
        "normalized": float(bm.normalized_score(frozen, raw)),
    }
    atomic_write(out / "summary.json", to_json(summary))
    console.print(f"rllib {frozen.id}: score {raw:.4g} (normalised {summary['normalized']:.3f}); {out}")
    return summary
