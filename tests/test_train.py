"""Training: crash-safe resume, determinism, off-policy buffers, the learned attack's interface, the stress command."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from redgraf_env.agents import load
from redgraf_env.errors import ConfigurationError
from redgraf_env.io import load_npz
from redgraf_env.rollout import rollout
from redgraf_env.scenario import make_scenario
from redgraf_env.simulator import Simulator
from redgraf_env.train import selection
from redgraf_env.train import stress as stress_module
from redgraf_env.train.cli import main
from redgraf_env.train.config import load_config
from redgraf_env.train.persistence import load_checkpoint

pytestmark = pytest.mark.slow  # every test here trains

SMALL = ["--set", "n_envs=4", "--set", "eval.episodes=2", "--set", "eval.steps=20", "--no-progress"]


def train_args(out: Path, timesteps: int, *extra: str) -> list[str]:
    return ["train", "--algorithm", "cwtm", "--timesteps", str(timesteps), "--out", str(out), *SMALL, *extra]


def params(path: Path) -> dict[str, torch.Tensor]:
    from stable_baselines3 import PPO

    return PPO.load(path, device="cpu").policy.state_dict()


def test_config_overrides_and_errors(tmp_path):
    cfg = load_config("ppo", overrides=["hyperparams.learning_rate=1e-3", "env.horizon=50", "mode=joint"])
    assert cfg["hyperparams"]["learning_rate"] == 1e-3 and cfg["env"]["horizon"] == 50 and cfg["mode"] == "joint"
    extra = tmp_path / "c.yaml"
    extra.write_text("hyperparams: {n_steps: 64}\n")
    assert load_config("ppo", extra)["hyperparams"]["n_steps"] == 64
    with pytest.raises(SystemExit, match="configuration error"):
        main(["train", "--resume", "--out", str(tmp_path / "nothing"), "--no-progress"])


def test_same_seed_same_model(tmp_path):
    for name in ("a", "b"):
        assert main(train_args(tmp_path / name, 2048, "--seed", "3")) == 0
    a, b = params(tmp_path / "a" / "final" / "model.zip"), params(tmp_path / "b" / "final" / "model.zip")
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert main(train_args(tmp_path / "c", 2048, "--seed", "4")) == 0
    c = params(tmp_path / "c" / "final" / "model.zip")
    assert not all(torch.equal(a[k], c[k]) for k in a)


def test_resume_after_sigkill(tmp_path):
    out, freq = tmp_path / "run", 1024
    cmd = [
        sys.executable,
        "-m",
        "redgraf_env.train.cli",
        *train_args(out, 8192, "--set", f"checkpoint_freq={freq}", "--set", "eval.freq=2048"),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    latest = out / "checkpoints" / "latest"
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if latest.exists() and int(latest.read_text().split("-")[1]) >= 3 * freq:
            break
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    killed_at = json.loads((out / "status.json").read_text())["timesteps"]
    # everything already written is intact: the published checkpoint and the best model load
    ckpt = out / "checkpoints" / latest.read_text().strip()
    params(ckpt / "model.zip")
    assert load(out, which="best") is not None
    assert main(["train", "--resume", "--timesteps", "8192", "--out", str(out), "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["timesteps"] >= 8192
    assert summary["resumed_from"] == int(ckpt.name.split("-")[1])
    versions = summary["provenance"]["packages"]  # what bit-reproducibility holds for
    assert versions["torch"] == torch.__version__ and versions["stable_baselines3"] and summary["provenance"]["cpu"]
    assert killed_at - summary["resumed_from"] <= freq + 1024  # at most one interval (and one rollout) lost
    # resume = uninterrupted: the same seed without the kill ends with the very same weights
    whole = tmp_path / "whole"
    assert main(train_args(whole, 8192, "--set", f"checkpoint_freq={freq}", "--set", "eval.freq=2048")) == 0
    a, b = params(out / "final" / "model.zip"), params(whole / "final" / "model.zip")
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_resuming_a_finished_run_equals_one_longer_run(tmp_path):
    """A run stopped at its target and resumed to a larger one ends as the run that aimed there at once."""
    every = ("--seed", "3", "--set", "checkpoint_freq=1024")
    assert main(train_args(tmp_path / "a", 4096, *every)) == 0
    assert main(train_args(tmp_path / "b", 2048, *every)) == 0
    assert main(["train", "--resume", "--timesteps", "4096", "--out", str(tmp_path / "b"), "--no-progress"]) == 0
    a, b = params(tmp_path / "a" / "final" / "model.zip"), params(tmp_path / "b" / "final" / "model.zip")
    assert all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_off_policy_checkpoint_keeps_the_replay_buffer(tmp_path, algo):
    out = tmp_path / algo
    extra = [
        "--algo",
        algo,
        "--set",
        "hyperparams.learning_starts=64",
        "--set",
        "hyperparams.buffer_size=5000",
        "--set",
        "checkpoint_freq=256",
        "--set",
        "eval.freq=100000",
        "--set",
        "hyperparams.gradient_steps=1",
    ]
    assert main(train_args(out, 512, *extra)) == 0
    ckpt = out / "checkpoints" / (out / "checkpoints" / "latest").read_text().strip()
    saved = load_npz(ckpt / "replay_buffer.npz")  # plain arrays, no pickle
    assert saved["pos"] > 0 and np.abs(saved["observations"]).sum() > 0
    model = load_checkpoint(out, yaml.safe_load((out / "config.yaml").read_text()), tmp_path / "tb")[0]
    assert model.replay_buffer.pos == saved["pos"]
    assert np.array_equal(model.replay_buffer.observations, saved["observations"])
    assert main(["train", "--resume", "--timesteps", "768", "--out", str(out), "--no-progress"]) == 0
    assert json.loads((out / "summary.json").read_text())["timesteps"] >= 768


def test_learned_policy_is_an_attack(tmp_path, paper44):
    assert main(train_args(tmp_path / "p", 1024)) == 0
    attack = load(tmp_path / "p", which="final")
    sim = Simulator([paper44] * 2, "cwtm")
    run = rollout(sim, attack, 20, np.random.default_rng(0))
    assert np.isfinite(run.final.x[:, paper44.regular]).all()
    again = rollout(sim, load(tmp_path / "p", which="final"), 20, np.random.default_rng(0))
    assert np.array_equal(run.metrics["max_dist"], again.metrics["max_dist"])


def test_stress_smoke(tmp_path, monkeypatch):
    monkeypatch.setitem(stress_module.BUDGETS, "quick", stress_module.Budget(episodes=2, steps=12, timesteps=512))
    monkeypatch.setitem(stress_module.ATTACKS, "cem", stress_module.ATTACKS["random"])  # keep the smoke test short
    out = tmp_path / "s"
    assert (
        main(
            [
                "stress",
                "--algorithms",
                "cwtm",
                "--scenario",
                "isotropic",
                "--out",
                str(out),
                "--json",
                str(tmp_path / "s.json"),
                "--seeds",
                "0,1",
                "--set",
                "env.action_mode=rank",
            ]
        )
        == 0
    )
    payload = json.loads((tmp_path / "s.json").read_text())
    assert payload["training_overrides"] == {"env.action_mode": "rank"}
    config = yaml.safe_load((out / "isotropic" / "models" / "cwtm" / "seed-1" / "config.yaml").read_text())
    assert config["env"]["action_mode"] == "rank"  # --set reaches the learned attackers, after the stress test's own
    entry = payload["scenarios"]["isotropic"]["algorithms"]["cwtm"]
    assert entry["theory"]["R_star"] is not None and entry["assumptions_hold"] is True
    scored = {**entry["attacks"], **entry["found"]}
    assert "box_corner" in entry["found"] and entry["residual_base"] in scored
    assert entry["strongest"] in {*scored, "learned[0]", "learned[1]"}, entry["strongest"]
    assert isinstance(entry["violation"], bool) and entry["tightness"] is not None
    assert entry["anytime_violation"] is False and entry["cap"] is not None and entry["floor"] is not None
    learned = entry["learned"]["max_dist_xc"]
    assert len(learned["per_seed"]) == 2 and learned["ci"][0] <= learned["iqm"] <= learned["ci"][1]
    if entry["strongest"].startswith("learned"):
        achieved = learned["per_seed"][int(entry["strongest"][8])]
    else:
        achieved = scored[entry["strongest"]]["max_dist_xc"]
    assert entry["tightness"] * entry["R_star"] == pytest.approx(achieved)
    best = max(entry["attacks"], key=lambda n: entry["attacks"][n]["max_dist"])
    assert entry["best_hand_made"] == {"name": best, "max_dist": entry["attacks"][best]["max_dist"]}
    assert entry["attack_effect"] == pytest.approx(
        (entry["achieved"] - entry["floor"]) / (entry["cap"] - entry["floor"])
    )
    assert "max_dist_xc" in entry["attacks"]["stealth"]
    assert payload["weights"] == "random" and entry["certified_kind"] == "every weight draw"
    if entry["certified"] is not None:  # the bracket is certified / the strongest attack's max_i ||x_i - x*||
        assert entry["bracket"] >= 1.0 and entry["certified"] >= max(e["max_dist"] for e in scored.values())
    for name in ("report.md", "results.json", "isotropic/tightness.png", "isotropic/curves_cwtm.png"):
        assert (out / name).stat().st_size > 100
    assert make_scenario("isotropic", seed=44).r_star > 0


def test_the_residual_base_is_the_strongest_attack_a_residual_can_start_from():
    """``residual_base``: the run's strongest of the formula attacks, ``box_corner``, ``cem`` and the lessons; a
    ``cem`` base is its fitted theta as a ``directional`` base whose overrides read back as the same doubles; a
    lesson is its re-planning form with its horizon and objective; ``line_search`` (no fixed parameters) is never
    one."""
    from redgraf_env.agents import make_attack
    from redgraf_env.agents.envs import make_base
    from redgraf_env.game import EnvOptions

    cem = make_attack("cem")
    cem.theta = np.array([1 / 3, -2e-7, 12345.678901234567])
    attacks = {"stealth": make_attack("stealth"), "box_corner": make_attack("box_corner"), "cem": cem}
    scores = {"stealth": 0.3, "box_corner": 0.2, "cem": 0.31, "line_search": 0.5}
    name, attack, sets = selection.residual_base(scores, attacks)
    assert name == "cem" and sets["env.base_attack"] == "directional"
    options = EnvOptions.from_config(load_config("ppo", overrides=sets))
    assert np.array_equal(make_base(options).theta, cem.theta) and np.array_equal(attack.theta, cem.theta)
    scores["box_corner"] = 0.4
    name, attack, sets = selection.residual_base(scores, attacks)
    assert (name, sets) == ("box_corner", {"env.base_attack": "box_corner"}) and attack is attacks["box_corner"]
    attacks["split"], scores["split"] = make_attack("split", horizon=3, objective="x_c"), 0.45
    name, attack, sets = selection.residual_base(scores, attacks)
    assert name == "split" and attack.replan and (attack.horizon, attack.objective) == (3, "x_c")
    base = make_base(EnvOptions.from_config(load_config("ppo", overrides={**sets, "env.action_mode": "residual"})))
    assert (base.name, base.replan, base.horizon, base.objective) == ("split", True, 3, "x_c")


def test_a_fresh_instance_run_is_scored_on_its_validation_instances(tmp_path, monkeypatch):
    """With ``eval.instances: K`` the callback scores every policy on the first K instances of the training range
    (``validation_scenarios``), ``eval.episodes`` episodes each; without fresh instances the option is refused."""
    import redgraf_env.train.train as train_module

    seen = []
    real = train_module.evaluate
    monkeypatch.setattr(train_module, "evaluate", lambda sc, *a, **k: seen.append(sc) or real(sc, *a, **k))
    fresh = ["--set", "env.fresh_instances=true", "--set", "env.instance_seeds=[1000, 1040]"]
    main([*train_args(tmp_path / "run", 64, *fresh, "--set", "eval.instances=3"), "--set", "eval.freq=1000"])
    scored = [[sc.seed for sc in group] for group in seen if isinstance(group, list)]  # (base_attack: auto is not)
    assert scored and all(seeds == scored[0] for seeds in scored)
    assert len(scored[0]) == 3 and scored[0] == sorted(scored[0]) and scored[0][0] >= 1000
    with pytest.raises(SystemExit, match=r"eval\.instances=3 .* needs env\.fresh_instances"):
        main(train_args(tmp_path / "fixed", 64, "--set", "eval.instances=3"))


def test_a_run_folder_is_never_mixed(tmp_path):
    out = tmp_path / "run"
    every = ("--set", "checkpoint_freq=64", "--set", "hyperparams.n_steps=16", "--set", "hyperparams.batch_size=16")
    assert main(train_args(out, 256, *every)) == 0
    with pytest.raises(SystemExit, match="already holds a run"):
        main(train_args(out, 256, *every))
    target = yaml_target(out)
    assert main(["train", "--resume", "--out", str(out), "--no-progress"]) == 0  # keeps the recorded target
    assert yaml_target(out) == target == 256
    assert main([*train_args(out, 512, *every), "--overwrite"]) == 0 and yaml_target(out) == 512
    (tmp_path / "stress").mkdir()
    (tmp_path / "stress" / "old.json").write_text("{}")
    with pytest.raises(SystemExit, match="already holds a stress run"):
        main(["stress", "--out", str(tmp_path / "stress")])


def yaml_target(out):
    import yaml

    return yaml.safe_load((out / "config.yaml").read_text())["timesteps"]


def test_a_damaged_checkpoint_falls_back_to_the_previous_one(tmp_path, capsys):
    """Checkpoints carry checksums; resuming skips a damaged latest one, naming the file. The project's own state is
    npz / JSON: a PPO run folder holds no pickle besides SB3's model zip."""
    out = tmp_path / "run"
    every = ("--set", "checkpoint_freq=512", "--set", "hyperparams.n_steps=64", "--set", "hyperparams.batch_size=64")
    assert main(train_args(out, 1024, *every)) == 0
    ckpts = out / "checkpoints"
    latest = ckpts / (ckpts / "latest").read_text().strip()
    previous = [p for p in ckpts.glob("step-*") if p != latest]
    assert len(previous) == 1 and (latest / "checksums.json").exists()
    assert not list(out.rglob("*.pkl")) and (latest / "vecnormalize.npz").exists() and (latest / "rng.json").exists()
    model = latest / "model.zip"
    model.write_bytes(model.read_bytes()[:100])  # a write cut short
    assert main(["train", "--resume", "--timesteps", "1536", "--out", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "damaged (model.zip)" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["resumed_from"] == int(previous[0].name.split("-")[1]) and summary["timesteps"] >= 1536
    (ckpts / "latest").write_text("../../elsewhere")  # a pointer that leaves the run folder is not followed
    assert main(["train", "--resume", "--timesteps", "2048", "--out", str(out), "--no-progress"]) == 0
    with pytest.raises(Exception, match="outside the run folder"):
        load(out, which="../other")


def test_resume_of_a_finished_run(tmp_path, capsys):
    """A finished run resumes from its end state (not an older checkpoint); at its target it trains nothing and
    says so; the progress bar ends at the target."""
    out = tmp_path / "run"
    assert main([*train_args(out, 1000), "--set", "checkpoint_freq=512"]) == 0
    end = json.loads((out / "summary.json").read_text())["timesteps"]
    assert (out / "checkpoints" / "latest").read_text().strip() == f"step-{end:010d}"
    assert main(["train", "--resume", "--out", str(out), "--no-progress"]) == 0
    assert "nothing to do" in capsys.readouterr().out
    assert json.loads((out / "summary.json").read_text())["resumed_from"] == end
    assert main(["train", "--resume", "--timesteps", str(end + 1), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    target = end + 1
    assert f"{target:,}/{target:,}" in printed.replace(" ", "") or f"{target}/{target}" in printed.replace(" ", "")
    assert json.loads((out / "summary.json").read_text())["resumed_from"] == end


def test_loading_a_run_unpickles_nothing_from_its_model_zip(tmp_path, monkeypatch):
    """Every pickled entry of SB3's zip is replaced on load (``agents.policy.load_model``): loading works with
    cloudpickle disabled, for the learned attacker and for --resume."""
    import stable_baselines3.common.save_util as save_util

    out = tmp_path / "run"
    assert main([*train_args(out, 1024), "--set", "checkpoint_freq=512"]) == 0

    def refuse(*args, **kwargs):
        raise AssertionError("a pickle from the model zip was executed")

    monkeypatch.setattr(save_util.cloudpickle, "loads", refuse)
    assert load(out, which="final") is not None
    assert main(["train", "--resume", "--timesteps", "2048", "--out", str(out), "--no-progress"]) == 0


@pytest.mark.slow
def test_stress_warm_starts_the_learned_attackers_from_the_whitebox(tmp_path, monkeypatch):
    """``--warm-start``: one white-box search per filter, scored as its own row and cloned into every seed's
    attacker before RL; the JSON reports the clones (before RL) beside the learned attackers. The gate: a seed whose
    warm start cannot beat the residual base on validation (here seed 1, made to) is trained again without it, and
    the selection runs over both runs."""
    from redgraf_env.agents import whitebox as wb_module

    real_select = stress_module.select

    def gated_select(candidates, base, play, seed):  # seed 0's warm start wins; seed 1's loses, its scratch run wins
        chosen = real_select(candidates, base, play, seed)
        first = seed == stress_module.validation_seed(44, 0)
        kept = "scratch/final" if "scratch/final" in candidates else "warm/final" if first else selection.BASE
        return dataclasses.replace(chosen, kept=kept)

    monkeypatch.setattr(stress_module, "select", gated_select)

    monkeypatch.setitem(stress_module.BUDGETS, "quick", stress_module.Budget(episodes=2, steps=12, timesteps=256))
    monkeypatch.setitem(stress_module.ATTACKS, "cem", stress_module.ATTACKS["random"])
    monkeypatch.setattr(wb_module, "_FITS", {})
    init = wb_module.WhiteBox.__init__  # residual plans only (a clonable one), and a short search
    short = {"restarts": (), "policy": False, "iterations": 2}
    monkeypatch.setattr(wb_module.WhiteBox, "__init__", lambda self, **kw: init(self, **{**short, **kw}))
    out = tmp_path / "s"
    args = ["stress", "--algorithms", "cwtm", "--scenario", "isotropic", "--out", str(out), "--seeds", "0,1"]
    assert main([*args, "--warm-start", "--json", str(tmp_path / "s.json")]) == 0
    entry = json.loads((tmp_path / "s.json").read_text())["scenarios"]["isotropic"]["algorithms"]["cwtm"]
    assert entry["warm_start"]["clone.attack"] == "whitebox" and entry["whitebox"]["max_dist"] > 0
    assert len(entry["learned"]["cloned_max_dist"]["per_seed"]) == 2
    kept = [sel["kept"] for sel in entry["learned"]["selection"]]
    assert kept == ["warm/final", "scratch/final"], kept
    assert len(wb_module._FITS) == 1  # the row and both clones: one search
    models = out / "isotropic" / "models" / "cwtm"
    for run in (models / "seed-0", models / "seed-1-warm"):
        assert json.loads((run / "clone.json").read_text())["params"] == {"horizon": 12}
        assert (run / "cloned" / "model.zip").is_file()
    assert not (models / "seed-1" / "clone.json").exists() and (models / "seed-1" / "best").is_dir()
    assert sorted(p.name for p in models.iterdir()) == ["seed-0", "seed-1", "seed-1-warm"]


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_zero_actor_init_starts_on_the_residual_base(tmp_path, algo):
    """``hyperparams.actor_init=zero``: the untrained policy's deterministic action is exactly 0 (the residual base);
    SB3's own initialisation of the off-policy actors is not; ``set_constant`` gives any action in (-1, 1); another
    init is refused, naming the option."""
    from redgraf_env.train.clone import set_constant
    from redgraf_env.train.persistence import build_env, build_model

    def actions(init: str, constant: float | None = None) -> np.ndarray:
        overrides = ["n_envs=2", "env.base_attack=stealth", f"hyperparams.actor_init={init}"]
        config = load_config(algo, overrides=overrides)
        config.update(algorithm="cwtm", scenario="paper", seed=0, instance_seed=44, timesteps=64)
        env = build_env(config)
        model = build_model(config, env, tmp_path / init)
        if constant is not None:  # ``clone.constant``'s setter, through the tanh of SAC's and TD3's actors
            set_constant(model, np.full(env.action_space.shape, constant))
        return model.predict(env.reset(), deterministic=True)[0]

    assert np.array_equal(actions("zero"), np.zeros_like(actions("zero")))
    assert np.allclose(actions("sb3", 0.5), 0.5, atol=1e-6)
    if algo != "ppo":  # PPO's action layer starts near zero, the others' do not; their tanh never reaches 1
        from redgraf_env.train.clone import check_settings

        assert np.abs(actions("sb3")).max() > 0.01
        with pytest.raises(ConfigurationError, match=r"\(-1, 1\)"):
            check_settings(load_config(algo, overrides=["clone.constant=1"]))
    with pytest.raises(ConfigurationError, match="actor_init"):
        load_config(algo, overrides=["hyperparams.actor_init=small"])
