"""The standard operations of Section 4.2 ('subsec: methods'), batched and pure.

Every regular node v_i sees the multiset Z_i[k] of its own state and its in-neighbours' states. Here that multiset is
an array ``X`` of shape ``(..., d, M)``: ``X[..., l, j]`` is coordinate l of the value in slot j, slot 0 holding the
node's own value (the leading ``...`` are batch and node axes). A set of slots (the paper's V_i[k]) is a boolean mask
``V`` of shape ``(..., M)``; the coordinate-wise filters return one mask per coordinate, shape ``(..., d, M)``.

Semantics (W-MSR, as in the reference code and the text "removes the F highest and F lowest"):

- the own value (slot 0) is always kept and always averaged in;
- a trimming filter removes, on each side, the values beyond the (F+1)-th order statistic of the set, but never
  a value on the own value's side of it: node i keeps x_j iff min(q_m, x_i) <= x_j <= max(q_M, x_i) with q_m, q_M
  the (F+1)-th smallest and largest values. That removes at most F values per side, exactly the F extreme values
  strictly beyond the own value when there are no ties;
- ties: every value equal to a cut point q_m or q_M is kept (so with ties fewer than F values may be removed).

The paper's formal m_F / M_F use the F-th order statistic (removing F-1 per side); we follow its text instead.
Slots outside ``V`` may hold any finite number; they are ignored.
"""

from __future__ import annotations

import numpy as np


def _cut_points(values: np.ndarray, V: np.ndarray, f: int) -> tuple[np.ndarray, np.ndarray]:
    """(F+1)-th smallest and (F+1)-th largest of ``values`` over the slots of ``V``, along the last axis.

    Slots outside ``V`` are first set to the own value (slot 0). That leaves ``min(q_m, own)`` and ``max(q_M, own)``
    unchanged (copies of the own value never move a cut across it), so the cut points sit at fixed positions of one
    sort. With fewer than F+1 values the cut falls on the extremes.
    """
    ordered = np.where(V, values, values[..., :1])
    ordered.sort(axis=-1)
    m = ordered.shape[-1]
    return ordered[..., min(f, m - 1)], ordered[..., max(m - 1 - f, 0)]


def _within_trim(values: np.ndarray, V: np.ndarray, f: int) -> np.ndarray:
    """Mask of the slots of ``V`` kept by two-sided trimming around the own value (slot 0)."""
    lo, hi = _cut_points(values, V, f)
    own = values[..., 0]
    return V & (values >= np.minimum(lo, own)[..., None]) & (values <= np.maximum(hi, own)[..., None])


def dist_filt(V: np.ndarray, X: np.ndarray, y: np.ndarray, f: int) -> np.ndarray:
    """``dist_filt(V_i, Z_i, F)``: drop the (at most F) states farthest from the node's auxiliary vector y_i.

    Keeps j in V iff ||x_j - y_i|| <= max(q_M, ||x_i - y_i||), q_M the (F+1)-th largest distance over V.
    """
    diff = X - y[..., None]
    dist = np.sqrt(np.einsum("...lm,...lm->...m", diff, diff))
    _, q_max = _cut_points(dist, V, f)
    return V & (dist <= np.maximum(q_max, dist[..., 0])[..., None])


def cw_mm_filt(V: np.ndarray, X: np.ndarray, f: int) -> np.ndarray:
    """``cw_mm_filt(V_i, X_i, F)``: per coordinate, drop the F highest and F lowest values (one mask per coordinate)."""
    return _within_trim(X, np.broadcast_to(V[..., None, :], X.shape), f)


def full_mm_filt(V: np.ndarray, X: np.ndarray, f: int) -> np.ndarray:
    """``full_mm_filt(V_i, X_i, F)``: drop every state that is extreme in any coordinate (one mask for all)."""
    return np.logical_and.reduce(cw_mm_filt(V, X, f), axis=-2)


def full_average(V: np.ndarray, X: np.ndarray, w: np.ndarray | float = 1.0) -> np.ndarray:
    """``full_average(V_i, X_i)``: sum_j w_ij x_j over V with positive weights normalised to sum to 1 over V.

    ``w`` holds unnormalised positive weights per slot (``(..., M)``) or 1.0 for uniform weights 1/|V|.
    """
    wv = V * w
    return (X @ wv[..., None])[..., 0] / wv.sum(axis=-1, keepdims=True)


def cw_average(Vcw: np.ndarray, X: np.ndarray, w: np.ndarray | float = 1.0) -> np.ndarray:
    """``cw_average({V_i^(l)}, X_i)``: per coordinate l, the weighted average over V^(l) (weights ``(..., d, M)``)."""
    wv = Vcw * w
    return np.einsum("...m,...m->...", X, wv) / wv.sum(axis=-1)
