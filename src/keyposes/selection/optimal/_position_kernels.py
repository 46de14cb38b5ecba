"""numba kernels of the position-space optimum (costs, bounds, programmes), in one module.

They live together because numba's on-disk cache of a function is keyed on its own source
file only: a kernel calling a kernel of another module keeps running the old callee after
that module changes, until its own file changes too. The arguments and the proofs are in
:mod:`keyposes.selection.optimal.position_cost` and :mod:`keyposes.selection.optimal.positions`;
this module is longer than the project's usual 500 lines for that reason.

Arrays travel in tuples, so that no kernel takes more than ten arguments:

``m``, the model (:meth:`PositionModel.kernel_args`)
    ``(quats, trans, positions, parents, weights, need, chains, n_chain, frame_weights, blend)``
    (``weights[k]``: the loosest weight of joint ``k`` over the frames, what the bounds use;
    ``frame_weights[t, k]``: its weight at frame ``t``, what a segment's cost uses);
``bd``, the bounds (:meth:`PositionModel.bound_args`)
    ``(quats, trans, rel, parents, reach, theta_cap, dtrans_cap, path_angle, path_trans, C, fac, blend)``;

``blend`` says how joint rotations are played between keys: ``SLERP`` (0) or ``NLERP`` (1,
``normalize((1 - a) q_i + a q_j)``, Blender); the bounds then use ``4 tan(theta / 4)`` for
every rotation angle ``theta`` (the nlerp bound of :mod:`~keyposes.selection.optimal.position_cost`).
``st``, the scan state (:func:`_scan_state`), and ``ws``, the scratch space (:func:`_workspace`).
"""

from __future__ import annotations

import math

import numpy as np

from keyposes._jit import njit

SLERP = 0
NLERP = 1


@njit(fastmath=False, inline="always")
def nlerp_angle(theta):
    """A cap on the angle nlerp turns per unit of blend, from a cap ``theta`` on the whole turn:
    ``4 tan(min(theta, pi) / 4)`` (``>= theta``; 4 at a half turn)."""
    return 4.0 * math.tan(min(theta, math.pi) / 4.0)


@njit(fastmath=False)
def _setup(quats, i, j, k, th, inv_sin, sgn, small, blend):
    """Slerp coefficients of joint k for segment (i, j), as rotations.slerp computes them; for
    nlerp the linear weights (``small``), normalised in :func:`_joint` as rotations.nlerp does."""
    d = 0.0
    for c in range(4):
        d += quats[i, k, c] * quats[j, k, c]
    s = 1.0
    if d < 0.0:
        s = -1.0
        d = -d
    if d > 1.0:
        d = 1.0
    theta = math.acos(d)
    st = math.sin(theta)
    sgn[k] = s
    th[k] = theta
    if st < 1e-8 or blend == NLERP:
        small[k] = True
        inv_sin[k] = 1.0
    else:
        small[k] = False
        inv_sin[k] = 1.0 / st


@njit(fastmath=False)
def _joint(quats, trans, parents, i, j, k, a, ws):
    """World rotation and position of joint k at blend a (its parent's must be done); the slerp
    coefficients and the world rotations and positions are those of ``ws`` (:func:`_workspace`)."""
    th, inv_sin, sgn, small, _, wm, wp, _ = ws
    if small[k]:
        w0 = 1.0 - a
        w1 = a
    else:
        w0 = math.sin((1.0 - a) * th[k]) * inv_sin[k]
        w1 = math.sin(a * th[k]) * inv_sin[k]
    w1 *= sgn[k]
    qw = w0 * quats[i, k, 0] + w1 * quats[j, k, 0]
    qx = w0 * quats[i, k, 1] + w1 * quats[j, k, 1]
    qy = w0 * quats[i, k, 2] + w1 * quats[j, k, 2]
    qz = w0 * quats[i, k, 3] + w1 * quats[j, k, 3]
    if small[k]:
        # the linear blend (nlerp, or slerp below 1e-8 rad) normalised, as rotations.nlerp and
        # rotations.slerp do; slerp's own weights give a unit quaternion up to rounding already
        inv = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw, qx, qy, qz = qw * inv, qx * inv, qy * inv, qz * inv
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    wx, wy, wz = qw * qx, qw * qy, qw * qz
    m00 = 1 - 2 * (yy + zz)
    m01 = 2 * (xy - wz)
    m02 = 2 * (xz + wy)
    m10 = 2 * (xy + wz)
    m11 = 1 - 2 * (xx + zz)
    m12 = 2 * (yz - wx)
    m20 = 2 * (xz - wy)
    m21 = 2 * (yz + wx)
    m22 = 1 - 2 * (xx + yy)
    t0 = (1.0 - a) * trans[i, k, 0] + a * trans[j, k, 0]
    t1 = (1.0 - a) * trans[i, k, 1] + a * trans[j, k, 1]
    t2 = (1.0 - a) * trans[i, k, 2] + a * trans[j, k, 2]
    p = parents[k]
    if p < 0:
        wm[k, 0, 0] = m00
        wm[k, 0, 1] = m01
        wm[k, 0, 2] = m02
        wm[k, 1, 0] = m10
        wm[k, 1, 1] = m11
        wm[k, 1, 2] = m12
        wm[k, 2, 0] = m20
        wm[k, 2, 1] = m21
        wm[k, 2, 2] = m22
        wp[k, 0] = t0
        wp[k, 1] = t1
        wp[k, 2] = t2
        return
    for r in range(3):
        a0 = wm[p, r, 0]
        a1 = wm[p, r, 1]
        a2 = wm[p, r, 2]
        wm[k, r, 0] = a0 * m00 + a1 * m10 + a2 * m20
        wm[k, r, 1] = a0 * m01 + a1 * m11 + a2 * m21
        wm[k, r, 2] = a0 * m02 + a1 * m12 + a2 * m22
        wp[k, r] = wp[p, r] + a0 * t0 + a1 * t1 + a2 * t2


@njit(fastmath=False, inline="always")
def _err(positions, t, k, wp):
    d0 = wp[k, 0] - positions[t, k, 0]
    d1 = wp[k, 1] - positions[t, k, 1]
    d2 = wp[k, 2] - positions[t, k, 2]
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


@njit(fastmath=False)
def _segment(m, i, j, sse, stop, hint, ws):
    """Cost of segment (i, j) with early exit once it exceeds ``stop``.

    ``hint`` (int64[2], in/out) is (frame, joint) to try first; when the cost exceeds ``stop``
    the frame and joint that made it so are written back. ``ws`` is the scratch space of
    :func:`_workspace`. Returns ``(cost, complete)``: the exact cost when ``complete``,
    otherwise a value ``> stop`` that the cost is at least.
    """
    quats, trans, positions, parents, _, need, chains, n_chain, fw, blend = m
    th, inv_sin, sgn, small, stamp, wm, wp, tag = ws
    n_j = quats.shape[1]
    if j - i < 2:
        return 0.0, True
    tag[0] += 1
    cur = tag[0]
    h = float(j - i)
    total = 0.0
    ht = hint[0]
    hk = hint[1]
    if i < ht < j and 0 <= hk < n_j:
        a = (ht - i) / h
        for c in range(n_chain[hk]):
            r = chains[hk, c]
            if stamp[r] != cur:
                _setup(quats, i, j, r, th, inv_sin, sgn, small, blend)
                stamp[r] = cur
                tag[2] += 1
            _joint(quats, trans, parents, i, j, r, a, ws)
            tag[1] += 1
            if fw[ht, r] > 0.0:
                e = fw[ht, r] * _err(positions, ht, r, wp)
                if (sse and e * e > stop) or (not sse and e > stop):
                    hint[1] = r
                    return (e * e if sse else e), False
    # frames from the middle outwards: a segment that fails mostly fails far from its keys
    mid = (i + j) // 2
    for r in range(j - i - 1):
        t = mid + (r + 1) // 2 if r % 2 == 1 else mid - r // 2
        a = (t - i) / h
        for k in range(n_j):
            if not need[k]:
                continue
            if stamp[k] != cur:
                _setup(quats, i, j, k, th, inv_sin, sgn, small, blend)
                stamp[k] = cur
                tag[2] += 1
            _joint(quats, trans, parents, i, j, k, a, ws)
            tag[1] += 1
            if fw[t, k] > 0.0:
                e = fw[t, k] * _err(positions, t, k, wp)
                if sse:
                    total += e * e
                    if total > stop:
                        hint[0] = t
                        hint[1] = k
                        return total, False
                elif e > total:
                    total = e
                    if total > stop:
                        hint[0] = t
                        hint[1] = k
                        return total, False
    return total, True


def _workspace(n_joints: int):
    """Scratch space of :func:`_segment`: per-joint slerp coefficients (angle, 1 / sin, sign of the
    far key, small-angle flag), the segment stamp that says which are current, world rotations
    and positions, and counters ``tag``: [segments started, joint evaluations, slerp set-ups]
    (the figures quoted in ``docs/selectors.md``)."""
    return (
        np.zeros(n_joints),
        np.zeros(n_joints),
        np.zeros(n_joints),
        np.zeros(n_joints, dtype=np.bool_),
        np.full(n_joints, -1, dtype=np.int64),
        np.zeros((n_joints, 3, 3)),
        np.zeros((n_joints, 3)),
        np.zeros(3, dtype=np.int64),
    )


@njit
def _keys_cost(m, keys, sse, stop, ws):
    """Cost of a key set (max or sum over its segments), stopping once it exceeds ``stop``."""
    hint = np.full(2, -1, dtype=np.int64)
    total = 0.0
    for s in range(keys.shape[0] - 1):
        left = stop - total if sse else stop
        c, _ = _segment(m, keys[s], keys[s + 1], sse, left, hint, ws)
        if sse:
            total += c
        else:
            total = max(total, c)
        if total > stop:
            return total, False
    return total, True


@njit
def _chain_caps(parents, reach, theta, dtrans, out):
    """C_k of (2) for every joint from per-joint caps, by C_k = C_p + reach_k S_k + dT_k."""
    n_j = parents.shape[0]
    S = np.zeros(n_j)
    for k in range(n_j):
        p = parents[k]
        if p < 0:
            out[k] = 0.0
            S[k] = 0.0
        else:
            S[k] = S[p] + theta[p]
            out[k] = out[p] + reach[k] * S[k] + dtrans[k]


@njit(inline="always")
def _narrow_cone(s_lo, s_hi, X, a, b, u, e):
    """Intersect the slope cone ``[s_lo, s_hi]`` (per coordinate, in place) with the slopes
    ``(X[a] - X[b] +- e) / u`` that keep one interior frame within ``e``; True once it is empty.
    (As in ``optimal``; repeated here so that this module's numba cache depends on no other file.)"""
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
    """Whether the slope of the segment ``i -> j`` lies inside the cone in every coordinate."""
    for c in range(s_lo.shape[0]):
        sl = (X[j, c] - X[i, c]) / (j - i)
        if sl < s_lo[c] or sl > s_hi[c]:
            return False
    return True


@njit
def _scan_reset(st):
    mind, dmax2, g = st[0], st[1], st[2]
    mind[:] = 1.0
    dmax2[:] = 0.0
    g[:] = 0.0


@njit
def _scan_add(bd, st, anchor, s, t, u, thr):
    """Frame ``s`` joins the window of the anchor (exact caps); frame ``t``, ``u`` frames from the
    anchor, becomes interior (a witness of (3), with threshold ``thr``) when ``u > 0``."""
    quats, trans, rel, fac = bd[0], bd[1], bd[2], bd[10]
    mind, dmax2, g = st[0], st[1], st[2]
    n_j = quats.shape[1]
    for k in range(n_j):
        d = abs(
            quats[s, k, 0] * quats[anchor, k, 0]
            + quats[s, k, 1] * quats[anchor, k, 1]
            + quats[s, k, 2] * quats[anchor, k, 2]
            + quats[s, k, 3] * quats[anchor, k, 3]
        )
        if d < mind[k]:
            mind[k] = d
        e0 = trans[s, k, 0] - trans[anchor, k, 0]
        e1 = trans[s, k, 1] - trans[anchor, k, 1]
        e2 = trans[s, k, 2] - trans[anchor, k, 2]
        e = e0 * e0 + e1 * e1 + e2 * e2
        if e > dmax2[k]:
            dmax2[k] = e
    # witnesses only need to be some of the interior frames (a subset gives a weaker bound, still
    # sound); far from the anchor every (u // 8)-th frame is enough. The caps above need them all.
    if u <= 0 or u % max(1, u // 8) != 0:
        return
    for k in range(1, n_j):
        beta = thr * fac[k]
        if not beta < np.inf:
            continue
        d0 = rel[t, k, 0] - rel[anchor, k, 0]
        d1 = rel[t, k, 1] - rel[anchor, k, 1]
        d2 = rel[t, k, 2] - rel[anchor, k, 2]
        d2s = d0 * d0 + d1 * d1 + d2 * d2
        if d2s > beta * beta:
            v = (math.sqrt(d2s) - beta) / u
            if v > g[k]:
                g[k] = v


@njit
def _tail_excluded(bd, st, anchor, direction, h, ratio):
    """True when no segment longer than ``h`` from the anchor can meet the threshold the witnesses
    were taken with: the tiers (h_m, h_m+1] of lengths are ruled out one by one, with caps valid
    over each tier (scanned caps plus path length beyond, at most the global caps)."""
    quats, parents, reach, theta_cap, dcap, plc, tlc = bd[0], bd[3], bd[4], bd[5], bd[6], bd[7], bd[8]
    nl = bd[11] == NLERP  # theta_cap is then already the nlerp cap
    mind, dmax2, g, th, dt, C = st[0], st[1], st[2], st[3], st[4], st[5]
    n, n_j = quats.shape[0], quats.shape[1]
    lim = (n - 1 - anchor) if direction > 0 else anchor
    any_g = False
    for k in range(n_j):
        if g[k] > 0.0:
            any_g = True
    if not any_g:
        return h >= lim
    hm = h
    while hm < lim:
        hn = min(lim, max(hm + 1, int(math.ceil(hm * ratio))))
        a = anchor + direction * h
        b = anchor + direction * hn
        lo = min(a, b)
        hi = max(a, b)
        saturated = True
        for k in range(n_j):
            d = mind[k]
            t_scan = 4.0 * math.sqrt(max(0.0, 1.0 - d) / (1.0 + d))  # 4 tan(theta / 4) >= theta
            th_k = (t_scan + plc[hi, k] - plc[lo, k]) * (1.0 + 1e-9)
            if nl:
                th_k = nlerp_angle(th_k) * (1.0 + 1e-9)
            th[k] = min(theta_cap[k], th_k)
            dt[k] = min(dcap[k], (math.sqrt(dmax2[k]) + tlc[hi, k] - tlc[lo, k]) * (1.0 + 1e-9))
            if th[k] < theta_cap[k] or dt[k] < dcap[k]:
                saturated = False
        _chain_caps(parents, reach, th, dt, C)
        ok = False
        for k in range(1, n_j):
            if g[k] * (hm + 1) > C[k] * (1.0 + 1e-9):
                ok = True
                break
        if not ok:
            return False
        if saturated:
            return True  # later tiers: the same caps and longer segments
        hm = hn
    return True


def _scan_state(n_joints: int):
    return tuple(np.zeros(n_joints) for _ in range(6))


@njit
def _bfs(m, root, bd, st, ws, budget, ratio, max_seg, min_gap):
    """Breadth-first search for the fewest keys within ``budget`` over segments of ``min_gap``
    to ``max_seg`` frames: returns parents (``parent[n - 1] < 0``: no such key set), how many
    segments were costed, and whether the cap cut no scan short (then the answer is the fewest
    over all key sets; the argument is in ``positions``)."""
    weights = m[4]
    n = root.shape[0]
    level = np.full(n, -1, dtype=np.int64)
    parent = np.full(n, -1, dtype=np.int64)
    level[0] = 0
    frontier = np.zeros(n, dtype=np.int64)
    nxt = np.zeros(n, dtype=np.int64)
    nf = 1
    hint = np.full(2, -1, dtype=np.int64)
    wr = weights[0]
    use_cone = wr > 0.0
    e_root = (budget / wr) * (1.0 + 1e-9) + 1e-12 if use_cone else np.inf
    s_lo = np.empty(3)
    s_hi = np.empty(3)
    depth = 0
    costed = 0
    uncut = True
    while level[n - 1] < 0 and nf > 0:
        depth += 1
        nn = 0
        for f in range(nf):
            i = frontier[f]
            s_lo[:] = -np.inf
            s_hi[:] = np.inf
            _scan_reset(st)
            check = 4
            j_end = min(n, i + max_seg + 1)
            proved = False
            for j in range(i + 1, j_end):
                h = j - i
                _scan_add(bd, st, i, j, j - 1, h - 1, budget)
                if use_cone and h > 1 and _narrow_cone(s_lo, s_hi, root, j - 1, i, h - 1.0, e_root):
                    proved = True
                    break  # no segment this long or longer keeps the root within budget
                if h >= check:
                    if _tail_excluded(bd, st, i, 1, h - 1, ratio):
                        proved = True
                        break  # no segment this long or longer can meet the budget
                    check = max(h + 1, int(h * ratio))
                if h < min_gap or level[j] >= 0:
                    continue
                if use_cone and not _in_cone(root, i, j, s_lo, s_hi):
                    continue
                costed += 1
                _, ok = _segment(m, i, j, False, budget, hint, ws)
                if ok:
                    level[j] = depth
                    parent[j] = i
                    nxt[nn] = j
                    nn += 1
            if not proved and j_end < n:
                uncut = False  # the cap, not a proof, ended this scan: a longer segment might have met the budget
        frontier[:nn] = np.sort(nxt[:nn])
        nf = nn
    return parent, costed, uncut


@njit(inline="always")
def _via(m, cache, hint, ws, p, best, i, j, sse):
    """The objective of the best path through start ``i`` to end ``j`` (``p``: the best to ``i``;
    ``best``: the best to ``j`` so far), ``inf`` when segment (i, j) cannot beat ``best``, and
    how many segments were costed for it (0 or 1). ``cache = (band, known)`` of :func:`_layers`:
    ``band[j, h]`` is the cost of segment (j - h, j) when ``known[j, h]``, otherwise a lower
    bound on it (0 when never tried, or the value an early exit gave), so that a segment is
    costed again only when this start's stop is above that bound."""
    band, known = cache
    h = j - i
    stop = (best - p) if sse else best
    costed = 0
    if known[j, h]:
        c = band[j, h]
    elif band[j, h] > stop:
        return np.inf, costed  # an earlier early exit already showed it cannot win
    else:
        costed = 1
        c, ok = _segment(m, i, j, sse, stop, hint, ws)
        band[j, h] = c
        known[j, h] = ok
        if not ok:
            return np.inf, costed
    return (p + c if sse else max(p, c)), costed


@njit
def _layers(m, root, bd, st, ws, max_keys, sse, max_seg, use_tail, ratio):
    """Every layer of the count programme ("max" or "sse") over segments of at most ``max_seg``
    frames; the argument is in ``positions``. Segment costs (or the lower bounds an early
    exit gives) are kept in an ``n_frames x (max_seg + 1)`` band, so that a segment is costed
    again only when a later layer needs more than its bound. ``use_tail``: run the witness bound
    that ends a scan early (needed without a cap; with one, the cap ends the scans and the
    witnesses cost more than they save). Returns the optimum per count, the
    back pointers and how many segment evaluations were run."""
    weights = m[4]
    n = root.shape[0]
    back = np.zeros((max_keys + 1, n), dtype=np.int32)
    errors = np.full(max_keys + 1, np.nan)
    prev = np.full(n, np.inf)
    prev[0] = 0.0
    cur = np.empty(n)
    band = np.zeros((n, max_seg + 1))  # band[j, h]: cost of (j - h, j), or a lower bound on it
    known = np.zeros((n, max_seg + 1), dtype=np.bool_)
    cache = (band, known)
    hint = np.full(2, -1, dtype=np.int64)
    wr = weights[0]
    s_lo = np.empty(3)
    s_hi = np.empty(3)
    costed = 0
    for k in range(2, max_keys + 1):
        cur[:] = np.inf
        lo = k - 2  # prev[i] is finite only from here
        j_first = k - 1 if k < max_keys else n - 1
        for j in range(j_first, n):
            best = np.inf
            arg = -1
            s_lo[:] = -np.inf
            s_hi[:] = np.inf
            _scan_reset(st)
            check = 4
            # seeds: the best starts of the neighbouring problems, so that the scan below starts
            # with a near-optimal bound and most segments exit early or are skipped (same answer:
            # the scan still tries every start the bounds allow)
            seed_a = back[k, j - 1] if j - 1 >= j_first else -1
            seed_b = back[k - 1, j] if k > 2 else -1
            for i in (seed_a, seed_b):
                h = j - i
                if i < lo or i >= j or h > max_seg or not np.isfinite(prev[i]) or prev[i] >= best:
                    continue
                v, n_costed = _via(m, cache, hint, ws, prev[i], best, i, j, sse)
                costed += n_costed
                if v < best:
                    best = v
                    arg = i
            for i in range(j - 1, max(lo, j - max_seg) - 1, -1):
                h = j - i
                # the threshold a segment must stay below to improve: its root error and witnesses
                thr = math.sqrt(best) if sse else best
                if use_tail:
                    _scan_add(bd, st, j, i, i + 1, h - 1, thr)
                if h > 1 and best < np.inf:
                    if wr > 0.0:
                        e = (thr / wr) * (1.0 + 1e-9) + 1e-12
                        if _narrow_cone(s_lo, s_hi, root, j, i + 1, h - 1.0, e):
                            break  # no start this far or farther keeps the root below the best
                    if use_tail and h >= check:
                        if _tail_excluded(bd, st, j, -1, h - 1, ratio):
                            break  # no start this far or farther can beat the best
                        check = max(h + 1, int(h * ratio))
                p = prev[i]
                if p >= best:
                    continue
                if best < np.inf and wr > 0.0 and not _in_cone(root, i, j, s_lo, s_hi):
                    continue
                v, n_costed = _via(m, cache, hint, ws, p, best, i, j, sse)
                costed += n_costed
                if v < best:
                    best = v
                    arg = i
            cur[j] = best
            back[k, j] = arg
        errors[k] = cur[n - 1]
        prev, cur = cur, prev
    return errors, back, costed


@njit
def _no_long_segment_below(m, root, bd, st, ws, sse, thr, max_seg, ratio):
    """True when every segment longer than ``max_seg`` frames costs at least ``thr`` (proof or
    evaluation): then a programme restricted to ``max_seg`` loses nothing at that threshold.

    For each end j the starts are scanned backwards, as the programme would, with the witnesses
    and the root cone at ``thr``, until the tail bound rules out every longer segment; the long
    starts met on the way (beyond ``max_seg``) that the cone does not rule out are costed, with
    an early exit at ``thr``."""
    weights = m[4]
    n = root.shape[0]
    wr = weights[0]
    s_lo = np.empty(3)
    s_hi = np.empty(3)
    hint = np.full(2, -1, dtype=np.int64)
    tw = math.sqrt(thr) if sse else thr  # the witnesses' and the cone's threshold
    for j in range(max_seg + 1, n):
        s_lo[:] = -np.inf
        s_hi[:] = np.inf
        _scan_reset(st)
        check = 4
        for h in range(1, j + 1):
            i = j - h
            _scan_add(bd, st, j, i, i + 1, h - 1, tw)
            if h > 1:
                if wr > 0.0 and _narrow_cone(s_lo, s_hi, root, j, i + 1, h - 1.0, (tw / wr) * (1.0 + 1e-9) + 1e-12):
                    break
                if h >= check:
                    if _tail_excluded(bd, st, j, -1, h - 1, ratio):
                        break
                    check = max(h + 1, int(h * ratio))
            if h <= max_seg:
                continue
            if wr > 0.0 and not _in_cone(root, i, j, s_lo, s_hi):
                continue
            c, ok = _segment(m, i, j, sse, thr, hint, ws)
            if ok and c < thr:
                return False
    return True
