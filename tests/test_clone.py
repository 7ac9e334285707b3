"""Behaviour cloning (``redgraf train``'s ``clone``): the residual actions that reproduce given messages, and a run
that clones an attack before RL."""

from __future__ import annotations

import json

import numpy as np
import pytest
from redgraf_env.train.cli import main
from redgraf_env.train.clone import residual_actions

from redgraf_env.errors import ConfigurationError
from redgraf_env.game import DEAD_ZONE, EnvOptions, decode, make_game, reset, structured_actions


@pytest.mark.parametrize(("algorithm", "per_receiver"), [("cwtm", False), ("cwtm", True), ("sdmmfd", False)])
def test_residual_actions_invert_the_codec(algorithm, per_receiver):
    """Messages decoded from actions outside the dead zone give those actions back (every channel, one row per agent
    or one per receiver); the base attack's own messages give zero."""
    options = EnvOptions(  # no warm start: the y channel has not converged yet (its spread would be rounding)
        algorithm=algorithm, action_mode="residual", base_attack="mimic", per_receiver=per_receiver, warm_start=0
    )
    game = make_game(options, 3)
    rng = np.random.default_rng(0)
    state = reset(game, rng)
    size = (3, game.n_agents, game.action_size)
    actions = rng.choice([-1.0, 1.0], size) * rng.uniform(DEAD_ZONE + 0.05, 0.95, size)
    messages = decode(game, state.inst, state.sim, structured_actions(game, actions))
    b, ag, row = state.inst.edges[:3]
    used = np.zeros((3, game.n_agents, game.action_rows), bool)  # rows of receivers an agent has
    used[b, ag, row if per_receiver else 0] = True
    fitted = structured_actions(game, residual_actions(game, state, messages))
    assert np.allclose(fitted[used], structured_actions(game, actions)[used], atol=1e-9)
    assert np.array_equal(fitted[~used], np.zeros_like(fitted[~used]))
    base = decode(game, state.inst, state.sim, structured_actions(game, np.zeros(size)))
    assert np.array_equal(residual_actions(game, state, base), np.zeros(size))


def test_clone_needs_the_residual_codec():
    game = make_game(EnvOptions(algorithm="cwtm", action_mode="oriented"), 1)
    state = reset(game, np.random.default_rng(0))
    with pytest.raises(ConfigurationError, match="residual"):
        residual_actions(game, state, decode(game, state.inst, state.sim, np.zeros((1, game.n_agents, 1, game.d_msg))))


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
