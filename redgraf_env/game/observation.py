"""What the agents see: the regular states (units of r*, relative to x*), their masks and the time."""

from __future__ import annotations

import numpy as np

from redgraf_env.game.options import OBS_LIMIT
from redgraf_env.game.state import Game, GameState
from redgraf_env.kernel_cache import njit


@njit(cache=True)
def _omniscient(
    out: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    has_y: bool,
    regular_nodes: np.ndarray,
    x_star: np.ndarray,
    r_star: np.ndarray,
    out_mask: np.ndarray,
    t_frac: np.ndarray,
    joint: bool,
) -> None:
    """The omniscient observation in one pass into ``out`` (B, 1, size) joint or (B, A, size) per agent: the states
    block ((x - x*) / r* of the regular nodes, node-major, clipped to +-OBS_LIMIT; then y), the out-neighbour
    mask(s), t / horizon."""
    B, R = regular_nodes.shape
    A, d = out_mask.shape[1], x.shape[2]
    for b in range(B):
        row = out[b, 0]
        pos = 0
        for channel in range(2 if has_y else 1):
            values = y if channel else x
            for r in range(R):
                node = regular_nodes[b, r]
                for c in range(d):
                    v = (values[b, node, c] - x_star[b, c]) / r_star[b]
                    row[pos] = min(OBS_LIMIT, max(-OBS_LIMIT, v))
                    pos += 1
        head = pos
        if joint:
            for a in range(A):
                for r in range(R):
                    row[pos] = out_mask[b, a, r]
                    pos += 1
            row[pos] = t_frac[b]
        else:
            for a in range(A):
                agent = out[b, a]
                if a:
                    agent[:head] = row[:head]
                for r in range(R):
                    agent[head + r] = out_mask[b, a, r]
                agent[head + R] = t_frac[b]


def observe(game: Game, state: GameState, joint: bool) -> np.ndarray:
    """Joint: (B, obs_size(True)); per agent: (B, A, obs_size(False)); float32, in ``game.obs_bounds``."""
    inst, s = state.inst, state.sim
    B, A, R, d = game.n_envs, game.n_agents, game.n_regular, game.d
    if game.options.observation == "omniscient":
        out = np.empty((B, 1, game.obs_size(True)) if joint else (B, A, game.obs_size(False)), dtype=np.float32)
        y = s.y if game.has_y else s.x
        t_frac = state.t / game.options.horizon
        net = inst.sim.net
        _omniscient(out, s.x, y, game.has_y, inst.regular_nodes, net.x_star, inst.r_star, inst.out_mask, t_frac, joint)
        return out[:, 0] if joint else out
    idx = np.arange(B)[:, None]
    x_star, scale = inst.sim.net.x_star[:, None], inst.r_star[:, None, None]
    channels = [s.x] + ([s.y] if game.has_y else [])
    states = np.concatenate([(v[idx, inst.regular_nodes] - x_star) / scale for v in channels], axis=-1)  # (B, R, d_msg)
    states = np.clip(states, -OBS_LIMIT, OBS_LIMIT)
    local = game.options.observation == "local"
    n_masks = R * (A if joint else 1)
    out = np.empty((B, game.obs_size(joint)) if joint else (B, A, game.obs_size(False)), dtype=np.float32)
    if joint:
        seen = inst.visible.any(axis=1) if local else None  # (B, R)
        shown = states if seen is None else states * seen[..., None]
        parts = [c * d for c in range(len(channels))]
        for c0 in parts:  # channel blocks: all x, then all y
            out[:, c0 * R : (c0 + d) * R] = shown[..., c0 : c0 + d].reshape(B, -1)
        head = R * game.d_msg
        out[:, head : head + n_masks] = inst.out_mask.reshape(B, -1)
        out[:, head + n_masks] = state.t / game.options.horizon
        if local:
            out[:, head + n_masks + 1 :] = seen
        return out
    seen = inst.visible if local else None  # (B, A, R)
    shown = (
        np.broadcast_to(states[:, None], (B, A, R, game.d_msg)) if seen is None else states[:, None] * seen[..., None]
    )
    for c0 in range(0, game.d_msg, d):
        out[..., c0 * R : (c0 + d) * R] = shown[..., c0 : c0 + d].reshape(B, A, -1)
    head = R * game.d_msg
    out[..., head : head + R] = inst.out_mask
    out[..., head + R] = (state.t / game.options.horizon)[:, None]
    if local:
        out[..., head + R + 1 :] = seen
    return out
