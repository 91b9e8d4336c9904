"""Refining parametric curves for a deformation (course section 9): a deformer moves control points, and the curve
through the moved control points only approximates the deformed curve. Refine first, without changing the rest
curve: de Casteljau subdivision of Bézier segments, knot insertion (Boehm's algorithm, one knot at a time: the
result of the Oslo algorithm) for NURBS, only where the curve of the deformed control points is off the exactly
deformed curve by more than a tolerance (measured at `samples` parameters per segment or knot span).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

Deformation = Callable[[np.ndarray], np.ndarray]
DEFAULT_SAMPLES = 16
MAX_PASSES = 40


def _tolerance(tolerance: float, points: np.ndarray) -> float:
    tol = float(tolerance)
    floor = 1e3 * np.finfo(np.float64).eps * (float(np.abs(points).max()) or 1.0)
    if not (np.isfinite(tol) and tol > floor):
        raise ValueError(f"the tolerance must be above float precision at this curve's size ({floor:.2g}), got {tol}")
    return tol


def _segments(segments: np.ndarray) -> np.ndarray:
    s = np.asarray(segments, dtype=np.float64)
    if s.ndim != 3 or s.shape[1] < 2 or s.shape[0] == 0:
        raise ValueError(f"Bézier segments must have shape (k, degree + 1, dim) with degree >= 1, got {s.shape}")
    if not np.all(np.isfinite(s)):
        raise ValueError("control points contain NaN or infinite coordinates")
    return s


def bezier_points(segments: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points (k, len(t), dim) of each Bézier segment at the parameters t (de Casteljau, vectorised)."""
    s = _segments(segments)
    tt = np.asarray(t, dtype=np.float64)[None, :, None, None]
    work = np.broadcast_to(s[:, None], (s.shape[0], tt.shape[1]) + s.shape[1:]).copy()
    for _ in range(s.shape[1] - 1):
        work = (1.0 - tt) * work[:, :, :-1] + tt * work[:, :, 1:]
    return work[:, :, 0]


def de_casteljau_split(segments: np.ndarray, t: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Each segment split at t into its two halves (exactly the same curve): (left, right), each (k, d + 1, dim)."""
    s = _segments(segments)
    left, right, work = [s[:, 0]], [s[:, -1]], s
    for _ in range(s.shape[1] - 1):
        work = (1.0 - t) * work[:, :-1] + t * work[:, 1:]
        left.append(work[:, 0])
        right.append(work[:, -1])
    return np.stack(left, axis=1), np.stack(right[::-1], axis=1)


def bezier_deviation(segments: np.ndarray, deform: Deformation, samples: int = DEFAULT_SAMPLES) -> np.ndarray:
    """Per segment, the largest distance between the curve of the deformed control points and the deformed curve."""
    s = _segments(segments)
    t = np.linspace(0.0, 1.0, samples + 1)
    moved = deform(s.reshape(-1, s.shape[2])).reshape(s.shape)
    exact = deform(bezier_points(s, t).reshape(-1, s.shape[2])).reshape(len(s), len(t), -1)
    return np.linalg.norm(bezier_points(moved, t) - exact, axis=2).max(axis=1)


@dataclass(frozen=True)
class RefinedBezier:
    """Refined rest segments, the [t0, t1] of the original segment each covers, and the deviation reached."""

    segments: np.ndarray
    origin: np.ndarray
    spans: np.ndarray
    error: float


def refine_bezier(segments: np.ndarray, deform: Deformation, tolerance: float,
                  samples: int = DEFAULT_SAMPLES, max_segments: int = 100_000) -> RefinedBezier:
    """Halve (de Casteljau at 1/2) only the segments whose deformed control points miss the deformed curve by more
    than `tolerance`, until none does. The rest curve stays the same; segment order is kept."""
    s = _segments(segments)
    tol = _tolerance(tolerance, s)
    origin = np.arange(len(s))
    spans = np.column_stack([np.zeros(len(s)), np.ones(len(s))])
    for _ in range(MAX_PASSES):
        dev = bezier_deviation(s, deform, samples)
        off = dev > tol
        if not off.any():
            return RefinedBezier(s, origin, spans, float(dev.max()))
        if len(s) + int(off.sum()) > max_segments:
            raise ValueError(f"reaching {tol:g} needs more than {max_segments} segments (deviation {dev.max():.3g})")
        left, right = de_casteljau_split(s[off])
        mid = spans[off].mean(axis=1)
        pieces = np.empty((len(s) + int(off.sum()),) + s.shape[1:])
        new_origin = np.empty(len(pieces), dtype=np.int64)
        new_spans = np.empty((len(pieces), 2))
        slot = np.arange(len(s)) + np.concatenate([[0], np.cumsum(off)[:-1]])
        keep = ~off
        pieces[slot[keep]], new_origin[slot[keep]], new_spans[slot[keep]] = s[keep], origin[keep], spans[keep]
        first = slot[off]
        pieces[first], pieces[first + 1] = left, right
        new_origin[first] = new_origin[first + 1] = origin[off]
        new_spans[first] = np.column_stack([spans[off, 0], mid])
        new_spans[first + 1] = np.column_stack([mid, spans[off, 1]])
        s, origin, spans = pieces, new_origin, new_spans
    raise ValueError(f"refinement did not reach {tol:g} in {MAX_PASSES} passes")


def _nurbs(control: np.ndarray, weights: np.ndarray, knots: np.ndarray, degree: int) -> tuple:
    c = np.asarray(control, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    k = np.asarray(knots, dtype=np.float64)
    p = int(degree)
    if c.ndim != 2 or len(c) < p + 1 or p < 1:
        raise ValueError(f"a degree-{p} NURBS needs at least {p + 1} control points, got shape {c.shape}")
    if w.shape != (len(c),) or np.any(w <= 0) or not np.all(np.isfinite(w)):
        raise ValueError("weights must be one positive number per control point")
    if k.shape != (len(c) + p + 1,) or np.any(np.diff(k) < 0):
        raise ValueError(f"need {len(c) + p + 1} non-decreasing knots, got {k.shape}")
    return c, w, k, p


def nurbs_points(control: np.ndarray, weights: np.ndarray, knots: np.ndarray, degree: int,
                 u: np.ndarray) -> np.ndarray:
    """Points of the NURBS curve at the parameters u (de Boor on homogeneous points), (len(u), dim)."""
    c, w, k, p = _nurbs(control, weights, knots, degree)
    uu = np.asarray(u, dtype=np.float64)
    lo, hi = k[p], k[len(c)]
    uu = np.clip(uu, lo, hi)
    span = np.clip(np.searchsorted(k, uu, side="right") - 1, p, len(c) - 1)
    h = np.column_stack([c * w[:, None], w])
    d = np.stack([h[span - p + j] for j in range(p + 1)], axis=1)  # (n, p + 1, dim + 1)
    for r in range(1, p + 1):
        for j in range(p, r - 1, -1):
            i = span - p + j
            left, right = k[i], k[i + p + 1 - r]
            denom = np.where(right > left, right - left, 1.0)
            a = ((uu - left) / denom)[:, None]
            d[:, j] = (1.0 - a) * d[:, j - 1] + a * d[:, j]
    return d[:, p, :-1] / d[:, p, -1:]


def insert_knot(control: np.ndarray, weights: np.ndarray, knots: np.ndarray, degree: int,
                u: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Boehm's knot insertion of one knot u inside the curve's domain: the same curve, one more control point."""
    c, w, k, p = _nurbs(control, weights, knots, degree)
    if not k[p] < u < k[len(c)]:
        raise ValueError(f"knot {u} must lie inside the domain ({k[p]}, {k[len(c)]})")
    s = int(np.searchsorted(k, u, side="right") - 1)
    h = np.column_stack([c * w[:, None], w])
    out = np.empty((len(h) + 1, h.shape[1]))
    out[: s - p + 1] = h[: s - p + 1]
    out[s + 1:] = h[s:]
    for i in range(s - p + 1, s + 1):
        a = (u - k[i]) / (k[i + p] - k[i])
        out[i] = (1.0 - a) * h[i - 1] + a * h[i]
    new_knots = np.insert(k, s + 1, u)
    return out[:, :-1] / out[:, -1:], out[:, -1], new_knots


def nurbs_deviation(control: np.ndarray, weights: np.ndarray, knots: np.ndarray, degree: int, deform: Deformation,
                    samples: int = DEFAULT_SAMPLES) -> tuple[np.ndarray, np.ndarray]:
    """Per non-empty knot span: its (start, end) and the largest distance between the curve of the deformed control
    points (same weights) and the deformed curve."""
    c, w, k, p = _nurbs(control, weights, knots, degree)
    inner = k[p:len(c) + 1]
    starts, ends = inner[:-1], inner[1:]
    real = ends > starts
    spans = np.column_stack([starts[real], ends[real]])
    t = np.linspace(0.0, 1.0, samples + 1)
    u = (spans[:, :1] + t[None, :] * (spans[:, 1:] - spans[:, :1])).ravel()
    moved = deform(c)
    got = nurbs_points(moved, w, k, p, u)
    exact = deform(nurbs_points(c, w, k, p, u))
    return spans, np.linalg.norm(got - exact, axis=1).reshape(len(spans), -1).max(axis=1)


@dataclass(frozen=True)
class RefinedNurbs:
    """The refined NURBS (same curve at rest) and the deviation its deformed control points reach."""

    control: np.ndarray
    weights: np.ndarray
    knots: np.ndarray
    error: float
    inserted: int


def refine_nurbs(control: np.ndarray, weights: np.ndarray, knots: np.ndarray, degree: int, deform: Deformation,
                 tolerance: float, samples: int = DEFAULT_SAMPLES, max_points: int = 100_000) -> RefinedNurbs:
    """Insert a knot at the middle of every knot span whose deformed control points miss the deformed curve by
    more than `tolerance`, until none does (the rest curve is unchanged by construction)."""
    c, w, k, p = _nurbs(control, weights, knots, degree)
    tol = _tolerance(tolerance, c)
    inserted = 0
    for _ in range(MAX_PASSES):
        spans, dev = nurbs_deviation(c, w, k, p, deform, samples)
        off = dev > tol
        if not off.any():
            return RefinedNurbs(c, w, k, float(dev.max()), inserted)
        if len(c) + int(off.sum()) > max_points:
            raise ValueError(f"reaching {tol:g} needs more than {max_points} control points (deviation "
                             f"{dev.max():.3g})")
        for u in spans[off].mean(axis=1):
            c, w, k = insert_knot(c, w, k, p, float(u))
            inserted += 1
    raise ValueError(f"refinement did not reach {tol:g} in {MAX_PASSES} passes")
