"""Strongly convex quadratic local functions f_i(x) = 1/2 x'Q_i x + b_i'x.

Each f_i is mu_i-strongly convex with an L_i-Lipschitz gradient (Assumption 'asm: convex'), where mu_i and L_i are the
extreme eigenvalues of the symmetric positive definite Q_i. Its minimiser is x_i* = -Q_i^{-1} b_i. The regular agents'
objective is f(x) = (1/|V_R|) sum_{i in V_R} f_i(x), minimised at x* = -(sum_R Q_i)^{-1} sum_R b_i.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from redgraf_env.errors import ConfigurationError


@dataclass(frozen=True, eq=False)
class Quadratics:
    """Local quadratics of N agents in d dimensions: ``Q`` is N x d x d (symmetric positive definite), ``b`` N x d."""

    Q: np.ndarray
    b: np.ndarray

    def __post_init__(self) -> None:
        """Check Assumption 'asm: convex' for quadratics: finite, shapes N x d x d and N x d, each Q_i symmetric
        positive definite (so f_i is strongly convex with a Lipschitz gradient)."""
        Q, b = np.asarray(self.Q, dtype=float), np.asarray(self.b, dtype=float)
        if Q.ndim != 3 or Q.shape[1] != Q.shape[2] or Q.shape[1] < 1 or b.shape != Q.shape[:2]:
            raise ConfigurationError(
                f"local quadratics need Q of shape (N, d, d) and b of shape (N, d), got {Q.shape} and {b.shape}"
            )
        if not (np.isfinite(Q).all() and np.isfinite(b).all()):
            node = int(np.flatnonzero(~(np.isfinite(Q).all(axis=(1, 2)) & np.isfinite(b).all(axis=1)))[0])
            raise ConfigurationError(f"the local function of node {node} has a non-finite Q_i or b_i")
        asym = np.abs(Q - np.swapaxes(Q, 1, 2)).max(axis=(1, 2)) > 1e-10 * np.maximum(1.0, np.abs(Q).max(axis=(1, 2)))
        if asym.any():
            raise ConfigurationError(f"Q_i of node {int(np.flatnonzero(asym)[0])} is not symmetric")
        mu = np.linalg.eigvalsh(Q)[:, 0]
        if not (mu > 0).all():
            i = int(np.flatnonzero(~(mu > 0))[0])
            raise ConfigurationError(
                f"Q_i of node {i} is not positive definite (smallest eigenvalue {mu[i]:.3g}): f_i must be strongly "
                "convex (Assumption 'asm: convex')"
            )
        object.__setattr__(self, "Q", Q)
        object.__setattr__(self, "b", b)

    @property
    def n(self) -> int:
        return self.Q.shape[0]

    @property
    def d(self) -> int:
        return self.Q.shape[-1]

    @property
    def eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvalsh(self.Q)

    @property
    def mu(self) -> np.ndarray:
        """Strong convexity constants mu_i (smallest eigenvalue of Q_i)."""
        return self.eigenvalues[:, 0]

    @property
    def L(self) -> np.ndarray:
        """Gradient Lipschitz constants L_i (largest eigenvalue of Q_i)."""
        return self.eigenvalues[:, -1]

    @property
    def local_minimisers(self) -> np.ndarray:
        """x_i* = -Q_i^{-1} b_i, N x d."""
        return -np.linalg.solve(self.Q, self.b[..., None])[..., 0]

    def value(self, x: np.ndarray) -> np.ndarray:
        """f_i(x_i) for x of shape (..., N, d)."""
        return 0.5 * np.einsum("...i,...ij,...j->...", x, self.Q, x) + np.einsum("...i,...i->...", self.b, x)

    def minimiser(self, regular: np.ndarray) -> np.ndarray:
        """x* of the average of the regular agents' functions."""
        return -np.linalg.solve(self.Q[regular].sum(axis=0), self.b[regular].sum(axis=0))

    def average_value(self, x: np.ndarray, regular: np.ndarray) -> np.ndarray:
        """f(x) = mean over regular i of f_i(x) for x of shape (..., d)."""
        qbar = self.Q[regular].mean(axis=0)
        bbar = self.b[regular].mean(axis=0)
        return 0.5 * np.einsum("...i,ij,...j->...", x, qbar, x) + x @ bbar


def paper_quadratics(n: int, d: int, rng: np.random.Generator) -> Quadratics:
    """The paper's family ("Q-general"): Q_i = M'M with M = 2.5 U(0,1)^{d x d}, redrawn until lambda_min(Q_i) >= 0.1,
    and b_i ~ U(-2.5, 2.5)^d. Condition numbers are large (seed 44: median about 11, max about 112)."""
    q = np.empty((n, d, d))
    for i in range(n):
        while True:
            m = 2.5 * rng.random((d, d))
            q[i] = m.T @ m
            if np.linalg.eigvalsh(q[i])[0] >= 0.1:
                break
    return Quadratics(q, rng.uniform(-2.5, 2.5, size=(n, d)))


ISOTROPIC_KAPPA = 1.2
"""The default conditioning of the ``isotropic`` family: eigenvalues of Q_i in [1, 1.2], so kappa = L~/mu~ <= 1.2."""


def isotropic_quadratics(n: int, d: int, rng: np.random.Generator, kappa: float = ISOTROPIC_KAPPA) -> Quadratics:
    """Quadratics of set conditioning: Q_i = R_i diag(lambda) R_i' with a random rotation R_i and eigenvalues
    lambda ~ U(1, kappa), and b_i ~ U(-2.5, 2.5)^d as in the paper.

    So mu~ >= 1, L~ <= kappa and L~/mu~ <= kappa. With the default kappa = 1.2 < d/(d-1) for 2 <= d <= 5 the Type-II
    reduction property (Definition 'def: reduction') holds even for CWTM's contraction factor gamma = d, for step
    sizes alpha in ((1 - 1/d)/mu~, 1/L~]; at d = 2 that interval contains (0.5, 0.833], and the ``isotropic``
    scenario's alpha = 0.8 lies inside it. Larger kappa sweeps the conditioning (``redgraf frontier``).
    """
    if not kappa >= 1:
        raise ConfigurationError(f"kappa sets the eigenvalues of Q_i in [1, kappa]: it must be >= 1, got {kappa}")
    q = np.empty((n, d, d))
    for i in range(n):
        rot, _ = np.linalg.qr(rng.standard_normal((d, d)))
        q[i] = (rot * rng.uniform(1.0, kappa, size=d)) @ rot.T
    q = 0.5 * (q + np.swapaxes(q, 1, 2))
    return Quadratics(q, rng.uniform(-2.5, 2.5, size=(n, d)))
