"""Exact projection onto a polyhedron {A x = b (equality rows), A x <= b (the others)} of small dimension, per frame.

The nearest feasible point is the projection onto the affine set of its active rows; so every choice of at most
`dim` active inequality rows (plus all equalities) is tried, vectorised over frames, and the nearest candidate that
satisfies every row is kept. No candidate at all means the rows contradict each other on that frame.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np


def project_polyhedron(x0: np.ndarray, rows: np.ndarray, bounds: np.ndarray, equality: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Nearest points to x0 (F, d) with rows (F, m, d) · x = bounds (F, m) where `equality` (m,) and <= elsewhere.

    Returns (x (F, d), feasible (F,)); x = x0 on frames where no point satisfies all rows."""
    x0 = np.asarray(x0, dtype=np.float64)
    frames, dim = x0.shape
    m = rows.shape[1]
    if m == 0:
        return x0.copy(), np.ones(frames, dtype=bool)
    eq = np.flatnonzero(equality)
    ineq = np.flatnonzero(~np.asarray(equality))
    scale = 1.0 + np.abs(bounds).max(axis=1) + np.abs(x0).max(axis=1)
    ftol = 1e-10 * scale
    best = np.full(frames, np.inf)
    out = x0.copy()
    for k in range(min(dim, len(ineq)) + 1):
        for active in combinations(ineq, k):
            sel = np.concatenate([eq, np.array(active, dtype=int)])
            if len(sel):
                a, b = rows[:, sel], bounds[:, sel]
                x = x0 - np.einsum("fdk,fk->fd", np.linalg.pinv(a), np.einsum("fkd,fd->fk", a, x0) - b)
            else:
                x = x0
            r = np.einsum("fmd,fd->fm", rows, x) - bounds
            viol = np.where(equality, np.abs(r), np.maximum(r, 0.0)).max(axis=1)
            dist = np.einsum("fd,fd->f", x - x0, x - x0)
            better = (viol <= ftol) & (dist < best)
            out[better], best[better] = x[better], dist[better]
    return out, np.isfinite(best)
