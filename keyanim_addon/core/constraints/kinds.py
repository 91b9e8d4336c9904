"""The course's constraints on one object, each with its residual (0 when it holds) over frames.

The object's state per frame is its world position p (F, 3), its rotation R (F, 3, 3) and the values of its other
scalar channels; a channel is (data_path, index), and ("location", i) is p[:, i]. Per-frame data (an aim target
that moves, a plane that moves, the value an EQUAL copies) is given as (F, ...) arrays or as one value for all
frames. Residuals are in scene units (positions, scalars) or radians (AIM).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Optional, Union

import numpy as np

from . import geometry as geo

Channel = tuple[str, int]
LOCATION = "location"
KINDS = ("EQUAL", "MIN", "MAX", "AIM", "ON_PATH", "IN_PLANE", "ON_TOP")


def _per_frame(value: np.ndarray, frames: int, tail: tuple[int, ...], what: str) -> np.ndarray:
    """value broadcast to (frames, *tail) floats; ValueError if it has neither that shape nor tail's."""
    v = np.asarray(value, dtype=np.float64)
    if v.shape == tail:
        v = np.broadcast_to(v, (frames,) + tail)
    if v.shape != (frames,) + tail or not np.all(np.isfinite(v)):
        raise ValueError(f"the {what} must be finite, shape {tail} or {(frames,) + tail}, got {v.shape}")
    return v


def _check_channel(channel: Channel) -> Channel:
    if not (isinstance(channel, tuple) and len(channel) == 2 and isinstance(channel[0], str) and channel[0]
            and isinstance(channel[1], (int, np.integer)) and channel[1] >= 0):
        raise ValueError(f"a channel is (data_path, index >= 0), got {channel!r}")
    if channel[0] == LOCATION and channel[1] > 2:
        raise ValueError(f"location has indices 0-2, got {channel[1]}")
    return (channel[0], int(channel[1]))


@dataclass(frozen=True, eq=False)
class Constraint:
    """Base: `kind`, a label for reports, and which per-frame fields `take` slices."""

    label: str = field(default="", kw_only=True)
    _frame_fields = ()

    def broadcast(self, frames: int) -> "Constraint":
        """A copy whose per-frame fields are (frames, ...) arrays."""
        return self

    def take(self, rows: np.ndarray) -> "Constraint":
        """A copy with only the frames `rows` of its per-frame fields."""
        return dataclasses.replace(self, **{f: getattr(self, f)[rows] for f in self._frame_fields})

    @property
    def positional(self) -> bool:
        """Whether it constrains the world position."""
        return False


@dataclass(frozen=True, eq=False)
class Equal(Constraint):
    """channel = factor · source + offset (source: the other property's values per frame, or a number)."""

    channel: Channel
    source: Union[float, np.ndarray]
    factor: float = 1.0
    offset: float = 0.0
    kind = "EQUAL"
    _frame_fields = ("source",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "channel", _check_channel(self.channel))
        if not (np.isfinite(self.factor) and np.isfinite(self.offset)):
            raise ValueError("EQUAL needs a finite factor and offset")

    def broadcast(self, frames: int) -> "Equal":
        return dataclasses.replace(self, source=_per_frame(self.source, frames, (), "EQUAL source values"))

    def goal(self) -> np.ndarray:
        return self.factor * self.source + self.offset

    def residual(self, x: np.ndarray) -> np.ndarray:
        return np.abs(x - self.goal())

    @property
    def positional(self) -> bool:
        return self.channel[0] == LOCATION


@dataclass(frozen=True, eq=False)
class Bound(Constraint):
    """channel >= value (kind MIN) or channel <= value (kind MAX)."""

    channel: Channel
    value: Union[float, np.ndarray]
    kind: str = "MIN"
    _frame_fields = ("value",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "channel", _check_channel(self.channel))
        if self.kind not in ("MIN", "MAX"):
            raise ValueError(f"a bound is MIN or MAX, got {self.kind!r}")

    def broadcast(self, frames: int) -> "Bound":
        return dataclasses.replace(self, value=_per_frame(self.value, frames, (), f"{self.kind} value"))

    def residual(self, x: np.ndarray) -> np.ndarray:
        return np.maximum(0.0, self.value - x) if self.kind == "MIN" else np.maximum(0.0, x - self.value)

    @property
    def positional(self) -> bool:
        return self.channel[0] == LOCATION


@dataclass(frozen=True, eq=False)
class Aim(Constraint):
    """The object's local `axis` points at `target` (world); its local `up` axis leans to `world_up`."""

    target: np.ndarray
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    world_up: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    kind = "AIM"
    _frame_fields = ("target",)

    def __post_init__(self) -> None:
        axis, up = geo.unit(self.axis, "aim axis"), geo.unit(self.up, "up axis")
        if np.linalg.norm(np.cross(axis, up)) < 1e-6:
            raise ValueError("the aim axis and the up axis must differ")
        object.__setattr__(self, "axis", axis)
        object.__setattr__(self, "up", up)
        object.__setattr__(self, "world_up", geo.unit(self.world_up, "world up axis"))

    def broadcast(self, frames: int) -> "Aim":
        return dataclasses.replace(self, target=_per_frame(self.target, frames, (3,), "aim target"))

    def direction(self, p: np.ndarray) -> np.ndarray:
        """Unit directions from p to the target; NaN where the target is at p (a degenerate aim)."""
        d = self.target - p
        n = np.linalg.norm(d, axis=-1, keepdims=True)
        return np.where(n > 1e-9, d / np.where(n > 0, n, 1.0), np.nan)

    def residual(self, p: np.ndarray, rot: np.ndarray) -> np.ndarray:
        a = rot @ self.axis
        d = self.direction(p)
        return np.arctan2(np.linalg.norm(np.cross(a, d), axis=-1), np.einsum("fk,fk->f", a, d))


@dataclass(frozen=True, eq=False)
class OnPath(Constraint):
    """p lies on a curve: a polyline (V, 3) or cubic Bézier segments (S, 4, 3), in world space."""

    polyline: Optional[np.ndarray] = None
    bezier: Optional[np.ndarray] = None
    kind = "ON_PATH"

    def __post_init__(self) -> None:
        if (self.polyline is None) == (self.bezier is None):
            raise ValueError("ON_PATH needs exactly one of a polyline or Bézier segments")
        if self.polyline is not None:
            v = geo.check_points(self.polyline, "polyline vertices")
            if v.ndim != 2 or len(v) < 2 or np.ptp(v, axis=0).max() == 0:
                raise ValueError("a path polyline needs at least two distinct vertices")
            object.__setattr__(self, "polyline", v)
        else:
            object.__setattr__(self, "bezier", geo.check_bezier(self.bezier))

    @property
    def positional(self) -> bool:
        return True

    def samples(self) -> np.ndarray:
        """Dense points along the curve, for seeding a search."""
        if self.bezier is not None:
            return geo.bezier_samples(self.bezier)
        t = np.linspace(0.0, 1.0, 33)[:-1]
        v = self.polyline
        pts = (v[:-1, None] + t[None, :, None] * np.diff(v, axis=0)[:, None]).reshape(-1, 3)
        return np.concatenate([pts, v[-1:]])

    def project(self, p: np.ndarray) -> np.ndarray:
        if self.bezier is not None:
            return geo.nearest_on_bezier(p, self.bezier)[0]
        return geo.nearest_on_polyline(p, self.polyline)

    def residual(self, p: np.ndarray) -> np.ndarray:
        return np.linalg.norm(p - self.project(p), axis=-1)


@dataclass(frozen=True, eq=False)
class InPlane(Constraint):
    """Signed distance from the plane (point, unit normal) is 0 (side 0), >= 0 (side 1) or <= 0 (side -1)."""

    point: np.ndarray
    normal: np.ndarray
    side: int = 0
    kind = "IN_PLANE"
    _frame_fields = ("point", "normal")

    def __post_init__(self) -> None:
        if self.side not in (-1, 0, 1):
            raise ValueError(f"IN_PLANE side is -1, 0 or 1, got {self.side!r}")

    def broadcast(self, frames: int) -> "InPlane":
        return dataclasses.replace(self, point=_per_frame(self.point, frames, (3,), "plane point"),
                                   normal=geo.unit(_per_frame(self.normal, frames, (3,), "plane normal"),
                                                   "plane normal"))

    @property
    def positional(self) -> bool:
        return True

    def residual(self, p: np.ndarray) -> np.ndarray:
        d = geo.plane_distance(p, self.point, self.normal)
        return {0: np.abs(d), 1: np.maximum(0.0, -d), -1: np.maximum(0.0, d)}[self.side]


@dataclass(frozen=True, eq=False)
class OnTop(Constraint):
    """The object rests on a surface: the lowest of its points `shape` (local (V, 3); default its origin) along the
    surface's normal touches it, none below. Surface: a plane (point, normal), a sphere (centre, radius) or
    triangles (T, 3, 3) seen along `normal` (their up direction)."""

    surface: str = "PLANE"
    point: Optional[np.ndarray] = None
    normal: Optional[np.ndarray] = None
    radius: float = 0.0
    triangles: Optional[np.ndarray] = None
    shape: Optional[np.ndarray] = None
    kind = "ON_TOP"

    def __post_init__(self) -> None:
        if self.surface not in ("PLANE", "SPHERE", "TRIANGLES"):
            raise ValueError(f"ON_TOP surface is PLANE, SPHERE or TRIANGLES, got {self.surface!r}")
        shape = np.zeros((1, 3)) if self.shape is None else geo.check_points(self.shape, "shape points")
        if shape.ndim != 2 or len(shape) == 0:
            raise ValueError("the shape is a (V, 3) array of local points")
        object.__setattr__(self, "shape", shape)
        if self.surface in ("PLANE", "SPHERE"):
            object.__setattr__(self, "point", geo.check_points(self.point, "surface point").reshape(3))
        if self.surface in ("PLANE", "TRIANGLES"):
            object.__setattr__(self, "normal", geo.unit(np.asarray(self.normal, dtype=np.float64).reshape(3),
                                                        "surface normal"))
        if self.surface == "SPHERE" and not (np.isfinite(self.radius) and self.radius > 0):
            raise ValueError("an ON_TOP sphere needs a positive radius")
        if self.surface == "TRIANGLES":
            tri = geo.check_points(self.triangles, "triangles")
            if tri.ndim != 3 or tri.shape[1] != 3 or len(tri) == 0:
                raise ValueError("ON_TOP triangles must be (T, 3, 3)")
            object.__setattr__(self, "triangles", tri)

    @property
    def positional(self) -> bool:
        return True

    def world_shape(self, p: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """The shape's points in world space (F, V, 3)."""
        return p[:, None, :] + np.einsum("fij,vj->fvi", rot, self.shape)

    def gap(self, p: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """The smallest height of the shape's points above the surface (F,): 0 when resting on it, negative when
        in it; NaN where no point is over the triangles."""
        w = self.world_shape(p, rot)
        if self.surface == "PLANE":
            return (w @ self.normal - self.point @ self.normal).min(axis=1)
        if self.surface == "SPHERE":
            return (np.linalg.norm(w - self.point, axis=-1) - self.radius).min(axis=1)
        h = geo.triangle_heights(w, self.triangles, self.normal)
        g = w @ self.normal - h
        covered = np.isfinite(g).any(axis=1)
        return np.where(covered, np.nanmin(np.where(np.isfinite(g), g, np.inf), axis=1), np.nan)

    def offset(self, rot: np.ndarray) -> np.ndarray:
        """How far the plane's normal reaches from the origin down to the lowest shape point (F,), for the linear
        form n·p = n·point + offset of a PLANE surface."""
        return -(np.einsum("fij,vj->fvi", rot, self.shape) @ self.normal).min(axis=1)

    def project(self, p: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """p moved along the surface's normal until the shape rests on it (a few steps for a sphere)."""
        if self.surface == "SPHERE":
            for _ in range(8):
                g = self.gap(p, rot)
                p = p - g[:, None] * geo.unit(p - self.point, "offset from the sphere's centre")
            return p
        g = self.gap(p, rot)
        return p - np.where(np.isfinite(g), g, 0.0)[:, None] * self.normal

    def residual(self, p: np.ndarray, rot: np.ndarray) -> np.ndarray:
        return np.abs(self.gap(p, rot))
