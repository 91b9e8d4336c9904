"""Rigid bodies (course sections 6 and 8): a crate tumbling onto a ridge, a hinged chain swinging down onto the floor,
a box dropped onto another, a slab flipping in free flight.

The crate is thrown spinning onto a triangular ridge on the floor (keyanim.bake_rigid_body with the ridge as a
collider and the ground: its edges and faces meet the ridge's); three links hang from a bar by hinges
(keyanim.add_joint) and fall from level, swinging down to the floor in one integration with their joints held; two
boxes baked together, the upper one dropped onto the lower, come to rest stacked; a racket-shaped slab spun about its
middle axis in zero gravity turns over again and again (the Dzhanibekov effect: the course's torque-free tumbling).
Everything is baked into location and quaternion keys (or the joints' keys), so the file plays without KeyAnim. The
summary gets the deepest the crate went into the ridge and floor (evaluated through Blender's keys), the joints'
residual, the stack's gap and the slab's flips.
"""

from __future__ import annotations

import math

import bmesh
import bpy
import numpy as np
from mathutils import Vector

FLOOR = -1.5       # the stage's floor height


def _box(name: str, collection, size, location) -> bpy.types.Object:
    """A closed box mesh of `size` (x, y, z) centred at `location`."""
    mesh = bpy.data.meshes.new(name)
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0)
    bmesh.ops.scale(bm, vec=Vector(size), verts=bm.verts)
    bm.to_mesh(mesh)
    bm.free()
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    collection.objects.link(obj)
    return obj


def _ridge(name: str, collection, origin, length: float = 1.6, width: float = 1.6, height: float = 0.7):
    """A triangular prism lying along y on the floor, its sharp edge up."""
    x, y, _ = origin
    verts = [(x + sx * width / 2, y + sy * length / 2, FLOOR + (height if sx == 0 else 0.0))
             for sy in (-1, 1) for sx in (-1, 0, 1)]
    faces = [(0, 1, 2), (5, 4, 3), (0, 3, 4, 1), (1, 4, 5, 2), (0, 2, 5, 3)]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    mesh.validate()
    obj = bpy.data.objects.new(name, mesh)
    collection.objects.link(obj)
    return obj


def _deepest(body: bpy.types.Object, ridge: bpy.types.Object, frames) -> float:
    """The deepest the body's vertices go behind the floor or into the (convex) ridge over `frames`, through
    Blender's keys: a vertex behind every face plane of the ridge is inside it by its distance to the nearest."""
    scene = bpy.context.scene
    rv = np.array([ridge.matrix_world @ v.co for v in ridge.data.vertices])
    centre = rv.mean(axis=0)
    planes = []
    for poly in ridge.data.polygons:
        n, q = np.array(ridge.matrix_world.to_3x3() @ poly.normal), rv[poly.vertices[0]]
        n = n if np.dot(centre - q, n) < 0 else -n          # outward, whatever the winding
        planes.append((n / np.linalg.norm(n), q))
    local = np.array([v.co for v in body.data.vertices])
    worst = 0.0
    for f in frames:
        scene.frame_set(int(f))
        m = np.array(body.matrix_world)
        p = local @ m[:3, :3].T + m[:3, 3]
        worst = max(worst, float((FLOOR - p[:, 2]).max()))
        signed = np.array([(p - q) @ n for n, q in planes])  # (faces, vertices): < 0 behind the face
        inside = (signed < 0).all(axis=0)
        if inside.any():
            worst = max(worst, float((-signed[:, inside]).min(axis=0).max()))
    return worst


def _crate(demo, collection, origin) -> None:
    """A crate thrown spinning onto the ridge."""
    ridge = _ridge("KeyAnim Ridge", collection, origin)
    crate = _box("KeyAnim Crate", collection, (0.7, 0.7, 0.7), (origin[0] - 1.6, origin[1], FLOOR + 2.6))
    crate.keyanim_body.restitution, crate.keyanim_body.friction = 0.3, 0.6
    demo.api.bake_rigid_body(crate, 1, demo.frame_end, velocity=(1.9, 0.0, 0.5), angular_velocity=(0.0, -2.5, 0.8),
                             ground=True, ground_height=FLOOR, colliders=[ridge])
    report = bpy.context.scene.keyanim.last_report.splitlines()
    deep = _deepest(crate, ridge, range(1, demo.frame_end + 1))
    demo.note(f"rigid bodies: a crate thrown onto a ridge (edges and faces against the ridge's) never deeper than "
              f"{deep:.1e} behind the ridge or the floor at any frame, through Blender's keys; "
              f"{report[0] if report else ''}")


def _chain(demo, collection, origin) -> None:
    """Three links hanging from a bar by hinges about y, released from level."""
    x, y, _ = origin
    top = FLOOR + 2.5
    bar = _box("KeyAnim Bar", collection, (0.2, 1.2, 0.2), (x, y, top))
    parent, links = bar, []
    for i in range(3):
        link = _box(f"KeyAnim Link {i}", collection, (0.9, 0.18, 0.18), (x + 0.5 + i, y, top))
        demo.api.add_joint(link, parent, "HINGE", axis="Y", use_pivot=True, pivot=(x + i, y, top))
        parent = link
        links.append(link)
    demo.api.bake_rigid_body(links, 1, demo.frame_end, ground=True, ground_height=FLOOR)
    report = bpy.context.scene.keyanim.last_report.splitlines()
    demo.note(f"jointed rigid bodies: three links on hinges swing down from level onto the floor; "
              f"{report[0] if report else ''}")


def _stack(demo, collection, origin) -> None:
    """Two boxes baked together: the upper one, turned, dropped onto the lower one, which stands on the floor."""
    x, y, _ = origin
    low = _box("KeyAnim Stack Low", collection, (0.8, 0.8, 0.8), (x, y, FLOOR + 0.4))
    high = _box("KeyAnim Stack High", collection, (0.6, 0.6, 0.6), (x + 0.1, y, FLOOR + 2.4))
    high.rotation_euler = (0.0, 0.0, 0.5)
    for body in (low, high):
        body.keyanim_body.restitution, body.keyanim_body.friction = 0.2, 0.6
    demo.api.bake_rigid_body([low, high], 1, demo.frame_end, ground=True, ground_height=FLOOR)
    bpy.context.scene.frame_set(demo.frame_end)
    gap = (high.matrix_world.translation.z - 0.3) - (low.matrix_world.translation.z + 0.4)
    demo.note(f"rigid bodies baked together: a box dropped onto another rests on it (gap {gap:+.1e} at the end)")


def _racket(demo, collection, origin) -> None:
    """A racket-shaped slab spun about its middle axis without gravity: it flips over and back (the tennis-racket
    or Dzhanibekov effect)."""
    x, y, _ = origin
    racket = _box("KeyAnim Racket", collection, (1.2, 0.5, 0.12), (x + 3.5, y, FLOOR + 2.2))
    demo.api.bake_rigid_body(racket, 1, demo.frame_end, gravity=(0.0, 0.0, 0.0), angular_velocity=(0.5, 5.0, 0.0))
    scene = bpy.context.scene
    sides = []
    for f in range(1, demo.frame_end + 1):
        scene.frame_set(f)
        sides.append((racket.matrix_world.to_3x3() @ Vector((0.0, 1.0, 0.0))).y)
    flips = int(np.sum(np.diff(np.sign(np.array(sides))) != 0))
    demo.note(f"torque-free tumbling: a racket-shaped slab spun about its middle axis turns over {flips} times in "
              f"{demo.frame_end} frames (Dzhanibekov effect)")


def build(demo) -> None:
    """Add the rigid-body part to the demo scene."""
    collection, origin = demo.slot("dynamics")
    x, y, z = origin
    _crate(demo, collection, (x - 2.5, y, z))
    _chain(demo, collection, (x + 0.2, y + 2.2, z))
    _stack(demo, collection, (x + 0.9, y - 1.4, z))
    _racket(demo, collection, (x - 0.5, y - 1.0, z))
    bpy.context.scene.frame_set(1)
