"""Barr's global deformations (taper, twist, bend) with profiles, strength and falloff: the float64 reference.

Axes follow the course: taper and twist act along z, the bend acts along y toward z. Another deform axis
permutes the coordinates cyclically (right-handed, as Blender's Simple Deform does), so each formula
keeps its course form in the permuted frame.
"""

from __future__ import annotations

from typing import Callable, Optional

import numpy as np

Profile = Callable[[np.ndarray], np.ndarray]

AXES: tuple[str, ...] = ("X", "Y", "Z")


def axis_index(axis: str) -> int:
    """Index 0, 1, 2 of an axis name X, Y, Z; ValueError otherwise."""
    if axis not in AXES:
        raise ValueError(f"axis must be one of {AXES}, got {axis!r}")
    return AXES.index(axis)


def taper_twist_frame(axis: str) -> tuple[int, int, int]:
    """Indices (i, j, k) of the course's x, y, z for a taper or twist along `axis` (k is the axis)."""
    k = axis_index(axis)
    return (k + 1) % 3, (k + 2) % 3, k


def bend_frame(axis: str) -> tuple[int, int, int]:
    """Indices (i, j, k) of the course's x, y, z for a bend along `axis` (j) toward the next axis (k)."""
    j = axis_index(axis)
    return (j + 2) % 3, j, (j + 1) % 3


def _points(points: np.ndarray) -> np.ndarray:
    """Validate an (n, 3) array of finite points and return it as float64."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3), got {p.shape}")
    if p.shape[0] == 0:
        raise ValueError("there are no points to deform (empty geometry)")
    if not np.all(np.isfinite(p)):
        raise ValueError("points contain NaN or infinite coordinates")
    return p


def _bounds(lower: float, upper: float) -> tuple[float, float]:
    """Validate finite bounds with lower < upper."""
    lo, up = float(lower), float(upper)
    if not (np.isfinite(lo) and np.isfinite(up)):
        raise ValueError(f"bounds must be finite, got lower={lo}, upper={up}")
    if not lo < up:
        raise ValueError(f"lower bound must be below the upper bound, got lower={lo} >= upper={up}")
    return lo, up


def normalized(t: np.ndarray, lower: float, upper: float) -> np.ndarray:
    """The profile coordinate w = (clamp(t) - lower) / (upper - lower) in [0, 1]."""
    lo, up = _bounds(lower, upper)
    return (np.clip(t, lo, up) - lo) / (up - lo)


def profile_coordinate(t: np.ndarray, lower: float, upper: float, profile: Optional[Profile] = None) -> np.ndarray:
    """The coordinate the profile maps to: clamp(t), or lower + (upper - lower) * f_w(w) with a profile f_w.

    The identity profile f_w(w) = w gives the linear profile back, so a profile only reshapes it.
    """
    lo, up = _bounds(lower, upper)
    if profile is None:
        return np.clip(t, lo, up)
    w = normalized(t, lo, up)
    f = np.asarray(profile(w), dtype=np.float64)
    if f.shape != w.shape:
        raise ValueError(f"profile must return one value per input, got shape {f.shape} for {w.shape}")
    return lo + (up - lo) * f


def falloff_weight(t: np.ndarray, lower: float, upper: float, falloff: float) -> np.ndarray:
    """1 inside the bounds, then a smoothstep down to 0 at `falloff` outside them; falloff 0 means no falloff."""
    lo, up = _bounds(lower, upper)
    d = float(falloff)
    if not (np.isfinite(d) and d >= 0.0):
        raise ValueError(f"falloff must be a finite distance >= 0, got {falloff}")
    if d == 0.0:
        return np.ones_like(t)
    outside = np.maximum(lo - t, 0.0) + np.maximum(t - up, 0.0)
    s = np.clip(outside / d, 0.0, 1.0)
    return 1.0 - s * s * (3.0 - 2.0 * s)


def _blend(p: np.ndarray, q: np.ndarray, t: np.ndarray, lower: float, upper: float,
           strength: Optional[np.ndarray], falloff: float) -> np.ndarray:
    """Mix rest points p toward deformed points q by strength times the falloff weight."""
    weight = falloff_weight(t, lower, upper, falloff)
    if strength is not None:
        s = np.asarray(strength, dtype=np.float64)
        if s.shape not in ((), (p.shape[0],)):
            raise ValueError(f"strength must be a scalar or one value per point, got shape {s.shape}")
        weight = weight * s
    if np.all(weight == 1.0):
        return q
    return p + weight[:, None] * (q - p)


def taper(points: np.ndarray, slope: float, factor: float = 1.0, lower: float = -1.0, upper: float = 1.0,
          axis: str = "Z", profile: Optional[Profile] = None, strength: Optional[np.ndarray] = None,
          falloff: float = 0.0) -> np.ndarray:
    """Barr's taper X = r x, Y = r y, Z = z with r = 1 + factor * slope * z' (z' the profile coordinate)."""
    p = _points(points)
    i, j, k = taper_twist_frame(axis)
    z = p[:, k]
    r = 1.0 + float(factor) * float(slope) * profile_coordinate(z, lower, upper, profile)
    q = p.copy()
    q[:, i] = r * p[:, i]
    q[:, j] = r * p[:, j]
    return _blend(p, q, z, lower, upper, strength, falloff)


def twist(points: np.ndarray, rate: float, factor: float = 1.0, lower: float = -1.0, upper: float = 1.0,
          axis: str = "Z", profile: Optional[Profile] = None, strength: Optional[np.ndarray] = None,
          falloff: float = 0.0) -> np.ndarray:
    """Barr's twist X = x cos Θ - y sin Θ, Y = x sin Θ + y cos Θ, Z = z with Θ = factor * rate * z'."""
    p = _points(points)
    i, j, k = taper_twist_frame(axis)
    z = p[:, k]
    theta = float(factor) * float(rate) * profile_coordinate(z, lower, upper, profile)
    c, s = np.cos(theta), np.sin(theta)
    q = p.copy()
    q[:, i] = p[:, i] * c - p[:, j] * s
    q[:, j] = p[:, i] * s + p[:, j] * c
    return _blend(p, q, z, lower, upper, strength, falloff)


def bend(points: np.ndarray, curvature: float, center: float = 0.0, factor: float = 1.0, lower: float = -1.0,
         upper: float = 1.0, axis: str = "Y", profile: Optional[Profile] = None,
         strength: Optional[np.ndarray] = None, falloff: float = 0.0) -> np.ndarray:
    """Barr's bend along y toward z in lower..upper, curvature k = factor * curvature, centre y0; k = 0 is the identity.

    Written without 1/k so that small k loses no precision:
    Y = y0 + sin Θ / k - z sin Θ + cos Θ (y - y'), Z = z cos Θ + 2 sin²(Θ/2) / k + sin Θ (y - y'),
    which equals the course's -sin Θ (z - 1/k) + y0 (+ ...) and cos Θ (z - 1/k) + 1/k (+ ...).
    """
    p = _points(points)
    lo, up = _bounds(lower, upper)
    y0 = float(center)
    k = float(factor) * float(curvature)
    if not (np.isfinite(y0) and np.isfinite(k)):
        raise ValueError(f"curvature and center must be finite, got k={k}, y0={y0}")
    i, j, kk = bend_frame(axis)
    y, z = p[:, j], p[:, kk]
    if k == 0.0:
        q = p.copy()
    else:
        y_clamped = np.clip(y, lo, up)
        theta = k * (profile_coordinate(y, lo, up, profile) - y0)
        c, s = np.cos(theta), np.sin(theta)
        beyond = y - y_clamped
        q = p.copy()
        q[:, j] = y0 + s / k - z * s + c * beyond
        q[:, kk] = z * c + 2.0 * np.sin(0.5 * theta) ** 2 / k + s * beyond
    return _blend(p, q, y, lo, up, strength, falloff)


KINDS: tuple[str, ...] = ("TAPER", "TWIST", "BEND")


def check_parameters(kind: str, lower: float, upper: float, falloff: float = 0.0, axis: str = "Z",
                     **params: float) -> None:
    """Raise ValueError with the reason if a deformer's parameters are unusable (before any data is written)."""
    if kind not in KINDS:
        raise ValueError(f"deformer type must be one of {KINDS}, got {kind!r}")
    axis_index(axis)
    _bounds(lower, upper)
    falloff_weight(np.zeros(1), lower, upper, falloff)
    for name, value in params.items():
        if not np.isfinite(float(value)):
            raise ValueError(f"{name} must be finite, got {value}")
    if kind == "BEND" and float(params.get("curvature", 1.0)) == 0.0:
        raise ValueError("a bend with curvature 0 is the identity (no division by zero is done): give a curvature")


def signed_volume(points: np.ndarray, triangles: np.ndarray) -> float:
    """Volume enclosed by a closed, consistently oriented triangle mesh (divergence theorem)."""
    p = np.asarray(points, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    if t.ndim != 2 or t.shape[1] != 3 or t.shape[0] == 0:
        raise ValueError(f"triangles must have shape (m, 3) with m > 0, got {t.shape}")
    if t.min() < 0 or t.max() >= len(p):
        raise ValueError("triangle indices out of range")
    a, b, c = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
