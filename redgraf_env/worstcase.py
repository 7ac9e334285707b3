"""The exact worst case on small networks: the Byzantine nodes' best T-step attack, solved as a MILP.

The adversary is omniscient and sends a different message to every receiver at every step, any real number. For
CWTM a message outside the regular states' range acts exactly as one just outside it (it is trimmed whatever its
size), so the model ranges messages over the reach [-B_k - 1, B_k + 1] (B_k bounds every regular state at step k)
and its optimum is the optimum over all reals; the replayed plan sends trimmed messages to +-``box`` (``BOX_FACTOR``
times the largest B_k). It maximises an ``objective`` of the regular states after ``horizon`` steps:

- ``x_star``: max_i |x_i[T] - x*| (d = 1: the maximum over regular nodes and both signs, exact);
- ``x_c``: max_i |x_i[T] - x_c|, x_c the contraction centre (c*: the midpoint of the regular minimisers), the bound's
  own quantity.

The model is the filter itself. With quadratics, x_i[k+1] = (1 - alpha Q_i) x~_i - alpha b_i, and CWTM's x~_i is the
uniform average of what ``cw_mm_filt`` keeps (``redgraf_env.filters``: the own value always; x_j kept iff
t <= x_j <= u with t = min(q_m, x_i), u = max(q_M, x_i), q_m and q_M the (F+1)-th smallest and largest received
values, ties with a cut kept). Per receiver and step the MILP has binaries lo_j / hi_j (x_j strictly below t / above
u), e_j / g_j (x_j equal to t / u) and s_lo / s_hi (t / u is the own value), and pins the cuts exactly:

    t <= x_i,  #{x_j < t} <= F,  and t = x_i or #{x_j <= t} >= F + 1      (u alike)

which hold iff t = min(q_m, x_i). "Strictly below" is modelled as x_j <= t - EPS (``eps``), so a state within EPS
below a cut is the one place where the model and the filter can differ: the optimum is exact up to that margin. The
average's products (kept_j x_j, kept_j x~_i) are linearised with big-M bounds that the horizon's state bound makes
exact. DGD (no filter) is modelled too, but only to test the machinery: without a filter one message moves the
average as far as it likes, so its "worst case" is the optimum over messages within the regular reach
[-B_k - 1, B_k + 1] the model uses, not over all reals. RVO and SDFD are modelled for F = 1 on K_n in d = 1
(``_rvo_ordered``, ``_sdfd_ordered``: SDFD's x channel is the distance filter about y_i, whose open cut is closed
``eps`` inside; its y channel is CWTM on the y states in the generic formulation, which admits ties: with no gradient
step to separate them, receivers that keep the same values hold exactly equal y states, which the order-statistics
formulation's margin at the extremes would leave out; an optimum 6.5% too low on ``small`` seed 1, n = 5, T = 3, found
when the ``split`` attack beat it); SDMMFD is not modelled yet.

The solution is polished (binaries fixed, the LP re-solved with feasibility tolerances of 1e-10) and its plan
(``Plan``) replayed through the simulator as an ordinary attack: each message is "far below", "far above", a copy of
a regular value it ties with, or its value. ``WorstCase.replay`` must equal ``optimum`` (the test that the model is
the filter).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, linprog, milp
from scipy.sparse import coo_array

from redgraf_env.errors import ConfigurationError
from redgraf_env.rollout import objective_metric
from redgraf_env.scenario import Scenario
from redgraf_env.simulator import Messages, Simulator, State

MODELLED = ("cwtm", "rvo", "sdfd", "dgd")
"""Filters the MILP models exactly (in d = 1, uniform weights; RVO and SDFD for F = 1 on K_n)."""
BOX_FACTOR = 10.0
EPS = 1e-6
DISP = False
"""The strictness margin of "below / above a cut", relative to the state bound."""


class Lin:
    """An affine expression sum_v coef_v * var_v + const over the model's variables (indices)."""

    __slots__ = ("const", "terms")

    def __init__(self, terms: dict[int, float] | None = None, const: float = 0.0) -> None:
        self.terms, self.const = dict(terms or {}), float(const)

    def __add__(self, other: Lin | float) -> Lin:
        if not isinstance(other, Lin):
            return Lin(self.terms, self.const + other)
        terms = dict(self.terms)
        for v, c in other.terms.items():
            terms[v] = terms.get(v, 0.0) + c
        return Lin(terms, self.const + other.const)

    __radd__ = __add__

    def __mul__(self, k: float) -> Lin:
        return Lin({v: c * k for v, c in self.terms.items()}, self.const * k)

    __rmul__ = __mul__

    def __sub__(self, other: Lin | float) -> Lin:
        return self + (other * -1.0 if isinstance(other, Lin) else -other)

    def __rsub__(self, other: float) -> Lin:
        return self * -1.0 + other

    def __neg__(self) -> Lin:
        return self * -1.0


class Model:
    """Variables with bounds and integrality, and rows lo <= expression <= hi, for ``scipy.optimize.milp``."""

    def __init__(self) -> None:
        self.lb: list[float] = []
        self.ub: list[float] = []
        self.integer: list[int] = []
        self.rows: list[tuple[Lin, float, float]] = []

    def var(self, lb: float, ub: float, binary: bool = False) -> Lin:
        self.lb.append(0.0 if binary else lb)
        self.ub.append(1.0 if binary else ub)
        self.integer.append(int(binary))
        return Lin({len(self.lb) - 1: 1.0})

    def binary(self) -> Lin:
        return self.var(0.0, 1.0, binary=True)

    def le(self, a: Lin | float, b: Lin | float) -> None:
        """a <= b."""
        e = (a if isinstance(a, Lin) else Lin(const=a)) - b
        self.rows.append((e, -np.inf, 0.0))

    def eq(self, a: Lin | float, b: Lin | float) -> None:
        e = (a if isinstance(a, Lin) else Lin(const=a)) - b
        self.rows.append((e, 0.0, 0.0))

    def product(self, z: Lin, v: Lin, bound: float) -> Lin:
        """w = z v for a 0/1 expression z and |v| <= bound (exact: w = v where z = 1, else 0)."""
        w = self.var(-bound, bound)
        self.le(w, v + (1 - z) * (2 * bound))
        self.le(v - (1 - z) * (2 * bound), w)
        self.le(w, z * bound)
        self.le(-z * bound, w)
        return w

    def matrix(self) -> tuple[coo_array, np.ndarray, np.ndarray]:
        rows, cols, vals, lo, hi = [], [], [], [], []
        for r, (e, a, b) in enumerate(self.rows):
            for v, c in e.terms.items():
                rows.append(r)
                cols.append(v)
                vals.append(c)
            lo.append(a - e.const)
            hi.append(b - e.const)
        A = coo_array((vals, (rows, cols)), shape=(len(self.rows), len(self.lb)))
        return A, np.array(lo), np.array(hi)


@dataclass
class Plan:
    """The optimal messages as an attack: ``rules[k][(i, slot)]`` is ("low",), ("high",), ("copy", j) or
    ("value", v) for the message to regular receiver i in Byzantine slot ``slot`` (1-based) at step k."""

    rules: list[dict[tuple[int, int], tuple]]
    box: float
    name: str = "worst_case_plan"
    y_rules: list[dict[tuple[int, int], tuple]] | None = None
    """The y channel's messages alike (a copy copies a y state); None: the x channel's messages on both."""

    @staticmethod
    def _messages(net, rules: dict, states: np.ndarray, box: float) -> np.ndarray:
        msg = np.zeros((1, net.n, net.max_in_degree, net.d))
        for (i, slot), rule in rules.items():
            kind = rule[0]
            value = {"low": -box, "high": box}.get(kind)
            if kind == "copy":
                value = states[0, rule[1], 0]
            elif kind == "value":
                value = rule[1]
            msg[0, i, slot - 1, 0] = value
        return msg

    def __call__(self, sim: Simulator, state: State, rng: np.random.Generator) -> Messages:
        msg = self._messages(sim.net, self.rules[state.k], state.x, self.box)
        if state.y is None:
            return Messages(msg, None)
        if self.y_rules is None:
            return Messages(msg, msg.copy())
        return Messages(msg, self._messages(sim.net, self.y_rules[state.k], state.y, self.box))

    def to_json(self) -> list[list[dict]]:
        """Per step, the channel, receiver, slot and rule of every message."""
        channels = [("x", self.rules)] + ([("y", self.y_rules)] if self.y_rules is not None else [])
        return [
            [
                {"channel": c, "receiver": i, "slot": s, "rule": r[0], **({"arg": r[1]} if len(r) > 1 else {})}
                for c, rules in channels
                for (i, s), r in rules[k].items()
            ]
            for k in range(len(self.rules))
        ]


@dataclass
class WorstCase:
    """The solved worst case (``worst_case``): see the module docstring."""

    optimum: float
    upper: float  # the solver's dual bound on the MILP's optimum
    status: str
    gap: float  # (upper - optimum) / |optimum|: the proven optimality gap
    objective: str
    horizon: int
    weights: str
    seconds: float
    node: int
    sign: int
    box: float
    eps: float
    plan: Plan
    replay: float
    sizes: dict[str, int] = field(default_factory=dict)
    formulation: str = "generic"


def state_bounds(scenario: Scenario, x0: np.ndarray, horizon: int) -> np.ndarray:
    """B_k >= max_i |x_i[k]| for k = 0..T whatever the Byzantine nodes send (CWTM and RVO keep x~_i within the
    regular states' range; for DGD, with messages inside the reach, this is the bound the model assumes):
    B_{k+1} = max_i |1 - alpha Q_i| B_k + alpha |b_i|."""
    reg = scenario.regular
    Q, b = scenario.functions.Q[reg, 0, 0], scenario.functions.b[reg, 0]
    B = [float(np.abs(x0[reg]).max())]
    for _ in range(horizon):
        B.append(float((np.abs(1 - scenario.alpha * Q) * B[-1] + scenario.alpha * np.abs(b)).max()))
    return np.array(B)


def node_bounds(
    scenario: Scenario, x0: np.ndarray, horizon: int, algorithm: str = "cwtm"
) -> list[tuple[dict[int, float], dict[int, float]]]:
    """Per step, intervals [low_i, high_i] holding each regular x_i[k] whatever the Byzantine nodes send: CWTM keeps
    x~_i within [min_j low_j, max_j high_j], and the gradient step maps it monotonically (1 - alpha Q_i > 0). SDFD
    keeps a value b only where |b - y_i| <= max_j |x_j - y_i|, y_i inside the regular minimisers' range [yl, yh]
    (CWTM's range on y from y[0] = x*_i), so x~_i lies in [min(lo, 2 yl - hi), max(hi, 2 yh - lo)]."""
    reg = np.flatnonzero(scenario.regular)
    c, d = 1 - scenario.alpha * scenario.functions.Q[:, 0, 0], -scenario.alpha * scenario.functions.b[:, 0]
    y = scenario.local_minimisers[reg, 0]
    out = [({i: float(x0[i, 0]) for i in reg}, {i: float(x0[i, 0]) for i in reg})]
    for _ in range(horizon):
        lo, hi = min(out[-1][0].values()), max(out[-1][1].values())
        if algorithm == "sdfd":
            lo, hi = min(lo, 2 * y.min() - hi), max(hi, 2 * y.max() - lo)
        out.append(({i: c[i] * lo + d[i] for i in reg}, {i: c[i] * hi + d[i] for i in reg}))
    return out


def _check(scenario: Scenario, algorithm: str, objective: str, weights: str) -> None:
    if algorithm not in MODELLED:
        raise ConfigurationError(
            f"the exact worst case models {MODELLED} (d = 1, uniform weights); {algorithm!r} is not modelled yet"
        )
    if scenario.d != 1:
        raise ConfigurationError(
            f"the exact worst case is built for d = 1 (the small scenario's default), got d = {scenario.d}"
        )
    objective_metric(objective)
    if weights != "uniform":
        raise ConfigurationError(
            "the exact worst case needs weights='uniform' (random weights: the clairvoyant optimum is not built yet)"
        )


def centre(scenario: Scenario, objective: str) -> float:
    """The point the objective measures from: x* or x_c = c* (1-D: the midpoint of the regular minimisers)."""
    if objective == "x_star":
        return float(scenario.x_star[0])
    return float(scenario.c_star[0])


def worst_case(
    scenario: Scenario,
    algorithm: str,
    x0: np.ndarray,
    horizon: int,
    objective: str = "x_star",
    weights: str = "uniform",
    time_limit: float = 600.0,
    generic: bool = False,
) -> WorstCase:
    """The Byzantine nodes' best ``horizon``-step attack from ``x0`` (N, 1) on ``scenario`` (module docstring);
    ``generic`` uses the per-value formulation even where the order-statistics one applies (they must agree)."""
    _check(scenario, algorithm, objective, weights)
    started = time.perf_counter()
    sim = Simulator(scenario, algorithm, weights="uniform")
    net = sim.net
    reg = scenario.regular
    F, alpha = scenario.F, scenario.alpha
    Q, bvec = scenario.functions.Q[:, 0, 0], scenario.functions.b[:, 0]
    intervals = node_bounds(scenario, x0, horizon, algorithm)
    if algorithm == "sdfd":  # its kept values reach beyond the regular range (``node_bounds``)
        B = np.array([max(-min(lo.values()), max(hi.values())) for lo, hi in intervals])
    else:
        B = state_bounds(scenario, x0, horizon)
    box = BOX_FACTOR * float(B.max()) + 1.0
    eps = EPS * (1.0 + float(B.max()))
    m = Model()
    x = [{i: Lin(const=float(x0[i, 0])) for i in np.flatnonzero(reg)}]
    y = [{i: Lin(const=float(scenario.local_minimisers[i, 0])) for i in np.flatnonzero(reg)}]  # SDFD: y[0] = x*_i
    y_range = (float(scenario.local_minimisers[reg, 0].min()), float(scenario.local_minimisers[reg, 0].max()))
    y_reach = max(abs(y_range[0]), abs(y_range[1])) + 1.0  # CWTM keeps every y state in the minimisers' range
    decoders: list[dict[tuple[int, int], Decoder]] = []  # per step, (receiver, slot) -> its message's rule
    y_decoders: list[dict[tuple[int, int], Decoder]] = []  # the y channel's (SDFD)
    ordered = algorithm in ("cwtm", "rvo", "sdfd") and not generic and _everyone_hears_everyone(scenario, net)
    if algorithm in ("rvo", "sdfd") and not ordered:
        raise ConfigurationError(
            f"the exact worst case models {algorithm.upper()} for F = 1 where every node hears every other (K_n)"
        )
    for k in range(horizon):
        # A message outside the regular states' range [-B_k, B_k] acts as one just outside it (below it: always
        # trimmed, since q_m is at least the smallest regular value with at most F Byzantine values; above alike),
        # so messages range over [-reach, reach] and every optimum over the box (or over all reals) is one here.
        reach = B[k] + 1.0
        M = 2 * reach + 2 * eps  # big-M of every comparison between a received value and a cut
        step, nxt, y_step, y_nxt = {}, {}, {}, {}
        extremes = _extremes(m, x[k], intervals[k], eps, second=algorithm == "rvo") if ordered else None
        for i in np.flatnonzero(reg):
            senders = net.in_neighbours[0, i]
            values, y_values = [], []  # (expression, bound, Byzantine slot or None)
            for slot in range(1, net.slot_valid.shape[-1]):
                if not net.slot_valid[0, i, slot]:
                    continue
                j = int(senders[slot])
                if reg[j]:
                    values.append((x[k][j], B[k], None))
                elif ordered:
                    values.append((None, reach, slot))
                else:
                    v = m.var(-reach, reach)
                    values.append((v, reach, slot))
                if algorithm == "sdfd":  # y messages outside the minimisers' range act as just outside it
                    y_values.append((y[k][j], y_reach, None) if reg[j] else (m.var(-y_reach, y_reach), y_reach, slot))
            own = x[k][i]
            states = x[k]
            if algorithm == "dgd":
                total = own + sum((v for v, _, _ in values), Lin())
                x_tilde = total * (1.0 / (1 + len(values)))
                for v, _, slot in values:
                    if slot is not None:
                        step[(int(i), slot)] = lambda val, v=v: ("value", val(v))
            elif algorithm == "rvo":
                x_tilde = _rvo_ordered(m, int(i), extremes, step, values)
            elif algorithm == "sdfd":
                x_tilde = _sdfd_ordered(m, int(i), extremes, y[k][int(i)], y_range, eps, step, values)
                y_nxt[int(i)] = _cwtm(
                    m, y[k][int(i)], y_values, F, y_reach, 2 * y_reach + 2 * eps, eps, y_step, int(i), y[k]
                )
            elif ordered:
                x_tilde = _cwtm_ordered(m, int(i), extremes, step, values)
            else:
                x_tilde = _cwtm(m, own, values, F, B[k], M, eps, step, int(i), states)
            nxt[int(i)] = x_tilde * (1 - alpha * Q[i]) - alpha * bvec[i]
        decoders.append(step)
        y_decoders.append(y_step)
        x.append(nxt)
        y.append(y_nxt)
    c = centre(scenario, objective)
    obj = m.var(0.0, B[-1] + abs(c))
    choice = {}
    for i in np.flatnonzero(reg):
        for s in (1, -1):
            z = m.binary()
            choice[(int(i), s)] = z
            m.le(obj, (x[-1][int(i)] - c) * s + (1 - z) * (2 * (B[-1] + abs(c))))
    m.eq(sum(choice.values(), Lin()), 1.0)
    cost = np.zeros(len(m.lb))
    (v_obj,) = obj.terms
    cost[v_obj] = -1.0
    A, lo, hi = m.matrix()
    res = _solve(cost, A, lo, hi, m, time_limit)
    if res.x is None:
        raise ConfigurationError(f"the worst-case MILP found no solution: {res.message}")
    upper = -float(getattr(res, "mip_dual_bound", res.fun) or res.fun)
    sol = _polish(cost, A, lo, hi, np.array(m.lb), np.array(m.ub), np.array(m.integer), res.x)
    optimum = -float(cost @ sol)
    value = lambda e: float(sum(cf * sol[v] for v, cf in e.terms.items()) + e.const)  # noqa: E731
    node, sign = max(choice, key=lambda key: value(choice[key]))
    rules = lambda steps: [{key: decode(value) for key, decode in step.items()} for step in steps]  # noqa: E731
    plan = Plan(rules(decoders), box, y_rules=rules(y_decoders) if algorithm == "sdfd" else None)
    replayed = replay(scenario, algorithm, x0, plan, horizon, objective)
    gap = (upper - optimum) / max(abs(optimum), 1e-300)
    return WorstCase(
        optimum=optimum,
        upper=max(upper, optimum),
        status=res.message,
        gap=max(gap, 0.0),
        objective=objective,
        horizon=horizon,
        weights=weights,
        seconds=time.perf_counter() - started,
        node=node,
        sign=sign,
        box=box,
        eps=eps,
        plan=plan,
        replay=replayed,
        sizes={"variables": len(m.lb), "binaries": int(sum(m.integer)), "rows": len(m.rows)},
        formulation="order statistics" if ordered else "generic",
    )


Decoder = Callable[[Callable[[Lin], float]], tuple]
"""From the solution's values (a function of an expression), the replay rule of one message (``Plan``)."""


def _cwtm(
    m: Model, own: Lin, values: list, F: int, bound: float, M: float, eps: float, step: dict, i: int, states: dict
) -> Lin:
    """x~_i of CWTM (d = 1, uniform weights) from the own value and the received ``values``, exactly (module
    docstring: the generic formulation); puts each Byzantine message's decoder in ``step``."""
    t, u = m.var(-bound, bound), m.var(-bound, bound)
    s_lo, s_hi = m.binary(), m.binary()
    m.le(t, own)
    m.le(own, u)
    m.le(own - (1 - s_lo) * (2 * bound), t)  # s_lo: t is the own value
    m.le(u, own + (1 - s_hi) * (2 * bound))
    x_tilde = m.var(-bound, bound)
    m.le(t, x_tilde)  # the mean of the kept values lies between the cuts (a valid inequality that tightens the LP)
    m.le(x_tilde, u)
    count_lo, count_hi, tie_lo, tie_hi = Lin(), Lin(), Lin(), Lin()
    kept_sum, kept_count = Lin(), Lin(const=1.0)
    for v, vb, slot in values:
        lo, hi, e, g = m.binary(), m.binary(), m.binary(), m.binary()
        m.le(v, t - eps + (1 - lo) * M)  # lo: v < t
        m.le(t - lo * M, v)  # not lo: v >= t
        m.le(u + eps - (1 - hi) * M, v)  # hi: v > u
        m.le(v, u + hi * M)  # not hi: v <= u
        m.le(e + lo, 1.0)
        m.le(v, t + (1 - e) * M)  # e (with not lo): v = t
        m.le(g + hi, 1.0)
        m.le(u - (1 - g) * M, v)
        kept = 1 - lo - hi
        kept_sum = kept_sum + m.product(kept, v, vb)
        kept_count = kept_count + kept
        count_lo, count_hi = count_lo + lo, count_hi + hi
        tie_lo, tie_hi = tie_lo + lo + e, tie_hi + hi + g
        if slot is not None:

            def decode(val, v=v, lo=lo, hi=hi) -> tuple:
                return _rule(val(v), val(lo) > 0.5, val(hi) > 0.5, {j: val(e) for j, e in states.items()}, eps)

            step[(i, slot)] = decode
    m.le(count_lo, float(F))
    m.le(count_hi, float(F))
    m.le((1 - s_lo) * (F + 1), tie_lo)  # t = q_m: at least F + 1 values at or below it
    m.le((1 - s_hi) * (F + 1), tie_hi)
    # x~ = (own + sum of the kept values) / c for the number c of kept values (one-hot over its possible values)
    sizes = range(max(1, len(values) + 1 - 2 * F), len(values) + 2)
    pick = {c: m.binary() for c in sizes}
    m.eq(sum(pick.values(), Lin()), 1.0)
    m.eq(sum((z * c for c, z in pick.items()), Lin()), kept_count)
    span = (len(values) + 1) * 2 * bound
    for c, z in pick.items():
        m.le(x_tilde * c - (own + kept_sum), (1 - z) * span)
        m.le(own + kept_sum - x_tilde * c, (1 - z) * span)
    return x_tilde


def _everyone_hears_everyone(scenario: Scenario, net) -> bool:
    """Whether every regular node hears every other regular node and exactly one Byzantine node (F = 1 on K_n, the
    ``small`` family): the shape the order-statistics formulation (``_cwtm_ordered``) is derived for."""
    reg = scenario.regular
    if scenario.F != 1 or reg.sum() < 3:
        return False
    heard = scenario.graph.adjacency[np.ix_(reg, np.ones(scenario.n, dtype=bool))] | np.eye(scenario.n, dtype=bool)[reg]
    return bool(heard[:, reg].all() and (heard[:, ~reg].sum(axis=1) == 1).all())


@dataclass
class Extremes:
    """A step's smallest and largest regular states (``lo``, ``hi``), which nodes hold them (one-hot ``is_lo``,
    ``is_hi``), the sum ``total`` of all regular states, and an interval [low, high] holding every one of them."""

    lo: Lin
    hi: Lin
    is_lo: dict[int, Lin]
    is_hi: dict[int, Lin]
    total: Lin
    count: int
    low: float
    high: float
    lo2: Lin | None = None  # the second smallest and largest (``second``)
    hi2: Lin | None = None


def _extremes(
    m: Model, states: dict[int, Lin], bounds: tuple[dict, dict], eps: float, second: bool = False
) -> Extremes:
    """The smallest and largest of ``states`` (each within its interval of ``bounds``), exactly: one-hot selectors,
    the others at least ``eps`` inside (ties at an extreme are the margin this formulation leaves out); with
    ``second``, also the second smallest and largest (the least and greatest of the others: no margin needed)."""
    low, high = min(bounds[0].values()), max(bounds[1].values())
    lo = m.var(low, min(bounds[1].values()))  # the smallest state is at most the smallest upper end
    hi = m.var(max(bounds[0].values()), high)
    is_lo, is_hi = {j: m.binary() for j in states}, {j: m.binary() for j in states}
    m.eq(sum(is_lo.values(), Lin()), 1.0)
    m.eq(sum(is_hi.values(), Lin()), 1.0)
    span = high - low + eps
    for j, v in states.items():
        m.le(lo, v)  # every state at or above lo,
        m.le(lo + eps - is_lo[j] * span, v)  # the others strictly,
        m.le(v, lo + (1 - is_lo[j]) * span)  # and the selected one at most lo: lo is its value
        m.le(v, hi)
        m.le(v, hi - eps + is_hi[j] * span)
        m.le(hi - (1 - is_hi[j]) * span, v)
        m.le(is_lo[j] + is_hi[j], 1.0)
    ext = Extremes(lo, hi, is_lo, is_hi, sum(states.values(), Lin()), len(states), low, high)
    if second:
        ext.lo2, ext.hi2 = _second(m, states, is_lo, lo, low, high, 1), _second(m, states, is_hi, hi, low, high, -1)
    return ext


def _second(m: Model, states: dict[int, Lin], first: dict[int, Lin], extreme: Lin, low: float, high: float, s: int):
    """The second smallest (``s`` = 1) or largest (-1) of ``states``: the extreme of the states ``first`` does not
    select, through a one-hot selector of its own."""
    value = m.var(low, high)
    pick = {j: m.binary() for j in states}
    m.eq(sum(pick.values(), Lin()), 1.0)
    span = high - low
    for j, v in states.items():
        m.le(pick[j] + first[j], 1.0)
        m.le((value - v) * s, first[j] * span)  # at most every state but the extreme one
        m.le((v - value) * s, (1 - pick[j]) * span)  # and equal to the one picked
    m.le((extreme - value) * s, 0.0)
    return value


def _cwtm_ordered(m: Model, i: int, ext: Extremes, step: dict, values) -> Lin:
    """x~_i of CWTM with F = 1 where node i hears every regular node and one Byzantine node b (the order-statistics
    formulation). With S, lo, hi the sum, smallest and largest of the R regular states, what b can make of x~_i is:

    - own strictly inside (lo < x_i < hi): [(S - hi)/(R - 1), (S - lo)/(R - 1)] (b below lo, between, above hi),
      and the ties b = lo, giving (S - hi + lo)/R, and b = hi, giving (S - lo + hi)/R (a value equal to a cut is kept);
    - own the smallest: [(S - hi + lo)/R, S/R] (b = x_i up to above hi) and the tie b = hi, (S + hi)/(R + 1);
    - own the largest: the mirror image.

    One binary per (case, option) selects the piece; x~_i is bounded by the piece's ends."""
    S, lo, hi, R = ext.total, ext.lo, ext.hi, ext.count
    inner = 1 - ext.is_lo[i] - ext.is_hi[i]
    pieces = {
        ("inner", "range"): ((S - hi) * (1 / (R - 1)), (S - lo) * (1 / (R - 1)), inner),
        ("inner", "tie_lo"): ((S - hi + lo) * (1 / R), (S - hi + lo) * (1 / R), inner),
        ("inner", "tie_hi"): ((S - lo + hi) * (1 / R), (S - lo + hi) * (1 / R), inner),
        ("lowest", "range"): ((S - hi + lo) * (1 / R), S * (1 / R), ext.is_lo[i]),
        ("lowest", "tie_hi"): ((S + hi) * (1 / (R + 1)), (S + hi) * (1 / (R + 1)), ext.is_lo[i]),
        ("highest", "range"): (S * (1 / R), (S - lo + hi) * (1 / R), ext.is_hi[i]),
        ("highest", "tie_lo"): ((S + lo) * (1 / (R + 1)), (S + lo) * (1 / (R + 1)), ext.is_hi[i]),
    }
    x_tilde = m.var(ext.low, ext.high)
    # the hull of every piece of every case (valid without binaries; it carries the LP relaxation)
    m.le((S - hi + lo) * (1 / R), x_tilde)
    m.le(x_tilde, (S - lo + hi) * (1 / R))
    pick = {key: m.binary() for key in pieces}
    span = 2 * (ext.high - ext.low) + 1.0
    for case in ("inner", "lowest", "highest"):
        m.eq(
            sum((z for (c, _), z in pick.items() if c == case), Lin()),
            next(p[2] for (c, _), p in pieces.items() if c == case),
        )
    for key, (low, high, _) in pieces.items():
        m.le(low - (1 - pick[key]) * span, x_tilde)
        m.le(x_tilde, high + (1 - pick[key]) * span)
    (slot,) = (sl for v, _, sl in values if sl is not None)

    def decode(val) -> tuple:
        case, option = max(pick, key=lambda key: val(pick[key]))
        argmin = max(ext.is_lo, key=lambda j: val(ext.is_lo[j]))
        argmax = max(ext.is_hi, key=lambda j: val(ext.is_hi[j]))
        if option == "tie_lo":
            return ("copy", argmin)
        if option == "tie_hi":
            return ("copy", argmax)
        s_, lo_, hi_, xt = val(S), val(lo), val(hi), val(x_tilde)
        tol = 1e-9 * (1 + abs(hi_) + abs(lo_))
        if case == "inner":  # x~ = (S - lo - hi + b)/(R - 1), b in (lo, hi); the ends by b beyond them
            b = xt * (R - 1) - (s_ - lo_ - hi_)
            return ("low",) if b <= lo_ + tol else ("high",) if b >= hi_ - tol else ("value", b)
        if case == "lowest":  # x~ = (S - hi + b)/R, b in [x_i, hi); S/R by b above hi
            b = xt * R - s_ + hi_
            return ("copy", i) if b <= lo_ + tol else ("high",) if b >= hi_ - tol else ("value", b)
        b = xt * R - s_ + lo_  # own the largest: x~ = (S - lo + b)/R, b in (lo, x_i]; S/R by b below lo
        return ("copy", i) if b >= hi_ - tol else ("low",) if b <= lo_ + tol else ("value", b)

    step[(i, slot)] = decode
    return x_tilde


def _rvo_ordered(m: Model, i: int, ext: Extremes, step: dict, values) -> Lin:
    """x~_i of RVO in d = 1 with F = 1 where node i hears every regular node and one Byzantine node b: the safe point
    is the midpoint of Safe_1 = [2nd smallest, 2nd largest] of the received values, so with y_1 <= y_2 <= ... <= y_R the
    regular states, b below y_1 gives (y_1 + y_(R-1))/2, b in [y_1, y_2] gives (b + y_(R-1))/2, b in [y_2, y_(R-1)]
    gives (y_2 + y_(R-1))/2, and so on up to (y_2 + y_R)/2 for b above y_R: x~_i is anywhere in
    [(y_1 + y_(R-1))/2, (y_2 + y_R)/2], whatever node i's own value (the output is continuous in b: no ties)."""
    x_tilde = m.var(ext.low, ext.high)
    m.le((ext.lo + ext.hi2) * 0.5, x_tilde)
    m.le(x_tilde, (ext.lo2 + ext.hi) * 0.5)
    (slot,) = (sl for v, _, sl in values if sl is not None)

    def decode(val) -> tuple:
        lo_, lo2, hi2, hi_, xt = val(ext.lo), val(ext.lo2), val(ext.hi2), val(ext.hi), val(x_tilde)
        tol = 1e-9 * (1 + abs(hi_) + abs(lo_))
        if xt <= (lo2 + hi2) / 2:
            b = 2 * xt - hi2
            return ("low",) if b <= lo_ + tol else ("value", b)
        b = 2 * xt - lo2
        return ("high",) if b >= hi_ - tol else ("value", b)

    step[(i, slot)] = decode
    return x_tilde


def _sdfd_ordered(
    m: Model, i: int, ext: Extremes, y_i: Lin, y_range: tuple[float, float], eps: float, step: dict, values
) -> Lin:
    """x~_i of SDFD in d = 1 with F = 1 where node i hears every regular node and one Byzantine node b: ``dist_filt``
    keeps j iff |x_j - y_i| <= max(q_M, |x_i - y_i|), q_M the second largest distance, then the uniform average.
    The regular state farthest from y_i is the smallest or the largest one (``ext``), x_f at distance D (unique: the
    other extreme at least ``eps`` closer, the margin this formulation leaves out, like the extremes' own). With S
    the sum of the R regular states, what b can make of x~_i is:

    - b farther than D: b removed, x~ = S/R;
    - x_f not the own state: b with |b - y_i| < D removes x_f, x~ = (S - x_f + b)/R; b = x_f (a tie at D) keeps
      both, x~ = (S + x_f)/(R + 1) (the tie on the other side, b = 2 y_i - x_f, lies inside the first range);
    - x_f the own state (always kept): b with |b - y_i| <= D is kept, x~ = (S + b)/(R + 1), its end on x_i's side
      the exact copy b = x_i (the tie of the case before).

    The open ends are closed ``eps`` inside. Every piece is an average of values in [y_i - D, y_i + D] with at most
    one regular state left out, which gives the binary-free hull (S - hi + y_i - D)/R <= x~ <= (S - lo + y_i + D)/R
    that carries the LP relaxation."""
    S, lo, hi, R = ext.total, ext.lo, ext.hi, ext.count
    E = max(ext.high - y_range[0], y_range[1] - ext.low) + eps  # every |x_j - y_i|
    A = max(abs(ext.low), abs(ext.high), abs(y_range[0]), abs(y_range[1])) + E  # every value involved
    D, upper = m.var(0.0, E), m.binary()  # upper: the largest state is the farthest
    m.le(hi - y_i, D)
    m.le(y_i - lo, D)
    m.le(D, hi - y_i + (1 - upper) * 2 * E)
    m.le(D, y_i - lo + upper * 2 * E)
    m.le(y_i - lo, D - eps + (1 - upper) * 2 * E)  # the other extreme strictly closer
    m.le(hi - y_i, D - eps + upper * 2 * E)
    x_f = lo + m.product(upper, hi - lo, ext.high - ext.low)
    own_hi, own_lo = m.var(0.0, 1.0), m.var(0.0, 1.0)  # the own state is the farthest, as the largest / smallest
    m.le(own_hi, upper)
    m.le(own_hi, ext.is_hi[i])
    m.le(upper + ext.is_hi[i] - 1, own_hi)
    m.le(own_lo, 1 - upper)
    m.le(own_lo, ext.is_lo[i])
    m.le(ext.is_lo[i] - upper, own_lo)
    own = own_hi + own_lo
    x_tilde = m.var(min(ext.low, 2 * y_range[0] - ext.high), max(ext.high, 2 * y_range[1] - ext.low))
    m.le((S - hi + y_i - D) * (1 / R), x_tilde)
    m.le(x_tilde, (S - lo + y_i + D) * (1 / R))
    pick = {name: m.binary() for name in ("far", "range", "copy", "own_range")}
    m.eq(sum(pick.values(), Lin()), 1.0)
    m.le(pick["range"], 1 - own)
    m.le(pick["own_range"], own)
    big = 2 * (R + 2) * A
    equal = {"far": S * (1 / R), "copy": (S + x_f) * (1 / (R + 1))}
    for name, target in equal.items():
        m.le(x_tilde - target, (1 - pick[name]) * big)
        m.le(target - x_tilde, (1 - pick[name]) * big)
    sent = {"range": x_tilde * R - S + x_f, "own_range": x_tilde * (R + 1) - S}  # b of the piece
    for name, b in sent.items():
        m.le(b - y_i, D - eps + (1 - pick[name]) * big)
        m.le(y_i - b, D - eps + (1 - pick[name]) * big)
    (slot,) = (sl for v, _, sl in values if sl is not None)

    def decode(val) -> tuple:
        kind = max(pick, key=lambda key: val(pick[key]))
        if kind == "far":
            return ("high",)
        if kind == "copy":
            chosen = ext.is_hi if val(upper) > 0.5 else ext.is_lo
            return ("copy", max(chosen, key=lambda j: val(chosen[j])))
        return ("value", val(sent[kind]))

    step[(i, slot)] = decode
    return x_tilde


def _rule(v: float, lo: bool, hi: bool, states: dict[int, float], eps: float) -> tuple:
    """A message's replay rule: removed below or above (sent far out), a tie with a regular state (copied), or its
    value."""
    if lo:
        return ("low",)
    if hi:
        return ("high",)
    j = min(states, key=lambda j: abs(states[j] - v))
    return ("copy", j) if abs(states[j] - v) <= eps / 10 else ("value", v)


def _solve(cost, A, lo, hi, m: Model, time_limit: float):
    """scipy's HiGHS on the model; where HiGHS rejects its own optimum because the presolved model's solution is
    infeasible in the original by its tolerance (its "Solve error", met on ``small`` RVO, seed 1, T = 6), solved
    again without presolve in the time left."""
    start = time.perf_counter()
    for presolve in (True, False):
        left = time_limit - (time.perf_counter() - start)
        res = milp(
            cost,
            constraints=LinearConstraint(A, lo, hi),
            integrality=np.array(m.integer),
            bounds=Bounds(np.array(m.lb), np.array(m.ub)),
            options={"time_limit": max(left, 1.0), "mip_rel_gap": 1e-6, "disp": DISP, "presolve": presolve},
        )
        if res.x is not None or res.status != 4:  # 4: HiGHS's "Solve error"
            break
    return res


def _polish(cost, A, lo, hi, lb, ub, integer, x) -> np.ndarray:
    """The solution's LP with its binaries fixed, re-solved with feasibility tolerances of 1e-10 (the MILP's are
    looser); the MILP's own solution where that LP fails."""
    fixed_lb, fixed_ub = lb.copy(), ub.copy()
    ints = integer.astype(bool)
    fixed_lb[ints] = fixed_ub[ints] = np.round(x[ints])
    A = A.tocsr()
    eq = lo == hi
    finite_hi, finite_lo = np.isfinite(hi) & ~eq, np.isfinite(lo) & ~eq
    from scipy.sparse import vstack

    A_ub = vstack([A[finite_hi], -A[finite_lo]])
    b_ub = np.concatenate([hi[finite_hi], -lo[finite_lo]])
    res = linprog(
        cost,
        A_ub=A_ub,
        b_ub=b_ub,
        A_eq=A[eq],
        b_eq=hi[eq],
        bounds=np.column_stack([fixed_lb, fixed_ub]),
        method="highs",
        options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10},
    )
    return res.x if res.status == 0 else x


def objective_value(scenario: Scenario, state: State, objective: str) -> float:
    """max_i |x_i - point| over regular nodes (``centre``)."""
    return float(np.abs(state.x[0, scenario.regular, 0] - centre(scenario, objective)).max())


def replay(
    scenario: Scenario,
    algorithm: str,
    x0: np.ndarray,
    attack,
    horizon: int,
    objective: str,
    rng: np.random.Generator | None = None,
) -> float:
    """The objective after ``horizon`` steps of ``attack`` (its randomness from ``rng``) from ``x0`` in the simulator
    (uniform weights)."""
    sim = Simulator(scenario, algorithm, weights="uniform")
    state = sim.start(x0)
    rng = np.random.default_rng(0) if rng is None else rng
    if hasattr(attack, "reset"):
        attack.reset(sim, state, rng)
    for _ in range(horizon):
        state, _ = sim.step(state, attack(sim, state, rng), rng)
    return objective_value(scenario, state, objective)
