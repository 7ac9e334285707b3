"""Geometric helpers: the minimum enclosing ball of a point set."""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize


def min_enclosing_ball(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre and radius of the smallest ball containing ``points`` (n x d).

    Solved as the convex QP  min_{c, s} ||c||^2 + s  s.t.  2 p_i'c + s >= ||p_i||^2  (then r^2 = s + ||c||^2) on
    points centred and scaled to unit spread, with SLSQP; accurate to about 1e-9 of the spread.
    """
    p = np.asarray(points, dtype=float)
    shift = p.mean(axis=0)
    scale = float(np.abs(p - shift).max()) or 1.0
    q = (p - shift) / scale
    d = q.shape[1]
    sq = np.square(q).sum(axis=1)
    far = sq.max()
    res = minimize(
        lambda z: z[:d] @ z[:d] + z[d],
        np.concatenate([np.zeros(d), [far]]),
        jac=lambda z: np.concatenate([2 * z[:d], [1.0]]),
        constraints=[
            {"type": "ineq", "fun": lambda z: 2 * q @ z[:d] + z[d] - sq, "jac": lambda z: np.c_[2 * q, np.ones(len(q))]}
        ],
        method="SLSQP",
        options={"ftol": 1e-15, "maxiter": 500},
    )
    centre = res.x[:d]
    radius = float(np.sqrt(np.square(q - centre).sum(axis=1).max()))
    return centre * scale + shift, radius * scale
