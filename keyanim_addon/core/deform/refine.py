"""Refining a triangle mesh for a deformation (course section 9: too few vertices give wrong results, subdivide).

A deformation F moves only the vertices, so each deformed triangle is the flat triangle through F of its corners,
where the exact deformed surface is F of the rest triangle. The error of a triangle is measured at the points of a
barycentric lattice of order `order` (its corners, points along its edges and inside): |F(p) - linear(F)(p)|.
Refinement splits only the edges whose own samples are off (or the longest edge of a triangle off only inside),
with conforming 1-, 2- and 3-edge splits, until every triangle is within the tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

Deformation = Callable[[np.ndarray], np.ndarray]
"""A vectorised map of (n, 3) rest points to (n, 3) deformed points."""

DEFAULT_ORDER = 4
DEFAULT_MAX_VERTICES = 2_000_000


def _lattice(order: int) -> np.ndarray:
    """Barycentric weights (k, 3) of the order-`order` lattice of a triangle, corners excluded."""
    ij = [(i, j) for i in range(order + 1) for j in range(order + 1 - i)]
    w = np.array([(order - i - j, i, j) for i, j in ij], dtype=np.float64) / order
    return w[(w.max(axis=1) < 1.0)]


def _check(points: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(points, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0:
        raise ValueError(f"points must have shape (n, 3) with n > 0, got {p.shape}")
    if t.ndim != 2 or t.shape[1] != 3 or len(t) == 0:
        raise ValueError(f"triangles must have shape (m, 3) with m > 0, got {t.shape}")
    if t.min() < 0 or t.max() >= len(p):
        raise ValueError(f"triangle indices out of range 0..{len(p) - 1}")
    return p, t


def check_tolerance(tolerance: float, points: np.ndarray) -> float:
    """The tolerance as a float; ValueError if it is not above float precision at the mesh's size."""
    tol = float(tolerance)
    size = float(np.abs(np.asarray(points, dtype=np.float64)).max()) or 1.0
    floor = 1e3 * np.finfo(np.float64).eps * size
    if not (np.isfinite(tol) and tol > floor):
        raise ValueError(f"the tolerance must be above float precision at this mesh's size ({floor:.2g}), got {tol}")
    return tol


def chordal_errors(points: np.ndarray, edges: np.ndarray, deform: Deformation, samples: int = 3) -> np.ndarray:
    """Each edge's chordal error under F: the largest |F(a + s(b - a)) - (F(a) + s(F(b) - F(a)))| at s = 1/(n+1),
    ..., n/(n+1) for n = `samples`."""
    p = np.asarray(points, dtype=np.float64)
    e = np.asarray(edges, dtype=np.int64)
    s = np.arange(1, samples + 1) / (samples + 1.0)
    a, b = p[e[:, 0]], p[e[:, 1]]
    fa, fb = deform(a), deform(b)
    inner = deform((a[:, None] + s[None, :, None] * (b - a)[:, None]).reshape(-1, 3)).reshape(len(e), samples, 3)
    chord = fa[:, None] + s[None, :, None] * (fb - fa)[:, None]
    return np.linalg.norm(inner - chord, axis=2).max(axis=1)


def triangle_errors(points: np.ndarray, triangles: np.ndarray, deform: Deformation, order: int = DEFAULT_ORDER,
                    deformed: np.ndarray | None = None) -> np.ndarray:
    """(m, k) distances |F(p) - linear(F)(p)| at the order-`order` lattice points of each triangle (corners out);
    the columns are `_lattice(order)`'s points."""
    p, t = _check(points, triangles)
    q = deform(p) if deformed is None else deformed
    w = _lattice(order)
    rest = np.einsum("kc,mcd->mkd", w, p[t])
    flat = np.einsum("kc,mcd->mkd", w, q[t])
    exact = deform(rest.reshape(-1, 3)).reshape(rest.shape)
    return np.linalg.norm(exact - flat, axis=2)


def surface_error(points: np.ndarray, triangles: np.ndarray, deform: Deformation,
                  order: int = DEFAULT_ORDER) -> float:
    """The largest distance between the deformed mesh and the exactly deformed rest surface at the lattice points."""
    return float(triangle_errors(points, triangles, deform, order).max())


def _edges(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique edges (sorted pairs) and, per triangle, the index of its edges (v0v1, v1v2, v2v0)."""
    raw = np.stack([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]], axis=1).reshape(-1, 2)
    unique, inverse = np.unique(np.sort(raw, axis=1), axis=0, return_inverse=True)
    return unique, inverse.reshape(-1, 3)


def _edge_marks(w: np.ndarray, err: np.ndarray, tol: float) -> np.ndarray:
    """(m, 3) whether each triangle edge (v0v1, v1v2, v2v0) has a lattice sample on it above the tolerance."""
    marks = np.zeros((len(err), 3), dtype=bool)
    for side, zero in ((0, 2), (1, 0), (2, 1)):
        on_edge = w[:, zero] == 0.0
        marks[:, side] = (err[:, on_edge] > tol).any(axis=1)
    return marks


def split(points: np.ndarray, triangles: np.ndarray, marked_edges: np.ndarray, edges: np.ndarray,
          tri_edges: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split the marked edges at their rest midpoints with conforming 1-, 2- and 3-edge patterns; returns points,
    triangles and, per new triangle, the index of the triangle it came from."""
    p, t = points, triangles
    new_id = np.full(len(edges), -1, dtype=np.int64)
    chosen = np.flatnonzero(marked_edges)
    new_id[chosen] = len(p) + np.arange(len(chosen))
    p = np.vstack([p, 0.5 * (p[edges[chosen, 0]] + p[edges[chosen, 1]])])
    mids = new_id[tri_edges]  # (m, 3): midpoint of v0v1, v1v2, v2v0 or -1
    has = mids >= 0
    count = has.sum(axis=1)
    out, parent = [t[count == 0]], [np.flatnonzero(count == 0)]
    for r in range(3):  # rotate so that the pattern is canonical
        v = np.roll(t, -r, axis=1)
        m = np.roll(mids, -r, axis=1)
        h = np.roll(has, -r, axis=1)
        one = np.flatnonzero((count == 1) & h[:, 0])
        out += [np.column_stack([v[one, 0], m[one, 0], v[one, 2]]), np.column_stack([m[one, 0], v[one, 1], v[one, 2]])]
        parent += [one, one]
        two = np.flatnonzero((count == 2) & h[:, 0] & h[:, 1])
        out += [np.column_stack([m[two, 0], v[two, 1], m[two, 1]]), np.column_stack([v[two, 0], m[two, 0], m[two, 1]]),
                np.column_stack([v[two, 0], m[two, 1], v[two, 2]])]
        parent += [two, two, two]
    three = np.flatnonzero(count == 3)
    v, m = t[three], mids[three]
    out += [np.column_stack([v[:, 0], m[:, 0], m[:, 2]]), np.column_stack([m[:, 0], v[:, 1], m[:, 1]]),
            np.column_stack([m[:, 2], m[:, 1], v[:, 2]]), np.column_stack([m[:, 0], m[:, 1], m[:, 2]])]
    parent += [three] * 4
    return p, np.concatenate(out), np.concatenate(parent)


@dataclass(frozen=True)
class Refined:
    """A refined mesh: rest points, triangles, each triangle's original triangle, and the error reached."""

    points: np.ndarray
    triangles: np.ndarray
    origin: np.ndarray
    error: float
    passes: int


def refine(points: np.ndarray, triangles: np.ndarray, deform: Deformation, tolerance: float, *,
           order: int = DEFAULT_ORDER, max_vertices: int = DEFAULT_MAX_VERTICES) -> Refined:
    """Split edges where the deformed mesh is off the exactly deformed rest surface by more than `tolerance`, until
    no lattice point of any triangle is; new vertices lie on the rest surface (the rest shape is unchanged)."""
    p, t = _check(points, triangles)
    tol = check_tolerance(tolerance, p)
    w = _lattice(order)
    origin = np.arange(len(t))
    for passes in range(200):
        err = triangle_errors(p, t, deform, order)
        worst = float(err.max())
        if worst <= tol:
            return Refined(p, t, origin, worst, passes)
        edges, tri_edges = _edges(t)
        marks = _edge_marks(w, err, tol)
        inside_only = (err.max(axis=1) > tol) & ~marks.any(axis=1)
        if inside_only.any():
            rows = np.flatnonzero(inside_only)
            corners = p[t[rows]]
            lengths = np.linalg.norm(corners - np.roll(corners, -1, axis=1), axis=2)
            marks[rows, np.argmax(lengths, axis=1)] = True
        marked = np.zeros(len(edges), dtype=bool)
        marked[tri_edges[marks]] = True
        if len(p) + int(marked.sum()) > max_vertices:
            raise ValueError(f"reaching {tol:g} needs more than {max_vertices} vertices (error {worst:.3g} with "
                             f"{len(p)} vertices after {passes} passes): raise the tolerance")
        p, t, parent = split(p, t, marked, edges, tri_edges)
        origin = origin[parent]
    raise ValueError(f"refinement did not reach {tol:g} in 200 passes (error {worst:.3g})")


def uniform(points: np.ndarray, triangles: np.ndarray, deform: Deformation, tolerance: float, *,
            order: int = DEFAULT_ORDER, max_vertices: int = DEFAULT_MAX_VERTICES) -> Refined:
    """Uniform midpoint subdivision (every triangle into four), level after level, until within `tolerance`."""
    p, t = _check(points, triangles)
    tol = check_tolerance(tolerance, p)
    origin = np.arange(len(t))
    for level in range(30):
        worst = surface_error(p, t, deform, order)
        if worst <= tol:
            return Refined(p, t, origin, worst, level)
        edges, tri_edges = _edges(t)
        if len(p) + len(edges) > max_vertices:
            raise ValueError(f"uniform subdivision to {tol:g} needs more than {max_vertices} vertices")
        p, t, parent = split(p, t, np.ones(len(edges), dtype=bool), edges, tri_edges)
        origin = origin[parent]
    raise ValueError(f"uniform subdivision did not reach {tol:g} in 30 levels")
