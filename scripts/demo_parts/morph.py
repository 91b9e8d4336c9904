"""Image morphing (course section 1): the astronaut becomes the cat, a Beier-Neely feature morph.

The two photographs (public domain / CC0, see demo_data/morph/LICENSE.txt) stand as image planes in
the demo scene with the feature rig over them (a mesh whose edges are the seven line pairs, with
Source and Target shape keys). A second scene, "KeyAnim Morph", holds the compositor in
Baked Warps (the default): an Image node reading both photographs warped per frame (one half-float
EXR a frame, the warp eased in and out) into the "KeyAnim Baked Warps" mix, whose Dissolve is keyed
linearly. Five of its frames are rendered to the demo folder (8-bit PNG, Standard view) and
compared with the core morphing the same JPEGs in linear light, as the compositor and
scripts/morph.py do (blend_space="LINEAR": the sRGB values decoded, mixed, encoded again).
"""

from __future__ import annotations

import sys
from pathlib import Path

import bpy
import numpy as np

DATA = Path(__file__).resolve().parent.parent / "demo_data" / "morph"
FRAMES = 25
STRIP = (1, 7, 13, 19, 25)


def _modules(demo):
    """The extension's morph core and compositor writer (same package as the demo's API)."""
    pkg = demo.api.__name__.rsplit(".keyanim_addon", 1)[0]
    return (sys.modules[pkg + ".keyanim_addon.core.morph.frames"],
            sys.modules[pkg + ".keyanim_addon.blender.morph.nodes"])


def _show_strip(demo, collection, origin, rig) -> None:
    """Planes of the rendered frames in a row behind the rig: source, in-betweens, target."""
    for k, frame in enumerate(STRIP):
        img = bpy.data.images.load(str(demo.output / f"morph_{frame:04d}.png"), check_existing=False)
        img.pack()
        plane = rig.image_plane(img, f"Morph Frame {frame}", 0.0, collection)
        plane.location = (origin[0] - 2.6 + 1.05 * k, origin[1] - 1.0, origin[2] + 0.1)
        plane.rotation_euler = (1.5708, 0.0, 0.0)


def build(demo) -> None:
    collection, origin = demo.slot("morph")
    core, nodes = _modules(demo)
    source, target = (str(DATA / name) for name in ("astronaut.jpg", "cat.jpg"))
    spec_path = str(DATA / "astronaut_cat.json")
    before = set(bpy.data.objects.keys())
    result = bpy.ops.keyanim.add_morph_rig(method="FEATURE", source_image=source, target_image=target,
                                           spec_path=spec_path, name="Morph Rig")
    if result != {"FINISHED"}:
        raise RuntimeError(f"keyanim.add_morph_rig failed: {result}")
    for name in set(bpy.data.objects.keys()) - before:
        obj = bpy.data.objects[name]
        for coll in list(obj.users_collection):
            coll.objects.unlink(obj)
        collection.objects.link(obj)
        obj.location = (origin[0] - 1.0, origin[1] + 1.5, origin[2] + 0.2)
        obj.rotation_euler = (1.5708, 0.0, 0.0)               # stand the planes up
        obj.scale = (2.0, 2.0, 2.0)
    scene = bpy.data.scenes.get("KeyAnim Morph") or bpy.data.scenes.new("KeyAnim Morph")
    with bpy.context.temp_override(scene=scene):
        result = bpy.ops.keyanim.add_image_morph(method="FEATURE", rig="Morph Rig", source_image="astronaut.jpg",
                                                 target_image="cat.jpg", frames=FRAMES,
                                                 map_directory=str(demo.output / "morph_maps"))
    if result != {"FINISHED"}:
        raise RuntimeError(f"keyanim.add_image_morph failed: {result}")
    rig = sys.modules[nodes.__name__.rsplit(".", 1)[0] + ".rig"]
    spec = core.parse_spec(rig.spec_json(bpy.data.objects["Morph Rig"]))
    s = nodes.image_pixels(bpy.data.images["astronaut.jpg"])
    t = nodes.image_pixels(bpy.data.images["cat.jpg"])
    _, warps, dissolves = core.sequence_weights(spec, FRAMES)
    scene.render.image_settings.file_format = "PNG"
    worst = 0.0
    for frame in STRIP:
        scene.frame_set(frame)
        scene.render.filepath = str(demo.output / f"morph_{frame:04d}.png")
        with bpy.context.temp_override(scene=scene):       # render(scene=...) skips its animation
            bpy.ops.render.render(write_still=True)
        img = bpy.data.images.load(scene.render.filepath, check_existing=False)
        got = nodes.image_pixels(img)
        bpy.data.images.remove(img)
        want = core.morph_frame(s, t, spec, float(warps[frame - 1]), float(dissolves[frame - 1]),
                                blend_space="LINEAR")              # the photographs are opaque
        worst = max(worst, float(np.abs(got - np.clip(want, 0, 1))[..., :3].max()))
    _show_strip(demo, collection, origin, rig)
    # both in linear light; the PNG frames hold 8-bit values, so 0.5/255 is rounding
    demo.note(f"morph: astronaut -> cat, {len(spec.source)} line pairs, {FRAMES} frames in scene "
              f"'KeyAnim Morph'; rendered frames {STRIP} differ from the core (linear light, as "
              f"scripts/morph.py) by at most {worst * 255:.2f}/255")
