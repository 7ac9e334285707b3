"""Steps II-IV in one compiled pass: the fused step of DGD, CWTM, SDFD and SDMMFD.

``algorithms.py`` composes the standard operations of ``filters.py`` over full-batch arrays: that is the readable
reference, and ``Simulator(..., fused=False)`` runs it. ``fused_step`` computes the same step ``BLOCK`` receivers at
a time: it gathers what each receives (Step II; the hostile-message rule is applied before) into a block-local array,
runs the algorithm's filters with the same order statistics (``filters.order_stats``), takes the averaging weights
from the same raw words in the same order (``filters.uniform_at``), sums in the same order and takes the gradient step
(Step IV). It returns the reference's numbers bit for bit (``tests/test_fused.py``) and allocates nothing of batch
size but its outputs and the weight words.

What each slot reads is an offset into the flattened states or messages (``slot_sources``: a slot outside V reads the
receiver's own value, a copy that never moves a cut and carries no weight). A block is ``T[l, j, r]``: coordinate l
of what receiver r of the block holds in slot j (slot 0 its own value), and ``keep[j, r]``: the slots a filter keeps.
Byzantine receivers are computed on zeros and come out NaN, as in the reference.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from redgraf_env.filters import order_stats, uniform_at, weight_words

BLOCK = 64
"""Receivers per block: a block of the paper's instances (M = 36 slots, d = 2) is 37 KB, inside the L1 cache."""

DGD, CWTM, SDFD, SDMMFD = range(4)
MODES = {"dgd": DGD, "cwtm": CWTM, "sdfd": SDFD, "sdmmfd": SDMMFD}
"""The algorithms with a fused step (RVO's safe point is not fused)."""


def slot_sources(net, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What each slot of each receiver reads, as (M, B N) arrays over (slot, row = b N + i): the offset of the value
    in the flattened (B, N, d) states, or ~offset in the flattened (B, N, K, d) messages for a Byzantine slot (a slot
    outside ``V`` reads the receiver's own state); and ``V`` itself in the same layout."""
    B, N, M = V.shape
    d, K = net.d, M - 1
    row = np.arange(B)[:, None, None] * N + np.arange(N)[None, :, None]
    state = (row - np.arange(N)[None, :, None] + net.in_neighbours) * d
    message = ~((row * K + np.maximum(np.arange(M) - 1, 0)) * d)
    src = np.where(V, np.where(net.byzantine_slot, message, state), row * d)
    return np.ascontiguousarray(src.reshape(B * N, M).T), np.ascontiguousarray(V.reshape(B * N, M).T)


@njit(cache=True)
def _gather(values, messages, src, start, size, T):
    """Step II for the receivers ``start .. start + size``: T[l, j, r] read from the flat ``values`` and
    ``messages`` at the offsets ``src`` (``slot_sources``)."""
    for l in range(T.shape[0]):
        for j in range(T.shape[1]):
            for r in range(size):
                q = src[j, start + r]
                T[l, j, r] = values[q + l] if q >= 0 else messages[~q + l]


@njit(cache=True)
def _own_copies(T, mask, size, out):
    """out[l, j, r] = T[l, j, r] on the slots of ``mask`` (M, BLOCK), else the own value T[l, 0, r]."""
    for l in range(T.shape[0]):
        for j in range(T.shape[1]):
            for r in range(size):
                out[l, j, r] = T[l, j, r] if mask[j, r] else T[l, 0, r]


@njit(cache=True)
def _trim(S, mask, f, size, keep, lo, hi):
    """``cw_mm_filt`` on one coordinate: keep[j, r] &= mask and min(q_m, own) <= S[j, r] <= max(q_M, own), q_m and
    q_M the (F+1)-th smallest and largest of S (M, BLOCK), whose slots outside ``mask`` hold the own value."""
    order_stats(S, size, min(f, S.shape[0] - 1) + 1, True, lo, hi)
    for j in range(S.shape[0]):
        for r in range(size):
            v, own = S[j, r], S[0, r]
            keep[j, r] &= (v <= max(hi[r], own)) & (v >= min(lo[r], own)) & mask[j, r]


@njit(cache=True)
def _weights(raw, random, base, stride, size, M, w):
    """w[j, r] = weight ``base + r * stride + j`` of the stream ``raw`` (``uniform_at``), or 1 when not ``random``."""
    for r in range(size):
        for j in range(M):
            w[j, r] = uniform_at(raw, base + r * stride + j) if random else 1.0


@njit(cache=True, error_model="numpy")
def _mean(Tl, keep, w, size, out):
    """out[r] = sum_j w x / sum_j w over the kept slots, summed in the order of j (as ``filters._weighted_mean``)."""
    num, den = np.zeros(size), np.zeros(size)
    for j in range(Tl.shape[0]):
        for r in range(size):
            u = w[j, r] if keep[j, r] else 0.0
            num[r] += u * Tl[j, r]
            den[r] += u
    for r in range(size):
        out[r] = num[r] / den[r]


@njit(cache=True)
def _cw_average(T, V, f, raw, random, start, size, keep, w, lo, hi, out):
    """CWTM of a block (``cw_average(cw_mm_filt(V, X, F), X)``) into out[l, r]; weights per (row, l, j)."""
    d, M = T.shape[0], T.shape[1]
    for l in range(d):
        keep[:, :size] = True
        _trim(T[l], V, f, size, keep, lo, hi)
        _weights(raw, random, (start * d + l) * M, d * M, size, M, w)
        _mean(T[l], keep, w, size, out[l])


@njit(cache=True)
def _distance_keep(T, TY, V, f, size, dist, keep, lo, hi):
    """``dist_filt``: keep[j, r] = V and ||x_j - y_r|| <= max(q_M, ||x_r - y_r||), q_M the (F+1)-th largest distance,
    y_r the receiver's own auxiliary vector (slots outside V hold the own value, so the own distance)."""
    d, M = T.shape[0], T.shape[1]
    dist[:, :size] = 0.0
    for l in range(d):
        for j in range(M):
            for r in range(size):
                t = T[l, j, r] - TY[l, 0, r]
                dist[j, r] += t * t
    for j in range(M):
        for r in range(size):
            dist[j, r] = np.sqrt(dist[j, r])
    order_stats(dist, size, min(f, M - 1) + 1, False, lo, hi)
    for j in range(M):
        for r in range(size):
            keep[j, r] = V[j, r] & (dist[j, r] <= max(hi[r], dist[0, r]))


@njit(cache=True)
def _step(mode, x, y, mx, my, src, V, regular, Q, bvec, f, alpha, raw_x, raw_y, random, x_next, x_tilde, y_next):
    """The fused step over rows (b N + i): flat x, y, mx, my; src, V (M, B N); regular (B N,), Q (B N, d, d), bvec
    and the outputs (B N, d)."""
    n, d = x_next.shape
    M = src.shape[0]
    W = BLOCK + 8  # a row stride off a multiple of 4 KiB: no cache-set aliasing between slots
    T, TY, S = np.empty((d, M, W)), np.empty((d, M, W)), np.empty((d, M, W))
    keep, survivors = np.empty((M, W), np.bool_), np.empty((M, W), np.bool_)
    dist, w = np.empty((M, W)), np.empty((M, W))
    lo, hi = np.empty(W), np.empty(W)
    xt, yt = np.empty((d, W)), np.empty((d, W))
    for start in range(0, n, BLOCK):
        size = min(BLOCK, n - start)
        Vb = V[:, start : start + size]
        _gather(x, mx, src, start, size, T)
        if mode == CWTM:
            _cw_average(T, Vb, f, raw_x, random, start, size, keep, w, lo, hi, xt)
        else:
            if mode == DGD:
                keep[:, :size] = Vb
            else:
                _gather(y, my, src, start, size, TY)
                _distance_keep(T, TY, Vb, f, size, dist, keep, lo, hi)
                if mode == SDMMFD:  # full_mm_filt on the survivors: extreme in any coordinate removes the state
                    _own_copies(T, keep, size, S)
                    survivors[:, :size] = keep[:, :size]
                    for l in range(d):
                        _trim(S[l], survivors, f, size, keep, lo, hi)
            _weights(raw_x, random, start * M, M, size, M, w)
            for l in range(d):
                _mean(T[l], keep, w, size, xt[l])
            if mode != DGD:
                _cw_average(TY, Vb, f, raw_y, random, start, size, keep, w, lo, hi, yt)
        for r in range(size):  # Step IV: x_i[k+1] = x~_i - alpha grad f_i(x~_i); y_i[k+1] = y~_i
            row = start + r
            for l in range(d):
                if not regular[row]:
                    x_next[row, l] = x_tilde[row, l] = y_next[row, l] = np.nan
                    continue
                g = 0.0
                for m in range(d):
                    g += Q[row, l, m] * xt[m, r]
                x_tilde[row, l] = xt[l, r]
                x_next[row, l] = xt[l, r] - alpha * (g + bvec[row, l])
                if mode >= SDFD:
                    y_next[row, l] = yt[l, r]


def fused_step(
    algorithm: str,
    net,
    sources: tuple[np.ndarray, np.ndarray],
    x: np.ndarray,
    y: np.ndarray | None,
    mx: np.ndarray,
    my: np.ndarray | None,
    alpha: float,
    rng: np.random.Generator | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None] | None:
    """Steps II-IV of ``algorithm`` (a key of ``MODES``) on a ``Network``: ``sources`` from ``slot_sources``, states
    x, y (B, N, d), sanitised messages mx, my (B, N, K, d), random weights from ``rng`` (None: uniform). Returns
    (x[k+1], x~[k], y[k+1]), Byzantine rows NaN; None when ``rng``'s bit generator has 32-bit output (the reference
    path draws those weights)."""
    mode = MODES[algorithm]
    B, N, d = x.shape
    M = sources[0].shape[0]
    has_y = mode >= SDFD
    raw_x = raw_y = np.empty(0, np.uint64)
    if rng is not None:
        raw_x = weight_words(rng, B * N * (d if mode == CWTM else 1) * M)
        if raw_x is None:
            return None
        raw_y = weight_words(rng, B * N * d * M) if has_y else raw_x
    reg = net.regular[..., None]

    def flat(values: np.ndarray) -> np.ndarray:
        return np.where(reg, values, 0.0).reshape(-1)

    x_next, x_tilde = np.empty((B * N, d)), np.empty((B * N, d))
    y_next = np.empty((B * N, d)) if has_y else x_next
    y_in, my_in = (flat(y), my) if has_y else (x.reshape(-1), mx)
    _step(
        mode, flat(x), y_in, np.ascontiguousarray(mx).reshape(-1), np.ascontiguousarray(my_in).reshape(-1), *sources,
        net.regular.reshape(-1), net.Q.reshape(B * N, d, d), net.b.reshape(B * N, d), net.F, alpha, raw_x, raw_y,
        rng is not None, x_next, x_tilde, y_next,
    )  # fmt: skip
    shape = (B, N, d)
    return x_next.reshape(shape), x_tilde.reshape(shape), (y_next.reshape(shape) if has_y else None)
