"""The demo's stage: floor, sun, camera and a title, so every other part has a place to play."""

from __future__ import annotations

import bpy


def _floor_material() -> bpy.types.Material:
    mat = bpy.data.materials.new("Demo floor")
    mat.use_nodes = True
    bsdf = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    bsdf.inputs["Base Color"].default_value = (0.06, 0.07, 0.09, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.8
    return mat


def build(demo) -> None:
    collection, origin = demo.slot("stage")
    scene = demo.scene
    floor = bpy.data.objects.new("Floor", bpy.data.meshes.new("Floor"))
    floor.data.from_pydata([(-200, -200, 0), (200, -200, 0), (200, 200, 0), (-200, 200, 0)], [], [(0, 1, 2, 3)])
    floor.data.materials.append(_floor_material())
    floor.location.z = -1.5
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy = 3.5
    sun.data.angle = 0.2
    sun.rotation_euler = (0.7, 0.15, 0.6)
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    title = bpy.data.objects.new("Title", bpy.data.curves.new("Title", "FONT"))
    title.data.body = f"KeyAnim {'.'.join(map(str, demo.api.version()))}"
    title.data.align_x = "CENTER"
    title.data.extrude = 0.08
    title.location = origin
    title.rotation_euler = (1.5708, 0.0, 0.0)
    for obj in (floor, sun, camera, title):
        collection.objects.link(obj)
    scene.camera = camera
    world = bpy.data.worlds.new("World")
    world.use_nodes = True
    background = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    background.inputs["Color"].default_value = (0.35, 0.4, 0.5, 1.0)
    background.inputs["Strength"].default_value = 0.6
    scene.world = world
    demo.note(f"stage: KeyAnim {demo.api.version()} on Blender {bpy.app.version_string}")
