"""Exact projection onto a polyhedron {A x = b (equality rows), A x <= b (the others)} of small dimension, per frame.

The nearest feasible point is the projection onto the affine set of its active rows, and independent ones suffice;
so every choice of active inequality rows that with the equalities spans at most `dim` dimensions is tried,
vectorised over frames, and the nearest candidate that satisfies every row is kept. No candidate at all means the
rows contradict each other on that frame.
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
    r0 = np.einsum("fmd,fd->fm", rows, x0) - bounds
    free = np.where(equality, np.abs(r0), np.maximum(r0, 0.0)).max(axis=1) <= ftol
    best[free] = 0.0
    todo = np.flatnonzero(~free)                     # frames where x0 itself is infeasible
    if not len(todo):
        return out, np.ones(frames, dtype=bool)
    a_all, b_all, x_all, tol_all = rows[todo], bounds[todo], x0[todo], ftol[todo]
    rank = int(np.linalg.matrix_rank(rows[:, eq]).max()) if len(eq) > 1 else len(eq)
    dependent_eq = rank < len(eq)    # then every candidate has dependent rows: least squares for them
    for k in range(min(dim - rank, len(ineq)) + 1):     # more independent rows than dim: fixed by fewer
        for active in combinations(ineq, k):
            sel = np.concatenate([eq, np.array(active, dtype=int)])
            if not len(sel):
                continue
            x = _affine_projection(x_all, a_all[:, sel], b_all[:, sel], dependent_eq)
            r = np.einsum("fmd,fd->fm", a_all, x) - b_all
            viol = np.where(equality, np.abs(r), np.maximum(r, 0.0)).max(axis=1)
            dist = np.einsum("fd,fd->f", x - x_all, x - x_all)
            better = (viol <= tol_all) & (dist < best[todo])
            out[todo[better]], best[todo[better]] = x[better], dist[better]
    return out, np.isfinite(best)


def _affine_projection(x0: np.ndarray, a: np.ndarray, b: np.ndarray, least_squares: bool) -> np.ndarray:
    """Nearest points to x0 (F, d) on {a x = b} (a (F, k, d)) by the normal equations where the rows are
    independent; elsewhere NaN (a subset of the rows gives that candidate), or with `least_squares` the
    pseudo-inverse's point."""
    r = np.einsum("fkd,fd->fk", a, x0) - b
    gram = np.einsum("fkd,fjd->fkj", a, a)
    det = np.linalg.det(gram)
    size = np.einsum("fkd,fkd->f", a, a) ** a.shape[1]
    ok = np.abs(det) > 1e-10 * np.maximum(size, 1e-300)
    x = np.empty_like(x0)
    if ok.any():
        y = np.linalg.solve(gram[ok], r[ok][..., None])[..., 0]
        x[ok] = x0[ok] - np.einsum("fkd,fk->fd", a[ok], y)
    bad = ~ok
    if bad.any():
        x[bad] = (x0[bad] - np.einsum("fdk,fk->fd", np.linalg.pinv(a[bad]), r[bad])) if least_squares else np.nan
    return x
