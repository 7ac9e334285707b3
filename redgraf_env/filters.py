"""The standard operations of Section 4.2 ('subsec: methods'), batched and pure.

Every regular node v_i sees the multiset Z_i[k] of its own state and its in-neighbours' states. Here that multiset is
an array ``X`` of shape ``(..., d, M)``: ``X[..., l, j]`` is coordinate l of the value in slot j, slot 0 holding the
node's own value (the leading ``...`` are batch and node axes). A set of slots (the paper's V_i[k]) is a boolean mask
``V`` of shape ``(..., M)``; the coordinate-wise filters return one mask per coordinate, shape ``(..., d, M)``.

Semantics (W-MSR, as in the reference code and the text "removes the F highest and F lowest"):

- the own value (slot 0) is always kept and always averaged in;
- a trimming filter removes, on each side, the values beyond the (F+1)-th order statistic of the set, but never
  a value on the own value's side of it: node i keeps x_j iff min(q_m, x_i) <= x_j <= max(q_M, x_i) with q_m, q_M
  the (F+1)-th smallest and largest values. That removes at most F values per side, exactly the F extreme values
  strictly beyond the own value when there are no ties;
- ties: every value equal to a cut point q_m or q_M is kept (so with ties fewer than F values may be removed).

The paper's formal m_F / M_F use the F-th order statistic (removing F-1 per side); we follow its text instead.
Slots outside ``V`` may hold any finite number; they are ignored.

Each operation is a thin wrapper that flattens the leading axes into rows and calls a compiled kernel (no sort: the
(F+1)-th order statistics come from running lists of the F+1 smallest and largest values of each row).
"""

from __future__ import annotations

import math

import numpy as np

from redgraf_env.kernel_cache import njit

_BLOCK = 256
"""Rows per block of the order-statistic kernel: a block's values are transposed so that the running minima and
maxima of 256 rows advance together in vector registers."""


@njit(cache=True)
def order_stats(block: np.ndarray, m: int, size: int, k: int, lower: bool, lo: np.ndarray, hi: np.ndarray) -> None:
    """k-th smallest (only when ``lower``) and k-th largest of each column of ``block[:m, :size]`` (m values per
    column) into ``lo[:size]`` and ``hi[:size]``.

    Each column streams its values through the sorted lists of its k smallest and largest (compare-exchange, no
    branches); the columns advance together in vector registers. k <= m. The exchanges use ``np.fmax`` and
    ``np.fmin``: numba compiles Python's ``max`` and ``min`` to scalar compares here; on finite values they agree.
    """
    small, large = np.empty((k, size)), np.empty((k, size))
    carry_small, carry_large = np.empty(size), np.empty(size)
    small[:] = np.inf
    large[:] = -np.inf
    for j in range(m):
        for b in range(size):  # level 0 reads the value itself, deeper levels what the level above passed on
            v = block[j, b]
            s = large[0, b]
            large[0, b], carry_large[b] = np.fmax(s, v), np.fmin(s, v)
            if lower:
                s = small[0, b]
                small[0, b], carry_small[b] = np.fmin(s, v), np.fmax(s, v)
        for a in range(1, k):
            for b in range(size):
                s, c = large[a, b], carry_large[b]
                large[a, b], carry_large[b] = np.fmax(s, c), np.fmin(s, c)
                if lower:
                    s, c = small[a, b], carry_small[b]
                    small[a, b], carry_small[b] = np.fmin(s, c), np.fmax(s, c)
    for b in range(size):
        hi[b] = large[k - 1, b]
        if lower:
            lo[b] = small[k - 1, b]


@njit(cache=True)
def _cut_points(values: np.ndarray, V: np.ndarray, f: int, lower: bool) -> tuple[np.ndarray, np.ndarray]:
    """(F+1)-th smallest (only when ``lower``; else -inf) and largest value of each row of ``values`` (R, D, M),
    slots outside ``V`` (R, M) counted as copies of the own value (slot 0): (R * D,) each.

    Copies of the own value never move a cut across it, so this equals the order statistics of the valid values
    wherever the cut matters; with F or fewer values the cuts reach the own value (all others removed). Rows are
    transposed in blocks of ``_BLOCK`` for ``order_stats``.
    """
    R, D, M = values.shape
    k = min(f, M - 1) + 1
    n = R * D
    rows = values.reshape(n, M)
    block = np.empty((M, _BLOCK + 8))  # + 8: a stride off a multiple of 4 KiB, no cache-set aliasing
    lo, hi = np.full(n, -np.inf), np.empty(n)
    for start in range(0, n, _BLOCK):
        size = min(_BLOCK, n - start)
        for b in range(size):
            i = start + b
            for j in range(M):
                block[j, b] = rows[i, j] if V[i // D, j] else rows[i, 0]
        order_stats(block, M, size, k, lower, lo[start : start + size], hi[start : start + size])
    return lo, hi


@njit(cache=True)
def _trim(values: np.ndarray, V: np.ndarray, f: int, lower: bool) -> np.ndarray:
    """Rows of ``values`` (R, D, M) with slot mask ``V`` (R, M): keep[r, l, j] iff V[r, j] and
    min(q_m, own) <= values[r, l, j] <= max(q_M, own) (the lower bound only when ``lower``), q_m, q_M the cut points."""
    R, D, M = values.shape
    q_m, q_M = _cut_points(values, V, f, lower)
    keep = np.empty((R, D, M), dtype=np.bool_)
    for r in range(R):
        for l in range(D):
            own = values[r, l, 0]
            lo, hi = min(q_m[r * D + l], own), max(q_M[r * D + l], own)
            for j in range(M):
                v = values[r, l, j]
                keep[r, l, j] = V[r, j] & (v <= hi) & (v >= lo)
    return keep


@njit(cache=True)
def _distances(X: np.ndarray, y: np.ndarray) -> np.ndarray:
    """||x_j - y|| for rows X (R, d, M), y (R, d): (R, 1, M)."""
    R, D, M = X.shape
    out = np.zeros((R, 1, M))
    for r in range(R):
        for l in range(D):
            for j in range(M):
                out[r, 0, j] += (X[r, l, j] - y[r, l]) ** 2
        for j in range(M):
            out[r, 0, j] = np.sqrt(out[r, 0, j])
    return out


@njit(cache=True)
def _weighted_mean(X: np.ndarray, keep: np.ndarray, w: np.ndarray) -> np.ndarray:
    """sum_j w x_j / sum_j w over the kept slots of rows X (R, D, M); ``keep`` is (R, 1 or D, M) and ``w`` broadcasts
    against it (any axis of length 1). Sums run over j in order (no reassociation), so every CPU gives the same bits
    and the fused step (``redgraf_env.fused``) reproduces them."""
    R, D, M = X.shape
    coord_keep = keep.shape[1] > 1
    rw, lw, jw = w.shape[0] > 1, w.shape[1] > 1, w.shape[2] > 1
    out = np.empty((R, D))
    for r in range(R):
        for l in range(D):
            num, den = 0.0, 0.0
            for j in range(M):
                u = w[r if rw else 0, l if lw else 0, j if jw else 0] if keep[r, l if coord_keep else 0, j] else 0.0
                num += u * X[r, l, j]
                den += u
            out[r, l] = num / den
    return out


def _rows(a: np.ndarray, tail: int) -> np.ndarray:
    """``a`` as a C-contiguous array whose leading axes are flattened into one, keeping the last ``tail`` axes."""
    return np.ascontiguousarray(a).reshape(-1, *a.shape[a.ndim - tail :])


def slot_distances(X: np.ndarray, y: np.ndarray) -> np.ndarray:
    """||x_j - y_i|| of every slot, X (..., d, M) and y (..., d) -> (..., M), with the bits ``dist_filt`` sees."""
    X = np.asarray(X, dtype=float)
    return _distances(_rows(X, 2), _rows(np.asarray(y, dtype=float), 1)).reshape(*X.shape[:-2], X.shape[-1])


def dist_filt(V: np.ndarray, X: np.ndarray, y: np.ndarray, f: int) -> np.ndarray:
    """``dist_filt(V_i, Z_i, F)``: drop the (at most F) states farthest from the node's auxiliary vector y_i.

    Keeps j in V iff ||x_j - y_i|| <= max(q_M, ||x_i - y_i||), q_M the (F+1)-th largest distance over V.
    """
    dist = _rows(slot_distances(X, y), 1)
    return _trim(dist.reshape(len(dist), 1, -1), _rows(V, 1), f, False).reshape(V.shape)


def cw_mm_filt(V: np.ndarray, X: np.ndarray, f: int) -> np.ndarray:
    """``cw_mm_filt(V_i, X_i, F)``: per coordinate, drop the F highest and F lowest values (one mask per coordinate)."""
    return _trim(_rows(np.asarray(X, dtype=float), 2), _rows(V, 1), f, True).reshape(X.shape)


def full_mm_filt(V: np.ndarray, X: np.ndarray, f: int) -> np.ndarray:
    """``full_mm_filt(V_i, X_i, F)``: drop every state that is extreme in any coordinate (one mask for all)."""
    per_coord = cw_mm_filt(V, X, f)
    keep = per_coord[..., 0, :].copy()
    for l in range(1, per_coord.shape[-2]):
        keep &= per_coord[..., l, :]
    return keep


Weights = np.ndarray | np.random.Generator | None
"""Averaging weights: an array of unnormalised positive weights per slot, a Generator (random weights u ~ U(0, 1]
drawn afresh per slot and call, see ``random_weights``) or None (uniform weights)."""


def _average(keep: np.ndarray, X: np.ndarray, w: Weights) -> np.ndarray:
    """Weighted mean of X (..., d, M) over ``keep`` (..., k, M) (k = 1 or d) with weights ``w``."""
    shape, keep = keep.shape, _rows(keep, 2)
    if w is None:
        w = np.ones((1, 1, 1))
    elif isinstance(w, np.random.Generator):
        w = random_weights(w, keep.shape)  # one per slot, used where kept: cheaper than counting the kept ones
    else:
        w = _rows(np.broadcast_to(np.asarray(w, dtype=float), shape), 2)
    return _weighted_mean(_rows(np.asarray(X, dtype=float), 2), keep, w).reshape(X.shape[:-1])


def full_average(V: np.ndarray, X: np.ndarray, w: Weights = None) -> np.ndarray:
    """``full_average(V_i, X_i)``: sum_j w_ij x_j over V with positive weights normalised to sum to 1 over V.

    ``w``: weights per slot (``(..., M)``, one per state), a Generator (a random weight per state) or None (uniform
    weights 1/|V|).
    """
    if isinstance(w, np.ndarray):
        w = w[..., None, :]
    return _average(V[..., None, :], X, w)


def cw_average(Vcw: np.ndarray, X: np.ndarray, w: Weights = None) -> np.ndarray:
    """``cw_average({V_i^(l)}, X_i)``: per coordinate l, the weighted average over V^(l) (weights ``(..., d, M)``, a
    Generator for a random weight per state and coordinate, or None for uniform weights)."""
    return _average(Vcw, X, w)


GAMMA = np.uint64(0x9E3779B97F4A7C15)
_MIX1, _MIX2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)
LOW32 = np.uint64(0xFFFFFFFF)


def weight_key(rng: np.random.Generator) -> np.uint64:
    """One 64-bit draw of ``rng``: the key of a stream of weights (``uniform_at``)."""
    return rng.integers(0, 2**64, dtype=np.uint64)


def random_weights(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Unnormalised random averaging weights u ~ U(0, 1], one per entry of ``shape``: the stream ``uniform_at``
    keyed by one draw of ``rng``, so the same seed gives the same weights and the fused step draws them in place."""
    return _unit_interval(weight_key(rng), math.prod(shape)).reshape(shape)


@njit(cache=True)
def weyl(key: np.uint64, c: np.uint64) -> np.uint64:
    """SplitMix64's state before output c: key + (c + 1) gamma (mod 2^64), so output c + h's is weyl(key, c) + h gamma."""
    return key + (c + np.uint64(1)) * GAMMA


@njit(cache=True)
def mix(z: np.uint64) -> np.uint64:
    """SplitMix64's output function of the state z."""
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@njit(cache=True)
def splitmix(key: np.uint64, c: np.uint64) -> np.uint64:
    """Output c of SplitMix64 (Steele, Lea and Flood 2014) seeded with ``key``: a counter-based generator, any output
    computed from (key, c) alone."""
    return mix(weyl(key, c))


@njit(cache=True)
def unit32(bits: np.uint64) -> float:
    """32 random bits k as the weight (k + 1) / 2^32 in (0, 1]."""
    return (np.int64(bits) + 1.0) * 2.0**-32


EXP52 = np.uint64(0x4330000000000000)
"""The bits of the double 2^52: EXP52 | k read as a double is 2^52 + k exactly (k < 2^52)."""


@njit(cache=True)
def halves_bits(z: np.uint64) -> tuple[np.uint64, np.uint64]:
    """The low and high 32 bits of a splitmix output as EXP52 | k, the bits ``unit32_of_bits`` turns into weights."""
    return EXP52 | (z & LOW32), EXP52 | (z >> np.uint64(32))


@njit(cache=True)
def unit32_of_bits(w: np.ndarray, m: int, size: int) -> None:
    """In place, w[:m, :size] holding the bits EXP52 | k of 32-bit draws k becomes ``unit32(k)`` bit for bit:
    (2^52 + k) - (2^52 - 1) = k + 1 exactly. A kernel stores the draws' bits into its weight array and converts them
    here, avoiding the 64-bit integer to double conversion that AVX2 lacks (2-3x faster weights)."""
    for j in range(m):
        for r in range(size):
            w[j, r] = (w[j, r] - 4503599627370495.0) * 2.0**-32


@njit(cache=True)
def uniform_at(key: np.uint64, i: int) -> float:
    """Weight i of the stream keyed by ``key``: the low (even i) or high (odd i) 32 bits of ``splitmix`` output i // 2,
    as ``unit32``. A kernel computes the weights it needs in any order; a batch of networks costs one draw of the
    step's rng."""
    z = splitmix(key, np.uint64(i >> 1))
    return unit32((z >> np.uint64(32)) if i & 1 else (z & LOW32))


@njit(cache=True)
def _unit_interval(key: np.uint64, n: int) -> np.ndarray:
    """The first n weights of the stream keyed by ``key`` (``uniform_at``)."""
    out = np.empty((1, n + n % 2))
    bits = out.view(np.uint64)
    for h in range(out.shape[1] // 2):
        z = splitmix(key, np.uint64(h))
        bits[0, 2 * h], bits[0, 2 * h + 1] = halves_bits(z)
    unit32_of_bits(out, 1, n)
    return out[0, :n]
