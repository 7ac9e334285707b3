"""A certified bound on what any Byzantine behaviour can do: per regular node a box that provably holds its state.

The bound uses each filter's exact guarantee and the instance itself (graph, Byzantine set, quadratics, step size),
not only the contraction constants of the theory. Write ``B_i[k]`` for a box (per coordinate an interval
[lo, hi]) that holds x_i[k] whatever the Byzantine nodes sent before step k, and ``N_i`` for i's regular
in-neighbours with i itself. Three guarantees, each holding for every averaging-weight draw (positive weights):

- **Range** (CWTM, SDMMFD, RVO, the coordinate-wise median): x~_i[k] lies, coordinate by coordinate, inside the range
  of the regular values it received. W-MSR (CWTM's trim of the F largest values above the own value and the F
  smallest below) keeps a Byzantine value v only when the F values removed above it (at most F - 1 of them
  Byzantine, v being one) hold a regular value >= v, and likewise below; SDMMFD's ``full_mm_filt`` trims F per side
  in every coordinate of what the distance filter kept, so the same count holds coordinate by coordinate; RVO's
  safe point lies in the regular values' convex hull (``safe_point``), whose box is their range; the median of at
  least 2F + 1 values with at most F Byzantine lies between two regular ones. A weighted average of kept values stays
  in their range. So x~_i[k] in box(N_i, k) := [min_{j in N_i} lo_j, max_{j in N_i} hi_j].
- **Distance** (SDFD): the distance filter drops the F values farthest from y_i[k]; a kept Byzantine value is no
  farther from y_i than some dropped regular one, so every kept value, and their average, lies in the ball of radius
  rho_i = max_{j in N_i} ||x_j[k] - y_i[k]|| around y_i[k]. The auxiliary y is CWTM without a gradient step, so
  y_i[k] lies in the range boxes Y_i[k] iterated from y_i[0] = x_i* (the range guarantee above). Hence x~_i[k] in
  Y_i[k] grown by rho_i, rho_i bounded by the farthest points of the boxes B_j[k] and Y_i[k].
- **The gradient step** is affine for quadratics: x_i[k+1] = A_i x~_i[k] - alpha b_i, A_i = I - alpha Q_i; the image
  of a box with centre c and half-widths r lies in the box with centre A_i c - alpha b_i and half-widths |A_i| r
  (|.| entrywise), rounded outward.

With **uniform weights** CWTM's output is the mean of what W-MSR keeps, and a count bounds it more tightly (per
coordinate; the lower end is the same with signs flipped). Sort the upper ends of N_i's boxes, h_(1) >= ... >=
h_(p). W-MSR removes a value from the top only when it is among the F largest above the own value, so the regular
values removed from the top are the a largest regular ones (a <= F), those removed from the bottom the c smallest
(c <= F), and the kept regular values are the ones ranked a+1 .. p-c; a kept Byzantine value (beta of them, at most
b_i, the node's Byzantine in-neighbours) is at most the a-th largest regular value (the largest when a = 0: then
everything above the own value was removed). The removed Byzantine values, b_i - beta, fit in the 2F - a - c
removals left. Order statistics grow with each value, so
x~_i <= max over (a, c, beta) of (h_(a+1) + ... + h_(p-c) + beta h_(max(a, 1))) / (p - a - c + beta).

The same count bounds SDMMFD's uniform mean, coordinate by coordinate, with up to F(2d - 1) values more removed
(its distance filter's F and the other coordinates' trims, 2F each): the kept regular values, sorted, are still
each at most the (a + i)-th largest regular one, so the bound removes the extra ones from the bottom (or spends them
on Byzantine values). RVO in d = 1 has its own rule: the safe point is the midpoint of the (F+1)-th smallest and
largest received values (``safe_point``), which grows with every value, so its largest is reached with the regular
values at their upper ends and the b_i Byzantine ones above everything: ((F+1-b_i)-th largest regular upper end +
(F+1)-th smallest regular upper end) / 2, for every weight draw (RVO has no weights).

Iterating from a box that holds x[0] (a point, or the recipe's initial range) gives a box per node and step:
**every** trajectory stays inside, so max_i max_{x in B_i[k]} ||x - x*|| bounds max_i ||x_i[k] - x*|| at every step
k, and its limit (the iteration converges when max_i ||(|A_i|)||_inf < 1) bounds the limsup. It holds for every
weight draw, so it cannot go below the box of the regular minimisers' hull (a node can put almost all its weight on
one kept value). DGD and the wider field's aggregators (Krum, geometric median, clipping, IOS) have no such guarantee
and get no certificate.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from redgraf_env.algorithms import Algorithm, get_algorithm
from redgraf_env.errors import ConfigurationError
from redgraf_env.functions import Quadratics
from redgraf_env.scenario import STATE_LIMIT, Scenario

RANGE = ("cwtm", "sdmmfd", "rvo", "cwmed")
"""Filters whose output lies in the range of the regular values received (module docstring)."""
DISTANCE = ("sdfd",)
"""Filters whose output lies in a ball around the own auxiliary value y_i."""
KINDS = {"random": "every weight draw", "uniform": "uniform weights"}
"""What the bound holds for (beside every Byzantine behaviour): every draw of positive averaging weights, or the
uniform weights (where CWTM's count applies; the other filters' bound is the every-draw one)."""
ROUNDING = 8 * np.finfo(float).eps
"""Relative outward rounding of every box (the arithmetic of the affine image is floating point)."""


@dataclass(frozen=True)
class Certificate:
    """Boxes that hold every regular state, and the bounds they give.

    ``lo`` / ``hi`` (N, d): the boxes of the last step computed (Byzantine rows NaN); ``per_step`` (steps + 1,):
    the bound on max_i ||x_i[k] - x*|| at each step from the start box; ``bound`` the same at the limit (inf when the
    iteration diverges), ``bound_xc`` on max_i ||x_i - c*|| (CWTM and RVO, whose contraction centre is c*; None
    otherwise); ``rate`` max_i ||(|I - alpha Q_i|)||_inf (the iteration contracts when it is below 1)."""

    algorithm: str
    guarantee: str
    kind: str
    lo: np.ndarray
    hi: np.ndarray
    per_step: np.ndarray
    bound: float
    bound_xc: float | None
    converged: bool
    iterations: int
    rate: float
    seconds: float

    def summary(self) -> dict:
        """The figures, without the boxes (JSON-ready)."""
        return {
            "algorithm": self.algorithm,
            "guarantee": self.guarantee,
            "kind": self.kind,
            "certified": self.bound,
            "certified_xc": self.bound_xc,
            "converged": self.converged,
            "iterations": self.iterations,
            "rate": self.rate,
            "seconds": self.seconds,
        }


def _counted(name: str, weights: str, d: int, f: int):
    """The sharper bound on the filter's output for these weights, or None: CWTM's count and SDMMFD's (its distance
    filter and its other coordinates' trims remove up to F(2d - 1) values more) with uniform weights, RVO's safe
    point in d = 1 (no weights)."""
    if weights == "uniform" and name == "cwtm":
        return _trimmed_mean_top
    if weights == "uniform" and name == "sdmmfd":
        return lambda lo, hi, hears, n_byz, f: _trimmed_mean_top(lo, hi, hears, n_byz, f, extra=f * (2 * d - 1))
    if name == "rvo" and d == 1:
        return _safe_point_top
    return None


def guarantee(algorithm: str | Algorithm) -> str | None:
    """ "range", "distance" or None (no certificate) for a filter."""
    name = get_algorithm(algorithm).name
    return "range" if name in RANGE else "distance" if name in DISTANCE else None


def farthest(lo: np.ndarray, hi: np.ndarray, point: np.ndarray) -> np.ndarray:
    """max_{x in [lo, hi]} ||x - point|| per box (the corner farthest from ``point``)."""
    return np.sqrt(np.square(np.maximum(np.abs(lo - point), np.abs(hi - point))).sum(-1))


def _received(lo: np.ndarray, hi: np.ndarray, hears: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per node the box of what it hears from the regular nodes: [min lo_j, max hi_j] over its N_i."""
    mask = hears[:, :, None]
    return np.where(mask, lo[None], np.inf).min(1), np.where(mask, hi[None], -np.inf).max(1)


def _outward(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pad = ROUNDING * (np.maximum(np.abs(lo), np.abs(hi)) + 1.0)
    return lo - pad, hi + pad


def certify(
    scenario: Scenario,
    algorithm: str | Algorithm,
    alpha: float | None = None,
    x0: np.ndarray | None = None,
    steps: int | None = None,
    weights: str = "random",
    tol: float = 1e-12,
    max_steps: int = 200_000,
) -> Certificate:
    """The certificate of ``algorithm`` on ``scenario`` (module docstring). ``x0`` (N, d): the start, else the
    recipe's initial range [init_low, init_high]^d; ``steps``: iterate exactly that many steps (the bound at step
    ``steps``), else until the boxes move by less than ``tol`` (relative) or ``max_steps``; ``weights``: "random"
    (the bound holds for every draw) or "uniform" (CWTM's count applies)."""
    started = time.perf_counter()
    alg = get_algorithm(algorithm)
    kind = guarantee(alg)
    if kind is None:
        raise ConfigurationError(
            f"{alg.name} has no certified bound: its output is not confined by the regular values it receives "
            f"(certified filters: {', '.join((*RANGE, *DISTANCE))})"
        )
    if weights not in KINDS:
        raise ConfigurationError(f"weights must be one of {tuple(KINDS)}, got {weights!r}")
    counted = _counted(alg.name, weights, scenario.d, scenario.F)
    fn = scenario.functions
    if not isinstance(fn, Quadratics):
        raise ConfigurationError("the certified bound needs quadratic local functions (its gradient step is affine)")
    alpha = scenario.alpha if alpha is None else float(alpha)
    reg, d = scenario.regular, scenario.d
    hears = (scenario.graph.adjacency.astype(bool) | np.eye(scenario.n, dtype=bool)) & reg[None, :]
    A = np.eye(d) - alpha * fn.Q  # (N, d, d)
    shift = -alpha * fn.b
    rate = float(np.abs(A[reg]).sum(-1).max())
    n_byz = (scenario.graph.adjacency.astype(bool) & scenario.byzantine[None, :]).sum(1)
    if x0 is None:
        spec = scenario.spec
        lo, hi = np.full((scenario.n, d), float(spec.init_low)), np.full((scenario.n, d), float(spec.init_high))
    else:
        lo = hi = np.asarray(x0, dtype=float).reshape(scenario.n, d)
    ylo = yhi = fn.local_minimisers.astype(float)
    x_star, c_star = scenario.x_star, scenario.min_enclosing_ball[0]
    per_step = [float(farthest(lo, hi, x_star)[reg].max())]
    converged, k = False, 0
    while k < (max_steps if steps is None else steps):
        if kind == "range":
            tlo, thi = _received(lo, hi, hears)
            if counted is not None:
                tlo = np.maximum(tlo, -counted(-hi, -lo, hears, n_byz, scenario.F))
                thi = np.minimum(thi, counted(lo, hi, hears, n_byz, scenario.F))
        else:
            rho = _distance_radius(lo, hi, ylo, yhi, hears)
            tlo, thi = ylo - rho[:, None], yhi + rho[:, None]
            ylo, yhi = _outward(*_received(ylo, yhi, hears))
        centre, half = (tlo + thi) / 2, (thi - tlo) / 2
        c = np.einsum("nij,nj->ni", A, centre) + shift
        r = np.einsum("nij,nj->ni", np.abs(A), half)
        new_lo, new_hi = _outward(c - r, c + r)
        k += 1
        scale = np.maximum(np.abs(new_lo[reg]), np.abs(new_hi[reg])).max() + 1.0
        moved = max(np.abs(new_lo - lo)[reg].max(), np.abs(new_hi - hi)[reg].max())
        lo, hi = new_lo, new_hi
        per_step.append(float(farthest(lo, hi, x_star)[reg].max()))
        if not np.isfinite(scale) or scale > STATE_LIMIT:
            break
        if steps is None and moved <= tol * scale:
            converged = True
            break
    diverged = not np.isfinite(per_step[-1]) or per_step[-1] > STATE_LIMIT
    lo, hi = np.where(reg[:, None], lo, np.nan), np.where(reg[:, None], hi, np.nan)
    bound = float("inf") if diverged else per_step[-1]
    xc = alg.centre == "c*" and not diverged
    return Certificate(
        algorithm=alg.name,
        guarantee=kind,
        kind=KINDS["uniform" if counted is not None and alg.name != "rvo" else "random"],
        lo=lo,
        hi=hi,
        per_step=np.array(per_step),
        bound=bound,
        bound_xc=float(farthest(lo, hi, c_star)[reg].max()) if xc else None,
        converged=converged,
        iterations=k,
        rate=rate,
        seconds=time.perf_counter() - started,
    )


def _distance_radius(lo, hi, ylo, yhi, hears) -> np.ndarray:
    """rho_i = max over j in N_i of the farthest distance between a point of B_j and a point of Y_i."""
    gap = np.maximum(np.abs(hi[None, :, :] - ylo[:, None, :]), np.abs(yhi[:, None, :] - lo[None, :, :]))  # (i, j, d)
    far = np.sqrt(np.square(gap).sum(-1))
    return np.where(hears, far, -np.inf).max(1)


def _trimmed_mean_top(
    lo: np.ndarray, hi: np.ndarray, hears: np.ndarray, n_byz: np.ndarray, f: int, extra: int = 0
) -> np.ndarray:
    """Per node and coordinate, the largest mean of what W-MSR can keep with uniform weights (module docstring):
    (N, d) from the boxes of the regular values each node hears. ``extra``: values some other stage may remove
    besides (SDMMFD's distance filter and its other coordinates' trims), counted as regular ones removed from the
    bottom or as Byzantine ones removed."""
    top = -np.sort(-np.where(hears[:, :, None], hi[None], -np.inf), axis=1)  # (i, rank, d), the regular ones first
    p = hears.sum(1)  # regular values heard, the own one included
    ranked = np.where(np.isfinite(top), top, 0.0)
    csum = np.concatenate([np.zeros_like(ranked[:, :1]), np.cumsum(ranked, axis=1)], axis=1)  # csum[:, k] = top k
    rows = np.arange(len(p))
    best = np.full(top[:, 0].shape, -np.inf)
    for a in range(f + 1):
        for c in range(f + extra + 1):
            kept = p - a - c
            for beta in range(int(n_byz.max()) + 1):
                ok = (kept >= 1) & (beta <= n_byz) & (n_byz - beta <= 2 * f + extra - a - c)
                if not ok.any():
                    continue
                regular_sum = csum[rows, np.clip(p - c, 0, None)] - csum[:, a]
                cap = top[:, max(a, 1) - 1]
                mean = (regular_sum + beta * cap) / np.maximum(kept + beta, 1)[:, None]
                best = np.where(ok[:, None], np.maximum(best, mean), best)
    return best


def _safe_point_top(lo: np.ndarray, hi: np.ndarray, hears: np.ndarray, n_byz: np.ndarray, f: int) -> np.ndarray:
    """d = 1: the largest safe point, the midpoint of the (F+1)-th smallest and largest received values, which grows
    with every value: the regular ones at their upper ends, the Byzantine ones above everything."""
    top = -np.sort(-np.where(hears[:, :, None], hi[None], -np.inf), axis=1)
    p, rows = hears.sum(1), np.arange(len(hears))
    high = top[rows, np.clip(f - n_byz, 0, None)]  # the (F+1)-th largest: the (F+1-b)-th largest regular one
    low = top[rows, np.clip(p - f - 1, 0, None)]  # the (F+1)-th smallest: a regular one
    return (high + low) / 2
