"""The demo's stage: floor, sun, camera and a title, so every other part has a place to play."""

from __future__ import annotations

import bpy


def build(demo) -> None:
    collection, origin = demo.slot("stage")
    scene = demo.scene
    bpy.ops.mesh.primitive_plane_add(size=200.0, location=(0.0, 0.0, -1.5))
    floor = bpy.context.active_object
    floor.name = "Floor"
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy = 3.0
    sun.rotation_euler = (0.6, 0.2, 0.5)
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    title = bpy.data.objects.new("Title", bpy.data.curves.new("Title", "FONT"))
    title.data.body = f"KeyAnim {'.'.join(map(str, demo.api.version()))}"
    title.data.align_x = "CENTER"
    title.location = (origin[0], origin[1], origin[2])
    title.rotation_euler = (1.5708, 0.0, 0.0)
    for obj in (sun, camera, title):
        collection.objects.link(obj)
    for coll in floor.users_collection:
        coll.objects.unlink(floor)
    collection.objects.link(floor)
    scene.camera = camera
    world = bpy.data.worlds.new("World")
    world.color = (0.05, 0.05, 0.06)
    scene.world = world
    demo.note(f"stage: KeyAnim {demo.api.version()} on Blender {bpy.app.version_string}")
