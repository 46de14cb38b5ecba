"""Key-pose reduction in NumPy alone: what the Blender add-on runs inside Blender.

Why not the keyposes library itself: keyposes needs numba, scipy, scikit-learn and openTSNE,
none of which Blender ships and all of which are heavy, platform-specific wheels to bundle in
an extension (Blender's extension platform wants one build per OS and CPU); calling an
installed ``keyposes`` CLI would work only where the user has installed one, and would have to
round-trip the action through a BVH file. The selectors the add-on offers need only NumPy,
which Blender ships, so they are re-implemented here, following the library's definitions to
the letter (``tests/blender/test_blender_addon.py`` checks that the keys are the library's):

* ``uniform``: ``keyposes.selection.uniform.uniform_keys``.
* ``greedy``: ``keyposes.selection.greedy.greedy_keys`` (top-down split at the worst frame).
* ``optimal``: the dynamic programme of ``keyposes.selection.optimal`` for the total squared
  error of the linear rebuild, exact over all segments (no pruning: O(K N L) with ``L`` the
  longest segment allowed, every segment by default), on the library's ``positions`` features
  (joint positions relative to the root, then the root, cm).
* A centimetre budget is met as the library's ``fewest_keys`` (``search="bisect"``) meets
  it, the error being the largest joint distance (cm) between the pose and its slerp rebuild
  (rotations slerped, translations lerped between keys), keyposes' ``position_max_cm``.

A new method is one more entry in :data:`METHODS` and one function of the same signature. The
library's exact centimetre optimum (``keyposes.selection.optimal.positions``) is not one of them:
its search runs in numba kernels, which Blender cannot load; here a centimetre budget is met by
the bisection above, over the methods listed.

This module imports no ``bpy``, so it is tested in the project's own test suite too.
"""

from __future__ import annotations

import heapq

import numpy as np

__all__ = [
    "METHODS",
    "positions_features",
    "uniform_keys",
    "greedy_keys",
    "OptimalLayers",
    "slerp",
    "slerp_rebuild",
    "forward_kinematics",
    "max_error_cm",
    "fewest_keys",
]

METHODS = ("optimal", "greedy", "uniform")


def _check(n_keys: int, n_frames: int) -> int:
    n_keys = int(n_keys)
    if n_frames < 2:
        raise ValueError(f"an action needs at least 2 frames to have key poses, this one has {n_frames}")
    if not 2 <= n_keys <= n_frames:
        raise ValueError(f"the key count must be between 2 and the number of frames ({n_frames}), got {n_keys}")
    return n_keys


def positions_features(positions_cm) -> np.ndarray:
    """keyposes' ``positions`` features: joints relative to the root, then the root path.

    Parameters
    ----------
    positions_cm : array_like of shape (n_frames, n_joints, 3)

    Returns
    -------
    ndarray of shape (n_frames, 3 n_joints)
    """
    p = np.asarray(positions_cm, dtype=np.float64)
    root = p[:, :1, :]
    return np.concatenate([(p[:, 1:, :] - root).reshape(p.shape[0], -1), root[:, 0, :]], axis=1)


def uniform_keys(n_frames: int, n_keys: int) -> np.ndarray:
    """``round(i (n_frames - 1) / (n_keys - 1))``, halves up, as the library's ``uniform``."""
    n_keys = _check(n_keys, n_frames)
    i = np.arange(n_keys, dtype=np.float64)
    return np.floor(i * (n_frames - 1) / (n_keys - 1) + 0.5).astype(np.int64)


def greedy_keys(X, n_keys: int) -> np.ndarray:
    """Split the segment whose worst frame is farthest from the chord, at that frame."""
    X = np.asarray(X, dtype=np.float64)
    n = X.shape[0]
    n_keys = _check(n_keys, n)

    def worst(i, j):
        a = (np.arange(i + 1, j) - i)[:, None] / (j - i)
        err = X[i + 1:j] - (1.0 - a) * X[i] - a * X[j]
        e = np.einsum("ij,ij->i", err, err)
        t = int(np.argmax(e))
        return float(e[t]), i + 1 + t

    keys = [0, n - 1]
    heap: list = []

    def push(i, j):
        if j - i >= 2:
            e, t = worst(i, j)
            heapq.heappush(heap, (-e, i, j, t))

    push(0, n - 1)
    while len(keys) < n_keys:
        _, i, j, t = heapq.heappop(heap)
        keys.append(t)
        push(i, t)
        push(t, j)
    return np.sort(np.array(keys, dtype=np.int64))


class OptimalLayers:
    """The keys minimising the total squared error of the linear rebuild, for every count.

    Layers (one per count) are computed on demand and kept, so asking for 40 keys after 20
    costs only the layers from 21 to 40.

    Parameters
    ----------
    X : array_like of shape (n_frames, n_features)
    max_segment : int, optional
        Longest segment (frames between two keys) allowed; every segment by default, which is
        exact. A shorter limit bounds the work at O(K N max_segment).
    """

    def __init__(self, X, max_segment: int | None = None):
        X = np.asarray(X, dtype=np.float64)
        X = X - X.mean(axis=0)  # centred: the prefix sums below then lose less to cancellation
        n = X.shape[0]
        if n < 2:
            raise ValueError("an action needs at least 2 frames")
        self.n = n
        self.L = n - 1 if max_segment is None else int(max(1, min(max_segment, n - 1)))
        self.cost = self._costs(X, self.L)  # (n, L + 1): cost[j, l] of the segment (j - l, j)
        best = np.full(n, np.inf)
        best[0] = 0.0
        self.best = [np.full(n, np.inf), best]  # best[k][j]: k keys, the last at j
        self.back: list[np.ndarray] = [np.zeros(n, np.int64), np.zeros(n, np.int64)]

    @staticmethod
    def _costs(X, L):
        n = X.shape[0]
        t = np.arange(n, dtype=np.float64)
        zero = np.zeros((1, X.shape[1]))
        P = np.concatenate([zero, np.cumsum(X, axis=0)])  # P[k] = sum of x_t, t < k
        Q = np.concatenate([zero, np.cumsum(t[:, None] * X, axis=0)])
        R = np.concatenate([[0.0], np.cumsum(np.einsum("ij,ij->i", X, X))])
        cost = np.full((n, L + 1), np.inf)
        for length in range(1, L + 1):
            j = np.arange(length, n)
            i = j - length
            m = length - 1  # frames strictly inside
            if m == 0:
                cost[j, length] = 0.0
                continue
            xi, d = X[i], X[j] - X[i]
            S1 = P[j] - P[i + 1]
            T1 = Q[j] - Q[i + 1]
            S2 = R[j] - R[i + 1]
            # sum |x_t - x_i - a_t d|^2 with a_t = (t - i) / length, expanded over prefix sums
            A = S2 - 2.0 * np.einsum("ij,ij->i", xi, S1) + m * np.einsum("ij,ij->i", xi, xi)
            B = np.einsum("ij,ij->i", (T1 - i[:, None] * S1) - xi * (m * (m + 1) / 2.0), d) / length
            C = np.einsum("ij,ij->i", d, d) * (m * (m + 1) * (2 * m + 1) / (6.0 * length * length))
            cost[j, length] = np.maximum(A - 2.0 * B + C, 0.0)
        return cost

    def _grow(self, k: int) -> None:
        n, L = self.n, self.L
        j = np.arange(n)
        lengths = np.arange(1, L + 1)
        while len(self.best) <= k:
            prev = self.best[-1]
            starts = j[:, None] - lengths[None, :]  # (n, L)
            ok = starts >= 0
            total = np.where(ok, prev[np.maximum(starts, 0)] + self.cost[:, 1:], np.inf)
            arg = np.argmin(total, axis=1)  # the first minimum: the shortest last segment
            self.best.append(total[j, arg])
            self.back.append(starts[j, arg])

    def keys(self, n_keys: int) -> np.ndarray:
        """The optimal ``n_keys`` keys, sorted int64."""
        n_keys = _check(n_keys, self.n)
        self._grow(n_keys)
        if not np.isfinite(self.best[n_keys][self.n - 1]):
            raise ValueError(f"{n_keys} keys cannot cover {self.n} frames with segments of at most {self.L} frames")
        out = np.empty(n_keys, dtype=np.int64)
        jj = self.n - 1
        for k in range(n_keys, 0, -1):
            out[k - 1] = jj
            jj = int(self.back[k][jj])
        return out

    def sse(self, n_keys: int) -> float:
        """The optimal total squared error with ``n_keys`` keys."""
        self._grow(n_keys)
        return float(self.best[n_keys][self.n - 1])


def slerp(q0, q1, t) -> np.ndarray:
    """Slerp of (w, x, y, z) unit quaternions along the shorter arc, shape (..., 4)."""
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    s = np.sin(theta)
    small = s < 1e-8
    safe = np.where(small, 1.0, s)
    w0 = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    w1 = np.where(small, t, np.sin(t * theta) / safe)
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _quat_matrix(q):
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], axis=-1).reshape(q.shape[:-1] + (3, 3))


def forward_kinematics(rest_local, parents, rotations, locations, scales=None) -> np.ndarray:
    """Heads of the bones from Blender pose-bone channels.

    Parameters
    ----------
    rest_local : array_like of shape (n_bones, 4, 4)
        Each bone's rest matrix relative to its parent's (``parent.matrix_local^-1 @
        bone.matrix_local``; the bone's ``matrix_local`` for a root), armature space.
    parents : array_like of shape (n_bones,), int
        ``-1`` for a root; parents first.
    rotations : array_like of shape (n_frames, n_bones, 4)
        The pose bones' ``matrix_basis`` rotations, (w, x, y, z).
    locations, scales : array_like of shape (n_frames, n_bones, 3)
        The ``matrix_basis`` translations and scales (scales default 1).

    Returns
    -------
    ndarray of shape (n_frames, n_bones, 3)
        Heads in armature space (Blender units).
    """
    rot = _quat_matrix(np.asarray(rotations, dtype=np.float64))
    if scales is not None:
        rot = rot * np.asarray(scales, dtype=np.float64)[..., None, :]
    n_frames, n_bones = rot.shape[:2]
    basis = np.tile(np.eye(4), (n_frames, n_bones, 1, 1))
    basis[..., :3, :3] = rot
    basis[..., :3, 3] = locations
    rest_local = np.asarray(rest_local, dtype=np.float64)
    world = np.empty_like(basis)
    for b, p in enumerate(parents):
        local = rest_local[b] @ basis[:, b]
        world[:, b] = local if p < 0 else world[:, p] @ local
    return world[..., :3, 3]


def slerp_rebuild(values, keys, kind: str) -> np.ndarray:
    """Channels rebuilt from the keys: ``kind="rotation"`` by slerp, otherwise linearly.

    Parameters
    ----------
    values : array_like of shape (n_frames, n_bones, C)
    keys : array_like of int, sorted, first 0 and last n_frames - 1
    kind : {"rotation", "linear"}
    """
    values = np.asarray(values, dtype=np.float64)
    keys = np.asarray(keys, dtype=np.int64)
    t = np.arange(values.shape[0])
    seg = np.clip(np.searchsorted(keys, t, side="right") - 1, 0, len(keys) - 2)
    a = (t - keys[seg]) / (keys[seg + 1] - keys[seg])
    v0, v1 = values[keys[seg]], values[keys[seg + 1]]
    if kind == "rotation":
        out = slerp(v0, v1, np.broadcast_to(a[:, None], v0.shape[:-1]))
    else:
        out = (1.0 - a)[:, None, None] * v0 + a[:, None, None] * v1
    out[keys] = values[keys]
    return out


def max_error_cm(original_cm, rebuilt_cm, joints=None) -> tuple[float, float]:
    """(largest, mean) joint distance in cm, over the joints given (all by default)."""
    d = np.linalg.norm(np.asarray(rebuilt_cm) - np.asarray(original_cm), axis=-1)
    if joints is not None:
        d = d[:, joints]
    return float(d.max()), float(d.mean())


def fewest_keys(select_by_count, error_of_keys, max_error: float, *, n_max: int, n_min: int = 2):
    """The library's ``fewest_keys(..., search="bisect")``: counts n_min, +1, +3, +7, ... then bisection.

    Returns
    -------
    keys : ndarray of int64
        Within the budget.

    Raises
    ------
    ValueError
        When even ``n_max`` keys exceed it.
    """
    cache: dict[int, tuple[np.ndarray, float]] = {}

    def ok(n):
        if n not in cache:
            keys = np.asarray(select_by_count(n), dtype=np.int64)
            cache[n] = (keys, float(error_of_keys(keys)))
        return cache[n][1] <= max_error

    lo, step, hi = None, 1, n_min
    while not ok(hi):
        if hi == n_max:
            raise ValueError(f"even {n_max} keys exceed {max_error} cm (error {cache[n_max][1]:.4g} cm)")
        lo, hi = hi, min(n_max, hi + step)
        step *= 2
    if lo is not None:
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if ok(mid):
                hi = mid
            else:
                lo = mid
    return cache[hi][0]
