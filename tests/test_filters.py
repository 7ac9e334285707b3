"""Hand-computed cases for each standard operation (W-MSR semantics, ties, own value at the extremes)."""

import numpy as np
import pytest

from redgraf_env.filters import cw_average, cw_mm_filt, dist_filt, full_average, full_mm_filt


def one_d(*values):
    """A single node's multiset of scalars as X (1, d=1, M); slot 0 is the own value."""
    return np.array(values, dtype=float)[None, None, :]


def all_slots(x):
    return np.ones(x.shape[:1] + x.shape[2:], dtype=bool)


@pytest.mark.parametrize(
    ("values", "f", "kept"),
    [
        ((3, 1, 2, 4, 5, 10), 1, (1, 0, 1, 1, 1, 0)),  # one removed per side
        ((3, 1, 2, 4, 5, 10), 2, (1, 0, 0, 1, 0, 0)),  # two removed per side
        ((1, 2, 3, 4, 10), 1, (1, 1, 1, 1, 0)),  # own is the minimum: nothing below it is removed
        ((10, 1, 2, 3, 4), 1, (1, 0, 1, 1, 1)),  # own is the maximum: nothing above it is removed
        ((3, 1, 1, 5, 5), 1, (1, 1, 1, 1, 1)),  # ties at the cut are all kept
        ((3, 3, 3, 3, 3), 2, (1, 1, 1, 1, 1)),
        ((0, -1e15, 1e15, 0.5, -0.5), 1, (1, 0, 0, 1, 1)),  # extreme Byzantine values are cut
    ],
)
def test_cw_mm_filt_hand_cases(values, f, kept):
    X = one_d(*values)
    assert cw_mm_filt(all_slots(X), X, f)[0, 0].tolist() == [bool(k) for k in kept]


def test_cw_mm_filt_ignores_slots_outside_v():
    X = one_d(3, 1, 2, 4, 5, 100)
    V = np.array([[True, True, True, True, True, False]])
    assert cw_mm_filt(V, X, 1)[0, 0].tolist() == [True, False, True, True, False, False]


def test_cw_average_uniform_and_weighted():
    X = one_d(3, 1, 2, 4, 5, 10)
    Vcw = cw_mm_filt(all_slots(X), X, 1)
    assert cw_average(Vcw, X)[0, 0] == pytest.approx((3 + 2 + 4 + 5) / 4)
    w = np.array([[[1.0, 9.0, 1.0, 2.0, 1.0, 9.0]]])
    assert cw_average(Vcw, X, w)[0, 0] == pytest.approx((3 + 2 + 8 + 5) / 5)


def test_dist_filt_removes_farthest_from_y():
    # 2-D points at distances 1, 2, 3, 10 from y = 0; own is slot 0 (distance 1)
    pts = np.array([[1, 0], [0, 2], [3, 0], [0, 10]], dtype=float)
    X = pts.T[None]
    V = np.ones((1, 4), dtype=bool)
    assert dist_filt(V, X, np.zeros((1, 2)), 1)[0].tolist() == [True, True, True, False]
    # own farthest: nothing farther than it exists, so its distance is the bound and only it and closer survive
    pts = np.array([[0, 10], [1, 0], [0, 2], [3, 0]], dtype=float)
    assert dist_filt(V, pts.T[None], np.zeros((1, 2)), 1)[0].tolist() == [True, True, True, True]


def test_full_mm_filt_drops_states_extreme_in_any_coordinate():
    pts = np.array([[0, 0], [1, 1], [-1, -1], [0.5, -0.5], [9, 0], [0, -9]], dtype=float)
    X = pts.T[None]
    V = np.ones((1, 6), dtype=bool)
    kept = full_mm_filt(V, X, 1)[0]
    # x: cut points 0 and 1 drop -1 and 9; y: cut points -1 and 0 drop 1 (slot 1) and -9
    assert kept.tolist() == [True, False, False, True, False, False]
    assert full_average(kept[None], X)[0] == pytest.approx(pts[[0, 3]].mean(axis=0))


def test_full_average_weights_normalised_over_kept_set():
    X = np.array([[0.0, 2.0, 4.0]])[None]  # d = 1
    V = np.array([[True, True, False]])
    assert full_average(V, X, np.array([[1.0, 3.0, 100.0]]))[0, 0] == pytest.approx(1.5)
