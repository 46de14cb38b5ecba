"""numba kernels of the fewest cubic keys (:mod:`keyposes.selection.optimal.cubic`), in one module.

One module because numba's on-disk cache of a function is keyed on its own source file only
(see :mod:`keyposes.selection._position_kernels`). The model and the argument are in
:mod:`keyposes.selection.optimal.cubic`.

Arrays travel in tuples, as in the position kernels: ``m``, the model
``(quats, trans, positions, parents, weights, need, chains, n_chain, frame_weights)``, and
``ws``, the scratch space of :func:`workspace`. A joint counts where ``weights[k] > 0``; its
error at frame ``t`` is weighted by ``frame_weights[t, k]`` (its weight, raised where a
per-frame budget is tighter than the clip's: :mod:`keyposes.selection.optimal.position_cost`).

Frames are in frame units here: a segment ``(i, j)`` of ``L = j - i`` frames has
``s = (t - i) / L`` and Hermite basis ``b0 = L h10(s)``, ``b1 = L h11(s)``; the played value
is the chord plus ``b0 delta0 + b1 delta1``, the deviations of the two tangents from the chord
slope fitted by least squares to the interior frames (the same curve as the glTF sampler the
export writes, whose tangents are in units per second: the curve does not depend on the unit).
"""

from __future__ import annotations

import math

import numpy as np

from keyposes._jit import njit

# Relative ridge on the 2 x 2 normal equations, as keyposes.exporters._tangents (_RIDGE)
RIDGE = 1e-9


@njit(fastmath=False, inline="always")
def _basis(s, L):
    s2 = s * s
    s3 = s2 * s
    return L * (s3 - 2.0 * s2 + s), L * (s3 - s2)


@njit(fastmath=False)
def _normal(L, nm):
    """The 2 x 2 normal matrix of a segment of L frames, inverted: nm = (i00, i01, i11)."""
    a00 = 0.0
    a01 = 0.0
    a11 = 0.0
    for u in range(1, L):
        b0, b1 = _basis(u / L, float(L))
        a00 += b0 * b0
        a01 += b0 * b1
        a11 += b1 * b1
    r = RIDGE * (a00 + a11 + 1e-300)
    a00 += r
    a11 += r
    det = a00 * a11 - a01 * a01
    nm[0] = a11 / det
    nm[1] = -a01 / det
    nm[2] = a00 / det


@njit(fastmath=False)
def _fit_joint(quats, trans, i, j, k, ws):
    """Tangent deviations of joint k's aligned quaternion (dq[k], 2 x 4) and translation (dt[k], 2 x 3)."""
    nm, dq, dt, sgn = ws[0], ws[1], ws[2], ws[3]
    L = j - i
    d = 0.0
    for c in range(4):
        d += quats[i, k, c] * quats[j, k, c]
    s_j = -1.0 if d < 0.0 else 1.0
    sgn[k] = s_j
    g = np.zeros((2, 7))
    for u in range(1, L):
        t = i + u
        s = u / L
        b0, b1 = _basis(s, float(L))
        # the frame in the hemisphere of the (unnormalised) blend of the segment's keys
        dot = 0.0
        for c in range(4):
            dot += quats[t, k, c] * ((1.0 - s) * quats[i, k, c] + s * s_j * quats[j, k, c])
        f = -1.0 if dot < 0.0 else 1.0
        for c in range(4):
            r = f * quats[t, k, c] - (quats[i, k, c] + s * (s_j * quats[j, k, c] - quats[i, k, c]))
            g[0, c] += b0 * r
            g[1, c] += b1 * r
        for c in range(3):
            r = trans[t, k, c] - (trans[i, k, c] + s * (trans[j, k, c] - trans[i, k, c]))
            g[0, 4 + c] += b0 * r
            g[1, 4 + c] += b1 * r
    for c in range(7):
        d0 = nm[0] * g[0, c] + nm[1] * g[1, c]
        d1 = nm[1] * g[0, c] + nm[2] * g[1, c]
        if c < 4:
            dq[k, 0, c] = d0
            dq[k, 1, c] = d1
        else:
            dt[k, 0, c - 4] = d0
            dt[k, 1, c - 4] = d1


@njit(fastmath=False)
def _joint(quats, trans, parents, i, j, k, s, L, ws):
    """World rotation and position of joint k at s (its parent's must be done)."""
    dq, dt, sgn, wm, wp = ws[1], ws[2], ws[3], ws[5], ws[6]
    b0, b1 = _basis(s, L)
    q = np.empty(4)
    n2 = 0.0
    for c in range(4):
        v = quats[i, k, c] + s * (sgn[k] * quats[j, k, c] - quats[i, k, c]) + b0 * dq[k, 0, c] + b1 * dq[k, 1, c]
        q[c] = v
        n2 += v * v
    inv = 1.0 / math.sqrt(n2)
    qw, qx, qy, qz = q[0] * inv, q[1] * inv, q[2] * inv, q[3] * inv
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
    t0 = trans[i, k, 0] + s * (trans[j, k, 0] - trans[i, k, 0]) + b0 * dt[k, 0, 0] + b1 * dt[k, 1, 0]
    t1 = trans[i, k, 1] + s * (trans[j, k, 1] - trans[i, k, 1]) + b0 * dt[k, 0, 1] + b1 * dt[k, 1, 1]
    t2 = trans[i, k, 2] + s * (trans[j, k, 2] - trans[i, k, 2]) + b0 * dt[k, 0, 2] + b1 * dt[k, 1, 2]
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


def workspace(n_joints: int):
    """Scratch space of :func:`segment`: inverse normal matrix, tangent deviations, key signs,
    which joints are fitted for the current segment, world rotations and positions, counters
    [segments, joint evaluations, joint fits]."""
    return (
        np.zeros(3),
        np.zeros((n_joints, 2, 4)),
        np.zeros((n_joints, 2, 3)),
        np.ones(n_joints),
        np.full(n_joints, -1, dtype=np.int64),
        np.zeros((n_joints, 3, 3)),
        np.zeros((n_joints, 3)),
        np.zeros(3, dtype=np.int64),
    )


@njit(fastmath=False)
def segment(m, i, j, stop, hint, ws):
    """Worst weighted joint error of the cubic segment (i, j), stopping once it exceeds ``stop``.

    Returns ``(cost, complete)`` as ``_position_kernels._segment`` does; ``hint`` (frame, joint)
    is tried first and updated where the segment failed. Joints are fitted when first needed."""
    quats, trans, positions, parents, weights, need, chains, n_chain, fw = m
    nm, stamp, wp, tag = ws[0], ws[4], ws[6], ws[7]
    n_j = quats.shape[1]
    L = j - i
    if L < 2:
        return 0.0, True
    tag[0] += 1
    cur = tag[0]
    _normal(L, nm)
    fL = float(L)
    worst = 0.0
    ht = hint[0]
    hk = hint[1]
    if i < ht < j and 0 <= hk < n_j:
        s = (ht - i) / fL
        for c in range(n_chain[hk]):
            r = chains[hk, c]
            if stamp[r] != cur:
                _fit_joint(quats, trans, i, j, r, ws)
                stamp[r] = cur
                tag[2] += 1
            _joint(quats, trans, parents, i, j, r, s, fL, ws)
            tag[1] += 1
            if weights[r] > 0.0:
                e = fw[ht, r] * _err(positions, ht, r, wp)
                if e > stop:
                    hint[1] = r
                    return e, False
    mid = (i + j) // 2
    for r in range(L - 1):
        t = mid + (r + 1) // 2 if r % 2 == 1 else mid - r // 2
        s = (t - i) / fL
        for k in range(n_j):
            if not need[k]:
                continue
            if stamp[k] != cur:
                _fit_joint(quats, trans, i, j, k, ws)
                stamp[k] = cur
                tag[2] += 1
            _joint(quats, trans, parents, i, j, k, s, fL, ws)
            tag[1] += 1
            if weights[k] > 0.0:
                e = fw[t, k] * _err(positions, t, k, wp)
                if e > worst:
                    worst = e
                    if worst > stop:
                        hint[0] = t
                        hint[1] = k
                        return worst, False
    return worst, True


@njit(fastmath=False, inline="always")
def _err(positions, t, k, wp):
    d0 = wp[k, 0] - positions[t, k, 0]
    d1 = wp[k, 1] - positions[t, k, 1]
    d2 = wp[k, 2] - positions[t, k, 2]
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


@njit(fastmath=False)
def _no_cubic_fits(root, i, m, e):
    """True when no cubic ``c(t)`` with ``c(i) = root[i]`` keeps ``|c(t) - root[t]| <= e`` at the
    frames ``i + u`` of the five-point stencils ``u in (0, m/4, m/2, 3m/4, m)`` and
    ``(0, m/2, 3m/4, 7m/8, m)``: their fourth divided difference is 0 for every cubic, so the
    data's, ``|sum_m w_m root(u_m)|``, is at most ``e sum_{u_m > 0} |w_m|`` when one fits
    (``c(i)`` is exact). Then no segment from ``i`` with interior frames up to ``i + m`` keeps the
    root within ``e``, hence no segment longer than ``m`` frames."""
    if m < 4:
        return False
    for shape in range(2):
        us = (0, m // 4, m // 2, 3 * m // 4, m) if shape == 0 else (0, m // 2, 3 * m // 4, 7 * m // 8, m)
        ok = True
        for a in range(5):
            for b in range(a + 1, 5):
                if us[a] == us[b]:
                    ok = False
        if not ok:
            continue
        dd0 = 0.0
        dd1 = 0.0
        dd2 = 0.0
        wsum = 0.0
        for a in range(5):
            w = 1.0
            for b in range(5):
                if b != a:
                    w /= float(us[a] - us[b])
            t = i + us[a]
            dd0 += w * root[t, 0]
            dd1 += w * root[t, 1]
            dd2 += w * root[t, 2]
            if a > 0:
                wsum += abs(w)
        if math.sqrt(dd0 * dd0 + dd1 * dd1 + dd2 * dd2) > e * wsum * (1.0 + 1e-9) + 1e-12:
            return True
    return False


@njit
def bfs(m, budget, max_seg, gap, ws):
    """Breadth-first search for the fewest cubic keys within ``budget`` over segments of ``gap``
    to ``max_seg`` frames. From each start the ends are scanned forward until the root's cubic
    witness (:func:`_no_cubic_fits`) proves that no longer segment keeps the root within its
    budget, or the cap. The witness takes the root's loosest budget over the frames (its weight
    ``weights[0]`` is the least of its frame weights), so it proves for any per-frame budgets.
    Returns parents, segments costed, and whether no scan was cut by the cap."""
    positions, weights = m[2], m[4]
    n = positions.shape[0]
    level = np.full(n, -1, dtype=np.int64)
    parent = np.full(n, -1, dtype=np.int64)
    level[0] = 0
    frontier = np.zeros(n, dtype=np.int64)
    nxt = np.zeros(n, dtype=np.int64)
    nf = 1
    hint = np.full(2, -1, dtype=np.int64)
    wr = weights[0]
    e_root = budget / wr if wr > 0.0 else np.inf
    root = positions[:, 0, :]
    depth = 0
    costed = 0
    uncut = True
    while level[n - 1] < 0 and nf > 0:
        depth += 1
        nn = 0
        for f in range(nf):
            i = frontier[f]
            j_end = min(n, i + max_seg + 1)
            proved = False
            for j in range(i + gap, j_end):
                h = j - i
                if wr > 0.0 and _no_cubic_fits(root, i, h - 1, e_root):
                    proved = True
                    break  # no segment this long or longer keeps the root within budget
                if level[j] >= 0:
                    continue
                costed += 1
                _, ok = segment(m, i, j, budget, hint, ws)
                if ok:
                    level[j] = depth
                    parent[j] = i
                    nxt[nn] = j
                    nn += 1
            if not proved and j_end < n:
                uncut = False
        frontier[:nn] = np.sort(nxt[:nn])
        nf = nn
    return parent, costed, uncut


@njit
def keys_cost(m, keys, ws):
    """Worst weighted joint error of cubic keys (every segment in full)."""
    hint = np.full(2, -1, dtype=np.int64)
    worst = 0.0
    for s in range(keys.shape[0] - 1):
        c, _ = segment(m, keys[s], keys[s + 1], np.inf, hint, ws)
        worst = max(worst, c)
    return worst


@njit
def play(quats, trans, parents, keys, ws, out):
    """World positions of every joint at every frame as the cubic keys play (``out``: n x J x 3)."""
    nm, dq, dt, sgn, wp = ws[0], ws[1], ws[2], ws[3], ws[6]
    n_j = quats.shape[1]
    for s in range(keys.shape[0] - 1):
        i, j = keys[s], keys[s + 1]
        L = j - i
        _normal(max(L, 2), nm)
        for k in range(n_j):
            if L >= 2:
                _fit_joint(quats, trans, i, j, k, ws)
            else:
                dq[k] = 0.0
                dt[k] = 0.0
                d = 0.0
                for c in range(4):
                    d += quats[i, k, c] * quats[j, k, c]
                sgn[k] = -1.0 if d < 0.0 else 1.0
        last = j + 1 if s == keys.shape[0] - 2 else j
        for t in range(i, last):
            for k in range(n_j):
                _joint(quats, trans, parents, i, j, k, (t - i) / float(L), float(L), ws)
                for c in range(3):
                    out[t, k, c] = wp[k, c]
