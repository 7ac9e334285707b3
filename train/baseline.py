"""The plain numpy step: the baseline ``redgraf bench`` reports its ratios to, and an independent check of semantics.

What a careful numpy user writes in about 25 lines per algorithm: gather the received values by fancy indexing, pad
the missing slots with the node's own value, sort, cut at the (F+1)-th order statistics (never across the own value),
draw random weights with ``rng.random``, average the kept values and take the gradient step. The hostile-message rule
is not applied (the benchmark's messages are finite); ``tests/test_fused.py`` holds it to ``Simulator.step`` at
uniform weights.
"""

from __future__ import annotations

import numpy as np

from redgraf_env.simulator import Simulator, State

ALGORITHMS = ("dgd", "cwtm", "sdfd", "sdmmfd")
"""The algorithms with a plain numpy step here (RVO's safe point has no such short form: its ratios are to CWTM's)."""


def received(sim: Simulator, values: np.ndarray, messages: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(B, N, M, d) received values, missing slots padded with the own value, and the (B, N, M) valid mask."""
    net = sim.net
    X = values[np.arange(net.batch)[:, None, None], net.in_neighbours]
    X[..., 1:, :] = np.where(net.byzantine_slot[..., 1:, None], messages, X[..., 1:, :])
    X = np.where(net.slot_valid[..., None], X, X[..., :1, :])
    return X, net.slot_valid


def trim(values: np.ndarray, valid: np.ndarray, f: int, lower: bool = True) -> np.ndarray:
    """Keep mask of the W-MSR cut along axis 2 (slots): min(q_m, own) <= x <= max(q_M, own)."""
    s = np.sort(values, axis=2)
    own, m = values[:, :, :1], values.shape[2]
    keep = values <= np.maximum(s[:, :, m - 1 - f : m - f], own)
    if lower:
        keep &= values >= np.minimum(s[:, :, f : f + 1], own)
    return keep & valid.reshape(valid.shape + (1,) * (values.ndim - 3))


def average(X: np.ndarray, keep: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
    """Weighted mean over the kept slots (axis 2) with u ~ U(0, 1) weights (uniform without ``rng``)."""
    w = keep * (1.0 if rng is None else rng.random(keep.shape))
    return (w * X).sum(2) / w.sum(2)


def step(sim: Simulator, state: State, mx: np.ndarray, my: np.ndarray | None, rng: np.random.Generator | None):
    """One step of DGD, CWTM, SDFD or SDMMFD: (x[k+1], y[k+1])."""
    net, f, name = sim.net, sim.net.F, sim.algorithm.name
    reg = net.regular[..., None]
    X, valid = received(sim, np.where(reg, state.x, 0.0), mx)
    if name == "dgd":
        x_t = average(X, valid[..., None], rng)
    elif name == "cwtm":
        x_t = average(X, trim(X, valid, f), rng)
    else:
        Y, _ = received(sim, np.where(reg, state.y, 0.0), my)
        dist = np.linalg.norm(X - Y[:, :, :1], axis=-1, keepdims=True)
        keep = trim(dist, valid, f, lower=False)
        if name == "sdmmfd":
            kept = np.where(keep, X, X[:, :, :1])
            keep &= trim(kept, keep[..., 0], f).all(-1, keepdims=True)
        x_t = average(X, keep, rng)
        y_next = np.where(reg, average(Y, trim(Y, valid, f), rng), np.nan)
    x_next = np.where(
        reg, x_t - sim.alpha * (np.einsum("bnij,bnj->bni", net.functions.Q, x_t) + net.functions.b), np.nan
    )
    return x_next, (y_next if sim.has_y else None)
