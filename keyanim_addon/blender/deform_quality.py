"""Reading evaluated meshes frame by frame for the deformation check, and writing what it found back as data the
animator sees: a boolean face attribute, a vertex group and a short stored summary on the object."""

from __future__ import annotations

import json
from dataclasses import dataclass

import bpy
import numpy as np

BAD_FACE_ATTRIBUTE = "keyanim_bad_face"
BAD_VERTEX_GROUP = "KeyAnim Bad Faces"
BAD_COLOR_ATTRIBUTE = "keyanim_bad_face_color"
BAD_COLOR, GOOD_COLOR = (1.0, 0.0, 0.0, 1.0), (1.0, 1.0, 1.0, 1.0)
SUMMARY_KEY = "keyanim_deformation_check"
COUNTS_KEY = "keyanim_deformation_counts"
"""Per problem frame: {"flipped": faces, "collapsed": faces, "intersecting": triangle pairs}."""


@dataclass(frozen=True)
class Triangulated:
    """A mesh's vertex positions and loop triangles, with the polygon each triangle comes from."""

    points: np.ndarray
    triangles: np.ndarray
    face_of: np.ndarray
    n_faces: int


def _triangulated(mesh: bpy.types.Mesh) -> Triangulated:
    mesh.calc_loop_triangles()
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float64)
    mesh.vertices.foreach_get("co", co)
    tris = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
    mesh.loop_triangles.foreach_get("vertices", tris)
    face_of = np.empty(len(mesh.loop_triangles), dtype=np.int64)
    mesh.loop_triangles.foreach_get("polygon_index", face_of)
    return Triangulated(co.reshape(-1, 3), tris.reshape(-1, 3), face_of, len(mesh.polygons))


def rest_mesh(obj: bpy.types.Object) -> Triangulated:
    """The object's own mesh, before its modifiers (the rest shape the check compares with)."""
    return _triangulated(obj.data)


def evaluated_mesh(obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph) -> Triangulated:
    """The mesh after the whole modifier stack at the depsgraph's current frame (KeyAnim's or Blender's deformers)."""
    ev = obj.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    try:
        return _triangulated(mesh)
    finally:
        ev.to_mesh_clear()


def evaluated_frames(obj: bpy.types.Object, scene: bpy.types.Scene, frames: range):
    """Yield (frame, Triangulated) for each frame, putting the scene's current frame back afterwards."""
    current = scene.frame_current, scene.frame_subframe
    try:
        for frame in frames:
            scene.frame_set(frame)
            yield frame, evaluated_mesh(obj, bpy.context.evaluated_depsgraph_get())
    finally:
        scene.frame_set(current[0], subframe=current[1])


def bvh_overlap_pairs(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Blender's own BVHTree self-overlap of the triangles, without the pairs sharing a vertex: (k, 2), i < j."""
    from mathutils.bvhtree import BVHTree

    tree = BVHTree.FromPolygons(points.tolist(), triangles.tolist(), all_triangles=True)
    pairs = np.array(tree.overlap(tree), dtype=np.int64).reshape(-1, 2)
    pairs = np.unique(np.sort(pairs[pairs[:, 0] != pairs[:, 1]], axis=1), axis=0)
    ta, tb = triangles[pairs[:, 0]], triangles[pairs[:, 1]]
    shared = (ta[:, :, None] == tb[:, None, :]).any(axis=(1, 2))
    return pairs[~shared]


def write_bad_faces(obj: bpy.types.Object, bad_faces: np.ndarray) -> None:
    """Mark the bad polygons: boolean face attribute `keyanim_bad_face` (spreadsheet, geometry nodes), the colour
    attribute `keyanim_bad_face_color` (red on bad faces, white elsewhere: Solid shading › Color › Attribute; made
    the active colour only when the mesh had none) and weight 1 in the vertex group "KeyAnim Bad Faces"."""
    mesh = obj.data
    attr = mesh.attributes.get(BAD_FACE_ATTRIBUTE)
    if attr is not None and (attr.domain != "FACE" or attr.data_type != "BOOLEAN"):
        mesh.attributes.remove(attr)
        attr = None
    if attr is None:
        attr = mesh.attributes.new(BAD_FACE_ATTRIBUTE, "BOOLEAN", "FACE")
    attr.data.foreach_set("value", np.asarray(bad_faces, dtype=bool))
    _write_color(mesh, np.asarray(bad_faces, dtype=bool))
    group = obj.vertex_groups.get(BAD_VERTEX_GROUP) or obj.vertex_groups.new(name=BAD_VERTEX_GROUP)
    group.remove(list(range(len(mesh.vertices))))
    bad = np.flatnonzero(bad_faces)
    if len(bad):
        verts = sorted({v for i in bad.tolist() for v in mesh.polygons[i].vertices})
        group.add(verts, 1.0, "REPLACE")


def _write_color(mesh: bpy.types.Mesh, bad_faces: np.ndarray) -> None:
    """Corner colours red on the bad faces, white elsewhere."""
    colors = mesh.color_attributes
    attr = colors.get(BAD_COLOR_ATTRIBUTE)
    if attr is not None and (attr.domain != "CORNER" or attr.data_type != "BYTE_COLOR"):
        colors.remove(attr)
        attr = None
    first = len(colors) == 0
    if attr is None:
        attr = colors.new(BAD_COLOR_ATTRIBUTE, "BYTE_COLOR", "CORNER")
    loop_face = np.repeat(np.arange(len(mesh.polygons)), [p.loop_total for p in mesh.polygons])
    rgba = np.where(bad_faces[loop_face][:, None], BAD_COLOR, GOOD_COLOR).astype(np.float32)
    attr.data.foreach_set("color", rgba.ravel())
    if first:
        colors.active_color = attr


def store_summary(obj: bpy.types.Object, lines: list[str]) -> None:
    """Keep the check's report lines on the object (the panel shows them)."""
    obj[SUMMARY_KEY] = json.dumps(lines)


def stored_summary(obj: bpy.types.Object) -> list[str]:
    """The report lines of the last check of this object, or []."""
    try:
        return list(json.loads(obj.get(SUMMARY_KEY, "[]")))
    except (TypeError, ValueError):
        return []


PROBE_NAME = ".KeyAnim refine probe"


def stack_deformation(obj: bpy.types.Object, scene: bpy.types.Scene):
    """F(points): the object's modifier stack at the current frame applied to loose rest points (a temporary copy
    of the object with only those vertices is evaluated and removed again). Per-vertex data (vertex groups,
    attributes, shape keys) is not carried to the points."""

    def deform(points: np.ndarray) -> np.ndarray:
        pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        mesh = bpy.data.meshes.new(PROBE_NAME)
        mesh.vertices.add(len(pts))
        mesh.vertices.foreach_set("co", pts.astype(np.float32).ravel())
        probe = obj.copy()
        probe.data = mesh
        probe.name = PROBE_NAME
        scene.collection.objects.link(probe)
        try:
            dg = bpy.context.evaluated_depsgraph_get()
            dg.update()
            out = evaluated_mesh(probe, dg).points
        finally:
            bpy.data.objects.remove(probe, do_unlink=True)
            bpy.data.meshes.remove(mesh)
        if out.shape != pts.shape:
            raise ValueError(f"the modifier stack changes the vertex count ({len(pts)} -> {len(out)}): "
                             "the refinement needs a stack that moves vertices only")
        return out

    return deform


def write_triangles(obj: bpy.types.Object, points: np.ndarray, triangles: np.ndarray,
                    material_of: np.ndarray) -> None:
    """Replace the object's mesh geometry by the triangles (the mesh datablock, its modifiers and materials stay)."""
    mesh = obj.data
    mesh.clear_geometry()
    mesh.from_pydata(np.asarray(points, dtype=np.float64).tolist(), [], np.asarray(triangles).tolist())
    mesh.polygons.foreach_set("material_index", np.asarray(material_of, dtype=np.int32))
    mesh.update()
