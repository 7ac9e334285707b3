"""The quantities of Section 5 for a scenario, an algorithm and a step size, with the conditions they need.

Symbols (each defined once, here):

- F: the F-local model's bound on Byzantine in-neighbours of a regular node (Assumption 'asm: robust').
- alpha: the constant step size; mu~ = min_R mu_i, L~ = max_R L_i, kappa = L~/mu~, alpha~ = alpha mu~.
- gamma: the contraction factor and x_c the contraction centre of the states contraction property
  ||x~_i[k] - x_c|| <= sqrt(gamma) max_j ||x_j[k] - x_c|| + c[k] (Definition 'def: contraction'). By Theorem
  'thm: contraction': CWTM (c*, d), RVO (c*, 1), SDMMFD and SDFD (y[inf], 1).
- c*, r*: centre and radius of the minimum enclosing ball of the regular local minimisers x_i*.
- r_c = max_R ||x_c - x_i*|| ('def: x_c distance'); Lemma 'lem: radius-c': r_c <= r* for CWTM/RVO and
  r_c <= sqrt(d)(r* + eps*) + r* for SDMMFD/SDFD (eps* = 0 here since y_i[0] = x_i*).
- beta = sqrt(1 - alpha mu~) ('def: beta'); the convergence rate is beta sqrt(gamma).
- R* = r_c sqrt(alpha L~) / (1 - beta sqrt(gamma)), the convergence radius of Proposition 'prop: convergence':
  limsup ||x_i[k] - x_c|| <= R* under the reduction property of Type-I or Type-II; under Type-II, Theorem
  'thm: main-convergence' adds limsup ||x_i[k] - x*|| <= 2R*.
- R_norm, D_norm: the normalised radius and consensus diameter ('def: norm-conv', 'def: norm-cons').
- C, the quadratic cap (ours, docs/stress_science.md): for quadratics the step is exactly
  x_i[k+1] - x_c = (I - alpha Q_i)(x~_i[k] - x_c) + alpha Q_i (x_i* - x_c), and for alpha <= 1/L~ the two norms are
  at most 1 - alpha mu~ and alpha L~ (for any twice-differentiable f_i, the logistic losses included, the same holds
  with the Hessian averaged over the segment from x_i* to x~_i[k] in place of Q_i, whose spectrum lies in
  [mu_i, L_i]), so with the contraction (c[k] = 0), M[k] = max_R ||x_i[k] - x_c|| obeys
  M[k+1] <= q_C M[k] + alpha L~ r_c, q_C = (1 - alpha mu~) sqrt(gamma). Where q_C < 1 this caps
  limsup M[k] <= C = alpha L~ r_c / (1 - q_C), never above R* (q_C <= beta sqrt(gamma), alpha L~ <= sqrt(alpha L~)).
- The any-time bounds: unfolding either recursion from M[0] gives, at every step k where c[k] = 0 (CWTM, RVO),
  M[k] <= q^k M[0] + drive (1 - q^k) / (1 - q): the paper's (proof of Proposition 'prop: convergence', q = beta
  sqrt(gamma), drive = r_c sqrt(alpha L~)) and the cap's (q = q_C, drive = alpha L~ r_c). Both need only
  alpha <= 1/L~, not the reduction property.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from redgraf_env.algorithms import Algorithm, get_algorithm
from redgraf_env.scenario import Scenario


def rate(gamma: float, alpha_t: float) -> float:
    """rate(gamma, alpha~) = sqrt(gamma) sqrt(1 - alpha~) ('def: norm-conv')."""
    return math.sqrt(gamma) * math.sqrt(1.0 - alpha_t)


def radius_norm(gamma: float, alpha_t: float) -> float:
    """R_norm(gamma, alpha~) = sqrt(alpha~) / (1 - sqrt(gamma) sqrt(1 - alpha~)) = R* / (r_c sqrt(kappa))."""
    return math.sqrt(alpha_t) / (1.0 - rate(gamma, alpha_t))


def diameter_norm(kappa: float, gamma: float, alpha_t: float) -> float:
    """D_norm(kappa, gamma, alpha~) = kappa alpha~ (1 + sqrt(kappa gamma) R_norm) ('def: norm-cons')."""
    return kappa * alpha_t * (1.0 + math.sqrt(kappa * gamma) * radius_norm(gamma, alpha_t))


def cap_rate(gamma: float, alpha: float, mu: float) -> float:
    """q_C = (1 - alpha mu~) sqrt(gamma), the contraction per step of the quadratic cap (module docstring)."""
    return (1.0 - alpha * mu) * math.sqrt(gamma)


def anytime_bound(M0: np.ndarray, steps: int, q: np.ndarray, drive: np.ndarray) -> np.ndarray:
    """q^k M[0] + drive sum_{s<k} q^s for k = 0..steps: (steps + 1, B) from per-network M[0], q and drive (B,)."""
    k = np.arange(steps + 1, dtype=float)[:, None]
    q = np.broadcast_to(np.asarray(q, dtype=float), np.shape(M0))
    power = q[None] ** k
    unit = np.isclose(q, 1.0, rtol=0.0, atol=1e-15)
    geometric = np.where(unit[None], k, (1.0 - power) / np.where(unit, 0.5, 1.0 - q)[None])
    return power * np.asarray(M0)[None] + np.asarray(drive)[None] * geometric


def reduction_type(gamma: float, alpha: float, mu: float, L: float) -> tuple[str | None, str]:
    """Which reduction property ('def: reduction') holds, and why (or why not)."""
    if alpha <= 0 or alpha > 1.0 / L:
        return None, f"alpha = {alpha:g} is outside (0, 1/L~] = (0, {1.0 / L:.4g}]"
    if gamma < 1:
        return "I", f"gamma = {gamma:g} < 1 and alpha <= 1/L~"
    upper = 1.0 / (1.0 - mu / L) if mu < L else math.inf
    if gamma >= upper:
        return None, (
            f"Type-II needs gamma < 1/(1 - mu~/L~) = {upper:.4g} (kappa < gamma/(gamma-1)), but gamma = {gamma:g} "
            f"and kappa = {L / mu:.4g}"
        )
    low = (1.0 - 1.0 / gamma) / mu
    if alpha <= low:
        return None, f"Type-II needs alpha in ((1 - 1/gamma)/mu~, 1/L~] = ({low:.4g}, {1.0 / L:.4g}], got {alpha:g}"
    return "II", f"gamma = {gamma:g} in [1, {upper:.4g}) and alpha in ({low:.4g}, {1.0 / L:.4g}]"


@dataclass(frozen=True)
class Theory:
    """The theory's quantities for one (scenario, algorithm, alpha); ``R_star`` is None when it does not apply."""

    algorithm: str
    alpha: float
    d: int
    F: int
    mu: float
    L: float
    kappa: float
    gamma: float | None
    beta: float
    rate: float | None
    c_star: list[float]
    r_star: float
    x_c: list[float] | None
    x_c_source: str
    r_c: float | None
    r_c_bound: float | None
    reduction: str | None
    reduction_reason: str
    R_star: float | None
    R_star_bound: float | None
    two_R_star: float | None
    R_norm: float | None
    D_norm: float | None
    cap: float | None  # C with this r_c (None where alpha > 1/L~ or q_C >= 1)
    cap_bound: float | None  # C with the a-priori r_c bound
    cap_rate: float | None
    anytime: bool  # c[k] = 0 and alpha <= 1/L~: the any-time bounds hold at every step
    robustness_needed: int | None
    reason: str

    def to_dict(self) -> dict:
        return asdict(self)

    @property
    def radius_factor(self) -> float:
        """R* / r_c = sqrt(alpha L~) / (1 - beta sqrt(gamma)) where a reduction property holds, else NaN: R* for any
        contraction centre x_c is this factor times r_c = max_R ||x_c - x_i*||."""
        return math.nan if self.R_star is None else self.R_star / self.r_c

    @property
    def cap_factor(self) -> float:
        """C / r_c = alpha L~ / (1 - q_C) where the quadratic cap applies, else NaN."""
        return math.nan if self.cap is None else self.cap / self.r_c


def analyse(
    scenario: Scenario, algorithm: str | Algorithm, alpha: float | None = None, y_inf: np.ndarray | None = None
) -> Theory:
    """Compute and explain the theory's quantities.

    For SDMMFD/SDFD the contraction centre is y[inf], which only a run reveals: pass its estimate ``y_inf`` (e.g. the
    final mean of the regular y_i). Without it, r_c falls back to the Lemma 'lem: radius-c' bound.
    """
    facts = get_algorithm(algorithm)
    alg = facts.name
    alpha = scenario.alpha if alpha is None else float(alpha)
    reg = scenario.regular
    fn = scenario.functions
    mu, L = float(fn.mu[reg].min()), float(fn.L[reg].max())
    d, f = scenario.d, scenario.F
    xs = scenario.local_minimisers[reg]
    c_star, r_star = scenario.min_enclosing_ball
    beta = math.sqrt(max(1.0 - alpha * mu, 0.0))
    common = dict(
        algorithm=alg,
        alpha=alpha,
        d=d,
        F=f,
        mu=mu,
        L=L,
        kappa=L / mu,
        beta=beta,
        c_star=c_star.tolist(),
        r_star=r_star,
    )
    if facts.gamma is None:
        return Theory(
            **common,
            gamma=None,
            rate=None,
            x_c=None,
            x_c_source="none",
            r_c=None,
            r_c_bound=None,
            reduction=None,
            reduction_reason="no states contraction property",
            R_star=None,
            R_star_bound=None,
            two_R_star=None,
            R_norm=None,
            D_norm=None,
            cap=None,
            cap_bound=None,
            cap_rate=None,
            anytime=False,
            robustness_needed=None,
            reason=f"{alg} is not covered by Theorem 'thm: contraction' (no states contraction property, no gamma), so R* does not apply",
        )
    gamma = facts.gamma(d)
    if facts.centre == "y[inf]":
        r_c_bound = math.sqrt(d) * r_star + r_star
        if y_inf is None:
            x_c, source, r_c = None, "y[inf] (not estimated: r_c from the Lemma 'lem: radius-c' bound)", r_c_bound
        else:
            x_c, source = np.asarray(y_inf, dtype=float), "y[inf], estimated from the run"
            r_c = float(np.linalg.norm(xs - x_c, axis=1).max())
    else:
        x_c, source, r_c_bound = c_star, "c* (centre of the minimum enclosing ball of the regular x_i*)", r_star
        r_c = r_star
    kind, why = reduction_type(gamma, alpha, mu, L)
    alpha_t = alpha * mu
    applies = kind is not None
    r_norm = radius_norm(gamma, alpha_t) if applies else None
    R = r_c * math.sqrt(alpha * L) / (1.0 - beta * math.sqrt(gamma)) if applies else None
    R_bound = r_c_bound * math.sqrt(alpha * L) / (1.0 - beta * math.sqrt(gamma)) if applies else None
    in_domain = 0 < alpha <= 1.0 / L
    q_c = cap_rate(gamma, alpha, mu)
    has_cap = in_domain and q_c < 1
    cap = alpha * L * r_c / (1.0 - q_c) if has_cap else None
    cap_bound = alpha * L * r_c_bound / (1.0 - q_c) if has_cap else None
    reason = (
        f"Type-{kind} reduction property holds: {why}"
        if applies
        else f"R* does not apply: no reduction property ({why})"
    )
    return Theory(
        **common,
        gamma=gamma,
        rate=beta * math.sqrt(gamma),
        x_c=None if x_c is None else list(map(float, x_c)),
        x_c_source=source,
        r_c=r_c,
        r_c_bound=r_c_bound,
        reduction=kind,
        reduction_reason=why,
        R_star=R,
        R_star_bound=R_bound,
        two_R_star=2 * R if kind == "II" else None,
        R_norm=r_norm,
        D_norm=diameter_norm(L / mu, gamma, alpha_t) if applies else None,
        cap=cap,
        cap_bound=cap_bound,
        cap_rate=q_c if in_domain else None,
        anytime=in_domain and facts.centre != "y[inf]",
        robustness_needed=facts.robustness_needed(d, f),
        reason=reason,
    )


def radius_factor(scenario: Scenario, algorithm: str | Algorithm, alpha: float | None = None) -> float:
    """``Theory.radius_factor`` of (scenario, algorithm, alpha)."""
    return analyse(scenario, algorithm, alpha).radius_factor


def cap_factor(scenario: Scenario, algorithm: str | Algorithm, alpha: float | None = None) -> float:
    """``Theory.cap_factor`` of (scenario, algorithm, alpha)."""
    return analyse(scenario, algorithm, alpha).cap_factor
