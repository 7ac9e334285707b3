"""r-robustness of a communication graph (Assumption 'asm: robust'), with certified bounds.

A set S of nodes is r-reachable when some node of S has at least r in-neighbours outside S; the graph is r-robust
when, for every pair of disjoint non-empty sets S1, S2, at least one of them is r-reachable. With
m(S) = max_{i in S} |N_i^in minus S| (how reachable S is), the graph's robustness is

    r(G) = min over disjoint non-empty S1, S2 of max(m(S1), m(S2)),

so every pair (S1, S2) is a certificate that G is not (max(m(S1), m(S2)) + 1)-robust: an upper bound. Lower bounds
come from the degree condition (min in-degree >= floor(N/2) + r - 1 implies r-robust), from exhausting every pair
(the subset dynamic program below, N up to about 22), or from a mixed-integer programme proving that no pair does
better: the decision form of Usevitch & Panagou's MILP (is there a pair with L b1 <= r - 1, L b2 <= r - 1,
b1 + b2 <= 1, b_k binary and non-zero, L = D_in - A?), solved by HiGHS through ``scipy.optimize.milp`` within a time
limit and bisected over r.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp

from redgraf_env.algorithms import get_algorithm
from redgraf_env.errors import ConfigurationError
from redgraf_env.graphs import Graph


class RobustnessWarning(UserWarning):
    """The robustness the theory needs could not be certified within the time limit (or was waived)."""


DP_MAX_NODES = 22
"""Largest N for the exact subset dynamic program (2^N subsets; N = 22 takes a few seconds)."""


def reachability(graph: Graph, nodes: np.ndarray | list[int]) -> int:
    """m(S) = max over i in S of |N_i^in minus S|: S is r-reachable iff m(S) >= r."""
    inside = np.zeros(graph.n, dtype=bool)
    inside[np.asarray(nodes, dtype=int)] = True
    return int((graph.adjacency[inside] & ~inside).sum(axis=1).max(initial=0))


@dataclass(frozen=True)
class Robustness:
    """Certified bounds on the largest r for which the graph is r-robust.

    ``certificate`` is a pair (S1, S2) of disjoint non-empty sets, neither (upper + 1)-reachable.
    """

    lower: int
    upper: int
    certificate: tuple[tuple[int, ...], tuple[int, ...]]
    method: str
    seconds: float
    notes: list[str] = field(default_factory=list)

    @property
    def exact(self) -> bool:
        return self.lower == self.upper

    def holds(self, r: int) -> bool | None:
        """Whether the graph is r-robust: True / False when certified, None when r lies between the bounds."""
        if r <= self.lower:
            return True
        if r > self.upper:
            return False
        return None

    def to_dict(self) -> dict:
        return {
            "lower": self.lower,
            "upper": self.upper,
            "exact": self.exact,
            "certificate": [list(s) for s in self.certificate],
            "method": self.method,
            "seconds": self.seconds,
            "notes": self.notes,
        }


def _pair(graph: Graph, s1, s2) -> tuple[int, tuple[tuple[int, ...], tuple[int, ...]]]:
    s1, s2 = tuple(sorted(int(i) for i in s1)), tuple(sorted(int(i) for i in s2))
    return max(reachability(graph, s1), reachability(graph, s2)), (s1, s2)


def cheap_bounds(graph: Graph) -> tuple[int, int, tuple]:
    """(lower, upper, certificate) from degrees alone: a lone node against the rest, and two halves."""
    n, deg = graph.n, graph.in_degree
    nodes = np.arange(n)
    if n < 2:
        return 0, 0, ((0,), ())
    candidates = [_pair(graph, [i], np.delete(nodes, i)) for i in np.argsort(deg)[:3]]
    order = np.argsort(deg, kind="stable")  # two halves: nobody has more than ceil(N/2) neighbours across
    candidates.append(_pair(graph, order[::2], order[1::2]))
    upper, cert = min(candidates, key=lambda c: c[0])
    lower = max(0, min(int(deg.min()) - n // 2 + 1, upper))
    return lower, upper, cert


def robustness_dp(graph: Graph) -> tuple[int, tuple]:
    """Exact r(G) by a subset dynamic program over all 2^N sets (N <= DP_MAX_NODES): m(S) for every S, then
    g(T) = min over non-empty S within T of m(S) by a subset-minimum transform, and r = min_S max(m(S), g(~S))."""
    n = graph.n
    if n > DP_MAX_NODES:
        raise ValueError(f"the subset dynamic program handles N <= {DP_MAX_NODES}, got N = {n}")
    masks = np.arange(1 << n, dtype=np.uint32)
    full = np.uint32((1 << n) - 1)
    nbr = (graph.adjacency.astype(np.uint64) << np.arange(n, dtype=np.uint64)).sum(axis=1).astype(np.uint32)
    m = np.zeros(1 << n, dtype=np.int16)
    for i in range(n):
        outside = np.bitwise_count(nbr[i] & ~masks).astype(np.int16)
        m = np.maximum(m, np.where((masks >> np.uint32(i)) & np.uint32(1), outside, 0))
    g = np.where(masks == 0, np.int16(n + 1), m)
    arg = masks.copy()
    for i in range(n):
        g2, a2 = g.reshape(-1, 2, 1 << i), arg.reshape(-1, 2, 1 << i)
        better = g2[:, 0] < g2[:, 1]
        g2[:, 1] = np.where(better, g2[:, 0], g2[:, 1])
        a2[:, 1] = np.where(better, a2[:, 0], a2[:, 1])
    value = np.maximum(m, g[full ^ masks])
    value[0] = value[-1] = n + 1
    s1 = int(np.argmin(value))
    s2 = int(arg[full ^ np.uint32(s1)])
    bits = lambda mask: [i for i in range(n) if mask >> i & 1]  # noqa: E731
    r, cert = _pair(graph, bits(s1), bits(s2))
    return r, cert


def _decide(graph: Graph, r: int, time_limit: float):
    """The decision form of the Usevitch-Panagou programme over z = (b1, b2): is there a pair of disjoint non-empty
    sets with L b_k <= r - 1 (neither r-reachable)? |S1| <= |S2| breaks the symmetry. HiGHS status 0: found,
    2: infeasible (G is r-robust), 1: time limit."""
    n = graph.n
    a = graph.adjacency.astype(float)
    L = np.diag(a.sum(axis=1)) - a
    Z, I = np.zeros((n, n)), np.eye(n)
    one, zero = np.ones((1, n)), np.zeros((1, n))
    A = np.block([[L, Z], [Z, L], [I, I], [one, zero], [zero, one], [one, -one]])
    lb = np.r_[np.full(3 * n, -np.inf), 1, 1, -np.inf]
    ub = np.r_[np.full(2 * n, r - 1.0), np.ones(n), n - 1, n - 1, 0]
    return milp(
        np.zeros(2 * n),
        integrality=np.ones(2 * n),
        bounds=Bounds(0, 1),
        constraints=LinearConstraint(A, lb, ub),
        options={"time_limit": max(time_limit, 0.1), "disp": False},
    )


def robustness(
    graph: Graph,
    time_limit: float = 60.0,
    target: int | None = None,
    method: str = "auto",
    stop_when_settled: bool = False,
) -> Robustness:
    """Certified (lower, upper) bounds on r(G), exact when it is found within ``time_limit`` seconds.

    ``method``: "auto" (dynamic program for N <= DP_MAX_NODES, MILP beyond), "dp" or "milp". The MILP path runs a
    bisection of decision programmes ("is G r-robust?"), which is much faster than the optimisation form on dense
    graphs; with ``target`` the first question is "is G target-robust?", and ``stop_when_settled`` stops once it
    is answered.
    """
    start = time.perf_counter()
    lower, upper, cert = cheap_bounds(graph)
    notes = [f"degree bounds: {lower} <= r <= {upper}"]
    n = graph.n
    if lower == upper:
        return Robustness(lower, upper, cert, "bounds", time.perf_counter() - start, notes)
    if method == "dp" or (method == "auto" and n <= DP_MAX_NODES):
        r, cert = robustness_dp(graph)
        return Robustness(r, r, cert, "dp", time.perf_counter() - start, notes)
    probe = target if target is not None and lower < target <= upper else (lower + upper + 1) // 2
    if stop_when_settled and target is not None and not lower < target <= upper:
        return Robustness(lower, upper, cert, "bounds", time.perf_counter() - start, notes)
    while lower < upper:
        res = _decide(graph, probe, time_limit - (time.perf_counter() - start))
        if res.status == 0:
            value, c = _pair(graph, *_support(res.x, n))
            upper, cert = min((upper, cert), (value, c))
            notes.append(f"r = {probe}: a pair with m(S1), m(S2) <= {value} exists")
        elif res.status == 2:
            lower = probe
            notes.append(f"r = {probe}: no pair defeats it, G is {probe}-robust")
        else:
            notes.append(f"r = {probe}: undecided within the time limit ({res.message})")
            break
        if stop_when_settled and target is not None and (lower >= target or upper < target):
            break
        probe = (lower + upper + 1) // 2
    return Robustness(lower, upper, cert, "milp", time.perf_counter() - start, notes)


def _support(z: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    b = np.round(z[: 2 * n]).astype(bool)
    return np.flatnonzero(b[:n]), np.flatnonzero(b[n:])


_CERTIFIED: dict[tuple[bytes, int], Robustness] = {}


def certify(graph: Graph, r: int, time_limit: float = 60.0) -> Robustness:
    """Bounds that settle "is G r-robust?" when possible within the time limit (settled answers are cached)."""
    key = (graph.adjacency.tobytes() + bytes(str(graph.n), "ascii"), r)
    if key in _CERTIFIED:
        return _CERTIFIED[key]
    result = robustness(graph, time_limit=time_limit, target=r, stop_when_settled=True)
    if result.holds(r) is not None:  # only settled answers are kept: a longer time limit may settle the rest
        _CERTIFIED[key] = result
    return result


def check_robustness(
    graph: Graph, algorithm: str, d: int, f: int, time_limit: float = 60.0, strict: bool = True
) -> Robustness | None:
    """Check the theory's robustness assumption for ``algorithm`` (``Algorithm.robustness_needed``).

    Certified too low: a ConfigurationError naming the condition (a warning when ``strict`` is False). Not
    certifiable within ``time_limit``: a RobustnessWarning. Returns the bounds (None for DGD, which assumes nothing).
    """
    alg = get_algorithm(algorithm)
    if alg.robustness_needed is None:
        return None
    need = alg.robustness_needed(d, f)
    result = certify(graph, need, time_limit)
    condition = f"{alg.name.upper()} needs a {need}-robust graph (d = {d}, F = {f}; {alg.robustness_condition})"
    verdict = result.holds(need)
    if verdict is False:
        s1, s2 = result.certificate
        message = (
            f"{condition}, but this graph is at most {result.upper}-robust: S1 = {list(s1)} and S2 = {list(s2)} are "
            f"both only {result.upper}-reachable. Use a denser graph, a smaller F, or proceed anyway with robustness_check='warn'."
        )
        if strict:
            raise ConfigurationError(message)
        warnings.warn(message, RobustnessWarning, stacklevel=2)
    elif verdict is None:
        warnings.warn(
            f"{condition}; within {time_limit:g} s it was only certified that {result.lower} <= r <= {result.upper}",
            RobustnessWarning,
            stacklevel=2,
        )
    return result
