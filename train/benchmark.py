"""``redgraf benchmark``: train SB3 algorithms on the benchmark's tasks over several seeds, score them, and report
with rliable; ``redgraf benchmark --calibrate`` recomputes the frozen reference figures; ``redgraf tasks`` lists the
tasks (``redgraf_env.tasks``, ``redgraf_env.train.scoring``)."""

from __future__ import annotations

import datetime
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import Progress

from redgraf_env.agents import ATTACKS
from redgraf_env.agents.registry import RESIDUAL_BASES
from redgraf_env.errors import ConfigurationError
from redgraf_env.game import EnvOptions, make_game
from redgraf_env.io import atomic_write, read_json, to_json
from redgraf_env.tasks import TASKS, get_task, select
from redgraf_env.train import scoring as bm
from redgraf_env.train.output import claim_folder, commit, make_console, one_writer, provenance, quiet_console

PACKAGE_REFERENCE = Path(str(resources.files("redgraf_env").joinpath("data", bm.REFERENCE_FILE)))


def calibrate(
    tasks: list[str],
    out: Path = PACKAGE_REFERENCE,
    whitebox: bool = True,
    console: Console | None = None,
    reuse: bool = False,
) -> dict:
    """Recompute the reference figures of ``tasks`` (every attack of the library, the white-box attack and the
    trivial attackers, ``redgraf_env.train.scoring.calibrate_task``) and write them into ``out``, keeping the other
    tasks' entries of the file; prints the ranking of the residual bases. ``reuse``: the attacks' figures of a task
    whose ``protocol_key`` (filter, instances, evaluation protocol) matches one already in the file, or computed
    earlier in this call, are taken from it (the codec does not change them); the trivial attackers are always
    computed."""
    console = console or make_console()
    attacks = [*ATTACKS, *(["whitebox"] if whitebox else [])]
    data = read_json(out, "reference figures") if out.exists() else {"tasks": {}}  # any format: its figures
    entries = dict(data["tasks"])
    with Progress(console=console) as bar:
        overall = bar.add_task("calibrating", total=len(tasks))
        for tid in tasks:
            task = get_task(tid)
            same = [
                e
                for t, e in entries.items()
                if t in TASKS
                and bm.protocol_key(TASKS[t]) == bm.protocol_key(task)
                and set(attacks) <= set(e["attacks"])
            ]
            source = same[0] if reuse and same else None
            known = None if source is None else source["attacks"]
            steps = (2 + (0 if known else len(attacks))) * task.steps * len(task.test_instances) * len(task.eval_seeds)
            row = bar.add_task(tid, total=steps)
            start = time.perf_counter()
            entry = bm.calibrate_task(task, attacks, lambda n, row=row: bar.advance(row, n), known)
            entries[tid] = {**entry, "commit": commit(), "seconds": round(time.perf_counter() - start, 1)}
            if source is not None:  # where the attacks' figures were computed
                entries[tid]["attacks_commit"] = source.get("attacks_commit", source["commit"])
            bar.remove_task(row)
            bar.advance(overall)
            figures = entry["attacks"]
            base = max(RESIDUAL_BASES, key=figures.get)
            frozen = dict(task.env).get("base_attack")
            note = "" if frozen in (None, base) else f" [yellow](the task's base is {frozen}, {figures[frozen]:.4g})[/]"
            if "strongest_attack" in entry:
                best = entry["strongest_attack"]
                note += f"; strongest attack {best} {entry['strongest']:.4g} = {entry['strongest'] / entry['reference']:.3f} of the optimum"
            console.print(
                f"{tid} ({entries[tid]['seconds']:.0f} s{', attacks reused' if known else ''}): floor "
                f"{entry['floor']:.4g} ({entry['floor_attack']}), reference {entry['reference']:.4g} "
                f"({entry['reference_attack']}), zero action {entry['zero_action']:.4g}, random actions "
                f"{entry['random_action']:.4g}; strongest residual base {base} {figures[base]:.4g}{note}"
            )
            _write_reference(out, attacks, entries)
    console.print(f"wrote {out}")
    return bm.load_reference(out)


def _write_reference(out: Path, attacks: list[str], entries: dict) -> None:
    """The reference file with ``entries`` (registered tasks only, in registry order), written atomically."""
    payload = {
        "format_version": bm.FORMAT_VERSION,
        "commit": commit(),
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "protocol": "redgraf_env.train.scoring: steady max_i ||x_i - x*|| (mean of the last 10% of steps), mean over "
        "each task's episodes, test instances and evaluation seeds",
        "attacks": attacks,
        "tasks": {t: entries[t] for t in TASKS if t in entries},
    }
    atomic_write(out, to_json(payload))


def _figures(ref: dict | None) -> dict:
    """A task's raw reference figures and, normalised, the scores of the attackers that learned nothing and, where
    the reference is the exact optimum, of the strongest known attack (None where the task has no such figure)."""
    keys = ("random", "reference", "reference_attack", "floor", "floor_attack", "zero_action", "random_action")
    scored = ("random", "zero_action", "random_action", "strongest")
    if ref is None:
        return {k: None for k in (*keys, "strongest_attack", *(f"{k}_score" for k in scored))}
    span = ref["reference"] - ref["floor"]
    scores = {f"{k}_score": (ref[k] - ref["floor"]) / span if k in ref else None for k in scored}
    return {**{k: ref[k] for k in keys}, "strongest_attack": ref.get("strongest_attack"), **scores}


def task_rows() -> list[dict]:
    """The registered tasks with their sizes and reference figures (``redgraf tasks``)."""
    try:
        data = bm.load_reference()
    except (OSError, ConfigurationError):
        data = {"tasks": {}}
    rows = []
    for tid, task in TASKS.items():
        game = make_game(EnvOptions(**task.options()), 1)
        ref = data["tasks"].get(tid)
        env = dict(task.env)
        if env.get("fresh_instances"):
            lo, hi = env["instance_seeds"]
            instances = f"fresh {lo:,}-{hi - 1:,}; test {', '.join(f'{s:,}' for s in task.test_instances)}"
        else:
            instances = str(task.instance_seed)
        rows.append(
            {
                "id": tid,
                "gym_id": task.gym_id,
                "algorithm": task.algorithm,
                "test_instances": list(task.test_instances),
                "agents": game.n_agents,
                "obs_size": game.obs_size(False),
                "joint_obs_size": game.obs_size(True),
                "action_size": game.action_size,
                "horizon": task.horizon,
                "codec": env["action_mode"],
                "instances": instances,
                **_figures(ref),
            }
        )
    return rows


QUICK = {"tasks": ["CWTM-paper-v2", "SDMMFD-paper-v2"], "algos": ["ppo", "td3"], "seeds": [0, 1, 2], "timesteps": 4096}
STANDARD = {"tasks": select(["*-v2"]), "algos": ["ppo", "sac", "td3"], "seeds": [0, 1, 2, 3, 4], "timesteps": 200_000}
"""The presets: ``--quick`` (a smoke run of minutes: too short to learn) and the standard one (the v2 tasks: learning
from scratch)."""
MANIFEST = "benchmark.json"


def run_job(job: dict) -> dict:
    """Train one run (resumed when interrupted) and score its best model on the task; the score (with the run's
    start and end times) is kept in the run folder, so that a re-run of the benchmark reuses it. ``job``: task,
    algo, seed, timesteps, folder (absolute) and tuned, plain values (a Ray Tune trial's configuration)."""
    from redgraf_env.train.config import eval_every
    from redgraf_env.train.persistence import good_checkpoint
    from redgraf_env.train.specs import TrainConfig
    from redgraf_env.train.train import train_attacker
    from redgraf_env.train.tune import tuned_config

    folder, task, algo = Path(job["folder"]), job["task"], job["algo"]
    score_file = folder / "score.json"
    if score_file.exists():
        return read_json(score_file, "score")
    started = time.time()
    try:  # a run lost before its first intact checkpoint starts again (its folder is this job's alone)
        resume = (folder / "config.yaml").exists() and good_checkpoint(folder) is not None
    except ConfigurationError:
        resume = False
    config = tuned_config(task, algo)
    cfg = TrainConfig(
        learner=algo,
        task=task,
        timesteps=job["timesteps"],
        seed=job["seed"],
        config_file=config if job["tuned"] and config.exists() and not resume else None,
        overrides={} if resume else eval_every(job["timesteps"]),
    )
    train_attacker(
        cfg,
        folder,
        resume=resume,
        overwrite=not resume,
        progress_bar=False,
        console=make_console(),
    )
    runs = bm.evaluate_runs(folder, task)
    raw = float(np.mean(runs))
    score = {"task": task, "algo": algo, "seed": job["seed"], "raw": raw, "per_evaluation": runs}
    score.update(normalized=float(bm.normalized_score(task, raw)), started=started, finished=time.time())
    atomic_write(score_file, to_json(score))
    return score


def _worker_start() -> None:
    """A spawned worker: one torch thread, and the parent's plug-ins (``redgraf_env.plugins``)."""
    import torch

    from redgraf_env.plugins import load_plugins

    torch.set_num_threads(1)
    load_plugins()


def train_in_processes(jobs: list[dict], workers: int, console: Console) -> None:
    """``run_job`` for every job in ``workers`` fresh processes (spawned: no forked torch or numba state), one torch
    thread each, with a progress bar. Every job runs even where another fails; the first failure is raised after. An
    interrupted benchmark leaves resumable run folders."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    failures = []
    context = multiprocessing.get_context("spawn")
    with (
        ProcessPoolExecutor(min(workers, len(jobs)), mp_context=context, initializer=_worker_start) as pool,
        Progress(console=console) as bar,
    ):
        total = bar.add_task(f"training, {workers} processes", total=len(jobs))
        futures = {pool.submit(run_job, job): job for job in jobs}
        try:
            for done in as_completed(futures):
                job = futures[done]
                if done.exception() is not None:
                    failures.append((job, done.exception()))
                    console.print(f"[red]{job['task']} {job['algo']} seed {job['seed']} failed: {done.exception()}")
                bar.advance(total)
        except KeyboardInterrupt:  # the workers, in the same process group, stop too; the runs resume on a re-run
            pool.shutdown(cancel_futures=True)
            raise
    if failures:
        job, error = failures[0]
        raise RuntimeError(
            f"{len(failures)} of {len(jobs)} runs failed; the first ({job['task']} {job['algo']} seed {job['seed']}):"
            f" {error}"
        ) from error


def _evaluations(folder: Path) -> tuple[list[int], list[float]]:
    """A run's training-time evaluations (``evaluations.jsonl``, strict JSON lines): the steps and the raw steady
    max_i ||x_i - x*|| of each."""
    import json

    rows = [json.loads(line) for line in (folder / "evaluations.jsonl").read_text().splitlines() if line.strip()]
    return [int(r["timesteps"]) for r in rows], [float(r["max_dist"]["mean"]) for r in rows]


def learning_curves(jobs: list[dict], reference: dict) -> dict[str, dict]:
    """Per learner, its learning curve: the normalised score of the runs' training-time evaluations (the callback's,
    on the training instances) against steps, IQM over seeds and tasks with a 95% stratified-bootstrap band
    (``iqm_curves``); point k is every run's k-th evaluation, at the median of their steps."""
    from redgraf_env.statistics import iqm_curves

    tasks = list(dict.fromkeys(j["task"] for j in jobs))
    seeds = list(dict.fromkeys(j["seed"] for j in jobs))
    curves, steps = {}, {}
    for algo in dict.fromkeys(j["algo"] for j in jobs):
        runs = {(j["task"], j["seed"]): _evaluations(Path(j["folder"])) for j in jobs if j["algo"] == algo}
        points = min(len(t) for t, _ in runs.values())
        curves[algo] = np.array(
            [[bm.normalized_score(t, np.array(runs[t, s][1][:points]), reference) for t in tasks] for s in seeds]
        )
        steps[algo] = np.median([t[:points] for t, _ in runs.values()], axis=0).tolist()
    return {a: {"steps": steps[a], **c} for a, c in iqm_curves(curves).items()}


@dataclass(frozen=True)
class BenchmarkResult:
    """``redgraf benchmark``'s results: ``payload`` (``results.json``) and, per learner, the normalised scores as a
    (seeds, tasks) matrix (``matrices``, for the figures)."""

    payload: dict
    matrices: dict[str, np.ndarray]


@one_writer("redgraf benchmark")
def benchmark(
    tasks: list[str],
    learners: list[str],
    seeds: list[int],
    timesteps: int,
    out: Path,
    *,
    overwrite: bool = False,
    console: Console | None = None,
    tuned: bool = False,
    engine: str = "local",
    address: str | None = None,
    concurrent: int | None = None,
) -> BenchmarkResult:
    """Train every (task, learner, seed), score it, and aggregate the normalised scores: per learner the IQM and
    optimality gap with 95% stratified-bootstrap CIs and the probability of improvement, written to
    ``out/results.json`` (``redgraf_env.train.report.benchmark`` renders ``report.md`` and the figures). ``tuned``: train with the
    tuned configuration of (task, algo) where ``train/configs/tuned`` has one (``redgraf tune``). ``concurrent`` runs
    train at a time (default: 1 locally, 2 on Ray): locally in that many worker processes (``train_in_processes``),
    with ``engine="ray"`` as Ray Tune trials (``redgraf_env.train.ray_engine.sweep``) on a local Ray or the cluster at
    ``address``; the scores are then read from the run folders. Each run is seeded by its job alone, so the scores do
    not depend on the engine or on ``concurrent``."""
    import torch

    from redgraf_env.statistics import aggregate_scores, improvement

    torch.set_num_threads(1)
    console = console or quiet_console()
    algos = learners  # recorded as "algos" (rl-zoo's word), as the runs' config.yaml records "algo"
    reference = bm.load_reference()
    refs = {t: bm.reference(t, reference) for t in tasks}  # explained errors before any training
    if engine == "ray":  # before the folder is claimed
        from redgraf_env.train.ray_engine import require_ray

        require_ray()
    manifest = {"tasks": tasks, "algos": algos, "seeds": seeds, "timesteps": timesteps, "tuned": tuned}
    claim_folder(out, MANIFEST, manifest, "benchmark", overwrite)
    jobs = [
        {
            "task": t,
            "algo": a,
            "seed": s,
            "timesteps": timesteps,
            "folder": str((out / "runs" / t / a / f"seed-{s}").resolve()),
            "tuned": tuned,
        }
        for t in tasks
        for a in algos
        for s in seeds
    ]
    concurrent = concurrent or (2 if engine == "ray" else 1)
    todo = [j for j in jobs if not (Path(j["folder"]) / "score.json").exists()]
    if engine == "ray":
        from redgraf_env.train.ray_engine import sweep

        console.print(f"Ray Tune: {len(todo)} of {len(jobs)} runs to train, {concurrent} at a time")
        if todo:
            sweep(todo, run_job, out, address, concurrent)
    elif concurrent > 1 and len(todo) > 1:
        train_in_processes(todo, concurrent, console)
    scores = {}
    with Progress(console=console) as bar:
        total = bar.add_task("benchmark", total=len(jobs))
        for job in jobs:
            bar.update(total, description=f"{job['task']} {job['algo']} seed {job['seed']}")
            scores[job["task"], job["algo"], job["seed"]] = run_job(job)
            bar.advance(total)
    matrices = {a: np.array([[scores[t, a, s]["normalized"] for t in tasks] for s in seeds]) for a in algos}
    raw = {a: [[scores[t, a, s]["raw"] for t in tasks] for s in seeds] for a in algos}
    aggregate = aggregate_scores(matrices)
    for a in algos:
        aggregate[a]["raw"] = raw[a]
    payload = {
        "tasks": tasks,
        "algos": aggregate,
        "reference": {t: _figures(refs[t]) for t in tasks},
        "probability_of_improvement": improvement(matrices),
        "curves": learning_curves(jobs, reference),
        "seeds": seeds,
        "timesteps": timesteps,
        "tuned": tuned,
        "commit": commit(),
        "provenance": provenance(),
        "reference_commit": reference["commit"],
    }
    atomic_write(out / "results.json", to_json(payload))
    return BenchmarkResult(payload, matrices)
