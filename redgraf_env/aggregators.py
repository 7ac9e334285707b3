"""Robust aggregators of the wider field, as operations on the received multiset (shapes as ``redgraf_env.filters``:
values ``X`` (..., d, M), slot 0 the node's own value, slot mask ``V`` (..., M), the own slot always valid).

Each is the aggregation rule of its paper applied peer to peer, by every regular node to its own received multiset
(n_i = |V| values, the own one included), with F the local bound on Byzantine in-neighbours:

- ``cw_median``: the coordinate-wise median (Yin et al. 2018). With n_i >= 2F + 1 each coordinate lies within the
  regular values' range of that coordinate.
- ``krum_scores`` / ``krum`` / ``multi_krum``: Krum (Blanchard et al. 2017): score(j) = the sum of the squared
  distances from x_j to its n_i - F - 2 nearest other values; Krum returns the value of least score, Multi-Krum the
  average of the m = n_i - F values of least score. Needs n_i >= 2F + 3.
- ``geometric_median``: the smoothed Weiszfeld iteration of RFA (Pillutla et al. 2022), z <- sum_j x_j / max(nu,
  ||z - x_j||) / sum_j 1 / max(nu, ||z - x_j||) from the coordinate-wise median. Breakdown point 1/2: with F <
  n_i / 2 outliers the median stays within 2(n_i - F) / (n_i - 2F) times the regular values' radius of any regular
  value, however far the outliers are.
- ``clipped_step``: one step of centred clipping (Karimireddy et al. 2021) around v, v + sum_j w_j clip(x_j - v,
  tau), clip(z, tau) = z min(1, tau / ||z||). ``cclip`` iterates it from the own value with uniform weights;
  self-centred clipping (ClippedGossip, He, Karimireddy & Jaggi 2022) is one step around the own value with the
  averaging weights. ``clip_radius``: tau_i = the (F+1)-th largest distance ||x_j - x_i|| over the received values,
  so at most F values are clipped and the result moves the own value by at most the largest regular distance.
- ``ios_keep``: Iterative Outlier Scissor (IOS, Wu et al. 2023, ByrdLab): F times, remove the received value (not the
  own one) farthest from the current weighted mean of the kept values; the rest are averaged.

The simulator's hostile-message rule (``redgraf_env.simulator``) runs first: every value here is finite and at most
1e15 in magnitude, so squared distances stay finite. None of these is covered by the paper's Theorem 'thm:
contraction': the theory reports no R* for them.
"""

from __future__ import annotations

import numpy as np

from redgraf_env.filters import Weights, full_average, random_weights
from redgraf_env.kernel_cache import njit


def cw_median(V: np.ndarray, X: np.ndarray) -> np.ndarray:
    """The coordinate-wise median of the values in ``V``: (..., d)."""
    return np.nanmedian(np.where(V[..., None, :], X, np.nan), axis=-1)


@njit(cache=True)
def _pair_distances(X: np.ndarray) -> np.ndarray:
    """(P, d, M) -> (P, M, M) squared distances, summed coordinate by coordinate."""
    P, d, M = X.shape
    out = np.zeros((P, M, M))
    for p in range(P):
        for j in range(M):
            for k in range(j + 1, M):
                s = 0.0
                for c in range(d):
                    t = X[p, c, j] - X[p, c, k]
                    s += t * t
                out[p, j, k] = out[p, k, j] = s
    return out


def _sq_distances(X: np.ndarray) -> np.ndarray:
    """||x_j - x_k||^2 for every pair of slots: (..., M, M), exact for far outliers (unlike the Gram-matrix identity)."""
    X = np.asarray(X, dtype=float)
    flat = np.ascontiguousarray(X.reshape(-1, *X.shape[-2:]))
    return _pair_distances(flat).reshape(*X.shape[:-2], X.shape[-1], X.shape[-1])


def krum_scores(V: np.ndarray, X: np.ndarray, f: int) -> np.ndarray:
    """Krum's score of every slot (+inf outside ``V``): (..., M). Needs |V| >= F + 3 (enough neighbours to sum)."""
    M = V.shape[-1]
    d2 = np.where(V[..., None, :] & V[..., :, None] & ~np.eye(M, dtype=bool), _sq_distances(X), np.inf)
    nearest = np.cumsum(np.sort(d2, axis=-1), axis=-1)  # inf-free up to the (n_i - 1)-th nearest
    k = V.sum(axis=-1, keepdims=True) - f - 2  # neighbours summed per row
    score = np.take_along_axis(nearest, np.broadcast_to(np.maximum(k, 1) - 1, V.shape)[..., None], axis=-1)[..., 0]
    return np.where(V, score, np.inf)


def krum(V: np.ndarray, X: np.ndarray, f: int) -> np.ndarray:
    """The value of least Krum score: (..., d) (the lowest slot among ties)."""
    best = np.argmin(krum_scores(V, X, f), axis=-1)
    return np.take_along_axis(X, best[..., None, None], axis=-1)[..., 0]


def multi_krum(V: np.ndarray, X: np.ndarray, f: int) -> np.ndarray:
    """The slots of the m = |V| - F least Krum scores (ties broken by slot): (..., M)."""
    order = np.argsort(krum_scores(V, X, f), axis=-1, kind="stable")
    rank = np.argsort(order, axis=-1, kind="stable")
    return V & (rank < (V.sum(axis=-1, keepdims=True) - f))


def geometric_median(V: np.ndarray, X: np.ndarray, iterations: int = 50, nu: float = 1e-9) -> np.ndarray:
    """The smoothed Weiszfeld estimate of the geometric median of the values in ``V`` (module docstring): (..., d)."""
    z = cw_median(V, X)
    for _ in range(iterations):
        dist = np.linalg.norm(X - z[..., None], axis=-2)
        beta = np.where(V, 1.0 / np.maximum(dist, nu), 0.0)
        z = np.einsum("...lj,...j->...l", X, beta) / beta.sum(axis=-1)[..., None]
    return z


def clip_radius(V: np.ndarray, X: np.ndarray, f: int) -> np.ndarray:
    """tau_i: the (F+1)-th largest distance ||x_j - x_i|| over the values in ``V`` (the own distance, 0, counts):
    (...,)."""
    dist = np.where(V, np.linalg.norm(X - X[..., :1], axis=-2), -np.inf)
    return -np.sort(-dist, axis=-1)[..., f]


def clipped_step(V: np.ndarray, X: np.ndarray, v: np.ndarray, tau: np.ndarray, w: Weights = None) -> np.ndarray:
    """v + sum_j w_j clip(x_j - v, tau) over ``V`` (weights as ``full_average``): (..., d)."""
    z = X - v[..., None]
    norm = np.linalg.norm(z, axis=-2, keepdims=True)
    scale = np.minimum(1.0, tau[..., None, None] / np.where(norm > 0, norm, 1.0))
    return full_average(V, v[..., None] + z * scale, w)


def ios_keep(V: np.ndarray, X: np.ndarray, f: int, w: np.ndarray) -> np.ndarray:
    """IOS's kept slots: F times, drop the kept value (not the own one) farthest from the kept values' weighted mean
    (weights ``w`` (..., M)): (..., M)."""
    keep = V.copy()
    for _ in range(f):
        mean = full_average(keep, X, w)
        dist = np.where(keep, np.linalg.norm(X - mean[..., None], axis=-2), -np.inf)
        dist[..., 0] = -np.inf
        far = np.argmax(dist, axis=-1)[..., None]
        drop = np.take_along_axis(dist, far, axis=-1) > -np.inf  # nothing left to drop: keep as is
        np.put_along_axis(keep, far, np.take_along_axis(keep, far, axis=-1) & ~drop, axis=-1)
    return keep


def slot_weights(w: Weights, V: np.ndarray) -> np.ndarray | None:
    """One weight per slot drawn once (a Generator), the given array, or None (uniform)."""
    return random_weights(w, V.shape) if isinstance(w, np.random.Generator) else w
