"""Cubic Hermite tangents fitted by least squares, and their evaluation as glTF defines it.

glTF's ``CUBICSPLINE`` sampler stores, for every key ``k``, an in-tangent ``a_k``, the value
``v_k`` and an out-tangent ``b_k`` (units per second). Between keys ``k`` and ``k + 1``, with
``d = t_{k+1} - t_k`` and ``s = (t - t_k) / d``::

    p(s) = h00(s) v_k + d h10(s) b_k + h01(s) v_{k+1} + d h11(s) a_{k+1}
    h00 = 2s^3 - 3s^2 + 1,  h10 = s^3 - 2s^2 + s,  h01 = -2s^3 + 3s^2,  h11 = s^3 - s^2

A segment's two tangents (``b_k``, ``a_{k+1}``) appear in no other segment, so each segment is
fitted on its own: two unknowns per component, a 2 x 2 least-squares problem over the frames
strictly inside the segment. The unknowns are taken as deviations from the chord slope
``(v_{k+1} - v_k) / d``, with which the Hermite curve *is* the straight line: so a segment with
no frame inside (or one frame, where the problem is underdetermined) gets the smallest
deviation from linear that fits, and the cubic never fits the frames worse than ``linear``
does in the components fitted. Rotations are fitted in quaternion components and normalised
after evaluation, as the glTF specification tells engines to do; the benchmark
(``benchmarks/export_cubic.py``) measures the resulting error in centimetres.

Written by hand: it is a closed-form 2 x 2 solve per segment, which no spline library offers
for glTF's independent in/out tangents.
"""

from __future__ import annotations

import numpy as np

__all__ = ["hermite_basis", "fit_tangents", "evaluate_cubic"]

# Relative ridge on the deviation from the chord slope: only decides underdetermined segments.
_RIDGE = 1e-9


def hermite_basis(s) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(h00, h10, h01, h11)`` at ``s`` in [0, 1], each of the shape of ``s``."""
    s = np.asarray(s, dtype=np.float64)
    s2, s3 = s * s, s * s * s
    return 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2


def fit_tangents(key_rows, frame_values, frame_time: float) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares in- and out-tangents of the frames between keys.

    Parameters
    ----------
    key_rows : array_like of int, shape (n_keys,)
        Rows of ``frame_values`` that are keys, sorted, first 0 and last ``n_span - 1``.
    frame_values : array_like of shape (n_span, n_components)
        Every frame of the span; key rows are the key values.
    frame_time : float
        Seconds per frame.

    Returns
    -------
    in_tangents, out_tangents : ndarray of shape (n_keys, n_components)
        Units per second. The first key's in-tangent and the last key's out-tangent play no
        part in the curve; they are set to the slope of the segment beside them.

    Every segment is solved at once: the normal equations' sums over each segment's interior
    frames are differences of running sums over the span (O(n_span x n_components) for all
    segments together, no loop over segments), and each 2 x 2 system is solved in closed form.
    """
    rows = np.asarray(key_rows, dtype=np.int64)
    X = np.asarray(frame_values, dtype=np.float64)
    n_span = X.shape[0]
    r0, r1 = rows[:-1], rows[1:]
    L = (r1 - r0).astype(np.float64)
    d = L * frame_time
    v0, v1 = X[r0], X[r1]
    slope = (v1 - v0) / d[:, None]
    # every frame's segment and position in it (key rows belong to the segment they start)
    t = np.arange(n_span)
    seg = np.clip(np.searchsorted(rows, t, side="right") - 1, 0, rows.size - 2)
    s = (t - r0[seg]) / L[seg]
    _, h10, _, h11 = hermite_basis(s)
    b0, b1 = d[seg] * h10, d[seg] * h11  # (n_span,): the design matrix rows
    # what the chord leaves unexplained, to be fitted by the tangents' deviations (0 at keys)
    resid = X - (v0[seg] + s[:, None] * (v1 - v0)[seg])

    def interior_sums(values):
        """Sum of ``values`` over each segment's interior frames ``r0 + 1 .. r1 - 1``."""
        run = np.zeros((n_span + 1,) + values.shape[1:])
        np.cumsum(values, axis=0, out=run[1:])
        return run[r1] - run[np.minimum(r0 + 1, r1)]

    a00, a01, a11 = (interior_sums(v) for v in (b0 * b0, b0 * b1, b1 * b1))
    g0 = interior_sums(b0[:, None] * resid)
    g1 = interior_sums(b1[:, None] * resid)
    ridge = _RIDGE * (a00 + a11 + 1e-300)
    a00, a11 = a00 + ridge, a11 + ridge
    det = a00 * a11 - a01 * a01
    inside = (L >= 2)[:, None]  # a segment without interior frames keeps the chord slope
    det = np.where(inside[:, 0], det, 1.0)[:, None]
    delta0 = np.where(inside, (a11[:, None] * g0 - a01[:, None] * g1) / det, 0.0)
    delta1 = np.where(inside, (a00[:, None] * g1 - a01[:, None] * g0) / det, 0.0)
    out_t = np.empty((rows.size, X.shape[1]))
    in_t = np.empty((rows.size, X.shape[1]))
    out_t[:-1] = slope + delta0
    in_t[1:] = slope + delta1
    in_t[0] = out_t[0]
    out_t[-1] = in_t[-1]
    return in_t, out_t


def evaluate_cubic(times, values, in_tangents, out_tangents, query) -> np.ndarray:
    """A glTF ``CUBICSPLINE`` sampler at ``query`` times (before normalising rotations).

    Parameters
    ----------
    times : array_like of shape (n_keys,)
        Seconds, increasing.
    values, in_tangents, out_tangents : array_like of shape (n_keys, ...)
    query : array_like of shape (n_query,)
        Seconds; clamped to the key range.

    Returns
    -------
    ndarray of shape (n_query, ...)
    """
    times = np.asarray(times, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    a = np.asarray(in_tangents, dtype=np.float64)
    b = np.asarray(out_tangents, dtype=np.float64)
    q = np.clip(np.asarray(query, dtype=np.float64), times[0], times[-1])
    seg = np.clip(np.searchsorted(times, q, side="right") - 1, 0, len(times) - 2)
    d = times[seg + 1] - times[seg]
    s = (q - times[seg]) / d
    h00, h10, h01, h11 = hermite_basis(s)
    shape = (-1,) + (1,) * (values.ndim - 1)
    h00, h10, h01, h11, d = (x.reshape(shape) for x in (h00, h10, h01, h11, d))
    return h00 * values[seg] + d * h10 * b[seg] + h01 * values[seg + 1] + d * h11 * a[seg + 1]
