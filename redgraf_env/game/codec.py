"""The action codec: flat and structured actions, and actions -> per-slot Byzantine messages."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from redgraf_env.errors import ConfigurationError
from redgraf_env.game.instances import Instances
from redgraf_env.game.options import DEAD_ZONE
from redgraf_env.game.state import Game
from redgraf_env.kernel_cache import njit
from redgraf_env.simulator import (
    Messages,
    State,
    honest_spread,
)


def structured_actions(game: Game, flat: np.ndarray) -> np.ndarray:
    """Flat actions, (..., rows * d_msg) per agent or (..., A * rows * d_msg) joint, as (..., [A,] rows, d_msg)."""
    a = np.asarray(flat)
    size = a.shape[-1]
    if size not in (game.action_size, game.n_agents * game.action_size):
        raise ValueError(f"a flat action has {game.action_size} numbers per agent, got a last axis of {size}")
    agents = () if size == game.action_size else (game.n_agents,)
    return a.reshape(*a.shape[:-1], *agents, game.action_rows, game.d_msg)


def flat_actions(game: Game, structured: np.ndarray) -> np.ndarray:
    """(..., rows, d_msg) -> (..., rows * d_msg): the inverse of ``structured_actions`` per agent."""
    a = np.asarray(structured)
    return a.reshape(*a.shape[:-2], game.action_size)


def check_actions(game: Game, actions: Any, agent_names: list[str] | None = None) -> np.ndarray:
    """(B, A, action_size) real, finite actions, or a ValueError naming the agent."""
    if actions is None:
        raise ValueError("actions are None: pass one action per agent")
    a = np.asarray(actions)
    if np.iscomplexobj(a) or a.dtype == object or a.dtype.kind not in "biuf":
        raise ValueError(f"actions must be real numbers, got dtype {a.dtype}")
    want = (game.n_envs, game.n_agents, game.action_size)
    if a.shape != want:
        raise ValueError(f"actions must have shape {want} (envs, agents, rows * d_msg), got {a.shape}")
    a = a.astype(np.float64, copy=False)
    bad = ~np.isfinite(a).all(axis=2)
    if bad.any():
        b, i = map(int, np.argwhere(bad)[0])
        who = agent_names[i] if agent_names else f"agent {i}"
        raise ValueError(f"non-finite action for {who} in env {b}")
    return a


def _ordered(inst: Instances, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per agent row's receiver r, S_r's values in increasing order (B, A, rows, d, M; +inf padding), how many
    (B, A, rows, 1) and whether x* lies below their midpoint (B, A, rows, d): what the ``quantile`` codec reads."""
    net = inst.sim.net
    X = net.receive(np.where(net.regular[..., None], values, 0.0))
    honest = net.honest_slot[..., None, :]
    ordered = np.sort(np.where(honest, X, np.inf), axis=-1)  # (B, N, d, M), honest values first
    count = honest.sum(-1)
    idx = np.arange(net.batch)[:, None, None]
    ordered, count = ordered[idx, inst.receivers], count[idx, inst.receivers]
    mid = 0.5 * (ordered[..., 0] + np.take_along_axis(ordered, count[..., None] - 1, axis=-1)[..., 0])
    return ordered, count, mid >= net.x_star[:, None, None, :]


def _quantile(inst: Instances, values: np.ndarray, act: np.ndarray, snap: bool) -> np.ndarray:
    """Per receiver and coordinate, the (a+1)/2 quantile of S_r's values counted from the side of x*: (B, A, rows, d);
    with ``snap`` the value of the nearest rank (``rank``)."""
    ordered, count, up = _ordered(inst, values)
    t = np.where(up, (act + 1) / 2, (1 - act) / 2) * (count - 1)
    if snap:
        t = np.round(t)
    lo = np.floor(t).astype(int)
    hi = np.minimum(lo + 1, count - 1)
    a = np.take_along_axis(ordered, lo[..., None], axis=-1)[..., 0]
    b = np.take_along_axis(ordered, hi[..., None], axis=-1)[..., 0]
    return a + (t - lo) * (b - a)


def quantile_actions(inst: Instances, values: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """The inverse of ``_quantile``: per edge (``inst.edges``) the action in [-1, 1] whose quantile of S_r is the
    wanted message (E, d); a message equal to several of S_r's values gets the rank of the one farthest from x*, a
    message outside S_r's range the nearest end (+-1), a NaN one the action 0."""
    ordered, count, up = _ordered(inst, values)
    b, ag, r = inst.edges[:3]
    ordered, count, up = ordered[b, ag, r], count[b, ag, r], up[b, ag, r]  # (E, d, M), (E, d), (E, d)
    m = np.asarray(wanted, dtype=float)
    below, equal = (ordered < m[..., None]).sum(-1), (ordered == m[..., None]).sum(-1)
    j = np.clip(below, 1, np.maximum(count - 1, 1))  # m in [v[j-1], v[j]]
    lo = np.take_along_axis(ordered, (j - 1)[..., None], axis=-1)[..., 0]
    hi = np.take_along_axis(ordered, np.minimum(j, count - 1)[..., None], axis=-1)[..., 0]
    width = hi - lo
    frac = np.clip(np.divide(m - lo, width, out=np.zeros_like(m), where=width > 0), 0.0, 1.0)
    rank = np.where(equal > 0, np.where(up, below + equal - 1, below), j - 1 + frac)  # ascending position
    q = np.divide(rank, count - 1, out=np.full_like(m, 0.5), where=count > 1)  # in [0, 1]
    return np.nan_to_num(np.clip(np.where(up, 2 * q - 1, 1 - 2 * q), -1.0, 1.0))


@njit(cache=True)
def _spread_codec(
    out: np.ndarray,
    edges: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    actions: np.ndarray,
    col: int,
    mid: np.ndarray,
    spread: np.ndarray,
    x_star: np.ndarray,
    half_scale: float,
    oriented: bool,
    residual: bool,
) -> None:
    """``box`` / ``oriented`` / ``residual`` in one pass over the edges: out[b, receiver, slot] = centre +
    half_scale a s range_r, a the edge's action row (columns col..col+d, clipped to [-1, 1]), s = sign(mid_r - x*)
    when oriented, else 1; centre = mid_r, or with ``residual`` the message already in ``out`` (the base attack's)."""
    eb, eag, erow, erecv, eslot = edges
    d = out.shape[3]
    one_row = actions.shape[2] == 1
    for e in range(eb.size):
        b, r = eb[e], erecv[e]
        row = 0 if one_row else erow[e]
        for c in range(d):
            a = min(1.0, max(-1.0, actions[b, eag[e], row, col + c]))
            m = mid[b, r, c]
            if oriented and m < x_star[b, c]:
                a = -a
            centre = m
            if residual:  # a dead zone: small actions (and exploration noise) leave the base message as it is
                centre = out[b, r, eslot[e], c]
                a = math.copysign(max(abs(a) - DEAD_ZONE, 0.0) / (1.0 - DEAD_ZONE), a)
            out[b, r, eslot[e], c] = centre + half_scale * a * spread[b, r, c]


def decode(
    game: Game, inst: Instances, state: State, actions: np.ndarray, out: tuple[np.ndarray, ...] | None = None
) -> Messages:
    """The action codec: (B, A, rows, d_msg) actions in [-1, 1] -> per-slot Byzantine messages of ``inst.sim``.

    ``out``: (B, N, K, d) inboxes to write into, one per channel (``inst.inbox`` in ``step``: a fresh 1.4 MB array
    per step costs more page faults than the codec's arithmetic); only the edges' slots are written, the others keep
    their values. By default fresh zero inboxes, so the result can be kept."""
    opt, net, d = game.options, inst.sim.net, game.d
    B = net.batch
    actions = np.ascontiguousarray(actions, dtype=np.float64)
    b, ag, r, recv, slot = inst.edges
    channels = [state.x] + ([state.y] if game.has_y else [])
    inboxes = out or tuple(np.zeros((B, net.n, net.max_in_degree, d)) for _ in channels)
    residual = opt.action_mode == "residual"
    if residual:  # the base attack's messages, then the push is added on the edges
        if game.base is None:
            raise ConfigurationError(
                "the residual codec refines a base attack, and this game has none: build the environment with "
                "redgraf_env.parallel_env / make_vec_env / gymnasium.make (they build base_attack), or pass base="
            )
        base = game.base(inst.sim, state, None)
        for inbox, sent in zip(inboxes, (base.x, base.y), strict=False):
            np.copyto(inbox, sent)
    for c, (values, inbox) in enumerate(zip(channels, inboxes, strict=True)):
        if opt.action_mode in ("box", "oriented", "residual"):
            mid, spread = honest_spread(net, values)
            oriented = opt.action_mode != "box"
            _spread_codec(
                inbox, inst.edges, actions, c * d, mid, spread, net.x_star, 0.5 * opt.scale, oriented, residual
            )
        else:
            rows = np.broadcast_to(np.clip(actions, -1.0, 1.0), (B, game.n_agents, game.max_receivers, game.d_msg))
            if opt.action_mode in ("quantile", "rank"):
                msg = _quantile(inst, values, rows[..., c * d : (c + 1) * d], opt.action_mode == "rank")[b, ag, r]
            else:
                msg = net.x_star[b] + opt.radius * inst.r_star[b, None] * rows[b, ag, r, c * d : (c + 1) * d]
            inbox[b, recv, slot] = msg
    return Messages(inboxes[0], inboxes[1] if game.has_y else None)
