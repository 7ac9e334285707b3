"""Hand-computed cases for each standard operation (W-MSR semantics, ties, own value at the extremes)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from redgraf_env.filters import (
    EXP52,
    cw_average,
    cw_mm_filt,
    dist_filt,
    full_average,
    full_mm_filt,
    random_weights,
    splitmix,
    uniform_at,
    unit32_of_bits,
    weight_key,
)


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


def trim_oracle(values: np.ndarray, valid: np.ndarray, f: int, lower: bool = True) -> np.ndarray:
    """The W-MSR rule of the module docstring, one row at a time with a full sort of the valid values."""
    keep = np.zeros(values.shape, dtype=bool)
    for idx in np.ndindex(values.shape[:-1]):
        row, ok = values[idx], valid[idx[:-1]] if values.ndim > valid.ndim else valid[idx]
        kept = np.sort(row[ok])
        own = row[0]
        if kept.size > f:
            lo, hi = min(kept[f], own), max(kept[-1 - f], own)
        else:  # at most F values: W-MSR removes every value beyond the own value on both sides
            lo = hi = own
        keep[idx] = ok & (row <= hi) & ((row >= lo) | (not lower))
    return keep


@settings(max_examples=200, deadline=None)
@given(
    m=st.integers(1, 40),
    d=st.integers(1, 3),
    f=st.integers(0, 6),
    seed=st.integers(0, 2**32 - 1),
    ties=st.booleans(),
)
def test_trimming_kernels_match_sort_oracle(m, d, f, seed, ties):
    """cw_mm_filt, full_mm_filt and dist_filt against a sort per row: ties, masked slots, F >= M, leading axes."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(3, 5, d, m))
    if ties:
        X = np.round(X * 2) / 2
    V = rng.random((3, 5, m)) < 0.8
    V[..., 0] = True
    assert np.array_equal(cw_mm_filt(V, X, f), trim_oracle(X, V, f))
    assert np.array_equal(full_mm_filt(V, X, f), trim_oracle(X, V, f).all(axis=-2))
    y = rng.normal(size=(3, 5, d))
    dist = np.linalg.norm(X - y[..., None], axis=-2)
    assert np.array_equal(dist_filt(V, X, y, f), trim_oracle(dist, V, f, lower=False))


@settings(max_examples=100, deadline=None)
@given(m=st.integers(1, 40), d=st.integers(1, 3), seed=st.integers(0, 2**32 - 1))
def test_averages_match_direct_formula(m, d, seed):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(4, d, m)) * 1e3
    keep = rng.random((4, d, m)) < 0.7
    keep[..., 0] = True
    w = random_weights(rng, (4, d, m))
    expect = (X * w * keep).sum(-1) / (w * keep).sum(-1)
    assert np.allclose(cw_average(keep, X, w), expect, rtol=1e-12, atol=1e-9)
    assert np.allclose(cw_average(keep, X), (X * keep).sum(-1) / keep.sum(-1), rtol=1e-12, atol=1e-9)
    V, wv = keep[:, 0], w[:, 0]
    expect = (X * (wv * V)[:, None]).sum(-1) / (wv * V).sum(-1, keepdims=True)
    assert np.allclose(full_average(V, X, wv), expect, rtol=1e-12, atol=1e-9)
    # a Generator draws a weight per slot (per coordinate for cw_average): the same as drawing them by hand
    drawn = random_weights(np.random.default_rng(seed), keep.shape)
    assert np.array_equal(cw_average(keep, X, np.random.default_rng(seed)), cw_average(keep, X, drawn))
    drawn = random_weights(np.random.default_rng(seed), V.shape)
    assert np.array_equal(full_average(V, X, np.random.default_rng(seed)), full_average(V, X, drawn))


def test_random_weights_in_unit_interval_and_seeded():
    w = random_weights(np.random.default_rng(7), (1000, 3))
    assert w.shape == (1000, 3) and (w > 0).all() and (w <= 1).all()
    assert abs(w.mean() - 0.5) < 0.03 and np.unique(w).size == w.size
    assert np.array_equal(w, random_weights(np.random.default_rng(7), (1000, 3)))
    odd = random_weights(np.random.default_rng(7), (7,))  # a prefix of the same stream: half of the last output
    assert np.array_equal(odd, w.ravel()[:7])
    mt = random_weights(np.random.Generator(np.random.MT19937(7)), (5, 2))  # any bit generator gives the key
    assert mt.shape == (5, 2) and (mt > 0).all() and (mt <= 1).all()
    rng = np.random.default_rng(7)
    random_weights(rng, (1000, 3))  # one draw of the rng, whatever the count
    assert (
        rng.integers(0, 2**64, dtype=np.uint64)
        == np.random.default_rng(7).integers(0, 2**64, dtype=np.uint64, size=2)[1]
    )


def test_weight_stream_is_splitmix64():
    """uniform_at against an independent SplitMix64 in Python integers, and its published first output."""
    assert int(splitmix(np.uint64(0), np.uint64(0))) == 0xE220A8397B1DCDAF

    def reference(key: int, c: int) -> int:
        z = (key + (c + 1) * 0x9E3779B97F4A7C15) % 2**64
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) % 2**64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) % 2**64
        return z ^ (z >> 31)

    key = 0x0123456789ABCDEF
    for i in (0, 1, 2, 3, 1001, 2**40 + 1):
        z = reference(key, i // 2)
        assert uniform_at(np.uint64(key), i) == (((z >> 32) if i % 2 else z & 0xFFFFFFFF) + 1) / 2**32


def test_bulk_weights_are_uniform_at_bit_for_bit():
    """The bulk path (draw bits stored under EXP52, converted by ``unit32_of_bits``) gives ``uniform_at``'s doubles,
    including the stream's extremes k = 0 and k = 2^32 - 1."""
    for seed in range(3):
        w = random_weights(np.random.default_rng(seed), (1001,))
        key = weight_key(np.random.default_rng(seed))
        assert np.array_equal(w, [uniform_at(key, i) for i in range(1001)])
    w = np.array([[0.0, 0.0]])
    w.view(np.uint64)[0] = EXP52 | np.array([0, 2**32 - 1], dtype=np.uint64)
    unit32_of_bits(w, 1, 2)
    assert w[0, 0] == 2.0**-32 and w[0, 1] == 1.0
