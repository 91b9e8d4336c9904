"""Build a scene from every KeyAnim feature, render a picture of it and save the .blend.

    python scripts/demo.py [--output DIR] [--frame N] [--parts a,b,...]
    blender -b -P scripts/demo.py -- [--output DIR] ...

Each feature adds a part in scripts/demo_parts/<name>.py with `build(demo)`; PARTS lists them.
"""

from __future__ import annotations

import importlib
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _runner  # noqa: E402

PARTS = [
    "stage",
    "barr",
    "kinegraph",
    "rotation",
    "ffd",
    "morph",
    "kinematics",
    "path",
    "typed",
    "constraints",
    "dynamics",
]

SPACING_X, SPACING_Y, COLUMNS = 12.0, 12.0, 3

PALETTE = [
    (0.80, 0.30, 0.20), (0.20, 0.50, 0.80), (0.85, 0.65, 0.15), (0.30, 0.65, 0.35),
    (0.60, 0.35, 0.75), (0.15, 0.65, 0.70), (0.85, 0.40, 0.55), (0.55, 0.55, 0.55),
]


@dataclass
class DemoContext:
    """What a demo part gets: the scene, KeyAnim's API, where to put its objects and files."""

    scene: object
    api: object
    output: Path
    frame_end: int = 120
    notes: list[str] = field(default_factory=list)
    parts: dict = field(default_factory=dict)

    def slot(self, name: str):
        """A new collection for one part and the (x, y, z) spot where its objects go (a grid, labelled)."""
        import bpy

        collection = bpy.data.collections.new(f"Demo {name}")
        self.scene.collection.children.link(collection)
        index = len(self.parts)
        origin = ((index % COLUMNS) * SPACING_X, (index // COLUMNS) * SPACING_Y, 0.0)
        self.parts[name] = (collection, origin)
        return collection, origin

    def note(self, text: str) -> None:
        """A line for the demo's summary (measured figures, what the part shows)."""
        self.notes.append(text)
        print(text)


def _label(demo: DemoContext, name: str, collection, origin) -> None:
    """A flat title in front of a part, so the overview says what is where."""
    import bpy

    text = bpy.data.objects.new(f"Label {name}", bpy.data.curves.new(f"Label {name}", "FONT"))
    text.data.body = name
    text.data.align_x = "CENTER"
    text.data.size = 1.5
    text.rotation_euler = (0.5, 0.0, 0.0)  # tilted towards the camera, readable in the overview
    text.location = (origin[0], origin[1] - 4.5, -1.45)
    collection.objects.link(text)
    text.data.materials.append(_material("Demo label", (0.9, 0.9, 0.9)))


def _material(name: str, color) -> object:
    """A plain coloured material (created once per name)."""
    import bpy

    mat = bpy.data.materials.get(name)
    if mat is None:
        mat = bpy.data.materials.new(name)
        mat.diffuse_color = (*color, 1.0)
        mat.use_nodes = True
        bsdf = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
        bsdf.inputs["Base Color"].default_value = (*color, 1.0)
        bsdf.inputs["Roughness"].default_value = 0.45
    return mat


def _colour_parts(demo: DemoContext) -> None:
    """Give every uncoloured mesh of a part its part's colour and label the part."""
    for index, (name, (collection, origin)) in enumerate(demo.parts.items()):
        if name == "stage":
            continue
        mat = _material(f"Demo {name}", PALETTE[index % len(PALETTE)])
        for obj in collection.all_objects:
            data = getattr(obj, "data", None)
            if obj.type in {"MESH", "CURVE", "FONT"} and data is not None and not data.materials \
                    and obj.display_type not in {"WIRE", "BOUNDS"}:
                data.materials.append(mat)
        _label(demo, name, collection, origin)


def aim(camera, corners, aspect: float = 16 / 9, margin: float = 1.06) -> None:
    """Place a perspective camera in front of and above `corners`, as close as lets every corner project
    inside the frame (`aspect` wide, `margin` of room), so the parts fill the picture."""
    from mathutils import Vector

    lo = Vector((min(c.x for c in corners), min(c.y for c in corners), min(c.z for c in corners)))
    hi = Vector((max(c.x for c in corners), max(c.y for c in corners), max(c.z for c in corners)))
    centre = (lo + hi) / 2
    camera.data.type = "PERSP"
    camera.data.lens = 40.0
    camera.data.sensor_fit = "HORIZONTAL"
    half_w = camera.data.sensor_width / (2 * camera.data.lens)  # tan of half the horizontal field of view
    half_h = half_w / aspect
    direction = Vector((0.0, -1.0, 0.9)).normalized()  # from the parts towards the camera
    rotation = (-direction).to_track_quat("-Z", "Y")
    right, up, forward = rotation @ Vector((1, 0, 0)), rotation @ Vector((0, 1, 0)), -direction
    def fit(centre) -> float:  # the nearest distance from `centre` (back along the view) that frames every corner
        return max(max(abs(r.dot(right)) * margin / half_w, abs(r.dot(up)) * margin / half_h) - r.dot(forward)
                   for r in (c - centre for c in corners))

    for _ in range(4):  # re-centre on the projected box, then fit again
        distance = fit(centre)
        eye = centre - forward * distance
        xs = [(c - eye).dot(right) / (c - eye).dot(forward) for c in corners]
        ys = [(c - eye).dot(up) / (c - eye).dot(forward) for c in corners]
        depth = sum((c - eye).dot(forward) for c in corners) / len(corners)
        centre = centre + (right * (max(xs) + min(xs)) / 2 + up * (max(ys) + min(ys)) / 2) * depth
    distance = fit(centre)
    camera.location = centre - forward * distance
    camera.rotation_euler = rotation.to_euler()
    camera.data.clip_end = max(camera.data.clip_end, distance * 4)


def _corners(objects) -> list:
    from mathutils import Vector

    return [obj.matrix_world @ Vector(c) for obj in objects
            if obj.type in {"MESH", "CURVE", "FONT"} and obj.name != "Floor" for c in obj.bound_box]


def _render(scene, path: Path) -> None:
    import bpy

    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)


def main(args: list[str]) -> int:
    parser = _runner.parser(__file__, "Build, render and save the KeyAnim demo scene.")
    parser.add_argument("--output", type=Path, default=Path("out/demo"), help="folder for the .blend and renders")
    parser.add_argument("--frame", type=int, default=None, help="frame to render (default: the middle)")
    parser.add_argument("--parts", default=",".join(PARTS), help="comma-separated demo parts to build")
    parser.add_argument("--samples", type=int, default=16, help="Cycles samples for the picture")
    parser.add_argument("--close-ups", action="store_true", help="also render one picture per part")
    opts = parser.parse_args(args)
    parts = [p for p in opts.parts.split(",") if p]
    unknown = sorted(set(parts) - set(PARTS))
    if unknown:
        raise ValueError(f"unknown demo parts {unknown}; known: {PARTS}")
    _runner.require_bpy()

    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    api = _runner.load_keyanim()
    output = opts.output.resolve()
    output.mkdir(parents=True, exist_ok=True)
    scene = bpy.context.scene
    demo = DemoContext(scene=scene, api=api, output=output)
    scene.frame_start, scene.frame_end = 1, demo.frame_end
    for name in parts:
        start = time.perf_counter()
        importlib.import_module(f"demo_parts.{name}").build(demo)
        print(f"demo part {name}: {time.perf_counter() - start:.2f} s")
    _colour_parts(demo)

    scene.frame_set(opts.frame if opts.frame is not None else (scene.frame_start + scene.frame_end) // 2)
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = opts.samples
    scene.cycles.use_denoising = False  # Debian's Blender 4.3 is built without OpenImageDenoise
    scene.render.resolution_x, scene.render.resolution_y = 960, 540
    scene.render.image_settings.file_format = "PNG"
    picture = output / "demo.png"
    corners = _corners(scene.objects)
    if corners and scene.camera is not None:
        aim(scene.camera, corners)
    _render(scene, picture)
    if opts.close_ups:
        scene.render.resolution_x, scene.render.resolution_y = 640, 360
        for name, (collection, _origin) in demo.parts.items():
            part_corners = _corners(o for o in collection.all_objects if not o.name.startswith("Label"))
            if name != "stage" and part_corners:
                aim(scene.camera, part_corners)
                others = [c for n, (c, _o) in demo.parts.items() if n not in {name, "stage"} and not c.hide_render]
                for each in others:  # a close-up shows its own part only, not its neighbours' labels
                    each.hide_render = True
                _render(scene, output / f"demo_{name}.png")
                for each in others:
                    each.hide_render = False
                print(f"demo: wrote {output / f'demo_{name}.png'}")
        aim(scene.camera, corners)
    through_camera()
    for each in bpy.data.scenes:  # the build's reports are not the user's: the panels open empty
        if hasattr(each, "keyanim"):
            each.keyanim.last_report = each.keyanim.last_report_levels = ""
    blend = output / "keyanim_demo.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    (output / "summary.txt").write_text("\n".join(demo.notes) + "\n")
    print(f"demo: wrote {blend}")
    print(f"demo: wrote {picture}")
    print(f"demo: wrote {output / 'summary.txt'}")
    print(f"demo: {opens_in(bpy.app.version)}")
    return 0


def through_camera() -> None:
    """Every 3D View of the saved file looks through the scene camera, so the file opens on the picture's view."""
    import bpy

    for screen in bpy.data.screens:
        for area in screen.areas:
            for space in area.spaces:
                if space.type == "VIEW_3D":
                    space.region_3d.view_perspective = "CAMERA"


def opens_in(version: tuple) -> str:
    """Which Blender opens a .blend saved by `version` (an older one refuses it as 'from a newer version')."""
    return (f"the .blend was saved by Blender {version[0]}.{version[1]}: it opens in Blender {version[0]}.{version[1]} "
            f"and later; for an older Blender build it with that one: bash tools/demo.sh --blender /path/to/blender")


if __name__ == "__main__":
    _runner.run(main)
