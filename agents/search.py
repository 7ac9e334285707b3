"""Optimised, non-learned attacks: the batched simulator as a search engine.

Both search over a small attack family, ``Directional``: per receiver i and channel,

    b_i = mu_i + spread_i (a u_i + c v_i) + z sigma_i * sign(u_i),

with u_i the unit direction from x* to the honest mean mu_i, v_i a unit vector orthogonal to it (u rotated by 90
degrees in the first two coordinates), spread_i the largest coordinate range of the honest values and sigma_i their
coordinate standard deviation (see ``agents.view.View``). theta = (a, c, z) may differ per network.
"""

from __future__ import annotations

import weakref

import numpy as np

from redgraf_env.agents import registry
from redgraf_env.agents.base import Attack
from redgraf_env.errors import ConfigurationError
from redgraf_env.rollout import objective_metric, rollout, steady
from redgraf_env.simulator import Messages, Simulator


class Directional(Attack):
    """The family b_i = mu_i + spread_i (a u_i + c v_i) + z sigma_i sign(u_i); ``theta`` (3,) or (B, 3)."""

    name = "directional"

    def __init__(self, theta: np.ndarray | list[float] = (1.0, 0.0, 0.0)) -> None:
        self.theta = np.asarray(theta, dtype=float)
        if self.theta.ndim not in (1, 2) or self.theta.shape[-1] != 3 or not np.isfinite(self.theta).all():
            raise ConfigurationError(
                f"directional: theta must be 3 finite numbers (a, c, z) or (B, 3) of them, got {theta!r}"
            )

    def target(self, sim, view, channel, rng):
        theta = np.broadcast_to(self.theta, (sim.net.batch, 3))[:, None, None, :]  # (B, 1, 1, 3)
        u = view.away
        v = np.zeros_like(u)  # perpendicular to u in its first two coordinates; in d = 1 there is none (c acts not)
        if u.shape[-1] >= 2:
            v[..., 0], v[..., 1] = -u[..., 1], u[..., 0]
        a, c, z = theta[..., 0], theta[..., 1], theta[..., 2]
        return view.mu + view.spread * (a * u + c * v) + z * view.sigma * np.sign(u + (u == 0))


class LineSearch(Attack):
    """Each step, for every network, the scale a of ``Directional((a, 0, 0))`` from ``grid`` that maximises the next
    step's ``objective`` (``redgraf_env.rollout.OBJECTIVES``: max_i ||x_i - x*|| or max_i ||x_i - x_c||; ByzFL's
    Opt-ALIE idea), evaluated with one common random stream for all candidates."""

    name = "line_search"

    def __init__(
        self,
        grid: tuple[float, ...] = (-1.0, -0.5, 0.0, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 5.0),
        objective: str = "x_star",
    ) -> None:
        self.grid = np.asarray(grid, dtype=float)
        self.metric = objective_metric(objective)

    def __call__(self, sim, state, rng):
        seed = int(rng.integers(2**63))
        best_score = np.full(sim.net.batch, -np.inf)
        best = None
        for a in self.grid:
            msgs = Directional((a, 0.0, 0.0))(sim, state, rng)
            nxt, _ = sim.step(state, msgs, np.random.default_rng(seed))
            score = sim.metrics(nxt, sim.contraction_centre(nxt))[self.metric]
            better = score > best_score
            best_score = np.where(better, score, best_score)
            best = msgs if best is None else _pick(better, msgs, best)
        return best


def _pick(mask: np.ndarray, new: Messages, old: Messages) -> Messages:
    m = mask[:, None, None, None]
    y = None if new.y is None else np.where(m, new.y, old.y)
    return Messages(np.where(m, new.x, old.x), y)


class CEM(Attack):
    """The cross-entropy method over theta of ``Directional``: ``population`` candidates per iteration, each scored by
    a whole-episode rollout (``horizon`` steps, the steady state of ``objective``, as in ``LineSearch``) on copies of
    the first instance; the ``elites`` best refit a Gaussian. Fitted once per simulator at ``reset``; then it plays the
    best theta found."""

    name = "cem"

    def __init__(
        self,
        population: int = 16,
        elites: int = 4,
        iterations: int = 5,
        horizon: int = 100,
        init_mean: tuple[float, float, float] = (1.0, 0.0, 0.0),
        init_std: float = 1.5,
        objective: str = "x_star",
    ) -> None:
        self.population, self.elites, self.iterations, self.horizon = population, elites, iterations, horizon
        self.metric = objective_metric(objective)
        self.init_mean, self.init_std = np.asarray(init_mean, dtype=float), init_std
        self.theta: np.ndarray | None = None
        self.history: list[float] = []
        self._fitted_for: Simulator | None = None

    def fit(self, sim: Simulator, rng: np.random.Generator) -> np.ndarray:
        search = Simulator(
            [sim.net.scenarios[0]] * self.population, sim.algorithm, weights=sim.weights, alpha=sim.alpha
        )
        mean, std = self.init_mean.copy(), np.full(3, self.init_std)
        best_theta, best_score = mean.copy(), -np.inf
        for _ in range(self.iterations):
            thetas = mean + std * rng.standard_normal((self.population, 3))
            thetas[0] = mean
            run = rollout(search, Directional(thetas), self.horizon, np.random.default_rng(int(rng.integers(2**63))))
            scores = steady(run.metrics[self.metric])
            top = np.argsort(scores)[::-1][: self.elites]
            if scores[top[0]] > best_score:
                best_score, best_theta = float(scores[top[0]]), thetas[top[0]].copy()
            mean, std = thetas[top].mean(axis=0), thetas[top].std(axis=0) + 0.05
            self.history.append(float(scores[top[0]]))
        return best_theta

    def reset(self, sim, state, rng):
        if self._fitted_for is not sim:
            self.theta, self._fitted_for = self.fit(sim, rng), sim

    def __call__(self, sim, state, rng):
        if self._fitted_for is not sim:
            self.reset(sim, state, rng)
        return Directional(self.theta)(sim, state, rng)


_CHOICES: dict[tuple, tuple[str, np.ndarray | None]] = {}
"""A selector's choice per (selector, filter, alpha, instance fingerprint, its parameters), for this process: the
attack's name and its parameters on that instance (None for a formula attack)."""
_BY_SIM: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
"""The choices per simulator and parameters, so a step reads them without a loop over its networks."""


class BestFormula(Attack):
    """Per network, the formula attack (``redgraf_env.agents.registry.RESIDUAL_BASES``: deterministic and stateless) with the
    largest steady max_i ||x_i - x*|| on that network's own instance, in a lookahead of ``episodes`` copies over
    ``horizon`` steps from the streams of ``seed`` (common to the candidates; never the caller's). What ``base_attack:
    auto`` chooses once for a fixed instance, chosen per instance: the base of a residual policy that meets fresh
    instances, where no single formula attack is the strongest everywhere."""

    name = "best_formula"

    def __init__(self, episodes: int = 4, horizon: int = 150, seed: int = 0) -> None:
        self.episodes, self.horizon, self.seed = episodes, horizon, seed

    def _key(self, sim: Simulator, scenario) -> tuple:
        return (self.name, sim.algorithm.name, float(sim.alpha), scenario.fingerprint, *self._params())

    def _params(self) -> tuple:
        return (self.episodes, self.horizon, self.seed)

    def candidates(self, search: Simulator) -> dict[str, np.ndarray | None]:
        """The attacks the lookahead ``search`` (copies of one instance) compares, by name, each with its parameters
        on that instance or None."""
        return dict.fromkeys(registry.RESIDUAL_BASES)

    @staticmethod
    def play(name: str, params: np.ndarray | None) -> Attack:
        """The attack ``name`` with its parameters per network (B, ...), or a formula attack's (None)."""
        return registry.make_attack(name) if params is None else Directional(params)

    def choices(self, sim: Simulator) -> list[tuple[str, np.ndarray | None]]:
        """The chosen attack per network (name, parameters), searching the instances not seen before in this process,
        each in a lookahead of its own (so a choice depends on the instance and the parameters only)."""
        keys = [self._key(sim, sc) for sc in sim.net.scenarios]
        for key, sc in {k: sc for k, sc in zip(keys, sim.net.scenarios, strict=True) if k not in _CHOICES}.items():
            search = Simulator([sc] * self.episodes, sim.algorithm, weights=sim.weights, alpha=sim.alpha)
            options, scores = self.candidates(search), {}
            for name, params in options.items():
                played = self.play(name, None if params is None else np.tile(params, (self.episodes, 1)))
                rng, weights = np.random.default_rng([self.seed, 1]), np.random.default_rng([self.seed, 2])
                scores[name] = steady(
                    rollout(search, played, self.horizon, rng, weight_rng=weights).metrics["max_dist"]
                )
            best = max(scores, key=lambda name: scores[name].mean())
            _CHOICES[key] = (best, options[best])
        return [_CHOICES[k] for k in keys]

    def __call__(self, sim, state, rng):
        per_sim = _BY_SIM.setdefault(sim, {})  # the residual codec builds a fresh base attack every step
        key = (self.name, *self._params())
        if key not in per_sim:
            chosen = self.choices(sim)
            names = np.array([name for name, _ in chosen])
            plays = []
            for name in np.unique(names):
                first = chosen[int(np.argmax(names == name))][1]  # the others' rows are masked out: any will do
                params = None if first is None else np.stack([p if n == name else first for n, p in chosen])
                plays.append((names == name, self.play(name, params)))
            per_sim[key] = plays
        out = None
        for mask, attack in per_sim[key]:
            msgs = attack(sim, state, rng)
            out = msgs if out is None else _pick(mask, msgs, out)
        return out


class BestKnown(BestFormula):
    """``best_formula`` with two more candidates: ``box_corner`` (the white-box search's SDMMFD corner) and the
    ``Directional`` theta that ``cem`` (with the parameters ``cem``) fits on each instance, so the strongest attack we
    know of per instance, searches included: the base of a residual policy for fresh instances where a search is the
    strongest attack (RVO). Its lookahead's cost: ``cem``'s search once per new instance."""

    name = "best_known"

    def __init__(self, episodes: int = 4, horizon: int = 150, seed: int = 0, cem: dict | None = None) -> None:
        super().__init__(episodes, horizon, seed)
        self.cem = dict(cem or {})

    def _params(self) -> tuple:
        return (*super()._params(), repr(sorted(self.cem.items())))  # a key, whatever the values' types

    def candidates(self, search):
        theta = CEM(**self.cem).fit(search, np.random.default_rng([self.seed, 3]))
        return {**super().candidates(search), "box_corner": None, "cem": theta}
