"""``safe_point(V_i, X_i, F)`` of Section 4.2 and the safe region it draws from.

Safe_F(X) is the intersection of conv(S) over every sub-multiset S of X with |S| = |X| - F: whichever F values are
Byzantine, a point of Safe_F(X) is a convex combination of regular values only (equation 'eqn: convex comb'). It is the
region of Tukey depth >= F + 1 and is non-empty whenever |X| >= (d + 1)F + 1 (``safe_size``), a bound an adversary
can make tight.

Which point of Safe we return matters: projecting the own state onto Safe, or taking the extreme point in a fixed
direction, stalls consensus (REFERENCE 3). We return the mean of its 2d coordinate-extreme points (the points of
Safe with the largest and smallest value of each coordinate; on a face, its midpoint in the 2-D path), which converges.

Three exact methods:

- ``"1d"`` (d = 1, the default there): Safe_F is the interval between the (F+1)-th smallest and the (F+1)-th largest
  value (every (|X| - F)-subset's hull contains it, and dropping the F smallest or the F largest reaches its ends), so
  the point is their midpoint, read off a sort; a NaN, or an infinite order statistic, makes the node keep its own
  value, as the LP path does.
- ``"lp"`` (any d): each extreme is a linear programme over z and, for every S, convex weights lambda_S with
  sum_j lambda_S,j x_j = z (HiGHS through ``scipy.optimize.linprog``). C(|X|, F) subsets: exact, but slow.
- ``"2d"`` (d = 2, the default there): Safe is the intersection of the closed half-planes bounded by a line through
  two of the points with at most F points strictly on the other side; compiled kernels build that polygon and read
  the extremes off it. The lines that matter are found by a rotating sweep of the (F+1)-th largest projection, O(m)
  per line (``_sweep_lines``), in the turn order of their normals, so the polygon is their intersection by the deque
  algorithm, O(lines) (``_intersect_in_order``, which certifies its corners). On sets with ties (collinear triples)
  the sweep gives up and every pair's sides are counted, O(m^3) (``_every_line``); those lines, and the sweep's where
  the certificate fails, clip a box one by one (Sutherland-Hodgman). Point sets within 1e-6 (in the frame below) of a
  line are handled on that line: clipping such slivers is ill-conditioned.

Numerics: each point set is centred on its coordinate-wise median and scaled by r, the (|X| - F)-th smallest distance
to it (Safe lies in that unit ball; norms are computed without underflow, and points more than 1e100 frame radii away
are pulled in along their direction, so nothing overflows). Points within 1e-11 of a line (plus its rounding error)
count as on it, no line is drawn through two points closer than 1e-11 (their direction would be rounding noise), and
clipping keeps vertices up to 1e-10 outside a half-plane (the deque keeps a line whose corner is that close, and its
corners must lie within it of every half-plane): the result is the safe region of a point set moved by about that
much, so it stays in the regular hull up to about 1e-10 r, and a region that is exactly a point or a segment does not
come out empty. A set within 1e-6 r of a line is projected onto it (the answer is then within about the
set's width of the regular hull; clipping is accurate again above that width). The 2-D point is then checked: its Tukey depth in the
unit frame must be at least F + 1 up to 5e-10 (``_depth_at_least``), which certifies it a convex combination of
regular values whichever F are Byzantine; near-degenerate sets (a sliver of regular points with Byzantine points just
off it) can fail the check. A point more than 1e-8 inside every line of a complete sweep, every point within 1e3
frame radii, has that depth by construction and skips the counting (``_clear_of_lines``), with the same answer. When
|X| < (d + 1)F + 1, Safe comes out numerically empty, or the check fails, the node keeps its own value (slot 0): the
step reports these as ``fallback``, it never raises.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
from scipy import sparse
from scipy.optimize import linprog

from redgraf_env.kernel_cache import njit

METHODS = ("auto", "1d", "2d", "lp")
_ON_LINE = 1e-11  # in the unit frame: a point this close to a line (plus rounding) is on it
_SAME = 1e-11  # in the unit frame: two points this close are treated as one point when drawing lines
_TOL = 1e-10  # in the unit frame: clipping keeps vertices this far outside a half-plane
_THIN = 1e-6  # in the unit frame: a set this close to a line is treated as lying on it
_DEPTH_TOL = 5e-10  # in the unit frame: slack of the depth check of the returned point
_GAP = 1e-9  # pseudo-angle: two crossings of the sweep this close are a tie (the sweep gives up)
_CLEAR = 1e-8  # in the unit frame: a point this far inside every line of the sweep needs no depth check
_NEAR = 1e3  # in the unit frame: and every point this close (|q|_1): the lines' rounding stays far below _CLEAR


def safe_size(d: int, f: int) -> int:
    """(d + 1)F + 1: the fewest points for which Safe_F is non-empty whatever the points are."""
    return (d + 1) * f + 1


def safe_point(V: np.ndarray, X: np.ndarray, f: int, method: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """``safe_point(V_i, X_i, F)`` for every node: X (..., d, M) with slot 0 the own value, V (..., M).

    Returns the points (..., d) and a mask (...) of the nodes that fell back to their own value.
    """
    if method not in METHODS:
        raise ValueError(f"unknown safe-point method {method!r}; choose one of {METHODS}")
    d, m = X.shape[-2:]
    lead = V.shape[:-1]
    rows = np.ascontiguousarray(X.reshape(-1, d, m), dtype=float)  # a view of the usual C-ordered float X
    valid = np.ascontiguousarray(V.reshape(-1, m))
    if method == "1d" or (method == "auto" and d == 1):
        if d != 1:
            raise ValueError(f"the '1d' safe-point method needs d = 1, got d = {d}")
        point, ok = _safe_points_1d(rows[:, 0], valid, f)
    elif method == "2d" or (method == "auto" and d == 2):
        if d != 2:
            raise ValueError(f"the '2d' safe-point method needs d = 2, got d = {d}")
        point, ok = np.empty((rows.shape[0], 2)), np.empty(rows.shape[0], dtype=np.bool_)
        _safe_points_2d(rows, valid, f, point, ok)
    else:
        point, ok = _safe_points_lp(rows, valid, f)
    point = np.where(ok[:, None], point, rows[:, :, 0])
    return point.reshape(*lead, d), ~ok.reshape(lead)


# --- normalisation shared by both methods ---------------------------------------------------------------------------


@njit(cache=True)
def _frame(points: np.ndarray, f: int) -> tuple[np.ndarray, float]:
    """Centre (coordinate-wise median) and scale ((m - F)-th smallest distance to it) of an (m, d) point set; NaN
    where a coordinate is NaN."""
    m, d = points.shape
    centre, work = np.empty(d), np.empty(m)
    if np.isnan(points.sum()):
        centre[:] = np.nan
        return centre, np.nan
    for l in range(d):
        for j in range(m):
            work[j] = points[j, l]
        centre[l] = _median(work, m)
    # the distances are ranked by their squares where no square under- or overflows, else by the scaled norm
    squares = True
    for j in range(m):
        total, big = 0.0, 0.0
        for l in range(d):
            diff = points[j, l] - centre[l]
            total, big = total + diff * diff, max(big, abs(diff))
        work[j] = total
        squares &= big == 0.0 or _TINY < big < _HUGE
    if not squares:
        for j in range(m):
            work[j] = _norm(points[j], centre)
    return centre, _norm(points[_select(work, m, m - f - 1)], centre)


_TINY, _HUGE = 1e-150, 1e150  # coordinate differences whose squares neither underflow nor overflow


@njit(cache=True)
def _rank(a: np.ndarray, n: int, j: int) -> tuple[int, int]:
    """How many of a[:n] are smaller than a[j], and how many are not larger (branch-free: the count vectorises)."""
    less, most = 0, 0
    for i in range(n):
        less += a[i] < a[j]
        most += a[i] <= a[j]
    return less, most


@njit(cache=True)
def _select(a: np.ndarray, n: int, k: int) -> int:
    """An index of the k-th smallest (from 0) of a[:n], no NaN: a value with at most k smaller and more than k not
    larger. Rank counting is faster than sorting a few dozen values."""
    for j in range(n):
        less, most = _rank(a, n, j)
        if less <= k < most:
            return j
    return 0  # unreachable without NaN


@njit(cache=True)
def _median(a: np.ndarray, n: int) -> float:
    """The median of a[:n], no NaN, by ``_rank`` (both middle values in one pass where n is even)."""
    lower, upper = -1, -1
    for j in range(n):
        less, most = _rank(a, n, j)
        upper = j if less <= n // 2 < most else upper
        lower = j if less <= (n - 1) // 2 < most else lower
        if lower >= 0 and upper >= 0:
            break
    return a[upper] if n % 2 else (a[lower] + a[upper]) / 2


@njit(cache=True)
def _norm(p: np.ndarray, centre: np.ndarray) -> float:
    """||p - centre||, scaled by its largest coordinate first: no underflow for 1e-300-wide sets, no overflow."""
    big = 0.0
    for l in range(p.shape[0]):
        big = max(big, abs(p[l] - centre[l]))
    if big == 0.0:
        return 0.0
    total = 0.0
    for l in range(p.shape[0]):
        total += ((p[l] - centre[l]) / big) ** 2
    return big * np.sqrt(total)


_FAR = 1e100
"""In the unit frame, points beyond this radius are pulled in along their direction (no overflow: a point 1e100
frame radii away already lies on the same side of every line through the region as one farther out)."""


@njit(cache=True)
def _to_frame(points: np.ndarray, centre: np.ndarray, scale: float) -> np.ndarray:
    """(points - centre) / scale, with points farther than _FAR frame radii moved radially to _FAR."""
    q = np.empty_like(points)
    m, d = points.shape
    for j in range(m):
        big = 0.0
        for l in range(d):
            big = max(big, abs(points[j, l] - centre[l]))
        length = _norm(points[j], centre) if big * d > _FAR * scale else 0.0  # ||.|| <= d max |.|
        far = length > _FAR * scale
        for l in range(d):  # divide, not multiply by 1 / scale: that overflows for subnormal scales
            diff = points[j, l] - centre[l]
            q[j, l] = diff * (_FAR / length) if far else diff / scale
    return q


# --- the exact LP, any dimension ------------------------------------------------------------------------------------


def safe_extremes_lp(points: np.ndarray, f: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The 2d coordinate-extreme points of Safe_F(points) by linear programming, shape (2, d, d):
    ``[0, l]`` maximises and ``[1, l]`` minimises coordinate l. None when Safe is empty."""
    points = np.asarray(points, dtype=float)
    m, d = points.shape
    if m < f + 1:
        return None
    centre, scale = _frame(points, f)
    if scale == 0.0:  # at least |X| - F copies of one point: Safe is that point
        return np.broadcast_to(centre, (2, d, d)).copy()
    q = _to_frame(points, centre, scale)
    if not np.isfinite(q).all():
        return None
    # Column scaling mu_j = lambda_j w_j, w_j = max(1, ||q_j||): the same LP, but a point 1e14 frame radii away enters
    # with O(1) coefficients instead of ones HiGHS cannot resolve (its 1e-7 tolerance times 1e14).
    w = np.maximum(1.0, np.sqrt((q**2).sum(axis=1)))
    subsets = [np.setdiff1d(np.arange(m), drop) for drop in combinations(range(m), f)]
    k = m - f
    n_var = d + len(subsets) * k
    rows, cols, vals = [], [], []
    for s, keep in enumerate(subsets):
        mu = d + s * k + np.arange(k)
        for l in range(d):  # sum_j mu_j q_jl / w_j - z_l = 0
            rows += [s * (d + 1) + l] * (k + 1)
            cols += [*mu, l]
            vals += [*(q[keep, l] / w[keep]), -1.0]
        rows += [s * (d + 1) + d] * k  # sum_j mu_j / w_j = 1
        cols += list(mu)
        vals += list(1.0 / w[keep])
    A = sparse.csr_array((vals, (rows, cols)), shape=(len(subsets) * (d + 1), n_var))
    rhs = np.tile(np.r_[np.zeros(d), 1.0], len(subsets))
    bounds = [(None, None)] * d + [(0, None)] * (n_var - d)
    out = np.empty((2, d, d))
    for side, sign in enumerate((-1.0, 1.0)):
        for l in range(d):
            c = np.zeros(n_var)
            c[l] = sign
            res = linprog(c, A_eq=A, b_eq=rhs, bounds=bounds, method="highs")
            if res.status != 0:
                return None
            out[side, l] = res.x[:d]
    return out * scale + centre


def _safe_points_1d(values: np.ndarray, valid: np.ndarray, f: int) -> tuple[np.ndarray, np.ndarray]:
    """The 1-D safe point per node (the module docstring's ``"1d"``): (S, 1) points and the nodes it exists for."""
    low = np.sort(np.where(valid, values, np.inf), axis=1)
    high = -np.sort(np.where(valid, -values, np.inf), axis=1)
    count = valid.sum(1)
    k = min(f, values.shape[1] - 1)
    with np.errstate(invalid="ignore"):
        mid = (low[:, k] + high[:, k]) / 2  # an infinite value beyond the F trimmed ones leaves it finite
    ok = (count >= safe_size(1, f)) & ~np.isnan(np.where(valid, values, 0.0)).any(1) & np.isfinite(mid)
    return np.where(ok, mid, 0.0)[:, None], ok


def _safe_points_lp(rows: np.ndarray, valid: np.ndarray, f: int) -> tuple[np.ndarray, np.ndarray]:
    d = rows.shape[1]
    point, ok = np.zeros((rows.shape[0], d)), np.zeros(rows.shape[0], dtype=bool)
    for s in range(rows.shape[0]):  # one LP per node: the general-dimension path is exact, not fast
        pts = rows[s][:, valid[s]].T
        if len(pts) < safe_size(d, f):
            continue
        ext = safe_extremes_lp(pts, f)
        if ext is not None:
            point[s] = ext.reshape(-1, d).mean(axis=0)
            ok[s] = np.isfinite(point[s]).all()
    return point, ok


# --- the exact 2-D path, compiled -----------------------------------------------------------------------------------


@njit(cache=True)
def _clip(poly: np.ndarray, nv: int, nx: float, ny: float, c: float, work: np.ndarray) -> int:
    """Clip the convex polygon ``poly[:nv]`` to {z : nx z_0 + ny z_1 <= c}; returns the new vertex count.

    Each edge (k, k + 1) contributes vertex k if kept and its crossing point if it crosses; a polygon the line leaves
    whole is not rewritten."""
    inside = 0
    for k in range(nv):
        inside += nx * poly[k, 0] + ny * poly[k, 1] - c <= _TOL
    if inside == nv:
        return nv
    out = 0
    ek = nx * poly[0, 0] + ny * poly[0, 1] - c
    for k in range(nv):
        j = k + 1 if k + 1 < nv else 0
        ej = nx * poly[j, 0] + ny * poly[j, 1] - c
        if ek <= _TOL:
            work[out, 0], work[out, 1] = poly[k, 0], poly[k, 1]
            out += 1
        if (ek <= _TOL) != (ej <= _TOL):
            t = ek / (ek - ej)
            work[out, 0] = poly[k, 0] + t * (poly[j, 0] - poly[k, 0])
            work[out, 1] = poly[k, 1] + t * (poly[j, 1] - poly[k, 1])
            out += 1
        ek = ej
    for k in range(out):
        poly[k, 0], poly[k, 1] = work[k, 0], work[k, 1]
    return out


@njit(cache=True)
def _extreme_mean(poly: np.ndarray, nv: int) -> tuple[float, float]:
    """Mean of the four coordinate-extreme points of a polygon (a face's midpoint where the extreme is a face)."""
    sx, sy = 0.0, 0.0
    for axis in range(2):
        for sign in (1.0, -1.0):
            best = -np.inf
            for k in range(nv):
                best = max(best, sign * poly[k, axis])
            lo_x, hi_x, lo_y, hi_y = np.inf, -np.inf, np.inf, -np.inf
            for k in range(nv):  # the face attaining the extreme: take its midpoint
                if sign * poly[k, axis] >= best - _TOL:
                    lo_x, hi_x = min(lo_x, poly[k, 0]), max(hi_x, poly[k, 0])
                    lo_y, hi_y = min(lo_y, poly[k, 1]), max(hi_y, poly[k, 1])
            sx += 0.5 * (lo_x + hi_x)
            sy += 0.5 * (lo_y + hi_y)
    return 0.25 * sx, 0.25 * sy


@njit(cache=True, error_model="numpy")
def _normal_angles(x: np.ndarray, y: np.ndarray, n: int, p: int, out: np.ndarray) -> None:
    """out[r]: pseudo-angle in [0, 2) of the normal (-v_1, v_0) of v = (x_r - x_p, y_r - y_p), taken in the upper
    half-plane (y / (|x| + y), monotone in the angle); out[p] = 0. Branch-free, so the loop vectorises."""
    for r in range(n):
        nx, ny = y[p] - y[r], x[r] - x[p]
        sign = -1.0 if ny < 0.0 or (ny == 0.0 and nx < 0.0) else 1.0
        nx, ny = sign * nx, sign * ny
        den = abs(nx) + ny
        den = den if den > 0.0 else 1.0
        out[r] = (ny if nx >= 0.0 else den - nx) / den


_LOW = np.int64(0xFFFF)
_HIGH = ~_LOW
_NO_CODE = np.int64(0x7FFFFFFFFFFFFFFF)
"""The sweep's argmin: non-negative doubles order as their bits do, so (bits & _HIGH) | index, minimised as integers,
gives the index of the smallest (m < 65536). Dropping 16 mantissa bits merges values closer than 2^-36 (3e-11 below
2.0), far inside _GAP, which then counts them as a tie: the result is the exact argmin wherever the sweep goes on."""


@njit(cache=True)
def _sweep_lines(q: np.ndarray, m: int, f: int, keys: np.ndarray) -> int:
    """The lines through two points with at most F points strictly beyond them that bound Safe, by a rotating sweep
    of the (F+1)-th largest projection; returns their count (``keys[:count]``, sorted, as a << 16 | c << 1 | side for
    the pair a < c and the side the exhaustive loop names pos = 0 / neg = 1), or -1 where the set is degenerate for the
    sweep (two crossings within _GAP of each other, the sweep not closing): the caller then tries every pair.

    Safe = {z : n.z <= q(n) for every direction n}, q(n) the (F+1)-th largest of n.q_j. q(n) = n.q_p for the point p
    at rank F+1 (the pivot) until p's projection crosses another point's; the constraints at these crossings imply
    the others (n between two of them is their positive combination). The sweep turns n once round the circle and
    visits the crossings of the pivot in order, O(m) each. A direction is tracked by its pseudo-angle modulo a
    half-turn (in [0, 2): y / (|x| + y) on the upper half-plane, monotone in the angle) and the half it lies in.
    Points within _SAME of each other are one point of that multiplicity (no line is drawn through them).
    """
    # the distinct points, their multiplicity and first index, which lie above the pivot, which pivots' rows of
    # angles are filled, and how far ahead each crossing is (a few allocations: these sets are small)
    reals, ints, flags = np.empty((3, m)), np.zeros((2, m), dtype=np.int64), np.zeros((2, m), dtype=np.bool_)
    x, y, ahead, weight, index, above, filled = reals[0], reals[1], reals[2], ints[0], ints[1], flags[0], flags[1]
    n = 0
    for j in range(m):
        close = 0
        for r in range(n):  # no early exit, so it vectorises: duplicates are rare
            close += (q[j, 0] - x[r]) ** 2 + (q[j, 1] - y[r]) ** 2 <= _SAME * _SAME
        r = 0
        while close and (q[j, 0] - x[r]) ** 2 + (q[j, 1] - y[r]) ** 2 > _SAME * _SAME:
            r += 1
        if close:
            weight[r] += 1
        else:
            x[n], y[n], weight[n], index[n] = q[j, 0], q[j, 1], 1, j
            n += 1
    if n < 2:
        return -1
    theta = 0.3183098861837907  # the start: the normal (1 - t, t) has pseudo-angle t
    total = 0  # the multiplicity strictly above the pivot
    while True:  # take the largest projections until rank F + 1
        pivot, top = 0, -np.inf
        for r in range(n):
            s = (1.0 - theta) * x[r] + theta * y[r]
            if not above[r] and s > top:
                pivot, top = r, s
        if total + weight[pivot] > f:
            break
        above[pivot] = True
        total += weight[pivot]
    start_pivot, start_total = pivot, total
    ang = np.empty((n, n))  # row p: pseudo-angle of the normal of q_r - q_p, filled when p is first a pivot
    bits = ahead.view(np.int64)
    half, turned, skip, count = 0, 0.0, -1, 0
    while True:
        row = ang[pivot]
        if not filled[pivot]:
            _normal_angles(x, y, n, pivot, row)
            filled[pivot] = True
        code = _NO_CODE
        for r in range(n):  # the pseudo-angle ahead of theta of each point's next crossing with the pivot
            g = row[r] - theta
            g = g + 2.0 if g < 0.0 else g + 0.0  # (+ 0.0: no -0.0, whose bits would rank first)
            g = 2.0 if r == skip else g  # the pair just crossed crosses again half a turn on
            g = 9.0 if r == pivot else g
            ahead[r] = g
            code = min(code, (bits[r] & _HIGH) | r)  # argmin as one integer min, which vectorises
        nxt = code & _LOW
        best = ahead[nxt]
        ties = 0
        for r in range(n):
            ties += ahead[r] < best + _GAP
        if skip < 0:  # the start must not sit on a crossing
            for r in range(n):
                gap = row[r] - theta
                if r != pivot and abs(gap - np.round(gap / 2.0) * 2.0) < _GAP:
                    return -1
        if ties > 1 or count >= keys.shape[0]:
            return -1
        turned += best
        if turned >= 4.0:
            break
        if best + theta >= 2.0:  # into the other half-turn
            half ^= 1
        theta = row[nxt]
        # the line bounds Safe on the side the sweep's normal points to: (-v_1, v_0) of v = q_nxt - q_pivot, negated
        # once if reflected into the upper half-plane and once in the second half-turn; side 0 of the exhaustive loop
        # is the normal (-t_1, t_0) of t = q_c - q_a, a < c
        vx, vy = x[nxt] - x[pivot], y[nxt] - y[pivot]
        negated = (vx < 0.0 or (vx == 0.0 and vy > 0.0)) != (half == 1)
        a, c = min(index[pivot], index[nxt]), max(index[pivot], index[nxt])
        along = negated == (index[pivot] > index[nxt])
        keys[count] = (a << 16) | (c << 1) | (0 if along else 1)
        count += 1
        if above[nxt]:  # nxt falls below the pivot
            above[nxt] = False
            total -= weight[nxt]
            if total + weight[pivot] <= f:  # and the pivot's rank F + 1 passes to it
                above[pivot] = True
                total += weight[pivot]
                pivot, skip = nxt, pivot
            else:
                skip = nxt
        elif total + weight[nxt] > f:  # nxt rises past the pivot and takes its rank
            pivot, skip = nxt, pivot
        else:
            above[nxt] = True
            total += weight[nxt]
            skip = nxt
    if pivot != start_pivot or total != start_total:
        return -1
    return count


@njit(cache=True)
def _line(q: np.ndarray, a: int, c: int, side: int) -> tuple[float, float, float]:
    """(nx, ny, offset): the closed half-plane {z : nx z_0 + ny z_1 <= offset}, (nx, ny) a unit normal, bounded by the
    line through q_a and q_c (a < c) on the side away from the side's points (0: the normal (-t_1, t_0) of t = q_c -
    q_a points to them, 1: the opposite normal); the offset is relaxed by its rounding error."""
    tx, ty = q[c, 0] - q[a, 0], q[c, 1] - q[a, 1]
    length = np.sqrt(tx * tx + ty * ty)
    base = a if abs(q[a, 0]) + abs(q[a, 1]) <= abs(q[c, 0]) + abs(q[c, 1]) else c
    bx, by = q[base, 0], q[base, 1]
    nx, ny = -ty / length, tx / length
    offset = nx * bx + ny * by
    # rounding of the offset and of the (relatively exact) direction, felt up to |q_base| + 1 from the base
    offset_err = 8e-16 * (abs(bx) + abs(by) + 1.0)
    if side == 0:
        return nx, ny, offset + offset_err
    return -nx, -ny, -offset + offset_err


@njit(cache=True)
def _clip_line(q: np.ndarray, a: int, c: int, side: int, poly: np.ndarray, nv: int, work: np.ndarray) -> int:
    """Clip ``poly[:nv]`` to the half-plane ``_line(q, a, c, side)``; returns the vertex count."""
    nx, ny, offset = _line(q, a, c, side)
    return _clip(poly, nv, nx, ny, offset, work)


@njit(cache=True)
def _corner_parts(h: np.ndarray, i: int, j: int) -> tuple[float, float, float]:
    """(x, y, det): the boundaries of half-planes i and j of ``h`` (rows nx, ny, offset) meet at (x, y) / det; det is
    the sine of the angle from normal i to normal j."""
    det = h[0, i] * h[1, j] - h[1, i] * h[0, j]
    return h[2, i] * h[1, j] - h[1, i] * h[2, j], h[0, i] * h[2, j] - h[2, i] * h[0, j], det


@njit(cache=True)
def _corner(h: np.ndarray, i: int, j: int) -> tuple[float, float, bool]:
    """The point where the boundaries of half-planes i and j meet, and whether they do: False where the normals are
    (nearly) parallel or j's is not within a half-turn counter-clockwise of i's."""
    x, y, det = _corner_parts(h, i, j)
    if not det > 1e-12:
        return 0.0, 0.0, False
    return x / det, y / det, True


@njit(cache=True)
def _beyond(h: np.ndarray, i: int, j: int, k: int) -> bool:
    """Whether the corner of half-planes i and j lies outside half-plane k by more than _TOL (True where there is
    none). The tolerance keeps the lines through one point (the sweep's lines share their pivots): rounding must not
    drop one of them whose edge goes on elsewhere. Tested on (x, y) and det, without the division."""
    x, y, det = _corner_parts(h, i, j)
    if not det > 1e-12:
        return True
    return h[0, k] * x + h[1, k] * y - h[2, k] * det > _TOL * det


@njit(cache=True)
def _intersect_in_order(h: np.ndarray, k: int, poly: np.ndarray, order: np.ndarray) -> int:
    """The polygon ``poly[:count]`` of the half-planes ``h[:, :k]`` (rows nx, ny, offset, unit normals) in the order of
    their normals round one turn, neighbours less than a half-turn apart (the intersection is bounded): the deque
    algorithm, O(k). Returns count, or 0 where it cannot vouch for the result (parallel or out-of-order neighbours,
    fewer than three sides, a corner outside some half-plane by more than _TOL): the caller then clips.

    Each half-plane drops from the back (front) of the deque the ones whose last (first) corner it cuts off; at the
    end the two ends are trimmed against each other, and the corners of neighbours are the polygon."""
    head, tail = 0, -1
    for i in range(k):
        while tail > head and _beyond(h, order[tail - 1], order[tail], i):
            tail -= 1
        while tail > head and _beyond(h, order[head], order[head + 1], i):
            head += 1
        tail += 1
        order[tail] = i
    while tail - head > 1 and _beyond(h, order[tail - 1], order[tail], order[head]):
        tail -= 1
    while tail - head > 1 and _beyond(h, order[head], order[head + 1], order[tail]):
        head += 1
    count = tail - head + 1
    if count < 3:
        return 0
    for r in range(count):
        i, j = order[head + r], order[head + (r + 1) % count]
        x, y, meet = _corner(h, i, j)
        if not meet:
            return 0
        poly[r, 0], poly[r, 1] = x, y
    outside = 0
    for r in range(count):  # the certificate: every corner inside every half-plane, up to the clipping's tolerance
        x, y = poly[r, 0], poly[r, 1]
        for i in range(k):
            outside += h[0, i] * x + h[1, i] * y - h[2, i] > _TOL
    return count if outside == 0 else 0


@njit(cache=True)
def _sweep_polygon(q: np.ndarray, keys: np.ndarray, count: int, poly: np.ndarray, h: np.ndarray) -> int:
    """``_intersect_in_order`` of the sweep's lines, in its order (their normals turn once round, consecutive ones
    less than a half-turn apart: the intersection is bounded); the lines are left in ``h[:, :count]`` (rows nx, ny,
    offset)."""
    for r in range(count):
        h[0, r], h[1, r], h[2, r] = _line(q, keys[r] >> 16, (keys[r] >> 1) & 0x7FFF, keys[r] & 1)
    return _intersect_in_order(h, count, poly, np.empty(count, dtype=np.int64))


@njit(cache=True)
def _every_line(q: np.ndarray, m: int, f: int, keys: np.ndarray) -> int:
    """The same lines as ``_sweep_lines`` by counting the sides of the line through every pair (O(m^3)), with the
    tolerances that make it exact on degenerate sets: any line with at most F points strictly on a side."""
    qx, qy = q[:m, 0].copy(), q[:m, 1].copy()
    DX, DY, span = np.empty((m, m)), np.empty((m, m)), np.empty((m, m))  # q_j - q_b and its 1-norm, row b
    for k in range(m):
        for j in range(m):
            DX[k, j], DY[k, j] = qx[j] - qx[k], qy[j] - qy[k]
            span[k, j] = abs(DX[k, j]) + abs(DY[k, j])
    count = 0
    for a in range(m):
        for c in range(a + 1, m):
            tx, ty = qx[c] - qx[a], qy[c] - qy[a]
            length = np.sqrt(tx * tx + ty * ty)  # no overflow or underflow: |q| <= _FAR, and closer pairs are skipped
            if length <= _SAME:  # (near-)duplicates: the line through them is noise, and skipping it only enlarges
                continue
            base = a if abs(qx[a]) + abs(qy[a]) <= abs(qx[c]) + abs(qy[c]) else c
            # sides of the line by the cross product t x (q_j - q_base) = length (n . (q_j - q_base)): exactly 0 for
            # j = a and j = c; the tolerance is snapping plus the rounding of the product, scaled by the length
            on_line, rounding = _ON_LINE * length, 4e-16 * length
            pos, neg = 0, 0
            for j in range(m):  # every point, no early exit: the loop vectorises, which is faster than stopping
                side = tx * DY[base, j] - ty * DX[base, j]
                tol = on_line + rounding * span[base, j]
                pos += side > tol
                neg += side < -tol
            if pos <= f:
                keys[count] = (a << 16) | (c << 1)
                count += 1
            if neg <= f:
                keys[count] = (a << 16) | (c << 1) | 1
                count += 1
    return count


@njit(cache=True)
def _safe_region_2d(
    q: np.ndarray, m: int, f: int, poly: np.ndarray, work: np.ndarray, h: np.ndarray
) -> tuple[int, int]:
    """Polygon of Safe_F(q[:m]) for points scaled into the unit disc's frame: (vertex count (0: empty), lines), where
    lines > 0 when the polygon is the ordered intersection of the complete sweep's lines, left in ``h[:, :lines]``.

    A thin set (every point within _THIN of one line, see ``_thin_segment``) gives a degenerate polygon on that line:
    the segment between its (F+1)-th projections from either end. Otherwise a box is clipped by the bounding lines,
    found by the sweep (``_sweep_lines``) or, where the set is degenerate for it, by trying every pair.
    """
    if _thin_segment(q, m, f, poly):
        return 2, 0
    keys = np.empty(m * m, dtype=np.int64)
    count = _sweep_lines(q, m, f, keys)
    if count >= 0:
        nv = _sweep_polygon(q, keys, count, poly, h)
        if nv > 0:
            return nv, count
    else:
        count = _every_line(q, m, f, keys)
    b = 1.0 + _TOL
    poly[0, 0], poly[0, 1], poly[1, 0], poly[1, 1] = -b, -b, b, -b
    poly[2, 0], poly[2, 1], poly[3, 0], poly[3, 1] = b, b, -b, b
    nv = 4
    for k in range(count):
        nv = _clip_line(q, keys[k] >> 16, (keys[k] >> 1) & 0x7FFF, keys[k] & 1, poly, nv, work)
        if nv == 0:
            return 0, 0
    return nv, 0


@njit(cache=True)
def _clear_of_lines(q: np.ndarray, h: np.ndarray, lines: int, px: float, py: float) -> bool:
    """Whether (px, py) lies more than _CLEAR inside each of the complete sweep's ``lines`` half-planes ``h`` with
    every point of q within _NEAR: then its depth is at least F + 1 with that margin, so ``_depth_at_least`` holds.

    Why: consecutive lines of the sweep both pass through the point at rank F + 1 (the pivot P) of every direction n
    between their normals n_1, n_2, and n = a n_1 + b n_2 with a, b >= 0, a + b >= 1 (unit normals less than a
    half-turn apart), so n.p < n.P - _CLEAR: the closed half-plane {n.z >= n.p} holds P and the points above it, F + 1
    or more with multiplicity, each more than _CLEAR beyond p, far above the lines' rounding (under 1e-11 here) and
    the check's slack (5e-10)."""
    if lines == 0:
        return False
    big = 0.0
    for j in range(q.shape[0]):
        big = np.fmax(big, abs(q[j, 0]) + abs(q[j, 1]))  # q is finite here
    inside = 0
    for i in range(lines):
        inside += h[2, i] - h[0, i] * px - h[1, i] * py > _CLEAR
    return big <= _NEAR and inside == lines


@njit(cache=True)
def _thin_segment(q: np.ndarray, m: int, f: int, poly: np.ndarray) -> bool:
    """If q[:m] lies within _THIN of the line through the two farthest of its |X| - F points nearest the centre, write
    Safe's segment on that line to ``poly[:2]`` (the line's points at the (F+1)-th smallest and largest projections)
    and return True. Offsets are measured from a point of that core, so far points do not swamp them.

    Clipping such a sliver by half-planes through its nearly parallel lines is ill-conditioned (a 1e-10 tolerance
    moves a vertex by 1e-10 / angle along the line); on the line the answer is within _THIN of the regular hull.
    """
    # a quick no: the points' covariance has its smaller eigenvalue (their mean squared distance to the best line)
    # above _THIN ** 2, which bounds their mean squared distance to the line of a thin set; rounding allowed for
    mx, my = q[:m, 0].mean(), q[:m, 1].mean()
    sxx, syy, sxy = 0.0, 0.0, 0.0
    for j in range(m):
        dx, dy = q[j, 0] - mx, q[j, 1] - my
        sxx, syy, sxy = sxx + dx * dx, syy + dy * dy, sxy + dx * dy
    sxx, syy, sxy = sxx / m, syy / m, sxy / m
    smaller = 0.5 * (sxx + syy) - np.sqrt(0.25 * (sxx - syy) ** 2 + sxy * sxy)
    if smaller > _THIN**2 + 1e-13 * (sxx + syy):
        return False
    radius = np.empty(m)
    for j in range(m):
        radius[j] = abs(q[j, 0]) + abs(q[j, 1])
    core = np.argsort(radius)[: m - f]  # the |X| - F points nearest the centre: Safe lies in their hull
    best, a, c = 0.0, 0, 0
    for i in core:
        for j in core:
            gap = (q[j, 0] - q[i, 0]) ** 2 + (q[j, 1] - q[i, 1]) ** 2
            if gap > best:
                best, a, c = gap, i, j
    if best == 0.0:
        return False
    length = np.sqrt(best)
    ux, uy = (q[c, 0] - q[a, 0]) / length, (q[c, 1] - q[a, 1]) / length
    proj = np.empty(m)
    for j in range(m):
        dx, dy = q[j, 0] - q[a, 0], q[j, 1] - q[a, 1]
        if j != c and abs(ux * dy - uy * dx) > _THIN:
            return False
        proj[j] = ux * dx + uy * dy
    proj.sort()
    for k, t in enumerate((proj[f], proj[m - 1 - f])):
        poly[k, 0], poly[k, 1] = q[a, 0] + t * ux, q[a, 1] + t * uy
    return True


@njit(cache=True, error_model="numpy")
def _depth_at_least(q: np.ndarray, px: float, py: float, need: int, tol: float) -> bool:
    """Whether every closed half-plane with (px, py) on its boundary holds at least ``need`` of the points q (up to
    ``tol``): Tukey depth >= need, i.e. the point is in Safe. The count only changes where the boundary's normal is
    perpendicular to some q_j - p, so testing the bisector of each arc between consecutive such normals, and its
    opposite (the normals come in opposite pairs), is enough."""
    m = q.shape[0]
    rows = np.empty((7, m))  # one allocation: the normals (upper half-plane, unit length), their angle, q_j - p, |.|
    cx, cy, key, dx, dy, size, kept = rows[0], rows[1], rows[2], rows[3], rows[4], rows[5], rows[6]  # contiguous
    for j in range(m):
        dx[j], dy[j] = q[j, 0] - px, q[j, 1] - py
    for j in range(m):  # branch-free, so it vectorises; the points at p are left out below
        vx, vy = dx[j], dy[j]
        sign = -1.0 if vx < 0.0 or (vx == 0.0 and vy > 0.0) else 1.0  # (-vy, vx) into the upper half-plane
        nx, ny = -sign * vy, sign * vx
        length = np.sqrt(nx * nx + ny * ny)  # |q_j - p| <= 2 _FAR: no overflow
        cx[j], cy[j], size[j] = nx / length, ny / length, length
        key[j] = (cy[j] if cx[j] >= 0.0 else abs(cx[j]) + cy[j] - cx[j]) / (abs(cx[j]) + cy[j])
    order, items = np.empty((2, m), dtype=np.int64)
    k = 0
    for j in range(m):
        if abs(dx[j]) + abs(dy[j]) > tol:  # a point at p lies in every half-plane
            items[k], kept[k] = j, key[j]
            k += 1
    if k == 0:
        return m >= need
    _sort_by_rank(items, kept, k, order)
    nearest = np.inf  # the shortest |q_j - p| among the points not at p
    for i in range(k):
        nearest = min(nearest, size[order[i]])
    plus, minus, clean, last_x, last_y = 0, 0, False, 0.0, 0.0
    for i in range(k):
        a = order[i]
        if i + 1 < k:
            wx, wy = cx[order[i + 1]], cy[order[i + 1]]
        else:  # the arc from the last normal to the first one's opposite
            wx, wy = -cx[order[0]], -cy[order[0]]
        bx, by = cx[a] + wx, cy[a] + wy
        if bx * bx + by * by < 1e-12:  # opposite normals: the arc is a half-turn
            bx, by = -cy[a], cx[a]
        length = np.sqrt(bx * bx + by * by)
        bx, by = bx / length, by / length
        # |b.(q_j - p)| >= |q_j - p| sin(half the arc) for every j: where that clears tol (rounding allowed for), only
        # the points at p are within tol of the boundary, and from one such arc to the next exactly one point, the
        # one whose normal lies between them, changes side: the counts follow in O(1), the same as counting afresh
        if (abs(bx * cy[a] - by * cx[a]) - 1e-15) * nearest > tol:
            if clean:
                j = a
                if last_x * dx[j] + last_y * dy[j] > 0.0:
                    plus, minus = plus - 1, minus + 1
                else:
                    plus, minus = plus + 1, minus - 1
            else:
                plus, minus = _sides(dx, dy, bx, by, tol)
            clean = True
        else:
            plus, minus = _sides(dx, dy, bx, by, tol)
            clean = False
        last_x, last_y = bx, by
        if plus < need or minus < need:
            return False
    return True


@njit(cache=True)
def _sort_by_rank(items: np.ndarray, keys: np.ndarray, k: int, order: np.ndarray) -> None:
    """``order[:k]``: ``items[:k]`` sorted by ``keys[:k]``, stably; each item goes to its rank, counted branch-free (a
    few dozen items: faster here than insertion sort or np.argsort, whose branches mispredict). No NaN key: its rank
    would collide with another's (``_depth_at_least``'s keys are finite: unit normals of vectors longer than tol)."""
    for i in range(k):
        rank, ki = 0, keys[i]
        for j in range(k):
            rank += (keys[j] < ki) | ((keys[j] == ki) & (j < i))
        order[rank] = items[i]


@njit(cache=True)
def _sides(dx: np.ndarray, dy: np.ndarray, bx: float, by: float, tol: float) -> tuple[int, int]:
    """How many of the vectors (dx, dy) lie in the closed half-planes b.v >= -tol and b.v <= tol."""
    plus, minus = 0, 0
    for j in range(dx.shape[0]):
        s = bx * dx[j] + by * dy[j]
        plus += s >= -tol
        minus += s <= tol
    return plus, minus


@njit(cache=True)
def _frame_region(
    pts: np.ndarray, f: int, poly: np.ndarray, work: np.ndarray, h: np.ndarray
) -> tuple[np.ndarray, float, np.ndarray, int, int]:
    """(centre, scale, q, count, lines): the unit frame of ``pts``, the points in it, Safe_F as ``poly[:count]`` in it
    (count 0: empty, also where a coordinate is not finite) and ``_safe_region_2d``'s lines. At least |X| - F copies of
    one point (scale 0): Safe is that point, the frame's origin."""
    centre, scale = _frame(pts, f)
    if scale == 0.0:
        poly[0, 0], poly[0, 1] = 0.0, 0.0
        return centre, scale, pts, 1, 0
    q = _to_frame(pts, centre, scale)
    if not np.isfinite(q.sum()):  # NaN or an infinite coordinate: no region is trusted (the kernels assume finite q)
        return centre, scale, q, 0, 0
    count, lines = _safe_region_2d(q, pts.shape[0], f, poly, work, h)
    return centre, scale, q, count, lines


@njit(cache=True)
def _polygon_2d(pts: np.ndarray, f: int, poly: np.ndarray, work: np.ndarray) -> int:
    """Safe_F(pts) as the polygon ``poly[:count]`` in the original coordinates; returns count (0: empty)."""
    h = np.empty((3, pts.shape[0] ** 2))
    centre, scale, _, count, _ = _frame_region(pts, f, poly, work, h)
    for k in range(count):
        poly[k] = centre + scale * poly[k]
    return count


@njit(cache=True)
def safe_point_2d(
    pts: np.ndarray, f: int, poly: np.ndarray, work: np.ndarray, h: np.ndarray
) -> tuple[float, float, bool]:
    """(x, y, ok): the mean of Safe's coordinate extremes of the 2-D point set ``pts`` (m, 2), ok false when too few
    points, Safe is empty, or the point fails the depth check (see the module docstring for the frame and
    tolerances). The mean and the check are computed in the unit frame, before rounding to the original coordinates.
    ``poly``, ``work`` (4 + m^2, 2) and ``h`` (3, m^2) are scratch (the fused RVO step passes its own)."""
    if pts.shape[0] < 3 * f + 1:
        return 0.0, 0.0, False
    centre, scale, q, nv, lines = _frame_region(pts, f, poly, work, h)
    if nv == 0:
        return 0.0, 0.0, False
    px, py = _extreme_mean(poly, nv)
    # the depth check: near-degenerate sets (a sliver of regular points with Byzantine points just off it) make the
    # region ill-conditioned, and a point of depth < F + 1 may lie outside the regular hull; a point clear of every
    # line of the sweep passes it by construction (``_clear_of_lines``)
    if nv > 1 and not (_clear_of_lines(q, h, lines, px, py) or _depth_at_least(q, px, py, f + 1, _DEPTH_TOL)):
        return 0.0, 0.0, False
    x, y = centre[0] + scale * px, centre[1] + scale * py
    return x, y, np.isfinite(x) and np.isfinite(y)


@njit(cache=True)
def valid_points(x: np.ndarray, y: np.ndarray, valid: np.ndarray, out: np.ndarray) -> int:
    """out[:count] = the points (x_j, y_j) of the slots j with ``valid``, in slot order; returns count."""
    count = 0
    for j in range(valid.shape[0]):
        if valid[j]:
            out[count, 0], out[count, 1] = x[j], y[j]
            count += 1
    return count


@njit(cache=True)
def _safe_points_2d(rows: np.ndarray, valid: np.ndarray, f: int, point: np.ndarray, ok: np.ndarray) -> None:
    """For each set s: ``point[s]``, ``ok[s]`` = ``safe_point_2d`` of the valid slots of ``rows[s]`` (2, M)."""
    m_max = rows.shape[2]
    poly = np.empty((4 + m_max * m_max, 2))
    work, h, gathered = np.empty_like(poly), np.empty((3, m_max * m_max)), np.empty((m_max, 2))
    for s in range(rows.shape[0]):
        m = valid_points(rows[s, 0], rows[s, 1], valid[s], gathered)
        point[s, 0], point[s, 1], ok[s] = safe_point_2d(gathered[:m], f, poly, work, h)


def safe_polygon(points: np.ndarray, f: int) -> np.ndarray:
    """The vertices (k, 2) of Safe_F(points) for a 2-D point set, in order (k = 0 when it is empty; a collinear set
    gives a segment, k = 2; a point, k = 1)."""
    pts = np.ascontiguousarray(points, dtype=float)
    if len(pts) < f + 1:
        return np.empty((0, 2))
    poly = np.empty((4 + len(pts) ** 2, 2))
    count = _polygon_2d(pts, f, poly, np.empty_like(poly))
    return poly[:count].copy()
