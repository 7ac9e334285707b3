"""Scenarios: a graph, a Byzantine set, local functions, F, the step size alpha and the initial states.

Everything is drawn from one seed through independent child streams (graph, Byzantine set, functions), so changing
one ingredient's options never changes the others. The named scenarios:

- ``paper``: the experiment of Section 6 (N = 40, d = 2, F = 2, the 11-robust construction with extra edges,
  the "Q-general" quadratics, alpha = 0.04, 300 steps, x_i[0] ~ U(-20, 20)^d, y_i[0] = x_i*).
- ``isotropic``: the same graph and sizes with nearly isotropic quadratics (kappa <= 1.2) and alpha = 0.8, chosen so
  that the theory's Type-II reduction property holds for every filter, CWTM (gamma = d) included; no attack can
  move the states there (the step pulls each node to its own x_i*), so it checks the theory, not the attacks.
- ``tight``: chosen from ``redgraf frontier`` (docs/stress_science.md): the same graph, eigenvalues of Q_i in
  [1, TIGHT_KAPPA] and alpha = TIGHT_FRACTION / L~, where R* applies to SDFD, SDMMFD and RVO and the strongest attack
  moves the states well beyond the attack-free floor.

Bottleneck topologies (the paper's functions and step size; ``redgraf graph`` certifies their robustness, and every
command refuses them for a filter whose graph condition fails unless ``--allow-weak-graph``):

- ``ring``: the circulant ring, each node linked to the 2 nearest on each side, F = 1.
- ``torus``: the 6 x 6 torus grid with Moore neighbourhoods (8 neighbours), F = 2.
- ``two_cliques``: two 20-cliques joined by 2 edges, F = 2, the Byzantine set placed greedily.
- ``dumbbell``: two 19-cliques that talk only through 2 bridge nodes, which are the Byzantine ones: the regular graph
  is disconnected, so no filter can reach consensus.

Learning tasks (``redgraf_env.datasets``: each node's loss over its shard of a data set bundled with scikit-learn; the
paper's graph, alpha = 1/L~, lam = 0.3, iid shards unless ``heterogeneity`` is set, x_i[0] ~ U(-1, 1)^d):

- ``logistic-cancer``: logistic regression on breast cancer (d = 31: 30 features and a bias).
- ``logistic-digits``: logistic regression of "digit >= 5" on digits (d = 65: 64 pixels and a bias).
- ``least_squares-diabetes``: ridge regression on diabetes (d = 11), quadratics (the fused fast path).

Their d is the model's size, and the conditions of RVO ((d+1)F+1 values) and SDMMFD ((2d+1)F+1-robust) grow with it:
on this graph (11-robust) both run at ``d=2`` (the first principal component of the features and the bias); RVO's
exact safe point beyond d = 2 is an LP over every subset (about 30 s a step here).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, fields, replace
from functools import cached_property

import numpy as np

from redgraf_env import datasets, graphs
from redgraf_env.errors import ConfigurationError
from redgraf_env.functions import (
    ISOTROPIC_KAPPA,
    LocalFunctions,
    average_value,
    isotropic_quadratics,
    paper_quadratics,
)
from redgraf_env.geometry import min_enclosing_ball

FROM_DATA = "data"
"""The ``graph`` and ``functions`` of a spec whose instance was given as data (``redgraf_env.instance``), not drawn."""
GRAPHS = (
    "paper",
    "complete",
    "preferential",
    "preferential_directed",
    "circulant",
    "erdos_renyi",
    "torus",
    "two_cliques",
    "dumbbell",
    FROM_DATA,
)
FUNCTIONS = ("paper", "isotropic", "logistic", "least_squares", FROM_DATA)
LEARNING = ("logistic", "least_squares")
"""The function families over a data set's shards (``redgraf_env.datasets``)."""


@dataclass(frozen=True)
class ScenarioSpec:
    """Recipe for a scenario; ``build(seed)`` draws an instance.

    graph: one of GRAPHS. ``graph_r`` is r for ``paper`` / ``preferential*``, the half-degree k for ``circulant``, the
    Chebyshev radius for ``torus``, the number of bridge edges for ``two_cliques`` and of bridge nodes for ``dumbbell``;
    ``graph_p`` is the extra-edge probability of ``paper`` or the edge probability of ``erdos_renyi``.
    byzantine: explicit Byzantine node list, or None for the greedy F-local placement (at most ``max_byzantine``).
    kappa: the ``isotropic`` family's conditioning, eigenvalues of Q_i drawn in [1, kappa].
    alpha_fraction: when set, the step size is alpha = alpha_fraction / L~ (L~ of the drawn regular functions; the
    theory's domain is alpha_fraction <= 1) and ``alpha`` is ignored.
    dataset, reg, heterogeneity: the learning families' data set, L2 regulariser lam (= mu_i) and label skew of the
    shards in [0, 1] (``redgraf_env.datasets``); d - 1 is the number of principal components of the features used.
    """

    name: str = "paper"
    n: int = 40
    d: int = 2
    F: int = 2
    alpha: float = 0.04
    functions: str = "paper"
    graph: str = "paper"
    graph_r: int = 11
    graph_p: float = 0.4
    byzantine: tuple[int, ...] | None = None
    max_byzantine: int | None = None
    init_low: float = -20.0
    init_high: float = 20.0
    kappa: float = ISOTROPIC_KAPPA
    alpha_fraction: float | None = None
    dataset: str = "breast_cancer"
    reg: float = 0.3
    heterogeneity: float = 0.0

    def __post_init__(self) -> None:
        if self.graph not in GRAPHS:
            raise ConfigurationError(f"unknown graph {self.graph!r}; choose one of {GRAPHS}")
        if self.functions not in FUNCTIONS:
            raise ConfigurationError(f"unknown function family {self.functions!r}; choose one of {FUNCTIONS}")
        if self.F < 1:
            raise ConfigurationError(f"F must be a positive integer (the F-local model), got {self.F}")
        if self.d < 1 or self.n < 2:
            raise ConfigurationError(
                f"a scenario needs d >= 1 dimensions and n >= 2 nodes, got d = {self.d}, n = {self.n}"
            )
        if not self.init_low < self.init_high:
            raise ConfigurationError(
                f"initial states are drawn from U(init_low, init_high): need init_low < init_high, got "
                f"{self.init_low} and {self.init_high}"
            )
        if not self.alpha > 0:
            raise ConfigurationError(f"the step size alpha must be positive, got {self.alpha}")
        if self.kappa != ISOTROPIC_KAPPA and self.functions != "isotropic":
            raise ConfigurationError(f"kappa sets the conditioning of functions='isotropic', not {self.functions!r}")
        defaults = ScenarioSpec.__dataclass_fields__
        data_options = [k for k in ("dataset", "reg", "heterogeneity") if getattr(self, k) != defaults[k].default]
        if data_options and self.functions not in LEARNING:
            raise ConfigurationError(
                f"{data_options} set the learning families' data ({LEARNING}), not functions={self.functions!r}"
            )
        if self.alpha_fraction is not None and not self.alpha_fraction > 0:
            raise ConfigurationError(
                f"alpha_fraction (alpha = fraction / L~) must be positive, got {self.alpha_fraction}"
            )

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
            case "torus":
                return graphs.torus_graph(self.n, self.graph_r)
            case "two_cliques":
                return graphs.two_cliques_graph(self.n, self.graph_r)
            case "dumbbell":
                return graphs.dumbbell_graph(self.n, self.graph_r)
            case _:
                return graphs.erdos_renyi_graph(self.n, self.graph_p, rng)

    def _functions(self, rng: np.random.Generator) -> LocalFunctions:
        match self.functions:
            case "paper":
                return paper_quadratics(self.n, self.d, rng)
            case "isotropic":
                return isotropic_quadratics(self.n, self.d, rng, self.kappa)
            case "logistic":
                return datasets.logistic_functions(self.dataset, self.n, self.d, self.reg, self.heterogeneity, rng)
            case _:
                return datasets.least_squares_functions(self.dataset, self.n, self.d, self.reg, self.heterogeneity, rng)

    def build(self, seed: int) -> Scenario:
        if FROM_DATA in (self.graph, self.functions):
            raise ConfigurationError(
                f"scenario {self.name!r} was given as data (an instance file or arrays), so there is no recipe to draw "
                "it again from a seed; load it with redgraf_env.instance.load_instance (fresh_instances needs a "
                "named scenario)"
            )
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
        functions = self._functions(fn_rng)
        spec = self
        if self.alpha_fraction is not None:
            spec = replace(self, alpha=self.alpha_fraction / float(functions.L[~byz].max()))
        return Scenario(spec=spec, seed=seed, graph=graph, byzantine=byz, functions=functions)


TIGHT_KAPPA = 1.5
TIGHT_FRACTION = 0.07
"""The ``tight`` scenario's conditioning and step size as a fraction of 1/L~ (chosen from ``redgraf frontier``)."""
SMALL_FRACTION = 0.3
"""The ``small`` scenario's step size as a fraction of 1/L~ (its options: ``n``, ``d``, ``F``, ``kappa``,
``alpha_fraction``; on the complete graph K_n the greedy F-local placement puts exactly F Byzantine nodes)."""

SCENARIOS: dict[str, ScenarioSpec] = {
    "paper": ScenarioSpec(),
    "isotropic": ScenarioSpec(name="isotropic", functions="isotropic", alpha=0.8),
    "tight": ScenarioSpec(name="tight", functions="isotropic", kappa=TIGHT_KAPPA, alpha_fraction=TIGHT_FRACTION),
    # small networks for the exact worst case (redgraf_env.worstcase): K_n, F Byzantine nodes, 1-D quadratics
    "small": ScenarioSpec(
        name="small",
        n=8,
        d=1,
        F=1,
        functions="isotropic",
        graph="complete",
        kappa=TIGHT_KAPPA,
        alpha_fraction=SMALL_FRACTION,
        init_low=-3.0,
        init_high=3.0,
    ),
    # bottleneck topologies, the paper's functions and step: where the filters' graph conditions fail
    "ring": ScenarioSpec(name="ring", graph="circulant", graph_r=2, F=1),
    "torus": ScenarioSpec(name="torus", n=36, graph="torus", graph_r=1),
    "two_cliques": ScenarioSpec(name="two_cliques", graph="two_cliques", graph_r=2),
    "dumbbell": ScenarioSpec(name="dumbbell", graph="dumbbell", graph_r=2, byzantine=(38, 39)),
    # learning tasks on the paper's graph: a model with every feature plus a bias, alpha = 1/L~, x[0] ~ U(-1, 1)^d
    **{
        name: ScenarioSpec(
            name=name, functions=family, dataset=data, d=d, alpha_fraction=1.0, init_low=-1.0, init_high=1.0
        )
        for name, family, data, d in (
            ("logistic-cancer", "logistic", "breast_cancer", 31),
            ("logistic-digits", "logistic", "digits", 65),
            ("least_squares-diabetes", "least_squares", "diabetes", 11),
        )
    },
}


def make_scenario(name: str | ScenarioSpec = "paper", seed: int = 0, **overrides) -> Scenario:
    """Build a named scenario (``SCENARIOS``) or a ``ScenarioSpec`` of your own, with any ScenarioSpec field
    overridden, drawn from ``seed``. Checking it against a filter is a layer above
    (``redgraf_env.instance.resolve_scenario``, ``redgraf_env.checks.check_setup``)."""
    spec = get_scenario(name)
    known = {f.name for f in fields(ScenarioSpec)}
    unknown = set(overrides) - known
    if unknown:
        raise ConfigurationError(f"unknown scenario options {sorted(unknown)}; valid ones are {sorted(known)}")
    return replace(spec, **overrides).build(seed)


def get_scenario(scenario: str | ScenarioSpec) -> ScenarioSpec:
    """The recipe a name stands for (``SCENARIOS``), or ``scenario`` itself when it is a ``ScenarioSpec``."""
    if isinstance(scenario, ScenarioSpec):
        return scenario
    try:
        return SCENARIOS[scenario]
    except (KeyError, TypeError):
        raise ConfigurationError(f"unknown scenario {scenario!r}; named scenarios are {sorted(SCENARIOS)}") from None


def register_scenario(spec: ScenarioSpec, exist_ok: bool = False) -> ScenarioSpec:
    """Make your own scenario family (a ``ScenarioSpec``) known by its ``name`` everywhere a scenario is named: every
    command's ``--scenario`` (``--plugin``), the environments' ``scenario`` option, the experiments. A name already
    taken by another recipe is refused; ``exist_ok`` accepts the same recipe again."""
    if not isinstance(spec, ScenarioSpec):
        raise ConfigurationError(f"register_scenario takes a ScenarioSpec, got {type(spec).__name__}")
    known = SCENARIOS.get(spec.name)
    if known is not None and not (exist_ok and known == spec):
        raise ConfigurationError(f"a scenario named {spec.name!r} is already registered; give yours another name")
    SCENARIOS[spec.name] = spec
    return spec


STABLE_STEP = 2.0
"""alpha L~ must stay below this: beyond it the gradient step alone is expanding (the theory needs alpha L~ <= 1)."""
STATE_LIMIT = 1e15
"""Regular states beyond +-STATE_LIMIT are a divergence (``redgraf_env.rollout``); Byzantine messages are clipped to
the same limit (``redgraf_env.simulator.MESSAGE_LIMIT``)."""


@dataclass(frozen=True, eq=False)
class Scenario:
    """One problem instance. ``byzantine`` is a boolean mask over the N nodes; the rest are regular (V_R).

    ``x0`` (rounds, N, d) and ``y0`` (N, d) are optional initial states carried by an instance given as data
    (``Simulator.start`` runs from them); drawn scenarios have none. The constructor validates everything: shapes
    agree, the Byzantine set is F-local and is the spec's ``byzantine`` list where the spec names one, initial
    states of regular nodes are finite.
    """

    spec: ScenarioSpec
    seed: int
    graph: graphs.Graph
    byzantine: np.ndarray
    functions: LocalFunctions
    x0: np.ndarray | None = None
    y0: np.ndarray | None = None

    def __post_init__(self) -> None:
        byz = np.asarray(self.byzantine)
        n, fn = self.graph.n, self.functions
        if byz.dtype != bool or byz.shape != (n,):
            raise ConfigurationError(
                f"byzantine must be a boolean mask over the {n} nodes, got {byz.dtype} {byz.shape}"
            )
        if fn.n != n:
            raise ConfigurationError(f"the graph has {n} nodes but there are {fn.n} local functions")
        if self.spec.n != n or self.spec.d != fn.d:
            raise ConfigurationError(
                f"the spec says N = {self.spec.n}, d = {self.spec.d}, the instance has N = {n}, d = {fn.d}"
            )
        if self.spec.byzantine is not None and sorted(self.spec.byzantine) != np.flatnonzero(byz).tolist():
            raise ConfigurationError(
                f"the spec names Byzantine nodes {sorted(self.spec.byzantine)} but the mask holds "
                f"{np.flatnonzero(byz).tolist()}: give the Byzantine set once"
            )
        if byz.all():
            raise ConfigurationError("every node is Byzantine: there is no regular node to run the algorithm")
        graphs.check_f_local(self.graph, byz, self.spec.F)
        L = float(np.asarray(fn.L)[..., ~byz].max())
        if not self.spec.alpha * L < STABLE_STEP:
            raise ConfigurationError(
                f"the step size alpha = {self.spec.alpha:g} gives alpha L~ = {self.spec.alpha * L:.4g} >= "
                f"{STABLE_STEP:g} (L~ = {L:.4g}, the largest smoothness constant of a regular node): the gradient step "
                "x - alpha grad f_i(x) then expands along f_i's steepest direction (|1 - alpha L_i| >= 1) and the "
                "regular states diverge; the theory's domain is alpha <= 1/L~ (alpha_fraction <= 1)"
            )
        object.__setattr__(self, "x0", None if self.x0 is None else self._states("x0", self.x0, rounds=True))
        object.__setattr__(self, "y0", None if self.y0 is None else self._states("y0", self.y0, rounds=False))

    def initial_x(self, rounds: int) -> np.ndarray:
        """The carried initial states for ``rounds`` rounds, (rounds, N, d), cycling when there are fewer."""
        if self.x0 is None:
            raise ConfigurationError(f"instance {self.name!r} carries no initial states")
        return self.x0[np.arange(rounds) % len(self.x0)]

    def _states(self, name: str, values: np.ndarray, rounds: bool) -> np.ndarray:
        """Initial states as float arrays, (rounds, N, d) or (N, d); regular rows finite, Byzantine rows NaN."""
        v = np.asarray(values, dtype=float)
        want = (self.n, self.d)
        if rounds and v.shape == want:
            v = v[None]
        if v.shape[-2:] != want or v.ndim != (3 if rounds else 2) or (rounds and v.shape[0] == 0):
            shape = f"(rounds, {self.n}, {self.d}) or ({self.n}, {self.d})" if rounds else f"{want}"
            raise ConfigurationError(f"{name} must have shape {shape}, got {v.shape}")
        regular = ~np.asarray(self.byzantine)
        if not np.isfinite(v[..., regular, :]).all():
            raise ConfigurationError(f"{name} holds non-finite states of regular nodes")
        if np.abs(v[..., regular, :]).max() > STATE_LIMIT:
            raise ConfigurationError(
                f"{name} holds regular states beyond +-{STATE_LIMIT:g} (largest {np.abs(v[..., regular, :]).max():.3g}): "
                "the simulator treats states that large as a divergence"
            )
        v = np.where(regular[:, None], v, np.nan)
        v.setflags(write=False)
        return v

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
        return float(average_value(self.functions, self.x_star, self.regular))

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
    def fingerprint(self) -> str:
        """A hash of what the dynamics read of the instance (graph, Byzantine set, local functions, given initial
        states), to recognise it among freshly drawn ones (caches of the search attacks); not of alpha."""
        digest = hashlib.sha256()
        fn = self.functions
        for a in [self.graph.adjacency, self.byzantine, self.x0, self.y0, *(getattr(fn, f.name) for f in fields(fn))]:
            if a is not None:
                a = np.ascontiguousarray(a)
                digest.update(f"{a.dtype}{a.shape}".encode())
                digest.update(a.tobytes())
        return digest.hexdigest()

    @cached_property
    def min_local(self) -> dict[str, float]:
        """The paper's reference lines: min_i ||x_i* - x*|| and min_i f(x_i*) - f* over regular i."""
        xs = self.local_minimisers[self.regular]
        return {
            "dist": float(np.linalg.norm(xs - self.x_star, axis=1).min()),
            "gap": float((average_value(self.functions, xs, self.regular) - self.f_star).min()),
        }

    def with_alpha(self, alpha: float) -> Scenario:
        """The same instance (graph, functions, Byzantine set, initial states) with another step size."""
        return replace(self, spec=replace(self.spec, alpha=alpha))
