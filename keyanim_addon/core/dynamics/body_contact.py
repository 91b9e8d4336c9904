"""Free rigid bodies colliding with each other and a level ground (course sections 6 and 8): the bodies of one group
move in common steps, every contact of the step is a row of one system (its pushing impulses solved exactly by an
active set started from projected Gauss-Seidel, spread evenly over redundant rows), so the impulse between two
bodies acts on both (equal and opposite: linear momentum is kept to round-off) and a body
resting on another carries it.

The contacts are speculative: at the start of each step every pair of features that the bodies' speeds, spins and
gravity can bring together within it is a row (its gap d ≥ 0, its normal, its two points), and the row's rate after
the impulses may not close more than d over the step (ḋ ≥ −d/h): no contact point ends a step behind the other body
but for the second-order effect of the rotation over the step (|ω|²·r·h²/2) and round-off. A row that closes faster
than `rest_speed` and would cross within the step is a hit, and so are the other arriving rows of the same two
bodies (one patch bounces at once, not corner by corner): it leaves at −e·(its arrival rate), e the mean of the
two bodies' restitution (the body's own on the ground), from where it is (up to the arrival·h early), else it
arrives at contact (e = 0). Coulomb friction follows on the pushing rows, within μ times each row's normal impulse,
then a second normal pass.

Features, for bodies taken as convex (their faces' planes; a body with a vertex outside a plane of its own faces
is refused): a vertex of a near the region over a face of b (b's other face planes behind it or within what the
bodies can travel in the step: a corner just past an edge may move over the face), its gap the distance to that
face's plane, the largest of its planes' distances (where several faces tie, as a corner on a corner, the one
facing a's centre most: a box's corner on the corner of the box below is on its top face); a sharp edge of a
against a sharp edge of b where the closest points of the two lines lie inside both segments and the edges are not
parallel, along the lines' common normal turned, where it lies past one edge's cone (an edge lying across the other
body's face), to that face's normal; the vertices of every body against the ground. Equal boxes
stacked exactly edge on edge are met by their corners on the faces and the crossing edges; parallel edges leave the
contact to the corners.

With `triangles` (the colliders' triangles, static or per step end, of infinite mass) the same solve has three
more kinds of rows, b = COLLIDER: each body vertex against the triangles near it (`rigid_contact.tri_distances`,
the outside the side the body's centre is on, or the vertex's own where it lies more than `SIDE` of the body's reach
behind the plane by that side: a box across a ridge), each sharp edge of the body against each sharp edge of the
triangles (the lines' common normal into the body, turned to the body face's normal past the edge's cone, counted
while the triangles beside the collider's edge lie behind it across that normal) and each sharp vertex of the
triangles against each face of the body (`edge_contact`'s features and pairs on the triangles' broadphase, padded
by the body's travel and the triangles' speed over the step). A moving triangle's velocity (its centroid's over the
step) enters the row's rate, normal and tangential, so a platform carries what rests on it; a keyed collider's
features are those of its first sample; a feature behind a triangle by more than a quarter of the body's thickness
is past the body's far side and no row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

import numpy as np

from . import collide, edge_contact
from .joint_contact import even, pgs
from .rigid import Trajectory, _bodies, _matrix, _state, check_run, free_rotation
from .rigid_contact import Surfaces, tri_distances

MAX_BODIES = 16
"""Bodies in one group at most (the rows of a step are solved as one dense system)."""
MAX_FEATURES = 4096
"""Vertices, faces' planes and sharp edges per body at most (a pair tests vertices × planes and edges × edges)."""
FRICTION_SWEEPS = 200
"""Gauss-Seidel sweeps of the friction impulses in a step at most (60 let a five-box tower dropped with e = 0.3
topple, 200 keep it standing, as 500 do, in 0.4 of their time)."""
ENDS = 1e-3
PARALLEL = 1e-3
CONE = 1e-3
TIE = 1e-7
SIDE = 1e-2
"""How far (of the body's reach) a vertex may lie behind a collider triangle's plane, by the side its body's centre is
on, and still take that side as the outside."""


@dataclass
class Shape:
    """A convex body in its principal frame about the centre: vertices (K, 3), face planes n·p = d (P, 3), (P,),
    sharp edges (E, 2) as vertex indices with their two faces' unit normals (E, 2, 3), its reach (largest vertex
    distance) and thickness (smallest width across its planes)."""
    verts: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    edges: np.ndarray
    edge_normals: np.ndarray
    reach: float
    thickness: float
    faces: Optional[np.ndarray] = None
    """The outward-wound triangles (F, 3) as vertex indices (the colliders' edge and face pairs read them)."""


def shape(hull: np.ndarray, faces: np.ndarray, name: str = "body") -> Shape:
    """The contact features of a closed mesh (vertices `hull` (K, 3), outward-wound triangles `faces` (F, 3));
    ValueError if it is not convex (a vertex more than 1e-6 of its size outside a plane of its faces)."""
    v = np.asarray(hull, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 4 or not np.isfinite(v).all():
        raise ValueError(f"the vertices of {name} must be finite (K ≥ 4, 3), got shape {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) < 4 or f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"the faces of {name} must be (F ≥ 4, 3) indices into its {len(v)} vertices")
    reach = float(np.linalg.norm(v, axis=1).max())
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(n, axis=1)
    ok = area > 1e-12 * reach * reach
    n = n[ok] / area[ok, None]
    d = np.einsum("ij,ij->i", n, tri[ok, 0])
    outside = v @ n.T - d
    worst = float(outside.max())
    if worst > 1e-6 * reach:
        k, p = np.unravel_index(int(outside.argmax()), outside.shape)
        raise ValueError(f"{name} is not convex: its vertex {k} lies {worst:.3g} outside the plane of one of its "
                         "faces (bodies that collide with each other are taken as convex: split it into convex "
                         "parts or bake it on its own)")
    key = np.round(np.c_[n, d / reach] * 1e6).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    normals, offsets = n[np.sort(first)], d[np.sort(first)]
    fn = np.zeros((len(f), 3))
    fn[ok] = n
    edges, beside, _ = edge_contact._edges_of(f)
    two = beside[:, 1] >= 0
    e_idx, n1, n2 = edges[two], fn[beside[two, 0]], fn[beside[two, 1]]
    sharp = np.einsum("ij,ij->i", n1, n2) < 1.0 - 1e-8
    width = (v @ normals.T - offsets).min(axis=0)
    shp = Shape(v, normals, offsets, e_idx[sharp], np.stack([n1[sharp], n2[sharp]], axis=1), reach,
                float(-width.max()), f)
    if max(len(shp.verts), len(shp.normals), len(shp.edges)) > MAX_FEATURES:
        raise ValueError(f"{name} has {len(shp.verts)} vertices, {len(shp.normals)} face planes and {len(shp.edges)} "
                         f"sharp edges: more than {MAX_FEATURES} of one kind is over the budget of bodies that "
                         "collide with each other (decimate its mesh)")
    return shp


@dataclass
class PairRun:
    """A run: the trajectory, every impact (body, time, point, normal, impulse, other body, GROUND or COLLIDER)
    and the deepest penetration per sample (a vertex inside another body or below the ground; ≤ 0: none)."""
    trajectory: Trajectory
    impacts: list = field(default_factory=list)
    penetration: np.ndarray = field(default_factory=lambda: np.zeros(0))


GROUND, COLLIDER = -1, -2
"""The other side of a row that is no body: the level ground, a collider triangle (both of infinite mass)."""
_NAMES = ("a", "b", "n", "pa", "pb", "gap", "e", "mu", "vel")


class _Rows:
    """The contact rows of one step: the two bodies (b = GROUND or COLLIDER: no body), normal (out of b), the points
    on a and b, the gap, restitution, friction and the velocity of b's point where b is a collider triangle (it
    enters the row's rate: the gap closes at n·(a's point's velocity − the triangle's))."""

    def __init__(self):
        for name in _NAMES:
            setattr(self, name, [])

    def add(self, a: "int | np.ndarray", b: int, n: np.ndarray, pa: np.ndarray, pb: np.ndarray, gap: np.ndarray,
            e: "float | np.ndarray", mu: "float | np.ndarray", vel: Optional[np.ndarray] = None) -> None:
        if len(gap):
            k = len(gap)
            self.a.append(np.broadcast_to(a, (k,)).astype(int))
            self.b.append(np.full(k, b))
            self.n.append(n)
            self.pa.append(pa)
            self.pb.append(pb)
            self.gap.append(gap)
            self.e.append(np.broadcast_to(e, (k,)).astype(np.float64))
            self.mu.append(np.broadcast_to(mu, (k,)).astype(np.float64))
            self.vel.append(np.zeros((k, 3)) if vel is None else vel)

    def done(self) -> bool:
        """Concatenate; False if there are no rows."""
        if not self.a:
            return False
        for name in _NAMES:
            setattr(self, name, np.concatenate(getattr(self, name)))
        return True


def _world(s: Shape, x: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A shape's world vertices, plane normals and offsets at pose (x, r)."""
    n = s.normals @ r.T
    return x + s.verts @ r.T, n, s.offsets + n @ x


def _vertex_rows(sa: Shape, sb: Shape, pa: np.ndarray, nb: np.ndarray, db: np.ndarray, reach: float,
                 towards: np.ndarray) -> tuple[np.ndarray, ...]:
    """Rows of a's world vertices pa over b's faces (b's world planes nb, db) within `reach` (of the face's plane and
    of the region over it: a corner just past an edge may move over the face within the step): normals, points,
    gaps. A vertex on several planes at once (within TIE of its size: a corner on a corner) takes the plane that faces
    a's centre most (`towards`: from b's centre to a's)."""
    dist = pa @ nb.T - db
    top = dist.max(axis=1)
    tie = TIE * max(sa.reach, sb.reach)
    second = np.partition(dist, -2, axis=1)[:, -2] if dist.shape[1] > 1 else np.full(len(dist), -np.inf)
    near = (top < reach) & (top > -0.25 * sb.thickness) & (second <= reach)
    if not near.any():
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    p, dist, top = pa[near], dist[near], top[near]
    k = np.where(dist >= (top - tie)[:, None], nb @ towards, -np.inf).argmax(axis=1)
    return nb[k], p, dist[np.arange(len(p)), k]


def _closest_params(u: np.ndarray, w: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The parameters s, t of the closest points p0 + s·u and q0 + t·w of two edges' lines (r = p0 − q0; any
    leading axes broadcast), and where they lie inside both edges (ENDS from either end) on edges not parallel."""
    aa, cc = (u * u).sum(-1), (w * w).sum(-1)
    bb, dd, ee = (u * w).sum(-1), (u * r).sum(-1), (w * r).sum(-1)
    den = aa * cc - bb * bb
    ok = den > PARALLEL * PARALLEL * aa * cc
    den = np.where(ok, den, 1.0)
    s = (bb * ee - cc * dd) / den
    t = (aa * ee - bb * dd) / den
    return s, t, ok & (s > ENDS) & (s < 1 - ENDS) & (t > ENDS) & (t < 1 - ENDS)


def _edge_rows(sa: Shape, sb: Shape, pa: np.ndarray, pb: np.ndarray, ra: np.ndarray, rb: np.ndarray,
               reach: float) -> tuple[np.ndarray, ...]:
    """Rows of a's sharp edges against b's (world vertices pa, pb, rotations ra, rb) within `reach`: normals (out
    of b), the closest points on a and on b, gaps."""
    empty = np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    if not (len(sa.edges) and len(sb.edges)):
        return empty
    a0, a1 = pa[sa.edges[:, 0]], pa[sa.edges[:, 1]]
    b0, b1 = pb[sb.edges[:, 0]], pb[sb.edges[:, 1]]
    s, t, ok = _closest_params((a1 - a0)[:, None], (b1 - b0)[None], a0[:, None] - b0[None])
    i, j = np.nonzero(ok)
    if not len(i):
        return empty
    qa = a0[i] + s[i, j, None] * (a1 - a0)[i]
    qb = b0[j] + t[i, j, None] * (b1 - b0)[j]
    n = np.cross((a1 - a0)[i], (b1 - b0)[j])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    na, nb = sa.edge_normals[i] @ ra.T, sb.edge_normals[j] @ rb.T
    n *= np.where(np.einsum("ij,ij->i", n, nb.sum(axis=1)) < 0, -1.0, 1.0)[:, None]
    cos_a, cos_b = np.einsum("ij,ij->i", na[:, 0], na[:, 1]), np.einsum("ij,ij->i", nb[:, 0], nb[:, 1])
    rows = np.arange(len(n))

    def inside(n: np.ndarray, nn: np.ndarray, cos: np.ndarray) -> np.ndarray:
        return (np.einsum("ij,ikj->ik", n, nn) >= cos[:, None] - CONE).all(axis=1)

    # an edge lying across a face's edge (the line normal tilted past that face): the face's normal
    out = ~inside(n, nb, cos_b)
    n[out] = nb[rows[out], np.einsum("ij,ikj->ik", n, nb)[out].argmax(axis=1)]
    out = ~inside(-n, na, cos_a)
    n[out] = -na[rows[out], np.einsum("ij,ikj->ik", -n, na)[out].argmax(axis=1)]
    cone = inside(n, nb, cos_b) & inside(-n, na, cos_a)
    gap = np.einsum("ij,ij->i", n, qa - qb)
    keep = cone & (gap < reach) & (gap > -0.25 * min(sa.thickness, sb.thickness))
    return n[keep], qa[keep], qb[keep], gap[keep]


class _Colliders:
    """The colliders' triangles per step (S, T, 3, 3), S = 1 static, and their features against the bodies': each
    body's vertices against the triangles (the side its centre is on at the step's start is the outside), its sharp
    edges against the triangles' sharp edges and the triangles' sharp vertices against its faces
    (`edge_contact`'s pairs on the triangles' broadphase). A feature behind a triangle by more than a quarter of the
    body's thickness is past the body's far side and no row."""

    def __init__(self, triangles: np.ndarray, shapes: Sequence[Shape], steps: int):
        tris = np.asarray(triangles, dtype=np.float64)
        if tris.ndim == 3:
            tris = tris[None]
        if tris.ndim != 4 or tris.shape[2:] != (3, 3) or len(tris) not in (1, steps + 1) or tris.shape[1] < 1 \
                or not np.isfinite(tris).all():
            raise ValueError(f"triangles must be finite (T, 3, 3) or ({steps + 1}, T, 3, 3) per step, got shape "
                             f"{tris.shape}")
        self.surf = Surfaces(None, tris)
        self.cf = edge_contact.collider_features(tris[0])
        self.sides = edge_contact.collider_edge_sides(tris[0])
        """Per collider sharp edge its two triangles and their corners opposite it (the collider's side of it)."""
        self.edge_of = {tuple(k): e for e, k in enumerate(self.cf.edge_ref.tolist())}
        k = max(len(s.verts) for s in shapes)
        local = np.stack([s.verts[np.minimum(np.arange(k), len(s.verts) - 1)] for s in shapes])
        self.local = local
        """Each body's vertices (B, K, 3) in its principal frame, padded by repeating its last one."""
        self.bf = edge_contact.body_features(local, [s.faces for s in shapes])
        self.ids = np.arange(len(shapes))
        self.deep = 0.25 * np.array([s.thickness for s in shapes])
        self.reach = np.array([s.reach for s in shapes])

    def at(self, i: int) -> np.ndarray:
        """The triangles (T, 3, 3) at the start of step i."""
        return self.surf.triangles[min(i, len(self.surf.triangles) - 1)]

    def motion(self, i: int, h: float) -> tuple[np.ndarray, float]:
        """Each triangle's velocity (T, 3) over step i (its centroid's) and the largest corner speed."""
        last = max(len(self.surf.triangles) - 2, 0)
        return self.surf.velocity(min(i, last), h), self.surf.speed(min(i, last), h)

    def rows(self, rows: _Rows, world: list, x: np.ndarray, r: np.ndarray, travel: np.ndarray, i: int, h: float,
             e: np.ndarray, mu: np.ndarray) -> None:
        """Add step i's rows (b = COLLIDER) to `rows`: every feature pair within the bodies' `travel` (B,) and
        the triangles' own motion over the step of touching."""
        tris = self.at(i)
        vel, speed = self.motion(i, h)
        pad = travel + speed * h
        grid = self.surf.grid(min(i, max(len(self.surf.triangles) - 2, 0)))
        p = np.concatenate([w[0] for w in world])
        owner = np.concatenate([np.full(len(w[0]), b) for b, w in enumerate(world)])
        pv, pt = grid.pairs(p - pad[owner, None], p + pad[owner, None])
        if len(pv):
            t = tris[pt]
            d, n, _ = tri_distances(p[pv], t, self._sides(p[pv], x[owner[pv]], t, owner[pv]))
            ob = owner[pv]
            keep = (d < pad[ob]) & (d > -self.deep[ob])
            ob, k = ob[keep], pv[keep]
            rows.add(ob, COLLIDER, n[keep], p[k], p[k], d[keep], e[ob], mu[ob], vel[pt[keep]])
        v = x[:, None, :] + np.einsum("bij,bkj->bki", r, self.local)
        pb, pt = grid.pairs(v.min(axis=1) - pad[:, None], v.max(axis=1) + pad[:, None])
        if not len(pb):
            return
        cp = edge_contact.pairs(self.bf, self.cf, self.ids, v, v, tris[None], pb, pt, pad, pad)
        if len(cp.eb):
            n, pa, pb, d = self._edges(v, tris, cp)
            keep = np.isfinite(d) & (d < pad[cp.eb]) & (d >= -self.deep[cp.eb])
            b = cp.eb[keep]
            rows.add(b, COLLIDER, n[keep], pa[keep], pb[keep], d[keep], e[b], mu[b], vel[cp.et[keep]])
        if len(cp.fb):
            d, _, _, n, q = edge_contact.face_distances(self.bf, self.ids, v, tris[None], cp)
            keep = np.isfinite(d) & (d < pad[cp.fb]) & (d >= -self.deep[cp.fb])
            b = cp.fb[keep]
            rows.add(b, COLLIDER, n[keep], q[keep] + d[keep, None] * n[keep], q[keep], d[keep], e[b], mu[b],
                     vel[cp.ft[keep]])

    def _edges(self, v: np.ndarray, tris: np.ndarray, cp) -> tuple[np.ndarray, ...]:
        """Per edge pair (the body's sharp edge, the collider's): the normal into the body, the closest points on
        the body's edge and the collider's, the gap (+inf where the closest points of the lines are not inside both
        segments or the edges are parallel). The lines' common normal, turned into the body; where it lies past the
        body edge's cone (the collider's edge lies across a face of the body, the body tilted over it), that face's
        normal, as `_edge_rows` does between bodies."""
        ev = self.bf.edges[cp.eb, cp.es]
        b = cp.eb
        p0, p1 = v[b, ev[:, 0]], v[b, ev[:, 1]]
        q0, q1 = tris[cp.et, cp.ea], tris[cp.et, cp.ec]
        u, w = p1 - p0, q1 - q0
        aa, cc = np.einsum("ij,ij->i", u, u), np.einsum("ij,ij->i", w, w)
        s, t, ok = _closest_params(u, w, p0 - q0)
        pa, pb = p0 + s[:, None] * u, q0 + t[:, None] * w
        n = np.cross(u, w)
        n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
        # the two faces beside the body's edge: directions away from it along them, and their outward normals
        side = [v[b, ev[:, k]] - p0 for k in (2, 3)]
        side = [f - (np.einsum("ij,ij->i", f, u) / aa)[:, None] * u for f in side]
        side = [f / np.maximum(np.linalg.norm(f, axis=1), 1e-300)[:, None] for f in side]
        out = []
        for f, other in ((side[0], side[1]), (side[1], side[0])):
            m = np.cross(u, f)
            m /= np.maximum(np.linalg.norm(m, axis=1), 1e-300)[:, None]
            out.append(m * np.where(np.einsum("ij,ij->i", m, other) > 0, -1.0, 1.0)[:, None])
        out = np.stack(out, axis=1)
        n *= np.where(np.einsum("ij,ij->i", n, side[0] + side[1]) < 0, -1.0, 1.0)[:, None]
        past = (np.einsum("ij,ij->i", n, side[0]) < -CONE) | (np.einsum("ij,ij->i", n, side[1]) < -CONE)
        k = np.einsum("ij,ikj->ik", -n, out).argmax(axis=1)
        n = np.where(past[:, None], -out[np.arange(len(n)), k], n)
        # the collider's triangles beside its edge must lie behind the plane through the edge across n (else one of
        # its faces meets the body's edge first: the body's vertices' rows hold that)
        sides = self.sides[[self.edge_of[k] for k in zip(cp.et.tolist(), cp.ea.tolist(), cp.ec.tolist())]]
        for k in (0, 1):
            g = tris[sides[:, k, 0], sides[:, k, 1]] - q0
            g = g - (np.einsum("ij,ij->i", g, w) / cc)[:, None] * w
            g /= np.maximum(np.linalg.norm(g, axis=1), 1e-300)[:, None]
            ok &= np.einsum("ij,ij->i", n, g) <= CONE
        gap = np.where(ok, np.einsum("ij,ij->i", n, pa - pb), np.inf)
        return n, pa, pb, gap

    def _sides(self, p: np.ndarray, centre: np.ndarray, t: np.ndarray, owner: np.ndarray) -> np.ndarray:
        """The outside (±1) of each (vertex p, triangle t) pair: the side the vertex's body centre is on, unless
        the vertex lies behind the triangle's plane by that side by more than `SIDE` of its body's reach (a body
        across a ridge, its centre beyond the plane of one slope while its vertex is over that slope): then the
        vertex's own side (vertices never end a step that far behind a triangle)."""
        face = edge_contact._unit_normals(t)
        side = np.sign(np.einsum("ij,ij->i", centre - t[:, 0], face))
        side = np.where(side == 0, 1.0, side)
        own = np.einsum("ij,ij->i", p - t[:, 0], face)
        return np.where(side * own < -SIDE * self.reach[owner], -side, side)

    def deepest(self, world: list, x: np.ndarray, i: int) -> float:
        """How deep the deepest body vertex is behind a triangle at the start of step i (within a quarter of its
        body's thickness; the outside is the side its centre is on; 0: none)."""
        tris = self.at(i)
        grid = self.surf.grid(min(i, max(len(self.surf.triangles) - 2, 0)))
        p = np.concatenate([w[0] for w in world])
        owner = np.concatenate([np.full(len(w[0]), b) for b, w in enumerate(world)])
        pv, pt = grid.pairs(p, p)
        if not len(pv):
            return 0.0
        t = tris[pt]
        d, _, _ = tri_distances(p[pv], t, self._sides(p[pv], x[owner[pv]], t, owner[pv]))
        d = d[d > -self.deep[owner[pv]]]
        return float(max(-d.min(initial=0.0), 0.0))


def simulate(mass: np.ndarray, moments: np.ndarray, shapes: Sequence[Shape], centres: np.ndarray,
             velocities: np.ndarray, quats: np.ndarray, omega: np.ndarray, h: float, steps: int,
             gravity: Sequence[float] = (0.0, 0.0, -9.81), ground: Optional[float] = None,
             restitution: "float | Sequence[float]" = 0.5, friction: "float | Sequence[float]" = 0.5,
             rest_speed: Optional[float] = None, t0: float = 0.0,
             step: Callable[[int], None] = lambda done: None, triangles: Optional[np.ndarray] = None) -> PairRun:
    """Integrate B free bodies (principal moments, `shapes` from `shape`, quats principal frame → world, omega the
    world angular velocity) for `steps` steps of h under gravity, colliding with each other, with `ground` a level
    ground at that height and with `triangles` the colliders' triangles ((T, 3, 3) static, or (steps + 1, T, 3, 3)
    at the step ends, moving linearly between them; two-sided, of infinite mass): each step gravity's kick, the
    contacts' impulses, the free flight (the exact-axis rotation splitting of order 4)."""
    mass, moments = _bodies(mass, moments)
    nb = len(mass)
    if nb > MAX_BODIES:
        raise ValueError(f"{nb} bodies collide with each other in one group: at most {MAX_BODIES} can be solved "
                         "together (bake fewer, or move them apart)")
    if len(shapes) != nb:
        raise ValueError(f"shapes must list the {nb} bodies' shapes, got {len(shapes)}")
    x, v, q, w = _state(nb, centres, velocities, quats, omega)
    g, steps = check_run(nb, gravity, h, steps)
    if ground is not None and not math.isfinite(float(ground)):
        raise ValueError(f"the ground height must be finite, got {ground!r}")
    e, mu = collide.contact_settings(nb, restitution, friction)
    norm = np.linalg.norm(q, axis=1, keepdims=True)
    if (norm < 1e-12).any():
        raise ValueError("zero quaternion: it describes no rotation")
    q = q / norm
    coll = _Colliders(triangles, shapes, steps) if triangles is not None else None
    m = np.einsum("bji,bj->bi", _matrix(q), w) * moments
    slow = rest_speed if rest_speed is not None else 2.0 * float(np.linalg.norm(g)) * h + 1e-9
    reach = np.array([s.reach for s in shapes])
    out = Trajectory(t0 + h * np.arange(steps + 1), np.empty((steps + 1, nb, 3)), np.empty((steps + 1, nb, 3)),
                     np.empty((steps + 1, nb, 4)), np.empty((steps + 1, nb, 3)), np.empty((steps + 1, nb, 3)))
    run = PairRun(out, [], np.zeros(steps + 1))

    def record(i: int) -> None:
        r = _matrix(q)
        out.centres[i], out.velocities[i], out.quats[i] = x, v, q
        out.omega[i] = np.einsum("bij,bj->bi", r, m / moments)
        out.momentum[i] = np.einsum("bij,bj->bi", r, m)
        run.penetration[i] = _deepest(shapes, x, r, ground, coll, i)

    record(0)
    if run.penetration[0] > 1e-6 * (1.0 + float(reach.max())):
        raise ValueError(f"two bodies (or a body and the ground or a collider) start {run.penetration[0]:.3g} "
                         "inside each other: move them apart")
    for i in range(steps):
        v += g * h
        r = _matrix(q)
        inv_i = np.einsum("bij,bj,bkj->bik", r, 1.0 / moments, r)
        wv = np.einsum("bij,bj->bi", r, m / moments)
        rows = _rows(shapes, x, r, v, wv, ground, e, mu, h, float(np.linalg.norm(g)), coll, i)
        if rows is not None:
            du = _solve(rows, mass, inv_i, x, v, wv, h, slow)
            if du is not None:
                dv, dl, hits = du
                v += dv
                m += np.einsum("bji,bj->bi", r, dl)
                _impacts(run.impacts, rows, hits, t0 + i * h)
        x += v * h
        q, m = free_rotation(q, m, moments, h)
        if not (np.isfinite(x).all() and np.isfinite(q).all()):
            raise ValueError(f"the contact run of free bodies diverged at t = {t0 + (i + 1) * h:.6g} s")
        record(i + 1)
        step(i + 1)
    return run


def _rows(shapes: Sequence[Shape], x: np.ndarray, r: np.ndarray, v: np.ndarray, wv: np.ndarray,
          ground: Optional[float], e: np.ndarray, mu: np.ndarray, h: float, g: float,
          coll: Optional[_Colliders] = None, i: int = 0) -> Optional[_Rows]:
    """Every contact row of step i: what each body can travel in it (twice its speed, spin and gravity over h)
    decides which features are near enough."""
    nb = len(shapes)
    reach = np.array([s.reach for s in shapes])
    travel = 2.0 * ((np.linalg.norm(v, axis=1) + np.linalg.norm(wv, axis=1) * reach) * h + g * h * h) \
        + 1e-9 * (1.0 + reach)
    world = [_world(s, x[b], r[b]) for b, s in enumerate(shapes)]
    rows = _Rows()
    if ground is not None:
        for b in range(nb):
            z = world[b][0][:, 2] - ground
            near = z < travel[b]
            k = int(near.sum())
            rows.add(b, GROUND, np.tile([0.0, 0.0, 1.0], (k, 1)), world[b][0][near], world[b][0][near], z[near],
                     e[b], mu[b])
    if coll is not None:
        coll.rows(rows, world, x, r, travel, i, h, e, mu)
    for a in range(nb):
        for b in range(a + 1, nb):
            pad = travel[a] + travel[b]
            if np.linalg.norm(x[a] - x[b]) > reach[a] + reach[b] + pad:
                continue
            ep, mp = 0.5 * (e[a] + e[b]), 0.5 * (mu[a] + mu[b])
            for one, two in ((a, b), (b, a)):
                n, p, gap = _vertex_rows(shapes[one], shapes[two], world[one][0], world[two][1], world[two][2], pad,
                                         x[one] - x[two])
                rows.add(one, two, n, p, p, gap, ep, mp)
            n, pa, pb, gap = _edge_rows(shapes[a], shapes[b], world[a][0], world[b][0], r[a], r[b], pad)
            rows.add(a, b, n, pa, pb, gap, ep, mp)
    return rows if rows.done() else None


def _jacobian(rows: _Rows, dirs: np.ndarray, x: np.ndarray, nb: int) -> np.ndarray:
    """Rows (N, 6B) of the rate of each row's gap along `dirs` (N, 3): a's point minus b's point."""
    n = len(rows.a)
    jac = np.zeros((n, nb, 2, 3))
    k = np.arange(n)
    jac[k, rows.a, 0] = dirs
    jac[k, rows.a, 1] = np.cross(rows.pa - x[rows.a], dirs)
    on = rows.b >= 0
    jac[k[on], rows.b[on], 0] -= dirs[on]
    jac[k[on], rows.b[on], 1] -= np.cross(rows.pb[on] - x[rows.b[on]], dirs[on])
    return jac.reshape(n, 6 * nb)


def _solve(rows: _Rows, mass: np.ndarray, inv_i: np.ndarray, x: np.ndarray, v: np.ndarray, wv: np.ndarray, h: float,
           slow: float) -> Optional[tuple]:
    """The rows' impulses: normal (pushing, speculative targets, restitution at hits), Coulomb friction, normal
    again; the velocity change (B, 3), the world angular momentum change (B, 3) and the hits' (row, (impulse,
    True)) list; None if nothing pushes."""
    nb = len(mass)
    wmat = np.zeros((nb, 2, 3, nb, 2, 3))
    for b in range(nb):
        wmat[b, 0, :, b, 0, :] = np.eye(3) / mass[b]
        wmat[b, 1, :, b, 1, :] = inv_i[b]
    wmat = wmat.reshape(6 * nb, 6 * nb)
    u = np.concatenate([v, wv], axis=1).reshape(-1)
    jn = _jacobian(rows, rows.n, x, nb)
    moving = np.einsum("ij,ij->i", rows.n, rows.vel)       # a collider triangle's own rate along the normal
    rate = jn @ u - moving
    hit = (rate < -slow) & (rows.gap + rate * h < 0.0)
    pair = np.minimum(rows.a, rows.b) * (nb + 1) + np.maximum(rows.a, rows.b)
    hit = (rate < -slow) & np.isin(pair, pair[hit])   # a pair that hits bounces on all its arriving rows at once
    want = np.where(hit & (rows.e > 0.0), -rows.e * rate, -rows.gap / h)
    a = jn @ wmat @ jn.T
    free = float(np.diag(a).max())
    lam = _pushes(a, -rate, -want, free)
    total = -jn.T @ lam
    pushing = np.flatnonzero(lam < 0.0)
    if not len(pushing):
        return None
    fr = [k for k in pushing if rows.mu[k] > 0.0]
    if fr:
        fr = np.array(fr)
        n = rows.n[fr]
        helper = np.where((np.abs(n[:, 0]) < 0.9)[:, None], [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        t1 = np.cross(n, helper)
        t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
        t2 = np.cross(n, t1)
        sub = _Rows()
        sub.a, sub.b, sub.pa, sub.pb = (np.repeat(getattr(rows, k)[fr], 2, axis=0) for k in ("a", "b", "pa", "pb"))
        dirs = np.stack([t1, t2], axis=1).reshape(-1, 3)
        jt = _jacobian(sub, dirs, x, nb)
        ut = jt @ (u + wmat @ total) - np.einsum("ij,ij->i", dirs, np.repeat(rows.vel[fr], 2, axis=0))
        at = jt @ wmat @ jt.T
        lt = pgs(at, ut, np.zeros(len(ut)), rows.mu[fr] * -lam[fr], sweeps=FRICTION_SWEEPS,
                 scale=float(np.diag(at).max()))
        total = total + jt.T @ lt
        lam2 = _pushes(a, -(jn @ (u + wmat @ total) - moving), -want, free)
        total = total - jn.T @ lam2
        lam = lam + lam2
    du = (wmat @ total).reshape(nb, 2, 3)
    return du[:, 0], total.reshape(nb, 2, 3)[:, 1], np.where(hit, -lam, 0.0)


def _pushes(a: np.ndarray, rate: np.ndarray, target: np.ndarray, free: float) -> np.ndarray:
    """The pushing impulses (≤ 0) of one-sided rows in `pgs`'s convention, exact: from a few Gauss-Seidel sweeps'
    active set, the least-norm impulses of the rows that push (spread evenly over redundant rows, as `even`), a row
    that would pull dropped, a row left crossing its target added, until every row is within 1e-12 of what it asks
    (a stack of boxes needs more sweeps than Gauss-Seidel affords); Gauss-Seidel's impulses if that does not settle."""
    lam = pgs(a, rate, target, sweeps=30, scale=free)
    tol = 1e-12 * (1.0 + float(np.abs(rate).max(initial=0.0)) + float(np.abs(target).max(initial=0.0)))
    on = lam < 0.0
    for _ in range(2 * len(rate) + 2):
        x = np.linalg.lstsq(a[np.ix_(on, on)], (target - rate)[on], rcond=1e-12)[0] if on.any() else np.zeros(0)
        if (x > tol / free).any():
            on[np.flatnonzero(on)[int(x.argmax())]] = False
            continue
        out = np.zeros_like(lam)
        out[on] = np.minimum(x, 0.0)
        miss = rate + a @ out - target
        cross = np.where(on, 0.0, miss)
        if cross.max(initial=0.0) <= tol and np.abs(miss[on]).max(initial=0.0) <= 1e3 * tol:
            return out
        if cross.max(initial=0.0) <= tol:
            break
        on[int(cross.argmax())] = True
    return even(a, rate, target, pgs(a, rate, target, scale=free))


def _impacts(impacts: list, rows: _Rows, push: np.ndarray, t: float) -> None:
    """Append the step's hits: per pair of bodies that hit (rows with a push), one impact for each body naming the
    other (GROUND, COLLIDER: none), at the mean point and normal (toward the body) and with the total normal
    impulse."""
    on = np.flatnonzero(push > 0.0)
    for a, b in sorted({(int(rows.a[k]), int(rows.b[k])) for k in on}):
        k = on[(rows.a[on] == a) & (rows.b[on] == b)]
        point, normal, total = rows.pa[k].mean(axis=0), rows.n[k].mean(axis=0), float(push[k].sum())
        impacts.append((a, t, point, normal, total, b))
        if b >= 0:
            impacts.append((b, t, point, -normal, total, a))


def _deepest(shapes: Sequence[Shape], x: np.ndarray, r: np.ndarray, ground: Optional[float],
             coll: Optional[_Colliders] = None, i: int = 0) -> float:
    """The deepest vertex of any body inside another (by the other's face planes), below the ground or behind a
    collider triangle at step end i (≤ 0: none)."""
    world = [_world(s, x[b], r[b]) for b, s in enumerate(shapes)]
    deep = 0.0
    if ground is not None:
        deep = max(deep, max(float(ground - w[0][:, 2].min()) for w in world))
    if coll is not None:
        deep = max(deep, coll.deepest(world, x, i))
    for a in range(len(shapes)):
        for b in range(len(shapes)):
            if a == b or np.linalg.norm(x[a] - x[b]) > shapes[a].reach + shapes[b].reach:
                continue
            dist = (world[a][0] @ world[b][1].T - world[b][2]).max(axis=1)
            deep = max(deep, float(-dist.min()))
    return deep


def meeting(centres: np.ndarray, reach: np.ndarray, together: Sequence[Sequence[int]] = ()) -> list[list[int]]:
    """The groups of bodies that can meet: bodies whose bounding spheres (radius `reach` (B,) about the centres
    (S, B, 3) of a run sampled per step) come within the distance their centres move between two samples, joined
    with the groups `together` (already solved together); each group (two bodies or more) sorted, the groups by
    their first body."""
    c = np.asarray(centres, dtype=np.float64)
    nb = c.shape[1]
    parent = list(range(nb))

    def root(k: int) -> int:
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    for group in together:
        for k in group[1:]:
            parent[root(k)] = root(group[0])
    step = np.linalg.norm(np.diff(c, axis=0), axis=2).max(axis=0) if len(c) > 1 else np.zeros(nb)
    for a in range(nb - 1):
        gap = np.linalg.norm(c[:, a + 1:] - c[:, a, None], axis=2).min(axis=0) - reach[a] - reach[a + 1:]
        for b in np.flatnonzero(gap <= step[a] + step[a + 1:] + 1e-6 * (reach[a] + reach[a + 1:])) + a + 1:
            parent[root(int(b))] = root(a)
    groups: dict = {}
    for k in range(nb):
        groups.setdefault(root(k), []).append(k)
    return sorted((g for g in groups.values() if len(g) > 1), key=lambda g: g[0])
