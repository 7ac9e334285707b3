"""Scenarios: a graph, a Byzantine set, local functions, F, the step size alpha, a horizon and the initial states.

Everything is drawn from one seed through independent child streams (graph, Byzantine set, functions), so changing
one ingredient's options never changes the others. Two named scenarios:

- ``paper``: the experiment of Section 6 (N = 40, d = 2, F = 2, the 11-robust construction with extra edges,
  the "Q-general" quadratics, alpha = 0.04, 300 steps, x_i[0] ~ U(-20, 20)^d, y_i[0] = x_i*).
- ``isotropic``: the same graph and sizes with nearly isotropic quadratics (kappa <= 1.2) and alpha = 0.8, chosen so
  that the theory's Type-II reduction property holds for every filter, CWTM (gamma = d) included.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from functools import cached_property

import numpy as np

from redgraf_env import graphs
from redgraf_env.errors import ConfigurationError
from redgraf_env.functions import Quadratics, isotropic_quadratics, paper_quadratics
from redgraf_env.geometry import min_enclosing_ball

GRAPHS = ("paper", "complete", "preferential", "preferential_directed", "circulant", "erdos_renyi")
FUNCTIONS = ("paper", "isotropic")


@dataclass(frozen=True)
class ScenarioSpec:
    """Recipe for a scenario; ``build(seed)`` draws an instance.

    graph: one of GRAPHS. ``graph_r`` is r for ``paper`` / ``preferential*`` and the half-degree k for ``circulant``;
    ``graph_p`` is the extra-edge probability of ``paper`` or the edge probability of ``erdos_renyi``.
    byzantine: explicit Byzantine node list, or None for the greedy F-local placement (at most ``max_byzantine``).
    """

    name: str = "paper"
    n: int = 40
    d: int = 2
    F: int = 2
    alpha: float = 0.04
    horizon: int = 300
    functions: str = "paper"
    graph: str = "paper"
    graph_r: int = 11
    graph_p: float = 0.4
    byzantine: tuple[int, ...] | None = None
    max_byzantine: int | None = None
    init_low: float = -20.0
    init_high: float = 20.0

    def __post_init__(self) -> None:
        if self.graph not in GRAPHS:
            raise ConfigurationError(f"unknown graph {self.graph!r}; choose one of {GRAPHS}")
        if self.functions not in FUNCTIONS:
            raise ConfigurationError(f"unknown function family {self.functions!r}; choose one of {FUNCTIONS}")
        if self.F < 1:
            raise ConfigurationError(f"F must be a positive integer (the F-local model), got {self.F}")
        if not self.alpha > 0:
            raise ConfigurationError(f"the step size alpha must be positive, got {self.alpha}")

    def _graph(self, rng: np.random.Generator) -> graphs.Graph:
        match self.graph:
            case "paper":
                return graphs.paper_graph(self.n, self.graph_r, rng, self.graph_p)
            case "complete":
                return graphs.complete_graph(self.n)
            case "preferential" | "preferential_directed":
                return graphs.preferential_attachment_graph(
                    self.n, self.graph_r, rng, directed=self.graph == "preferential_directed"
                )
            case "circulant":
                return graphs.circulant_graph(self.n, self.graph_r)
            case _:
                return graphs.erdos_renyi_graph(self.n, self.graph_p, rng)

    def build(self, seed: int) -> Scenario:
        graph_rng, byz_rng, fn_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3))
        graph = self._graph(graph_rng)
        if self.byzantine is None:
            byz = graphs.greedy_f_local(graph, self.F, byz_rng, self.max_byzantine)
        else:
            byz = np.zeros(self.n, dtype=bool)
            idx = np.asarray(self.byzantine, dtype=int)
            if idx.size and (idx.min() < 0 or idx.max() >= self.n):
                raise ConfigurationError(f"Byzantine nodes {list(self.byzantine)} are not all in 0..{self.n - 1}")
            byz[idx] = True
        graphs.check_f_local(graph, byz, self.F)
        make = paper_quadratics if self.functions == "paper" else isotropic_quadratics
        return Scenario(spec=self, seed=seed, graph=graph, byzantine=byz, functions=make(self.n, self.d, fn_rng))


SCENARIOS: dict[str, ScenarioSpec] = {
    "paper": ScenarioSpec(),
    "isotropic": ScenarioSpec(name="isotropic", functions="isotropic", alpha=0.8),
}


ROBUSTNESS_CHECKS = ("strict", "warn", "off")


def make_scenario(
    name: str = "paper",
    seed: int = 0,
    algorithm: str | None = None,
    robustness_check: str = "strict",
    robustness_time_limit: float = 60.0,
    **overrides,
) -> Scenario:
    """Build a named scenario, with any ScenarioSpec field overridden; optionally check it against an algorithm.

    With ``algorithm``, every regular node must have the in-degree the filter needs, and the graph the robustness the
    theory assumes (``redgraf_env.robustness.check_robustness``): certified too low is an error ("strict") or a
    warning ("warn"); "off" skips the robustness check.
    """
    if name not in SCENARIOS:
        raise ConfigurationError(f"unknown scenario {name!r}; named scenarios are {sorted(SCENARIOS)}")
    if robustness_check not in ROBUSTNESS_CHECKS:
        raise ConfigurationError(f"robustness_check must be one of {ROBUSTNESS_CHECKS}, got {robustness_check!r}")
    known = {f.name for f in fields(ScenarioSpec)}
    unknown = set(overrides) - known
    if unknown:
        raise ConfigurationError(f"unknown scenario options {sorted(unknown)}; valid ones are {sorted(known)}")
    scenario = replace(SCENARIOS[name], **overrides).build(seed)
    if algorithm is not None:
        from redgraf_env.algorithms import get_algorithm
        from redgraf_env.robustness import check_robustness

        get_algorithm(algorithm).check(scenario)
        if robustness_check != "off":
            check_robustness(
                scenario.graph,
                algorithm,
                scenario.d,
                scenario.F,
                robustness_time_limit,
                strict=robustness_check == "strict",
            )
    return scenario


@dataclass(frozen=True, eq=False)
class Scenario:
    """One problem instance. ``byzantine`` is a boolean mask over the N nodes; the rest are regular (V_R)."""

    spec: ScenarioSpec
    seed: int
    graph: graphs.Graph
    byzantine: np.ndarray
    functions: Quadratics

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def n(self) -> int:
        return self.graph.n

    @property
    def d(self) -> int:
        return self.functions.d

    @property
    def F(self) -> int:
        return self.spec.F

    @property
    def alpha(self) -> float:
        return self.spec.alpha

    @property
    def horizon(self) -> int:
        return self.spec.horizon

    @property
    def regular(self) -> np.ndarray:
        return ~self.byzantine

    @cached_property
    def local_minimisers(self) -> np.ndarray:
        return self.functions.local_minimisers

    @cached_property
    def x_star(self) -> np.ndarray:
        """Minimiser of the regular agents' average function (problem 'prob: regular node')."""
        return self.functions.minimiser(self.regular)

    @cached_property
    def f_star(self) -> float:
        return float(self.functions.average_value(self.x_star, self.regular))

    @cached_property
    def min_enclosing_ball(self) -> tuple[np.ndarray, float]:
        """(c*, r*): the minimum enclosing ball of the regular local minimisers."""
        return min_enclosing_ball(self.local_minimisers[self.regular])

    @property
    def c_star(self) -> np.ndarray:
        return self.min_enclosing_ball[0]

    @property
    def r_star(self) -> float:
        return self.min_enclosing_ball[1]

    @cached_property
    def min_local(self) -> dict[str, float]:
        """The paper's reference lines: min_i ||x_i* - x*|| and min_i f(x_i*) - f* over regular i."""
        xs = self.local_minimisers[self.regular]
        return {
            "dist": float(np.linalg.norm(xs - self.x_star, axis=1).min()),
            "gap": float((self.functions.average_value(xs, self.regular) - self.f_star).min()),
        }

    def with_alpha(self, alpha: float) -> Scenario:
        """The same instance (graph, functions, Byzantine set) with another step size."""
        return Scenario(replace(self.spec, alpha=alpha), self.seed, self.graph, self.byzantine, self.functions)
