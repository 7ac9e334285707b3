"""Steps II-IV in one compiled pass: the fused step of DGD, CWTM, SDFD, SDMMFD and (d = 2) RVO.

``algorithms.py`` composes the standard operations of ``filters.py`` over full-batch arrays: that is the readable
reference, and ``Simulator(..., fused=False)`` runs it. ``fused_step`` computes the same step ``BLOCK`` receivers at
a time: it gathers what each receives (Step II; the hostile-message rule is applied before) into a block-local array,
runs the algorithm's filters with the same order statistics (``filters.order_stats``), computes each averaging weight
from the same counter-based stream (``filters.uniform_at``, keyed by the same draws of the step's rng), sums in the
same order and takes the gradient step (Step IV); RVO's x~ is ``safe_point.safe_point_2d`` of each receiver's valid
slots, read from the block in slot order, as the reference reads them. It returns the reference's numbers bit for
bit (``tests/test_fused.py``) and allocates nothing of batch size but its outputs.

Receivers are visited node-major (node i of every network, then node i + 1), so a block's receivers mostly share one
in-degree and the loops over slots stop at the block's widest receiver instead of the padded M. What each slot reads
is an offset into the flattened states or messages (``slot_sources``; a slot outside V reads the receiver's own
value, a copy that never moves a cut and carries no weight). A block is ``T[l, j, r]``: coordinate l of what receiver
r of the block holds in slot j (slot 0 its own value); ``keep[j, r]`` marks the slots a filter keeps. Byzantine
receivers are computed on zeros (RVO skips their safe points) and come out NaN, as in the reference.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from redgraf_env.filters import (
    GAMMA,
    halves_bits,
    mix,
    order_stats,
    uniform_at,
    unit32_of_bits,
    weight_key,
    weyl,
)
from redgraf_env.kernel_cache import njit
from redgraf_env.safe_point import safe_point_2d, valid_points

BLOCK = 64
"""Receivers per block: a block of the paper's instances (M = 36 slots, d = 2) is 41 KB, inside the L1 cache."""

DGD, CWTM, SDFD, SDMMFD, RVO = range(5)
MODES = {"dgd": DGD, "cwtm": CWTM, "sdfd": SDFD, "sdmmfd": SDMMFD, "rvo": RVO}
"""The algorithms with a fused step (RVO's where d = 2: its safe point in higher dimensions is a scipy LP)."""


def fusable(algorithm: str, d: int) -> bool:
    """Whether ``algorithm`` has a fused step in dimension d."""
    return algorithm in MODES and (algorithm != "rvo" or d == 2)


class Sources(NamedTuple):
    """What the slots read, over (slot, receiver) with receivers node-major: ``src`` (M, B N) offsets into the flat
    (B, N, d) states, or ~offset into the flat (B, N, K, d) messages for a Byzantine slot; ``V`` (M, B N) the usable
    slots; ``row`` (B N,) each receiver's row b N + i; ``width`` (B N,) its last real slot + 1."""

    src: np.ndarray
    V: np.ndarray
    row: np.ndarray
    width: np.ndarray


def slot_sources(net, V: np.ndarray) -> Sources:
    """``Sources`` of a ``Network`` whose usable slots are ``V`` (B, N, M) (a slot outside V reads the own state)."""
    B, N, M = V.shape
    row = np.arange(B)[:, None, None] * N + np.arange(N)[None, :, None]
    src = np.where(V, net.slot_offsets, row * net.d)
    width = M - np.argmax(net.slot_valid[..., ::-1], axis=-1)

    def node_major(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.swapaxes(a, 0, 1).reshape(B * N, *a.shape[2:]).T)

    return Sources(node_major(src), node_major(V), node_major(row[..., 0]), node_major(width))


@njit(cache=True)
def _gather(values, messages, src, start, size, m, T):
    """Step II for the receivers ``start .. start + size``: T[l, j, r] for j < m, read from the flat ``values`` and
    ``messages`` at the offsets ``src``."""
    for l in range(T.shape[0]):
        for j in range(m):
            for r in range(size):
                q = src[j, start + r]
                T[l, j, r] = values[q + l] if q >= 0 else messages[~q + l]


@njit(cache=True)
def _own_copies(T, mask, size, m, out):
    """out[l, j, r] = T[l, j, r] on the slots of ``mask`` (M, BLOCK), else the own value T[l, 0, r]."""
    for l in range(T.shape[0]):
        for j in range(m):
            for r in range(size):
                out[l, j, r] = T[l, j, r] if mask[j, r] else T[l, 0, r]


@njit(cache=True)
def _cuts(S, f, size, m, lo, hi):
    """The W-MSR bounds of one coordinate: lo[r] = min(q_m, own), hi[r] = max(q_M, own), q_m and q_M the (F+1)-th
    smallest and largest of S[:m] (M, BLOCK), whose slots outside the filter's V hold the own value."""
    order_stats(S, m, size, min(f, m - 1) + 1, True, lo, hi)
    for r in range(size):
        lo[r], hi[r] = min(lo[r], S[0, r]), max(hi[r], S[0, r])


@njit(cache=True)
def _trim(S, mask, f, size, m, keep, lo, hi):
    """``cw_mm_filt`` on one coordinate: keep[j, r] &= mask and lo[r] <= S[j, r] <= hi[r] (``_cuts``)."""
    _cuts(S, f, size, m, lo, hi)
    for j in range(m):
        for r in range(size):
            v = S[j, r]
            keep[j, r] &= (v <= hi[r]) & (v >= lo[r]) & mask[j, r]


@njit(cache=True)
def _weights(key, random, rows, M, stride, offset, size, m, w):
    """w[j, r] = weight (rows[r] stride + offset) M + j of the stream ``key`` (``uniform_at``), the index the
    reference's (R, stride, M) weight array gives it; 1 when not ``random``."""
    if not random:
        w[:m, :size] = 1.0
    elif M % 2:
        for j in range(m):
            for r in range(size):
                w[j, r] = uniform_at(key, (rows[r] * stride + offset) * M + j)
    else:  # every row starts on a word: the two halves of each splitmix output fill two slots
        first = np.empty(size, np.uint64)  # each row's state before its first output
        for r in range(size):
            first[r] = weyl(key, np.uint64(((rows[r] * stride + offset) * M) >> 1))
        bits = w.view(np.uint64)
        for h in range((m + 1) // 2):
            step = np.uint64(h) * GAMMA
            for r in range(size):
                z = mix(first[r] + step)
                bits[2 * h, r], bits[2 * h + 1, r] = halves_bits(z)
        unit32_of_bits(w, m, size)


@njit(cache=True, error_model="numpy")
def _mean(Tl, keep, lo, hi, w, size, m, out):
    """out[r] = sum_j w x / sum_j w over the slots j with keep[j, r] and lo[r] <= x <= hi[r], summed in the order of j
    (as ``filters._weighted_mean``)."""
    num, den = np.zeros(size), np.zeros(size)
    for j in range(m):
        for r in range(size):
            v = Tl[j, r]
            u = w[j, r] if keep[j, r] & (v <= hi[r]) & (v >= lo[r]) else 0.0
            num[r] += u * v
            den[r] += u
    for r in range(size):
        out[r] = num[r] / den[r]


@njit(cache=True)
def _cw_average(T, V, f, key, random, rows, M, size, m, w, lo, hi, out):
    """CWTM of a block (``cw_average(cw_mm_filt(V, X, F), X)``) into out[l, r]; weights per (row, l, j)."""
    d = T.shape[0]
    for l in range(d):
        _cuts(T[l], f, size, m, lo, hi)
        _weights(key, random, rows, M, d, l, size, m, w)
        _mean(T[l], V, lo, hi, w, size, m, out[l])


@njit(cache=True)
def _distance_keep(T, TY, V, f, size, m, dist, keep, lo, hi):
    """``dist_filt``: keep[j, r] = V and ||x_j - y_r|| <= max(q_M, ||x_r - y_r||), q_M the (F+1)-th largest distance,
    y_r the receiver's own auxiliary vector (slots outside V hold the own value, so the own distance)."""
    dist[:m, :size] = 0.0
    for l in range(T.shape[0]):
        for j in range(m):
            for r in range(size):
                t = T[l, j, r] - TY[l, 0, r]
                dist[j, r] += t * t
    for j in range(m):
        for r in range(size):
            dist[j, r] = np.sqrt(dist[j, r])
    order_stats(dist, m, size, min(f, m - 1) + 1, False, lo, hi)
    for j in range(m):
        for r in range(size):
            keep[j, r] = V[j, r] & (dist[j, r] <= max(hi[r], dist[0, r]))


@njit(cache=True)
def _step(
    mode, x, y, mx, my, src, V, rows, width, regular, Q, bvec, f, alpha, keys, random, x_next, x_tilde, y_next, fallback
):
    """The fused step over receivers in ``Sources`` order: flat x, y, mx, my; regular (B N,), Q (B N, d, d), bvec
    and the outputs (B N, d) indexed by row b N + i; ``keys`` the x and y weight streams' keys; ``fallback`` (B N,)
    the regular RVO receivers that kept their own value."""
    n, d = x_next.shape
    M = src.shape[0]
    W = BLOCK + 8  # a row stride off a multiple of 4 KiB: no cache-set aliasing between slots
    T, TY, S = np.empty((d, M, W)), np.empty((d, M, W)), np.empty((d, M, W))
    keep, survivors = np.empty((M, W), np.bool_), np.empty((M, W), np.bool_)
    dist, w = np.empty((M, W)), np.empty((M, W))
    lo, hi = np.empty(W), np.empty(W)
    xt, yt = np.empty((d, W)), np.empty((d, W))
    s = M if mode == RVO else 0  # RVO's point set and safe_point_2d's scratch
    pts, poly, h = np.empty((s, 2)), np.empty((4 + s * s, 2)), np.empty((3, s * s))
    work = np.empty_like(poly)
    for start in range(0, n, BLOCK):
        size = min(BLOCK, n - start)
        m = width[start : start + size].max()
        Vb, rb = V[:, start : start + size], rows[start : start + size]
        _gather(x, mx, src, start, size, m, T)
        if mode == CWTM:
            _cw_average(T, Vb, f, keys[0], random, rb, M, size, m, w, lo, hi, xt)
        elif mode == RVO:  # the safe point of each regular receiver's valid slots (Byzantine rows come out NaN)
            for r in range(size):
                count = valid_points(T[0, :m, r], T[1, :m, r], Vb[:m, r], pts) if regular[rb[r]] else 0
                px, py, ok = safe_point_2d(pts[:count], f, poly, work, h)  # too few points: not ok
                xt[0, r], xt[1, r] = (px, py) if ok else (T[0, 0, r], T[1, 0, r])
                fallback[rb[r]] = regular[rb[r]] and not ok
        else:
            if mode == DGD:
                keep[:m, :size] = Vb[:m]
            else:
                _gather(y, my, src, start, size, m, TY)
                _distance_keep(T, TY, Vb, f, size, m, dist, keep, lo, hi)
                if mode == SDMMFD:  # full_mm_filt on the survivors: extreme in any coordinate removes the state
                    _own_copies(T, keep, size, m, S)
                    survivors[:m, :size] = keep[:m, :size]
                    for l in range(d):
                        _trim(S[l], survivors, f, size, m, keep, lo, hi)
            _weights(keys[0], random, rb, M, 1, 0, size, m, w)
            lo[:size], hi[:size] = -np.inf, np.inf
            for l in range(d):
                _mean(T[l], keep, lo, hi, w, size, m, xt[l])
            if mode != DGD:
                _cw_average(TY, Vb, f, keys[1], random, rb, M, size, m, w, lo, hi, yt)
        for r in range(size):  # Step IV: x_i[k+1] = x~_i - alpha grad f_i(x~_i); y_i[k+1] = y~_i
            row = rb[r]
            for l in range(d):
                if not regular[row]:
                    x_next[row, l] = x_tilde[row, l] = y_next[row, l] = np.nan
                    continue
                g = 0.0
                for c in range(d):
                    g += Q[row, l, c] * xt[c, r]
                x_tilde[row, l] = xt[l, r]
                x_next[row, l] = xt[l, r] - alpha * (g + bvec[row, l])
                if mode in (SDFD, SDMMFD):
                    y_next[row, l] = yt[l, r]


def fused_step(
    algorithm: str,
    net,
    sources: Sources,
    x: np.ndarray,
    y: np.ndarray | None,
    mx: np.ndarray,
    my: np.ndarray | None,
    alpha: float,
    rng: np.random.Generator | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
    """Steps II-IV of ``algorithm`` (``fusable`` in the network's d) on a ``Network``: ``sources`` from
    ``slot_sources``, states x, y (B, N, d), sanitised messages mx, my (B, N, K, d), random weights from ``rng``
    (None: uniform). Returns (x[k+1], x~[k], y[k+1], fallback (B, N): the regular RVO nodes that kept their own
    value), Byzantine rows NaN."""
    mode = MODES[algorithm]
    B, N, d = x.shape
    has_y = mode in (SDFD, SDMMFD)
    keys = np.zeros(2, np.uint64)
    if rng is not None and mode != RVO:  # the reference draws one key per average, x first, then y (RVO has none)
        keys[: 1 + has_y] = [weight_key(rng) for _ in range(1 + has_y)]
    reg = net.regular[..., None]

    def flat(values: np.ndarray) -> np.ndarray:
        return np.where(reg, values, 0.0).reshape(-1)

    x_next, x_tilde, fallback = np.empty((B * N, d)), np.empty((B * N, d)), np.zeros(B * N, np.bool_)
    y_next = np.empty((B * N, d)) if has_y else x_next
    x_in, mx_in = flat(x), np.ascontiguousarray(mx).reshape(-1)
    y_in, my_in = (flat(y), np.ascontiguousarray(my).reshape(-1)) if has_y else (x_in, mx_in)
    _step(
        mode, x_in, y_in, mx_in, my_in, *sources, net.regular.reshape(-1), net.functions.Q.reshape(B * N, d, d),
        net.functions.b.reshape(B * N, d), net.F, alpha, keys, rng is not None, x_next, x_tilde, y_next, fallback,
    )  # fmt: skip
    shape = (B, N, d)
    y_out = y_next.reshape(shape) if has_y else None
    return x_next.reshape(shape), x_tilde.reshape(shape), y_out, fallback.reshape(B, N)
