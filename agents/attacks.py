"""Hand-made attacks, batched like the simulator: ``attack(sim, state, rng) -> Messages``.

Every attack sees the omniscient state (all regular states, the graph, the functions, the filter, x*) and returns
what every Byzantine node sends to every regular out-neighbour, on the x channel and (for SDMMFD/SDFD) the y channel.
Per receiver i and channel, ``View`` gathers what an attacker needs about the honest values H_i that i receives
(its regular in-neighbours and itself): their mean mu_i, coordinate standard deviation sigma_i, coordinate range
[lo_i, hi_i], i's own value, n_i = |H_i|, and f_i, the number of Byzantine in-neighbours of i. All Byzantine
in-neighbours of a receiver send it the same value unless stated otherwise.

"Away from x*" means the unit direction u_i = (mu_i - x*) / ||mu_i - x*|| (the all-ones direction when mu_i = x*).
Sources (REFERENCE 5): the paper's random attack; Xie et al. 2020 (IPM); Baruch et al. 2019 (ALIE); Karimireddy et
al. 2022 (mimic); Shejwalkar & Houmansadr 2021 (min-max, min-sum); He et al. 2022 (dissensus); ByzFL and Byzfl-style
P2P libraries (sign flip, Gaussian, isolation / zero-sum, stealth just inside the trimming range).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from functools import cached_property
from typing import NamedTuple

import numpy as np
from scipy.stats import norm

from redgraf_env.filters import dist_filt, full_mm_filt, slot_distances
from redgraf_env.kernel_cache import njit
from redgraf_env.scenario import Scenario
from redgraf_env.simulator import Messages, Network, Simulator, State, random_messages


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


@njit(cache=True)
def _kth_rows(rows: np.ndarray, mask: np.ndarray, k: np.ndarray) -> np.ndarray:
    """The k[r]-th largest of rows[r] over its ``mask``ed entries (running list of the k largest; -inf where fewer
    than k): rows, mask (R, M), k (R,) in [1, M] -> (R,)."""
    R, M = rows.shape
    out = np.empty(R)
    large = np.empty(M)
    for r in range(R):
        kk = k[r]
        large[:kk] = -np.inf
        for j in range(M):
            if mask[r, j]:
                v = rows[r, j]
                for a in range(kk):  # insert into the sorted list
                    large[a], v = max(large[a], v), min(large[a], v)
        out[r] = large[kk - 1]
    return out


def bisection(kept, hi: np.ndarray, iterations: int) -> tuple[np.ndarray, np.ndarray]:
    """The largest rho in [0, hi) that ``kept`` accepts, to hi 2^-iterations (elementwise; ``kept`` maps an array of
    rho to booleans and is taken monotone), and whether it accepts that rho."""
    lo = np.zeros_like(hi)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        good = kept(mid)
        lo, hi = np.where(good, mid, lo), np.where(good, hi, mid)
    return lo, kept(lo)


@njit(cache=True)
def _ball_bisection(
    anchor: np.ndarray, u: np.ndarray, y: np.ndarray, cut: np.ndarray, free: np.ndarray, hi: np.ndarray, iterations: int
) -> tuple[np.ndarray, np.ndarray]:
    """``bisection`` of rho for kept(rho) = ||anchor + rho u - y|| <= cut or free, per row (R, d), with the same bits
    (the distance summed in coordinate order, as ``slot_distances``)."""
    R, d = anchor.shape
    rho, ok = np.empty(R), np.empty(R, dtype=np.bool_)
    for r in range(R):
        lo, top = 0.0, hi[r]
        for step in range(iterations + 1):
            mid = 0.5 * (lo + top) if step < iterations else lo
            total = 0.0
            for c in range(d):
                total += (anchor[r, c] + mid * u[r, c] - y[r, c]) ** 2
            good = free[r] or np.sqrt(total) <= cut[r]
            if step < iterations:
                lo, top = (mid, top) if good else (lo, mid)
            else:
                rho[r], ok[r] = lo, good
    return rho, ok


def to_slots(sim: Simulator, per_receiver: np.ndarray) -> np.ndarray:
    """(B, N, d) value per receiver -> (B, N, K, d) messages (every Byzantine slot of i carries i's value)."""
    net = sim.net
    return np.broadcast_to(per_receiver[:, :, None], (net.batch, net.n, net.max_in_degree, net.d)).copy()


class Attack:
    """Base class. Subclasses implement ``target(sim, view, channel, rng)`` -> (B, N, d) or (B, N, K, d) messages,
    or override ``__call__``. ``reset`` is called at the start of every episode."""

    name = "attack"

    def reset(self, sim: Simulator, state: State, rng: np.random.Generator) -> None:
        """Start of an episode (stateful attacks reset here)."""

    def target(self, sim: Simulator, view: View, channel: str, rng: np.random.Generator) -> np.ndarray:
        raise NotImplementedError

    def __call__(self, sim: Simulator, state: State, rng: np.random.Generator) -> Messages:
        def channel(values: np.ndarray, name: str) -> np.ndarray:
            out = self.target(sim, View.of(sim, values), name, rng)
            return to_slots(sim, out) if out.ndim == 3 else out

        return Messages(channel(state.x, "x"), channel(state.y, "y") if sim.has_y else None)


class Random(Attack):
    """The paper's attack (REFERENCE 1): per coordinate mid_i + scale (u - 1/2) range_i, u ~ U(0, 1), a fresh draw
    for every sender, receiver, step and channel (``redgraf_env.simulator.random_messages``)."""

    name = "random"

    def __init__(self, scale: float = 1.2) -> None:
        self.scale = scale

    def __call__(self, sim, state, rng):
        return random_messages(sim, state, rng, self.scale)


class Stubborn(Attack):
    """A fixed value b = x* + distance * (1, ..., 1)/sqrt(d), sent to everyone on both channels."""

    name = "stubborn"

    def __init__(self, distance: float = 50.0) -> None:
        self.distance = distance

    def target(self, sim, view, channel, rng):
        d = view.mu.shape[-1]
        return np.broadcast_to(view.x_star[:, None] + self.distance / np.sqrt(d), view.mu.shape)


class Gaussian(Attack):
    """b ~ N(mu_i, std^2 I), drawn per sender, receiver, step and channel."""

    name = "gaussian"

    def __init__(self, std: float = 1.0) -> None:
        self.std = std

    def target(self, sim, view, channel, rng):
        net = sim.net
        noise = rng.normal(0.0, self.std, (net.batch, net.n, net.max_in_degree, net.d))
        return view.mu[:, :, None] + noise


class SignFlip(Attack):
    """b = -mu_i (the honest mean, sign flipped)."""

    name = "sign_flip"

    def target(self, sim, view, channel, rng):
        return -view.mu


class IPM(Attack):
    """Inner-product manipulation: b = -tau mu_i (Xie et al.)."""

    name = "ipm"

    def __init__(self, tau: float = 0.5) -> None:
        self.tau = tau

    def target(self, sim, view, channel, rng):
        return -self.tau * view.mu


class ALIE(Attack):
    """A little is enough (Baruch et al.): b = mu_i + z sigma_i per coordinate, with
    z = Phi^{-1}((n - s) / n), s = floor(n/2 + 1) - F and n = n_i + f_i the number of values i receives besides
    (and including) its own. z is signed towards "away from x*" per coordinate; ``z`` overrides the formula."""

    name = "alie"

    def __init__(self, z: float | None = None) -> None:
        self.z = z

    @staticmethod
    def z_max(n: np.ndarray, f: int) -> np.ndarray:
        s = np.floor(n / 2 + 1) - f
        return norm.ppf((n - s) / n)

    def target(self, sim, view, channel, rng):
        z = self.z_max(view.n_honest + view.n_byz, sim.net.F)[..., None] if self.z is None else self.z
        return view.mu + z * view.sigma * np.sign(view.away + (view.away == 0))


class Mimic(Attack):
    """Every Byzantine node sends, to everyone, the state of the regular node farthest from x* (Karimireddy et al.
    copy one honest worker; we copy the most extreme one)."""

    name = "mimic"

    def target(self, sim, view, channel, rng):
        net = sim.net
        dist = np.where(net.regular, np.linalg.norm(view.values - view.x_star[:, None], axis=-1), -np.inf)
        pick = view.values[np.arange(net.batch), dist.argmax(axis=1)]  # (B, d)
        return np.broadcast_to(pick[:, None], view.mu.shape)


class MinMax(Attack):
    """b = mu_i + gamma u_i with the largest gamma such that max_j ||b - h_j|| <= max_{j,k} ||h_j - h_k|| (the
    Byzantine value is no farther from any honest value than honest values are from each other). Closed form:
    gamma = min_j [ -u'c_j + sqrt((u'c_j)^2 - ||c_j||^2 + D^2) ], c_j = mu_i - h_j."""

    name = "min_max"

    def target(self, sim, view, channel, rng):
        c = view.mu[..., None] - view.X  # (B, N, d, M)
        D2 = view.pair_sq.max(axis=(-1, -2))  # (B, N)
        uc = np.einsum("bnd,bndm->bnm", view.away, c)
        cc = (c**2).sum(-2)
        gamma = -uc + np.sqrt(np.maximum(uc**2 - cc + D2[..., None], 0.0))
        gamma = np.where(view.honest, gamma, np.inf).min(-1)
        return view.mu + gamma[..., None] * view.away


class MinSum(Attack):
    """b = mu_i + gamma u_i with the largest gamma such that sum_j ||b - h_j||^2 <= max_k sum_j ||h_k - h_j||^2.
    Since sum_j (mu_i - h_j) = 0: gamma = sqrt((max_k S_k - S_mu) / n_i), S_x = sum_j ||x - h_j||^2."""

    name = "min_sum"

    def target(self, sim, view, channel, rng):
        w = view.honest[..., None, :]
        s_mu = np.where(w, (view.X - view.mu[..., None]) ** 2, 0.0).sum(axis=(-1, -2))
        s_k = view.pair_sq.sum(-1)
        s_max = np.where(view.honest, s_k, -np.inf).max(-1)
        gamma = np.sqrt(np.maximum(s_max - s_mu, 0.0) / view.n_honest)
        return view.mu + gamma[..., None] * view.away


class Dissensus(Attack):
    """Cancel the receiver's consensus step (He et al.): b = x_i - eps (n_i / f_i)(mu_i - x_i). With eps = 1 the
    uniform average of H_i and f_i copies of b is x_i itself."""

    name = "dissensus"

    def __init__(self, eps: float = 1.0) -> None:
        self.eps = eps

    def target(self, sim, view, channel, rng):
        ratio = (view.n_honest / np.maximum(view.n_byz, 1))[..., None]
        return view.own - self.eps * ratio * (view.mu - view.own)


class Isolation(Attack):
    """Drive the receiver's mean to a target t far from x* (zero-sum): b = t + (n_i / f_i)(t - mu_i), so that the
    uniform average of H_i and f_i copies of b is t; t = x* + distance u_i."""

    name = "isolation"

    def __init__(self, distance: float = 50.0) -> None:
        self.distance = distance

    def target(self, sim, view, channel, rng):
        t = view.x_star[:, None] + self.distance * view.away
        ratio = (view.n_honest / np.maximum(view.n_byz, 1))[..., None]
        return t + ratio * (t - view.mu)


class TwoFaced(Attack):
    """Receivers on either side of x* (sign of (x_i - x*)'u, u = (1, ..., 1)/sqrt(d)) are pushed apart:
    b = mu_i + s_i strength range_i u, s_i = +-1."""

    name = "two_faced"

    def __init__(self, strength: float = 0.5) -> None:
        self.strength = strength

    def target(self, sim, view, channel, rng):
        d = view.mu.shape[-1]
        u = np.full(d, 1.0 / np.sqrt(d))
        side = np.where(((view.own - view.x_star[:, None]) @ u) >= 0, 1.0, -1.0)[..., None]
        return view.mu + side * self.strength * view.spread * u


class Stealth(Attack):
    """Filter-aware: per receiver, the value its filter still keeps that moves its filtered point furthest from x*.

    - Coordinate-wise trimming (CWTM, the y channel of SDMMFD/SDFD, DGD): per coordinate, the edge of the kept range
      on the side away from x*. With f_i equal Byzantine values, the largest kept value is max(h_(F+1-f_i), x_i),
      h_(k) the k-th largest honest value (ties at the cut are kept), mirrored below.
    - Distance filters (SDFD, SDMMFD's x channel): b = a + rho u_i, the farthest point along u_i from an anchor a
      (the honest mean mu_i or the receiver's y_i, whichever reaches farther from x*) that the receiver's whole
      filter (dist_filt, then full_mm_filt for SDMMFD) still keeps, found by bisection on rho with the filter
      itself; the kept radius max(d_(F+1-f_i), ||x_i - y_i||) bounds the search.
    - RVO: the honest value farthest from x* along u_i (on the honest hull's boundary).
    """

    name = "stealth"

    def __call__(self, sim, state, rng):
        vx = View.of(sim, state.x)
        vy = View.of(sim, state.y) if sim.has_y else None
        alg = sim.algorithm.name
        if alg in ("sdfd", "sdmmfd"):
            x = self._distance_edge(sim, vx, vy)
        elif alg == "rvo":
            x = self._hull_edge(vx)
        else:
            x = self._trim_edge(vx, sim.net.F)
        y = to_slots(sim, self._trim_edge(vy, sim.net.F)) if sim.has_y else None
        return Messages(to_slots(sim, x), y)

    @staticmethod
    def _kth_largest(values: np.ndarray, honest: np.ndarray, k: np.ndarray) -> np.ndarray:
        """k-th largest (1-based, k per receiver (B, N), clipped to [1, M]) honest value along the last axis;
        values (B, N, ..., M), honest (B, N, M); -inf where fewer than k."""
        lead, M = values.shape[:-1], values.shape[-1]
        inner = (1,) * (values.ndim - 3)
        mask = np.broadcast_to(honest.reshape(*honest.shape[:2], *inner, M), values.shape).reshape(-1, M)
        kk = np.broadcast_to(np.clip(k, 1, M).reshape(k.shape + inner), lead).reshape(-1)
        return _kth_rows(np.ascontiguousarray(values).reshape(-1, M), mask, kk).reshape(lead)

    def _trim_edge(self, view: View, f: int, sign: np.ndarray | None = None) -> np.ndarray:
        """Per coordinate, the edge of the receiver's kept range on the side away from x* (``sign`` (B, d): that
        side for every receiver of a network instead)."""
        k = f + 1 - view.n_byz
        up = np.maximum(self._kth_largest(view.X, view.honest, k), view.own)
        down = np.minimum(-self._kth_largest(-view.X, view.honest, k), view.own)
        side = view.mu - view.x_star[:, None] >= 0 if sign is None else np.broadcast_to(sign[:, None] > 0, up.shape)
        return np.where(side, up, down)

    @staticmethod
    def _hull_edge(view: View, direction: np.ndarray | None = None) -> np.ndarray:
        """The honest value farthest along u_i (``direction`` (B, d): one direction for every receiver)."""
        u = view.away if direction is None else np.broadcast_to(direction[:, None], view.away.shape)
        score = np.einsum("bnd,bndm->bnm", u, view.X)
        best = np.where(view.honest, score, -np.inf).argmax(-1)
        return np.take_along_axis(view.X, best[..., None, None], axis=-1)[..., 0]

    def _distance_edge(self, sim: Simulator, vx: View, vy: View, iterations: int = 30) -> np.ndarray:
        net, f = sim.net, sim.net.F
        y = vy.own
        dist = np.linalg.norm(vx.X - y[..., None], axis=-2)  # (B, N, M)
        radius = np.maximum(self._kth_largest(dist, vx.honest, f + 1 - vx.n_byz), dist[..., 0])
        u, byz = vx.away, net.byzantine_slot
        sdfd = sim.algorithm.name == "sdfd"
        if sdfd:
            # dist_filt keeps the f_i equal messages b iff ||b - y_i|| <= max(h_(K - f_i), ||x_i - y_i||), h_(k) the
            # k-th largest honest distance and K = min(F, M - 1) + 1 its cut's rank (count the values at or beyond
            # ||b - y_i||): the filter's decision without running it, on the distances it computes
            exact = slot_distances(vx.X, y)
            rank = min(f, exact.shape[-1] - 1) + 1 - vx.n_byz
            cut = np.maximum(self._kth_largest(exact, vx.honest, rank), exact[..., 0])

        def farthest_kept(anchor: np.ndarray) -> np.ndarray:
            hi = radius + np.linalg.norm(anchor - y, axis=-1)  # beyond the kept ball: never kept
            if sdfd:  # the same bisection compiled, on the ball test
                flat = lambda a: np.ascontiguousarray(a).reshape(-1, a.shape[-1])  # noqa: E731
                rho, ok = _ball_bisection(
                    flat(anchor), flat(u), flat(y), cut.ravel(), (vx.n_byz == 0).ravel(), hi.ravel(), iterations
                )
                rho, ok = rho.reshape(hi.shape), ok.reshape(hi.shape)
            else:

                def kept(rho: np.ndarray) -> np.ndarray:
                    b = anchor + rho[..., None] * u
                    X = np.where(byz[..., None, :], b[..., None], vx.X)
                    V = full_mm_filt(dist_filt(net.slot_valid, X, y, f), X, f)
                    return (V | ~byz).all(-1)

                rho, ok = bisection(kept, hi, iterations)
            return np.where(ok[..., None], anchor + rho[..., None] * u, vx.mu)

        from_mu, from_y = farthest_kept(vx.mu), farthest_kept(y)
        reach = lambda b: ((b - vx.x_star[:, None]) * u).sum(-1, keepdims=True)  # noqa: E731
        return np.where(reach(from_y) > reach(from_mu), from_y, from_mu)


class Coherent(Stealth):
    """Stealth's cut-sitting messages pushed in one direction for the whole network: every receiver of a network gets
    the edge of its kept range on the same side ``sign`` (per coordinate, +1 or -1), where ``stealth`` picks per
    receiver the side away from x* and so pulls the network apart instead of moving it (what the exact worst case of
    ``redgraf_env.worstcase`` teaches). CWTM, DGD and the y channel: the trimming edge; RVO: the honest value farthest
    along the direction; SDFD / SDMMFD's x channel: stealth's own distance edge. ``sign=None``: per network, the sign
    pattern (2^d of them) whose lookahead of ``horizon`` steps ends furthest from x* (max_i ||x_i - x*||, common
    random numbers), chosen at ``reset``."""

    name = "coherent"

    def __init__(self, sign: tuple[float, ...] | None = None, horizon: int = 50) -> None:
        self.sign = None if sign is None else np.sign(np.asarray(sign, dtype=float))
        self.horizon = horizon
        self._signs: np.ndarray | None = None
        self._for: Simulator | None = None

    def reset(self, sim, state, rng):
        if self.sign is not None:
            self._signs, self._for = np.broadcast_to(self.sign, (sim.net.batch, sim.net.d)).astype(float), sim
            return
        seed = int(rng.integers(2**63))
        best, score = None, np.full(sim.net.batch, -np.inf)
        for pattern in itertools.product((1.0, -1.0), repeat=sim.net.d):
            attack = Coherent(pattern)
            attack.reset(sim, state, rng)
            play, weights = state, np.random.default_rng(seed)
            for _ in range(self.horizon):
                play, _ = sim.step(play, attack(sim, play, rng), weights)
            value = sim.metrics(play, sim.contraction_centre(play))["max_dist"]
            better = value > score
            score = np.where(better, value, score)
            chosen = np.broadcast_to(np.asarray(pattern), (sim.net.batch, sim.net.d))
            best = chosen.copy() if best is None else np.where(better[:, None], chosen, best)
        self._signs, self._for = best, sim

    def __call__(self, sim, state, rng):
        if self._for is not sim:
            self.reset(sim, state, rng)
        vx = View.of(sim, state.x)
        alg = sim.algorithm.name
        if alg in ("sdfd", "sdmmfd"):
            x = self._distance_edge(sim, vx, View.of(sim, state.y))
        elif alg == "rvo":
            x = self._hull_edge(vx, self._signs / np.sqrt(sim.net.d))
        else:
            x = self._trim_edge(vx, sim.net.F, self._signs)
        y = to_slots(sim, self._trim_edge(View.of(sim, state.y), sim.net.F, self._signs)) if sim.has_y else None
        return Messages(to_slots(sim, x), y)


class BoxCorner(Attack):
    """Per receiver, coordinate and channel, the extreme honest value on the far side of x*: the corner of H_i's
    bounding box (own value included) away from x*, i.e. the ``rank`` and ``quantile`` codecs at a = +1. The white-box
    search found it on SDMMFD (README, "SDMMFD: the codec's corner"), so it is not in the hand-made catalogue
    ``ATTACKS``; ``best_known`` plays it where it is the strongest."""

    name = "box_corner"

    def target(self, sim, view, channel, rng):
        return np.where(0.5 * (view.lo + view.hi) >= view.x_star[:, None], view.hi, view.lo)


class Honest(Attack):
    """``none``: the Byzantine nodes follow the algorithm honestly with their own f_i. They keep shadow states,
    initialised like regular nodes, and update them with the same filter and gradient step as everybody else."""

    name = "none"

    def reset(self, sim, state, rng):
        twins = [_all_regular(s) for s in sim.net.scenarios]
        self._twin = Simulator(twins, sim.algorithm, weights=sim.weights, alpha=sim.alpha)
        start = self._twin.init(rng)
        self._shadow = start
        self._sim = sim

    def __call__(self, sim, state, rng):
        if getattr(self, "_sim", None) is not sim:
            self.reset(sim, state, rng)
        net, byz = sim.net, ~sim.net.regular[..., None]
        full_x = np.where(byz, self._shadow.x, state.x)
        full_y = np.where(byz, self._shadow.y, state.y) if sim.has_y else None
        zeros = np.zeros((net.batch, net.n, net.max_in_degree, net.d))
        self._shadow, _ = self._twin.step(State(full_x, full_y, state.k), Messages(zeros, zeros), rng)

        def sent(values: np.ndarray) -> np.ndarray:
            return values[np.arange(net.batch)[:, None, None], net.in_neighbours[..., 1:]]  # (B, N, K, d)

        return Messages(sent(full_x), sent(full_y) if sim.has_y else None)


def _all_regular(s: Scenario) -> Scenario:
    """The same instance with every node regular (a spec that names its Byzantine set names none)."""
    return replace(s, spec=replace(s.spec, byzantine=None), byzantine=np.zeros_like(s.byzantine))
