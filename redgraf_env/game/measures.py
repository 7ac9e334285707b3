"""Quantities of a state: the distances, the reward and the infos, each computed at most once."""

from __future__ import annotations

import numpy as np

from redgraf_env.game.instances import Instances
from redgraf_env.game.options import EnvOptions
from redgraf_env.kernel_cache import njit
from redgraf_env.simulator import (
    State,
    regular_max_dist,
)


@njit(cache=True)
def _state_measures(
    x: np.ndarray, x_star: np.ndarray, x_c: np.ndarray, regular: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One pass over the regular states: ||x_i - x*|| (B, N; 0 on Byzantine rows), sum_i x_i (B, d) and
    max_i ||x_i - x_c|| (B,)."""
    B, N, d = x.shape
    node, total, far = np.zeros((B, N)), np.zeros((B, d)), np.full(B, -np.inf)
    for b in range(B):
        for i in range(N):
            if regular[b, i]:
                s = t = 0.0
                for c in range(d):
                    v = x[b, i, c]
                    total[b, c] += v
                    s += (v - x_star[b, c]) ** 2
                    t += (v - x_c[b, c]) ** 2
                node[b, i] = np.sqrt(s)
                far[b] = max(far[b], np.sqrt(t))
    return node, total, far


class Measures:
    """Quantities of one state, each computed at most once (the reward and the infos share them)."""

    def __init__(self, options: EnvOptions, inst: Instances, state: State) -> None:
        self.options, self.inst, self.state, self.net = options, inst, state, inst.sim.net
        self._cache: dict[str, np.ndarray] = {}

    def _get(self, key: str, make) -> np.ndarray:
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    def _pass(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        net = self.net
        return self._get("pass", lambda: _state_measures(self.state.x, net.x_star, self.x_c(), net.regular))

    def node_dist(self) -> np.ndarray:  # (B, N) ||x_i - x*||, 0 on Byzantine rows
        return self._pass()[0]

    def xbar(self) -> np.ndarray:
        return self._get("xbar", lambda: self._pass()[1] / self.n_reg())

    def n_reg(self) -> np.ndarray:
        return self._get("n_reg", lambda: self.net.regular.sum(1)[:, None])

    def x_c(self) -> np.ndarray:
        return self._get("x_c", lambda: self.inst.sim.contraction_centre(self.state))

    def r_c(self) -> np.ndarray:
        """max_R ||x_c - x_i*||: r* when x_c = c*, else measured."""
        if not self.inst.sim.has_y:
            return self.inst.r_star
        return self._get("r_c", lambda: regular_max_dist(self.net.local_minimisers, self.x_c(), self.net.regular))

    def metric(self, key: str) -> np.ndarray:
        net, sim = self.net, self.inst.sim
        match key:
            case "dist":
                return self._get(key, lambda: np.sqrt(np.square(self.xbar() - net.x_star).sum(-1)))
            case "gap":
                return self._get(key, lambda: net.average_value(self.xbar()) - net.f_star)
            case "max_dist":
                return self._get(key, lambda: self.node_dist().max(axis=1))
            case "max_dist_xc":
                return self._pass()[2]
            case "ratio_R":
                return self._get(key, lambda: self.metric("max_dist_xc") / (self.inst.radius_factor * self.r_c()))
            case "diameter":
                return self._get(key, lambda: sim.metrics(self.state, self.x_c())["diameter"])
        raise KeyError(key)

    def reward_quantity(self) -> np.ndarray:
        kind, r_star = self.options.reward, self.inst.r_star
        if kind == "gap":
            return self.metric("gap")
        if kind == "centroid":
            return self.metric("dist") / r_star
        if kind == "max":
            return self.metric("max_dist") / r_star
        if kind == "max_xc":
            return self.metric("max_dist_xc") / r_star
        return self.node_dist().sum(axis=1) / self.n_reg()[:, 0] / r_star
