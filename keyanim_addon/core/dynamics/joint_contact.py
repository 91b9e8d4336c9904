"""Contacts of jointed rigid bodies (course sections 6 and 8) with a level ground and triangles (static or moving),
as one-sided constraint rows of `joints` beside its hinge and slider limits.

Each body vertex near a surface is a row g = −(signed distance to the nearest surface) ≤ 0, its Jacobian the
surface normal at the vertex (linear) and arm × normal (angular). `joints` treats these rows as it treats its limits:
a step whose drift would put a vertex behind a surface is cut at the crossing (Illinois on the distance), the
distance held as an equality row of that drift, so no vertex ends a step behind a surface by more than the joints'
tolerance; a vertex the motion presses is held while its impulse pushes. The velocity stages solve the rows
together with the joints: the joints are eliminated by their Schur complement (the inverse mass the joints leave,
W − W·Jᵀ(J·W·Jᵀ)⁺·J·W), and projected Gauss-Seidel finds the contact impulses (pushing only, Newton restitution
of the body at a hit above the resting speed, 0 below it) to 1e-12 of the rates, the pushing impulses spread
evenly over redundant rows (least norm: the vertices of one face on a floor share its load whatever their order);
Coulomb friction follows with the normal rates and the joints held, within μ times each contact's normal impulse
over the step (the held rows' reaction to the friction counted), and a vertex that does not slide is pinned along
the surface in the drift while its impulse stays within μ of its normal one (static friction, no creep).

The rows of a step are the vertices that can reach a surface within it (their start distance within twice the
distance their body's speed, spin and gravity can carry them, plus the triangles' own motion); a step that still
ends with another vertex behind a surface is redone with that vertex among the rows.

Links collide with each other when their triangles are given (`faces`, per body in its principal frame): the
vertices of a body a against the triangles of a body b for every pair `links` (the bodies that are not each other's
joint partner), found by brute force among a's vertices within b's bounding sphere, each such row's Jacobian
carrying b's columns too (b's point under the vertex moves with b); its outside is the side a's centre is on at the
step's start, and a vertex counts as behind b's triangle only within a quarter of the thinnest link's thickness
(deeper, it is past the link's far side). Such a contact has Coulomb friction but no static pin (a pin holds a
world point).

With `faces` the bodies also collide by edges and faces (`edge_contact`'s features, as free bodies do): each sharp
edge of a body against each sharp edge of the colliders' triangles (an edge across a ridge), each sharp vertex of
the colliders against each face of a body (a spike under a face), and each sharp edge of a link against each sharp
edge of another link (two links crossing edge to edge). Each pair is one more one-sided row of the same kind: g = −
its signed distance (along the common normal of the two edges, turned into the body and counted while it lies in
both edges' cones and the closest points inside both segments; the vertex's height over the face while it is over
it), its Jacobian the normal and arm × normal at the contact point on the body (the other link's columns with the
opposite sign), taken into the same cut at the crossing, pressed rows, projected Gauss-Seidel and friction. Where
the pair does not count, or is behind by more than the quarter thickness (a far edge or face of the body), the row
holds the features' unsigned distance instead (the segments', the vertex's to the triangle), continuous where a
pressed contact slides off its feature's end and never behind. The pairs of a step are found like the vertices
(`edge_contact.pairs` on the colliders' broadphase with the body's travel over the step; every sharp edge of a
link against every sharp edge of another within reach of their bounding spheres).

Assumptions, as `rigid_contact`: without `faces` contacts are at the bodies' vertices only (an edge of a body on an
edge of a collider, or a collider's vertex on a body's face, is not detected); a vertex exactly on an edge of
another link, as the corners of equally wide links are, sees the distance jump between the faces and may stall the
step; the bodies' faces are closed meshes (their winding is turned outward by their volume); colliders' flat edges
and vertices (within `edge_contact.FLAT` of coplanar) and parallel edges are left to the vertex rows; a keyed
collider's features are those of its first sample; triangles are two-sided (the outside of a triangle is the side
the body's centre is on at the step's start), kinematic parents do not collide.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from . import edge_contact
from .rigid_contact import Surfaces, tri_distances


def check_hull(hull: Sequence[np.ndarray], bodies: int) -> list[np.ndarray]:
    """Each body's contact vertices as a finite (K, 3) array (principal frame about the centre); ValueError
    otherwise."""
    if len(hull) != bodies:
        raise ValueError(f"hull must list the contact vertices of each of the {bodies} bodies, got {len(hull)}")
    out = []
    for b, h in enumerate(hull):
        h = np.asarray(h, dtype=np.float64)
        if h.ndim != 2 or h.shape[1] != 3 or len(h) < 1 or not np.isfinite(h).all():
            raise ValueError(f"the hull of body {b} must be finite (K, 3) vertices, got shape {h.shape}")
        out.append(np.unique(h, axis=0))
    return out


class _Features:
    """The contact rows beyond the vertices (`edge_contact`'s features, with the bodies' `faces`): sharp edges of a
    body against the colliders' sharp edges, the colliders' sharp vertices against a body's faces, and sharp edges
    of two links (not each other's joint partners) against each other. Each row's distance is the signed one of its
    pair where the pair counts and is not behind by more than `deep` (the far side of a body), else the
    features' unsigned distance (the segments', or the vertex's to the triangle), so that it stays continuous
    where a pressed contact slides off its feature's end."""

    def __init__(self, faces: Sequence[np.ndarray], triangles: Optional[np.ndarray],
                 links: Sequence[tuple[int, int]]):
        verts, index = [], []
        for f in faces:
            u, inv = np.unique(f.reshape(-1, 3), axis=0, return_inverse=True)
            verts.append(u)
            index.append(inv.reshape(-1, 3))
        self.local = np.zeros((len(faces), max(len(u) for u in verts), 3))
        """Each body's mesh vertices (B, K, 3) in its principal frame, padded by repeating its first one."""
        for b, u in enumerate(verts):
            self.local[b] = u[np.minimum(np.arange(self.local.shape[1]), len(u) - 1)]
        self.bf = edge_contact.body_features(self.local, index)
        self.cf = None if triangles is None else edge_contact.collider_features(np.asarray(triangles)[0])
        self.links = sorted({(min(a, b), max(a, b)) for a, b in links})
        self.ids = np.arange(len(faces))
        self.reach = np.linalg.norm(self.local, axis=2).max(axis=1)
        self._memo: tuple = (None, None, None, None)
        """The last `rows` (and `behind`) asked: the rows, the pose's key, the answer (the same pose is asked
        several times a step: the contact rows, their tangents, the pins)."""
        self._memo_behind: tuple = (None, None)
        self.clear()

    def clear(self) -> None:
        """No rows."""
        self.cp = edge_contact.empty_pairs()
        self.le = tuple(np.zeros(0, int) for _ in range(4))
        """The link edge pairs: (body a, a's edge slot, body b, b's edge slot)."""

    @property
    def count(self) -> int:
        return len(self.cp.eb) + len(self.cp.fb) + len(self.le[0])

    def world(self, x: np.ndarray, r: np.ndarray) -> np.ndarray:
        """The bodies' mesh vertices (B, K, 3) at the pose."""
        return x[:, None, :] + np.einsum("bij,bkj->bki", r, self.local)

    def keys(self) -> list:
        """A key per row, in row order (collider edges, collider vertices, link edges)."""
        c = self.cp
        return [("e",) + k for k in zip(*(a.tolist() for a in (c.eb, c.es, c.et, c.ea, c.ec)))] + \
            [("f",) + k for k in zip(*(a.tolist() for a in (c.fb, c.fs, c.ft, c.fc)))] + \
            [("l",) + k for k in zip(*(a.tolist() for a in self.le))]

    def candidates(self, x: np.ndarray, r: np.ndarray, tris: Optional[np.ndarray], grid, pad: np.ndarray,
                   deep: float, extra: Sequence[tuple] = ()) -> None:
        """The rows (in place) of the feature pairs within `pad` (per body) of touching at the pose, from the
        colliders' broadphase `grid` and each link pair's spheres, and the pairs keyed in `extra`."""
        v = self.world(x, r)
        cp = edge_contact.empty_pairs()
        if self.cf is not None and tris is not None:
            lo, hi = v.min(axis=1) - pad[:, None], v.max(axis=1) + pad[:, None]
            pb, pt = grid.pairs(lo, hi)
            cp = edge_contact.pairs(self.bf, self.cf, self.ids, v, v, tris[None], pb, pt, pad, pad)
        le = [[], [], [], []]
        ok = self.bf.edge_ok
        for a, b in self.links:
            if np.linalg.norm(x[a] - x[b]) > self.reach[a] + self.reach[b] + pad[a] + pad[b]:
                continue
            sa, sb = np.nonzero(ok[a][:, None] & ok[b][None, :])
            for lst, val in zip(le, (np.full(len(sa), a), sa, np.full(len(sa), b), sb)):
                lst.append(val)
        self.cp = cp
        self.le = tuple(np.concatenate(e).astype(int) if e else np.zeros(0, int) for e in le)
        if self.count:
            dist, _, _, _, _, _ = self._distances(v, tris, deep)
            limit = pad[np.concatenate([self.cp.eb, self.cp.fb, self.le[0]])]
            limit[len(limit) - len(self.le[0]):] += pad[self.le[2]]  # both links move
            self._keep(dist <= limit)
        if extra:
            self._add(extra)

    def _keep(self, keep: np.ndarray) -> None:
        ne, nf = len(self.cp.eb), len(self.cp.fb)
        self.cp = self.cp.edge_keep(keep[:ne]).face_keep(keep[ne:ne + nf])
        self.le = tuple(a[keep[ne + nf:]] for a in self.le)

    def _add(self, extra: Sequence[tuple]) -> None:
        """Add the pairs keyed in `extra` that are not rows yet."""
        have = set(self.keys())
        new = [k for k in extra if k not in have]
        c = self.cp
        cols = {"e": [c.eb, c.es, c.et, c.ea, c.ec], "f": [c.fb, c.fs, c.ft, c.fc], "l": list(self.le)}
        for kind in cols:
            rows = [k[1:] for k in new if k[0] == kind]
            if rows:
                cols[kind] = [np.r_[a, np.array(col, dtype=int)] for a, col in zip(cols[kind], zip(*rows))]
        self.cp = edge_contact.FeaturePairs(*cols["e"], *cols["f"])
        self.le = tuple(cols["l"])

    def _distances(self, v: np.ndarray, tris: Optional[np.ndarray], deep: float) -> tuple[np.ndarray, ...]:
        """Per row at the world vertices v: the row's distance (module docstring), the signed distance where the
        pair counts (else +inf), the unit normal into the body, the contact point on the body, the other link
        (−1: a collider) and the collider triangle (−3: a link)."""
        out = []
        cp = self.cp
        if len(cp.eb):
            d, _, seg, n, p = edge_contact.edge_distances(self.bf, self.ids, v, tris[None], cp)
            on = np.isfinite(d) & (d >= -deep)
            out.append((np.where(on, d, seg), np.where(on, d, np.inf), n, p, np.full(len(d), -1), cp.et))
        if len(cp.fb):
            d, _, _, n, q = edge_contact.face_distances(self.bf, self.ids, v, tris[None], cp)
            on = np.isfinite(d) & (d >= -deep)
            tri = v[cp.fb[:, None], self.bf.faces[cp.fb, cp.fs]]
            far, towards, _ = tri_distances(q, tri, np.ones(len(q)))
            n = np.where(np.isfinite(d)[:, None], n, -towards)  # beside the triangle: from its nearest point
            d_on = np.where(on, d, 0.0)
            out.append((np.where(on, d, np.abs(far)), np.where(on, d, np.inf), n, q + d_on[:, None] * n,
                        np.full(len(d), -1), cp.ft))
        a, sa, b, sb = self.le
        if len(a):
            d, _, seg, n, p = edge_contact.body_edge_distances(self.bf, a, sa, v[a], b, sb, v[b])
            on = np.isfinite(d) & (d >= -deep)
            out.append((np.where(on, d, seg), np.where(on, d, np.inf), n, p, b, np.full(len(d), -3)))
        if not out:
            z = np.zeros(0)
            return z, z, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, int), np.zeros(0, int)
        return tuple(np.concatenate(col) for col in zip(*out))

    def behind(self, x: np.ndarray, r: np.ndarray, tris: Optional[np.ndarray], grid, pad: np.ndarray,
               deep: float) -> tuple[np.ndarray, np.ndarray, list]:
        """The feature pairs within `pad` of touching at the pose (the rows left as they were): their bodies,
        signed distances where they count (+inf elsewhere) and keys."""
        key = (x.tobytes(), r.tobytes(), None if tris is None else tris.tobytes(), id(grid), pad.tobytes())
        if self._memo_behind[0] == key:
            return self._memo_behind[1]
        rows = self.cp, self.le
        self.candidates(x, r, tris, grid, pad, deep)
        _, signed, _, _, _, _ = self._distances(self.world(x, r), tris, deep)
        out = np.concatenate([self.cp.eb, self.cp.fb, self.le[0]]), signed, self.keys()
        self.cp, self.le = rows
        self._memo_behind = (key, out)
        return out

    def rows(self, x: np.ndarray, r: np.ndarray, tris: Optional[np.ndarray],
             deep: float) -> tuple[np.ndarray, ...]:
        """Per row at the pose: distance, unit normal into the body, contact point on it, its body, the other link
        (−1: none) and the collider triangle (−3: a link)."""
        key = (x.tobytes(), r.tobytes(), None if tris is None else tris.tobytes())
        cp, le, memo, out = self._memo
        if cp is self.cp and le is self.le and memo == key:
            return out
        dist, _, n, p, link, which = self._distances(self.world(x, r), tris, deep)
        out = dist, n, p, np.concatenate([self.cp.eb, self.cp.fb, self.le[0]]), link, which
        self._memo = (self.cp, self.le, key, out)
        return out


class ContactRows:
    """The contact rows of the current step: which vertices, their candidate triangles and outsides, and their
    values, Jacobians and rates at any pose within the step."""

    def __init__(self, hull: Sequence[np.ndarray], surfaces: Surfaces, restitution: np.ndarray,
                 friction: np.ndarray, h: float, gravity: np.ndarray,
                 faces: Optional[Sequence[np.ndarray]] = None, links: Sequence[tuple[int, int]] = ()):
        self.faces = faces
        """Each body's triangles (F, 3, 3) in its principal frame about the centre (the links' surfaces)."""
        self.links = list(links)
        """The (a, b) body pairs whose a's vertices collide with b's triangles (links not jointed to each other)."""
        self.lpairs = (np.zeros(0, int), np.zeros(0, int), np.zeros((0, 3, 3)))
        """This step's link candidates: (row, body of the triangle, that triangle in its body's frame)."""
        self.lside = np.zeros(0)
        self.face_reach = [float(np.linalg.norm(f.reshape(-1, 3), axis=1).max()) for f in faces] \
            if faces is not None else []
        self.deep = 0.25 * min((float(np.ptp(f.reshape(-1, 3), axis=0).min()) for f in faces), default=0.0) \
            if faces is not None else 0.0
        """How far behind a link triangle a vertex still counts as behind it (a quarter of the thinnest link):
        farther, it is past the link's other side, not inside it."""
        self.owner = np.concatenate([np.full(len(v), b) for b, v in enumerate(hull)])
        self.local = np.concatenate(hull)
        self.surf, self.e, self.mu, self.h = surfaces, restitution, friction, h
        self.g = float(np.linalg.norm(gravity))
        self.reach = np.array([float(np.linalg.norm(v, axis=1).max()) for v in hull])
        self.slow = 2.0 * self.g * h + 1e-9
        """Below this approach rate (length/s) a contact does not bounce (a resting contact)."""
        self.step = 0
        self.verts = np.zeros(0, int)
        self.pairs = (np.zeros(0, int), np.zeros(0, int))
        self.side = np.zeros(0)
        self.centres0: Optional[np.ndarray] = None
        self.feat = _Features(faces, surfaces.triangles, self.links) if faces is not None else None
        """The edge and face rows (with `faces`), after the vertex rows."""
        self.body = np.zeros(0, int)
        """The body of each row."""
        self.keys: set = set()
        """The rows' keys: vertex indices, and `_Features.keys` tuples."""

    @property
    def count(self) -> int:
        return len(self.verts) + (self.feat.count if self.feat is not None else 0)

    def clear(self) -> None:
        """No rows."""
        self.verts = np.zeros(0, int)
        self.pairs, self.side = (np.zeros(0, int), np.zeros(0, int)), np.zeros(0)
        self.lpairs, self.lside = (np.zeros(0, int), np.zeros(0, int), np.zeros((0, 3, 3))), np.zeros(0)
        if self.feat is not None:
            self.feat.clear()
        self._index()

    def _index(self) -> None:
        """The rows' bodies and keys."""
        fkeys = self.feat.keys() if self.feat is not None else []
        self.body = np.concatenate([self.owner[self.verts], [k[1] for k in fkeys]]).astype(int)
        self.keys = set(self.verts.tolist()) | set(fkeys)

    def _grid(self, i: int):
        """The triangles' broadphase over step i (None without triangles)."""
        return None if self.surf.triangles is None else self.surf.grid(min(i, max(len(self.surf.triangles) - 2, 0)))

    def world(self, x: np.ndarray, r: np.ndarray, which: Optional[np.ndarray] = None) -> np.ndarray:
        """World positions of the vertices `which` (all by default) for centres x (B, 3), rotations r (B, 3, 3)."""
        o, loc = (self.owner, self.local) if which is None else (self.owner[which], self.local[which])
        return x[o] + np.einsum("vij,vj->vi", r[o], loc)

    def triangles(self, s: float) -> Optional[np.ndarray]:
        """The triangles (T, 3, 3) at step index s (linear between the steps' samples)."""
        tris = self.surf.triangles
        if tris is None or len(tris) == 1:
            return None if tris is None else tris[0]
        i = min(int(math.floor(s)), len(tris) - 2)
        return tris[i] + (s - i) * (tris[i + 1] - tris[i])

    def _sides(self, tris: np.ndarray, pv: np.ndarray, pt: np.ndarray) -> np.ndarray:
        """The outside (±1) of each (vertex, triangle) pair: the side its body's centre is on at the step's start."""
        t = tris[pt]
        face = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        s = np.sign(np.einsum("ij,ij->i", self.centres0[self.owner[pv]] - t[:, 0], face))
        return np.where(s == 0, 1.0, s)

    def _pairs(self, p: np.ndarray, which: np.ndarray, pad: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(position in `which`, triangle) pairs whose boxes overlap the vertices' boxes p ± pad over step i."""
        if self.surf.triangles is None or not len(which):
            return np.zeros(0, int), np.zeros(0, int)
        return self.surf.grid(min(i, max(len(self.surf.triangles) - 2, 0))).pairs(p - pad[:, None], p + pad[:, None])

    def select(self, x: np.ndarray, r: np.ndarray, v: np.ndarray, omega: np.ndarray, i: int,
               extra: Sequence = ()) -> None:
        """The rows of step i from the pose and velocities at its start: every vertex (and with faces every
        feature pair) that can reach a surface within the step (twice the travel its body's speed, spin and
        gravity allow, the triangles' speed too), and the rows keyed in `extra` (`keys`)."""
        h = self.h
        self.step, self.centres0 = i, x.copy()
        p = self.world(x, r)
        speed = np.linalg.norm(v, axis=1) + np.linalg.norm(omega, axis=1) * self.reach
        tri_speed = self.surf.speed(min(i, max(len(self.surf.triangles) - 2, 0)), h) \
            if self.surf.triangles is not None and len(self.surf.triangles) > 1 else 0.0
        travel = 2.0 * (speed[self.owner] * h + 0.5 * self.g * h * h) + tri_speed * h \
            + 1e-9 * (1.0 + self.reach[self.owner])
        near = np.zeros(len(p), bool)
        if self.surf.ground is not None:
            near |= p[:, 2] - self.surf.ground <= travel
        every = np.arange(len(p))
        pv, pt = self._pairs(p, every, travel, i)
        side = np.zeros(0)
        if len(pv):
            tris = self.triangles(float(i))
            side = self._sides(tris, pv, pt)
            d, _, _ = tri_distances(p[pv], tris[pt], side)
            keep = d <= travel[pv]
            pv, pt, side = pv[keep], pt[keep], side[keep]
            near[pv] = True
        # both bodies of a link pair move: the triangle's body's reach over the step pads the vertex's too
        moves = 2.0 * ((np.linalg.norm(v, axis=1) + np.linalg.norm(omega, axis=1) * np.asarray(self.face_reach))
                       * h + 0.5 * self.g * h * h) if self.links else None
        lv, lb, lt, ls, _ = self._link_candidates(x, r, p, travel + 2.0 * speed[self.owner] * h, other=moves)
        near[lv] = True
        near[[k for k in extra if not isinstance(k, tuple)]] = True
        self.verts = np.flatnonzero(near)
        rank = np.full(len(p), -1)
        rank[self.verts] = np.arange(len(self.verts))
        self.pairs, self.side = (rank[pv], pt), side
        self.lpairs, self.lside = (rank[lv], lb, lt), ls
        if self.feat is not None:
            reach = self.feat.reach
            fspeed = np.linalg.norm(v, axis=1) + np.linalg.norm(omega, axis=1) * reach
            pad = 2.0 * (fspeed * h + 0.5 * self.g * h * h) + tri_speed * h + 1e-9 * (1.0 + reach)
            self.feat.candidates(x, r, self.triangles(float(i)), self._grid(i), pad, self.deep,
                                 [k for k in extra if isinstance(k, tuple)])
        self._index()

    def _link_world(self, x: np.ndarray, r: np.ndarray, body: np.ndarray, local: np.ndarray) -> np.ndarray:
        """World triangles (L, 3, 3) of the link triangles `local` (L, 3, 3) of bodies `body` at the pose."""
        return x[body][:, None, :] + np.einsum("lij,lkj->lki", r[body], local)

    def _link_candidates(self, x: np.ndarray, r: np.ndarray, p: np.ndarray, pad: np.ndarray,
                         deep: bool = False, other: Optional[np.ndarray] = None) -> tuple[np.ndarray, ...]:
        """(vertex, triangle body, local triangle, side, signed distance) of the link pairs whose vertex is within
        `pad` (per vertex) plus `other` (per triangle body: how far its triangles can move) of the triangle (with
        `deep`: behind it), and not behind it by more than `self.deep`: every vertex of a against every triangle of b
        for each link pair (a, b), outside the side a's centre is on at the step's start."""
        out: tuple = ([], [], [], [], [])
        for a, b in self.links:
            local = self.faces[b]
            va = np.flatnonzero(self.owner == a)
            pad_b = pad[va] + (other[b] if other is not None else 0.0)
            keep_a = np.linalg.norm(p[va] - x[b], axis=1) <= self.face_reach[b] + pad_b  # within b's sphere
            va, pad_b = va[keep_a], pad_b[keep_a]
            if not len(va):
                continue
            pv, pt = np.repeat(va, len(local)), np.tile(np.arange(len(local)), len(va))
            tris = self._link_world(x, r, np.full(len(pt), b), local[pt])
            face = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
            side = np.sign(np.einsum("ij,ij->i", self.centres0[a] - tris[:, 0], face))
            side = np.where(side == 0, 1.0, side)
            d, _, _ = tri_distances(p[pv], tris, side)
            keep = (d >= -self.deep) & ((d < 0.0) if deep else (d <= np.repeat(pad_b, len(local))))
            for lst, val in zip(out, (pv[keep], np.full(int(keep.sum()), b), local[pt[keep]], side[keep], d[keep])):
                lst.append(val)
        if not out[0]:
            return np.zeros(0, int), np.zeros(0, int), np.zeros((0, 3, 3)), np.zeros(0), np.zeros(0)
        return tuple(np.concatenate(v) for v in out)

    def evaluate(self, x: np.ndarray, r: np.ndarray, s: float, bodies: int,
                 full: bool = False) -> tuple[np.ndarray, ...]:
        """The rows' g (n,), Jacobian (n, 6B) and J_surface·u_surface (n,) at step index s; with `full` also the
        world points (n, 3), normals (n, 3) and the triangle (−1: the ground, −3: a link) of each row."""
        p, dist, normal, which, owner, link = self._geometry(x, r, s)
        n = len(p)
        arm = p - x[owner]
        jac = np.zeros((n, bodies, 2, 3))
        rows = np.arange(n)
        jac[rows, owner, 0] = -normal
        jac[rows, owner, 1] = -np.cross(arm, normal)
        on = np.flatnonzero(link >= 0)  # the other link's point under the vertex moves with it
        jac[on, link[on], 0] += normal[on]
        jac[on, link[on], 1] += np.cross(p[on] - x[link[on]], normal[on])
        bias = np.zeros(n)
        vel = self.surf.velocity(min(self.step, max(len(self.surf.triangles) - 2, 0)), self.h) \
            if self.surf.triangles is not None else None
        if vel is not None:
            on = which >= 0
            bias[on] = np.einsum("ij,ij->i", normal[on], vel[which[on]])
        if not np.isfinite(dist).all():
            dist = np.where(np.isfinite(dist), dist, 1e30)
        out = (-dist, jac.reshape(n, 6 * bodies), bias)
        return out + (p, normal, which) if full else out

    def _geometry(self, x: np.ndarray, r: np.ndarray, s: float) -> tuple[np.ndarray, ...]:
        """Per row at step index s: the contact point on the body, the distance, the unit normal (out of the
        surface, into the body), the triangle (−1: the ground, −3: a link, −2: none), the body and the other
        link (−1: none)."""
        n = len(self.verts)
        p = self.world(x, r, self.verts)
        dist = np.full(n, np.inf)
        normal = np.zeros((n, 3))
        which = np.full(n, -2)
        if self.surf.ground is not None:
            dist = p[:, 2] - self.surf.ground
            normal[:, 2] = 1.0
            which[:] = -1
        prow, pt = self.pairs
        if len(prow):
            d, nn, _ = tri_distances(p[prow], self.triangles(s)[pt], self.side)
            order = np.lexsort((d, prow))
            first = order[np.r_[True, prow[order][1:] != prow[order][:-1]]]
            better = d[first] < dist[prow[first]]
            first = first[better]
            dist[prow[first]], normal[prow[first]], which[prow[first]] = d[first], nn[first], pt[first]
        link = self._nearest_link(x, r, p, dist, normal, which)
        owner = self.owner[self.verts]
        if self.feat is not None and self.feat.count:
            extra = self.feat.rows(x, r, self.triangles(s), self.deep)
            dist, normal, p = (np.concatenate([a, b]) for a, b in zip((dist, normal, p), extra[:3]))
            owner, link, which = (np.concatenate([a, b]) for a, b in zip((owner, link, which), extra[3:]))
        return p, dist, normal, which, owner, link

    def _nearest_link(self, x: np.ndarray, r: np.ndarray, p: np.ndarray, dist: np.ndarray, normal: np.ndarray,
                      which: np.ndarray) -> np.ndarray:
        """Where a link triangle is nearer than the ground and the colliders, take it (in place: distance, normal,
        which = −3); the body of each row's nearest link triangle (−1: none)."""
        link = np.full(len(p), -1)
        lrow, lb, lt = self.lpairs
        if not len(lrow):
            return link
        d, nn, _ = tri_distances(p[lrow], self._link_world(x, r, lb, lt), self.lside)
        order = np.lexsort((d, lrow))
        first = order[np.r_[True, lrow[order][1:] != lrow[order][:-1]]]
        first = first[d[first] < dist[lrow[first]]]
        rows = lrow[first]
        dist[rows], normal[rows], which[rows], link[rows] = d[first], nn[first], -3, lb[first]
        return link

    def linked(self, x: np.ndarray, r: np.ndarray, s: float, bodies: int) -> np.ndarray:
        """Whether each row's nearest surface is another link (−3), at the pose."""
        return self.evaluate(x, r, s, bodies, full=True)[5] == -3

    def tangents(self, x: np.ndarray, r: np.ndarray, s: float, bodies: int,
                 rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Two friction rows per contact row `rows` (2n, 6B): the world velocity of the vertex along two directions
        perpendicular to the normal, relative to the surface; and their J_surface·u_surface (2n,)."""
        p, _, normal, which, owner, link = (a[rows] for a in self._geometry(x, r, s))
        arm = p - x[owner]
        helper = np.where((np.abs(normal[:, 0]) < 0.9)[:, None], [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        t1 = np.cross(normal, helper)
        t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
        t2 = np.cross(normal, t1)
        n = len(rows)
        jac = np.zeros((n, 2, bodies, 2, 3))
        bias = np.zeros((n, 2))
        vel = self.surf.velocity(min(self.step, max(len(self.surf.triangles) - 2, 0)), self.h) \
            if self.surf.triangles is not None else None
        held = np.flatnonzero(link >= 0)
        for k, t in enumerate((t1, t2)):
            jac[np.arange(n), k, owner, 0] = t
            jac[np.arange(n), k, owner, 1] = np.cross(arm, t)
            jac[held, k, link[held], 0] -= t[held]
            jac[held, k, link[held], 1] -= np.cross(p[held] - x[link[held]], t[held])
            if vel is not None:
                on = which >= 0
                bias[on, k] = -np.einsum("ij,ij->i", t[on], vel[which[on]])
        return jac.reshape(2 * n, 6 * bodies), bias.reshape(2 * n)

    def pin(self, x: np.ndarray, r: np.ndarray, s: float, rows: Sequence[int]) -> tuple[np.ndarray, ...]:
        """What holds the contact rows `rows` in place over a drift (static friction at the position level): the
        bodies and their contact points fixed in them, those points now, two tangent directions each (2n, 3) and
        the surface's velocity along them."""
        rows = np.asarray(rows, dtype=int)
        p, _, normal, which, owner, _ = (a[rows] for a in self._geometry(x, r, s))
        local = np.einsum("vji,vj->vi", r[owner], p - x[owner])  # the contact point fixed in its body
        vertex = rows < len(self.verts)
        local[vertex] = self.local[self.verts[rows[vertex]]]
        helper = np.where((np.abs(normal[:, 0]) < 0.9)[:, None], [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        t1 = np.cross(normal, helper)
        t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
        dirs = np.stack([t1, np.cross(normal, t1)], axis=1).reshape(-1, 3)
        surface = np.zeros(len(dirs))
        vel = self.surf.velocity(min(self.step, max(len(self.surf.triangles) - 2, 0)), self.h) \
            if self.surf.triangles is not None else None
        if vel is not None:
            on = np.repeat(which >= 0, 2)
            surface[on] = np.einsum("ij,ij->i", dirs[on], vel[np.repeat(which, 2)[on]])
        return np.repeat(owner, 2), np.repeat(local, 2, axis=0), np.repeat(p, 2, axis=0), dirs, surface

    def pin_rows(self, x: np.ndarray, r: np.ndarray, pin: tuple, hsub: float) -> tuple[np.ndarray, np.ndarray]:
        """The pinned points' tangential displacement g (2n,) from where `pin` had them (the surface moved on by
        hsub) and its Jacobian (2n, 6B) at the pose (x, r)."""
        owner, local, p0, dirs, surface = pin
        p = x[owner] + np.einsum("vij,vj->vi", r[owner], local)
        n = len(owner)
        jac = np.zeros((n, len(x), 2, 3))
        jac[np.arange(n), owner, 0] = dirs
        jac[np.arange(n), owner, 1] = np.cross(p - x[owner], dirs)
        return np.einsum("ij,ij->i", p - p0, dirs) - surface * hsub, jac.reshape(n, 6 * len(x))

    def deepest(self, x: np.ndarray, r: np.ndarray, s: float) -> tuple[float, np.ndarray]:
        """How deep the deepest vertex (and feature pair) of all (not only the rows) is behind a surface at step
        index s (0 if none), and the keys (`keys`) of those behind by more than `1e-12` of the bodies' reach."""
        p = self.world(x, r)
        depth = np.zeros(len(p))
        if self.surf.ground is not None:
            depth = np.maximum(depth, self.surf.ground - p[:, 2])
        if self.surf.triangles is not None:
            pad = 1e-6 * (1.0 + self.reach[self.owner])
            pv, pt = self._pairs(p, np.arange(len(p)), pad, self.step)
            if len(pv):
                tris = self.triangles(s)
                d, _, _ = tri_distances(p[pv], tris[pt], self._sides(tris, pv, pt))
                np.maximum.at(depth, pv, -d)
        if self.links:
            lv, _, _, _, ld = self._link_candidates(x, r, p, np.zeros(len(p)), deep=True)
            np.maximum.at(depth, lv, -ld)
        keys = np.flatnonzero(depth > 1e-12 * (1.0 + self.reach[self.owner])).tolist()
        deepest = float(depth.max(initial=0.0))
        if self.feat is not None:
            reach = self.feat.reach
            body, signed, fkeys = self.feat.behind(x, r, self.triangles(s), self._grid(self.step),
                                                   1e-6 * (1.0 + reach), self.deep)
            if len(signed):
                deepest = max(deepest, float(-signed.min()))
                keys += [k for k, d, b in zip(fkeys, signed.tolist(), body) if d < -1e-12 * (1.0 + reach[b])]
        return deepest, keys


def pgs(a: np.ndarray, rate: np.ndarray, target: np.ndarray, cap: Optional[np.ndarray] = None,
        sweeps: int = 500, scale: Optional[float] = None) -> np.ndarray:
    """Impulses λ of rows with rates `rate` and the Delassus matrix `a` (rate change per impulse) by projected
    Gauss-Seidel: without `cap`, one-sided rows (λ ≤ 0 pushes; the rate reaches `target` where λ < 0 and stays
    below it where λ = 0); with `cap` (n/2,), pairs of friction rows whose impulse stays within the disk of that
    radius, driving the rates to `target`. Rows whose diagonal is below 1e-10 of `scale` (the rows' effective
    inverse mass without the constraints; default: the largest diagonal) cannot move and are left alone. Stops
    when every rate is within 1e-12 of what its row asks (relative to the largest rate), or when no impulse
    changes by more than 1e-13 of the largest (friction: 1e-10)."""
    n = len(rate)
    lam = np.zeros(n)
    diag = np.diag(a).copy()
    ok = diag > 1e-10 * max(float(diag.max(initial=0.0)) if scale is None else scale, 1e-300)
    u = rate.astype(np.float64).copy()
    tol = 1e-12 * (1.0 + float(np.abs(rate).max(initial=0.0)) + float(np.abs(target).max(initial=0.0)))
    for _ in range(sweeps):
        change = 0.0
        if cap is None:
            for k in np.flatnonzero(ok):
                new = min(0.0, lam[k] + (target[k] - u[k]) / diag[k])
                d = new - lam[k]
                if d:
                    lam[k] = new
                    u += a[:, k] * d
                    change = max(change, abs(d))
            miss = np.where(lam < 0.0, np.abs(u - target), np.maximum(u - target, 0.0))
        else:
            free = np.ones(n, bool)
            for c in range(n // 2):
                pair = [2 * c, 2 * c + 1]
                if not ok[pair].any():
                    continue
                want = lam[pair] + np.where(ok[pair], (target[pair] - u[pair]) / np.where(ok[pair], diag[pair], 1.0),
                                            0.0)
                mag = float(np.linalg.norm(want))
                if mag > cap[c]:
                    want *= cap[c] / mag
                    free[pair] = False
                d = want - lam[pair]
                lam[pair] = want
                u += a[:, pair] @ d
                change = max(change, float(np.abs(d).max()))
            miss = np.where(free & ok, np.abs(u - target), 0.0)
            if not free.all():
                miss[:] = np.inf
        if float(miss.max(initial=0.0)) <= tol or change <= (1e-13 if cap is None else 1e-10) * \
                max(float(np.abs(lam).max(initial=0.0)), 1e-300):
            break
    return lam


def even(a: np.ndarray, rate: np.ndarray, target: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """The impulses of `pgs` spread evenly: the least-norm impulses on the rows that push or sit on their target
    that give them their targets (unique, so independent of the rows' order where several vertices of one face
    touch), kept if they still push only and leave the other rows within their targets; else `lam`."""
    tol = 1e-12 * (1.0 + float(np.abs(rate).max()) + float(np.abs(target).max()))
    on = (lam < 0.0) | (np.abs(rate + a @ lam - target) <= tol)
    if on.sum() < 2 or not (lam < 0.0).any():
        return lam
    sol = np.linalg.lstsq(a[np.ix_(on, on)], (target - rate)[on], rcond=1e-10)[0]
    out = np.zeros_like(lam)
    out[on] = sol
    if (sol <= 0.0).all() and (rate + a @ out <= target + tol)[~on].all() \
            and np.abs((rate + a @ out - target)[on]).max() <= tol:
        return out
    return lam
