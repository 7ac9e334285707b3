"""Behaviour cloning (``redgraf train``'s ``clone``): the actions that reproduce given messages, and a run
that clones an attack before RL."""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from redgraf_env.agents.envs import make_base
from redgraf_env.errors import ConfigurationError
from redgraf_env.game import DEAD_ZONE, EnvOptions, decode, make_game, reset, structured_actions
from redgraf_env.train.cli import main
from redgraf_env.train.clone import teacher_actions, whitebox_overrides


@pytest.mark.parametrize("mode", ["residual", "quantile"])
@pytest.mark.parametrize(("algorithm", "per_receiver"), [("cwtm", False), ("cwtm", True), ("sdmmfd", False)])
def test_teacher_actions_invert_the_codec(algorithm, per_receiver, mode):
    """Messages decoded from actions (outside ``residual``'s dead zone) give those actions back (every channel, one
    row per agent or one per receiver); ``residual``'s base attack's own messages give zero."""
    options = EnvOptions(  # no warm start: the y channel has not converged yet (its spread would be rounding)
        algorithm=algorithm, action_mode=mode, base_attack="mimic", per_receiver=per_receiver, warm_start=0
    )
    game = make_game(options, 3, base=make_base(options))
    rng = np.random.default_rng(0)
    state = reset(game, rng)
    size = (3, game.n_agents, game.action_size)
    actions = rng.choice([-1.0, 1.0], size) * rng.uniform(DEAD_ZONE + 0.05, 0.95, size)
    messages = decode(game, state.inst, state.sim, structured_actions(game, actions))
    b, ag, row = state.inst.edges[:3]
    used = np.zeros((3, game.n_agents, game.action_rows), bool)  # rows of receivers an agent has
    used[b, ag, row if per_receiver else 0] = True
    fitted = structured_actions(game, teacher_actions(game, state, messages))
    assert np.allclose(fitted[used], structured_actions(game, actions)[used], atol=1e-9)
    assert np.array_equal(fitted[~used], np.zeros_like(fitted[~used]))
    if mode == "residual":
        base = decode(game, state.inst, state.sim, structured_actions(game, np.zeros(size)))
        assert np.array_equal(teacher_actions(game, state, base), np.zeros(size))


def test_quantile_actions_per_receiver_reproduce_stealth():
    """``stealth`` sends each receiver an order statistic of its values, so one ``quantile`` row per receiver
    reproduces it exactly: the codec of its fitted actions sends its messages."""
    from redgraf_env.agents import make_attack

    game = make_game(EnvOptions(algorithm="cwtm", action_mode="quantile", per_receiver=True), 4)
    state = reset(game, np.random.default_rng(1))
    sent = make_attack("stealth")(state.inst.sim, state.sim, None)
    fitted = structured_actions(game, teacher_actions(game, state, sent))
    again = decode(game, state.inst, state.sim, fitted)
    b, _, _, recv, slot = state.inst.edges
    assert np.allclose(again.x[b, recv, slot], sent.x[b, recv, slot], rtol=0, atol=1e-12)


def test_quantile_actions_give_ties_the_outermost_rank():
    """A message equal to several of the receiver's values (ties) reads as the rank farthest from x*: the honest
    extreme (action +1) stays +1 whatever ties sit at the top."""
    game = make_game(EnvOptions(algorithm="cwtm", action_mode="rank", per_receiver=True), 2)
    state = reset(game, np.random.default_rng(2))
    x = state.sim.x.copy()
    net = state.inst.sim.net
    x[:, net.regular[0]] = np.round(x[:, net.regular[0]], 1)  # many equal coordinates
    tied = replace(state, sim=replace(state.sim, x=x))
    top = decode(game, tied.inst, tied.sim, np.ones((2, game.n_agents, game.max_receivers, game.d_msg)))
    fitted = structured_actions(game, teacher_actions(game, tied, top))
    b, ag, row = tied.inst.edges[:3]
    assert np.array_equal(fitted[b, ag, row], np.ones_like(fitted[b, ag, row]))


def test_a_constant_teacher_is_cloned_exactly(tmp_path):
    """A teacher whose action is the same in every state (here the white-box search's constant 0.999 schedule in
    the ``rank`` codec) becomes the policy head's bias: the clone plays it for every observation."""
    from redgraf_env.agents import load
    from redgraf_env.rollout import rollout
    from redgraf_env.scenario import make_scenario
    from redgraf_env.simulator import Simulator

    out = tmp_path / "run"
    params = "{horizon: 12, iterations: 1, batch: 2, restarts: [0.999], bases: [], policy: false}"
    sets = ["env.action_mode=rank", "clone.attack=whitebox", f"clone.params={params}", "clone.steps=512"]
    args = ["train", "--algorithm", "sdmmfd", "--timesteps", "64", "--out", str(out), "--no-progress"]
    assert main([*args, *[x for s in sets for x in ("--set", s)], "--set", "hyperparams.n_steps=16"]) == 0
    report = json.loads((out / "clone.json").read_text())
    assert report["constant"] is True and report["loss_after"] < 1e-12
    attack = load(out, which="cloned")
    sim = Simulator([make_scenario("paper", seed=44)] * 2, "sdmmfd")
    rollout(sim, attack, 3, np.random.default_rng(0))
    obs = np.random.default_rng(1).normal(0, 5, (6, attack.model.observation_space.shape[0])).astype(np.float32)
    actions, _ = attack.model.predict(obs, deterministic=True)
    assert np.allclose(actions, [0.999, 0.999, 1.0, 1.0], atol=1e-6)


def test_clone_constant_starts_the_policy_at_that_action(tmp_path):
    """``clone.constant=1`` in the ``rank`` codec: the cloned policy plays the codec's corner for any observation, and
    scores what the corner scores (``scripts/codec_sensitivity.py --constants 1``) on the same episodes."""
    from redgraf_env.agents import load
    from redgraf_env.evaluation import evaluate
    from redgraf_env.scenario import make_scenario

    sys.path.insert(0, str(Path(__file__).parents[1] / "scripts"))
    from codec_sensitivity import ConstantCodec

    out = tmp_path / "run"
    args = ["train", "--algorithm", "sdmmfd", "--timesteps", "64", "--out", str(out), "--no-progress"]
    sets = ["env.action_mode=rank", "clone.constant=1", "hyperparams.n_steps=16"]
    assert main([*args, *[x for s in sets for x in ("--set", s)]]) == 0
    assert json.loads((out / "clone.json").read_text()) == {"attack": None, "action": 1.0, "constant": True}
    attack = load(out, which="cloned")
    obs = np.random.default_rng(1).normal(0, 5, (6, attack.model.observation_space.shape[0])).astype(np.float32)
    assert np.array_equal(attack.model.predict(obs, deterministic=True)[0], np.ones((6, 4), np.float32))
    sc = make_scenario("paper", seed=44)
    corner = ConstantCodec(EnvOptions(algorithm="sdmmfd", action_mode="rank", per_receiver=False), 1.0)
    scores = [evaluate(sc, "sdmmfd", a, 2, 20, 3).mean("max_dist") for a in (attack, corner)]
    assert scores[0] == pytest.approx(scores[1], rel=1e-12)
    with pytest.raises(SystemExit, match="exclude"):
        main([*args, "--overwrite", "--set", "clone.constant=1", "--set", "clone.attack=stealth"])
    with pytest.raises(SystemExit, match=r"\[-1, 1\]"):
        main([*args, "--overwrite", "--set", "env.action_mode=rank", "--set", "clone.constant=2"])


def test_clone_run_distils_a_trained_attacker(tmp_path):
    """``clone.run=RUN``: another run's attacker is the teacher; its messages are cloned into the new policy (here a
    teacher whose policy sits at a constant action, so the clone must reach it: the error falls by 100x)."""
    teacher = tmp_path / "teacher"
    base = ["train", "--algorithm", "cwtm", "--timesteps", "64", "--no-progress", "--set", "hyperparams.n_steps=16"]
    assert main([*base, "--out", str(teacher), "--set", "env.action_mode=rank", "--set", "clone.constant=0.5"]) == 0
    student = tmp_path / "student"
    sets = ["env.action_mode=rank", f"clone.run={teacher}", "clone.which=cloned", "clone.steps=1024", "clone.epochs=30"]
    assert main([*base, "--out", str(student), *[x for s in sets for x in ("--set", s)]]) == 0
    report = json.loads((student / "clone.json").read_text())
    assert report["run"] == str(teacher) and report["which"] == "cloned" and report["attack"] is None
    assert report["loss_after"] < report["loss_before"] / 100
    with pytest.raises(SystemExit, match="exclude"):
        main(
            [*base, "--out", str(student), "--overwrite", "--set", f"clone.run={teacher}", "--set", "clone.constant=1"]
        )


def test_collect_on_evaluation_episodes_starts_from_x0():
    """``clone.episodes=evaluation``: the data's episodes start at x[0] (no warm start) and run ``length`` steps,
    where the training's start after the warm start and run ``horizon`` steps."""
    from redgraf_env.agents import make_attack
    from redgraf_env.game import observe
    from redgraf_env.train.clone import collect

    game = make_game(EnvOptions(algorithm="cwtm", horizon=10, warm_start=5, action_mode="rank"), 2)
    obs, acts, _ = collect(game, make_attack("stealth"), 1, 0, length=25)
    assert obs.shape[0] == acts.shape[0] == 25 * 2  # one episode of 25 steps, 2 networks each
    at_x0 = replace(game, options=replace(game.options, warm_start=0))
    first = observe(at_x0, reset(at_x0, np.random.default_rng([0, 7001])), joint=False)
    assert np.array_equal(obs[:2], first)
    trained, _, _ = collect(game, make_attack("stealth"), 1, 0)
    assert trained.shape[0] == 10 * 2 and not np.array_equal(trained[:2], first)


def test_clone_needs_a_codec_it_inverts():
    game = make_game(EnvOptions(algorithm="cwtm", action_mode="oriented"), 1)
    state = reset(game, np.random.default_rng(0))
    with pytest.raises(ConfigurationError, match="residual"):
        teacher_actions(game, state, decode(game, state.inst, state.sim, np.zeros((1, game.n_agents, 1, game.d_msg))))


def test_train_clones_before_rl(tmp_path):
    """The run fits the policy to the teacher (the squared action error falls), records it, and its first
    evaluation scores the cloned policy."""
    out = tmp_path / "run"
    args = ["train", "--algorithm", "cwtm", "--timesteps", "64", "--out", str(out), "--no-progress"]
    sets = ["env.base_attack=mimic", "clone.attack=stealth", "clone.steps=1024", "clone.epochs=5", "eval.freq=1000"]
    assert main([*args, *[x for s in sets for x in ("--set", s)]]) == 0
    report = json.loads((out / "clone.json").read_text())
    assert report["attack"] == "stealth" and report["samples"] >= 1024
    assert report["loss_after"] < report["loss_before"]
    assert json.loads((out / "evaluations.jsonl").read_text().splitlines()[0])["timesteps"] <= 64
    with pytest.raises(SystemExit):
        main([*args[:-2], str(tmp_path / "bad"), "--set", "clone.nonsense=1"])


def test_a_policy_cloned_from_stealth_scores_within_10_percent_of_it(tmp_path):
    """Issue 11's check: ``stealth`` cloned into a PPO policy of the ``rank`` codec, one row per receiver, scores
    within 10% of ``stealth`` itself (the evaluation protocol of the quick stress test). The quantile codec, whose
    messages interpolate between ranks, cannot: ``stealth`` sits on a knife edge (its exact quantile actions plus
    noise of 0.02 score 0.265 against its 0.367, README), while the nearest rank absorbs the clone's error."""
    from redgraf_env.agents import load, make_attack
    from redgraf_env.evaluation import evaluate
    from redgraf_env.scenario import make_scenario

    out = tmp_path / "run"
    sets = ["env.action_mode=rank", "env.per_receiver=true", "clone.attack=stealth", "clone.steps=16384"]
    sets += ["clone.epochs=100", "hyperparams.n_steps=16", "eval.freq=100000"]
    args = ["train", "--algorithm", "cwtm", "--timesteps", "64", "--out", str(out), "--no-progress"]
    assert main([*args, *[x for s in sets for x in ("--set", s)]]) == 0
    scenario = make_scenario("paper", seed=44)
    cloned, stealth = (
        evaluate(scenario, "cwtm", attack, 4, 150, 44).mean("max_dist")
        for attack in (load(out, which="cloned"), make_attack("stealth"))
    )
    assert cloned >= 0.9 * stealth


def test_whitebox_overrides_contain_the_plans_pushes():
    """A residual plan keeps its base and a scale whose largest push is 0.8 of the action's; a codec schedule or the
    closed-loop policy is cloned into its codec, when that codec has an inverse."""
    rows = np.array([[[0.5, -1.6, 0.0, 0.0]]])
    assert whitebox_overrides(("mimic", rows), 300) == {
        "clone.attack": "whitebox",
        "clone.params": {"horizon": 300},
        "clone.episodes": "evaluation",
        "env.base_attack": "mimic",
        "env.base_params": {},
        "env.scale": 4,
    }
    stealth = whitebox_overrides(("stealth", 0 * rows), 150)
    assert {k: stealth[k] for k in ("env.base_attack", "env.base_params", "env.scale")} == {
        "env.base_attack": "stealth",
        "env.base_params": {},
        "env.scale": 2.5,
    }
    codec = {
        "clone.attack": "whitebox",
        "clone.params": {"horizon": 150},
        "clone.episodes": "evaluation",
        "env.action_mode": "quantile",
        "env.per_receiver": False,
    }
    assert whitebox_overrides((None, rows), 150) == codec
    assert whitebox_overrides(("policy", object()), 150) == codec
    assert whitebox_overrides((None, rows), 150, codec="oriented") is None


def test_train_clones_the_whitebox_attack(tmp_path):
    """``clone.attack=whitebox`` with the search's parameters: the clone is recorded, kept as ``cloned`` and plays."""
    from redgraf_env.agents import load
    from redgraf_env.rollout import rollout
    from redgraf_env.scenario import make_scenario
    from redgraf_env.simulator import Simulator

    out = tmp_path / "run"
    params = "{horizon: 12, iterations: 1, batch: 2, restarts: [0.999], bases: [mimic], policy: false}"
    sets = ["env.base_attack=mimic", "env.scale=2.5", "clone.attack=whitebox", f"clone.params={params}"]
    sets += ["clone.steps=256", "clone.epochs=2", "eval.freq=1000"]
    args = ["train", "--algorithm", "sdfd", "--timesteps", "64", "--out", str(out), "--no-progress"]
    assert main([*args, *[x for s in sets for x in ("--set", s)]]) == 0
    report = json.loads((out / "clone.json").read_text())
    assert report["attack"] == "whitebox" and report["params"]["horizon"] == 12
    sim = Simulator([make_scenario("paper", seed=44)] * 2, "sdfd")
    run = rollout(sim, load(out, which="cloned"), 5, np.random.default_rng(0))
    assert np.isfinite(run.metrics["max_dist"]).all()
