"""Behaviour cloning of an attack into the policy before RL: ``redgraf train``'s ``clone`` setting.

``--set clone.attack=cem`` (with the ``residual`` or ``quantile`` action mode): the teacher plays the game on the
run's networks, fresh episodes of its own seed. At every step the action whose messages come closest to the
teacher's (``teacher_actions``: one action row per agent and channel, so a per-receiver teacher is approximated,
unless ``per_receiver``) is recorded with the observation, and the game steps with that action, so the states are
those the clone meets. The policy's deterministic action is then regressed on it by Adam through SB3's
own forward pass, on observations normalised by the run's VecNormalize statistics (updated with the data first).
This warm-starts a policy from an attack that is no fixed residual base (a search such as ``cem``, fitted afresh
on every run); RL then fine-tunes it, and the evaluation callback, which scores the cloned policy at step 0, keeps the
best.

``--set clone.constant=A`` starts the policy at the constant action A in every coordinate instead, with no
teacher: e.g. the ``rank`` codec's corner A = 1, each receiver's honest value farthest from x*. ``--set
clone.run=RUN [--set clone.which=best]`` distils another run's trained attacker (any algorithm, any codec: its
messages are the teacher's); the run's model is loaded as for ``redgraf evaluate``, so only trusted runs. ``--set
clone.episodes=evaluation`` records the data on episodes as the evaluation plays them (from x[0], ``eval.steps``
steps) rather than as training does (after the warm start, ``horizon`` steps).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
from rich.console import Console

from redgraf_env.agents.base import Attack
from redgraf_env.agents.envs import make_base
from redgraf_env.agents.registry import RESIDUAL_BASES
from redgraf_env.errors import ConfigurationError
from redgraf_env.game import (
    DEAD_ZONE,
    Game,
    GameState,
    observe,
    quantile_actions,
    reset,
    step,
)
from redgraf_env.simulator import Messages, honest_spread

INVERTIBLE_CODECS = ("quantile", "rank")
"""The codecs besides ``residual`` whose actions ``teacher_actions`` recovers from messages."""
DEFAULTS = {
    "attack": None,
    "constant": None,
    "run": None,
    "which": "best",
    "episodes": "env",
    "params": {},
    "steps": 8192,
    "epochs": 60,
    "batch_size": 256,
    "learning_rate": 1e-3,
}


def whitebox_overrides(plan: tuple[str | None, object], horizon: int, codec: str = "quantile") -> dict | None:
    """``redgraf train`` overrides that warm-start a policy from a fitted white-box attack whose played plan is
    ``plan`` (``WhiteBox.theta``: (base, schedule)) through the search's ``codec``: clone it (the same search,
    ``horizon`` steps, found again in the process's cache). A residual over a ``RESIDUAL_BASES`` attack keeps that
    base (with no parameters: it replaces a ``directional`` base), with a ``scale`` whose pushes contain the plan's: a
    residual row r moves a message by r ranges, an action a' by scale / 2 ranges, so scale = 2.5 max(1, max |r|) puts
    the largest row at a' = 0.8. A codec schedule or the closed-loop policy (one row per agent, the same quantile to
    every receiver) is cloned into that codec, where ``teacher_actions`` inverts it exactly. The clone's data: episodes
    as the evaluation plays them (``clone.episodes=evaluation``), where the plan's schedule starts. None where neither
    holds (the ``oriented`` codec, which has no inverse)."""
    base, schedule = plan
    # the plan is a schedule from x[0]: its data is recorded on episodes as the evaluation plays them
    clone = {"clone.attack": "whitebox", "clone.params": {"horizon": horizon}, "clone.episodes": "evaluation"}
    if base in RESIDUAL_BASES:
        scale = float(f"{2.5 * max(1.0, float(np.abs(schedule).max())):.6g}")  # 6 significant digits
        scale = int(scale) if scale.is_integer() else scale
        return {**clone, "env.base_attack": base, "env.base_params": {}, "env.scale": scale}
    if base in (None, "policy") and codec in INVERTIBLE_CODECS:
        return {**clone, "env.action_mode": codec, "env.per_receiver": False}
    return None


def teacher_actions(game: Game, state: GameState, teacher: Messages) -> np.ndarray:
    """(B, A, action_size) actions whose messages come closest to ``teacher``'s, in the game's codec: per edge with
    ``per_receiver``, else per agent, channel and coordinate over the agent's edges (least squares in the messages
    for ``residual``, the mean action for ``quantile``); clipped to [-1, 1], ``residual``'s dead zone undone."""
    opt, inst = game.options, state.inst
    if opt.action_mode not in ("residual", *INVERTIBLE_CODECS):
        raise ConfigurationError(
            "clone needs env.action_mode=residual (the push over a base attack) or quantile (an order statistic of "
            f"the receiver's values), got {opt.action_mode!r}"
        )
    net, d = inst.sim.net, game.d
    b, ag, row, recv, slot = inst.edges
    base = make_base(opt)(inst.sim, state.sim, None) if opt.action_mode == "residual" else None
    rows = game.max_receivers if opt.per_receiver else 1
    key = (b, ag, row if opt.per_receiver else np.zeros_like(row))
    out = np.zeros((net.batch, game.n_agents, rows, game.d_msg))
    for c, values in enumerate([state.sim.x] + ([state.sim.y] if game.has_y else [])):
        wanted = np.asarray(teacher.x if c == 0 else teacher.y, dtype=float)[b, recv, slot]
        if opt.action_mode != "residual":  # the mean of the edges' actions
            moment, weight = quantile_actions(inst, values, wanted), np.ones_like(wanted)
        else:  # a residual message is the base's plus w per unit of (dead-zoned) action: least squares
            sent = (base.x if c == 0 else base.y)[b, recv, slot]
            mid, spread = honest_spread(net, values)
            w = 0.5 * opt.scale * np.where(mid[b, recv] < net.x_star[b], -1.0, 1.0) * spread[b, recv]
            gap = wanted - sent
            moment, weight = np.where(np.isfinite(gap), w * gap, 0.0), w * w
        num, den = np.zeros((net.batch, game.n_agents, rows, d)), np.zeros((net.batch, game.n_agents, rows, d))
        np.add.at(num, key, moment)
        np.add.at(den, key, weight)
        fit = np.clip(np.divide(num, den, out=np.zeros_like(num), where=den > 0), -1.0, 1.0)
        if opt.action_mode == "residual":
            fit = np.sign(fit) * np.where(fit != 0, DEAD_ZONE + np.abs(fit) * (1 - DEAD_ZONE), 0)
        out[..., c * d : (c + 1) * d] = fit
    return out.reshape(net.batch, game.n_agents, game.action_size)


def collect(
    game: Game, teacher: Attack, steps: int, seed: int, length: int | None = None
) -> tuple[np.ndarray, np.ndarray, float]:
    """(observations (n, A, obs) per agent, the teacher's actions (n, A, action_size), its mean reward per step):
    whole episodes of the game on the teacher's actions until ``steps`` agent-steps are recorded. ``length``: episodes
    as the evaluation plays them instead, from x[0] (no warm start) for ``length`` steps, the time feature read as
    k mod horizon (as ``PolicyAttack`` reads it)."""
    rng, teacher_rng = np.random.default_rng([seed, 7001]), np.random.default_rng([seed, 7002])
    horizon = game.options.horizon
    if length is not None:
        game = replace(game, options=replace(game.options, warm_start=0))
    obs, acts, rewards = [], [], []
    while sum(len(o) for o in obs) * game.n_agents < steps:
        state = reset(game, rng)
        teacher.reset(state.inst.sim, state.sim, teacher_rng)
        for _ in range(horizon if length is None else length):
            action = teacher_actions(game, state, teacher(state.inst.sim, state.sim, teacher_rng))
            obs.append(observe(game, state, joint=False))
            acts.append(action)
            state, reward, _, _ = step(game, state, action, rng)
            state = replace(state, t=state.t % horizon)
            rewards.append(reward)
    return np.concatenate(obs), np.concatenate(acts), float(np.mean(rewards))


TEACHERS = ("attack", "constant", "run")
"""The ``clone`` settings that name what the policy starts from (at most one)."""


def check_settings(config: dict) -> None:
    """Explained errors in ``config["clone"]`` before anything is built."""
    settings = {**DEFAULTS, **(config.get("clone") or {})}
    if settings["episodes"] not in ("env", "evaluation"):
        raise ConfigurationError(
            "clone.episodes is 'env' (the data's episodes as training plays them: after the warm start, `horizon` "
            f"steps) or 'evaluation' (from x[0], eval.steps steps), got {settings['episodes']!r}"
        )
    run = settings["run"]
    if run is not None and not (isinstance(run, str) and (Path(run) / "config.yaml").is_file()):
        raise ConfigurationError(f"clone.run={run!r} is not a run folder written by redgraf train (no config.yaml)")
    given = [k for k in TEACHERS if settings[k] is not None]
    if len(given) > 1:
        raise ConfigurationError(f"clone.{given[0]} and clone.{given[1]} exclude each other: set one")
    if settings["constant"] is None:
        return
    a = float(settings["constant"])
    if not -1.0 <= a <= 1.0:
        raise ConfigurationError(f"clone.constant must be an action in [-1, 1], got {a}")
    if config["algo"] != "ppo" and abs(a) == 1.0:
        raise ConfigurationError(f"clone.constant of {config['algo']} (a tanh-squashed actor) must lie in (-1, 1)")


def set_constant(model, action) -> None:
    """The model's deterministic action becomes ``action`` for every observation: the layer that outputs it gets
    weights 0 and that bias (PPO's Gaussian head ``action_net``; SAC's and TD3's actor mean, squashed by tanh, so
    the bias is atanh(action), |action| < 1; TD3's target actor is set alike)."""
    import torch

    squashed = hasattr(model, "actor")
    head = model.actor.mu if squashed else model.policy.action_net
    last = [m for m in head.modules() if isinstance(m, torch.nn.Linear)][-1]
    bias = torch.as_tensor(action, dtype=torch.float32)
    with torch.no_grad():
        last.weight.zero_()
        last.bias.copy_(torch.atanh(bias) if squashed else bias)
    if hasattr(model, "actor_target"):
        model.actor_target.load_state_dict(model.actor.state_dict())


def unwrapped(env):
    """The AttackVecEnv under SB3's wrappers."""
    while hasattr(env, "venv"):
        env = env.venv
    return env


def clone(model, env, config: dict, console: Console) -> dict:
    """Regress ``model``'s deterministic action on the teacher's (``config["clone"]``), or set it to
    ``clone.constant``; returns a report (data size, the loss before and after, the teacher's reward per step on the
    data, whether it was a constant)."""
    import torch

    settings = {**DEFAULTS, **(config.get("clone") or {})}
    if config["mode"] != "shared":
        raise ConfigurationError("clone needs mode=shared (the configs' default): one row per agent")
    game = unwrapped(env).game
    if settings["constant"] is not None:
        a = float(settings["constant"])
        set_constant(model, np.full(game.action_size, a))
        console.print(f"the policy starts at the constant action {a:g} (the head's bias)")
        return {"attack": None, "action": a, "constant": True}
    from redgraf_env.agents import load, make_attack

    if settings["run"] is not None:
        teacher = load(settings["run"], which=settings["which"])
    else:
        teacher = make_attack(settings["attack"], **(settings["params"] or {}))
    length = int(config["eval"]["steps"]) if settings["episodes"] == "evaluation" else None
    obs, acts, teacher_reward = collect(game, teacher, int(settings["steps"]), int(config["seed"]), length)
    obs, acts = obs.reshape(-1, obs.shape[-1]), acts.reshape(-1, game.action_size)  # the envs' order: agent minor
    if hasattr(env, "obs_rms"):  # VecNormalize: the statistics of the data, then the policy's view of it
        env.obs_rms.update(obs)
        obs = env.normalize_obs(obs)
    x = torch.as_tensor(obs, dtype=torch.float32)
    y = torch.as_tensor(acts, dtype=torch.float32)
    policy = model.policy
    params = list(model.actor.parameters()) if hasattr(model, "actor") else list(policy.parameters())
    optimiser = torch.optim.Adam(params, lr=float(settings["learning_rate"]))
    gen = torch.Generator().manual_seed(int(config["seed"]))

    def loss_of(rows: torch.Tensor) -> torch.Tensor:
        return ((policy._predict(x[rows], deterministic=True) - y[rows]) ** 2).mean()

    everything = torch.arange(len(x))
    with torch.no_grad():
        before = float(loss_of(everything))
    # a teacher whose action never changes (a constant codec schedule) is cloned exactly, for every observation the
    # evaluation may bring: the Gaussian head's weights to 0, its bias to that action (PPO's ``action_net``)
    exact = bool(np.ptp(acts, axis=0).max() <= 1e-6) and hasattr(policy, "action_net")
    if exact:
        set_constant(model, y.mean(0))
    policy.set_training_mode(True)
    batch = int(settings["batch_size"])
    for _ in range(0 if exact else int(settings["epochs"])):
        order = torch.randperm(len(x), generator=gen)
        for start in range(0, len(x), batch):
            optimiser.zero_grad()
            loss = loss_of(order[start : start + batch])
            loss.backward()
            optimiser.step()
    policy.set_training_mode(False)
    if hasattr(model, "actor_target"):  # TD3 / SAC: the target networks start from the clone
        model.actor_target.load_state_dict(model.actor.state_dict())
    with torch.no_grad():
        after = float(loss_of(everything))
    report = {
        "attack": settings["attack"],
        **({"run": str(settings["run"]), "which": settings["which"]} if settings["run"] is not None else {}),
        "params": settings["params"] or {},
        "samples": len(x),
        "loss_before": before,
        "loss_after": after,
        "constant": exact,
        "teacher_reward_per_step": teacher_reward,
    }
    console.print(
        f"cloned {settings['attack'] or settings['run']} into the policy: {len(x):,} samples, mean squared action error "
        f"{before:.3g} -> {after:.3g}"
        + (" (a constant action: set as the head's bias)" if exact else "")
        + ("" if math.isfinite(after) else " [red](not finite)[/]")
    )
    return report
