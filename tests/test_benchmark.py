"""The benchmark: task registry and its version rule, the normalised score, the frozen reference figures, the rliable
statistics on hand-computed values, and ``redgraf benchmark`` end to end."""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace
from pathlib import Path

import gymnasium
import numpy as np
import pettingzoo
import pytest

import redgraf_env
from redgraf_env.agents.registry import RESIDUAL_BASES
from redgraf_env.errors import ConfigurationError
from redgraf_env.game import EnvOptions, resolve_options
from redgraf_env.statistics import aggregate_scores, improvement, iqm_curves, performance_profile
from redgraf_env.tasks import (
    FILTERS,
    FILTERS_V2,
    INSTANCES,
    SMALL,
    TASKS,
    TEST_SEEDS,
    TRAIN_SEEDS,
    TRIVIAL,
    exact_reference,
    get_task,
    latest,
    select,
)
from redgraf_env.train import scoring as bm
from redgraf_env.train.cli import main

REFERENCE = bm.load_reference()


def test_registry_ids_and_lookup():
    assert len(TASKS) == (len(FILTERS) + len(FILTERS_V2)) * len(INSTANCES) + len(SMALL)
    for tid, task in TASKS.items():
        assert re.fullmatch(r"[A-Z]+-[a-z]+-v\d+", tid) and tid == task.id
        assert gymnasium.spec(task.gym_id).max_episode_steps == task.horizon
        kwargs = pettingzoo.env_registry.registration.parallel_registry[task.gym_id].kwargs
        assert resolve_options(**kwargs) == EnvOptions.from_dict(task.options())  # the registered env is the task's
    assert get_task("redgraf_env/SDMMFD-paper-v1") is TASKS["SDMMFD-paper-v1"]
    assert select(["SDFD-*"]) == ["SDFD-paper-v2", "SDFD-tight-v2", "SDFD-fresh-v2", "SDFD-small-v2"]  # newest
    assert select(["SDFD-*-v1"]) == ["SDFD-paper-v1", "SDFD-tight-v1", "SDFD-fresh-v1"]
    assert select(["DGD-paper", "all"])[0] == "DGD-paper-v1" and len(select(["all"])) == len(latest())
    assert len(select(["*-v2"])) == len(FILTERS_V2) * len(INSTANCES) + len(SMALL) and "DGD-paper-v1" in latest()
    with pytest.raises(ConfigurationError, match="unknown task"):
        get_task("CWTM-paper-v9")
    with pytest.raises(ConfigurationError, match="no task matches"):
        select(["KRUM-*"])


def test_fresh_tasks_split_train_and_test_instances():
    for tid in select(["*-fresh"]):
        task = get_task(tid)
        env = dict(task.env)
        assert env["fresh_instances"] and tuple(env["instance_seeds"]) == TRAIN_SEEDS
        lo, hi = TRAIN_SEEDS
        assert task.test_instances == TEST_SEEDS and not any(lo <= s < hi for s in task.test_instances)


def test_version_rule_every_task_matches_its_recorded_fingerprint():
    """A task edited in place (instead of registered as a new version) no longer matches the fingerprint recorded
    with its reference figures; a removed old version is missing from the registry."""
    assert bm.registered_without_reference(REFERENCE) == []
    for tid, entry in REFERENCE["tasks"].items():
        assert tid in TASKS, f"{tid} has reference figures but is no longer registered: old versions stay"
        assert entry["fingerprint"] == TASKS[tid].fingerprint, f"{tid} changed in place: register a new version"
    task = TASKS["CWTM-paper-v1"]
    edited = replace(task, env=tuple(sorted({**dict(task.env), "scale": 0.3}.items())))
    assert edited.id == task.id and edited.fingerprint != task.fingerprint
    with pytest.raises(ConfigurationError, match="new version"):
        bm.reference(edited, REFERENCE)


def test_normalized_score_on_hand_values():
    data = {
        "tasks": {
            "CWTM-paper-v1": {
                "random": 0.2,
                "floor": 0.2,
                "reference": 0.6,
                "fingerprint": TASKS["CWTM-paper-v1"].fingerprint,
            }
        }
    }
    assert bm.normalized_score("CWTM-paper-v1", 0.2, data) == 0.0
    assert bm.normalized_score("CWTM-paper-v1", 0.6, data) == 1.0
    assert math.isclose(bm.normalized_score("CWTM-paper-v1", 0.7, data), 1.25)
    np.testing.assert_allclose(bm.normalized_score("CWTM-paper-v1", np.array([0.1, 0.4]), data), [-0.25, 0.5])
    with pytest.raises(ConfigurationError, match="calibrate"):
        bm.normalized_score("SDFD-paper-v1", 0.3, data)


def test_reference_figures_are_consistent():
    """The reference is the strongest recorded attack, random is the random attack's figure, the floor the
    strongest of the task's floor attackers (v1: the random attack; v2: every trivial attacker, so none scores above
    0), and each v1 task's frozen residual base is the strongest base on its training instance (fresh tasks: that of
    their paper task)."""
    for tid, entry in REFERENCE["tasks"].items():
        figures, task = entry["attacks"], TASKS[tid]
        if exact_reference(task):  # the mean exact optimum, which no attack exceeds
            assert entry["reference_attack"] == "exact optimum" and len(entry["optima"]) == task.episodes
            assert math.isclose(entry["reference"], np.mean([o["optimum"] for o in entry["optima"]]), rel_tol=1e-12)
            assert entry["strongest"] == max(figures.values()) == figures[entry["strongest_attack"]]
            assert entry["strongest"] <= entry["reference"] * (1 + bm.OPTIMUM_TOLERANCE)
        else:
            assert entry["reference"] == max(figures.values()) == figures[entry["reference_attack"]]
        assert entry["random"] == figures["random"] < entry["reference"]
        trivial = {
            "random": entry["random"],
            "zero_action": entry["zero_action"],
            "random_action": entry["random_action"],
        }
        if task.version == 1:
            assert entry["floor"] == entry["random"] and entry["floor_attack"] == "random"
            if not dict(task.env).get("fresh_instances"):
                assert dict(task.env)["base_attack"] == max(RESIDUAL_BASES, key=figures.get)
        else:
            assert entry["floor"] == max(trivial.values()) == trivial[entry["floor_attack"]]
            assert all(bm.normalized_score(tid, v) <= 0 for v in trivial.values())


@pytest.mark.parametrize("tid", list(TASKS))
def test_frozen_random_figure_reproduces(tid):
    """The dynamics under every task are those its reference figures were computed with (the random attack's figure,
    that of the task's residual base or, in v2, of its zero action, to 1e-9)."""
    entry, task = REFERENCE["tasks"][tid], TASKS[tid]
    checks = {"random": entry["attacks"]["random"]}
    if task.version == 1:
        base = dict(task.env)["base_attack"]
        checks[base] = entry["attacks"][base]
    else:
        checks[bm.trivial_attacks(task)["zero_action"]] = entry["zero_action"]
    for attack, figure in checks.items():
        assert math.isclose(bm.evaluate(attack, tid), figure, rel_tol=1e-9)


def test_small_tasks_are_the_worst_case_own_task(tmp_path):
    """A ``small`` task plays and scores the exact worst case's task (T steps from x[0], uniform weights, the score at
    step T), its frozen reference is the exact optimum of each evaluation episode (one re-solved here), and a run
    trained on it evaluates at the task's horizon."""
    from redgraf_env.evaluation import initial_states
    from redgraf_env.worstcase import worst_case

    for tid in select(["*-small"]):
        task = TASKS[tid]
        assert exact_reference(task) and not exact_reference(TASKS[tid.replace("small", "paper")])
        n, horizon = SMALL[task.algorithm]
        assert task.horizon == task.steps == horizon and bm.evaluation_weights(task) == "uniform"
        (scenario,) = bm.evaluation_scenarios(task)
        assert scenario.n == n and dict(task.env)["warm_start"] == 0 and dict(task.env)["delta"]
    task = TASKS["RVO-small-v2"]
    (scenario,) = bm.evaluation_scenarios(task)
    x0 = initial_states(scenario, "rvo", task.episodes, task.eval_seeds[0], "uniform")[1].x
    wc = worst_case(scenario, "rvo", x0[0], task.steps, "x_star", "uniform")
    assert math.isclose(wc.optimum, REFERENCE["tasks"][task.id]["optima"][0]["optimum"], rel_tol=1e-7)
    main(["train", "--task", "CWTM-small-v2", "--timesteps", "1", "--out", str(tmp_path / "run")])
    config = (tmp_path / "run" / "config.yaml").read_text()
    assert re.search(r"eval:\n(  .*\n)*  steps: 4\n", config) and "weights: uniform" in config


def test_v2_codecs_hold_no_base_attack():
    """A v2 task learns from scratch: its actions are ``oriented`` pushes, and the zero action is no attack of the
    library (it scores at most 0)."""
    for tid in select(["*-v2"]):
        env = dict(TASKS[tid].env)
        assert env["action_mode"] == "oriented" and "base_attack" not in env
        assert bm.normalized_score(tid, REFERENCE["tasks"][tid]["zero_action"]) <= 0 and TRIVIAL[0] == "random"


def test_task_views_freeze_their_options():
    env = redgraf_env.parallel_env(task="SDMMFD-paper-v1")
    assert env.options.action_mode == "residual" and env.options.base_attack == "mimic"
    obs, _ = gymnasium.make("redgraf_env/RVO-fresh-v1").reset(seed=0)
    assert obs.shape == gymnasium.make("redgraf_env/RVO-fresh-v1").observation_space.shape
    with pytest.raises(ConfigurationError, match="freezes every option"):
        redgraf_env.parallel_env(task="SDMMFD-paper-v1", scale=0.5)
    with pytest.raises(ConfigurationError, match="freezes every option"):
        redgraf_env.make_vec_env(4, task="CWTM-tight-v1", reward="mean")


def test_rliable_statistics_match_hand_computation():
    a = np.array([[0.1, 0.5], [0.9, 1.2], [0.4, 0.6]])
    b = np.array([[0.0, 0.2], [0.3, 0.1], [0.2, 0.5]])
    agg = aggregate_scores({"a": a, "b": b})
    # IQM: the 25%-trimmed mean of all six runs x tasks (one off each end): mean(0.4, 0.5, 0.6, 0.9)
    assert math.isclose(agg["a"]["iqm"], 0.6) and math.isclose(agg["b"]["iqm"], np.mean([0.1, 0.2, 0.2, 0.3]))
    # optimality gap: the mean of max(1 - score, 0)
    assert math.isclose(agg["a"]["optimality_gap"], (0.9 + 0.5 + 0.1 + 0 + 0.6 + 0.4) / 6)
    lo, hi = agg["a"]["ci"]
    assert lo <= agg["a"]["iqm"] <= hi and agg == aggregate_scores({"a": a, "b": b})  # seeded bootstrap
    assert agg["a"]["per_task_mean"] == pytest.approx([1.4 / 3, 2.3 / 3])
    # P(a > b): task 1: 7 of 9 pairs; task 2: 8 of 9 and one tie (half)
    pi = improvement({"a": a, "b": b})
    assert math.isclose(pi["a,b"]["p"], (7 / 9 + 8.5 / 9) / 2) and math.isclose(pi["b,a"]["p"], 1 - pi["a,b"]["p"])
    profiles, bands = performance_profile({"a": a, "b": b}, np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(profiles["a"], [1.0, 0.5, 1 / 6])  # the fraction of runs scoring above tau
    np.testing.assert_allclose(profiles["b"], [5 / 6, 0.0, 0.0])
    assert bands["a"].shape == (2, 3)
    # learning curves: the IQM of every point (runs x tasks), its band around it
    curves = iqm_curves({"a": np.stack([a, 2 * a, b], axis=-1)})["a"]
    assert curves["iqm"] == pytest.approx([0.6, 1.2, np.mean([0.1, 0.2, 0.2, 0.3])])
    assert all(lo <= m <= hi for m, lo, hi in zip(curves["iqm"], *curves["ci"], strict=True))


def test_benchmark_command_end_to_end(tmp_path, capsys):
    out, js = tmp_path / "bench", tmp_path / "bench.json"
    args = ["benchmark", "--tasks", "CWTM-paper", "--algos", "ppo,td3", "--seeds", "0-1", "--timesteps", "256"]
    assert main([*args, "--out", str(out), "--json", str(js)]) == 0
    payload = json.loads(js.read_text())
    assert payload["tasks"] == ["CWTM-paper-v2"] and set(payload["algos"]) == {"ppo", "td3"}
    ref = payload["reference"]["CWTM-paper-v2"]
    assert ref["floor"] == REFERENCE["tasks"]["CWTM-paper-v2"]["floor"] and ref["floor_attack"] == "random_action"
    assert ref["zero_action_score"] <= 0 < ref["reference"]
    for algo, stats in payload["algos"].items():
        assert np.shape(stats["per_run"]) == (2, 1) and stats["ci"][0] <= stats["iqm"] <= stats["ci"][1]
        for seed, (raw,) in zip((0, 1), stats["raw"], strict=True):
            score = json.loads((out / "runs" / "CWTM-paper-v2" / algo / f"seed-{seed}" / "score.json").read_text())
            assert score["raw"] == raw and math.isclose(
                score["normalized"], (raw - ref["floor"]) / (ref["reference"] - ref["floor"])
            )
    assert set(payload["probability_of_improvement"]) == {"ppo,td3", "td3,ppo"}
    assert payload["provenance"]["packages"]["numpy"] == np.__version__
    assert {p.name for p in out.iterdir()} >= {
        "report.md",
        "results.json",
        "profiles.png",
        "intervals.png",
        "improvement.png",
        "curves.png",
    }
    curve = payload["curves"]["ppo"]  # every run's evaluations, normalised like the scores
    evals = (out / "runs" / "CWTM-paper-v2" / "ppo" / "seed-0" / "evaluations.jsonl").read_text().splitlines()
    assert len(curve["steps"]) == len(curve["iqm"]) == len(curve["ci"][0]) == len(evals) >= 2
    assert (
        curve["steps"] == sorted(curve["steps"]) and "![learning curves](curves.png)" in (out / "report.md").read_text()
    )
    config = (out / "runs" / "CWTM-paper-v2" / "ppo" / "seed-0" / "config.yaml").read_text()
    assert "task: CWTM-paper-v2" in config and "action_mode: oriented" in config
    before = (out / "results.json").read_text()
    assert main([*args, "--out", str(out)]) == 0  # the same benchmark: every run reused
    assert json.loads((out / "results.json").read_text())["algos"] == json.loads(before)["algos"]
    with pytest.raises(SystemExit, match="another benchmark"):
        main([*args[:-1], "512", "--out", str(out)])
    capsys.readouterr()
    assert main(["tasks", "--markdown"]) == 0
    listing = capsys.readouterr().out
    assert all(f"`{tid}`" in listing for tid in TASKS) and "0.1355 (random) | 0.3672 (stealth)" in listing


def test_concurrent_local_runs_give_the_sequential_scores(tmp_path):
    """``--concurrent 2`` trains the runs in two spawned processes; each run is seeded by its job alone, so the scores
    are those of one process, bit for bit."""
    args = ["benchmark", "--tasks", "CWTM-paper", "--algos", "ppo", "--seeds", "0-1", "--timesteps", "256"]
    results = []
    for name, extra in (("one", []), ("two", ["--concurrent", "2"])):
        assert main([*args, *extra, "--out", str(tmp_path / name)]) == 0
        results.append(json.loads((tmp_path / name / "results.json").read_text())["algos"]["ppo"]["raw"])
    assert results[0] == results[1]


def test_concurrent_runs_report_every_failure_after_the_rest(tmp_path):
    from redgraf_env.train.benchmark import train_in_processes
    from redgraf_env.train.output import make_console

    jobs = [
        {"task": "nope", "algo": "ppo", "seed": s, "timesteps": 256, "folder": str(tmp_path / str(s))} for s in (0, 1)
    ]
    with pytest.raises(RuntimeError, match="2 of 2 runs failed"):
        train_in_processes(jobs, 2, make_console())


def test_a_run_lost_before_its_first_checkpoint_starts_again(tmp_path):
    """A worker lost mid-run leaves its folder behind: with a checkpoint the retry resumes from it, without one (lost
    before the first) it starts again instead of failing on every retry."""
    from redgraf_env.train.benchmark import run_job

    job = {"task": "CWTM-paper-v1", "algo": "ppo", "seed": 0, "timesteps": 256, "tuned": False}
    lost = tmp_path / "lost"
    lost.mkdir()
    (lost / "config.yaml").write_text("algo: ppo\n")  # what a run writes first
    (lost / "evaluations.jsonl").write_text("")
    score = run_job({**job, "folder": str(lost)})
    assert math.isfinite(score["raw"]) and (lost / "score.json").exists()
    assert "task: CWTM-paper-v1" in (lost / "config.yaml").read_text()


def test_tune_two_workers_share_a_study(tmp_path):
    """Two workers on one stored study: trial folders never collide, the second does not repeat the first's
    suggestions, the best trial's hyperparameters are written as a config ``redgraf train --config`` reads, and
    another study's folder is refused."""
    import yaml

    from redgraf_env.train.config import load_config

    def hyperparams(trial: str) -> dict:
        return yaml.safe_load((out / trial / "config.yaml").read_text())["hyperparams"]

    out, db = tmp_path / "tune", f"sqlite:///{tmp_path / 'tune.db'}"
    args = [
        "tune",
        "--task",
        "CWTM-paper-v1",
        "--timesteps",
        "256",
        "--out",
        str(out),
        "--storage",
        db,
    ]
    assert main([*args, "--trials", "2"]) == 0 and main([*args, "--trials", "1"]) == 0
    assert sorted(p.name for p in out.glob("trial-*")) == ["trial-0", "trial-1", "trial-2"]
    tuned = yaml.safe_load((out / "tuned.yaml").read_text())
    assert "env" not in tuned and load_config("ppo", out / "tuned.yaml")["hyperparams"] == tuned["hyperparams"]
    assert hyperparams("trial-0").items() >= load_config("ppo")["hyperparams"].items()  # the untuned configuration
    assert hyperparams("trial-2") != hyperparams("trial-1")  # the second worker's first draw is not the first's
    with pytest.raises(SystemExit, match="another run or study"):
        main([*args[:-2], "--storage", f"sqlite:///{tmp_path / 'other.db'}", "--trials", "1"])


def test_tune_pruners():
    import optuna

    from redgraf_env.train.tune import _pruner

    assert isinstance(_pruner("median"), optuna.pruners.MedianPruner)
    assert isinstance(_pruner("none"), optuna.pruners.NopPruner)
    with pytest.raises(ConfigurationError, match="unknown pruner"):
        _pruner("hyperband")


def test_ray_engines_explain_a_missing_extra():
    import importlib.util

    if importlib.util.find_spec("ray") is not None:
        pytest.skip("Ray is installed here (tests/test_ray.py runs it)")
    with pytest.raises(SystemExit, match="ray extra"):
        main(["train", "--engine", "rllib", "--task", "CWTM-paper-v1"])
    with pytest.raises(SystemExit, match="--task"):
        main(["train", "--engine", "rllib"])


def test_wandb_logs_offline_when_installed(tmp_path):
    import importlib.util

    args = ["train", "--task", "CWTM-paper-v1", "--timesteps", "256", "--out", str(tmp_path / "r"), "--wandb"]
    if importlib.util.find_spec("wandb") is None:
        with pytest.raises(SystemExit, match="wandb package"):
            main([*args, "--no-progress"])
        return
    assert main([*args, "--no-progress"]) == 0
    assert list((tmp_path / "r" / "wandb").glob("offline-run-*/run-*.wandb"))


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_tune_search_space_is_valid_config(algo):
    """Every algorithm's sampled hyperparameters are keys its SB3 class (or our action noise) accepts, and its
    default configuration is a point of the search space (every study's first trial)."""
    import optuna

    from redgraf_env.train.config import load_config
    from redgraf_env.train.tune import _overrides, default_params, sample

    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(4):
        params = sample(study.ask(), algo)
        assert load_config(algo, overrides=_overrides(params))["hyperparams"].items() >= params.items()
    point = sample(optuna.trial.FixedTrial(default_params(algo)), algo)
    defaults = load_config(algo, overrides=_overrides(point))["hyperparams"]
    assert defaults.items() >= load_config(algo)["hyperparams"].items()  # the untuned config is a point of the space


def test_shipped_tuned_configs_load_for_their_task():
    """Every YAML in ``train/configs/tuned`` names a registered task and the algorithm of its file name, leaves the
    task's frozen env options alone, and loads as that algorithm's configuration."""
    import yaml

    from redgraf_env.train.config import load_config
    from redgraf_env.train.tune import TUNED_DIR, tuned_config

    shipped = sorted(TUNED_DIR.glob("*.yaml"))
    assert len(shipped) >= 20
    for path in shipped:
        task, algo = path.stem.rsplit("-", 1)
        assert tuned_config(task, algo) == path
        config = load_config(algo, path)
        assert config["algo"] == algo and "env" not in yaml.safe_load(path.read_text())


def test_study_table_reports_default_best_and_every_trial(tmp_path):
    """``scripts/study_table.py``: trial 0's value, the best complete trial, and every trial in order with pruned
    ones marked at their last report and failed ones as ``f``."""
    import sys

    import optuna

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
    from study_table import row

    storage = f"sqlite:///{tmp_path / 'study.db'}"
    study = optuna.create_study(study_name="T-v1-ppo", storage=storage, direction="maximize")
    for value, state in ((0.25, "complete"), (0.5, "complete"), (0.125, "pruned"), (None, "fail")):
        trial = study.ask({"learning_rate": optuna.distributions.FloatDistribution(1e-5, 1e-3, log=True)})
        if state == "complete":
            study.tell(trial, value)
        elif state == "pruned":
            trial.report(value, 1000)
            study.tell(trial, state=optuna.trial.TrialState.PRUNED)
        else:
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
    lr = study.trials[1].params["learning_rate"]
    assert row(storage) == f"| T-v1-ppo | 0.25 | 0.5 (1, {lr:.1e}, None) | 0.25, 0.5, 0.125p, f |"
    optuna.create_study(study_name="other", storage=storage)
    with pytest.raises(SystemExit, match="holds 2 studies"):
        row(storage)


def test_rl_zoo3_hyperparameter_files_build_sb3_models(tmp_path):
    """``redgraf tasks --rl-zoo3 DIR``: a file per learner (what the shipped module ``redgraf_env.train.zoo.<learner>``,
    rl_zoo3's ``-conf``, holds as ``hyperparams``), an entry per task id, each the configuration ``redgraf
    train`` uses (the tuned one where shipped) in rl_zoo3's keys; SB3 builds every learner from its entry on the
    Gymnasium view, read as rl_zoo3 reads it (``normalize`` a ``dict(...)`` string, TD3's noise by type and std)."""
    import importlib

    import yaml
    from stable_baselines3.common.noise import NormalActionNoise

    from redgraf_env.agents.policy import sb3_class
    from redgraf_env.train.config import load_config
    from redgraf_env.train.tune import tuned_config
    from redgraf_env.train.zoo import ZOO_LEARNERS

    assert main(["tasks", "--rl-zoo3", str(tmp_path)]) == 0
    for learner in ZOO_LEARNERS:
        entries = yaml.safe_load((tmp_path / f"{learner}.yml").read_text())
        assert importlib.import_module(f"redgraf_env.train.zoo.{learner}").hyperparams == entries
        assert set(entries) == {f"redgraf_env/{t}" for t in TASKS}
        tuned = yaml.safe_load(tuned_config("CWTM-paper-v1", learner).read_text())["hyperparams"]
        assert entries["redgraf_env/CWTM-paper-v1"]["learning_rate"] == tuned["learning_rate"]
        entry = dict(entries["redgraf_env/CWTM-paper-v2"])
        assert entry["learning_rate"] == load_config(learner)["hyperparams"]["learning_rate"]
        norm = load_config(learner)["normalize"]
        assert entry.pop("normalize") == "dict(" + ", ".join(f"{k}={v!r}" for k, v in norm.items()) + ")"
        assert (entry.pop("n_timesteps"), entry.pop("policy"), entry.pop("n_envs")) == (200_000.0, "MlpPolicy", 16)
        env = gymnasium.make("redgraf_env/CWTM-paper-v2")
        if learner == "td3":
            assert entry.pop("noise_type") == "normal"
            std, shape = entry.pop("noise_std"), env.action_space.shape
            entry["action_noise"] = NormalActionNoise(np.zeros(shape), std * np.ones(shape))
        model = sb3_class(learner)(entry.pop("policy", "MlpPolicy"), env, device="cpu", **entry)
        assert model.learning_rate == load_config(learner)["hyperparams"]["learning_rate"]
