"""Rigid bodies and collision checks on Blender objects: a mesh object's mass properties in world units, the
object pose of an integrated body (principal frame → object origin), location keys, and the interpenetration of
objects per frame with mathutils.bvhtree."""

from __future__ import annotations

from dataclasses import dataclass, field

import bpy
import numpy as np
from mathutils import Vector
from mathutils.bvhtree import BVHTree

from ..core.dynamics import rigid
from ..core.rotation.quaternion import matrix_to_quat, quat_to_matrix
from . import compat, keys


def world_mesh(obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph) -> tuple[np.ndarray, np.ndarray, list]:
    """The evaluated mesh of `obj` in world coordinates: vertices (V, 3), triangles (T, 3), polygons."""
    if obj.type != "MESH":
        raise ValueError(f"{obj.name!r} is not a mesh object")
    ev = obj.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    try:
        co = np.empty(len(mesh.vertices) * 3)
        mesh.vertices.foreach_get("co", co)
        mesh.calc_loop_triangles()
        tri = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
        mesh.loop_triangles.foreach_get("vertices", tri)
        polys = [tuple(p.vertices) for p in mesh.polygons]
    finally:
        ev.to_mesh_clear()
    m = np.array(obj.matrix_world, dtype=np.float64)
    v = co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
    return v, tri.reshape(-1, 3), polys


@dataclass
class Body:
    """A mesh object as a rigid body at the start frame, in world units: mass properties, principal axes,
    and what turns the integrated principal frame back into the object's location and rotation."""
    obj: bpy.types.Object
    mass: float
    moments: np.ndarray
    centre: np.ndarray
    axes: np.ndarray
    rotation0: np.ndarray
    offset: np.ndarray
    hull: np.ndarray
    """The mesh's vertices in the principal frame about the centre of mass (the contact points)."""
    faces: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int64))
    """The mesh's triangles (F, 3) as indices into `hull`: its edges and faces meet the colliders' edges and
    vertices (core.dynamics.edge_contact)."""

    def object_pose(self, centres: np.ndarray, quats: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Object locations (F, 3) and rotation quaternions (F, 4) for principal-frame poses."""
        r = quat_to_matrix(quats) @ self.axes.T @ self.rotation0
        return centres - r @ self.offset, matrix_to_quat(r)


def rigid_body(obj: bpy.types.Object, density: float, depsgraph: bpy.types.Depsgraph) -> Body:
    """The object's solid (closed mesh, uniform density) as a rigid body; ValueError says why it cannot be."""
    if obj.parent is not None:
        raise ValueError(f"{obj.name!r} is parented: bake its parent or clear the parent first")
    m = np.array(obj.matrix_world, dtype=np.float64)
    scale = np.linalg.norm(m[:3, :3], axis=0)
    if (scale < 1e-9).any() or np.linalg.det(m[:3, :3]) <= 0:
        raise ValueError(f"{obj.name!r} has a zero or negative scale")
    rot0 = m[:3, :3] / scale
    if np.abs(rot0.T @ rot0 - np.eye(3)).max() > 1e-6:
        raise ValueError(f"{obj.name!r} is sheared: its transform is not a rotation and a scale")
    v, tri, _ = world_mesh(obj, depsgraph)
    try:
        props = rigid.mesh_mass_properties(v, tri, density)
        moments, axes = rigid.principal_axes(props.inertia)
    except ValueError as exc:
        raise ValueError(f"{obj.name!r}: {exc}") from None
    offset = rot0.T @ (props.centre - m[:3, 3])
    return Body(obj, props.mass, moments, props.centre, axes, rot0, offset, (v - props.centre) @ axes, tri)


def write_location(obj: bpy.types.Object, tk: np.ndarray, vk: np.ndarray, sk: np.ndarray) -> None:
    """Key the location channels with Hermite keys (frames, values, slopes per frame), originals backed up once."""
    action = compat.ensure_action(obj)
    for i in range(3):
        fcurve = compat.ensure_fcurve(obj, "location", i, group="Object Transforms")
        keys.backup_keys(fcurve, action, keys.fcurve_key(obj, fcurve))
        old = keys.read_keys(fcurve)
        new = keys.hermite_keys(tk, vk[:, i], sk[:, i])
        keys.write_keys(fcurve, keys.splice_keys(old, new, float(tk[0]), float(tk[-1])) if len(old) else new)


def _bvh(v: np.ndarray, polys: list) -> BVHTree:
    """A BVH of world-space polygons."""
    return BVHTree.FromPolygons([Vector(p) for p in v], polys)


def penetration(va: np.ndarray, tree_b: BVHTree) -> tuple[float, np.ndarray]:
    """Deepest vertex of A inside B and how deep: inside where the nearest surface point's normal faces away
    (closed, outward-oriented B assumed); (0, nan) if no vertex of A is inside."""
    depth, where = 0.0, np.full(3, np.nan)
    for p in va:
        loc, normal, _, dist = tree_b.find_nearest(Vector(p))
        if loc is not None and (Vector(p) - loc).dot(normal) < 0 and dist > depth:
            depth, where = float(dist), np.array(p)
    return depth, where


def interpenetrations(objs: list, frames: range, scene: bpy.types.Scene, step=lambda done: None) -> list[dict]:
    """Every frame range in which two of `objs` interpenetrate (their surfaces intersect, BVHTree.overlap, or a
    vertex of one is inside the other), with the deepest vertex penetration over the range and where it was
    (world point, frame)."""
    found: dict = {}
    current = scene.frame_current
    try:
        for n, frame in enumerate(frames):
            scene.frame_set(frame)
            depsgraph = bpy.context.evaluated_depsgraph_get()
            meshes = [world_mesh(o, depsgraph) for o in objs]
            trees = [_bvh(v, polys) for v, _, polys in meshes]
            for i in range(len(objs)):
                for j in range(i + 1, len(objs)):
                    va, vb = meshes[i][0], meshes[j][0]
                    if (va.min(axis=0) > vb.max(axis=0)).any() or (vb.min(axis=0) > va.max(axis=0)).any():
                        continue
                    d1, w1 = penetration(va, trees[j])
                    d2, w2 = penetration(vb, trees[i])
                    if not (trees[i].overlap(trees[j]) or d1 > 0 or d2 > 0):
                        continue
                    depth, where = (d1, w1) if d1 >= d2 else (d2, w2)
                    runs = found.setdefault((i, j), [])
                    if runs and runs[-1]["frame_end"] == frame - 1:
                        run = runs[-1]
                        run["frame_end"] = frame
                    else:
                        run = {"objects": [objs[i].name, objs[j].name], "frame_start": frame, "frame_end": frame,
                               "depth": -1.0}
                        runs.append(run)
                    if depth > run["depth"]:
                        run.update(depth=depth, where=[float(c) for c in where], frame=frame)
            step(n + 1)
    finally:
        scene.frame_set(current)
    return sorted((r for runs in found.values() for r in runs), key=lambda r: (r["frame_start"], r["objects"]))
