"""Colours in a colour model (course section 3): four spheres go red → blue over the same two keys, in linear RGB
(Blender's own keys), Oklab, OkLCh (shorter hue) and HSV, each re-keyed by `keyanim.interpolate_colour` on its
material's Base Color (and viewport colour), so the row shows how each model passes from red to blue.
"""

from __future__ import annotations

import sys

import bpy
import numpy as np

SPACES = ("LINEAR_RGB", "OKLAB", "OKLCH", "HSV")
KEYS = ((1, (1.0, 0.0, 0.0)), (60, (0.0, 0.0, 1.0)))
GAP = 1.2


def _sphere(name: str, collection, location) -> tuple[bpy.types.Object, bpy.types.Material]:
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.5, segments=24, ring_count=12, location=location)
    obj = bpy.context.active_object
    obj.name = name
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    obj.data.materials.append(mat)
    for coll in obj.users_collection:
        coll.objects.unlink(obj)
    collection.objects.link(obj)
    return obj, mat


def build(demo) -> None:
    pkg = demo.api.__name__.rsplit(".keyanim_addon", 1)[0]
    compat = sys.modules[pkg + ".keyanim_addon.blender.compat"]
    collection, origin = demo.slot("typed")
    ox = np.array(origin)
    demo.frame_end = max(demo.frame_end, KEYS[-1][0])
    for n, space in enumerate(SPACES):
        obj, mat = _sphere(f"Colour {space.lower()}", collection, tuple(ox + [(n - 1.5) * GAP, 0.0, 0.0]))
        bsdf = next(node for node in mat.node_tree.nodes if node.type == "BSDF_PRINCIPLED")
        socket = bsdf.inputs["Base Color"]
        path = f'node_tree.nodes["{bsdf.name}"].inputs[{list(bsdf.inputs).index(socket)}].default_value'
        for frame, colour in KEYS:
            socket.default_value = (*colour, 1.0)
            mat.diffuse_color = (*colour, 1.0)
            socket.keyframe_insert("default_value", frame=frame)
            mat.keyframe_insert("diffuse_color", frame=frame)
        for id_data in (mat.node_tree, mat):       # LINEAR: Blender's per-channel mix, unchanged by easing
            for fcurve in compat.fcurves(id_data):
                for point in fcurve.keyframe_points:
                    point.interpolation = "LINEAR"
        if space != "LINEAR_RGB":
            demo.api.interpolate_colour(mat.name, path, space=space)
            demo.api.interpolate_colour(mat.name, "diffuse_color", space=space)
        demo.note(f"typed: {space}: {bpy.context.scene.keyanim.last_report.splitlines()[0]}"
                  if space != "LINEAR_RGB" else "typed: LINEAR_RGB: Blender's own LINEAR keys")

