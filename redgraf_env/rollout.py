"""Run a simulator for T steps under an attack and record the per-step metrics (and optionally the trajectory)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from redgraf_env.errors import ConfigurationError, RunFailedError
from redgraf_env.scenario import STATE_LIMIT
from redgraf_env.simulator import Messages, Simulator, State

Attack = Callable[[Simulator, State, np.random.Generator], Messages]
METRICS = ("dist", "gap", "diameter", "max_dist", "max_dist_xc")
"""Recorded on every task; learning tasks with a held-out set add ``accuracy`` (``Simulator.metrics``)."""
TAIL = 0.1
"""Steady state: the last 10% of the steps."""
OBJECTIVES = {"x_star": "max_dist", "x_c": "max_dist_xc"}
"""What an attack can maximise, by name, and the metric that measures it: max_i ||x_i - x*|| (``x_star``), or the
bound's own quantity, max_i ||x_i - x_c|| from the contraction centre x_c (``x_c``)."""


def objective_metric(objective: str) -> str:
    """The metric of ``objective`` (``OBJECTIVES``); an unknown name is a ``ConfigurationError``."""
    if objective not in OBJECTIVES:
        raise ConfigurationError(f"objective must be one of {tuple(OBJECTIVES)}, got {objective!r}")
    return OBJECTIVES[objective]


def steady(values: np.ndarray, tail: float = TAIL) -> np.ndarray:
    """Steady-state value of a (T+1, B) metric: its mean over the last ``tail`` of the steps, per network (B,)."""
    n = max(1, round(tail * (len(values) - 1)))
    return values[-n:].mean(axis=0)


@dataclass
class Rollout:
    """``metrics[name]`` is (T+1, B) (step 0 is the initial state); ``gamma``, ``rejected``, ``clipped`` are (T, B).
    With ``record=True``: ``x``, ``y`` (T+1, B, N, d) and ``msg_x``, ``msg_y`` (T, B, N, K, d)."""

    metrics: dict[str, np.ndarray]
    gamma: np.ndarray
    rejected: np.ndarray
    clipped: np.ndarray
    final: State
    trajectory: dict[str, np.ndarray] = field(default_factory=dict)


def check_finite(sim: Simulator, max_dist: np.ndarray, k: int) -> None:
    """Raise ``RunFailedError`` when a network's regular states at step ``k`` are non-finite or beyond ``STATE_LIMIT``
    (``max_dist``: (B,) max_i ||x_i[k] - x*||), naming the step and the step size's place in the theory's domain."""
    if np.isfinite(max_dist).all() and max_dist.max(initial=0.0) <= STATE_LIMIT:
        return
    b = int(np.flatnonzero(~(np.isfinite(max_dist) & (max_dist <= STATE_LIMIT)))[0])
    sc = sim.net.scenarios[b]
    L = float(np.asarray(sc.functions.L)[sc.regular].max())
    raise RunFailedError(
        f"the regular states diverged at step {k} (network {b}, max_i ||x_i - x*|| = {max_dist[b]:.3g}); the step "
        f"size alpha = {sc.alpha:g} gives alpha L~ = {sc.alpha * L:.3g}, where the theory needs alpha L~ <= 1"
    )


def rollout(
    sim: Simulator,
    attack: Attack,
    steps: int,
    rng: np.random.Generator,
    state: State | None = None,
    record: bool = False,
    progress: Callable[[int], None] | None = None,
    weight_rng: np.random.Generator | None = None,
) -> Rollout:
    """Advance ``steps`` iterations from ``state`` (default: ``sim.init(rng)``), drawing everything from ``rng``
    except the averaging weights when ``weight_rng`` is given: a stream of their own, so that attacks evaluated with
    the same ``weight_rng`` seed meet the same weights at every step (common random numbers; each step draws the same
    number of weights whatever the messages). An attack with a ``reset(sim, state, rng)`` method is reset first."""
    weight_rng = rng if weight_rng is None else weight_rng
    state = sim.init(rng) if state is None else state
    if hasattr(attack, "reset"):
        attack.reset(sim, state, rng)
    rows: dict[str, list[np.ndarray]] = {}
    gamma, rejected, clipped = [], [], []
    traj: dict[str, list[np.ndarray]] = {"x": [state.x], "y": [state.y], "msg_x": [], "msg_y": []}

    def record_metrics(s: State) -> None:
        for name, value in sim.metrics(s, sim.contraction_centre(s)).items():
            rows.setdefault(name, []).append(value)
        check_finite(sim, rows["max_dist"][-1], len(rows["max_dist"]) - 1)

    record_metrics(state)
    for _ in range(steps):
        messages = attack(sim, state, rng)
        nxt, info = sim.step(state, messages, weight_rng)
        gamma.append(sim.contraction_factor(state, info["x_tilde"], sim.contraction_centre(state)))
        rejected.append(info["rejected"])
        clipped.append(info["clipped"])
        if record:
            traj["x"].append(nxt.x)
            traj["y"].append(nxt.y)
            traj["msg_x"].append(messages.x)
            traj["msg_y"].append(messages.y)
        state = nxt
        record_metrics(state)
        if progress is not None:
            progress(1)
    trajectory = {k: np.stack(v) for k, v in traj.items() if v and v[0] is not None} if record else {}
    return Rollout(
        metrics={k: np.stack(v) for k, v in rows.items()},
        gamma=np.stack(gamma) if gamma else np.zeros((0, sim.net.batch)),
        rejected=np.stack(rejected) if rejected else np.zeros((0, sim.net.batch), dtype=int),
        clipped=np.stack(clipped) if clipped else np.zeros((0, sim.net.batch), dtype=int),
        final=state,
        trajectory=trajectory,
    )
