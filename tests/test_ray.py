"""Ray Tune sweeps and RLlib multi-agent PPO (the ``ray`` extra, in its own environment: ``bash scripts/setup.sh ray``
and ``.venv-ray/bin/python -m pytest tests/test_ray.py``; skipped where Ray is not installed)."""

from __future__ import annotations

import json
import math

import pytest

pytest.importorskip("ray.rllib")
pytest.importorskip("ray.tune")

from redgraf_env.train.cli import main
from redgraf_env.train.ray_engine import rllib_train


def test_rllib_ppo_trains_two_iterations_with_a_shared_policy(tmp_path):
    summary = rllib_train("CWTM-paper-v2", iterations=2, seed=0, out=tmp_path / "rllib", batch=400)
    assert [it["iteration"] for it in summary["iterations"]] == [1, 2]
    assert all(math.isfinite(it["episode_return_mean"]) for it in summary["iterations"])
    assert math.isfinite(summary["raw"]) and math.isfinite(summary["normalized"])
    assert json.loads((tmp_path / "rllib" / "summary.json").read_text()) == json.loads(json.dumps(summary))
    assert (tmp_path / "rllib" / "checkpoint").is_dir()


def test_ray_tune_sweep_runs_two_trials_in_parallel(tmp_path):
    out = tmp_path / "bench"
    args = ["benchmark", "--engine", "ray", "--tasks", "CWTM-paper-v2", "--algos", "ppo", "--seeds", "0,1"]
    assert main([*args, "--timesteps", "256", "--out", str(out), "--json", str(tmp_path / "b.json")]) == 0
    scores = [
        json.loads((out / "runs" / "CWTM-paper-v2" / "ppo" / f"seed-{s}" / "score.json").read_text()) for s in (0, 1)
    ]
    (a0, a1), (b0, b1) = ((s["started"], s["finished"]) for s in scores)
    assert max(a0, b0) < min(a1, b1), "the two trials did not overlap in time"
    payload = json.loads((tmp_path / "b.json").read_text())
    assert [row[0] for row in payload["algos"]["ppo"]["per_run"]] == [s["normalized"] for s in scores]


def test_a_trial_whose_worker_dies_is_retried(tmp_path):
    """A worker process that dies mid-trial (here: exits on its first attempt) fails the trial, which Tune retries
    (``FailureConfig``); the benchmark's run function then resumes from the run folder's checkpoint."""
    from redgraf_env.train.ray_engine import sweep

    attempts = tmp_path / "attempts"
    attempts.mkdir()

    def run(job: dict) -> dict:
        import os

        tries = len(list(attempts.glob(f"{job['seed']}-*")))
        (attempts / f"{job['seed']}-{tries}").write_text(str(os.getpid()))
        if job["seed"] == 1 and tries == 0:
            os._exit(1)  # the worker dies without a word
        return {"normalized": float(job["seed"])}

    sweep([{"seed": 0}, {"seed": 1}], run, tmp_path / "out", concurrent=2)
    tried = sorted(p.name for p in attempts.iterdir())
    assert tried == ["0-0", "1-0", "1-1"]
    assert (attempts / "1-0").read_text() != (attempts / "1-1").read_text(), "the retry ran in a fresh worker"
