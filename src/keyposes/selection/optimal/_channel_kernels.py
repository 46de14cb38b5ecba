"""numba kernels of the channel-space optimum (:mod:`keyposes.selection.optimal.channels`).

The costs, bounds and programmes of the ``"sse"`` and ``"max"`` objectives, in one module:
numba's on-disk cache of a function is keyed on its own source file only, so a kernel calling
a kernel of another module would keep running the old callee after that module changed. The
arguments and the proofs are in :mod:`keyposes.selection.optimal.channels`.

Arrays travel in tuples, so that no kernel takes more than a handful of arguments:

``sums = (Xc, P, Q, S)``
    the centred frames and their prefix sums (:func:`_prefix_sums`);
``costs = (band, table)``
    the short segments' costs and, when it fits, every long segment's (else a 1 x 1 dummy);
``bounds = (offsets, V)``
    the segment-length ranges and the anchored-residual bound of each (:func:`_range_bounds`);
``search = (rmq, lg, stack_a, stack_b)``
    the sparse table of the previous layer, its log table and the bisection stacks;
``limits = (L, W, slack)``
    every segment of up to ``L`` frames is tried, up to ``W`` is a lookup in ``band``, and
    the bounds are shrunk by ``slack``.
"""

from __future__ import annotations

import math

import numpy as np

from keyposes._jit import njit


def _prefix_sums(X):
    """Centred prefix sums: centring leaves every cost unchanged and shrinks cancellation."""
    Xc = X - X.mean(axis=0)
    n, d = Xc.shape
    t = np.arange(n, dtype=np.float64)[:, None]
    P = np.zeros((n + 1, d))
    Q = np.zeros((n + 1, d))
    S = np.zeros(n + 1)
    np.cumsum(Xc, axis=0, out=P[1:])
    np.cumsum(t * Xc, axis=0, out=Q[1:])
    np.cumsum(np.einsum("ij,ij->i", Xc, Xc), out=S[1:])
    return np.ascontiguousarray(Xc), P, Q, S


@njit(fastmath=True, inline="always")
def _sse(sums, i, j):
    """Squared error of the frames i..j rebuilt by the chord from x_i to x_j, O(D)."""
    Xc, P, Q, S = sums
    h = j - i
    if h < 2:
        return 0.0
    n = h + 1
    xi_p = 0.0
    xi_xi = 0.0
    q_d = 0.0
    xi_d = 0.0
    d_d = 0.0
    for c in range(Xc.shape[1]):
        xi = Xc[i, c]
        px = P[j + 1, c] - P[i, c]
        qx = Q[j + 1, c] - Q[i, c] - i * px
        dc = Xc[j, c] - xi
        xi_p += xi * px
        xi_xi += xi * xi
        q_d += qx * dc
        xi_d += xi * dc
        d_d += dc * dc
    sum_y2 = (S[j + 1] - S[i]) - 2.0 * xi_p + n * xi_xi
    cross = q_d - 0.5 * h * n * xi_d
    cost = sum_y2 - 2.0 * cross / h + d_d * n * (2.0 * h + 1.0) / (6.0 * h)
    return max(0.0, cost)


@njit
def _sse_band(sums, L):
    """band[j, h] = c(j - h, j) for 1 <= h <= L (inf where j - h < 0)."""
    Xc = sums[0]
    n = Xc.shape[0]
    band = np.full((n, L + 1), np.inf)
    for j in range(n):
        for h in range(1, min(L, j) + 1):
            band[j, h] = _sse(sums, j - h, j)
    return band


@njit
def _combine_rows(table, j0, blocks, dots, S, L):
    """Fill rows j0.. of table[j, i] = c(i, j) from the block products ``blocks = (M1T, M2, G)``
    and the per-frame dot products ``dots = (u, v, w, z, sq)`` (see _sse_table)."""
    M1T, M2, G = blocks
    u, v, w, z, sq = dots
    for r in range(M2.shape[0]):
        j = j0 + r
        for i in range(j - L):
            h = j - i
            n = h + 1.0
            s2 = n * (2.0 * h + 1.0) / (6.0 * h)
            cross = M1T[r, i] - u[i] - n * v[i] + w[j] - i * z[j] + M2[r, i]
            c = (S[j + 1] - S[i]) - 2.0 * cross / h + (sq[i] + sq[j]) * s2 + 2.0 * G[r, i] * (0.5 * n - s2)
            table[j, i] = max(0.0, c)


def _sse_table(sums, L, block=512):
    """table[j, i] = c(i, j) for every i < j - L (the short ones come from the band, 0 here).

    With R[m] = (m - 1) P[m] - Q[m] and T[m] = m P[m] - Q[m], the only terms of c(i, j) that
    mix i and j are x_i . R[j + 1], x_j . T[i] and x_i . x_j: three matrix products, done by
    BLAS in row blocks so that only the table itself is large.
    """
    Xc, P, Q, S = sums
    n = Xc.shape[0]
    m = np.arange(n + 1, dtype=np.float64)[:, None]
    R = (m - 1.0) * P - Q
    T = m * P - Q
    u = np.einsum("ij,ij->i", Xc, R[:n])
    v = np.einsum("ij,ij->i", Xc, P[:n])
    w = np.einsum("ij,ij->i", Xc, Q[1:])
    z = np.einsum("ij,ij->i", Xc, P[1:])
    sq = np.einsum("ij,ij->i", Xc, Xc)
    table = np.zeros((n, n))
    for j0 in range(0, n, block):
        j1 = min(n, j0 + block)
        XJ = Xc[j0:j1]
        M1T = R[j0 + 1 : j1 + 1] @ Xc[:j1].T
        TX = XJ @ np.concatenate([T[:j1], Xc[:j1]]).T
        _combine_rows(
            table, j0, (M1T, np.ascontiguousarray(TX[:, :j1]), np.ascontiguousarray(TX[:, j1:])), (u, v, w, z, sq), S, L
        )
    return table


@njit
def _anchored_residual(sums, a, b, j):
    """Residual of frames a..b (inclusive) fitted by the best line through (j, x_j), O(D).

    Any chord ending at x_j is such a line, and adding frames never lowers the residual, so
    this lower-bounds c(i, j) for every i < a.
    """
    Xc, P, Q, S = sums
    m = b - a + 1
    if m < 1:
        return 0.0
    # sums over t = a..b of (t - j) and (t - j)^2
    u1 = 0.0
    u2 = 0.0
    for t in range(a, b + 1) if m < 8 else range(0):
        u1 += t - j
        u2 += (t - j) * (t - j)
    if m >= 8:
        lo = a - j
        hi = b - j
        u1 = 0.5 * (lo + hi) * m
        u2 = (hi * (hi + 1.0) * (2.0 * hi + 1.0) - (lo - 1.0) * lo * (2.0 * lo - 1.0)) / 6.0
    xj_p = 0.0
    xj_xj = 0.0
    w2 = 0.0
    for c in range(Xc.shape[1]):
        xj = Xc[j, c]
        px = P[b + 1, c] - P[a, c]
        w = (Q[b + 1, c] - Q[a, c]) - j * px - xj * u1  # sum of (t - j)(x_t - x_j)
        xj_p += xj * px
        xj_xj += xj * xj
        w2 += w * w
    r = (S[b + 1] - S[a]) - 2.0 * xj_p + m * xj_xj - w2 / u2
    return max(0.0, r)


@njit
def _long_segment_floor(sums, max_seg):
    """A lower bound on the cost of every segment longer than ``max_seg`` frames (inf if none)."""
    n = sums[0].shape[0]
    floor = np.inf
    for j in range(max_seg + 1, n):
        floor = min(floor, _anchored_residual(sums, j - max_seg, j - 1, j))
    return floor


def _long_offsets(L, limit, ratio=1.25):
    """Segment lengths L = o_0 < o_1 < ... < o_last = limit: range m holds (o_m, o_m+1]."""
    o = [L]
    while o[-1] < limit:
        o.append(min(limit, max(o[-1] + 1, math.ceil(o[-1] * ratio))))
    return np.array(o, dtype=np.int64)


@njit
def _range_bounds(sums, offsets):
    """V[j, m] = anchored residual of frames j - offsets[m] .. j - 1 (inf where it leaves 0)."""
    n = sums[0].shape[0]
    n_off = offsets.shape[0]
    V = np.full((n, n_off), np.inf)
    for j in range(n):
        for m in range(n_off):
            a = j - offsets[m]
            if a < 0:
                break
            V[j, m] = _anchored_residual(sums, a, j - 1, j)
    return V


@njit
def _build_rmq(prev, table):
    n = prev.shape[0]
    table[0, :] = prev
    step = 1
    for lev in range(1, table.shape[0]):
        for i in range(n - 2 * step + 1):
            a = table[lev - 1, i]
            b = table[lev - 1, i + step]
            table[lev, i] = min(b, a)
        step *= 2


@njit(inline="always")
def _rmq(table, lg, a, b):
    """min(prev[a..b]) in O(1) from the sparse table; lg[m] = floor(log2 m)."""
    lev = lg[b - a + 1]
    x = table[lev, a]
    y = table[lev, b - (1 << lev) + 1]
    return min(y, x)


@njit
def _sse_layers(sums, costs, bounds, L, max_keys, max_seg, slack):
    """All layers of the "sse" programme; exact (see the module docstring).

    Segments of up to L frames (``band``, or ``table`` when it holds every segment) are all
    tried. Longer ones are grouped by length into ranges of start frames for each end frame
    j; a range is opened only when min(prev over the range) plus the anchored residual of
    its shortest interior is below the best found so far. An opened range is scanned (with
    the table) or bisected with the same bound until single segments are costed (without).
    Returns the optimum per count, the back pointers and how many long segments were costed.
    """
    n = sums[0].shape[0]
    W = costs[0].shape[1] - 1  # every segment of up to W frames is a lookup in band; all up to L are tried
    back = np.zeros((max_keys + 1, n), dtype=np.int32)
    errors = np.full(max_keys + 1, np.nan)
    prev = np.full(n, np.inf)
    prev[0] = 0.0
    cur = np.empty(n)
    n_lev = 1
    while (1 << n_lev) <= n:
        n_lev += 1
    rmq = np.full((n_lev, n), np.inf)
    lg = np.zeros(n + 1, dtype=np.int64)
    for m in range(2, n + 1):
        lg[m] = lg[m // 2] + 1
    stack_a = np.empty(128, dtype=np.int64)
    stack_b = np.empty(128, dtype=np.int64)
    search = (rmq, lg, stack_a, stack_b)
    limits = (L, W, slack)
    n_long = 0
    for k in range(2, max_keys + 1):
        cur[:] = np.inf
        _build_rmq(prev, rmq)
        lo = k - 2  # prev[i] is finite only from here
        j_first = k - 1 if k < max_keys else n - 1
        # with segments of at most max_seg frames, j is reached by k keys only up to (k - 1) max_seg,
        # and reaches the last frame with the keys left only from n - 1 - (max_keys - k) max_seg on;
        # every count's path keeps within both, so skipping the rest leaves every errors[k] exact
        j_first = max(j_first, n - 1 - (max_keys - k) * max_seg)
        j_last = min(n - 1, (k - 1) * max_seg)
        for j in range(j_first, j_last + 1):
            best, arg, costed = _best_into(j, lo, prev, sums, costs, bounds, search, limits)
            cur[j] = best
            back[k, j] = arg
            n_long += costed
        errors[k] = cur[n - 1]
        prev, cur = cur, prev
    return errors, back, n_long


@njit
def _best_into(j, lo, prev, sums, costs, bounds, search, limits):
    """min over i of prev[i] + c(i, j), its argmin and how many long segments were costed."""
    band, table = costs
    offsets, V = bounds
    rmq, lg, stack_a, stack_b = search
    L, W, slack = limits
    have_table = table.shape[0] == sums[0].shape[0]
    n_off = offsets.shape[0]
    best = np.inf
    arg = -1
    costed = 0
    for h in range(1, min(L, j - lo) + 1):
        v = prev[j - h] + band[j, h]
        if v < best:
            best = v
            arg = j - h
    for m in range(n_off - 1):
        b = j - offsets[m] - 1
        if b < lo:
            break
        a = max(lo, j - offsets[m + 1])
        vm = V[j, m] * slack  # lower bound on c(i, j) for every i in a..b
        if vm >= best:
            break  # V[j, m] only grows with m (longer interiors) and prev >= 0
        if _rmq(rmq, lg, a, b) + vm >= best:
            continue
        if have_table or offsets[m + 1] <= W:
            # costs are lookups (the full table, or the wide band): scanning beats refining the bound
            for i in range(b, a - 1, -1):
                p = prev[i]
                if p + vm >= best:
                    continue
                costed += 1
                v = p + (table[j, i] if have_table else band[j, j - i])
                if v < best:
                    best = v
                    arg = i
            continue
        stack_a[0] = a
        stack_b[0] = b
        top = 1
        while top > 0:
            top -= 1
            ra = stack_a[top]
            rb = stack_b[top]
            if rb - ra < 8:
                for i in range(rb, ra - 1, -1):
                    p = prev[i]
                    if p >= best:
                        continue
                    costed += 1
                    v = p + _sse(sums, i, j)
                    if v < best:
                        best = v
                        arg = i
                continue
            mid = (ra + rb) // 2
            # left half (longer segments) goes on the stack first, so the right is popped first
            if _rmq(rmq, lg, ra, mid) + _anchored_residual(sums, mid + 1, j - 1, j) * slack < best:
                stack_a[top] = ra
                stack_b[top] = mid
                top += 1
            if _rmq(rmq, lg, mid + 1, rb) + _anchored_residual(sums, rb + 1, j - 1, j) * slack < best:
                stack_a[top] = mid + 1
                stack_b[top] = rb
                top += 1
    return best, arg, costed


# ---------------------------------------------------------------------------------------
# The "max" objective


@njit
def _seg_max(X, i, j, linf, stop):
    """Worst frame error of segment (i, j), exiting early once it reaches ``stop``."""
    worst = 0.0
    h = j - i
    for t in range(i + 1, j):
        a = (t - i) / h
        e = 0.0
        for c in range(X.shape[1]):
            r = abs(X[t, c] - (1.0 - a) * X[i, c] - a * X[j, c])
            if linf:
                e = max(e, r)
            else:
                e += r * r
        if not linf:
            e = math.sqrt(e)
        if e > worst:
            worst = e
            if worst >= stop:
                return worst
    return worst


@njit(inline="always")
def _narrow_cone(s_lo, s_hi, X, a, b, u, e):
    """Intersect the slope cone ``[s_lo, s_hi]`` (per feature, in place) with the slopes
    ``(X[a] - X[b] +- e) / u`` that keep one interior frame within ``e``; True once it is empty."""
    empty = False
    for c in range(s_lo.shape[0]):
        r = X[a, c] - X[b, c]
        s_lo[c] = max(s_lo[c], (r - e) / u)
        s_hi[c] = min(s_hi[c], (r + e) / u)
        if s_lo[c] > s_hi[c]:
            empty = True
    return empty


@njit(inline="always")
def _in_cone(X, i, j, s_lo, s_hi):
    """Whether the slope of the segment ``i -> j`` lies inside the cone in every feature."""
    for c in range(s_lo.shape[0]):
        sl = (X[j, c] - X[i, c]) / (j - i)
        if sl < s_lo[c] or sl > s_hi[c]:
            return False
    return True


@njit
def _max_layers(X, max_keys, max_seg, linf):
    """All layers of the "max" programme, exact.

    For each end frame j, start frames are tried nearest first while a slope cone allows:
    a chord from x_i to x_j keeps an interior frame t within e only if, in every feature,
    its slope (x_j - x_i) / (j - i) lies in [(x_j - x_t - e) / (j - t), (x_j - x_t + e) / (j - t)]
    (a feature's error is at most the frame's, in either norm). With e the best so far,
    the cone's intervals only tighten as i moves back; once one is empty no earlier start
    can win, and a start outside the cone is skipped without costing it.
    """
    n, d = X.shape
    back = np.zeros((max_keys + 1, n), dtype=np.int32)
    errors = np.full(max_keys + 1, np.nan)
    prev = np.full(n, np.inf)
    prev[0] = 0.0
    cur = np.empty(n)
    s_lo = np.empty(d)
    s_hi = np.empty(d)
    for k in range(2, max_keys + 1):
        cur[:] = np.inf
        j_start = k - 1 if k < max_keys else n - 1
        for j in range(j_start, n):
            best = np.inf
            arg = -1
            lo = max(k - 2, j - max_seg)
            s_lo[:] = -np.inf
            s_hi[:] = np.inf
            for i in range(j - 1, lo - 1, -1):
                if i < j - 1:
                    # frame i + 1 has just become interior: narrow the cone
                    e = best * (1.0 + 1e-9) + 1e-12
                    if _narrow_cone(s_lo, s_hi, X, j, i + 1, j - (i + 1.0), e):
                        break
                p = prev[i]
                if p >= best:
                    continue
                if not _in_cone(X, i, j, s_lo, s_hi):
                    continue
                cost = _seg_max(X, i, j, linf, best)
                v = max(cost, p)
                if v < best:
                    best = v
                    arg = i
            cur[j] = best
            back[k, j] = arg
        errors[k] = cur[n - 1]
        prev, cur = cur, prev
    return errors, back


@njit
def _fewest_max(X, max_error, max_seg, linf):
    """Breadth-first search: fewest keys with every segment's worst error <= max_error.

    From each start i, ends j are tried forward inside the slope cone of the frames passed
    (see _max_layers, here with a fixed e); once the cone is empty no later end can do.
    """
    n, d = X.shape
    level = np.full(n, -1, dtype=np.int64)
    parent = np.full(n, -1, dtype=np.int64)
    level[0] = 1
    frontier = [0]
    depth = 1
    e = max_error * (1.0 + 1e-9) + 1e-12
    s_lo = np.empty(d)
    s_hi = np.empty(d)
    while level[n - 1] < 0 and len(frontier) > 0:
        depth += 1
        nxt = []
        for i in frontier:
            s_lo[:] = -np.inf
            s_hi[:] = np.inf
            for j in range(i + 1, min(n, i + max_seg + 1)):
                # from j = i + 2 on, frame j - 1 has just become interior
                if j > i + 1 and _narrow_cone(s_lo, s_hi, X, j - 1, i, j - 1.0 - i, e):
                    break
                if level[j] >= 0:
                    continue
                if not _in_cone(X, i, j, s_lo, s_hi):
                    continue
                if _seg_max(X, i, j, linf, max_error * (1.0 + 1e-12)) <= max_error:
                    level[j] = depth
                    parent[j] = i
                    nxt.append(j)
        frontier = sorted(nxt)
    return parent
