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
P2P libraries (sign flip, Gaussian, isolation / zero-sum, stealth just inside the trimming range)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.stats import norm

from redgraf_env.agents.base import Attack
from redgraf_env.scenario import Scenario
from redgraf_env.simulator import Messages, Simulator, State, random_messages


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
