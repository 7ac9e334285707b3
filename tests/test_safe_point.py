"""safe_point: hand cases, the 2-D kernel against the LP, and hull containment under adversarial inputs."""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from redgraf_env import safe_point as sp
from redgraf_env.safe_point import safe_extremes_lp, safe_point, safe_polygon, safe_size


def one(points: np.ndarray, f: int, method: str = "auto") -> tuple[np.ndarray, bool]:
    """safe_point of a single (m, d) point set, own value in row 0."""
    p, fb = safe_point(np.ones((1, len(points)), bool), points.T[None], f, method)
    return p[0], bool(fb[0])


def hull_residual(regular: np.ndarray, p: np.ndarray) -> float:
    """Independent check: min over convex weights of ||sum_j w_j r_j - p||_inf (an LP on re-centred points)."""
    centre = regular.mean(axis=0)
    scale = max(float(np.abs(regular - centre).max()), float(np.abs(p - centre).max()))
    if scale == 0.0:
        return 0.0
    r, q = (regular - centre) / scale, (p - centre) / scale
    n, d = r.shape
    # variables: w (n), t; rows: +-(r'w - q) <= t, sum w = 1
    A_ub = np.block([[r.T, -np.ones((d, 1))], [-r.T, -np.ones((d, 1))]])
    b_ub = np.r_[q, -q]
    res = linprog(
        np.r_[np.zeros(n), 1.0],
        A_ub=A_ub,
        b_ub=b_ub,
        A_eq=np.r_[np.ones(n), 0.0][None],
        b_eq=[1.0],
        bounds=[(0, None)] * (n + 1),
        method="highs",
        options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10},
    )
    w = np.clip(res.x[:n], 0, None)
    w /= w.sum()
    return float(np.abs(w @ r - q).max()) * scale


def hull_distance_2d(regular: np.ndarray, p: np.ndarray) -> float:
    """Exact distance from p to the hull of 2-D points: 0 inside a triangle of them, else the nearest segment (the
    LP of ``hull_residual`` loses accuracy on hulls thinner than its tolerance)."""

    def cross(u: np.ndarray, v: np.ndarray) -> float:
        return float(u[0] * v[1] - u[1] * v[0])

    for a, b, c in combinations(regular, 3):
        signs = np.sign([cross(b - a, p - a), cross(c - b, p - b), cross(a - c, p - c)])
        if (signs >= 0).all() or (signs <= 0).all():
            return 0.0
    best = np.inf
    for a, b in combinations(regular, 2):
        ab = b - a
        t = np.clip((p - a) @ ab / max(float(ab @ ab), np.finfo(float).tiny), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(a + t * ab - p)))
    return best


def adversarial_set(seed: int, f: int, d: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """(regular points, Byzantine points): regular sets of several shapes, at most F Byzantine points crafted to
    skew or empty the region (far, on the hull, duplicated, collinear, 1e15 away)."""
    rng = np.random.default_rng(seed)
    n_reg = int(rng.integers(d * f + 1, 11))
    centre = rng.uniform(-1e3, 1e3, d) * rng.choice([0.0, 1.0])
    shape = rng.choice(["normal", "cluster", "collinear", "duplicates", "grid"])
    if shape == "normal":
        reg = centre + rng.normal(size=(n_reg, d)) * 10.0 ** rng.uniform(-3, 3)
    elif shape == "cluster":
        reg = centre + rng.normal(size=(n_reg, d)) * 1e-9
    elif shape == "collinear":
        reg = centre + np.outer(rng.normal(size=n_reg), rng.normal(size=d))
    elif shape == "duplicates":
        base = rng.normal(size=(max(n_reg // 3, 1), d))
        reg = centre + base[rng.integers(0, len(base), n_reg)]
    else:
        reg = centre + rng.integers(-2, 3, size=(n_reg, d)).astype(float)
    n_byz = (
        int(rng.integers(max(safe_size(d, f) - n_reg, 0), f + 1))
        if n_reg < safe_size(d, f) + f
        else int(rng.integers(0, f + 1))
    )
    byz = []
    for _ in range(n_byz):
        kind = rng.choice(["far", "huge", "copy", "extend", "hull", "near"])
        a, b = reg[rng.integers(n_reg)], reg[rng.integers(n_reg)]
        byz.append(
            {
                "far": centre + rng.normal(size=d) * 1e6,
                "huge": rng.choice([-1, 1], size=d) * 1e15,
                "copy": a,
                "extend": a + (a - b) * 10.0 ** rng.uniform(0, 6),
                "hull": reg[np.argmax(reg @ rng.normal(size=d))],
                "near": a + rng.normal(size=d) * 1e-12,
            }[kind]
        )
    return reg, np.array(byz).reshape(-1, d)


@pytest.mark.parametrize("d", [2, 3])  # d = 3 takes the LP path
@pytest.mark.parametrize("f", [1, 2])
@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_safe_point_in_regular_hull(d, f, seed):
    reg, byz = adversarial_set(seed, f, d)
    pts = np.concatenate([reg, byz])
    pts = pts[np.random.default_rng(seed).permutation(len(pts))]
    p, fell_back = one(pts, f)
    assert np.isfinite(p).all()
    if fell_back:  # allowed only where Safe is numerically empty: at most a sliver 1e-8 of the spread wide
        assert np.array_equal(p, pts[0])
        if len(pts) >= safe_size(d, f):
            ext = safe_extremes_lp(pts, f)
            assert ext is None or np.ptp(ext.reshape(-1, d), axis=0).max() <= 1e-8 * np.ptp(pts, axis=0).max()
    else:
        assert len(pts) >= safe_size(d, f)
        assert hull_residual(reg, p) <= 1e-9 * max(float(np.abs(reg).max()), 1e-300)


@pytest.mark.parametrize("f", [1, 2])
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_2d_path_agrees_with_lp(f, seed):
    """Safe's support values (largest and smallest value of each coordinate) from the polygon and from the LP."""
    reg, byz = adversarial_set(seed, f)
    pts = np.concatenate([reg, byz])[:10]
    if len(pts) < safe_size(2, f):
        return
    sv = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
    if sv[1] <= 1e-6 * sv[0]:
        return  # near a line: Safe moves by O(1) when the points move by their width; test_thin_sets covers these
    ext = safe_extremes_lp(pts, f)
    poly = safe_polygon(pts, f)
    assert ext is not None and len(poly) > 0
    spread = max(float(np.ptp(pts, axis=0).max()), 1e-300)
    assert np.allclose(poly.max(axis=0), ext[0].diagonal(), atol=1e-7 * spread, rtol=0)
    assert np.allclose(poly.min(axis=0), ext[1].diagonal(), atol=1e-7 * spread, rtol=0)


def test_2d_extremes_equal_lp_extremes():
    """On points in general position the maximisers are unique: both methods return the same point."""
    rng = np.random.default_rng(0)
    for f in (1, 2, 3):
        for _ in range(10):
            pts = rng.normal(size=(3 * f + 1 + int(rng.integers(0, 5)), 2))
            ext = safe_extremes_lp(pts, f)
            assert np.allclose(one(pts, f, "2d")[0], ext.reshape(-1, 2).mean(axis=0), atol=1e-7)


def test_hand_cases():
    line = np.array([[0.0, 0.0], [1, 1], [2, 2], [3, 3], [4, 4]])
    assert np.allclose(one(line, 1)[0], [2, 2])  # collinear: midpoint of the 2nd and 4th points
    square = np.array([[0.0, 0.0], [1, 0], [0, 1], [1, 1], [0.5, 0.5]])
    assert np.allclose(one(square, 1)[0], [0.5, 0.5])
    same = np.ones((7, 2))
    assert np.array_equal(one(same, 2)[0], [1.0, 1.0])
    # a Byzantine point 1e15 away does not move the safe point of four honest corners and their centre
    skew = np.vstack([square, [[1e15, -1e15]]])
    p, fb = one(skew, 1)
    assert not fb and hull_residual(square, p) <= 1e-12


def test_too_few_points_fall_back_to_own_value():
    pts = np.random.default_rng(1).normal(size=(safe_size(2, 2) - 1, 2))
    p, fb = one(pts, 2)
    assert fb and np.array_equal(p, pts[0])
    V = np.ones((1, 9), bool)
    V[0, 3:] = False  # only 3 valid values
    p, fb = safe_point(V, np.random.default_rng(2).normal(size=(1, 2, 9)), 1)
    assert fb[0]


@pytest.mark.slow
def test_100k_random_calls_never_raise():
    rng = np.random.default_rng(3)
    n, m, f = 100_000, 10, 2
    X = rng.normal(size=(n, 2, m)) * 10.0 ** rng.integers(-9, 16, size=(n, 1, 1))
    kind = rng.integers(0, 4, size=n)
    X[kind == 1, :, 1:4] = X[kind == 1, :, :1]  # duplicates of the own value
    X[kind == 2, 1] = 3.0 * X[kind == 2, 0]  # collinear sets
    X[kind == 3, :, -2:] = rng.choice([-1e15, 1e15], size=(int((kind == 3).sum()), 2, 2))  # extreme outliers
    V = rng.random((n, m)) < 0.9
    V[:, 0] = True
    p, fb = safe_point(V, X, f)
    assert np.isfinite(p).all()
    assert np.array_equal(fb[V.sum(1) < safe_size(2, f)], np.ones(int((V.sum(1) < safe_size(2, f)).sum()), bool))


def test_lp_path_in_three_dimensions():
    rng = np.random.default_rng(4)
    reg = rng.normal(size=(8, 3))
    pts = np.vstack([reg, [[1e6, 0, 0]]])
    p, fb = one(pts, 1)
    assert not fb and hull_residual(reg, p) <= 1e-7


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_extreme_scales_neither_underflow_nor_overflow(seed):
    """Regular sets from 1e-305 to 1e8 wide, Byzantine points anywhere from 1e-300 to 1e15 (the message limit)."""
    rng = np.random.default_rng(seed)
    f = int(rng.integers(1, 3))
    scale = 10.0 ** rng.uniform(-305, 8)
    reg = (
        rng.normal(size=2) * scale * rng.choice([0, 1, 1e6])
        + rng.normal(size=(int(rng.integers(2 * f + 1, 11)), 2)) * scale
    )
    byz = rng.choice([-1, 1], size=(f, 2)) * 10.0 ** rng.uniform(-300, 15, size=(f, 2))
    pts = np.vstack([reg, byz])[rng.permutation(len(reg) + f)]
    p, fell_back = one(pts, f)
    assert np.isfinite(p).all() and not fell_back
    assert hull_residual(reg, p) <= 1e-9 * max(float(np.abs(reg).max()), 1e-300)


def sliver(seed: int, off_line: bool) -> tuple[np.ndarray, np.ndarray, int]:
    """(regular points, all points with the own regular value first, F): regular points within 1e-14..1e-4 of a line
    (near-duplicates sometimes), F Byzantine points on the line beyond them or, with ``off_line``, just off it
    (1e-7..1e-4: the set is then wider than the regular sliver, the case issue 13 reproduced)."""
    rng = np.random.default_rng(seed)
    f = int(rng.integers(1, 3))
    n_reg = int(rng.integers(2 * f + 1, 10))
    u = rng.normal(size=2)
    u /= np.linalg.norm(u)
    v = np.array([-u[1], u[0]])
    width = 10.0 ** rng.uniform(-14, -4)
    along = rng.normal(size=n_reg)
    reg = 100.0 + np.outer(along, u) + np.outer(rng.normal(size=n_reg) * width, v)
    if rng.random() < 0.5:
        reg[1] = reg[0] + rng.normal(size=2) * width
    beyond = np.abs(along).max() * rng.uniform(1, 3, size=f) * rng.choice([-1, 1], size=f)
    off = rng.choice([-1, 1], size=f) * 10.0 ** rng.uniform(-7, -4, size=f) if off_line else rng.normal(size=f) * width
    byz = 100.0 + np.outer(beyond * (0.5 if off_line else 1.0), u) + np.outer(off, v)
    rest = np.vstack([reg[1:], byz])[rng.permutation(n_reg - 1 + f)]
    return reg, np.vstack([reg[:1], rest]), f


@pytest.mark.parametrize("off_line", [False, True])
@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_thin_sets_stay_in_regular_hull(seed, off_line):
    """Slivers: the point is inside the regular hull to 1e-9 of its spread (plus the rounding of coordinates near
    100), or, where the region cannot be resolved (its point fails the depth check), the node keeps its own value."""
    reg, pts, f = sliver(seed, off_line)
    p, fell_back = one(pts, f)
    assert np.isfinite(p).all()
    if fell_back:
        assert np.array_equal(p, pts[0])  # the own, regular value
    else:
        assert hull_distance_2d(reg, p) <= 1e-9 * np.ptp(reg, axis=0).max() + 1e-13 * np.abs(reg).max()


def test_thin_sets_rarely_fall_back():
    """The depth check costs a fallback only on slivers: on sets on their line (Byzantine points on it) it is rare."""
    fell = [one(*sliver(seed, False)[1:])[1] for seed in range(300)]
    assert np.mean(fell) <= 0.25


def lines_polygon(q: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """The box of ``_safe_region_2d`` clipped by the given lines (keys as ``_sweep_lines`` writes them)."""
    b = 1.0 + sp._TOL
    poly = np.zeros((4 + 4 * len(q) ** 2, 2))
    poly[:4] = [[-b, -b], [b, -b], [b, b], [-b, b]]
    work, nv = np.empty_like(poly), 4
    for key in keys:
        nv = sp._clip_line(q, int(key) >> 16, (int(key) >> 1) & 0x7FFF, int(key) & 1, poly, nv, work)
    return poly[:nv].copy()


def unit_frame(pts: np.ndarray, f: int) -> np.ndarray:
    centre, scale = sp._frame(pts, f)
    return sp._to_frame(pts, centre, scale)


@pytest.mark.parametrize("f", [1, 2, 3])
@settings(max_examples=120, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_sweep_finds_the_lines_that_bound_safe(f, seed):
    """The rotating sweep's lines are among the exhaustive loop's, in turn order, and the lines it leaves out do not
    cut the region: clipping by either and the deque's intersection give the same polygon. Where the sweep gives up
    (ties), the caller uses the exhaustive loop."""
    rng = np.random.default_rng(seed)
    m = int(rng.integers(3 * f + 1, 30))
    pts = rng.normal(size=(m, 2)) * 10.0 ** rng.uniform(-6, 6)
    kind = seed % 4
    if kind == 1:  # duplicates (a Byzantine copy of a regular value)
        pts[rng.integers(0, m, size=m // 3)] = pts[0]
    elif kind == 2:  # far points
        pts[:f] *= 10.0 ** rng.uniform(3, 15)
    elif kind == 3:  # near copies, just outside the duplicate tolerance
        pts[:f] = pts[f : 2 * f] + rng.normal(size=(f, 2)) * 1e-9 * np.abs(pts).max()
    q = unit_frame(pts, f)
    keys, every = np.empty(m * m, np.int64), np.empty(m * m, np.int64)
    count = sp._sweep_lines(q, m, f, keys)
    total = sp._every_line(q, m, f, every)
    if count < 0:
        return
    assert set(keys[:count]) <= set(every[:total])
    normals = np.array([sp._line(q, int(k) >> 16, (int(k) >> 1) & 0x7FFF, int(k) & 1)[:2] for k in keys[:count]])
    angles = np.unwrap(np.arctan2(normals[:, 1], normals[:, 0]))
    assert (np.diff(angles) > 0).all() and angles[-1] - angles[0] < 2 * np.pi  # in turn order, once round
    swept, exhaustive = lines_polygon(q, keys[:count]), lines_polygon(q, every[:total])
    poly = np.empty((4 + m * m, 2))
    nv = sp._sweep_polygon(
        q, keys, count, poly, np.empty((3, m * m))
    )  # the deque's polygon of the same lines, where it vouches for it
    polygons = [swept, exhaustive] + ([poly[:nv]] if nv else [])
    assert len(swept) > 0 and len(exhaustive) > 0
    for other in polygons[1:]:
        for axis in range(2):
            assert abs(swept[:, axis].max() - other[:, axis].max()) <= 1e-9
            assert abs(swept[:, axis].min() - other[:, axis].min()) <= 1e-9


def test_the_ordered_intersection_rarely_hands_over_to_clipping():
    """The deque's polygon of the sweep's lines is the one used (not the clipping) on all but rare sets, and it holds
    the lines through a pivot (concurrent lines that rounding could drop)."""
    rng = np.random.default_rng(5)
    handed, swept = 0, 0
    for trial in range(400):
        f = 1 + trial % 3
        m = int(rng.integers(3 * f + 1, 30))
        q = unit_frame(rng.normal(size=(m, 2)), f)
        keys = np.empty(m * m, np.int64)
        count = sp._sweep_lines(q, m, f, keys)
        if count < 0:
            continue
        swept += 1
        handed += sp._sweep_polygon(q, keys, count, np.empty((4 + m * m, 2)), np.empty((3, m * m))) == 0
    assert swept > 350 and handed <= 0.01 * swept


def test_sweep_gives_up_on_ties():
    """Collinear triples through the pivot (a grid) and a lone point are left to the exhaustive loop."""
    grid = np.array([[x, y] for x in range(3) for y in range(3)], dtype=float)
    keys = np.empty(81, np.int64)
    assert sp._sweep_lines(unit_frame(grid, 2), 9, 2, keys) == -1
    assert sp._sweep_lines(np.zeros((4, 2)), 4, 1, keys) == -1
    # near-ties below the argmin's resolution (2^-36, see _LOW) are ties too: a grid moved by 1e-13
    rng = np.random.default_rng(0)
    for _ in range(20):
        near = unit_frame(grid + rng.normal(size=grid.shape) * 1e-13, 2)
        assert sp._sweep_lines(near, 9, 2, keys) == -1


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_non_finite_and_huge_points_never_raise_or_leak(seed):
    """Called directly (the simulator discards non-finite messages before the filters), a set holding NaN, inf or
    1e300 coordinates gives a finite point (the own value where the set cannot be trusted), never an exception."""
    rng = np.random.default_rng(seed)
    m = int(rng.integers(7, 30))
    X = rng.normal(size=(1, 2, m))
    k = int(rng.integers(1, 3))
    X[0, rng.integers(0, 2, k), rng.integers(1, m, k)] = rng.choice([np.nan, np.inf, -np.inf, 1e300, -1e300], k)
    p, _ = safe_point(np.ones((1, m), bool), X, 2)
    assert np.isfinite(p).all()


def depth_by_every_arc(q: np.ndarray, p: np.ndarray, need: int, tol: float) -> bool:
    """``_depth_at_least`` by counting both sides afresh at the bisector of every arc between sorted normals."""
    v = q - p
    flip = (v[:, 0] < 0) | ((v[:, 0] == 0) & (v[:, 1] > 0))
    n = np.stack([-v[:, 1], v[:, 0]], axis=1) * np.where(flip, -1.0, 1.0)[:, None]
    n = n / np.sqrt(n[:, 0] * n[:, 0] + n[:, 1] * n[:, 1])[:, None]
    n = n[np.abs(v[:, 0]) + np.abs(v[:, 1]) > tol]
    if not len(n):
        return len(q) >= need
    key = np.where(n[:, 0] >= 0, n[:, 1], np.abs(n[:, 0]) + n[:, 1] - n[:, 0]) / (np.abs(n[:, 0]) + n[:, 1])
    n = n[np.argsort(key, kind="stable")]
    for a, w in zip(n, np.vstack([n[1:], -n[:1]]), strict=True):
        b = a + w
        b = b if b[0] * b[0] + b[1] * b[1] >= 1e-12 else np.array([-a[1], a[0]])
        b = b / np.sqrt(b[0] * b[0] + b[1] * b[1])
        s = b[0] * v[:, 0] + b[1] * v[:, 1]
        if (s >= -tol).sum() < need or (s <= tol).sum() < need:
            return False
    return True


@settings(max_examples=400, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_depth_check_counts_as_every_arc_afresh(seed):
    """The depth check follows the side counts from arc to arc where no point but those at p is near the boundary;
    it answers as counting every arc afresh, also at data points, on segments, 1e-10 off them, with ties."""
    rng = np.random.default_rng(seed)
    m, f = int(rng.integers(4, 30)), int(rng.integers(1, 4))
    q = rng.normal(size=(m, 2))
    kind = seed % 4
    if kind == 1:
        q[rng.integers(0, m, m // 3)] = q[0]  # duplicates
    elif kind == 2:
        q = np.round(q * 2) / 2  # a grid: collinear triples, equal angles
    elif kind == 3:
        q[:, 1] = 0.5 * q[:, 0] + rng.normal(size=m) * 1e-11  # a sliver
    a, b = q[rng.integers(m)], q[rng.integers(m)]
    p = [a, a + rng.random() * (b - a), a + rng.random() * (b - a) + rng.normal(size=2) * 1e-10, rng.normal(size=2)][
        int(rng.integers(4))
    ]
    tol = sp._DEPTH_TOL
    assert sp._depth_at_least(q, p[0], p[1], f + 1, tol) == depth_by_every_arc(q, p, f + 1, tol)


@settings(max_examples=400, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_a_point_clear_of_the_sweeps_lines_passes_the_depth_check(seed):
    """``_clear_of_lines`` stands in for the depth check only where the check would pass: on generic sets, slivers
    with points just off them, jittered grids, near-duplicates and far Byzantine points, whenever the returned point,
    or a point 1e-9 .. 1e-3 inside or outside a corner of Safe, is clear of every line of the sweep, its depth is at
    least F + 1 by ``_depth_at_least``."""
    rng = np.random.default_rng(seed)
    f = int(rng.integers(1, 4))
    m = int(rng.integers(3 * f + 1, 36))
    q = rng.normal(size=(m, 2))
    kind = seed % 5
    if kind == 1:  # a sliver, F points just off it
        q[:, 1] *= 10.0 ** -rng.integers(3, 9)
        q[:f, 1] = rng.normal(size=f) * 1e-4
    elif kind == 2:  # a grid jittered by 1e-6 .. 1e-13: near-ties of the sweep
        q = np.array([[i % 5, i // 5] for i in range(m)], float) + rng.normal(size=(m, 2)) * 10.0 ** -rng.integers(
            6, 14
        )
    elif kind == 3:  # near-duplicates
        q = np.repeat(q[: m // 3 + 1], 3, axis=0)[:m] + rng.normal(size=(m, 2)) * 1e-13
    elif kind == 4:  # F far points
        q[:f] *= 10.0 ** rng.integers(1, 12)
    poly = np.empty((4 + m * m, 2))
    work, h = np.empty_like(poly), np.empty((3, m * m))
    _, _, qf, nv, lines = sp._frame_region(q, f, poly, work, h)
    if nv <= 1:
        return
    centre = np.array(sp._extreme_mean(poly, nv))
    corner = poly[int(rng.integers(nv))]
    step = [0.0, 1e-9, 1e-7, 1e-3, -1e-9, -1e-7, -1e-3][int(rng.integers(7))]  # < 0: outside Safe, no depth F + 1
    for p in (centre, corner + step * (corner - centre) / max(np.linalg.norm(corner - centre), 1e-300)):
        if sp._clear_of_lines(qf, h, lines, p[0], p[1]):
            assert sp._depth_at_least(qf, p[0], p[1], f + 1, sp._DEPTH_TOL)


def test_generic_sets_skip_the_depth_check():
    """On generic sets of the paper's size the returned point is clear of the sweep's lines (the fast path is the
    common one), and a far point (beyond _NEAR frame radii) sends the set to the depth check."""
    rng = np.random.default_rng(3)
    poly = np.empty((4 + 28 * 28, 2))
    work, h = np.empty_like(poly), np.empty((3, 28 * 28))
    clear = 0
    for _ in range(300):
        _, _, q, nv, lines = sp._frame_region(rng.normal(size=(28, 2)), 2, poly, work, h)
        clear += sp._clear_of_lines(q, h, lines, *sp._extreme_mean(poly, nv))
    assert clear >= 0.95 * 300
    far = rng.normal(size=(28, 2))
    far[0] = 1e6
    _, _, q, nv, lines = sp._frame_region(far, 2, poly, work, h)
    assert lines > 0 and not sp._clear_of_lines(q, h, lines, *sp._extreme_mean(poly, nv))


@settings(max_examples=200, deadline=None)
@given(
    values=st.lists(
        st.one_of(st.floats(-1e6, 1e6), st.sampled_from([np.inf, -np.inf, np.nan, 1e300])), min_size=3, max_size=9
    ),
    f=st.integers(1, 2),
    data=st.data(),
)
def test_the_1d_closed_form_is_the_lp_path(values, f, data):
    """d = 1: the midpoint of the (F+1)-th smallest and largest values equals the LP's mean of Safe's extremes (to
    rounding) wherever the LP path answers, falls back where it does on finite values (with an infinite value
    beyond the F trimmed ones the closed form still answers, the LP path cannot scale it), and lies in Safe."""
    m = len(values)
    X = np.array(values, dtype=float)[None, None, :]
    V = np.array([True, *data.draw(st.lists(st.booleans(), min_size=m - 1, max_size=m - 1))])[None, :]
    fast, fast_fb = safe_point(V, X, f, "1d")
    slow, slow_fb = safe_point(V, X, f, "lp")
    if not np.isinf(X[0, 0][V[0]]).any():
        assert (fast_fb == slow_fb).all()
    assert not (fast_fb & ~slow_fb).any()  # the closed form answers wherever the LP path does
    scale = np.abs(np.where(V[0], X[0, 0], 0.0)[np.isfinite(X[0, 0])]).max(initial=1.0)
    if not slow_fb[0]:
        np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-9 * scale)
    kept = np.sort(X[0, 0][V[0]])
    if not fast_fb[0]:
        assert kept[f] <= fast[0, 0] <= kept[-f - 1]
