"""Several constraints on one object, solved together on every frame, contradictions named.

Scalar channels: each channel's EQUAL/MIN/MAX rows are one exact 1D projection. The position: its linear
constraints (EQUAL/MIN/MAX on location, IN_PLANE, ON_TOP on a plane) are one exact polyhedron projection; the
curved ones (ON_PATH, ON_TOP on a sphere or triangles) are alternated with it (iterated projections, from the
curve's point that best meets the others when there is a path). The rotation follows the AIMs, and the position
is solved again while the rotation changes what rests on a surface. Frames where some residual stays above the
tolerance are searched for the smallest subsets of constraints that fail on their own: those are the
contradictions. There the object takes the solution of the constraints in no contradiction, so a contradiction
is reported and never "solved" to a point that satisfies none of its members.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations
from typing import Optional, Sequence

import numpy as np

from .aim import aim_rotation
from .kinds import LOCATION, Aim, Bound, Channel, Constraint, Equal, InPlane, OnPath, OnTop
from .linear import project_polyhedron

TOLERANCE = 1e-6
MAX_ITERATIONS = 400
MAX_OUTER = 80
FULL_SEARCH = 8
"""Up to this many constraints every subset is searched for contradictions; above it, subsets of up to 3."""


@dataclass(frozen=True)
class Conflict:
    """Constraints (indices into the solved list) that cannot hold together, and the frames (indices) where."""

    members: tuple[int, ...]
    frames: np.ndarray
    reason: str = "contradiction"
    """"contradiction", or "unsettled" where an AIM's target is inside the shape of an object that rests ON_TOP:
    each aim turns the object, which changes its lowest point, which moves it; the loop may not settle there."""


@dataclass
class Solution:
    """The solved state, the residual of every constraint on every frame (F, C), and the contradictions."""

    position: np.ndarray
    rotation: np.ndarray
    values: dict[Channel, np.ndarray]
    residuals: np.ndarray
    tolerance: float
    conflicts: list[Conflict] = field(default_factory=list)

    @property
    def holds(self) -> np.ndarray:
        """(F, C): whether each constraint holds within the tolerance on each frame."""
        return np.nan_to_num(self.residuals, nan=np.inf) <= self.tolerance

    @property
    def ok(self) -> bool:
        """Every constraint holds on every frame."""
        return bool(self.holds.all())


def _linear_rows(cons: Sequence[Constraint], rot: np.ndarray, frames: int, dim_of) -> tuple:
    """Rows, bounds and equality flags of the linear constraints (F, m, d)."""
    rows, bounds, eq = [], [], []
    for c in cons:
        if isinstance(c, (Equal, Bound)):
            e = np.zeros((frames, dim_of))
            e[:, c.channel[1] if c.channel[0] == LOCATION else 0] = 1.0
            if isinstance(c, Equal):
                rows.append(e), bounds.append(c.goal()), eq.append(True)
            elif c.kind == "MAX":
                rows.append(e), bounds.append(c.value), eq.append(False)
            else:
                rows.append(-e), bounds.append(-c.value), eq.append(False)
        elif isinstance(c, InPlane):
            d = np.einsum("fk,fk->f", c.normal, c.point)
            sign = -1.0 if c.side == 1 else 1.0
            rows.append(sign * c.normal), bounds.append(sign * d), eq.append(c.side == 0)
        elif isinstance(c, OnTop):
            rows.append(np.broadcast_to(c.normal, (frames, 3)))
            bounds.append(c.normal @ c.point + c.offset(rot)), eq.append(True)
    if not rows:
        return np.zeros((frames, 0, dim_of)), np.zeros((frames, 0)), np.zeros(0, dtype=bool)
    return np.stack(rows, axis=1), np.stack(bounds, axis=1), np.array(eq)


def _is_linear(c: Constraint) -> bool:
    return not isinstance(c, (OnPath, Aim)) and not (isinstance(c, OnTop) and c.surface != "PLANE")


def residuals(cons: Sequence[Constraint], p: np.ndarray, rot: np.ndarray, values: dict) -> np.ndarray:
    """(F, C) residuals of the constraints for the state (p, rot, values)."""
    cols = []
    for c in cons:
        if isinstance(c, (Equal, Bound)):
            cols.append(c.residual(p[:, c.channel[1]] if c.channel[0] == LOCATION else values[c.channel]))
        elif isinstance(c, (Aim, OnTop)):
            cols.append(c.residual(p, rot))
        else:
            cols.append(c.residual(p))
    return np.stack(cols, axis=1) if cols else np.zeros((len(p), 0))


def _seed_on_path(path: OnPath, linear: tuple, p0: np.ndarray) -> np.ndarray:
    """For each frame, the path sample that best meets the linear rows, nearest p0 among near-equals."""
    rows, bounds, eq = linear
    s = path.samples()
    if rows.shape[1] == 0:
        return path.project(p0)
    r = np.einsum("fmd,sd->fsm", rows, s) - bounds[:, None, :]
    viol = np.where(eq, np.abs(r), np.maximum(r, 0.0)).max(axis=2)         # (F, S)
    spacing = np.linalg.norm(np.diff(s, axis=0), axis=1).max()
    near = viol <= viol.min(axis=1, keepdims=True) + spacing
    dist = np.einsum("fsd,fsd->fs", s[None] - p0[:, None], s[None] - p0[:, None])
    return s[np.argmin(np.where(near, dist, np.inf), axis=1)]


def _solve_position(cons: Sequence[Constraint], p0: np.ndarray, rot: np.ndarray, tol: float) -> np.ndarray:
    """The position under the positional constraints for a fixed rotation."""
    frames = len(p0)
    linear = [c for c in cons if _is_linear(c)]
    curved = [c for c in cons if not _is_linear(c) and not isinstance(c, Aim)]
    lin = _linear_rows(linear, rot, frames, 3)
    p, _ = project_polyhedron(p0, *lin)
    if not curved:
        return p
    paths = [c for c in curved if isinstance(c, OnPath)]
    if paths:
        p = _seed_on_path(paths[0], lin, p0)
    for _ in range(MAX_ITERATIONS):
        for c in curved:
            p = c.project(p) if isinstance(c, OnPath) else c.project(p, rot)
        p, _ = project_polyhedron(p, *lin)
        if np.nan_to_num(residuals(curved, p, rot, {}), nan=0.0).max(initial=0.0) <= 0.05 * tol:
            break
    return p


def _solve(cons: Sequence[Constraint], p0: np.ndarray, r0: np.ndarray, v0: dict, tol: float) -> tuple:
    """The state under all of `cons` (broadcast to the frames of p0)."""
    values = dict(v0)
    for channel in {c.channel for c in cons if isinstance(c, (Equal, Bound)) and not c.positional}:
        own = [c for c in cons if isinstance(c, (Equal, Bound)) and c.channel == channel]
        x, _ = project_polyhedron(v0[channel][:, None], *_linear_rows(own, r0, len(p0), 1))
        values[channel] = x[:, 0]
    positional = [c for c in cons if c.positional]
    aims = [c for c in cons if isinstance(c, Aim)]
    rot = aim_rotation(p0, aims, r0) if aims else r0
    p = _solve_position(positional, p0, rot, tol) if positional else p0
    if not aims:
        return p, rot, values
    p, rot = p.copy(), aim_rotation(p, aims, r0)
    if any(isinstance(c, OnTop) for c in positional):     # what rests on a surface depends on the rotation
        active, aims_a, pos_a = np.arange(len(p0)), aims, positional
        step, last = np.ones(len(p0)), np.full(len(p0), np.inf)
        for _ in range(MAX_OUTER):
            moved = _solve_position(pos_a, p0[active], rot[active], tol)
            change = np.abs(moved - p[active]).max(axis=1)
            # damped where the fixed-point steps stop shrinking (an aim target close to the object)
            step[active] = np.where(change > 0.9 * last[active], np.maximum(0.5 * step[active], 1 / 64),
                                    step[active])
            last[active] = change
            p[active] += step[active, None] * (moved - p[active])
            rot[active] = aim_rotation(p[active], aims_a, r0[active])
            keep = change > 0.05 * tol
            if not keep.any():
                break
            active = active[keep]
            aims_a, pos_a = _take(aims_a, np.flatnonzero(keep)), _take(pos_a, np.flatnonzero(keep))
    return p, rot, values


def _fails(res: np.ndarray, tol: float) -> np.ndarray:
    return (np.nan_to_num(res, nan=np.inf) > tol).any(axis=1)


def solve(constraints: Sequence[Constraint], position: np.ndarray, rotation: Optional[np.ndarray] = None,
          values: Optional[dict] = None, tol: float = TOLERANCE) -> Solution:
    """Solve `constraints` on one object over F frames from its unconstrained state: position (F, 3), rotation
    (F, 3, 3; default identity) and the values (F,) of its constrained scalar channels. See the module docstring."""
    p0 = np.asarray(position, dtype=np.float64)
    if p0.ndim != 2 or p0.shape[1] != 3 or len(p0) == 0 or not np.all(np.isfinite(p0)):
        raise ValueError(f"position must be finite (F, 3) with F >= 1, got shape {p0.shape}")
    frames = len(p0)
    r0 = np.broadcast_to(np.eye(3), (frames, 3, 3)) if rotation is None else np.asarray(rotation, dtype=np.float64)
    if r0.shape != (frames, 3, 3) or not np.all(np.isfinite(r0)):
        raise ValueError(f"rotation must be finite ({frames}, 3, 3)")
    if not (np.isfinite(tol) and tol > 0):
        raise ValueError("the tolerance must be positive")
    cons = [c.broadcast(frames) for c in constraints]
    v0 = {}
    for c in cons:
        if isinstance(c, (Equal, Bound)) and not c.positional:
            if c.channel not in (values or {}):
                raise ValueError(f"no values given for channel {c.channel}")
            v = np.asarray(values[c.channel], dtype=np.float64)
            if v.shape != (frames,) or not np.all(np.isfinite(v)):
                raise ValueError(f"values of {c.channel} must be finite ({frames},)")
            v0[c.channel] = v
    p, rot, vals = _solve(cons, p0, r0, v0, tol)
    res = residuals(cons, p, rot, vals)
    bad = np.flatnonzero(_fails(res, tol))
    conflicts = _contradictions(cons, bad, p0, r0, v0, tol) if len(bad) else []
    conflicts = [_classify(c, cons, p) for c in conflicts]
    if conflicts:
        p, rot, vals, res = _without_conflicts(cons, conflicts, (p, rot, vals, res), p0, r0, v0, tol)
    return Solution(p, rot, vals, res, tol, conflicts)


def _classify(conflict: Conflict, cons: list, p: np.ndarray) -> Conflict:
    """The conflict marked "unsettled" when it joins an AIM and an ON_TOP whose aim target is within the
    resting shape's reach from its origin on all of its frames."""
    members = [cons[i] for i in conflict.members]
    aims = [c for c in members if isinstance(c, Aim)]
    tops = [c for c in members if isinstance(c, OnTop)]
    if not (aims and tops):
        return conflict
    reach = max(float(np.linalg.norm(c.shape, axis=1).max()) for c in tops)
    f = conflict.frames
    near = np.any([np.linalg.norm(a.target[f] - p[f], axis=1) <= reach for a in aims], axis=0)
    return Conflict(conflict.members, f, "unsettled") if near.all() else conflict


def _take(cons: Sequence[Constraint], rows: np.ndarray) -> list[Constraint]:
    return [c.take(rows) for c in cons]


def _contradictions(cons: list, bad: np.ndarray, p0, r0, v0, tol: float) -> list[Conflict]:
    """The smallest subsets of cons that fail on their own, per frame of `bad` (frame indices)."""
    n = len(cons)
    sizes = range(1, n + 1) if n <= FULL_SEARCH else range(1, min(3, n) + 1)
    found: list[tuple[tuple[int, ...], np.ndarray]] = []
    sub_v0 = {k: v[bad] for k, v in v0.items()}
    for k in sizes:
        for members in combinations(range(n), k):
            covered = np.zeros(len(bad), dtype=bool)
            for other, mask in found:
                if set(other) <= set(members):
                    covered |= mask
            if covered.all():
                continue
            subset = _take([cons[i] for i in members], bad)
            p, rot, vals = _solve(subset, p0[bad], r0[bad], sub_v0, tol)
            fails = _fails(residuals(subset, p, rot, vals), tol) & ~covered
            if fails.any():
                found.append((members, fails))
    return [Conflict(members, bad[mask]) for members, mask in found]


def _without_conflicts(cons: list, conflicts: list[Conflict], state: tuple, p0, r0, v0, tol: float) -> tuple:
    """On frames with contradictions, the state solved under the constraints in none of them; residuals of all."""
    p, rot, vals, res = (state[0].copy(), state[1].copy(), {k: v.copy() for k, v in state[2].items()},
                         state[3].copy())
    drop = np.zeros((len(p), len(cons)), dtype=bool)
    for c in conflicts:
        drop[np.ix_(c.frames, list(c.members))] = True
    for pattern in np.unique(drop[drop.any(axis=1)], axis=0):
        rows = np.flatnonzero((drop == pattern).all(axis=1))
        keep = [cons[i] for i in np.flatnonzero(~pattern)]
        sub = _take(cons, rows)
        kept = _take(keep, rows)
        v = {k: x[rows] for k, x in v0.items()}
        sp, srot, svals = _solve(kept, p0[rows], r0[rows], v, tol)
        full = {k: x[rows] for k, x in v0.items()}
        full.update(svals)
        p[rows], rot[rows] = sp, srot
        for k in vals:
            vals[k][rows] = full[k]
        res[rows] = residuals(sub, sp, srot, full)
    return p, rot, vals, res
