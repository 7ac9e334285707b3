"""Optimised, non-learned attacks: the batched simulator as a search engine.

Both search over a small attack family, ``Directional``: per receiver i and channel,

    b_i = mu_i + spread_i (a u_i + c v_i) + z sigma_i * sign(u_i),

with u_i the unit direction from x* to the honest mean mu_i, v_i a unit vector orthogonal to it (u rotated by 90
degrees in the first two coordinates), spread_i the largest coordinate range of the honest values and sigma_i their
coordinate standard deviation (see ``agents.attacks.View``). theta = (a, c, z) may differ per network.
"""

from __future__ import annotations

import weakref

import numpy as np
from redgraf_env.agents.attacks import Attack

from redgraf_env.rollout import rollout, steady
from redgraf_env.simulator import Messages, Simulator


class Directional(Attack):
    """The family b_i = mu_i + spread_i (a u_i + c v_i) + z sigma_i sign(u_i); ``theta`` (3,) or (B, 3)."""

    name = "directional"

    def __init__(self, theta: np.ndarray | list[float] = (1.0, 0.0, 0.0)) -> None:
        self.theta = np.asarray(theta, dtype=float)

    def target(self, sim, view, channel, rng):
        theta = np.broadcast_to(self.theta, (sim.net.batch, 3))[:, None, None, :]  # (B, 1, 1, 3)
        u = view.away
        v = np.zeros_like(u)
        v[..., 0], v[..., 1] = -u[..., 1], u[..., 0]
        a, c, z = theta[..., 0], theta[..., 1], theta[..., 2]
        return view.mu + view.spread * (a * u + c * v) + z * view.sigma * np.sign(u + (u == 0))


class LineSearch(Attack):
    """Each step, for every network, the scale a of ``Directional((a, 0, 0))`` from ``grid`` that maximises the next
    step's max_i ||x_i - x*|| (ByzFL's Opt-ALIE idea), evaluated with one common random stream for all candidates."""

    name = "line_search"

    def __init__(self, grid: tuple[float, ...] = (-1.0, -0.5, 0.0, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 5.0)) -> None:
        self.grid = np.asarray(grid, dtype=float)

    def __call__(self, sim, state, rng):
        seed = int(rng.integers(2**63))
        best_score = np.full(sim.net.batch, -np.inf)
        best = None
        for a in self.grid:
            msgs = Directional((a, 0.0, 0.0))(sim, state, rng)
            nxt, _ = sim.step(state, msgs, np.random.default_rng(seed))
            score = sim.metrics(nxt, sim.contraction_centre(nxt))["max_dist"]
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
    a whole-episode rollout (``horizon`` steps, steady-state max_i ||x_i - x*||) on copies of the first instance; the
    ``elites`` best refit a Gaussian. Fitted once per simulator at ``reset``; then it plays the best theta found."""

    name = "cem"

    def __init__(
        self,
        population: int = 16,
        elites: int = 4,
        iterations: int = 5,
        horizon: int = 100,
        init_mean: tuple[float, float, float] = (1.0, 0.0, 0.0),
        init_std: float = 1.5,
    ) -> None:
        self.population, self.elites, self.iterations, self.horizon = population, elites, iterations, horizon
        self.init_mean, self.init_std = np.asarray(init_mean, dtype=float), init_std
        self.theta: np.ndarray | None = None
        self.history: list[float] = []
        self._fitted_for: Simulator | None = None

    def fit(self, sim: Simulator, rng: np.random.Generator) -> np.ndarray:
        theta, history = self.fit_each(sim, [sim.net.scenarios[0]], rng)
        self.history.extend(float(h[0]) for h in history)
        return theta[0]

    def fit_each(self, sim: Simulator, scenarios: list, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """One search per scenario, all in one batched rollout per iteration (``population`` copies of each, on
        ``sim``'s filter, weights and alpha): the best theta of each (n, 3) and its best score per iteration (iterations,
        n)."""
        n, pop = len(scenarios), self.population
        copies = [sc for sc in scenarios for _ in range(pop)]
        search = Simulator(copies, sim.algorithm, weights=sim.weights, alpha=sim.alpha)
        mean, std = np.tile(self.init_mean, (n, 1)), np.full((n, 3), self.init_std)
        best_theta, best_score, history = mean.copy(), np.full(n, -np.inf), []
        each = np.arange(n)[:, None]
        for _ in range(self.iterations):
            thetas = mean[:, None] + std[:, None] * rng.standard_normal((n, pop, 3))
            thetas[:, 0] = mean
            run = rollout(
                search,
                Directional(thetas.reshape(-1, 3)),
                self.horizon,
                np.random.default_rng(int(rng.integers(2**63))),
            )
            scores = steady(run.metrics["max_dist"]).reshape(n, pop)
            top = np.argsort(scores, axis=1)[:, ::-1][:, : self.elites]
            lead = scores[each[:, 0], top[:, 0]]
            better = lead > best_score
            best_score = np.where(better, lead, best_score)
            best_theta = np.where(better[:, None], thetas[each[:, 0], top[:, 0]], best_theta)
            elite = thetas[each, top]  # (n, elites, 3)
            mean, std = elite.mean(axis=1), elite.std(axis=1) + 0.05
            history.append(lead)
        return best_theta, np.array(history)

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
    """Per network, the formula attack (``redgraf_env.game.RESIDUAL_BASES``: deterministic and stateless) with the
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

    def candidates(self, sim: Simulator, scenarios: list) -> dict[str, np.ndarray | None]:
        """The attacks the lookahead compares, by name, each with its parameters per scenario (n, ...) or None."""
        from redgraf_env.game import RESIDUAL_BASES

        return dict.fromkeys(RESIDUAL_BASES)

    @staticmethod
    def play(name: str, params: np.ndarray | None) -> Attack:
        """The attack ``name`` with its parameters per network (B, ...), or a formula attack's (None)."""
        from redgraf_env.agents import make_attack

        return make_attack(name) if params is None else Directional(params)

    def choices(self, sim: Simulator) -> list[tuple[str, np.ndarray | None]]:
        """The chosen attack per network (name, parameters), searching the instances not seen before in this process."""
        keys = [self._key(sim, sc) for sc in sim.net.scenarios]
        new = list({k: sc for k, sc in zip(keys, sim.net.scenarios, strict=True) if k not in _CHOICES}.items())
        if new:
            options = self.candidates(sim, [sc for _, sc in new])
            copies = [sc for _, sc in new for _ in range(self.episodes)]
            search = Simulator(copies, sim.algorithm, weights=sim.weights, alpha=sim.alpha)
            scores = []
            for name, params in options.items():
                each = None if params is None else np.repeat(params, self.episodes, axis=0)
                rng, weights = np.random.default_rng([self.seed, 1]), np.random.default_rng([self.seed, 2])
                run = rollout(search, self.play(name, each), self.horizon, rng, weight_rng=weights)
                scores.append(steady(run.metrics["max_dist"]).reshape(len(new), self.episodes).mean(axis=1))
            names = list(options)
            for j, ((key, _), i) in enumerate(zip(new, np.argmax(np.stack(scores), axis=0), strict=True)):
                params = options[names[i]]
                _CHOICES[key] = (names[i], None if params is None else params[j])
        return [_CHOICES[k] for k in keys]

    def __call__(self, sim, state, rng):
        per_sim = _BY_SIM.setdefault(sim, {})  # the residual codec builds a fresh base attack every step
        key = (self.name, *self._params())
        if key not in per_sim:
            chosen = self.choices(sim)
            names = np.array([name for name, _ in chosen])
            plays = []
            for name in np.unique(names):
                given = [params for n, params in chosen if n == name]
                fill = None if given[0] is None else np.zeros_like(given[0])
                params = None if fill is None else np.stack([p if n == name else fill for n, p in chosen])
                plays.append((names == name, self.play(name, params)))
            per_sim[key] = plays
        out = None
        for mask, attack in per_sim[key]:
            msgs = attack(sim, state, rng)
            out = msgs if out is None else _pick(mask, msgs, out)
        return out


class BestKnown(BestFormula):
    """``best_formula`` with two more candidates: ``box_corner`` (the white-box search's SDMMFD corner) and the
    ``Directional`` theta that ``cem`` (its ``cem`` parameters) fits on each instance, so the strongest attack we know
    of per instance, searches included; the base of a residual policy for fresh instances where a search is the
    strongest attack (RVO). The lookahead's cost: ``cem``'s search once per new instance."""

    name = "best_known"

    def __init__(self, episodes: int = 4, horizon: int = 150, seed: int = 0, cem: dict | None = None) -> None:
        super().__init__(episodes, horizon, seed)
        self.cem = dict(cem or {})

    def _params(self) -> tuple:
        return (*super()._params(), tuple(sorted(self.cem.items())))

    def candidates(self, sim, scenarios):
        theta, _ = CEM(**self.cem).fit_each(sim, scenarios, np.random.default_rng([self.seed, 3]))
        return {**super().candidates(sim, scenarios), "box_corner": None, "cem": theta}
