"""Arc-length retiming (course section 4): the same keyed path, Blender's default timing beside constant speed.

Both balls have the same six location keys at uneven frames. The left one keeps Blender's default
(auto-clamped Bézier) interpolation; the right one is retimed by `keyanim.retime_by_arclength` to
constant speed along the same path. A dot every 4 frames shows the spacing: bunched where the default
motion slows down, even on the right. The native motion path is calculated for both.
"""

from __future__ import annotations

import sys

import bpy
import numpy as np

KEYS = ((1, (-1.6, 0.0, 0.0)), (12, (-0.6, 0.0, 1.4)), (40, (0.9, 0.0, 1.1)), (52, (1.5, 0.0, -0.2)),
        (95, (0.2, 0.0, -1.0)), (120, (-1.2, 0.0, -0.6)))
DOT_EVERY = 4


def _modules(demo):
    pkg = demo.api.__name__.rsplit(".keyanim_addon", 1)[0]
    return sys.modules[pkg + ".keyanim_addon.blender.compat"], sys.modules[pkg + ".keyanim_addon.blender.keys"], \
        sys.modules[pkg + ".operators.path"]


def _material(name: str, colour: tuple[float, float, float]) -> bpy.types.Material:
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    mat.diffuse_color = (*colour, 1.0)
    mat.use_nodes = True
    bsdf = next(n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Base Color"].default_value = (*colour, 1.0)
    return mat


def _sphere(name: str, collection, radius: float, location, material) -> bpy.types.Object:
    bpy.ops.mesh.primitive_uv_sphere_add(radius=radius, segments=16, ring_count=8, location=location)
    obj = bpy.context.active_object
    obj.name = name
    obj.data.materials.append(material)
    for coll in obj.users_collection:
        coll.objects.unlink(obj)
    collection.objects.link(obj)
    return obj


def build(demo) -> None:
    compat, keys, path_ops = _modules(demo)
    collection, origin = demo.slot("path")
    ox = np.array(origin)
    demo.frame_end = max(demo.frame_end, KEYS[-1][0])
    balls = {}
    for label, dx, colour in (("default", -2.0, (0.9, 0.35, 0.25)), ("constant speed", 2.0, (0.25, 0.7, 0.95))):
        ball = _sphere(f"Path {label}", collection, 0.22, tuple(ox), _material(f"Path {label}", colour))
        for frame, loc in KEYS:
            ball.location = tuple(ox + np.array(loc) + np.array([dx, 0.0, 0.0]))
            ball.keyframe_insert("location", frame=frame)
        balls[label] = ball
    result = bpy.ops.keyanim.retime_by_arclength(object=balls["constant speed"].name, speed="CONSTANT")
    if result != {"FINISHED"}:
        raise RuntimeError(f"retime_by_arclength failed: {result}")
    for label, ball in balls.items():
        frames = np.arange(KEYS[0][0], KEYS[-1][0] + 1, DOT_EVERY, dtype=np.float64)
        curves = [compat.find_fcurve(ball, "location", c) for c in range(3)]
        dots = np.stack([keys.evaluate(fc, frames) for fc in curves], axis=1)
        dot_mat = _material(f"Path {label} dots", (0.85, 0.85, 0.85))
        for i, p in enumerate(dots):
            _sphere(f"Path {label} dot {i:03d}", collection, 0.05, tuple(p), dot_mat)
        viz = ball.animation_visualization.motion_path
        viz.frame_start, viz.frame_end = KEYS[0][0], KEYS[-1][0]
        with bpy.context.temp_override(active_object=ball, selected_objects=[ball], selected_editable_objects=[ball]):
            try:
                bpy.ops.object.paths_calculate(range="MANUAL")
            except RuntimeError as err:
                demo.note(f"path: motion path not calculated headless ({err})")
        _, peak, spread = path_ops.speed_graph(ball)
        n = len(curves[0].keyframe_points)
        demo.note(f"path: {label}: {n} keys, speed peak {peak:.4f}/frame, (max - min)/max = {spread:.2%}")
