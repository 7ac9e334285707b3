"""Local functions f_i of the N agents: strongly convex quadratics (the paper's) and L2-regularised logistic losses.

Every family offers what the simulator, the scenarios and the theory read (``LocalFunctions``): the constants mu_i
(strong convexity) and L_i (gradient Lipschitz constant) of Assumption 'asm: convex', the batched gradient, the local
minimisers x_i* and the minimiser x* of the regular agents' average f(x) = (1/|V_R|) sum_{i in V_R} f_i(x). Arrays may
carry leading batch axes (``stack`` puts B instances of one family side by side for the simulator).

- ``Quadratics``: f_i(x) = 1/2 x'Q_i x + b_i'x; least squares on data is one (``redgraf_env.datasets``).
- ``Logistic``: f_i(x) = sum_j w_ij log(1 + exp(-y_ij a_ij'x)) + lam/2 ||x||^2 over the node's shard of a data set.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.special import expit

from redgraf_env.errors import ConfigurationError


class LocalFunctions(Protocol):
    """What a family of local functions offers (arrays (..., N, d) for states; ``regular`` a mask over N)."""

    @property
    def n(self) -> int: ...
    @property
    def d(self) -> int: ...
    @property
    def mu(self) -> np.ndarray: ...
    @property
    def L(self) -> np.ndarray: ...
    @property
    def local_minimisers(self) -> np.ndarray: ...
    def value(self, x: np.ndarray) -> np.ndarray: ...
    def gradient(self, x: np.ndarray) -> np.ndarray: ...
    def minimiser(self, regular: np.ndarray) -> np.ndarray: ...
    def arrays(self) -> dict[str, np.ndarray]: ...


def average_value(functions: LocalFunctions, x: np.ndarray, regular: np.ndarray) -> np.ndarray:
    """f(x) = mean over regular i of f_i(x) for x of shape (..., d), every node evaluated at the same x; ``regular``
    is (N,) or, for stacked functions, (B, N)."""
    x = np.asarray(x, dtype=float)
    values = functions.value(np.broadcast_to(x[..., None, :], (*x.shape[:-1], functions.n, functions.d)))
    return np.where(regular, values, 0.0).sum(axis=-1) / regular.sum(axis=-1)


def stack(functions: Sequence[LocalFunctions]) -> LocalFunctions:
    """B instances' functions of one family side by side (a leading batch axis), for ``Network``."""
    kinds = {type(f) for f in functions}
    if len(kinds) != 1:
        raise ConfigurationError(
            f"a batch needs instances of one family of local functions, got {sorted(k.__name__ for k in kinds)}"
        )
    return kinds.pop().stack(functions)


def from_arrays(data) -> LocalFunctions:
    """The local functions stored in an instance file's arrays (``Quadratics.arrays`` / ``Logistic.arrays``)."""
    files = set(data.keys())  # a dict or an open .npz file (a mapping)
    if {"Q", "b"} <= files:
        return Quadratics(data["Q"], data["b"])
    if {"features", "labels", "weights", "reg"} <= files:
        test = {k: data[k] for k in ("test_features", "test_labels") if k in files}
        return Logistic(data["features"], data["labels"], data["weights"], float(data["reg"]), **test)
    raise ConfigurationError(
        "the instance holds no local functions: it needs Q and b (quadratics) or features, labels, weights and reg "
        "(logistic losses)"
    )


@dataclass(frozen=True, eq=False)
class Quadratics:
    """f_i(x) = 1/2 x'Q_i x + b_i'x: ``Q`` is (..., N, d, d) symmetric positive definite, ``b`` (..., N, d).

    mu_i and L_i are the extreme eigenvalues of Q_i, x_i* = -Q_i^{-1} b_i and x* = -(sum_R Q_i)^{-1} sum_R b_i."""

    Q: np.ndarray
    b: np.ndarray

    def __post_init__(self) -> None:
        """Check Assumption 'asm: convex' for quadratics: finite, shapes (..., N, d, d) and (..., N, d), each Q_i
        symmetric positive definite (so f_i is strongly convex with a Lipschitz gradient)."""
        Q, b = np.asarray(self.Q, dtype=float), np.asarray(self.b, dtype=float)
        if Q.ndim < 3 or Q.shape[-1] != Q.shape[-2] or Q.shape[-1] < 1 or b.shape != Q.shape[:-1]:
            raise ConfigurationError(
                f"local quadratics need Q of shape (N, d, d) and b of shape (N, d), got {Q.shape} and {b.shape}"
            )
        node = lambda bad: int(np.flatnonzero(bad)[0] % Q.shape[-3])  # noqa: E731
        finite = np.isfinite(Q).all(axis=(-2, -1)) & np.isfinite(b).all(axis=-1)
        if not finite.all():
            raise ConfigurationError(f"the local function of node {node(~finite)} has a non-finite Q_i or b_i")
        scale = np.maximum(1.0, np.abs(Q).max(axis=(-2, -1)))
        asym = np.abs(Q - np.swapaxes(Q, -1, -2)).max(axis=(-2, -1)) > 1e-10 * scale
        if asym.any():
            raise ConfigurationError(f"Q_i of node {node(asym)} is not symmetric")
        mu = np.linalg.eigvalsh(Q)[..., 0]
        if not (mu > 0).all():
            raise ConfigurationError(
                f"Q_i of node {node(~(mu > 0))} is not positive definite (smallest eigenvalue "
                f"{mu[~(mu > 0)].flat[0]:.3g}): f_i must be strongly convex (Assumption 'asm: convex')"
            )
        object.__setattr__(self, "Q", Q)
        object.__setattr__(self, "b", b)

    @property
    def n(self) -> int:
        return self.Q.shape[-3]

    @property
    def d(self) -> int:
        return self.Q.shape[-1]

    @property
    def eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvalsh(self.Q)

    @property
    def mu(self) -> np.ndarray:
        """Strong convexity constants mu_i (smallest eigenvalue of Q_i)."""
        return self.eigenvalues[..., 0]

    @property
    def L(self) -> np.ndarray:
        """Gradient Lipschitz constants L_i (largest eigenvalue of Q_i)."""
        return self.eigenvalues[..., -1]

    @property
    def local_minimisers(self) -> np.ndarray:
        """x_i* = -Q_i^{-1} b_i, (..., N, d)."""
        return -np.linalg.solve(self.Q, self.b[..., None])[..., 0]

    def value(self, x: np.ndarray) -> np.ndarray:
        """f_i(x_i) for x of shape (..., N, d)."""
        return 0.5 * np.einsum("...i,...ij,...j->...", x, self.Q, x) + np.einsum("...i,...i->...", self.b, x)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """grad f_i(x_i) = Q_i x_i + b_i for x of shape (..., N, d); the products summed over j in order (as the fused
        step does, so the two agree bit for bit in every dimension)."""
        g = self.Q[..., 0] * x[..., None, 0]
        for j in range(1, x.shape[-1]):
            g = g + self.Q[..., j] * x[..., None, j]
        return g + self.b

    def minimiser(self, regular: np.ndarray) -> np.ndarray:
        """x* of the average of the regular agents' functions (unbatched)."""
        return -np.linalg.solve(self.Q[regular].sum(axis=0), self.b[regular].sum(axis=0))

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays an instance file stores (``redgraf_env.instance``)."""
        return {"Q": self.Q, "b": self.b}

    @classmethod
    def stack(cls, functions: Sequence[Quadratics]) -> Quadratics:
        return cls(np.stack([f.Q for f in functions]), np.stack([f.b for f in functions]))


@dataclass(frozen=True, eq=False)
class Logistic:
    """L2-regularised logistic losses f_i(x) = sum_j w_ij log(1 + exp(-y_ij a_ij'x)) + lam/2 ||x||^2.

    ``features`` a_ij (..., N, m, d) (a node's shard, padded to m samples), ``labels`` y_ij in {-1, +1} (..., N, m),
    ``weights`` w_ij >= 0 (..., N, m) summing to 1 over each node's shard (0 on padding), ``reg`` = lam > 0. The
    Hessian sum_j w_ij s_ij (1 - s_ij) a_ij a_ij' + lam I (s = the sigmoid of a_ij'x) lies between lam I and
    (lam + lambda_max(sum_j w_ij a_ij a_ij') / 4) I, so mu_i = lam and L_i = lam + lambda_max(...) / 4. The optional
    held-out set (``test_features`` (..., T, d), ``test_labels`` (..., T)) gives the test accuracy of a model x.
    Minimisers are computed by damped Newton to a gradient of at most ``NEWTON_TOL``.
    """

    features: np.ndarray
    labels: np.ndarray
    weights: np.ndarray
    reg: float
    test_features: np.ndarray | None = None
    test_labels: np.ndarray | None = None

    def __post_init__(self) -> None:
        """Check the shapes, finite data, labels in {-1, +1}, a probability vector of weights per node and lam > 0
        (which makes each f_i strongly convex: Assumption 'asm: convex')."""
        A, y, w = (np.asarray(v, dtype=float) for v in (self.features, self.labels, self.weights))
        if A.ndim < 3 or y.shape != A.shape[:-1] or w.shape != y.shape or A.shape[-1] < 1:
            raise ConfigurationError(
                "logistic losses need features (N, m, d), labels (N, m) and weights (N, m), got "
                f"{A.shape}, {y.shape} and {w.shape}"
            )
        if not (np.isfinite(A).all() and np.isfinite(w).all()):
            raise ConfigurationError("the logistic losses' features and weights must be finite")
        if not np.isin(y, (-1.0, 1.0)).all():
            raise ConfigurationError("logistic labels must be -1 or +1")
        if (w < 0).any() or not np.allclose(w.sum(axis=-1), 1.0, rtol=0, atol=1e-9):
            raise ConfigurationError("each node's sample weights must be >= 0 and sum to 1")
        if not (np.isfinite(self.reg) and self.reg > 0):
            raise ConfigurationError(
                f"the regulariser lam must be positive (it makes f_i lam-strongly convex), got {self.reg}"
            )
        object.__setattr__(self, "features", A)
        object.__setattr__(self, "labels", y)
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "reg", float(self.reg))
        if (self.test_features is None) != (self.test_labels is None):
            raise ConfigurationError("a held-out set needs both test_features and test_labels")
        if self.test_features is not None:
            tA, ty = np.asarray(self.test_features, dtype=float), np.asarray(self.test_labels, dtype=float)
            if tA.shape[:-1] != ty.shape or tA.shape[-1] != A.shape[-1] or not np.isfinite(tA).all():
                raise ConfigurationError(
                    f"test_features must be finite (..., T, {A.shape[-1]}) with labels (..., T), got {tA.shape} "
                    f"and {ty.shape}"
                )
            object.__setattr__(self, "test_features", tA)
            object.__setattr__(self, "test_labels", ty)

    @property
    def n(self) -> int:
        return self.features.shape[-3]

    @property
    def d(self) -> int:
        return self.features.shape[-1]

    @property
    def mu(self) -> np.ndarray:
        """mu_i = lam."""
        return np.full(self.features.shape[:-2], self.reg)

    @property
    def L(self) -> np.ndarray:
        """L_i = lam + lambda_max(sum_j w_ij a_ij a_ij') / 4."""
        gram = np.einsum("...m,...md,...me->...de", self.weights, self.features, self.features)
        return self.reg + np.linalg.eigvalsh(gram)[..., -1] / 4

    def _margins(self, x: np.ndarray) -> np.ndarray:
        """y_ij a_ij'x_i, (..., N, m)."""
        return self.labels * np.einsum("...md,...d->...m", self.features, x)

    def value(self, x: np.ndarray) -> np.ndarray:
        """f_i(x_i) for x of shape (..., N, d)."""
        loss = (self.weights * np.logaddexp(0.0, -self._margins(x))).sum(axis=-1)
        return loss + 0.5 * self.reg * np.square(x).sum(axis=-1)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """grad f_i(x_i) = -sum_j w_ij y_ij sigmoid(-y_ij a_ij'x_i) a_ij + lam x_i for x of shape (..., N, d)."""
        coef = -self.weights * self.labels * expit(-self._margins(x))
        return np.einsum("...m,...md->...d", coef, self.features) + self.reg * x

    def hessian(self, x: np.ndarray) -> np.ndarray:
        """sum_j w_ij s_ij (1 - s_ij) a_ij a_ij' + lam I, (..., N, d, d)."""
        s = expit(self._margins(x))
        curv = np.einsum("...m,...md,...me->...de", self.weights * s * (1 - s), self.features, self.features)
        return curv + self.reg * np.eye(self.d)

    @property
    def local_minimisers(self) -> np.ndarray:
        """x_i*, (..., N, d)."""
        return _newton(self)

    def minimiser(self, regular: np.ndarray) -> np.ndarray:
        """x* of the average of the regular agents' losses: one logistic loss over their pooled shards, each sample
        weighted w_ij / |V_R| (unbatched)."""
        pooled = Logistic(
            self.features[regular].reshape(1, -1, self.d),
            self.labels[regular].reshape(1, -1),
            self.weights[regular].reshape(1, -1) / regular.sum(),
            self.reg,
        )
        return _newton(pooled)[0]

    def accuracy(self, x: np.ndarray) -> np.ndarray:
        """Share of the held-out samples that sign(a'x) classifies right, for models x of shape (..., d)."""
        if self.test_features is None:
            raise ConfigurationError("these logistic losses carry no held-out set")
        predicted = np.einsum("...td,...d->...t", self.test_features, x)
        return (predicted * self.test_labels > 0).mean(axis=-1)

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays an instance file stores (``redgraf_env.instance``)."""
        out = {"features": self.features, "labels": self.labels, "weights": self.weights, "reg": np.float64(self.reg)}
        if self.test_features is not None:
            out.update(test_features=self.test_features, test_labels=self.test_labels)
        return out

    @classmethod
    def stack(cls, functions: Sequence[Logistic]) -> Logistic:
        """Stacked along a new leading axis, shards padded to the largest m (zero weight)."""
        if len({f.reg for f in functions}) != 1 or len({f.test_features is None for f in functions}) != 1:
            raise ConfigurationError("a batch of logistic instances needs one regulariser lam and test sets on all")
        m = max(f.features.shape[-2] for f in functions)

        def pad(a: np.ndarray, axis: int, fill: float) -> np.ndarray:
            width = [(0, 0)] * a.ndim
            width[axis] = (0, m - a.shape[axis])
            return np.pad(a, width, constant_values=fill)

        first = functions[0]
        test = {}
        if first.test_features is not None:
            if len({f.test_labels.shape for f in functions}) != 1:
                raise ConfigurationError("a batch of logistic instances needs test sets of one size")
            test = {
                "test_features": np.stack([f.test_features for f in functions]),
                "test_labels": np.stack([f.test_labels for f in functions]),
            }
        return cls(
            np.stack([pad(f.features, -2, 0.0) for f in functions]),
            np.stack([pad(f.labels, -1, 1.0) for f in functions]),
            np.stack([pad(f.weights, -1, 0.0) for f in functions]),
            first.reg,
            **test,
        )


NEWTON_TOL = 1e-12
"""Newton stops when every coordinate of the gradient is at most this (about 1e-12 relative to the data's scale)."""


def _newton(fn: Logistic, max_iter: int = 100) -> np.ndarray:
    """argmin of each f_i by Newton's method with Armijo backtracking, from 0 (globally convergent: f_i is smooth
    and strongly convex); (..., N, d)."""
    x = np.zeros((*fn.features.shape[:-2], fn.d))
    for _ in range(max_iter):
        g = fn.gradient(x)
        if np.abs(g).max() <= NEWTON_TOL:
            return x
        step = np.linalg.solve(fn.hessian(x), g[..., None])[..., 0]
        f0, slope = fn.value(x), (g * step).sum(axis=-1)
        slack = 4 * np.finfo(float).eps * np.abs(f0)  # rounding: near x* the decrease is below f's resolution
        t = np.ones(f0.shape)
        for _ in range(60):
            ok = fn.value(x - t[..., None] * step) <= f0 - 1e-4 * t * slope + slack
            if ok.all():
                break
            t = np.where(ok, t, 0.5 * t)
        x = x - t[..., None] * step
    raise ConfigurationError(
        f"Newton's method did not reach a gradient of {NEWTON_TOL:g} in {max_iter} iterations (largest "
        f"{np.abs(fn.gradient(x)).max():.3g}); the data may be badly scaled"
    )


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
