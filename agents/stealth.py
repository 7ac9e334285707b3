"""``stealth``: every message just inside what the filter keeps, away from x*; ``coherent``: the same edge in one
direction for the whole network (what the exact worst case teaches)."""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import numpy as np

from redgraf_env.agents.base import Attack
from redgraf_env.agents.view import View, to_slots
from redgraf_env.filters import dist_filt, full_mm_filt, slot_distances
from redgraf_env.kernel_cache import njit
from redgraf_env.rollout import objective_metric
from redgraf_env.simulator import Messages, Simulator, State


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
        """Per coordinate, the edge of the receiver's kept range on the side away from x* (``sign`` (B, N, d): that
        side instead)."""
        k = f + 1 - view.n_byz
        up = np.maximum(self._kth_largest(view.X, view.honest, k), view.own)
        down = np.minimum(-self._kth_largest(-view.X, view.honest, k), view.own)
        side = view.mu - view.x_star[:, None] >= 0 if sign is None else sign > 0
        return np.where(side, up, down)

    @staticmethod
    def _hull_edge(view: View, direction: np.ndarray | None = None) -> np.ndarray:
        """The honest value farthest along u_i (``direction`` (B, N, d): that direction instead)."""
        u = view.away if direction is None else direction
        score = np.einsum("bnd,bndm->bnm", u, view.X)
        best = np.where(view.honest, score, -np.inf).argmax(-1)
        return np.take_along_axis(view.X, best[..., None, None], axis=-1)[..., 0]

    def _distance_edge(
        self, sim: Simulator, vx: View, vy: View, direction: np.ndarray | None = None, iterations: int = 30
    ) -> np.ndarray:
        """The farthest kept point along u_i (``direction`` (B, N, d): that direction instead)."""
        net, f = sim.net, sim.net.F
        y = vy.own
        dist = np.linalg.norm(vx.X - y[..., None], axis=-2)  # (B, N, M)
        radius = np.maximum(self._kth_largest(dist, vx.honest, f + 1 - vx.n_byz), dist[..., 0])
        u = vx.away if direction is None else direction
        byz = net.byzantine_slot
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
        reach = lambda b: (b * u).sum(-1, keepdims=True)  # noqa: E731
        return np.where(reach(from_y) > reach(from_mu), from_y, from_mu)


class Coherent(Stealth):
    """Stealth's cut-sitting messages pushed in one direction for the whole network: every receiver of a network gets
    the edge of its kept range on the same side ``sign`` (per coordinate, +1 or -1), where ``stealth`` picks per
    receiver the side away from x* and so pulls the network apart instead of moving it (what the exact worst case of
    ``redgraf_env.worstcase`` teaches). CWTM, DGD and the y channel: the trimming edge; RVO: the honest value farthest
    along the direction; SDFD / SDMMFD's x channel: the farthest point along it that the distance filter keeps.
    ``sign=None``: per network, the pattern (``patterns``: the 2^d signs) whose lookahead of ``horizon`` steps ends
    furthest from x* (``objective``, as in ``redgraf_env.rollout.OBJECTIVES``: max_i ||x_i - x*||, or from x_c; every
    pattern in one batch, with uniform weights whatever the run's: each pattern meets the same dynamics, and a
    random-weight run's choices beat those made on a weight draw of the lookahead's own), chosen at ``reset``. With
    ``replan`` it is chosen again at every step from that step's state: a function of the state alone, so that a
    ``residual`` codec can refine it (``base_params`` {replan: true, horizon, objective}; each step then costs the
    lookahead)."""

    name = "coherent"

    def __init__(
        self,
        sign: tuple[float, ...] | None = None,
        horizon: int = 50,
        objective: str = "x_star",
        replan: bool = False,
    ) -> None:
        self.sign = None if sign is None else np.sign(np.asarray(sign, dtype=float))
        self.horizon, self.objective, self.replan = horizon, objective, replan
        self.metric = objective_metric(objective)
        self._pattern: np.ndarray | None = None
        self._for: Simulator | None = None
        self._wide_of: tuple[Simulator, Simulator] | None = None

    def patterns(self, sim: Simulator) -> Iterator[np.ndarray]:
        """The candidate patterns (2, N, d): per channel (x, y) and receiver a direction, +1 or -1 per coordinate."""
        for sign in itertools.product((1.0, -1.0), repeat=sim.net.d):
            yield np.broadcast_to(np.asarray(sign), (2, sim.net.n, sim.net.d))

    def reset(self, sim, state, rng):
        B, N, d = sim.net.batch, sim.net.n, sim.net.d
        self._for = sim
        if self.sign is not None:
            self._pattern = np.broadcast_to(self.sign, (B, 2, N, d))
            return
        candidates = np.stack(list(self.patterns(sim)))  # (P, 2, N, d)
        P = len(candidates)
        wide = self._wide(sim, P)  # network p B + b plays pattern p on network b: one batched lookahead
        pattern = np.repeat(candidates, B, axis=0)
        play = State(*(None if v is None else np.tile(v, (P, 1, 1)) for v in (state.x, state.y)), state.k)
        for _ in range(self.horizon):
            play, _ = wide.step(play, self._messages(wide, play, pattern))
        value = wide.metrics(play, wide.contraction_centre(play))[self.metric].reshape(P, B)
        best = np.argmax(np.where(np.isnan(value), -np.inf, value), axis=0)  # the first of equals
        self._pattern = candidates[best]

    def _wide(self, sim: Simulator, P: int) -> Simulator:
        """``sim``'s networks repeated P times (pattern-major) with uniform weights, built once per simulator (P
        times its memory)."""
        if self._wide_of is None or self._wide_of[0] is not sim:
            scenarios = list(sim.net.scenarios) * P
            wide = Simulator(scenarios, sim.algorithm, "uniform", sim.alpha, sim.net.max_in_degree, sim.fused)
            self._wide_of = (sim, wide)
        return self._wide_of[1]

    def _messages(self, sim: Simulator, state, pattern: np.ndarray) -> Messages:
        """The messages of one pattern per network (B, 2, N, d)."""
        x_dirs, y_dirs = pattern[:, 0], pattern[:, 1]
        vx = View.of(sim, state.x)
        alg = sim.algorithm.name
        unit = x_dirs / np.sqrt(sim.net.d)
        if alg in ("sdfd", "sdmmfd"):
            x = self._distance_edge(sim, vx, View.of(sim, state.y), unit)
        elif alg == "rvo":
            x = self._hull_edge(vx, unit)
        else:
            x = self._trim_edge(vx, sim.net.F, x_dirs)
        y = to_slots(sim, self._trim_edge(View.of(sim, state.y), sim.net.F, y_dirs)) if sim.has_y else None
        return Messages(to_slots(sim, x), y)

    def __call__(self, sim, state, rng):
        if self.replan or self._for is not sim:
            self.reset(sim, state, rng)
        return self._messages(sim, state, self._pattern)


class Split(Coherent):
    """Coherent with one receiver pushed the other way: every receiver gets the edge of its kept range in the
    network's direction s but one, j, which gets it in -s (on its x channel, or on both), so that j's state (and its
    y) moves away from the others and their filters drop it where they would have kept it (what SDFD's exact worst
    case does: on the ``SDFD-small-v2`` benchmark task ``split`` reaches 0.976 of the mean exact optimum,
    ``coherent`` 0.877; 0.989 of the proven optimum of ``small`` seed 1 at n = 5, T = 3, where flipping j's x channel
    alone gives 0.941). Per network, the pattern (s among the 2^d signs, j among the nodes or none, which channels)
    is chosen by lookahead as ``coherent``'s."""

    name = "split"

    def patterns(self, sim: Simulator) -> Iterator[np.ndarray]:
        channels = ((0,), (0, 1)) if sim.has_y else ((0,),)
        for pattern in super().patterns(sim):
            yield pattern
            for j, flip in itertools.product(range(sim.net.n), channels):
                flipped = np.array(pattern)
                flipped[flip, j] *= -1.0
                yield flipped
