"""What an attack sees of the honest values each receiver gets (``View``), computed in batch and once."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from redgraf_env.kernel_cache import njit
from redgraf_env.simulator import Network, Simulator


class Moments(NamedTuple):
    """Mean, standard deviation, min and max of the honest values each receiver gets, (B, N, d) each."""

    mu: np.ndarray
    sigma: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


@dataclass(frozen=True, eq=False)
class View:
    """What receiver i's honest in-values look like, per network b and receiver i (arrays (B, N, ...)); each
    statistic is computed when an attack first reads it."""

    net: Network
    values: np.ndarray  # (B, N, d) the channel's states (Byzantine rows 0): row i is receiver i's own value

    @classmethod
    def of(cls, sim: Simulator, values: np.ndarray) -> View:
        return cls(sim.net, np.where(sim.net.regular[..., None], values, 0.0))

    @cached_property
    def X(self) -> np.ndarray:
        """(B, N, d, M) received honest values (Byzantine slots hold 0)."""
        return self.net.receive(self.values)

    @property
    def honest(self) -> np.ndarray:
        """(B, N, M) the slots holding a regular value (the own slot included)."""
        return self.net.honest_slot

    @cached_property
    def n_honest(self) -> np.ndarray:
        return self.honest.sum(-1)

    @cached_property
    def n_byz(self) -> np.ndarray:
        return self.net.byzantine_slot.sum(-1)

    @property
    def x_star(self) -> np.ndarray:
        return self.net.x_star

    @cached_property
    def _moments(self) -> Moments:
        return Moments(*_honest_moments(self.values, self.net.in_neighbours, self.honest, self.n_honest))

    mu = property(lambda self: self._moments.mu, doc="(B, N, d) mean of the honest values.")
    sigma = property(lambda self: self._moments.sigma, doc="(B, N, d) their standard deviation.")
    lo = property(lambda self: self._moments.lo, doc="(B, N, d) their smallest value per coordinate.")
    hi = property(lambda self: self._moments.hi, doc="(B, N, d) their largest value per coordinate.")

    @property
    def own(self) -> np.ndarray:
        """Receiver i's own value (B, N, d)."""
        return self.values

    @cached_property
    def pair_sq(self) -> np.ndarray:
        """||h_j - h_k||^2 over pairs of honest values of each receiver, 0 for other pairs (B, N, M, M)."""
        sq = ((self.X[..., :, None] - self.X[..., None, :]) ** 2).sum(-3)
        return np.where(self.honest[..., :, None] & self.honest[..., None, :], sq, 0.0)

    @property
    def away(self) -> np.ndarray:
        """u_i, the unit direction from x* to mu_i (B, N, d)."""
        diff = self.mu - self.x_star[:, None]
        length = np.linalg.norm(diff, axis=-1, keepdims=True)
        ones = np.full_like(diff, 1.0 / np.sqrt(diff.shape[-1]))
        return np.where(length > 0, diff / np.where(length > 0, length, 1.0), ones)

    @property
    def spread(self) -> np.ndarray:
        """The largest coordinate range of H_i (B, N, 1)."""
        return (self.hi - self.lo).max(-1, keepdims=True)


@njit(cache=True)
def _pairwise_sum(a: np.ndarray, n: int) -> float:
    """sum of a[:n] in numpy's order for a contiguous row (pairwise: eight accumulators up to 128 values, halves
    above), so the compiled moments equal ``np.sum`` bit for bit."""
    if n > 128:
        half = n // 2 - (n // 2) % 8
        return _pairwise_sum(a[:half], half) + _pairwise_sum(a[half:], n - half)
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    r0, r1, r2, r3, r4, r5, r6, r7 = a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]
    i = 8
    while i < n - n % 8:
        r0, r1, r2, r3 = r0 + a[i], r1 + a[i + 1], r2 + a[i + 2], r3 + a[i + 3]
        r4, r5, r6, r7 = r4 + a[i + 4], r5 + a[i + 5], r6 + a[i + 6], r7 + a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    for j in range(i, n):
        res += a[j]
    return res


@njit(cache=True)
def _honest_moments(
    values: np.ndarray, nbr: np.ndarray, honest: np.ndarray, n_h: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per receiver and coordinate, mean, standard deviation, min and max of the honest values it receives (slot
    order, non-honest slots counted as 0 in the sums, as ``np.where(honest, X, 0).sum(-1)``): (B, N, d) each."""
    B, N, M = nbr.shape
    d = values.shape[2]
    mu, sigma, lo, hi = np.empty((B, N, d)), np.empty((B, N, d)), np.empty((B, N, d)), np.empty((B, N, d))
    row, dev = np.empty(M), np.empty(M)
    for b in range(B):
        for i in range(N):
            for c in range(d):
                low, high = np.inf, -np.inf
                for j in range(M):
                    v = values[b, nbr[b, i, j], c] if honest[b, i, j] else 0.0
                    row[j] = v
                    if honest[b, i, j]:
                        low, high = min(low, v), max(high, v)
                m = _pairwise_sum(row, M) / n_h[b, i]
                for j in range(M):
                    dev[j] = (row[j] - m) * (row[j] - m) if honest[b, i, j] else 0.0
                mu[b, i, c], sigma[b, i, c] = m, np.sqrt(_pairwise_sum(dev, M) / n_h[b, i])
                lo[b, i, c], hi[b, i, c] = low, high
    return mu, sigma, lo, hi


def to_slots(sim: Simulator, per_receiver: np.ndarray) -> np.ndarray:
    """(B, N, d) value per receiver -> (B, N, K, d) messages (every Byzantine slot of i carries i's value)."""
    net = sim.net
    return np.broadcast_to(per_receiver[:, :, None], (net.batch, net.n, net.max_in_degree, net.d)).copy()
