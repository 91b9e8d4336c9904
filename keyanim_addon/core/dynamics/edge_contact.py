"""Contacts of free rigid bodies beyond their vertices: an edge of the body on an edge of a collider triangle
(a box across a sharp ridge), and a collider's vertex on a face of the body (a spike under a box).

Both are signed distances like the vertex test of `rigid_contact`, negative once the features have passed
through each other, so the same bisection finds their time of impact and the same sequential impulses resolve
them:
- edge-edge: the distance between the two lines along n = u × v (u the body's edge, v the collider's), with n
  turned to point into the body (toward the two faces beside the body's edge) and within the edge's cone
  (toward each of the two faces, to `CONE`: outside it a face of the body meets the collider first), counted only
  while the closest points of the two lines lie inside both segments (by `ENDS` of the body's size: nearer an end, the
  vertex tests take over) and the edges are not parallel (|sin| ≥ `PARALLEL`);
- vertex-face: the distance of a collider vertex to the plane of a body triangle along its outward normal
  (from the mesh's winding), counted only while the vertex is over the triangle.
A pair whose distance at the start of a sub-step is below minus what the body and the triangles can travel over
the sub-step is left out for it: it lies behind its feature (the ridge seen from the top edges of a box) and can
become no contact within the sub-step.
Flat edges and vertices (between triangles within `FLAT` radians of coplanar, as a box face's diagonal or a flat
floor's inner vertices) are never the first feature to touch and are left out, on the body and on the collider.
The features of a keyed collider are found on its first sample (its topology is fixed over a bake).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np


FLAT = 1e-4
ENDS = 1e-3
PARALLEL = 1e-3
CONE = 1e-3


def _unit_normals(tri: np.ndarray) -> np.ndarray:
    """Unit normals (T, 3) of triangles (T, 3, 3) by their winding (zero for degenerate ones)."""
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(ln > 0, n / np.maximum(ln, 1e-300), 0.0)


def _edges_of(tri_index: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unique undirected edges of index triangles (T, 3): (E, 2) sorted vertex pairs, and for each edge its first
    two triangles (E, 2) (−1 when only one) and the corner opposite it in each (E, 2)."""
    t = len(tri_index)
    a = tri_index[:, [0, 1, 2]].ravel()
    b = tri_index[:, [1, 2, 0]].ravel()
    opp = np.tile([2, 0, 1], t)
    owner = np.repeat(np.arange(t), 3)
    key = np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.ravel()
    order = np.argsort(inv, kind="stable")
    first = np.searchsorted(inv[order], np.arange(len(uniq)), "left")
    count = np.bincount(inv, minlength=len(uniq))
    tris = np.full((len(uniq), 2), -1)
    corners = np.full((len(uniq), 2), -1)
    tris[:, 0], corners[:, 0] = owner[order[first]], opp[order[first]]
    two = count >= 2
    second = order[np.minimum(first + 1, len(order) - 1)]
    tris[two, 1], corners[two, 1] = owner[second[two]], opp[second[two]]
    return uniq, tris, corners


def _flat(normals: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Edges whose two triangles are within FLAT of coplanar (either winding: colliders are two-sided)."""
    two = tris[:, 1] >= 0
    c = np.abs(np.einsum("ij,ij->i", normals[tris[:, 0]], normals[np.maximum(tris[:, 1], 0)]))
    return two & (c >= np.cos(FLAT))


@dataclass
class BodyFeatures:
    """Per body (padded to the largest): sharp edges (B, E, 4) as vertex indices (i, j, k1, k2) with k1, k2 the
    far corners of the two triangles beside the edge (k1 = k2 on an open edge), and triangles (B, F, 3) wound
    outward; masks (B, E), (B, F) of the real ones."""
    edges: np.ndarray
    edge_ok: np.ndarray
    faces: np.ndarray
    face_ok: np.ndarray
    size: np.ndarray
    """Each body's size (its farthest vertex from the centre), the scale of ENDS."""


def body_features(hull: np.ndarray, faces: list) -> BodyFeatures:
    """The sharp edges and the outward triangles of each body from its triangles (indices into its hull)."""
    nb, k = hull.shape[:2]
    if len(faces) != nb:
        raise ValueError(f"faces must hold one (F, 3) index array per body ({nb}), got {len(faces)}")
    edge_rows, face_rows = [], []
    for b, f in enumerate(faces):
        f = np.asarray(f, dtype=np.int64)
        if f.ndim != 2 or f.shape[1] != 3 or len(f) < 1 or f.min() < 0 or f.max() >= k:
            raise ValueError(f"faces of body {b} must be (F, 3) indices into its {k} hull vertices, got "
                             f"{f.shape if f.ndim else f}")
        tri = hull[b][f]
        n = _unit_normals(tri)
        f, n = f[np.linalg.norm(n, axis=1) > 0], n[np.linalg.norm(n, axis=1) > 0]
        # winding outward: the signed volume about the centre of mass (the hull's origin) is positive
        vol = np.einsum("ij,ij->i", hull[b][f[:, 0]], np.cross(hull[b][f[:, 1]], hull[b][f[:, 2]])).sum()
        if vol < 0:
            f, n = f[:, ::-1], -n
        uniq, tris, corners = _edges_of(f)
        sharp = ~_flat(n, tris)
        k1 = f[tris[:, 0], corners[:, 0]]
        k2 = np.where(tris[:, 1] >= 0, f[np.maximum(tris[:, 1], 0), np.maximum(corners[:, 1], 0)], k1)
        edge_rows.append(np.c_[uniq, k1, k2][sharp])
        face_rows.append(f)
    ne, nf = max(len(e) for e in edge_rows), max(len(f) for f in face_rows)
    edges, edge_ok = np.zeros((nb, max(ne, 1), 4), int), np.zeros((nb, max(ne, 1)), bool)
    tris, face_ok = np.zeros((nb, nf, 3), int), np.zeros((nb, nf), bool)
    for b in range(nb):
        edges[b, :len(edge_rows[b])], edge_ok[b, :len(edge_rows[b])] = edge_rows[b], True
        tris[b, :len(face_rows[b])], face_ok[b, :len(face_rows[b])] = face_rows[b], True
    return BodyFeatures(edges, edge_ok, tris, face_ok, np.linalg.norm(hull, axis=2).max(axis=1))


@dataclass
class ColliderFeatures:
    """The sharp edges and vertices of the colliders' triangles (T, 3, 3), named by a triangle holding them and
    its corners: per triangle its sharp edges (T, 3) and vertices (T, 3) as indices into `edge_ref` (E, 3:
    triangle, corner a, corner b) and `vert_ref` (V, 2: triangle, corner), −1 where flat or held by an earlier
    triangle."""
    tri_edges: np.ndarray
    edge_ref: np.ndarray
    tri_verts: np.ndarray
    vert_ref: np.ndarray


def collider_features(tris: np.ndarray) -> ColliderFeatures:
    """Shared vertices (equal coordinates) and edges of the triangles, and which of them are sharp."""
    t = len(tris)
    _, vid = np.unique(tris.reshape(-1, 3), axis=0, return_inverse=True)
    vid = vid.ravel().reshape(t, 3)
    n = _unit_normals(tris)
    uniq, etris, corners = _edges_of(vid)
    sharp = ~_flat(n, etris)
    # the edge's corners in its first triangle: the two that are not the opposite corner
    ca, cb = (corners[:, 0] + 1) % 3, (corners[:, 0] + 2) % 3
    edge_ref = np.c_[etris[:, 0], ca, cb]
    tri_edges = np.full((t, 3), -1)
    keep = np.flatnonzero(sharp)
    tri_edges[etris[keep, 0], corners[keep, 0]] = np.arange(len(keep))
    # a vertex is sharp unless every triangle around it is within FLAT of the first one's plane
    flat_v = vid.ravel()
    owner = np.repeat(np.arange(t), 3)
    nv = flat_v.max() + 1
    first = np.full(nv, -1)
    first[flat_v[::-1]] = np.arange(len(flat_v))[::-1]
    ref = n[owner[first]]
    dev = np.abs(np.einsum("ij,ij->i", n[owner], ref[flat_v]))
    worst = np.ones(nv)
    np.minimum.at(worst, flat_v, dev)
    vsharp = worst < np.cos(FLAT)
    vkeep = np.flatnonzero(vsharp)
    vert_ref = np.c_[owner[first[vkeep]], first[vkeep] % 3]
    tri_verts = np.full((t, 3), -1)
    tri_verts[vert_ref[:, 0], vert_ref[:, 1]] = np.arange(len(vkeep))
    return ColliderFeatures(tri_edges, edge_ref[keep], tri_verts, vert_ref)


@dataclass
class FeaturePairs:
    """Candidate feature pairs of the bodies of a sub-step (b: body position among them): edge pairs (eb, es:
    the body's edge slot, et, ea, eb2: the collider triangle and corners) and vertex-face pairs (fb, fs: the
    body's face slot, ft, fc: triangle and corner)."""
    eb: np.ndarray
    es: np.ndarray
    et: np.ndarray
    ea: np.ndarray
    ec: np.ndarray
    fb: np.ndarray
    fs: np.ndarray
    ft: np.ndarray
    fc: np.ndarray

    def edge_keep(self, keep: np.ndarray) -> "FeaturePairs":
        """The edge pairs flagged in `keep`, the face pairs as they are."""
        return FeaturePairs(self.eb[keep], self.es[keep], self.et[keep], self.ea[keep], self.ec[keep],
                            self.fb, self.fs, self.ft, self.fc)

    def face_keep(self, keep: np.ndarray) -> "FeaturePairs":
        """The face pairs flagged in `keep`, the edge pairs as they are."""
        return FeaturePairs(self.eb, self.es, self.et, self.ea, self.ec,
                            self.fb[keep], self.fs[keep], self.ft[keep], self.fc[keep])

    def subset(self, hit: np.ndarray) -> "FeaturePairs":
        """The pairs of the bodies flagged in `hit`, renumbered."""
        renum = np.cumsum(hit) - 1
        out = self.edge_keep(hit[self.eb]).face_keep(hit[self.fb])
        out.eb, out.fb = renum[out.eb], renum[out.fb]
        return out


def empty_pairs() -> FeaturePairs:
    """No pairs."""
    z = np.zeros(0, int)
    return FeaturePairs(z, z, z, z, z, z, z, z, z)


def _tri_rows(tris: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The triangle-set row of each pair's body (0 for triangles shared by every body)."""
    return b if len(tris) > 1 else np.zeros_like(b)


def _once_per_body(bodies: np.ndarray, features: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The (body, feature) pairs of the candidate triangles' features (P, 3) (-1: none) for their bodies (P,),
    each once, sorted: bodies and features (of `count`)."""
    b, f = np.repeat(bodies, features.shape[1]), features.ravel()
    m = f >= 0
    key = np.unique(b[m].astype(np.int64) * (count + 1) + f[m])
    return key // (count + 1), key % (count + 1)


def _times_features(rows: np.ndarray, ok: np.ndarray, ids: np.ndarray) -> tuple[np.ndarray, ...]:
    """Each row (its body's place in `ids`) times each feature of its body that `ok` (bodies, N) keeps: the rows'
    bodies, the features and the rows."""
    n = ok.shape[1]
    bb, ss = np.repeat(rows, n), np.tile(np.arange(n), len(rows))
    cc = np.repeat(np.arange(len(rows)), n)
    keep = ok[ids[bb], ss]
    return bb[keep], ss[keep], cc[keep]


def pairs(bf: BodyFeatures, cf: ColliderFeatures, ids: np.ndarray, verts0: np.ndarray, verts1: np.ndarray,
          tris0: np.ndarray, pb: np.ndarray, pt: np.ndarray, pad: np.ndarray, reach: np.ndarray) -> FeaturePairs:
    """The feature pairs of bodies `ids` (world vertices at the sub-step's start and end, (B, K, 3)) among the
    broadphase's (body, triangle) pairs: boxes over the sub-step overlapping (padded by `pad` per body), and not
    behind their feature at the start by more than the body can travel over the sub-step (`reach` per body)."""
    if not len(pb):
        return empty_pairs()
    lo = np.minimum(verts0, verts1)
    hi = np.maximum(verts0, verts1)
    # collider edges of the candidate triangles, once per body
    eb, ee = _once_per_body(pb, cf.tri_edges[pt], len(cf.edge_ref))
    ref = cf.edge_ref[ee]
    q0 = tris0[_tri_rows(tris0, eb), ref[:, 0], ref[:, 1]]
    q1 = tris0[_tri_rows(tris0, eb), ref[:, 0], ref[:, 2]]
    qlo, qhi = np.minimum(q0, q1), np.maximum(q0, q1)
    # times the body's sharp edges whose boxes over the sub-step meet the collider edge's box
    bb, ss, cc = _times_features(eb, bf.edge_ok, ids)
    ev = bf.edges[ids[bb], ss]
    elo = np.minimum(lo[bb, ev[:, 0]], lo[bb, ev[:, 1]]) - pad[bb, None]
    ehi = np.maximum(hi[bb, ev[:, 0]], hi[bb, ev[:, 1]]) + pad[bb, None]
    keep = ((elo <= qhi[cc]) & (ehi >= qlo[cc])).all(axis=1)
    bb, ss, cc = bb[keep], ss[keep], cc[keep]
    fp = FeaturePairs(bb, ss, ref[cc, 0], ref[cc, 1], ref[cc, 2], *([np.zeros(0, int)] * 4))
    # collider vertices of the candidate triangles, once per body, times the body's faces whose boxes hold them
    vb, vv = _once_per_body(pb, cf.tri_verts[pt], len(cf.vert_ref))
    vref = cf.vert_ref[vv]
    qv = tris0[_tri_rows(tris0, vb), vref[:, 0], vref[:, 1]]
    inbox = ((qv >= lo[vb].min(axis=1) - pad[vb, None]) & (qv <= hi[vb].max(axis=1) + pad[vb, None])).all(axis=1)
    vb, vref, qv = vb[inbox], vref[inbox], qv[inbox]
    bb, ss, cc = _times_features(vb, bf.face_ok, ids)
    fv = bf.faces[ids[bb], ss]
    flo = np.minimum(np.minimum(lo[bb, fv[:, 0]], lo[bb, fv[:, 1]]), lo[bb, fv[:, 2]]) - pad[bb, None]
    fhi = np.maximum(np.maximum(hi[bb, fv[:, 0]], hi[bb, fv[:, 1]]), hi[bb, fv[:, 2]]) + pad[bb, None]
    keep = ((flo <= qv[cc]) & (fhi >= qv[cc])).all(axis=1)
    bb, ss, cc = bb[keep], ss[keep], cc[keep]
    fp.fb, fp.fs, fp.ft, fp.fc = bb, ss, vref[cc, 0], vref[cc, 1]
    # not behind their feature at the start (nor parallel to it)
    _, line, _, _, _ = edge_distances(bf, ids, verts0, tris0, fp)
    fp = fp.edge_keep(np.isfinite(line) & (line >= -reach[fp.eb]))
    _, plane, _, _, _ = face_distances(bf, ids, verts0, tris0, fp)
    return fp.face_keep(plane >= -reach[fp.fb])


def edge_distances(bf: BodyFeatures, ids: np.ndarray, verts: np.ndarray, tris: np.ndarray,
                   fp: FeaturePairs) -> tuple[np.ndarray, ...]:
    """Per edge pair: the signed line distance along the normal into the body where it counts (else +inf); the
    line distance everywhere (+inf for parallel edges); the distance between the segments (a 1-Lipschitz bound
    for pruning); the unit normal into the body; the contact point on the body's edge."""
    b = fp.eb
    ev = bf.edges[ids[b], fp.es]
    p0, p1 = verts[b, ev[:, 0]], verts[b, ev[:, 1]]
    r = _tri_rows(tris, b)
    q0, q1 = tris[r, fp.et, fp.ea], tris[r, fp.et, fp.ec]
    u, v, w = p1 - p0, q1 - q0, p0 - q0
    a, c = _dot(u, u), _dot(v, v)
    bb, d, e = _dot(u, v), _dot(u, w), _dot(v, w)
    den = a * c - bb * bb
    ok = den > PARALLEL * PARALLEL * a * c
    # the two faces' directions away from the edge (toward their far corners, across the edge)
    t1, t2 = verts[b, ev[:, 2]] - p0, verts[b, ev[:, 3]] - p0
    t1 = t1 - (_dot(t1, u) / a)[:, None] * u
    t2 = t2 - (_dot(t2, u) / a)[:, None] * u
    t1 /= np.maximum(np.sqrt(_dot(t1, t1)), 1e-300)[:, None]
    t2 /= np.maximum(np.sqrt(_dot(t2, t2)), 1e-300)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        s_line = np.where(ok, (bb * e - c * d) / den, 0.5)
        t_line = np.where(ok, (a * e - bb * d) / den, 0.5)
        n = _cross(u, v)
        n /= np.maximum(np.sqrt(_dot(n, n)), 1e-300)[:, None]
        n *= np.where(_dot(n, t1 + t2) < 0, -1.0, 1.0)[:, None]
        # an edge contact only while the normal lies in the edge's cone (toward both faces): outside it a face of the
        # body meets the collider's edge first, and the line distance's sign would flip with n
        ok &= (_dot(n, t1) >= -CONE) & (_dot(n, t2) >= -CONE)
        line = np.where(ok, _dot(w, n), np.inf)
        ends = ENDS * bf.size[ids[b]]
        mu_, mv_ = ends / np.sqrt(a), ends / np.sqrt(c)
        inside = ok & (s_line > mu_) & (s_line < 1 - mu_) & (t_line > mv_) & (t_line < 1 - mv_)
        # the segments' distance (clamped closest points, Ericson 5.1.9)
        s = np.clip(s_line, 0.0, 1.0)
        t = (bb * s + e) / c
        s = np.where(t < 0, np.clip(-d / a, 0, 1), np.where(t > 1, np.clip((bb - d) / a, 0, 1), s))
        t = np.clip(t, 0.0, 1.0)
    gap = w + s[:, None] * u - t[:, None] * v
    seg = np.sqrt(_dot(gap, gap))
    point = p0 + np.clip(s_line, 0, 1)[:, None] * u
    return np.where(inside, line, np.inf), line, seg, n, point


def face_distances(bf: BodyFeatures, ids: np.ndarray, verts: np.ndarray, tris: np.ndarray,
                   fp: FeaturePairs) -> tuple[np.ndarray, ...]:
    """Per vertex-face pair: the collider vertex's distance to the body triangle's plane along its outward normal
    where the vertex is over the triangle (else +inf); that plane distance everywhere; the distance to the
    triangle's ball (a 1-Lipschitz lower bound of the distance, for pruning); the unit normal into the body; the
    contact point (the vertex)."""
    b = fp.fb
    fv = bf.faces[ids[b], fp.fs]
    a0, a1, a2 = verts[b, fv[:, 0]], verts[b, fv[:, 1]], verts[b, fv[:, 2]]
    q = tris[_tri_rows(tris, b), fp.ft, fp.fc]
    n = _cross(a1 - a0, a2 - a0)
    n /= np.maximum(np.sqrt(_dot(n, n)), 1e-300)[:, None]
    plane = _dot(q - a0, n)
    over = (_dot(_cross(a1 - a0, q - a0), n) >= 0) & (_dot(_cross(a2 - a1, q - a1), n) >= 0) \
        & (_dot(_cross(a0 - a2, q - a2), n) >= 0)
    # a lower bound of the distance to the triangle: to its circumscribing ball about the centroid
    mid = (a0 + a1 + a2) / 3.0
    radius = np.sqrt(np.maximum(np.maximum(_dot(a0 - mid, a0 - mid), _dot(a1 - mid, a1 - mid)),
                                _dot(a2 - mid, a2 - mid)))
    dist = np.maximum(np.sqrt(_dot(q - mid, q - mid)) - radius, 0.0)
    return np.where(over, plane, np.inf), plane, dist, -n, q


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot products of (P, 3) arrays."""
    return (a * b).sum(axis=1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of (P, 3) arrays (np.cross costs more for these)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def slot_distances(bf: BodyFeatures, ids: np.ndarray, verts: np.ndarray, tris: Optional[np.ndarray],
                   fp: FeaturePairs) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per body (B,) and feature slot (its E edges, then its F faces): the smallest signed distance over its
    pairs (+inf without one), its normal into the body, contact point and collider triangle (−2: none)."""
    nb = len(ids)
    ne, nf = bf.edges.shape[1], bf.faces.shape[1]
    dist = np.full((nb, ne + nf), np.inf)
    normal = np.zeros((nb, ne + nf, 3))
    point = np.zeros((nb, ne + nf, 3))
    which = np.full((nb, ne + nf), -2)
    if tris is None:
        return dist, normal, point, which
    for d, n, p, flat, tri in _pair_rows(bf, ids, verts, tris, fp, ne):
        if not len(d):
            continue
        order = np.lexsort((d, flat))
        first = order[np.r_[True, flat[order][1:] != flat[order][:-1]]]
        first = first[np.isfinite(d[first])]
        fb, fs = flat[first] // (ne + nf), flat[first] % (ne + nf)
        dist[fb, fs], normal[fb, fs], point[fb, fs], which[fb, fs] = d[first], n[first], p[first], tri[first]
    return dist, normal, point, which


def _pair_rows(bf: BodyFeatures, ids: np.ndarray, verts: np.ndarray, tris: np.ndarray, fp: FeaturePairs, ne: int):
    """The counted signed distances of both kinds of pairs, normals, points, flat slot (body × slots + slot) and
    collider triangle."""
    slots = ne + bf.faces.shape[1]
    de, _, _, ne_, pe = edge_distances(bf, ids, verts, tris, fp)
    yield de, ne_, pe, fp.eb * slots + fp.es, fp.et
    df, _, _, nf_, pf = face_distances(bf, ids, verts, tris, fp)
    yield df, nf_, pf, fp.fb * slots + ne + fp.fs, fp.ft


def min_signed(bf: BodyFeatures, ids: np.ndarray, verts: np.ndarray, tris: np.ndarray, fp: FeaturePairs,
               nb: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The smallest counted signed distance per body (B,) and the 1-Lipschitz bounds of the edge and face pairs
    (for pruning during the bisection)."""
    low = np.full(nb, np.inf)
    de, _, se, _, _ = edge_distances(bf, ids, verts, tris, fp)
    np.minimum.at(low, fp.eb, de)
    df, _, sf, _, _ = face_distances(bf, ids, verts, tris, fp)
    np.minimum.at(low, fp.fb, df)
    return low, se, sf


def body_edge_distances(bf: BodyFeatures, a: np.ndarray, sa: np.ndarray, va: np.ndarray, b: np.ndarray,
                        sb: np.ndarray, vb: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per pair of sharp edges of two bodies (a's edge slot sa, b's slot sb; the bodies' world vertices va, vb
    (P, K, 3) per pair): the signed line distance along the normal into a where it counts for both (within both
    edges' cones and segments, as `edge_distances`), else +inf; the line distance (+inf for parallel edges or
    outside a's cone); the segments' distance; the unit normal into a; the contact point on a's edge. Each body's
    edge is the other's collider edge (a degenerate triangle of its two ends)."""
    rows = np.arange(len(a))
    one = FeaturePairs(rows, sa, np.zeros_like(rows), np.zeros_like(rows), np.ones_like(rows),
                       *([np.zeros(0, int)] * 4))
    other = FeaturePairs(rows, sb, one.et, one.ea, one.ec, *([np.zeros(0, int)] * 4))

    def as_tris(v: np.ndarray, body: np.ndarray, slot: np.ndarray) -> np.ndarray:
        e = bf.edges[body, slot]
        p0, p1 = v[rows, e[:, 0]], v[rows, e[:, 1]]
        return np.stack([p0, p1, p0], axis=1)[:, None]

    da, line, seg, n, point = edge_distances(bf, a, va, as_tris(vb, b, sb), one)
    db, _, _, _, _ = edge_distances(bf, b, vb, as_tris(va, a, sa), other)
    return np.where(np.isfinite(db), da, np.inf), line, seg, n, point


def collider_edge_sides(tris: np.ndarray) -> np.ndarray:
    """Per sharp edge of `collider_features(tris)` (in its order): the two triangles beside it and each one's corner
    opposite it, (E, 2, 2) as (triangle, corner); the second is the first on an open edge. What a caller needs to
    tell on which side of an edge the collider lies (its cone)."""
    t = len(tris)
    _, vid = np.unique(tris.reshape(-1, 3), axis=0, return_inverse=True)
    vid = vid.ravel().reshape(t, 3)
    _, etris, corners = _edges_of(vid)
    keep = np.flatnonzero(~_flat(_unit_normals(tris), etris))
    second = etris[keep, 1] >= 0
    out = np.empty((len(keep), 2, 2), int)
    out[:, 0, 0], out[:, 0, 1] = etris[keep, 0], corners[keep, 0]
    out[:, 1, 0] = np.where(second, etris[keep, 1], etris[keep, 0])
    out[:, 1, 1] = np.where(second, corners[keep, 1], corners[keep, 0])
    return out
